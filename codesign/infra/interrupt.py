"""SIGINT and SIGTERM as one exception, `Interrupted`, that unwinds every `finally`.

Python turns SIGINT into KeyboardInterrupt but leaves SIGTERM to kill the process without
cleanup. `handle_signals()` (installed by the CLI) raises `Interrupted` for both, and
records that a signal came: IPOPT swallows an exception raised inside one of its callbacks
and reports a failed start instead, so the multistart asks `check()` after every start and
stops there rather than carry on with the next.
"""
from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading

EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}       # 128 + signal number, the shell's convention

_received: list[int] = []


class Interrupted(KeyboardInterrupt):
    """The run was stopped by SIGINT or SIGTERM (a KeyboardInterrupt, so code that stops on
    Ctrl-C stops on this too). `signum` is the signal; `exit_code` the conventional code."""

    def __init__(self, signum=signal.SIGINT):
        self.signum = int(signum)
        super().__init__(f"interrupted by {signal.Signals(self.signum).name}")

    @property
    def exit_code(self) -> int:
        return EXIT_CODES.get(self.signum, 128 + self.signum)


def _handler(signum, frame):
    _received.append(signum)
    raise Interrupted(signum)


def handle_signals():
    """Raise Interrupted on SIGINT and SIGTERM (main thread only; a no-op elsewhere)."""
    if threading.current_thread() is not threading.main_thread():
        return
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, _handler)


@contextlib.contextmanager
def handling():
    """Within the block, SIGINT and SIGTERM raise Interrupted and are recorded (main thread
    only); the previous handlers are restored after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    handle_signals()
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)


@contextlib.contextmanager
def ends_worker():
    """handling() for the task of a worker process (a report's lane): once
    the block has unwound on Interrupted (its finally blocks have stopped the workers it started), the
    process ends with the signal's exit code, instead of waiting in its pool for another task while
    the process that stops it waits for it to end."""
    try:
        with handling():
            yield
    except Interrupted as exc:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(exc.exit_code)


def received() -> int | None:
    """The first signal received since the last reset, or None."""
    return _received[0] if _received else None


def check():
    """Raise Interrupted if a signal came (also one that a C library swallowed)."""
    if _received:
        raise Interrupted(_received[0])


def reset():
    _received.clear()
