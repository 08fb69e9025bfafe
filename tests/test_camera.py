"""The robot sees (issue: the visual input from the iCub's own camera): the eye's pose from iKin's
iCubEye chain, a rendered scene, the 20-unit map pooled from its object mask, and the precomputed
shortcut that composes a scene's map from each object's alone."""

import shutil

import numpy as np
import pytest
from conftest import run_countgrid
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from countgrid.config import CONF_DIR, ConfigError, robot_description, validate
from countgrid.model.data import Layout, SubEpochStream, draw_sub_epochs
from countgrid.model.network import Architecture
from countgrid.model.visual import CameraMaps
from countgrid.robot import camera
from countgrid.robot.gestures import targets
from countgrid.runs import keys
from countgrid.runs.training import Job, Optimiser


@pytest.fixture(scope="module")
def robot():
    return robot_description()


def visual(*overrides):
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        return compose("config", ["visual=camera", *overrides]).visual


def test_the_eye_frame_looks_forward_with_x_right_and_y_down(robot):
    T = camera.eye_chain(robot, "right").frames(np.zeros(8))[-1]
    # the root frame has x backward, y to the robot's right, z up (docs/robot.md#1-root-frame-and-dh-convention)
    np.testing.assert_allclose(T[:3, 2], [-1, 0, 0], atol=1e-12)  # optical axis: forward
    np.testing.assert_allclose(T[:3, 0], [0, 1, 0], atol=1e-12)  # image right: the robot's right
    np.testing.assert_allclose(T[:3, 1], [0, 0, -1], atol=1e-12)  # image down
    assert T[1, 3] > 0 > camera.eye_chain(robot, "left").frames(np.zeros(8))[-1][1, 3]  # right eye on the right


def test_the_eyes_fixate_the_centre_of_the_line(robot):
    eye = camera.look(robot, visual().camera)
    u, v, depth = eye.project(targets(robot).mean(axis=0)[None])[0]
    assert abs(u - eye.width / 2) < 1e-3 and abs(v - eye.height / 2) < 1e-3 and depth > 0
    assert -35 <= eye.angles["eyes_tilt"] <= 15 and -50 <= eye.angles["eye_pan"] <= 50


@pytest.mark.parametrize("shape", camera.SHAPES)
def test_the_map_of_a_real_render_peaks_at_the_objects_locations(shape, robot):
    objects = [2, 7, 13, 19]
    image, mask, map_ = camera.picture(robot, visual(f"visual.scene.shape={shape}"), objects)
    assert image.shape == (240, 320, 3) and mask.sum() > 0
    assert sorted(np.argsort(map_)[-4:]) == objects
    assert map_.sum() == pytest.approx(1.0)
    assert map_[objects].sum() > 0.95  # few object pixels fall in a neighbour's region (a box's corners: 3 %)
    np.testing.assert_allclose(map_[objects], 1 / 4, atol=0.07)  # perspective: near the ideal 1/n


@pytest.mark.parametrize("overrides", [[], ["visual.scene.size=0.005", "visual.scene.jitter=0.002",
                                             "visual.scene.jitter_steps=2"]])
def test_the_composed_maps_equal_real_renders_of_full_scenes(overrides, robot):
    """CameraMaps.compose, the map training sees, against the map of a render of the whole scene: each
    object at the jitter position its uniform picks (the bank's own check, info, compares its counts)."""
    v = visual(*overrides)
    maps, info = camera.bank(robot, v, np.random.default_rng(1))
    assert info["checked_scenes"] == camera.CHECK_SCENES and info["largest_error"] < 1e-12
    L, J = 20, 4 if overrides else 1
    assert maps.counts.shape == (L, J, L)
    eye, rng = camera.check(robot, v), np.random.default_rng(2)
    where, region = camera.positions(robot, v.scene), camera.regions(eye, targets(robot))
    with camera.Scene(robot, v.scene, eye) as scene:
        for n in (1, 5, 20):
            chosen = np.zeros(L, dtype=bool)
            chosen[rng.choice(L, n, replace=False)] = True
            variant = rng.integers(J, size=L)
            uniforms = np.stack([(variant + 0.5) / J, np.full(L, 0.5)], axis=-1)  # the middle of variant's share
            pixels = camera.pooled(scene.render(where[chosen, variant[chosen]])[1], region, L)
            np.testing.assert_allclose(maps.compose(chosen, uniforms if J > 1 else None), pixels / pixels.sum(),
                                       rtol=0, atol=1e-12)


def test_a_camera_map_is_normalised_as_the_ideal_one_and_empty_without_objects():
    pixels = np.linspace(80, 120, 20)
    maps = CameraMaps.of(np.eye(20)[:, None, :] * pixels[:, None, None], 0.0)  # each object in its own region
    chosen = np.zeros((3, 20), dtype=bool)
    chosen[1, [3, 4]] = True
    chosen[2, :] = True
    out = maps.compose(chosen, None)
    assert not out[0].any()  # n = 0: all zero, as the ideal map
    np.testing.assert_allclose(out[1, [3, 4]], pixels[[3, 4]] / pixels[[3, 4]].sum(), rtol=1e-12)
    assert out[1].sum() == pytest.approx(1.0) and out[2].sum() == pytest.approx(1.0)


