"""`python -m countgrid.store` (`countgrid-store`): look into a results store, check it, tidy it (docs/store.md).

  ls STORE [--json]      what it holds, grouped by what trained it (study, cell, reading or a search
                         trial's moved keys, seed, sub-epochs): networks, repetitions, scores, sizes
  verify STORE           every record read back and checked against the hash written with it (a record
                         older than hashes by loading it); the damaged ones listed, exit 1 if any
  prune STORE --where KEY=VALUE ...       remove the networks trained so (and their scores)
  prune STORE --keep-referenced DIR ...   remove every record no run folder or search journal under DIRs uses
                         a dry run unless --yes: what would go and the space it frees

STORE is an SQLite file or a folder store, as `store=` names it. ls and verify only read, beside any run;
prune removes each record whole, in one transaction (SQLite), never one a run wrote after the prune began
or that a run still writing the store wrote since it opened it, and never a claim, so a run writing the
store beside it (a search in flight included) goes on unharmed.
"""

from __future__ import annotations

import json
import sqlite3
import sys
import time
from argparse import RawDescriptionHelpFormatter
from collections import defaultdict
from pathlib import Path

from countgrid.errors import FAULT, InputError, Parser, guarded
from countgrid.store import FolderStore, Store, StoreError, is_folder, open_store
from countgrid.store.records import REFERENCE_DIGITS, UNKNOWN, spans

# What a network record says trained it, as `ls` groups and `prune --where` selects (repetition and host
# select too); a record written before a field existed has it "unknown".
GROUPS = ("study", "cell", "reading", "seed", "sub_epochs")
WHERE = (*GROUPS, "repetition", "host")
NONE = "-"  # a field a record has, empty: the study of a run of one condition


def field(origin: dict, name: str) -> str:
    """A network's value of a GROUPS or WHERE field: `reading` is the run's reading, or a search trial's moved keys."""
    if name == "reading" and "reading" not in origin and "moved" in origin:
        return f"search: {origin['moved']}"
    value = origin.get(name)
    return UNKNOWN if value is None else str(value) or NONE


