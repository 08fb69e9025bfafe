"""Runs survive interruption, bad input and divergence; the same config and seed give the same numbers."""

import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time

import pandas as pd
import pytest
import test_cli
from conftest import ROOT, in_process, run_countgrid

from countgrid.errors import STOP_SIGNALS

garbage, fake_run = test_cli.garbage, test_cli.fake_run  # the fixtures of test_cli, used here too
SMALL = ["+study=1", "repetitions=2", "test_sets=2", "train.sub_epochs=400", "train.max_population=1"]


def stored(store) -> int:
    if not store.exists():
        return 0
    try:
        with sqlite3.connect(store, timeout=5) as db:
            return db.execute("SELECT COUNT(*) FROM networks").fetchone()[0]
    except sqlite3.OperationalError:
        return 0


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("uninterrupted")
    with pytest.MonkeyPatch.context() as monkeypatch:  # in this process; the runs it is compared with are not
        in_process(monkeypatch, tmp)(*SMALL, f"store={tmp / 'store.sqlite'}", f"hydra.run.dir={tmp / 'run'}")
    return pd.read_csv(tmp / "run" / "results.csv")


SLOW_CI = (pytest.mark.slow, pytest.mark.slow_ci)  # slow, and in .ci/run's subset of the slow tests


# SIGINT in the default suite; SIGTERM and SIGKILL (the same resume, by other signals) with the slow tests
@pytest.mark.parametrize("sig", [signal.SIGINT, pytest.param(signal.SIGTERM, marks=SLOW_CI),
                                 pytest.param(signal.SIGKILL, marks=SLOW_CI)])
def test_an_interrupted_study_resumes_to_the_uninterrupted_results(sig, tmp_path, uninterrupted):
    store = tmp_path / "store.sqlite"
    proc = start("countgrid", *SMALL, f"store={store}", f"hydra.run.dir={tmp_path / 'first'}", cwd=tmp_path)
    deadline = time.time() + 120
    while stored(store) < 3 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert proc.poll() is None, "the run finished before it could be interrupted"
    if sig == signal.SIGKILL:
        os.killpg(proc.pid, sig)  # the whole group: the main process and its workers
    else:
        os.kill(proc.pid, sig)  # the main process only, as `kill` or a scheduler sends it
    _, err = proc.communicate(timeout=120)
    assert proc.returncode != 0
    assert not (tmp_path / "first" / "results.csv").exists()
    if sig != signal.SIGKILL:
        assert proc.returncode == 128 + sig and "Traceback" not in err
        assert err.strip().splitlines()[-1].startswith(f"interrupted by {signal.Signals(sig).name}; ")
        assert "rerun the same command to resume" in err
    kept = stored(store)
    assert 3 <= kept < 16

    second = run_countgrid(*SMALL, f"store={store}", f"hydra.run.dir={tmp_path / 'second'}", cwd=tmp_path)
    log = second.stdout + second.stderr
    assert f"{kept} networks in" in log and f"{16 - kept} to train" in log
    resumed = pd.read_csv(tmp_path / "second" / "results.csv")
    pd.testing.assert_frame_equal(resumed, uninterrupted)


@pytest.mark.slow  # the default suite has it in tests/test_store.py (a run whose networks are stored)
def test_a_rerun_in_a_new_directory_reuses_everything(tmp_path, uninterrupted):
    store = tmp_path / "store.sqlite"
    run_countgrid(*SMALL, f"store={store}", f"hydra.run.dir={tmp_path / 'a'}", cwd=tmp_path)
    again = run_countgrid(*SMALL, f"store={store}", f"hydra.run.dir={tmp_path / 'b'}", cwd=tmp_path)
    assert "16 networks in" in again.stdout and "0 to train" in again.stdout
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "b" / "results.csv"), uninterrupted)


