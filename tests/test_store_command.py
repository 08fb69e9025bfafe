"""`python -m countgrid.store`: a store listed by what trained it, read back and checked, pruned of what is
no longer wanted, beside a run that writes it; and refused in one line when it is not a store."""

import io
import json
import os
import shutil
import sqlite3
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest
from conftest import ROOT, in_process, run_countgrid

from countgrid.store import FolderStore, Store

TINY = ["repetitions=1", "test_sets=1", "train.sub_epochs=20", "n_jobs=1"]


def store_command(*args, cwd, check=False):
    return run_countgrid(*map(str, args), cwd=cwd, module="countgrid.store", check=check)


def keys_of(path) -> dict[str, dict]:
    with sqlite3.connect(path) as db:
        return {k: json.loads(o) for k, o in db.execute("SELECT key, origin FROM networks")}


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    """Study 1, then Study 2 (stay), one repetition each, trained briefly into one SQLite store."""
    tmp = tmp_path_factory.mktemp("studies")
    with pytest.MonkeyPatch.context() as monkeypatch:
        run = in_process(monkeypatch, tmp)
        for name, study in (("s1", "1"), ("s2", "2")):
            run(f"+study={study}", *TINY, f"store={tmp / 'store.sqlite'}", f"hydra.run.dir={tmp / 'runs' / name}")
    return tmp


@pytest.fixture
def copy(studies, tmp_path):
    """A copy of the two studies' store of the test's own."""
    shutil.copyfile(studies / "store.sqlite", tmp_path / "store.sqlite")
    return tmp_path / "store.sqlite"


def trained_cells(run) -> set[tuple[str, str]]:
    """The (study, cell) whose networks a run trained itself (not found in the store)."""
    info = json.loads((run / "run.json").read_text())
    study = str(pd.read_csv(run / "results.csv").study.iloc[0])
    return {(study, cell) for cell, came in info["networks"]["cells"].items() if "trained" in came}


def test_ls_groups_a_store_of_two_studies_by_what_trained_them_and_sizes_them(studies):
    listing = json.loads(store_command("ls", studies / "store.sqlite", "--json", cwd=studies, check=True).stdout)
    groups = {(g["study"], g["cell"]): g for g in listing["groups"]}
    assert set(groups) == trained_cells(studies / "runs" / "s1") | trained_cells(studies / "runs" / "s2")
    assert {study for study, _ in groups} == {"1", "2"}
    rows = pd.concat([pd.read_csv(studies / "runs" / r / "results.csv") for r in ("s1", "s2")])
    for (study, cell), g in groups.items():
        row = rows[(rows.study.astype(str) == study) & (rows.cell == cell)].iloc[0]
        assert (g["seed"], g["sub_epochs"], g["reading"]) == ("0", str(row.sub_epochs), "spec")
        assert g["networks"] == 1 and g["repetitions"] == "0" and g["scores"] == 1
    with sqlite3.connect(studies / "store.sqlite") as db:
        stored = db.execute("SELECT sum(length(arrays) + length(origin)) FROM networks").fetchone()[0] + \
            db.execute("SELECT sum(length(scores)) FROM scores").fetchone()[0]
    assert listing["bytes"] == sum(g["bytes"] for g in listing["groups"]) == stored
    assert listing["networks"] == len(keys_of(studies / "store.sqlite"))
    text = store_command("ls", studies / "store.sqlite", cwd=studies, check=True).stdout
    assert f"{listing['networks']} networks" in text and "L_1A" in text and "c8" in text and "kB" in text


def damaged(blob: bytes, how: str) -> bytes:
    """A network record's archive with its bytes changed: so that it still loads (other weights in a valid
    archive, the rest as it was) or so that it does not load at all."""
    if how == "loads":
        with np.load(io.BytesIO(blob)) as data:
            arrays = {name: data[name] for name in data.files}
        arrays["w/input"] = arrays["w/input"] + np.float32(1e-3)
        buffer = io.BytesIO()
        np.savez_compressed(buffer, **arrays)
        return buffer.getvalue()
    middle = len(blob) // 2
    return blob[:middle] + bytes([blob[middle] ^ 0xFF]) + blob[middle + 1:]


def damage(path, cell: str, how: str) -> str:
    """Damage the network record of a cell in an SQLite store (`damaged`). Returns its key."""
    key = next(k for k, origin in keys_of(path).items() if origin["cell"] == cell)
    with sqlite3.connect(path) as db:
        (blob,) = db.execute("SELECT arrays FROM networks WHERE key = ?", (key,)).fetchone()
        db.execute("UPDATE networks SET arrays = ? WHERE key = ?", (damaged(blob, how), key))
    return key


