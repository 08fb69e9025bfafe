"""Where the configs live, the readings' keys, and every check of the values made before anything is
trained (validate, the gesture table). The command line itself (`+study=1`, the files a command
composes, exit codes) is countgrid.command.cli's."""

from __future__ import annotations

import dataclasses
import functools
import math
import re
from pathlib import Path
from typing import TYPE_CHECKING

from omegaconf import DictConfig, ListConfig, OmegaConf

from countgrid.choices import (
    ACTIVATIONS,
    ADAM_EPS_FORMS,
    CLAIM_SOURCES,
    CLUSTER_EXTRA,
    DTYPES,
    GESTURE_PROTOTYPES,
    GESTURE_WINDOWS,
    INPUT_BLOCKS,
    LEVELS,
    LOOP_FEEDS,
    LOOP_GRADIENTS,
    LOOP_STARTS,
    LOSSES,
    MAX_OUTPUTS,
    MEASURES,
    OUTPUT_BLOCKS,
    RECURRENT_INITS,
    STAGE_NETWORKS,
    WORD_RULES,
)
from countgrid.engines import ENGINES
from countgrid.errors import ConfigError, InputError
from countgrid.model.words import ENCODINGS, Vocabulary, WordsError, load, table_path

if TYPE_CHECKING:
    from countgrid.model.data import GestureTable
    from countgrid.model.scoring import Rules

from countgrid.config.schema import default_workers  # noqa: E402,F401 - part of the config's interface
from countgrid.paths import CONF_DIR, INSTALLED, sweeps_dir  # noqa: E402,F401 - part of the config's interface

GESTURE_PADS = ("stay", "base")
CONDITION_KEYS = ("description", "inputs", "outputs", "loop")
STAGE_KEYS = CONDITION_KEYS + ("name", "data", "hidden", "lr", "length", "paper")
STAGE_DATA = ("recitation", "sub_epochs")


READINGS_DIR = Path(CONF_DIR) / "reading"
# Not a reading but a sensitivity (docs/model.md#open-questions-and-readings): recorded beside a
# reading's keys wherever they are.
SENSITIVITY_KEYS = ("gestures.scale",)


def _flat_keys(node: dict, prefix: str = "") -> list[str]:
    keys = []
    for name, value in node.items():
        keys += _flat_keys(value, f"{prefix}{name}.") if isinstance(value, dict) else [f"{prefix}{name}"]
    return keys


def reading_keys() -> list[str]:
    """Every key a shipped reading (conf/reading/*.yaml) sets, then SENSITIVITY_KEYS."""
    keys = []
    for path in sorted(READINGS_DIR.glob("*.yaml")):
        keys += _flat_keys(OmegaConf.to_container(OmegaConf.load(path)))
    return list(dict.fromkeys(keys + list(SENSITIVITY_KEYS)))


def reading_settings(cfg: DictConfig, choices: dict) -> dict:
    """The reading a run used (its name, as Hydra's `reading` choice) and the value of every key readings
    set, as results.csv, run.json and the report record them. A run made before readings existed is the
    spec reading with those keys at their defaults; it says so."""
    name = choices.get("reading") or "spec (not recorded)"
    return {"name": name, "keys": {key: OmegaConf.select(cfg, key, default=None) for key in reading_keys()}}


def scoring_rules(cfg: DictConfig) -> Rules:
    """The run's scoring rules (docs/model.md#scoring, or a reading's)."""
    from countgrid.model.scoring import Rules

    s, default = cfg.scoring, Rules()
    # a run made before a rule existed (`python -m countgrid.inspect` of an older run) was scored by its default
    tolerance = s.get("gesture_tolerance", default.gesture_tolerance)
    return Rules(word_threshold=float(s.word_threshold), gesture_window=str(s.gesture_window),
                 word_rule=str(s.get("word_rule", default.word_rule)),
                 gesture_tolerance=None if tolerance is None else float(tolerance),
                 gesture_prototypes=str(s.get("gesture_prototypes", default.gesture_prototypes)),
                 empty_set=bool(s.get("empty_set", default.empty_set)),
                 trigger_off=bool(s.get("trigger_off", default.trigger_off)))