def test_same_config_and_seed_give_identical_results(tmp_path):
    args = ["condition=c4", "repetitions=2", "test_sets=3", "train.sub_epochs=300", "store=null"]
    for name in ("one", "two"):
        run_countgrid(*args, f"hydra.run.dir={tmp_path / name}", cwd=tmp_path)
    assert (tmp_path / "one" / "results.csv").read_bytes() == (tmp_path / "two" / "results.csv").read_bytes()
    report = (tmp_path / "one" / "report.md").read_text()
    assert "torch 2." in report and "sha256" in report


def test_a_diverging_learning_rate_is_recorded_not_averaged(tmp_path, app):
    app("condition=c2", "model.lr=1e30", "repetitions=2", "test_sets=2", "train.sub_epochs=50", "store=null",
        f"hydra.run.dir={tmp_path / 'run'}")
    results = pd.read_csv(tmp_path / "run" / "results.csv")
    assert results.diverged.all() and results.gestures.isna().all()
    assert (results.diverged_at >= 0).all()
    assert "| 2 / 2 |" in (tmp_path / "run" / "report.md").read_text()


BAD = {
    "unknown input block": ("condition.inputs=[visual,smell]", "condition.inputs", "trigger, visual, gesture"),
    "unknown output block": ("condition.outputs=[words]", "condition.outputs", "numbers, gestures"),
    "no outputs": ("condition.outputs=[]", "condition.outputs", "non-empty"),
    "loop without gesture output": ("condition=c4 condition.outputs=[numbers]", "condition.loop", "gestures"),
    "unknown gesture_pad": ("gesture_pad=middle", "gesture_pad", "stay"),
    "non-positive hidden": ("model.hidden=0", "model.hidden", "positive"),
    "non-positive lr": ("model.lr=-0.1", "model.lr", "positive"),
    "non-positive repetitions": ("repetitions=0", "repetitions", "positive"),
    "non-positive test sets": ("test_sets=0", "test_sets", "positive"),
    "non-positive sub-epochs": ("train.sub_epochs=-5", "train.sub_epochs", "positive"),
    "unknown engine": ("train.engine=turbo", "train.engine", "compiled, backprop, autograd"),
    "compiled engine in float64": ("train.dtype=float64", "train.dtype", "train.engine=backprop"),
    "unknown reading": ("reading=loose", "reading", "inferred"),
    "unknown gesture window": ("scoring.gesture_window=first", "scoring.gesture_window", "n_plus_1, pointing, n, all"),
    "non-positive gesture scale": ("gestures.scale=0", "gestures.scale", "positive"),
    "unknown pre-trained rate": ("+study=2 pretrained_lr.recite=fast", "pretrained_lr.recite",
                                 "stage2, no_pretraining"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_config_exits_with_one_message_and_no_results(case, tmp_path):
    overrides, key, allowed = BAD[case]
    run = tmp_path / "run"
    proc = run_countgrid(*overrides.split(), f"hydra.run.dir={run}", f"store={tmp_path / 's.sqlite'}",
                         cwd=tmp_path, check=False)
    assert proc.returncode != 0
    assert key in proc.stderr and allowed in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (run / "results.csv").exists() and not (tmp_path / "s.sqlite").exists()


def test_a_malformed_yaml_condition_is_named_with_its_line(tmp_path):
    conf = tmp_path / "myconf" / "condition"
    conf.mkdir(parents=True)
    (conf / "broken.yaml").write_text(textwrap.dedent("""\
        inputs: [trigger, visual
        outputs: [numbers]
        """))
    proc = run_countgrid("condition=broken", f"hydra.searchpath=[file://{tmp_path / 'myconf'}]",
                         f"hydra.run.dir={tmp_path / 'run'}", cwd=tmp_path, check=False)
    assert proc.returncode != 0
    assert "broken.yaml, line 2: malformed YAML" in proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "run").exists()


def test_a_malformed_yaml_file_the_run_does_not_compose_is_only_a_warning(tmp_path):
    conf = tmp_path / "myconf" / "condition"
    conf.mkdir(parents=True)
    (conf / "broken.yaml").write_text("inputs: [trigger, visual\noutputs: [numbers]\n")
    run = tmp_path / "run"
    proc = run_countgrid("condition=c1", f"hydra.searchpath=[file://{tmp_path / 'myconf'}]", "repetitions=1",
                         "test_sets=1", "train.sub_epochs=20", "store=null", f"hydra.run.dir={run}", cwd=tmp_path)
    assert (run / "results.csv").exists()
    assert "warning:" in proc.stderr and "broken.yaml, line 2" in proc.stderr and "does not use it" in proc.stderr


def test_a_sweep_that_composes_a_malformed_yaml_file_is_refused_before_any_job(tmp_path):
    conf = tmp_path / "myconf" / "condition"
    conf.mkdir(parents=True)
    (conf / "broken.yaml").write_text("inputs: [trigger, visual\noutputs: [numbers]\n")
    proc = run_countgrid("-m", "condition=c1,broken", f"hydra.searchpath=[file://{tmp_path / 'myconf'}]",
                         f"hydra.sweep.dir={tmp_path / 'multi'}", cwd=tmp_path, check=False)
    assert proc.returncode == 2 and "broken.yaml, line 2: malformed YAML" in proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "multi").exists()


