"""`python -m countgrid.bench --dask`: how a study's time goes with the workers it is given.

Two things, in one command:
- `+study=1` trained on parallel=local and on parallel=dask (a LocalCluster of --n-jobs single-threaded
  workers) on the same machine, in turns (--rounds of each, the fastest kept), each starting its workers
  afresh as a user's command does, with nothing stored: the wall time of each, `dask/local:` their ratio,
  and whether the numbers are the same;
- the planner's makespan (planning.makespan over planning.cost, the populations split as a run splits them for
  that many workers) of Study 1 and of the whole paper (Study 1 and Study 2 under both paddings, each
  network once) on 1, 2, 8, 32 and 128 workers, as a share of one worker's. Pure arithmetic: nothing
  trains. `no barrier` hands every population out at once, as the dask backend does (a Stage 2
  population in fact waits for its own stages, so the truth lies between the two columns); `stages first`
  trains the stages before the cells, as the local backend does.
"""

from __future__ import annotations

import dataclasses
import time

WORKERS = (1, 2, 8, 32, 128)


def _composed(*overrides: str):
    from hydra import compose, initialize_config_dir

    from countgrid.config import CONF_DIR, schema

    schema.register()
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        return compose("config", list(overrides))


def _grid(cfg):
    from countgrid.config import gesture_table
    from countgrid.runs import grid

    table = gesture_table(cfg)
    return grid.settings(cfg, table), grid.cells(cfg), table


def _populations(grids: list, workers: int) -> tuple[list, list]:
    """The stage and cell populations of the grids (settings, cells) for `workers` workers, each network once."""
    from countgrid.runs import keys, planning
    stages, cells, seen = [], [], set()
    for settings, grid_cells in grids:
        for unit in planning.plan(dataclasses.replace(settings, n_jobs=workers), grid_cells):
            new = []
            for i, k in enumerate(unit.job.repetitions):
                if (key := keys.network_key(unit.job, k)) not in seen:
                    seen.add(key)
                    new.append(i)
            if new:
                (stages if unit.cell.is_stage else cells).append(unit.subset(new))
    return stages, cells


def makespans(studies: list[tuple[str, ...]]) -> dict[int, tuple[float, float]]:
    """Per number of workers: (no barrier, stages first), in the cost model's units."""
    from countgrid.runs import planning
    grids = [_grid(_composed(*overrides))[:2] for overrides in studies]
    out = {}
    for w in WORKERS:
        stages, cells = _populations(grids, w)
        together = planning.makespan(planning.balanced(stages + cells, w), w)
        phased = sum(planning.makespan(planning.balanced(units, w), w) for units in (stages, cells) if units)
        out[w] = (together, phased)
    return out


def makespan_table() -> list[str]:
    """The docs' table (docs/clusters.md#how-long-a-study-takes): each makespan as a share of one worker's."""
    study1 = makespans([("+study='1'",)])
    paper = makespans([("+study='1'",), ("+study='2'", "gesture_pad=stay"), ("+study='2'", "gesture_pad=base")])
    lines = ["| workers | Study 1 | the paper: no barrier | the paper: stages first |", "|---|---|---|---|"]
    for w in WORKERS:
        lines.append(f"| {w} | {study1[w][0] / study1[1][0]:.3f} | {paper[w][0] / paper[1][0]:.3f} | "
                     f"{paper[w][1] / paper[1][0]:.3f} |")
    return lines


def _timed(cfg) -> tuple[float, list]:
    from omegaconf import OmegaConf

    from countgrid.runs import parallel, runner
    settings, cells, table = _grid(cfg)
    t0 = time.perf_counter()
    with parallel.connect(OmegaConf.to_container(cfg.parallel), settings.n_jobs) as backend:
        results, _ = runner.run_study(settings, cells, table, None, backend)
    return time.perf_counter() - t0, [r.row for r in results]


def dask_against_local(repetitions: int, sub_epochs: int, n_jobs: int, rounds: int) -> None:
    import pandas as pd
    from joblib.externals.loky import get_reusable_executor

    common = ("+study='1'", f"repetitions={repetitions}", f"train.sub_epochs={sub_epochs}", f"n_jobs={n_jobs}",
              "store=null")
    local = dask = float("inf")
    for _ in range(rounds):  # in turns, so that a machine's drift in speed falls on both alike
        # joblib keeps its workers for the next run in the same process (the dask run starts its cluster
        # afresh): a user's command starts its workers, and so does each round here
        get_reusable_executor().shutdown(wait=True)
        seconds, local_rows = _timed(_composed(*common))
        local = min(local, seconds)
        seconds, dask_rows = _timed(_composed(*common, "parallel=dask"))
        dask = min(dask, seconds)
    same = pd.DataFrame(local_rows).equals(pd.DataFrame(dask_rows))
    workers = f"{n_jobs} worker" + ("s" if n_jobs != 1 else "")
    print(f"+study=1, {repetitions} repetitions of {sub_epochs} sub-epochs on {workers}, the fastest of "
          f"{rounds}: parallel=local {local:.1f} s, parallel=dask {dask:.1f} s (each starting its workers); "
          f"the same numbers: {'yes' if same else 'NO'}")
    print(f"dask/local: {dask / local:.3f}")
    print("\nthe planner's makespan (planning.makespan), a share of one worker's:")
    print("\n".join(makespan_table()))
