"""parallel=dask: a study trained on a dask.distributed cluster (here LocalClusters of 2 single-threaded
workers) gives the local backend's numbers to the bit, stores every network once in the client's store,
survives a worker killed mid-task, submits nothing when the store has everything, and a cluster that
cannot be reached or is lost ends in one line and exit 2 with what finished kept (docs/clusters.md)."""

import json
import logging
import os
import signal
import socket
import sqlite3
import subprocess
import sys
import threading
import time
import warnings
from contextlib import contextmanager
from pathlib import Path

import dask
import numpy as np
import pandas as pd
import pytest
from distributed import Client, LocalCluster
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from countgrid import store as store_module
from countgrid.config import CONF_DIR, gesture_table
from countgrid.errors import InputError
from countgrid.runs import grid, parallel, runner

TINY = ("repetitions=2", "test_sets=2", "train.sub_epochs=200")
TWO_CELLS = ("+study='1'", *(f"~study.cells.c{n}" for n in (2, 3, 5, 6, 7, 8)))  # c1 and c4
STUDY_2 = ("+study='2'", "study.stages.recite.length=100",  # its stages 1A and 1B, and L_No, L_1A, L_1B
           *(f"~study.cells.{c}" for c in ("L_Both", "NL_No", "NL_1A", "NL_1B", "NL_Both")))
LOCAL_CLUSTER = {"backend": "dask", "address": None, "cluster": None, "timeout": 30, "retries": 2}


@pytest.fixture(scope="module")
def cluster():
    """A scheduler and 2 workers of the tests' own, reached as parallel.address."""
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None, scheduler_kwargs=parallel.QUIET_HTTP) as running:
        yield running


def on(cluster) -> dict:
    return {**LOCAL_CLUSTER, "address": cluster.scheduler_address}


def compose_with(*overrides):
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        return compose("config", list(overrides))


def train(overrides, spec: dict | None = None, store=None):
    """A grid trained as the command trains it (without its report), on the backend `spec` names."""
    cfg = compose_with(*overrides, *TINY)
    table = gesture_table(cfg)
    settings = grid.settings(cfg, table)
    opened = store_module.open_store(store) if store is not None else None
    try:
        with parallel.connect(spec or {"backend": "local"}, settings.n_jobs) as backend:
            results, tally = runner.run_study(settings, grid.cells(cfg), table, opened, backend)
    finally:
        if opened is not None:
            opened.close()
    return results, tally


def same_numbers(ours, theirs) -> None:
    """The rows of results.csv, the loss curves and the trained weights, bit for bit."""
    pd.testing.assert_frame_equal(pd.DataFrame([r.row for r in ours]), pd.DataFrame([r.row for r in theirs]),
                                  check_exact=True)
    for a, b in zip(ours, theirs):
        assert np.array_equal(a.losses, b.losses)
        assert a.weights.keys() == b.weights.keys() and all(np.array_equal(a.weights[n], b.weights[n])
                                                            for n in a.weights)


@pytest.fixture(scope="module")
def local():
    return train(TWO_CELLS)[0]


def stored_networks(path) -> int:
    with sqlite3.connect(path) as db:
        return db.execute("SELECT COUNT(*) FROM networks").fetchone()[0]


def counting_adds(monkeypatch) -> list[str]:
    """Every network key the store is asked to write, in order (a network written twice shows twice)."""
    written = []
    add = store_module.Store.add

    def recorded(self, networks, scores):
        written.extend(key for key, _ in networks)
        return add(self, networks, scores)

    monkeypatch.setattr(store_module.Store, "add", recorded)
    return written


def transitions(address) -> int:
    """How many task transitions the scheduler has made: unchanged when nothing was submitted."""
    with Client(address) as client:
        return client.run_on_scheduler(lambda dask_scheduler: dask_scheduler.transition_counter)


def kill_a_busy_worker(address, done: threading.Event):
    """SIGKILL the process of the first worker seen running a task."""
    with Client(address) as client:
        pids = client.run(os.getpid)
        while not done.is_set():
            if busy := [w for w, tasks in client.processing().items() if tasks]:
                time.sleep(0.05)  # into the task (a fresh worker first imports torch and countgrid for it)
                os.kill(pids[busy[0]], signal.SIGKILL)
                return
            time.sleep(0.02)


