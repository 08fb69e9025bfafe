"""The commands of the README, run as a user runs them."""

import importlib
import sys
import textwrap

import pandas as pd
import pytest
from conftest import run_countgrid
from test_outputs import assert_documented

from countgrid.bench import main as bench_main
from countgrid.cli import command
from countgrid.config import ConfigError
from countgrid.report import main as report_main
from countgrid.runner import Interrupted


def test_study_1_smoke_run_writes_results_and_report(tmp_path, app):
    run = tmp_path / "run"
    app("+study=1", "debug=smoke", f"hydra.run.dir={run}")
    results = pd.read_csv(run / "results.csv")
    assert len(results) == 16
    for column in ("study", "cell", "repetition", "seed", "counting", "gestures", "diverged", "final_loss"):
        assert column in results.columns
    assert "condition" not in results.columns  # every cell is the condition of its name: said once, as cell
    assert results.loc[results.cell == "c1", "gestures"].isna().all()
    assert results.loc[results.cell == "c2", "counting"].isna().all()
    assert results.loc[results.cell == "c8", ["counting", "gestures"]].notna().all().all()
    report = (run / "report.md").read_text()
    assert "90.3 (4.9)" in report and "| c8 |" in report
    assert (run / ".hydra" / "config.yaml").exists()
    assert (run / "countgrid.log").exists()  # the Hydra job is named countgrid, not __main__


def test_the_help_names_countgrid_and_the_overrides_a_user_reaches_for(tmp_path):
    text = run_countgrid("--help", cwd=tmp_path).stdout
    assert text.startswith("countgrid: ") and "__main__" not in text
    for override in ("+study=1", "reading=spec|inferred", "scoring.gesture_window", "gestures.scale", "store=DIR/"):
        assert override in text


def test_a_new_condition_is_one_yaml_file_on_the_search_path(tmp_path, app):
    extra = tmp_path / "myconf" / "condition"
    extra.mkdir(parents=True)
    (extra / "pointing_only.yaml").write_text(textwrap.dedent("""\
        description: "G -> G (a condition of my own)"
        inputs: [trigger, gesture]
        outputs: [gestures]
        loop: false
        """))
    run = tmp_path / "run"
    app("condition=pointing_only", f"hydra.searchpath=[file://{tmp_path / 'myconf'}]", "debug=smoke",
        f"hydra.run.dir={run}")
    results = pd.read_csv(run / "results.csv")
    assert list(results.cell) == ["pointing_only"] * 2
    assert results.gestures.between(0, 100).all() and results.counting.isna().all()


def test_a_bad_value_exits_non_zero_with_one_message_and_no_results(tmp_path):
    run = tmp_path / "run"
    proc = run_countgrid("model.hidden=-5", f"hydra.run.dir={run}", cwd=tmp_path, check=False)
    assert proc.returncode != 0
    assert "model.hidden" in proc.stderr and "positive integer" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (run / "results.csv").exists()


def test_study_2_smoke_run_has_eight_stage_2_cells_and_the_stage_rows(tmp_path, app):
    run = tmp_path / "run"
    app("+study=2", "gesture_pad=base", "debug=smoke", "study.stages.recite.length=200", f"hydra.run.dir={run}",
        f"store={tmp_path / 'store.sqlite'}")
    results = pd.read_csv(run / "results.csv")
    stage2 = results[results.stage.astype(str) == "2"]
    assert stage2.cell.nunique() == 8 and len(stage2) == 16
    assert set(results.loc[results.stage.astype(str) != "2", "cell"]) == {"1A", "1B"}
    assert set(stage2.pretrain) == {"No", "1A", "1B", "Both"}
    assert (results.gesture_pad == "base").all() and set(stage2["loop"]) == {True, False}
    import numpy as np

    losses = np.load(run / "losses.npz")
    assert losses["L_Both/1"].shape == (300, 2)  # per sub-epoch: counting part, gesture part
    report = (run / "report.md").read_text()
    assert "99.6 (0.4)" in report and "45.3 (4.0)" in report  # the base-padding columns of the paper


def test_multirun_over_both_paddings(tmp_path, app):
    app("-m", "+study=2", "gesture_pad=stay,base", "repetitions=1", "test_sets=1", "train.sub_epochs=100",
        "study.stages.recite.length=100", "n_jobs=1", f"hydra.sweep.dir={tmp_path / 'multi'}",
        f"store={tmp_path / 'store.sqlite'}")
    pads = {pd.read_csv(tmp_path / "multi" / str(i) / "results.csv").gesture_pad.unique()[0] for i in (0, 1)}
    assert pads == {"stay", "base"}
    # The report command combines the two runs into Tables II and III whole.
    report_main([str(tmp_path / "multi"), "--out", str(tmp_path / "both")])
    report = (tmp_path / "both" / "report.md").read_text()
    for row in ("| stay | L |", "| stay | NL |", "| base | L |", "| base | NL |"):
        assert row in report
    assert "counting L, 1B: B > S" in report