def test_the_compiled_engine_without_a_compiler_names_the_way_out(tmp_path):
    run = tmp_path / "run"
    proc = run_countgrid(f"hydra.run.dir={run}", f"store={tmp_path / 's.sqlite'}", cwd=tmp_path, check=False,
                         env={"CXX": str(tmp_path / "no-such-compiler"), "COUNTGRID_CACHE": str(tmp_path / "cache")})
    assert proc.returncode != 0
    assert "train.engine" in proc.stderr and "C++ compiler" in proc.stderr and "train.engine=backprop" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (run / "results.csv").exists() and not (tmp_path / "s.sqlite").exists()


# ----------------------------------------------------------------------------- every stop signal, a dead worker

def start(module: str, *args: str, cwd) -> subprocess.Popen:
    """A command in its own session and process group, with the stop signals as a terminal leaves them. A
    shell running the suite in the background ignores SIGINT, nohup SIGHUP, and children inherit that (a
    command keeps an ignored signal ignored): the run must see them as a user or a scheduler sends them."""
    return subprocess.Popen(
        [sys.executable, "-m", module, *args], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)},
        preexec_fn=lambda: [signal.signal(s, signal.SIG_DFL) for s in STOP_SIGNALS])


def session(pid: int) -> list[str]:
    """The command lines of the processes still in the session a command started (its workers, helpers)."""
    out = subprocess.run(["ps", "-ww", "-o", "stat=,args=", "-s", str(pid)], capture_output=True, text=True).stdout
    return [line for line in out.splitlines() if line.strip() and not line.lstrip().startswith("Z")]


def ended(proc: subprocess.Popen) -> str:
    """The command's stderr once it and every process it started have ended."""
    _, err = proc.communicate(timeout=120)
    deadline = time.time() + 20
    while session(proc.pid) and time.time() < deadline:
        time.sleep(0.2)
    assert not session(proc.pid), f"left behind: {session(proc.pid)}"
    return err


