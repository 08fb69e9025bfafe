"""How close our values are to the published ones, in measures that do not flip with the seed
(docs/agreement.md).

The count of values with Welch's p > 0.05 jumps by one whenever a value crosses p = 0.05, and a value
near the line crosses it with new random draws alone. Beside it:

- the **distance**, the sum of squared Welch t over the testable values: under a Gaussian model of each
  published mean around ours, with the two summaries' standard error, it is -2 log-likelihood up to a
  term that does not depend on the means, so `distance + 2k` is Akaike's criterion for k choices moved
  off the default reading; it moves continuously with every mean;
- an **equivalence test** per value, two one-sided Welch tests (TOST) against a margin fixed in
  percentage points: positive evidence that ours is within the margin of the paper's, which a large p
  of Welch's test is not;
- the **spread distance**, the sum of squared z of the log SD ratios: how far our spreads are from the
  paper's, which the distance does not see (a wider spread only shrinks its t). Beside the distance it
  is, per value, the second of the two summaries compared; their sum is what a choice that widens our
  spread to come closer cannot lower for free (docs/agreement.md).

Everything here works from the two summaries (mean, SD with ddof = 1, n): the paper gives no
per-repetition scores, so pingouin's `tost` and statsmodels' `ttost_ind`, which take samples, do not apply.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

# The equivalence margin, in percentage points of accuracy (the unit of every published value), fixed
# from the paper's design before any search and before seeing which of our values it passes.
# - In points, not in SDs: all 46 published values are percentages on one scale, so a margin in points
#   means the same for each. A standardised margin (delta pooled SDs) with n = 15 on both sides makes
#   the TOST statistics delta * sqrt(n / 2) -/+ t, functions of Welch's t (and its df) alone, which the
#   distance already gives; and it widens with our spread, so a noisier reading would pass more easily.
# - 3 points: the smallest margin at which the paper's own design, 15 repetitions a side with the
#   median published SD s = 2.85, shows a value equivalent to itself (ours drawn like the paper's) with
#   the usual 80 % power at alpha = 0.05: (t(0.95, 28) + t(0.90, 28)) * s * sqrt(2 / 15) = 3.1 points,
#   taken to the whole point below. A smaller margin a second run of the paper's own code would seldom
#   meet; any larger one is a looser standard than the design needs.
EQUIVALENCE_MARGIN = 3.0
EQUIVALENCE_ALPHA = 0.05  # equivalent: both one-sided tests reject a difference beyond the margin at this level
# The floored spread distance's floor, in percentage points: one test response in a repetition's score
# under the paper's design (50 test sets x 10 scored sequences, n = 1..10: 500 responses, 0.2 points), the
# finest step a score takes as a whole response. Below it an SD says how many repetitions missed a
# response or two, not how widely they scatter, and its log (the spread z) grows without bound as it
# falls (docs/agreement.md). Fixed from the design, as the margin, not from any run's SDs.
SD_FLOOR = 100 / 500
FIDELITY_ALPHA = 0.05  # indistinguishable: Welch's two-sided p exceeds this (countgrid.report.statistics.fidelity)
INDISTINGUISHABLE = "indistinguishable"  # that verdict in a fidelity table


def _welch_parts(sd_a: float, n_a: int, sd_b: float, n_b: int) -> tuple[float, float]:
    """The standard error of the difference of two means and its Welch-Satterthwaite degrees of freedom."""
    va, vb = sd_a**2 / n_a, sd_b**2 / n_b
    se2 = va + vb
    return math.sqrt(se2), se2**2 / (va**2 / (n_a - 1) + vb**2 / (n_b - 1))


def _missing(*values) -> bool:
    """A summary absent (a value the run does not make)."""
    return any(v is None or pd.isna(v) for v in values)


def equivalence(mean_a: float, sd_a: float, n_a: int, mean_b: float, sd_b: float, n_b: int,
                margin: float = EQUIVALENCE_MARGIN) -> float:
    """The TOST p that mean_a - mean_b lies within (-margin, +margin): the larger p of the two one-sided
    Welch tests (H0: difference <= -margin; H0: difference >= +margin), on Welch-Satterthwaite degrees of
    freedom, from two summaries (mean, SD with ddof = 1, n). NaN where untestable: fewer than two
    repetitions on a side, no variance on either side, or a value missing."""
    if _missing(mean_a, sd_a, mean_b, sd_b) or min(n_a, n_b) < 2 or not (sd_a > 0 or sd_b > 0):
        return np.nan
    from scipy import stats  # on first use: training workers import this package and never test

    se, df = _welch_parts(sd_a, n_a, sd_b, n_b)
    diff = mean_a - mean_b
    above_lower = stats.t.sf((diff + margin) / se, df)  # H0: diff <= -margin
    below_upper = stats.t.cdf((diff - margin) / se, df)  # H0: diff >= +margin
    return float(max(above_lower, below_upper))


def spread_z(sd_a: float, n_a: int, sd_b: float, n_b: int) -> float:
    """How far apart two spreads are, in standard errors: the difference of the two log variances, each
    less its bias, over the standard error of that difference. For a normal sample of n the log of its
    variance (ddof = 1) has mean log(sigma^2) + digamma(k/2) - log(k/2) and variance trigamma(k/2), k = n - 1,
    so z is about standard normal when the two are drawn alike and, like Welch's t, it uses both sides'
    uncertainty. NaN where untestable: fewer than two repetitions on a side, a value missing, or no
    variance on a side (its log is minus infinity: the spread distance says over how many values it is)."""
    if _missing(sd_a, sd_b) or min(n_a, n_b) < 2 or not (sd_a > 0 and sd_b > 0):
        return np.nan
    from scipy import special

    def centred(sd: float, n: int) -> float:
        k = n - 1
        return 2 * math.log(sd) - (special.digamma(k / 2) - math.log(k / 2))

    se = math.sqrt(special.polygamma(1, (n_a - 1) / 2) + special.polygamma(1, (n_b - 1) / 2))
    return float((centred(sd_a, n_a) - centred(sd_b, n_b)) / se)


def floored_spread_z(sd_a: float, n_a: int, sd_b: float, n_b: int, floor: float = SD_FLOOR) -> float:
    """spread_z with each SD floored at the scores' resolution (SD_FLOOR): equal to spread_z wherever both
    SDs reach the floor, bounded where ours falls to 0 (an SD of 0, repetitions all alike, is then a
    spread of at most one response: testable). NaN with fewer than two repetitions or a value missing."""
    if _missing(sd_a, sd_b):
        return np.nan
    return spread_z(max(sd_a, floor), n_a, max(sd_b, floor), n_b)


def _testable(fidelity: pd.DataFrame, column: str = "t") -> pd.Series:
    return fidelity[column].notna() if len(fidelity) else pd.Series(dtype=bool)


def distance(fidelity: pd.DataFrame) -> float:
    """The sum of squared Welch t over the testable rows of a fidelity table (countgrid.report.statistics.fidelity);
    NaN when no row is testable (a distance of 0 would read as a perfect match)."""
    t = fidelity["t"][_testable(fidelity)] if len(fidelity) else pd.Series(dtype=float)
    return float((t.astype(float) ** 2).sum()) if len(t) else np.nan


def spread(fidelity: pd.DataFrame, column: str = "spread_z") -> float:
    """The spread distance: the sum of squared spread_z over the rows that have one (NaN when none has);
    with column="spread_z_floored" the floored spread distance."""
    z = fidelity[column][_testable(fidelity, column)] if len(fidelity) else pd.Series(dtype=float)
    return float((z.astype(float) ** 2).sum()) if len(z) else np.nan


def summary(fidelity: pd.DataFrame) -> dict:
    """A fidelity table's agreement: `values` (rows), `testable` (rows with a Welch test),
    `indistinguishable` (Welch p > FIDELITY_ALPHA), `equivalent` (TOST p < EQUIVALENCE_ALPHA), `distance`,
    `spread` over `spread_testable` rows (the spread distance) and `spread_floored` over
    `spread_floored_testable` rows (the same with the SDs floored at SD_FLOOR)."""
    if not len(fidelity):
        return {"values": 0, "testable": 0, "indistinguishable": 0, "equivalent": 0, "distance": np.nan,
                "spread_testable": 0, "spread": np.nan, "spread_floored_testable": 0, "spread_floored": np.nan}
    return {"values": len(fidelity), "testable": int(_testable(fidelity).sum()),
            "indistinguishable": int((fidelity.verdict == INDISTINGUISHABLE).sum()),
            "equivalent": int((fidelity.tost_p < EQUIVALENCE_ALPHA).sum()), "distance": distance(fidelity),
            "spread_testable": int(_testable(fidelity, "spread_z").sum()), "spread": spread(fidelity),
            "spread_floored_testable": int(_testable(fidelity, "spread_z_floored").sum()),
            "spread_floored": spread(fidelity, "spread_z_floored")}


def mean_summary(summaries: list[dict]) -> dict:
    """Each figure of some seeds' summaries, its mean over them (a count then need not be whole); one
    seed's as it is."""
    if len(summaries) == 1:
        return summaries[0]
    return {k: float(np.mean([s[k] for s in summaries])) for k in summaries[0]}


