"""The robot's open choices (conf/robot_variants.yaml) and the gesture table of each combination.

The paper leaves open where the arm rests, where the target line is, how the arm went from one pointing to
the next, which joint angles were stored and how the PCA saw them
(docs/robot.md#7-what-the-paper-does-not-pin-down). Each choice names values that replace keys of the robot
config; the first value of every choice is the shipped robot, whose table is postures.csv. The tables in
tables/ (written by `python -m countgrid.robot.tables`) are every combination of the PRODUCT choices and each
other choice's values alone; a run reads one (and keys its networks by its text) without simulating the arm.
Any other combination is generated on its first use into the robot-table cache (cache_dir), named by a
digest of its robot config and of the code that generates it, so that a cached table is never stale.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import os
from importlib import resources
from pathlib import Path

import yaml
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from countgrid.errors import ConfigError
from countgrid.paths import CONF_DIR

VARIANTS = Path(CONF_DIR) / "robot_variants.yaml"
ROBOT = Path(CONF_DIR) / "robot" / "icub.yaml"
# the choices whose every combination ships (the tables the fit's first catalogue judged); each later
# choice ships its values alone, over the shipped robot
PRODUCT = ("base", "line_height", "line_centre", "record")
# the modules a table is computed by: their text is part of a generated table's cache name
GENERATORS = ("gestures.py", "kinematics.py", "simulation.py", "solver.py")


@functools.lru_cache(maxsize=1)
def _choices() -> dict:
    """The variants file, checked: each choice a mapping of values to the robot keys they replace."""
    where = "conf/robot_variants.yaml"
    try:
        loaded = OmegaConf.to_container(OmegaConf.load(VARIANTS))
    except (yaml.YAMLError, OSError, OmegaConfBaseException) as error:
        raise ConfigError(where, str(VARIANTS), f"cannot be read ({error})".splitlines()[0]) from None
    robot = OmegaConf.load(ROBOT)
    OmegaConf.set_struct(robot, True)
    if not isinstance(loaded, dict) or not loaded:
        raise ConfigError(where, str(VARIANTS), "it must map each choice to its values")
    for name, values in loaded.items():
        if not isinstance(values, dict) or not values:
            raise ConfigError(f"{where}: {name}", values,
                              "a choice maps each of its values to the robot keys it replaces")
        for value, keys in values.items():
            if keys is not None and not isinstance(keys, dict):
                raise ConfigError(f"{where}: {name}.{value}", keys,
                                  "a mapping of conf/robot/icub.yaml keys ({} for none)")
            try:
                OmegaConf.merge(robot, keys or {})
            except OmegaConfBaseException as error:
                raise ConfigError(f"{where}: {name}.{value}", keys, f"not keys of conf/robot/icub.yaml ({error})"
                                  .splitlines()[0]) from None
            values[value] = keys or {}
    if missing := [n for n in PRODUCT if n not in loaded]:
        raise ConfigError(where, str(VARIANTS), f"it lacks the choice(s) {', '.join(missing)}")
    return loaded


def choices() -> dict[str, list[str]]:
    """choice -> its values, the shipped robot's first."""
    return {name: [str(v) for v in values] for name, values in _choices().items()}


def defaults() -> dict[str, str]:
    return {name: values[0] for name, values in choices().items()}


def is_default(picked: dict) -> bool:
    return all(str(picked[name]) == value for name, value in defaults().items())


def changed(picked: dict) -> str:
    """The first choice picked away from the shipped robot (the key an error names)."""
    return next((n for n, v in defaults().items() if str(picked[n]) != v), next(iter(defaults())))


def apply(robot: DictConfig, picked: dict) -> DictConfig:
    """The robot config with each picked value's keys replaced (robot is not changed)."""
    return OmegaConf.merge(robot, *(_choices()[name][str(picked[name])] for name in choices()))


def table_name(picked: dict) -> str:
    """A table's file name: the values of every choice, in the variants file's order."""
    return "-".join(str(picked[name]) for name in choices()) + ".csv"


