"""The results store: records are whole or absent, whichever processes and hosts write them."""

import multiprocessing

import numpy as np
import pandas as pd
import pytest
from conftest import run_countgrid

from countgrid.store import FolderStore, Store, open_store


def record(key: str, k: int):
    return key, {"cell": "c1", "repetition": k, "counting": 90.0 + k}, np.full((5, 2), float(k), np.float32), None


def writer(path: str, worker: int) -> None:
    store = open_store(path)
    # each worker writes 30 records, 10 of them also written by the next worker (the same repetitions)
    keys = [f"{k:04d}" + "a" * 60 for k in range(worker * 20, worker * 20 + 30)]
    for start in range(0, 30, 5):  # one population at a time, as the runner stores them
        store.add([record(key, int(key[:4])) for key in keys[start:start + 5]])
    store.close()


@pytest.mark.parametrize("kind", ["folder", "sqlite"])
def test_several_processes_writing_one_store_at_once_lose_nothing(tmp_path, kind):
    path = str(tmp_path / "store") + ("/" if kind == "folder" else ".sqlite")
    ctx = multiprocessing.get_context("spawn")
    workers = [ctx.Process(target=writer, args=(path, w)) for w in range(4)]
    for w in workers:
        w.start()
    for w in workers:
        w.join(timeout=120)
        assert w.exitcode == 0
    store = open_store(path)
    assert isinstance(store, FolderStore if kind == "folder" else Store)
    keys = [f"{k:04d}" + "a" * 60 for k in range(4 * 20 + 10)]
    found = store.finished(keys)
    assert set(found) == set(keys)
    for key, (row, losses, weights) in found.items():
        k = int(key[:4])
        assert row["repetition"] == k and row["counting"] == 90.0 + k and (losses == k).all() and weights is None
    if kind == "folder":
        assert not list((tmp_path / "store").rglob("*.tmp"))


def test_a_folder_store_keeps_weights(tmp_path):
    store = FolderStore(tmp_path / "s")
    store.add([("k" * 64, {"cell": "1A", "repetition": 0}, np.zeros((3, 2)), {"input": np.eye(3)})])
    row, _, weights = FolderStore(tmp_path / "s").finished(["k" * 64, "x" * 64])["k" * 64]
    assert row["cell"] == "1A" and (weights["input"] == np.eye(3)).all()


def test_jobs_sharing_a_folder_store_reuse_each_others_repetitions(tmp_path):
    store = f"{tmp_path / 'shared'}/"
    small = ["repetitions=2", "test_sets=2", "train.sub_epochs=60", "n_jobs=1"]
    run_countgrid("-m", "condition=c1,c2", *small, f"store={store}", f"hydra.sweep.dir={tmp_path / 'jobs'}",
                  cwd=tmp_path)
    again = run_countgrid("condition=c2", *small, f"store={store}", f"hydra.run.dir={tmp_path / 'c2'}", cwd=tmp_path)
    assert "2 repetitions reused" in again.stdout and "0 to train" in again.stdout
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "c2" / "results.csv"),
                                  pd.read_csv(tmp_path / "jobs" / "1" / "results.csv"))
