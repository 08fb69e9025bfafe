"""Continuous time (the paper's future work): leaky-integrator hidden units (model.tau), steps that last
several network steps (train.substeps), and the synchrony of gestures and words."""

import numpy as np
import pandas as pd
import pytest
import torch
from hydra import compose, initialize_config_dir

from countgrid.config import CONF_DIR, ConfigError, validate
from countgrid.model.data import Layout, SubEpochStream, draw_sub_epochs
from countgrid.model.network import Architecture, forward, glorot_init, make_batch, stack_population
from countgrid.model.scoring import score, synchrony
from countgrid.runs.keys import network_key
from countgrid.runs.training import Job, Optimiser, initial_weights, train_population, train_reference

C8 = (("trigger", "visual", "gesture"), ("numbers", "gestures"))


def test_a_leaky_unit_follows_the_euler_form(table):
    arch = Architecture(("trigger", "visual"), ("numbers",), loop=False, hidden=7, tau=4.0)
    layout = Layout(12, 10, 20, "stay")
    weights = glorot_init(arch, np.random.default_rng(3))
    batch = make_batch(draw_sub_epochs(np.random.default_rng(4), layout, 1), layout, table, torch.float64)
    states = forward(stack_population([weights], torch.float64), arch, batch, keep_hidden=True)["hidden"][0].numpy()
    x = np.concatenate([batch.trigger.numpy()[:, None], batch.visual[0].numpy()], axis=1)
    h = np.zeros((x.shape[0], 7))
    for t in range(12):
        f = 1 / (1 + np.exp(-(x @ weights["input"] + h @ weights["context"] + weights["hidden_bias"])))
        h = (1 - 1 / 4) * h + (1 / 4) * f
        np.testing.assert_allclose(states[:, t], h, rtol=0, atol=1e-12)


def test_substeps_hold_the_inputs_and_repeat_the_targets(table):
    layout, held = Layout(12, 10, 20, "base"), Layout(12, 10, 20, "base", substeps=3)
    sub = draw_sub_epochs(np.random.default_rng(0), layout, 2)
    plain, long = make_batch(sub, layout, table, torch.float64), make_batch(sub, held, table, torch.float64)
    assert long.gesture.shape[-2] == 36 and long.numbers.shape[-2] == 36
    for k in range(3):
        assert torch.equal(long.gesture[..., k::3, :], plain.gesture)
        assert torch.equal(long.numbers[..., k::3, :], plain.numbers)


@pytest.mark.parametrize("loop", [False, True])
def test_the_population_of_leaky_networks_trains_as_each_network_alone(loop, table):
    """The batched model.forward (autograd engine) against the plain per-network reference trainer."""
    inputs = ("trigger", "visual") if loop else C8[0]
    arch = Architecture(inputs, C8[1], loop, hidden=11, tau=2.5)
    job = Job("cell", arch, Layout(12, 10, 20, "stay", substeps=3), Optimiser(0.005), 20, 7, (0, 1), "float64",
              8, "autograd")
    population = train_population(job, table)
    for i, k in enumerate(job.repetitions):
        sub_epochs = SubEpochStream(job.rng(k, "train"), job.layout, 8).take(20)
        net, reference = train_reference(job, table, initial_weights(job)[i], sub_epochs)
        np.testing.assert_allclose(population.losses[:, i].sum(-1), reference, rtol=1e-10)
        for name, p in net.weights.items():
            np.testing.assert_allclose(population.params[name][i].numpy(), p.detach().numpy(), rtol=0, atol=1e-10)


@pytest.mark.parametrize("engine, tau, dtype", [("backprop", 2.5, "float64"), ("compiled", 1.0, "float32"),
                                               ("backprop", 1.0, "float32"), ("compiled", 2.5, "float32"),
                                               ("compiled", 4.0, "float32")])
@pytest.mark.parametrize("loop", [False, True])
def test_every_engine_with_continuous_time_trains_as_autograd(engine, tau, dtype, loop, table):
    """The hand-written passes (leaky units and substeps in torch and in the compiled core) against
    model.forward and autograd: the same losses and networks, to the dtype's rounding."""
    inputs = ("trigger", "visual") if loop else C8[0]
    arch = Architecture(inputs, C8[1], loop, hidden=11, tau=tau)
    trained = {}
    for name in (engine, "autograd"):
        job = Job("cell", arch, Layout(12, 10, 20, "stay", substeps=3), Optimiser(0.005), 20, 7, (0, 1), dtype, 8,
                  name)
        trained[name] = train_population(job, table)
    tol = 1e-10 if dtype == "float64" else 2e-4
    np.testing.assert_allclose(trained[engine].losses, trained["autograd"].losses, rtol=tol)
    for name, p in trained["autograd"].params.items():
        np.testing.assert_allclose(trained[engine].params[name].numpy(), p.numpy(), rtol=0, atol=tol)


