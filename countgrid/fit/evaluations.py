"""A trial's evaluations: the published values its runs made, at each of its seeds, and how they are judged
against the paper's. Kept by what they depend on (trial.cache_key), in this run and with the trials of the
storage, so that a repeated trial, or a rerun's, is taken from them and not run again; and apart from the
search that proposes the trials, since the report judges the same values again (fit.md, fit.csv)."""

from __future__ import annotations

import math
from pathlib import Path

from omegaconf import DictConfig

from countgrid.config import ConfigError
from countgrid.errors import Interrupted
from countgrid.fit import trial
from countgrid.fit.space import Dimension, moved, seeds_of, spec_reading
from countgrid.tune.storage import is_url, location, opened


def per_seed(values) -> list[dict]:
    """A trial's values at each of its seeds: a list of {name: [mean, sd, n]} under fit.seeds, else one."""
    return values if isinstance(values, list) else [values]


def value_names(values) -> set[str]:
    """The published values a trial's values cover (at every seed alike)."""
    return set(per_seed(values)[0])


def fidelities(catalogue, values, names) -> list:
    """The fidelity table (countgrid.report.statistics.fidelity) of some published values (of the catalogue)
    at each seed."""
    import pandas as pd

    from countgrid.report import statistics
    rows = catalogue[catalogue.value.isin(set(names))]
    columns = ["value", "gesture_pad", "cell", "measure", "mean", "sd", "n", "paper_mean", "paper_sd"]
    out = []
    for at_seed in per_seed(values):
        ours = pd.DataFrame([{"value": k, "mean": v[0], "sd": v[1], "n": v[2]} for k, v in at_seed.items()])
        out.append(statistics.fidelity(rows.merge(ours, on="value", how="left")[columns]))
    return out


def runs_of(values) -> list:
    """The paper's runs that make some published values (rows of the catalogue)."""
    return [r for r in trial.PAPER_RUNS if (r.study, r.pad) in set(zip(values.study, values.gesture_pad))]


def storage_of(cfg: DictConfig):
    """fit.storage (an Optuna storage URL), or a JournalStorage file outputs/optuna/fit-<space>.journal."""
    where = location(cfg.fit.storage, f"fit-{cfg.fit.name}")
    if is_url(where):
        return where
    path = Path(where)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        return opened(str(path))
    except (OSError, ValueError) as error:  # a folder in its place, an unwritable place, a broken journal
        raise ConfigError("fit.storage", str(path), f"cannot be opened as an Optuna journal: {error}") from None


def stored(storage) -> dict:
    """The values of every trial the storage holds, by what they depend on (trial.cache_key)."""
    import optuna

    cache = {}
    for name in optuna.study.get_all_study_names(storage):
        study = optuna.load_study(study_name=name, storage=storage)
        found = [t.user_attrs.get("evaluation") for t in study.get_trials(deepcopy=False)]
        for ev in found + list(study.user_attrs.values()):  # a study's own attributes: the readings'
            if isinstance(ev, dict) and "key" in ev:
                cache[ev["key"]] = ev
    return cache


def planned(evaluations: Evaluations, choices: dict, runs: list) -> list[str] | None:
    """The store's records a trial over `runs` will use, at each of fit.seeds (trial.planned_keys), or
    None if its values are already known (nothing to run, nothing to keep)."""
    off = evaluations.off(choices)
    if trial.cache_key(runs, evaluations.key_base, off) in evaluations.cache:
        return None
    bases = [evaluations.base] if evaluations.seeds is None else \
        [[*evaluations.base, f"seed={seed}"] for seed in evaluations.seeds]
    return sorted({k for base in bases for k in trial.planned_keys(runs, base, off, evaluations.studies)})


def objective(judged: dict, k: int, f: DictConfig) -> float:
    """The objective of fitted values judged (an agreement summary) for a trial moving k dimensions."""
    distance = judged["distance"]
    if f.distance == "means_and_spreads":
        # a value without a spread on both sides (an SD of 0: its repetitions all alike) adds nothing, as the
        # distance's untestable values do
        distance += judged["spread"] if judged["spread"] == judged["spread"] else 0.0
    # no testable fitted value (every repetition diverged, say): no distance, the worst objective
    return (distance if distance == distance else math.inf) + float(f.penalty) * k


