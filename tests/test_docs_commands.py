"""Every `codesign ...` command the README and docs/ show parses with the real argument parser, and the
worked examples of docs/data-files.md run as a user runs them (the CLI in a subprocess, in a folder
holding the files the page asks to save)."""
import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from codesign.cli import _add_debug, build_parser

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]
_SEPARATORS = {"&&", "||", "|", ";", ">", ">>", "2>", "<"}


def _split(command: str) -> list[list[str]]:
    """The `codesign` invocations of one shell line (pipes, &&, redirections and `time` removed)."""
    try:
        tokens = shlex.split(command, comments=True)
    except ValueError:
        return []
    out, cur = [], []
    for t in tokens + [";"]:
        if t in _SEPARATORS or t.startswith((">", "2>")):
            if cur and cur[0] == "time":
                cur = cur[1:]
            if cur and cur[0] == "codesign" and len(cur) > 1:
                out.append(cur[1:])
            cur = [] if t in _SEPARATORS else cur
            if t not in _SEPARATORS:          # '>file' glued: drop the rest of the line
                break
        else:
            cur.append(t)
    return out


def _is_synopsis(text: str) -> bool:
    """A usage synopsis (`[--tech T | ...]`, `…`), not a command one can paste."""
    return any(s in text for s in ("[", "…", "...", "{", "TECH ", "CATALOGUE"))


# Inline spans that name an option in prose rather than show a command to paste.
MENTIONS = {"codesign report --fidelity"}


def fenced_blocks(text: str) -> list[tuple[str, str]]:
    """(language, body) of every fenced block, read fence by fence (an opening fence carries the language)."""
    blocks, lang, body = [], None, []
    for line in text.splitlines():
        if line.startswith("```"):
            if lang is None:
                lang, body = line[3:].strip(), []
            else:
                blocks.append((lang, "\n".join(body)))
                lang = None
        elif lang is not None:
            body.append(line)
    return blocks


def _prose(text: str) -> str:
    """The text outside fenced blocks."""
    return re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)


def doc_commands():
    """(page, line, argv) for every codesign command in a fenced or indented code block or an inline code span.
    An inline span that is only a command's name (`codesign pareto`) names it, and is not a command."""
    found = []
    for page in PAGES:
        text = page.read_text()
        for lang, block in fenced_blocks(text):
            if lang not in ("", "bash", "sh", "console"):
                continue
            for line in block.splitlines():
                if "codesign " in line:
                    found += [(page.name, line.strip(), argv) for argv in _split(line)
                              if not _is_synopsis(" ".join(argv))]
        for line in re.findall(r"^    (codesign .*)$", _prose(text), re.M):          # indented code blocks
            found += [(page.name, line, argv) for argv in _split(line) if not _is_synopsis(" ".join(argv))]
        for span in re.findall(r"`(codesign [^`]+)`", _prose(text)):
            if not _is_synopsis(span) and span not in MENTIONS:
                found += [(page.name, span, argv) for argv in _split(span) if len(argv) > 1]
    return found


COMMANDS = doc_commands()


def test_the_docs_show_commands_of_every_kind():
    """The extraction finds the pages' commands (a broken regex would make the parse check vacuous)."""
    names = {argv[0] for _, _, argv in COMMANDS}
    assert {"solve", "evaluate", "actuator", "codegen", "fit-actuator", "calibrate", "report", "pareto",
            "urdf-placement"} <= names, names
    assert len(COMMANDS) >= 35
    assert any(p == "README.md" and argv == ["solve", "problems/default.toml"] for p, _, argv in COMMANDS)


@pytest.mark.parametrize("page,line,argv", COMMANDS, ids=[f"{p}:{l[:60]}" for p, l, _ in COMMANDS])
def test_doc_command_parses(page, line, argv):
    """The real parser accepts the command (options, choices and number ranges as documented), and
    every problem or example file it names is in the repository."""
    ap = build_parser()
    _add_debug(ap)
    try:
        ap.parse_args(argv)
    except SystemExit as exc:
        pytest.fail(f"{page}: `{line}` does not parse (exit {exc.code})")
    for a in argv:
        if a.startswith(("problems/", "examples/")) and a.endswith(".toml"):
            assert (ROOT / a).is_file(), f"{page}: `{line}` names {a}, which is not in the repository"


# --- the worked examples, run as a user runs them -------------------------------------------------

def _toml_blocks(page):
    return [b + "\n" for lang, b in fenced_blocks((ROOT / "docs" / page).read_text()) if lang == "toml"]


def _cli(cwd, *argv, check=True):
    """`codesign ARGV` in a subprocess, in `cwd`, importing this checkout."""
    import os
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, "-m", "codesign.cli", *argv], cwd=cwd, env=env,
                       capture_output=True, text=True, timeout=600)
    if check:
        assert p.returncode == 0, f"codesign {' '.join(argv)}: exit {p.returncode}\n{p.stderr}"
    return p


