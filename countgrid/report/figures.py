"""The figures (matplotlib, PNG): the report's (results beside the paper's, accuracy by n, loss curves,
sensitivity) and countgrid.inspect's (hidden-state trajectories, the count read out by step)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.colors  # noqa: E402
import matplotlib.lines  # noqa: E402
import matplotlib.patches  # noqa: E402
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from countgrid.files import write_atomic  # noqa: E402
from countgrid.model.scoring import MEASURES  # noqa: E402


def _write(fig, path: Path) -> None:
    """A PNG written whole or not at all (a stopped report or a full disk leaves no truncated picture)."""
    try:
        write_atomic(Path(path), lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    finally:
        plt.close(fig)


def _save(fig, path: Path) -> None:
    fig.tight_layout()
    _write(fig, path)


@dataclass(frozen=True)
class Cells:
    """How a run's figures show its cells: one colour per cell in every figure, and the legend's text for
    it (the cell's name with its blocks, e.g. `c3: V -> N, G`), both keyed by the cell's label."""

    colours: dict[str, str]
    names: dict[str, str]

    @classmethod
    def of(cls, labels: list[str], names: list[str]) -> Cells:
        """Colours in the labels' order; where every label is a Study 1 condition (c1..c10), condition k
        takes the k-th colour, so that c3 has one colour in every run that has it (Study 1, camera, c3
        alone)."""
        palette = plt.get_cmap("tab10" if len(labels) <= 10 else "tab20").colors
        numbers = [int(m.group(1)) if (m := re.fullmatch(r"c(\d+)", lab)) else 0 for lab in labels]
        slots = [k - 1 for k in numbers] if all(0 < k <= 10 for k in numbers) else range(len(labels))
        return cls({lab: matplotlib.colors.to_hex(palette[i % len(palette)]) for i, lab in zip(slots, labels)},
                   dict(zip(labels, names)))

    def colour(self, label: str) -> str:
        return self.colours.get(label, "0.4")

    def legend(self, fig, labels: list[str], title: str = "cells") -> None:
        """The cells' key below the panels: a coloured patch and the full name per cell drawn."""
        handles = [matplotlib.patches.Patch(color=self.colour(lab), label=self.names.get(lab, lab)) for lab in labels]
        fig.legend(handles=handles, loc="lower center", ncol=2 if len(labels) > 4 else 1, fontsize=7,
                   title=title, title_fontsize=8, frameon=False)


def _save_with_key(fig, path: Path, rows: int) -> None:
    """Save with room below the panels for a cell key of `rows` lines."""
    fig.tight_layout(rect=(0, min(0.5, 0.02 + 0.032 * rows), 1, 1))
    _write(fig, path)


def _key_rows(labels: list) -> int:
    return -(-len(labels) // 2) + 1 if len(labels) > 4 else len(labels) + 1


def bars(summary: pd.DataFrame, path: Path, title: str, cells: Cells, paper_n: int) -> None:
    """Per cell and measure, our mean with its SD (a bar in the cell's colour) beside the paper's mean and
    SD (a black diamond with its bar); summary: rows per cell label."""
    labels = list(summary.index)
    rows = _key_rows(labels)
    fig, axes = plt.subplots(1, 2, figsize=(max(9, 0.75 * len(summary) + 4), 4.4 + 0.3 * rows), sharey=True)
    x = np.arange(len(summary))
    colours = [cells.colour(lab) for lab in labels]
    for ax, m in zip(axes, MEASURES):
        ours = summary[f"{m}_mean"]
        reps = summary.get(f"{m}_n", pd.Series(np.nan, index=summary.index))
        n = sorted({int(v) for v in reps[ours.notna()]})
        ax.bar(x - 0.2, ours, width=0.4, yerr=summary[f"{m}_sd"], capsize=3, color=colours, edgecolor="0.25",
               lw=0.5, error_kw={"lw": 1})
        paper = ax.errorbar(x + 0.2, summary[f"{m}_paper"], yerr=summary[f"{m}_paper_sd"], fmt="D", ms=5,
                            color="black", capsize=3, lw=1)
        for i in np.flatnonzero(ours.isna().to_numpy() & summary[f"{m}_paper"].isna().to_numpy()):
            ax.text(x[i], 2, f"no {m}\noutput", ha="center", va="bottom", fontsize=6, color="0.45")
        ours_key = matplotlib.patches.Patch(facecolor="0.75", edgecolor="0.25", lw=0.5)
        ax.legend([ours_key, paper], [f"ours: mean and SD over {'/'.join(map(str, n)) or 0} repetitions (bar)",
                                      f"paper: mean and SD, n = {paper_n} (diamond)"],
                  loc="upper left", fontsize=7, framealpha=0.9)
        ax.set_xticks(x, labels, rotation=45 if len(labels) > 6 else 0, ha="right" if len(labels) > 6 else "center",
                      fontsize=8)
        ax.set_title(f"{m} accuracy", fontsize=10)
        ax.set_xlabel("cell")
        ax.set_ylim(0, 124)  # the band above 100 % holds the legend
        ax.set_yticks(range(0, 101, 20))
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("accuracy over the test sets (%)")
    fig.suptitle(title, fontsize=10)
    cells.legend(fig, labels)
    _save_with_key(fig, path, rows)


def by_objects(frame: pd.DataFrame, label: pd.Series, path: Path, cells: Cells) -> None:
    """Counting and gesture accuracy by number of objects n = 1..10, the mean over a cell's non-diverged
    repetitions, one line per cell in its colour."""
    ok = frame[~frame["diverged"].astype(bool)]
    drawn = []
    groups = list(dict.fromkeys(label.loc[ok.index]))
    rows = _key_rows(groups)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2 + 0.3 * rows), sharey=True)
    for ax, m in zip(axes, MEASURES):
        cols = [c for c in frame.columns if c.startswith(f"{m}_n")]
        ns = [int(c.split("_n")[1]) for c in cols]
        for name, part in ok.groupby(label.loc[ok.index], sort=False):
            values = part[cols].mean()
            if values.notna().any():
                ax.plot(ns, values.to_numpy(), marker="o", ms=3, color=cells.colour(name))
                drawn.append(name)
        ax.set_title(f"{m} accuracy by number of objects", fontsize=10)
        ax.set_xlabel("number of objects n")
        ax.set_xticks(range(1, 11))
        ax.set_ylim(-2, 102)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("accuracy over the test sets (%)")
    drawn = [g for g in groups if g in drawn]
    cells.legend(fig, drawn)
    _save_with_key(fig, path, _key_rows(drawn))


