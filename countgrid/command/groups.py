"""The config groups a command has: those its defaults lists name and the options on its search path
(conf/, sweeps/, hydra.searchpath). The preflight and the --help text both ask."""

from __future__ import annotations

import functools
from pathlib import Path

from omegaconf import DictConfig

from countgrid.config import CONF_DIR


def group_options(group: str, config_name: str) -> list[str]:
    """The options of a config group on the command's search path (sweeps/ and hydra.searchpath too)."""
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    with initialize_config_dir(config_dir=CONF_DIR, version_base=None, job_name=config_name):
        return sorted(GlobalHydra.instance().config_loader().get_group_options(group))


def default_groups(config_name: str) -> dict[str, bool]:
    """The config groups a command's defaults lists name, its own file's and those of the configs it starts
    from (conf/tune.yaml's `config`), each with whether it is optional (`optional hparams: null`)."""
    return dict(_default_groups(config_name))


@functools.cache
def _default_groups(config_name: str) -> dict[str, bool]:
    import yaml

    path = Path(CONF_DIR) / f"{config_name}.yaml"
    # read once a process, with libyaml's loader (--help, the preflight and the help's groups all ask)
    loaded = yaml.load(path.read_bytes(), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader)) \
        if path.is_file() else None
    groups = {}
    for entry in (loaded or {}).get("defaults") or []:
        if isinstance(entry, str) and entry != "_self_" and "/" not in entry:
            groups.update(default_groups(entry))
        elif isinstance(entry, dict):
            groups.update({str(key).split()[-1]: str(key).startswith("optional ") for key in entry})
    return groups


def search_repository(cfg: DictConfig):
    """Hydra's config repository of the search path `cfg` was composed with (its hydra.searchpath too), inside
    the initialize context it was composed in."""
    import copy

    from hydra.core.global_hydra import GlobalHydra

    loader = GlobalHydra.instance().config_loader()
    repo = loader.repository
    if cfg.hydra.searchpath:  # as Hydra adds them: before the structured configs, the last source
        search_path = copy.deepcopy(loader.get_search_path())
        schema = search_path.get_path().pop(-1)
        for path in cfg.hydra.searchpath:
            search_path.append(provider="hydra.searchpath", path=path)
        search_path.append(schema.provider, schema.path)
        repo.initialize_sources(search_path)
    return repo