def loky_workers(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-ww", "-o", "pid=,args=", "-s", str(pid)], capture_output=True, text=True).stdout
    return [int(line.split()[0]) for line in out.splitlines() if "LokyProcess" in line]


# SIGHUP to the whole group (a closed terminal) in the default suite: it also reaches the helper processes
# (loky's resource tracker, the progress manager), which must survive it; the others are the same ending
@pytest.mark.parametrize("sig", [signal.SIGHUP, pytest.param(signal.SIGTERM, marks=pytest.mark.slow),
                                 pytest.param(signal.SIGQUIT, marks=pytest.mark.slow)])
def test_a_stop_signal_to_the_process_group_is_one_line_naming_it_and_the_rerun_takes_what_finished(sig, tmp_path):
    store = tmp_path / "store.sqlite"
    proc = start("countgrid", *SMALL, f"store={store}", f"hydra.run.dir={tmp_path / 'first'}", cwd=tmp_path)
    deadline = time.time() + 120
    while stored(store) < 2 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert proc.poll() is None, "the run finished before it could be stopped"
    os.killpg(proc.pid, sig)
    err = ended(proc)
    assert proc.returncode == 128 + sig
    assert "Traceback" not in err and "Error" not in err, err
    name = signal.Signals(sig).name
    kept = stored(store)
    assert err.strip().splitlines() == [f"interrupted by {name}; {kept} networks this run trained are in {store}; "
                                        "rerun the same command to resume"]
    assert 2 <= kept < 16
    second = run_countgrid(*SMALL, f"store={store}", f"hydra.run.dir={tmp_path / 'second'}", cwd=tmp_path)
    log = second.stdout + second.stderr
    assert f"{kept} networks in" in log and f"{16 - kept} to train" in log


def test_a_worker_killed_part_way_is_one_line_and_the_rerun_takes_what_finished(tmp_path, uninterrupted):
    store = tmp_path / "store.sqlite"
    proc = start("countgrid", *SMALL, f"store={store}", f"hydra.run.dir={tmp_path / 'first'}", cwd=tmp_path)
    deadline = time.time() + 120
    while stored(store) < 2 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    workers = loky_workers(proc.pid)
    assert proc.poll() is None and workers
    os.kill(workers[0], signal.SIGKILL)  # as the out-of-memory killer does
    err = ended(proc)
    kept = stored(store)
    assert proc.returncode == 1 and "Traceback" not in err
    assert err.strip().splitlines() == ["error: a worker process died part-way (its exit: SIGKILL(-9)); "
                                        f"{kept} networks this run trained are in {store}; "
                                        "rerun the same command to resume"]
    second = run_countgrid(*SMALL, f"store={store}", f"hydra.run.dir={tmp_path / 'second'}", cwd=tmp_path)
    log = second.stdout + second.stderr
    assert f"{kept} networks in" in log and f"{16 - kept} to train" in log
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "second" / "results.csv"), uninterrupted)


def test_the_benchmark_stopped_by_sigterm_leaves_no_worker_behind(tmp_path):
    proc = start("countgrid.bench", "--repetitions", "2", "--schedule", "4000", "--sub-epochs", "2000",
                 "--baseline-sub-epochs", "20", "--rounds", "1", "--states", str(tmp_path / "states"), cwd=tmp_path)
    deadline = time.time() + 120
    while not loky_workers(proc.pid) and time.time() < deadline and proc.poll() is None:
        time.sleep(0.1)
    time.sleep(1)  # the workers at work
    assert proc.poll() is None
    os.kill(proc.pid, signal.SIGTERM)  # the main process only: it must end its workers itself
    err = ended(proc)
    assert proc.returncode == 128 + signal.SIGTERM
    assert err.strip().splitlines() == ["interrupted by SIGTERM; what was written is whole; rerun the same command "
                                        "to resume"]
    assert not list((tmp_path / "states").glob("*.tmp"))


TUNE = ["+study=1", "tune.cells=[c1]", "search.repetitions=2", "search.sub_epochs=600", "search.report_every=200",
        "search.validation_sets=2"]


def trials(journal) -> list[str]:
    import optuna

    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(journal)))
    return [t.state.name for t in optuna.load_study(study_name="countgrid-study1-c1", storage=storage).trials]


def test_a_stopped_search_keeps_its_finished_trials_and_leaves_none_running(tmp_path):
    journal = tmp_path / "search" / "study1.journal"  # its folder is made
    proc = start("countgrid.tune", *TUNE, "search.trials=8", f"tune.storage={journal}", f"tune.output={tmp_path}",
                 f"hydra.run.dir={tmp_path / 'run'}", cwd=tmp_path)
    deadline = time.time() + 120
    while (not journal.exists() or "COMPLETE" not in trials(journal)) and time.time() < deadline:
        time.sleep(0.2)
    assert proc.poll() is None
    os.kill(proc.pid, signal.SIGTERM)
    err = ended(proc)
    assert proc.returncode == 128 + signal.SIGTERM and "Traceback" not in err
    line = err.strip().splitlines()[-1]
    assert line.startswith(f"interrupted by SIGTERM; the finished trials are kept in {journal}; ")
    states = trials(journal)
    assert "COMPLETE" in states and "RUNNING" not in states
    assert line.count(f"marked failed: {states.count('FAIL')};") == 1
    assert not (tmp_path / "tuned.yaml").exists()