def require_positive(cfg: DictConfig, key: str, integer: bool) -> None:
    value = OmegaConf.select(cfg, key)
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and 0 < value < float("inf")
    if integer:
        ok = ok and float(value).is_integer()
    if not ok:
        raise ConfigError(key, value, f"it must be a positive {'integer' if integer else 'finite number'}")


def require_tau(cfg: DictConfig, key: str) -> None:
    """A leaky unit's time constant: a finite number >= 1 (1: the discrete-time unit)."""
    value = OmegaConf.select(cfg, key)
    if not (isinstance(value, (int, float)) and not isinstance(value, bool) and 1 <= value < float("inf")):
        raise ConfigError(key, value, "a time constant is a finite number >= 1 (1: today's discrete-time units)")


def require_choice(key: str, value, allowed) -> None:
    if value not in allowed:
        raise ConfigError(key, value, f"allowed values: {', '.join(map(str, allowed))}")


def validate_condition(key: str, condition, keys=CONDITION_KEYS) -> None:
    """A condition names its input and output blocks and whether the gesture loop exists."""
    if not isinstance(condition, DictConfig):
        raise ConfigError(key, condition, f"a condition is a mapping with keys {', '.join(keys)}")
    for name in condition:
        if name not in keys:
            raise ConfigError(f"{key}.{name}", name, f"unknown key; allowed keys: {', '.join(keys)}")
    for part, allowed in (("inputs", INPUT_BLOCKS), ("outputs", OUTPUT_BLOCKS)):
        blocks = condition.get(part)
        if not isinstance(blocks, ListConfig) or len(blocks) == 0:
            raise ConfigError(f"{key}.{part}", blocks, f"a non-empty list of: {', '.join(allowed)}")
        for block in blocks:
            require_choice(f"{key}.{part}", block, allowed)
        if len(set(blocks)) != len(blocks):
            raise ConfigError(f"{key}.{part}", list(blocks), "each block at most once")
    loop = condition.get("loop", False)
    if not isinstance(loop, bool):
        raise ConfigError(f"{key}.loop", loop, "true or false")
    if loop and "gestures" not in condition.outputs:
        raise ConfigError(f"{key}.loop", loop, "the gesture loop needs the gestures output block")


def robot_table(cfg: DictConfig) -> Path | None:
    """The robot table of the run's gestures.robot choices (checked): a shipped one, or the cached table of
    any other combination, generated on its first use (seconds); None for postures.csv."""
    from countgrid.robot import variants

    picked = cfg.gestures.get("robot") or variants.defaults()  # runs made before the choices existed
    picked = {**variants.defaults(), **picked}  # runs made before a choice existed had its first value
    for name, values in variants.choices().items():
        require_choice(f"gestures.robot.{name}", str(picked[name]), values)
    if variants.is_default(picked):
        return None
    if cfg.gestures.table is not None:
        changed = variants.changed(picked)
        raise ConfigError(f"gestures.robot.{changed}", picked[changed],
                          "it picks a robot table; with gestures.table=FILE leave gestures.robot alone")
    return variants.table_path(picked)


def gesture_table_name(cfg: DictConfig) -> str:
    """How run.json names the run's gesture table."""
    shipped = robot_table(cfg)
    if shipped is not None:
        where = "countgrid/robot/tables/" if shipped.parent.name == "tables" else f"generated, {shipped.parent}"
        return f"robot table {shipped.name} ({where})"
    return cfg.gestures.table or "robot table (countgrid/robot/postures.csv)"
