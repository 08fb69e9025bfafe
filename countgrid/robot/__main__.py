"""`python -m countgrid.robot [robot.<key>=...] [visual.<key>=...] [output=DIR]`: regenerate the gesture
table and its picture, and draw what the robot's eye sees of a scene (scene.png, visual=camera)."""

from __future__ import annotations

import logging
from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from countgrid.command.cli import command
from countgrid.config import ConfigError
from countgrid.files import folder_problem, write_atomic
from countgrid.robot.variants import explained_line

log = logging.getLogger("countgrid.robot")
# the robot keys that name a way of making the table, and their values (conf/robot/icub.yaml)
ROBOT_CHOICES = {
    "record": ("simulated", "solver"),  # the joints read back from the simulated arm, or the solver's
    "targets.spacing": ("ends", "cells"),
    "solver.start": ("base", "previous"),
    "pca_scaling": ("centred", "standardised"),
    "pca_fit": ("postures", "targets"),
}


def variant_robot(cfg: DictConfig) -> DictConfig:
    """The robot config with the command's `variant` choices applied, each checked."""
    from countgrid.robot import variants

    for name, values in variants.choices().items():
        if str(cfg.variant[name]) not in values:
            raise ConfigError(f"variant.{name}", cfg.variant[name], f"allowed values: {', '.join(values)}")
    if unknown := set(cfg.variant) - set(variants.choices()):
        raise ConfigError(f"variant.{sorted(unknown)[0]}", None, f"allowed keys: {', '.join(variants.choices())}")
    robot = variants.apply(cfg.robot, cfg.variant)
    for key, values in ROBOT_CHOICES.items():
        if (value := OmegaConf.select(robot, key)) not in values:
            raise ConfigError(f"robot.{key}", value, f"allowed values: {', '.join(values)}")
    return robot


@command("robot_gestures")
def main(cfg: DictConfig) -> None:
    """The `countgrid-robot` command (and `python -m countgrid.robot`)."""
    out = Path(cfg.output) if cfg.output else Path(HydraConfig.get().runtime.output_dir)
    if (why := folder_problem(out)) is not None:
        raise ConfigError("output", cfg.output, f"a folder that can be written (it is made if missing): {why}")
    robot = variant_robot(cfg)
    # pybullet and matplotlib only here: --help and a config error end without them
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from countgrid.report import figures
    from countgrid.robot import variants
    from countgrid.robot.camera import EXAMPLE, SceneError, picture
    from countgrid.robot.gestures import point, write_table

    out.mkdir(parents=True, exist_ok=True)
    pointing = point(robot)
    write_table(out / "postures.csv", pointing)
    write_atomic(out / "reach.csv", lambda tmp: pointing.reach.to_csv(tmp, index=False, float_format="%.8f"))
    write_atomic(out / "pointing.png", lambda tmp: plt.imsave(tmp, pointing.picture, format="png"))
    log.info("%s", explained_line(f"{out / 'postures.csv'} (regenerated)", pointing.explained))
    for name, text in variants.shipped_tables():  # what every table a run can pick without generating one has
        log.info("shipped %s", explained_line(name, variants.explained(text)))
    log.info("worst reach error after simulation: %.2f mm (solver: %.2g mm)",
             1000 * pointing.reach.hand_error_m.max(), 1000 * pointing.reach.solver_error_m.max())
    objects = list(EXAMPLE) if cfg.scene_picture is None else [int(i) for i in cfg.scene_picture]
    try:
        image, mask, visual = picture(cfg.robot, cfg.visual, objects)
    except SceneError as error:
        raise ConfigError(error.key, OmegaConf.select(cfg, error.key), str(error)) from None
    figures.camera_scene(image, mask, visual, objects, out / "scene.png")
    log.info("wrote %s, %s, %s, %s", out / "postures.csv", out / "reach.csv", out / "pointing.png", out / "scene.png")


if __name__ == "__main__":
    main()
