"""`python -m countgrid.tune +study=1 [tune.cells=[c1,c2]] [tune.rule=shared]`: Optuna search of the
learning rate and hidden size, per cell of a study (or one shared choice, the paper's rule).

Optuna is used directly (the Hydra Optuna sweeper pins optuna < 3 and cannot prune). A trial trains
its repetitions as one population and is scored on the validation stream, never the test sets;
intermediate validation scores are reported so the pruner can stop poor trials early. Studies live
in one storage (a JournalStorage file by default, any Optuna storage URL otherwise), so rerunning
the command adds trials to the same studies, and several worker processes, on one machine or on a
cluster, can share them. Under parallel=dask the command's process asks the study for a trial whenever a
dask worker is free and tells it the result (Optuna's ask-and-tell), the trials' intermediate scores and
the pruner going through the same storage. The best values are written to sweeps/hparams/ (config.sweeps_dir), where a
study run picks them up with `hparams=tuned` (per cell) or `hparams=tuned_shared` (shared).
"""

from __future__ import annotations

import dataclasses
import logging
import os
import socket
import time
from pathlib import Path
from typing import TYPE_CHECKING
from uuid import uuid4

from omegaconf import DictConfig, OmegaConf

from countgrid.config import ConfigError, gesture_table, prepare_engine, validate
from countgrid.errors import WorkerDied, interrupted, received, worker_died, worker_message
from countgrid.files import folder_problem
from countgrid.tune.results import output_folder
from countgrid.tune.storage import journal_file, location, opened, with_studies

# numpy, optuna, pandas and torch are imported by the functions that use them: `countgrid-tune --help` and
# a config error end before any of them would be needed
if TYPE_CHECKING:
    from optuna.trial import FrozenTrial

    from countgrid.runs.grid import Cell, Settings

log = logging.getLogger("countgrid.tune")


class Stop(Exception):
    """Raised from the training callback when the pruner stops a trial."""


def validation_score(cell: Cell, settings: Settings, table, lr: float, hidden: int, sp: dict, trial=None) -> float:
    """Mean validation score (percent; the mean of counting and gestures where both exist) of a trial's
    repetitions, reporting intermediate scores to the trial for pruning."""
    import numpy as np

    from countgrid.runs.training import evaluate, train_population

    arch = dataclasses.replace(cell.arch, hidden=hidden)
    trial_cell = dataclasses.replace(cell, arch=arch, lr=lr)
    job = trial_cell.job(settings, tuple(range(int(sp["repetitions"]))))
    job = dataclasses.replace(job, sub_epochs=int(sp.get("sub_epochs") or job.sub_epochs))
    sets, every = int(sp["validation_sets"]), int(sp["report_every"])

    def score(params) -> float:
        s = evaluate(params, job, table, sets, "validation", settings.rules)
        values = [np.nanmean(s[m]) for m in ("counting", "gestures") if m in s]
        return float(np.mean(values)) if values and np.isfinite(values).all() else 0.0

    def on_chunk(done: int, params) -> None:
        if trial is not None and done % every == 0 and done < job.sub_epochs:
            trial.report(score(params), done)
            if trial.should_prune():
                raise Stop

    trained = train_population(job, table, on_chunk=on_chunk)
    return score(trained.params)


def _suggest(trial, sp: dict, tune_hidden: bool) -> tuple[float, int | None]:
    lr = trial.suggest_float("lr", float(sp["lr"]["low"]), float(sp["lr"]["high"]), log=bool(sp["lr"].get("log")))
    hidden = None
    if tune_hidden:
        h = sp["hidden"]
        hidden = trial.suggest_int("hidden", int(h["low"]), int(h["high"]), step=int(h.get("step", 1)))
    return lr, hidden


def objective(cells: list[Cell], settings: Settings, table, sp: dict):
    """Per-cell study: one cell; shared study: the mean over cells of one (lr, hidden)."""
    import numpy as np
    import optuna

    tune_hidden = all(not c.pretrained for c in cells)

    def run(trial) -> float:
        lr, hidden = _suggest(trial, sp, tune_hidden)
        scores = []
        for cell in cells:
            h = hidden if hidden is not None else cell.arch.hidden
            try:
                scores.append(validation_score(cell, settings, table, lr, h, sp, trial if len(cells) == 1 else None))
            except Stop:
                raise optuna.TrialPruned() from None
            trial.set_user_attr(f"score_{cell.name}", scores[-1])
        return float(np.mean(scores))

    return run


