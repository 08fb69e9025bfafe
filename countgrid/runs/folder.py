"""The run folder: what `python -m countgrid` leaves in a run directory (store_keys.json before anything
trains; losses.npz, networks.npz with keep_weights, run.json and results.csv after it), written here and
read back here, so that the run that writes a file and the report that reads it agree on one format.
docs/outputs.md is its codebook. Two readers keep their own: the store's prune reads store_keys.json
(countgrid.store.references, which names it) and inspection networks.npz (countgrid.report.networks).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import yaml

from countgrid.errors import ConfigError, InputError
from countgrid.files import save_arrays, write_atomic
from countgrid.model.scoring import ERRORS, MEASURES, confusion_column
from countgrid.model.words import NUMBER_WORDS, Vocabulary, table_path
from countgrid.paths import CONF_DIR
from countgrid.store.records import spans
from countgrid.store.references import RUN_KEYS

# pandas, OmegaConf, the config's checks and the grid (torch) are imported by the functions that use them:
# `countgrid-report --help` and a missing run folder end before any of them would be needed
if TYPE_CHECKING:
    import pandas as pd

# results.csv's columns in this order first, whatever produced the rows (results_frame)
FIRST = ["study", "cell", "condition", "repetition", "seed", "counting", "gestures", "diverged", "final_loss"]
DETAILS = ["stage", "pretrain", "gesture_pad", "loop", "hidden", "lr", "tau", "substeps", "sub_epochs", "synchrony",
           "diverged_at", "final_loss_numbers", "final_loss_gestures", "reading"]
# results.csv's columns that count something: written as integers (blank where there is no count)
COUNTS = ["repetition", "seed", "hidden", "substeps", "sub_epochs", "diverged_at", "responses"]
COUNT_PREFIXES = ("errors_", "said_")
# The names the statistics tables' columns get in their files (column_name): the frames keep the names of
# the libraries that made them (pingouin's A, B, F).
RENAMED = {"F": "f", "A": "cell_a", "B": "cell_b", "mean_A": "mean_a", "mean_B": "mean_b", "anova": "test"}


def column_name(name: str) -> str:
    """A column name that is an identifier in pandas, R and SQL alike: `gestures.scale` -> gestures_scale,
    `incorrect_%` -> incorrect_pct, `stay c3 counting` -> stay_c3_counting."""
    name = RENAMED.get(name, name).replace("%", "pct")
    return "_".join(part for part in "".join(c if c.isalnum() else "_" for c in name).split("_") if part)


def tidy(frame: pd.DataFrame) -> pd.DataFrame:
    """A table as a file has it: identifier column names."""
    return frame.rename(columns=column_name)


def results_frame(rows: list[dict]) -> pd.DataFrame:
    """One row per (cell, repetition), in a fixed column order whatever produced the rows; identifier
    column names, counts as integers, and `condition` only where some cell is not a condition of its own
    name (Study 2's L_1A is condition c4; Study 1's c4 is condition c4, said once, as `cell`)."""
    import pandas as pd

    frame = tidy(pd.DataFrame(rows))
    if "condition" in frame and (frame.condition.astype(str) == frame.cell.astype(str)).all():
        frame = frame.drop(columns="condition")
    for c in frame.columns:
        if c in COUNTS or c.startswith(COUNT_PREFIXES):
            frame[c] = frame[c].astype("Int64")
    by_n = [f"{m}_n{n}" for m in MEASURES for n in range(1, 100) if f"{m}_n{n}" in frame.columns]
    errors = [c for c in ["responses"] + [f"errors_{k}" for k in ERRORS] if c in frame.columns]
    said = [c for d in range(1, NUMBER_WORDS + 1) for w in range(NUMBER_WORDS + 1)
            if (c := confusion_column(d, w)) in frame.columns]
    known = [c for c in FIRST + DETAILS if c in frame.columns] + errors + by_n + said
    return frame[known + sorted(c for c in frame.columns if c not in known)]


def repetition_key(cell, repetition) -> str:
    """A repetition's name in losses.npz and networks.npz (where `/parameter` follows it): `cell/repetition`."""
    return f"{cell}/{repetition}"


