"""Building the `codesign` parser (every subcommand, as `codesign --help` does) loads no heavy
module: the commands import the model, numpy and casadi only when they run."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("casadi", "numpy", "scipy", "sympy", "codesign.model.arm_model", "codesign.metric.evaluator")


def _modules_after(code):
    out = subprocess.run([sys.executable, "-c", code + "\nimport sys; print('\\n'.join(sorted(sys.modules)))"],
                         cwd=ROOT, capture_output=True, text=True, check=True, env={"PYTHONPATH": str(ROOT)})
    return set(out.stdout.split())


def test_build_parser_imports_no_heavy_module():
    mods = _modules_after("from codesign.cli import build_parser\nap = build_parser()\n"
                          "assert 'solve' in ap.format_help() and 'evaluate' in ap.format_help()")
    assert not [m for m in HEAVY if m in mods]
    # the baseline: the same probe sees them once a command's run imports the model
    loaded = _modules_after("from codesign.metric.evaluator import WorkspaceEvaluator")
    assert {"numpy", "casadi"} <= loaded


@pytest.mark.subprocess
def test_help_runs_without_heavy_modules():
    # `codesign --help` end to end, with numpy and casadi made unimportable
    code = ("import sys\nfor m in ('numpy', 'casadi'): sys.modules[m] = None\n"
            "from codesign.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit as e:\n    sys.exit(e.code)")
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         env={"PYTHONPATH": str(ROOT)})
    assert res.returncode == 0, res.stderr
    assert "usage: codesign" in res.stdout and "solve" in res.stdout


@pytest.mark.subprocess
def test_only_the_process_s_own_command_skips_the_final_collection():
    """main() run as the program (no argv: the console script, python -m codesign.cli) freezes the
    garbage collector's objects, as the process ends; main(argv) called in-process (the tests, a
    user's script) leaves them to the collector."""
    import gc

    from codesign.cli import main
    before = gc.get_freeze_count()
    assert main(["arms"]) == 0
    assert gc.get_freeze_count() == before
    code = ("import gc, sys\nsys.argv = ['codesign', 'arms']\nfrom codesign.cli import main\n"
            "rc = main()\nprint(rc, gc.get_freeze_count() > 0)")
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         env={"PYTHONPATH": str(ROOT)}, check=True)
    assert res.stdout.split()[-2:] == ["0", "True"], res.stderr
