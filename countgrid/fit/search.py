"""`python -m countgrid.fit [fit=catalogue] [fit.split=...] [fit.mode=...]`: which reading explains the paper.

A search over the paper's open choices (a space of conf/fit/, countgrid.fit.space: each dimension a config
key with its candidate values, the spec reading's among them, each argued from the paper's words), fitted on
some published values and judged on others it never sees (countgrid.fit.folds). A trial is the paper's runs under
one combination of choices (countgrid.fit.trial); its objective is the distance over the fitted values
(countgrid.report.agreement: the sum of squared Welch t) plus `fit.penalty` for every dimension moved off the
spec reading, so a choice must earn its place (with the default 2, Akaike's criterion); with
`fit.distance=means_and_spreads` the spread distance too, so a choice that only widens our spread pays
for it. Optuna proposes
the trials: every combination where the space is small (its grid sampler), a seeded TPE otherwise; or,
with `fit.mode=screen`, each candidate alone against the spec reading. Trials live in an Optuna storage
(countgrid.tune.storage) with their values (countgrid.fit.evaluations), so a rerun resumes and a
repeated trial is not run again; their networks live in the store, so a scoring choice only scores stored
networks again. With `fit.seeds` a trial runs at each of several seeds and every figure of it is the mean
over them, so that a training choice is told from a draw.

Writes fit.csv (a row per trial and fold, under fit.seeds each figure's mean and every seed's own), fit.md
(the ranking, the chosen trial and every screened candidate that beats the spec reading at every seed,
judged on the held-out values beside the spec and inferred readings, each candidate's effect on its own),
fit.png and fit_forest.png (countgrid.report.forest).
"""

from __future__ import annotations

import functools
import hashlib
import json
import logging
from pathlib import Path

from omegaconf import DictConfig

from countgrid.config import ConfigError
from countgrid.config.values import is_number
from countgrid.errors import Interrupted, Stopped, interrupted, signal_of
from countgrid.fit import trial
from countgrid.fit.evaluations import Evaluations
from countgrid.fit.space import (
    Dimension,
    beating,
    dimensions,
    helping,
    moved,
    proposals,
    reading_points,
    restricted,
    sampler,
    screen_points,
)

log = logging.getLogger("countgrid.fit")

MODES = ("search", "screen", "screen_then_search")
DISTANCES = ("means", "means_and_spreads")  # fit.distance: the distance alone, or the distance plus the spread distance
JUDGES = ("every", "chosen")


def check_modes(f: DictConfig) -> None:
    """fit.mode, fit.judge and fit.distance, each one of its allowed values."""
    if f.mode not in MODES:
        raise ConfigError("fit.mode", f.mode, f"allowed values: {', '.join(MODES)}")
    if f.judge not in JUDGES:
        raise ConfigError("fit.judge", f.judge, f"allowed values: {', '.join(JUDGES)}")
    if f.distance not in DISTANCES:
        raise ConfigError("fit.distance", f.distance, f"allowed values: {', '.join(DISTANCES)}")
    check_numbers(f)


def check_numbers(f: DictConfig) -> None:
    """fit.penalty a number of at least 0 (a negative one would reward moving off the spec reading);
    fit.grid_limit, fit.trials and fit.seed whole numbers, fit.trials at least 1, fit.seed below 2**31."""
    if not (is_number(f.penalty) and f.penalty >= 0):
        raise ConfigError("fit.penalty", f.penalty, "a number of at least 0 (2: Akaike's criterion; 0: no penalty)")
    # the samplers' seed is seed + the trials done, which Optuna wants below 2**32
    for key, least, most in (("grid_limit", 0, None), ("trials", 1, None), ("seed", 0, 2**31 - 1)):
        value = f[key]
        if not (isinstance(value, int) and not isinstance(value, bool) and value >= least
                and (most is None or value <= most)):
            raise ConfigError(f"fit.{key}", value, f"a whole number of at least {least}"
                              + (f" and at most {most}" if most is not None else ""))


