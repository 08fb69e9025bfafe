"""The folder store: one file per record, renamed into place, for jobs on many hosts sharing one folder."""

from __future__ import annotations

import glob
import json
import os
import socket
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from countgrid.store.records import Base, Network, StoreError, alive, content_hash, problem, read_scores


def _read(file: Path) -> tuple[Network, str | None]:
    """A network file's record and its stored hash (None: written before hashes existed)."""
    with np.load(file) as data:
        info = json.loads(bytes(data["info"]).decode())
        network = Network({n[2:]: data[n] for n in data.files if n.startswith("w/")}, data["losses"],
                          info["diverged_at"], info["origin"])
    return network, info.get("sha256")


def _info(file: Path) -> dict | None:
    """A network file's info (origin, divergence, hash), reading not its arrays; None if it cannot be read."""
    try:
        with np.load(file) as data:
            info = json.loads(bytes(data["info"]).decode())
        return info if isinstance(info, dict) else None
    except Exception:  # noqa: BLE001 - a damaged file: `verify` says what is wrong with it
        return None


def _origin(file: Path) -> dict:
    """A network file's origin; {} if that cannot be read."""
    origin = (_info(file) or {}).get("origin")
    return origin if isinstance(origin, dict) else {}


def _scores(file: Path) -> tuple[dict | None, str | None]:
    """A score file's scores, or what is wrong with it."""
    try:
        record, why = read_scores(file.read_bytes())
    except OSError as error:
        return None, f"cannot be read ({error.strerror})"
    if why is None and not isinstance(record.get("scores"), dict):
        why = "it holds no scores"
    return (record["scores"], None) if why is None else (None, why)


class FolderMaintenance:
    """What `countgrid-store` (ls, verify, prune) asks of the folder store beyond what a run does: every record
    listed or read back, records removed (a mixin of FolderStore, whose `_file` it uses)."""

    path: Path

    def _files(self, kind: str) -> Iterator[Path]:
        folder = self.path / kind
        return (f for f in sorted(folder.glob("*/*")) if not f.name.startswith(".")) if folder.is_dir() else iter(())

    def network_entries(self) -> Iterator[tuple[str, dict, int, float]]:
        """Every network record, reading only its info: (key, origin, bytes, written at)."""
        for file in self._files("networks"):
            stat = file.stat()
            yield file.stem, _origin(file), stat.st_size, stat.st_mtime

    def score_entries(self) -> Iterator[tuple[str, str, int, float]]:
        for file in self._files("scores"):
            stat = file.stat()
            try:
                network = json.loads(file.read_text()).get("network", "")
            except (OSError, ValueError, AttributeError):
                network = ""
            yield file.stem, network, stat.st_size, stat.st_mtime

    def checked(self) -> Iterator[tuple[str, dict, str | None, bool]]:
        """Every network record read back: (key, origin, what is wrong or None, whether it had a hash)."""
        for file in self._files("networks"):
            _, why, _ = problem(lambda file=file: _read(file))
            # whether it had a hash, from its info (problem() says no for any record that does not load);
            # one whose info cannot be read either is not counted as written before hashes
            info = _info(file)
            yield file.stem, _origin(file), why, info is None or info.get("sha256") is not None

    def checked_scores(self) -> Iterator[tuple[str, str | None]]:
        for file in self._files("scores"):
            yield file.stem, _scores(file)[1]

    def now(self) -> float:
        """The store's clock, as its files' times have it: the file system's (an NFS server's, which this
        host's clock may be ahead of or behind), read off a file written now."""
        probe = self.path / f".now.{socket.gethostname()}.{os.getpid()}.tmp"
        probe.write_bytes(b"")
        try:
            return probe.stat().st_mtime
        finally:
            probe.unlink(missing_ok=True)

    def remove(self, networks: list[str], scores: list[str], before: float) -> tuple[list[str], list[str]]:
        """Remove these records' files (each removal atomic) but any written at or after `before`."""
        gone = {"networks": [], "scores": []}
        for kind, keys in (("networks", networks), ("scores", scores)):
            for key in keys:
                file = self._file(kind, key)
                try:
                    if file.stat().st_mtime < before:
                        file.unlink()
                        gone[kind].append(key)
                except FileNotFoundError:  # another prune, or never there
                    pass
        return gone["networks"], gone["scores"]

    def compact(self) -> bool:
        """Removed files free their space at once. The shard folders stay, even empty: removing one would
        race a writer's mkdir and open of a file in it."""
        return True


