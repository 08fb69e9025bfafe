"""The paper's statistical claims tested on the per-repetition scores, with pingouin.

A claim (YAML, under `study.claims`) names two groups (a cell, optionally a gesture_pad or study), an
output measure, and what the paper found: `greater` (a > b, significant at the paper's level),
`differ` (significant, either way) or `same` (not significant). Each is a one-way ANOVA of the two
groups' repetition scores (diverged repetitions left out): reproduced, not reproduced, or not
testable when a group was not run. Per study and padding there is also the omnibus ANOVA over all
cells, with post-hoc pairs: the classic ANOVA and Tukey's pairs, or, where Levene's test finds unequal
variances, Welch's ANOVA and Games-Howell's pairs.

Fidelity compares each published value with ours from the two summaries alone (the paper gives a mean
and an SD per cell, not its repetitions): Welch's t-test, which does not assume equal variances, and the
equivalence test against a fixed margin (countgrid.report.agreement, which also sums the rows into a distance).
"""

from __future__ import annotations

import functools
import warnings

import numpy as np
import pandas as pd

from countgrid.report import agreement
from countgrid.report.agreement import FIDELITY_ALPHA, INDISTINGUISHABLE

PAPER_REPETITIONS = 15  # the paper's n behind every published mean (SD): 15 repetitions per cell


def _pingouin():
    """pingouin on first use: importing it loads matplotlib and much of scipy (about 1.7 s here), which
    every training worker (they import the package that imports this module) would pay for nothing."""
    import pingouin

    return pingouin


def _quiet(function):
    """pingouin warns about its own use of pandas; not ours to act on. Silenced inside these calls only."""
    @functools.wraps(function)
    def wrapper(*args, **kwargs):
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", module="pingouin")
            warnings.filterwarnings("ignore", category=FutureWarning)
            # Levene's test on a cell whose repetitions all scored alike divides by zero; omnibus handles
            # that case itself
            warnings.filterwarnings("ignore", category=RuntimeWarning, module="scipy")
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
    out = _pingouin().anova(data=data, dv="score", between="group", detailed=False, effsize="np2")
    return {"F": float(out["F"].iloc[0]), "p": float(out["p_unc"].iloc[0]), "np2": float(out["np2"].iloc[0])}


def verdict(expect: str, alpha: float, mean_a: float, mean_b: float, p: float) -> str:
    significant = p < alpha
    if expect == "greater":
        return "reproduced" if significant and mean_a > mean_b else "not reproduced"
    if expect == "differ":
        return "reproduced" if significant else "not reproduced"
    return "reproduced" if not significant else "not reproduced"


CLAIM_COLUMNS = ["id", "claim", "source", "measure", "expect", "alpha", "paper_p", "paper_result", "n_a", "n_b",
                 "mean_a", "mean_b", "F", "p", "np2", "verdict"]


def source(claim: dict) -> str:
    """Whose claim it is: `paper` or `user` (schema.Claim.source). A claim saved without the field was
    composed before it existed, when only the shipped studies, the paper's, declared claims."""
    return str(claim.get("source") or "paper")


def expected_result(claim: dict) -> str:
    """What a claim expects: the p the paper gives where it gives one, else `p < alpha` for a difference, or
    `n.s.` (p at or above alpha) for none."""
    if claim.get("paper_p") is not None and not pd.isna(claim["paper_p"]):
        return f"p = {claim['paper_p']}"
    return "n.s." if claim["expect"] == "same" else f"p < {claim['alpha']}"


def paper_result(claim: dict) -> str:
    """What the paper states of a claim (expected_result); empty for a user's own claim, which the paper
    does not make."""
    return expected_result(claim) if source(claim) == "paper" else ""


def test_claims(frame: pd.DataFrame, claims: list[dict]) -> pd.DataFrame:
    rows = []
    for claim in claims:
        a, b = (select(frame, claim[g], claim["measure"]) for g in ("a", "b"))
        row = {"id": claim["id"], "claim": claim["text"], "source": source(claim), "measure": claim["measure"],
               "expect": claim["expect"],
               "alpha": claim["alpha"], "paper_p": claim.get("paper_p"), "paper_result": paper_result(claim),
               "n_a": len(a), "n_b": len(b),
               "mean_a": a.mean() if len(a) else np.nan, "mean_b": b.mean() if len(b) else np.nan}
        if len(a) < 2 or len(b) < 2:
            row.update(F=np.nan, p=np.nan, np2=np.nan, verdict="not testable")
        else:
            row.update(anova(a, b))
            row["verdict"] = verdict(claim["expect"], claim["alpha"], row["mean_a"], row["mean_b"], row["p"])
        rows.append(row)
    return pd.DataFrame(rows, columns=CLAIM_COLUMNS)


