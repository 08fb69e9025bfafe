"""How long the commands take to start (`python -m countgrid.bench --startup`): `--help`, a config error and
the report's `--help`, each run in a fresh process from an empty folder, the fastest of a few runs kept
(as timeit does: a shared machine's neighbours only ever slow a run down), with the largest imports of
one more run under `python -X importtime`."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

from countgrid import paths

# (what a user types, the module and arguments run, the exit code it must end with)
COMMANDS = (
    ("countgrid --help", ["countgrid", "--help"], 0),
    ("countgrid condition=c99 (unknown option)", ["countgrid", "condition=c99"], 2),
    ("countgrid model.hidden=-5 (bad value)", ["countgrid", "model.hidden=-5"], 2),
    ("countgrid-tune --help", ["countgrid.tune", "--help"], 0),
    ("countgrid-robot --help", ["countgrid.robot", "--help"], 0),
    ("countgrid-report --help", ["countgrid.report", "--help"], 0),
    ("countgrid-report no/such/folder", ["countgrid.report", "no/such/folder"], 2),
)
# the libraries a start must not wait for (tests/test_cli.py's import-hygiene test checks these too)
HEAVY = ("torch", "scipy", "matplotlib", "pingouin", "pybullet", "pandas", "optuna")


def environment() -> dict:
    """This process's countgrid first on the path, whatever folder the command runs in."""
    root = str(paths.PACKAGE.parent)
    return {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p)}


def run(args: list[str], folder: str, code: int, importtime: bool = False) -> tuple[float, str]:
    """Wall seconds of `python -m <args>` and its stderr; an unexpected exit code is an error."""
    command = [sys.executable, *(["-X", "importtime"] if importtime else []), "-m", *args]
    started = time.perf_counter()
    proc = subprocess.run(command, cwd=folder, env=environment(), capture_output=True, text=True, check=False)
    seconds = time.perf_counter() - started
    if proc.returncode != code:
        raise RuntimeError(f"python -m {' '.join(args)} ended with exit {proc.returncode}, not {code}:\n"
                           f"{proc.stderr[-2000:]}")
    return seconds, proc.stderr


def largest_imports(stderr: str, count: int = 3) -> list[tuple[str, float]]:
    """The top-level imports (`python -X importtime` lines without indentation) taking the most time."""
    found = []
    for line in stderr.splitlines():
        if not line.startswith("import time:") or "|" not in line:
            continue
        _, cumulative, name = line[len("import time:"):].split("|")
        if cumulative.strip().isdigit() and not name.startswith("  "):
            found.append((name.strip(), int(cumulative) / 1e6))
    return sorted(found, key=lambda item: -item[1])[:count]


def heavy_imports(stderr: str) -> list[str]:
    """The heavy libraries (or any module of theirs) `python -X importtime` says were imported."""
    names = {line.split("|")[-1].strip().split(".")[0]
             for line in stderr.splitlines() if line.startswith("import time:")}
    return [h for h in HEAVY if h in names]


def measure(rounds: int) -> list[dict]:
    """Per command: the fastest of `rounds` runs, its largest imports and the heavy libraries it loaded."""
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for label, args, code in COMMANDS:
            best = min(run(args, folder, code)[0] for _ in range(rounds))
            _, stderr = run(args, folder, code, importtime=True)
            rows.append({"command": label, "seconds": best, "imports": largest_imports(stderr),
                         "heavy": heavy_imports(stderr)})
    return rows


def report(rounds: int = 3) -> None:
    print(f"start-up: wall seconds, the fastest of {rounds} runs each (python -m ..., in a fresh process)")
    for row in measure(rounds):
        imports = ", ".join(f"{name} {seconds:.2f}" for name, seconds in row["imports"])
        heavy = f"; loads {', '.join(row['heavy'])}" if row["heavy"] else ""
        print(f"  {row['command']:<42} {row['seconds']:5.2f} s   largest imports (s): {imports}{heavy}", flush=True)
