"""Running a grid: each cell's repetitions split into populations, farmed out to joblib workers.

A task is one population (up to train.max_population repetitions of one cell). Workers run with one
torch thread each, since two single-thread processes beat one two-thread process on 2 cores for
these small matrices. Results come back as each task finishes, so progress is shown as it happens.
"""

from __future__ import annotations

import dataclasses
import logging
import multiprocessing
import signal
import threading
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
import torch
from joblib import Parallel, delayed
from tqdm import tqdm
from tqdm.contrib.logging import logging_redirect_tqdm

from countgrid import scoring
from countgrid.data import GestureTable
from countgrid.errors import Interrupted
from countgrid.grid import Cell, Settings
from countgrid.stages import transplant
from countgrid.store import Store, record_key
from countgrid.training import Job, evaluate, initial_weights, train_population

log = logging.getLogger(__name__)


@dataclass
class RepetitionResult:
    """What one finished repetition leaves: its row of results.csv and its loss curve."""

    row: dict
    losses: np.ndarray  # [sub_epochs, 2]
    weights: dict = field(default_factory=dict)  # the trained network (stored for stages, which later cells build on)


def split(repetitions: int, max_population: int) -> list[tuple[int, ...]]:
    """Repetitions 0..R-1 in consecutive populations of at most max_population, as even as possible."""
    parts = -(-repetitions // max_population)
    return [tuple(int(k) for k in chunk) for chunk in np.array_split(np.arange(repetitions), parts)]


def populations(repetitions: int, max_population: int, n_jobs: int, cells: int) -> list[tuple[int, ...]]:
    """How one cell's repetitions are split: populations of at most max_population, and enough of them
    that a grid of `cells` cells keeps all n_jobs workers busy."""
    parts = max(-(-repetitions // max_population), -(-n_jobs // cells))
    return split(repetitions, -(-repetitions // min(parts, repetitions)))


def describe(cell: Cell, job: Job, k: int) -> dict:
    """The identifying columns of a repetition's row (refreshed when a stored record is reused)."""
    return {
        "study": cell.study, "cell": cell.name, "condition": cell.condition,
        "gesture_pad": cell.gesture_pad, "loop": cell.arch.loop, **cell.labels,
        "hidden": cell.arch.hidden, "lr": cell.lr, "tau": cell.arch.tau, "substeps": job.layout.substeps,
        "sub_epochs": job.sub_epochs,
        "repetition": k, "seed": job.seed,
    }


def repetition_key(cell: Cell, job: Job, k: int, test_sets: int, rules: scoring.Rules, table: GestureTable,
                   init: str = "glorot") -> str:
    """Everything that determines repetition k's numbers (not how the population was split). The spec
    reading's keys are those of the results stored before readings existed (same arithmetic), so those
    stay in use; another gesture window is part of the key. So is the compiled core's own fold of an
    output-fed gesture loop (new arithmetic for those cells only, which the other cells' records outlive;
    "core_fma" since its multiply-adds are explicit, which changed their rounding; "core_fma_start" since
    the core reads the loop's input at t = 0 right: before, it read a column-major table's prototype row
    as if contiguous, so those records are of another, wrong, start)."""
    extra = {} if rules.gesture_window == "n_plus_1" else {"gesture_window": rules.gesture_window}
    if job.engine == "compiled" and job.arch.loop and job.arch.loop_feed == "output":
        extra["loop_fold"] = "core_fma_start"
    return record_key(
        cell=cell.name, arch=job.arch, layout=job.layout, optimiser=job.optimiser, sub_epochs=job.sub_epochs,
        seed=job.seed, dtype=job.dtype, engine=job.engine, repetition=k, test_sets=test_sets,
        threshold=rules.word_threshold, gestures=table.checksum, init=init, **extra,
    )


def run_job(cell: Cell, job: Job, table: GestureTable, test_sets: int, rules: scoring.Rules,
            progress_queue=None, weights=None) -> list[RepetitionResult]:
    """Train one population and score it on its test sets (runs inside a worker).

    progress_queue receives the number of network-sub-epochs done, chunk by chunk; weights are the
    repetitions' initial weights when they are not the job's own Glorot draw (e.g. a transplant).
    """
    torch.set_num_threads(1)
    report = None
    if progress_queue is not None:
        def report(count):
            progress_queue.put(count * len(job.repetitions))
    trained = train_population(job, table, weights=weights, progress=report)
    scores = evaluate(trained.params, job, table, test_sets, "test", rules)
    results = []
    for i, k in enumerate(job.repetitions):
        diverged = bool(trained.diverged_at[i] >= 0)
        final = trained.losses[-1, i]
        row = {
            **describe(cell, job, k),
            "counting": np.nan, "gestures": np.nan,
            "diverged": diverged,
            "diverged_at": int(trained.diverged_at[i]) if diverged else np.nan,
            "final_loss": float(final.sum()),
            "final_loss_numbers": float(final[0]), "final_loss_gestures": float(final[1]),
        }
        if "errors" in scores and not diverged:
            row["responses"] = int(scores["responses"])
            for kind, count in zip(scoring.ERRORS, scores["errors"][i]):
                if kind != scoring.SWAPPED or job.layout.words is not None:  # one-hot words are all alike
                    row[f"errors_{kind}"] = int(count)
        if "confusions" in scores and not diverged:
            for (due, said), count in np.ndenumerate(scores["confusions"][i]):
                row[scoring.confusion_column(due + 1, said)] = int(count)
        if "synchrony" in scores and not diverged:
            row["synchrony"] = float(scores["synchrony"][i])
        for measure in ("counting", "gestures"):
            if measure in scores and not diverged:
                row[measure] = float(scores[measure][i])
                for n, v in enumerate(scores[f"{measure}_by_n"][i], start=1):
                    row[f"{measure}_n{n}"] = float(v)
        weights_k = {name: p[i].numpy() for name, p in trained.params.items()}
        results.append(RepetitionResult(row, trained.losses[:, i].astype(np.float32), weights_k))
    return results


@contextmanager
def stop_on_signals():
    """Turn SIGTERM into the same clean stop as Ctrl-C (SIGINT) while a grid runs."""
    def handler(signum, frame):
        raise KeyboardInterrupt(signal.Signals(signum).name)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@dataclass
class Population:
    """A population to train: a cell, the job, and, for a cell built on pre-trained stages, each
    repetition's initial weights and what they were made from (part of the repetitions' keys)."""

    cell: Cell
    job: Job
    weights: list | None = None
    inits: tuple[str, ...] | None = None
    keep_weights: bool = False  # store the trained networks (stages: later cells start from them)

    def init(self, i: int) -> str:
        return "glorot" if self.inits is None else self.inits[i]

    def subset(self, indices: list[int]) -> Population:
        def pick(seq):
            return None if seq is None else [seq[i] for i in indices]

        job = dataclasses.replace(self.job, repetitions=tuple(self.job.repetitions[i] for i in indices))
        inits = pick(self.inits)
        return Population(self.cell, job, pick(self.weights), None if inits is None else tuple(inits),
                          self.keep_weights)


def plan(settings: Settings, cells: list[Cell], keep_weights: bool = False) -> list[Population]:
    """The populations of a grid of cells trained from their own Glorot draws."""
    return [Population(cell, cell.job(settings, reps), keep_weights=keep_weights) for cell in cells
            for reps in populations(settings.repetitions, settings.max_population, settings.n_jobs, len(cells))]


def run_populations(settings: Settings, units: list[Population], table: GestureTable, store: Store | None,
              label: str = "training") -> list[RepetitionResult]:
    """Train every unit's repetitions not already in the store, storing each population as it finishes.

    Returns the results of all units' repetitions, stored or new, in the units' order.
    """
    keys = {(u.cell.name, k): repetition_key(u.cell, u.job, k, settings.test_sets, settings.rules, table, u.init(i))
            for u in units for i, k in enumerate(u.job.repetitions)}
    found = store.finished(list(keys.values())) if store is not None else {}
    done: dict[str, RepetitionResult] = {}
    pending = []
    for u in units:
        missing = []
        for i, k in enumerate(u.job.repetitions):
            key = keys[(u.cell.name, k)]
            hit = found.get(key)
            if hit is not None and (hit[2] is not None or not u.keep_weights):
                row, losses, weights = hit
                done[key] = RepetitionResult({**row, **describe(u.cell, u.job, k)}, losses, weights or {})
            else:
                missing.append(i)
        if missing:
            pending.append(u.subset(missing))
    if store is not None:
        log.info("%s: %d repetitions reused from %s, %d to train", label, len(done), store.path,
                 sum(len(u.job.repetitions) for u in pending))
    if pending:
        pending = balanced(pending, settings.n_jobs)
        try:
            with stop_on_signals():
                _train(settings, pending, table, store, keys, done, label)
        except KeyboardInterrupt as stop:
            stored = f"; {len(done)} finished repetitions are in {store.path}" if store is not None else ""
            raise Interrupted(f"interrupted ({stop or 'SIGINT'}){stored}; rerun the same command to resume") \
                from None
    return [done[keys[(u.cell.name, k)]] for u in units for k in u.job.repetitions]


def cost(unit: Population) -> float:
    """Rough work of a population: repetitions x sub-epochs x network steps x the recurrent, input and output
    products (a recitation stage's sub-epoch has 2 sequences, not 22)."""
    a, layout = unit.job.arch, unit.job.layout
    outputs = sum(a.output_size(b) for b in a.outputs)
    steps = layout.sequences * layout.steps * layout.substeps
    return len(unit.job.repetitions) * unit.job.sub_epochs * steps * a.hidden * (a.hidden + a.input_size + outputs)


def makespan(units: list[Population], n_jobs: int) -> float:
    """When the last worker finishes, by `cost`, with the populations handed out largest first (as _train does)."""
    loads = [0.0] * n_jobs
    for unit in sorted(units, key=cost, reverse=True):
        loads[loads.index(min(loads))] += cost(unit)
    return max(loads)


def balanced(units: list[Population], n_jobs: int) -> list[Population]:
    """The populations, halved while that shortens the makespan by more than 1 %: beside a long population a
    short one (Study 2's Stage 1B and 1A) or an odd one out (five cells on two workers) would leave a worker
    idle to the end. A repetition trains the same in any population, so this changes no number."""
    while True:
        now, best = makespan(units, n_jobs), None
        for i, unit in enumerate(units):
            n = len(unit.job.repetitions)
            if n < 2:
                continue
            halves = [unit.subset(list(range((n + 1) // 2))), unit.subset(list(range((n + 1) // 2, n)))]
            trial = units[:i] + halves + units[i + 1:]
            if (span := makespan(trial, n_jobs)) < 0.99 * now and (best is None or span < best[0]):
                best = (span, trial)
        if best is None:
            return units
        units = best[1]


def _train(settings: Settings, pending: list[Population], table, store, keys, done, label) -> None:
    # Largest first, so that the last population to finish is a small one and no worker idles long.
    pending = sorted(pending, key=cost, reverse=True)
    log.info("%s: %d populations on %d workers", label, len(pending), settings.n_jobs)
    keep = {u.cell.name for u in pending if u.keep_weights}
    total = sum(len(u.job.repetitions) * u.job.sub_epochs for u in pending)
    # The bar only where a terminal shows it (disable=None: not into a SLURM log file), and log lines
    # written through it so they do not break it.
    with multiprocessing.Manager() as manager, logging_redirect_tqdm(), tqdm(
        total=total, desc=label, unit="net-sub-epoch", unit_scale=True, dynamic_ncols=True, disable=None
    ) as bar:
        # Workers report sub-epochs through a manager queue so the bar moves during long
        # populations, not only when one finishes.
        queue = manager.Queue()
        listener = threading.Thread(target=_follow, args=(queue, bar), daemon=True)
        listener.start()
        parallel = Parallel(n_jobs=settings.n_jobs, return_as="generator_unordered")
        calls = (delayed(run_job)(u.cell, u.job, table, settings.test_sets, settings.rules, queue, u.weights)
                 for u in pending)
        for finished in parallel(calls):
            records = [(keys[(r.row["cell"], r.row["repetition"])], r) for r in finished]
            if store is not None:
                store.add([(key, r.row, r.losses, r.weights if r.row["cell"] in keep else None)
                           for key, r in records])
            done.update(records)
            log.info("%s: repetitions %s finished", finished[0].row["cell"],
                     [r.row["repetition"] for r in finished])
        queue.put(None)
        listener.join()


def run_study(settings: Settings, cells: list[Cell], table: GestureTable,
              store: Store | None) -> list[RepetitionResult]:
    """Train a grid: its pre-training stages first (once each, whichever cells use them), then its cells,
    repetition k of a cell starting from repetition k's stage networks."""
    stages = [c for c in cells if c.is_stage]
    stage_results = run_populations(settings, plan(settings, stages, keep_weights=True), table, store, "stages") \
        if stages else []
    networks = {(r.row["cell"], r.row["repetition"]): r.weights for r in stage_results}
    stage_jobs = {c.name: (c, c.job(settings, ())) for c in stages}
    units = []
    for unit in plan(settings, [c for c in cells if not c.is_stage], keep_weights=settings.keep_weights):
        cell = unit.cell
        if cell.pretrained:
            weights, inits = [], []
            for k, init in zip(unit.job.repetitions, initial_weights(unit.job)):
                weights.append(transplant(cell.arch, init, [(seg, networks[(name, k)])
                                                            for seg, name in zip(cell.pretrained, cell.stage_cells)]))
                # Repetition k's record is keyed by the stage repetitions it was built from.
                inits.append(record_key(transplanted=[
                    repetition_key(*stage_jobs[name], k, settings.test_sets, settings.rules, table)
                    for name in cell.stage_cells]))
            unit = Population(cell, unit.job, weights, tuple(inits), settings.keep_weights)
        units.append(unit)
    return stage_results + run_populations(settings, units, table, store, "training")


def _follow(queue, bar) -> None:
    while (count := queue.get()) is not None:
        bar.update(count)
