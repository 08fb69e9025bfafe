"""The config's typed schema, registered with Hydra's ConfigStore (Hydra's structured-config schema
pattern): conf/config.yaml, tune.yaml and fit.yaml name it first in their defaults lists, so every file and
override composed into them is checked against it. A key the schema does not know, or a value of the
wrong type (`model.hidden=abc`, `loop: maybe`), is refused while composing; countgrid.command.cli turns that
into one line naming the key. Values keep their defaults and documentation in the YAML files (fields
here are MISSING unless a key may be left out); ranges and choices between keys are config.validate's.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, OmegaConf


@dataclass
class Condition:
    """A condition (conf/condition/): its input and output blocks and whether the gesture loop exists."""

    inputs: list[str] = MISSING  # input blocks: trigger, visual, gesture (the external gesture)
    outputs: list[str] = MISSING  # output blocks: numbers, gestures
    loop: bool = False  # whether the Jordan loop feeds the gesture output back as an input
    description: str = ""  # the condition's name in reports, e.g. "V, G -> N, G"


@dataclass
class Stage(Condition):
    """A pre-training stage of a study (conf/pretrain/): a condition trained on its own data first."""

    name: str = MISSING  # the stage's name in reports and results.csv (1A, 1B)
    data: str = MISSING  # recitation (the two fixed sequences) | sub_epochs (counting sub-epochs)
    hidden: int = MISSING  # the stage's hidden units
    lr: float = MISSING  # the stage's learning rate
    length: int = MISSING  # Adam steps (epochs of the two sequences, or sub-epochs)
    paper: Any = None  # the stage's published values: measure -> [mean, SD] (or per gesture_pad)


@dataclass
class Cell:
    """A cell of a study: a condition, its hidden size and learning rate, optionally pre-training stages."""

    # Any: a name is a string, the blocks a mapping (config.study.validate_condition checks them)
    condition: Any = MISSING  # a condition's name (c1: conf/condition/c1.yaml or the search path's) or its blocks
    lr: float = MISSING  # the cell's learning rate
    hidden: Optional[int] = None  # a pre-trained cell's is the stages' side by side
    pretrain: list[str] = field(default_factory=list)  # the stages (study.stages) pre-training the cell, in order
    sub_epochs: Optional[int] = None  # train.sub_epochs unless set
    tau: Optional[float] = None  # model.tau unless set
    paper: Any = None  # measure -> [mean, SD] (or per gesture_pad)


@dataclass
class Claim:
    """A statistical claim of a study: groups a and b, a measure, what is expected; the paper's or yours."""

    id: str = MISSING  # the claim's identifier
    text: str = ""  # the claim as the report states it
    measure: str = MISSING  # counting | gestures
    a: dict[str, Any] = MISSING  # one group: {cell: ..., gesture_pad: ...}
    b: dict[str, Any] = MISSING  # the other group
    expect: str = MISSING  # greater (a > b at p < alpha) | differ (p < alpha) | same (p >= alpha)
    alpha: float = MISSING  # the claim's significance level
    paper_p: Optional[float] = None  # the p the paper reports, where it gives one
    source: str = "user"  # paper: a claim the paper makes (the shipped studies') | user: your own (the default)


@dataclass
class Study:
    name: str = MISSING  # the study's name in results.csv and reports
    title: str = ""  # the report's title
    cells: dict[str, Cell] = MISSING
    stages: dict[str, Stage] = field(default_factory=dict)
    stage2: Any = None  # Study 2: the stages' order, the rates a cell can take, stage_networks (shared | per_loop)
    claims: list[Claim] = field(default_factory=list)


@dataclass
class Model:
    hidden: int = MISSING
    lr: float = MISSING
    hidden_activation: str = MISSING
    loop_feed: str = MISSING
    tau: float = MISSING
    loop_start: str = MISSING
    loop_gradient: str = MISSING
    recurrent_init: str = MISSING


@dataclass
class Train:
    sub_epochs: int = MISSING
    steps: int = MISSING
    max_objects: int = MISSING
    locations: int = MISSING
    adam_betas: list[float] = MISSING
    adam_eps: float = MISSING
    adam_eps_form: str = MISSING
    dtype: str = MISSING
    engine: str = MISSING
    chunk: int = MISSING
    max_population: int = MISSING
    substeps: int = MISSING
    loss: str = MISSING


@dataclass
class Numbers:
    encoding: str = MISSING
    words: str = MISSING


@dataclass
class Scene:
    shape: str = MISSING
    size: float = MISSING
    colour: list[float] = MISSING
    table: list[float] = MISSING
    jitter: float = MISSING
    jitter_steps: int = MISSING


@dataclass
class Camera:
    eye: str = MISSING
    neck: list[float] = MISSING
    width: int = MISSING
    height: int = MISSING
    focal: float = MISSING
    noise: float = MISSING


@dataclass
class Visual:
    """conf/visual/: the visual input's source; the camera's scene and eye (visual=camera only)."""

    source: str = MISSING
    # unset (MISSING) under visual=ideal, so that setting one there is refused by name (config.validate)
    scene: Scene = field(default_factory=Scene)
    camera: Camera = field(default_factory=Camera)


