"""`python -m countgrid.fit`: a search over the paper's open choices, fitted on some published values and
judged on held-out ones it never sees (docs/fit.md)."""

import json
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import time

import pandas as pd
import pytest

from countgrid.fit import folds as split
from countgrid.fit import trial
from tests.conftest import ROOT, in_process, run_countgrid

TINY = ["repetitions=2", "test_sets=2", "train.sub_epochs=60", "n_jobs=2"]
WINDOW = "scoring.gesture_window"


def fit_args(tmp_path, *more: str, run: str = "run") -> list[str]:
    return ["fit=scoring", f"fit.only=[{WINDOW}]", *TINY, f"store={tmp_path / 'store.sqlite'}",
            f"fit.storage={tmp_path / 'fit.journal'}", f"hydra.run.dir={tmp_path / run}", *more]


@pytest.fixture(scope="module")
def searched(tmp_path_factory):
    """One search of the scoring space over tiny trainings of the paper's three runs, run in this process."""
    tmp = tmp_path_factory.mktemp("fit")
    with pytest.MonkeyPatch.context() as mp:
        in_process(mp, tmp)(*fit_args(tmp), module="countgrid.fit")
    return tmp


def frame(path):
    return pd.read_csv(path / "fit.csv")


def test_every_point_of_a_small_space_is_a_trial_and_a_scoring_choice_trains_nothing(searched):
    f = frame(searched / "run")
    trials = f[f["mode"] == "search"].sort_values("trial")
    assert sorted(trials.scoring_gesture_window) == ["all", "n_plus_1", "pointing"]
    first, later = trials.iloc[0], trials.iloc[1:]
    assert first.networks_trained > 0  # the paper's networks, trained once
    # every other trial only scores the stored networks again under its scoring rules
    assert (later.networks_trained == 0).all() and (later.networks_rescored > 0).all()


def test_the_objective_is_the_fitted_distance_plus_the_penalty_per_moved_dimension(searched):
    f = frame(searched / "run")
    trials = f[f["mode"] == "search"]
    assert (trials.objective == trials.fit_distance + 2.0 * trials.k).all()
    assert (trials.fit_values == 12).all()  # Table I
    assert (trials.held_out_values == 29).all()  # Tables II and III less the five values Table I prints too


def test_the_report_names_the_chosen_trial_beside_the_readings(searched):
    text = (searched / "run" / "fit.md").read_text()
    assert "### The chosen trial, judged on the held-out values" in text
    assert "reading: inferred" in text and "reading: spec" in text
    assert "pretrained_lr.recite=no_pretraining" in text  # the inferred reading's training key
    assert (searched / "run" / "fit.png").stat().st_size > 0
    assert "](fit_forest.png)" in text and (searched / "run" / "fit_forest.png").stat().st_size > 0
    chosen = json.loads((searched / "run" / "fit.json").read_text())["chosen"]
    assert list(chosen) == ["fit I"]


