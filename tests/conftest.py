"""Shared fixtures and markers of the test suite.

The compile cache is persistent and shared between runs (`$CODESIGN_CACHE`, default
`~/.cache/codesign-test`): every entry is keyed by a hash of what produced it (generated C,
compiler and flags; the code fingerprint for samples and values), so a run after a change
rebuilds only what changed. Tests of the cache itself use private folders of their own.

Markers (pyproject.toml): `slow` (a solve, a report or a compile of its own: seconds to a
minute each), `subprocess` (runs codesign or a compiler in a child process), `pinocchio`
(checks against Pinocchio). `python -m pytest -q -n auto` runs everything on every core
(pytest-xdist; `--dist loadgroup` from pyproject keeps a module marked `xdist_group`, one whose
module fixture is costly, on one worker, and such modules are sent first); the fast subset while
working is `python -m pytest -q -n auto -m "not slow"`. Every test must hold when run beside
another worker: private folders (tmp_path), the shared cache written atomically, and process
checks that look at a test's own process group or folder, never at the whole machine.
"""
import inspect
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("CODESIGN_CACHE", str(Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
                                            / "codesign-test"))
# The package's own compiler flags (codesign.codegen.build: -O1, and -Og for the [task] rows), so
# the suite builds the libraries users get; CODESIGN_CFLAGS, if set, applies to both here too.


def pytest_collection_modifyitems(config, items):
    # A test that runs Pinocchio or a child process must say so, so that `-m "not pinocchio"`
    # and `-m "not subprocess"` mean what they say; caught here rather than by review.
    missing = []
    for item in items:
        fn = getattr(item, "function", None)
        if fn is None:
            continue
        src = inspect.getsource(fn)
        module_uses_pin = getattr(item.module, "pin", None) is not None
        if (module_uses_pin or "pinocchio" in src and "importorskip" in src) \
                and item.get_closest_marker("pinocchio") is None:
            missing.append(f"{item.nodeid}: uses Pinocchio, mark it @pytest.mark.pinocchio")
        if ("subprocess." in src or "Popen(" in src) and item.get_closest_marker("subprocess") is None:
            missing.append(f"{item.nodeid}: starts a child process, mark it @pytest.mark.subprocess")
    if missing:
        raise pytest.UsageError("unmarked tests:\n  " + "\n  ".join(missing))


@pytest.fixture(scope="session")
def small_sample():
    """A 3,000-pose sample of the UR5e (seed 1), drawn once per run."""
    from codesign.metric.sampling import SampleSpec, draw
    from codesign.model import ArmModel
    return draw(ArmModel(), SampleSpec(n_raw=3000, seed=1))


@pytest.fixture
def run_cli(capsys):
    """codesign in this process: run_cli("evaluate", "--json", ...) -> (exit code, stdout, stderr)."""
    from codesign.cli import main

    def run(*args):
        rc = main([str(a) for a in args])
        out = capsys.readouterr()
        return rc, out.out, out.err
    return run


def _child_env(env=None) -> dict:
    """This process's environment with this checkout first on the path, then env (a value None
    removes that variable)."""
    full = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    for k, v in (env or {}).items():
        if v is None:
            full.pop(k, None)
        else:
            full[k] = v
    return full


@pytest.fixture
def run_cli_subprocess(tmp_path):
    """codesign in a child process (a user's shell): run_cli_subprocess("solve", f, timeout=300,
    env={"X": "1"}) -> CompletedProcess (text), with this checkout first on the path."""
    def run(*args, timeout=300, env=None):
        return subprocess.run([sys.executable, "-m", "codesign.cli", *map(str, args)], capture_output=True,
                              text=True, timeout=timeout, env=_child_env(env), cwd=tmp_path)
    return run


@pytest.fixture
def run_python_subprocess(tmp_path):
    """Python code in a child process (a fresh interpreter): run_python_subprocess(code, timeout=300,
    env={"X": "1", "Y": None}) -> CompletedProcess (text), with this checkout first on the path."""
    def run(code, timeout=300, env=None):
        return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout,
                              env=_child_env(env), cwd=tmp_path)
    return run


@pytest.fixture
def write_problem(tmp_path):
    """write_problem(text, name="p.toml") -> the path of a problem file holding text."""
    def write(text, name="p.toml"):
        f = tmp_path / name
        f.write_text(text)
        return f
    return write