def test_the_camera_keeps_the_ideal_stream_and_draws_the_same_whatever_the_chunks(robot):
    maps, _ = camera.bank(robot, visual("visual.scene.size=0.005", "visual.scene.jitter=0.002",
                                        "visual.camera.noise=0.05"))
    ideal = Layout(12, 10, 20, "stay")
    seen = Layout(12, 10, 20, "stay", camera=maps)
    rng = lambda: keys.stream("c1/0", "train")  # noqa: E731
    a, b = draw_sub_epochs(rng(), ideal, 30), draw_sub_epochs(rng(), seen, 30)
    np.testing.assert_array_equal(a.gesture_index, b.gesture_index)  # same locations chosen
    long = SubEpochStream(rng(), seen, 30).take(30)
    chunked = SubEpochStream(rng(), seen, 7)
    parts = [chunked.take(11), chunked.take(19)]
    np.testing.assert_array_equal(long.visual, np.concatenate([p.visual for p in parts]))
    resumed = SubEpochStream(rng(), seen, 7)
    resumed.skip(21)
    np.testing.assert_array_equal(resumed.take(9).visual, long.visual[21:])
    assert not np.array_equal(b.visual, a.visual)  # jitter and noise do move the maps


BAD = [
    ("visual.scene.shape=cube", "visual.scene.shape"),
    ("visual.scene.size=-0.01", "visual.scene.size"),
    ("visual.scene.size=0.01", "visual.scene.size"),  # neighbours would touch
    ("visual.scene.colour=[2,0,0]", "visual.scene.colour"),
    ("visual.camera.neck=[-60,0,0]", "visual.camera.neck"),  # outside the neck's limits
    ("visual.camera.neck=[10,0,0]", "visual.camera.neck"),  # the eyes cannot look down far enough
    ("visual.camera.neck=[-35,0,0]", "visual.camera.neck"),  # the line no longer fits the image
    ("visual.camera.eye=middle", "visual.camera.eye"),
    ("visual.camera.width=0", "visual.camera.width"),
    ("visual.camera.noise=-1", "visual.camera.noise"),
    ("visual.source=dream", "visual.source"),
    ("visual.camera.neck=[-15,0]", "visual.camera.neck"),
    ("visual.scene.jitter_steps=0", "visual.scene.jitter_steps"),
    ("visual.scene.jitter=-0.001", "visual.scene.jitter"),
]


@pytest.mark.parametrize("override, key", BAD)
def test_bad_scene_keys_are_refused_naming_the_key(override, key):
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose("config", ["visual=camera", override])
    with pytest.raises(ConfigError) as error:
        validate(cfg)
    assert error.value.key == key


@pytest.mark.parametrize("override", ["visual.scene.size=0.004", "visual.camera.noise=0.1"])
def test_a_scene_key_without_the_camera_is_refused_not_ignored(override):
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose("config", [override])
    with pytest.raises(ConfigError, match="add visual=camera") as error:
        validate(cfg)
    assert error.value.key == override.split("=")[0]


def test_a_bad_scene_on_the_command_line_is_one_line_and_exit_2(tmp_path):
    proc = run_countgrid("visual=camera", "visual.scene.size=0.01", "debug=smoke", cwd=tmp_path, check=False)
    assert proc.returncode == 2 and "visual.scene.size" in proc.stderr and "Traceback" not in proc.stderr
    assert not list(tmp_path.glob("outputs/*/*/results.csv"))


def test_the_camera_is_part_of_the_store_key(robot):
    maps, _ = camera.bank(robot, visual())
    def key(camera):
        arch = Architecture(("trigger", "visual"), ("numbers",), False, 8)
        return keys.network_key(Job("c1", arch, Layout(12, 10, 20, "stay", camera=camera), Optimiser(0.005), 10,
                                    0, (0,)), 0)

    noisy = CameraMaps.of(maps.counts, 0.05)
    assert len({key(None), key(maps), key(noisy)}) == 3


def test_a_camera_run_draws_its_scene_and_reports_the_check(app, tmp_path):
    app("visual=camera", "condition=c1", "debug=smoke", "hydra.run.dir=run")
    report = (tmp_path / "run" / "report.md").read_text()
    assert "right eye" in report and "largest difference 0" in report
    assert (tmp_path / "run" / "figures" / "scene.png").exists()
    info = OmegaConf.load(tmp_path / "run" / "run.json")
    assert info.camera.largest_error == 0
    # the report draws it from the run's saved config: built again without figures/, or elsewhere, it has it
    shutil.rmtree(tmp_path / "run" / "figures")
    app(str(tmp_path / "run"), module="countgrid.report")
    app(str(tmp_path / "run"), "--out", str(tmp_path / "elsewhere"), module="countgrid.report")
    for out in ("run", "elsewhere"):
        assert (tmp_path / out / "figures" / "scene.png").stat().st_size > 0
        assert "![a scene through the iCub's eye](figures/scene.png)" in (tmp_path / out / "report.md").read_text()


@pytest.mark.parametrize("visual", ["camera", "ideal"])
def test_the_camera_studys_title_names_the_map_it_ran_with(visual):
    """`+study=camera visual=ideal` is the same cells with the ideal map: its report must not say camera."""
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose("config", ["+study=camera", f"visual={visual}"])
    assert f"the visual map from {visual} " in cfg.study.title
