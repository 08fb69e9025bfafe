"""From a composed config to the grid of cells a run trains, and the settings that train them.

A study lists cells (a condition, hidden size, learning rate, and optionally pre-training stages);
each pre-training stage a cell names becomes a cell of its own, trained first and reported like any
cell, and the cells built on it start from its networks (stages.transplant). The raw config stops
here: the runner, the search and the report take the cells and a frozen `Settings`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from countgrid.config import CONF_DIR, ConfigError, camera_maps, cell_condition, scoring_rules, vocabulary
from countgrid.model.data import GestureTable, Layout
from countgrid.model.network import Architecture
from countgrid.model.scoring import Rules
from countgrid.model.stages import Segment, fits, segments
from countgrid.model.words import NUMBER_WORDS
from countgrid.runs.keys import Job, Optimiser, network_key, score_key

# The stage label of a study's own cells (those built on pre-training stages, or without any); a stage
# cell's label is its stage's name (1A, 1B).
STAGE_2 = "2"


@dataclass(frozen=True)
class Settings:
    """Everything of a run's config that is not a cell: how repetitions are trained, split and scored."""

    seed: int
    repetitions: int
    test_sets: int
    rules: Rules
    n_jobs: int
    max_population: int
    layout: Layout  # the sub-epochs' layout (a recitation stage's own is derived from it)
    betas: tuple[float, float]
    eps: float
    dtype: str
    chunk: int
    engine: str
    gestures: str = ""  # the gesture table's checksum, part of every network key that has a gesture block
    loss: str = "sum"  # train.loss
    eps_form: str = "algorithm_1"  # train.adam_eps_form
    recurrent_init: str = "glorot_uniform"  # model.recurrent_init
    # what each network's store record says trained it beyond its cell (its origin, for `countgrid-store ls`
    # and prune --where; never its key): the run's reading, or a search trial's moved keys
    origin: tuple[tuple[str, str], ...] = ()


def settings(cfg: DictConfig, table: GestureTable) -> Settings:
    """The run's settings, read once from its (validated) config and its gesture table (config.gesture_table)."""
    t = cfg.train
    return Settings(
        seed=int(cfg.seed), repetitions=int(cfg.repetitions), test_sets=int(cfg.test_sets), rules=scoring_rules(cfg),
        n_jobs=int(cfg.n_jobs), max_population=int(t.max_population),
        layout=Layout(int(t.steps), int(t.max_objects), int(t.locations), str(cfg.gesture_pad.name),
                      substeps=int(t.get("substeps", 1)), words=vocabulary(cfg), camera=camera_maps(cfg)[0],
                      loop_start=str(cfg.model.get("loop_start", "pad"))),
        betas=tuple(float(b) for b in t.adam_betas), eps=float(t.adam_eps), dtype=str(t.dtype), chunk=int(t.chunk),
        engine=str(t.engine), gestures=table.checksum, loss=str(t.get("loss", "sum")),
        recurrent_init=str(cfg.model.get("recurrent_init", "glorot_uniform")),
        eps_form=str(t.get("adam_eps_form", "algorithm_1")),
    )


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
    labels: dict = field(default_factory=dict)  # extra results.csv columns (stage, pretrain)
    recitation: bool = False  # trained on the two fixed recitation sequences (Stage 1A)
    pretrained: tuple[Segment, ...] = ()  # stage segments whose networks are copied in
    stages: tuple[Cell, ...] = ()  # the stage cells, one per pretrained segment
    is_stage: bool = False
    purpose: str = ""  # a stage cell of one loop variant's own (study.stage2.stage_networks=per_loop)

    def job(self, settings: Settings, repetitions: tuple[int, ...]) -> Job:
        return Job(
            cell=self.name,
            arch=self.arch,
            layout=dataclasses.replace(settings.layout, recitation=self.recitation),
            optimiser=Optimiser(self.lr, settings.betas, settings.eps, settings.eps_form),
            sub_epochs=self.sub_epochs,
            seed=settings.seed,
            repetitions=repetitions,
            dtype=settings.dtype,
            chunk=settings.chunk,
            engine=settings.engine,
            gestures=settings.gestures,
            stages=tuple(stage.job(settings, ()) for stage in self.stages),
            loss=settings.loss,
            recurrent_init=settings.recurrent_init,
            purpose=self.purpose,
        )


