"""IPOPT options of a problem file, checked against IPOPT itself before any work.

Each option is given to a one-variable IPOPT problem: CasADi refuses an unknown name and
IPOPT an invalid value when the solver is created (milliseconds), so a misspelled option
fails at load time with the nearest valid names (difflib) rather than after the sampling
and compilation of a solve. IPOPT's option list comes from its own documentation
(`print_options_documentation`), read once per process in a subprocess so its output
does not reach the user's terminal.
"""
from __future__ import annotations

import contextlib
import difflib
import os
import re
import subprocess
import sys
import tempfile
from functools import lru_cache

from codesign.errors import DataError

_DOC = ("import casadi as ca; x = ca.MX.sym('x'); "
        "ca.nlpsol('s', 'ipopt', {'x': x, 'f': x * x}, {'ipopt.print_options_documentation': 'yes', "
        "'ipopt.max_iter': 0, 'ipopt.sb': 'yes', 'print_time': False})(x0=1)")


@lru_cache(maxsize=1)
def option_names() -> tuple:
    """Every IPOPT option name (from IPOPT's printed documentation); () if it cannot be read."""
    try:
        out = subprocess.run([sys.executable, "-c", _DOC], capture_output=True, text=True, timeout=60).stdout
    except (OSError, subprocess.SubprocessError):
        return ()
    return tuple(sorted(set(re.findall(r"^([a-z][a-z0-9_]+)\s{2,}\S", out, flags=re.M))))


@contextlib.contextmanager
def _captured_stdout():
    """IPOPT explains a bad value on file descriptor 1: catch it (text in the yielded list)."""
    sys.stdout.flush()
    saved = os.dup(1)
    text = []
    with tempfile.TemporaryFile(mode="w+") as tmp:
        os.dup2(tmp.fileno(), 1)
        try:
            yield text
        finally:
            os.dup2(saved, 1)
            os.close(saved)
            tmp.seek(0)
            text.append(tmp.read())


def _try(name, value):
    """None if IPOPT accepts name=value, else (kind, detail): kind 'name', 'type' or 'value'."""
    # lazy: casadi (with numpy ~0.2 s), only to list IPOPT's options
    import casadi as ca
    x = ca.MX.sym("x")
    opts = {f"ipopt.{name}": value, "ipopt.sb": "yes", "print_time": False}
    if name != "print_level":
        opts["ipopt.print_level"] = 0
    with _captured_stdout() as said:
        try:
            ca.nlpsol("check", "ipopt", {"x": x, "f": x * x}, opts)
            err = None
        except RuntimeError as exc:
            err = str(exc)
    if err is None:
        return None
    if "No such IPOPT option" in err:
        return "name", ""
    if "type mismatch" in err or "is_" in err:
        return "type", ""
    lines = [ln.strip() for ln in "".join(said).splitlines() if ln.strip()]
    if "Valid Settings:" in lines:
        i = lines.index("Valid Settings:") + 1
        settings = [ln.split()[0] for ln in lines[i:] if not ln.startswith("Default")][:12]
        return "value", "one of " + ", ".join(settings)
    for ln in lines:
        m = re.fullmatch(r"(\S+) (<=?) \((.*)\) (<=?) (\S+)", ln)
        if m:
            return "value", f"{m[1]} {m[2]} value {m[4]} {m[5]}"
    return "value", ""


def validate(options: dict, source) -> dict:
    """options (name -> value, without the 'ipopt.' prefix) if IPOPT accepts each, else
    DataError naming source, solver.ipopt.<name> and what was expected. An integer given
    for a real-valued option is passed as a float."""
    out = {}
    for name, value in options.items():
        field = f"solver.ipopt.{name}"
        bad = _try(name, value)
        if bad is not None and bad[0] == "type" and isinstance(value, int):
            bad = _try(name, float(value))
            value = float(value) if bad is None else value
        if bad is None:
            out[name] = value
            continue
        kind, detail = bad
        if kind == "name":
            near = difflib.get_close_matches(name, option_names(), n=3, cutoff=0.6)
            hint = f" (nearest: {', '.join(near)})" if near else " (see IPOPT's options reference)"
            raise DataError(source, field, "an IPOPT option name" + hint, name)
        if kind == "type":
            raise DataError(source, field, "a value of the type IPOPT expects for this option "
                            "(a number, an integer or a string)", value)
        raise DataError(source, field, "a value IPOPT accepts" + (f" ({detail})" if detail else ""), value)
    return out