def write_store_keys(out_dir: Path, references: dict) -> None:
    """store_keys.json: the store and the keys of the records the run will use (docs/store.md)."""
    write_atomic(out_dir / RUN_KEYS, lambda tmp: tmp.write_text(json.dumps(references)))


def write_run(out_dir: Path, results, info: dict, networks: bool = False) -> None:
    """results.csv, losses.npz (per sub-epoch: numbers part, gestures part) and run.json; with `networks`,
    networks.npz too: every repetition's trained weights, as `cell/repetition/parameter`. results.csv is
    written last and whole (write_atomic): a folder that has it has the rest. The report is built from
    the folder after (countgrid.report.build)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    reading = info["reading"]
    frame = results_frame([{**r.row, "reading": reading["name"], **reading["keys"]} for r in results])
    save_arrays(out_dir / "losses.npz", {repetition_key(r.row["cell"], r.row["repetition"]): r.losses for r in results})
    if networks:
        save_arrays(out_dir / "networks.npz", {f"{repetition_key(r.row['cell'], r.row['repetition'])}/{name}": w
                                               for r in results for name, w in r.weights.items()})
    write_atomic(out_dir / "run.json", lambda tmp: tmp.write_text(json.dumps(info, indent=1)))
    write_atomic(out_dir / "results.csv", lambda tmp: frame.to_csv(tmp, index=False))


def read_results(file: Path) -> pd.DataFrame:
    """A run's results.csv, or InputError naming it: one row per repetition, with its cell and scores."""
    import pandas as pd

    try:
        # copied to consolidate it: read_csv leaves a block per column, and with a phonetic run's 110 confusion
        # columns pandas warns of fragmentation at every column added
        frame = pd.read_csv(file, keep_default_na=True).copy()
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as error:
        why = getattr(error, "strerror", None) or str(error).splitlines()[0]
        raise InputError(f"{file} cannot be read as the results table python -m countgrid writes ({why})") from None
    if missing := [c for c in ("cell", "repetition", "diverged") if c not in frame.columns]:
        raise InputError(f"{file} is not a results table python -m countgrid writes: it has no column "
                         f"{', '.join(missing)}")
    return frame


