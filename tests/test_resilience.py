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
from conftest import ROOT, in_process, run_countgrid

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


# SIGINT in the default suite; SIGTERM and SIGKILL (the same resume, by other signals) with the slow tests
@pytest.mark.parametrize("sig", [signal.SIGINT, pytest.param(signal.SIGTERM, marks=pytest.mark.slow),
                                 pytest.param(signal.SIGKILL, marks=pytest.mark.slow)])
def test_an_interrupted_study_resumes_to_the_uninterrupted_results(sig, tmp_path, uninterrupted):
    store = tmp_path / "store.sqlite"
    proc = subprocess.Popen(
        [sys.executable, "-m", "countgrid", *SMALL, f"store={store}", f"hydra.run.dir={tmp_path / 'first'}"],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)},
        # a shell running the suite in the background ignores SIGINT, and children inherit that (Python
        # then installs no KeyboardInterrupt): the run must see SIGINT as a user's Ctrl-C would send it
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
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