def opened(path: Path, readonly: bool) -> Store | FolderStore:
    """The store at `path`, or InputError saying why it is not one (nothing is created or changed)."""
    if not path.exists():
        raise InputError(f"{path}: no such store; give the file or folder `store=` names "
                         "(default outputs/store.sqlite)")
    if is_folder(path):
        if not path.is_dir():
            raise InputError(f"{path} is a file, not a folder store (a path ending in '/' names a folder)")
        if any(path.iterdir()) and not (any((path / part).is_dir() for part in ("networks", "scores"))
                                        or _marks_only(path / "runs")):
            raise InputError(f"{path} is a folder but not a countgrid folder store (it has no networks/ or scores/)")
        return open_store(path, readonly=readonly, run=False)
    try:
        store = open_store(path, readonly=readonly, run=False)
        tables = {r[0] for r in store.db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    except (StoreError, sqlite3.Error) as error:
        raise InputError(str(error)) from None
    if not {"networks", "scores"} <= tables:
        store.close()
        raise InputError(f"{path} is not a countgrid results store (an SQLite file without its networks and "
                         "scores tables)")
    return store


def _marks_only(folder: Path) -> bool:
    """Whether a folder is a folder store's runs/ (and the store has no records yet): the marks of runs that
    opened it alone (FolderWriters), not some other program's runs/."""
    return folder.is_dir() and all(f.suffix == ".json" or f.name.startswith(".") for f in folder.iterdir())


def size(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return ""


def inventory(store, networks: set[str] | None = None) -> dict:
    """What the store holds (or, with `networks`, those networks and their scores), grouped as ls shows it."""
    groups: dict[tuple, dict] = defaultdict(lambda: {"networks": 0, "repetitions": [], "scores": 0, "bytes": 0})
    group_of = {}
    for key, origin, nbytes, _ in store.network_entries():
        if networks is not None and key not in networks:
            continue
        group_of[key] = tuple(field(origin, g) for g in GROUPS)
        g = groups[group_of[key]]
        g["networks"] += 1
        g["repetitions"].append(field(origin, "repetition"))
        g["bytes"] += nbytes
    for _, network, nbytes, _ in store.score_entries():
        if networks is not None and network not in networks:
            continue
        g = groups[group_of.get(network, ("(scores of networks not in the store)",) + ("",) * (len(GROUPS) - 1))]
        g["scores"] += 1
        g["bytes"] += nbytes
    rows = [{**dict(zip(GROUPS, k)), **v, "repetitions": spans(v["repetitions"])} for k, v in sorted(groups.items())]
    return {"store": str(store.path), "kind": "folder" if isinstance(store, FolderStore) else "sqlite",
            "networks": sum(r["networks"] for r in rows), "scores": sum(r["scores"] for r in rows),
            "bytes": sum(r["bytes"] for r in rows), "groups": rows}


def table(rows: list[dict]) -> str:
    columns = [*GROUPS, "networks", "repetitions", "scores", "size"]
    cells = [[c.replace("_", "-") for c in columns]] + [
        [str(r[c]) for c in columns[:-1]] + [size(r["bytes"])] for r in rows]
    widths = [max(len(row[i]) for row in cells) for i in range(len(columns))]
    return "\n".join("  ".join(v.ljust(w) for v, w in zip(row, widths)).rstrip() for row in cells)


def ls(store, as_json: bool) -> None:
    held = inventory(store)
    if as_json:
        print(json.dumps(held, indent=1))
        return
    print(f"{held['store']} ({held['kind']} store): {held['networks']} networks, {held['scores']} scores, "
          f"{size(held['bytes'])}")
    if held["groups"]:
        print(table(held["groups"]))


def verify(store) -> int:
    """Every network and score read back; the damaged listed. The exit code: 1 if any is damaged."""
    counts, damaged = {"hashed": 0, "loaded": 0}, []
    for key, origin, why, hashed in store.checked():
        counts["hashed" if hashed else "loaded"] += 1
        if why is not None:
            damaged.append(f"damaged: network {key} ({', '.join(f'{g} {field(origin, g)}' for g in GROUPS)}, "
                           f"repetition {field(origin, 'repetition')}): {why}")
    scores = 0
    for key, why in store.checked_scores():
        scores += 1
        if why is not None:
            damaged.append(f"damaged: score {key}: {why}")
    print("\n".join(damaged) if damaged else "", end="\n" if damaged else "")
    networks = counts["hashed"] + counts["loaded"]
    older = f", {counts['loaded']} written before hashes by loading them" if counts["loaded"] else ""
    print(f"{store.path}: {networks} networks ({counts['hashed']} checked against their hash{older}) and {scores} "
          f"scores read back; {len(damaged) or 'none'} damaged"
          + (" (a run trains a damaged network again; `prune --where` or a rerun replaces it)" if damaged else ""))
    return FAULT if damaged else 0


def selection(store, args) -> tuple[set[str], set[str]]:
    """The networks and scores a prune would remove, were no run writing the store."""
    if args.where:
        wanted = {}
        for item in args.where:
            name, sep, value = item.partition("=")
            if not sep or name not in WHERE:
                raise InputError(f"--where {item}: give KEY=VALUE with KEY one of {', '.join(WHERE)}")
            wanted[name] = value
        networks = {key for key, origin, _, _ in store.network_entries()
                    if all(field(origin, k) == v for k, v in wanted.items())}
        return networks, {key for key, network, _, _ in store.score_entries() if network in networks}
    from countgrid.store.references import referenced

    kept, read = referenced(args.keep_referenced)
    print(f"referenced by {', '.join(read)} under {', '.join(map(str, args.keep_referenced))}")
    networks = {key for key, _, _, _ in store.network_entries() if key[:REFERENCE_DIGITS] not in kept}
    return networks, {key for key, network, _, _ in store.score_entries()
                      if key[:REFERENCE_DIGITS] not in kept or network in networks}


def going(store, began) -> tuple[object, str]:
    """Since when the records a prune removes must have been written (earlier ones only), and why: a record
    written after the prune began, or since a run still writing the store opened it, is that run's (what a
    search makes between its trials is referred to by nothing until the search ends)."""
    runs = store.writers()
    if not runs or runs[0][2] > began:  # a clock of whole seconds (SQLite): one of the same second counts
        return began, ""
    host, pid, since = runs[0]
    when = since if isinstance(since, str) else time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(since))
    return since, (f"{len(runs)} run(s) writing the store, the earliest opened at {when} UTC by pid {pid} on "
                   f"{host}: what was written since then is theirs (if no such run is going, any run on {host} "
                   "that opens the store clears its mark, or remove it as docs/store.md says)")


def prune(store, args) -> None:
    began = store.now()  # a record written from here on is a run's beside this prune: never removed
    written_before, why = going(store, began)
    networks, scores = selection(store, args)
    if why:
        older = ({k for k, _, _, written in store.network_entries() if written < written_before},
                 {k for k, _, _, written in store.score_entries() if written < written_before})
        theirs = len(networks - older[0]) + len(scores - older[1])
        networks, scores = networks & older[0], scores & older[1]
        print(f"{why}; {theirs} of the records this prune selects kept so")
    gone = inventory(store, networks)
    orphans = len(scores) - gone["scores"]  # scores of networks not in the store, or of kept ones no one uses
    what = f"{len(networks)} networks and {len(scores)} scores"
    if gone["groups"]:
        print(table(gone["groups"]))
    if not args.yes:
        print(f"would remove {what}{f' ({orphans} of them scores of other networks)' if orphans else ''}, freeing "
              f"about {size(gone['bytes'])}; nothing removed (a dry run: add --yes to remove them)")
        return
    before = _footprint(store.path)
    removed, removed_scores = store.remove(sorted(networks), sorted(scores), written_before)
    compacted = store.compact()
    kept = len(networks) - len(removed) + len(scores) - len(removed_scores)
    print(f"removed {len(removed)} networks and {len(removed_scores)} scores"
          + (f" ({kept} written since the prune began kept)" if kept else "")
          + f"; {store.path} went from {size(before)} to {size(_footprint(store.path))}")
    if not compacted:
        print(f"compaction skipped: a run has {store.path} open to write it, and compacting would hold "
              f"it up; `countgrid-store prune {store.path} ... --yes` again later (after the run) compacts it")


def _footprint(path: Path) -> int:
    if path.is_dir():
        return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())
    return sum(p.stat().st_size for p in (path, Path(f"{path}-wal")) if p.exists())


