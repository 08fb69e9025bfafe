"""From a composed config to the grid of cells a run trains."""

from __future__ import annotations

from dataclasses import dataclass, field

from omegaconf import DictConfig, OmegaConf

from countgrid.data import Layout
from countgrid.model import Architecture
from countgrid.training import Job, Optimiser


@dataclass(frozen=True)
class Cell:
    """One cell of a study: a condition with its hyper-parameters, trained `repetitions` times."""

    study: str
    name: str
    condition: str
    description: str
    arch: Architecture
    lr: float
    sub_epochs: int
    gesture_pad: str
    paper: dict  # output measure -> (mean, SD) or None
    labels: dict = field(default_factory=dict)  # extra results.csv columns (e.g. pretrain, stage)

    def job(self, cfg: DictConfig, repetitions: tuple[int, ...]) -> Job:
        t = cfg.train
        return Job(
            cell=self.name,
            arch=self.arch,
            layout=layout(cfg),
            optimiser=Optimiser(self.lr, tuple(t.adam_betas), float(t.adam_eps)),
            sub_epochs=self.sub_epochs,
            seed=int(cfg.seed),
            repetitions=repetitions,
            dtype=t.dtype,
            chunk=int(t.chunk),
        )


def layout(cfg: DictConfig) -> Layout:
    t = cfg.train
    return Layout(int(t.steps), int(t.max_objects), int(t.locations), cfg.gesture_pad.name)


def architecture(cfg: DictConfig, condition: DictConfig, hidden: int) -> Architecture:
    return Architecture(
        inputs=tuple(condition.inputs),
        outputs=tuple(condition.outputs),
        loop=bool(condition.get("loop", False)),
        hidden=int(hidden),
        locations=int(cfg.train.locations),
        activation=cfg.model.hidden_activation,
        loop_feed=cfg.model.loop_feed,
    )


def _paper(node) -> dict:
    if node is None:
        return {}
    return {k: (None if v is None else tuple(v)) for k, v in OmegaConf.to_container(node).items()}


def cells(cfg: DictConfig, choices: dict | None = None) -> list[Cell]:
    """The study's cells in their declared order, or the one cell of `condition` when no study is given.

    `choices` are Hydra's config-group choices (runtime.choices), used to name conditions by their file.
    """
    choices = choices or {}
    pad = cfg.gesture_pad.name
    if cfg.get("study") is None:
        name = choices.get("condition", "cell")
        arch = architecture(cfg, cfg.condition, cfg.model.hidden)
        return [Cell("", name, name, cfg.condition.get("description", ""), arch, float(cfg.model.lr),
                     int(cfg.train.sub_epochs), pad, {})]
    out = []
    for name, cell in cfg.study.cells.items():
        condition = choices.get(f"condition@study.cells.{name}.condition", name)
        out.append(Cell(
            study=str(cfg.study.name),
            name=str(name),
            condition=condition,
            description=cell.condition.get("description", ""),
            arch=architecture(cfg, cell.condition, cell.hidden),
            lr=float(cell.lr),
            sub_epochs=int(cell.get("sub_epochs") or cfg.train.sub_epochs),
            gesture_pad=pad,
            paper=_paper(cell.get("paper")),
        ))
    return out
