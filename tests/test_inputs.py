"""Every file and value a user hands countgrid is checked before anything is trained: one message naming
the key, the file and what is wrong; exit 2; no traceback; no results; the file left as it was."""

import sqlite3

import pytest
from conftest import run_countgrid
from hydra import compose, initialize_config_dir

from countgrid.config import CONF_DIR, ConfigError, gesture_table
from countgrid.model.data import GestureTable
from countgrid.store import StoreError, open_store

HEADER = "name,pc1,pc2,pc3\n"


def table_text(rows=20, base=True, value=None, duplicate=False, columns=HEADER):
    lines = [f"loc{i:02d},{i * 0.1:.2f},{(i % 3) * 0.05:.2f},0.01" for i in range(rows)]
    if duplicate:
        lines[1] = "loc01," + lines[0].split(",", 1)[1]
    if value is not None:
        lines[4] = f"loc04,{value},0.0,0.0"
    return columns + "\n".join(lines + (["base,-1.0,0.5,0.2"] if base else [])) + "\n"


BAD_TABLES = {
    "a missing column": (table_text(columns="name,pc1,pc2,other\n"), "lacks the column(s) pc3"),
    "no base row": (table_text(base=False), "no 'base' row"),
    "a word for a number": (table_text(value="left"), "row 'loc04' has a value that is not a finite number"),
    "an empty number": (table_text(value=""), "not a finite number"),
    "two locations alike": (table_text(duplicate=True), "two prototypes coincide"),
    "19 locations": (table_text(rows=19), "its 19 locations must match train.locations = 20"),
    "not a table": ('"unterminated\n', "not a CSV table"),
}


@pytest.fixture
def cfg_with():
    def make(*overrides):
        with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
            return compose(config_name="config", overrides=list(overrides))
    return make


@pytest.mark.parametrize("case", list(BAD_TABLES))
def test_a_bad_gesture_table_is_refused_naming_the_file_and_what_is_wrong(case, tmp_path, cfg_with):
    text, problem = BAD_TABLES[case]
    path = tmp_path / "mine.csv"
    path.write_text(text)
    with pytest.raises(ConfigError) as error:
        gesture_table(cfg_with(f"gestures.table={path}"))
    assert error.value.key == "gestures.table" and str(path) in str(error.value) and problem in str(error.value)


def test_a_missing_gesture_table_is_named(tmp_path, cfg_with):
    with pytest.raises(ConfigError, match="cannot read .*nowhere.csv: No such file"):
        gesture_table(cfg_with(f"gestures.table={tmp_path / 'nowhere.csv'}"))


def test_a_good_table_of_ones_own_is_read(tmp_path, cfg_with):
    path = tmp_path / "mine.csv"
    path.write_text(table_text())
    assert gesture_table(cfg_with(f"gestures.table={path}")).locations == 20
    assert GestureTable.from_csv(path).prototypes.shape == (22, 3)


def not_a_store(tmp_path, kind):
    path = tmp_path / "results.sqlite"
    if kind == "text":
        path.write_text("my notes, not a store\n")
    else:
        with sqlite3.connect(path) as db:
            db.execute("CREATE TABLE experiments (id INTEGER, note TEXT)")
    return path


@pytest.mark.parametrize("kind", ["text", "other database"])
def test_a_file_that_is_not_a_store_is_refused_and_left_alone(tmp_path, kind):
    path = not_a_store(tmp_path, kind)
    before = path.read_bytes()
    with pytest.raises(StoreError, match="not a countgrid results store"):
        open_store(path)
    assert path.read_bytes() == before


def test_a_run_pointed_at_a_non_store_exits_2_without_results(tmp_path):
    path = not_a_store(tmp_path, "other database")
    before = path.read_bytes()
    proc = run_countgrid(f"store={path}", "repetitions=1", f"hydra.run.dir={tmp_path / 'run'}", cwd=tmp_path,
                         check=False)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "store" in proc.stderr and str(path) in proc.stderr and "its tables: experiments" in proc.stderr
    assert not (tmp_path / "run" / "results.csv").exists() and path.read_bytes() == before


def test_a_bad_gesture_table_run_exits_2_without_results(tmp_path):
    path = tmp_path / "mine.csv"
    path.write_text(table_text(value="NaN"))
    proc = run_countgrid(f"gestures.table={path}", f"hydra.run.dir={tmp_path / 'run'}", cwd=tmp_path, check=False)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.count("config error") == 1 and "gestures.table" in proc.stderr
    assert not (tmp_path / "run" / "results.csv").exists()


@pytest.mark.parametrize("where", ["run dir", "store"])
def test_a_place_that_cannot_be_written_is_refused_before_training(tmp_path, where):
    blocker = tmp_path / "a-file"
    blocker.write_text("in the way\n")
    args = {"run dir": [f"hydra.run.dir={blocker}/run", "store=null"],
            "store": [f"store={blocker}/store.sqlite", f"hydra.run.dir={tmp_path / 'run'}"]}[where]
    proc = run_countgrid(*args, cwd=tmp_path, check=False)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and "config error" in proc.stderr
    assert ("hydra.run.dir" if where == "run dir" else "store =") in proc.stderr
    assert not (tmp_path / "run" / "results.csv").exists() and blocker.read_text() == "in the way\n"
