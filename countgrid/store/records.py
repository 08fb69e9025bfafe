"""What both kinds of store share: a network record (its arrays packed, its content hash), the checks that
a path holds a store, and what a store does with a record that is damaged."""

from __future__ import annotations

import hashlib
import io
import json
import logging
import os
import socket
import sqlite3
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from countgrid.errors import StoreDamaged

log = logging.getLogger("countgrid.store")

SCHEMA = """
CREATE TABLE IF NOT EXISTS networks (
    key TEXT PRIMARY KEY, origin TEXT, diverged_at INTEGER, arrays BLOB, created TEXT
);
CREATE TABLE IF NOT EXISTS scores (key TEXT PRIMARY KEY, network TEXT, scores TEXT, created TEXT);
CREATE TABLE IF NOT EXISTS claims (key TEXT PRIMARY KEY, host TEXT, pid INTEGER, created TEXT);
CREATE TABLE IF NOT EXISTS hashes (key TEXT PRIMARY KEY, sha256 TEXT);
"""
LAYOUTS = {
    "networks": ["key", "origin", "diverged_at", "arrays", "created"],
    "scores": ["key", "network", "scores", "created"],
    "claims": ["key", "host", "pid", "created"],
    # a network's content hash, in a table of its own: a store written before hashes existed has none. An
    # earlier countgrid refuses a store that has this table (check_existing: a table it does not know);
    # only a process that opened the store before the table was made goes on writing its networks as it
    # always did, without a hash: verify checks a new one by loading it ("written before hashes"), and one
    # it replaced keeps the old record's hash, so verify (and a run) finds it damaged and it is trained again
    "hashes": ["key", "sha256"],
}
# The hex digits of a key that a reference to a record keeps (store_keys.json, a search's trials): 64 bits,
# so two records share a reference about never, and if they did `countgrid-store prune` would keep both.
REFERENCE_DIGITS = 16

# A store written by an earlier format holds this table; its records are of other keys and never found.
FORMER_TABLES = {"repetitions"}
# What a run does with a damaged network record (store_on_damage): train it again, or stop.
ON_DAMAGE = ("retrain", "fail")


@dataclass
class Network:
    """One trained network as stored."""

    weights: dict[str, np.ndarray]
    losses: np.ndarray  # [sub-epochs, 2] float32: the number and gesture parts of the loss per sub-epoch
    diverged_at: int  # the first sub-epoch with a non-finite loss, -1 if none
    # what trained it, for the report and `countgrid-store ls` (not for the key): cell, study, host, seed,
    # repetition, sub_epochs, and the reading or a search trial's moved keys; a record written before
    # some of these existed lacks them
    origin: dict


