"""The commands of the README, run as a user runs them."""

import importlib
import re
import sys
import textwrap
from pathlib import Path

import hydra
import pandas as pd
import pytest
from conftest import run_countgrid
from test_outputs import assert_documented

from countgrid.bench.speed import main as bench_main
from countgrid.bench.startup import heavy_imports
from countgrid.command.cli import command
from countgrid.config import ConfigError
from countgrid.errors import Interrupted
from countgrid.report.__main__ import main as report_main

SLOW_CI = (pytest.mark.slow, pytest.mark.slow_ci)  # slow, and in .ci/run's subset of the slow tests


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


def help_keys(text: str) -> dict[str, tuple[str, str, str]]:
    """The help's key lines: key -> (value, type, meaning)."""
    return {m["key"]: (m["value"], m["type"], m["meaning"]) for m in re.finditer(
        r"^  (?P<key>[\w.]+)=(?P<value>.*?) +\((?P<type>[^()]+)\) (?P<meaning>.+)$", text, re.M)}


def help_groups(text: str) -> dict[str, str]:
    part = text.split("== Config groups", 1)[1].split("\n\n", 1)[0]
    return {line.split(":")[0].split(" (")[0]: line.split(": ", 1)[1] for line in part.splitlines()[1:]}


def test_the_help_names_countgrid_and_the_overrides_a_user_reaches_for(tmp_path):
    text = run_countgrid("--help", cwd=tmp_path).stdout
    assert text.startswith("countgrid: ") and "__main__" not in text
    for override in ("+study=1", "reading: inferred, spec", "scoring.gesture_window=n_plus_1", "gestures.scale=1.0",
                     "store=DIR/"):
        assert override in text


def schema_leaves(cls: type, prefix: str = "") -> set[str]:
    """The dotted keys of the schema's leaf fields (its dataclasses walked here, not by countgrid.reference)."""
    import dataclasses
    import typing

    hints, found = typing.get_type_hints(cls), set()
    for field in dataclasses.fields(cls):
        inner = [arg for arg in typing.get_args(hints[field.name]) if arg is not type(None)] or [hints[field.name]]
        nested = len(inner) == 1 and dataclasses.is_dataclass(inner[0])
        found |= schema_leaves(inner[0], f"{prefix}{field.name}.") if nested else {f"{prefix}{field.name}"}
    return found


def as_written(value) -> str:
    """A composed value as a command line writes it (YAML's null, true, [a, b])."""
    if value is None or isinstance(value, bool):
        return "null" if value is None else str(value).lower()
    if isinstance(value, list):
        return "[" + ", ".join(as_written(v) for v in value) + "]"
    return str(value)


def test_the_help_lists_every_key_the_run_reads_with_its_type_default_and_meaning(tmp_path):
    """countgrid --help: every key of the schema a run reads (visual=ideal leaves the camera's unset), its type
    as the schema has it, its default as composed and a meaning from conf/'s comments; the groups a run
    uses and the launchers, not the robot's, the search's or the pre-training stages' groups. Checked
    against lines written out by hand from conf/config.yaml, the composed config and conf/'s own text."""
    import functools
    import os

    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from countgrid.config import CONF_DIR, schema

    text = run_countgrid("--help", cwd=tmp_path).stdout
    keys = help_keys(text)
    assert keys["repetitions"] == ("15", "int", "independent trainings per cell")
    assert keys["model.lr"] == ("0.005", "float", "Adam learning rate (cells of a study may set their own)")
    assert keys["train.adam_betas"] == ("[0.9, 0.999]", "list[float]",
                                        "Adam's beta1 and beta2, each in [0, 1): the decay rates of its moment "
                                        "estimates")
    assert keys["store"][:2] == ("outputs/store.sqlite", "str | null")
    assert keys["scoring.gesture_tolerance"][:2] == ("null", "float | null")
    assert keys["keep_weights"][:2] == ("false", "bool") and keys["parallel.timeout"][:2] == ("30.0", "float")
    cpus = os.environ.get("SLURM_CPUS_PER_TASK") or str(len(os.sched_getaffinity(0)))
    assert keys["n_jobs"] == (cpus, "int", "worker processes, one torch thread each")  # the cores it may use

    assert set(keys) == {key for key in schema_leaves(schema.Root)
                         if not key.startswith(("study", "tuned", "visual.scene.", "visual.camera."))}
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = OmegaConf.to_container(compose(config_name="config"), resolve=True)
    documented = [*sorted(Path(CONF_DIR).rglob("*.yaml")), Path(schema.__file__)]  # the keys' comments
    comments = " ".join(line.split("#", 1)[1].strip() for path in documented
                        for line in path.read_text().splitlines() if "#" in line)
    for key, (value, kind, meaning) in keys.items():
        assert value == as_written(functools.reduce(dict.get, key.split("."), cfg)), key
        assert meaning != "-" and " ".join(meaning.removesuffix(" ...").split()) in comments, key
    assert "visual.camera.*, visual.scene.*" in text
    groups = help_groups(text)
    assert set(groups) == {"condition", "gesture_pad", "visual", "parallel", "hparams", "reading", "debug", "study",
                           "hydra/launcher"}
    assert {"slurm", "submitit_local", "joblib", "basic"} <= set(groups["hydra/launcher"].split(", "))


