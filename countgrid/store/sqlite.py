"""The SQLite store: one file, one transaction per finished population, claims between the jobs of a host."""

from __future__ import annotations

import json
import os
import secrets
import socket
import sqlite3
from collections.abc import Iterator
from pathlib import Path

from countgrid.store.records import (
    SCHEMA,
    Base,
    Network,
    alive,
    check_existing,
    content_hash,
    pack,
    problem,
    read_origin,
    read_scores,
    readonly_uri,
    unpack,
)


class Claims:
    """A network one job of this host is training, claimed in the store, so another job waits for it instead of
    training it again (a mixin of Store, whose `db`, `_select` and `stored_networks` it uses)."""

    db: sqlite3.Connection
    claimed: set[str]  # the keys this process holds a claim of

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
                if holder is not None and holder != (host, pid) and alive(*holder):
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


class Writers:
    """The runs that have the store open to write it, each a row of `claims` keyed "run:<host>:<pid>:<token>" (a claim
    of no network: claims are looked up by network key, so an earlier countgrid never meets one), so that a
    prune beside them keeps what they wrote and have not yet referenced (a search's trial in flight) and does
    not compact under them (a mixin of Store, whose `db` it uses)."""

    db: sqlite3.Connection
    PREFIX = "run:"

    def _opened_by_run(self) -> None:
        host, pid = socket.gethostname(), os.getpid()
        with self.db:
            self.db.execute("BEGIN IMMEDIATE")
            # a run of this host that ended without closing the store (killed) writes nothing any more
            dead = [key for key, h, p in self.db.execute("SELECT key, host, pid FROM claims WHERE key LIKE ?",
                                                          (f"{self.PREFIX}%",))
                    if h == host and not alive(h, p)]
            self.db.executemany("DELETE FROM claims WHERE key = ?", [(key,) for key in dead])
            # a token of its own: one process may open the store twice and close one
            self.writer = f"{self.PREFIX}{host}:{pid}:{secrets.token_hex(4)}"
            self.db.execute("INSERT INTO claims VALUES (?, ?, ?, datetime('now'))", (self.writer, host, pid))

    def _closed_by_run(self) -> None:
        with self.db:
            self.db.execute("DELETE FROM claims WHERE key = ?", (self.writer,))

    def writers(self) -> list[tuple[str, int, str]]:
        """The runs that have the store open to write it and may still be going: (host, pid, since when, on the
        store's clock), the earliest first."""
        rows = self.db.execute("SELECT host, pid, created FROM claims WHERE key LIKE ? ORDER BY created",
                               (f"{self.PREFIX}%",))
        return [(h, p, since) for h, p, since in rows if alive(h, p)]


class SqliteMaintenance:
    """What `countgrid-store` (ls, verify, prune) asks of the SQLite store beyond what a run does: every record
    listed or read back, records removed, the space given back (a mixin of Store, whose `db`, `_select` and
    `_rows` it uses)."""

    db: sqlite3.Connection

    def network_entries(self) -> Iterator[tuple[str, dict, int, str]]:
        """Every network record without reading its arrays: (key, origin, bytes, created)."""
        for key, origin, size, created in self.db.execute(
                "SELECT key, origin, length(arrays) + length(origin), created FROM networks"):
            yield key, read_origin(origin) or {}, int(size or 0), created  # {}: its fields shown as unknown

    def score_entries(self) -> Iterator[tuple[str, str, int, str]]:
        """Every score record: (key, network key, bytes, created)."""
        for key, network, size, created in self.db.execute("SELECT key, network, length(scores), created FROM scores"):
            yield key, network, int(size or 0), created

    def checked(self) -> Iterator[tuple[str, dict, str | None, bool]]:
        """Every network record read back: (key, origin, what is wrong or None, whether it had a hash)."""
        for key, text, diverged_at, arrays, sha256 in self._rows(None):
            if (origin := read_origin(text)) is None:
                yield key, {}, "its origin is not a JSON object", sha256 is not None
                continue
            _, why, _ = problem(lambda: (unpack(arrays, diverged_at, origin), sha256))  # noqa: B023 - called here
            yield key, origin, why, sha256 is not None

    def checked_scores(self) -> Iterator[tuple[str, str | None]]:
        """Every score record read back: (key, what is wrong or None)."""
        for key, text in self.db.execute("SELECT key, scores FROM scores"):
            yield key, read_scores(text)[1]

    def now(self) -> str:
        """The store's clock, as `created` has it."""
        return self.db.execute("SELECT datetime('now')").fetchone()[0]

    def remove(self, networks: list[str], scores: list[str], before: str) -> tuple[list[str], list[str]]:
        """Remove these records, in one transaction, but any written at or after `before` (a run writing
        beside the prune wrote it: kept). Returns the keys removed."""
        with self.db:
            self.db.execute("BEGIN IMMEDIATE")
            gone_n = [k for (k,) in self._select("SELECT key FROM networks WHERE key IN ({marks})", networks)
                      if self._older(k, "networks", before)]
            gone_s = [k for (k,) in self._select("SELECT key FROM scores WHERE key IN ({marks})", scores)
                      if self._older(k, "scores", before)]
            self.db.executemany("DELETE FROM networks WHERE key = ?", [(k,) for k in gone_n])
            self.db.executemany("DELETE FROM hashes WHERE key = ?", [(k,) for k in gone_n])
            self.db.executemany("DELETE FROM scores WHERE key = ?", [(k,) for k in gone_s])
        return gone_n, gone_s

    def _older(self, key: str, table: str, before: str) -> bool:
        (created,) = self.db.execute(f"SELECT created FROM {table} WHERE key = ?", (key,)).fetchone()
        return created < before

    def compact(self) -> bool:
        """Give the space of removed records back to the file system (SQLite's VACUUM), unless a run has
        the store open (Writers) or holds claims: VACUUM holds the write lock for the whole rewrite, which on a large
        store can outlast the run's wait for it (120 s). Returns whether it compacted."""
        if any(alive(host, pid) for host, pid in self.db.execute("SELECT host, pid FROM claims")):
            return False
        self.db.execute("VACUUM")
        self.db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        return True


