"""The `codesign` command line."""
from __future__ import annotations

import argparse
import errno
import gc
import os
import sys

from codesign import __version__
from codesign.cli.exit_codes import EXIT_BUG, EXIT_INPUT, EXIT_SIGINT, EXIT_SYSTEM
from codesign.cli.options import _urdf_arm
from codesign.errors import CodesignError
from codesign.infra import interrupt


def build_parser():
    # One module per command, each registering its subcommand; the modules are light (their
    # run functions import the model), so importing them all here keeps start-up fast.
    # here: each command imports codesign.cli.options, i.e. this package (a cycle at import time)
    from codesign.cli import (actuator, arms, calibrate, codegen, evaluate, fit_actuator, init, pareto, report, solve,
                              sweep, urdf_placement)
    ap = argparse.ArgumentParser(prog="codesign", description=__doc__)
    ap.add_argument("--version", action="version", version=f"codesign {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    for command in (actuator, evaluate, codegen, init, solve, pareto, sweep, fit_actuator, urdf_placement, arms,
                    report, calibrate):         # the order of `codesign --help`
        command.add_parser(sub)
    return ap


def _add_debug(ap):
    ap.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                    help="show the Python traceback of an error (also CODESIGN_DEBUG=1)")
    for action in ap._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sp in action.choices.values():
                sp.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                                help="show the Python traceback of an error (also CODESIGN_DEBUG=1)")


def _os_error(exc: OSError) -> tuple[str, int]:
    where = f"{exc.filename}: " if exc.filename else ""
    what = exc.strerror or str(exc)
    code = EXIT_SYSTEM if exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.ENOMEM, errno.EIO) else EXIT_INPUT
    if exc.errno == errno.ENOSPC:
        what += " (the disk is full: free space or choose another --out or CODESIGN_CACHE)"
    return f"{where}{what}", code


def main(argv=None):
    """Run the command of argv (default: sys.argv, the process's own command line); the exit code."""
    code = _main(argv)
    if argv is None:
        # The process ends with this command: its objects need no final garbage collection, which
        # took ~50 ms of a warm evaluate's exit (atexit handlers and stream flushes still run).
        gc.freeze()
    return code


def _main(argv):
    with interrupt.handling():
        try:
            ap = build_parser()         # imports the model: a signal during it is handled too
            _add_debug(ap)
        except KeyboardInterrupt as exc:
            print(f"codesign: {exc or 'interrupted by SIGINT'}", file=sys.stderr)
            return exc.exit_code if isinstance(exc, interrupt.Interrupted) else EXIT_SIGINT
        args = ap.parse_args(argv)
        debug = getattr(args, "debug", False) or os.environ.get("CODESIGN_DEBUG", "") not in ("", "0")
        try:
            _urdf_arm(args)
            return args.func(args)
        except KeyboardInterrupt as exc:
            code = exc.exit_code if isinstance(exc, interrupt.Interrupted) else EXIT_SIGINT
            print(f"codesign: {exc or 'interrupted by SIGINT'}; nothing was written that claims a result "
                  f"(earlier results are as they were)", file=sys.stderr)
            if debug:
                raise
            return code
        except Exception as exc:
            if debug:
                raise
            signum = interrupt.received()
            if signum is None:
                return _error_exit(exc)
            # A signal came first: whatever failed after it (a C library that turned the signal
            # into an error of its own, a worker stopped mid-write) is that interruption, not a bug
            why = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
            print(f"codesign: {interrupt.Interrupted(signum)} (then {why}); nothing was written that claims "
                  f"a result (earlier results are as they were)", file=sys.stderr)
            return interrupt.Interrupted(signum).exit_code


def _error_exit(exc: Exception) -> int:
    """Print the one-line message of a command's error; its exit code (docs/reliability.md)."""
    if isinstance(exc, CodesignError):
        print(f"codesign: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    if isinstance(exc, MemoryError):
        print("codesign: error: out of memory (use a smaller --samples or fewer --workers)", file=sys.stderr)
        return EXIT_SYSTEM
    if isinstance(exc, OSError):
        msg, code = _os_error(exc)
        print(f"codesign: error: {msg}", file=sys.stderr)
        return code
    print(f"codesign: internal error: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''} "
          f"(a bug: rerun with --debug or CODESIGN_DEBUG=1 and report the traceback)", file=sys.stderr)
    return EXIT_BUG