def condition_folders(cfg: DictConfig | None = None, searchpath: list[str] | None = None) -> list[Path]:
    """Where a condition a study cell names is looked up, in order: conf/condition/, then condition/ in each
    folder of the search path (`searchpath`, else hydra.searchpath as the composed config or the running
    Hydra job has it) and the searches' folder, sweeps/."""
    paths = searchpath
    if paths is None and cfg is not None:
        paths = OmegaConf.select(cfg, "hydra.searchpath", default=None)
    if paths is None:
        from hydra.core.hydra_config import HydraConfig

        paths = list(HydraConfig.get().searchpath) if HydraConfig.initialized() else []
    roots = [Path(CONF_DIR), *(Path(str(p)[len("file://"):]) for p in paths if str(p).startswith("file://")),
             Path(sweeps_dir())]
    return [root / "condition" for root in roots]


@functools.lru_cache(maxsize=64)
def _condition_file(path: str) -> DictConfig:
    import yaml

    try:
        return OmegaConf.load(path)
    except (yaml.YAMLError, OSError) as error:
        raise ConfigError("condition", path, f"cannot be read as a condition file ({error})".splitlines()[0]) \
            from None


def cell_condition(cfg: DictConfig, name: str, cell: DictConfig,
                   searchpath: list[str] | None = None) -> tuple[str | None, DictConfig]:
    """A study cell's condition and the name it was given by: `condition: c1` names a file of conf/condition/
    or of the search path (condition_folders); an inline mapping (or one the study's defaults list composed
    in) is the condition itself, with no name of its own."""
    given = cell.get("condition")
    if not isinstance(given, str):
        return None, given
    folders = condition_folders(cfg, searchpath)
    for folder in folders:
        if (folder / f"{given}.yaml").is_file():
            return given, _condition_file(str(folder / f"{given}.yaml"))
    names = sorted({path.stem for folder in folders if folder.is_dir() for path in folder.glob("*.yaml")})
    raise ConfigError(f"study.cells.{name}.condition", given, f"no such condition; available: {', '.join(names)}")


def gesture_table(cfg: DictConfig) -> GestureTable:
    """The run's gesture table, checked: readable, well-formed and with train.locations locations."""
    from countgrid.model.data import GestureTable, TableError

    shipped = robot_table(cfg)
    try:
        table = GestureTable.from_csv(shipped or cfg.gestures.table, float(cfg.gestures.scale))
    except TableError as error:
        raise ConfigError("gestures.table", cfg.gestures.table, str(error)) from None
    if table.locations != cfg.train.locations:
        raise ConfigError("gestures.table", cfg.gestures.table,
                          f"its {table.locations} locations must match train.locations = {cfg.train.locations}")
    return table


def vocabulary(cfg: DictConfig) -> Vocabulary | None:
    """The run's phonetic number words (numbers.words, checked), or None for one unit per word (one_hot, and
    runs made before numbers.encoding existed)."""
    numbers = cfg.get("numbers")
    if numbers is None or numbers.encoding == "one_hot":
        return None
    try:
        return _words(str(table_path(str(numbers.words), CONF_DIR)))
    except WordsError as error:
        raise ConfigError("numbers.words", numbers.words, str(error)) from None


@functools.lru_cache(maxsize=8)
def _words(path: str) -> Vocabulary:
    # read once per process: validate, the settings and every cell's architecture ask for it
    return load(Path(path))


VISUAL_SOURCES = ("ideal", "camera")


def robot_description() -> DictConfig:
    """The shipped robot (conf/robot/icub.yaml): the pointing line's geometry and the eyes."""
    return OmegaConf.load(Path(CONF_DIR) / "robot" / "icub.yaml")


def check_camera(cfg: DictConfig) -> None:
    """visual=camera's scene and eye, checked without rendering (ConfigError naming the key)."""
    from countgrid.robot.camera import SceneError, check

    try:
        check(robot_description(), cfg.visual)
    except SceneError as error:
        raise ConfigError(error.key, OmegaConf.select(cfg, error.key), str(error)) from None


@functools.lru_cache(maxsize=4)
def _camera_maps(visual_yaml: str):
    from countgrid.robot.camera import bank

    return bank(robot_description(), OmegaConf.create(visual_yaml))


