"""Where countgrid's own files are: the configs (conf/), the searches' findings (sweeps/). A leaf: every
package may ask, whatever its floor (the robot's tables, the config's checks, the commands)."""

from __future__ import annotations

import os
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
# A wheel carries the configs inside the package; a source checkout (editable install) has them at ./conf.
INSTALLED = (PACKAGE / "conf").is_dir()
CONF_DIR = str(PACKAGE / "conf") if INSTALLED else str(PACKAGE.parent / "conf")


def sweeps_dir() -> str:
    """Where searches write what they found (hparams/tuned*.yaml), a folder on Hydra's search path:
    $COUNTGRID_SWEEPS, else the project's sweeps/ in a source checkout, else ./sweeps where the command
    runs (an installed package is no place to write)."""
    if os.environ.get("COUNTGRID_SWEEPS"):
        return str(Path(os.environ["COUNTGRID_SWEEPS"]).resolve())
    return str(Path.cwd() / "sweeps") if INSTALLED else str(PACKAGE.parent / "sweeps")