def test_the_search_and_the_robot_help_list_their_own_groups_and_keys(tmp_path):
    tune = run_countgrid("--help", cwd=tmp_path, module="countgrid.tune").stdout
    assert "search" in help_groups(tune) and "robot" not in help_groups(tune)
    keys = help_keys(tune)
    assert keys["search.sampler.name"] == ("TPESampler", "str", keys["search.sampler.name"][2])
    assert keys["tune.n_jobs"][:2] == (keys["n_jobs"][0], "int") and "model.hidden" in keys
    robot = run_countgrid("--help", cwd=tmp_path, module="countgrid.robot").stdout
    assert set(help_groups(robot)) == {"robot", "visual"}
    keys = help_keys(robot)
    assert "robot.solver.max_abduction" in keys and "visual.camera.focal" in keys and "model.hidden" not in keys
    assert all(meaning != "-" for _, _, meaning in keys.values()), [k for k, v in keys.items() if v[2] == "-"]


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


def test_a_bad_value_exits_non_zero_with_one_message_and_leaves_no_run_folder(tmp_path):
    run = tmp_path / "run"
    err = error_of(run_countgrid("model.hidden=-5", f"hydra.run.dir={run}", cwd=tmp_path, check=False))
    assert err == "config error: model.hidden = -5 is not allowed; it must be a positive integer"
    assert not run.exists()  # refused before Hydra makes the folder and its log


@pytest.mark.parametrize("module, args", [
    ("countgrid", ["-m", "model.hidden=80,-5"]),  # the second job's value
    ("countgrid.tune", ["+study=1", "model.lr=0"]),
])
def test_a_bad_value_in_any_job_is_refused_before_the_first_job_starts(module, args, tmp_path):
    err = error_of(run_countgrid(*args, cwd=tmp_path, module=module, check=False))
    assert err.startswith("config error: model.") and "is not allowed" in err
    assert not (tmp_path / "outputs").exists() and not (tmp_path / "multirun").exists()


def test_hydra_options_with_a_value_are_not_taken_for_overrides(tmp_path):
    proc = run_countgrid("model.hidden=80", "--cfg", "job", "--package", "model", cwd=tmp_path)
    assert proc.stdout.splitlines()[:2] == ["# @package model", "hidden: 80"]
    err = error_of(run_countgrid("--cfg", "job", "model.hidden=-5", cwd=tmp_path, check=False))
    assert err.startswith("config error: model.hidden = -5")


@pytest.mark.parametrize("module", ["countgrid", "countgrid.tune", "countgrid.robot"])
def test_an_unknown_option_is_one_line_and_version_is_said_once(module, tmp_path):
    err = error_of(run_countgrid("--bogus", cwd=tmp_path, module=module, check=False))
    assert err == "error: unrecognized arguments: --bogus; `--help` lists the options and keys"
    assert run_countgrid("--version", cwd=tmp_path, module=module).stdout.split() == ["Hydra", hydra.__version__]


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