def test_a_rerun_resumes_from_the_storage_and_runs_no_trial_again(searched, monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("a trial ran again")

    monkeypatch.setattr(trial, "evaluate", refuse)
    in_process(monkeypatch, searched)(*fit_args(searched, run="again"), module="countgrid.fit")
    before, after = frame(searched / "run"), frame(searched / "again")
    assert len(after) == len(before)
    pd.testing.assert_series_equal(before.objective, after.objective)


def test_a_repeated_trial_of_a_screen_is_taken_from_the_storage(searched, monkeypatch):
    monkeypatch.setattr(trial, "evaluate", lambda *a, **k: pytest.fail("a repeated trial ran again"))
    in_process(monkeypatch, searched)(*fit_args(searched, "fit.mode=screen", run="screen"), module="countgrid.fit")
    screen = frame(searched / "screen")
    screen = screen[screen["mode"] == "screen"]
    assert len(screen) == 3 and (screen.networks_trained == 0).all()


def test_judged_on_the_chosen_trial_alone_a_trial_runs_only_what_its_fitted_values_need(searched, monkeypatch):
    """fit.judge=chosen: the trials run Study 1 alone (Table I's values); the chosen trial and the readings
    are then judged on the held-out values, which need Study 2 under both paddings."""
    seen, real = [], trial.evaluate

    def spy(runs, *args, **kwargs):
        seen.append([r.label for r in runs])
        return real(runs, *args, **kwargs)

    monkeypatch.setattr(trial, "evaluate", spy)
    args = [a if not a.startswith("fit.storage=") else f"fit.storage={searched / 'chosen.journal'}"
            for a in fit_args(searched, "fit.judge=chosen", run="chosen")]
    in_process(monkeypatch, searched)(*args, module="countgrid.fit")
    f = frame(searched / "chosen")
    trials = f[f["mode"] == "search"]
    assert seen[:3] == [["study 1 (stay)"]] * 3
    assert all(len(runs) == 3 for runs in seen[3:])  # the chosen trial's and the readings' every run
    judged = trials[trials.held_out_values.notna()]
    best = trials.loc[trials.objective.idxmin()]
    # the chosen trial, and a trial that is one of the readings (the spec reading: the readings are judged)
    assert best.name in judged.index and set(judged.moved) <= {best.moved, "(spec reading)"}
    assert len(judged) < len(trials) and (judged.held_out_values == 29).all()
    assert "not judged (fit.judge=chosen)" in (searched / "chosen" / "fit.md").read_text()
    # the counts are written as counts, left empty where a trial was not judged (not 29.0)
    header, row = (line.split(",") for line in (searched / "chosen" / "fit.csv").read_text().splitlines()[:2])
    assert not any("." in row[header.index(c)] for c in ("trial", "held_out_values", "fit_indistinguishable"))


@pytest.fixture(scope="module")
def seeded(searched):
    """The search above at seed 1 alone, then at seeds 0 and 1 (fit.seeds=[0,1]), both seeds' networks then
    stored."""
    with pytest.MonkeyPatch.context() as mp:
        run = in_process(mp, searched)
        run(*fit_args(searched, "seed=1", run="seed1"), module="countgrid.fit")
        run(*fit_args(searched, "fit.seeds=[0,1]", run="seeds"), module="countgrid.fit")
    return searched


def test_over_several_seeds_a_trials_figures_are_the_means_of_its_figures_at_each_seed(seeded):
    """fit.seeds=[0,1]: every trial trained and judged at both seeds, its objective the mean of its fitted
    distance at each (seed 0's is the search above, seed 1's a search of its own) plus the penalty."""
    searched = seeded
    by_seed = [frame(searched / r).set_index(["mode", WINDOW.replace(".", "_")]) for r in ("run", "seed1")]
    both = frame(searched / "seeds").set_index(["mode", WINDOW.replace(".", "_")])
    assert len(both) == len(by_seed[0]) and (both.loc["search"].networks_trained == 0).all()  # both seeds stored
    for column in ("fit_distance", "held_out_distance", "fit_indistinguishable", "held_out_equivalent"):
        mean = (by_seed[0][column] + by_seed[1][column]) / 2
        pd.testing.assert_series_equal(both[column].astype(float), mean.astype(float).loc[both.index],
                                       check_names=False)
    trials = both.loc["search"]
    assert (trials.objective == trials.fit_distance + 2.0 * trials.k).all()
    assert "trained and judged at seeds 0, 1" in (searched / "seeds" / "fit.md").read_text()


def test_fit_csv_carries_each_seeds_figures_beside_their_mean(seeded, monkeypatch):
    """Per seed, fit_<figure>_seed_<seed> and held_out_<figure>_seed_<seed>: each the figure of the search
    run at that seed alone, and their mean the mean column; made from the values stored per seed, so a
    rerun that takes every trial from the storage has them too. A one-seed fit has its seed's columns."""
    monkeypatch.setattr(trial, "evaluate", lambda *a, **k: pytest.fail("a stored trial ran again"))
    in_process(monkeypatch, seeded)(*fit_args(seeded, "fit.seeds=[0,1]", run="seeds_again"), module="countgrid.fit")
    key = ["mode", WINDOW.replace(".", "_")]
    alone = {seed: frame(seeded / r).set_index(key) for seed, r in ((0, "run"), (1, "seed1"))}
    for run in ("seeds", "seeds_again"):
        both = frame(seeded / run).set_index(key)
        for side in ("fit", "held_out"):
            for figure in ("indistinguishable", "equivalent", "distance", "spread", "spread_floored"):
                columns = [f"{side}_{figure}_seed_{seed}" for seed in (0, 1)]
                for seed, column in zip((0, 1), columns):  # a seed's figure: that seed's search's
                    pd.testing.assert_series_equal(both[column].astype(float), alone[seed].loc[both.index][
                        f"{side}_{figure}"].astype(float), check_names=False)
                pd.testing.assert_series_equal(both[columns].astype(float).mean(axis=1),
                                               both[f"{side}_{figure}"].astype(float), check_names=False)
    from tests.test_outputs import assert_documented

    for run in ("run", "seeds"):  # every column in docs/outputs.md's codebook, of its documented type
        assert_documented(frame(seeded / run), "fit.csv", pd.read_csv(seeded / run / "fit.csv", dtype=str,
                                                                     keep_default_na=False))
    assert "fit_distance_seed_0" in alone[0] and "fit_distance_seed_1" not in alone[0]
    assert (alone[0].fit_distance_seed_0 == alone[0].fit_distance).all()
    assert not alone[0].fit_indistinguishable_seed_0.astype(str).str.contains(".", regex=False).any()


def test_a_candidate_beats_the_spec_reading_only_if_it_is_below_it_at_every_seed():
    """A screen's candidate is taken (judged on the held-out values, searched by screen_then_search) when its
    objective is below the spec reading's at each seed: one ahead on the mean over the seeds alone is not."""
    from types import SimpleNamespace

    from countgrid.fit.space import Dimension, beating, helping

    dims = [Dimension(WINDOW, "scoring", (1, 2), "n_plus_1", ("n_plus_1", "pointing", "all"), (("", ""),) * 3),
            Dimension("train.loss", "training", (1, 2), "sum", ("sum", "mean"), (("", ""),) * 2)]
    spec = {WINDOW: "n_plus_1", "train.loss": "sum"}
    scores = {"spec": [100.0, 50.0], "pointing": [90.0, 49.0], "all": [10.0, 60.0], "mean": [99.0, 51.0],
              "both": [1.0, 1.0]}  # "all": far ahead on the mean, behind at seed 1
    trials = [SimpleNamespace(name="spec", params=spec),
              SimpleNamespace(name="pointing", params={**spec, WINDOW: "pointing"}),
              SimpleNamespace(name="all", params={**spec, WINDOW: "all"}),
              SimpleNamespace(name="mean", params={**spec, "train.loss": "mean"}),
              SimpleNamespace(name="both", params={WINDOW: "pointing", "train.loss": "mean"})]  # not a candidate
    better = beating(trials, dims, lambda t: scores[t.name])
    assert [t.name for t in better] == ["pointing"]
    (kept,) = helping(better, dims)
    assert (kept.key, kept.values) == (WINDOW, ("n_plus_1", "pointing"))
    # one seed: the objective's own comparison
    assert [t.name for t in beating(trials, dims, lambda t: scores[t.name][:1])] == ["pointing", "all", "mean"]
    assert beating(trials[1:], dims, lambda t: scores[t.name]) == []  # no spec reading among them: nothing beats it


def test_under_judge_chosen_every_candidate_that_beats_the_spec_reading_is_judged_and_drawn(seeded, monkeypatch):
    """fit.mode=screen fit.judge=chosen over seeds 0 and 1: the held-out values are made for the chosen trial
    and for every candidate that beats the spec reading at both seeds, each marked in fit.csv, listed in
    fit.md beside the chosen trial and drawn in fit_forest.png; fit.mode=screen_then_search searches them.
    Which candidates beat it is set here (`pointing` and `every_unit` at both seeds, `all` at seed 0 alone:
    the rule is the test above's); the objective it compares, seed by seed, is the real one."""
    from countgrid.fit import search as fit
    from countgrid.fit.space import beating
    from countgrid.report import forest

    rule, per_seed = "scoring.word_rule", {}
    set_here = {"(spec reading)": [10.0, 10.0], f"{WINDOW}=pointing": [5.0, 5.0], f"{rule}=every_unit": [5.0, 9.0],
                f"{WINDOW}=all": [5.0, 20.0]}

    def moved(t) -> str:
        return "; ".join(f"{k}={v}" for k, v in t.params.items() if v not in ("n_plus_1", "most_active")) \
            or "(spec reading)"

    def rigged(trials, dims, scores):
        per_seed.update({moved(t): scores(t) for t in trials})
        return beating(trials, dims, lambda t: set_here[moved(t)])

    drawn, store = [], seeded / "beating.sqlite"
    monkeypatch.setattr(fit, "beating", rigged)
    monkeypatch.setattr(forest, "draw", lambda marks, *a, **k: drawn.extend(marks) or True)
    shutil.copyfile(seeded / "store.sqlite", store)  # its new scores kept out of the store a prune test reads
    run = in_process(monkeypatch, seeded)
    ours = {"fit.storage=": f"fit.storage={seeded / 'beating.journal'}", "fit.only=": f"fit.only=[{WINDOW},{rule}]",
            "store=": f"store={store}"}
    for mode in ("screen", "screen_then_search"):
        args = [next((v for k, v in ours.items() if a.startswith(k)), a)
                for a in fit_args(seeded, f"fit.mode={mode}", "fit.judge=chosen", "fit.seeds=[0,1]", run=mode)]
        run(*args, module="countgrid.fit")
    f = frame(seeded / "screen").set_index("moved")
    screen = f[f["mode"] == "screen"]
    for name, row in screen.iterrows():  # the real objective at each seed: that seed's distance plus the penalty
        assert per_seed[name] == pytest.approx([row.fit_distance_seed_0 + 2.0 * row.k,
                                                row.fit_distance_seed_1 + 2.0 * row.k])
    winners = {f"{WINDOW}=pointing", f"{rule}=every_unit"}
    assert set(screen.index[screen.beats_spec.map(str) == "True"]) == winners
    chosen_one = screen.objective.idxmin()
    # the spec reading's held-out values are the reading's, always made
    assert set(screen.index[screen.held_out_values.notna()]) == winners | {chosen_one, "(spec reading)"}
    text = (seeded / "screen" / "fit.md").read_text()
    for name in winners - {chosen_one}:  # one at least: the chosen trial is one trial
        trial_number = int(screen.loc[name].trial)
        assert f"| beats the spec reading at every seed (screen {trial_number}) | {name} |" in text
        assert f"beats the spec reading at every seed (fit I): {name}" in drawn
    both = frame(seeded / "screen_then_search")
    searched = both[both["mode"] == "search"]
    assert set(zip(searched[WINDOW.replace(".", "_")], searched[rule.replace(".", "_")])) == {
        (w, r) for w in ("n_plus_1", "pointing") for r in ("most_active", "every_unit")}


def test_with_the_spreads_the_objective_adds_the_fitted_spread_distance_and_scores_the_stored_trials(
        searched, monkeypatch):
    """fit.distance=means_and_spreads: a study of its own (its objective is another), whose trials take their
    values from the storage, each objective the fitted distance plus the fitted spread distance plus the
    penalty; fit.csv and fit.md carry the spread distances under either distance."""
    monkeypatch.setattr(trial, "evaluate", lambda *a, **k: pytest.fail("a stored trial ran again"))
    in_process(monkeypatch, searched)(*fit_args(searched, "fit.distance=means_and_spreads", run="spreads"),
                                      module="countgrid.fit")
    means, spreads = (frame(searched / r) for r in ("run", "spreads"))
    trials = spreads[spreads["mode"] == "search"]
    assert len(trials) == 3 and (trials.fit_spread > 0).all() and (trials.fit_spread_testable > 0).all()
    expected = trials.fit_distance + trials.fit_spread + 2.0 * trials.k
    assert trials.objective.tolist() == pytest.approx(expected.tolist())
    pd.testing.assert_series_equal(means.fit_spread, spreads.fit_spread)  # the same values, judged alike
    text = (searched / "spreads" / "fit.md").read_text()
    assert "plus their spread distance" in text and "fitted spread distance (change)" in text


@pytest.mark.slow_ci
@pytest.mark.slow  # a process of its own trains the paper's three runs, twice
def test_a_fit_stopped_by_a_signal_is_one_line_and_its_rerun_resumes(tmp_path):
    """SIGTERM while the first trial trains its second run (Study 2, Study 1's networks stored): one line
    naming the signal (no traceback from Optuna's logger) and counting every network the fit trained, not
    only the stopped run's; exit 128 + 15, the trial marked failed in the storage; the same command then
    finishes."""
    import optuna

    from tests.test_resilience import stored

    args = [a if not a.startswith("train.sub_epochs=") else "train.sub_epochs=3000" for a in fit_args(tmp_path)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "countgrid.fit", *args], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True, env=env)
    log = tmp_path / "run" / "countgrid-fit.log"
    deadline = time.monotonic() + 300

    def second_run_training() -> bool:
        text = log.read_text() if log.exists() else ""
        return "study 1 (stay) with" in text and "populations on" in text.split("study 1 (stay) with")[1]

    while not second_run_training() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.1)
    assert proc.poll() is None, "the fit's first trial ended before it could be stopped"
    time.sleep(2)  # the populations handed out, training
    os.killpg(proc.pid, signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, err
    kept, store = stored(tmp_path / "store.sqlite"), tmp_path / "store.sqlite"
    assert kept >= 16  # Study 1's 16 networks, and any of Study 2's stored before the stop
    assert "Traceback" not in err and err.strip().splitlines()[-1] == (
        f"interrupted by SIGTERM; {kept} networks this fit trained are in {store}; "
        "rerun the same command to resume"), err
    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(tmp_path / "fit.journal")))
    (name,) = optuna.study.get_all_study_names(storage)
    assert [t.state.name for t in optuna.load_study(study_name=name, storage=storage).trials] == ["FAIL"]
    run_countgrid(*args, cwd=tmp_path, module="countgrid.fit")
    assert len(frame(tmp_path / "run")[lambda f: f["mode"] == "search"]) == 3


