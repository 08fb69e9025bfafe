"""The forest plot of the published values (a report's figures/forest.png, a sweep's, the fit's
fit_forest.png): one row a published value, ours minus the paper's in standard errors (Welch's t) on the
x-axis, a marker per run, reading or candidate, and behind each marker the equivalence margin (±3
points) in that marker's own standard errors, so a marker inside its band is near enough in points and
one outside is not, whatever its t (docs/agreement.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from countgrid.report import agreement

MARGIN_GID = "equivalence margin"  # the margins' collection, found by it (tests/test_figures.py)
MARKERS = "oDs^v<>P*X"


def long_form(fidelities: dict[str, list[pd.DataFrame]]) -> pd.DataFrame:
    """label (a run, reading or candidate) -> its fidelity tables (countgrid.report.statistics.fidelity), one per
    seed: a row per label, seed and published value with its Welch t, the margin in its standard errors
    and whether it is equivalent; the values no label can test left out."""
    rows = []
    for label, tables in fidelities.items():
        for seed, f in enumerate(tables):
            if not len(f):
                continue
            se = np.sqrt(f.sd.astype(float) ** 2 / f.n.where(f.n > 0) + f.paper_sd.astype(float) ** 2 / f.paper_n)
            rows.append(pd.DataFrame({"label": label, "seed": seed, "value": f.value, "t": f.t.astype(float),
                                      "margin": agreement.EQUIVALENCE_MARGIN / se, "equivalent": f.equivalent}))
    columns = ["label", "seed", "value", "t", "margin", "equivalent"]
    long = pd.concat(rows, ignore_index=True) if rows else pd.DataFrame(columns=columns)
    return long[np.isfinite(long.t.astype(float))]


def figure(long: pd.DataFrame, title: str):
    """The forest plot of long_form's rows: a row per value, a marker per label (filled where it is
    equivalent at every seed) at its mean t over the seeds, with their range as a line; the band behind
    each marker its margin. Returns the matplotlib figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.collections
    import matplotlib.lines
    import matplotlib.patches
    import matplotlib.pyplot as plt

    values, labels = list(dict.fromkeys(long.value)), list(dict.fromkeys(long.label))
    fig, ax = plt.subplots(figsize=(8.5, 1.6 + 0.26 * len(values) * max(1, len(labels) / 2)))
    step = 0.8 / max(len(labels), 1)
    for j, label in enumerate(labels):
        part = long[long.label == label].groupby("value", sort=False).agg(
            t=("t", "mean"), low=("t", "min"), high=("t", "max"), margin=("margin", "mean"),
            equivalent=("equivalent", "all"))
        y = np.array([values.index(v) for v in part.index]) + (j - (len(labels) - 1) / 2) * step
        colour = f"C{j % 10}"
        bands = [[(-m, yi), (m, yi)] for m, yi in zip(part.margin, y)]
        ax.add_collection(matplotlib.collections.LineCollection(
            bands, colors=colour, alpha=0.18, linewidths=max(2.0, 9 * step), gid=MARGIN_GID))
        ax.hlines(y, part.low, part.high, colors=colour, lw=1)
        marker = MARKERS[(j + j // len(MARKERS)) % len(MARKERS)]  # past ten marks, another colour and marker pair
        ax.scatter(part.t, y, marker=marker, s=28, color=colour, zorder=3, label=label)
        hollow = ~part.equivalent.to_numpy(bool)
        ax.scatter(part.t[hollow], y[hollow], marker=marker, s=16, color="white", zorder=4)
    ax.axvline(0, color="0.2", lw=0.8)
    for t in (-2, 2):
        ax.axvline(t, color="0.4", lw=0.8, ls=":")
    ax.set_xscale("symlog", linthresh=4, linscale=1.5)
    reach = max(float(np.nanmax(np.abs(long.t))), float(np.nanmax(long.margin)), 4.0) * 1.15
    ticks = [t for t in (1, 2, 4, 10, 30, 100, 300, 1000) if t <= reach]
    ax.set_xticks([-t for t in ticks[::-1]] + [0] + ticks, [f"{-t:g}" for t in ticks[::-1]] + ["0"]
                  + [f"{t:g}" for t in ticks], fontsize=7)
    ax.set_xlim(-reach, reach)
    ax.set_yticks(range(len(values)), values, fontsize=7)
    ax.set_ylim(len(values) - 0.5, -0.5)
    ax.grid(axis="x", alpha=0.3)
    ax.set_xlabel("ours minus the paper's, in standard errors (Welch t; linear within ±4, logarithmic beyond)",
                  fontsize=8)
    band = matplotlib.patches.Patch(color="0.5", alpha=0.3, label=f"equivalence margin "
                                    f"±{agreement.EQUIVALENCE_MARGIN:g} points, in the marker's standard errors")
    handles = ax.get_legend_handles_labels()[0] + [band, matplotlib.lines.Line2D(
        [], [], color="0.4", ls=":", label="|t| = 2: Welch p about 0.05")]
    fig.legend(handles=handles, fontsize=7, loc="lower center", ncol=2, frameon=False,
               title="filled: equivalent (TOST) at every seed; hollow: not", title_fontsize=7)
    key = (0.3 + 0.15 * -(-len(handles) // 2)) / fig.get_figheight()  # the key's lines below the panel
    ax.set_title(title, fontsize=9)
    fig.tight_layout(rect=(0, key, 1, 1))
    return fig


def draw(fidelities: dict[str, list[pd.DataFrame]], path: Path, title: str) -> bool:
    """The forest plot written to path (whole or not at all); False, and nothing written, where no value is
    testable."""
    from countgrid.report.figures import _write

    long = long_form(fidelities)
    if long.empty:
        return False
    _write(figure(long, title), path)
    return True
