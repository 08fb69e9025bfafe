"""The network (docs/model.md#the-network) and the population contract: one batched population trains
each repetition exactly as the plain per-network trainer does, whatever the split."""

import os
from pathlib import Path

import numpy as np
import pytest
import torch

from countgrid.model.data import Layout, SubEpochStream
from countgrid.model.network import Architecture, glorot_init
from countgrid.runs.training import Job, Optimiser, initial_weights, train_population, train_reference

CONDITIONS = {
    "V->N": (("trigger", "visual"), ("numbers",), False),
    "V->G": (("trigger", "visual"), ("gestures",), False),
    "V->N,G loop": (("trigger", "visual"), ("numbers", "gestures"), True),
    "V,G->N,G": (("trigger", "visual", "gesture"), ("numbers", "gestures"), False),
}


def job_for(condition, pad="stay", reps=(0, 1, 2), sub_epochs=50, loop_feed="output", hidden=68, engine="compiled",
            tau=1.0, substeps=1):
    inputs, outputs, loop = CONDITIONS[condition]
    arch = Architecture(inputs, outputs, loop, hidden, loop_feed=loop_feed, tau=tau)
    return Job("cell", arch, Layout(12, 10, 20, pad, substeps=substeps), Optimiser(0.005), sub_epochs, 7, reps,
               "float32", 16, engine)


@pytest.mark.parametrize("engine", ["compiled", "backprop"])
@pytest.mark.parametrize("condition", list(CONDITIONS))
@pytest.mark.parametrize("pad", ["stay", "base"])
def test_population_equals_reference_trainer_for_50_steps(condition, pad, engine, table):
    job = job_for(condition, pad, engine=engine)
    population = train_population(job, table)
    for i, k in enumerate(job.repetitions):
        weights = initial_weights(job)[i]
        sub_epochs = SubEpochStream(job.rng(k, "train"), job.layout, 16).take(50)
        _, reference = train_reference(job, table, weights, sub_epochs)
        np.testing.assert_allclose(population.losses[:, i].sum(-1), reference, rtol=1e-5)


@pytest.mark.parametrize("pad", ["stay", "base"])
def test_the_robots_own_gesture_table_trains_a_loop_cell_as_the_reference_trainer_does(pad):
    """The shipped table as a run reads it (pandas hands its columns over column-major): the Jordan loop's
    input at t = 0 is that padding's prototype row (the zero gesture with `stay`, the base with `base`).
    The compiled core once took the row's first address as the whole row and read other values."""
    from countgrid.model.data import GestureTable

    table = GestureTable.from_csv()
    job = job_for("V->N,G loop", pad, reps=(0, 1), sub_epochs=20)
    population = train_population(job, table)
    for i, k in enumerate(job.repetitions):
        sub_epochs = SubEpochStream(job.rng(k, "train"), job.layout, 16).take(20)
        _, reference = train_reference(job, table, initial_weights(job)[i], sub_epochs)
        np.testing.assert_allclose(population.losses[:, i].sum(-1), reference, rtol=1e-5)


def test_the_compiled_core_reads_a_strided_shared_input_by_its_values(table):
    """A shared input (one address for every network) handed over as a strided view is copied, not read
    past: the loop's start as a column of a matrix gives what its contiguous copy gives."""
    import torch

    from countgrid.engines import recurrent_core
    from countgrid.engines.backprop import Inputs, Pass
    from countgrid.model.data import draw_sub_epochs
    from countgrid.model.network import make_batch, stack_population

    inputs, outputs, loop = CONDITIONS["V->N,G loop"]
    arch = Architecture(inputs, outputs, loop, 17)
    layout = Layout(12, 10, 20, "base")
    params = stack_population([glorot_init(arch, np.random.default_rng(k)) for k in range(2)], torch.float32)
    batch = make_batch(draw_sub_epochs(np.random.default_rng(0), layout, 2), layout, table, torch.float32)
    whole = Inputs.of(arch, batch)
    column = torch.tensor(table.prototypes.T.copy(), dtype=torch.float32).T[table.base_index]  # stride 22
    assert not column.is_contiguous() and torch.equal(column, whole.loop_start)
    strided = Inputs(whole.constant, whole.varying, whole.number_targets, whole.gesture_targets, column)
    expected, _ = Pass(params, arch, whole, recurrent_core("compiled")).backward()
    got, _ = Pass(params, arch, strided, recurrent_core("compiled")).backward()
    for block in expected:
        assert torch.equal(got[block], expected[block]), block


@pytest.mark.parametrize("engine", ["compiled", "backprop", "autograd"])
@pytest.mark.parametrize("condition", ["V,G->N,G", "V->N,G loop"])
def test_a_training_resumed_from_its_state_is_the_uninterrupted_training(condition, engine, table):
    import dataclasses

    whole = job_for(condition, sub_epochs=80, engine=engine)  # chunks of 16: 48 is a chunk boundary, 40 is not
    straight = train_population(whole, table)
    for stop in (48, 40):
        first = train_population(dataclasses.replace(whole, sub_epochs=stop), table)
        assert first.state.done == stop
        rest = train_population(whole, table, resume=first.state)
        np.testing.assert_array_equal(rest.losses, straight.losses[stop:])
        for name in straight.params:
            assert torch.equal(rest.params[name], straight.params[name]), name
            assert torch.equal(rest.state.exp_avg_sq[name], straight.state.exp_avg_sq[name]), name