def architecture(cfg: DictConfig, condition: DictConfig, hidden: int, tau=None) -> Architecture:
    """A cell's network; tau is the cell's own time constant, else model.tau (1 in runs made before it)."""
    words = vocabulary(cfg)
    return Architecture(
        inputs=tuple(condition.inputs),
        outputs=tuple(condition.outputs),
        loop=bool(condition.get("loop", False)),
        hidden=int(hidden),
        locations=int(cfg.train.locations),
        activation=cfg.model.hidden_activation,
        loop_feed=cfg.model.loop_feed,
        tau=float(tau if tau is not None else cfg.model.get("tau", 1.0)),
        loop_gradient=str(cfg.model.get("loop_gradient", "through")),
        number_units=NUMBER_WORDS if words is None else len(words.units),
    )


def _paper(node, pad: str) -> dict:
    """Paper values (mean, SD) per measure; a measure may give them per gesture_pad."""
    if node is None:
        return {}
    out = {}
    for measure, value in OmegaConf.to_container(node).items():
        if isinstance(value, dict):
            value = value.get(pad)
        out[measure] = None if value is None else tuple(value)
    return out


def stage_cell(cfg: DictConfig, key: str, stage: DictConfig) -> Cell:
    pad = cfg.gesture_pad.name
    return Cell(
        study=str(cfg.study.name), name=str(stage.name), condition=key,
        description=stage.get("description", ""),
        arch=architecture(cfg, stage, stage.hidden), lr=float(stage.lr), sub_epochs=int(stage.length),
        gesture_pad=pad, paper=_paper(stage.get("paper"), pad),
        labels={"stage": str(stage.name), "pretrain": ""},
        recitation=stage.data == "recitation", is_stage=True,
    )


def table_i(cfg: DictConfig, name: str, arch: Architecture, lr: float) -> dict:
    """The paper's values of a single cell that is one of Study 1's (conf/study/1.yaml: the same condition
    file, network and learning rate as that study's cell would have under this config), else none: a
    condition of one's own, or c2 at another rate than Study 1's 0.02, is not the cell Table I reports."""
    path = Path(CONF_DIR) / "study" / "1.yaml"
    condition_file = Path(CONF_DIR) / "condition" / f"{name}.yaml"
    if not path.is_file() or not condition_file.is_file():
        return {}
    declared = OmegaConf.load(path).study.cells.get(name)
    if declared is None:
        return {}
    # the study's cells interpolate the model defaults (hidden, lr): resolved against this run's config
    cell = OmegaConf.merge({"model": OmegaConf.to_container(cfg.model, resolve=True)}, {"cell": declared}).cell
    theirs = architecture(cfg, OmegaConf.load(condition_file), cell.hidden, cell.get("tau"))
    if theirs != arch or float(cell.lr) != lr or cell.get("sub_epochs") is not None:
        return {}
    return _paper(cell.get("paper"), cfg.gesture_pad.name)


