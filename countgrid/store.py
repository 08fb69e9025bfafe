"""The results store: every finished repetition, kept as soon as it finishes, reused by any later run.

Two kinds, one interface (`finished`, `add`), chosen by the path (`open_store`):
- a file (the default, outputs/store.sqlite): SQLite from the standard library, one transaction per
  finished population, so a crash never leaves a half-written record; the processes of one machine (a
  multirun's jobs) can share it. SQLite's write-ahead log needs every process on one host, so it is not
  for a file system shared between hosts.
- a folder (a path ending in '/', or an existing folder): one file per repetition, written beside its
  final name and renamed into place, which is atomic on a local or network file system (NFS included)
  and needs no locks: jobs on any number of hosts write into one shared folder, and a record is either
  whole or absent. Two jobs finishing the same repetition write the same record; either one stands.
A record's key is a hash of everything that determines it (the cell's model, data and optimiser
settings, the seed, the repetition, the number of test sets, the scoring threshold and the gesture
table's checksum), so a changed config never picks up a stale result.
Pre-trained stage networks are kept with their weights, so Study 2 cells built on them can reuse them.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import os
import socket
import sqlite3
from pathlib import Path

import numpy as np

SCHEMA = """
CREATE TABLE IF NOT EXISTS repetitions (
    key TEXT PRIMARY KEY, cell TEXT, repetition INTEGER, row TEXT, losses BLOB, weights BLOB, created TEXT
);
"""
# Bump when a change alters what a stored record means (training arithmetic, scoring rules).
FORMAT = 3


def _plain(value):
    # A dataclass field with metadata {"unkeyed_default": True} is left out while it holds its default: the
    # keys of records stored before the field existed (which computed that default) stay as they were.
    # A field with {"keyed": False} is never keyed: another field (a checksum) stands for its content.
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if f.metadata.get("keyed", True)
                and not (f.metadata.get("unkeyed_default") and getattr(value, f.name) == f.default)}
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in sorted(value.items())}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def record_key(**parts) -> str:
    """A stable hash of the given parts (dataclasses, dicts, numbers, strings)."""
    text = json.dumps({"format": FORMAT, **_plain(parts)}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _array_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def _array_load(blob: bytes) -> dict[str, np.ndarray]:
    with np.load(io.BytesIO(blob)) as data:
        return {k: data[k] for k in data.files}


class StoreError(ValueError):
    """A store path that holds something other than a countgrid results store; never written to."""


COLUMNS = ["key", "cell", "repetition", "row", "losses", "weights", "created"]


def _check_existing(path: Path) -> None:
    """Refuse, without writing to it, a file that is not a countgrid SQLite store."""
    if not path.exists() or path.stat().st_size == 0:
        return
    with open(path, "rb") as f:
        if f.read(16) != b"SQLite format 3\x00":
            raise StoreError(f"{path} is not a countgrid results store (not an SQLite file); point store= at a "
                             "new file, or at a folder (a path ending in '/') for a folder store")
    db = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=120)
    try:
        tables = [r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")]
        columns = [r[1] for r in db.execute("PRAGMA table_info(repetitions)")]
    except sqlite3.DatabaseError as error:
        raise StoreError(f"{path} is not a readable SQLite database ({error})") from None
    finally:
        db.close()
    if tables and "repetitions" not in tables:
        raise StoreError(f"{path} is an SQLite database but not a countgrid results store (its tables: "
                         f"{', '.join(tables)}); point store= elsewhere")
    if tables and columns != COLUMNS:
        raise StoreError(f"{path} holds a repetitions table of another layout ({', '.join(columns)}): not a store "
                         "this countgrid can read; point store= elsewhere")


class _Closing:
    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class Store(_Closing):
    """The SQLite store."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        _check_existing(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.db = sqlite3.connect(self.path, timeout=120)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.executescript(SCHEMA)

    def close(self) -> None:
        self.db.close()

    def finished(self, keys: list[str]) -> dict[str, tuple[dict, np.ndarray, dict | None]]:
        """The stored (row, losses, weights or None) of those keys that are finished."""
        found = {}
        for start in range(0, len(keys), 500):
            chunk = keys[start : start + 500]
            marks = ",".join("?" * len(chunk))
            for key, row, losses, weights in self.db.execute(
                f"SELECT key, row, losses, weights FROM repetitions WHERE key IN ({marks})", chunk
            ):
                found[key] = (json.loads(row), _array_load(losses)["losses"],
                              _array_load(weights) if weights is not None else None)
        return found

    def add(self, records: list[tuple[str, dict, np.ndarray, dict | None]]) -> None:
        """Store finished repetitions (row, loss curve, and the weights where they are to be kept), all or none."""
        with self.db:
            self.db.executemany(
                "INSERT OR REPLACE INTO repetitions VALUES (?, ?, ?, ?, ?, ?, datetime('now'))",
                [(key, row["cell"], int(row["repetition"]), json.dumps(_plain(row)),
                  _array_bytes({"losses": losses}), None if weights is None else _array_bytes(weights))
                 for key, row, losses, weights in records],
            )


class FolderStore(_Closing):
    """The folder store: <folder>/<key[:2]>/<key>.npz per repetition (row as JSON, losses, weights)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if self.path.exists() and not self.path.is_dir():
            raise StoreError(f"{path} is a file, not a folder: a folder store needs a folder")
        self.path.mkdir(parents=True, exist_ok=True)

    def _file(self, key: str) -> Path:
        return self.path / key[:2] / f"{key}.npz"

    def finished(self, keys: list[str]) -> dict[str, tuple[dict, np.ndarray, dict | None]]:
        found = {}
        for key in keys:
            file = self._file(key)
            if file.exists():
                with np.load(file) as data:
                    weights = {name[2:]: data[name] for name in data.files if name.startswith("w/")}
                    found[key] = (json.loads(bytes(data["row"]).decode()), data["losses"], weights or None)
        return found

    def add(self, records: list[tuple[str, dict, np.ndarray, dict | None]]) -> None:
        for key, row, losses, weights in records:
            file = self._file(key)
            file.parent.mkdir(exist_ok=True)
            arrays = {"row": np.frombuffer(json.dumps(_plain(row)).encode(), dtype=np.uint8), "losses": losses,
                      **{f"w/{name}": w for name, w in (weights or {}).items()}}
            # a name of its own per writer (host and process), so concurrent writers never share a temporary
            tmp = file.with_name(f".{file.name}.{socket.gethostname()}.{os.getpid()}.tmp")
            with open(tmp, "wb") as f:
                np.savez(f, **arrays)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, file)


def open_store(path: str | Path) -> Store | FolderStore:
    """A folder store for a path ending in '/' or naming a folder; the SQLite store otherwise."""
    text = str(path)
    return FolderStore(path) if text.endswith(("/", os.sep)) or Path(text).is_dir() else Store(path)
