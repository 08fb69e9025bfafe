"""The agreement measures (countgrid.report.agreement, docs/agreement.md): the equivalence test from two summaries,
the distance, the spread distance, the fidelity line every report opens with, and the spread of a seed sweep."""

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir
from scipy import stats

from countgrid.config import CONF_DIR
from countgrid.report import agreement, sensitivity, statistics
from countgrid.report.__main__ import main as report_main
from countgrid.report.markdown import headline
from countgrid.runs import grid

MARGIN = agreement.EQUIVALENCE_MARGIN


def sample(mean: float, sd: float, n: int, seed: int) -> np.ndarray:
    """n scores whose mean and SD (ddof = 1) are exactly the given ones."""
    x = np.random.default_rng(seed).normal(size=n)
    return mean + sd * (x - x.mean()) / x.std(ddof=1)


@pytest.mark.parametrize("a, b", [((90.0, 5.0, 15), (90.3, 4.9, 15)), ((99.2, 1.2, 15), (98.6, 1.2, 15)),
                                  ((37.2, 2.9, 8), (34.2, 2.9, 15)), ((50.6, 9.0, 15), (87.9, 5.9, 15)),
                                  ((96.8, 2.8, 3), (92.0, 4.4, 15))])
def test_the_tost_p_from_two_summaries_is_pingouins_welch_tost_on_samples_with_those_summaries(a, b):
    import pingouin

    x, y = sample(*a, seed=1), sample(*b, seed=2)
    reference = pingouin.tost(x, y, bound=MARGIN, correction=True)["pval"].iloc[0]
    assert agreement.equivalence(*a, *b) == pytest.approx(reference, rel=1e-9)


def test_the_tost_p_is_the_larger_one_sided_welch_p_against_either_edge_of_the_margin():
    se = np.hypot(3.0 / np.sqrt(15), 4.0 / np.sqrt(12))
    df = se**4 / ((9 / 15) ** 2 / 14 + (16 / 12) ** 2 / 11)
    diff = 1.2
    lower, upper = stats.t.sf((diff + MARGIN) / se, df), stats.t.cdf((diff - MARGIN) / se, df)
    assert agreement.equivalence(51.2, 3.0, 15, 50.0, 4.0, 12) == pytest.approx(max(lower, upper), rel=1e-12)


def test_equal_means_with_many_repetitions_are_equivalent_and_a_difference_on_the_margin_is_a_coin_toss():
    assert agreement.equivalence(90, 5, 10_000, 90, 5, 10_000) < 1e-12
    for n in (15, 100, 10_000):
        assert agreement.equivalence(90 + MARGIN, 5, n, 90, 5, n) == pytest.approx(0.5, abs=1e-9)
    assert agreement.equivalence(90 + 2 * MARGIN, 5, 10_000, 90, 5, 10_000) > 1 - 1e-12


def test_the_tost_p_is_symmetric_and_grows_with_the_difference_and_the_spread():
    assert agreement.equivalence(91, 2, 15, 90, 3, 15) == pytest.approx(agreement.equivalence(90, 3, 15, 91, 2, 15))
    assert agreement.equivalence(91, 2, 15, 90, 3, 15) == pytest.approx(agreement.equivalence(89, 2, 15, 90, 3, 15))
    ps = [agreement.equivalence(90 + d, 2, 15, 90, 2, 15) for d in np.linspace(0, 2 * MARGIN, 9)]
    assert all(a < b for a, b in zip(ps, ps[1:]))
    spreads = [agreement.equivalence(91, s, 15, 90, s, 15) for s in (0.5, 1, 2, 4)]
    assert all(a < b for a, b in zip(spreads, spreads[1:]))  # a margin in points: scatter never helps


def test_the_tost_p_is_untestable_without_repetitions_or_variance():
    assert np.isnan(agreement.equivalence(100, 0, 15, 100, 0, 15))
    assert np.isnan(agreement.equivalence(90, 3, 1, 90, 3, 15))
    assert np.isnan(agreement.equivalence(np.nan, np.nan, 0, 90, 3, 15))