def camera_maps(cfg: DictConfig):
    """(CameraMaps, what the check against real renders found) for visual=camera, else (None, None); rendered
    once per process and scene."""
    visual = cfg.get("visual")
    if visual is None or visual.source != "camera":
        return None, None
    return _camera_maps(OmegaConf.to_yaml(visual))


def unknown_key(node: DictConfig, prefix: str = "") -> tuple[str, type] | None:
    """The first key the schema does not know, with the schema type that lacks it. The schema refuses such
    keys while composing, except those forced in with `+` (Hydra opens the config for an append), which
    would otherwise be ignored without a word: `+model.hiden=80` sets nothing."""
    kind = OmegaConf.get_type(node)
    if dataclasses.is_dataclass(kind):
        known = {f.name for f in dataclasses.fields(kind)}
        if extra := [k for k in node.keys() if k not in known]:
            return f"{prefix}{extra[0]}", kind
    for key in node.keys():
        child = node._get_node(key)  # as stored: an interpolation is not resolved here
        if isinstance(child, DictConfig) and not child._is_none() and not child._is_missing():
            if (found := unknown_key(child, f"{prefix}{key}.")) is not None:
                return found
    return None


# The keys that take one of a list of values, checked in this order.
CHOICES = (("gesture_pad.name", GESTURE_PADS), ("model.hidden_activation", ACTIVATIONS),
           ("model.loop_feed", LOOP_FEEDS), ("model.loop_start", LOOP_STARTS), ("model.loop_gradient", LOOP_GRADIENTS),
           ("model.recurrent_init", RECURRENT_INITS), ("train.loss", LOSSES), ("train.adam_eps_form", ADAM_EPS_FORMS),
           ("train.dtype", DTYPES), ("train.engine", ENGINES))


def require_resolvable(cfg: DictConfig) -> None:
    """Every interpolation names a key that exists (`lr: ${model.lrr}` would otherwise end the run where it
    is first read). A resolver that needs a running Hydra job (${hydra:...}) is left to the job."""
    from omegaconf.errors import InterpolationKeyError, InterpolationToMissingValueError

    try:
        OmegaConf.to_container(cfg, resolve=True)
    except (InterpolationKeyError, InterpolationToMissingValueError) as error:
        raise InputError(f"config error: {error.full_key}: {str(error).splitlines()[0]}") from None


def require_known(cfg: DictConfig) -> None:
    if (found := unknown_key(cfg)) is not None:
        key, kind = found
        raise ConfigError(key, OmegaConf.select(cfg, key), f"{kind.__name__} has no such key; allowed keys: "
                          f"{', '.join(f.name for f in dataclasses.fields(kind))}")


