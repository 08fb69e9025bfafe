"""The results store: records are whole or absent, whichever processes and hosts write them."""

import json
import multiprocessing
import os
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import ROOT, in_process, run_countgrid

from countgrid.store import FolderStore, Network, Store, open_store


def network(k: int) -> Network:
    return Network({"input": np.full((3, 2), k, np.float32)}, np.full((5, 2), float(k), np.float32), -1,
                   {"cell": "c1", "study": "1"})


def writer(path: str, worker: int) -> None:
    store = open_store(path)
    # each worker writes 30 networks and their scores, 10 of them also written by the next worker
    keys = [f"{k:04d}" + "a" * 60 for k in range(worker * 20, worker * 20 + 30)]
    for start in range(0, 30, 5):  # one population at a time, as the runner stores them
        part = keys[start:start + 5]
        store.add([(key, network(int(key[:4]))) for key in part],
                  [("s" + key[1:], key, {"counting": 90.0 + int(key[:4])}) for key in part])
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
    found, scores = store.networks(keys), store.scores(["s" + key[1:] for key in keys])
    assert set(found) == set(keys) and len(scores) == len(keys)
    for key, n in found.items():
        k = int(key[:4])
        assert (n.losses == k).all() and (n.weights["input"] == k).all() and n.origin["cell"] == "c1"
        assert scores["s" + key[1:]]["counting"] == 90.0 + k
    if kind == "folder":
        assert not list((tmp_path / "store").rglob("*.tmp"))


def test_a_network_claimed_by_a_running_process_is_not_ours_and_a_dead_one_s_claim_is_taken_over(tmp_path):
    path = tmp_path / "store.sqlite"
    alive = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    try:
        with Store(path) as store:
            store.db.executemany("INSERT INTO claims VALUES (?, ?, ?, datetime('now'))",
                                 [("a" * 64, socket.gethostname(), alive.pid),
                                  ("b" * 64, socket.gethostname(), int(dead.stdout))])
            store.add([("c" * 64, network(0))], [])
            ours, theirs = store.claim(["a" * 64, "b" * 64, "c" * 64, "d" * 64])
            assert theirs == ["a" * 64] and ours == ["b" * 64, "d" * 64]
            store.add([("b" * 64, network(1))], [])
            assert store.claimed == {"d" * 64}
        with sqlite3.connect(path) as db:  # closing a store gives up its claims
            assert [r[0] for r in db.execute("SELECT key FROM claims")] == ["a" * 64]
    finally:
        alive.kill()


def test_a_folder_store_keeps_weights_losses_and_origin(tmp_path):
    store = FolderStore(tmp_path / "s")
    store.add([("k" * 64, network(3))], [("s" * 64, "k" * 64, {"gestures": 40.0})])
    again = FolderStore(tmp_path / "s")
    n = again.networks(["k" * 64, "x" * 64])["k" * 64]
    assert (n.weights["input"] == 3).all() and (n.losses == 3).all() and n.diverged_at == -1
    assert n.origin == {"cell": "c1", "study": "1"} and again.scores(["s" * 64])["s" * 64] == {"gestures": 40.0}


def test_a_store_of_an_earlier_format_is_read_and_none_of_its_records_is_found(tmp_path):
    path = tmp_path / "old.sqlite"
    with sqlite3.connect(path) as db:
        db.execute("CREATE TABLE repetitions (key TEXT PRIMARY KEY, cell TEXT, repetition INTEGER, row TEXT, "
                   "losses BLOB, weights BLOB, created TEXT)")
        db.execute("INSERT INTO repetitions VALUES ('k', 'c1', 0, '{}', NULL, NULL, '')")
    with Store(path) as store:
        assert store.networks(["k"]) == {} and store.scores(["k"]) == {}


@pytest.mark.slow_ci
@pytest.mark.slow  # the SQLite store's two jobs at once are the default suite's
def test_jobs_sharing_a_folder_store_reuse_each_others_repetitions(tmp_path, app):
    store = f"{tmp_path / 'shared'}/"
    small = ["repetitions=2", "test_sets=2", "train.sub_epochs=60", "n_jobs=1"]
    app("-m", "condition=c1,c2", *small, f"store={store}", f"hydra.sweep.dir={tmp_path / 'jobs'}")
    again = run_countgrid("condition=c2", *small, f"store={store}", f"hydra.run.dir={tmp_path / 'c2'}", cwd=tmp_path)
    assert "2 networks in" in again.stdout and "0 to train" in again.stdout
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "c2" / "results.csv"),
                                  pd.read_csv(tmp_path / "jobs" / "1" / "results.csv"))