def test_the_margin_is_what_the_papers_design_can_show_for_its_median_published_sd():
    """The argument beside EQUIVALENCE_MARGIN: 80 % power, alpha 0.05, 15 a side, the median SD of the
    paper's 46 published values, to the whole point below."""
    sds = []
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        for overrides in (["+study='1'"], ["+study='2'", "gesture_pad=stay"], ["+study='2'", "gesture_pad=base"]):
            cfg = compose("config", overrides)
            sds += [sd for cell in grid.cells(cfg) for mean_sd in cell.paper.values() if mean_sd
                    for sd in mean_sd[1:]]
    assert len(sds) == 46
    n, df = statistics.PAPER_REPETITIONS, 2 * statistics.PAPER_REPETITIONS - 2
    design = (stats.t.ppf(0.95, df) + stats.t.ppf(0.90, df)) * np.median(sds) * np.sqrt(2 / n)
    assert np.floor(design) == MARGIN and agreement.EQUIVALENCE_ALPHA == 0.05


def fidelity(rows: list[tuple[float, float, int, float, float]]) -> pd.DataFrame:
    values = pd.DataFrame([{"value": f"v{i}", "gesture_pad": "stay", "cell": f"c{i}", "measure": "counting",
                            "mean": m, "sd": s, "n": n, "paper_mean": pm, "paper_sd": ps}
                           for i, (m, s, n, pm, ps) in enumerate(rows)])
    return statistics.fidelity(values)


ROWS = [(90.0, 5.0, 15, 90.3, 4.9), (46.2, 8.9, 15, 87.9, 5.9), (99.2, 1.2, 15, 98.6, 1.2),
        (100.0, 0.0, 15, 100.0, 0.0)]


def welch(m, s, n, pm, ps, pn=15):
    return stats.ttest_ind_from_stats(m, s, n, pm, ps, pn, equal_var=False)


def pingouin_tost(m, s, n, pm, ps, pn=15) -> float:
    """pingouin's Welch TOST on samples with the two summaries (the reference of the first test here)."""
    import pingouin

    result = pingouin.tost(sample(m, s, n, seed=1), sample(pm, ps, pn, seed=2), bound=MARGIN, correction=True)
    return result["pval"].iloc[0]


def integrated_spread_z(sd_a, n_a, sd_b, n_b) -> float:
    """The log SD ratio z from the sampling distribution itself: (n - 1) s^2 / sigma^2 is chi-squared on
    n - 1 degrees of freedom, so the bias and variance of log s^2 are integrals over scipy's chi2."""
    def moments(n):
        k = n - 1
        mean = stats.chi2(k).expect(lambda x: np.log(x / k))
        return mean, stats.chi2(k).expect(lambda x: (np.log(x / k) - mean) ** 2)

    (bias_a, var_a), (bias_b, var_b) = moments(n_a), moments(n_b)
    return (2 * np.log(sd_a) - bias_a - 2 * np.log(sd_b) + bias_b) / np.sqrt(var_a + var_b)


def test_each_fidelity_row_carries_its_squared_t_its_equivalence_and_its_spread_z():
    rows = ROWS + [(37.2, 2.9, 8, 34.2, 2.0)]  # and 8 repetitions of ours: each side's log variance its own bias
    f = fidelity(rows)
    for (m, s, n, pm, ps), (_, r) in zip(rows[:3] + rows[4:], f.drop(index=3).iterrows()):
        assert r.t2 == pytest.approx(welch(m, s, n, pm, ps).statistic ** 2, rel=1e-12)
        assert r.tost_p == pytest.approx(pingouin_tost(m, s, n, pm, ps), rel=1e-9)
        assert r.equivalent == (r.tost_p < 0.05)
        assert r.spread_z == pytest.approx(integrated_spread_z(s, n, ps, 15), rel=1e-6)
        assert r.spread_z2 == pytest.approx(r.spread_z ** 2, rel=1e-12)
    assert np.isnan(f.spread_z.iloc[3])
    assert np.isnan(f.t2.iloc[3]) and np.isnan(f.tost_p.iloc[3]) and not f.equivalent.iloc[3]


