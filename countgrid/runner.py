"""Running a grid: each cell's repetitions split into populations, farmed out to joblib workers; every
network and score goes to the store as it is made, and a run finds there what it can.

A repetition's network is trained at most once per store (countgrid.keys: a network key says what trains
it): a run trains the networks the store lacks, scores again the stored ones whose score under this
run's scoring settings is missing, and reuses the rest as they are. Within a run, two cells trained alike
share one network. Concurrent jobs on one SQLite store claim the networks they train, and a job that
needs a network another is training waits for it.

A task is one population (up to train.max_population repetitions of one cell). Workers run with one
torch thread each, since two single-thread processes beat one two-thread process on 2 cores for
these small matrices. Results come back as each task finishes, so progress is shown as it happens.
"""

from __future__ import annotations

import dataclasses
import logging
import multiprocessing
import socket
import threading
import time
import warnings
from collections import Counter
from dataclasses import dataclass, field

import numpy as np
import torch
from joblib import Parallel, delayed
from tqdm import tqdm
from tqdm.contrib.logging import logging_redirect_tqdm

from countgrid import keys, scoring
from countgrid.data import GestureTable
from countgrid.errors import WorkerDied, interrupted, received, stop_on_signals, worker_died, worker_message
from countgrid.grid import Cell, Settings
from countgrid.model import stack_population
from countgrid.stages import transplant
from countgrid.store import FolderStore, Network, Store
from countgrid.training import DTYPES, Job, evaluate, initial_weights, train_population

log = logging.getLogger(__name__)
# A run that stops (a signal, a full disk) drops the populations in flight on purpose, what finished being
# stored: joblib's warning that it cancelled them would be a second line after the command's one.
warnings.filterwarnings("ignore", r"\d+ tasks which were still being processed by the workers have been cancelled",
                        UserWarning)
# How often a job waiting for networks that another job is training looks for them (seconds).
POLL_SECONDS = 2.0


@dataclass
class RepetitionResult:
    """What one repetition leaves: its row of results.csv, its loss curve and its trained network."""

    row: dict
    losses: np.ndarray  # [sub_epochs, 2]
    weights: dict = field(default_factory=dict)
    origin: str = "trained"  # where its network came from: trained here, or a stored cell's


@dataclass
class Tally:
    """How a run came by its networks, for the log, run.json and the report."""

    trained: int = 0  # networks trained by this run
    reused: int = 0  # networks found in the store (scored again or not)
    rescored: int = 0  # of those, scored again (a scoring setting the store had not seen)
    shared: int = 0  # repetitions that share a network with another cell of this run

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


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
    """The identifying columns of a repetition's row."""
    return {
        "study": cell.study, "cell": cell.name, "condition": cell.condition,
        "gesture_pad": cell.gesture_pad, "loop": cell.arch.loop, **cell.labels,
        "hidden": cell.arch.hidden, "lr": cell.lr, "tau": cell.arch.tau, "substeps": job.layout.substeps,
        "sub_epochs": job.sub_epochs,
        "repetition": k, "seed": job.seed,
    }


def score_columns(scores: dict, i: int, job: Job) -> dict:
    """Network i's scores (evaluate's output) as results.csv columns."""
    row = {}
    if "errors" in scores:
        row["responses"] = int(scores["responses"])
        for kind, count in zip(scoring.ERRORS, scores["errors"][i]):
            if kind != scoring.SWAPPED or job.layout.words is not None:  # one-hot words are all alike
                row[f"errors_{kind}"] = int(count)
    if "confusions" in scores:
        for (due, said), count in np.ndenumerate(scores["confusions"][i]):
            row[scoring.confusion_column(due + 1, said)] = int(count)
    if "synchrony" in scores:
        row["synchrony"] = float(scores["synchrony"][i])
    for measure in ("counting", "gestures"):
        if measure in scores:
            row[measure] = float(scores[measure][i])
            for n, v in enumerate(scores[f"{measure}_by_n"][i], start=1):
                row[f"{measure}_n{n}"] = float(v)
    return row


