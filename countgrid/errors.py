"""How every command ends when something goes wrong, whichever command it is: bad input (a config key, a
file or a folder) is one line naming it and what is allowed, exit 2; an interrupted run exit 130 (what
finished is kept); a disk or store fault exit 1; never a traceback. The Hydra commands get this from
countgrid.cli's `command`, the argparse ones (report, bench, inspect) from `guarded` and `Parser`.

Kept free of heavy imports: every command loads it before it knows whether it will train anything.
"""

from __future__ import annotations

import argparse
import functools
import sqlite3
import sys
from typing import NoReturn

BAD_INPUT = 2
FAULT = 1
INTERRUPTED = 130


class InputError(Exception):
    """Input a command cannot use (a missing folder, a file that is not what it should be); the message
    names it and says what would do."""


class Interrupted(Exception):
    """A run stopped by SIGINT or SIGTERM after recording what had finished."""


def fail(message: str, code: int) -> NoReturn:
    print(message, file=sys.stderr)
    sys.exit(code)


def input_message(error: InputError) -> str:
    """Bad input's one line: a config error (config.ConfigError) says so itself."""
    text = str(error)
    return text if text.startswith("config error") else f"error: {text}"


def fault_message(error: BaseException, kept: str = "") -> str:
    """A failing disk or store, e.g. one that filled up: every file is written whole or not at all."""
    return f"error: {error}; {kept}free the space or choose another place and rerun the same command"


class Parser(argparse.ArgumentParser):
    """argparse's parser whose usage errors are one line and exit 2 (argparse's own code), without the
    usage block: --help has it."""

    def error(self, message: str):
        fail(f"{self.prog}: error: {message} (see {self.prog} --help)", BAD_INPUT)


def guarded(main):
    """An argparse command's main(argv) with the exit codes of the module docstring."""
    @functools.wraps(main)
    def run(argv=None):
        try:
            return main(argv)
        except InputError as error:
            fail(input_message(error), BAD_INPUT)
        except (Interrupted, KeyboardInterrupt):
            fail("interrupted; what was written is whole, rerun the same command to finish", INTERRUPTED)
        except BrokenPipeError:  # e.g. `countgrid-report --help | head`: the reader left (Python docs)
            import os

            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            sys.exit(FAULT)
        except (OSError, sqlite3.Error) as error:
            fail(fault_message(error), FAULT)

    return run
