"""A look inside (countgrid.inspect): networks kept with keep_weights=true, their hidden states, principal
components and the count read out linearly from them."""

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
import torch

from countgrid.model.data import Layout, draw_sub_epochs
from countgrid.model.network import Architecture, forward, glorot_init, make_batch, stack_population
from countgrid.report import networks as look
from countgrid.runs import keys
from tests.conftest import ROOT


def test_the_count_so_far_is_the_words_said_up_to_each_step():
    counts = look.count_so_far(np.array([0, 3, 10]), steps=12)
    assert counts[0].tolist() == [0] * 12
    assert counts[1].tolist() == [1, 2, 3] + [3] * 9
    assert counts[2].tolist() == list(range(1, 11)) + [10, 10]


def test_a_state_that_holds_the_count_is_read_out_and_noise_is_not():
    rng = np.random.default_rng(0)
    counts = look.count_so_far(np.arange(11), steps=12)  # [S=11, T=12]
    sets, hidden = 6, 16
    mixing = rng.normal(size=(11, hidden))
    coded = np.eye(11)[counts] @ mixing + 0.05 * rng.normal(size=(sets, 11, 12, hidden))
    assert look.readout_accuracy(coded, counts).min() == 1.0
    noise = rng.normal(size=(sets, 11, 12, hidden))
    assert look.readout_accuracy(noise, counts).mean() < 0.5


def test_principal_components_find_the_direction_states_move_along():
    rng = np.random.default_rng(1)
    along = rng.normal(size=(200, 1))
    direction = rng.normal(size=(1, 8))
    states = along @ direction + 1e-3 * rng.normal(size=(200, 8)) + 5.0
    projected, share = look.principal_components(states)
    assert share[0] > 0.999
    assert abs(np.corrcoef(projected[:, 0], along[:, 0])[0, 1]) > 0.999


def test_the_hidden_states_kept_are_those_the_outputs_are_read_from(table):
    arch = Architecture(("trigger", "visual"), ("numbers", "gestures"), loop=True, hidden=9)
    layout = Layout(12, 10, 20, "stay")
    params = stack_population([glorot_init(arch, np.random.default_rng(k)) for k in range(2)], torch.float64)
    sub = draw_sub_epochs(keys.stream("x", "test"), layout, 2)
    batch = make_batch(sub, layout, table, torch.float64)
    plain = forward(params, arch, batch)
    kept = forward(params, arch, batch, keep_hidden=True)
    for block in ("numbers", "gestures"):
        assert torch.equal(plain[block], kept[block])
    numbers = torch.sigmoid(kept["hidden"] @ params["numbers"][:, None] + params["numbers_bias"][:, None, None])
    torch.testing.assert_close(numbers, kept["numbers"], rtol=0, atol=1e-12)


@pytest.fixture
def kept_run(tmp_path, app):
    run = tmp_path / "run"
    app("condition=c8", "debug=smoke", "test_sets=4", "keep_weights=true", f"hydra.run.dir={run}")
    return run


def test_a_run_that_keeps_its_networks_writes_each_repetition_that_scores_as_reported(kept_run):
    from countgrid.config import gesture_table
    from countgrid.runs import grid
    from countgrid.runs.folder import Run
    from countgrid.runs.training import evaluate

    networks = look.load_networks(kept_run)
    assert sorted(networks) == [("c8", 0), ("c8", 1)]
    run = Run(kept_run)
    table = gesture_table(run.cfg)
    settings = grid.settings(run.cfg, table)
    job = run.cells[0].job(settings, (0, 1))
    params = stack_population([networks[("c8", k)] for k in (0, 1)], torch.float32)
    scores = evaluate(params, job, table, settings.test_sets, "test", settings.rules)
    assert np.allclose(scores["counting"], run.frame.sort_values("repetition").counting, rtol=0, atol=1e-9)


def test_inspect_writes_its_figures_and_table(kept_run, capsys):
    look.main([str(kept_run), "--repetitions", "2"])
    assert "inspect.md" in capsys.readouterr().out
    assert (kept_run / "figures" / "inspect" / "c8_hidden.png").stat().st_size > 0
    assert (kept_run / "figures" / "inspect" / "readout.png").stat().st_size > 0
    table = pd.read_csv(kept_run / "inspect.csv")
    assert table.cell.tolist() == ["c8"]
    steps = [f"t{t}" for t in range(12)]
    assert table[steps].to_numpy().min() >= 0 and table[steps].to_numpy().max() <= 100
    assert "| c8 | yes | 2 |" in (kept_run / "inspect.md").read_text()