@pytest.mark.parametrize("storage, says", [
    ("{garbage}", "not an Optuna journal file"),
    ("{tmp}", "is a folder"),
    ("{garbage}/x.journal", "is a file"),
    ("sqlite:///{tmp}/no/such/folder/x.db", "an Optuna storage URL that cannot be opened"),
    pytest.param("postgresql://nohost/db", "an Optuna storage URL that cannot be opened", marks=pytest.mark.slow),
])
def test_a_broken_search_storage_is_named_in_one_line(storage, says, garbage, tmp_path):
    where = storage.format(garbage=garbage, tmp=tmp_path)
    proc = run_countgrid(*TUNE, "search.trials=1", f"tune.storage={where}", f"hydra.run.dir={tmp_path / 'run'}",
                         cwd=tmp_path, module="countgrid.tune", check=False)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    lines = [line for line in proc.stderr.strip().splitlines() if not line.startswith("[")]
    assert len(lines) == 1 and where in lines[0] and says in lines[0], proc.stderr
    assert "trial 0" not in proc.stdout


# ----------------------------------------------------------------------------- writes that fail

def test_a_write_that_fails_part_way_names_its_file_and_leaves_the_old_one(tmp_path):
    from countgrid.errors import fault_message
    from countgrid.files import write_atomic

    target = tmp_path / "results.csv"
    target.write_text("what was there\n")

    def full(tmp):
        tmp.write_text("half")
        raise OSError(28, "No space left on device")  # a write() names no file

    with pytest.raises(OSError) as error:
        write_atomic(target, full)
    assert error.value.filename == str(target)
    assert target.read_text() == "what was there\n" and list(tmp_path.iterdir()) == [target]
    line = fault_message(error.value)
    assert str(target) in line and "disk is full" in line and "free the space" in line


def test_a_full_store_part_way_keeps_what_was_stored(tmp_path, app, monkeypatch, capsys):
    from countgrid.store import Store

    added, add = [], Store.add

    def filling(self, networks, scores):
        if added:
            raise sqlite3.OperationalError("database or disk is full")
        added.append(len(networks))
        add(self, networks, scores)

    monkeypatch.setattr(Store, "add", filling)
    store = tmp_path / "store.sqlite"
    with pytest.raises(SystemExit) as stop:
        app(*SMALL, f"store={store}", f"hydra.run.dir={tmp_path / 'run'}")
    assert stop.value.code == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "database or disk is full" in lines[0] and f"store={store}" in lines[0]
    assert stored(store) == added[0] >= 1 and not (tmp_path / "run" / "results.csv").exists()


@pytest.mark.parametrize("module, args, says", [
    ("countgrid.report", ["{run}", "--out", "{file}"], "--out {file} cannot be written ({file} is a file, not a"),
    ("countgrid.report", ["{run}", "--out", "{long}"], "is longer than the file system allows"),
    ("countgrid.inspect", ["{run}", "--out", "{file}/sub"], "({file} is a file, not a folder)"),
    ("countgrid", ["debug=smoke", "hydra.run.dir={long}"], "config error: hydra.run.dir = "),
    ("countgrid.robot", ["output={long}"], "config error: output = "),
    ("countgrid.tune", ["+study=1", "tune.output={file}"], "config error: tune.output = "),
])
def test_an_output_place_that_cannot_be_written_is_named_before_any_work(module, args, says, fake_run, garbage,
                                                                         tmp_path):
    values = {"run": fake_run, "file": garbage, "long": tmp_path / ("n" * 300)}
    proc = run_countgrid(*[a.format(**values) for a in args], cwd=tmp_path, module=module, check=False)
    lines = [line for line in proc.stderr.strip().splitlines() if not line.startswith("[")]
    assert proc.returncode == 2 and len(lines) == 1 and says.format(**values) in lines[0], proc.stderr
    assert not (fake_run / "report.md").exists()
    if module not in ("countgrid.tune", "countgrid.robot"):  # these check their output in the task (a run folder made)
        assert not (tmp_path / "outputs").exists()


