"""Full-length checks, outside the default suite: `nox -s slow` (or `pytest -m slow`)."""

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from countgrid.config import CONF_DIR
from countgrid.model.data import GestureTable, SubEpochStream
from countgrid.runs import grid
from countgrid.runs.training import evaluate, initial_weights, train_population, train_reference

pytestmark = [pytest.mark.slow, pytest.mark.slow_ci]


@pytest.fixture(scope="module")
def study1():
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose(config_name="config", overrides=["+study='1'"])
    return cfg, {c.name: c for c in grid.cells(cfg)}


def test_visual_counting_is_learned_at_full_length(study1):
    cfg, cells = study1
    table = GestureTable.from_csv()
    job = cells["c1"].job(grid.settings(cfg, table), (0, 1, 2))
    trained = train_population(job, table)
    scores = evaluate(trained.params, job, table, 50)
    assert (trained.diverged_at < 0).all()
    assert (scores["counting"] > 50).all()  # learning works; the paper-level numbers are the study's to report


@pytest.mark.parametrize("cell", [f"c{k}" for k in range(1, 9)])
def test_every_study_1_condition_trains_as_the_reference_for_500_steps(study1, cell):
    cfg, cells = study1
    job = cells[cell].job(grid.settings(cfg, GestureTable.from_csv()), (0, 1))
    job = type(job)(**{**job.__dict__, "sub_epochs": 500})
    table = GestureTable.from_csv()
    population = train_population(job, table)
    for i, k in enumerate(job.repetitions):
        data = SubEpochStream(job.rng(k, "train"), job.layout, job.chunk).take(500)
        _, reference = train_reference(job, table, initial_weights(job)[i], data)
        np.testing.assert_allclose(population.losses[:, i].sum(-1), reference, rtol=1e-4)