def content_hash(network: Network) -> str:
    """The SHA-256 of what a network record holds (its arrays, their names, shapes and types, and its
    divergence), kept with it when written and checked whenever it is read."""
    digest = hashlib.sha256(str(int(network.diverged_at)).encode())
    arrays = {"losses": network.losses, **{f"w/{k}": v for k, v in network.weights.items()}}
    for name in sorted(arrays):
        array = np.ascontiguousarray(arrays[name])
        digest.update(f"{name}|{array.dtype.str}|{array.shape}|".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


def pack(network: Network) -> bytes:
    buffer = io.BytesIO()
    np.savez_compressed(buffer, losses=network.losses, **{f"w/{k}": v for k, v in network.weights.items()})
    return buffer.getvalue()


def unpack(blob, diverged_at: int, origin: dict) -> Network:
    with np.load(io.BytesIO(blob) if isinstance(blob, bytes) else blob) as data:
        weights = {name[2:]: data[name] for name in data.files if name.startswith("w/")}
        return Network(weights, data["losses"], int(diverged_at), origin)


def problem(read) -> tuple[Network | None, str | None, bool]:
    """A record read back and checked: `read()` gives its Network and the hash stored with it (None: a
    record older than hashes, for which loading it whole is the check). Returns (the network or None, what
    is wrong or None, whether it had a hash)."""
    try:
        network, sha256 = read()
    except Exception as error:  # noqa: BLE001 - whatever a damaged zip, array or JSON raises, the record is unusable
        return None, f"does not load ({type(error).__name__}: {(str(error).splitlines() or [''])[0]})", False
    if sha256 is not None and content_hash(network) != sha256:
        return None, "its content does not match the hash written with it", True
    return network, None, sha256 is not None


def read_origin(text) -> dict | None:
    """A network record's origin, or None if it is not a JSON object (the record is then damaged)."""
    try:
        origin = json.loads(text)
    except (TypeError, ValueError):
        return None
    return origin if isinstance(origin, dict) else None


def read_scores(text) -> tuple[dict | None, str | None]:
    """A score record's scores, or what is wrong with it."""
    try:
        scores = json.loads(text)
        if isinstance(scores, dict):
            return scores, None
        return None, "it is not a JSON object"
    except (TypeError, ValueError) as error:
        return None, f"does not load ({type(error).__name__}: {error})"


def described(key: str, origin: dict) -> str:
    """A record as a line names it: its key and what trained it."""
    what = ", ".join(f"{k} {origin[k]}" for k in ("cell", "study", "repetition", "seed")
                     if origin.get(k) not in (None, ""))
    return f"network {key}" + (f" ({what})" if what else "")


class StoreError(ValueError):
    """A store path that holds something other than a countgrid results store; never written to."""


def readonly_uri(path: Path) -> str:
    """SQLite's URI opening `path` read-only; percent-encoded, so a ?, # or % in the path is part of it."""
    return Path(path).resolve().as_uri() + "?mode=ro"


def check_existing(path: Path) -> None:
    """Refuse, without writing to it, a file that is not a countgrid SQLite store."""
    if not path.exists() or path.stat().st_size == 0:
        return
    with open(path, "rb") as f:
        if f.read(16) != b"SQLite format 3\x00":
            raise StoreError(f"{path} is not a countgrid results store (not an SQLite file); point store= at a "
                             "new file, or at a folder (a path ending in '/') for a folder store")
    db = sqlite3.connect(readonly_uri(path), uri=True, timeout=120)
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


def alive(host: str, pid: int) -> bool:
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


class Base:
    """What both stores do when a record they read is damaged (store_on_damage): `retrain` says so in one
    line and counts the record as absent, so the run trains that network again and its new record
    replaces the damaged one; `fail` stops the run (errors.StoreDamaged: one line, exit 1)."""

    path: Path

    def __init__(self, on_damage: str = "retrain"):
        if on_damage not in ON_DAMAGE:
            raise StoreError(f"store_on_damage={on_damage!r}: one of {', '.join(ON_DAMAGE)}")
        self.on_damage = on_damage
        self.damaged: dict[str, str] = {}  # network key -> what is wrong with its record, as found by this process

    def found_damaged(self, key: str, origin: dict, why: str, kind: str = "network") -> None:
        """A damaged record of `kind` (network, score) that a run read."""
        name = described(key, origin) if kind == "network" else f"score {key}"
        if self.on_damage == "fail":
            raise StoreDamaged(f"{name} in the store {self.path} is damaged: {why}; store_on_damage=fail stops here "
                               f"(store_on_damage=retrain makes it again; `countgrid-store verify {self.path}` lists "
                               "every damaged record)")
        if key not in self.damaged:
            log.warning("%s in the store %s is damaged (%s): %s it again", name, self.path, why,
                        "training" if kind == "network" else "scoring")
        self.damaged[key] = why

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


UNKNOWN = "unknown"


def spans(numbers: list[str] | list[int]) -> str:
    """Repetitions as ranges: 0-14, or 0-4, 7 (unknown ones as such); a repetition listed twice (its
    networks under both paddings, grouped as one cell) is in its range once."""
    known = sorted({int(n) for n in numbers if str(n).isdigit()})
    parts, start = [], None
    for i, n in enumerate(known):
        start = n if start is None else start
        if i + 1 == len(known) or known[i + 1] != n + 1:
            parts.append(f"{start}" if start == n else f"{start}-{n}")
            start = None
    return ", ".join(parts + ([UNKNOWN] if any(not str(n).isdigit() for n in numbers) else []))