def test_the_reference_trainer_goes_on_from_a_population_state(table):
    job = job_for("V,G->N,G", sub_epochs=60)
    half = train_population(job_for("V,G->N,G", sub_epochs=30), table)
    rest = train_population(job, table, resume=half.state)
    for i, k in enumerate(job.repetitions):
        stream = SubEpochStream(job.rng(k, "train"), job.layout, 16)
        stream.skip(30)
        _, reference = train_reference(job, table, None, stream.take(30), resume=half.state.network(i))
        np.testing.assert_allclose(rest.losses[:, i].sum(-1), reference, rtol=1e-5)


def test_teacher_forced_loop_equals_reference(table):
    job = job_for("V->N,G loop", loop_feed="target", reps=(0,))
    population = train_population(job, table)
    sub_epochs = SubEpochStream(job.rng(0, "train"), job.layout, 16).take(50)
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

    from countgrid.engines.backprop import Pass
    from countgrid.model.data import draw_sub_epochs
    from countgrid.model.network import forward, make_batch, sse, stack_population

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


def _autograd_truth(arch, table, pad="base", networks=3, substeps=1, loss="sum"):
    """float64 autograd gradients (and losses) of a few networks on a few sub-epochs, and their inputs; with
    loss="mean" the gradients of the mean loss (train.loss), the losses still the sums of squared errors."""
    import torch

    from countgrid.model.data import draw_sub_epochs
    from countgrid.model.network import forward, loss_weights, make_batch, sse, stack_population, weighted

    layout = Layout(12, 10, 20, pad, substeps=substeps)
    weights = [glorot_init(arch, np.random.default_rng(k)) for k in range(networks)]
    sub = draw_sub_epochs(np.random.default_rng(9), layout, networks)
    params = stack_population(weights, torch.float64)
    batch = make_batch(sub, layout, table, torch.float64)
    for p in params.values():
        p.requires_grad_(True)
    expected = sse(forward(params, arch, batch), batch)
    weighted(expected, loss_weights(arch, layout, loss)).sum().backward()
    return weights, sub, layout, {k: v.detach() for k, v in expected.items()}, {k: p.grad for k, p in params.items()}


# one vector; packed outputs (core.cpp) in the hidden units' only vector, filling their last one exactly;
# a padded vector; the paper's; several chunks
@pytest.mark.parametrize("hidden", [1, 3, 17, 67, 68, 108])
@pytest.mark.parametrize("loop_feed", ["output", "target"])
@pytest.mark.parametrize("condition", list(CONDITIONS))
@pytest.mark.parametrize("activation", ["sigmoid", "tanh"])
def test_compiled_backward_equals_autograd(condition, loop_feed, activation, hidden, table):
    """The compiled core in float32 against float64 autograd: relative 1e-5 of each gradient's scale."""
    inputs, outputs, loop = CONDITIONS[condition]
    _compiled_matches_autograd(Architecture(inputs, outputs, loop, hidden, activation=activation,
                                            loop_feed=loop_feed), table)


def _compiled_matches_autograd(arch, table, pad="base", substeps=1, loss="sum"):
    """The compiled core's float32 losses and gradients against float64 autograd's: relative 1e-5 of each
    gradient's scale."""
    import torch

    from countgrid.engines import recurrent_core
    from countgrid.engines.backprop import Pass
    from countgrid.model.network import loss_weights, make_batch, stack_population

    weights, sub, layout, expected, truth = _autograd_truth(arch, table, pad, substeps=substeps, loss=loss)
    params = stack_population(weights, torch.float32)
    losses, grads = Pass(params, arch, make_batch(sub, layout, table, torch.float32), recurrent_core("compiled"),
                         loss_weights(arch, layout, loss)).backward()
    for block in expected:
        torch.testing.assert_close(losses[block].double(), expected[block], rtol=1e-5, atol=0)
    assert set(grads) == set(params)
    for name, g in truth.items():
        scale = g.abs().max().item()
        torch.testing.assert_close(grads[name].double(), g, rtol=1e-5, atol=1e-5 * scale, msg=name)


# leaky units: the products without the slope, then the leak (core.cpp's leak_forward and leak_backward), in
# the packed layouts (3 and 17 hidden units, 68 with one output block) and the unpacked one (68 with both)
LEAKY_CELLS = [("V->N", "output"), ("V->G", "output"), ("V->N,G loop", "output"), ("V->N,G loop", "target"),
               ("V,G->N,G", "output")]