def lost_tasks(address) -> list[str]:
    """The tasks the scheduler had on workers it lost."""
    with Client(address) as client:
        return [key for _, event in client.get_events("all") if event.get("action") == "remove-worker"
                for key in event.get("processing-tasks", ())]


@pytest.fixture(scope="module")
def on_cluster(cluster, tmp_path_factory):
    """The two-cell grid trained on the cluster while one of its workers is killed in the middle of a task:
    its results, the network keys the store was asked to write, and the store."""
    path = tmp_path_factory.mktemp("on_cluster") / "store.sqlite"
    with pytest.MonkeyPatch.context() as monkeypatch:
        written = counting_adds(monkeypatch)
        done = threading.Event()
        killer = threading.Thread(target=kill_a_busy_worker, args=(cluster.scheduler_address, done))
        killer.start()
        try:
            results, tally = train(TWO_CELLS, on(cluster), path)
        finally:
            done.set()
            killer.join()
    cluster.wait_for_workers(2)  # the killed one's nanny has started another
    return results, tally, written, path


def test_a_two_cell_grid_on_the_cluster_stores_every_network_once_and_equals_the_local_backend(local, on_cluster):
    results, tally, written, path = on_cluster
    same_numbers(results, local)
    assert tally.trained == 4 and stored_networks(path) == 4
    assert sorted(written) == sorted(set(written)) and len(written) == 4


def test_the_killed_worker_was_running_a_population(cluster, on_cluster):
    """So the test above is of a run that lost a worker mid-task (and the scheduler ran the task again)."""
    assert any(key.startswith("population-") for key in lost_tasks(cluster.scheduler_address))


def test_a_rerun_on_the_cluster_submits_nothing(local, cluster, on_cluster):
    before = transitions(cluster.scheduler_address)
    again, tally = train(TWO_CELLS, on(cluster), on_cluster[3])
    assert transitions(cluster.scheduler_address) == before and tally.trained == 0 and tally.reused == 4
    same_numbers(again, local)


def test_study_2_on_a_local_cluster_of_n_jobs_workers_equals_the_local_run(tmp_path):
    ours, tally = train(STUDY_2, LOCAL_CLUSTER, tmp_path / "store.sqlite")  # parallel.address=null
    assert sorted({r.row["cell"] for r in ours}) == ["1A", "1B", "L_1A", "L_1B", "L_No"]
    assert tally.trained == 10 and stored_networks(tmp_path / "store.sqlite") == 10
    same_numbers(ours, train(STUDY_2)[0])


def test_a_stage_2_population_waits_only_for_its_own_stages():
    """The graph dask is given: L_1A's populations name 1A's futures, L_1B's 1B's, L_No's none."""
    cfg = compose_with("+study='2'", *TINY)
    table = gesture_table(cfg)

    class Recording(parallel.Local):
        overlaps = True  # as dask: every batch submitted before any is drained

        def __init__(self):
            super().__init__(2)
            self.cell_of = {}
            self.tasks = []

        def submit(self, tasks, done, label):
            self.tasks += tasks
            self.cell_of.update({t.key: t.args[0].cell for t in tasks})

        def future(self, key):
            return key

        def drain(self):
            raise StopIteration  # the graph is all this test looks at

    backend = Recording()
    with pytest.raises(StopIteration):
        runner.run_study(grid.settings(cfg, table), grid.cells(cfg), table, None, backend)
    needs = {}
    for t in backend.tasks:
        sources = [] if t.args[6] is None else [src for parts in t.args[6] for _, src in parts]
        needs.setdefault(t.args[0].cell, set()).update(backend.cell_of[future] for future, _ in sources)
    assert needs["1A"] == needs["1B"] == needs["L_No"] == needs["NL_No"] == set()
    assert needs["L_1A"] == needs["NL_1A"] == {"1A"} and needs["L_1B"] == needs["NL_1B"] == {"1B"}
    assert needs["L_Both"] == needs["NL_Both"] == {"1A", "1B"}