LOSS_PARTS = ("numbers", "gestures")  # losses.npz's columns: the loss of each output block, per sub-epoch


def _smoothed(mean: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """A moving mean of `window` sub-epochs, each point at the middle of its window."""
    smooth = np.convolve(mean, np.ones(window) / window, mode="valid") if len(mean) > window else mean
    start = (len(mean) - len(smooth)) // 2
    return np.arange(start, start + len(smooth)), smooth


def _loss_panel(ax, curves: dict[str, list[np.ndarray]], part: int, cells: Cells, window: int) -> list[str]:
    """One part of the loss per cell that has its output block (a part that is zero throughout: the cell
    has no such output); a cell whose curve is not finite (it diverged) is named in the panel. Returns the
    cells drawn."""
    drawn, diverged, longest = [], [], 0
    for name, runs in curves.items():
        if not any(np.any(c[:, part] != 0) for c in runs):
            continue  # no such output block
        finite = [c[:, part] for c in runs if np.isfinite(c[:, part]).all()]  # a diverged repetition: left out
        if not finite:
            diverged.append(name)
            continue
        mean = np.mean(finite, axis=0)
        ax.plot(*_smoothed(mean, window), lw=1.2, color=cells.colour(name))
        longest = max(longest, len(mean))
        drawn.append(name)
    if drawn:
        ax.set_yscale("log")
        ax.set_xlim(0, longest)
    else:
        ax.text(0.5, 0.5, f"no cell with a finite {LOSS_PARTS[part]} loss", ha="center", va="center",
                transform=ax.transAxes, fontsize=9)
    if diverged:
        ax.text(0.99, 0.02, "diverged, not drawn: " + ", ".join(diverged), ha="right", va="bottom",
                transform=ax.transAxes, fontsize=7, color="0.3")
    ax.set_title(f"{LOSS_PARTS[part]} part of the loss", fontsize=10)
    ax.set_xlabel("sub-epoch (Adam step; the whole schedule)")
    ax.grid(alpha=0.3)
    return drawn


def loss_curves(curves: dict[str, list[np.ndarray]], path: Path, title: str, cells: Cells,
                mark: tuple[int, str] | None = None, window: int = 25) -> None:
    """Both parts of the loss, one panel each (numbers, gestures), per cell over its whole schedule: the
    mean over the cell's repetitions, smoothed by a moving mean of `window` sub-epochs; every cell with
    that output block is in its panel. `mark` draws a line at a sub-epoch with its note (the end of the
    paper's Fig. 4, which shows the first 10000 of Stage 2's 20000)."""
    rows = _key_rows(list(curves))
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.4 + 0.3 * rows))
    drawn = []
    for part, ax in enumerate(axes):
        drawn += [name for name in _loss_panel(ax, curves, part, cells, window) if name not in drawn]
        if mark is not None and ax.get_lines() and mark[0] < ax.get_xlim()[1]:
            ax.axvline(mark[0], color="0.3", ls=":", lw=1)
            ax.annotate(mark[1], (mark[0], 1), xycoords=("data", "axes fraction"), xytext=(4, -4),
                        textcoords="offset points", ha="left", va="top", fontsize=7, color="0.3")
    axes[0].set_ylabel(f"loss (SSE per sub-epoch,\nmoving mean over {window})")
    fig.suptitle(title, fontsize=10)
    cells.legend(fig, [name for name in curves if name in drawn])
    _save_with_key(fig, path, _key_rows(drawn))