SMOKE = ["debug=smoke", "repetitions=2", "test_sets=2", "train.sub_epochs=60"]


def networks_of(run) -> dict:
    return json.loads((run / "run.json").read_text())["networks"]


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    """Study 1, then Study 2 under stay and under base, into one store; then Study 1 scored otherwise."""
    tmp = tmp_path_factory.mktemp("paper")
    store = f"store={tmp / 'store.sqlite'}"
    with pytest.MonkeyPatch.context() as monkeypatch:
        run = in_process(monkeypatch, tmp)
        for name, args in (("s1", ["+study=1"]), ("stay", ["+study=2", "gesture_pad=stay"]),
                           ("base", ["+study=2", "gesture_pad=base"]),
                           ("window", ["+study=1", "scoring.gesture_window=all"]),
                           ("rules", ["+study=1", "scoring.word_rule=every_unit", "scoring.gesture_tolerance=0.5",
                                      "scoring.gesture_prototypes=targets", "scoring.empty_set=true",
                                      "scoring.trigger_off=true"])):
            run(*args, *SMOKE, store, f"hydra.run.dir={tmp / name}")
    return tmp


@pytest.mark.slow  # the paper's every run trained small first; test_fit's rescoring trials ask the same
def test_the_scoring_rules_the_text_leaves_open_only_score_the_stored_networks_again(paper):
    rules = networks_of(paper / "rules")
    assert rules["trained"] == 0 and rules["reused"] == 16 and rules["rescored"] == 16
    assert "0 to train" in (paper / "rules" / "countgrid.log").read_text()
    before, after = (pd.read_csv(paper / run / "results.csv") for run in ("s1", "rules"))
    for measure in ("counting", "gestures"):
        scored = before[measure].notna()
        assert (before[measure][scored] != after[measure][scored]).any()


def test_a_run_whose_networks_are_stored_only_scores_them_again(paper):
    assert networks_of(paper / "s1")["trained"] == 16
    window = networks_of(paper / "window")
    assert window["trained"] == 0 and window["reused"] == 16 and window["rescored"] == 16
    log = (paper / "window" / "countgrid.log").read_text()
    assert "0 to train" in log and "16 stored networks scored again" in log
    before, after = (pd.read_csv(paper / run / "results.csv") for run in ("s1", "window"))
    gestures = [c for c in before.columns if c.startswith("gestures")]
    pd.testing.assert_frame_equal(before.drop(columns=gestures + ["scoring_gesture_window"], errors="ignore"),
                                  after.drop(columns=gestures + ["scoring_gesture_window"], errors="ignore"))
    scored = before.gestures.notna()
    assert (before.gestures[scored] != after.gestures[scored]).any()  # all steps are scored, not n + 1


def test_study_2_under_stay_takes_its_no_cells_and_stage_1b_from_study_1(paper):
    s1, stay = (pd.read_csv(paper / run / "results.csv").set_index(["cell", "repetition"]) for run in ("s1", "stay"))
    scores = ["counting", "gestures", "final_loss"]
    for study_1, study_2 in (("c4", "L_No"), ("c3", "NL_No"), ("c2", "1B")):
        pd.testing.assert_frame_equal(s1.loc[study_1, scores], stay.loc[study_2, scores])
    cells = networks_of(paper / "stay")["cells"]
    assert cells["L_No"] == "2 from c4, study 1 of the store" and cells["1B"] == "2 from c2, study 1 of the store"
    assert "c4, study 1 of the store" in (paper / "stay" / "report.md").read_text()


def test_stage_1a_is_one_set_of_networks_for_both_paddings(paper):
    assert networks_of(paper / "base")["cells"]["1A"] == "2 from 1A, study 2 of the store"
    stay, base = (pd.read_csv(paper / run / "results.csv").set_index(["cell", "repetition"]).loc["1A"]
                  for run in ("stay", "base"))
    pd.testing.assert_frame_equal(stay[["counting", "final_loss"]], base[["counting", "final_loss"]])