def two_cells(app, tmp_path, name, *overrides):
    """The command itself, for what it says when it fails."""
    run = tmp_path / name
    app(*TWO_CELLS, *TINY, f"store={tmp_path / (name + '.sqlite')}", f"hydra.run.dir={run}", *overrides)
    return run


def test_a_wrong_address_is_one_line_and_exit_2(app, tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        two_cells(app, tmp_path, "nowhere", "parallel=dask", "parallel.address=tcp://127.0.0.1:9", "parallel.timeout=2")
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "parallel.address=tcp://127.0.0.1:9" in err[0] and "Traceback" not in err[0]


def test_without_dask_the_run_says_how_to_install_it(app, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # as if not installed: find_spec finds nothing
    with pytest.raises(SystemExit) as stop:
        two_cells(app, tmp_path, "nodask", "parallel=dask")
    assert stop.value.code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "pip install 'countgrid[cluster]'" in line
    assert not (tmp_path / "nodask").exists()  # refused before the run folder is made


def test_dask_keys_under_the_local_backend_are_refused_by_name(app, tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        two_cells(app, tmp_path, "local", "parallel.address=tcp://127.0.0.1:8786")
    assert stop.value.code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "parallel.address" in line and "add parallel=dask" in line


def test_a_scheduler_lost_mid_run_is_one_line_and_what_finished_is_kept(local, tmp_path, monkeypatch):
    doomed = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
                          scheduler_kwargs=parallel.QUIET_HTTP)
    add = store_module.Store.add

    def then_lose_the_scheduler(self, networks, scores):
        add(self, networks, scores)
        if networks:
            threading.Thread(target=doomed.close).start()

    monkeypatch.setattr(store_module.Store, "add", then_lose_the_scheduler)
    with pytest.raises(parallel.ClusterError) as lost:
        train([*TWO_CELLS, "train.max_population=1"], {**on(doomed), "timeout": 3}, tmp_path / "store.sqlite")
    (line,) = str(lost.value).splitlines()
    assert "scheduler was lost" in line and "store.sqlite" in line and "rerun the same command" in line
    kept = stored_networks(tmp_path / "store.sqlite")
    assert 1 <= kept < 4
    monkeypatch.setattr(store_module.Store, "add", add)
    rerun, tally = train(TWO_CELLS, None, tmp_path / "store.sqlite")
    assert tally.reused == kept and tally.trained == 4 - kept
    same_numbers(rerun, local)


def test_tune_on_two_dask_workers_finishes_its_trials_asked_for_and_told_by_the_client(tmp_path, app, cluster):
    import optuna

    app("+study=1", "tune.cells=[c1]", "search.trials=4", "search.repetitions=1", "search.validation_sets=1",
        "search.report_every=50", "train.sub_epochs=100", "tune.n_jobs=2", f"tune.output={tmp_path / 'hparams'}",
        "parallel=dask", f"parallel.address={cluster.scheduler_address}", f"hydra.run.dir={tmp_path / 'search'}",
        module="countgrid.tune")
    journal = optuna.storages.journal.JournalFileBackend(str(tmp_path / "outputs" / "optuna" / "study1.journal"))
    study = optuna.load_study(study_name="countgrid-study1-c1", storage=optuna.storages.JournalStorage(journal))
    assert len(study.trials) == 4 and all(t.state.is_finished() for t in study.trials)
    assert all(set(t.params) == {"lr", "hidden"} for t in study.trials)
    assert len({t.params["lr"] for t in study.trials}) == 4  # one sampler, four points
    assert (tmp_path / "hparams" / "tuned.yaml").exists()


def test_a_slurm_cluster_gives_its_workers_a_staggered_lifetime_and_single_threads(tmp_path):
    """The job script dask-jobqueue would submit (nothing is submitted: adapt needs a scheduler's demand)."""
    cfg = compose_with("parallel=dask", "parallel.cluster=slurm", "parallel.slurm.cores=4",
                       f"parallel.slurm.shared_temp_directory={tmp_path}")  # the run's TLS credentials
    # another user's scheduler on the shared login node holding dask's usual port: no warning of it
    with busy_port(8787), warnings.catch_warnings(record=True) as warned:
        warnings.simplefilter("always")
        cluster = parallel.slurm_cluster(OmegaConf.to_container(cfg.parallel, resolve=True))
        try:
            script = cluster.job_script()
            assert cluster.scheduler.http_server.port != 8787
        finally:
            cluster.close()
    assert not [w for w in warned if "8787" in str(w.message)]
    assert "--lifetime 3h45m" in script and "--lifetime-stagger 10m" in script
    assert "--nworkers 4" in script and "--nthreads 1" in script and "#SBATCH -t 04:00:00" in script
    # the job's workers read the workers' dask config: malloc's own thresholds, no profile, a check a second
    prologue = script[script.index("export DASK_CONFIG"):script.index("countgrid.yaml")] + 'countgrid.yaml"'
    probe = ("import dask, distributed; c = dask.config.get('distributed');"
             "print(c['nanny']['pre-spawn-environ'].get('MALLOC_TRIM_THRESHOLD_'), c['worker']['profile']['enabled'],"
             " c['admin']['tick']['interval'], c['worker']['memory']['monitor-interval'],"
             " c['admin']['system-monitor']['interval'])")
    shell = subprocess.run(["bash", "-c", f"{prologue}\n{sys.executable} -c \"{probe}\""], capture_output=True,
                           text=True, check=True)
    assert shell.stdout.split() == ["None", "False", "1s", "1s", "2s"]


@contextmanager
def busy_port(port: int):
    """The port held, as another program would hold it (or already held: then as it is)."""
    with socket.socket() as held:
        try:
            held.bind(("127.0.0.1", port))
            held.listen()
        except OSError:
            pass
        yield


def test_our_local_cluster_keeps_mallocs_own_thresholds_and_workers_with_dasks_are_warned_of(cluster, caplog,
                                                                                          monkeypatch):
    """dask's nannies set MALLOC_TRIM_THRESHOLD_, which made training 17 % slower than joblib's workers: the
    cluster a run starts unsets it; workers started elsewhere with it set are named in a warning."""
    # the tests' own cluster's nannies left dask's value in this process's environment (a nanny sets
    # os.environ before it spawns), which a nanny takes over its config: as in a fresh process, without it
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    # a second run on the machine (or a test beside it) holding dask's usual port: no warning of it
    with busy_port(8787), warnings.catch_warnings(record=True) as warned:
        warnings.simplefilter("always")
        with parallel.connect(LOCAL_CLUSTER, 2) as backend:
            assert set(backend.client.run(parallel._trim_threshold).values()) == {None}
            # nor the wake-ups that took 4 % of a core in each worker (the profiler, a loop check every 20 ms),
            # then 3.4 % between them all, idle (a memory check every 100 ms, a system record every 500 ms)
            for key, value in {"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "1s",
                               "distributed.worker.memory.monitor-interval": "1s",
                               "distributed.admin.system-monitor.interval": "2s"}.items():
                assert set(backend.client.run(dask.config.get, key).values()) == {value}, key
            assert "stealing" not in backend.client.cluster.scheduler.extensions
    assert not [w for w in warned if "8787" in str(w.message)]
    with caplog.at_level(logging.WARNING, logger="countgrid.runs.parallel"), parallel.connect(on(cluster), 2):
        pass
    assert "2 of the workers run with MALLOC_TRIM_THRESHOLD_ set" in caplog.text
    assert parallel.worker_config_file() in caplog.text


def _started(progress_queue=None) -> float:
    return time.monotonic()


def test_tasks_start_in_the_order_the_runner_submits_them():
    """The runner hands populations out largest first; on one worker they run in that order, whatever their
    keys (dask would break the tie by key)."""
    keys = [f"population-{c}" for c in "fedcba"]
    started = {}
    with parallel.connect(LOCAL_CLUSTER, 1) as backend:
        backend.submit([parallel.Task(k, _started, ()) for k in keys], lambda i, t: started.update({keys[i]: t}),
                       "order")
        backend.drain()
    assert sorted(keys, key=started.get) == keys


def test_a_worker_without_a_compiler_says_so_as_a_local_run_does(tmp_path):
    """The workers build the compiled core on first use in a cache of their own; without a compiler the run
    ends in the local run's one line, naming the way out."""
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
                      scheduler_kwargs=parallel.QUIET_HTTP,
                      env={"CXX": "no-such-compiler", "COUNTGRID_CACHE": str(tmp_path / "cache")}) as bare:
        with pytest.raises(InputError) as refused:
            train(TWO_CELLS, {**on(bare), "retries": 0})
    (line,) = str(refused.value).splitlines()
    assert "on a dask worker" in line and "no-such-compiler" in line and "train.engine=backprop" in line


def test_where_a_sweep_ran_is_no_setting_to_compare():
    """Jobs of a sweep run on parallel=local and parallel=dask (any address) are one group of a sensitivity
    report: the backend changes no number."""
    from countgrid.report import sensitivity
    class Run:
        def __init__(self, **settings):
            self.settings, self.overrides = settings, [f"{k}={v}" for k, v in settings.items()]

        def setting(self, key):
            return self.settings.get(key)

    runs = [Run(parallel="local"), Run(parallel="dask", **{"parallel.address": "tcp://a:8786"}),
            Run(parallel="dask", **{"parallel.address": "tcp://b:8786", "parallel.retries": 0})]
    assert sensitivity.groups(runs) == ([], {"": runs})


def test_each_round_of_the_benchmark_starts_the_local_workers_afresh_as_the_dask_cluster(monkeypatch, capsys):
    """joblib keeps its workers for the next run in the same process: a second local round on them would
    skip the start that the dask round pays and a user's command pays."""
    from joblib import Parallel, delayed

    from countgrid.bench import scaling
    workers = []

    def timed(cfg):
        if cfg.parallel.backend == "local":
            workers.append(set(Parallel(n_jobs=2)(delayed(os.getpid)() for _ in range(4))))
        return 1.0, [{"counting": 1.0}]

    monkeypatch.setattr(scaling, "_timed", timed)
    monkeypatch.setattr(scaling, "makespan_table", lambda: [])
    scaling.dask_against_local(1, 20, 2, rounds=2)
    assert len(workers) == 2 and not workers[0] & workers[1]
    assert "dask/local: 1.000" in capsys.readouterr().out


@pytest.mark.slow_ci
@pytest.mark.slow  # a developer's tool, two trainings of a study on two backends
def test_the_benchmark_times_dask_against_local_and_prints_the_planners_makespans(capsys):
    """`countgrid-bench --dask` at a tiny length: what it prints, not how fast."""
    import re

    from countgrid.bench.speed import main

    main(["--dask", "--repetitions", "1", "--schedule", "20", "--rounds", "1"])
    out = capsys.readouterr().out
    assert "the same numbers: yes" in out and re.search(r"^dask/local: \d+\.\d{3}$", out, re.M)
    rows = [line.split("|")[1:-1] for line in out.splitlines() if re.match(r"^\| \d+ \|", line)]
    assert [int(r[0]) for r in rows] == [1, 2, 8, 32, 128]
    for column in (1, 2, 3):
        shares = [float(r[column]) for r in rows]
        assert shares[0] == 1.0 and all(a > b for a, b in zip(shares, shares[1:]))
    assert all(float(r[2]) <= float(r[3]) for r in rows)  # for these studies, handing all out at once is faster


def test_the_docs_dask_config_file_is_the_one_our_clusters_run_with():
    """docs/clusters.md's ~/.config/dask/countgrid.yaml, for a scheduler and workers started by hand, holds
    the settings of the clusters a run starts, key for key."""
    import yaml

    text = (Path(__file__).parents[1] / "docs" / "clusters.md").read_text()
    block = text.split("# ~/.config/dask/countgrid.yaml\n", 1)[1].split("```", 1)[0]

    def flat(node, prefix=""):
        for key, value in node.items():
            yield from flat(value, f"{prefix}{key}.") if isinstance(value, dict) else [(prefix + key, value)]

    assert dict(flat(yaml.safe_load(block))) == parallel.CLUSTER_CONFIG
    assert dict(flat(json.loads(parallel.worker_config_file()))) == parallel.WORKER_CONFIG
