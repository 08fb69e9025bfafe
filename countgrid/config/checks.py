"""validate: every check of a run's values made before anything is trained or written (the keys the schema
does not know, interpolations, ranges, choices and the rules between keys, the scoring rules, the parallel
backend), then the study's (countgrid.config.study) and the files the config names (countgrid.config.inputs);
and prepare_engine, what the chosen engine needs built once validate has passed. At the top of the package:
it calls all the others, and none of them calls it."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from omegaconf import DictConfig, ListConfig, OmegaConf

from countgrid.choices import (
    ACTIVATIONS,
    ADAM_EPS_FORMS,
    CLUSTER_EXTRA,
    DTYPES,
    GESTURE_PROTOTYPES,
    GESTURE_WINDOWS,
    LOOP_FEEDS,
    LOOP_GRADIENTS,
    LOOP_STARTS,
    LOSSES,
    MAX_OUTPUTS,
    RECURRENT_INITS,
    WORD_RULES,
)
from countgrid.config.inputs import check_camera, robot_table, vocabulary
from countgrid.config.study import validate_condition, validate_stage2, validate_study
from countgrid.config.values import GESTURE_PADS, require_choice, require_positive, require_tau
from countgrid.engines import ENGINES
from countgrid.errors import ConfigError, InputError
from countgrid.model.words import ENCODINGS

VISUAL_SOURCES = ("ideal", "camera")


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
