"""The Optuna search, what it writes, and the launchers that take a grid to a cluster."""

import pandas as pd
import pytest
import yaml
from conftest import run_countgrid
from hydra import compose, initialize_config_dir

from countgrid.config import CONF_DIR
from countgrid.runs import grid

SMOKE = ["+study=1", "tune.cells=[c1]", "search.trials=3", "search.repetitions=2", "search.validation_sets=2",
         "search.report_every=100", "train.sub_epochs=200", "n_jobs=1"]


def journal_study(path):
    import optuna

    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(path)))
    return optuna.load_study(study_name="countgrid-study1-c1", storage=storage)


def journal_trials(path):
    return len(journal_study(path).trials)


def best_in_journal(path) -> dict:
    """The journal's finished trial of the highest validation score, found by hand: the values to write."""
    import optuna

    done = [t for t in journal_study(path).trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len({t.value for t in done}) > 1  # the trials differ: taking any one would not pass by chance
    return max(done, key=lambda t: t.value).params


def test_a_smoke_search_writes_journal_and_best_values_and_a_rerun_adds_trials(tmp_path, app):
    out = tmp_path / "hparams"
    args = [*SMOKE, f"tune.output={out}"]
    app(*args, f"hydra.run.dir={tmp_path / 'first'}", module="countgrid.tune")
    journal = tmp_path / "outputs" / "optuna" / "study1.journal"
    assert journal.exists() and journal_trials(journal) == 3
    best = yaml.safe_load((out / "tuned.yaml").read_text())["tuned"]["study1"]["cells"]["c1"]
    assert best == best_in_journal(journal)
    assert (tmp_path / "first" / "tuning.md").exists()
    assert any(p.name.startswith("history_") for p in (tmp_path / "first").iterdir())

    app(*args, f"hydra.run.dir={tmp_path / 'second'}", module="countgrid.tune")
    assert journal_trials(journal) == 6
    rerun = yaml.safe_load((out / "tuned.yaml").read_text())["tuned"]["study1"]["cells"]["c1"]
    assert rerun == best_in_journal(journal)  # the best of all six

    # A study run picks the values up with one override, and shows them in its composed config.
    run = tmp_path / "run"
    best = yaml.safe_load((out / "tuned.yaml").read_text())["tuned"]["study1"]["cells"]["c1"]
    app("+study=1", "hparams=tuned", f"hydra.searchpath=[file://{tmp_path}]", "repetitions=1", "test_sets=1",
        "train.sub_epochs=50", "store=null", f"hydra.run.dir={run}")
    composed = yaml.safe_load((run / ".hydra" / "config.yaml").read_text())
    assert composed["tuned"]["study1"]["cells"]["c1"] == best
    results = pd.read_csv(run / "results.csv")
    c1 = results[results.cell == "c1"].iloc[0]
    assert c1.lr == best["lr"] and c1.hidden == best["hidden"]
    assert results[results.cell == "c2"].iloc[0].lr == 0.02  # cells not searched keep their values


def test_the_shared_rule_writes_one_choice_for_all_searched_cells(tmp_path, app):
    out = tmp_path / "hparams"
    args = [a if a != "tune.cells=[c1]" else "tune.cells=[c1,c5]" for a in SMOKE]
    app(*args, "search.trials=2", "tune.rule=shared", f"tune.output={out}", f"hydra.run.dir={tmp_path / 'run'}",
        module="countgrid.tune")
    cells = yaml.safe_load((out / "tuned_shared.yaml").read_text())["tuned"]["study1"]["cells"]
    assert set(cells) == {"c1", "c5"} and cells["c1"] == cells["c5"]


def test_the_slurm_launcher_config_composes():
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose(config_name="config", overrides=["hydra/launcher=slurm"], return_hydra_config=True)
    launcher = cfg.hydra.launcher
    assert launcher._target_.endswith("SlurmLauncher")
    assert launcher.cpus_per_task == 2 and launcher.timeout_min == 240 and launcher.partition


@pytest.mark.slow_ci
@pytest.mark.slow
def test_a_two_job_multirun_with_submitit_local(tmp_path):
    run_countgrid("-m", "hydra/launcher=submitit_local", "condition=c1,c5", "repetitions=1", "test_sets=1",
                  "train.sub_epochs=50", "n_jobs=1", "store=null", f"hydra.sweep.dir={tmp_path / 'multi'}",
                  cwd=tmp_path)
    cells = sorted(pd.read_csv(tmp_path / "multi" / str(i) / "results.csv").cell[0] for i in (0, 1))
    assert cells == ["c1", "c5"]


def test_the_tuned_values_apply_only_to_their_study():
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose(config_name="config", overrides=["+study='1'", "+tuned={study2: {cells: {c1: {lr: 0.1}}}}"])
    assert {c.name: c.lr for c in grid.cells(cfg)}["c1"] == 0.005


def test_the_shared_choice_is_the_trial_with_the_best_mean_rank():
    import optuna

    from countgrid.tune.results import best_mean_rank

    study = optuna.create_study(direction="maximize")
    # per-cell scores (c1, c5); mean ranks 2.5, 2.5, 2, 3: the runner-up in both cells is the shared choice,
    # though 0.01 and 0.02 each win one cell.
    scores = {0.01: (90, 50), 0.02: (70, 70), 0.03: (89, 69), 0.04: (88, 68)}
    for lr, (a, b) in scores.items():
        trial = optuna.trial.create_trial(params={"lr": lr}, distributions={
            "lr": optuna.distributions.FloatDistribution(1e-4, 1)}, value=(a + b) / 2,
            user_attrs={"score_c1": a, "score_c5": b})
        study.add_trial(trial)

    class C:
        def __init__(self, name):
            self.name = name

    assert best_mean_rank(study, [C("c1"), C("c5")]) == {"lr": 0.03}


def test_a_stop_the_moment_a_trial_is_created_leaves_it_marked_failed_not_running(tmp_path, monkeypatch):
    import optuna

    from countgrid.tune.search import _ask, _fail_running

    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(tmp_path / "j")))
    study = optuna.create_study(study_name="s", storage=storage)

    def stopped(*args, **kwargs):  # the stop arrives once the storage holds the trial, before anything else
        raise KeyboardInterrupt

    monkeypatch.setattr(optuna.trial.Trial, "__init__", stopped)
    with pytest.raises(KeyboardInterrupt):
        _ask(study, "this run")
    monkeypatch.undo()
    other = _ask(study, "another run")  # a run sharing the storage keeps its trial
    assert _fail_running(storage, ["s"], "this run") == 1
    assert [t.state.name for t in study.trials] == ["FAIL", "RUNNING"] and other.number == 1


@pytest.mark.slow
def test_parallel_search_workers_propose_different_points(tmp_path):
    import optuna

    run_countgrid(*SMOKE, "search.trials=4", "n_jobs=2", "tune.n_jobs=2", f"tune.output={tmp_path / 'h'}",
                  f"hydra.run.dir={tmp_path / 'run'}", cwd=tmp_path, module="countgrid.tune")
    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(
        str(tmp_path / "outputs" / "optuna" / "study1.journal")))
    trials = optuna.load_study(study_name="countgrid-study1-c1", storage=storage).trials
    assert len({t.params["lr"] for t in trials}) == len(trials) == 4