def sensitivity(long: pd.DataFrame, path: Path, setting: str) -> None:
    """One panel per published value: ours (mean +/- SD) against the swept setting, the paper's mean and SD
    as a line and a band (long: fidelity rows with columns value, x, mean, sd, paper_mean, paper_sd)."""
    values = list(dict.fromkeys(long.value))
    cols = min(6, len(values))
    rows = -(-len(values) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(2.6 * cols, 2.2 * rows), squeeze=False)
    numeric = pd.api.types.is_numeric_dtype(long.x)
    labels = list(dict.fromkeys(long.x))
    for ax, value in zip(axes.flat, values):
        v = long[long.value == value]
        x = v.x.to_numpy(float) if numeric else np.array([labels.index(s) for s in v.x], float)
        paper, band = v.paper_mean.iloc[0], v.paper_sd.iloc[0]
        ax.axhspan(paper - band, paper + band, color="#c0392b", alpha=0.15, lw=0)
        ax.axhline(paper, color="#c0392b", lw=1)
        ax.errorbar(x, v["mean"], yerr=v.sd, marker="o", ms=3, capsize=2, color="#2c5aa0", lw=1)
        ax.set_title(value, fontsize=7)
        ax.tick_params(labelsize=6)
        if not numeric:
            ax.set_xticks(range(len(labels)), labels, rotation=30, ha="right", fontsize=5)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(values):]:
        ax.axis("off")
    fig.supxlabel(setting, fontsize=8)
    fig.supylabel("accuracy (%): ours (blue), paper mean and SD (red)", fontsize=8)
    _save(fig, path)


def synchrony(table: pd.DataFrame, path: Path, cells: Cells | None = None) -> None:
    """The gesture-to-word lag per cell, mean +/- SD over repetitions (table: rows per cell label)."""
    labels = list(table.index)
    fig, ax = plt.subplots(figsize=(max(6, 0.7 * len(table) + 2), 4))
    x = np.arange(len(table))
    ax.bar(x, table["mean"], yerr=table["sd"].fillna(0), capsize=3,
           color=[cells.colour(lab) for lab in labels] if cells else "#5b84c4",
           label="mean and SD over the repetitions")
    ax.axhline(0, color="0.3", lw=0.8)
    ax.set_xticks(x, [cells.names.get(lab, lab) if cells else lab for lab in labels], rotation=45, ha="right",
                  fontsize=7)
    ax.set_xlabel("cell")
    ax.set_ylabel("lag of the word after the gesture (substeps)")
    ax.legend(fontsize=7)
    ax.grid(axis="y", alpha=0.3)
    _save(fig, path)


