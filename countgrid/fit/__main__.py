"""`python -m countgrid.fit` (and `countgrid-fit`): readings of the paper searched and judged."""

from __future__ import annotations

from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from countgrid.command.cli import command
from countgrid.config import validate
from countgrid.errors import ConfigError
from countgrid.fit.search import Search


@command("fit")
def main(cfg: DictConfig) -> None:
    """The `countgrid-fit` command (and `python -m countgrid.fit`)."""
    hc = HydraConfig.get()
    base = [o for o in hc.overrides.task if not o.lstrip("+~").startswith(("fit", "hydra"))]
    if any(o.lstrip("+~").startswith("study") for o in base):
        raise ConfigError("study", next(o for o in base if o.lstrip("+~").startswith("study")),
                          "the fit runs the studies its split needs (Study 1, Study 2 under stay and base); "
                          "leave +study out")
    validate(cfg)
    from countgrid.runs.training import remembered_outputs

    with remembered_outputs():  # the trials score the same stored networks under many rules
        search = Search(cfg, base)
        try:
            search.run(Path(hc.runtime.output_dir))
        finally:  # a stopped fit, too, gives up its mark on the store: a prune beside it then keeps no more
            if search.evaluations.store is not None:
                search.evaluations.store.close()


if __name__ == "__main__":
    main()