def test_a_stop_between_two_trainings_counts_what_the_fit_trained_too():
    """A signal that lands outside a training (between two runs, while a trial is scored) has no training's
    count: the fit's own stands in; inside one, the training's count already holds the fit's."""
    from types import SimpleNamespace

    from countgrid.errors import Interrupted, Stopped
    from countgrid.fit.search import counted_stop

    search = SimpleNamespace(evaluations=SimpleNamespace(trained=7, store=SimpleNamespace(path="store.sqlite")))

    def stopped(error):
        @counted_stop
        def run(search):
            raise error
        with pytest.raises(Interrupted) as caught:
            run(search)
        return str(caught.value), caught.value.code

    end = "; rerun the same command to resume"
    assert stopped(Stopped(signal.SIGTERM)) == ("interrupted by SIGTERM; 7 networks this fit trained are in "
                                                f"store.sqlite{end}", 128 + signal.SIGTERM)
    inside = Interrupted("interrupted by SIGINT; 2 networks this run trained are in s", 128 + signal.SIGINT, 9, "s")
    assert stopped(inside) == (f"interrupted by SIGINT; 9 networks this fit trained are in s{end}",
                               128 + signal.SIGINT)


def chosen(path) -> str:
    return json.loads((path / "fit.json").read_text())["chosen"]["fit I"]


