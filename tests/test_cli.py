"""The commands of the README, run as a user runs them."""

import textwrap

import pandas as pd
from conftest import run_countgrid

SMOKE = ["repetitions=2", "test_sets=2", "train.sub_epochs=300"]


def test_study_1_smoke_run_writes_results_and_report(tmp_path):
    run = tmp_path / "run"
    run_countgrid("+study=1", *SMOKE, f"hydra.run.dir={run}", cwd=tmp_path)
    results = pd.read_csv(run / "results.csv")
    assert len(results) == 16
    for column in ("study", "cell", "condition", "repetition", "seed", "counting", "gestures", "diverged",
                   "final_loss"):
        assert column in results.columns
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


def test_a_new_condition_is_one_yaml_file_on_the_search_path(tmp_path):
    extra = tmp_path / "myconf" / "condition"
    extra.mkdir(parents=True)
    (extra / "pointing_only.yaml").write_text(textwrap.dedent("""\
        description: "G -> G (a condition of my own)"
        inputs: [trigger, gesture]
        outputs: [gestures]
        loop: false
        """))
    run = tmp_path / "run"
    run_countgrid("condition=pointing_only", f"hydra.searchpath=[file://{tmp_path / 'myconf'}]",
                  "repetitions=2", "test_sets=2", "train.sub_epochs=200", f"hydra.run.dir={run}", cwd=tmp_path)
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


def test_study_2_smoke_run_has_eight_stage_2_cells_and_the_stage_rows(tmp_path):
    run = tmp_path / "run"
    run_countgrid("+study=2", "gesture_pad=base", *SMOKE, "study.stages.recite.length=200", f"hydra.run.dir={run}",
                  f"store={tmp_path / 'store.sqlite'}", cwd=tmp_path)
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


def test_multirun_over_both_paddings(tmp_path):
    proc = run_countgrid("-m", "+study=2", "gesture_pad=stay,base", "repetitions=1", "test_sets=1",
                         "train.sub_epochs=100", "study.stages.recite.length=100", "n_jobs=1",
                         f"hydra.sweep.dir={tmp_path / 'multi'}", f"store={tmp_path / 'store.sqlite'}", cwd=tmp_path)
    pads = {pd.read_csv(tmp_path / "multi" / str(i) / "results.csv").gesture_pad.unique()[0] for i in (0, 1)}
    assert pads == {"stay", "base"}, proc.stdout
    # The report command combines the two runs into Tables II and III whole.
    run_countgrid(str(tmp_path / "multi"), "--out", str(tmp_path / "both"), cwd=tmp_path, module="countgrid.report")
    report = (tmp_path / "both" / "report.md").read_text()
    for row in ("| stay | L |", "| stay | NL |", "| base | L |", "| base | NL |"):
        assert row in report
    assert "counting L, 1B: B > S" in report


def test_a_sweep_gets_a_report_per_setting_and_a_sensitivity_report(tmp_path):
    run_countgrid("-m", "+study=1", "gestures.scale=0.5,1", "repetitions=2", "test_sets=1", "train.sub_epochs=60",
                  "n_jobs=1", f"hydra.sweep.dir={tmp_path / 'multi'}", "store=null", cwd=tmp_path)
    run_countgrid(str(tmp_path / "multi"), cwd=tmp_path, module="countgrid.report")
    multi = tmp_path / "multi"
    table = pd.read_csv(multi / "sensitivity.csv")
    assert list(table.setting) == ["paper", "gestures.scale=0.5", "gestures.scale=1"]
    assert list(table["gestures.scale"].iloc[1:]) == [0.5, 1.0]
    values = [c for c in table.columns if c.startswith("stay c")]
    assert len(values) == 12 and table.loc[0, "stay c1 counting"] == 90.3  # Table I, the paper's row first
    assert (table.published.iloc[1:] == 12).all() and (table.claims.iloc[1:] == 5).all()
    for setting in table.setting.iloc[1:]:
        fidelity = pd.read_csv(multi / setting / "fidelity.csv")
        row = table[table.setting == setting].iloc[0]
        assert row.indistinguishable == (fidelity.verdict == "indistinguishable").sum()
        assert row["stay c8 gestures"] == fidelity.set_index("value").loc["stay c8 gestures", "mean"]
        assert (multi / setting / "report.md").read_text().count("reading spec") == 1
    assert (multi / "figures" / "sensitivity.png").stat().st_size > 0
    text = (multi / "sensitivity.md").read_text()
    assert "gestures.scale=0.5" in text and "| stay c3 gestures | 34.2 (2.9) |" in text
    row = table[table.setting == "gestures.scale=0.5"].iloc[0]
    assert f"| gestures.scale=0.5 | {int(row.indistinguishable)} of 12 | {int(row.claims_reproduced)} of 5 |" in text


def test_the_benchmark_times_the_start_middle_and_end_and_ends_with_the_speedup_line(tmp_path):
    args = ["--repetitions", "2", "--schedule", "120", "--sub-epochs", "20", "--baseline-sub-epochs", "4",
            "--states", str(tmp_path / "states")]
    first = run_countgrid(*args, cwd=tmp_path, module="countgrid.bench").stdout
    lines = first.strip().splitlines()
    assert lines[-1].startswith("speedup: ") and float(lines[-1].split()[1]) > 0
    for condition in ("c8", "c4"):
        block = first[first.index(f"\n{condition} "):]
        for phase, position in (("start", 0), ("middle", 50), ("end", 100)):
            assert f"  {phase:<6} (from sub-epoch {position:>5}): baseline " in block
        assert "whole schedule (start + 2 middle + end) / 4" in block and "at the end / at the start" in block
    assert "share of a 120-sub-epoch population run" in first
    assert first.count("training the states at sub-epochs [50, 100] once") == 2
    # the late states are trained once and reused by later runs
    again = run_countgrid(*args, cwd=tmp_path, module="countgrid.bench").stdout
    assert "training the states" not in again and again.strip().splitlines()[-1].startswith("speedup: ")