def test_the_distance_is_the_sum_of_squared_welch_t_over_the_testable_values():
    f = fidelity(ROWS)
    tests = [welch(m, s, n, pm, ps) for m, s, n, pm, ps in ROWS[:3]]
    assert agreement.distance(f) == pytest.approx(sum(w.statistic ** 2 for w in tests), rel=1e-12)
    assert np.isnan(agreement.distance(fidelity(ROWS[3:])))  # nothing testable: no distance, not a perfect 0
    spread = sum(integrated_spread_z(s, n, ps, 15) ** 2 for _, s, n, _, ps in ROWS[:3])
    assert [w.pvalue > 0.05 for w in tests] == [True, False, True]
    assert [pingouin_tost(*row) < 0.05 for row in ROWS[:3]] == [False, False, True]
    assert agreement.summary(f) == {"values": 4, "testable": 3, "indistinguishable": 2, "equivalent": 1,
                                    "distance": pytest.approx(agreement.distance(f)), "spread_testable": 3,
                                    "spread": pytest.approx(spread, rel=1e-6), "spread_floored_testable": 4,
                                    "spread_floored": pytest.approx(agreement.spread(f, "spread_z_floored"))}


@pytest.mark.parametrize("n_a, n_b", [(15, 15), (8, 15), (4, 30)])
def test_the_spread_z_of_two_samples_drawn_alike_is_standard_normal(n_a, n_b):
    """Pairs of normal samples with one SD: z centred on 0 with variance 1, whatever the two sizes (the log
    variance's bias and standard error are a sample size's own)."""
    rng = np.random.default_rng(7)
    z = np.array([agreement.spread_z(rng.normal(50, 4, n_a).std(ddof=1), n_a, rng.normal(80, 4, n_b).std(ddof=1), n_b)
                  for _ in range(20_000)])
    assert abs(z.mean()) < 0.03 and abs(z.var() - 1) < 0.05


def test_the_spread_z_grows_with_the_ratio_of_the_sds_either_way_and_is_untestable_without_one():
    zs = [agreement.spread_z(sd, 15, 2.0, 15) for sd in (0.5, 1, 2, 4, 8)]
    assert all(a < b for a, b in zip(zs, zs[1:])) and zs[2] == pytest.approx(0)
    assert agreement.spread_z(4.0, 15, 2.0, 15) == pytest.approx(-agreement.spread_z(1.0, 15, 2.0, 15))
    assert np.isnan(agreement.spread_z(0.0, 15, 2.0, 15)) and np.isnan(agreement.spread_z(2.0, 1, 2.0, 15))
    assert np.isnan(agreement.spread_z(np.nan, 0, 2.0, 15))


def test_the_floored_spread_z_is_bounded_at_the_ceiling_where_todays_explodes_and_equal_away_from_it():
    """docs/agreement.md: our SD at a ceiling cell falling towards 0 (all but one repetition at 100) sends
    the log SD ratio's z to minus infinity; floored at one test response (0.2 points) it stops at the
    floor's z, and an SD of 0 is testable. Away from the ceiling, both SDs above the floor, the two agree."""
    paper = (96.9, 1.6)  # condition 6's counting
    sds = [0.15, 0.08, 0.01, 1e-6]
    today = [agreement.spread_z(sd, 15, paper[1], 15) for sd in sds]
    floored = [agreement.floored_spread_z(sd, 15, paper[1], 15) for sd in sds]
    at_floor = agreement.spread_z(agreement.SD_FLOOR, 15, paper[1], 15)
    assert all(a > b for a, b in zip(today, today[1:])) and today[-1] ** 2 > 1000  # grows without bound
    assert floored == pytest.approx([at_floor] * len(sds)) and at_floor ** 2 < 60
    assert agreement.floored_spread_z(0.0, 15, paper[1], 15) == pytest.approx(at_floor)
    assert np.isnan(agreement.spread_z(0.0, 15, paper[1], 15))
    for sd in (0.2, 0.5, 2.1, 5.0, 11.7):
        floored_z, z = agreement.floored_spread_z(sd, 15, paper[1], 15), agreement.spread_z(sd, 15, paper[1], 15)
        assert floored_z == pytest.approx(z)
    assert np.isnan(agreement.floored_spread_z(np.nan, 0, 2.0, 15))
    assert np.isnan(agreement.floored_spread_z(0.0, 1, 2.0, 15))  # one repetition: no spread at all
    f = fidelity([(99.0, 2.1, 15, *paper), (99.96, 0.08, 15, *paper)])  # seed 0's condition 6, then seed 1's
    assert f.spread_z_floored.iloc[0] == pytest.approx(f.spread_z.iloc[0])
    assert agreement.spread(f, "spread_z_floored") < agreement.spread(f) / 1.5