def score(job: Job, networks: list[Network], table: GestureTable, test_sets: int, rules: scoring.Rules,
          params: dict | None = None) -> list[dict]:
    """Each network's score columns on its own test sets; a diverged network has none."""
    if params is None:
        params = stack_population([n.weights for n in networks], DTYPES[job.dtype])
    scores = evaluate(params, job, table, test_sets, "test", rules)
    return [{} if n.diverged_at >= 0 else score_columns(scores, i, job) for i, n in enumerate(networks)]


def train_and_score(job: Job, table: GestureTable, test_sets: int, rules: scoring.Rules, origin: dict,
                    progress_queue=None, weights=None) -> list[tuple[int, Network, dict]]:
    """Train one population and score it on its test sets (runs inside a worker): (repetition, network,
    scores) each. progress_queue receives the number of network-sub-epochs done, chunk by chunk; weights
    are the repetitions' initial weights when they are not the job's own Glorot draw (a transplant)."""
    torch.set_num_threads(1)
    report = None
    if progress_queue is not None:
        def report(count):
            try:
                progress_queue.put(count * len(job.repetitions))
            except (OSError, EOFError):  # the progress bar's process is gone (killed): the training goes on
                pass
    trained = train_population(job, table, weights=weights, progress=report)
    networks = [Network({name: p[i].numpy() for name, p in trained.params.items()},
                        trained.losses[:, i].astype(np.float32), int(trained.diverged_at[i]), origin)
                for i in range(len(job.repetitions))]
    scores = score(job, networks, table, test_sets, rules, trained.params)
    return list(zip(job.repetitions, networks, scores))


def row_of(cell: Cell, job: Job, k: int, network: Network, scores: dict) -> dict:
    """Repetition k's row of results.csv: the cell's description, its training, its scores."""
    diverged = network.diverged_at >= 0
    final = network.losses[-1].astype(float)
    return {
        **describe(cell, job, k),
        "counting": np.nan, "gestures": np.nan,
        "diverged": diverged,
        "diverged_at": network.diverged_at if diverged else np.nan,
        "final_loss": float(final.sum()),
        "final_loss_numbers": float(final[0]), "final_loss_gestures": float(final[1]),
        **scores,
    }


@dataclass
class Population:
    """A population to train: a cell, the job, and, for a cell built on pre-trained stages, each
    repetition's initial weights."""

    cell: Cell
    job: Job
    weights: list | None = None

    def subset(self, indices: list[int]) -> Population:
        job = dataclasses.replace(self.job, repetitions=tuple(self.job.repetitions[i] for i in indices))
        return Population(self.cell, job, None if self.weights is None else [self.weights[i] for i in indices])


def plan(settings: Settings, cells: list[Cell]) -> list[Population]:
    """The populations of a grid of cells."""
    return [Population(cell, cell.job(settings, reps)) for cell in cells
            for reps in populations(settings.repetitions, settings.max_population, settings.n_jobs, len(cells))]


def origin_text(origin: dict) -> str:
    study = f", study {origin['study']}" if origin.get("study") else ""
    return f"{origin.get('cell', '?')}{study} of the store"


