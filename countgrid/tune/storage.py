"""Where a search keeps its trials, the tune's and the fit's alike: an Optuna storage URL (a database, which
the workers of several machines can share) as it is, or a journal file, by default under outputs/optuna/.
A journal file needs no database server: Optuna's JournalFileBackend appends to it under a lock of its own
(a symlink beside it), so the processes of one machine, or of a cluster on a shared file system, write it
at once. Opened here for both searches, so that a journal either wrote is the same kind of file (the
store's prune reads them all, countgrid.store.references); each search names its own key (tune.storage,
fit.storage) when the file will not do."""

from __future__ import annotations

from pathlib import Path

from countgrid.errors import InputError

FOLDER = Path("outputs") / "optuna"  # a search's journal file unless its storage is given


def location(given, name: str) -> str:
    """The storage given (an Optuna storage URL or a journal file), else the journal file <name>.journal
    under outputs/optuna/."""
    return str(given or FOLDER / f"{name}.journal")


def is_url(where: str) -> bool:
    """An Optuna storage URL (sqlite:///..., postgresql://...), not a journal file's path."""
    return "://" in where


def opened(where: str):
    """An Optuna storage URL as it is; a journal file path as its JournalStorage."""
    import optuna

    if is_url(where):
        return where
    return optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(where))


def journal_file(where: str, key: str) -> str:
    """A journal file as an absolute path (a dask worker's working folder is not this one), its folder made;
    an Optuna storage URL as it is. A folder in the file's place, or a folder that cannot be made, is named
    with the config key that gave it (`key`)."""
    if is_url(where):
        return where
    if Path(where).is_dir():
        raise InputError(f"{key} = {where!r} is a folder; give a journal file (e.g. {where}/search.journal) "
                         "or an Optuna storage URL")
    try:
        Path(where).parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        why = f"{error.filename} is a file" if isinstance(error, FileExistsError) else error.strerror
        raise InputError(f"{key} = {where!r}: its folder cannot be made ({why}); "
                         "choose a journal file in a folder that can be written") from None
    return str(Path(where).resolve())


def with_studies(where: str, names: list[str], key: str, direction: str):
    """The storage with a study of each name (made if new): a storage that cannot be opened or read (a
    journal file that is not one, a database that is not there) is named, before anything trains."""
    import optuna

    try:
        storage = opened(where)
        for name in names:
            optuna.create_study(study_name=name, storage=storage, direction=direction, load_if_exists=True)
    except Exception as error:  # noqa: BLE001 - the storage's library and its database driver raise their own
        why = f"{type(error).__name__}: {str(error).strip().splitlines()[0] if str(error).strip() else ''}"
        kind = ("an Optuna storage URL that cannot be opened" if is_url(where) else
                "a journal file that cannot be written" if isinstance(error, OSError) else "not an Optuna journal file")
        raise InputError(f"{key} {where}: {kind} ({why[:200]}); point {key} at another file or "
                         "URL, or move the file aside to start a new search") from None
    return storage
