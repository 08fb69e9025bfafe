import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from countgrid.config import schema
from countgrid.model.data import GestureTable

ROOT = Path(__file__).resolve().parents[1]
# The tests compose tune.yaml and fit.yaml through Hydra's compose API, as their commands do after
# registering their schemas (countgrid.command.cli.command).
schema.register("tune", "fit")


def pytest_xdist_auto_num_workers(config):
    """-n auto (pyproject's addopts): as many test workers as a run's n_jobs default, the cores this
    process may use (a taskset, a cgroup, SLURM's allocation), where xdist would count the machine's."""
    from countgrid.config import default_workers

    return default_workers()


@pytest.fixture(autouse=True, scope="session")
def one_thread():
    torch.set_num_threads(1)


@pytest.fixture(autouse=True, scope="session")
def workers_outlive_the_suite():
    """The in-process runs share joblib's reusable loky workers. Under loky's default 300 s idle timeout
    a worker can exit just as a later test gives it work: loky then warns and starts another (nothing
    changes but the warning). Two such tests came about 300 s apart, so the suite keeps its workers."""
    import joblib

    with joblib.parallel_config(backend="loky", idle_worker_timeout=3600):
        yield


@pytest.fixture
def table() -> GestureTable:
    """A small gesture table of the tests' own: 20 locations on a curve, a base apart from them."""
    y = np.linspace(-1, 1, 20)
    return GestureTable.from_array(np.column_stack([y, y**2, np.sin(3 * y)]), np.array([0.5, -1.0, 0.2]))


def run_countgrid(*args: str, cwd: Path, module: str = "countgrid", check: bool = True, env: dict | None = None):
    """Run `python -m countgrid ...` in a fresh process, as a user would (env: extra variables)."""
    # this checkout's countgrid whatever the folder the command runs in (an installed one may be another)
    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)
    env = {**os.environ, "HYDRA_FULL_ERROR": "0", "PYTHONPATH": path, **(env or {})}
    proc = subprocess.run([sys.executable, "-m", module, *args], cwd=cwd, capture_output=True, text=True,
                          env=env, timeout=600, check=False)
    if check and proc.returncode != 0:
        raise AssertionError(f"exit {proc.returncode}\nstdout:\n{proc.stdout}\nstderr:\n{proc.stderr}")
    return proc


def in_process(monkeypatch: pytest.MonkeyPatch, cwd: Path):
    """`python -m <module> ...` run inside this process, from cwd: the preflight, Hydra, the task, as the
    command runs them, without a process to start (imports and joblib's workers are the suite's, already
    there). Exit codes and signals are run_countgrid's to test; here a non-zero exit raises SystemExit."""
    import importlib
    import importlib.util

    def run(*args: str, module: str = "countgrid") -> None:
        # a package's command is its __main__ (python -m countgrid.fit runs countgrid/fit/__main__.py)
        package = importlib.util.find_spec(module).submodule_search_locations is not None
        command = importlib.import_module(f"{module}.__main__" if package else module).main
        monkeypatch.chdir(cwd)
        monkeypatch.setattr(sys, "argv", [module, *args])
        command()

    return run


@pytest.fixture
def app(tmp_path, monkeypatch):
    """A command run inside the test's process from tmp_path (in_process): for tests that check what a
    run writes."""
    return in_process(monkeypatch, tmp_path)


# The tests compose countgrid's configs through Hydra's compose API, as a program of a user's would: the
# schemas and resolvers are registered by a call, not on import (countgrid.config.schema.register).
def _register() -> None:
    from countgrid.command import helptext
    from countgrid.config import schema

    schema.register("tune", "fit")
    helptext.register()


_register()