def read_info(file: Path) -> dict:
    """A run's run.json, or InputError naming it."""
    try:
        info = json.loads(file.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        why = getattr(error, "strerror", None) or str(error).splitlines()[0]
        raise InputError(f"{file} cannot be read as the run.json python -m countgrid writes ({why})") from None
    if not isinstance(info, dict):
        raise InputError(f"{file} is not the run.json python -m countgrid writes (a JSON object)")
    return info


def require_whole(file: Path, frame: pd.DataFrame, info: dict | None) -> None:
    """Refuse a results.csv cut short (a copy interrupted, a disk filled): its last line cut, or rows missing
    that its run.json says the run made (every cell it lists, repetitions 0..repetitions-1)."""
    import pandas as pd

    with open(file, "rb") as f:
        f.seek(max(f.seek(0, 2) - 1, 0))
        if f.read(1) not in (b"\n", b""):
            raise InputError(f"{file} is cut short: its last line ends part-way through a row; copy it again "
                             "from the run (or rerun the run: its networks are found in the store)")
    cells, repetitions = (info or {}).get("networks", {}).get("cells"), (info or {}).get("repetitions")
    if not isinstance(cells, dict) or not isinstance(repetitions, int):
        return  # a run.json of before the cells were recorded: nothing to compare with
    have = {(str(c), int(k)) for c, k in zip(frame["cell"], frame["repetition"]) if pd.notna(k)}
    lacking = {cell: [k for k in range(repetitions) if (str(cell), k) not in have] for cell in cells}
    if lacking := {cell: ks for cell, ks in lacking.items() if ks}:
        count = sum(len(ks) for ks in lacking.values())
        raise InputError(f"{file} lacks {count} of the {repetitions * len(cells)} rows its run.json says the run "
                         f"made ({'; '.join(f'{cell} repetitions {spans(ks)}' for cell, ks in lacking.items())}): "
                         "cut short? copy it again from the run, or rerun the run (its networks are in the store)")


class Run:
    """A saved run directory: its config, cells, results and what was recorded about it."""

    def __init__(self, path: Path):
        from omegaconf import OmegaConf

        from countgrid.config import reading_settings, schema
        from countgrid.runs import grid

        schema.register()  # Hydra saves the config unresolved: n_jobs' default is ${countgrid_cpus:}
        self.path = path
        try:
            cfg = OmegaConf.load(path / ".hydra" / "config.yaml")
            hydra_cfg = OmegaConf.load(path / ".hydra" / "hydra.yaml")
        except (OSError, yaml.YAMLError) as error:
            # one line, not a traceback: a folder that only looks like a run (results.csv copied alone)
            why = getattr(error, "strerror", None) or str(error).splitlines()[0]
            raise InputError(f"{path} is not a whole run directory: its .hydra/config.yaml and hydra.yaml, which "
                             f"python -m countgrid writes, cannot be read ({why})") from None
        choices = OmegaConf.to_container(hydra_cfg.hydra.runtime.choices)
        self.cfg, self.choices = cfg, choices
        overrides = path / ".hydra" / "overrides.yaml"
        self.overrides = [str(o) for o in OmegaConf.load(overrides)] if overrides.exists() else []
        self.frame = read_results(path / "results.csv")
        info = path / "run.json"
        # run.json records what the config does not (checksum, versions, wall time); older runs lack it.
        self.info = read_info(info) if info.exists() else {
            "title": cfg.study.title if cfg.get("study") else None, "seed": cfg.seed,
            "repetitions": cfg.repetitions, "test_sets": cfg.test_sets, "gesture_pad": cfg.gesture_pad.name,
            "gesture_table": cfg.gestures.table or "robot table", "gesture_checksum": "not recorded",
            "versions": "not recorded"}
        require_whole(path / "results.csv", self.frame, self.info if info.exists() else None)
        self.info.setdefault("reading", reading_settings(cfg, choices))
        recorded = (self.info.get("number_words") or {}).get("table")
        if recorded and not table_path(str(cfg.numbers.words), CONF_DIR).is_file():
            cfg.numbers.words = recorded  # a relative path, read from elsewhere: the file the run found
        try:
            # the run's own search path: a cell's condition by name is found where the run found it
            self.cells = grid.cells(cfg, choices, list(hydra_cfg.hydra.get("searchpath") or []))
        except ConfigError as error:
            raise InputError(f"{path}: {error}") from None
        claims = cfg.study.get("claims") if cfg.get("study") else None
        if cfg.get("study") and claims is None:  # a run saved before its study declared claims
            declared = Path(CONF_DIR) / "study" / f"{cfg.study.name}.yaml"
            claims = OmegaConf.load(declared).study.get("claims") if declared.exists() else None
        self.claims = OmegaConf.to_container(claims) if claims else []

    def setting(self, key: str):
        """A setting of this run by its override key: a config group's choice, or a config value."""
        from omegaconf import OmegaConf

        return self.choices[key] if key in self.choices else OmegaConf.select(self.cfg, key, default=None)


def find_runs(paths: list[Path]) -> list[Run]:
    """The runs of some run directories, a multirun directory counting as its job folders, in job order."""
    runs = []
    for path in paths:
        if (path / "results.csv").exists():
            runs.append(Run(path))
        else:
            subs = sorted((p for p in path.iterdir() if (p / "results.csv").exists()),
                          key=lambda p: (not p.name.isdigit(), int(p.name) if p.name.isdigit() else 0, p.name))
            if not subs:
                raise InputError(f"no results.csv in {path} or its job folders: not a run or multirun directory")
            runs += [Run(p) for p in subs]
    return runs


def read_losses(path: Path):
    """A run's losses.npz, opened (a context manager): repetition_key -> [sub-epochs, 2], the numbers part and
    the gestures part of the loss."""
    import numpy as np

    return np.load(path / "losses.npz")


def recorded_words(run: Run) -> Vocabulary | None:
    """A run's phonetic number words, as its run.json recorded them (None: one unit per word)."""
    w = run.info.get("number_words")
    return None if not w else Vocabulary(w["name"], tuple(w["words"]), tuple(w["units"]),
                                         tuple(tuple(c) for c in w["code"]))