def test_held_out_values_never_enter_the_objective_and_fitted_ones_do(searched, monkeypatch):
    """The same trials (from the storage) judged against edited published values: moving every held-out
    value leaves the chosen trial as it was; moving the fitted values to one trial's own makes it the chosen."""
    real = trial.catalogue
    first = chosen(searched / "run")
    f = frame(searched / "run")
    trials = f[f["mode"] == "search"]
    # another trial whose fitted values are its own (under stay `pointing` scores as the spec reading does)
    other = trials[trials.k == 0 if first != "(spec reading)" else trials.moved.str.endswith("=all")].iloc[0]

    def edited(fitted: bool):
        def catalogue(base):
            c = real(base)
            side = c.table == "I"
            if not fitted:
                c.loc[~side, "paper_mean"] = 50.0
                return c
            ours = search_values(searched, other.moved)
            c.loc[side, "paper_mean"] = c.loc[side, "value"].map(lambda v: ours[v][0])
            c.loc[side, "paper_sd"] = c.loc[side, "value"].map(lambda v: max(ours[v][1], 0.1))
            return c
        return catalogue

    for fitted, run in ((False, "held"), (True, "fitted")):
        monkeypatch.setattr(trial, "catalogue", edited(fitted))
        in_process(monkeypatch, searched)(*fit_args(searched, run=run), module="countgrid.fit")
    assert chosen(searched / "held") == first
    assert chosen(searched / "fitted") == other.moved