@_quiet
def omnibus(frame: pd.DataFrame, measure: str, by: str = "cell") -> tuple[dict, pd.DataFrame] | None:
    """ANOVA over all groups with the measure, and the post-hoc pairs (None with fewer than 3 groups)."""
    data = frame[~frame["diverged"].astype(bool)][[by, measure]].dropna()
    counts = data.groupby(by)[measure].size()
    data = data[data[by].isin(counts[counts >= 2].index)]
    if data[by].nunique() < 3 or data[measure].nunique() <= 1:
        return None
    data = data.assign(**{by: data[by].astype(str)})
    pg = _pingouin()
    equal = bool(pg.homoscedasticity(data=data, dv=measure, group=by)["equal_var"].iloc[0])
    # pingouin's pairing: the classic ANOVA with Tukey's pairs when variances are equal, Welch's ANOVA
    # with Games-Howell's pairs when Levene's test rejects equal variances
    # (Welch's weights are 1 / variance: with a cell whose repetitions all scored alike it is undefined,
    # and the classic ANOVA is reported, saying so)
    if equal:
        table = pg.anova(data=data, dv=measure, between=by, detailed=False, effsize="np2")
        pairs = pg.pairwise_tukey(data=data, dv=measure, between=by).rename(columns={"p_tukey": "p"})
        test, method = "anova", "tukey"
    else:
        if (data.groupby(by)[measure].var() > 0).all():
            table, test = pg.welch_anova(data=data, dv=measure, between=by), "welch"
        else:
            table = pg.anova(data=data, dv=measure, between=by, detailed=False, effsize="np2")
            test = "anova (Welch undefined: a cell without variance)"
        pairs = pg.pairwise_gameshowell(data=data, dv=measure, between=by).rename(columns={"pval": "p"})
        method = "games-howell"
    summary = {"measure": measure, "anova": test, "F": float(table["F"].iloc[0]), "p": float(table["p_unc"].iloc[0]),
               "np2": float(table["np2"].iloc[0]), "groups": int(data[by].nunique()), "posthoc": method}
    return summary, pairs[["A", "B", "mean_A", "mean_B", "diff", "p"]].assign(measure=measure, method=method)


def welch(mean_a: float, sd_a: float, n_a: int, mean_b: float, sd_b: float, n_b: int) -> tuple[float, float]:
    """Welch's t and two-sided p from two summaries (mean, SD with ddof = 1, n); NaN where untestable
    (fewer than two repetitions, or no variance on either side)."""
    if min(n_a, n_b) < 2 or not (sd_a > 0 or sd_b > 0):
        return np.nan, np.nan
    from scipy import stats  # on first use, as pingouin

    t, p = stats.ttest_ind_from_stats(mean_a, sd_a, n_a, mean_b, sd_b, n_b, equal_var=False)
    return float(t), float(p)


def fidelity(values: pd.DataFrame) -> pd.DataFrame:
    """One row per published value: `values` has gesture_pad, cell, measure, mean, sd, n (ours, over the
    non-diverged repetitions) and paper_mean, paper_sd; adds diff, Welch's t, t squared (the row's share of
    the distance) and p, the verdict, the equivalence test's p and outcome, and the log SD ratio's z and its
    square (the row's share of the spread distance; countgrid.report.agreement)."""
    rows = []
    for _, v in values.iterrows():
        # a value the run does not make (under study.stage2.stage_networks=per_loop no stage cell is the
        # paper's one Stage 1B, but 1B_L and 1B_NL): no repetitions, so not testable
        n = 0 if pd.isna(v["n"]) else int(v["n"])
        summaries = (v["mean"], v["sd"], n, v.paper_mean, v.paper_sd, PAPER_REPETITIONS)
        t, p = welch(*summaries)
        tost = agreement.equivalence(*summaries)
        z = agreement.spread_z(v["sd"], n, v.paper_sd, PAPER_REPETITIONS)
        floored = agreement.floored_spread_z(v["sd"], n, v.paper_sd, PAPER_REPETITIONS)
        verdict = "not testable" if np.isnan(p) else (INDISTINGUISHABLE if p > FIDELITY_ALPHA else "differs")
        rows.append({**v.to_dict(), "paper_n": PAPER_REPETITIONS, "diff": v["mean"] - v.paper_mean, "t": t,
                     "t2": t * t, "p": p, "verdict": verdict, "tost_p": tost,
                     "equivalent": bool(tost < agreement.EQUIVALENCE_ALPHA), "spread_z": z, "spread_z2": z * z,
                     "spread_z_floored": floored, "spread_z2_floored": floored * floored})
    columns = list(values.columns) + ["paper_n", "diff", "t", "t2", "p", "verdict", "tost_p", "equivalent",
                                      "spread_z", "spread_z2", "spread_z_floored", "spread_z2_floored"]
    return pd.DataFrame(rows, columns=columns)
