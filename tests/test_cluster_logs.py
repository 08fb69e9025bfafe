"""Under parallel=dask the terminal shows what a local run shows: countgrid's lines and the bar. What
distributed says of its own machinery (its INFO lines, the tracebacks of connections closed under it as a
worker or the scheduler is lost) goes to the run's log file only, and a lost worker or scheduler is one
countgrid line (docs/clusters.md#what-the-terminal-shows). The runs are the command itself, in a process of
its own, whose terminal (stdout and stderr, its worker processes' included) is read whole."""

import os
import re
import socket
import subprocess
import sys
import threading

import pandas as pd
import pytest
from conftest import ROOT, in_process
from distributed import Client
from test_parallel import TINY, TWO_CELLS, kill_a_busy_worker

from countgrid.runs import parallel

SCHEDULER = re.compile(r"dask: scheduler (\S+)")
RECORD = re.compile(r"^\[[^]]+\]\[([^]]+)\]\[(\w+)\] - ", re.M)  # Hydra's: [time][logger][LEVEL] - message


# Populations of some seconds each: a worker is killed while it trains one, after the killer has connected
# to the scheduler (which a loaded machine can take two seconds to do, as long as TINY's whole population).
LONGER = tuple(a if not a.startswith("train.sub_epochs=") else "train.sub_epochs=1000" for a in TINY)


def command(tmp_path, name, *overrides) -> list[str]:
    return [sys.executable, "-m", "countgrid", *TWO_CELLS, *LONGER, f"store={tmp_path / (name + '.sqlite')}",
            f"hydra.run.dir={tmp_path / name}", *overrides]


def environment() -> dict:
    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)
    return {**os.environ, "HYDRA_FULL_ERROR": "0", "PYTHONPATH": path}