class Hung(Exception):
    pass


def test_networks_another_job_stored_after_this_one_looked_are_taken_not_waited_for(tmp_path, app, monkeypatch):
    args = ["condition=c1", *SMOKE, f"store={tmp_path / 'store.sqlite'}"]
    app(*args, f"hydra.run.dir={tmp_path / 'first'}")
    looked, read = [], Store.networks

    def late(store, keys):  # the first look finds nothing: the other job stores them just after it
        if not looked:
            looked.append(keys)
            return {}
        return read(store, keys)

    def hung(*_):
        raise Hung("the run did not end: it kept claiming networks that were stored")

    monkeypatch.setattr(Store, "networks", late)
    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(120)
    try:
        app(*args, f"hydra.run.dir={tmp_path / 'second'}")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    assert looked and networks_of(tmp_path / "second")["trained"] == 0
    assert networks_of(tmp_path / "second")["reused"] == 2
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "second" / "results.csv"),
                                  pd.read_csv(tmp_path / "first" / "results.csv"))


def test_two_jobs_on_one_store_at_once_train_each_network_once(tmp_path):
    store = f"store={tmp_path / 'store.sqlite'}"
    # four populations of one network each, so that each job has some to claim when the other starts
    args = ["condition=c4", *SMOKE, "repetitions=4", "train.max_population=1", store]
    jobs = [subprocess.Popen([sys.executable, "-m", "countgrid", *args, f"hydra.run.dir={tmp_path / name}"],
                             cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(ROOT)}, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL) for name in ("a", "b")]
    assert [job.wait(timeout=300) for job in jobs] == [0, 0]
    # A job claims all the networks it lacks at once, so the first to claim trains all four and the other
    # reuses them. That they ran at once, not one after the other, is shown by the other's wait: it found
    # the four claimed by a live process, not yet stored (one after the other, it finds them stored).
    tallies = {name: networks_of(tmp_path / name) for name in ("a", "b")}
    trainer, waiter = sorted(tallies, key=lambda name: -tallies[name]["trained"])
    assert (tallies[trainer]["trained"], tallies[trainer]["reused"]) == (4, 0)
    assert (tallies[waiter]["trained"], tallies[waiter]["reused"]) == (0, 4)
    log = (tmp_path / waiter / "countgrid.log").read_text()
    assert "0 networks in" in log and "waiting for 4 networks that another job is training" in log
    a, b = (pd.read_csv(tmp_path / name / "results.csv") for name in ("a", "b"))
    pd.testing.assert_frame_equal(a, b)


@pytest.mark.slow
def test_a_network_trained_twice_into_two_folder_stores_is_the_same_record(tmp_path):
    for name in ("one", "two"):
        run_countgrid("condition=c4", *SMOKE, "repetitions=1", f"store={tmp_path / name}/",
                      f"hydra.run.dir={tmp_path / name}-run", cwd=tmp_path)
    one, two = (sorted(p.relative_to(tmp_path / n) for p in (tmp_path / n).rglob("*.npz")) for n in ("one", "two"))
    assert len(one) == 1 and one == two
    files = one
    for file in files:
        with np.load(tmp_path / "one" / file) as one, np.load(tmp_path / "two" / file) as two:
            assert one.files == two.files and all(np.array_equal(one[k], two[k]) for k in one.files)


@pytest.mark.parametrize("how", ["loads", "does not load"])
def test_a_damaged_network_record_is_trained_again_and_the_numbers_are_an_undamaged_store_s(tmp_path, app, how):
    from test_store_command import damage

    args = ["condition=c3", *SMOKE]
    app(*args, f"store={tmp_path / 'store.sqlite'}", f"hydra.run.dir={tmp_path / 'first'}")
    shutil.copyfile(tmp_path / "store.sqlite", tmp_path / "damaged.sqlite")
    key = damage(tmp_path / "damaged.sqlite", "c3", how)
    app(*args, f"store={tmp_path / 'damaged.sqlite'}", f"hydra.run.dir={tmp_path / 'again'}")
    log = (tmp_path / "again" / "countgrid.log").read_text()
    named = [line for line in log.splitlines() if "is damaged" in line]
    assert len(named) == 1 and key in named[0] and "training it again" in named[0]
    assert networks_of(tmp_path / "again")["trained"] == 1 and networks_of(tmp_path / "again")["reused"] == 1
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "again" / "results.csv"),
                                  pd.read_csv(tmp_path / "first" / "results.csv"))
    with Store(tmp_path / "damaged.sqlite") as store:  # the new record replaced the damaged one
        assert set(store.networks([key])) == {key} and not store.damaged