def options() -> Parser:
    parser = Parser(prog="countgrid-store", description=__doc__, formatter_class=RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    listing = commands.add_parser("ls", help="what the store holds, grouped by what trained it")
    listing.add_argument("--json", action="store_true", help="the listing as JSON, for scripts")
    commands.add_parser("verify", help="read every record back and check it; exit 1 if any is damaged")
    pruning = commands.add_parser("prune", help="remove records (a dry run unless --yes)")
    how = pruning.add_mutually_exclusive_group(required=True)
    how.add_argument("--where", nargs="+", metavar="KEY=VALUE",
                     help=f"the networks trained so (all KEY=VALUE at once; KEY: {', '.join(WHERE)}; VALUE "
                          f"'{UNKNOWN}' for a record that does not say), with their scores")
    how.add_argument("--keep-referenced", nargs="+", type=Path, metavar="DIR",
                     help="every record that no run folder and no search journal under DIRs uses")
    pruning.add_argument("--yes", action="store_true", help="remove them (without it: only say what would go)")
    for sub in (listing, commands.choices["verify"], pruning):
        sub.add_argument("store", type=Path, help="the SQLite file or folder store (as store= names it)")
    return parser


@guarded
def main(argv=None) -> None:
    args = options().parse_args(argv)
    store = opened(args.store, readonly=args.command != "prune")
    try:
        if args.command == "ls":
            ls(store, args.json)
        elif args.command == "verify":
            code = verify(store)
            if code:
                sys.exit(code)
        else:
            prune(store, args)
    finally:
        store.close()
