"""`python -m countgrid.tune` (and `countgrid-tune`): the learning rate and hidden size searched per cell."""

from __future__ import annotations

from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from countgrid.command.cli import command
from countgrid.tune.results import write_results
from countgrid.tune.search import search


@command("tune")
def main(cfg: DictConfig) -> None:
    """The `countgrid-tune` command (and `python -m countgrid.tune`)."""
    hc = HydraConfig.get()
    out = Path(hc.runtime.output_dir)
    write_results(cfg, search(cfg, out, dict(hc.runtime.choices)), out)


if __name__ == "__main__":
    main()