def as_folder(path, folder) -> FolderStore:
    """The same records in a folder store."""
    keys = list(keys_of(path))
    with Store(path, readonly=True) as store, sqlite3.connect(path) as db:
        scores = [(k, n, json.loads(s)) for k, n, s in db.execute("SELECT key, network, scores FROM scores")]
        with FolderStore(folder) as written:
            written.add(list(store.networks(keys).items()), scores)
    return FolderStore(folder, run=False)


@pytest.mark.parametrize("kind", ["sqlite", "folder"])
def test_verify_finds_a_record_whose_bytes_were_changed_and_one_that_does_not_load(copy, tmp_path, kind):
    target = copy if kind == "sqlite" else as_folder(copy, tmp_path / "folder").path
    if kind == "sqlite":
        changed, broken = damage(copy, "c3", "loads"), damage(copy, "c5", "does not load")
    else:
        origins = keys_of(copy)
        changed, broken = (next(k for k, o in origins.items() if o["cell"] == cell) for cell in ("c3", "c5"))
        for key, how in ((changed, "loads"), (broken, "does not load")):
            file = target / "networks" / key[:2] / f"{key}.npz"
            file.write_bytes(damaged(file.read_bytes(), how))
    checked = store_command("verify", target, cwd=tmp_path)
    assert checked.returncode == 1
    lines = checked.stdout.splitlines()
    found = [line for line in lines if line.startswith("damaged: ")]
    assert len(found) == 2
    assert any(changed in line and "does not match the hash" in line for line in found)
    assert any(broken in line and "does not load" in line for line in found)
    assert "2 damaged" in lines[-1] and not checked.stderr


def test_prune_where_is_a_dry_run_until_yes_and_then_removes_exactly_those(copy, studies, tmp_path, monkeypatch):
    before, data = keys_of(copy), copy.read_bytes()
    c3 = {k for k, origin in before.items() if origin["cell"] == "c3" and origin["study"] == "1"}
    dry = store_command("prune", copy, "--where", "study=1", "cell=c3", cwd=tmp_path, check=True)
    assert "would remove 1 networks and 1 scores" in dry.stdout and "--yes" in dry.stdout
    assert copy.read_bytes() == data
    store_command("prune", copy, "--where", "study=1", "cell=c3", "--yes", cwd=tmp_path, check=True)
    assert set(keys_of(copy)) == set(before) - c3 and len(c3) == 1
    assert store_command("verify", copy, cwd=tmp_path).returncode == 0  # the rest load
    in_process(monkeypatch, tmp_path)("+study=1", *TINY, f"store={copy}", f"hydra.run.dir={tmp_path / 'again'}")
    info = json.loads((tmp_path / "again" / "run.json").read_text())
    assert info["networks"]["trained"] == 1 and info["networks"]["cells"]["c3"] == "1 trained"
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "again" / "results.csv"),
                                  pd.read_csv(studies / "runs" / "s1" / "results.csv"))


def test_prune_keep_referenced_keeps_what_the_run_folders_under_the_folders_use(copy, studies, tmp_path):
    runs = tmp_path / "outputs"
    shutil.copytree(studies / "runs" / "s1", runs / "s1")  # Study 2's run is not under the folder
    used = set(json.loads((runs / "s1" / "store_keys.json").read_text())["networks"])
    store_command("prune", copy, "--keep-referenced", runs, "--yes", cwd=tmp_path, check=True)
    assert set(keys_of(copy)) == used & set(keys_of(studies / "store.sqlite"))
    with sqlite3.connect(copy) as db:
        assert {n for (n,) in db.execute("SELECT network FROM scores")} <= used
    (runs / "s1" / "store_keys.json").unlink()  # a run folder that does not say what it uses
    refused = store_command("prune", copy, "--keep-referenced", runs, cwd=tmp_path)
    assert refused.returncode == 2 and "store_keys.json" in refused.stderr and len(refused.stderr.splitlines()) == 1