def test_a_fresh_process_inspects_a_run_whose_saved_config_keeps_the_schemas_default_unresolved(kept_run, tmp_path):
    from conftest import run_countgrid

    # n_jobs as Hydra saved it, ${countgrid_cpus:}: the resolver is registered by a call, never on import
    assert "${countgrid_cpus:}" in (kept_run / ".hydra" / "config.yaml").read_text()
    run_countgrid(str(kept_run), "--repetitions", "1", "--out", str(tmp_path / "looked"), cwd=tmp_path,
                  module="countgrid.inspect")
    assert (tmp_path / "looked" / "inspect.md").exists()


def test_a_run_that_kept_no_networks_is_refused_saying_how_to_keep_them(tmp_path, app):
    run = tmp_path / "run"
    app("condition=c1", "debug=smoke", f"hydra.run.dir={run}")
    assert not (run / "networks.npz").exists()
    proc = subprocess.run([sys.executable, "-m", "countgrid.inspect", str(run)], cwd=ROOT, capture_output=True,
                          text=True, check=False)
    assert proc.returncode == 2
    assert "keep_weights=true" in proc.stderr and "Traceback" not in proc.stderr
    assert not (run / "inspect.md").exists()


def test_a_folder_that_is_no_run_is_refused(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "countgrid.inspect", str(tmp_path)], cwd=ROOT, capture_output=True,
                          text=True, check=False)
    assert proc.returncode == 2 and "no results.csv" in proc.stderr and "Traceback" not in proc.stderr


def test_a_run_that_keeps_the_networks_writes_the_stored_ones_without_training(tmp_path, app):
    store = tmp_path / "store.sqlite"
    app("condition=c1", "debug=smoke", f"store={store}", f"hydra.run.dir={tmp_path / 'plain'}")
    app("condition=c1", "debug=smoke", f"store={store}", "keep_weights=true", f"hydra.run.dir={tmp_path / 'kept'}")
    app("condition=c1", "debug=smoke", f"store={store}", "keep_weights=true", f"hydra.run.dir={tmp_path / 'again'}")
    # Hydra's log of each run (its run directory's countgrid.log)
    assert "2 networks in" in (tmp_path / "kept" / "countgrid.log").read_text()
    assert "2 networks in" in (tmp_path / "again" / "countgrid.log").read_text()
    kept, again = look.load_networks(tmp_path / "kept"), look.load_networks(tmp_path / "again")
    assert sorted(kept) == sorted(again) == [("c1", 0), ("c1", 1)]
    for key, weights in kept.items():
        for name, w in weights.items():
            assert np.array_equal(w, again[key][name])
    plain = pd.read_csv(tmp_path / "plain" / "results.csv")
    assert plain.counting.tolist() == pd.read_csv(tmp_path / "kept" / "results.csv").counting.tolist()


def test_networks_that_are_not_the_cells_are_refused_naming_the_file(kept_run, capsys):
    with np.load(kept_run / "networks.npz") as arrays:
        weights = {k: arrays[k] for k in arrays.files}
    weights["c8/1/context"] = weights["c8/1/context"][:-1]
    np.savez(kept_run / "networks.npz", **weights)
    with pytest.raises(SystemExit) as stop:
        look.main([str(kept_run)])
    assert stop.value.code == 2
    error = capsys.readouterr().err
    assert "networks.npz: c8/1 is not a network of this cell" in error
    assert not (kept_run / "inspect.md").exists()


@pytest.mark.parametrize("module", ["countgrid.inspect",
                                    pytest.param("countgrid.report", marks=(pytest.mark.slow, pytest.mark.slow_ci))])
def test_a_results_file_without_its_run_is_refused_in_one_line(module, kept_run, tmp_path):
    alone = tmp_path / "alone"
    alone.mkdir()
    (alone / "results.csv").write_bytes((kept_run / "results.csv").read_bytes())
    proc = subprocess.run([sys.executable, "-m", module, str(alone)], cwd=ROOT, capture_output=True, text=True,
                          check=False)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr
    assert f"{alone} is not a whole run directory" in proc.stderr and ".hydra/config.yaml" in proc.stderr
