"""The paper's claims tested with pingouin; the report rebuilt from saved results."""

import hashlib
import shutil

import numpy as np
import pandas as pd
import pytest
from scipy import stats as scipy_stats

from countgrid.report import agreement, statistics
from countgrid.report.build import TABLES as KINDS

TABLES = ["report.md", "fidelity.csv", *KINDS.values()]  # what the report command writes beside figures/


def frame_of(groups: dict[str, np.ndarray]) -> pd.DataFrame:
    rows = [{"cell": name, "counting": v, "diverged": False} for name, values in groups.items() for v in values]
    return pd.DataFrame(rows)


def claim(expect, alpha=0.001, a="x", b="y"):
    return {"id": "t", "text": "t", "measure": "counting", "a": {"cell": a}, "b": {"cell": b},
            "expect": expect, "alpha": alpha}


def test_anova_equals_scipy_f_oneway():
    rng = np.random.default_rng(0)
    a, b = rng.normal(90, 5, 15), rng.normal(93, 4, 15)
    ours = statistics.anova(pd.Series(a), pd.Series(b))
    reference = scipy_stats.f_oneway(a, b)
    assert ours["F"] == pytest.approx(reference.statistic, rel=1e-9)
    assert ours["p"] == pytest.approx(reference.pvalue, rel=1e-9)


def test_a_clear_effect_is_reproduced_and_no_effect_is_not():
    rng = np.random.default_rng(1)
    frame = frame_of({"x": rng.normal(98, 1, 15), "y": rng.normal(85, 5, 15), "z": rng.normal(85, 5, 15)})
    results = statistics.test_claims(frame, [claim("greater"), claim("greater", a="z", b="y"),
                                             claim("same", 0.05, a="z", b="y"), claim("same", 0.05)])
    assert list(results.verdict) == ["reproduced", "not reproduced", "reproduced", "not reproduced"]


def test_the_direction_counts_for_greater():
    rng = np.random.default_rng(2)
    frame = frame_of({"x": rng.normal(80, 1, 15), "y": rng.normal(95, 1, 15)})
    assert statistics.test_claims(frame, [claim("greater")]).verdict[0] == "not reproduced"
    assert statistics.test_claims(frame, [claim("differ")]).verdict[0] == "reproduced"


def test_a_claim_on_a_cell_not_run_is_not_testable():
    frame = frame_of({"x": np.arange(15.0)})
    assert statistics.test_claims(frame, [claim("greater", b="missing")]).verdict[0] == "not testable"


def test_diverged_repetitions_are_left_out():
    frame = frame_of({"x": np.full(15, 99.0) + np.arange(15) * 0.01, "y": np.full(15, 50.0) + np.arange(15) * 0.01})
    frame.loc[frame.cell == "x", "diverged"] = [True] * 14 + [False]
    result = statistics.test_claims(frame, [claim("greater")])
    assert result.n_a[0] == 1 and result.verdict[0] == "not testable"


def test_a_users_claim_is_reported_as_theirs_and_the_papers_as_the_papers():
    """A study's own claim (source: user, the schema's default) is not the paper's: claims.csv says whose it is
    and gives no paper_result; the report calls it "your claim" under "Your claims"."""
    from countgrid.report.markdown import claims_heading, claims_markdown

    rng = np.random.default_rng(3)
    frame = frame_of({"x": rng.normal(98, 1, 15), "y": rng.normal(85, 5, 15)})
    mine, papers = {**claim("same", 0.05), "source": "user"}, {**claim("greater"), "source": "paper"}
    results = statistics.test_claims(frame, [mine])
    assert list(results.source) == ["user"] and results.paper_result[0] == ""
    text = claims_markdown(results)
    assert "| t | your claim: n.s. |" in text and "paper:" not in text
    assert claims_heading(results) == "Your claims"
    both = statistics.test_claims(frame, [mine, papers])
    assert "| t | paper: p < 0.001 |" in claims_markdown(both)
    assert claims_heading(both) == "Claims: the paper's and yours"
    assert claims_heading(statistics.test_claims(frame, [papers])) == "The paper's claims"


def test_omnibus_uses_games_howell_when_variances_differ():
    rng = np.random.default_rng(3)
    equal = frame_of({g: rng.normal(m, 2, 15) for g, m in (("a", 80), ("b", 85), ("c", 90))})
    unequal = frame_of({"a": rng.normal(80, 0.2, 15), "b": rng.normal(85, 8, 15), "c": rng.normal(90, 2, 15)})
    assert statistics.omnibus(equal, "counting")[0]["posthoc"] == "tukey"
    summary, pairs = statistics.omnibus(unequal, "counting")
    assert summary["posthoc"] == "games-howell" and len(pairs) == 3
    assert statistics.omnibus(equal, "counting")[0]["anova"] == "anova" and summary["anova"] == "welch"


