"""The files a config names, read and checked: the gesture table (a robot table of the gestures.robot
choices, or gestures.table), a study cell's condition file, the phonetic number words, the robot and its
camera. Each reads what the run will use, so that a bad file is a config error naming its key before
anything is trained; each is cached or cheap, as validate and the run both ask for them. The rules between
keys are the checks' (countgrid.config.checks); these only open what the keys point at."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import TYPE_CHECKING

from omegaconf import DictConfig, OmegaConf

from countgrid.config.values import require_choice
from countgrid.errors import ConfigError
from countgrid.model.words import Vocabulary, WordsError, load, table_path
from countgrid.paths import CONF_DIR, sweeps_dir

if TYPE_CHECKING:
    from countgrid.model.data import GestureTable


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