@pytest.mark.slow_ci
@pytest.mark.slow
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
    assert (multi / "figures" / "forest.png").stat().st_size > 0  # a marker per setting
    assert all((multi / s / "figures" / "forest.png").exists() for s in table.setting.iloc[1:])
    text = (multi / "sensitivity.md").read_text()
    assert "](figures/forest.png)" in text
    assert "gestures.scale=0.5" in text and "| stay c3 gestures | 34.2 (2.9) |" in text
    row = table[table.setting == "gestures.scale=0.5"].iloc[0]
    assert (f"| gestures.scale=0.5 | {int(row.indistinguishable)} of 12 | {int(row.equivalent)} of 12 | "
            f"{row.distance:.1f} | {row.spread:.1f} | {int(row.claims_reproduced)} of 5 |") in text
    assert "## Spread over the settings" in text


@pytest.mark.slow  # a developer's tool (nox -s bench), not the run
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
    for module in ("countgrid.__main__", "countgrid.tune.__main__"):
        monkeypatch.setattr(sys, "argv", [module, "+study=1", "condition=bad",
                                          f"hydra.searchpath=[file://{tmp_path / 'mine'}]"])
        with pytest.raises(SystemExit) as stop:
            importlib.import_module(module).main()
        assert stop.value.code == 2
        err = capsys.readouterr().err
        assert "bad.yaml, line 2: malformed YAML" in err and "Traceback" not in err


# ----------------------------------------------------------------------------- first contact: start-up and errors

def hydra_apps() -> list[str]:
    """Every Hydra command of the package: a module whose task is under countgrid.command.cli.command."""
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    return sorted(str(p.relative_to(root).with_suffix("")).replace("/", ".").removesuffix(".__main__")
                  for p in (root / "countgrid").rglob("*.py") if "@command(" in p.read_text() and p.name != "cli.py")


@pytest.mark.parametrize("module", hydra_apps())
def test_every_hydra_commands_help_lists_its_groups_and_keys(module, tmp_path):
    text = run_countgrid("--help", cwd=tmp_path, module=module).stdout
    assert help_groups(text), f"{module} --help lists no config groups"
    keys = help_keys(text)
    assert len(keys) >= 10 and all(kind for _, kind, _ in keys.values()), f"{module} --help lists no keys"


def test_a_cell_naming_a_condition_that_does_not_exist_is_one_line(tmp_path):
    (tmp_path / "mine" / "study").mkdir(parents=True)
    (tmp_path / "mine" / "study" / "typo.yaml").write_text(
        "# @package _global_\nstudy:\n  name: typo\n  cells:\n    a: {condition: c33, hidden: 8, lr: 0.01}\n")
    proc = run_countgrid("+study=typo", f"hydra.searchpath=[file://{tmp_path / 'mine'}]", cwd=tmp_path, check=False)
    assert error_of(proc) == ("config error: study.cells.a.condition = 'c33' is not allowed; no such condition; "
                              "available: c1, c2, c3, c4, c5, c6, c7, c8")
    assert not (tmp_path / "outputs").exists()


def imported(stderr: str) -> set[str]:
    """The modules `python -X importtime` says were imported."""
    return {line.rsplit("|", 1)[1].strip() for line in stderr.splitlines() if line.startswith("import time:")}


