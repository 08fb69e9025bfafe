"""The results store: every trained network and every score of one, kept as soon as it exists and found by
any later run (the keys are countgrid.keys').

Two records, two keys:
- a *network*: its trained weights, its loss curve, whether and when it diverged, and where it was first
  trained (cell, study, host: for the report, not for the key);
- a *score*: a network's scores on its test sets under some scoring rules (the row of results.csv that
  is not the cell's description).
A run whose networks are all stored only scores them again where a scoring setting changed.

Two kinds, one interface, chosen by the path (`open_store`):
- a file (the default, outputs/store.sqlite): SQLite from the standard library, one transaction per
  finished population, so a crash never leaves a half-written record. The processes of one machine (a
  multirun's jobs) share it, and a network one of them is training is *claimed*, so another job waits
  for it instead of training it again. SQLite's write-ahead log needs every process on one host, so it
  is not for a file system shared between hosts.
- a folder (a path ending in '/', or an existing folder): one file per record, written beside its final
  name and renamed into place, which is atomic on a local or network file system (NFS included) and
  needs no locks: jobs on any number of hosts write into one shared folder, and a record is either whole
  or absent. There are no claims: two jobs may train the same network, and then write the same record.
"""

from __future__ import annotations

import io
import json
import os
import socket
import sqlite3
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SCHEMA = """
CREATE TABLE IF NOT EXISTS networks (
    key TEXT PRIMARY KEY, origin TEXT, diverged_at INTEGER, arrays BLOB, created TEXT
);
CREATE TABLE IF NOT EXISTS scores (key TEXT PRIMARY KEY, network TEXT, scores TEXT, created TEXT);
CREATE TABLE IF NOT EXISTS claims (key TEXT PRIMARY KEY, host TEXT, pid INTEGER, created TEXT);
"""
LAYOUTS = {
    "networks": ["key", "origin", "diverged_at", "arrays", "created"],
    "scores": ["key", "network", "scores", "created"],
    "claims": ["key", "host", "pid", "created"],
}
# A store written by an earlier format holds this table; its records are of other keys and never found.
FORMER_TABLES = {"repetitions"}


@dataclass
class Network:
    """One trained network as stored."""

    weights: dict[str, np.ndarray]
    losses: np.ndarray  # [sub-epochs, 2] float32: the number and gesture parts of the loss per sub-epoch
    diverged_at: int  # the first sub-epoch with a non-finite loss, -1 if none
    origin: dict  # where it was first trained: cell, study, host


def _pack(network: Network) -> bytes:
    buffer = io.BytesIO()
    np.savez_compressed(buffer, losses=network.losses, **{f"w/{k}": v for k, v in network.weights.items()})
    return buffer.getvalue()


def _unpack(blob, diverged_at: int, origin: dict) -> Network:
    with np.load(io.BytesIO(blob) if isinstance(blob, bytes) else blob) as data:
        weights = {name[2:]: data[name] for name in data.files if name.startswith("w/")}
        return Network(weights, data["losses"], int(diverged_at), origin)


class StoreError(ValueError):
    """A store path that holds something other than a countgrid results store; never written to."""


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
        layouts = {t: [r[1] for r in db.execute(f"PRAGMA table_info({t})")] for t in tables if t in LAYOUTS}
    except sqlite3.DatabaseError as error:
        raise StoreError(f"{path} is not a readable SQLite database ({error})") from None
    finally:
        db.close()
    if foreign := [t for t in tables if t not in LAYOUTS and t not in FORMER_TABLES]:
        raise StoreError(f"{path} is an SQLite database but not a countgrid results store (its tables: "
                         f"{', '.join(foreign)}); point store= elsewhere")
    for table, columns in layouts.items():
        if columns != LAYOUTS[table]:
            raise StoreError(f"{path} holds a {table} table of another layout ({', '.join(columns)}): not a store "
                             "this countgrid can read; point store= elsewhere")