class _Run:
    """One phase of a run (the stages, or the cells): what the store has, what is trained and scored."""

    def __init__(self, settings: Settings, units: list[Population], table: GestureTable,
                 store: Store | FolderStore | None, tally: Tally, label: str, starts=None):
        self.settings, self.units, self.table, self.store, self.tally, self.label = \
            settings, units, table, store, tally, label
        self.starts = starts  # unit -> the repetitions' initial weights (a transplant), or None
        self.nkey = {(u.cell.name, k): keys.network_key(u.job, k) for u in units for k in u.job.repetitions}
        self.skey = {nk: keys.score_key(nk, settings.test_sets, settings.rules) for nk in self.nkey.values()}
        self.networks: dict[str, Network] = {}
        self.scores: dict[str, dict] = {}
        self.trained: set[str] = set()
        self.first: dict[str, str] = {}  # network key -> the cell of this run that trains it
        for (cell, _), nk in self.nkey.items():
            self.first.setdefault(nk, cell)

    def run(self) -> list[RepetitionResult]:
        unique = list(dict.fromkeys(self.nkey.values()))
        self.tally.shared += len(self.nkey) - len(unique)
        if self.store is not None:
            self.networks = self.store.networks(unique)
            self.scores = self.store.scores([self.skey[nk] for nk in unique])
            self.tally.reused += len(self.networks)
        missing = [nk for nk in unique if nk not in self.networks]
        if self.store is not None:
            log.info("%s: %d networks in %s, %d to train", self.label, len(self.networks), self.store.path,
                     len(missing))
        try:
            with stop_on_signals():
                while missing:
                    ours, theirs = self.store.claim(missing) if self.store is not None else (missing, [])
                    if stored := [nk for nk in missing if nk not in ours and nk not in theirs]:
                        self._take(stored)  # another job stored them after this one looked
                    if ours:
                        self._train(set(ours))
                    if theirs:
                        self._wait(theirs)
                    missing = [nk for nk in missing if nk not in self.networks]
                self._rescore()
        except KeyboardInterrupt as stop:
            raise interrupted(stop, self._kept()) from None
        except Exception as error:  # joblib's TerminatedWorkerError: the populations it was training are lost
            if not worker_died(error):
                raise
            if (stop := received()) is not None:  # the signal that stopped this run reached its workers first
                raise interrupted(stop, self._kept()) from None
            raise WorkerDied(worker_message(error, self._kept())) from None
        return [self._result(u, k) for u in self.units for k in u.job.repetitions]

    def _kept(self) -> str:
        if self.store is None:
            return "nothing is kept (store=null)"
        return f"{len(self.trained)} networks this run trained are in {self.store.path}"

    def _result(self, u: Population, k: int) -> RepetitionResult:
        nk = self.nkey[(u.cell.name, k)]
        network = self.networks[nk]
        if nk not in self.trained:
            origin = origin_text(network.origin)
        elif self.first[nk] == u.cell.name:
            origin = "trained"
        else:
            origin = f"{self.first[nk]} of this run"
        row = row_of(u.cell, u.job, k, network, self.scores[self.skey[nk]])
        return RepetitionResult(row, network.losses, network.weights, origin)

    def _pending(self, ours: set[str]) -> list[Population]:
        """The populations that train the claimed networks, each network once (in its first cell)."""
        pending = []
        for u in self.units:
            indices = [i for i, k in enumerate(u.job.repetitions)
                       if (nk := self.nkey[(u.cell.name, k)]) in ours and self.first[nk] == u.cell.name]
            if indices:
                sub = u.subset(indices)
                if self.starts is not None:
                    sub = dataclasses.replace(sub, weights=self.starts(sub))
                pending.append(sub)
        return pending

    def _train(self, ours: set[str]) -> None:
        pending = balanced(self._pending(ours), self.settings.n_jobs)
        # Largest first, so that the last population to finish is a small one and no worker idles long.
        pending = sorted(pending, key=cost, reverse=True)
        log.info("%s: %d populations on %d workers", self.label, len(pending), self.settings.n_jobs)
        total = sum(len(u.job.repetitions) * u.job.sub_epochs for u in pending)
        s = self.settings
        # The bar only where a terminal shows it (disable=None: not into a SLURM log file), and log lines
        # written through it so they do not break it.
        with multiprocessing.Manager() as manager, logging_redirect_tqdm(), tqdm(
            total=total, desc=self.label, unit="net-sub-epoch", unit_scale=True, dynamic_ncols=True, disable=None
        ) as bar:
            # Workers report sub-epochs through a manager queue so the bar moves during long
            # populations, not only when one finishes.
            queue = manager.Queue()
            listener = threading.Thread(target=_follow, args=(queue, bar), daemon=True)
            listener.start()
            parallel = Parallel(n_jobs=s.n_jobs, return_as="generator_unordered")
            calls = (delayed(_task)(i, u.job, self.table, s.test_sets, s.rules,
                                    {"cell": u.cell.name, "study": u.cell.study, "host": socket.gethostname()},
                                    queue, u.weights)
                     for i, u in enumerate(pending))
            for i, finished in parallel(calls):
                u = pending[i]
                networks, scores = [], []
                for k, network, columns in finished:
                    nk = self.nkey[(u.cell.name, k)]
                    networks.append((nk, network))
                    scores.append((self.skey[nk], nk, columns))
                    self.networks[nk], self.scores[self.skey[nk]] = network, columns
                    self.trained.add(nk)
                if self.store is not None:
                    self.store.add(networks, scores)
                self.tally.trained += len(finished)
                log.info("%s: repetitions %s trained", u.cell.name, [k for k, _, _ in finished])
            queue.put(None)
            listener.join()

    def _take(self, keys: list[str]) -> list[str]:
        """Take what the store has of `keys`, another job's networks with their scores; the keys it has not."""
        found = self.store.networks(keys)
        self.networks.update(found)
        self.scores.update(self.store.scores([self.skey[nk] for nk in found]))
        self.tally.reused += len(found)
        return [nk for nk in keys if nk not in found]

    def _wait(self, theirs: list[str]) -> None:
        """Wait until another job has stored the networks it claimed (or has stopped: then they are claimed
        again by the loop in `run`)."""
        log.info("%s: waiting for %d networks that another job is training", self.label, len(theirs))
        while True:
            theirs = self._take(theirs)
            if not theirs:
                return
            if self.store.claim(theirs)[0]:  # its job stopped before storing them: `run` trains them
                return
            time.sleep(POLL_SECONDS)

    def _rescore(self) -> None:
        """Score the networks that have no score under this run's scoring settings (found in the store, or
        trained by another job), a population at a time."""
        done = 0
        for u in self.units:
            todo = [k for k in u.job.repetitions if self.skey[self.nkey[(u.cell.name, k)]] not in self.scores]
            if not todo:
                continue
            job = dataclasses.replace(u.job, repetitions=tuple(todo))
            nks = [self.nkey[(u.cell.name, k)] for k in todo]
            columns = score(job, [self.networks[nk] for nk in nks], self.table, self.settings.test_sets,
                            self.settings.rules)
            records = [(self.skey[nk], nk, c) for nk, c in zip(nks, columns)]
            for key, _, c in records:
                self.scores[key] = c
            if self.store is not None:
                self.store.add([], records)
            self.tally.rescored += len(records)
            done += len(records)
        if done:
            log.info("%s: %d stored networks scored again (new scoring settings)", self.label, done)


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


