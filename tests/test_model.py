"""SPEC section 3 and the population contract: one batched population trains each repetition exactly as
the plain per-network trainer does, whatever the split."""

import numpy as np
import pytest

from countgrid.data import Layout, SubEpochStream, repetition_rng
from countgrid.model import Architecture, glorot_init
from countgrid.training import Job, Optimiser, initial_weights, train_population, train_reference

CONDITIONS = {
    "V->N": (("trigger", "visual"), ("numbers",), False),
    "V->G": (("trigger", "visual"), ("gestures",), False),
    "V->N,G loop": (("trigger", "visual"), ("numbers", "gestures"), True),
    "V,G->N,G": (("trigger", "visual", "gesture"), ("numbers", "gestures"), False),
}


def job_for(condition, pad="stay", reps=(0, 1, 2), sub_epochs=50, loop_feed="output", hidden=68):
    inputs, outputs, loop = CONDITIONS[condition]
    arch = Architecture(inputs, outputs, loop, hidden, loop_feed=loop_feed)
    return Job("cell", arch, Layout(12, 10, 20, pad), Optimiser(0.005), sub_epochs, 7, reps, "float32", 16)


@pytest.mark.parametrize("condition", list(CONDITIONS))
@pytest.mark.parametrize("pad", ["stay", "base"])
def test_population_equals_reference_trainer_for_50_steps(condition, pad, table):
    job = job_for(condition, pad)
    population = train_population(job, table)
    for i, k in enumerate(job.repetitions):
        weights = initial_weights(job)[i]
        sub_epochs = SubEpochStream(repetition_rng(job.seed, job.cell, k, "train"), job.layout, 16).take(50)
        _, reference = train_reference(job, table, weights, sub_epochs)
        np.testing.assert_allclose(population.losses[:, i].sum(-1), reference, rtol=1e-5)


def test_teacher_forced_loop_equals_reference(table):
    job = job_for("V->N,G loop", loop_feed="target", reps=(0,))
    population = train_population(job, table)
    sub_epochs = SubEpochStream(repetition_rng(job.seed, job.cell, 0, "train"), job.layout, 16).take(50)
    _, reference = train_reference(job, table, initial_weights(job)[0], sub_epochs)
    np.testing.assert_allclose(population.losses[:, 0].sum(-1), reference, rtol=1e-5)


def test_a_repetition_trains_the_same_alone_or_in_any_population(table):
    together = train_population(job_for("V->N,G loop", reps=(0, 1, 2, 3)), table)
    alone = train_population(job_for("V->N,G loop", reps=(2,)), table)
    np.testing.assert_allclose(together.losses[:, 2], alone.losses[:, 0], rtol=1e-5)


def test_training_lowers_the_loss(table):
    trained = train_population(job_for("V->N", sub_epochs=300), table)
    first, last = trained.losses[:20].sum(-1).mean(0), trained.losses[-20:].sum(-1).mean(0)
    assert (last < 0.5 * first).all()


def test_glorot_uniform_over_whole_matrices_and_zero_biases():
    arch = Architecture(("trigger", "visual", "gesture"), ("numbers", "gestures"), True, 68)
    w = glorot_init(arch, np.random.default_rng(0))
    assert w["input"].shape == (1 + 20 + 3 + 3, 68)
    for name in ("input", "context", "numbers", "gestures"):
        fan_in, fan_out = w[name].shape
        limit = np.sqrt(6 / (fan_in + fan_out))
        assert np.abs(w[name]).max() <= limit
        assert np.abs(w[name]).max() > 0.9 * limit  # uniform over the whole range, not a narrower one
    for name in ("hidden_bias", "numbers_bias", "gestures_bias"):
        assert not w[name].any()


def test_input_rows_follow_the_declared_blocks():
    arch = Architecture(("trigger", "gesture"), ("numbers",), False, 10)
    assert arch.input_rows() == {"trigger": slice(0, 1), "gesture": slice(1, 4)}
    looped = Architecture(("trigger", "visual"), ("gestures",), True, 10)
    assert looped.input_rows() == {"trigger": slice(0, 1), "visual": slice(1, 21), "loop": slice(21, 24)}


@pytest.mark.parametrize("loop_feed", ["output", "target"])
@pytest.mark.parametrize("condition", list(CONDITIONS))
@pytest.mark.parametrize("activation", ["sigmoid", "tanh"])
def test_hand_written_backward_equals_autograd(condition, loop_feed, activation, table):
    import torch

    from countgrid.backprop import Pass
    from countgrid.data import draw_sub_epochs
    from countgrid.model import forward, sse, stack_population
    from countgrid.training import make_batch

    inputs, outputs, loop = CONDITIONS[condition]
    arch = Architecture(inputs, outputs, loop, 17, activation=activation, loop_feed=loop_feed)
    layout = Layout(12, 10, 20, "base")
    rngs = [np.random.default_rng(k) for k in range(3)]
    params = stack_population([glorot_init(arch, r) for r in rngs], torch.float64)
    sub = draw_sub_epochs(np.random.default_rng(9), layout, 3)
    batch = make_batch(sub, layout, table, torch.float64)
    for p in params.values():
        p.requires_grad_(True)
    expected = sse(forward(params, arch, batch), batch)
    sum(expected.values()).sum().backward()
    with torch.no_grad():
        losses, grads = Pass(params, arch, batch).backward()
    for block in expected:
        torch.testing.assert_close(losses[block], expected[block].detach(), rtol=1e-5, atol=0)
    assert set(grads) == set(params)
    for name, p in params.items():
        torch.testing.assert_close(grads[name], p.grad, rtol=1e-5, atol=1e-9, msg=name)
