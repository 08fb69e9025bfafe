"""One trial of a search over the paper's open choices (`python -m countgrid.fit`): its choices applied to
the paper's runs (Study 1, Study 2 under stay and under base), each run's networks found in the store or
trained, and our mean (SD) of every published value.

A trial is a run of the main app by other means: the same composed config (Hydra's compose API, the
trial's choices set on it as a command line's overrides would set them), the same cells, runner and
store. So a scoring choice only scores
stored networks again, and a trial whose networks exist trains nothing.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import json
import logging
from dataclasses import dataclass
from types import SimpleNamespace
from typing import TYPE_CHECKING

from omegaconf import DictConfig, OmegaConf, open_dict

from countgrid.config import ConfigError, gesture_table, prepare_engine, scoring_rules, validate
from countgrid.errors import Interrupted
from countgrid.fit.folds import table_of
from countgrid.store.records import REFERENCE_DIGITS

if TYPE_CHECKING:  # pandas on first use: the fit's --help and a bad config end before it is needed
    import pandas as pd

log = logging.getLogger("countgrid.fit")


@dataclass(frozen=True)
class PaperRun:
    """One of the paper's three runs: a study under a gesture padding."""

    study: str
    pad: str

    @property
    def overrides(self) -> list[str]:
        return [f"+study='{self.study}'", f"gesture_pad={self.pad}"]

    @property
    def label(self) -> str:
        return f"study {self.study} ({self.pad})"


PAPER_RUNS = (PaperRun("1", "stay"), PaperRun("2", "stay"), PaperRun("2", "base"))


@functools.lru_cache(maxsize=16)
def _composed(run: PaperRun, base: tuple[str, ...]) -> tuple[DictConfig, dict]:
    from hydra import compose

    cfg = compose(config_name="config", overrides=run.overrides + list(base), return_hydra_config=True)
    choices = OmegaConf.to_container(cfg.hydra.runtime.choices)
    with open_dict(cfg):
        del cfg["hydra"]
    return cfg, choices


def compose_run(run: PaperRun, base: list[str], choices: dict | None = None) -> tuple[DictConfig, dict]:
    """The run's validated config and Hydra's group choices, as `python -m countgrid` with these overrides
    would compose them (inside the fit app, whose Hydra is initialised), with `choices` (key -> value) set.
    A choice is a config key, not a group, so it is set on a copy of the run's composed config: composing
    again for every trial would cost more than a scoring-only trial itself."""
    from omegaconf.errors import OmegaConfBaseException

    cfg, groups = _composed(run, tuple(base))
    cfg = copy.deepcopy(cfg)
    for key, value in (choices or {}).items():
        try:
            OmegaConf.update(cfg, key, value, merge=False)
        except OmegaConfBaseException as error:
            why = str(error).strip().splitlines()[0]
            raise ConfigError(f"fit: candidate {key}", value, f"the run's schema refuses it: {why}") from None
    validate(cfg)
    return cfg, groups


def catalogue(overrides: list[str]) -> pd.DataFrame:
    """Every published value of the paper's runs: its name (as a report's fidelity table names it), table,
    study, padding, cell, measure and the paper's mean and SD. Composed, not trained."""
    import pandas as pd

    from countgrid.runs import grid
    rows = []
    for run in PAPER_RUNS:
        cfg, choices = compose_run(run, overrides)
        for cell in grid.cells(cfg, choices):
            for measure, paper in cell.paper.items():
                if paper is not None:
                    rows.append({"value": f"{cell.gesture_pad} {cell.name} {measure}",
                                 "table": table_of(run.study, measure), "study": run.study,
                                 "gesture_pad": cell.gesture_pad, "cell": cell.name, "measure": measure,
                                 "paper_mean": float(paper[0]), "paper_sd": float(paper[1])})
    return pd.DataFrame(rows).drop_duplicates("value", ignore_index=True)


class Remembered:
    """The store, with the networks it gave kept in memory: a search's trials ask for the same networks
    again and again, and unpacking them is most of a scoring-only trial's time."""

    LIMIT = 3000  # networks kept (about 200 kB each), then forgotten all at once

    def __init__(self, store):
        self.store, self.kept = store, {}

    def networks(self, keys: list[str]) -> dict:
        if missing := [k for k in keys if k not in self.kept]:
            if len(self.kept) + len(missing) > self.LIMIT:
                self.kept = {}
            self.kept.update(self.store.networks(missing))
        return {k: self.kept[k] for k in keys if k in self.kept}

    def __getattr__(self, name):
        return getattr(self.store, name)


SCORING = "scoring."  # the keys a scoring choice may set: the scoring rules, nothing a network is trained from


@functools.lru_cache(maxsize=32)
def _setup(run: PaperRun, base: tuple[str, ...], training: tuple[tuple[str, object], ...]):
    """A run's config, cells, settings and gesture table under some training choices, made once: a
    search's scoring-only trials differ from each other in the scoring rules alone."""
    from countgrid.runs import grid
    cfg, groups = compose_run(run, list(base), dict(training))
    table = gesture_table(cfg)
    prepare_engine(cfg)
    return cfg, grid.cells(cfg, groups), grid.settings(cfg, table), table