def confusions(matrices: dict[str, np.ndarray], words: tuple[str, ...], path: Path) -> None:
    """A heat map per cell of how often each word due (rows) came out as another word (columns), as a share
    of the word's steps; the diagonal (correct) is blank, and silence, which would swamp the scale, is in
    the title (matrices: label -> [10, 11], column 0 silence)."""
    cols = min(4, len(matrices))
    rows = -(-len(matrices) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.8 * cols, 3.6 * rows), squeeze=False)
    for ax in axes.ravel()[len(matrices):]:
        ax.axis("off")
    for ax, (label, m) in zip(axes.ravel(), matrices.items()):
        share = 100 * m / np.maximum(m.sum(axis=1, keepdims=True), 1)
        said = share[:, 1:].copy()
        said[np.diag_indices(len(said))] = np.nan
        image = ax.imshow(said, cmap="magma_r", vmin=0, vmax=max(np.nanmax(said), 1e-3))
        ax.set_xticks(range(len(words)), words, rotation=90, fontsize=7)
        ax.set_yticks(range(len(words)), words, fontsize=7)
        ax.set_xlabel("said", fontsize=8)
        ax.set_ylabel("due", fontsize=8)
        ax.set_title(f"{label}: silent at {100 * m[:, 0].sum() / max(m.sum(), 1):.2f} % of the steps", fontsize=8)
        fig.colorbar(image, ax=ax, fraction=0.046, label="% of the word's steps")
    _save(fig, path)


def hidden_trajectories(projections: list[np.ndarray], objects: np.ndarray, trigger: np.ndarray,
                        repetitions: list[int], path: Path, title: str) -> None:
    """A row per repetition: its hidden states on one test sub-epoch on its first two principal components
    (projections: one [S, T, 2] per repetition), the trigger-on sequences' points coloured by step (left)
    and their trajectories coloured by n (right); trigger-off sequences in grey."""
    fig, axes = plt.subplots(len(projections), 2, figsize=(9, 3.4 * len(projections)), squeeze=False)
    steps = projections[0].shape[1]
    on = trigger == 1
    n_colours = plt.get_cmap("viridis", int(objects.max()) + 1)
    for (by_step, by_n), xy, k in zip(axes, projections, repetitions):
        for ax in (by_step, by_n):
            ax.scatter(xy[~on, :, 0].ravel(), xy[~on, :, 1].ravel(), s=6, color="0.8", label="trigger off")
            ax.set_xlabel("PC1")
            ax.set_ylabel("PC2")
            ax.grid(alpha=0.3)
        points = by_step.scatter(xy[on, :, 0].ravel(), xy[on, :, 1].ravel(), s=10, cmap="plasma",
                                 c=np.broadcast_to(np.arange(steps), xy[on, :, 0].shape).ravel())
        fig.colorbar(points, ax=by_step, label="step t")
        for s in np.flatnonzero(on):
            by_n.plot(xy[s, :, 0], xy[s, :, 1], marker="o", ms=2.5, lw=1, color=n_colours(objects[s]))
        fig.colorbar(plt.cm.ScalarMappable(cmap=n_colours, norm=plt.Normalize(-0.5, objects.max() + 0.5)),
                     ax=by_n, label="n (objects)")
        by_step.set_title(f"repetition {k}: by step", fontsize=9)
        by_n.set_title(f"repetition {k}: by n", fontsize=9)
    fig.suptitle(title, fontsize=10)
    _save(fig, path)


