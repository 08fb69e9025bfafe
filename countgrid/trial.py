"""One trial of a search over the paper's open choices (`python -m countgrid.fit`): its choices applied to
the paper's runs (Study 1, Study 2 under stay and under base), each run's networks found in the store or
trained, and our mean (SD) of every published value.

A trial is a run of the main app by other means: the same composed config (Hydra's compose API, with
the trial's choices as overrides), the same cells, runner and store. So a scoring choice only scores
stored networks again, and a trial whose networks exist trains nothing.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from types import SimpleNamespace
from typing import TYPE_CHECKING

from omegaconf import DictConfig, OmegaConf, open_dict

from countgrid.config import ConfigError, gesture_table, prepare_engine, validate
from countgrid.split import table_of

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


def override(key: str, value) -> str:
    """A choice as a Hydra override: `scoring.gesture_window=pointing`, `train.adam_eps=1e-07`, `x=null`."""
    if value is None:
        return f"{key}=null"
    if isinstance(value, bool):
        return f"{key}={str(value).lower()}"
    if isinstance(value, (list, tuple)):
        return f"{key}=[{','.join(override('', v)[1:] for v in value)}]"
    return f"{key}={value}"


def compose_run(run: PaperRun, overrides: list[str]) -> tuple[DictConfig, dict]:
    """The run's validated config and Hydra's group choices, as `python -m countgrid` would compose them
    (inside the fit app, whose Hydra is initialised)."""
    from hydra import compose

    cfg = compose(config_name="config", overrides=run.overrides + list(overrides), return_hydra_config=True)
    choices = OmegaConf.to_container(cfg.hydra.runtime.choices)
    with open_dict(cfg):
        del cfg["hydra"]
    validate(cfg)
    return cfg, choices


def catalogue(overrides: list[str]) -> pd.DataFrame:
    """Every published value of the paper's runs: its name (as a report's fidelity table names it), table,
    study, padding, cell, measure and the paper's mean and SD. Composed, not trained."""
    import pandas as pd

    from countgrid import grid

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


def run_values(run: PaperRun, overrides: list[str], store) -> tuple[pd.DataFrame, dict]:
    """Our value of each published value of one run under these overrides, and how its networks came."""
    from countgrid import grid, runner
    from countgrid.analysis import published, summary
    from countgrid.report import results_frame

    cfg, choices = compose_run(run, overrides)
    table = gesture_table(cfg)
    prepare_engine(cfg)
    cells = grid.cells(cfg, choices)
    results, tally = runner.run_study(grid.settings(cfg, table), cells, table, store)
    frame = results_frame([r.row for r in results])
    values = published(summary([SimpleNamespace(frame=frame, cells=cells)]))
    return values[["value", "mean", "sd", "n"]], tally.as_dict()


def evaluate(runs: list[PaperRun], base: list[str], choices: dict, studies: dict[str, list[str]], store) -> dict:
    """A trial: our value of every published value of `runs` with `choices` (key -> value) applied where
    they apply (`studies`: key -> the studies it can change; a key not listed applies to every run).
    Returns {"values": {name: [mean, sd, n]}, "networks": {trained, reused, rescored, shared}}."""
    import pandas as pd

    parts, networks = [], {}
    for run in runs:
        moved = [override(k, v) for k, v in choices.items() if run.study in studies.get(k, [run.study])]
        values, tally = run_values(run, base + moved, store)
        parts.append(values)
        for k, v in tally.items():
            networks[k] = networks.get(k, 0) + v
        log.info("%s with %s: %d trained, %d reused", run.label, moved or "the spec reading", tally["trained"],
                 tally["reused"])
    values = pd.concat(parts, ignore_index=True).drop_duplicates("value")
    return {"values": {r.value: [float(r["mean"]), float(r.sd), int(r.n)] for _, r in values.iterrows()},
            "networks": networks}


def cache_key(runs: list[PaperRun], base: list[str], choices: dict) -> str:
    """What a trial's values depend on: the runs, the command's own overrides and the choices."""
    return json.dumps({"runs": [[r.study, r.pad] for r in runs], "base": sorted(base),
                       "choices": {k: choices[k] for k in sorted(choices)}}, sort_keys=True)


def check_candidate(run: PaperRun, base: list[str], key: str, value) -> None:
    """A candidate value its key refuses (a wrong type, a value outside the allowed ones) as one ConfigError,
    before anything trains."""
    from hydra.errors import HydraException

    try:
        compose_run(run, base + [override(key, value)])
    except ConfigError as error:
        raise ConfigError(f"fit: candidate {key}", value, f"the run refuses it: {error}") from None
    except HydraException as error:
        why = str(error).strip().splitlines()[0]
        raise ConfigError(f"fit: candidate {key}", value, f"Hydra refuses it: {why}") from None