@pytest.mark.parametrize("module, args, code", [
    ("countgrid", ["--help"], 0),
    ("countgrid", ["gesture_pad=bse"], 2),
    ("countgrid", ["model.hiden=80"], 2),
    ("countgrid", ["model.hidden=-5"], 2),
    ("countgrid", ["numbers.encoding=phonetic", "gestures.scale=0"], 2),  # a value checked after the words
    ("countgrid.tune", ["--help"], 0),
    ("countgrid.robot", ["--help"], 0),
    ("countgrid.report", ["--help"], 0),
    ("countgrid.report", ["no/such/folder"], 2),
    ("countgrid.inspect", ["--help"], 0),
    ("countgrid.bench", ["--help"], 0),
])
def test_help_and_a_config_error_import_none_of_the_heavy_libraries(module, args, code, tmp_path):
    proc = run_countgrid(*args, cwd=tmp_path, module=module, check=False, env={"PYTHONPROFILEIMPORTTIME": "1"})
    assert proc.returncode == code, proc.stderr[-2000:]
    names = imported(proc.stderr)
    assert "countgrid" in names  # the importtime report is there to be read
    loaded = heavy_imports(proc.stderr)
    assert not loaded, f"python -m {module} {' '.join(args)} imported {loaded}"


def error_of(proc, code: int = 2) -> str:
    """The one line a failing command says: the exit code asked for, no traceback, no Hydra search path."""
    assert proc.returncode == code, f"exit {proc.returncode}\n{proc.stderr}"
    err = proc.stderr.strip()
    assert "Traceback" not in err and "Config search path" not in err and "usage:" not in err
    assert len(err.splitlines()) == 1, err
    return err


@pytest.mark.parametrize("module, override, says", [
    ("countgrid", "condition=c99", "condition=c99: no such option; available: c1, c2, c3, c4, c5, c6, c7, c8"),
    ("countgrid", "gesture_pad=bse", "gesture_pad=bse: no such option; available: base, stay"),
    ("countgrid", "+study=3", "study=3: no such option; available: 1, 2, camera, continuous, phonetic"),
    ("countgrid", "reading=nope", "reading=nope: no such option; available: inferred, spec"),
    ("countgrid", "visual=x", "visual=x: no such option; available: camera, ideal"),
    ("countgrid.tune", "search=wide", "search=wide: no such option; available: lr_hidden"),
    ("countgrid.tune", "+study=3", "study=3: no such option; available: 1, 2, camera, continuous, phonetic"),
    ("countgrid.robot", "robot=nao", "robot=nao: no such option; available: icub"),
])
def test_an_unknown_group_option_names_the_group_and_its_options(module, override, says, tmp_path):
    err = error_of(run_countgrid(override, cwd=tmp_path, module=module, check=False))
    assert err == f"config error: {says}"
    assert not (tmp_path / "outputs").exists()


def test_an_optional_group_without_options_says_so_and_lists_them_once_there(tmp_path):
    sweeps = tmp_path / "sweeps"
    sweeps.mkdir()
    env = {"COUNTGRID_SWEEPS": str(sweeps)}
    err = error_of(run_countgrid("hparams=tuned", "debug=smoke", "store=null", cwd=tmp_path, check=False, env=env))
    assert err == "config error: hparams=tuned: no such option; the config group hparams has none on the search " \
                  "path yet"
    (sweeps / "hparams").mkdir()
    (sweeps / "hparams" / "tuned.yaml").write_text("# @package _global_\ntuned: {}\n")
    # an optional group: Hydra would leave it out without a word
    err = error_of(run_countgrid("hparams=tunde", "debug=smoke", "store=null", cwd=tmp_path, check=False, env=env))
    assert err == "config error: hparams=tunde: no such option; available: tuned"
    assert not (tmp_path / "outputs").exists()


def test_an_optional_group_option_on_a_users_search_path_is_found(tmp_path, monkeypatch):
    from countgrid.command.cli import preflight

    (tmp_path / "mine" / "hparams").mkdir(parents=True)
    (tmp_path / "mine" / "hparams" / "mine.yaml").write_text("# @package _global_\ntuned: {}\n")
    monkeypatch.setenv("COUNTGRID_SWEEPS", str(tmp_path / "sweeps"))
    searchpath = f"hydra.searchpath=[file://{tmp_path / 'mine'}]"
    assert preflight(["hparams=mine", searchpath]) is None
    assert preflight(["hparams=mien", searchpath]) == "config error: hparams=mien: no such option; available: mine"


