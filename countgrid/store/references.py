"""Which store records the run folders and search storages under some folders refer to, for
`countgrid-store prune --keep-referenced`: a run's store_keys.json (written before it trains), a search's
trials (each trial's evaluation keeps the keys it used). A folder that may refer to records but does not
say which is refused: pruning beside it could remove what it needs."""

from __future__ import annotations

import json
from pathlib import Path

from countgrid.errors import InputError
from countgrid.store.records import REFERENCE_DIGITS

RUN_KEYS = "store_keys.json"


def _run_keys(file: Path) -> set[str]:
    try:
        recorded = json.loads(file.read_text())
        return {k[:REFERENCE_DIGITS] for kind in ("networks", "scores") for k in recorded[kind]}
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise InputError(f"{file} cannot be read as the store_keys.json python -m countgrid writes ({error}); "
                         "rerun that run (what it needs is found in the store) or move it out of the folder") from None


def _evaluations(study) -> list[dict]:
    """A search study's evaluations: each trial's, those kept as the study's own attributes (readings), and
    for a trial that has none (in flight, or stopped to be resumed) the records it said it would use."""
    trials = study.get_trials(deepcopy=False)
    found = [t.user_attrs["evaluation"] for t in trials if "evaluation" in t.user_attrs]
    found += [{"store_keys": t.user_attrs["planned_store_keys"]} for t in trials
              if "evaluation" not in t.user_attrs and "planned_store_keys" in t.user_attrs]
    return found + [v for v in study.user_attrs.values() if isinstance(v, dict) and "values" in v]


def _journal_keys(file: Path) -> set[str]:
    """The records a search's journal (countgrid.fit's Optuna JournalStorage) refers to."""
    import optuna

    try:
        storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(file)))
        names = optuna.study.get_all_study_names(storage)
        studies = [optuna.load_study(study_name=name, storage=storage) for name in names]
    except Exception as error:  # noqa: BLE001 - Optuna's errors for a journal it cannot read are of many kinds
        raise InputError(f"{file} cannot be read as an Optuna journal ({(str(error).splitlines() or [''])[0]}); "
                         "move it out of the folder or give other folders") from None
    referenced = set()
    for study in studies:
        for ev in _evaluations(study):
            if "store_keys" not in ev:
                raise InputError(f"{file}: the search {study.study_name!r} has trials evaluated before countgrid "
                                 "recorded which store records a trial uses, so what it needs cannot be told; "
                                 "prune with --where instead, or move the journal out of the folder")
            referenced.update(ev["store_keys"])
    return referenced


def referenced(folders: list[Path]) -> tuple[set[str], list[str]]:
    """The key prefixes (records.REFERENCE_DIGITS digits) every run folder and search journal under `folders`
    refers to, and what was read (for the command's line)."""
    keys, read = set(), {"runs": 0, "journals": 0}
    for folder in folders:
        if not folder.is_dir():
            raise InputError(f"--keep-referenced {folder}: no such folder; give the folders your runs and "
                             "searches write to (outputs/)")
        for results in sorted(folder.rglob("results.csv")):
            if not (results.parent / RUN_KEYS).exists():
                raise InputError(f"{results.parent} is a run folder without {RUN_KEYS} (made before countgrid "
                                 "recorded which store records a run uses): rerun it (its networks are found in "
                                 "the store, nothing trains) or move it out of the folder")
        for file in sorted(folder.rglob(RUN_KEYS)):
            keys |= _run_keys(file)
            read["runs"] += 1
        for file in sorted(folder.rglob("*.journal")):
            keys |= _journal_keys(file)
            read["journals"] += 1
    return keys, [f"{read['runs']} run folders", f"{read['journals']} search journals"]
