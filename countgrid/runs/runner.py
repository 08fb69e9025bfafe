"""Running a grid: each cell's repetitions split into populations, farmed out to workers (joblib's on this
machine, or a dask cluster's: countgrid.runs.parallel); every network and score goes to the store as it is
made, by this process alone, and a run finds there what it can.

A repetition's network is trained at most once per store (countgrid.runs.keys: a network key says what trains
it): a run trains the networks the store lacks, scores again the stored ones whose score under this
run's scoring settings is missing, and reuses the rest as they are. Within a run, two cells trained alike
share one network. Concurrent jobs on one SQLite store claim the networks they train, and a job that
needs a network another is training waits for it.
How the repetitions are split into populations is countgrid.runs.planning's arithmetic; what a phase
found in the store, claimed, took, trained and wrote back is kept by its ledger (countgrid.runs.ledger).

A task is one population (up to train.max_population repetitions of one cell). Workers run with one
torch thread each, since two single-thread processes beat one two-thread process on 2 cores for
these small matrices. Results come back as each task finishes, so progress is shown as it happens.
Locally the stages train before the cells built on them; on dask every population is submitted at once,
a Stage 2 population with the futures of its own stages' populations, which dask waits for.
"""

from __future__ import annotations

import dataclasses
import logging
import socket
import warnings
from collections import Counter
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
import torch

from countgrid.errors import WorkerDied, interrupted, received, stop_on_signals, worker_died, worker_message
from countgrid.model import scoring
from countgrid.model.data import GestureTable
from countgrid.model.network import Architecture, stack_population
from countgrid.model.stages import Segment, transplant
from countgrid.runs import keys
from countgrid.runs.grid import Cell, Settings
from countgrid.runs.ledger import Ledger, Tally
from countgrid.runs.parallel import ClusterError, Local, Task
from countgrid.runs.planning import Population, balanced, cost, plan
from countgrid.runs.training import DTYPES, Job, evaluate, initial_weights, train_population
from countgrid.store import FolderStore, Network, Store

log = logging.getLogger(__name__)
# A run that stops (a signal, a full disk) drops the populations in flight on purpose, what finished being
# stored: joblib's warning that it cancelled them would be a second line after the command's one.
warnings.filterwarnings("ignore", r"\d+ tasks which were still being processed by the workers have been cancelled",
                        UserWarning)


@dataclass
class RepetitionResult:
    """What one repetition leaves: its row of results.csv, its loss curve and its trained network."""

    row: dict
    losses: np.ndarray  # [sub_epochs, 2]
    weights: dict = field(default_factory=dict)
    origin: str = "trained"  # where its network came from: trained here, or a stored cell's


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


@dataclass
class Starts:
    """A Stage 2 population's initial weights, made where it trains: its own Glorot draw with its stages'
    networks copied in (stages.transplant). Per repetition, each stage's segment and network: the
    network's weights, or (on dask) the result of the stage population that trains it and the repetition,
    which dask hands over once that population is done (dask looks for futures in lists and tuples, so a
    task is given `parts` as an argument of its own)."""

    arch: Architecture
    parts: list[list[tuple[Segment, object]]]

    def weights(self, job: Job) -> list[dict]:
        return [transplant(self.arch, init, [(seg, _stage_weights(source)) for seg, source in parts])
                for init, parts in zip(initial_weights(job), self.parts)]


def _stage_weights(source) -> dict:
    if isinstance(source, dict):
        return source
    finished, k = source  # a stage population's (repetition, network, scores)
    return next(network.weights for j, network, _ in finished if j == k)


def train_and_score(job: Job, table: GestureTable, test_sets: int, rules: scoring.Rules, origin: dict,
                    arch: Architecture | None = None, parts: list | None = None,
                    progress_queue=None) -> list[tuple[int, Network, dict]]:
    """Train one population and score it on its test sets (runs inside a worker): (repetition, network,
    scores) each. progress_queue receives the number of network-sub-epochs done, chunk by chunk; arch and
    parts (a Starts) make the repetitions' initial weights when they are not the job's own Glorot draw (a
    transplant); origin (what trained them: cell, study, seed, sub-epochs, reading) gets the host and each
    network its repetition."""
    torch.set_num_threads(1)
    origin = {**origin, "host": socket.gethostname()}
    weights = None if parts is None else Starts(arch, parts).weights(job)
    report = None
    if progress_queue is not None:
        def report(count):
            try:
                progress_queue.put(count * len(job.repetitions))
            except (OSError, EOFError):  # the progress bar's process is gone (killed): the training goes on
                pass
    trained = train_population(job, table, weights=weights, progress=report)
    networks = [Network({name: p[i].numpy() for name, p in trained.params.items()},
                        trained.losses[:, i].astype(np.float32), int(trained.diverged_at[i]),
                        {**origin, "repetition": k}) for i, k in enumerate(job.repetitions)]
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


