"""conf/ is the interface: every config composes, Study 1 is the paper's, bad values are refused."""

import os

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import open_dict

from countgrid.command.cli import quote_study_overrides
from countgrid.config import CONF_DIR, ConfigError, validate
from countgrid.runs import grid


@pytest.fixture
def hydra_conf():
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        yield


def group_options(group):
    return GlobalHydra.instance().config_loader().get_group_options(group)


@pytest.mark.parametrize("group", ["condition", "gesture_pad", "study", "reading", "parallel"])
def test_every_option_of_every_group_composes_and_validates(hydra_conf, group):
    options = group_options(group)
    assert options, f"no options in conf/{group}"
    for option in options:
        prefix = "+" if group == "study" else ""
        cfg = compose(config_name="config", overrides=[f"{prefix}{group}='{option}'"])
        validate(cfg)
        assert grid.cells(cfg)


@pytest.mark.parametrize("group, root", [("pretrain", "config"), ("search", "tune"), ("robot", "robot_gestures"),
                                         ("fit", "fit")])
def test_every_stage_search_space_and_robot_composes_under_its_command(hydra_conf, group, root):
    from countgrid.config.study import STAGE_KEYS, validate_condition

    for option in group_options(group):
        # a stage is checked against the stage schema where a study mounts it
        cfg = compose(config_name=root, overrides=["+study='2'", f"pretrain@study.stages.recite={option}"]
                      if group == "pretrain" else [f"{group}={option}"])
        if group == "pretrain":
            validate_condition("study.stages.recite", cfg.study.stages.recite, STAGE_KEYS)
        elif group == "search":
            assert cfg.search.lr.low < cfg.search.lr.high and cfg.search.trials > 0
        elif group == "fit":
            from countgrid.fit.space import dimensions

            assert dimensions(cfg.fit)
        else:
            assert len(cfg.robot) > 0


def test_every_root_config_composes(hydra_conf):
    for name in ("config", "tune", "robot_gestures", "fit"):
        assert compose(config_name=name)


def test_the_training_config_carries_neither_the_robot_nor_the_search_space(hydra_conf):
    cfg = compose(config_name="config", overrides=["+study='2'"])
    assert "robot" not in cfg and "search" not in cfg and "tune" not in cfg


def test_n_jobs_is_the_cores_this_process_may_use(hydra_conf, monkeypatch):
    """Its CPU affinity (a taskset or container limit counts), not the machine's CPU count."""
    monkeypatch.delenv("SLURM_CPUS_PER_TASK", raising=False)
    assert compose(config_name="config").n_jobs == len(os.sched_getaffinity(0))
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(16)))  # a 16-core workstation
    assert compose(config_name="config").n_jobs == 16
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {3})  # `taskset -c 3`
    assert compose(config_name="config").n_jobs == 1


def test_n_jobs_follows_a_slurm_allocation(hydra_conf, monkeypatch):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(64)))  # the node's cores, not the job's
    monkeypatch.setenv("SLURM_CPUS_PER_TASK", "16")
    assert compose(config_name="config").n_jobs == 16


def test_the_shipped_studies_claims_are_the_papers_and_a_new_claim_is_its_authors(hydra_conf):
    for study in ("1", "2", "camera", "phonetic"):
        claims = compose(config_name="config", overrides=[f"+study='{study}'"]).study.claims
        assert claims and all(c.source == "paper" for c in claims), study
    mine = compose(config_name="config", overrides=["+study='1'", "study.claims=[{id: m, measure: counting, "
                                                    "a: {cell: c1}, b: {cell: c2}, expect: same, alpha: 0.05}]"])
    assert mine.study.claims[0].source == "user"


STUDY = """\
# @package _global_
study:
  name: mine
  cells:
    named: {condition: CONDITION, hidden: 8, lr: 0.01}
    mine: {condition: mine, hidden: 8, lr: 0.01}
    inline: {condition: {inputs: [trigger, visual], outputs: [numbers]}, hidden: 8, lr: 0.01}
"""


def study_of_my_own(folder, condition="c3"):
    (folder / "condition").mkdir(exist_ok=True)
    (folder / "study").mkdir(exist_ok=True)
    (folder / "condition" / "mine.yaml").write_text("inputs: [trigger, gesture]\noutputs: [gestures]\n")
    (folder / "study" / "mine.yaml").write_text(STUDY.replace("CONDITION", condition))
    cfg = compose(config_name="config", return_hydra_config=True,
                  overrides=["+study=mine", f"hydra.searchpath=[file://{folder}]"])
    HydraConfig.instance().set_config(cfg)  # as in the job: its search path is Hydra's, the task's config without it
    job = cfg.copy()
    with open_dict(job):
        job.pop("hydra")
    return job