def _over(testable: int) -> str:
    return f"over {testable} value{'s' if testable != 1 else ''}"


def distance_text(value: float, testable: int) -> str:
    """`distance 123.4 (sum of squared Welch t over 12 values)`, or why there is none."""
    if testable == 0:
        return "no distance (no testable value)"
    return f"distance {value:.1f} (sum of squared Welch t {_over(testable)})"


def spread_text(value: float, testable: int) -> str:
    """`spread distance 45.6 (sum of squared log SD ratio z over 11 values)`, or why there is none."""
    if testable == 0:
        return "no spread distance (no value with a spread on both sides)"
    return f"spread distance {value:.1f} (sum of squared log SD ratio z {_over(testable)})"


def floored_text(value: float, testable: int) -> str:
    """`floored 30.2 (SDs floored at 0.2 points, over 12 values)`, or why there is none."""
    if testable == 0:
        return "no floored spread distance"
    return f"floored {value:.1f} (SDs floored at {SD_FLOOR:g} points, {_over(testable)})"


def line(fidelity: pd.DataFrame) -> str:
    """The fidelity line of a report: the count, the equivalences, the distance and the spread distance."""
    s = summary(fidelity)
    n = s["values"]
    return (f"{s['indistinguishable']} of {n} published values indistinguishable (Welch p > {FIDELITY_ALPHA:g}), "
            f"{s['equivalent']} of {n} equivalent within ±{EQUIVALENCE_MARGIN:g} points (TOST), "
            + distance_text(s["distance"], s["testable"]) + ", " + spread_text(s["spread"], s["spread_testable"])
            + "; " + floored_text(s["spread_floored"], s["spread_floored_testable"]))