def combinations() -> list[dict[str, str]]:
    """The shipped tables' combinations in a fixed order: every combination of the PRODUCT choices (the
    others at the shipped robot's), then each other choice's values alone; the shipped robot's is not one."""
    names, base = list(choices()), defaults()
    every = [{**base, **dict(zip(PRODUCT, values))}
             for values in itertools.product(*(choices()[n] for n in PRODUCT))]
    every += [{**base, name: value} for name in names if name not in PRODUCT for value in choices()[name][1:]]
    return [picked for picked in every if not is_default(picked)]


def is_shipped(picked: dict) -> bool:
    return is_default(picked) or {n: str(picked[n]) for n in choices()} in combinations()


def explained(text: str) -> list[float]:
    """The explained variance ratios a table's header records (write_table), [] if it records none."""
    header = text.split("\n", 1)[0]
    if "explained variance:" not in header:
        return []
    ratios = header.split("explained variance:", 1)[1].split("; total")[0]
    return [float(part.split()[1]) for part in ratios.split(",")]


def shipped_tables() -> list[tuple[str, str]]:
    """Every shipped table's (name, text): postures.csv first, then tables/ in combinations' order."""
    files = resources.files("countgrid.robot")
    return [("postures.csv", files.joinpath("postures.csv").read_text())] + [
        (table_name(p), files.joinpath("tables", table_name(p)).read_text()) for p in combinations()]


def cache_dir() -> Path:
    """Where generated tables are kept: $COUNTGRID_ROBOT_CACHE, else the user's cache folder
    ($XDG_CACHE_HOME or ~/.cache)/countgrid/robot-tables. A table depends on its robot config and the code
    alone, not on the run, the checkout or where a command runs: every run on the machine shares it."""
    if os.environ.get("COUNTGRID_ROBOT_CACHE"):
        return Path(os.environ["COUNTGRID_ROBOT_CACHE"]).resolve()
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "countgrid" / "robot-tables"


def robot_config(picked: dict) -> DictConfig:
    return apply(OmegaConf.load(ROBOT), picked)


def cache_name(picked: dict) -> str:
    """<table name without .csv>-<digest of the robot config and the generating code>.csv"""
    digest = hashlib.sha256(OmegaConf.to_yaml(robot_config(picked), sort_keys=True).encode())
    code = resources.files("countgrid.robot")
    for module in GENERATORS:
        digest.update(code.joinpath(module).read_bytes())
    return f"{table_name(picked)[:-4]}-{digest.hexdigest()[:16]}.csv"


def table_path(picked: dict) -> Path:
    """The table of a combination: postures.csv, a shipped table, or the cached one (generated if missing)."""
    files = Path(str(resources.files("countgrid.robot")))
    if is_default(picked):
        return files / "postures.csv"
    if is_shipped(picked):
        return files / "tables" / table_name(picked)
    path = cache_dir() / cache_name(picked)
    if not path.is_file():
        generate(picked, path)
    return path


def generate(picked: dict, path: Path) -> None:
    """Solve and simulate a combination's pointings and write its table at path (seconds)."""
    key = f"gestures.robot.{changed(picked)}"
    try:
        from countgrid.robot.gestures import point, write_table

        pointing = point(robot_config(picked), render=False)
    except ImportError as error:
        raise ConfigError(key, picked[changed(picked)], f"this combination has no shipped table and generating it "
                          f"needs the robot's simulator ({error})") from None
    except (RuntimeError, ValueError) as error:
        raise ConfigError(key, picked[changed(picked)], f"this combination's table cannot be generated: {error}") \
            from None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_table(path, pointing)
    except OSError as error:
        raise ConfigError(key, picked[changed(picked)], f"its generated table cannot be kept in {path.parent} "
                          f"({error.strerror or error}; set COUNTGRID_ROBOT_CACHE to a writable folder)") from None


PAPER_EXPLAINED = 0.97  # Model outputs: "These 3 components carry more than 97% of the total statistical information"


def explained_line(name: str, explained) -> str:
    """A table's explained variance beside the paper's, naming a table that contradicts it."""
    total = float(sum(explained))
    verdict = "as the paper's" if total > PAPER_EXPLAINED else "CONTRADICTS the paper's"
    return (f"{name}: PCA explained variance of {len(explained)} components {100 * total:.2f} % "
            f"({', '.join(f'{100 * r:.2f}' for r in explained)}), {verdict} \"more than 97 %\"")