def validate(cfg: DictConfig) -> None:
    """Check everything a run uses, before anything is trained or written."""
    if isinstance(cfg.get("study"), DictConfig):  # a cell's lr reads the rate its pretrained_lr names: first
        validate_stage2(cfg, cfg.study.get("stages") or {})
    require_resolvable(cfg)
    require_known(cfg)
    for key in ("repetitions", "test_sets", "n_jobs", "model.hidden", "train.sub_epochs", "train.steps",
                "train.max_objects", "train.locations", "train.chunk", "train.max_population", "train.substeps"):
        require_positive(cfg, key, integer=True)
    require_positive(cfg, "model.lr", integer=False)
    require_positive(cfg, "train.adam_eps", integer=False)
    betas = cfg.train.adam_betas
    if not (isinstance(betas, ListConfig) and len(betas) == 2
            and all(isinstance(b, (int, float)) and not isinstance(b, bool) and 0 <= b < 1 for b in betas)):
        raise ConfigError("train.adam_betas", betas, "two numbers in [0, 1): Adam's beta1 and beta2")
    if cfg.store is not None and not (isinstance(cfg.store, str) and cfg.store.strip()):
        raise ConfigError("store", cfg.store, "a file path for the results store, or null")
    if cfg.get("store_on_damage", "retrain") not in ("retrain", "fail"):
        raise ConfigError("store_on_damage", cfg.store_on_damage, "retrain (train a damaged network again) or fail")
    if not isinstance(cfg.seed, int) or cfg.seed < 0:
        raise ConfigError("seed", cfg.seed, "it must be a non-negative integer")
    if cfg.train.steps <= cfg.train.max_objects:
        raise ConfigError("train.steps", cfg.train.steps,
                          f"it must exceed train.max_objects ({cfg.train.max_objects}): n words then silence")
    if cfg.train.locations < cfg.train.max_objects:
        raise ConfigError("train.locations", cfg.train.locations, "at least train.max_objects locations")
    for key, allowed in CHOICES:
        require_choice(key, OmegaConf.select(cfg, key), allowed)
    validate_scoring(cfg)
    require_choice("numbers.encoding", cfg.numbers.encoding, ENCODINGS)
    words = vocabulary(cfg)
    if words is not None and cfg.train.engine == "compiled":
        if len(words.units) + 3 > MAX_OUTPUTS:
            raise ConfigError("numbers.words", cfg.numbers.words,
                              f"its {len(words.units)} units and the 3 gesture units exceed the compiled core's "
                              f"{MAX_OUTPUTS}; choose train.engine=backprop")
    require_choice("visual.source", cfg.visual.source, VISUAL_SOURCES)
    if cfg.visual.source == "camera":
        check_camera(cfg)
    else:
        for part in ("scene", "camera"):
            node = cfg.visual[part]
            if given := [k for k in node if not OmegaConf.is_missing(node, k)]:
                raise ConfigError(f"visual.{part}.{given[0]}", node[given[0]],
                                  "the ideal map has no scene or camera; add visual=camera to see one")
    require_positive(cfg, "gestures.scale", integer=False)
    robot_table(cfg)
    require_tau(cfg, "model.tau")
    if cfg.train.engine == "compiled" and cfg.train.dtype != "float32":
        raise ConfigError("train.dtype", cfg.train.dtype,
                          "train.engine=compiled computes in float32; for float64 choose train.engine=backprop")
    validate_parallel(cfg)
    if "study" in cfg and cfg.study is not None:
        validate_study(cfg)
    else:
        validate_condition("condition", cfg.condition)


PARALLEL_BACKENDS = ("local", "dask")
CLUSTERS = ("slurm",)


def validate_parallel(cfg: DictConfig) -> None:
    """The backend, its keys, and that what it needs is installed (found without importing it)."""
    import importlib.util

    p = cfg.parallel
    require_choice("parallel.backend", p.backend, PARALLEL_BACKENDS)
    tls = {key: value for key, value in p.security.items() if value is not None}
    if p.backend == "local":
        dask_keys = [("address", p.address), ("cluster", p.cluster), *(("security." + k, v) for k, v in tls.items())]
        for key, value in dask_keys:
            if value is not None:
                raise ConfigError(f"parallel.{key}", value, "it is parallel=dask's; add parallel=dask")
        return
    validate_security(tls, p.address)
    if p.cluster is not None:
        require_choice("parallel.cluster", p.cluster, CLUSTERS)
    if p.address is not None and not (isinstance(p.address, str) and p.address.strip()):
        raise ConfigError("parallel.address", p.address, "a scheduler's address (tcp://host:8786), or null")
    require_positive(cfg, "parallel.timeout", integer=False)
    if not isinstance(p.retries, int) or p.retries < 0:
        raise ConfigError("parallel.retries", p.retries, "it must be a non-negative integer")
    for key in ("cores", "maximum_jobs"):
        require_positive(cfg, f"parallel.slurm.{key}", integer=True)
    if not 0 <= p.slurm.minimum_jobs <= p.slurm.maximum_jobs:
        raise ConfigError("parallel.slurm.minimum_jobs", p.slurm.minimum_jobs,
                          "between 0 and parallel.slurm.maximum_jobs")
    needed = ["distributed"] + (["dask_jobqueue"] if p.cluster == "slurm" and p.address is None else [])
    if missing := [name for name in needed if importlib.util.find_spec(name) is None]:
        raise ConfigError("parallel", "dask", f"{missing[0]} is not installed: {CLUSTER_EXTRA}")