def study_name(cfg: DictConfig, fold, base: list[str], dims: list[Dimension], mode: str, fitted: list) -> str:
    """A search's Optuna study: its space, fold and mode, and a digest of what its objective depends on (the
    runs' settings and fit.seeds, the space, the fitted published values, the penalty, the distance and what a
    trial runs; never a held-out value)."""
    what = [base, [d.key for d in dims], [list(map(str, d.values)) for d in dims], fitted, float(cfg.fit.penalty)]
    if cfg.fit.judge == "chosen":  # its trials made no held-out values: not the trials of fit.judge=every
        what.append("judge=chosen")
    if cfg.fit.distance != "means":  # another objective; the default's studies keep the names they had
        what.append(f"distance={cfg.fit.distance}")
    digest = hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:10]
    return f"fit-{cfg.fit.name}-{mode}-{fold.label.replace(' ', '_')}-{digest}"


def screen_beating(search, fold, study) -> list:
    """The candidates of a screen (a study of `fold`) that beat the spec reading at every seed
    (countgrid.fit.space.beating), each judged on its fitted values as they are published now. The report
    reaches it as `Search.beating` (countgrid.fit.report importing this module would be a circle)."""
    import optuna

    trials = [t for t in study.get_trials(deepcopy=False) if t.state == optuna.trial.TrialState.COMPLETE]
    return beating(trials, search.dims, lambda t: search.evaluations.scores(
        t.user_attrs["evaluation"]["values"], fold, len(moved(t.params, search.dims))))


def counted_stop(run):
    """A fit stopped by a signal says how many networks the whole fit trained: a stop inside a training
    carries its own count (of that run alone, countgrid.runs.runner) with the fit's before it; a stop
    anywhere else (between two runs, while a trial is scored or written) the fit's evaluations' count."""
    @functools.wraps(run)
    def counted(search, *args, **kwargs):
        try:
            return run(search, *args, **kwargs)
        except Interrupted as stop:
            if stop.trained is None:
                raise
            trained, where, signum = stop.trained, stop.where, stop.code - 128
        except KeyboardInterrupt as stop:
            if search.evaluations.store is None:
                raise
            trained, where, signum = search.evaluations.trained, search.evaluations.store.path, signal_of(stop)[1]
        raise interrupted(Stopped(signum), f"{trained} networks this fit trained are in {where}") from None
    return counted