@pytest.fixture
def hydra_job():
    yield
    HydraConfig.instance().cfg = None


def test_a_cell_takes_a_conditions_name_or_its_blocks_inline(hydra_conf, hydra_job, tmp_path):
    """`condition: c3` names conf/condition/c3.yaml, `condition: mine` a file of the search path, and an inline
    mapping is the condition itself; each trains the blocks its file or mapping gives."""
    cfg = study_of_my_own(tmp_path)
    validate(cfg)
    found = {c.name: c for c in grid.cells(cfg)}
    assert found["named"].condition == "c3" and found["named"].description == "V -> N, G"
    assert found["named"].arch.outputs == ("numbers", "gestures")
    assert found["mine"].condition == "mine" and found["mine"].arch.inputs == ("trigger", "gesture")
    assert found["inline"].condition == "inline" and found["inline"].arch.outputs == ("numbers",)


def test_a_condition_name_that_does_not_exist_is_named_with_those_that_do(hydra_conf, hydra_job, tmp_path):
    cfg = study_of_my_own(tmp_path, condition="c99")
    with pytest.raises(ConfigError) as error:
        validate(cfg)
    assert str(error.value) == ("config error: study.cells.named.condition = 'c99' is not allowed; no such condition; "
                                "available: c1, c2, c3, c4, c5, c6, c7, c8, mine")


def test_study_1_is_table_one_of_the_paper(hydra_conf):
    cfg = compose(config_name="config", overrides=["+study='1'"])
    cells = {c.name: c for c in grid.cells(cfg)}
    assert list(cells) == [f"c{k}" for k in range(1, 9)]
    assert all(c.arch.hidden == 68 and c.sub_epochs == 20000 and c.gesture_pad == "stay" for c in cells.values())
    assert {k: c.lr for k, c in cells.items()} == {f"c{k}": (0.02 if k == 2 else 0.005) for k in range(1, 9)}
    assert cells["c4"].arch.loop and not any(c.arch.loop for k, c in cells.items() if k != "c4")
    assert cells["c8"].arch.inputs == ("trigger", "visual", "gesture")
    assert cells["c1"].paper == {"counting": (90.3, 4.9), "gestures": None}
    assert cfg.repetitions == 15 and cfg.test_sets == 50


def test_model_overrides_reach_the_study_cells(hydra_conf):
    cfg = compose(config_name="config", overrides=["+study='1'", "model.lr=0.01", "model.hidden=30"])
    cells = {c.name: c for c in grid.cells(cfg)}
    assert cells["c1"].lr == 0.01 and cells["c2"].lr == 0.02 and cells["c5"].arch.hidden == 30


def keys_of(cfg) -> set[str]:
    from omegaconf import OmegaConf

    def walk(node, prefix):
        for k, v in node.items():
            yield from walk(v, f"{prefix}{k}.") if isinstance(v, dict) else [f"{prefix}{k}"]

    return set(walk(OmegaConf.to_container(cfg, resolve=True), ""))


@pytest.mark.parametrize("base", [["+study='1'"], ["+study='2'"], ["+study='2'", "gesture_pad=base"],
                                  ["condition=c8"],
                                  # what hparams=tuned adds (a search's sweeps/hparams/tuned.yaml)
                                  ["+study='1'", "+tuned={study1: {cells: {c1: {lr: 0.1, hidden: 40}}}}"]])
def test_a_reading_composes_without_adding_cells_or_keys(hydra_conf, base):
    spec = compose(config_name="config", overrides=base)
    for reading in group_options("reading"):
        cfg = compose(config_name="config", overrides=base + [f"reading={reading}"])
        validate(cfg)
        assert keys_of(cfg) == keys_of(spec)
        assert [c.name for c in grid.cells(cfg)] == [c.name for c in grid.cells(spec)]


def test_the_spec_reading_is_the_documented_defaults(hydra_conf):
    from omegaconf import OmegaConf

    from countgrid.config import CONF_DIR, reading_keys

    defaults = OmegaConf.load(f"{CONF_DIR}/config.yaml")
    cfg = compose(config_name="config", overrides=["+study='2'"])
    for key in reading_keys():
        assert OmegaConf.select(cfg, key) == OmegaConf.select(defaults, key), key


