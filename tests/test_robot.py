"""docs/model.md#the-gesture-signal-and-the-robot: the gesture signal from the simulated iCub arm."""

import numpy as np
import pandas as pd
import pytest
from conftest import ROOT
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from countgrid.config import CONF_DIR
from countgrid.model.data import GestureTable
from countgrid.robot import gestures
from countgrid.robot.kinematics import Chain
from countgrid.robot.solver import shoulder_margins

SHIPPED = ROOT / "countgrid" / "robot" / "postures.csv"


@pytest.fixture(scope="module")
def robot_cfg():
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        return compose(config_name="robot_gestures").robot


@pytest.fixture(scope="module")
def pointing(robot_cfg):
    return gestures.point(robot_cfg)


@pytest.fixture
def hydra_conf():
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        yield


def shipped():
    return pd.read_csv(SHIPPED, comment="#", index_col=0)


def test_forward_kinematics_matches_the_fact_sheet(robot_cfg):
    chain = Chain.from_config({k: list(v) for k, v in robot_cfg.dh.items()})
    np.testing.assert_allclose(chain.hand(np.zeros(10)), [-0.0108, 0.0941, -0.1768], atol=1e-4)
    np.testing.assert_allclose(chain.elbow(np.zeros(10)), [-0.0258, 0.1101, 0.0230], atol=1e-4)


def test_regeneration_reproduces_the_shipped_table(pointing):
    np.testing.assert_allclose(pointing.postures.to_numpy(), shipped().to_numpy(), atol=1e-6)
    assert list(shipped().index) == [f"loc{i:02d}" for i in range(20)] + ["base"]
    assert list(shipped().columns) == list(gestures.RECORDED) + ["pc1", "pc2", "pc3"]


def test_every_target_is_reached_within_one_centimetre(pointing):
    assert (pointing.reach.hand_error_m < 0.01).all()  # the iCub controller's tolerance, after simulation
    assert (pointing.reach.solver_error_m < 1e-6).all()  # the solver's hand position is exact


def test_joint_limits_and_shoulder_constraints_hold(pointing, robot_cfg):
    table = shipped()
    for joint in gestures.RECORDED:
        lo, hi = np.deg2rad(robot_cfg.limits[joint])
        assert ((table[joint] >= lo - 1e-3) & (table[joint] <= hi + 1e-3)).all(), joint
    for _, row in pointing.reach.iterrows():  # the solver's posture, which the controller tracks
        deg = np.rad2deg([row.solver_shoulder_pitch, row.solver_shoulder_roll, row.solver_shoulder_yaw])
        assert (shoulder_margins(*deg, robot_cfg.solver.max_abduction) >= -1e-6).all()


def test_three_components_explain_more_than_97_percent(pointing):
    assert pointing.explained.sum() > 0.97
    header = SHIPPED.read_text().splitlines()[0]
    assert f"total {pointing.explained.sum():.6f}" in header


def test_neighbouring_locations_are_closer_in_gesture_space_than_far_ones():
    g = GestureTable.from_csv().prototypes[:20]
    step = np.linalg.norm(np.diff(g, axis=0), axis=1)
    for i in range(18):
        assert step[i] < np.linalg.norm(g[i + 2] - g[i])
    assert step.max() < np.linalg.norm(g[19] - g[0]) / 4


def test_the_picture_is_a_non_blank_png(pointing, tmp_path):
    import matplotlib.pyplot as plt

    path = tmp_path / "pointing.png"
    plt.imsave(path, pointing.picture)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image = plt.imread(path)
    assert image.shape[:2] == (480, 640)
    assert image[..., :3].std() > 0.05  # not a single colour
    assert (np.abs(image[..., 0] - image[..., 1]) > 0.3).sum() > 20  # red target spheres are drawn


def test_the_command_writes_table_reach_pointing_and_scene_pictures(tmp_path):
    from conftest import run_countgrid

    run_countgrid(f"output={tmp_path}", "hydra.run.dir=" + str(tmp_path / "run"), cwd=tmp_path,
                  module="countgrid.robot")
    assert {"postures.csv", "reach.csv", "pointing.png", "scene.png"} <= {p.name for p in tmp_path.iterdir()}
    regenerated = pd.read_csv(tmp_path / "postures.csv", comment="#", index_col=0)
    np.testing.assert_allclose(regenerated.to_numpy(), shipped().to_numpy(), atol=1e-6)


# The robot's open choices (conf/robot_variants.yaml): every other combination ships its table in tables/.

def variant_cfg(robot_cfg, **picked):
    from countgrid.robot import variants

    return variants.apply(robot_cfg, {**variants.defaults(), **picked})


def shipped_variant(**picked):
    from countgrid.robot import variants

    path = ROOT / "countgrid" / "robot" / "tables" / variants.table_name({**variants.defaults(), **picked})
    return pd.read_csv(path, comment="#", index_col=0)


