"""`python -m countgrid.fit [fit=catalogue] [fit.split=...] [fit.mode=...]`: which reading explains the paper.

A search over the paper's open choices (a space of conf/fit/: each dimension a config key with its
candidate values, the spec reading's among them, each argued from the paper's words), fitted on some
published values and judged on others it never sees (countgrid.fit.folds). A trial is the paper's runs under
one combination of choices (countgrid.fit.trial); its objective is the distance over the fitted values
(countgrid.report.agreement: the sum of squared Welch t) plus `fit.penalty` for every dimension moved off the
spec reading, so a choice must earn its place (with the default 2, Akaike's criterion); with
`fit.distance=means_and_spreads` the spread distance too, so a choice that only widens our spread pays
for it. Optuna proposes
the trials: every combination where the space is small (its grid sampler), a seeded TPE otherwise; or,
with `fit.mode=screen`, each candidate alone against the spec reading. Trials live in an Optuna storage
with their values, so a rerun resumes and a repeated trial is not run again; their networks live in the
store, so a scoring choice only scores stored networks again. With `fit.seeds` a trial runs at each of
several seeds and every figure of it is the mean over them, so that a training choice is told from a draw.

Writes fit.csv (a row per trial and fold, under fit.seeds each figure's mean and every seed's own), fit.md
(the ranking, the chosen trial judged on the held-out values beside the spec and inferred readings, each
candidate's effect on its own), fit.png and fit_forest.png (countgrid.report.forest).
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
from dataclasses import dataclass
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from countgrid.config import ConfigError
from countgrid.fit import trial
from countgrid.fit.evaluations import per_seed

log = logging.getLogger("countgrid.fit")

MODES = ("search", "screen", "screen_then_search")
DISTANCES = ("means", "means_and_spreads")  # fit.distance: the distance alone, or the distance plus the spread distance
JUDGES = ("every", "chosen")
KINDS = ("scoring", "training")


@dataclass(frozen=True)
class Dimension:
    """One open choice: a config key, the studies it can change, its spec value and its candidates."""

    key: str
    kind: str
    studies: tuple[str, ...]
    spec: object
    values: tuple
    arguments: tuple[tuple[str, str], ...]  # (section, argument) per value


def dimensions(space: DictConfig) -> list[Dimension]:
    """The space's dimensions, as written (conf/fit/*.yaml), checked for shape."""
    out = []
    for i, node in enumerate(space.dimensions or []):
        where = f"fit.dimensions[{i}]"
        d = OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else node
        if not isinstance(d, dict) or not {"key", "spec", "candidates"} <= set(d):
            raise ConfigError(where, d, "a dimension has key, kind, studies, spec and candidates")
        cands = d["candidates"]
        if not isinstance(cands, list) or not all(isinstance(c, dict) and "value" in c for c in cands):
            raise ConfigError(f"{where}.candidates", cands, "a list of {value, section, argument}")
        values = tuple(c["value"] for c in cands)
        if d["spec"] not in values:
            raise ConfigError(f"{where}.spec", d["spec"], f"the spec reading's value must be a candidate: {values}")
        if d.get("kind", "training") not in KINDS:
            raise ConfigError(f"{where}.kind", d.get("kind"), f"allowed values: {', '.join(KINDS)}")
        if (d.get("kind") == "scoring") != str(d["key"]).startswith(trial.SCORING):
            raise ConfigError(f"{where}.kind", d.get("kind"), f"a scoring dimension is a key of {trial.SCORING}* "
                              "(the scoring rules, which only score stored networks again), and only it")
        out.append(Dimension(str(d["key"]), d.get("kind", "training"), tuple(str(s) for s in d.get("studies", [1, 2])),
                             d["spec"], values, tuple((str(c.get("section", "")), str(c.get("argument", "")))
                                                      for c in cands)))
    if len({d.key for d in out}) != len(out):
        raise ConfigError("fit.dimensions", [d.key for d in out], "each key once")
    return out


def restricted(dims: list[Dimension], only) -> list[Dimension]:
    """fit.only: the dimensions of the space to search (null: all)."""
    if not only:
        return dims
    known = {d.key: d for d in dims}
    for key in only:
        if key not in known:
            raise ConfigError("fit.only", key, f"dimensions of this space: {', '.join(known)}")
    return [known[k] for k in only]


def moved(choices: dict, dims: list[Dimension]) -> list[str]:
    """The dimensions a trial moves off the spec reading."""
    return [d.key for d in dims if d.key in choices and choices[d.key] != d.spec]


def grid_size(dims: list[Dimension]) -> int:
    return math.prod(len(d.values) for d in dims)