# ----------------------------------------------------------------------------- a user's own files, malformed

MINE = """\
# @package _global_
defaults:
  - /condition@study.cells.pointing.condition: pointing_only
  - /condition@study.cells.c6.condition: c6
study:
  name: mine
  cells:
    pointing:
      hidden: ${model.hidden}
      lr: ${model.lr}
      paper: {counting: [90.0, 3.0], gestures: null}
    c6:
      hidden: ${model.hidden}
      lr: ${model.lr}
      paper: {counting: [96.9, 1.6], gestures: [97.7, 1.9]}
  claims:
    - {id: same, measure: counting, a: {cell: pointing}, b: {cell: c6}, expect: same, alpha: 0.05, paper_p: null}
"""
POINTING = "inputs: [gesture]\noutputs: [numbers]\n"
C6 = "      paper: {counting: [96.9, 1.6], gestures: [97.7, 1.9]}\n"
STAGE = "  - /condition@study.cells.c6.condition: c6\n  - /pretrain@study.stages.recite: recite\n"

# (file, what it says instead of the above, what the one line says)
MALFORMED = {
    "a paper value that is not a number": ("study", ("[96.9, 1.6]", "[high, 1.6]"),
                                           "study.cells.c6.paper.counting = ['high', 1.6] is not allowed; [mean, SD]"),
    "a paper value of one number": ("study", ("[96.9, 1.6]", "96.9"), "study.cells.c6.paper.counting = 96.9"),
    "a paper value of three numbers": ("study", ("[96.9, 1.6]", "[96.9, 1.6, 3]"), "[96.9, 1.6, 3] is not allowed"),
    "a negative SD": ("study", ("[96.9, 1.6]", "[96.9, -1.6]"), "SD >= 0"),
    "a paper value per unknown padding": ("study", ("counting: [96.9, 1.6]", "counting: {middle: [96.9, 1.6]}"),
                                          "study.cells.c6.paper.counting = 'middle' is not allowed; allowed"),
    "paper that is a list": ("study", ("{counting: [96.9, 1.6], gestures: [97.7, 1.9]}", "[96.9, 1.6]"),
                             "study.cells.c6.paper = [96.9, 1.6] is not allowed; a mapping of measure"),
    "a cell that is a list": ("study", ("    c6:\n      hidden: ${model.hidden}\n      lr: ${model.lr}\n" + C6,
                                        "    c6: [1, 2]\n"), "list is not a subclass of Cell. value: [1, 2]"),
    "a cell that is a number": ("study", ("    c6:\n      hidden: ${model.hidden}\n      lr: ${model.lr}\n" + C6,
                                          "    c6: 3\n"), "int is not a subclass of Cell. value: 3"),
    "a cell's sub_epochs of 0": ("study", (C6, C6 + "      sub_epochs: 0\n"), "study.cells.c6.sub_epochs = 0"),
    "a cell name with a slash": ("study", ("cells.c6.condition", "cells.c6/x.condition", "    c6:\n", "    c6/x:\n",
                                           "{cell: c6}", "{cell: c6/x}"), "study.cells.c6/x = 'c6/x' is not allowed"),
    "a claim without an id": ("study", ("{id: same, ", "{"), "study.claims[0].id = None is not allowed"),
    "two claims with one id": ("study", ("paper_p: null}\n", "paper_p: null}\n    - {id: same, measure: counting, "
                                         "a: {cell: c6}, b: {cell: pointing}, expect: same, alpha: 0.05}\n"),
                               "study.claims[1].id = 'same' is not allowed; another claim has this id"),
    "a claim of one group twice": ("study", ("b: {cell: c6}", "b: {cell: pointing}"), "the same group as a"),
    "a claim's group of an unknown key": ("study", ("a: {cell: pointing}", "a: {cell: pointing, colour: red}"),
                                          "study.claims[0].a = 'colour' is not allowed; allowed values: cell, "),
    "a claim's cell that is a list": ("study", ("a: {cell: pointing}", "a: {cell: [pointing]}"),
                                      "study.claims[0].a.cell = ['pointing'] is not allowed"),
    "a claim's paper_p above 1": ("study", ("paper_p: null", "paper_p: 2.0"), "study.claims[0].paper_p = 2.0"),
    "a stage order naming an unknown stage": ("study", ("  - /condition@study.cells.c6.condition: c6\n", STAGE,
                                                        "  claims:", "  stage2: {order: [recite, nosuch]}\n  claims:"),
                                              "study.stage2.order = 'nosuch' is not allowed; allowed values: recite"),
    "stage2 that is a list": ("study", ("  claims:", "  stage2: [1]\n  claims:"), "study.stage2 = [1] is not allowed"),
    "a study without a name": ("study", ("  name: mine\n", ""), "study.name = None is not allowed"),
    "a study file that declares no study": ("study", (MINE, "# @package _global_\n# nothing yet\n"),
                                            "study = 'mine' is not allowed; study/mine.yaml declares no study"),
    "a study file that holds a number": ("study", (MINE, "42\n"), "mine.yaml: not a config file: it holds a int"),
    "a study file that is not text": ("study", (MINE, "\x00\x01 garbage"), "mine.yaml: malformed YAML (unacceptable"),
    "a defaults list that is not a list": ("study", ("defaults:\n  - /condition@study.cells.pointing.condition: "
                                                     "pointing_only\n  - /condition@study.cells.c6.condition: c6\n",
                                                     "defaults: 3\n"), "defaults must be a list (got int)"),
    "an interpolation to no key": ("study", ("      lr: ${model.lr}\n" + C6, "      lr: ${model.lrr}\n" + C6),
                                   "study.cells.c6.lr: Interpolation key 'model.lrr' not found"),
    "an empty condition file": ("condition", (POINTING, ""), "study.cells.pointing.condition.inputs = None"),
    "a condition file that holds a number": ("condition", (POINTING, "5\n"), "pointing_only.yaml: not a config file"),
    "a condition of an unknown block": ("condition", ("gesture", "smell"), "'smell' is not allowed; allowed values: "),
    "a condition's block that is a list": ("condition", ("[gesture]", "[[gesture]]"), "= ['gesture'] is not allowed"),
    "a condition with one key twice": ("condition", (POINTING, POINTING + "inputs: [visual]\n"),
                                       "pointing_only.yaml, line 3: malformed YAML (found duplicate key inputs)"),
}


@pytest.mark.parametrize("case", list(MALFORMED))
def test_a_malformed_entry_of_a_users_file_is_one_line_naming_it_before_anything_trains(case, tmp_path, app,
                                                                                        capsys):
    which, changes, says = MALFORMED[case]
    text = {"study": MINE, "condition": POINTING}[which]
    for old, new in zip(changes[::2], changes[1::2]):
        assert old in text
        text = text.replace(old, new)
    (tmp_path / "mine" / "study").mkdir(parents=True)
    (tmp_path / "mine" / "condition").mkdir()
    (tmp_path / "mine" / "study" / "mine.yaml").write_text(MINE if which != "study" else text)
    (tmp_path / "mine" / "condition" / "pointing_only.yaml").write_text(POINTING if which != "condition" else text)
    with pytest.raises(SystemExit) as stop:
        app("+study=mine", f"hydra.searchpath=[file://{tmp_path / 'mine'}]", "debug=smoke", "store=null",
            f"hydra.run.dir={tmp_path / 'run'}")
    err = capsys.readouterr().err
    assert stop.value.code == 2 and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and says in err, err
    assert not (tmp_path / "run").exists()