def test_the_inferred_reading_gives_1A_only_cells_the_no_cells_rate(hydra_conf):
    spec = {c.name: c.lr for c in grid.cells(compose(config_name="config", overrides=["+study='2'"]))}
    cfg = compose(config_name="config", overrides=["+study='2'", "reading=inferred"])
    inferred = {c.name: c.lr for c in grid.cells(cfg)}
    assert cfg.scoring.gesture_window == "pointing"
    for loop in ("L", "NL"):
        assert spec[f"{loop}_1A"] == spec[f"{loop}_1B"] == spec[f"{loop}_Both"] == 0.001
        assert inferred[f"{loop}_1A"] == inferred[f"{loop}_No"] == 0.005
        assert inferred[f"{loop}_1B"] == inferred[f"{loop}_Both"] == 0.001
    assert {k: v for k, v in inferred.items() if "_1A" not in k} == {k: v for k, v in spec.items() if "_1A" not in k}


def test_the_gesture_scale_multiplies_every_prototype_and_changes_the_checksum():
    from countgrid.model.data import GestureTable

    one, half = GestureTable.from_csv(), GestureTable.from_csv(scale=0.5)
    assert np.allclose(half.prototypes, 0.5 * one.prototypes) and not half.prototypes[-1].any()
    assert half.checksum != one.checksum
    assert one.checksum == GestureTable.from_csv(scale=1.0).checksum


def test_bare_study_numbers_are_quoted_for_hydra():
    assert quote_study_overrides(["x", "+study=2", "gesture_pad=base"]) == ["x", "+study='2'", "gesture_pad=base"]
    assert quote_study_overrides(["+study=1,2"]) == ["+study='1','2'"]
    assert quote_study_overrides(["+study=mine"]) == ["+study=mine"]


@pytest.mark.parametrize("override, key", [
    ("condition.inputs=[visual,eyes]", "condition.inputs"),
    ("condition.outputs=[]", "condition.outputs"),
    ("condition.outputs=[numbers]", "condition.loop"),
    ("model.hidden=-3", "model.hidden"),
    ("model.lr=0", "model.lr"),
    ("repetitions=0", "repetitions"),
    ("test_sets=-1", "test_sets"),
    ("train.sub_epochs=0", "train.sub_epochs"),
    ("gesture_pad.name=middle", "gesture_pad.name"),
    ("scoring.gesture_window=first_two", "scoring.gesture_window"),
    ("gestures.scale=0", "gestures.scale"),
    ("gestures.scale=-1", "gestures.scale"),
    ("scoring.word_threshold=2", "scoring.word_threshold"),
    ("scoring.word_threshold=0", "scoring.word_threshold"),
    ("scoring.word_rule=argmax", "scoring.word_rule"),
    ("scoring.gesture_tolerance=0", "scoring.gesture_tolerance"),
    ("scoring.gesture_tolerance=1.5", "scoring.gesture_tolerance"),
    ("scoring.gesture_prototypes=postures", "scoring.gesture_prototypes"),
    ("gestures.robot.base=standing", "gestures.robot.base"),
    ("gestures.robot.line_height=knee", "gestures.robot.line_height"),
    ("gestures.robot.record=both", "gestures.robot.record"),
    ("model.lr=inf", "model.lr"),
    ("train.adam_betas=[0.9,1.0]", "train.adam_betas"),
    ("train.adam_betas=[0.9]", "train.adam_betas"),
    ("train.adam_eps=0", "train.adam_eps"),
    ("model.tau=0.5", "model.tau"),
    ("model.tau=inf", "model.tau"),
    ("train.substeps=0", "train.substeps"),
    ("train.substeps=-2", "train.substeps"),
    ("parallel.backend=mpi", "parallel.backend"),
    ("parallel.cluster=slurm", "parallel.cluster"),  # parallel=dask's, under parallel=local
    ("train.loss=median", "train.loss"),
    ("model.recurrent_init=identity", "model.recurrent_init"),
    ("model.loop_start=base", "model.loop_start"),
    ("model.loop_gradient=truncated", "model.loop_gradient"),
    ("train.adam_eps_form=keras", "train.adam_eps_form"),
    # a key forced in with + (Hydra lets it past the schema) would otherwise be ignored without a word
    ("+model.hiden=80", "model.hiden"),
    ("+seeed=3", "seeed"),
])
def test_bad_values_are_refused_naming_the_key(hydra_conf, override, key):
    overrides = [override] + (["condition=c4"] if key == "condition.loop" else [])
    cfg = compose(config_name="config", overrides=overrides)
    with pytest.raises(ConfigError) as error:
        validate(cfg)
    assert error.value.key == key and key in str(error.value)


