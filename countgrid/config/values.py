"""One key's value checked by its key: a positive number, a time constant, one of a list, a name. These are
the bricks every other check is built from (the run's, a study's, the robot table's choices), so they sit
below all of them and import nothing of the package; a ConfigError they raise names the key it is about."""

from __future__ import annotations

import math
import re

from omegaconf import DictConfig, OmegaConf

from countgrid.errors import ConfigError

# The paddings of the gesture output: gesture_pad.name, and what a published value or a claim may name.
GESTURE_PADS = ("stay", "base")


def is_number(value) -> bool:
    """A finite int or float (not a bool, which Python counts as an int)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def require_positive(cfg: DictConfig, key: str, integer: bool) -> None:
    value = OmegaConf.select(cfg, key)
    ok = is_number(value) and value > 0
    if integer:
        ok = ok and float(value).is_integer()
    if not ok:
        raise ConfigError(key, value, f"it must be a positive {'integer' if integer else 'finite number'}")


def require_tau(cfg: DictConfig, key: str) -> None:
    """A leaky unit's time constant: a finite number >= 1 (1: the discrete-time unit)."""
    value = OmegaConf.select(cfg, key)
    if not (is_number(value) and value >= 1):
        raise ConfigError(key, value, "a time constant is a finite number >= 1 (1: today's discrete-time units)")


def require_choice(key: str, value, allowed) -> None:
    if value not in allowed:
        raise ConfigError(key, value, f"allowed values: {', '.join(map(str, allowed))}")


# A name that becomes part of file names and keys (networks.npz's `cell/repetition/parameter`, the
# search's `study<name>` files): letters, digits and _ . - only.
NAME = re.compile(r"[A-Za-z0-9_.-]+")


def require_name(key: str, value) -> None:
    if not (isinstance(value, str) and NAME.fullmatch(value)):
        raise ConfigError(key, value, "a name of letters, digits and _ . - (it becomes part of file names)")