# every choice away from the shipped robot at once: the solver's first point, the line, the recorded joints
ALL_OTHER = {"base": "zero", "line_height": "hip_joints", "line_centre": "shoulder", "record": "solver"}


def test_a_variant_table_is_what_the_documented_command_writes(robot_cfg):
    regenerated = gestures.point(variant_cfg(robot_cfg, **ALL_OTHER), render=False)
    np.testing.assert_allclose(regenerated.postures.to_numpy(), shipped_variant(**ALL_OTHER).to_numpy(), atol=1e-6)
    assert (regenerated.reach.solver_error_m < 1e-6).all() and regenerated.explained.sum() > 0.97
    # the solver's solutions are what it stores: no motion in between
    solved = regenerated.reach[[f"solver_{n}" for n in gestures.RECORDED]].to_numpy()
    np.testing.assert_allclose(regenerated.postures[list(gestures.RECORDED)].to_numpy()[:20], solved, atol=1e-12)


@pytest.mark.slow_ci
@pytest.mark.slow
def test_every_variant_table_is_what_the_documented_command_writes(robot_cfg):
    from countgrid.robot import variants

    for picked in variants.combinations():
        regenerated = gestures.point(variants.apply(robot_cfg, picked), render=False)
        np.testing.assert_allclose(regenerated.postures.to_numpy(), shipped_variant(**picked).to_numpy(), atol=1e-6)


def test_the_solvers_first_point_changes_no_solution_it_reaches_from_the_hanging_arm(robot_cfg):
    """The zero and elbow-limit bases start SLSQP at the home posture: where SLSQP does converge from the
    hanging arm itself, both starts find the same posture."""
    from countgrid.robot.solver import solve

    for base in ("zero", "elbow_limit"):
        cfg = variant_cfg(robot_cfg, base=base)
        chain = Chain.from_config({k: list(v) for k, v in cfg.dh.items()})
        start = gestures.posture(chain, {**cfg.fixed, **cfg.base})
        guess = gestures.posture(chain, {**cfg.fixed, **cfg.base, **cfg.solver.guess})
        goal = gestures.targets(cfg)[0]  # the far left one: SLSQP converges from the hanging arm there
        np.testing.assert_allclose(solve(gestures.problem(cfg, chain), goal, start, guess),
                                   solve(gestures.problem(cfg, chain), goal, start), atol=1e-4)


def test_a_bad_variant_or_output_of_the_robot_commands_is_one_line_and_exit_2(tmp_path):
    from conftest import run_countgrid

    for arg, key in (("variant.base=standing", "variant.base"), ("robot.record=encoders", "robot.record")):
        bad = run_countgrid(arg, f"output={tmp_path}", cwd=tmp_path, module="countgrid.robot", check=False)
        assert bad.returncode == 2 and key in bad.stderr and len(bad.stderr.strip().splitlines()) == 1, bad.stderr
    assert not (tmp_path / "postures.csv").exists()
    for args in (["variant.base=zero"], [f"output={tmp_path / 'robot.log'}"]):
        (tmp_path / "robot.log").write_text("a file, not a folder")
        bad = run_countgrid(*args, cwd=tmp_path, module="countgrid.robot.tables", check=False)
        assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1, bad.stderr


# The robot's open numbers (issue 43): what "30 cm in front of it" is measured from, how the 20 locations
# divide the line, the pointing order, and how the PCA saw the angles. Their first values are today's robot.

NEW_CHOICES = ("line_front", "line_spacing", "pointing_order", "pca_scaling", "pca_fit")


def test_the_robot_keys_defaults_read_todays_table_and_keep_every_stored_network_key(hydra_conf):
    import hashlib

    from test_keys import STORED_KEYS

    from countgrid.config import gesture_table, robot_table
    from countgrid.robot import variants
    from countgrid.runs import grid, keys

    every_default = [f"gestures.robot.{name}={value}" for name, value in variants.defaults().items()]
    assert set(NEW_CHOICES) <= set(variants.defaults())
    robot = OmegaConf.load(ROOT / "conf" / "robot" / "icub.yaml")
    assert variants.apply(robot, variants.defaults()) == robot  # the defaults replace no robot key
    cfg = compose(config_name="config", overrides=every_default)
    today = GestureTable.from_csv()
    assert robot_table(cfg) is None  # postures.csv itself, as shipped, not a regenerated table
    table = gesture_table(cfg)
    assert table.checksum == today.checksum and np.array_equal(table.prototypes, today.prototypes)
    described = []  # the golden digest of tests/test_keys.py, with every robot key named at its default
    for overrides in (["+study='1'"], ["+study='2'"], ["+study='2'", "gesture_pad=base"]):
        cfg = compose(config_name="config", overrides=overrides + every_default)
        settings = grid.settings(cfg, gesture_table(cfg))
        for cell in grid.cells(cfg):
            j = cell.job(settings, (0, 1))
            described.append((cell.name, keys.network_key(j, 0), keys.network_key(j, 1)))
    assert hashlib.sha256(repr(described).encode()).hexdigest() == STORED_KEYS


