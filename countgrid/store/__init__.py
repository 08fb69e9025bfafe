"""The results store: every trained network and every score of one, kept as soon as it exists and found by
any later run (the keys are countgrid.runs.keys'), and `python -m countgrid.store` to list, verify and prune it
(countgrid.store.command; docs/store.md).

Two records, two keys:
- a *network*: its trained weights, its loss curve, whether and when it diverged, what trained it (cell,
  study, seed, repetition, sub-epochs, reading, host: for the report and `ls`, not for the key) and a
  content hash, checked whenever it is read: a damaged record is never used (store_on_damage);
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

import os
from pathlib import Path

from countgrid.store.folder import FolderStore
from countgrid.store.records import ON_DAMAGE, Network, StoreError, content_hash
from countgrid.store.sqlite import Store

__all__ = ["ON_DAMAGE", "FolderStore", "Network", "Store", "StoreError", "content_hash", "is_folder", "open_store"]


def is_folder(path: str | Path) -> bool:
    """Whether a store path names a folder store: it ends in '/' or is a folder."""
    text = str(path)
    return text.endswith(("/", os.sep)) or Path(text).is_dir()


def open_store(path: str | Path, on_damage: str = "retrain", readonly: bool = False,
               run: bool = True) -> Store | FolderStore:
    """A folder store for a path ending in '/' or naming a folder; the SQLite store otherwise. A damaged
    record read is trained again (on_damage="retrain") or stops the run ("fail"). Opened to write, it is a
    run's until closed (what it writes is kept from a prune beside it) unless `run` is False."""
    kind = FolderStore if is_folder(path) else Store
    return kind(path, on_damage=on_damage, readonly=readonly, run=run)