def search_values(path, moved: str) -> dict:
    """Our values of one trial of the storage, by the choices it moved."""
    import optuna

    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(path / "fit.journal")))
    for name in optuna.study.get_all_study_names(storage):
        for t in optuna.load_study(study_name=name, storage=storage).trials:
            off = "; ".join(f"{k}={v}" for k, v in t.params.items() if v != "n_plus_1") or "(spec reading)"
            if off == moved and "evaluation" in t.user_attrs:
                return t.user_attrs["evaluation"]["values"]
    raise AssertionError(f"no trial {moved}")


CATALOGUE = pd.DataFrame([
    {"value": "stay c4 counting", "table": "I", "gesture_pad": "stay", "measure": "counting", "paper_mean": 84.9,
     "paper_sd": 8.1, "study": "1"},
    {"value": "stay L_No counting", "table": "II", "gesture_pad": "stay", "measure": "counting", "paper_mean": 84.9,
     "paper_sd": 8.1, "study": "2"},
    {"value": "base L_No counting", "table": "II", "gesture_pad": "base", "measure": "counting", "paper_mean": 85.0,
     "paper_sd": 11.7, "study": "2"},
    {"value": "stay L_No gestures", "table": "III", "gesture_pad": "stay", "measure": "gestures", "paper_mean": 32.5,
     "paper_sd": 4.0, "study": "2"},
])