def test_a_sweep_gets_a_report_per_setting_and_a_sensitivity_report(tmp_path, app):
    app("-m", "+study=1", "gestures.scale=0.5,1", "repetitions=2", "test_sets=1", "train.sub_epochs=60", "n_jobs=1",
        f"hydra.sweep.dir={tmp_path / 'multi'}", "store=null")
    report_main([str(tmp_path / "multi")])
    multi = tmp_path / "multi"
    table = pd.read_csv(multi / "sensitivity.csv")
    assert list(table.setting) == ["paper", "gestures.scale=0.5", "gestures.scale=1"]
    assert list(table["gestures_scale"].iloc[1:]) == [0.5, 1.0]  # identifier column names (docs/outputs.md)
    values = [c for c in table.columns if c.startswith("stay_c")]
    assert len(values) == 12 and table.loc[0, "stay_c1_counting"] == 90.3  # Table I, the paper's row first
    assert_documented(table, "sensitivity.csv")
    assert (table.published.iloc[1:] == 12).all() and (table.claims.iloc[1:] == 5).all()
    for setting in table.setting.iloc[1:]:
        fidelity = pd.read_csv(multi / setting / "fidelity.csv")
        row = table[table.setting == setting].iloc[0]
        assert row.indistinguishable == (fidelity.verdict == "indistinguishable").sum()
        assert row["stay_c8_gestures"] == fidelity.set_index("value").loc["stay c8 gestures", "mean"]
        assert (multi / setting / "report.md").read_text().count("reading spec") == 1
    assert (multi / "figures" / "sensitivity.png").stat().st_size > 0
    text = (multi / "sensitivity.md").read_text()
    assert "gestures.scale=0.5" in text and "| stay c3 gestures | 34.2 (2.9) |" in text
    row = table[table.setting == "gestures.scale=0.5"].iloc[0]
    assert f"| gestures.scale=0.5 | {int(row.indistinguishable)} of 12 | {int(row.claims_reproduced)} of 5 |" in text


def test_the_benchmark_times_the_start_middle_and_end_and_ends_with_the_speedup_line(tmp_path, capsys):
    args = ["--repetitions", "2", "--schedule", "120", "--sub-epochs", "20", "--baseline-sub-epochs", "4",
            "--rounds", "2", "--states", str(tmp_path / "states")]
    bench_main(args)
    first = capsys.readouterr().out
    lines = first.strip().splitlines()
    assert "at its start, middle and end, each the fastest of 2 rounds" in lines[1]
    assert lines[-1].startswith("speedup: ") and float(lines[-1].split()[1]) > 0
    for condition in ("c8 (", "c4 (", "c8 leaky (tau 2, 3 substeps):"):  # Study 1's two, the continuous study's
        block = first[first.index(f"\n{condition}"):]
        for phase, position in (("start", 0), ("middle", 50), ("end", 100)):
            assert f"  {phase:<6} (from sub-epoch {position:>5}): baseline " in block
        assert "whole schedule (start + 2 middle + end) / 4" in block and "at the end / at the start" in block
    assert "share of a 120-sub-epoch population run" in first
    assert first.count("training the states at sub-epochs [50, 100] once") == 3
    # the late states are trained once and reused by later runs
    bench_main(args)
    again = capsys.readouterr().out
    assert "training the states" not in again and again.strip().splitlines()[-1].startswith("speedup: ")
    with pytest.raises(SystemExit):
        bench_main([*args, "--rounds", "0"])
    assert "--rounds must be at least 1 (got 0)" in capsys.readouterr().err


@pytest.mark.parametrize("error, code, says", [
    (ConfigError("model.hidden", -5, "it must be a positive integer"), 2, "config error: model.hidden = -5"),
    (Interrupted("interrupted (SIGTERM); rerun the same command to resume"), 130, "rerun the same command"),
    (OSError(28, "No space left on device"), 1, "No space left on device"),
])
def test_every_command_ends_a_failure_the_same_way(error, code, says, tmp_path, monkeypatch, capsys):
    """countgrid, countgrid.tune and countgrid.robot are each a task under cli.command: one line on stderr
    and the exit code of the kind of failure, never a traceback."""
    @command("config")
    def failing(cfg):
        raise error

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", ["countgrid", "debug=smoke", f"hydra.run.dir={tmp_path / 'run'}"])
    with pytest.raises(SystemExit) as stop:
        failing()
    assert stop.value.code == code
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_every_command_starts_with_the_preflight(tmp_path, monkeypatch, capsys):
    """A malformed YAML file a command composes is one message and exit 2 before Hydra starts, for
    every command (the search once skipped this check)."""
    broken = tmp_path / "mine" / "condition"
    broken.mkdir(parents=True)
    (broken / "bad.yaml").write_text("inputs: [trigger, visual\noutputs: [numbers]\n")
    monkeypatch.chdir(tmp_path)
    for module in ("countgrid.__main__", "countgrid.tune"):
        monkeypatch.setattr(sys, "argv", [module, "+study=1", "condition=bad",
                                          f"hydra.searchpath=[file://{tmp_path / 'mine'}]"])
        with pytest.raises(SystemExit) as stop:
            importlib.import_module(module).main()
        assert stop.value.code == 2
        err = capsys.readouterr().err
        assert "bad.yaml, line 2: malformed YAML" in err and "Traceback" not in err
