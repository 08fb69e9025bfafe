"""How every command ends when something goes wrong, whichever command it is: bad input (a config key, a
file or a folder) is one line naming it and what is allowed, exit 2; a run stopped by a signal (SIGINT,
SIGTERM, SIGHUP, SIGQUIT: a user or a scheduler) one line naming the signal and exit 128 + its number, as a
shell reports it (130 for Ctrl-C; what finished is kept); a disk or store fault, or a worker process that
died, exit 1; never a traceback. The Hydra commands get this from countgrid.command.cli's `command`, the argparse
ones (report, bench, inspect) from `guarded` and `Parser`.

Kept free of heavy imports: every command loads it before it knows whether it will train anything.
"""

from __future__ import annotations

import argparse
import functools
import re
import signal
import sqlite3
import sys
import threading
from contextlib import contextmanager
from typing import NoReturn

BAD_INPUT = 2
FAULT = 1
INTERRUPTED = 130


class InputError(Exception):
    """Input a command cannot use (a missing folder, a file that is not what it should be); the message
    names it and says what would do."""


# The signals that ask a command to stop: Ctrl-C, `kill` and a scheduler's (SLURM's SIGTERM at the time
# limit or on scancel), a closed terminal, Ctrl-\. Each ends the same clean way.
STOP_SIGNALS = tuple(s for s in (getattr(signal, n, None) for n in ("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT")) if s)


class Stopped(KeyboardInterrupt):
    """A stop signal, raised where the main thread was (a KeyboardInterrupt, so whatever cleans up after
    Ctrl-C, joblib's ending of its workers included, does so after each of them)."""

    def __init__(self, signum: int = signal.SIGINT):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)


class Interrupted(Exception):
    """A run stopped by a signal after recording what had finished; `code` is the command's exit code. A
    training's stop also says how many networks it had trained and stored, and where (`trained`, `where`), so
    that a command of many trainings (the fit) can count its own."""

    def __init__(self, message: str, code: int = INTERRUPTED, trained: int | None = None, where: str | None = None):
        super().__init__(message)
        self.code, self.trained, self.where = code, trained, where


def signal_of(stop: BaseException) -> tuple[str, int]:
    """The name and number of the signal behind a stop: Python's own KeyboardInterrupt is SIGINT's."""
    signum = getattr(stop, "signum", signal.SIGINT)
    return signal.Signals(signum).name, int(signum)


def interrupted(stop: BaseException, kept: str = "what was written is whole", **counted) -> Interrupted:
    """A stop as the command's one line: the signal, what is kept, how to go on (`counted`: Interrupted's
    `trained` and `where`)."""
    if isinstance(stop, Interrupted):
        return stop
    name, signum = signal_of(stop)
    return Interrupted(f"interrupted by {name}; {kept}; rerun the same command to resume", 128 + signum, **counted)


_state = {"depth": 0, "received": None}  # how many stop_on_signals are open; the signal that came, if one did


def received() -> Stopped | None:
    """The stop signal this command received, if one came: a worker that died with it (a signal to the
    whole process group) is part of the same stop."""
    return None if _state["received"] is None else Stopped(_state["received"])


def _raise_stop(signum, frame):
    # Once stopping, the same signal again (a scheduler's repeat, a second Ctrl-C, the group's copy of it)
    # must not break off the cleanup that the first one started: it is ignored from here on.
    if _state["received"] is None:
        _state["received"] = signum
        raise Stopped(signum)


# The signals the helper processes of joblib and multiprocessing (loky's resource tracker, a manager) do not
# survive: sent to the whole process group (a closed terminal, Ctrl-\), they would kill the tracker, which
# leaks shared memory and prints tracebacks when it is relaunched. Blocked in every thread and process the
# command starts, they reach only `_receiver`, and through it the main thread's handler.
GROUP_SIGNALS = tuple(s for s in (getattr(signal, n, None) for n in ("SIGHUP", "SIGQUIT")) if s)


def _receiver() -> None:
    """A thread started before GROUP_SIGNALS are blocked: the one thread they are delivered to (Python runs
    the handler in the main thread all the same, at its next instruction)."""
    if _state.get("receiver") is None:
        _state["receiver"] = threading.Thread(target=threading.Event().wait, name="countgrid-signals", daemon=True)
        _state["receiver"].start()