def run_while(args, cwd, act) -> tuple[int, str]:
    """The command run with its terminal read line by line; act(address) called, in a thread, once the run
    names its scheduler. Its exit code and its terminal, stdout and stderr as one."""
    proc = subprocess.Popen(args, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=environment())
    lines, actor = [], None
    try:
        for line in proc.stdout:
            lines.append(line)
            if actor is None and (found := SCHEDULER.search(line)):
                actor = threading.Thread(target=act, args=(found[1],), daemon=True)
                actor.start()
        code = proc.wait(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
    if actor is not None:
        actor.join(timeout=60)
    return code, "".join(lines)


def quiet(terminal: str) -> None:
    """Nothing of distributed's own on the terminal: none of its records, no traceback."""
    assert "Traceback" not in terminal and "Error" not in terminal, terminal
    assert "distributed" not in terminal, terminal
    assert {name.split(".")[0] for name, _ in RECORD.findall(terminal)} == {"countgrid"}, terminal


@pytest.fixture(scope="module")
def unkilled(tmp_path_factory):
    """The two-cell grid under parallel=local, by the same command (run in this process: the suite's workers)."""
    tmp = tmp_path_factory.mktemp("unkilled")
    with pytest.MonkeyPatch.context() as monkeypatch:
        in_process(monkeypatch, tmp)(*command(tmp, "local")[3:])
    return pd.read_csv(tmp / "local" / "results.csv")


def test_a_worker_killed_mid_run_is_one_line_on_the_terminal_and_the_numbers_are_a_local_runs(tmp_path, unkilled):
    done = threading.Event()
    code, terminal = run_while(command(tmp_path, "killed", "parallel=dask", "n_jobs=2"), tmp_path,
                               lambda address: kill_a_busy_worker(address, done))
    done.set()
    assert code == 0, terminal
    lost = [line for line in terminal.splitlines() if "lost the worker" in line]
    assert len(lost) == 1 and "the population it was training runs again on another worker" in lost[0], terminal
    quiet(terminal)
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "killed" / "results.csv"), unkilled)
    # distributed's account of it is in the run's log: the worker's death, the scheduler's removing it
    log = (tmp_path / "killed" / "countgrid.log").read_text()
    assert "killed by signal 9" in log and "Remove worker" in log and "distributed.scheduler" in log


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def by_hand(tmp_path, *args) -> subprocess.Popen:
    """`dask scheduler` or `dask worker` started by hand as docs/clusters.md says, with the workers' dask
    config; its own output is its own terminal's, apart from the run's."""
    config = tmp_path / "dask-config"
    config.mkdir(exist_ok=True)
    (config / "countgrid.yaml").write_text(parallel.worker_config_file())
    # without the MALLOC_TRIM_THRESHOLD_ that other tests' nannies leave in this process's environment
    env = {k: v for k, v in environment().items() if k != "MALLOC_TRIM_THRESHOLD_"}
    return subprocess.Popen([sys.executable, "-m", "dask", *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env={**env, "DASK_CONFIG": str(config)})


def when_training(address, then) -> None:
    """then() once the scheduler has a task on a worker."""
    with Client(address, timeout="60s") as client:
        while not any(client.processing().values()):
            pass
    then()


def test_a_scheduler_lost_mid_run_is_one_line_and_no_traceback_on_the_terminal(tmp_path):
    address = f"tcp://127.0.0.1:{free_port()}"
    scheduler = by_hand(tmp_path, "scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1],
                        "--no-dashboard")
    worker = by_hand(tmp_path, "worker", address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard")
    try:
        with Client(address, timeout="60s") as client:
            client.wait_for_workers(1, timeout=120)
        code, terminal = run_while(command(tmp_path, "lost", "parallel=dask", f"parallel.address={address}",
                                           "parallel.timeout=3"),
                                   tmp_path, lambda _: when_training(address, scheduler.kill))
    finally:
        for process in (worker, scheduler):
            process.kill()
            process.wait(timeout=60)
    assert code == 2, terminal
    lost = [line for line in terminal.splitlines() if "scheduler was lost" in line]
    assert len(lost) == 1 and "rerun the same command" in lost[0], terminal
    quiet(terminal.replace(lost[0], ""))


WORKER_SAYS = '''
import logging, sys
from countgrid.runs import parallel
def say():
    logging.getLogger("distributed.worker").warning("a record of the worker's own")
    return 1

if __name__ == "__main__":
    # as Hydra's job logging: the terminal's handler and the run's log file on the root logger
    logging.basicConfig(level=logging.INFO, format="[%(name)s][%(levelname)s] - %(message)s",
                        handlers=[logging.StreamHandler(sys.stdout), logging.FileHandler(sys.argv[1])])
    with parallel.connect({"backend": "dask", "address": None, "cluster": None, "timeout": 60}, 1) as backend:
        assert backend.client.submit(say, pure=False).result() == 1
'''


def test_a_local_clusters_worker_processes_write_their_records_to_the_log_file_not_the_terminal(tmp_path):
    """The LocalCluster's workers are this process's children, on its terminal: theirs go to the log too."""
    (tmp_path / "says.py").write_text(WORKER_SAYS)
    proc = subprocess.run([sys.executable, "says.py", "run.log"], cwd=tmp_path, capture_output=True, text=True,
                          env=environment(), timeout=600)
    assert proc.returncode == 0, proc.stderr
    terminal = proc.stdout + proc.stderr
    assert "worker's own" not in terminal and "distributed" not in terminal, terminal
    log = (tmp_path / "run.log").read_text()
    assert "[distributed.worker][WARNING] - a record of the worker's own" in log
    assert "[distributed.scheduler][INFO]" in log  # and the scheduler's, in this process


def test_a_workers_log_plugin_removes_only_its_own_file_handler(tmp_path):
    """The worker plugin's teardown takes its own handler off the cluster's loggers and closes it; a file
    handler the worker had already (its own log, another plugin's) stays where it was, open."""
    import logging

    from countgrid.runs.cluster_logs import CLUSTER_LOGGERS, LogFile

    theirs = logging.FileHandler(tmp_path / "theirs.log")
    distributed = logging.getLogger("distributed")
    distributed.addHandler(theirs)
    try:
        plugin = LogFile(str(tmp_path / "countgrid.log"), "%(name)s %(message)s")
        plugin.setup(worker=None)
        ours = plugin.handler
        assert all(ours in logging.getLogger(name).handlers for name in CLUSTER_LOGGERS)
        plugin.teardown(worker=None)
        assert not any(ours in logging.getLogger(name).handlers for name in CLUSTER_LOGGERS)
        assert theirs in distributed.handlers and theirs.stream is not None and not theirs.stream.closed
        plugin.teardown(worker=None)  # a second teardown (a worker closed twice) does nothing
    finally:
        distributed.removeHandler(theirs)
        theirs.close()