class Store(Claims, Writers, SqliteMaintenance, Base):
    """The SQLite store. `readonly` (countgrid-store ls and verify) reads without creating or changing
    anything, beside any writer; a store opened to write is a run's (Writers) unless `run` is False
    (countgrid-store prune)."""

    def __init__(self, path: str | Path, on_damage: str = "retrain", readonly: bool = False, run: bool = True):
        super().__init__(on_damage)
        self.path = Path(path)
        check_existing(self.path)
        self.claimed: set[str] = set()
        self.writer: str | None = None
        if readonly:
            self.db = sqlite3.connect(readonly_uri(self.path), uri=True, timeout=120, isolation_level=None)
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.db = sqlite3.connect(self.path, timeout=120, isolation_level=None)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.executescript(SCHEMA)
        if run:
            self._opened_by_run()

    def close(self) -> None:
        self.release(list(self.claimed))
        if self.writer is not None:
            self._closed_by_run()
            self.writer = None
        self.db.close()

    def _select(self, query: str, keys: list[str]):
        for start in range(0, len(keys), 500):
            chunk = keys[start : start + 500]
            yield from self.db.execute(query.format(marks=",".join("?" * len(chunk))), chunk)

    def _hashed(self) -> bool:
        """Whether the store has its hashes table (a store no countgrid with hashes has written to has not)."""
        return bool(self.db.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'hashes'").fetchall())

    def _rows(self, keys: list[str] | None):
        """(key, origin, diverged_at, arrays, sha256) of the networks of `keys`, or of every network."""
        hashed = "h.sha256" if self._hashed() else "NULL"
        join = "LEFT JOIN hashes h ON h.key = n.key" if hashed != "NULL" else ""
        query = f"SELECT n.key, n.origin, n.diverged_at, n.arrays, {hashed} FROM networks n {join}"
        if keys is None:
            return self.db.execute(query)
        return self._select(query + " WHERE n.key IN ({marks})", keys)

    def networks(self, keys: list[str]) -> dict[str, Network]:
        """The stored networks of those keys that have one, each checked (a damaged one is not given)."""
        found = {}
        for key, text, diverged_at, arrays, sha256 in self._rows(keys):
            origin = read_origin(text)
            if origin is None:
                self.found_damaged(key, {}, "its origin is not a JSON object")
                continue
            network, why, _ = problem(lambda: (unpack(arrays, diverged_at, origin), sha256))  # noqa: B023 - called here
            if why is None:
                found[key] = network
            else:
                self.found_damaged(key, origin, why)
        return found

    def stored_networks(self, keys: list[str]) -> set[str]:
        """Which of the keys have a stored network (without reading it; one found damaged has none)."""
        return {key for (key,) in self._select("SELECT key FROM networks WHERE key IN ({marks})", keys)
                if key not in self.damaged}

    def scores(self, keys: list[str]) -> dict[str, dict]:
        """The stored scores of those keys that have one (a damaged one is not given: it is scored again)."""
        found = {}
        for key, text in self._select("SELECT key, scores FROM scores WHERE key IN ({marks})", keys):
            scores, why = read_scores(text)
            if why is None:
                found[key] = scores
            else:
                self.found_damaged(key, {}, why, "score")
        return found

    def add(self, networks: list[tuple[str, Network]], scores: list[tuple[str, str, dict]]) -> None:
        """Store finished networks and scores (score key, network key, scores), all or none; the networks'
        claims go with them."""
        with self.db:
            self.db.execute("BEGIN IMMEDIATE")
            self.db.executemany(
                "INSERT OR REPLACE INTO networks (key, origin, diverged_at, arrays, created) "
                "VALUES (?, ?, ?, ?, datetime('now'))",
                [(key, json.dumps(n.origin), int(n.diverged_at), pack(n)) for key, n in networks])
            self.db.executemany("INSERT OR REPLACE INTO hashes (key, sha256) VALUES (?, ?)",
                                [(key, content_hash(n)) for key, n in networks])
            self.db.executemany("INSERT OR REPLACE INTO scores (key, network, scores, created) "
                                "VALUES (?, ?, ?, datetime('now'))",
                                [(key, network, json.dumps(s)) for key, network, s in scores])
            self.db.executemany("DELETE FROM claims WHERE key = ?", [(key,) for key, _ in networks])
        self.claimed -= {key for key, _ in networks}
        for key, _ in networks:
            self.damaged.pop(key, None)
