"""`python -m countgrid.bench --visual`: what the camera's visual maps (visual=camera) cost against the ideal
map, in the data of a population's sub-epochs and in its training, both timed in the same command. A
benchmark of its own beside the trainers' (countgrid.bench.speed): it answers whether visual=camera slows
a run, not how fast the trainer is."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import TYPE_CHECKING

from countgrid.runs import keys

if TYPE_CHECKING:
    from countgrid.model.data import GestureTable, Layout
    from countgrid.model.network import Architecture


def _data_seconds(layout: Layout, table: GestureTable, arch: Architecture, count: int) -> float:
    """Seconds to draw and lay out `count` sub-epochs for a population of 15, as the training loop does."""
    import torch

    from countgrid.engines.backprop import Inputs
    from countgrid.model.data import SubEpochStream

    def run():
        parts = [SubEpochStream(keys.stream(f"c1/{k}", "train"), layout, 500).take(count) for k in range(15)]
        Inputs.of_sub_epochs(arch, parts, layout, table, torch.float32)

    run()
    t0 = time.perf_counter()
    run()
    return time.perf_counter() - t0


def visual_cost(table: GestureTable, layout: Layout, count: int) -> None:
    """`--visual`: the camera map (visual=camera) against the ideal map, per sub-epoch of a population."""
    import torch
    from omegaconf import OmegaConf

    from countgrid.config import CONF_DIR, robot_description
    from countgrid.model.network import Architecture
    from countgrid.robot.camera import bank
    from countgrid.runs.training import Job, Optimiser, train_population

    torch.set_num_threads(1)
    arch = Architecture(("trigger", "visual"), ("numbers",), False, 68)
    camera = OmegaConf.load(Path(CONF_DIR) / "visual" / "camera.yaml")
    harder = OmegaConf.merge(camera, {"scene": {"size": 0.005, "jitter": 0.002}, "camera": {"noise": 0.05}})
    ideal = _data_seconds(layout, table, arch, count)
    job = Job("c1", arch, layout, Optimiser(0.005), count, 0, tuple(range(15)))
    train = {}
    print(f"visual input, a population of 15 (c1), {count} sub-epochs; seconds per 1000 sub-epochs:")
    print(f"  ideal map: data {ideal * 1000 / count:.3f}")
    for label, visual in (("camera", camera), ("camera, jitter 2 mm and noise 0.05", harder)):
        t0 = time.perf_counter()
        maps, info = bank(robot_description(), visual)
        built = time.perf_counter() - t0
        seen = dataclasses.replace(layout, camera=maps)
        data = _data_seconds(seen, table, arch, count)
        print(f"  {label}: data {data * 1000 / count:.3f} (ratio to the ideal map {data / ideal:.2f}x); built once "
              f"per run in {built:.2f} s ({info['renders']} renders), largest error {info['largest_error']:.2g}")
        for name, lay in (("ideal", layout), (label, seen)):
            if name not in train:
                t0 = time.perf_counter()
                train_population(dataclasses.replace(job, layout=lay), table)
                train[name] = time.perf_counter() - t0
        print(f"  training with it: {train[label] * 1000 / count:.3f} against the ideal map's "
              f"{train['ideal'] * 1000 / count:.3f} (ratio {train[label] / train['ideal']:.2f}x)")