@pytest.mark.parametrize("hidden", [3, 17, 68])
@pytest.mark.parametrize("condition, loop_feed", LEAKY_CELLS)
@pytest.mark.parametrize("activation", ["sigmoid", "tanh"])
@pytest.mark.parametrize("pad", ["stay", "base"])
def test_compiled_leaky_backward_equals_autograd(pad, condition, loop_feed, activation, hidden, table):
    """Leaky units (tau 2.5) over steps of 3 substeps, the compiled core in float32 against float64
    autograd, as for discrete-time units."""
    inputs, outputs, loop = CONDITIONS[condition]
    _compiled_matches_autograd(Architecture(inputs, outputs, loop, hidden, activation=activation,
                                            loop_feed=loop_feed, tau=2.5), table, pad, substeps=3)


def _compiled_outputs_match_the_torch_core(table, hidden, layout, sets, tau=1.0):
    """Every condition's forward outputs (the evaluation's path) from the compiled core and from torch's, on
    `sets` sub-epochs at once, as the test sets are."""
    import torch

    from countgrid.engines import recurrent_core
    from countgrid.engines.backprop import Pass
    from countgrid.model.data import draw_sub_epochs
    from countgrid.model.network import make_batch, stack_population

    for condition in CONDITIONS:
        inputs, outputs, loop = CONDITIONS[condition]
        arch = Architecture(inputs, outputs, loop, hidden, tau=tau)
        params = stack_population([glorot_init(arch, np.random.default_rng(k)) for k in range(2)], torch.float32)
        sub = draw_sub_epochs(np.random.default_rng(1), layout, 2 * sets)
        flat = type(sub)(sub.visual.reshape(2, sets * 22, -1), sub.gesture_index.reshape(2, sets * 22, -1))
        batch = make_batch(flat, layout, table, torch.float32, repeat=sets)
        compiled = Pass(params, arch, batch, recurrent_core("compiled")).outputs()
        reference = Pass(params, arch, batch, recurrent_core("torch")).outputs()
        for block in reference:
            torch.testing.assert_close(compiled[block], reference[block], rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("tau", [2.0, 4.0])
@pytest.mark.parametrize("pad", ["stay", "base"])
def test_compiled_leaky_outputs_equal_the_torch_core(pad, tau, table):
    """Forward only (evaluation) with leaky units and substeps, on many sub-epochs at once."""
    _compiled_outputs_match_the_torch_core(table, 68, Layout(12, 10, 20, pad, substeps=3), 10, tau)


@pytest.mark.parametrize("hidden", [17, 108])
def test_compiled_outputs_equal_the_torch_core(hidden, table):
    """Forward only (the evaluation's path), on a batch of many sub-epochs as the test sets are."""
    _compiled_outputs_match_the_torch_core(table, hidden, Layout(12, 10, 20, "stay"), 50)


def test_compiled_adam_follows_torch_adam_over_many_steps():
    import torch

    from countgrid.engines.compiled import Adam

    rng = torch.Generator().manual_seed(0)
    ours = [torch.randn(4, 30, 7, generator=rng), torch.randn(4, 7, generator=rng)]
    start = [p.clone() for p in ours]
    theirs = [p.clone().requires_grad_(True) for p in ours]
    adam = Adam(ours, lr=0.01, betas=(0.9, 0.999), eps=1e-8)
    reference = torch.optim.Adam(theirs, lr=0.01, betas=(0.9, 0.999), eps=1e-8)
    for step in range(200):
        grads = [torch.randn(p.shape, generator=rng) * 1e-3 for p in ours]
        adam.step(grads)
        if step == 0:  # by hand: the bias-corrected moments are g and g^2, so each moves by lr g / (|g| + eps)
            for p, p0, g in zip(ours, start, grads):
                torch.testing.assert_close(p, p0 - 0.01 * g / (g.abs() + 1e-8), rtol=0, atol=1e-6)
        for p, g in zip(theirs, grads):
            p.grad = g.clone()
        reference.step()
    for p, q in zip(ours, theirs):
        torch.testing.assert_close(p, q.detach(), rtol=1e-5, atol=1e-6)
    # the parameters moved a thousand times the tolerance: agreeing by standing still is ruled out
    assert all((p - p0).abs().max() > 1e-3 for p, p0 in zip(ours, start))


def test_the_compiled_core_is_built_once_per_machine_and_says_when_it_cannot_be(tmp_path, monkeypatch):
    from countgrid.engines import compiled

    monkeypatch.setenv("COUNTGRID_CACHE", str(tmp_path))
    compiled.library.cache_clear()
    try:
        compiled.library()
        built = list((tmp_path / "countgrid").glob("core-*.so"))
        assert len(built) == 1
        stamp = built[0].stat().st_mtime_ns
        compiled.library.cache_clear()
        compiled.library()  # a new process finds the build
        assert built[0].stat().st_mtime_ns == stamp
        # the library and its recipe (the flags the compiler took), nothing else
        assert sorted(p.name for p in built[0].parent.iterdir()) == sorted([built[0].name,
                                                                           built[0].with_suffix(".json").name])
        info = compiled.build_info()
        assert info["flags"][:len(compiled.FLAGS)] == list(compiled.FLAGS) and info["library"] == built[0].name
        compiled.library.cache_clear()
        monkeypatch.setenv("CXX", str(tmp_path / "no-such-compiler"))  # another compiler: another build
        with pytest.raises(compiled.CompileError, match="train.engine=backprop"):
            compiled.library()
    finally:
        compiled.library.cache_clear()


@pytest.fixture(scope="module")
def other_builds(tmp_path_factory):
    """One build cache for the module's other-CPU builds: cases with the same flags share a build."""
    return tmp_path_factory.mktemp("other-builds")


# Each build takes 15-20 s: -mtune=znver2 and -mtune=generic alone are slow tests, as -mno-avx512f
# -mtune=znver2 is both at once.
BUILDS = [
    ("-mno-avx512f", "V->N,G loop", 68),
    pytest.param("-mtune=znver2", "V->N,G loop", 68, marks=(pytest.mark.slow, pytest.mark.slow_ci)),
    pytest.param("-mtune=generic", "V->N,G loop", 68, marks=pytest.mark.slow),
    # a Zen 2 or 3: AVX2 and GCC's splitting of multiply-add chains (a build of its own: slow)
    pytest.param("-mno-avx512f -mtune=znver2", "V->G", 33, marks=(pytest.mark.slow, pytest.mark.slow_ci)),
    # the AVX-512 layout (16 lanes, 4 x 6 blocks) emulated where there is no AVX-512: V -> N packs its 10
    # outputs into the 68 hidden units' last vector (80 columns for 78), the loop cell's 13 do not fit;
    # -O2 builds it in a third of -O3's 38 s, to the same numbers (not -O1: it fuses fewer multiply-adds)
    ("-DCOUNTGRID_LANES=16 -O2", "V->N", 68), ("-DCOUNTGRID_LANES=16 -O2", "V->N,G loop", 68),
]


def cpu_flags() -> set[str]:
    """The CPU's feature flags as /proc/cpuinfo lists them (none known elsewhere)."""
    try:
        return set(next(line for line in Path("/proc/cpuinfo").read_text().splitlines()
                        if line.startswith("flags")).split(":", 1)[1].split())
    except (OSError, StopIteration):
        return set()


def native_tuning() -> str | None:
    """The CPU tuning -march=native implies here (g++'s own answer: znver3 on an AMD Zen 3), if g++ says."""
    import subprocess

    try:
        out = subprocess.run([os.environ.get("CXX", "g++"), "-march=native", "-Q", "--help=target"],
                             capture_output=True, text=True, timeout=60).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return next((line.split()[1] for line in out.splitlines() if line.split()[:1] == ["-mtune="]), None)


def another_cpu_here(flags: str) -> None:
    """Skip a build that is this machine's own, every flag of it what -march=native gives already:
    -mno-avx512f where the CPU has no AVX-512 (AVX2 is native), -mtune=<cpu> on that CPU (a Zen 2's on a
    Zen 2); and the emulated AVX-512 layout where the CPU has AVX-512 (the native build has it)."""
    avx512 = "avx512f" in cpu_flags()
    native = {"-mno-avx512f"} if not avx512 else set()
    if (tuning := native_tuning()) is not None:
        native.add(f"-mtune={tuning}")
    if set(flags.split()) <= native:
        pytest.skip(f"{flags} is this CPU's own build (-march=native): it builds the native core again")
    if "-DCOUNTGRID_LANES=16" in flags and avx512:
        pytest.skip("this CPU has AVX-512: the native core already has the 16-lane layout")


@pytest.mark.parametrize("flags, condition, hidden", BUILDS)
def test_builds_for_other_cpus_train_the_same_networks(flags, condition, hidden, other_builds, monkeypatch, table):
    """The core is built with -march=native: the vector width (AVX-512 or AVX2, -mno-avx512f) and the
    compiler's tuning for the CPU (an AMD Zen 2's, a generic one) differ between machines, each element's
    arithmetic must not (the gesture loop's fold once rounded differently under Zen tuning, and an AVX2
    build tuned for Zen split multiply-adds). The same parameters and losses to the bit (the 16-lane
    layout once summed the 10 number words' squared errors in another order than the 8-lane one: the
    same networks, other losses); where the machine has no AVX-512, -mno-avx512f changes nothing
    (skipped), and -DCOUNTGRID_LANES=16 gives it the AVX-512 layout (skipped where the CPU has it)."""
    another_cpu_here(flags)
    _same_networks_from_another_build(flags, job_for(condition, reps=(0, 1), sub_epochs=30, hidden=hidden),
                                      other_builds, monkeypatch, table)


@pytest.mark.parametrize("flags, condition, hidden", BUILDS)
def test_builds_for_other_cpus_train_the_same_leaky_networks(flags, condition, hidden, other_builds, monkeypatch,
                                                             table):
    """The same builds on leaky units (tau 2, 3 substeps a step): their leak forward and back is
    arithmetic of its own, outside the products, and must not depend on the CPU either."""
    another_cpu_here(flags)
    job = job_for(condition, reps=(0, 1), sub_epochs=30, hidden=hidden, tau=2.0, substeps=3)
    _same_networks_from_another_build(flags, job, other_builds, monkeypatch, table)


def _same_networks_from_another_build(flags, job, other_builds, monkeypatch, table):
    """The job trained by the suite's own build and by one with `flags` added: every parameter and every
    sub-epoch's losses (a run records them) to the bit."""
    from countgrid.engines import compiled

    folder = other_builds / flags.replace(" ", "_")
    folder.mkdir(exist_ok=True)
    other = folder / "cxx-other"
    other.write_text(f'#!/bin/sh\nexec g++ "$@" {flags}\n')
    other.chmod(0o755)
    trained, built = {}, {}
    try:
        for name, cxx in (("native", None), ("other", str(other))):
            if cxx:  # the native build is the suite's own
                monkeypatch.setenv("COUNTGRID_CACHE", str(folder))
                monkeypatch.setenv("CXX", cxx)
            compiled.library.cache_clear()
            trained[name] = train_population(job, table)
            built[name] = compiled.build_info()["lanes"], compiled.library().path.read_bytes()
    finally:
        compiled.library.cache_clear()
    # the control: the flags built another program, of the layout they are for
    assert built["native"][1] != built["other"][1], f"{flags} built the native core again"
    native_lanes = 16 if "avx512f" in cpu_flags() else 8
    other_lanes = 8 if "-mno-avx512f" in flags else 16 if "-DCOUNTGRID_LANES=16" in flags else native_lanes
    assert (built["native"][0], built["other"][0]) == (native_lanes, other_lanes)
    for key, value in trained["native"].params.items():
        assert np.array_equal(value.numpy(), trained["other"].params[key].numpy()), key
    np.testing.assert_array_equal(trained["native"].losses, trained["other"].losses, err_msg="losses")


def test_the_compiled_core_refuses_inconsistent_shapes_instead_of_reading_past_them(table):
    import torch

    from countgrid.engines import recurrent_core
    from countgrid.engines.backprop import Inputs, Pass
    from countgrid.model.data import draw_sub_epochs
    from countgrid.model.network import make_batch, stack_population

    arch = Architecture(("trigger", "visual", "gesture"), ("numbers", "gestures"), False, 17)
    layout = Layout(12, 10, 20, "stay")
    params = stack_population([glorot_init(arch, np.random.default_rng(k)) for k in range(2)], torch.float32)
    inputs = Inputs.of(arch, make_batch(draw_sub_epochs(np.random.default_rng(0), layout, 2), layout, table,
                                        torch.float32))
    short = Inputs(inputs.constant, inputs.varying[:, :5], inputs.number_targets, inputs.gesture_targets,
                   inputs.loop_start)
    with pytest.raises(ValueError, match="varying"):
        Pass(params, arch, short, recurrent_core("compiled")).backward()


@pytest.mark.parametrize("condition", ["V->N,G loop", "V,G->N,G"])
def test_the_compiled_inner_loop_equals_a_pass_and_an_adam_step_per_sub_epoch(condition, table):
    """CompiledEngine moves the core's input addresses along a chunk (the core refolds the loop); a
    fresh Pass each sub-epoch must give the very same networks, across chunk boundaries."""
    import torch

    from countgrid.engines import recurrent_core
    from countgrid.engines.backprop import Inputs, Pass
    from countgrid.engines.compiled import Adam
    from countgrid.model.network import stack_population

    job = job_for(condition, reps=(0, 1), sub_epochs=20)
    job = Job(job.cell, job.arch, job.layout, job.optimiser, 20, job.seed, job.repetitions, chunk=7)
    fast = train_population(job, table)
    params = stack_population(initial_weights(job), torch.float32)
    adam = Adam(list(params.values()), job.optimiser.lr, job.optimiser.betas, job.optimiser.eps)
    streams = [SubEpochStream(job.rng(k, "train"), job.layout, 7) for k in (0, 1)]
    losses = []
    for count in (7, 7, 6):
        inputs = Inputs.of_sub_epochs(job.arch, [s.take(count) for s in streams], job.layout, table, torch.float32)
        for c in range(count):
            parts, grads = Pass(params, job.arch, inputs[c], recurrent_core("compiled")).backward()
            adam.step([grads[name] for name in params])
            losses.append(np.stack([parts[b].numpy() for b in ("numbers", "gestures")], axis=-1))
    for name, p in params.items():
        assert torch.equal(fast.params[name], p), name
    np.testing.assert_array_equal(fast.losses, np.array(losses))


# train.loss=mean: each output block's mean squared error over its units, steps and sequences, the blocks' means
# added (Keras' compile(loss='mse') with two outputs); every engine against float64 autograd of that loss
@pytest.mark.parametrize("condition", list(CONDITIONS))
def test_the_mean_loss_is_each_blocks_mean_squared_error_summed(condition, table):
    from countgrid.model.data import draw_sub_epochs
    from countgrid.model.network import forward, loss_weights, make_batch, sse, stack_population, weighted

    inputs, outputs, loop = CONDITIONS[condition]
    arch = Architecture(inputs, outputs, loop, 9)
    layout = Layout(12, 10, 20, "base", substeps=2)
    params = stack_population([glorot_init(arch, np.random.default_rng(k)) for k in range(2)], torch.float64)
    batch = make_batch(draw_sub_epochs(np.random.default_rng(1), layout, 2), layout, table, torch.float64)
    out = forward(params, arch, batch)
    targets = {"numbers": batch.numbers, "gestures": batch.gesture}
    means = sum(((out[b] - targets[b]) ** 2).mean(dim=(1, 2, 3)) for b in arch.outputs)
    torch.testing.assert_close(weighted(sse(out, batch), loss_weights(arch, layout, "mean")), means)
    assert loss_weights(arch, layout, "sum") == {b: 1.0 for b in arch.outputs}


@pytest.mark.parametrize("condition", list(CONDITIONS))
@pytest.mark.parametrize("loop_feed", ["output", "target"])
def test_hand_written_backward_of_the_mean_loss_equals_autograd(condition, loop_feed, table):
    from countgrid.engines import recurrent_core
    from countgrid.engines.backprop import Pass
    from countgrid.model.network import loss_weights, make_batch, stack_population

    inputs, outputs, loop = CONDITIONS[condition]
    arch = Architecture(inputs, outputs, loop, 17, loop_feed=loop_feed)
    weights, sub, layout, expected, truth = _autograd_truth(arch, table, loss="mean")
    params = stack_population(weights, torch.float64)
    with torch.no_grad():
        losses, grads = Pass(params, arch, make_batch(sub, layout, table, torch.float64), recurrent_core("torch"),
                             loss_weights(arch, layout, "mean")).backward()
    for block in expected:  # the losses reported stay the sums of squared errors
        torch.testing.assert_close(losses[block], expected[block], rtol=1e-10, atol=0)
    for name, g in truth.items():
        torch.testing.assert_close(grads[name], g, rtol=1e-7, atol=1e-12, msg=name)


@pytest.mark.parametrize("hidden", [3, 68])
@pytest.mark.parametrize("condition", list(CONDITIONS))
@pytest.mark.parametrize("loop_feed", ["output", "target"])
def test_compiled_backward_of_the_mean_loss_equals_autograd(condition, loop_feed, hidden, table):
    inputs, outputs, loop = CONDITIONS[condition]
    _compiled_matches_autograd(Architecture(inputs, outputs, loop, hidden, loop_feed=loop_feed), table, loss="mean")


@pytest.mark.parametrize("engine", ["compiled", "backprop", "autograd"])
@pytest.mark.parametrize("condition", ["V->N,G loop", "V,G->N,G"])
def test_every_engine_trains_the_mean_loss_as_the_reference_trainer(condition, engine, table):
    import dataclasses

    job = dataclasses.replace(job_for(condition, reps=(0, 1), sub_epochs=30, engine=engine), loss="mean")
    population = train_population(job, table)
    for i, k in enumerate(job.repetitions):
        sub_epochs = SubEpochStream(job.rng(k, "train"), job.layout, 16).take(30)
        _, reference = train_reference(job, table, initial_weights(job)[i], sub_epochs)
        np.testing.assert_allclose(population.losses[:, i].sum(-1), reference, rtol=1e-5)
    # from the same weights and sub-epochs the sum of squared errors takes other steps (Adam undoes a common
    # factor, not the blocks' new proportions), so matching the reference says the mean reached the engine
    _, summed = train_reference(dataclasses.replace(job, loss="sum"), table, initial_weights(job)[1], sub_epochs)
    assert summed[0] == reference[0] and not np.allclose(summed[1:], reference[1:], rtol=1e-3)


def test_orthogonal_recurrent_weights_leave_every_other_draw_the_default():
    from countgrid.model.network import init_weights

    arch = Architecture(("trigger", "visual"), ("numbers", "gestures"), True, 30)
    glorot = glorot_init(arch, np.random.default_rng(4))
    default = init_weights(arch, np.random.default_rng(4))
    orthogonal = init_weights(arch, np.random.default_rng(4), "orthogonal")
    for name in glorot:
        assert np.array_equal(default[name], glorot[name]), name
        if name != "context":
            assert np.array_equal(orthogonal[name], glorot[name]), name
    R = orthogonal["context"]
    np.testing.assert_allclose(R.T @ R, np.eye(30), atol=1e-12)
    assert not np.allclose(R, glorot["context"])
    # each repetition its own draw, from its init stream
    other = init_weights(arch, np.random.default_rng(5), "orthogonal")["context"]
    assert not np.allclose(R, other)


@pytest.mark.parametrize("engine", ["compiled", "backprop", "autograd"])
def test_orthogonal_initial_weights_are_what_every_engine_starts_from(engine, table):
    import dataclasses

    from countgrid.model.network import init_weights

    job = dataclasses.replace(job_for("V->N,G loop", reps=(0, 1), sub_epochs=1, engine=engine),
                              recurrent_init="orthogonal")
    starts = initial_weights(job)
    for i, k in enumerate(job.repetitions):
        assert np.array_equal(starts[i]["context"],
                              init_weights(job.arch, job.rng(k, "init"), "orthogonal")["context"])
        R = starts[i]["context"]
        np.testing.assert_allclose(R.T @ R, np.eye(68), atol=1e-10)
    trained = train_population(job, table)
    sub_epochs = SubEpochStream(job.rng(0, "train"), job.layout, 16).take(1)
    reference, _ = train_reference(job, table, starts[0], sub_epochs)
    for name, p in reference.weights.items():
        torch.testing.assert_close(trained.params[name][0], p.detach(), rtol=1e-4, atol=1e-6, msg=name)


@pytest.mark.parametrize("pad, start, expected", [("base", "pad", "base"), ("base", "zero", "zero"),
                                                  ("stay", "pad", "zero"), ("stay", "zero", "zero")])
def test_the_loops_input_at_t0_is_the_chosen_gesture_in_every_engines_inputs(pad, start, expected, table):
    from countgrid.engines.backprop import Inputs
    from countgrid.model.data import draw_sub_epochs
    from countgrid.model.network import make_batch

    layout = Layout(12, 10, 20, pad, loop_start=start)
    arch = Architecture(*CONDITIONS["V->N,G loop"], 5)
    want = table.prototypes[table.base_index if expected == "base" else table.zero_index]
    batch = make_batch(draw_sub_epochs(np.random.default_rng(0), layout, 1), layout, table, torch.float64)
    chunk = Inputs.of_sub_epochs(arch, [draw_sub_epochs(np.random.default_rng(0), layout, 2)], layout, table,
                                 torch.float64)
    np.testing.assert_array_equal(batch.loop_start.numpy(), want)
    np.testing.assert_array_equal(chunk.loop_start.numpy(), want)
    assert layout.loop_starts_at_zero() == (pad == "base" and start == "zero")


@pytest.mark.parametrize("engine", ["compiled", "backprop", "autograd"])
@pytest.mark.parametrize("loop_feed", ["output", "target"])
def test_every_engine_trains_a_loop_starting_at_zero_under_base_as_the_reference_trainer(engine, loop_feed, table):
    import dataclasses

    job = job_for("V->N,G loop", "base", reps=(0, 1), sub_epochs=30, engine=engine, loop_feed=loop_feed)
    job = dataclasses.replace(job, layout=dataclasses.replace(job.layout, loop_start="zero"))
    population = train_population(job, table)
    for i, k in enumerate(job.repetitions):
        sub_epochs = SubEpochStream(job.rng(k, "train"), job.layout, 16).take(30)
        _, reference = train_reference(job, table, initial_weights(job)[i], sub_epochs)
        np.testing.assert_allclose(population.losses[:, i].sum(-1), reference, rtol=1e-5)
    # from the same weights and sub-epochs, the base start gives other losses from the first step
    based = dataclasses.replace(job, layout=dataclasses.replace(job.layout, loop_start="pad"))
    sub_epochs = SubEpochStream(job.rng(0, "train"), job.layout, 16).take(1)
    _, zero_first = train_reference(job, table, initial_weights(job)[0], sub_epochs)
    _, base_first = train_reference(based, table, initial_weights(job)[0], sub_epochs)
    assert zero_first[0] != base_first[0]


# model.loop_gradient=stopped: the output-fed loop's copy is an input of the next step, the gradient not followed
# back through it; every engine against float64 autograd of the same forward pass with the looped output detached
@pytest.mark.parametrize("hidden", [3, 17, 68])
@pytest.mark.parametrize("core", ["torch", "compiled"])
@pytest.mark.parametrize("pad", ["stay", "base"])
def test_backward_with_the_loops_gradient_stopped_equals_autograd(core, hidden, pad, table):
    from countgrid.engines import recurrent_core
    from countgrid.engines.backprop import Pass
    from countgrid.model.network import make_batch, stack_population

    arch = Architecture(*CONDITIONS["V->N,G loop"], hidden, loop_gradient="stopped")
    weights, sub, layout, expected, truth = _autograd_truth(arch, table, pad)
    _, _, _, _, closed = _autograd_truth(Architecture(*CONDITIONS["V->N,G loop"], hidden), table, pad)
    assert not torch.allclose(truth["gestures"], closed["gestures"])  # stopping the loop changes the gradients
    dtype = torch.float64 if core == "torch" else torch.float32
    params = stack_population(weights, dtype)
    with torch.no_grad():
        losses, grads = Pass(params, arch, make_batch(sub, layout, table, dtype), recurrent_core(core)).backward()
    for block in expected:
        torch.testing.assert_close(losses[block].double(), expected[block], rtol=1e-5, atol=0)
    for name, g in truth.items():
        scale = g.abs().max().item()
        torch.testing.assert_close(grads[name].double(), g, rtol=1e-5, atol=1e-5 * scale, msg=name)


@pytest.mark.parametrize("engine", ["compiled", "backprop", "autograd"])
def test_every_engine_trains_with_the_loops_gradient_stopped_as_the_reference_trainer(engine, table):
    import dataclasses

    job = job_for("V->N,G loop", "base", reps=(0, 1), sub_epochs=30, engine=engine)
    job = dataclasses.replace(job, arch=dataclasses.replace(job.arch, loop_gradient="stopped"))
    population = train_population(job, table)
    for i, k in enumerate(job.repetitions):
        sub_epochs = SubEpochStream(job.rng(k, "train"), job.layout, 16).take(30)
        _, reference = train_reference(job, table, initial_weights(job)[i], sub_epochs)
        np.testing.assert_allclose(population.losses[:, i].sum(-1), reference, rtol=1e-5)


def test_the_loops_gradient_is_stopped_only_where_there_is_one_to_stop():
    for loop, feed in ((True, "target"), (False, "output")):
        assert not Architecture(*CONDITIONS["V->N,G loop"][:2], loop, 5, loop_feed=feed,
                                loop_gradient="stopped").loop_stops_gradient
    assert Architecture(*CONDITIONS["V->N,G loop"], 5, loop_gradient="stopped").loop_stops_gradient


def _tensorflow_adam(params, grads_per_step, lr, betas, eps):
    """TensorFlow 1's AdamOptimizer in float64, as its documentation writes it: eps is "epsilon hat", added to
    sqrt(v), and the bias corrections fold into the step size lr_t = lr sqrt(1 - beta2^t) / (1 - beta1^t)."""
    b1, b2 = betas
    p = [x.double().clone() for x in params]
    m = [torch.zeros_like(x) for x in p]
    v = [torch.zeros_like(x) for x in p]
    for t, grads in enumerate(grads_per_step, start=1):
        lr_t = lr * (1 - b2**t) ** 0.5 / (1 - b1**t)
        for i, g in enumerate(grads):
            m[i] = b1 * m[i] + (1 - b1) * g.double()
            v[i] = b2 * v[i] + (1 - b2) * g.double() ** 2
            p[i] = p[i] - lr_t * m[i] / (v[i].sqrt() + eps)
    return p


@pytest.mark.parametrize("adam", ["compiled", "torch"])
def test_the_epsilon_hat_adam_is_tensorflows_update(adam):
    """train.adam_eps_form=epsilon_hat, with gradients small enough (1e-8) for eps to matter: each Adam of the
    engines follows TensorFlow's formula, and Algorithm 1's eps would not."""
    from countgrid.engines import TorchAdam
    from countgrid.engines.compiled import Adam

    rng = torch.Generator().manual_seed(1)
    start = [torch.randn(3, 20, 5, generator=rng), torch.randn(3, 5, generator=rng)]
    steps = [[torch.randn(p.shape, generator=rng) * 1e-8 for p in start] for _ in range(50)]
    settings = dict(lr=0.01, betas=(0.9, 0.999), eps=1e-7)
    ours = [p.clone() for p in start]
    if adam == "compiled":
        optimiser = Adam(ours, eps_hat=True, **settings)
        for grads in steps:
            optimiser.step(grads)
    else:
        named = {str(i): p for i, p in enumerate(ours)}
        optimiser = TorchAdam(named, settings["lr"], settings["betas"], settings["eps"], eps_hat=True)
        for grads in steps:
            for p, g in zip(ours, grads):
                p.grad = g.clone()
            optimiser.step()
    expected = _tensorflow_adam(start, steps, **settings)
    algorithm_1 = _tensorflow_adam(start, steps, settings["lr"], settings["betas"], 0.0)  # a different eps
    for p, q, r in zip(ours, expected, algorithm_1):
        torch.testing.assert_close(p.double(), q, rtol=1e-5, atol=1e-6)
        assert not torch.allclose(q, r, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("engine", ["compiled", "backprop", "autograd"])
def test_every_engine_trains_the_epsilon_hat_adam_as_the_reference_trainer_and_resumes_it(engine, table):
    import dataclasses

    job = job_for("V,G->N,G", reps=(0, 1), sub_epochs=40, engine=engine, hidden=17)
    job = dataclasses.replace(job, optimiser=dataclasses.replace(job.optimiser, eps=1e-3, eps_form="epsilon_hat"))
    population = train_population(job, table)
    for i, k in enumerate(job.repetitions):
        sub_epochs = SubEpochStream(job.rng(k, "train"), job.layout, 16).take(40)
        _, reference = train_reference(job, table, initial_weights(job)[i], sub_epochs)
        np.testing.assert_allclose(population.losses[:, i].sum(-1), reference, rtol=1e-5)
        # eps 1e-3 is large enough for its form to show in 40 steps
        _, other = train_reference(dataclasses.replace(job, optimiser=dataclasses.replace(job.optimiser,
                                   eps_form="algorithm_1")), table, initial_weights(job)[i], sub_epochs)
        assert not np.allclose(other[1:], reference[1:], rtol=1e-4)
    first = train_population(dataclasses.replace(job, sub_epochs=24), table)
    rest = train_population(job, table, resume=first.state)
    for name in population.params:
        assert torch.equal(rest.params[name], population.params[name]), name