def test_a_value_the_paper_prints_twice_counts_once_on_the_fit_side():
    fold = split.fold("f", ["I"], ["II", "III"], CATALOGUE)
    assert fold.fit == ("stay c4 counting",)
    assert fold.held_out == ("base L_No counting", "stay L_No gestures")
    # fitted on Table II, its copy of Table I's value is fitted and Table I has nothing left to judge
    with pytest.raises(split.ConfigError, match="no published value is left"):
        split.fold("f", ["II"], ["I"], CATALOGUE)


def test_a_trial_lacking_one_held_out_value_is_judged_on_the_others():
    """study.stage2.stage_networks=per_loop has no cell that is the paper's one Stage 1B (1B_L and 1B_NL
    instead): that value is not testable, its table judged on the rest; a trial that ran none of the
    held-out values' runs (fit.judge=chosen) is not judged."""
    from omegaconf import OmegaConf

    from countgrid.fit import evaluations
    from countgrid.fit import report as fit_report
    from countgrid.fit import search as fit
    search = object.__new__(fit.Search)  # no run composed: judged against the four values above
    search.dims, search.evaluations = [], object.__new__(evaluations.Evaluations)
    judged = search.evaluations
    judged.catalogue, judged.seed_labels = CATALOGUE.assign(cell=["c4", "L_No", "L_No", "L_No"]), [0]
    judged.cfg = OmegaConf.create({"fit": {"penalty": 2.0, "distance": "means"}})
    fold = split.fold("f", ["I"], ["II", "III"], CATALOGUE)
    made = {"stay c4 counting": [84.0, 8.0, 15], "base L_No counting": [80.0, 10.0, 15]}
    row = fit_report._row(search, fold, made, {})
    assert (row["held_out_values"], row["held_out_testable"]) == (2, 1) and row["held_out_distance"] > 0
    assert row["held_out_distance_seed_0"] == row["held_out_distance"]  # the run's one seed
    assert pd.isna(fit_report._row(search, fold, {"stay c4 counting": [84.0, 8.0, 15]}, {})["held_out_values"])


