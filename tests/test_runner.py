"""How a grid's repetitions are split into populations for the workers: never a worker idle beside a long
population when halving it would finish sooner (a repetition trains the same in any population)."""

from hydra import compose, initialize_config_dir

from countgrid.config import CONF_DIR, gesture_table
from countgrid.runs import grid, planning


def planned(*overrides):
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose("config", list(overrides))
    settings, cells = grid.settings(cfg, gesture_table(cfg)), grid.cells(cfg)
    return settings, cells


def test_a_long_stage_beside_a_short_one_is_split_between_the_workers():
    settings, cells = planned("+study='2'")
    stages = planning.plan(settings, [c for c in cells if c.is_stage])  # 1A (recitation: 2 sequences) and 1B
    assert sorted(len(u.job.repetitions) for u in stages) == [15, 15]
    split = planning.balanced(stages, settings.n_jobs)
    assert sorted((u.cell.name, len(u.job.repetitions)) for u in split) == [("1A", 15), ("1B", 7), ("1B", 8)]
    assert planning.makespan(split, 2) < 0.6 * planning.makespan(stages, 2)
    # every repetition still trained exactly once
    assert sorted((u.cell.name, k) for u in split for k in u.job.repetitions) == \
        sorted((u.cell.name, k) for u in stages for k in u.job.repetitions)


def test_five_cells_on_two_workers_split_the_odd_one_and_an_even_grid_stays_whole():
    settings, cells = planned("+study=camera", "visual=ideal")
    five = planning.balanced(planning.plan(settings, cells), 2)
    assert sorted(len(u.job.repetitions) for u in five) == [7, 8, 15, 15, 15, 15]
    settings, cells = planned("+study='1'")
    eight = planning.plan(settings, cells)
    assert planning.balanced(eight, 2) == eight
    settings, cells = planned("condition=c8")  # 8 + 7 already: halving more cannot finish sooner
    assert sorted(len(u.job.repetitions) for u in planning.balanced(planning.plan(settings, cells), 2)) == [7, 8]


def test_one_worker_gets_the_populations_as_they_are():
    settings, cells = planned("+study='2'")
    stages = planning.plan(settings, [c for c in cells if c.is_stage])
    assert planning.balanced(stages, 1) == stages