def test_the_new_choices_change_the_robot_keys_the_docs_name(robot_cfg):
    assert variant_cfg(robot_cfg, line_front="root").targets.x == -0.30
    assert variant_cfg(robot_cfg, line_front="waist").targets.x == -0.332  # waist box 0.064 m deep about the root
    assert variant_cfg(robot_cfg, line_front="chest").targets.x == -0.36  # chest 0.109 m deep, 0.0055 m ahead
    assert variant_cfg(robot_cfg, pointing_order="left_to_right").solver.start == "previous"


def test_cells_put_each_location_at_the_centre_of_one_of_20_equal_cells(robot_cfg):
    ends = gestures.targets(robot_cfg)[:, 1]
    cells = gestures.targets(variant_cfg(robot_cfg, line_spacing="cells"))[:, 1]
    assert (ends[0], ends[-1]) == (-0.15, 0.15)  # the line's ends, 30/19 cm apart
    np.testing.assert_allclose(np.diff(cells), 0.015)  # 30 cm / 20
    np.testing.assert_allclose([cells[0], cells[-1]], [-0.15 + 0.0075, 0.15 - 0.0075])


def test_a_sequential_solves_first_pointing_is_todays_and_its_later_ones_are_not(robot_cfg, pointing):
    sequential = gestures.point(variant_cfg(robot_cfg, pointing_order="left_to_right"), render=False)
    joints = list(gestures.RECORDED)
    # both start from the base posture, with the arm there: the same solve, the same motion
    np.testing.assert_array_equal(sequential.postures.loc["loc00", joints], pointing.postures.loc["loc00", joints])
    np.testing.assert_array_equal(sequential.postures.loc["base", joints], pointing.postures.loc["base", joints])
    # from loc01 on each solve starts where the previous pointing left the arm: other postures, same targets
    later = np.abs(sequential.postures[joints].to_numpy()[1:20] - pointing.postures[joints].to_numpy()[1:20])
    assert (later.max(axis=1) > 1e-3).all()
    assert (sequential.reach.solver_error_m < 1e-6).all() and (sequential.reach.hand_error_m < 0.01).all()


def test_the_pca_preprocessings():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(21, 6)) @ rng.normal(size=(6, 6))
    scores, explained = gestures.pca(X, 3)
    np.testing.assert_allclose(scores.mean(axis=0), 0, atol=1e-12)  # centred over the 21 rows
    wide = X * [1, 1, 1, 1, 1, 100.0]  # a joint in other units
    assert gestures.pca(wide, 3)[1][0] > explained[0]  # unscaled: the wide joint takes the first component
    standard, ratios = gestures.pca(X, 3, standardise=True)
    np.testing.assert_allclose(gestures.pca(wide, 3, standardise=True)[0], standard, atol=1e-9)  # no units
    assert not np.allclose(ratios, explained)
    targets, fitted = gestures.pca(X, 3, fitted=slice(0, 20))
    np.testing.assert_allclose(targets[:20].mean(axis=0), 0, atol=1e-12)  # centred over the 20 targets
    assert abs(targets[20]).max() > 0 and not np.allclose(fitted, explained)  # the base projected, not fitted
    with pytest.raises(ValueError, match="does not move"):
        gestures.pca(np.column_stack([X[:, :5], np.ones(21)]), 3, standardise=True)


@pytest.mark.parametrize("choice, value", [("pointing_order", "left_to_right"), ("pca_scaling", "standardised")])
def test_a_new_variants_shipped_table_is_what_the_documented_command_writes_to_the_byte(robot_cfg, tmp_path,
                                                                                       choice, value):
    from countgrid.robot import variants

    picked = {**variants.defaults(), choice: value}
    gestures.write_table(tmp_path / "table.csv", gestures.point(variants.apply(robot_cfg, picked), render=False))
    shipped_text = (ROOT / "countgrid" / "robot" / "tables" / variants.table_name(picked)).read_text()
    assert (tmp_path / "table.csv").read_text() == shipped_text  # the same text, so the same network keys
    assert "explained variance: pc1" in shipped_text.splitlines()[0]


