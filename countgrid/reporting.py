"""What a run leaves in its run directory: results.csv, losses.npz and report.md."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from countgrid.grid import Cell
from countgrid.scoring import ERRORS

MEASURES = ("counting", "gestures")


def versions() -> str:
    """The versions that determine the numbers, for the report."""
    from importlib.metadata import version

    return ", ".join(f"{p} {version(p)}" for p in ("countgrid", "torch", "numpy", "scipy", "pybullet", "hydra-core"))


FIRST = ["study", "cell", "condition", "repetition", "seed", "counting", "gestures", "diverged", "final_loss"]
DETAILS = ["stage", "pretrain", "gesture_pad", "loop", "hidden", "lr", "sub_epochs", "diverged_at",
           "final_loss_numbers", "final_loss_gestures"]


def results_frame(rows: list[dict]) -> pd.DataFrame:
    """One row per (cell, repetition), in a fixed column order whatever produced the rows."""
    frame = pd.DataFrame(rows)
    by_n = [f"{m}_n{n}" for m in MEASURES for n in range(1, 100) if f"{m}_n{n}" in frame.columns]
    errors = [c for c in ["responses"] + [f"errors_{k}" for k in ERRORS] if c in frame.columns]
    known = FIRST + [c for c in DETAILS if c in frame.columns] + errors + by_n
    return frame[known + sorted(c for c in frame.columns if c not in known)]


def write_atomic(path: Path, write) -> None:
    """Write through a temporary file and rename, so a crash never leaves a half-written file."""
    tmp = path.with_name(path.name + ".tmp")
    write(tmp)
    tmp.replace(path)


def save_losses(path: Path, curves: dict[str, np.ndarray]) -> None:
    """Per-sub-epoch losses, one array [sub_epochs, 2] (numbers, gestures) per `<cell>/<repetition>`."""
    def write(tmp):
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **curves)
    write_atomic(path, write)


def summary(frame: pd.DataFrame) -> pd.DataFrame:
    """Mean and SD (ddof = 1) over the non-diverged repetitions of each cell, and the diverged count."""
    ok = frame[~frame["diverged"].astype(bool)]
    grouped = ok.groupby("cell", sort=False)
    out = pd.DataFrame(index=pd.Index(frame["cell"].unique(), name="cell"))
    for m in MEASURES:
        out[f"{m}_mean"] = grouped[m].mean()
        out[f"{m}_sd"] = grouped[m].std(ddof=1)
    out["repetitions"] = frame.groupby("cell", sort=False).size()
    out["diverged"] = frame.groupby("cell", sort=False)["diverged"].sum().astype(int)
    return out


def _ms(mean, sd) -> str:
    if mean is None or pd.isna(mean):
        return "-"
    return f"{mean:.1f} ({sd:.1f})" if not pd.isna(sd) else f"{mean:.1f}"


def table_markdown(frame: pd.DataFrame, cells: list[Cell]) -> str:
    """The study's table: ours as mean (SD) beside the paper's, and the difference of the means."""
    stats = summary(frame)
    head = ["cell", "condition", "loop"]
    for m in MEASURES:
        head += [f"{m} (ours)", f"{m} (paper)", "diff"]
    head += ["diverged"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for cell in cells:
        s = stats.loc[cell.name]
        row = [cell.name, cell.description or cell.condition, "yes" if cell.arch.loop else "no"]
        for m in MEASURES:
            ours = _ms(s[f"{m}_mean"], s[f"{m}_sd"])
            paper = cell.paper.get(m)
            row += [ours, _ms(*paper) if paper else "-",
                    f"{s[f'{m}_mean'] - paper[0]:+.1f}" if paper and not pd.isna(s[f"{m}_mean"]) else "-"]
        row.append(f"{int(s['diverged'])} / {int(s['repetitions'])}")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def report_markdown(frame: pd.DataFrame, cells: list[Cell], run: dict) -> str:
    """report.md: what was run, and the table."""
    title = run.get("title") or f"cell {cells[0].name}"
    lines = [
        f"# countgrid report: {title}",
        "",
        (f"- seed {run['seed']}, {run['repetitions']} repetitions x {run['test_sets']} test sets, "
         f"gesture_pad {run['gesture_pad']}"),
        f"- sub-epochs per cell: {', '.join(sorted({str(c.sub_epochs) for c in cells}))}",
        f"- gesture table: {run['gesture_table']} (sha256 {run['gesture_checksum']})",
        f"- versions: {run['versions']}",
        "- scores in percent over the test sets; mean (SD, ddof = 1) over non-diverged repetitions;",
        "  gestures scored over the first n+1 elements of each sequence (SPEC section 4)",
        "",
        table_markdown(frame, cells),
        "",
    ]
    if run.get("note"):
        lines += [run["note"], ""]
    return "\n".join(lines)


def write_run(out_dir: Path, results, cells: list[Cell], run: dict) -> pd.DataFrame:
    """Write results.csv, losses.npz and report.md into the run directory."""
    out_dir.mkdir(parents=True, exist_ok=True)
    frame = results_frame([r.row for r in results])
    write_atomic(out_dir / "results.csv", lambda tmp: frame.to_csv(tmp, index=False))
    save_losses(out_dir / "losses.npz", {f"{r.row['cell']}/{r.row['repetition']}": r.losses for r in results})
    text = report_markdown(frame, cells, run)
    write_atomic(out_dir / "report.md", lambda tmp: tmp.write_text(text))
    return frame