def test_a_spread_widened_past_the_papers_lowers_the_distance_and_raises_the_spread_distance():
    """The distance's weakness (docs/agreement.md): our repetitions scattering more shrink every t. A
    ceiling value as the paper has it, 96.9 (1.6), against ours at 99.0 with our SD widened from 2.1: the
    distance falls all the way, the spread distance rises, and their sum rises past the narrow one's."""
    rows = [fidelity([(99.0, sd, 15, 96.9, 1.6)]) for sd in (2.1, 3.0, 5.0)]
    distances, spreads = [agreement.distance(f) for f in rows], [agreement.spread(f) for f in rows]
    assert distances[0] > distances[1] > distances[2]
    assert spreads[0] < spreads[1] < spreads[2]
    assert distances[2] + spreads[2] > distances[0] + spreads[0]


def test_the_distance_moves_continuously_where_the_count_jumps():
    """Our mean walked across the point where Welch's p crosses 0.05: the count drops by a whole value
    there, while the distance takes the same small step as at the points beside it."""
    means = np.linspace(92, 96, 101)
    tables = [fidelity([(m, 4.0, 15, 90.0, 4.0)]) for m in means]
    counts = np.array([agreement.summary(t)["indistinguishable"] for t in tables])
    steps = np.diff([agreement.distance(t) for t in tables])
    assert counts[0] == 1 and counts[-1] == 0
    jump = int(np.flatnonzero(np.diff(counts))[0])
    assert np.all(steps > 0) and steps[jump] == pytest.approx((steps[jump - 1] + steps[jump + 1]) / 2, rel=1e-3)
    assert steps[jump] < 0.2  # against the count's step of 1


def test_the_report_headline_carries_the_count_the_equivalences_and_the_distance():
    f = fidelity(ROWS)
    claims = pd.DataFrame({"verdict": ["reproduced", "not reproduced"]})
    text = headline(f, claims)
    distance = agreement.distance(f)
    spread, floored = agreement.spread(f), agreement.spread(f, "spread_z_floored")
    assert text.startswith(f"**2 of 4 published values indistinguishable (Welch p > 0.05), 1 of 4 equivalent "
                           f"within ±{MARGIN:g} points (TOST), distance {distance:.1f} (sum of squared Welch t "
                           f"over 3 values), spread distance {spread:.1f} (sum of squared log SD ratio z over 3 "
                           f"values); floored {floored:.1f} (SDs floored at 0.2 points, over 4 values)**")
    assert text.endswith("**1 of 2 claims reproduced**")
    assert agreement.line(f) in text


def sweep_table(indistinguishable: list[int], equivalent: list[int], distance: list[float],
                settings: list[str]) -> pd.DataFrame:
    """sensitivity.table's rows for groups with these figures (12 published values each)."""
    rows = [{"setting": s, "indistinguishable": i, "equivalent": e, "distance": d, "testable": 12,
             "spread": d / 2, "spread_testable": 12, "published": 12}
            for s, i, e, d in zip(settings, indistinguishable, equivalent, distance)]
    return pd.DataFrame([{"setting": "paper"}] + rows)


def test_the_spread_over_seeds_gives_the_first_seeds_figures_then_their_range_and_mean():
    table = sweep_table([4, 8, 3, 6, 5], [3, 2, 4, 3, 3], [123.4, 80.0, 150.25, 99.0, 110.0],
                        [f"seed={k}" for k in range(5)])
    text = "\n".join(sensitivity.spread(table, ["seed"]))
    assert "- published values indistinguishable (Welch p > 0.05): 4 of 12 at seed=0; 3 to 8 of 12 over 5 seeds " \
           "(mean 5.2)" in text
    assert f"- equivalent within ±{MARGIN:g} points (TOST): 3 of 12 at seed=0; 2 to 4 of 12 over 5 seeds (mean 3.0)" \
           in text
    assert "- distance (sum of squared Welch t over the testable values): 123.4 at seed=0; 80.0 to 150.2 over 5 " \
           "seeds (mean 112.5)" in text
    assert "- spread distance (sum of squared log SD ratio z over the values with a spread): 61.7 at seed=0; 40.0 " \
           "to 75.1 over 5 seeds (mean 56.3)" in text


