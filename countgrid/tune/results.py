"""What a tune leaves: the search report in the run folder (tuning.md, each study's trials and history)
and the best values in sweeps/hparams/ (tuned.yaml, tuned_shared.yaml), where a study run picks them up
with `hparams=tuned`. Written from the studies' trials alone, apart from the search that fills them: the
paper's rule for a shared choice (the best mean rank over its cells) is a reading of the trials."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import TYPE_CHECKING

from omegaconf import DictConfig

from countgrid.config import sweeps_dir
from countgrid.files import write_atomic

if TYPE_CHECKING:
    from countgrid.runs.grid import Cell

log = logging.getLogger("countgrid.tune")


def output_folder(cfg: DictConfig) -> Path:
    """Where the best values go (tuned*.yaml)."""
    return Path(cfg.tune.output) if cfg.tune.output else Path(sweeps_dir()) / "hparams"


def best_mean_rank(study, cells: list[Cell]) -> dict:
    """The paper's rule for a shared choice: the complete trial whose per-cell validation scores have the
    best mean rank over the cells (rank 1 = best in that cell)."""
    import numpy as np
    import optuna
    import pandas as pd

    trials = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    scores = pd.DataFrame([{c.name: t.user_attrs.get(f"score_{c.name}", np.nan) for c in cells} for t in trials])
    ranks = scores.rank(ascending=False).mean(axis=1)
    return trials[int(ranks.idxmin())].params


def write_results(cfg: DictConfig, best: dict, out: Path) -> Path:
    """The search report in the run directory, and the best values in sweeps/hparams/."""
    import warnings

    import matplotlib
    import optuna
    import pandas as pd
    import yaml

    matplotlib.use("Agg")
    from optuna.visualization.matplotlib import plot_optimization_history

    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)

    lines = [f"# countgrid search: study {cfg.study.name}, rule {cfg.tune.rule}", "",
             "| Optuna study | trials | complete | pruned | best validation score | best values |",
             "|---|---|---|---|---|---|"]
    found = {}
    for name, (cells, study) in best.items():
        frame = study.trials_dataframe()
        write_atomic(out / f"trials_{name}.csv", lambda tmp, frame=frame: frame.to_csv(tmp, index=False))
        states = pd.Series([t.state.name for t in study.trials]).value_counts()
        lines.append(f"| {name} | {len(study.trials)} | {states.get('COMPLETE', 0)} | {states.get('PRUNED', 0)} | "
                     f"{study.best_value:.2f} | {study.best_params} |")
        ax = plot_optimization_history(study)
        write_atomic(out / f"history_{name}.png",
                     lambda tmp, fig=ax.figure: fig.savefig(tmp, dpi=100, bbox_inches="tight", format="png"))
        matplotlib.pyplot.close(ax.figure)
        params = study.best_params if len(cells) == 1 else best_mean_rank(study, cells)
        if len(cells) > 1:
            lines.append(f"| (shared choice by best mean rank over {len(cells)} cells) | | | | | {params} |")
        for cell in cells:
            found[cell.name] = {k: (float(v) if k == "lr" else int(v)) for k, v in params.items()}
    for name in best:
        lines += ["", f"![optimisation history of {name}](history_{name}.png)"]
    write_atomic(out / "tuning.md", lambda tmp: tmp.write_text("\n".join(lines) + "\n"))
    folder = output_folder(cfg)
    target = folder / ("tuned.yaml" if cfg.tune.rule == "per_cell" else "tuned_shared.yaml")
    target.parent.mkdir(parents=True, exist_ok=True)
    existing = yaml.safe_load(target.read_text()) if target.exists() else None
    tuned = (existing or {}).get("tuned", {})
    key = f"study{cfg.study.name}"
    tuned.setdefault(key, {"cells": {}})["cells"].update(found)
    text = ("# @package _global_\n# Written by `python -m countgrid.tune`; used by `hparams="
            f"{target.stem}`: per study, the cells' best lr and hidden (validation score).\n")
    # whole or not at all: a later study run reads it (hparams=tuned)
    write_atomic(target, lambda tmp: tmp.write_text(text + yaml.safe_dump({"tuned": tuned}, sort_keys=True)))
    log.info("best values: %s -> %s", found, target)
    return target
