"""How the paper's values move with a setting: the report of a sweep (docs/model.md#open-questions-and-readings).

A multirun whose jobs differ in their overrides (`-m +study=1 gestures.scale=0.5,0.75,1`, `-m +study=2
gesture_pad=stay,base reading=spec,inferred`) is grouped by the settings that differ; jobs that differ
only in the padding or the study are one group, reported together as the paper reports them. Each group
gets its own report (countgrid.report); this module computes what compares them, which the report
writes: sensitivity.csv (one row per group: its settings, the fidelity counts, equivalences,
distance and spread distance (countgrid.report.agreement), the claims count, then our mean of each published
value), sensitivity.md (with the spread of those over the groups: over the seeds, for a seed sweep,
how much of a count is chance), and figures/sensitivity.png (each value against the swept setting, the
paper's mean and SD as a band).
"""

from __future__ import annotations

import re

import pandas as pd

from countgrid.report import agreement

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
        agree = agreement.summary(f)
        rows.append({"setting": label, **{k: grouped[label][0].setting(k) for k in swept},
                     "indistinguishable": agree["indistinguishable"], "equivalent": agree["equivalent"],
                     "distance": agree["distance"], "testable": agree["testable"], "spread": agree["spread"],
                     "spread_testable": agree["spread_testable"], "published": len(f),
                     "claims_reproduced": int((claims.verdict == "reproduced").sum()) if len(claims) else 0,
                     "claims": len(claims), **dict(zip(f.value, f["mean"]))})
    # the groups' columns in their order (settings, counts, then the values), which the paper's row lacks
    columns = list(dict.fromkeys(k for r in rows + [paper] for k in r))
    t = pd.DataFrame([paper] + rows, columns=columns)
    counts = ["indistinguishable", "equivalent", "testable", "spread_testable", "published", "claims_reproduced",
              "claims"]
    # and a swept setting of whole numbers (seed=0,1,2) as such, not 0.0: the paper's row has none
    counts += [k for k in swept if all(type(r[k]) is int for r in rows)]
    return t.astype({c: "Int64" for c in counts if c in t})  # integers, blank in the paper's row


def long_frame(analyses: dict, swept: list[str], grouped: dict[str, list]) -> pd.DataFrame:
    """Every group's fidelity rows, with the group's label and the value of the swept setting."""
    parts = []
    for label, a in analyses.items():
        x = grouped[label][0].setting(swept[0]) if len(swept) == 1 else label
        parts.append(a.fidelity.assign(setting=label, x=x))
    return pd.concat(parts, ignore_index=True)


def _spread_of(column: pd.Series, digits: int, of: str, over: str, first: str | None) -> str:
    """`4 of 12 at seed=0; 3 to 8 of 12 over 5 seeds (mean 5.2)`: the first group's figure where it is
    named, then the range over the groups that have one."""
    v = column.dropna().astype(float)
    start = "" if first is None else ("-" if pd.isna(column.iloc[0]) else f"{column.iloc[0]:.{digits}f}") + \
        f"{of} at {first}; "
    return f"{start}{v.min():.{digits}f} to {v.max():.{digits}f}{of} {over} (mean {v.mean():.1f})"


def _bullets(g: pd.DataFrame, seeds: bool) -> list[str]:
    """The figures over the groups g: from the first seed, then over the seeds; or over the settings."""
    over = f"over {len(g)} seeds" if seeds else f"over the {len(g)} settings"
    first = re.search(r"seed=[^,]*", g.setting.iloc[0]).group(0) if seeds else None  # its seed alone
    totals = sorted(set(g.published.astype(int)))
    of = f" of {totals[0]}" if len(totals) == 1 else f" of {totals[0]} to {totals[-1]}"
    lines = [f"- published values indistinguishable (Welch p > {agreement.FIDELITY_ALPHA:g}): "
             + _spread_of(g.indistinguishable, 0, of, over, first),
             f"- equivalent within ±{agreement.EQUIVALENCE_MARGIN:g} points (TOST): "
             + _spread_of(g.equivalent, 0, of, over, first)]
    if g.distance.notna().any():
        lines.append("- distance (sum of squared Welch t over the testable values): "
                     + _spread_of(g.distance, 1, "", over, first))
    if g.spread.notna().any():
        lines.append("- spread distance (sum of squared log SD ratio z over the values with a spread): "
                     + _spread_of(g.spread, 1, "", over, first))
    return lines