def test_the_time_constant_and_the_substeps_are_part_of_the_network_key():
    def key(tau=1.0, substeps=1):
        arch = Architecture(*C8, loop=False, hidden=68, tau=tau)
        return network_key(Job("c8", arch, Layout(12, 10, 20, "stay", substeps=substeps), Optimiser(0.005), 10, 0,
                               (0,)), 0)

    assert len({key(), key(tau=2.0), key(substeps=3)}) == 3


def test_a_step_is_scored_at_its_last_substep_and_the_lag_is_counted_in_substeps():
    prototypes = np.vstack([np.eye(3) * (1 + np.arange(3))[:, None], np.zeros((1, 3))])  # 2 locations, base, zero
    layout = Layout(4, 2, 2, "stay")
    objects, trigger = layout.objects, layout.trigger  # n = 0, 0, 1, 1, 2, 2
    S, T, k = 6, 4, 3
    gesture_index = np.full((1, S, T), 3)  # the zero prototype (index L + 1 = 3) while not pointing
    gesture_index[0, 5, :2] = [0, 1]
    gesture_index[0, 3, :1] = [0]
    numbers = np.zeros((1, S, T * k, 10))
    gestures = np.zeros((1, S, T * k, 3))
    for s, n in ((3, 1), (5, 2)):
        for t in range(n):
            gestures[0, s, t * k:(t + 1) * k] = prototypes[gesture_index[0, s, t]]  # reached from substep 0
            numbers[0, s, t * k + 2, t] = 0.9  # the word only at the step's last substep
    outputs = {"numbers": numbers, "gestures": gestures}
    scored = score({b: o[:, :, k - 1::k] for b, o in outputs.items()}, gesture_index, objects, trigger, prototypes, 2)
    assert scored["counting"][0] == 100.0
    assert synchrony(outputs, gesture_index, objects, trigger, prototypes, k)[0] == 2.0
    numbers[0, :, :, :] = 0  # never said: no step has both, no lag
    assert np.isnan(synchrony(outputs, gesture_index, objects, trigger, prototypes, k)[0])


def test_every_engine_takes_leaky_units_and_the_continuous_study_runs_on_the_default_one():
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        for engine in ("compiled", "backprop", "autograd"):
            validate(compose(config_name="config", overrides=["model.tau=2", f"train.engine={engine}"]))
        with pytest.raises(ConfigError, match="a time constant") as error:
            validate(compose(config_name="config", overrides=["model.tau=0.5"]))
        assert error.value.key == "model.tau"
        validate(compose(config_name="config", overrides=["train.substeps=3", "train.engine=compiled"]))
        study = compose(config_name="config", overrides=["+study=continuous"])
        assert study.train.engine == "compiled"
        validate(study)
        with pytest.raises(ConfigError, match="study.cells.c3_tau2.tau"):
            validate(compose(config_name="config", overrides=["+study=continuous", "study.cells.c3_tau2.tau=0.2"]))


def test_the_continuous_study_runs_reports_its_synchrony_and_is_inspected_step_by_step(tmp_path, app):
    from countgrid.report import networks as look
    run = tmp_path / "run"
    # 1000 sub-epochs, seconds: every network here then says some steps' words where its gesture is right (at
    # 60 or 300 no number unit passes the word threshold at such a step, and every synchrony is NaN)
    app("+study=continuous", "debug=smoke", "repetitions=2", "train.sub_epochs=1000", "test_sets=2",
        "keep_weights=true", f"hydra.run.dir={run}")
    results = pd.read_csv(run / "results.csv")
    assert sorted(set(results.tau)) == [1.0, 2.0, 4.0] and set(results.substeps) == {3}
    assert results.synchrony.notna().all() and (results.counting > 0).any()
    report = (run / "report.md").read_text()
    section = report.split("## Synchrony of gestures and words", 1)[1].split("\n## ", 1)[0]
    for cell, lags in results.groupby("cell").synchrony:  # mean (SD) over the repetitions, as the table says
        assert f"| stay | {cell} | {lags.mean():.1f} ({lags.std(ddof=1):.1f}) | 2 |" in section
    assert "![synchrony](figures/synchrony.png)" in section and (run / "figures" / "synchrony.png").exists()
    look.main([str(run), "--repetitions", "1"])
    inspected = pd.read_csv(run / "inspect.csv")
    assert len(inspected) == 9 and f"t{12 - 1}" in inspected.columns and "t12" not in inspected.columns


@pytest.mark.slow_ci
@pytest.mark.slow  # two smoke runs compared bit for bit; the leaky units are the default suite's (above)
def test_discrete_time_given_explicitly_changes_no_number(tmp_path, app):
    app("condition=c4", "debug=smoke", f"hydra.run.dir={tmp_path / 'plain'}")
    app("condition=c4", "debug=smoke", "model.tau=1", "train.substeps=1", f"hydra.run.dir={tmp_path / 'explicit'}")
    plain, explicit = (pd.read_csv(tmp_path / d / "results.csv") for d in ("plain", "explicit"))
    pd.testing.assert_frame_equal(plain, explicit)