def test_an_override_hydra_cannot_read_is_named(tmp_path):
    err = error_of(run_countgrid("debug=smoke", "model.hidden=[", cwd=tmp_path, check=False))
    assert err.startswith("config error: model.hidden=[: not an override Hydra can read")


@pytest.mark.parametrize("module", ["countgrid", "countgrid.tune", "countgrid.robot"])
def test_a_missing_config_folder_is_named(module, tmp_path):
    missing = tmp_path / "no" / "such"
    err = error_of(run_countgrid(f"hydra.searchpath=[file://{missing}]", cwd=tmp_path, module=module, check=False))
    assert err.startswith(f"config error: hydra.searchpath: {missing}: no such folder")


@pytest.fixture
def garbage(tmp_path):
    """A file that is no table, no YAML and no JSON."""
    path = tmp_path / "garbage.csv"
    path.write_bytes(b"\x00\x01\xff garbage: [\n\t;;\x00\n")
    return path


@pytest.mark.parametrize("module, args", [
    ("countgrid", ["debug=smoke", "store=null"]),
    ("countgrid.tune", ["+study=1", "debug=smoke", "search.trials=1"]),
])
def test_a_gesture_table_that_is_garbage_is_named(module, args, garbage, tmp_path):
    err = error_of(run_countgrid(*args, f"gestures.table={garbage}", cwd=tmp_path, module=module, check=False))
    assert err.startswith(f"config error: gestures.table = '{garbage}' is not allowed;") and str(garbage) in err
    assert not list(tmp_path.rglob("results.csv")) and not (tmp_path / "outputs" / "optuna").exists()


def test_a_robot_yaml_file_that_is_garbage_is_named(tmp_path):
    (tmp_path / "mine" / "robot").mkdir(parents=True)
    (tmp_path / "mine" / "robot" / "nao.yaml").write_text("name: nao\ndh: {torso: [0, 1\n")
    err = error_of(run_countgrid("robot=nao", f"hydra.searchpath=[file://{tmp_path / 'mine'}]", cwd=tmp_path,
                                 module="countgrid.robot", check=False))
    assert "nao.yaml, line 3: malformed YAML" in err


def test_a_robot_output_that_is_a_file_is_named(garbage, tmp_path):
    err = error_of(run_countgrid(f"output={garbage}", cwd=tmp_path, module="countgrid.robot", check=False))
    assert err.startswith(f"config error: output = '{garbage}' is not allowed; a folder that can be written")