class Search:
    """A search over one space with one split: its folds, the Optuna studies that propose its trials (in the
    storage of its evaluations) and what it leaves (countgrid.fit.report); the trials' values and their
    agreement with the paper's are its evaluations' (countgrid.fit.evaluations)."""

    def __init__(self, cfg: DictConfig, base: list[str]):
        from countgrid.fit import folds as split

        self.cfg, self.base, f = cfg, base, cfg.fit
        check_modes(f)
        self.dims = restricted(dimensions(f), f.only)
        if not self.dims:
            raise ConfigError("fit.dimensions", [], "a space needs at least one dimension")
        self.catalogue = trial.catalogue(base)
        self.folds = split.folds(str(f.split), list(f.fit_on), list(f.held_out), self.catalogue)
        self.evaluations = Evaluations(cfg, base, self.catalogue, self.folds, self.dims)
        self.spec, self.storage = self.evaluations.spec, self.evaluations.storage

    def optimise(self, fold, dims: list[Dimension], mode: str, points: list[dict] | None = None):
        """One Optuna study of this fold: the points given (a screen), or every combination of a small space
        (the grid sampler), or fit.trials trials of a seeded TPE (countgrid.fit.space.proposals); resumed from
        the storage."""
        import optuna
        from tqdm import tqdm

        # A failed trial's error (a stop signal, a full disk) is the command's to report, in one line: not
        # Optuna's too, which logs it as a warning with its traceback before study.optimize raises it.
        optuna.logging.set_verbosity(optuna.logging.ERROR)
        fitted = self.catalogue[self.catalogue.value.isin(set(fold.fit))][["value", "paper_mean", "paper_sd"]]
        f, name = self.cfg.fit, study_name(self.cfg, fold, self.evaluations.key_base, dims, mode,
                                           fitted.values.tolist())
        grid, total, wanted = proposals(dims, points, f)
        existing = optuna.create_study(study_name=name, storage=self.storage, direction="minimize",
                                       load_if_exists=True)
        state, trials = optuna.trial.TrialState, existing.get_trials(deepcopy=False)
        done = [t for t in trials if t.state == state.COMPLETE]
        study = optuna.load_study(study_name=name, storage=self.storage,
                                  sampler=sampler(dims, grid, int(f.seed), len(done)))
        # the spec reading first where a sampler would not be sure to propose it (the grid has every point);
        # a trial that a stop or a fault ended (failed, or left running by a killed run) again, which neither
        # the grid sampler nor enqueue_trial(skip_if_exists) would do: both count it as visited
        seen = [t.params for t in done] + [t.system_attrs.get("fixed_params", t.params) for t in trials
                                             if t.state == state.WAITING]
        for point in wanted + [t.params for t in trials if t.state in (state.FAIL, state.RUNNING)]:
            if point not in seen:
                study.enqueue_trial(point)
                seen.append(point)
        left = max(total - len(done), 0)
        with tqdm(total=total, initial=min(len(done), total), desc=f"fit {fold.label} ({mode})", unit="trial",
                  dynamic_ncols=True, disable=None) as bar:
            study.optimize(self.evaluations.objective(fold, dims), n_trials=left, catch=(),
                           callbacks=[lambda s, t: bar.update(1)])
        log.info("%s: %d trials (%d before this run), best %.2f with %s", name, len(study.trials), len(done),
                 study.best_value, study.best_params)
        return study

    def judge_chosen(self, studies: list) -> None:
        """With fit.judge=chosen: the held-out values of each fold's chosen trial (its best objective over the
        fold's studies) and of every screened candidate that beats the spec reading at every seed, run now and
        kept with the fold's first study, so a rerun finds them."""
        import optuna

        if self.cfg.fit.judge == "every":
            return
        folds = {}
        for fold, mode, study in studies:
            _, trials, better = folds.setdefault(fold.label, (study, [], []))
            trials += [t for t in study.get_trials(deepcopy=False) if t.state == optuna.trial.TrialState.COMPLETE]
            better += self.beating(fold, study) if mode == "screen" else []
        for study, trials, better in folds.values():
            best = min(trials, key=lambda t: t.value)
            for t in [best] + [t for t in better if t.params != best.params]:
                ev = self.evaluations.values({**self.spec, **t.params})
                study.set_user_attr("judged " + hashlib.sha256(ev["key"].encode()).hexdigest()[:16], ev)

    def beating(self, fold, study) -> list:
        return screen_beating(self, fold, study)

    @counted_stop
    def run(self, out: Path) -> None:
        from countgrid.fit import report as fit_report
        studies = []
        for fold in self.folds:
            mode = str(self.cfg.fit.mode)
            if mode == "search":
                studies.append((fold, "search", self.optimise(fold, self.dims, "search")))
                continue
            screen = self.optimise(fold, self.dims, "screen", screen_points(self.dims))
            studies.append((fold, "screen", screen))
            if mode == "screen_then_search" and (kept := helping(self.beating(fold, screen), self.dims)):
                studies.append((fold, "search", self.optimise(fold, kept, "search")))
        self.judge_chosen(studies)
        readings = {}
        for name, choices in reading_points(self.dims).items():
            ev = self.evaluations.values(choices)
            studies[0][2].set_user_attr(f"reading {name}", ev)  # kept with the trials: a rerun runs it no more
            readings[name] = (choices, ev["values"])
        if self.evaluations.store is not None:
            self.evaluations.store.close()
        fit_report.write(out, self, studies, readings)