def test_with_store_on_damage_fail_a_damaged_record_stops_the_run_in_one_line(tmp_path):
    from test_store_command import damage

    args = ["condition=c3", *SMOKE, f"store={tmp_path / 'store.sqlite'}"]
    run_countgrid(*args, f"hydra.run.dir={tmp_path / 'first'}", cwd=tmp_path)
    key = damage(tmp_path / "store.sqlite", "c3", "does not load")
    stopped = run_countgrid(*args, "store_on_damage=fail", f"hydra.run.dir={tmp_path / 'again'}", cwd=tmp_path,
                            check=False)
    assert stopped.returncode == 1 and "Traceback" not in stopped.stderr
    line = stopped.stderr.strip().splitlines()[-1]
    assert line.startswith("error: ") and key in line and str(tmp_path / "store.sqlite") in line
    assert "damaged" in line and not (tmp_path / "again" / "results.csv").exists()


def a_store_with_an_origin_that_is_not_json(path) -> tuple[str, str]:
    """A store of two networks, the first one's origin overwritten with text that is not JSON."""
    bad, good = "b" * 64, "c" * 64
    with Store(path) as store:
        store.add([(bad, network(1)), (good, network(2))], [("s" + bad[1:], bad, {"counting": 1.0})])
    with sqlite3.connect(path) as db:
        db.execute("UPDATE networks SET origin = 'not {json' WHERE key = ?", (bad,))
        # written before any prune of the test (one of the same second, on SQLite's clock, is kept)
        db.execute("UPDATE networks SET created = datetime('now', '-1 hour')")
        db.execute("UPDATE scores SET created = datetime('now', '-1 hour')")
    return bad, good


def test_a_record_whose_origin_is_not_json_is_damaged_and_listed_and_pruned_without_a_traceback(tmp_path):
    from countgrid.errors import StoreDamaged

    path = tmp_path / "store.sqlite"
    bad, good = a_store_with_an_origin_that_is_not_json(path)
    with Store(path) as store:
        assert set(store.networks([bad, good])) == {good} and "JSON" in store.damaged[bad]
        assert store.claim([bad, good]) == ([bad], [])  # trained again
    with Store(path, on_damage="fail") as store, pytest.raises(StoreDamaged, match="origin is not a JSON object"):
        store.networks([bad])
    for args in (["ls"], ["ls", "--json"], ["prune", "--where", "cell=unknown"]):
        done = run_countgrid(args[0], str(path), *args[1:], cwd=tmp_path, module="countgrid.store")
        assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    assert "would remove 1 networks" in done.stdout
    pruned = run_countgrid("prune", str(path), "--where", "cell=unknown", "--yes", cwd=tmp_path,
                           module="countgrid.store")
    assert pruned.returncode == 0 and "removed 1 networks" in pruned.stdout, pruned.stderr
    with sqlite3.connect(path) as db:
        assert [k for (k,) in db.execute("SELECT key FROM networks")] == [good]


def test_each_atomic_write_has_a_temporary_of_its_own_and_leaves_none_behind(tmp_path):
    from countgrid.files import write_atomic

    target, used = tmp_path / "table.csv", []

    def write(tmp):
        used.append(tmp)
        tmp.write_text("x")

    write_atomic(target, write)
    write_atomic(target, write)  # two writers of one file (the robot-table cache) never share a temporary
    assert used[0] != used[1] and all(t.parent == tmp_path for t in used)

    def fails(tmp):
        tmp.write_text("half")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError, match=str(target)):
        write_atomic(target, fails)
    assert [p.name for p in tmp_path.iterdir()] == ["table.csv"] and target.read_text() == "x"


def free_pages(path) -> int:
    """The pages of the SQLite file that removed records left (VACUUM gives them back: 0)."""
    with sqlite3.connect(path) as db:
        return db.execute("PRAGMA freelist_count").fetchone()[0]