@pytest.fixture
def fake_run(tmp_path):
    """A folder with what python -m countgrid writes first (.hydra/), and an empty results table of its columns,
    made without training: for the report and inspect commands' checks of what they read."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from countgrid.config import CONF_DIR

    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose(config_name="config", overrides=["debug=smoke"], return_hydra_config=True)
    run = tmp_path / "run"
    (run / ".hydra").mkdir(parents=True)
    OmegaConf.save({"hydra": cfg.hydra}, run / ".hydra" / "hydra.yaml")
    OmegaConf.save(OmegaConf.masked_copy(cfg, [k for k in cfg if k != "hydra"]), run / ".hydra" / "config.yaml")
    (run / "results.csv").write_text("study,cell,condition,repetition,seed,counting,gestures,diverged,final_loss\n")
    return run


@pytest.mark.parametrize("module, broken", [
    ("countgrid.report", "results.csv"), ("countgrid.report", "run.json"),
    ("countgrid.inspect", "results.csv"), ("countgrid.inspect", "run.json"), ("countgrid.inspect", "networks.npz"),
])
def test_a_run_file_that_is_garbage_is_named(module, broken, fake_run, garbage, tmp_path):
    (fake_run / broken).write_bytes(garbage.read_bytes())
    err = error_of(run_countgrid(str(fake_run), cwd=tmp_path, module=module, check=False))
    assert err.startswith("error: ") and str(fake_run / broken) in err
    assert not (fake_run / "report.md").exists() and not (fake_run / "inspect.md").exists()


@pytest.mark.parametrize("module", ["countgrid.report", "countgrid.inspect"])
def test_a_missing_run_folder_is_named(module, tmp_path):
    err = error_of(run_countgrid("no/such/folder", cwd=tmp_path, module=module, check=False))
    assert err.startswith("error: no/such/folder: no such folder")


@pytest.mark.parametrize("module, args, says", [
    ("countgrid.report", ["--outt", "x", "run"], "unrecognized arguments: --outt"),
    ("countgrid.report", [], "the following arguments are required: runs"),
    ("countgrid.inspect", ["--repetitions", "0", "run"], "--repetitions must be at least 1, got 0"),
    ("countgrid.inspect", ["--repetitions", "many", "run"], "argument --repetitions: invalid int value: 'many'"),
    ("countgrid.bench", ["--rounds", "0"], "--rounds must be at least 1 (got 0)"),
    ("countgrid.bench", ["--n-jobs", "two"], "argument --n-jobs: invalid int value: 'two'"),
    ("countgrid.bench", ["--schedule", "-3"], "--schedule must be at least 1 (got -3)"),
])
def test_an_argparse_command_names_a_bad_option_in_one_line(module, args, says, tmp_path):
    err = error_of(run_countgrid(*args, cwd=tmp_path, module=module, check=False))
    command = "countgrid-" + module.split(".")[1]
    assert err == f"{command}: error: {says} (see {command} --help)"


def test_the_benchmark_names_a_states_folder_that_is_a_file(garbage, tmp_path):
    err = error_of(run_countgrid("--states", str(garbage), cwd=tmp_path, module="countgrid.bench", check=False))
    assert err.startswith(f"error: --states {garbage}: not a folder")


def test_the_benchmark_names_a_states_file_that_is_garbage(garbage, table, tmp_path, monkeypatch):
    from countgrid.bench import speed as bench
    from countgrid.errors import InputError

    monkeypatch.setattr(bench, "states_file", lambda *args: garbage)
    with pytest.raises(InputError, match="is not a states file countgrid-bench wrote") as error:
        bench.states([], table, [0, 10], 1, tmp_path)
    assert str(garbage) in str(error.value) and "delete it" in str(error.value)


@pytest.mark.parametrize("error, code, says", [
    (KeyboardInterrupt(), 130, "interrupted"),
    (OSError(28, "No space left on device"), 1, "No space left on device"),
    (FileNotFoundError(2, "No such file or directory", "x/report.md"), 1, "x/report.md"),
])
def test_the_argparse_commands_end_an_interruption_or_a_disk_fault_the_same_way(error, code, says, capsys):
    from countgrid.errors import guarded

    @guarded
    def failing(argv=None):
        raise error

    with pytest.raises(SystemExit) as stop:
        failing([])
    assert stop.value.code == code
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def leaves(node, prefix: str) -> list[str]:
    return [key for name, value in node.items()
            for key in (leaves(value, f"{prefix}{name}.") if isinstance(value, dict) else [f"{prefix}{name}"])]


def test_the_search_help_shows_every_key_of_the_search_with_its_default(tmp_path):
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from countgrid.config import CONF_DIR

    text = run_countgrid("--help", cwd=tmp_path, module="countgrid.tune").stdout
    assert text.startswith("countgrid-tune: ") and "Overrides a user reaches for" not in text
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = OmegaConf.to_container(compose(config_name="tune"), resolve=False)
    keys = leaves(cfg["tune"], "tune.") + leaves(cfg["search"], "search.")
    for key in keys:
        assert key + "=" in text, f"{key} is not in countgrid-tune --help"
    defaults = OmegaConf.create(cfg)
    for key, given in re.findall(r"\b((?:tune|search)\.[\w.]+)=([^\s|]+)(?=\s)", text):
        value = OmegaConf.select(defaults, key)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            assert float(given) == value, f"the help says {key}={given}, the default is {value}"


@pytest.mark.parametrize("module, shows", [
    ("countgrid.robot", ["countgrid-robot: ", "== Config ==", "output: null", "scene_picture: null", "robot:",
                         "  dh:", "visual:"]),
    ("countgrid.report", ["usage: countgrid-report", "--out OUT", "runs"]),
    ("countgrid.inspect", ["usage: countgrid-inspect", "--repetitions", "keep_weights=true"]),
    ("countgrid.bench", ["usage: countgrid-bench", "--startup", "--rounds", "--states"]),
    ("countgrid.store", ["usage: countgrid-store", "ls STORE", "verify STORE", "--keep-referenced DIR"]),
])
def test_each_command_has_its_own_help(module, shows, tmp_path):
    text = run_countgrid("--help", cwd=tmp_path, module=module).stdout
    for part in shows:
        assert part in text, f"{part!r} is not in python -m {module} --help"
    assert "Overrides a user reaches for" not in text


@pytest.mark.parametrize("module", ["countgrid.__main__", pytest.param("countgrid.tune.__main__", marks=SLOW_CI),
                                    pytest.param("countgrid.robot.__main__", marks=SLOW_CI)])
def test_the_help_is_hydras_template_filled_in_as_hydra_fills_it(module, tmp_path, monkeypatch, capsys):
    """The fast --help (cli.app_help) says what Hydra's own app help says."""
    from countgrid.command import cli
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", [module, "+study=1", "--help"])
    importlib.import_module(module).main()
    ours = capsys.readouterr().out
    monkeypatch.setattr(cli, "wants_help", lambda argv: False)  # Hydra's own help, which ends with sys.exit(0)
    with pytest.raises(SystemExit) as stop:
        importlib.import_module(module).main()
    assert stop.value.code == 0 and capsys.readouterr().out == ours