def _alive(host: str, pid: int) -> bool:
    """Whether a claim's process may still be training: on this host, if the process exists."""
    if host != socket.gethostname():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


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
        self.db = sqlite3.connect(self.path, timeout=120, isolation_level=None)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.executescript(SCHEMA)
        self.claimed: set[str] = set()

    def close(self) -> None:
        self.release(list(self.claimed))
        self.db.close()

    def _select(self, query: str, keys: list[str]):
        for start in range(0, len(keys), 500):
            chunk = keys[start : start + 500]
            yield from self.db.execute(query.format(marks=",".join("?" * len(chunk))), chunk)

    def networks(self, keys: list[str]) -> dict[str, Network]:
        """The stored networks of those keys that have one."""
        return {key: _unpack(arrays, diverged_at, json.loads(origin)) for key, origin, diverged_at, arrays in
                self._select("SELECT key, origin, diverged_at, arrays FROM networks WHERE key IN ({marks})", keys)}

    def stored_networks(self, keys: list[str]) -> set[str]:
        """Which of the keys have a stored network (without reading it)."""
        return {key for (key,) in self._select("SELECT key FROM networks WHERE key IN ({marks})", keys)}

    def scores(self, keys: list[str]) -> dict[str, dict]:
        return {key: json.loads(scores) for key, scores in
                self._select("SELECT key, scores FROM scores WHERE key IN ({marks})", keys)}

    def add(self, networks: list[tuple[str, Network]], scores: list[tuple[str, str, dict]]) -> None:
        """Store finished networks and scores (score key, network key, scores), all or none; the networks'
        claims go with them."""
        with self.db:
            self.db.execute("BEGIN IMMEDIATE")
            self.db.executemany(
                "INSERT OR REPLACE INTO networks VALUES (?, ?, ?, ?, datetime('now'))",
                [(key, json.dumps(n.origin), int(n.diverged_at), _pack(n)) for key, n in networks])
            self.db.executemany("INSERT OR REPLACE INTO scores VALUES (?, ?, ?, datetime('now'))",
                                [(key, network, json.dumps(s)) for key, network, s in scores])
            self.db.executemany("DELETE FROM claims WHERE key = ?", [(key,) for key, _ in networks])
        self.claimed -= {key for key, _ in networks}

    def claim(self, keys: list[str]) -> tuple[list[str], list[str]]:
        """Claim the networks of `keys` that no one has stored or is training: (ours to train, being trained
        by another process). A claim of a process that no longer exists is taken over."""
        host, pid = socket.gethostname(), os.getpid()
        ours, theirs = [], []
        with self.db:
            self.db.execute("BEGIN IMMEDIATE")
            stored = self.stored_networks(keys)
            claims = {key: (h, p) for key, h, p in
                      self._select("SELECT key, host, pid FROM claims WHERE key IN ({marks})", keys)}
            for key in keys:
                if key in stored:
                    continue
                holder = claims.get(key)
                if holder is not None and holder != (host, pid) and _alive(*holder):
                    theirs.append(key)
                else:
                    ours.append(key)
            self.db.executemany("INSERT OR REPLACE INTO claims VALUES (?, ?, ?, datetime('now'))",
                                [(key, host, pid) for key in ours])
        self.claimed |= set(ours)
        return ours, theirs

    def release(self, keys: list[str]) -> None:
        """Give up this process's claims of `keys` (an interrupted or finished run)."""
        if not keys:
            return
        with self.db:
            self.db.executemany("DELETE FROM claims WHERE key = ? AND host = ? AND pid = ?",
                                [(key, socket.gethostname(), os.getpid()) for key in keys])
        self.claimed -= set(keys)


class FolderStore(_Closing):
    """The folder store: <folder>/networks/<key[:2]>/<key>.npz and <folder>/scores/<key[:2]>/<key>.json."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if self.path.exists() and not self.path.is_dir():
            raise StoreError(f"{path} is a file, not a folder: a folder store needs a folder")
        self.path.mkdir(parents=True, exist_ok=True)

    def _file(self, kind: str, key: str) -> Path:
        return self.path / kind / key[:2] / f"{key}.{'npz' if kind == 'networks' else 'json'}"

    def networks(self, keys: list[str]) -> dict[str, Network]:
        found = {}
        for key in keys:
            file = self._file("networks", key)
            if file.exists():
                with np.load(file) as data:
                    info = json.loads(bytes(data["info"]).decode())
                    found[key] = Network({n[2:]: data[n] for n in data.files if n.startswith("w/")}, data["losses"],
                                         info["diverged_at"], info["origin"])
        return found

    def stored_networks(self, keys: list[str]) -> set[str]:
        return {key for key in keys if self._file("networks", key).exists()}

    def scores(self, keys: list[str]) -> dict[str, dict]:
        return {key: json.loads(file.read_text())["scores"] for key in keys
                if (file := self._file("scores", key)).exists()}

    def _write(self, file: Path, write) -> None:
        file.parent.mkdir(parents=True, exist_ok=True)
        # a name of its own per writer (host and process), so concurrent writers never share a temporary
        tmp = file.with_name(f".{file.name}.{socket.gethostname()}.{os.getpid()}.tmp")
        with open(tmp, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, file)

    def add(self, networks: list[tuple[str, Network]], scores: list[tuple[str, str, dict]]) -> None:
        for key, n in networks:
            info = json.dumps({"diverged_at": int(n.diverged_at), "origin": n.origin}).encode()
            self._write(self._file("networks", key), lambda f, n=n, info=info: np.savez_compressed(
                f, info=np.frombuffer(info, dtype=np.uint8), losses=n.losses,
                **{f"w/{k}": v for k, v in n.weights.items()}))
        for key, network, s in scores:
            text = json.dumps({"network": network, "scores": s}).encode()
            self._write(self._file("scores", key), lambda f, text=text: f.write(text))

    def claim(self, keys: list[str]) -> tuple[list[str], list[str]]:
        """No claims across hosts: every network not stored is ours to train (a duplicate writes the same)."""
        stored = self.stored_networks(keys)
        return [key for key in keys if key not in stored], []

    def release(self, keys: list[str]) -> None:
        pass


def open_store(path: str | Path) -> Store | FolderStore:
    """A folder store for a path ending in '/' or naming a folder; the SQLite store otherwise."""
    text = str(path)
    return FolderStore(path) if text.endswith(("/", os.sep)) or Path(text).is_dir() else Store(path)