def readout(curves: dict[str, np.ndarray], path: Path) -> None:
    """Held-out accuracy of the linear read-out of the count per step, mean and SD over repetitions
    (curves: cell -> [repetitions, T])."""
    fig, ax = plt.subplots(figsize=(8, 4.2))
    for name, accuracy in curves.items():
        mean, sd = 100 * accuracy.mean(axis=0), 100 * accuracy.std(axis=0)
        (line,) = ax.plot(np.arange(len(mean)), mean, marker="o", ms=3, lw=1.2, label=name)
        ax.fill_between(np.arange(len(mean)), mean - sd, mean + sd, color=line.get_color(), alpha=0.12, lw=0)
    ax.set_xlabel("step t")
    ax.set_ylabel("count read out from the hidden state (%)")
    ax.set_ylim(-2, 102)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _save(fig, path)


def camera_scene(image: np.ndarray, mask: np.ndarray, visual: np.ndarray, objects: list[int], path: Path) -> None:
    """What the robot's eye sees of a scene (left), the object mask (middle) and the 20-unit map made from it
    beside the ideal map (right)."""
    fig, (left, middle, right) = plt.subplots(1, 3, figsize=(14, 3.6), gridspec_kw={"width_ratios": [4, 4, 5]})
    left.imshow(image)
    left.set_title(f"the right eye's image ({image.shape[1]} x {image.shape[0]} px)", fontsize=9)
    middle.imshow(mask, cmap="gray")
    middle.set_title("object mask (white: object pixels)", fontsize=9)
    for ax in (left, middle):
        ax.axis("off")
    x = np.arange(len(visual))
    ideal = np.zeros(len(visual))
    ideal[objects] = 1 / len(objects)
    right.bar(x - 0.2, visual, width=0.4, color="#5b84c4", label="camera map")
    right.bar(x + 0.2, ideal, width=0.4, color="0.7", label="ideal map (1/n)")
    right.set_xticks(x, [str(i) for i in x], fontsize=7)
    right.set_xlabel("location (left to right)")
    right.set_ylabel("visual input unit's value")
    right.legend(fontsize=8)
    right.grid(axis="y", alpha=0.3)
    right.set_title(f"objects at locations {', '.join(map(str, objects))}", fontsize=9)
    _save(fig, path)


def robot_picture(path: Path) -> None:
    """The shipped picture of the simulated iCub's arm pointing (regenerated by `python -m countgrid.robot`)
    beside what the network gets of each pointing posture: the shipped gesture table's principal
    components by location."""
    package = resources.files("countgrid.robot")
    image = plt.imread(package.joinpath("pointing.png").open("rb"))
    text = package.joinpath("postures.csv").read_text()
    table = pd.read_csv(pd.io.common.StringIO(text), comment="#", index_col=0)
    explained = dict(re.findall(r"(pc\d+) ([0-9.]+)", text.splitlines()[0]))
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.6), gridspec_kw={"width_ratios": [4, 5]})
    left.imshow(image[60:400, 120:560])  # the arm and the targets; the render's margins are empty
    left.axis("off")
    left.set_title("the simulated iCub's right arm (PyBullet) pointing at loc09", fontsize=9)
    left.legend(handles=[matplotlib.lines.Line2D([], [], ls="", marker="o", color="#d92626",
                                                 label="the 20 object locations loc00-loc19, in a row")],
                loc="lower left", fontsize=7, framealpha=0.9)
    locations = table[table.index.str.startswith("loc")]
    x = np.arange(len(locations))
    for pc in [c for c in table.columns if c.startswith("pc")]:
        share = f", {100 * float(explained[pc]):.1f} % of the variance" if pc in explained else ""
        (line,) = right.plot(x, locations[pc], marker="o", ms=3, label=f"{pc.upper()}{share}")
        if "base" in table.index:
            right.axhline(table.loc["base", pc], color=line.get_color(), ls=":", lw=1)
    right.set_xticks(x)
    right.set_xlabel("object location (locNN)")
    right.set_ylabel("principal component score (radians)")
    right.set_title("the gesture each posture gives the network: PCA of its 6 joint angles\n(dotted: the base "
                    "posture, the arm at rest)", fontsize=9)
    right.grid(alpha=0.3)
    right.legend(fontsize=7)
    _save(fig, path)
