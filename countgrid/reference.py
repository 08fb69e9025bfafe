"""`python -m countgrid.reference [--check]`: the command's name only; the page is
countgrid.command.reference's (its exit code: 1 with --check when the page is stale)."""

import sys

from countgrid.command.reference import main

if __name__ == "__main__":
    sys.exit(main())