def test_an_omnibus_with_a_cell_without_variance_falls_back_to_the_classic_anova_and_says_so():
    rng = np.random.default_rng(5)
    frame = frame_of({"a": np.full(15, 100.0), "b": rng.normal(85, 8, 15), "c": rng.normal(90, 2, 15)})
    summary, pairs = statistics.omnibus(frame, "counting")
    assert summary["anova"].startswith("anova (Welch undefined") and summary["posthoc"] == "games-howell"
    assert np.isfinite(summary["F"]) and len(pairs) == 3


def test_the_welch_omnibus_follows_welchs_formula():
    # Welch (1951): F = [sum w (m - m')^2 / (k - 1)] / [1 + 2 (k - 2) / (k^2 - 1) L], w = n / s^2,
    # m' = sum w m / sum w, L = sum (1 - w / sum w)^2 / (n - 1); denominator df (k^2 - 1) / (3 L)
    rng = np.random.default_rng(4)
    groups = {"a": rng.normal(80, 0.3, 15), "b": rng.normal(84, 9, 12), "c": rng.normal(90, 3, 15)}
    summary, _ = statistics.omnibus(frame_of(groups), "counting")
    n = np.array([len(v) for v in groups.values()])
    m = np.array([v.mean() for v in groups.values()])
    w = n / np.array([v.var(ddof=1) for v in groups.values()])
    k, mw = len(n), (w * m).sum() / w.sum()
    lam = ((1 - w / w.sum()) ** 2 / (n - 1)).sum()
    F = ((w * (m - mw) ** 2).sum() / (k - 1)) / (1 + 2 * (k - 2) / (k**2 - 1) * lam)
    assert summary["anova"] == "welch"
    assert summary["F"] == pytest.approx(F, rel=1e-9)
    assert summary["p"] == pytest.approx(scipy_stats.f.sf(F, k - 1, (k**2 - 1) / (3 * lam)), rel=1e-6)


def test_welch_from_summaries_follows_the_textbook_formula():
    # Welch (1947): t = (m1 - m2) / sqrt(s1^2/n1 + s2^2/n2), Welch-Satterthwaite degrees of freedom
    m1, s1, n1, m2, s2, n2 = 88.5, 7.0, 15, 90.3, 4.9, 15
    se2 = s1**2 / n1 + s2**2 / n2
    t = (m1 - m2) / np.sqrt(se2)
    df = se2**2 / ((s1**2 / n1) ** 2 / (n1 - 1) + (s2**2 / n2) ** 2 / (n2 - 1))
    assert statistics.welch(m1, s1, n1, m2, s2, n2) == pytest.approx((t, 2 * scipy_stats.t.sf(abs(t), df)), rel=1e-9)


def test_welch_is_untestable_without_variance_or_repetitions():
    assert np.isnan(statistics.welch(100, 0, 15, 100, 0, 15)[1])
    assert np.isnan(statistics.welch(90, 3, 1, 90, 3, 15)[1])


def test_fidelity_verdicts():
    values = pd.DataFrame([{"value": "close", "mean": 90.0, "sd": 5.0, "n": 15, "paper_mean": 90.3, "paper_sd": 4.9},
                           {"value": "far", "mean": 46.2, "sd": 8.9, "n": 15, "paper_mean": 87.9, "paper_sd": 5.9},
                           {"value": "flat", "mean": 100.0, "sd": 0.0, "n": 15, "paper_mean": 100.0, "paper_sd": 0.0},
                           # a value the run does not make (no such cell): nothing to test, not an error
                           {"value": "missing", "mean": np.nan, "sd": np.nan, "n": np.nan, "paper_mean": 45.3,
                            "paper_sd": 4.0}])
    f = statistics.fidelity(values)
    assert list(f.verdict) == ["indistinguishable", "differs", "not testable", "not testable"]
    assert np.isnan(f.tost_p.iloc[3]) and not f.equivalent.iloc[3]
    assert f["diff"].iloc[1] == pytest.approx(46.2 - 87.9) and (f.paper_n == 15).all()


def digest(folder):
    figures = [f"figures/{p.name}" for p in sorted((folder / "figures").iterdir())]
    files = [f for f in TABLES if (folder / f).exists()] + figures
    return {f: hashlib.sha256((folder / f).read_bytes()).hexdigest() for f in files}


