"""What produced a run, for run.json and the report's header: the command, countgrid's version and git
commit, the engine (and, for the compiled one, how its core was built), the machine, the times, and the
version of every dependency. Each part is read where it is decided, so it states what the run used."""

from __future__ import annotations

import platform
import re
import shlex
import socket
import subprocess
import sys
from datetime import datetime, timezone
from pathlib import Path

from countgrid import paths

PACKAGE = "countgrid"


def now() -> str:
    """The current time, ISO 8601 in UTC to the second."""
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


# The arguments as typed, before countgrid.command.cli quotes `+study=1` for Hydra's grammar (set by the cli).
TYPED: list[str] | None = None


def command() -> str:
    """The command line as typed (`python -m countgrid +study=1 ...`), quoted so a shell can run it again;
    called from inside another program (a test, a notebook setting sys.argv), the arguments it was given."""
    typed = getattr(sys, "orig_argv", None) or []
    arguments = TYPED if TYPED is not None else sys.argv[1:]
    if typed and typed[len(typed) - len(arguments):] == arguments:
        return shlex.join(typed)
    return shlex.join([Path(sys.argv[0]).name, *arguments])


def versions() -> dict[str, str]:
    """Python's version and that of countgrid and every dependency it declares (its install's metadata)."""
    # here, not at the top: every command imports this module as it starts, --help too
    from importlib.metadata import PackageNotFoundError, requires, version

    out = {"python": platform.python_version()}
    try:
        out[PACKAGE] = checkout_version(paths.PACKAGE.parent) or version(PACKAGE)
        declared = requires(PACKAGE) or []
    except PackageNotFoundError:  # run from a checkout that was never installed
        out[PACKAGE] = "not installed"
        declared = []
    for requirement in declared:
        if "extra ==" in requirement:
            continue  # the test tools, not what a run uses
        name = re.match(r"[A-Za-z0-9._-]+", requirement).group(0)
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


def _git(folder: Path, *args: str) -> str | None:
    try:
        run = subprocess.run(["git", "-C", str(folder), *args], capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.SubprocessError):
        return None
    return run.stdout.strip() if run.returncode == 0 else None


def checkout_version(top: Path) -> str | None:
    """The version in a source checkout's pyproject.toml (an editable install's metadata keeps the version
    it was installed at), None where the code is not a checkout of countgrid (an installed wheel)."""
    import tomllib

    try:
        project = tomllib.loads((top / "pyproject.toml").read_text())["project"]
    except (OSError, KeyError, tomllib.TOMLDecodeError):
        return None
    return project.get("version") if project.get("name") == PACKAGE else None


def source() -> dict:
    """countgrid's version and, where it runs from a git checkout, the commit and whether tracked files
    differ from it (untracked files, such as a run's outputs, do not count)."""
    folder = paths.PACKAGE
    out = {"version": versions().get(PACKAGE), "path": str(folder), "git_commit": None, "git_dirty": None}
    top = _git(folder, "rev-parse", "--show-toplevel")
    if top is not None and (Path(top) / "countgrid" / "__init__.py").exists():
        out["git_commit"] = _git(folder, "rev-parse", "HEAD")
        status = _git(folder, "status", "--porcelain", "--untracked-files=no")
        out["git_dirty"] = None if status is None else bool(status)
    return out


def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo), else what the platform module knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> dict:
    return {"host": socket.gethostname(), "cpu": cpu_model(), "system": platform.platform()}


def engine(train) -> dict:
    """The engine that trained the run (train.engine, train.dtype) and, for the compiled one, how its core
    was built: the compiler, its flags, the vector width (floats per vector) and instruction sets."""
    out = {"name": str(train.engine), "dtype": str(train.dtype)}
    if out["name"] == "compiled":
        from countgrid.engines.compiled import build_info

        out["core"] = build_info()
    return out


def collect(train, started: str, overrides: list[str]) -> dict:
    """run.json's provenance fields (the run's end time is when this is called). `overrides` are the job's
    own (Hydra's task overrides): in a multirun the command line is the sweep's, these are the job's."""
    return {"command": command(), "overrides": list(overrides), "countgrid": source(), "engine": engine(train),
            "machine": machine(), "started": started, "finished": now(), "versions": versions()}


def summary(info: dict) -> str:
    """One line of the report: the provenance fields of a run.json (runs recorded before them: what there is)."""
    parts = []
    if info.get("command"):
        parts.append(f"command `{info['command']}`")
    src = info.get("countgrid")
    if src:
        commit = src.get("git_commit")
        where = (f"git {commit[:12]}{' with uncommitted changes' if src.get('git_dirty') else ''}" if commit
                 else "not a git checkout")
        parts.append(f"countgrid {src.get('version')} ({where})")
    eng = info.get("engine")
    if eng:
        core = eng.get("core")
        built = (f"; core built by {core['compiler']} {' '.join(core['flags'])}, {core['lanes']} float32 lanes, "
                 f"{core['isa'] or 'no SIMD extensions'}" if core else "")
        parts.append(f"engine {eng['name']} ({eng['dtype']}{built})")
    box = info.get("machine")
    if box:
        parts.append(f"on {box['host']} ({box['cpu']})")
    if info.get("started"):
        parts.append(f"{info['started']} to {info.get('finished')}")
    return ", ".join(parts)


def versions_line(recorded) -> str:
    """The versions of a run.json: a mapping, or (runs recorded before it was one) the string it was."""
    if isinstance(recorded, dict):
        return ", ".join(f"{name} {v}" for name, v in recorded.items())
    return str(recorded)
