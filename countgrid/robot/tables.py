"""`python -m countgrid.robot.tables [output=DIR] [robot.<key>=...]`: write the gesture table of every
shipped combination of the robot's open choices (conf/robot_variants.yaml; variants.combinations), named by
the values of every choice (variants.table_name); `output=countgrid/robot/tables` refreshes the shipped ones."""

from __future__ import annotations

import logging
from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from countgrid.command.cli import command
from countgrid.config import ConfigError
from countgrid.files import folder_problem

log = logging.getLogger("countgrid.robot.tables")


@command("robot_gestures")
def main(cfg: DictConfig) -> None:
    out = Path(cfg.output) if cfg.output else Path(HydraConfig.get().runtime.output_dir)
    if (why := folder_problem(out)) is not None:
        raise ConfigError("output", cfg.output, f"a folder that can be written (it is made if missing): {why}")
    from tqdm import tqdm

    from countgrid.robot import variants

    if not variants.is_default(cfg.variant):  # it would be ignored: every combination is written
        changed = variants.changed(cfg.variant)
        raise ConfigError(f"variant.{changed}", cfg.variant[changed],
                          "this command writes every combination; one is python -m countgrid.robot's variant.*")
    from countgrid.robot.gestures import point, write_table
    from countgrid.robot.variants import explained_line

    out.mkdir(parents=True, exist_ok=True)
    for picked in tqdm(variants.combinations(), desc="robot tables"):
        pointing = point(variants.apply(cfg.robot, picked), render=False)
        write_table(out / variants.table_name(picked), pointing)
        log.info("%s; worst reach error %.2f mm", explained_line(variants.table_name(picked), pointing.explained),
                 1000 * pointing.reach.hand_error_m.max())
    log.info("wrote %d tables to %s", len(variants.combinations()), out)


if __name__ == "__main__":
    main()