def run_study(settings: Settings, cells: list[Cell], table: GestureTable,
              store: Store | FolderStore | None) -> tuple[list[RepetitionResult], Tally]:
    """Train (or find) and score a grid: its pre-training stages first (once each, whichever cells use
    them), then its cells, repetition k of a cell starting from repetition k's stage networks."""
    tally = Tally()
    stages = [c for c in cells if c.is_stage]
    stage_results = _Run(settings, plan(settings, stages), table, store, tally, "stages").run() if stages else []
    networks = {(r.row["cell"], r.row["repetition"]): r.weights for r in stage_results}

    def starts(unit: Population) -> list | None:
        cell = unit.cell
        if not cell.pretrained:
            return None
        return [transplant(cell.arch, init, [(seg, networks[(stage.name, k)])
                                             for seg, stage in zip(cell.pretrained, cell.stages)])
                for k, init in zip(unit.job.repetitions, initial_weights(unit.job))]

    units = plan(settings, [c for c in cells if not c.is_stage])
    results = stage_results + _Run(settings, units, table, store, tally, "training", starts).run()
    log.info("networks: %d trained, %d reused from the store (%d of them scored again), %d shared between cells",
             tally.trained, tally.reused, tally.rescored, tally.shared)
    return results, tally


def origins(results: list[RepetitionResult]) -> dict[str, str]:
    """Per cell, where its networks came from, e.g. "15 trained", "15 from c3, study 1 of the store"."""
    per_cell: dict[str, Counter] = {}
    for r in results:
        per_cell.setdefault(r.row["cell"], Counter())[r.origin] += 1
    return {cell: ", ".join(f"{n} {'trained' if o == 'trained' else 'from ' + o}" for o, n in counts.items())
            for cell, counts in per_cell.items()}


def _task(index: int, *args) -> tuple[int, list]:
    return index, train_and_score(*args)


def _follow(queue, bar) -> None:
    try:
        while (count := queue.get()) is not None:
            bar.update(count)
    except (EOFError, OSError):  # the manager ended with a stopped run (a signal to the process group)
        pass
