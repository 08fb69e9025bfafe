"""The config: where the configs live (CONF_DIR), the schema they compose against (countgrid.config.schema),
every check of the values made before anything is trained (validate), the files a config names (the
gesture table, a cell's condition, the number words, the camera) and the readings' keys. The command line
itself (`+study=1`, the files a command composes, exit codes) is countgrid.command.cli's.

This module is the package's interface and holds no code: each name is re-exported from the module that
defines it, so that `from countgrid.config import validate` keeps working; the modules, bottom to top:
values (one key's value), readings, inputs (the files), study (conditions and a study's block), checks
(validate)."""

from countgrid.config.checks import prepare_engine, validate
from countgrid.config.inputs import (
    camera_maps,
    cell_condition,
    condition_folders,
    gesture_table,
    gesture_table_name,
    robot_description,
    robot_table,
    vocabulary,
)
from countgrid.config.readings import READINGS_DIR, SENSITIVITY_KEYS, reading_keys, reading_settings, scoring_rules
from countgrid.config.schema import default_workers
from countgrid.config.study import require_study
from countgrid.errors import ConfigError
from countgrid.paths import CONF_DIR, INSTALLED, sweeps_dir

__all__ = [
    "CONF_DIR", "INSTALLED", "READINGS_DIR", "SENSITIVITY_KEYS", "ConfigError", "camera_maps", "cell_condition",
    "condition_folders", "default_workers", "gesture_table", "gesture_table_name", "prepare_engine", "reading_keys",
    "reading_settings", "require_study", "robot_description", "robot_table", "scoring_rules", "sweeps_dir", "validate",
    "vocabulary",
]