def validate_security(tls: dict, address) -> None:
    """parallel.security: the CA and a certificate (the key may be in it), existing files, for a tls:// scheduler."""
    if tls and not {"ca_file", "cert"} <= tls.keys():
        missing = "ca_file" if "ca_file" not in tls else "cert"
        raise ConfigError(f"parallel.security.{missing}", None, "TLS needs the CA's certificate and this client's")
    for key, path in tls.items():
        if not Path(str(path)).expanduser().is_file():
            raise ConfigError(f"parallel.security.{key}", path, "no such file")
    if tls and address is not None and not str(address).startswith("tls://"):
        raise ConfigError("parallel.address", address, "parallel.security is for a tls:// scheduler address")


def validate_scoring(cfg: DictConfig) -> None:
    """The scoring rules (docs/model.md#scoring)."""
    s = cfg.scoring
    require_choice("scoring.gesture_window", s.gesture_window, GESTURE_WINDOWS)
    threshold = s.word_threshold
    if not (isinstance(threshold, (int, float)) and not isinstance(threshold, bool) and 0 < threshold < 1):
        raise ConfigError("scoring.word_threshold", threshold,
                          "it must lie in (0, 1): a number unit's sigmoid output exceeds it to count as a word")
    require_choice("scoring.word_rule", s.word_rule, WORD_RULES)
    require_choice("scoring.gesture_prototypes", s.gesture_prototypes, GESTURE_PROTOTYPES)
    if s.word_rule != "most_active" and cfg.numbers.encoding != "one_hot":
        raise ConfigError("scoring.word_rule", s.word_rule,
                          "every_unit reads one-hot words; phonetic words are read as the nearest word (most_active)")
    tolerance = s.gesture_tolerance
    if tolerance is not None and not (isinstance(tolerance, (int, float)) and not isinstance(tolerance, bool)
                                      and 0 < tolerance <= 1):
        raise ConfigError("scoring.gesture_tolerance", tolerance, "null (the nearest prototype) or a number in (0, 1]: "
                          "the share of the distance from the target's prototype to its nearest other prototype")
    for key in ("empty_set", "trigger_off"):
        if not isinstance(s[key], bool):
            raise ConfigError(f"scoring.{key}", s[key], "true or false")


def prepare_engine(cfg: DictConfig) -> None:
    """Build what the chosen engine needs (the compiled core, once per machine), after validate and
    before anything is trained or written: a missing compiler is a config error naming the way out."""
    if cfg.train.engine != "compiled":
        return
    from countgrid.engines.compiled import CompileError, library

    try:
        library()
    except CompileError as err:
        raise ConfigError("train.engine", "compiled", str(err)) from None


# A name that becomes part of file names and keys (networks.npz's `cell/repetition/parameter`, the
# search's `study<name>` files): letters, digits and _ . - only.
NAME = re.compile(r"[A-Za-z0-9_.-]+")
# What a claim's group may select its repetitions by (columns of results.csv).
GROUP_KEYS = ("cell", "gesture_pad", "study")


def require_name(key: str, value) -> None:
    if not (isinstance(value, str) and NAME.fullmatch(value)):
        raise ConfigError(key, value, "a name of letters, digits and _ . - (it becomes part of file names)")


def require_study(cfg: DictConfig, choices: dict) -> None:
    """A study chosen (+study=mine) whose file declares no `study:` block would run the default condition."""
    if choices.get("study") and cfg.get("study") is None:
        raise ConfigError("study", choices["study"], f"study/{choices['study']}.yaml declares no study (a `study:` "
                          "block with name and cells, under `# @package _global_`)")