def _block_commands(page, needle):
    """The commands of the fenced shell block of `page` that contains `needle`, in order."""
    for lang, block in fenced_blocks((ROOT / "docs" / page).read_text()):
        if lang in ("bash", "sh") and needle in block:
            return [argv for line in block.splitlines() for argv in _split(line)]
    raise AssertionError(f"{page}: no shell block with {needle!r}")


def _small(argv):
    """The same command on a small sample (the doc's default sample takes ~30 s per evaluate)."""
    return argv + ["--samples", "3000"] if argv[0] == "evaluate" else argv


@pytest.mark.slow
def test_worked_example_planetary_catalogue(tmp_path):
    """docs/data-files.md section 2: save the TOML block as my_actuators.toml, run the two commands as
    printed. `evaluate --tech planetary` failed with "unknown technology" before (issue 19)."""
    (tmp_path / "my_actuators.toml").write_text(next(b for b in _toml_blocks("data-files.md")
                                                    if "[technologies.planetary]" in b))
    cmds = _block_commands("data-files.md", "codesign evaluate --tech planetary --ratio 50")
    assert [c[0] for c in cmds] == ["actuator", "evaluate"]
    out = _cli(tmp_path, *cmds[0]).stdout
    # the figures the page quotes as measured
    assert re.search(r"mass\s+4\.91\d+ kg", out) and re.search(r"output inertia\s+0\.80\d+ kg m\^2", out), out
    res = json.loads(_cli(tmp_path, *_small(cmds[1]), "--json").stdout)
    assert res["technologies"] == ["planetary"] * 6
    # the catalogue changes the answer: the same ratio with the packaged hd gives another M_gm
    hd = json.loads(_cli(tmp_path, "evaluate", "--tech", "hd", "--ratio", "50", "--samples", "3000", "--json").stdout)
    assert abs(res["M_gm_kg"] / hd["M_gm_kg"] - 1) > 0.01
    # the printed command itself (not --json) runs too
    assert "planetary" in _cli(tmp_path, *_small(cmds[1])).stdout
    # codegen takes the same catalogue (it failed the same way)
    _cli(tmp_path, "codegen", "--tech", "planetary", "--ratio", "50", "--catalogue", "my_actuators.toml",
         "--out", "cg")
    model = json.loads((tmp_path / "cg" / "model.json").read_text())
    assert "planetary" in json.dumps(model)


@pytest.mark.slow
def test_worked_example_fit_actuator(tmp_path):
    """docs/data-files.md section 2b: the fit file saved as datasheet.toml, the three commands as printed;
    the written catalogue is self-contained (it loads alone and names its motor)."""
    (tmp_path / "datasheet.toml").write_text(next(b for b in _toml_blocks("data-files.md") if "[[points]]" in b))
    cmds = _block_commands("data-files.md", "codesign fit-actuator datasheet.toml")
    assert [c[0] for c in cmds] == ["fit-actuator", "actuator", "evaluate"]
    fit_out = _cli(tmp_path, *cmds[0]).stdout
    rms = float(re.search(r"RMS relative residual ([\d.]+) %", fit_out).group(1))
    assert rms == pytest.approx(18.3, abs=0.05)          # the RMS the page quotes
    _cli(tmp_path, *cmds[1])
    res = json.loads(_cli(tmp_path, *_small(cmds[2]), "--json").stdout)
    assert res["technologies"] == ["planetary_fit"] * 6


@pytest.mark.slow
def test_worked_example_calibration_preset(tmp_path):
    """docs/calibration.md: `codesign evaluate --preset paper --tech gen3 --ratio 185 --json` runs."""
    cmds = _block_commands("calibration.md", "codesign evaluate --preset paper")
    res = json.loads(_cli(tmp_path, *_small(cmds[0])).stdout)
    assert res["technologies"] == ["gen3"] * 6 and res["design"]["gear_ratios"] == [185.0] * 6


@pytest.mark.slow
def test_worked_example_panda_placement():
    """docs/data-files.md section 7: the Panda from its placement file (run from the repository root, where
    the page's relative path points)."""
    cmds = _block_commands("data-files.md", "codesign evaluate --arm examples/panda.placement.toml")
    argv = next(c for c in cmds if c[:3] == ["evaluate", "--arm", "examples/panda.placement.toml"])
    res = json.loads(_cli(ROOT, *_small(argv), "--json").stdout)
    assert res["arm"].lower() == "panda" and len(res["design"]["gear_ratios"]) == 7
    # the reference design of a URDF arm is its own HD 100:1: the design evaluated is the baseline itself
    rows = {r["metric"]: r for r in res["baseline"]["comparison"]}
    assert rows["M_gm_kg"]["factor"] == pytest.approx(1.0, rel=1e-12)
