"""`python -m countgrid.bench --fit STORE`: how fast a scoring-only search runs over a stored Study 1.

The work: `python -m countgrid.fit fit=scoring` with `--fit-trials` trials of the seeded TPE (the grid
sampler off) over Study 1's networks already in STORE, fitted on Table I's counting values and judged on
its gesture values (so that Study 1 alone is run). The baseline, timed in the
same command: what a user would run for each trial without the fit, `python -m countgrid +study=1` with a
changed scoring rule, scoring Study 1's stored networks again. Each runs on a copy of the store of its own
(a score, once made, is stored: the second would only read it), as a fresh process, as a user types it.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from countgrid.config import CONF_DIR
from countgrid.errors import InputError


def table_i_split() -> list[str]:
    """fit.fit_on and fit.held_out: Table I's counting values against its gesture values."""
    from omegaconf import OmegaConf

    cells = OmegaConf.load(Path(CONF_DIR) / "study" / "1.yaml").study.cells
    fit, held = ([repr(f"stay {name} {m}") for name, cell in cells.items() if cell.paper.get(m)]
                 for m in ("counting", "gestures"))
    return [f"fit.fit_on=[{','.join(fit)}]", f"fit.held_out=[{','.join(held)}]"]


def _timed(args: list[str], cwd: Path) -> float:
    started = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", *args], cwd=cwd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise InputError(f"`python -m {' '.join(args)}` failed (exit {proc.returncode}): "
                         f"{(proc.stderr.strip().splitlines() or [''])[-1]}")
    return time.perf_counter() - started


def report(store: Path, trials: int) -> None:
    if not store.is_file():
        raise InputError(f"--fit {store}: no such SQLite store; give the store Study 1 was trained into "
                         "(python -m countgrid +study=1)")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name in ("baseline", "fit"):
            shutil.copyfile(store, tmp / f"{name}.sqlite")
        baseline = _timed(["countgrid", "+study=1", "scoring.gesture_window=all", f"store={tmp / 'baseline.sqlite'}",
                           f"hydra.run.dir={tmp / 'baseline'}"], tmp)
        print(f"baseline: python -m countgrid +study=1 scoring.gesture_window=all (Study 1 rescored): {baseline:.1f} s",
              flush=True)
        fit = _timed(["countgrid.fit", "fit=scoring", "fit.grid_limit=0", f"fit.trials={trials}", *table_i_split(),
                      f"store={tmp / 'fit.sqlite'}", f"fit.storage={tmp / 'fit.journal'}",
                      f"hydra.run.dir={tmp / 'fit'}"], tmp)
    print(f"fit: {trials} scoring-only trials over the stored Study 1: {fit:.1f} s, {fit / trials:.2f} s a trial")
    print(f"ratio (baseline per trial / fit per trial): {baseline / (fit / trials):.1f}")