@pytest.mark.parametrize("overrides, key", [
    (["gestures.robot.base=zero", "gestures.table=mine.csv"], "gestures.robot.base"),
    (["scoring.word_rule=every_unit", "numbers.encoding=phonetic"], "scoring.word_rule"),
])
def test_a_rule_or_robot_choice_that_cannot_go_with_another_key_is_refused(hydra_conf, overrides, key):
    with pytest.raises(ConfigError) as error:
        validate(compose(config_name="config", overrides=overrides))
    assert error.value.key == key


def test_the_robots_default_choices_read_todays_table_and_every_other_choice_a_shipped_table_of_its_own(hydra_conf):
    from countgrid.config import gesture_table
    from countgrid.model.data import GestureTable
    from countgrid.robot import variants

    today = GestureTable.from_csv()
    assert gesture_table(compose(config_name="config")).checksum == today.checksum
    seen = {today.checksum}
    for name, values in variants.choices().items():
        for value in values[1:]:
            table = gesture_table(compose(config_name="config", overrides=[f"gestures.robot.{name}={value}"]))
            assert table.checksum not in seen  # another table, so other networks (their key holds it)
            seen.add(table.checksum)


def test_an_unknown_stage_networks_rule_is_refused_naming_the_key(hydra_conf):
    cfg = compose(config_name="config", overrides=["+study='2'", "study.stage2.stage_networks=separate"])
    with pytest.raises(ConfigError) as error:
        validate(cfg)
    assert error.value.key == "study.stage2.stage_networks" and "per_loop" in str(error.value)


@pytest.mark.parametrize("tuned, key", [
    ("{study1: {cells: {c1: {lr: -0.1}}}}", "tuned.study1.cells.c1.lr"),
    ("{study1: {cells: {c1: {hidden: 0}}}}", "tuned.study1.cells.c1.hidden"),
    ("{study1: {cells: {c9: {lr: 0.01}}}}", "tuned.study1.cells"),
    ("{study1: {cells: {c1: {rate: 0.01}}}}", "tuned.study1.cells.c1"),
])
def test_a_bad_tuned_file_is_refused_naming_the_key(hydra_conf, tuned, key):
    cfg = compose(config_name="config", overrides=["+study='1'", f"+tuned={tuned}"])
    with pytest.raises(ConfigError) as error:
        validate(cfg)
    assert error.value.key == key



def test_the_searches_folder_is_on_the_search_path_beside_a_users_own(hydra_conf, tmp_path, monkeypatch):
    hparams = tmp_path / "sweeps" / "hparams"
    hparams.mkdir(parents=True)
    (hparams / "mine.yaml").write_text("# @package _global_\ntuned: {study1: {cells: {c1: {lr: 0.125}}}}\n")
    monkeypatch.setenv("COUNTGRID_SWEEPS", str(tmp_path / "sweeps"))
    (tmp_path / "elsewhere").mkdir()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose(config_name="config", overrides=["+study='1'", "hparams=mine",
                                                       f"hydra.searchpath=[file://{tmp_path}/elsewhere]"])
        assert {c.name: c.lr for c in grid.cells(cfg)}["c1"] == 0.125


def test_checking_a_config_builds_nothing_the_engine_is_prepared_after(hydra_conf, tmp_path, monkeypatch):
    from countgrid.config import prepare_engine
    from countgrid.engines import compiled

    monkeypatch.setenv("COUNTGRID_CACHE", str(tmp_path))
    monkeypatch.setenv("CXX", str(tmp_path / "no-such-compiler"))
    compiled.library.cache_clear()
    try:
        cfg = compose(config_name="config", overrides=["+study='1'"])
        validate(cfg)  # no compiler here: checking must not need one
        assert not list(tmp_path.rglob("core-*.so"))
        with pytest.raises(ConfigError, match="C\\+\\+ compiler"):
            prepare_engine(cfg)
    finally:
        compiled.library.cache_clear()


def test_a_run_config_from_before_the_new_rules_and_robot_choices_reads_their_defaults():
    from omegaconf import OmegaConf

    from countgrid.config import robot_table, scoring_rules
    from countgrid.model.scoring import Rules

    older = OmegaConf.create({"scoring": {"word_threshold": 0.5, "gesture_window": "n_plus_1"},
                              "gestures": {"table": None, "scale": 1.0}})
    assert scoring_rules(older) == Rules() and robot_table(older) is None
