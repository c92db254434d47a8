"""`python -m codesign.cli ...`: the `codesign` command."""
import sys

from codesign.cli import main

if __name__ == "__main__":
    sys.exit(main())
