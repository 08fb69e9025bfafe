"""The robot's open choices (conf/robot_variants.yaml) and the gesture table each combination ships.

The paper leaves open where the arm rests, where the target line is and which joint angles were stored
(docs/robot.md#7-what-the-paper-does-not-pin-down). Each choice names values that replace keys of the
robot config; the first value of every choice is the shipped robot, whose table is postures.csv. Every
other combination has its table in tables/, written by `python -m countgrid.robot.tables`, so that a run
reads a table (and keys its networks by that table's text) without simulating the arm.
"""

from __future__ import annotations

import functools
import itertools
from importlib import resources
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from countgrid.config import CONF_DIR

VARIANTS = Path(CONF_DIR) / "robot_variants.yaml"


@functools.lru_cache(maxsize=1)
def _choices() -> dict:
    return OmegaConf.to_container(OmegaConf.load(VARIANTS))


def choices() -> dict[str, list[str]]:
    """choice -> its values, the shipped robot's first."""
    return {name: list(values) for name, values in _choices().items()}


def defaults() -> dict[str, str]:
    return {name: values[0] for name, values in choices().items()}


def is_default(picked: dict) -> bool:
    return all(str(picked[name]) == value for name, value in defaults().items())


def apply(robot: DictConfig, picked: dict) -> DictConfig:
    """The robot config with each picked value's keys replaced (robot is not changed)."""
    return OmegaConf.merge(robot, *(_choices()[name][str(picked[name])] for name in choices()))


def table_name(picked: dict) -> str:
    """The shipped table's file name for a combination that is not the shipped robot's."""
    return "-".join(str(picked[name]) for name in choices()) + ".csv"


def table_text(picked: dict) -> str:
    """The text of the table a combination ships: postures.csv for the shipped robot, else tables/<name>."""
    files = resources.files("countgrid.robot")
    if is_default(picked):
        return files.joinpath("postures.csv").read_text()
    return files.joinpath("tables", table_name(picked)).read_text()


def combinations() -> list[dict[str, str]]:
    """Every combination but the shipped robot's, in a fixed order."""
    names = list(choices())
    every = (dict(zip(names, values)) for values in itertools.product(*choices().values()))
    return [picked for picked in every if not is_default(picked)]