def spread(t: pd.DataFrame, swept: list[str]) -> list[str]:
    """The fidelity count, the equivalences, the distance and the spread distance over the groups (none for
    fewer than two).
    Where the seed is swept, the spread over the seeds, which is how far new random draws alone move them:
    the first seed's figures and their range over the seeds, for each setting of the other swept keys
    (`reading=spec,inferred seed=0,1,2`: one list per reading). Otherwise the range over the settings."""
    g = t[t.setting != "paper"]
    if len(g) < 2:
        return []
    if "seed" not in swept:
        return ["## Spread over the settings", "", "The fidelity figures' range over the settings above.", "",
                *_bullets(g, seeds=False), ""]
    lines = ["## Spread over the seeds", "",
             "New random draws alone move these figures: each seed is another sample of the same model, so a "
             "difference between two settings run at one seed that is smaller than this spread may be chance.", ""]
    others = [k for k in swept if k != "seed"]
    if not others:
        return lines + _bullets(g, seeds=True) + [""]
    for _, part in g.groupby(others, sort=False, dropna=False):
        name = re.sub(r"(^|, )seed=[^,]*", "", part.setting.iloc[0]).strip(", ")
        lines += [f"{name}:", "", *_bullets(part, seeds=True), ""]
    return lines


def _distance(value) -> str:
    return "-" if pd.isna(value) else f"{value:.1f}"


def markdown(t: pd.DataFrame, long: pd.DataFrame, swept: list[str], forest: bool = True) -> str:
    """sensitivity.md: the groups' figures, their spread, each value per setting and the figures (the forest
    plot where one was drawn)."""
    groups_ = t[t.setting != "paper"]
    margin = f"±{agreement.EQUIVALENCE_MARGIN:g}"
    lines = [f"# Sensitivity: the paper's values against {', '.join(swept)}", "",
             "Each setting's own report is in the folder of that name. A value is indistinguishable from the "
             f"paper's when Welch's p > {agreement.FIDELITY_ALPHA:g}, equivalent when the two one-sided tests "
             f"(TOST) put the difference within {margin} percentage points; the distance is the sum of squared "
             "Welch t over the testable values, lower is closer, and the spread distance compares our SDs with "
             "the paper's (see any report's fidelity table, and docs/agreement.md).", "",
             f"| setting | published values indistinguishable | equivalent ({margin}) | distance | spread distance "
             "| claims reproduced | report |", "|---|---|---|---|---|---|---|"]
    for _, r in groups_.iterrows():
        counts = {k: int(r[k]) for k in ("indistinguishable", "equivalent", "published", "claims_reproduced",
                                         "claims")}
        lines.append(f"| {r.setting} | {counts['indistinguishable']} of {counts['published']} | "
                     f"{counts['equivalent']} of {counts['published']} | {_distance(r.distance)} | "
                     f"{_distance(r.spread)} | "
                     f"{counts['claims_reproduced']} of {counts['claims']} | "
                     f"[{folder(r.setting)}/report.md]({folder(r.setting)}/report.md) |")
    lines += ["", *spread(t, swept)]
    settings = list(groups_.setting)
    lines += ["Our mean (SD) of each published value under each setting; * marks a value indistinguishable "
              "from the paper's, = one equivalent to it.", "", "| value | paper | " + " | ".join(settings) + " |",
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
            cells.append(f"{r['mean']:.1f} ({r.sd:.1f})" + ("*" if r.verdict == agreement.INDISTINGUISHABLE else "")
                         + ("=" if r.equivalent else ""))
        lines.append(f"| {value} | {first.paper_mean:.1f} ({first.paper_sd:.1f}) | " + " | ".join(cells) + " |")
    lines += ["", "![each value against the setting](figures/sensitivity.png)", ""]
    lines += ["![ours minus the paper's per published value, a marker per setting](figures/forest.png)", ""] \
        if forest else []
    return "\n".join(lines)