def test_the_report_command_regenerates_identical_files(tmp_path, app):
    from countgrid.report.__main__ import main as report_main

    run = tmp_path / "run"
    app("+study=1", "repetitions=3", "test_sets=2", "train.sub_epochs=200", "store=null", f"hydra.run.dir={run}")
    before = digest(run)
    assert {"figures/results.png", "figures/by_objects.png", "figures/loss_curves.png",
            "figures/robot_pointing.png"} <= set(before)
    for f in TABLES:
        (run / f).unlink(missing_ok=True)
    shutil.rmtree(run / "figures")  # every figure drawn again, not found where the run left it
    report_main([str(run)])
    assert digest(run) == before
    report = (run / "report.md").read_text()
    fidelity = pd.read_csv(run / "fidelity.csv")
    assert len(fidelity) == 12  # Table I: 7 counting and 5 gesture values
    for _, r in fidelity.iterrows():
        welch = scipy_stats.ttest_ind_from_stats(r["mean"], r.sd, r.n, r.paper_mean, r.paper_sd, r.paper_n,
                                                 equal_var=False)
        assert r.p == pytest.approx(welch.pvalue, rel=1e-12) and r.n == 3
    same = int((fidelity.verdict == "indistinguishable").sum())
    assert report.splitlines()[2].startswith(f"**{same} of 12 published values indistinguishable (Welch p > 0.05), ")
    assert f"**{agreement.line(fidelity)}**" in report.splitlines()[2]
    assert "claims reproduced**" in report.splitlines()[2]
    assert "counting: 7 > 1" in report and "![results beside the paper](figures/results.png)" in report
    claims, omnibus, posthoc = (pd.read_csv(run / f) for f in ("claims.csv", "omnibus.csv", "posthoc.csv"))
    assert len(claims) == 5 and set(claims.verdict) <= {"reproduced", "not reproduced", "not testable"}
    assert set(omnibus.measure) == {"counting", "gestures"} and set(posthoc.measure) <= set(omnibus.measure)
    # Tukey's or Games-Howell's pairs of every cell of each measure's omnibus test
    for m, groups in zip(omnibus.measure, omnibus.groups):
        assert (posthoc.measure == m).sum() == groups * (groups - 1) // 2
    errors = pd.read_csv(run / "counting_errors.csv").set_index("cell")
    kinds = [c for c in errors.columns if c.endswith("_pct") and c != "incorrect_pct"]
    wrong = errors[errors.incorrect_pct > 0]
    assert np.allclose(wrong[kinds].sum(axis=1), 100)  # the kinds share out the incorrect responses


class FakeRun:
    def __init__(self, **settings):
        self.settings = settings
        self.overrides = [f"{k}={v}" for k, v in settings.items()]

    def setting(self, key):
        return self.settings.get(key)


def test_jobs_differing_only_in_padding_and_study_are_one_group():
    from countgrid.report import sensitivity
    runs = [FakeRun(**{"+study": s, "gesture_pad": p, "reading": r})
            for s, p, r in [("1", "stay", "spec"), ("2", "stay", "spec"), ("2", "base", "spec"),
                            ("1", "stay", "inferred"), ("2", "stay", "inferred"), ("2", "base", "inferred")]]
    for run in runs:  # the study is read back as Hydra's choice `study`
        run.settings["study"] = run.settings.pop("+study")
    swept, groups = sensitivity.groups(runs)
    assert swept == ["reading"] and list(groups) == ["reading=spec", "reading=inferred"]
    assert [len(g) for g in groups.values()] == [3, 3]
    assert sensitivity.groups(runs[:3]) == ([], {"": runs[:3]})


def test_groups_of_a_numeric_sweep_are_ordered_by_its_value():
    from countgrid.report import sensitivity
    runs = [FakeRun(**{"gestures.scale": v}) for v in (1.0, 0.5, 0.75)]
    assert list(sensitivity.groups(runs)[1]) == ["gestures.scale=0.5", "gestures.scale=0.75", "gestures.scale=1.0"]


def test_where_results_are_stored_or_how_many_workers_ran_them_is_no_setting_to_compare():
    from countgrid.report import sensitivity
    runs = [FakeRun(**{"store": store, "n_jobs": n, "reading": r})
            for store, n, r in [("a.sqlite", 2, "spec"), ("b/", 4, "spec"), ("a.sqlite", 2, "inferred")]]
    swept, groups = sensitivity.groups(runs)
    assert swept == ["reading"] and [len(g) for g in groups.values()] == [2, 1]