class _Run:
    """One phase of a run (the stages, or the cells): what is trained and scored, its networks' bookkeeping
    kept by its ledger (countgrid.runs.ledger). `start` trains (or, on dask, submits) what the store lacks;
    `finish`, once the backend has drained, scores again what needs it and gives the phase's results."""

    def __init__(self, settings: Settings, units: list[Population], table: GestureTable,
                 store: Store | FolderStore | None, tally: Tally, label: str, backend, starts=None):
        self.settings, self.units, self.table, self.label = settings, units, table, label
        self.backend = backend
        self.starts = starts  # unit -> the repetitions' initial weights (a transplant's Starts), or None
        self.ledger = Ledger(settings, units, store, tally, label)
        self.task_of: dict[str, str] = {}  # network key -> the key of the task that trains it

    def start(self) -> None:
        ledger = self.ledger
        missing = ledger.look()
        while missing:
            ours, theirs = ledger.claim(missing)
            if ours:
                self._train(set(ours))
            if theirs:
                ledger.wait(theirs)
            missing = [nk for nk in missing if nk not in ledger.networks and nk not in self.task_of]

    def finish(self) -> list[RepetitionResult]:
        self._rescore()
        return [self._result(u, k) for u in self.units for k in u.job.repetitions]

    def source(self, cell: str, k: int):
        """Repetition k of a cell of this phase, for a population that starts from it: its weights, or the
        backend's future of the task training it with k."""
        nk = self.ledger.nkey[(cell, k)]
        if nk in self.ledger.networks:
            return self.ledger.networks[nk].weights
        return self.backend.future(self.task_of[nk]), k

    def _result(self, u: Population, k: int) -> RepetitionResult:
        ledger = self.ledger
        nk = ledger.nkey[(u.cell.name, k)]
        network = ledger.networks[nk]
        row = row_of(u.cell, u.job, k, network, ledger.scores[ledger.skey[nk]])
        return RepetitionResult(row, network.losses, network.weights, ledger.origin(u.cell.name, nk))

    def _pending(self, ours: set[str]) -> list[Population]:
        """The populations that train the claimed networks, each network once (in its first cell)."""
        pending, nkey, first = [], self.ledger.nkey, self.ledger.first
        for u in self.units:
            indices = [i for i, k in enumerate(u.job.repetitions)
                       if (nk := nkey[(u.cell.name, k)]) in ours and first[nk] == u.cell.name]
            if indices:
                pending.append(u.subset(indices))
        return pending

    def _train(self, ours: set[str]) -> None:
        pending = balanced(self._pending(ours), self.settings.n_jobs)
        # Largest first, so that the last population to finish is a small one and no worker idles long.
        pending = sorted(pending, key=cost, reverse=True)
        log.info("%s: %d populations on %d workers", self.label, len(pending), self.settings.n_jobs)
        s, tasks, nkey, skey = self.settings, [], self.ledger.nkey, self.ledger.skey
        for u in pending:
            nks = [nkey[(u.cell.name, k)] for k in u.job.repetitions]
            # the task is named by what it computes: the same work has the same key on any client
            key = "population-" + keys.digest([nks, [skey[nk] for nk in nks]])
            self.task_of.update(dict.fromkeys(nks, key))
            starts = self.starts(u) if self.starts is not None else None
            # what the store's records say trained them (their repetition is added per network), never their key
            trained_by = {"cell": u.cell.name, "study": u.cell.study, "seed": u.job.seed,
                          "sub_epochs": u.job.sub_epochs, **dict(s.origin)}
            transplanted = (None, None) if starts is None else (starts.arch, starts.parts)
            tasks.append(Task(key, train_and_score, (u.job, self.table, s.test_sets, s.rules,
                                                     trained_by, *transplanted),
                              len(u.job.repetitions) * u.job.sub_epochs))
        self.backend.submit(tasks, lambda i, finished: self.ledger.record(pending[i].cell.name, finished),
                            self.label)

    def _rescore(self) -> None:
        """Score the networks that have no score under this run's scoring settings (found in the store, or
        trained by another job), a population at a time."""
        done, ledger = 0, self.ledger
        for u in self.units:
            todo = [k for k in u.job.repetitions if ledger.skey[ledger.nkey[(u.cell.name, k)]] not in ledger.scores]
            if not todo:
                continue
            job = dataclasses.replace(u.job, repetitions=tuple(todo))
            nks = [ledger.nkey[(u.cell.name, k)] for k in todo]
            columns = score(job, [ledger.networks[nk] for nk in nks], self.table, self.settings.test_sets,
                            self.settings.rules)
            records = [(ledger.skey[nk], nk, c) for nk, c in zip(nks, columns)]
            ledger.rescored(records)
            done += len(records)
        if done:
            log.info("%s: %d stored networks scored again (new scoring settings)", self.label, done)


