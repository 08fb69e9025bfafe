"""A run's ledger of its networks: for each repetition of a phase, which network and score record it is
(countgrid.runs.keys), whether the store had it, whether this job claimed it, took it from another job or
trained it, what is written back, and the tally of it all.

A ledger, because that is what it keeps: an entry per network with where it came from, the counts for the
log, run.json and the report (Tally), and the store as the book it is copied into, an entry at a time. It
decides nothing about training: the runner (countgrid.runs.runner) asks it what is missing, trains that,
and hands it what finished. Claims are given back with the networks they were for (Store.add) or when the
store is closed, never here.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass

from countgrid.runs import keys
from countgrid.runs.grid import Settings
from countgrid.runs.planning import Population
from countgrid.store import FolderStore, Network, Store

# The runner's logger: these lines were the runner's, and a run's log names where they come from.
log = logging.getLogger("countgrid.runs.runner")
# How often a job waiting for networks that another job is training looks for them (seconds).
POLL_SECONDS = 2.0


@dataclass
class Tally:
    """How a run came by its networks, for the log, run.json and the report."""

    trained: int = 0  # networks trained by this run
    reused: int = 0  # networks found in the store (scored again or not)
    rescored: int = 0  # of those, scored again (a scoring setting the store had not seen)
    shared: int = 0  # repetitions that share a network with another cell of this run

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def origin_text(origin: dict) -> str:
    study = f", study {origin['study']}" if origin.get("study") else ""
    return f"{origin.get('cell', '?')}{study} of the store"


class Ledger:
    """One phase's networks (the stages', or the cells'): `nkey` names each repetition's network, `skey` each
    network's score under this run's scoring settings; `networks` and `scores` are what the phase has of
    them, `trained` what it trained itself, `first` the cell of this run that trains each."""

    def __init__(self, settings: Settings, units: list[Population], store: Store | FolderStore | None,
                 tally: Tally, label: str):
        self.store, self.tally, self.label = store, tally, label
        self.nkey = {(u.cell.name, k): keys.network_key(u.job, k) for u in units for k in u.job.repetitions}
        self.skey = {nk: keys.score_key(nk, settings.test_sets, settings.rules) for nk in self.nkey.values()}
        self.networks: dict[str, Network] = {}
        self.scores: dict[str, dict] = {}
        self.trained: set[str] = set()
        self.first: dict[str, str] = {}  # network key -> the cell of this run that trains it
        for (cell, _), nk in self.nkey.items():
            self.first.setdefault(nk, cell)

    def look(self) -> list[str]:
        """Find what the store has of the phase's networks and their scores; the networks it lacks, each once."""
        unique = list(dict.fromkeys(self.nkey.values()))
        self.tally.shared += len(self.nkey) - len(unique)
        if self.store is not None:
            self.networks = self.store.networks(unique)
            self.scores = self.store.scores([self.skey[nk] for nk in unique])
            self.tally.reused += len(self.networks)
        missing = [nk for nk in unique if nk not in self.networks]
        if self.store is not None:
            log.info("%s: %d networks in %s, %d to train", self.label, len(self.networks), self.store.path,
                     len(missing))
        return missing

    def claim(self, missing: list[str]) -> tuple[list[str], list[str]]:
        """Claim the missing networks: (ours to train, another job's being trained); those another job
        stored after this one looked are taken. Without a store every one is ours."""
        ours, theirs = self.store.claim(missing) if self.store is not None else (missing, [])
        if stored := [nk for nk in missing if nk not in ours and nk not in theirs]:
            self._take(stored)  # another job stored them after this one looked
        return ours, theirs

    def record(self, cell: str, finished: list) -> None:
        """Store a finished population's networks and scores (in this process: the client owns the store)."""
        networks, scores = [], []
        for k, network, columns in finished:
            nk = self.nkey[(cell, k)]
            networks.append((nk, network))
            scores.append((self.skey[nk], nk, columns))
            self.networks[nk], self.scores[self.skey[nk]] = network, columns
            self.trained.add(nk)
        if self.store is not None:
            self.store.add(networks, scores)
        self.tally.trained += len(finished)
        log.info("%s: repetitions %s trained", cell, [k for k, _, _ in finished])

    def rescored(self, records: list[tuple[str, str, dict]]) -> None:
        """Keep the scores (score key, network key, scores) of stored networks scored again."""
        for key, _, c in records:
            self.scores[key] = c
        if self.store is not None:
            self.store.add([], records)
        self.tally.rescored += len(records)

    def origin(self, cell: str, nk: str) -> str:
        """Where a cell's network came from, for RepetitionResult.origin."""
        if nk not in self.trained:
            return origin_text(self.networks[nk].origin)
        if self.first[nk] == cell:
            return "trained"
        return f"{self.first[nk]} of this run"

    def _take(self, keys: list[str]) -> list[str]:
        """Take what the store has of `keys`, another job's networks with their scores; the keys it has not."""
        found = self.store.networks(keys)
        self.networks.update(found)
        self.scores.update(self.store.scores([self.skey[nk] for nk in found]))
        self.tally.reused += len(found)
        return [nk for nk in keys if nk not in found]

    def wait(self, theirs: list[str]) -> None:
        """Wait until another job has stored the networks it claimed (or has stopped: then they are claimed
        again by the loop in the runner's `_Run.start`)."""
        log.info("%s: waiting for %d networks that another job is training", self.label, len(theirs))
        while True:
            theirs = self._take(theirs)
            if not theirs:
                return
            if self.store.claim(theirs)[0]:  # its job stopped before storing them: `_Run.start` trains them
                return
            time.sleep(POLL_SECONDS)