def test_leave_one_table_out_holds_out_each_table_in_turn():
    folds = split.folds("leave_one_table_out", [], [], CATALOGUE.assign(
        table=["I", "II", "II", "III"], value=["a", "b", "c", "d"], paper_mean=[1.0, 2.0, 3.0, 4.0]))
    assert [(f.fit, f.held_out) for f in folds] == [(("b", "c", "d"), ("a",)), (("a", "d"), ("b", "c")),
                                                   (("a", "b", "c"), ("d",))]


def refused(app, capsys, args) -> str:
    """The command's one line of bad input (exit 2), run in this process."""
    with pytest.raises(SystemExit) as stop:
        app(*args, module="countgrid.fit")
    err = capsys.readouterr().err
    assert stop.value.code == 2, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    return err


@pytest.mark.parametrize("args, says", [
    (["fit.only=[scoring.bogus]"], "fit.only"),
    (["fit.held_out=[]"], "fit.held_out"),
    (["fit.fit_on=[IV]"], "fit.fit_on"),
    (["fit.held_out=['stay c9 counting']"], "fit.held_out"),
    (["fit.split=halves"], "fit.split"),
    (["fit.mode=everything"], "fit.mode"),
    (["fit.distance=likelihood"], "fit.distance"),
    (["+study=1"], "leave +study out"),
    (["fit.seeds=[]"], "fit.seeds"),
    (["fit.seeds=[0,0]"], "fit.seeds"),
    (["fit.seeds=[0,half]"], "fit.seeds"),
    (["fit.seeds=2"], "fit.seeds"),
    (["fit.seeds=[0,1]", "seed=3"], "leave seed= out"),
    (["fit.penalty=-1"], "fit.penalty"),
    (["fit.penalty=nan"], "fit.penalty"),
    (["fit.penalty=much"], "fit.penalty"),
    (["fit.trials=0"], "fit.trials"),
    (["fit.grid_limit=-3"], "fit.grid_limit"),
    (["fit.grid_limit=1.5"], "fit.grid_limit"),
    (["fit.seed=-1"], "fit.seed"),
    (["fit.seed=4294967296"], "fit.seed"),
])
def test_bad_input_is_one_line_and_exit_2_before_anything_trains(tmp_path, app, capsys, args, says):
    assert says in refused(app, capsys, fit_args(tmp_path) + args)
    assert not (tmp_path / "store.sqlite").exists()


@pytest.mark.parametrize("dimension, says", [
    ({"key": "scoring.no_such_rule", "kind": "scoring", "spec": "a", "candidates": [{"value": "a"}]},
     "not a key of the run's config"),
    ({"key": WINDOW, "kind": "scoring", "spec": "n_plus_1", "candidates": [{"value": "n_plus_1"}, {"value": "most"}]},
     "fit: candidate scoring.gesture_window"),
    ({"key": "model.hidden", "kind": "training", "spec": 68, "candidates": [{"value": 68}, {"value": -5}]},
     "fit: candidate model.hidden"),
    ({"key": "model.hidden", "kind": "training", "spec": 68, "candidates": [{"value": 68}, {"value": "many"}]},
     "fit: candidate model.hidden"),
    ({"key": WINDOW, "kind": "scoring", "spec": "all", "candidates": [{"value": "all"}, {"value": "n"}]},
     "spec reading's value is 'n_plus_1'"),
    ({"key": "model.lr", "kind": "scoring", "spec": 0.005, "candidates": [{"value": 0.005}]}, "a scoring dimension"),
    ({"key": WINDOW, "spec": "n_plus_1"}, "a dimension has key"),
])
def test_a_bad_space_is_refused_naming_the_dimension(tmp_path, app, capsys, dimension, says):
    (tmp_path / "conf" / "fit").mkdir(parents=True)
    (tmp_path / "conf" / "fit" / "mine.yaml").write_text(json.dumps({"name": "mine", "dimensions": [dimension]}))
    args = fit_args(tmp_path)[2:] + [f"hydra.searchpath=[file://{tmp_path / 'conf'}]", "fit=mine"]
    assert says in refused(app, capsys, args)
    assert not (tmp_path / "store.sqlite").exists()


