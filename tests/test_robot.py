"""docs/model.md#the-gesture-signal-and-the-robot: the gesture signal from the simulated iCub arm."""

import numpy as np
import pandas as pd
import pytest
from conftest import ROOT
from hydra import compose, initialize_config_dir

from countgrid.config import CONF_DIR
from countgrid.data import GestureTable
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