def test_every_shipped_table_records_its_explained_variance_and_the_command_prints_it_beside_the_papers(tmp_path):
    from conftest import run_countgrid

    from countgrid.robot import variants
    from countgrid.robot.variants import explained_line

    shipped_tables = variants.shipped_tables()
    assert len(shipped_tables) == 1 + len(variants.combinations())
    for name, text in shipped_tables:
        ratios = variants.explained(text)
        assert len(ratios) == 3 and 0 < sum(ratios) <= 1, name
    assert "CONTRADICTS" in explained_line("t.csv", [0.80, 0.10, 0.05])
    assert "CONTRADICTS" not in explained_line("t.csv", [0.80, 0.15, 0.03])
    done = run_countgrid("variant.pca_fit=targets", f"output={tmp_path}", "hydra.run.dir=" + str(tmp_path / "run"),
                         cwd=tmp_path, module="countgrid.robot")
    lines = [line for line in done.stderr.splitlines() + done.stdout.splitlines() if '"more than 97 %"' in line]
    assert len(lines) == 1 + len(shipped_tables)  # the regenerated table, then every shipped one
    for name, text in shipped_tables:
        total = 100 * sum(variants.explained(text))
        assert any(f"shipped {name}: PCA explained variance of 3 components {total:.2f} %" in line for line in lines)


def test_another_combination_is_generated_once_into_the_cache_and_read_as_a_table(hydra_conf, tmp_path, monkeypatch):
    from countgrid.config import gesture_table, gesture_table_name
    from countgrid.robot import variants

    monkeypatch.setenv("COUNTGRID_ROBOT_CACHE", str(tmp_path / "cache"))
    pair = ["gestures.robot.line_spacing=cells", "gestures.robot.pca_fit=targets"]
    cfg = compose(config_name="config", overrides=pair)
    table = gesture_table(cfg)
    (cached,) = (tmp_path / "cache").iterdir()
    assert "generated" in gesture_table_name(cfg) and cached.name.startswith("home-root-midline-simulated-root-cells-")
    alone = [gesture_table(compose(config_name="config", overrides=[one])).checksum for one in pair]
    assert table.checksum not in alone  # neither choice alone: a table of its own
    calls = []
    monkeypatch.setattr(variants, "generate", lambda *args: calls.append(args))
    assert gesture_table(cfg).checksum == table.checksum and calls == []  # read back, not solved again
    assert variants.explained(cached.read_text())  # it records its explained variance too


def test_a_combination_that_cannot_be_generated_is_refused_naming_the_key(hydra_conf, tmp_path, monkeypatch):
    from countgrid.config import ConfigError, validate
    from countgrid.robot import solver

    monkeypatch.setenv("COUNTGRID_ROBOT_CACHE", str(tmp_path / "cache"))

    def unreachable(*args, **kwargs):
        raise RuntimeError("the solver could not reach target [-0.36 -0.15 0.15] (error 0.0100 m)")

    monkeypatch.setattr(solver, "solve", unreachable)
    monkeypatch.setattr(gestures, "solve", unreachable)
    cfg = compose(config_name="config", overrides=["gestures.robot.line_front=chest", "gestures.robot.pca_fit=targets"])
    with pytest.raises(ConfigError) as error:
        validate(cfg)
    assert error.value.key == "gestures.robot.line_front" and "cannot be generated" in str(error.value)
    assert not (tmp_path / "cache").exists() or not list((tmp_path / "cache").iterdir())  # nothing half-written


def test_a_cache_that_cannot_be_written_is_one_line_and_exit_2_before_anything_trains(tmp_path):
    from conftest import run_countgrid

    (tmp_path / "cache").write_text("a file, not a folder")
    bad = run_countgrid("debug=smoke", "gestures.robot.line_front=waist", "gestures.robot.pca_fit=targets",
                        "hydra.run.dir=" + str(tmp_path / "run"), cwd=tmp_path, check=False,
                        env={"COUNTGRID_ROBOT_CACHE": str(tmp_path / "cache" / "tables")})
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1, bad.stderr
    assert "gestures.robot.line_front" in bad.stderr and "COUNTGRID_ROBOT_CACHE" in bad.stderr
    assert not (tmp_path / "run" / "report.md").exists()


@pytest.mark.parametrize("text, says", [
    ("base: [home, zero\n", "cannot be read"),
    ("base: home\n", "maps each of its values"),
    ("base:\n  home: {}\n  zero: {elbow_height: 2}\n", "not keys of conf/robot/icub.yaml"),
])
def test_a_malformed_variants_file_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys, text, says):
    from conftest import in_process

    from countgrid.robot import variants

    (tmp_path / "robot_variants.yaml").write_text(text)
    monkeypatch.setattr(variants, "VARIANTS", tmp_path / "robot_variants.yaml")
    variants._choices.cache_clear()
    try:
        with pytest.raises(SystemExit) as done:
            in_process(monkeypatch, tmp_path)("debug=smoke", "hydra.run.dir=" + str(tmp_path / "run"))
    finally:
        variants._choices.cache_clear()
    err = capsys.readouterr().err.strip()
    assert done.value.code == 2 and len(err.splitlines()) == 1 and says in err, err
    assert not (tmp_path / "run" / "report.md").exists()
