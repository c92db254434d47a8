"""The report as an installed package: its problem files ship as package data, its writers are atomic."""
import fnmatch
import tomllib
from pathlib import Path

import pytest

from codesign.infra.atomic import atomic_write, atomic_write_bytes
from codesign.problem.loader import load_problem
from codesign.records.fields import package_data_path
from codesign.study.report import TECHS
from codesign.study.report.per_joint import problem_path

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("tech", TECHS)
def test_per_joint_problem_is_packaged_data(tech):
    path = problem_path(tech)
    assert path == package_data_path("problems", f"ur5e_per_joint_{tech}.toml")
    assert path.is_file(), path
    prob = load_problem(path)
    assert prob.name == f"ur5e_per_joint_{tech}"
    assert set(prob.technologies) == {tech}


def test_packaged_problems_are_the_repository_copy_and_ship_in_a_wheel():
    """One copy (codesign/data/problems is the repository's problems/), and the package-data
    globs of pyproject.toml cover every packaged problem file the report needs."""
    if not (ROOT / "problems").is_dir():
        pytest.skip("not a source tree")
    assert package_data_path("problems").resolve() == (ROOT / "problems").resolve()
    globs = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["codesign"]
    for tech in TECHS:
        rel = problem_path(tech).relative_to(package_data_path()).as_posix()
        assert any(fnmatch.fnmatch(f"data/{rel}", g) for g in globs), rel


def test_atomic_writers_replace_whole_files_and_leave_no_temporaries(tmp_path):
    f = tmp_path / "fig.png"
    atomic_write_bytes(f, b"\x89PNG old")
    atomic_write_bytes(f, b"\x89PNG new\x00\xff")
    assert f.read_bytes() == b"\x89PNG new\x00\xff"
    atomic_write(tmp_path / "t.csv", "a,b\n1,2\n")
    assert (tmp_path / "t.csv").read_text() == "a,b\n1,2\n"
    with pytest.raises(TypeError):
        atomic_write_bytes(f, "not bytes")
    assert f.read_bytes() == b"\x89PNG new\x00\xff"            # a failed write keeps the old file
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig.png", "t.csv"]
