"""Hydra's way of adding to the config search path (a SearchPathPlugin, found in the `hydra_plugins`
namespace): countgrid's commands, and tests composing countgrid's configs, see the folder where
searches write what they found (config.sweeps_dir(): sweeps/hparams/ as the `hparams` group)."""

from pathlib import Path

from hydra.core.config_search_path import ConfigSearchPath
from hydra.plugins.search_path_plugin import SearchPathPlugin


class CountgridSweeps(SearchPathPlugin):
    def manipulate_search_path(self, search_path: ConfigSearchPath) -> None:
        try:
            from countgrid.paths import CONF_DIR, sweeps_dir
        except ImportError:  # a countgrid that cannot be imported must not stop other Hydra apps
            return

        # only for countgrid's own configs: other Hydra apps in the same environment are left alone
        ours = Path(CONF_DIR).resolve()
        if any(e.path and Path(e.path.split("://")[-1]).resolve() == ours for e in search_path.get_path()):
            search_path.append(provider="countgrid-sweeps", path=f"file://{sweeps_dir()}")
