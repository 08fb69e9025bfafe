"""How the paper's values move with a setting: the report of a sweep (docs/model.md#open-questions-and-readings).

A multirun whose jobs differ in their overrides (`-m +study=1 gestures.scale=0.5,0.75,1`, `-m +study=2
gesture_pad=stay,base reading=spec,inferred`) is grouped by the settings that differ; jobs that differ
only in the padding or the study are one group, reported together as the paper reports them. Each group
gets its own report (countgrid.report); this module computes what compares them, which the report
writes: sensitivity.csv (one row per group: its settings, the fidelity and claims counts, then our mean
of each published value), sensitivity.md, and figures/sensitivity.png (each value against the swept
setting, the paper's mean and SD as a band).
"""

from __future__ import annotations

import re

import pandas as pd

COMBINED = ("gesture_pad", "study")  # jobs differing only in these are one group
# Settings that change no number (where results are stored, how many workers and where, how repetitions are split
# into populations and sub-epochs into chunks: tests hold each to that; whether the trained networks are
# kept), so never a setting to compare.
NEUTRAL = ("store", "n_jobs", "parallel", "train.max_population", "train.chunk", "keep_weights")


def override_key(override: str) -> str:
    """`+study='2'` -> study, `gestures.scale=0.5` -> gestures.scale."""
    return override.split("=", 1)[0].lstrip("+~")


def shown(run, key: str) -> str:
    """A run's setting as the command gave it (`gestures.scale=1`, not the schema's 1.0), else its value."""
    for o in run.overrides:
        if override_key(o) == key:
            return o.split("=", 1)[1].strip("'\"")
    return str(run.setting(key))


def groups(runs: list) -> tuple[list[str], dict[str, list]]:
    """The override keys whose values differ between the runs (the padding and the study aside), and the
    runs grouped by those values, labelled `key=value, ...` (one group labelled '' when nothing differs)."""
    keys = dict.fromkeys(override_key(o) for run in runs for o in run.overrides)
    swept = [k for k in keys if k not in COMBINED + NEUTRAL and not k.startswith(("hydra", "parallel."))
             and len({str(run.setting(k)) for run in runs}) > 1]
    grouped: dict[str, list] = {}
    for run in runs:
        grouped.setdefault(", ".join(f"{k}={shown(run, k)}" for k in swept), []).append(run)
    values = [g[0].setting(swept[0]) for g in grouped.values()] if len(swept) == 1 else []
    if values and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        grouped = dict(sorted(grouped.items(), key=lambda item: item[1][0].setting(swept[0])))  # by the value
    return swept, grouped


def folder(label: str) -> str:
    """A group's report folder: its label with anything but [A-Za-z0-9._=-] turned into '_'."""
    return re.sub(r"[^A-Za-z0-9._=-]+", "_", label)


def table(analyses: dict, swept: list[str], grouped: dict[str, list]) -> pd.DataFrame:
    """sensitivity.csv: the paper's row first (its means), then one row per group."""
    paper = {"setting": "paper"}
    rows = []
    for label, a in analyses.items():
        f, claims = a.fidelity, a.claims
        paper.update(zip(f.value, f.paper_mean))
        rows.append({"setting": label, **{k: grouped[label][0].setting(k) for k in swept},
                     "indistinguishable": int((f.verdict == "indistinguishable").sum()), "published": len(f),
                     "claims_reproduced": int((claims.verdict == "reproduced").sum()) if len(claims) else 0,
                     "claims": len(claims), **dict(zip(f.value, f["mean"]))})
    return pd.DataFrame([paper] + rows)


def long_frame(analyses: dict, swept: list[str], grouped: dict[str, list]) -> pd.DataFrame:
    """Every group's fidelity rows, with the group's label and the value of the swept setting."""
    parts = []
    for label, a in analyses.items():
        x = grouped[label][0].setting(swept[0]) if len(swept) == 1 else label
        parts.append(a.fidelity.assign(setting=label, x=x))
    return pd.concat(parts, ignore_index=True)


def markdown(t: pd.DataFrame, long: pd.DataFrame, swept: list[str]) -> str:
    groups_ = t[t.setting != "paper"]
    lines = [f"# Sensitivity: the paper's values against {', '.join(swept)}", "",
             "Each setting's own report is in the folder of that name. A value is indistinguishable from the "
             "paper's when Welch's p > 0.05 (see any report's fidelity table).", "",
             "| setting | published values indistinguishable | claims reproduced | report |", "|---|---|---|---|"]
    for _, r in groups_.iterrows():
        counts = {k: int(r[k]) for k in ("indistinguishable", "published", "claims_reproduced", "claims")}
        lines.append(f"| {r.setting} | {counts['indistinguishable']} of {counts['published']} | "
                     f"{counts['claims_reproduced']} of {counts['claims']} | "
                     f"[{folder(r.setting)}/report.md]({folder(r.setting)}/report.md) |")
    settings = list(groups_.setting)
    lines += ["", "Our mean (SD) of each published value under each setting; * marks a value indistinguishable "
              "from the paper's.", "", "| value | paper | " + " | ".join(settings) + " |",
              "|---|---|" + "---|" * len(settings)]
    for value, rows in long.groupby("value", sort=False):
        by = rows.set_index("setting")
        first = rows.iloc[0]
        cells = []
        for s in settings:
            if s not in by.index:
                cells.append("-")
                continue
            r = by.loc[s]
            cells.append(f"{r['mean']:.1f} ({r.sd:.1f})" + ("*" if r.verdict == "indistinguishable" else ""))
        lines.append(f"| {value} | {first.paper_mean:.1f} ({first.paper_sd:.1f}) | " + " | ".join(cells) + " |")
    lines += ["", "![each value against the setting](figures/sensitivity.png)", ""]
    return "\n".join(lines)