def _component(spec: dict, module):
    spec = dict(spec)
    return getattr(module, spec.pop("name"))(**spec)


def _fail_running(storage, names: list[str], run: str) -> int:
    """Mark failed the trials this run left running (its workers were ended with it), so that the storage
    says what became of every trial; returns how many."""
    import optuna

    failed = 0
    for name in names:
        for trial in optuna.load_study(study_name=name, storage=storage).get_trials(
                deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
            if trial.user_attrs.get("run") == run:
                storage.set_trial_state_values(trial._trial_id, optuna.trial.TrialState.FAIL)
                failed += 1
    return failed


def _load(name: str, storage: str, sp: dict, worker: int):
    """The shared study, with the search's pruner and a sampler seeded per worker and per number of trials
    already in the study: identically seeded workers (or reruns) would otherwise propose the same points."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = opened(storage)
    sampler = dict(sp["sampler"])
    existing = len(optuna.load_study(study_name=name, storage=storage).trials)
    if sampler.get("seed") is not None:
        sampler["seed"] = int(sampler["seed"]) + 1000 * existing + worker
    study = optuna.load_study(study_name=name, storage=storage, sampler=_component(sampler, optuna.samplers))
    study.pruner = _component(sp["pruner"], optuna.pruners)
    return study


def _progress(name: str, trial) -> None:  # one line per trial: a search takes hours
    value = "" if trial.value is None else f" {trial.value:.2f}"
    print(f"{name}: trial {trial.number} {trial.state.name.lower()}{value} {trial.params}", flush=True)


def _ask(study, run: str, space: dict | None = None):
    """A new trial of `study`, marked as this run's (for _fail_running) in the record that creates it:
    set after Study.ask, the mark missed the trials a stop caught in between, which then stayed running."""
    import optuna

    template = optuna.trial.create_trial(state=optuna.trial.TrialState.RUNNING, user_attrs={"run": run})
    storage = study._storage  # Study.ask has no way to pass a template trial
    trial = optuna.trial.Trial(study, storage.create_new_trial(study._study_id, template_trial=template))
    for name, distribution in (space or {}).items():
        trial._suggest(name, distribution)  # what Study.ask(fixed_distributions) does
    return trial


def _told(study, trial, run) -> FrozenTrial:
    """Run one trial and tell the study how it ended, as Study.optimize would: pruned, failed (the error
    goes on up) or complete."""
    import optuna

    try:
        value = run(trial)
    except optuna.TrialPruned:
        return study.tell(trial, state=optuna.trial.TrialState.PRUNED)
    except Exception:
        study.tell(trial, state=optuna.trial.TrialState.FAIL)
        raise
    return study.tell(trial, value)


def _worker(name: str, cells, settings: Settings, table, sp: dict, trials: int, storage: str, worker: int,
            run: str = "") -> None:
    """One search worker (parallel=local): load the shared study and add `trials` trials to it."""
    import torch

    torch.set_num_threads(1)
    study = _load(name, storage, sp, worker)
    search = objective(cells, settings, table, sp)
    for _ in range(trials):
        _progress(name, _told(study, _ask(study, run), search))


def _space(sp: dict, tune_hidden: bool) -> dict:
    """The distributions _suggest draws from, for a trial asked for on the client (parallel=dask)."""
    from optuna.distributions import FloatDistribution, IntDistribution

    space = {"lr": FloatDistribution(float(sp["lr"]["low"]), float(sp["lr"]["high"]), log=bool(sp["lr"].get("log")))}
    if tune_hidden:
        h = sp["hidden"]
        space["hidden"] = IntDistribution(int(h["low"]), int(h["high"]), step=int(h.get("step", 1)))
    return space


def _trial(name: str, trial_id: int, cells, settings: Settings, table, sp: dict, storage: str) -> tuple:
    """One trial asked for on the client, run on a dask worker: its parameters are the trial's already
    (a suggestion of a set parameter returns it), its intermediate scores and the pruner's word go through
    the storage. ("complete", value) or ("pruned", None)."""
    import optuna
    import torch

    torch.set_num_threads(1)
    study = _load(name, storage, sp, 0)
    try:
        return "complete", objective(cells, settings, table, sp)(optuna.trial.Trial(study, trial_id))
    except optuna.TrialPruned:
        return "pruned", None


def ask_and_tell(client, name: str, cells, settings: Settings, table, sp: dict, trials: int, storage: str,
                 workers: int, run: str) -> None:
    """parallel=dask: this process asks the study for a trial whenever a worker is free and tells it the
    result, so no worker waits for a batch; the storage is the search's as with local workers."""
    import optuna
    from distributed import as_completed

    study = _load(name, storage, sp, 0)
    space = _space(sp, all(not c.pretrained for c in cells))
    running = {}

    def start() -> None:
        trial = _ask(study, run, space)
        future = client.submit(_trial, name, trial._trial_id, cells, settings, table, sp, storage,
                               key=f"trial-{name}-{trial.number}-{uuid4().hex[:8]}")
        running[future] = trial
        pool.add(future)

    pool = as_completed()
    for _ in range(min(workers, trials)):
        start()
    left = trials - len(running)
    for future in pool:
        trial = running.pop(future)
        try:
            state, value = future.result()
        except Exception:
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
            raise
        if state == "complete":
            study.tell(trial, value)
        else:
            study.tell(trial, state=optuna.trial.TrialState.PRUNED)
        _progress(name, study.trials[trial.number])
        if left:
            left -= 1
            start()


def search(cfg: DictConfig, out: Path, choices: dict) -> dict:
    validate(cfg)
    if cfg.get("study") is None:
        raise ConfigError("study", None, "name a study to tune, e.g. +study=1")
    if cfg.tune.rule not in ("per_cell", "shared"):
        raise ConfigError("tune.rule", cfg.tune.rule, "allowed values: per_cell, shared")
    if (why := folder_problem(output_folder(cfg))) is not None:  # known before hours of search, not after
        raise ConfigError("tune.output", str(output_folder(cfg)), f"a folder that can be written: {why}")
    table = gesture_table(cfg)
    # the search's libraries, after the config and its files are known to be good
    import optuna
    from joblib import Parallel, delayed

    from countgrid.runs import grid, parallel
    prepare_engine(cfg)
    sp = OmegaConf.to_container(cfg.search, resolve=True)
    all_cells = [c for c in grid.cells(cfg, choices) if not c.is_stage and not c.pretrained]
    names = list(cfg.tune.cells) if cfg.tune.cells else [c.name for c in all_cells]
    by_name = {c.name: c for c in all_cells}
    for n in names:
        if n not in by_name:
            raise ConfigError("tune.cells", n, f"cells of study {cfg.study.name} without pre-training: "
                              + ", ".join(by_name))
    groups = ({f"countgrid-study{cfg.study.name}-{n}": [by_name[n]] for n in names}
              if cfg.tune.rule == "per_cell" else
              {f"countgrid-study{cfg.study.name}-shared-" + "-".join(names): [by_name[n] for n in names]})
    where = journal_file(location(cfg.tune.storage, f"study{cfg.study.name}"), "tune.storage")
    storage = with_studies(where, list(groups), "tune.storage", "maximize")
    n_jobs, trials = int(cfg.tune.n_jobs), int(sp["trials"])
    settings = grid.settings(cfg, table)
    run = f"{socket.gethostname()}:{os.getpid()}:{time.time()}"
    best = {}
    with parallel.connect(OmegaConf.to_container(cfg.parallel), n_jobs) as backend:
        for name, cells in groups.items():
            before = len(optuna.load_study(study_name=name, storage=storage).trials)
            try:
                if backend.overlaps:  # dask
                    ask_and_tell(backend.client, name, cells, settings, table, sp, trials, where, n_jobs, run)
                else:
                    shares = [trials // n_jobs + (1 if i < trials % n_jobs else 0) for i in range(n_jobs)]
                    Parallel(n_jobs=n_jobs)(delayed(_worker)(name, cells, settings, table, sp, k, where, i, run)
                                            for i, k in enumerate(shares) if k)
            except (KeyboardInterrupt, Exception) as error:
                if not isinstance(error, KeyboardInterrupt) and not worker_died(error):
                    raise
                kept = f"the finished trials are kept in {where}; trials it left running, marked failed: " \
                       f"{_fail_running(storage, list(groups), run)}"
                stop = error if isinstance(error, KeyboardInterrupt) else received()
                raise (interrupted(stop, kept) if stop is not None else WorkerDied(worker_message(error, kept))) \
                    from None
            study = optuna.load_study(study_name=name, storage=storage)
            log.info("%s: %d trials before this run, %d now; best %.2f with %s", name, before, len(study.trials),
                     study.best_value, study.best_params)
            best[name] = (cells, study)
    return best


