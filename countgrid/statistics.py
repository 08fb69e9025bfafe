"""The paper's statistical claims tested on the per-repetition scores, with pingouin.

A claim (YAML, under `study.claims`) names two groups (a cell, optionally a gesture_pad or study), an
output measure, and what the paper found: `greater` (a > b, significant at the paper's level),
`differ` (significant, either way) or `same` (not significant). Each is a one-way ANOVA of the two
groups' repetition scores (diverged repetitions left out): reproduced, not reproduced, or not
testable when a group was not run. Per study and padding there is also the omnibus ANOVA over all
cells, with post-hoc pairs: Tukey, or Games-Howell where Levene's test finds unequal variances.
"""

from __future__ import annotations

import functools
import warnings

import numpy as np
import pandas as pd
import pingouin as pg

LEVELS = ("greater", "differ", "same")


def _quiet(function):
    """pingouin warns about its own use of pandas; not ours to act on. Silenced inside these calls only."""
    @functools.wraps(function)
    def wrapper(*args, **kwargs):
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", module="pingouin")
            warnings.filterwarnings("ignore", category=FutureWarning)
            return function(*args, **kwargs)

    return wrapper


def select(frame: pd.DataFrame, group: dict, measure: str) -> pd.Series:
    """The non-diverged scores of a group: rows matching every key of `group` (cell, gesture_pad, ...)."""
    rows = frame[~frame["diverged"].astype(bool)]
    for key, value in group.items():
        if key not in rows.columns:
            return pd.Series(dtype=float)
        rows = rows[rows[key].astype(str) == str(value)]
    return rows[measure].dropna()


@_quiet
def anova(a: pd.Series, b: pd.Series) -> dict:
    """One-way ANOVA of two groups: F, p and partial eta squared."""
    data = pd.DataFrame({"score": np.concatenate([a, b]), "group": ["a"] * len(a) + ["b"] * len(b)})
    if data.score.nunique() <= 1:  # identical scores: no variance, no test
        return {"F": np.nan, "p": 1.0, "np2": np.nan}
    out = pg.anova(data=data, dv="score", between="group", detailed=False, effsize="np2")
    return {"F": float(out["F"].iloc[0]), "p": float(out["p_unc"].iloc[0]), "np2": float(out["np2"].iloc[0])}


def verdict(expect: str, alpha: float, mean_a: float, mean_b: float, p: float) -> str:
    significant = p < alpha
    if expect == "greater":
        return "reproduced" if significant and mean_a > mean_b else "not reproduced"
    if expect == "differ":
        return "reproduced" if significant else "not reproduced"
    return "reproduced" if not significant else "not reproduced"


def test_claims(frame: pd.DataFrame, claims: list[dict]) -> pd.DataFrame:
    rows = []
    for claim in claims:
        a, b = (select(frame, claim[g], claim["measure"]) for g in ("a", "b"))
        row = {"id": claim["id"], "claim": claim["text"], "measure": claim["measure"], "expect": claim["expect"],
               "alpha": claim["alpha"], "paper_p": claim.get("paper_p"), "n_a": len(a), "n_b": len(b),
               "mean_a": a.mean() if len(a) else np.nan, "mean_b": b.mean() if len(b) else np.nan}
        if len(a) < 2 or len(b) < 2:
            row.update(F=np.nan, p=np.nan, np2=np.nan, verdict="not testable")
        else:
            row.update(anova(a, b))
            row["verdict"] = verdict(claim["expect"], claim["alpha"], row["mean_a"], row["mean_b"], row["p"])
        rows.append(row)
    return pd.DataFrame(rows)


@_quiet
def omnibus(frame: pd.DataFrame, measure: str, by: str = "cell") -> tuple[dict, pd.DataFrame] | None:
    """ANOVA over all groups with the measure, and the post-hoc pairs (None with fewer than 3 groups)."""
    data = frame[~frame["diverged"].astype(bool)][[by, measure]].dropna()
    counts = data.groupby(by)[measure].size()
    data = data[data[by].isin(counts[counts >= 2].index)]
    if data[by].nunique() < 3 or data[measure].nunique() <= 1:
        return None
    data = data.assign(**{by: data[by].astype(str)})
    table = pg.anova(data=data, dv=measure, between=by, detailed=False, effsize="np2")
    equal = bool(pg.homoscedasticity(data=data, dv=measure, group=by)["equal_var"].iloc[0])
    if equal:
        pairs = pg.pairwise_tukey(data=data, dv=measure, between=by).rename(columns={"p_tukey": "p"})
        method = "tukey"
    else:
        pairs = pg.pairwise_gameshowell(data=data, dv=measure, between=by).rename(columns={"pval": "p"})
        method = "games-howell"
    summary = {"measure": measure, "F": float(table["F"].iloc[0]), "p": float(table["p_unc"].iloc[0]),
               "np2": float(table["np2"].iloc[0]), "groups": int(data[by].nunique()), "posthoc": method}
    return summary, pairs[["A", "B", "mean_A", "mean_B", "diff", "p"]].assign(measure=measure, method=method)
