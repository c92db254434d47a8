"""The versions recorded in every result: read from the installed distributions' folders, the
same as importlib.metadata reports, without importing its email parser."""
from __future__ import annotations

import os
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

from codesign.infra import provenance


def test_versions_are_those_importlib_metadata_reports():
    got = provenance.versions()
    for d in provenance._DISTRIBUTIONS:
        try:
            expected = metadata.version(d)
        except metadata.PackageNotFoundError:
            assert d not in got
            continue
        assert got[d] == expected, d


def test_the_first_versioned_folder_on_the_path_wins(tmp_path, monkeypatch):
    first, second = tmp_path / "a", tmp_path / "b"
    for d, names in ((first, ["Foo_Bar-1.2.dist-info", "other-0.1.dist-info"]),
                     (second, ["foo.bar-9.9.dist-info", "baz-2.0.dist-info", "qux.egg-info"])):
        for n in names:
            (d / n).mkdir(parents=True)
    monkeypatch.setattr(sys, "path", [str(tmp_path / "missing"), str(first), str(second)])
    assert provenance._folder_versions(("foo-bar", "baz", "qux")) == {"foo-bar": "1.2", "baz": "2.0"}


def test_a_distribution_without_a_versioned_folder_is_asked_of_importlib_metadata(monkeypatch):
    monkeypatch.setattr(provenance, "_folder_versions", lambda names: {})
    got = provenance.versions()
    assert got["numpy"] == metadata.version("numpy")


@pytest.mark.subprocess
def test_versions_import_no_email_parser():
    code = ("import sys; from codesign.infra.provenance import versions; versions(); "
            "print(any(m == 'email' or m.startswith('email.') for m in sys.modules))")
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env).stdout
    assert out.strip() == "False"
