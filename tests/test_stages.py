"""docs/model.md#study-2-tables-ii-and-iii: pre-training stages and the transplant into Stage 2 networks."""

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir

from countgrid.config import CONF_DIR, ConfigError, validate
from countgrid.model.data import Layout, draw_sub_epochs
from countgrid.model.network import Architecture, forward, glorot_init, make_batch, stack_population
from countgrid.model.stages import segments, transplant
from countgrid.runs import grid

RECITE = Architecture(("trigger",), ("numbers",), False, 20)
POINT = Architecture(("trigger", "visual"), ("gestures",), False, 68)


def trained_like(arch, seed):
    """Weights with non-zero biases, so that copying biases is checked too."""
    rng = np.random.default_rng(seed)
    w = glorot_init(arch, rng)
    return {k: (v if v.ndim == 2 else rng.normal(size=v.shape)) for k, v in w.items()}


def stage2(loop):
    return Architecture(("trigger", "visual"), ("numbers", "gestures"), loop, 88)


def zero_cross_weights(w, arch, seg_a, seg_b):
    rows = arch.input_rows()
    w["input"][rows["visual"], seg_a] = 0  # visual -> recitation units
    if "loop" in rows:
        w["input"][rows["loop"]] = 0
    w["context"][seg_a, seg_b] = 0
    w["context"][seg_b, seg_a] = 0
    w["numbers"][seg_b] = 0
    w["gestures"][seg_a] = 0
    return w


def outputs(arch, weights, layout, table, block):
    sub = draw_sub_epochs(np.random.default_rng(3), layout, 1)  # one network: P = 1
    batch = make_batch(sub, layout, table, torch.float64)
    with torch.no_grad():
        return forward(stack_population([weights], torch.float64), arch, batch)[block].numpy()


@pytest.mark.parametrize("loop", [True, False])
def test_stage_2_reproduces_both_stages_where_cross_weights_are_zero(loop, table):
    a, b = trained_like(RECITE, 1), trained_like(POINT, 2)
    arch = stage2(loop)
    seg_a, seg_b = segments([("recite", RECITE), ("point", POINT)])
    w = transplant(arch, glorot_init(arch, np.random.default_rng(0)), [(seg_a, a), (seg_b, b)])
    w = zero_cross_weights(w, arch, seg_a.hidden, seg_b.hidden)
    recitation = Layout(12, 10, 20, "stay", recitation=True)
    np.testing.assert_allclose(outputs(arch, w, recitation, table, "numbers"),
                               outputs(RECITE, a, recitation, table, "numbers"), rtol=1e-12, atol=1e-12)
    pointing = Layout(12, 10, 20, "base")
    np.testing.assert_allclose(outputs(arch, w, pointing, table, "gestures"),
                               outputs(POINT, b, pointing, table, "gestures"), rtol=1e-12, atol=1e-12)


def test_only_the_pretrained_blocks_are_copied(table):
    a = trained_like(RECITE, 1)
    arch = stage2(True)
    init = glorot_init(arch, np.random.default_rng(0))
    seg_a, _ = segments([("recite", RECITE), ("point", POINT)])
    w = transplant(arch, init, [(seg_a, a)])  # 1A only: the 1B units stay as drawn
    assert np.array_equal(w["input"][0:1, :20], a["input"])
    assert np.array_equal(w["context"][:20, :20], a["context"])
    assert np.array_equal(w["numbers"][:20], a["numbers"]) and np.array_equal(w["numbers_bias"], a["numbers_bias"])
    assert np.array_equal(w["hidden_bias"][:20], a["hidden_bias"]) and not w["hidden_bias"][20:].any()
    for name in ("input", "context", "gestures"):
        untouched = np.ones(init[name].shape, bool)
        if name == "input":
            untouched[0:1, :20] = False
        if name == "context":
            untouched[:20, :20] = False
        assert np.array_equal(w[name][untouched], init[name][untouched])
    assert not w["gestures_bias"].any()


@pytest.fixture
def study2():
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        yield lambda *o: compose(config_name="config", overrides=["+study='2'", *o])


def test_study_2_cells_are_the_papers(study2):
    cfg = study2("gesture_pad=base")
    validate(cfg)
    cells = {c.name: c for c in grid.cells(cfg)}
    assert list(cells)[:2] == ["1A", "1B"]
    assert cells["1A"].recitation and cells["1A"].sub_epochs == 7000 and cells["1A"].arch.hidden == 20
    assert cells["1B"].lr == 0.02 and cells["1B"].sub_epochs == 20000 and cells["1B"].paper["gestures"] == (45.3, 4.0)
    for loop in ("L", "NL"):
        assert cells[f"{loop}_No"].arch.hidden == 68 and cells[f"{loop}_No"].lr == 0.005
        for option, stages in (("1A", ("1A",)), ("1B", ("1B",)), ("Both", ("1A", "1B"))):
            cell = cells[f"{loop}_{option}"]
            assert cell.arch.hidden == 88 and cell.lr == 0.001 and tuple(s.name for s in cell.stages) == stages
            assert cell.labels == {"stage": "2", "pretrain": option}
            assert cell.arch.loop == (loop == "L")
    assert cells["L_Both"].paper == {"counting": (99.6, 0.4), "gestures": (56.5, 2.3)}
    assert grid.cells(study2("gesture_pad=stay"))[-1].paper["counting"] == (97.8, 1.0)