def validate_study(cfg: DictConfig) -> None:
    """A study's name, stages, claims, cells and the values a search found for them."""
    require_name("study.name", cfg.study.get("name"))
    cells = cfg.study.get("cells")
    if not isinstance(cells, DictConfig) or len(cells) == 0:
        raise ConfigError("study.cells", cells, "a non-empty mapping of cell name -> cell")
    stages = cfg.study.get("stages") or {}
    validate_stage2(cfg, stages)
    for name, stage in stages.items():
        key = f"study.stages.{name}"
        validate_condition(key, stage, STAGE_KEYS)
        require_choice(f"{key}.data", stage.get("data"), STAGE_DATA)
        for part, integer in (("hidden", True), ("lr", False), ("length", True)):
            require_positive(cfg, f"{key}.{part}", integer)
        validate_paper(f"{key}.paper", stage.get("paper"))
    validate_claims(cfg.study.get("claims") or [])
    for name, cell in cells.items():
        key = f"study.cells.{name}"
        require_name(key, name)
        validate_condition(f"{key}.condition", cell_condition(cfg, name, cell)[1])
        for stage in cell.get("pretrain") or []:
            require_choice(f"{key}.pretrain", stage, tuple(stages) or ("(no stages declared)",))
        if not cell.get("pretrain"):
            require_positive(cfg, f"{key}.hidden", integer=True)
        require_positive(cfg, f"{key}.lr", integer=False)
        if cell.get("sub_epochs") is not None:
            require_positive(cfg, f"{key}.sub_epochs", integer=True)
        if cell.get("tau") is not None:
            require_tau(cfg, f"{key}.tau")
        validate_paper(f"{key}.paper", cell.get("paper"))
    validate_tuned(cfg, cells)


def validate_stage2(cfg: DictConfig, stages) -> None:
    """Study 2's stage2 block: the stages' order in a pre-trained network, and the rates a cell can take
    (checked before any cell's lr reads them)."""
    node = cfg.study.get("stage2")
    if node is None:
        return
    if not isinstance(node, DictConfig) or (unknown := set(node) - {"order", "lr", "rates", "stage_networks"}):
        raise ConfigError("study.stage2" + (f".{sorted(unknown)[0]}" if isinstance(node, DictConfig) else ""),
                          node, "a mapping with order, lr, rates and stage_networks")
    if node.get("stage_networks") is not None:
        require_choice("study.stage2.stage_networks", node.stage_networks, STAGE_NETWORKS)
    order = node.get("order")
    if order is not None:
        for stage in order if isinstance(order, ListConfig) else []:
            require_choice("study.stage2.order", stage, tuple(stages) or ("(no stages declared)",))
        if not isinstance(order, ListConfig) or len(set(order)) != len(order):
            raise ConfigError("study.stage2.order", order, f"a list of the study's stages, each once: "
                              f"{', '.join(stages)}")
    if node.get("lr") is not None:
        require_positive(cfg, "study.stage2.lr", integer=False)
    rates = node.get("rates")
    if rates is not None:
        if not isinstance(rates, DictConfig) or len(rates) == 0:
            raise ConfigError("study.stage2.rates", rates, "a mapping of rate name -> learning rate")
        for key, choice in (cfg.get("pretrained_lr") or {}).items():
            require_choice(f"pretrained_lr.{key}", choice, tuple(rates))


def _mean_sd(key: str, value) -> None:
    """A published value: [mean, SD] in percent, or null where the paper gives none."""
    def number(v) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

    if value is None:
        return
    if not (isinstance(value, ListConfig) and len(value) == 2 and all(number(v) for v in value) and value[1] >= 0):
        shown = OmegaConf.to_container(value) if isinstance(value, (DictConfig, ListConfig)) else value
        raise ConfigError(key, shown, "[mean, SD]: two numbers (percent, SD >= 0), or null where the paper gives none")


