"""Running a grid: each cell's repetitions split into populations, farmed out to joblib workers.

A task is one population (up to train.max_population repetitions of one cell). Workers run with one
torch thread each, since two single-thread processes beat one two-thread process on 2 cores for
these small matrices. Results come back as each task finishes, so progress is shown as it happens.
"""

from __future__ import annotations

import logging
import multiprocessing
import threading
from dataclasses import dataclass

import numpy as np
import torch
from joblib import Parallel, delayed
from tqdm import tqdm

from countgrid.data import GestureTable
from countgrid.grid import Cell
from countgrid.training import Job, evaluate, train_population

log = logging.getLogger(__name__)


@dataclass
class RepetitionResult:
    """What one finished repetition leaves: its row of results.csv and its loss curve."""

    row: dict
    losses: np.ndarray  # [sub_epochs, 2]


def split(repetitions: int, max_population: int) -> list[tuple[int, ...]]:
    """Repetitions 0..R-1 in consecutive populations of at most max_population, as even as possible."""
    parts = -(-repetitions // max_population)
    return [tuple(int(k) for k in chunk) for chunk in np.array_split(np.arange(repetitions), parts)]


def populations(repetitions: int, max_population: int, n_jobs: int, cells: int) -> list[tuple[int, ...]]:
    """How one cell's repetitions are split: populations of at most max_population, and enough of them
    that a grid of `cells` cells keeps all n_jobs workers busy."""
    parts = max(-(-repetitions // max_population), -(-n_jobs // cells))
    return split(repetitions, -(-repetitions // min(parts, repetitions)))


def run_job(cell: Cell, job: Job, table: GestureTable, test_sets: int, threshold: float,
            progress_queue=None) -> list[RepetitionResult]:
    """Train one population and score it on its test sets (runs inside a worker).

    progress_queue receives the number of network-sub-epochs done, chunk by chunk.
    """
    torch.set_num_threads(1)
    report = None
    if progress_queue is not None:
        def report(count):
            progress_queue.put(count * len(job.repetitions))
    trained = train_population(job, table, progress=report)
    scores = evaluate(trained.params, job, table, test_sets, "test", threshold)
    results = []
    for i, k in enumerate(job.repetitions):
        diverged = bool(trained.diverged_at[i] >= 0)
        final = trained.losses[-1, i]
        row = {
            "study": cell.study, "cell": cell.name, "condition": cell.condition,
            "gesture_pad": cell.gesture_pad, "loop": cell.arch.loop,
            "hidden": cell.arch.hidden, "lr": cell.lr, "sub_epochs": job.sub_epochs,
            "repetition": k, "seed": job.seed,
            "counting": np.nan, "gestures": np.nan,
            "diverged": diverged,
            "diverged_at": int(trained.diverged_at[i]) if diverged else np.nan,
            "final_loss": float(final.sum()),
            "final_loss_numbers": float(final[0]), "final_loss_gestures": float(final[1]),
        }
        for measure in ("counting", "gestures"):
            if measure in scores and not diverged:
                row[measure] = float(scores[measure][i])
                for n, v in enumerate(scores[f"{measure}_by_n"][i], start=1):
                    row[f"{measure}_n{n}"] = float(v)
        results.append(RepetitionResult(row, trained.losses[:, i].astype(np.float32)))
    return results


def run_grid(cfg, cells: list[Cell], table: GestureTable) -> list[RepetitionResult]:
    """Train and score every repetition of every cell; returns the results in grid order."""
    tasks = [(cell, cell.job(cfg, reps)) for cell in cells
             for reps in populations(int(cfg.repetitions), int(cfg.train.max_population), int(cfg.n_jobs),
                                     len(cells))]
    log.info("training %d cells x %d repetitions as %d populations on %d workers",
             len(cells), cfg.repetitions, len(tasks), cfg.n_jobs)
    results: list[RepetitionResult] = []
    total = sum(len(job.repetitions) * job.sub_epochs for _, job in tasks)
    # Workers report sub-epochs through a manager queue so the bar moves during long populations,
    # not only when one finishes.
    with multiprocessing.Manager() as manager, tqdm(
        total=total, desc="training", unit="net-sub-epoch", unit_scale=True, dynamic_ncols=True
    ) as bar:
        queue = manager.Queue()
        listener = threading.Thread(target=_follow, args=(queue, bar), daemon=True)
        listener.start()
        parallel = Parallel(n_jobs=int(cfg.n_jobs), return_as="generator_unordered")
        calls = (delayed(run_job)(cell, job, table, int(cfg.test_sets), float(cfg.scoring.word_threshold), queue)
                 for cell, job in tasks)
        for finished in parallel(calls):
            results.extend(finished)
            rows = [r.row for r in finished]
            log.info("%s: repetitions %d-%d finished", rows[0]["cell"], rows[0]["repetition"],
                     rows[-1]["repetition"])
        queue.put(None)
        listener.join()
    order = {cell.name: i for i, cell in enumerate(cells)}
    return sorted(results, key=lambda r: (order[r.row["cell"]], r.row["repetition"]))


def _follow(queue, bar) -> None:
    while (count := queue.get()) is not None:
        bar.update(count)