def run_study(settings: Settings, cells: list[Cell], table: GestureTable, store: Store | FolderStore | None,
              backend=None) -> tuple[list[RepetitionResult], Tally]:
    """Train (or find) and score a grid: its pre-training stages (once each, whichever cells use them) and
    its cells, repetition k of a cell starting from repetition k's stage networks. The backend
    (countgrid.runs.parallel) is joblib's workers unless given: there the stages finish first; on dask
    (backend.overlaps) both phases are submitted at once and drained together."""
    backend = backend or Local(settings.n_jobs)
    tally = Tally()
    stage_cells = [c for c in cells if c.is_stage]
    stages = _Run(settings, plan(settings, stage_cells), table, store, tally, "stages", backend)

    def starts(unit: Population) -> Starts | None:
        cell = unit.cell
        if not cell.pretrained:
            return None
        pairs = list(zip(cell.pretrained, cell.stages))
        return Starts(cell.arch, [[(seg, stages.source(stage.name, k)) for seg, stage in pairs]
                                  for k in unit.job.repetitions])

    units = plan(settings, [c for c in cells if not c.is_stage])
    training = _Run(settings, units, table, store, tally, "training", backend, starts)
    phases = ([stages] if stage_cells else []) + [training]
    results = []
    with _stopping(phases, store):
        if backend.overlaps:
            for phase in phases:
                phase.start()
            backend.drain()
            results = [r for phase in phases for r in phase.finish()]
        else:
            for phase in phases:
                phase.start()
                results += phase.finish()
    log.info("networks: %d trained, %d reused from the store (%d of them scored again), %d shared between cells",
             tally.trained, tally.reused, tally.rescored, tally.shared)
    return results, tally


@contextmanager
def _stopping(phases: list[_Run], store: Store | FolderStore | None):
    """A stop (a signal: errors.stop_on_signals), a worker that died or a lost cluster as one line saying
    what is kept: every network stored before it."""
    def kept() -> str:
        if store is None:
            return "nothing is kept (store=null)"
        return f"{counted()['trained']} networks this run trained are in {store.path}"

    def counted() -> dict:
        if store is None:
            return {}
        return {"trained": sum(len(phase.ledger.trained) for phase in phases), "where": str(store.path)}

    try:
        with stop_on_signals():
            yield
    except KeyboardInterrupt as stop:
        raise interrupted(stop, kept(), **counted()) from None
    except ClusterError as error:
        raise ClusterError(f"{error}; {kept()}; rerun the same command to resume") from None
    except Exception as error:  # joblib's TerminatedWorkerError: the populations it was training are lost
        if not worker_died(error):
            raise
        if (stop := received()) is not None:  # the signal that stopped this run reached its workers first
            raise interrupted(stop, kept(), **counted()) from None
        raise WorkerDied(worker_message(error, kept())) from None


def origins(results: list[RepetitionResult]) -> dict[str, str]:
    """Per cell, where its networks came from, e.g. "15 trained", "15 from c3, study 1 of the store"."""
    per_cell: dict[str, Counter] = {}
    for r in results:
        per_cell.setdefault(r.row["cell"], Counter())[r.origin] += 1
    return {cell: ", ".join(f"{n} {'trained' if o == 'trained' else 'from ' + o}" for o, n in counts.items())
            for cell, counts in per_cell.items()}