def test_a_stage_that_does_not_fit_its_cell_is_refused(study2):
    cfg = study2("study.stages.point.inputs=[trigger,visual,gesture]")
    with pytest.raises(ConfigError, match="study.cells.L_1B.pretrain.*no input block gesture"):
        grid.cells(cfg)


def test_an_unknown_stage_is_refused(study2):
    cfg = study2("study.cells.L_1A.pretrain=[sing]")
    with pytest.raises(ConfigError, match="study.cells.L_1A.pretrain.*recite, point"):
        validate(cfg)


def test_by_default_the_L_and_NL_cells_start_from_the_same_stage_networks(study2):
    cells = {c.name: c for c in grid.cells(study2())}
    assert [c.name for c in cells.values() if c.is_stage] == ["1A", "1B"]
    for option in ("1A", "1B", "Both"):
        assert cells[f"L_{option}"].stages == cells[f"NL_{option}"].stages


def test_per_loop_stage_networks_are_stage_cells_of_each_loop_variant_with_keys_of_their_own(study2):
    from countgrid.config import gesture_table
    from countgrid.runs import keys

    shared_cfg, cfg = study2(), study2("study.stage2.stage_networks=per_loop")
    validate(cfg)
    shared = {c.name: c for c in grid.cells(shared_cfg)}
    cells = {c.name: c for c in grid.cells(cfg)}
    assert [c.name for c in cells.values() if c.is_stage] == ["1A_L", "1A_NL", "1B_L", "1B_NL"]
    for variant in ("L", "NL"):
        assert [s.name for s in cells[f"{variant}_Both"].stages] == [f"1A_{variant}", f"1B_{variant}"]
        assert [s.name for s in cells[f"{variant}_1B"].stages] == [f"1B_{variant}"]
        assert cells[f"1B_{variant}"].paper == shared["1B"].paper  # each is a training of the paper's Stage 1B
    settings = grid.settings(cfg, gesture_table(cfg))

    def key(of, name):
        return keys.network_key(of[name].job(settings, (0,)), 0)

    stage_keys = {key(cells, name) for name in ("1B_L", "1B_NL", "1A_L", "1A_NL")}
    assert len(stage_keys | {key(shared, "1A"), key(shared, "1B")}) == 6
    assert keys.network_description(cells["1B_L"].job(settings, (0,)), 0)["for"] == "loop"
    # the cells without pre-training are unchanged (the same networks as Study 1's), the pre-trained ones not
    assert key(cells, "L_No") == key(shared, "L_No") and key(cells, "L_1B") != key(shared, "L_1B")


def test_a_run_with_per_loop_stage_networks_starts_each_loop_variant_from_its_own(study2, monkeypatch):
    from countgrid.config import gesture_table
    from countgrid.runs import runner

    cfg = study2("study.stage2.stage_networks=per_loop", "repetitions=1", "test_sets=1", "train.sub_epochs=6",
                 "study.stages.recite.length=6", "n_jobs=1", "store=null")
    started = []  # (the cell's loop, the stage networks it was built from)
    original = runner.transplant

    def recording(cell, init, pretrained):
        started.append((cell.loop, [stage for _, stage in pretrained]))
        return original(cell, init, pretrained)

    monkeypatch.setattr(runner, "transplant", recording)
    results, _ = runner.run_study(grid.settings(cfg, gesture_table(cfg)), grid.cells(cfg), gesture_table(cfg), None)
    trained = {r.row["cell"]: r.weights for r in results}
    assert {"1A_L", "1A_NL", "1B_L", "1B_NL"} <= set(trained)
    assert not np.array_equal(trained["1B_L"]["context"], trained["1B_NL"]["context"])
    assert sorted(loop for loop, _ in started) == [False] * 3 + [True] * 3  # 1A, 1B and Both of each variant
    for loop, stages in started:
        for stage in stages:
            name = {20: "1A", 68: "1B"}[stage["context"].shape[0]]  # which stage, by its hidden units
            own = trained[f"{name}_{'L' if loop else 'NL'}"]
            assert all(np.array_equal(stage[k], own[k]) for k in own)