def test_the_help_lists_the_options_a_search_path_adds(tmp_path, monkeypatch, capsys):
    extra = tmp_path / "mine" / "condition"
    extra.mkdir(parents=True)
    (extra / "mine.yaml").write_text("inputs: [trigger, visual]\noutputs: [numbers]\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", ["countgrid", f"hydra.searchpath=[file://{tmp_path / 'mine'}]", "--help"])
    importlib.import_module("countgrid.__main__").main()
    assert "\ncondition: c1, c2, c3, c4, c5, c6, c7, c8, mine\n" in capsys.readouterr().out


def test_the_startup_benchmark_prints_a_line_per_command(tmp_path, monkeypatch, capsys):
    """countgrid-bench --startup, on two of its commands and one run each: what it prints, not how fast."""
    from countgrid.bench import startup
    monkeypatch.setattr(startup, "COMMANDS", (startup.COMMANDS[0], startup.COMMANDS[-1]))
    bench_main(["--startup", "--rounds", "1"])
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith("start-up: wall seconds, the fastest of 1 runs each")
    assert len(lines) == 3
    for line, label in zip(lines[1:], ("countgrid --help", "countgrid-report no/such/folder")):
        assert line.strip().startswith(label) and " s   largest imports (s): " in line
        assert "; loads" not in line  # none of the heavy libraries
    top = startup.largest_imports("import time: self [us] | cumulative | imported package\n"
                                  "import time:       5 |        10 |   numpy.core\n"
                                  "import time:      20 |      2000 | numpy\nimport time:  3 | 500000 | hydra\n")
    assert top == [("hydra", 0.5), ("numpy", 0.002)]


def test_the_names_validate_checks_are_the_ones_the_model_and_the_trainer_act_on():
    from countgrid import choices
    from countgrid.model import network as model
    from countgrid.runs import training
    assert tuple(model.ACTIVATIONS) == choices.ACTIVATIONS and tuple(training.DTYPES) == choices.DTYPES
    assert all(callable(f) for f in model.ACTIVATIONS.values())


def test_a_multirun_flag_after_the_overrides_is_a_multirun_as_if_typed_first():
    from countgrid.command.cli import multirun_first

    assert multirun_first(["countgrid", "+study=2", "gesture_pad=base", "-m", "scoring.gesture_window=n,all"]) == \
        ["countgrid", "-m", "+study=2", "gesture_pad=base", "scoring.gesture_window=n,all"]
    assert multirun_first(["countgrid", "+study=1"]) == ["countgrid", "+study=1"]