def test_a_prune_beside_a_run_holding_claims_removes_the_records_and_compacts_only_after_the_run(tmp_path):
    path, rng = tmp_path / "store.sqlite", np.random.default_rng(0)
    keys = [f"{k}" * 64 for k in range(4)]
    records = [(key, Network({"input": rng.random((100, 100), np.float32)}, np.zeros((5, 2), np.float32), -1,
                             {"cell": f"c{k % 2}", "study": "1"})) for k, key in enumerate(keys)]
    # a run writing the store, as one of before 0.7.0 (no mark): it holds the claim of a network it trains
    run = Store(path, run=False)
    run.add(records, [])
    run.db.execute("UPDATE networks SET created = datetime('now', '-1 hour')")  # written before the prune
    assert run.claim(["9" * 64]) == (["9" * 64], [])
    pruned = run_countgrid("prune", str(path), "--where", "cell=c0", "--yes", cwd=tmp_path, module="countgrid.store")
    assert "removed 2 networks" in pruned.stdout and "compaction skipped" in pruned.stdout, pruned.stdout
    assert set(Store(path, readonly=True).stored_networks(keys)) == set(keys[1::2])
    assert free_pages(path) > 0  # not compacted: VACUUM would have held the run's writes up
    run.close()  # the run ends, its claim with it: a prune that removes nothing compacts
    again = run_countgrid("prune", str(path), "--where", "cell=c0", "--yes", cwd=tmp_path, module="countgrid.store")
    assert "removed 0 networks" in again.stdout and "skipped" not in again.stdout, again.stderr
    assert free_pages(path) == 0


def written_an_hour_ago(store, key: str) -> None:
    """A record of the store as if written an hour before now (before any prune or run of the test)."""
    if isinstance(store, Store):  # through the store's own connection: the test's process opens no other
        store.db.execute("UPDATE networks SET created = datetime('now', '-1 hour') WHERE key = ?", (key,))
        return
    hour_ago = time.time() - 3600
    os.utime(store.path / "networks" / key[:2] / f"{key}.npz", (hour_ago, hour_ago))


def marks(path, kind: str) -> int:
    """The marks of runs in a store, dead ones included (what writers() reports is the live ones)."""
    if kind == "folder":
        return len(list((Path(path) / "runs").glob("*.json")))
    with sqlite3.connect(path) as db:
        return db.execute("SELECT count(*) FROM claims WHERE key LIKE 'run:%'").fetchone()[0]


def prune_cell_c1(path, cwd):
    return run_countgrid("prune", str(path), "--where", "cell=c1", "--yes", cwd=cwd, module="countgrid.store")


@pytest.mark.parametrize("kind", ["sqlite", "folder"])
def test_a_prune_beside_a_run_keeps_what_the_run_wrote_since_it_opened_the_store_until_it_closes_it(tmp_path, kind):
    # a search's trial refers to the networks it trained only when it ends: until then the store's only sign
    # that they are wanted is the run that has it open
    path = str(tmp_path / "store") + ("/" if kind == "folder" else ".sqlite")
    with open_store(path) as earlier:
        earlier.add([("a" * 64, network(1))], [])
    run = open_store(path)  # a run going on beside the prunes: it wrote one network and will refer to it later
    written_an_hour_ago(run, "a" * 64)
    run.add([("b" * 64, network(2))], [])
    time.sleep(1.1)  # b is older than the prune (SQLite's clock has whole seconds): only the run keeps it
    pruned = prune_cell_c1(path, tmp_path)
    assert "removed 1 networks" in pruned.stdout and "1 run(s) writing the store" in pruned.stdout, pruned.stdout
    assert f"pid {os.getpid()}" in pruned.stdout and "1 of the records this prune selects kept" in pruned.stdout
    assert run.stored_networks(["a" * 64, "b" * 64]) == {"b" * 64}
    run.close()  # the run ended: what it wrote is no longer kept for it
    again = prune_cell_c1(path, tmp_path)
    assert "removed 1 networks" in again.stdout and "writing the store" not in again.stdout, again.stdout
    with open_store(path, readonly=True) as store:
        assert store.stored_networks(["b" * 64]) == set()