@contextmanager
def stop_on_signals():
    """Every stop signal ends the code inside as Ctrl-C does (a Stopped raised in the main thread), so a
    command records what finished and ends its workers whichever signal came. A signal already ignored
    stays ignored (`nohup`, a shell's background job); outside the main thread nothing can be installed."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    for s, handler in previous.items():
        if handler is not signal.SIG_IGN:
            signal.signal(s, _raise_stop)
    if not _state["depth"] and hasattr(signal, "pthread_sigmask"):
        _receiver()
        _state["mask"] = signal.pthread_sigmask(signal.SIG_BLOCK, GROUP_SIGNALS)
    _state["depth"] += 1
    try:
        yield
    finally:
        _state["depth"] -= 1
        if not _state["depth"]:
            _state["received"] = None
            if hasattr(signal, "pthread_sigmask"):
                signal.pthread_sigmask(signal.SIG_SETMASK, _state["mask"])
        for s, handler in previous.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)


class WorkerDied(Exception):
    """A worker process ended part-way (killed: by the out-of-memory killer, a user, a scheduler)."""


class StoreDamaged(Exception):
    """A damaged record in the results store, under store_on_damage=fail: the message names the store and
    the record (exit 1, a store fault)."""


def worker_died(error: BaseException) -> bool:
    """joblib's TerminatedWorkerError (loky's) or a process pool's BrokenProcessPool, told by its class
    names: this module imports neither library."""
    return any(c.__name__ in ("TerminatedWorkerError", "BrokenProcessPool") for c in type(error).__mro__)


def fail(message: str, code: int) -> NoReturn:
    print(message, file=sys.stderr)
    sys.exit(code)


def input_message(error: InputError) -> str:
    """Bad input's one line: a config error (config.ConfigError) says so itself."""
    text = str(error)
    return text if text.startswith("config error") else f"error: {text}"


def fault_message(error: BaseException, kept: str = "what was written is whole") -> str:
    """A failing disk or store, e.g. one that filled up, or a place that cannot be written: the file it
    is, and that every file is written whole or not at all (countgrid.files)."""
    from countgrid.files import write_problem

    cause = write_problem(error) if isinstance(error, OSError) else \
        f"{error} (the results store); free the space or choose another place"
    return f"error: {cause}; {kept}; rerun the same command"


class Parser(argparse.ArgumentParser):
    """argparse's parser whose usage errors are one line and exit 2 (argparse's own code), without the
    usage block: --help has it."""

    def error(self, message: str):
        fail(f"{self.prog}: error: {message} (see {self.prog} --help)", BAD_INPUT)


def worker_message(error: BaseException, kept: str = "what was written is whole") -> str:
    """A worker's death in one line, with the exit codes joblib's message gives (SIGKILL(-9): out of memory,
    or killed) and what is kept."""
    codes = re.search(r"exit codes of the workers are \{([^}]*)\}", str(error))
    how = f" (its exit: {codes.group(1)})" if codes else ""
    return f"a worker process died part-way{how}; {kept}; rerun the same command to resume"


def guarded(main):
    """An argparse command's main(argv) with the exit codes of the module docstring."""
    @functools.wraps(main)
    def run(argv=None):
        try:
            with stop_on_signals():
                return main(argv)
        except InputError as error:
            fail(input_message(error), BAD_INPUT)
        except (Interrupted, KeyboardInterrupt) as stop:
            stop = interrupted(stop)
            fail(str(stop), stop.code)
        except (WorkerDied, StoreDamaged) as error:
            fail(f"error: {error}", FAULT)
        except BrokenPipeError:  # e.g. `countgrid-report --help | head`: the reader left (Python docs)
            import os

            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            sys.exit(FAULT)
        except (OSError, sqlite3.Error) as error:
            fail(fault_message(error), FAULT)
        except Exception as error:
            if not worker_died(error):
                raise
            if (stop := received()) is not None:
                stop = interrupted(stop)
                fail(str(stop), stop.code)
            fail(f"error: {worker_message(error)}", FAULT)

    return run


class ConfigError(InputError, ValueError):
    """A config value countgrid cannot run with; the message names the key, the value and what is allowed."""

    def __init__(self, key: str, value, allowed: str):
        super().__init__(f"config error: {key} = {value!r} is not allowed; {allowed}")
        self.key = key