class FolderWriters:
    """The runs that have the folder store open to write it, each a file <folder>/runs/<host>.<pid>.<token>.json
    written when it opened the store (the file's time says since when, on the store's clock), so that a prune
    beside them keeps what they wrote and have not yet referenced (a search's trial in flight; a mixin of
    FolderStore, whose `path` and `_write` it uses)."""

    path: Path
    writer: Path | None

    def _opened_by_run(self) -> None:
        import secrets

        folder, host = self.path / "runs", socket.gethostname()
        folder.mkdir(exist_ok=True)
        for file in folder.glob(f"{glob.escape(host)}.*.json"):  # a run of this host killed before it closed
            if (found := _writer(file)) is not None and found[0] == host and not alive(*found[:2]):
                file.unlink(missing_ok=True)
        self.writer = folder / f"{host}.{os.getpid()}.{secrets.token_hex(4)}.json"
        self._write(self.writer, lambda f: f.write(json.dumps({"host": host, "pid": os.getpid()}).encode()))

    def _closed_by_run(self) -> None:
        self.writer.unlink(missing_ok=True)

    def writers(self) -> list[tuple[str, int, float]]:
        """The runs that have the store open to write it and may still be going: (host, pid, since when, on
        the store's clock), the earliest first."""
        found = [_writer(f) for f in (self.path / "runs").glob("*.json")] if (self.path / "runs").is_dir() else []
        return sorted((w for w in found if w is not None and alive(*w[:2])), key=lambda w: w[2])


def _writer(file: Path) -> tuple[str, int, float] | None:
    """A run's file in <folder>/runs: (host, pid, since), or None if it cannot be read (removed)."""
    try:
        info = json.loads(file.read_text())
        return str(info["host"]), int(info["pid"]), file.stat().st_mtime
    except (OSError, ValueError, KeyError, TypeError):
        return None


class FolderStore(FolderWriters, FolderMaintenance, Base):
    """The folder store: <folder>/networks/<key[:2]>/<key>.npz and <folder>/scores/<key[:2]>/<key>.json; a
    store opened to write is a run's (FolderWriters) unless `run` is False (countgrid-store prune)."""

    def __init__(self, path: str | Path, on_damage: str = "retrain", readonly: bool = False, run: bool = True):
        super().__init__(on_damage)
        self.path, self.writer = Path(path), None
        if self.path.exists() and not self.path.is_dir():
            raise StoreError(f"{path} is a file, not a folder: a folder store needs a folder")
        if not readonly:
            self.path.mkdir(parents=True, exist_ok=True)
            if run:
                self._opened_by_run()

    def close(self) -> None:
        if self.writer is not None:
            self._closed_by_run()
            self.writer = None

    def _file(self, kind: str, key: str) -> Path:
        return self.path / kind / key[:2] / f"{key}.{'npz' if kind == 'networks' else 'json'}"

    def networks(self, keys: list[str]) -> dict[str, Network]:
        """The stored networks of those keys that have one, each checked (a damaged one is not given)."""
        found = {}
        for key in keys:
            file = self._file("networks", key)
            if not file.exists():
                continue
            network, why, _ = problem(lambda file=file: _read(file))
            if why is None:
                found[key] = network
            else:
                self.found_damaged(key, _origin(file), why)
        return found

    def stored_networks(self, keys: list[str]) -> set[str]:
        return {key for key in keys if self._file("networks", key).exists() and key not in self.damaged}

    def scores(self, keys: list[str]) -> dict[str, dict]:
        """The stored scores of those keys that have one (a damaged one is not given: it is scored again)."""
        found = {}
        for key in keys:
            if (file := self._file("scores", key)).exists():
                scores, why = _scores(file)
                if why is None:
                    found[key] = scores
                else:
                    self.found_damaged(key, {}, why, "score")
        return found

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
            info = json.dumps({"diverged_at": int(n.diverged_at), "origin": n.origin,
                               "sha256": content_hash(n)}).encode()
            self._write(self._file("networks", key), lambda f, n=n, info=info: np.savez_compressed(
                f, info=np.frombuffer(info, dtype=np.uint8), losses=n.losses,
                **{f"w/{k}": v for k, v in n.weights.items()}))
            self.damaged.pop(key, None)
        for key, network, s in scores:
            text = json.dumps({"network": network, "scores": s}).encode()
            self._write(self._file("scores", key), lambda f, text=text: f.write(text))

    def claim(self, keys: list[str]) -> tuple[list[str], list[str]]:
        """No claims across hosts: every network not stored is ours to train (a duplicate writes the same)."""
        stored = self.stored_networks(keys)
        return [key for key in keys if key not in stored], []

    def release(self, keys: list[str]) -> None:
        pass