def test_another_sweep_gets_the_range_over_its_settings_and_a_single_setting_none():
    table = sweep_table([5, 8], [1, 2], [40.0, 20.0], ["gestures.scale=0.5", "gestures.scale=0.75"])
    text = "\n".join(sensitivity.spread(table, ["gestures.scale"]))
    assert "## Spread over the settings" in text and " at gestures.scale" not in text
    assert "5 to 8 of 12 over the 2 settings (mean 6.5)" in text
    assert sensitivity.spread(table.iloc[:2], ["gestures.scale"]) == []


def test_a_sweep_of_the_seed_and_a_reading_gets_the_spread_over_the_seeds_of_each_reading():
    settings = [f"reading={r}, seed={k}" for r in ("spec", "inferred") for k in range(3)]
    table = sweep_table([4, 6, 5, 8, 9, 7], [1, 1, 1, 2, 3, 2], [30.0, 20.0, 25.0, 10.0, 5.0, 9.0], settings)
    table["reading"] = [None] + [s.split(",")[0].split("=")[1] for s in settings]
    text = "\n".join(sensitivity.spread(table, ["reading", "seed"]))
    spec, inferred = text.split("reading=spec:")[1].split("reading=inferred:")
    assert "4 of 12 at seed=0; 4 to 6 of 12 over 3 seeds (mean 5.0)" in spec
    assert "8 of 12 at seed=0; 7 to 9 of 12 over 3 seeds (mean 8.0)" in inferred
    assert "10.0 at seed=0; 5.0 to 10.0 over 3 seeds (mean 8.0)" in inferred


@pytest.mark.slow_ci
@pytest.mark.slow  # a real sweep of the made-up tables' spread tests above (a multirun and its report)
def test_a_seed_sweep_reports_the_spread_of_the_count_and_the_distance_over_the_seeds(tmp_path, app):
    """`python -m countgrid -m ... seed=0,1` then `python -m countgrid.report <multirun dir>`."""
    multi = tmp_path / "multi"
    app("-m", "condition=c3", "seed=0,1", "debug=smoke", "n_jobs=1", f"hydra.sweep.dir={multi}")
    report_main([str(multi)])
    table = pd.read_csv(multi / "sensitivity.csv")
    assert list(table.setting) == ["paper", "seed=0", "seed=1"]
    # the seed written as the whole number it is, blank in the paper's row
    assert [line.split(",")[1] for line in (multi / "sensitivity.csv").read_text().splitlines()[1:]] == ["", "0", "1"]
    seeds = table.iloc[1:]
    for _, row in seeds.iterrows():
        f = pd.read_csv(multi / row.setting / "fidelity.csv")
        summary = agreement.summary(f)  # sensitivity.csv carries these of the run's summary (not the floored spread)
        carried = ("testable", "indistinguishable", "equivalent", "distance", "spread", "spread_testable")
        assert summary["values"] == 2
        assert {k: summary[k] for k in carried} == {k: pytest.approx(row[k], nan_ok=True) for k in carried}
    text = (multi / "sensitivity.md").read_text()
    count, first = seeds.indistinguishable.astype(int), seeds.iloc[0]
    assert (f"- published values indistinguishable (Welch p > 0.05): {int(first.indistinguishable)} of 2 at "
            f"seed=0; {count.min()} to {count.max()} of 2 over 2 seeds (mean {count.mean():.1f})") in text
    d = seeds.distance
    assert (f"- distance (sum of squared Welch t over the testable values): {first.distance:.1f} at seed=0; "
            f"{d.min():.1f} to {d.max():.1f} over 2 seeds (mean {d.mean():.1f})") in text
    second = seeds.iloc[1]
    assert (f"| seed=1 | {int(second.indistinguishable)} of 2 | {int(second.equivalent)} of 2 | "
            f"{second.distance:.1f} |") in text
