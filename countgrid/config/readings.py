"""The readings (docs/readings.md): which keys the shipped readings of the paper set (conf/reading/), the
values a run had for them as its records show them, and the scoring rules they choose. Apart from the
checks because a reading is recorded, not checked: the report and the fit read these of any run, old ones
too, without validating its config."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from omegaconf import DictConfig, OmegaConf

from countgrid.paths import CONF_DIR

if TYPE_CHECKING:
    from countgrid.model.scoring import Rules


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