def screen_points(dims: list[Dimension]) -> list[dict]:
    """The spec reading, then each candidate alone against it."""
    spec = {d.key: d.spec for d in dims}
    return [spec] + [{**spec, d.key: v} for d in dims for v in d.values if v != d.spec]


def seeds_of(cfg: DictConfig, base: list[str]) -> list[int] | None:
    """fit.seeds: the run seeds every trial is trained and judged at (null: the run's own seed alone)."""
    seeds = cfg.fit.get("seeds")
    if seeds is None:
        return None
    if isinstance(seeds, (int, str)) or not len(seeds) or any(isinstance(x, bool) or not isinstance(x, int)
                                                               for x in seeds) or len(set(seeds)) != len(seeds):
        raise ConfigError("fit.seeds", seeds if isinstance(seeds, (int, str)) else list(seeds),
                          "a list of distinct whole-number seeds, e.g. [0,1,2], or null for the run's seed")
    if given := [o for o in base if o.lstrip("+~").split("=")[0] == "seed"]:
        raise ConfigError("seed", given[0], "fit.seeds names the seeds every trial runs at: leave seed= out")
    return [int(x) for x in seeds]


def storage_of(cfg: DictConfig):
    """fit.storage (an Optuna storage URL), or a JournalStorage file outputs/optuna/fit-<space>.journal."""
    import optuna

    if cfg.fit.storage and "://" in str(cfg.fit.storage):
        return str(cfg.fit.storage)
    path = Path(str(cfg.fit.storage or Path("outputs") / "optuna" / f"fit-{cfg.fit.name}.journal"))
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        return optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(path)))
    except (OSError, ValueError) as error:  # a folder in its place, an unwritable place, a broken journal
        raise ConfigError("fit.storage", str(path), f"cannot be opened as an Optuna journal: {error}") from None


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


def reading_points(dims: list[Dimension]) -> dict[str, dict]:
    """The shipped readings (conf/reading/) as choices: every dimension at its spec value but for the keys
    the reading sets."""
    from countgrid.config.readings import READINGS_DIR, _flat_keys

    spec = {d.key: d.spec for d in dims}
    out = {}
    for path in sorted(READINGS_DIR.glob("*.yaml")):
        node = OmegaConf.to_container(OmegaConf.load(path))
        out[path.stem] = {**spec, **{k: OmegaConf.select(OmegaConf.create(node), k) for k in _flat_keys(node)}}
    return out