def test_prune_beside_a_run_writing_the_store_leaves_both_whole(copy, studies, tmp_path):
    outputs = tmp_path / "outputs"
    # four populations of one network each, so that the run stores its networks one by one during the prunes
    args = ["condition=c4", *TINY, "repetitions=4", "train.max_population=1", "train.sub_epochs=3000",
            f"store={copy}", f"hydra.run.dir={outputs / 'writing'}"]
    run = subprocess.Popen([sys.executable, "-m", "countgrid", *args], cwd=tmp_path, stdout=subprocess.DEVNULL,
                           stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    outputs.mkdir(exist_ok=True)  # the run may have made it already
    prunes = []
    while run.poll() is None:  # prune after prune while the run trains and stores its networks
        prunes.append(store_command("prune", copy, "--keep-referenced", outputs, "--yes", cwd=tmp_path))
        time.sleep(0.2)
    assert run.returncode == 0, run.stderr.read()
    assert len(prunes) >= 3 and all(p.returncode == 0 for p in prunes), [p.stderr for p in prunes]
    info = json.loads((outputs / "writing" / "run.json").read_text())
    assert info["networks"]["trained"] == 4 and len(pd.read_csv(outputs / "writing" / "results.csv")) == 4
    # the store: the run's four networks, whole, and none of the studies' (no run folder under outputs uses them)
    assert store_command("verify", copy, cwd=tmp_path).returncode == 0
    written = json.loads((outputs / "writing" / "store_keys.json").read_text())["networks"]
    assert set(keys_of(copy)) == set(written)
    with sqlite3.connect(copy) as db:
        assert db.execute("SELECT count(*) FROM claims").fetchone()[0] == 0


@pytest.mark.parametrize("make, says", [
    (lambda p: p.write_text("not a store"), "not a countgrid results store (not an SQLite file)"),
    (lambda p: sqlite3.connect(p).execute("CREATE TABLE t (x)").connection.commit(), "not a countgrid results store"),
    (lambda p: (p.mkdir(), (p / "notes.txt").write_text("x")), "not a countgrid folder store"),
    # another program's runs/ (TensorBoard's, say) is not a folder store's marks of its runs
    (lambda p: (p.mkdir(), (p / "runs").mkdir(), (p / "runs" / "events.out").write_text("x")),
     "not a countgrid folder store"),
    (lambda p: None, "no such store"),
])
@pytest.mark.parametrize("command", ["ls", "verify", "prune"])
def test_a_path_that_is_not_a_store_is_refused_in_one_line(make, says, command, tmp_path):
    path = tmp_path / "thing"
    make(path)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    extra = ["--where", "cell=c1", "--yes"] if command == "prune" else []
    refused = store_command(command, path, *extra, cwd=tmp_path)
    assert refused.returncode == 2 and says in refused.stderr and len(refused.stderr.splitlines()) == 1
    assert refused.stderr.startswith("error: ") and not refused.stdout
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing made or changed


def test_a_folder_store_is_listed_and_pruned_as_the_sqlite_one(copy, tmp_path):
    folder = as_folder(copy, tmp_path / "folder").path
    listed = [json.loads(store_command("ls", path, "--json", cwd=tmp_path, check=True).stdout)
              for path in (copy, folder)]
    assert [{k: v for k, v in g.items() if k != "bytes"} for g in listed[0]["groups"]] == \
        [{k: v for k, v in g.items() if k != "bytes"} for g in listed[1]["groups"]]
    files = {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}
    store_command("prune", folder, "--where", "cell=c3", "study=1", cwd=tmp_path, check=True)
    assert {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()} == files
    c3 = next(k for k, origin in keys_of(copy).items() if origin["cell"] == "c3" and origin["study"] == "1")
    store_command("prune", folder, "--where", "cell=c3", "study=1", "--yes", cwd=tmp_path, check=True)
    assert {p.stem for p in (folder / "networks").rglob("*.npz")} == set(keys_of(copy)) - {c3}
    with sqlite3.connect(copy) as db:
        (score,) = db.execute("SELECT key FROM scores WHERE network = ?", (c3,)).fetchone()
    assert not list((folder / "scores").rglob(f"{score}.json")) and len(list((folder / "scores").rglob("*.json"))) == \
        len(keys_of(copy)) - 1
    assert store_command("verify", folder, cwd=tmp_path).returncode == 0


def test_prune_keep_referenced_keeps_what_a_search_s_trials_used(copy, tmp_path):
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    searches = tmp_path / "outputs" / "optuna"
    searches.mkdir(parents=True)
    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(searches / "fit.journal")))
    study = optuna.create_study(study_name="fit", storage=storage)
    used = sorted(keys_of(copy))[:3]
    trial = study.ask()
    trial.set_user_attr("evaluation", {"values": {}, "networks": {}, "store_keys": [k[:16] for k in used]})
    study.tell(trial, 1.0)
    store_command("prune", copy, "--keep-referenced", tmp_path / "outputs", "--yes", cwd=tmp_path, check=True)
    assert sorted(keys_of(copy)) == used
    trial = study.ask()  # a trial of before the keys were kept: what the search uses cannot be told
    trial.set_user_attr("evaluation", {"values": {}, "networks": {}})
    study.tell(trial, 2.0)
    refused = store_command("prune", copy, "--keep-referenced", tmp_path / "outputs", cwd=tmp_path)
    assert refused.returncode == 2 and "fit.journal" in refused.stderr and len(refused.stderr.splitlines()) == 1


def test_the_repetitions_of_a_group_are_ranges_each_repetition_once_whatever_its_networks():
    from countgrid.store.records import spans

    assert spans([0, 1, 2, 4]) == "0-2, 4"
    # a cell's networks under both paddings: each repetition twice, one range (not 0, 0-1, 1-2, ...)
    assert spans([k for k in range(15) for _ in (0, 1)]) == "0-14"
    assert spans(["3", "?", "1", "2"]) == "1-3, unknown"