def cells(cfg: DictConfig, choices: dict | None = None, searchpath: list[str] | None = None) -> list[Cell]:
    """The study's stage cells, then its cells in declared order; or the one cell of `condition`.

    `choices` are Hydra's config-group choices (runtime.choices), used to name conditions by their file;
    `searchpath` (hydra.searchpath) where a condition a cell names is found, the running job's by default.
    """
    choices = choices or {}
    pad = cfg.gesture_pad.name
    if cfg.get("study") is None:
        name = choices.get("condition", "cell")
        arch = architecture(cfg, cfg.condition, cfg.model.hidden)
        lr = float(cfg.model.lr)
        return [Cell("", name, name, cfg.condition.get("description", ""), arch, lr,
                     int(cfg.train.sub_epochs), pad, table_i(cfg, name, arch, lr))]
    study = cfg.study
    stages = {str(k): stage_cell(cfg, str(k), v) for k, v in (study.get("stages") or {}).items()}
    order = [str(s) for s in (study.get("stage2") or {}).get("order", list(stages))]
    stage_of = stage_networks(stages, (study.get("stage2") or {}).get("stage_networks", "shared"))
    layout_segments = segments([(s, stages[s].arch) for s in order]) if stages else []
    # hparams=tuned / tuned_shared: the values a search found for this study's cells.
    tuned = OmegaConf.select(cfg, f"tuned.study{study.name}.cells") or {}
    used, out = {}, []
    for name, cell in study.cells.items():
        given, blocks = cell_condition(cfg, str(name), cell, searchpath)
        condition = given or choices.get(f"condition@study.cells.{name}.condition", name)
        pretrain = [str(s) for s in (cell.get("pretrain") or [])]
        found = tuned.get(name) or {}
        hidden = found.get("hidden", cell.get("hidden")) if not pretrain else cell.get("hidden")
        lr = float(found.get("lr", cell.lr))
        labels = {}
        pretrained = ()
        if stages:
            labels = {"stage": STAGE_2, "pretrain": pretrain_label(pretrain, order, stages)}
        if pretrain:
            total = sum(seg.arch.hidden for seg in layout_segments)
            if hidden is not None and int(hidden) != total:
                raise ConfigError(f"study.cells.{name}.hidden", hidden,
                                  f"a pre-trained cell has the stages' hidden units side by side: {total}")
            hidden = total
            pretrained = tuple(seg for seg in layout_segments if seg.stage in pretrain)
        arch = architecture(cfg, blocks, hidden, cell.get("tau"))
        for seg in pretrained:
            problem = fits(seg.arch, arch)
            if problem:
                raise ConfigError(f"study.cells.{name}.pretrain", seg.stage,
                                  f"stage {stages[seg.stage].name} does not fit: {problem}")
        own = tuple(stage_of(seg.stage, arch.loop) for seg in pretrained)
        used.update({stage.name: stage for stage in own})
        out.append(Cell(
            study=str(study.name), name=str(name), condition=condition,
            description=blocks.get("description", ""), arch=arch, lr=lr,
            sub_epochs=int(cell.get("sub_epochs") or cfg.train.sub_epochs), gesture_pad=pad,
            paper=_paper(cell.get("paper"), pad), labels=labels, pretrained=pretrained,
            stages=own,
        ))
    return sorted(used.values(), key=lambda stage: order.index(stage.condition)) + out


def stage_networks(stages: dict[str, Cell], rule: str):
    """(stage, whether the cell has the loop) -> the stage cell whose networks it starts from: the stage's one
    cell (shared: repetition k of the L and the NL cells starts from the same stage networks), or a cell of
    the loop variant's own (per_loop: named 1B_L, 1B_NL; its networks' keys say what they are for)."""
    def stage_of(key: str, loop: bool) -> Cell:
        if rule == "shared":
            return stages[key]
        variant = "L" if loop else "NL"
        return dataclasses.replace(stages[key], name=f"{stages[key].name}_{variant}",
                                   purpose="loop" if loop else "no loop")

    return stage_of


def pretrain_label(pretrain: list[str], order: list[str], stages: dict[str, Cell]) -> str:
    """The paper's names: No, a stage's own name (1A, 1B), or Both for every stage."""
    if not pretrain:
        return "No"
    if len(order) > 1 and sorted(pretrain) == sorted(order):
        return "Both"
    return "+".join(stages[s].name for s in order if s in pretrain)


def run_keys(settings: Settings, cells: list[Cell]) -> dict[str, list[str]]:
    """The records a run of these cells refers to in the store: its networks' keys and their scores' under
    its scoring rules (store_keys.json; `countgrid-store prune --keep-referenced` keeps them)."""
    reps = tuple(range(settings.repetitions))
    networks = sorted({network_key(cell.job(settings, reps), k) for cell in cells for k in reps})
    scores = sorted(score_key(nk, settings.test_sets, settings.rules) for nk in networks)
    return {"networks": networks, "scores": scores}
