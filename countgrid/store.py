"""The results store: every finished repetition, kept as soon as it finishes, reused by any later run.

SQLite (standard library): one transaction per finished population, so a crash never leaves a
half-written record; several processes (a multirun's jobs) can share one file; nothing to install.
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
    if dataclasses.is_dataclass(value):
        return {k: _plain(v) for k, v in dataclasses.asdict(value).items()}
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


class Store:
    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.db = sqlite3.connect(self.path, timeout=120)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.executescript(SCHEMA)

    def close(self) -> None:
        self.db.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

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