def test_a_folder_store_keeps_a_run_s_records_by_its_file_system_s_clock_not_the_run_host_s(tmp_path, monkeypatch):
    # hosts sharing a folder store over NFS may disagree about the time; its files' times are the server's
    with open_store(f"{tmp_path / 'store'}/") as earlier:
        earlier.add([("a" * 64, network(1))], [])
    written_an_hour_ago(earlier, "a" * 64)
    real = time.time
    monkeypatch.setattr(time, "time", lambda: real() + 1800)  # the run's host: half an hour ahead
    run = open_store(f"{tmp_path / 'store'}/")
    assert abs(run.now() - real()) < 60  # a prune's start, too, is read off the file system
    monkeypatch.undo()
    run.add([("b" * 64, network(2))], [])
    time.sleep(0.1)
    pruned = prune_cell_c1(tmp_path / "store", tmp_path)
    assert "removed 1 networks" in pruned.stdout and "1 run(s) writing the store" in pruned.stdout, pruned.stdout
    assert run.stored_networks(["a" * 64, "b" * 64]) == {"b" * 64}
    run.close()


@pytest.mark.parametrize("kind", ["sqlite", "folder"])
def test_a_run_killed_with_the_store_open_keeps_nothing_from_a_prune_and_the_next_run_clears_it(tmp_path, kind):
    path = str(tmp_path / "store") + ("/" if kind == "folder" else ".sqlite")
    killed = subprocess.Popen([sys.executable, "-c", "import sys, time\nfrom countgrid.store import open_store\n"
                               f"open_store({path!r})\nprint('open', flush=True)\ntime.sleep(60)"],
                              stdout=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert killed.stdout.readline() == "open\n"
    with open_store(path, readonly=True) as store:
        assert [w[1] for w in store.writers()] == [killed.pid]
    with open_store(path) as store:  # written while the killed run had the store open
        store.add([("a" * 64, network(1))], [])
    killed.kill()
    killed.wait()
    time.sleep(1.1)  # a is older than the prune (SQLite's clock has whole seconds): only a live run keeps it
    assert "removed 1 networks" in prune_cell_c1(path, tmp_path).stdout
    assert marks(path, kind) == 1  # what the killed run left
    with open_store(path) as store:  # a run of the same host: the dead run's mark is gone, its own there
        assert marks(path, kind) == 1 and [w[1] for w in store.writers()] == [os.getpid()]
    assert marks(path, kind) == 0


def test_verify_counts_a_damaged_hashed_folder_record_as_hashed_not_as_written_before_hashes(tmp_path):
    keys = [f"{k}" * 64 for k in range(4)]
    FolderStore(tmp_path / "store").add([(key, network(k)) for k, key in enumerate(keys)], [])
    files = [tmp_path / "store" / "networks" / key[:2] / f"{key}.npz" for key in keys]
    files[1].write_bytes(files[1].read_bytes()[:200])  # truncated: nothing of it reads
    with np.load(files[2]) as data:  # its info (with the hash) reads, its arrays do not
        info, older = data["info"], json.loads(bytes(data["info"]).decode())
    np.savez_compressed(files[2], info=info)
    del older["sha256"]  # a record written before hashes: loading it whole is its check
    with np.load(files[3]) as data:
        arrays = {name: data[name] for name in data.files if name != "info"}
    np.savez_compressed(files[3], info=np.frombuffer(json.dumps(older).encode(), np.uint8), **arrays)
    checked = run_countgrid("verify", str(tmp_path / "store"), cwd=tmp_path, module="countgrid.store", check=False)
    assert checked.returncode == 1 and not checked.stderr
    assert "4 networks (3 checked against their hash, 1 written before hashes" in checked.stdout, checked.stdout
    assert "2 damaged" in checked.stdout


def test_a_store_in_a_folder_whose_name_has_a_hash_a_question_mark_and_a_percent_is_read(tmp_path):
    folder = tmp_path / "run #3?a=1 100%"
    path, key = folder / "store.sqlite", "a" * 64
    with Store(path) as store:
        store.add([(key, network(1))], [])
    with Store(path) as store:  # reopened: checked as a store, read-only, first
        assert set(store.networks([key])) == {key}
    with Store(path, readonly=True) as store:
        assert store.stored_networks([key]) == {key}
    listed = run_countgrid("ls", str(path), "--json", cwd=tmp_path, module="countgrid.store")
    assert json.loads(listed.stdout)["networks"] == 1