@dataclass
class Scoring:
    word_threshold: float = MISSING
    gesture_window: str = MISSING
    word_rule: str = MISSING
    gesture_tolerance: Optional[float] = None
    gesture_prototypes: str = MISSING
    empty_set: bool = MISSING
    trigger_off: bool = MISSING


@dataclass
class GestureRobot:
    """gestures.robot: the robot's open choices (conf/robot_variants.yaml), each combination a robot table."""

    base: str = MISSING
    line_height: str = MISSING
    line_centre: str = MISSING
    record: str = MISSING
    line_front: str = MISSING
    line_spacing: str = MISSING
    pointing_order: str = MISSING
    pca_scaling: str = MISSING
    pca_fit: str = MISSING


@dataclass
class Gestures:
    table: Optional[str] = None
    scale: float = MISSING
    robot: GestureRobot = field(default_factory=GestureRobot)


@dataclass
class GesturePad:
    name: str = MISSING


@dataclass
class PretrainedLr:
    recite: str = MISSING
    point: str = MISSING
    both: str = MISSING


@dataclass
class Slurm:
    queue: Optional[str] = MISSING
    account: Optional[str] = MISSING
    cores: int = MISSING
    memory: str = MISSING
    walltime: str = MISSING
    lifetime: str = MISSING
    lifetime_stagger: str = MISSING
    minimum_jobs: int = MISSING
    maximum_jobs: int = MISSING
    shared_temp_directory: Optional[str] = MISSING


@dataclass
class Security:
    ca_file: Optional[str] = MISSING
    cert: Optional[str] = MISSING
    key: Optional[str] = MISSING


@dataclass
class Parallel:
    """conf/parallel/ sets the backend; the rest is conf/config.yaml's (parallel=dask's keys)."""

    backend: str = MISSING
    address: Optional[str] = MISSING
    cluster: Optional[str] = MISSING
    timeout: float = MISSING
    retries: int = MISSING
    security: Security = field(default_factory=Security)
    slurm: Slurm = field(default_factory=Slurm)


@dataclass
class Root:
    """conf/config.yaml: a run of one condition, or of a study (+study=...)."""

    seed: int = MISSING
    repetitions: int = MISSING
    test_sets: int = MISSING
    n_jobs: int = MISSING
    store: Optional[str] = MISSING
    store_on_damage: str = MISSING
    keep_weights: bool = MISSING
    parallel: Parallel = field(default_factory=Parallel)
    model: Model = field(default_factory=Model)
    train: Train = field(default_factory=Train)
    numbers: Numbers = field(default_factory=Numbers)
    visual: Visual = field(default_factory=Visual)
    scoring: Scoring = field(default_factory=Scoring)
    gestures: Gestures = field(default_factory=Gestures)
    pretrained_lr: PretrainedLr = field(default_factory=PretrainedLr)
    gesture_pad: GesturePad = field(default_factory=GesturePad)
    condition: Condition = field(default_factory=Condition)
    study: Optional[Study] = None
    tuned: Any = None  # hparams=tuned | tuned_shared: what a search found, per study and cell


@dataclass
class TuneRoot(Root):
    """conf/tune.yaml: the run's config, the search space (conf/search/) and the search's own keys."""

    search: Any = None
    tune: Any = None


@dataclass
class FitRoot(Root):
    """conf/fit.yaml: the run's config, the space of open choices (conf/fit/) and the fit's own keys."""

    fit: Any = None


def default_workers() -> int:
    """n_jobs' default: the cores this process may use. Inside a SLURM job its allocation
    ($SLURM_CPUS_PER_TASK: the job's affinity can be wider than what it was given); elsewhere the CPU
    affinity (os.sched_getaffinity: a taskset or cgroup limit counts, unlike os.cpu_count), and on
    systems without it the CPU count."""
    slurm = os.environ.get("SLURM_CPUS_PER_TASK", "").strip()
    if slurm.isdigit() and int(slurm) > 0:
        return int(slurm)
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


# Each root config's schema by the name its defaults list gives it (conf/config.yaml, tune.yaml, fit.yaml).
SCHEMAS = {"config": ("countgrid_schema", Root), "tune": ("countgrid_tune_schema", TuneRoot),
           "fit": ("countgrid_fit_schema", FitRoot)}


def register(*config_names: str) -> None:
    """Put the schemas of these root configs where their YAML defaults lists find them (idempotent).

    Called, never done on import: a command registers its own root (countgrid.command.cli.command), as
    Hydra builds a schema's whole typed tree when it is stored (some 0.1 s a schema); a program composing
    countgrid's configs through Hydra's compose API calls register() (config.yaml) or register("tune", "fit")
    first. It also makes `${countgrid_cpus:}`, n_jobs' default, resolve."""
    OmegaConf.register_new_resolver("countgrid_cpus", default_workers, replace=True)  # n_jobs' default
    store = ConfigStore.instance()
    for name in ("config", *config_names):
        if name in SCHEMAS and f"{SCHEMAS[name][0]}.yaml" not in store.repo:
            store.store(name=SCHEMAS[name][0], node=SCHEMAS[name][1], provider="countgrid")