def validate_paper(key: str, node) -> None:
    """A cell's or stage's published values: measure -> [mean, SD] | null, or one per padding
    ({stay: [...], base: [...]})."""
    if node is None:
        return
    if not isinstance(node, DictConfig):
        raise ConfigError(key, OmegaConf.to_container(node) if isinstance(node, ListConfig) else node,
                          f"a mapping of measure ({', '.join(MEASURES)}) -> [mean, SD], or null")
    for measure, value in node.items():
        require_choice(key, measure, MEASURES)
        if isinstance(value, DictConfig):
            for pad, pair in value.items():
                require_choice(f"{key}.{measure}", pad, GESTURE_PADS)
                _mean_sd(f"{key}.{measure}.{pad}", pair)
        else:
            _mean_sd(f"{key}.{measure}", value)


def validate_claims(claims) -> None:
    """Each claim: an id of its own, a measure, what is expected at which level, two different groups."""
    ids = set()
    for i, claim in enumerate(claims):
        key = f"study.claims[{i}]"
        if not claim.get("id"):
            raise ConfigError(f"{key}.id", claim.get("id"), "each claim needs an id of its own, e.g. count_c8_gt_c1")
        if claim.id in ids:
            raise ConfigError(f"{key}.id", claim.id, "another claim has this id; each claim's is its own")
        ids.add(claim.id)
        require_choice(f"{key}.measure", claim.get("measure"), MEASURES)
        require_choice(f"{key}.expect", claim.get("expect"), LEVELS)
        require_choice(f"{key}.source", claim.get("source", "user"), CLAIM_SOURCES)
        if not (isinstance(claim.get("alpha"), float) and 0 < claim.alpha < 1):
            raise ConfigError(f"{key}.alpha", claim.get("alpha"), "a significance level between 0 and 1")
        if claim.get("paper_p") is not None and not 0 <= claim.paper_p <= 1:
            raise ConfigError(f"{key}.paper_p", claim.paper_p, "the p the paper reports: a number in [0, 1], or null")
        for group in ("a", "b"):
            node = claim.get(group)
            if not isinstance(node, DictConfig) or "cell" not in node:
                raise ConfigError(f"{key}.{group}", node, "a mapping naming at least a cell")
            for part, value in node.items():
                require_choice(f"{key}.{group}", part, GROUP_KEYS)
                if not isinstance(value, (str, int)) or isinstance(value, bool):
                    raise ConfigError(f"{key}.{group}.{part}", value, "one name (a cell, a padding or a study)")
            if node.get("gesture_pad") is not None:
                require_choice(f"{key}.{group}.gesture_pad", node.gesture_pad, GESTURE_PADS)
        if claim.a == claim.b:
            raise ConfigError(f"{key}.b", OmegaConf.to_container(claim.b), "the same group as a; a claim compares two")


def validate_tuned(cfg: DictConfig, cells) -> None:
    """hparams=tuned: what a search wrote (sweeps/hparams/), for cells of this study."""
    tuned_key = f"tuned.study{cfg.study.name}.cells"
    try:
        tuned = OmegaConf.select(cfg, tuned_key)
    except Exception:  # noqa: BLE001 - a node on the way is not a mapping (tuned: is free-form)
        raise ConfigError(f"tuned.study{cfg.study.name}", OmegaConf.select(cfg, f"tuned.study{cfg.study.name}"),
                          "a mapping cells: {cell: {lr, hidden}}, as countgrid.tune writes it") from None
    if tuned is None:
        return
    if not isinstance(tuned, DictConfig):
        raise ConfigError(tuned_key, tuned, "a mapping of cell -> {lr, hidden}, as countgrid.tune writes it")
    for name, found in tuned.items():
        require_choice(f"{tuned_key}", name, tuple(cells))
        if not isinstance(found, DictConfig) or set(found) - {"lr", "hidden"}:
            raise ConfigError(f"{tuned_key}.{name}", found, "a mapping with lr and/or hidden")
        for part, integer in (("lr", False), ("hidden", True)):
            if part in found:
                require_positive(cfg, f"{tuned_key}.{name}.{part}", integer)
