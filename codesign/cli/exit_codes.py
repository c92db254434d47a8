"""The exit codes of `codesign` (docs/reliability.md), in a module of their own so that the
command modules and cli/__init__.py (which maps errors and signals to them) both import
them without importing each other."""

EXIT_OK = 0
EXIT_BUG = 1             # an internal error: a bug to report (rerun with --debug)
EXIT_INPUT = 2           # a user mistake: bad option, problem or data file, unwritable output
EXIT_NOT_CONVERGED = 3   # solve: no start converged (the result says why)
EXIT_SYSTEM = 4          # the system refused: out of memory, disk full, no permission
EXIT_SIGINT = 130        # interrupted by SIGINT (Ctrl-C)
EXIT_SIGTERM = 143       # stopped by SIGTERM
