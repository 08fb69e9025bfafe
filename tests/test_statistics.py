"""The paper's claims tested with pingouin; the report rebuilt from saved results."""

import hashlib

import numpy as np
import pandas as pd
import pytest
from conftest import run_countgrid
from scipy import stats as scipy_stats

from countgrid import statistics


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


def test_omnibus_uses_games_howell_when_variances_differ():
    rng = np.random.default_rng(3)
    equal = frame_of({g: rng.normal(m, 2, 15) for g, m in (("a", 80), ("b", 85), ("c", 90))})
    unequal = frame_of({"a": rng.normal(80, 0.2, 15), "b": rng.normal(85, 8, 15), "c": rng.normal(90, 2, 15)})
    assert statistics.omnibus(equal, "counting")[0]["posthoc"] == "tukey"
    summary, pairs = statistics.omnibus(unequal, "counting")
    assert summary["posthoc"] == "games-howell" and len(pairs) == 3


def digest(folder):
    files = ["report.md", "stats.csv"] + [f"figures/{p.name}" for p in sorted((folder / "figures").iterdir())]
    return {f: hashlib.sha256((folder / f).read_bytes()).hexdigest() for f in files}


def test_the_report_command_regenerates_identical_files(tmp_path):
    run = tmp_path / "run"
    run_countgrid("+study=1", "repetitions=3", "test_sets=2", "train.sub_epochs=200", "store=null",
                  f"hydra.run.dir={run}", cwd=tmp_path)
    before = digest(run)
    assert {"figures/results.png", "figures/by_objects.png", "figures/loss_curves.png",
            "figures/robot_pointing.png"} <= set(before)
    for f in ["report.md", "stats.csv"]:
        (run / f).unlink()
    run_countgrid(str(run), cwd=tmp_path, module="countgrid.report")
    assert digest(run) == before
    report = (run / "report.md").read_text()
    assert "counting: 7 > 1" in report and "![results beside the paper](figures/results.png)" in report
    stats = pd.read_csv(run / "stats.csv")
    assert {"claim", "omnibus", "posthoc", "errors"} <= set(stats.kind)