def test_every_candidate_of_the_catalogue_is_argued_from_the_paper_and_on_the_docs_page():
    import yaml

    from tests.conftest import ROOT

    page = (ROOT / "docs" / "fit.md").read_text()
    dims = yaml.safe_load((ROOT / "conf" / "fit" / "catalogue.yaml").read_text())["dimensions"]
    assert len([d for d in dims if d["key"] not in ("scoring.gesture_window", "pretrained_lr.recite")]) >= 10
    for d in dims:
        assert f"| `{d['key']}` |" in page, d["key"]
        assert d["spec"] in [c["value"] for c in d["candidates"]]
        for c in d["candidates"]:
            assert c["section"] and '"' in c["argument"], (d["key"], c["value"])  # a quote of the paper's words
    scoring = yaml.safe_load((ROOT / "conf" / "fit" / "scoring.yaml").read_text())["dimensions"]
    assert scoring == [d for d in dims if d["kind"] == "scoring"]


def test_a_searchs_trials_keep_the_store_records_they_used_from_a_prune(searched, tmp_path):
    import shutil

    store, outputs = tmp_path / "store.sqlite", tmp_path / "outputs"
    shutil.copyfile(searched / "store.sqlite", store)
    outputs.mkdir()
    shutil.copyfile(searched / "fit.journal", outputs / "fit.journal")

    def prune() -> str:
        return run_countgrid("prune", str(store), "--keep-referenced", str(outputs), "--yes", module="countgrid.store",
                             cwd=tmp_path).stdout

    pruned = prune()
    assert "1 search journals" in pruned and "removed 0 networks and 0 scores" in pruned
    (outputs / "fit.journal").unlink()  # no search under the folder: nothing uses them
    assert "removed 0 networks" not in prune()


def test_a_prune_beside_a_search_keeps_what_its_trial_in_flight_has_trained(tmp_path, monkeypatch):
    """A trial's evaluation, which refers to its networks, is kept in the journal only when the trial ends; a
    prune --keep-referenced while it trains keeps them all the same (the search has the store open as a run,
    and the trial said at its start which records it will use), and so does one after it was stopped."""
    from countgrid.store import Store

    outputs, store, found, real = tmp_path / "outputs", tmp_path / "store.sqlite", [], trial.run_values
    outputs.mkdir()

    def pruned_beside(run, base, choices, st):
        values, tally, used = real(run, base, choices, st)  # Study 1 trained and stored, the trial not ended
        time.sleep(1.1)  # the networks older than the prune (SQLite's clock has whole seconds)
        found.append(run_countgrid("prune", str(store), "--keep-referenced", str(outputs), "--yes",
                                   module="countgrid.store", cwd=tmp_path).stdout)
        with Store(store, readonly=True) as kept:
            found.append((tally["trained"], len(kept.stored_networks(used))))
        raise KeyboardInterrupt  # the search stops here, as a user's Ctrl-C would

    monkeypatch.setattr(trial, "run_values", pruned_beside)
    args = [a if not a.startswith("fit.storage=") else f"fit.storage={outputs / 'fit.journal'}"
            for a in fit_args(tmp_path, "fit.judge=chosen")]
    with pytest.raises(SystemExit):
        in_process(monkeypatch, tmp_path)(*args, module="countgrid.fit")
    assert "1 search journals" in found[0] and "1 run(s) writing the store" in found[0], found[0]
    assert found[1] == (16, 16)  # Study 1's 8 cells x 2 repetitions, every one still in the store
    with sqlite3.connect(store) as db:  # the stopped search gave its mark up
        assert db.execute("SELECT count(*) FROM claims WHERE key LIKE 'run:%'").fetchone()[0] == 0
    # stopped, its trial unfinished: the trial said at its start which records it would use, and its rerun
    # (the same command) needs them, so a prune after the search keeps them too
    after = run_countgrid("prune", str(store), "--keep-referenced", str(outputs), "--yes", module="countgrid.store",
                          cwd=tmp_path).stdout
    assert "removed 0 networks and 0 scores" in after and "writing the store" not in after, after