class Search:
    """A search over one space with one split: its folds, the paper's runs they need, the store, the storage
    of its trials and the values of every trial evaluated so far (this run's and the storage's)."""

    def __init__(self, cfg: DictConfig, base: list[str]):
        from countgrid.fit import folds as split
        from countgrid.store import open_store

        self.cfg, self.base, f = cfg, base, cfg.fit
        if f.mode not in MODES:
            raise ConfigError("fit.mode", f.mode, f"allowed values: {', '.join(MODES)}")
        if f.judge not in JUDGES:
            raise ConfigError("fit.judge", f.judge, f"allowed values: {', '.join(JUDGES)}")
        if f.distance not in DISTANCES:
            raise ConfigError("fit.distance", f.distance, f"allowed values: {', '.join(DISTANCES)}")
        self.dims = restricted(dimensions(f), f.only)
        if not self.dims:
            raise ConfigError("fit.dimensions", [], "a space needs at least one dimension")
        self.catalogue = trial.catalogue(base)
        self.folds = split.folds(str(f.split), list(f.fit_on), list(f.held_out), self.catalogue)
        names = {n for fold in self.folds for n in fold.fit + fold.held_out}
        needed = self.catalogue[self.catalogue.value.isin(names)]
        self.runs = self.runs_of(needed)
        # what a trial runs: every run of the split, or (fit.judge=chosen) its fold's fitted values' alone
        self.trial_runs = {fold.label: self.runs if f.judge == "every" else
                           self.runs_of(self.catalogue[self.catalogue.value.isin(set(fold.fit))])
                           for fold in self.folds}
        self.studies = {d.key: list(d.studies) for d in self.dims}
        self.seeds = seeds_of(cfg, base)
        self.seed_labels = self.seeds if self.seeds is not None else [int(cfg.seed)]  # a trial's values are at these
        # what a trial's values and a search's study depend on beside the choices: a mean over fit.seeds is
        # not one seed's values
        self.key_base = base if self.seeds is None else [*base, f"fit.seeds={self.seeds}"]
        self.spec = self.check()
        self.storage = storage_of(cfg)
        self.store = trial.Remembered(open_store(cfg.store, cfg.store_on_damage)) if cfg.store else None
        self.cache = self.stored_evaluations()

    @staticmethod
    def runs_of(values) -> list:
        """The paper's runs that make some published values (rows of the catalogue)."""
        return [r for r in trial.PAPER_RUNS if (r.study, r.pad) in set(zip(values.study, values.gesture_pad))]

    def check(self) -> dict:
        """Every dimension a key of the runs it changes, its spec value the spec reading's, every candidate
        one the run accepts: refused here, before anything trains. Returns each key's default."""
        defaults = {}
        for d in self.dims:
            runs = [r for r in self.runs if r.study in d.studies]
            if not runs:
                raise ConfigError(f"fit: {d.key}", list(d.studies), "it changes none of the runs the split needs")
            cfg, _ = trial.compose_run(runs[0], self.base)
            missing = object()
            default = OmegaConf.select(cfg, d.key, default=missing)
            if default is missing:
                raise ConfigError("fit.dimensions", d.key, "not a key of the run's config (python -m countgrid "
                                  "--help lists them)")
            if default != d.spec:
                raise ConfigError(f"fit: {d.key}.spec", d.spec, f"the spec reading's value is {default!r}")
            defaults[d.key] = default
            for value in d.values:
                if value != d.spec:
                    trial.check_candidate(runs[0], self.base, d.key, value)
        cfg, _ = trial.compose_run(self.runs[-1], self.base)
        from countgrid.config import reading_keys

        return {**{k: OmegaConf.select(cfg, k, default=None) for k in reading_keys()}, **defaults}

    def stored_evaluations(self) -> dict:
        """The values of every trial the storage holds, by what they depend on (trial.cache_key)."""
        import optuna

        cache = {}
        for name in optuna.study.get_all_study_names(self.storage):
            study = optuna.load_study(study_name=name, storage=self.storage)
            found = [t.user_attrs.get("evaluation") for t in study.get_trials(deepcopy=False)]
            for ev in found + list(study.user_attrs.values()):  # a study's own attributes: the readings'
                if isinstance(ev, dict) and "key" in ev:
                    cache[ev["key"]] = ev
        return cache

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
        self.cache[key] = {"key": key, **trial.evaluate(runs, base, self.off(choices), self.studies, self.store)}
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

    def fidelities(self, values, names) -> list:
        """The fidelity table (countgrid.report.statistics.fidelity) of some published values at each seed."""
        import pandas as pd

        from countgrid.report import statistics
        rows = self.catalogue[self.catalogue.value.isin(set(names))]
        columns = ["value", "gesture_pad", "cell", "measure", "mean", "sd", "n", "paper_mean", "paper_sd"]
        out = []
        for at_seed in per_seed(values):
            ours = pd.DataFrame([{"value": k, "mean": v[0], "sd": v[1], "n": v[2]} for k, v in at_seed.items()])
            out.append(statistics.fidelity(rows.merge(ours, on="value", how="left")[columns]))
        return out

    def judge(self, values, names, each: bool = False) -> dict | list[dict]:
        """The agreement of our values with the paper's over some published values; under fit.seeds the mean
        of each figure over the seeds (a count then need not be whole), or with `each` the list of them."""
        from countgrid.report import agreement
        summaries = [agreement.summary(f) for f in self.fidelities(values, names)]
        return summaries if each else agreement.mean_summary(summaries)

    def score(self, values, fold, k: int) -> float:
        """The objective: the fitted values' distance (its mean over fit.seeds), with fit.distance=
        means_and_spreads plus their spread distance, plus the penalty per dimension moved off the spec
        reading; the held-out values never enter it."""
        judged = self.judge(values, fold.fit)
        distance = judged["distance"]
        if self.cfg.fit.distance == "means_and_spreads":
            # a value without a spread on both sides (an SD of 0: its repetitions all alike) adds nothing, as the
            # distance's untestable values do
            distance += judged["spread"] if judged["spread"] == judged["spread"] else 0.0
        # no testable fitted value (every repetition diverged, say): no distance, the worst objective
        return (distance if distance == distance else math.inf) + float(self.cfg.fit.penalty) * k

    def objective(self, fold, dims: list[Dimension]):
        def run(t) -> float:
            choices = {d.key: t.suggest_categorical(d.key, list(d.values)) for d in dims}
            ev = self.values(choices, self.trial_runs[fold.label])
            t.set_user_attr("evaluation", ev)
            return self.score(ev["values"], fold, len(moved(choices, dims)))

        return run

    def optimise(self, fold, dims: list[Dimension], mode: str, points: list[dict] | None = None):
        """One Optuna study of this fold: the points given (a screen), or every combination of a small space
        (the grid sampler), or fit.trials trials of a seeded TPE; resumed from the storage."""
        import optuna
        from tqdm import tqdm

        # A failed trial's error (a stop signal, a full disk) is the command's to report, in one line: not
        # Optuna's too, which logs it as a warning with its traceback before study.optimize raises it.
        optuna.logging.set_verbosity(optuna.logging.ERROR)
        fitted = self.catalogue[self.catalogue.value.isin(set(fold.fit))][["value", "paper_mean", "paper_sd"]]
        f, name = self.cfg.fit, study_name(self.cfg, fold, self.key_base, dims, mode, fitted.values.tolist())
        grid = points is None and grid_size(dims) <= int(f.grid_limit)
        total = len(points) if points is not None else grid_size(dims) if grid else int(f.trials)
        existing = optuna.create_study(study_name=name, storage=self.storage, direction="minimize",
                                       load_if_exists=True)
        state, trials = optuna.trial.TrialState, existing.get_trials(deepcopy=False)
        done = [t for t in trials if t.state == state.COMPLETE]
        sampler = (optuna.samplers.GridSampler({d.key: list(d.values) for d in dims}, seed=int(f.seed)) if grid
                   else optuna.samplers.TPESampler(seed=int(f.seed) + len(done)))
        study = optuna.load_study(study_name=name, storage=self.storage, sampler=sampler)
        # the spec reading first where a sampler would not be sure to propose it (the grid has every point);
        # a trial that a stop or a fault ended (failed, or left running by a killed run) again, which neither
        # the grid sampler nor enqueue_trial(skip_if_exists) would do: both count it as visited
        seen = [t.params for t in done] + [t.system_attrs.get("fixed_params", t.params) for t in trials
                                             if t.state == state.WAITING]
        wanted = points if points is not None else [] if grid else [{d.key: d.spec for d in dims}]
        for point in wanted + [t.params for t in trials if t.state in (state.FAIL, state.RUNNING)]:
            if point not in seen:
                study.enqueue_trial(point)
                seen.append(point)
        left = max(total - len(done), 0)
        with tqdm(total=total, initial=min(len(done), total), desc=f"fit {fold.label} ({mode})", unit="trial",
                  dynamic_ncols=True, disable=None) as bar:
            study.optimize(self.objective(fold, dims), n_trials=left, catch=(),
                           callbacks=[lambda s, t: bar.update(1)])
        log.info("%s: %d trials (%d before this run), best %.2f with %s", name, len(study.trials), len(done),
                 study.best_value, study.best_params)
        return study

    def helping(self, study, dims: list[Dimension]) -> list[Dimension]:
        """After a screen: the dimensions with the candidates that beat the spec reading on the fitted values
        alone (its penalty included), each with its spec value."""
        import optuna

        trials = [t for t in study.get_trials(deepcopy=False) if t.state == optuna.trial.TrialState.COMPLETE]
        spec = next(t.value for t in trials if not moved(t.params, dims))
        kept = []
        for d in dims:
            better = [t.params[d.key] for t in trials if moved(t.params, dims) == [d.key] and t.value < spec]
            if better:
                values = (d.spec,) + tuple(v for v in d.values if v in better)
                kept.append(Dimension(d.key, d.kind, d.studies, d.spec, values,
                                      tuple(a for v, a in zip(d.values, d.arguments) if v in values)))
        return kept

    def judge_chosen(self, studies: list) -> None:
        """With fit.judge=chosen: the held-out values of each fold's chosen trial (its best objective over the
        fold's studies), run now and kept with its first study, so a rerun finds them."""
        import optuna

        if self.cfg.fit.judge == "every":
            return
        folds = {}
        for fold, _, study in studies:
            for t in study.get_trials(deepcopy=False):
                if t.state == optuna.trial.TrialState.COMPLETE:
                    folds.setdefault(fold.label, (study, []))[1].append(t)
        for study, trials in folds.values():
            best = min(trials, key=lambda t: t.value)
            ev = self.values({**self.spec, **best.params})
            study.set_user_attr("judged " + hashlib.sha256(ev["key"].encode()).hexdigest()[:16], ev)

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
            if mode == "screen_then_search" and (kept := self.helping(screen, self.dims)):
                studies.append((fold, "search", self.optimise(fold, kept, "search")))
        self.judge_chosen(studies)
        readings = {}
        for name, choices in reading_points(self.dims).items():
            ev = self.values(choices)
            studies[0][2].set_user_attr(f"reading {name}", ev)  # kept with the trials: a rerun runs it no more
            readings[name] = (choices, ev["values"])
        if self.store is not None:
            self.store.close()
        fit_report.write(out, self, studies, readings)