def rules(cfg: DictConfig, scoring: dict):
    """The scoring rules of a run's config with some scoring choices set (on a copy of its scoring node)."""
    node = OmegaConf.create({"scoring": copy.deepcopy(cfg.scoring)})
    for key, value in scoring.items():
        OmegaConf.update(node, key, value, merge=False)
    return scoring_rules(node)


def prepared(run: PaperRun, base: list[str], choices: dict):
    """One run's cells, settings and gesture table with these choices."""
    training = tuple(sorted((k, v) for k, v in choices.items() if not k.startswith(SCORING)))
    cfg, cells, settings, table = _setup(run, tuple(base), training)
    # the networks' store records say which trial's training choices trained them (countgrid-store ls)
    moved = ", ".join(f"{k}={v}" for k, v in training) or "none (the spec reading)"
    settings = dataclasses.replace(settings, origin=(("moved", moved),))
    if scoring := {k: v for k, v in choices.items() if k.startswith(SCORING)}:
        settings = dataclasses.replace(settings, rules=rules(cfg, scoring))
    return cells, settings, table


def applying(run: PaperRun, choices: dict, studies: dict[str, list[str]]) -> dict:
    """The choices that apply to a run (`studies`: key -> the studies it can change; one not listed, all)."""
    return {k: v for k, v in choices.items() if run.study in studies.get(k, [run.study])}


def planned_keys(runs: list[PaperRun], base: list[str], choices: dict, studies: dict[str, list[str]]) -> list[str]:
    """The store's records a trial will use (their keys' first REFERENCE_DIGITS digits), known before it
    trains: kept with the trial as it starts, so that a prune beside it, or after it was stopped, keeps
    them (countgrid.store.references)."""
    from countgrid.runs import grid

    keys = set()
    for run in runs:
        cells, settings, _ = prepared(run, base, applying(run, choices, studies))
        used = grid.run_keys(settings, cells)
        keys.update(key[:REFERENCE_DIGITS] for key in used["networks"] + used["scores"])
    return sorted(keys)


def run_values(run: PaperRun, base: list[str], choices: dict, store) -> tuple[pd.DataFrame, dict, list[str]]:
    """Our value of each published value of one run with these choices, how its networks came, and the
    keys of the store's records it used."""
    import pandas as pd

    from countgrid.model.scoring import MEASURES
    from countgrid.report.analysis import published, summary
    from countgrid.runs import grid, runner

    cells, settings, table = prepared(run, base, choices)
    results, tally = runner.run_study(settings, cells, table, store)
    referenced = grid.run_keys(settings, cells)
    # the columns the published values are made of, not results.csv's hundred
    frame = pd.DataFrame([{k: r.row.get(k) for k in ("cell", "diverged", *MEASURES)} for r in results])
    values = published(summary([SimpleNamespace(frame=frame, cells=cells)]))
    return values[["value", "mean", "sd", "n"]], tally.as_dict(), referenced["networks"] + referenced["scores"]


def evaluate(runs: list[PaperRun], base: list[str], choices: dict, studies: dict[str, list[str]], store) -> dict:
    """A trial: our value of every published value of `runs` with `choices` (key -> value) applied where
    they apply (`studies`: key -> the studies it can change; a key not listed applies to every run).
    Returns {"values": {name: [mean, sd, n]}, "networks": {trained, reused, rescored, shared}, "store_keys":
    the store's records it used (their keys' first REFERENCE_DIGITS digits, for countgrid-store prune)}."""
    import pandas as pd

    parts, networks, referenced = [], {}, set()
    for run in runs:
        moved = applying(run, choices, studies)
        try:
            values, tally, used = run_values(run, base, moved, store)
        except Interrupted as stop:  # the trial's earlier runs trained networks too
            if stop.trained is not None:
                stop.trained += networks.get("trained", 0)
            raise
        parts.append(values)
        referenced.update(key[:REFERENCE_DIGITS] for key in used)
        for k, v in tally.items():
            networks[k] = networks.get(k, 0) + v
        log.info("%s with %s: %d trained, %d reused", run.label, moved or "the spec reading", tally["trained"],
                 tally["reused"])
    values = pd.concat(parts, ignore_index=True).drop_duplicates("value")
    return {"values": {r.value: [float(r["mean"]), float(r.sd), int(r.n)] for _, r in values.iterrows()},
            "networks": networks, "store_keys": sorted(referenced)}


def cache_key(runs: list[PaperRun], base: list[str], choices: dict) -> str:
    """What a trial's values depend on: the runs, the command's own overrides and the choices."""
    return json.dumps({"runs": [[r.study, r.pad] for r in runs], "base": sorted(base),
                       "choices": {k: choices[k] for k in sorted(choices)}}, sort_keys=True)


def check_candidate(run: PaperRun, base: list[str], key: str, value) -> None:
    """A candidate value its key refuses (a wrong type, a value outside the allowed ones) as one ConfigError,
    before anything trains."""
    try:
        compose_run(run, base, {key: value})
    except ConfigError as error:
        if str(error).startswith("config error: fit:"):
            raise
        raise ConfigError(f"fit: candidate {key}", value, f"the run refuses it: {error}") from None