class Evaluations:
    """The values of every trial evaluated so far (this run's and the storage's) over the paper's runs a
    split needs, at the run's seed or at each of fit.seeds; the storage they are kept in and the store of
    their networks; and their agreement with the published values."""

    def __init__(self, cfg: DictConfig, base: list[str], catalogue, folds: list, dims: list[Dimension]):
        from countgrid.store import open_store

        self.cfg, self.base, self.catalogue, f = cfg, base, catalogue, cfg.fit
        names = {n for fold in folds for n in fold.fit + fold.held_out}
        self.runs = runs_of(catalogue[catalogue.value.isin(names)])
        # what a trial runs: every run of the split, or (fit.judge=chosen) its fold's fitted values' alone
        self.trial_runs = {fold.label: self.runs if f.judge == "every" else
                           runs_of(catalogue[catalogue.value.isin(set(fold.fit))]) for fold in folds}
        self.studies = {d.key: list(d.studies) for d in dims}
        self.seeds = seeds_of(cfg, base)
        self.seed_labels = self.seeds if self.seeds is not None else [int(cfg.seed)]  # a trial's values are at these
        # what a trial's values and a search's study depend on beside the choices: a mean over fit.seeds is
        # not one seed's values
        self.key_base = base if self.seeds is None else [*base, f"fit.seeds={self.seeds}"]
        self.spec = spec_reading(dims, self.runs, base)
        self.storage = storage_of(cfg)
        self.store = trial.Remembered(open_store(cfg.store, cfg.store_on_damage)) if cfg.store else None
        self.cache = stored(self.storage)
        self.trained = 0  # the networks this command's evaluations trained (a stop's line counts them)

    def values(self, choices: dict, runs: list | None = None) -> dict:
        """A trial's values over `runs` (every run of the split unless given), at the run's seed or at each of
        fit.seeds (then `values` is a list, a seed's each): from this search or its storage when the same
        choices ran before, else run."""
        runs = self.runs if runs is None else runs
        if self.seeds is None:
            return self._at(runs, self.base, choices)
        key = trial.cache_key(runs, self.key_base, self.off(choices))
        if key in self.cache:
            return self._repeated(self.cache[key])
        evs = [self._at(runs, [*self.base, f"seed={seed}"], choices) for seed in self.seeds]
        networks = {k: sum(ev["networks"].get(k, 0) for ev in evs) for k in evs[0]["networks"]}
        self.cache[key] = {"key": key, "seeds": self.seeds, "values": [ev["values"] for ev in evs],
                           "networks": networks}
        if all("store_keys" in ev for ev in evs):  # a seed's trial evaluated before they were kept has none
            self.cache[key]["store_keys"] = sorted({k for ev in evs for k in ev["store_keys"]})
        return self.cache[key]

    def _at(self, runs: list, base: list[str], choices: dict) -> dict:
        key = trial.cache_key(runs, base, self.off(choices))
        if key in self.cache:  # nothing trained or scored for it now
            return self._repeated(self.cache[key])
        try:
            self.cache[key] = {"key": key, **trial.evaluate(runs, base, self.off(choices), self.studies, self.store)}
        except Interrupted as stop:
            if stop.trained is not None:
                stop.trained += self.trained
            raise
        self.trained += self.cache[key]["networks"].get("trained", 0)
        return self.cache[key]

    @staticmethod
    def _repeated(ev: dict) -> dict:
        return {**ev, "networks": dict.fromkeys(ev["networks"], 0), "repeated": True}

    def off(self, choices: dict) -> dict:
        return {k: v for k, v in choices.items() if v != self.spec.get(k)}

    def known_values(self, choices: dict) -> dict | list | None:
        """A trial's values over every run of the split if they were ever made (fit.judge=chosen makes them
        for the chosen trials alone), else None."""
        ev = self.cache.get(trial.cache_key(self.runs, self.key_base, self.off(choices)))
        return None if ev is None else ev["values"]

    def judge(self, values, names, each: bool = False) -> dict | list[dict]:
        """The agreement of our values with the paper's over some published values; under fit.seeds the mean
        of each figure over the seeds (a count then need not be whole), or with `each` the list of them."""
        from countgrid.report import agreement
        summaries = [agreement.summary(f) for f in fidelities(self.catalogue, values, names)]
        return summaries if each else agreement.mean_summary(summaries)

    def score(self, values, fold, k: int) -> float:
        """The objective: the fitted values' distance (its mean over fit.seeds), with fit.distance=
        means_and_spreads plus their spread distance, plus the penalty per dimension moved off the spec
        reading; the held-out values never enter it."""
        return objective(self.judge(values, fold.fit), k, self.cfg.fit)

    def scores(self, values, fold, k: int) -> list[float]:
        """The objective at each of fit.seeds (the run's seed alone without them): the figures a screened
        candidate must beat the spec reading's on, seed by seed (countgrid.fit.space.beating)."""
        return [objective(judged, k, self.cfg.fit) for judged in self.judge(values, fold.fit, each=True)]

    def objective(self, fold, dims: list[Dimension]):
        """A fold's Optuna objective: a trial's choices, its values over what it runs (kept with the trial, so
        a rerun or the report finds them) and its score."""
        def run(t) -> float:
            choices = {d.key: t.suggest_categorical(d.key, list(d.values)) for d in dims}
            if (keys := planned(self, choices, self.trial_runs[fold.label])) is not None:
                t.set_user_attr("planned_store_keys", keys)  # before it trains: a prune beside it keeps them
            ev = self.values(choices, self.trial_runs[fold.label])
            t.set_user_attr("evaluation", ev)
            return self.score(ev["values"], fold, len(moved(choices, dims)))

        return run
