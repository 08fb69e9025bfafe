"""Files written whole or not at all: through a temporary file beside the final name and a rename, so that
a stop, a crash or a full disk never leaves a half-written result (and a failed write names its file)."""

from __future__ import annotations

import errno
import os
import secrets
from pathlib import Path


def folder_problem(folder: Path) -> str | None:
    """Why a folder could not be made and written, in a few words naming the part at fault (a file in its
    way, a name too long for the file system, a place that cannot be written); None if it could."""
    folder = Path(folder)
    existing = folder
    while not os.path.exists(existing) and existing != existing.parent:  # False, not an error, on a long name
        existing = existing.parent
    if not os.path.isdir(existing):
        return f"{existing} is a file, not a folder"
    try:
        longest = os.pathconf(existing, "PC_NAME_MAX")
    except (OSError, ValueError):
        longest = 255
    if too_long := [part for part in folder.parts if len(os.fsencode(part)) > longest]:
        return f"the name {too_long[0][:40]}... is longer than the file system allows ({longest} bytes)"
    if not os.access(existing, os.W_OK):
        return f"{existing} cannot be written (read-only, or not yours)"
    return None


def write_problem(error: OSError) -> str:
    """A failed write as the one line's cause: which file, and what to do."""
    where = error.filename or "a file"
    if error.errno in (errno.ENOSPC, getattr(errno, "EDQUOT", errno.ENOSPC)):
        return f"{where}: the disk is full ({error.strerror}); free the space or choose another place"
    if error.errno in (errno.EEXIST, errno.ENOTDIR, errno.EISDIR):
        return f"{where}: a file is where a folder should be, or a folder where a file should be " \
               f"({error.strerror}); choose another place"
    if error.errno == errno.ENAMETOOLONG:
        return f"{where}: a name longer than the file system allows; choose a shorter place"
    if error.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return f"{where}: cannot be written ({error.strerror}); choose another place"
    return f"{where}: {error.strerror or error}; free the space or choose another place"


def write_atomic(path: Path, write) -> None:
    """Write through a temporary file and rename, so a crash never leaves a half-written file."""
    # a name of its own per call (process and a random part), so that two processes writing the same file
    # (the shared robot-table cache) never write into one temporary; made by `write`, not here, so that the
    # file gets the usual permissions (mkstemp's would be 0600)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    try:
        write(tmp)
        tmp.replace(path)
    except BaseException as error:
        try:
            tmp.unlink(missing_ok=True)  # e.g. the disk filled up: no partial file is left either
        except OSError:  # it could not be made either (its folder is a file, its name too long)
            pass
        if isinstance(error, OSError) and error.filename is None:  # a failed write() names no file: say which
            raise OSError(error.errno, error.strerror, str(path)) from None
        raise


def save_arrays(path: Path, arrays: dict) -> None:
    """A compressed .npz of named arrays, written whole or not at all."""
    import numpy as np

    def save(tmp):
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)

    write_atomic(path, save)
