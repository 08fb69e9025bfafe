"""The iCub's eye looking at objects on the pointing line: the visual input as the robot's camera sees it.

- The eye: iKin's iCubEye chain (conf/robot/icub.yaml `eye`, sourced there), torso straight, the neck at
  `visual.camera.neck`, the eye's tilt and pan turned (within their limits) so that its optical axis goes
  through the centre of the line, as the gaze controller fixates a point. Intrinsics: iCub_SIM's cameras.
- The scene: a table and one object per chosen location (shape, size, colour: `visual.scene`), the
  object's centre at the location's pointing target, rendered headless by PyBullet's TinyRenderer.
- The map: the object mask (PyBullet's segmentation of the render: the pixels where an object is seen)
  pooled into the locations' image regions (each pixel goes to the location whose projection is nearest
  along the line's image), then L1-normalised as the ideal map is (docs/model.md#sequences-and-targets).
Training cannot render 22 images a step, so `bank` renders each location's object alone (at each jitter
position) once; a scene's map is the sum of its objects' (exact while objects neither overlap nor hide
one another in the image, which `bank` checks against real renders of random full scenes).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from countgrid.model.visual import CameraMaps
from countgrid.robot.gestures import targets
from countgrid.robot.kinematics import Chain
from countgrid.robot.simulation import pb

SHAPES = ("sphere", "box", "cylinder")
EYES = ("right", "left")
NECK = ("neck_pitch", "neck_roll", "neck_yaw")
EYE_JOINTS = ("eyes_tilt", "eye_pan")
CHECK_SCENES = 30  # random full scenes rendered to check the composed maps
EXAMPLE = (1, 4, 5, 11, 17)  # the scene a run's figures/scene.png shows


class SceneError(ValueError):
    """A scene or camera the map cannot be made from; the message names the key and what is allowed."""

    def __init__(self, key: str, message: str):
        super().__init__(message)
        self.key = key


@dataclass(frozen=True)
class Eye:
    """The camera: its pose in the root frame (z the optical axis, x right, y down) and its intrinsics."""

    pose: np.ndarray  # 4 x 4, root <- camera
    width: int
    height: int
    focal: float  # px; the principal point is the image centre
    angles: dict  # the eye chain's joint angles, degrees

    def project(self, points: np.ndarray) -> np.ndarray:
        """[N, 3] root-frame points -> [N, 3]: pixel u (right), v (down), depth along the optical axis."""
        R, t = self.pose[:3, :3], self.pose[:3, 3]
        cam = (points - t) @ R
        z = cam[:, 2]
        u = self.focal * cam[:, 0] / z + self.width / 2
        return np.column_stack([u, self.focal * cam[:, 1] / z + self.height / 2, z])


def eye_chain(robot, eye: str) -> Chain:
    rows = {k: list(v) for k, v in robot.eye.dh.items()}
    if eye == "left":  # iCubEye "left": the eye-tilt link's d changes sign
        rows["eyes_tilt"][1] = -rows["eyes_tilt"][1]
    return Chain.from_config(rows)


def look(robot, camera) -> Eye:
    """The eye with the neck at camera.neck and the eyes fixating the line's centre (SceneError if they can't)."""
    chain = eye_chain(robot, str(camera.eye))
    limits = {k: np.deg2rad(v) for k, v in robot.eye.limits.items()}
    q = np.zeros(len(chain.joints))
    for name, value in zip(NECK, camera.neck):
        lo, hi = limits[name]
        if not lo <= np.deg2rad(value) <= hi:
            raise SceneError("visual.camera.neck", f"{name} {value} deg is outside its limits "
                             f"{np.rad2deg(lo):.0f}..{np.rad2deg(hi):.0f} deg")
        q[chain.joints.index(name)] = np.deg2rad(value)
    centre = targets(robot).mean(axis=0)
    idx = [chain.joints.index(n) for n in EYE_JOINTS]

    def miss(x):  # the fixation point off the optical axis, in the camera's x and y (direction cosines)
        q[idx] = x
        T = chain.frames(q)[-1]
        d = centre - T[:3, 3]
        return (T[:3, :2].T @ d) / np.linalg.norm(d)

    lo, hi = np.array([limits[n][0] for n in EYE_JOINTS]), np.array([limits[n][1] for n in EYE_JOINTS])
    fit = least_squares(miss, np.zeros(2), bounds=(lo, hi))
    if np.abs(fit.fun).max() > 1e-6:
        raise SceneError("visual.camera.neck", f"with the neck at {list(camera.neck)} deg the eyes cannot fixate the "
                         "line's centre within their limits (tilt -35..15, pan -50..50 deg)")
    q[idx] = fit.x
    angles = {n: float(np.rad2deg(q[chain.joints.index(n)])) for n in NECK + EYE_JOINTS}
    return Eye(chain.frames(q)[-1], int(camera.width), int(camera.height), float(camera.focal), angles)


def positions(robot, scene) -> np.ndarray:
    """[L, J, 3] where each location's object stands: its target, moved by each of the jitter offsets."""
    base = targets(robot)
    steps = int(scene.jitter_steps) if scene.jitter > 0 else 1
    grid = np.linspace(-scene.jitter, scene.jitter, steps) if steps > 1 else np.zeros(1)
    offsets = np.array([[dx, dy, 0.0] for dx in grid for dy in grid])
    return base[:, None, :] + offsets[None]


def check(robot, visual) -> Eye:
    """Every scene and camera key usable (SceneError otherwise); returns the eye."""
    scene, camera = visual.scene, visual.camera
    if len(camera.neck) != len(NECK):
        raise SceneError("visual.camera.neck", f"three angles in degrees: {', '.join(NECK)}")
    if scene.shape not in SHAPES:
        raise SceneError("visual.scene.shape", f"allowed values: {', '.join(SHAPES)}")
    if str(camera.eye) not in EYES:
        raise SceneError("visual.camera.eye", f"allowed values: {', '.join(EYES)}")
    for key, value in (("visual.scene.size", scene.size), ("visual.camera.focal", camera.focal)):
        if not value > 0:
            raise SceneError(key, "it must be a positive number")
    for key in ("width", "height"):
        if not (isinstance(camera[key], int) and camera[key] > 0):
            raise SceneError(f"visual.camera.{key}", "it must be a positive integer (pixels)")
    if not scene.jitter >= 0:
        raise SceneError("visual.scene.jitter", "a distance >= 0 (m)")
    if not scene.jitter_steps >= 1:
        raise SceneError("visual.scene.jitter_steps", "an integer >= 1 (positions along each axis)")
    if not visual.camera.noise >= 0:
        raise SceneError("visual.camera.noise", "it must be a number >= 0")
    for key in ("colour", "table"):
        rgb = list(scene[key])
        if len(rgb) != 3 or not all(0 <= c <= 1 for c in rgb):
            raise SceneError(f"visual.scene.{key}", "three numbers in 0..1 (red, green, blue)")
    line = targets(robot)
    spacing = float(np.linalg.norm(line[1] - line[0]))
    if scene.size + scene.jitter >= spacing / 2:  # neighbours jittered towards each other, along the line
        raise SceneError("visual.scene.size", f"objects of size {scene.size} m with jitter {scene.jitter} m could "
                         f"touch their neighbours (locations {spacing:.4f} m apart): size + jitter must stay below "
                         f"{spacing / 2:.4f} m")
    eye = look(robot, camera)
    uvz = eye.project(positions(robot, scene).reshape(-1, 3))
    margin = eye.focal * scene.size / uvz[:, 2]  # the positions are jittered already
    inside = (uvz[:, 2] > 0) & (uvz[:, 0] - margin >= 0) & (uvz[:, 0] + margin < eye.width) \
        & (uvz[:, 1] - margin >= 0) & (uvz[:, 1] + margin < eye.height)
    if not inside.all():
        raise SceneError("visual.camera.neck", "the eye does not see every location whole; turn the neck "
                         "(visual.camera.neck) or widen the view (visual.camera.focal, width, height)")
    return eye


class Scene:
    """A PyBullet session (DIRECT, no display) with the table; objects added and removed per render."""

    def __init__(self, robot, scene, eye: Eye):
        self.client = pb.connect(pb.DIRECT)
        self.scene, self.eye = scene, eye
        line = targets(robot)
        top = float(line[0, 2] - scene.size)  # the objects stand on the table
        shape = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[0.12, 0.25, 0.005], rgbaColor=[*scene.table, 1],
                                     physicsClientId=self.client)
        self.table = pb.createMultiBody(0, baseVisualShapeIndex=shape,
                                        basePosition=[float(line[:, 0].mean()), 0.0, top - 0.005],
                                        physicsClientId=self.client)
        up = -eye.pose[:3, 1]  # the camera's y points down in the image
        self.view = pb.computeViewMatrix(list(eye.pose[:3, 3]), list(eye.pose[:3, 3] + eye.pose[:3, 2]), list(up),
                                         physicsClientId=self.client)
        fov = float(np.rad2deg(2 * np.arctan(eye.height / 2 / eye.focal)))
        self.projection = pb.computeProjectionMatrixFOV(fov, eye.width / eye.height, 0.01, 3.0,
                                                        physicsClientId=self.client)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        pb.disconnect(self.client)

    def _object(self, position) -> int:
        s, c = self.scene, self.client
        rgba = [*s.colour, 1]
        if s.shape == "sphere":
            shape = pb.createVisualShape(pb.GEOM_SPHERE, radius=s.size, rgbaColor=rgba, physicsClientId=c)
        elif s.shape == "box":
            shape = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[s.size] * 3, rgbaColor=rgba, physicsClientId=c)
        else:
            shape = pb.createVisualShape(pb.GEOM_CYLINDER, radius=s.size, length=2 * s.size, rgbaColor=rgba,
                                         physicsClientId=c)
        return pb.createMultiBody(0, baseVisualShapeIndex=shape, basePosition=list(map(float, position)),
                                  physicsClientId=c)

    def render(self, objects: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """[K, 3] object positions -> the RGB image [H, W, 3] and the object mask [H, W]."""
        ids = [self._object(p) for p in objects]
        _, _, rgba, _, seg = pb.getCameraImage(self.eye.width, self.eye.height, self.view, self.projection,
                                               renderer=pb.ER_TINY_RENDERER, physicsClientId=self.client)
        for i in ids:
            pb.removeBody(i, physicsClientId=self.client)
        seg = np.reshape(np.asarray(seg), (self.eye.height, self.eye.width))
        rgb = np.reshape(np.asarray(rgba, dtype=np.uint8), (self.eye.height, self.eye.width, 4))[:, :, :3]
        return rgb, np.isin(seg, ids)


def regions(eye: Eye, line: np.ndarray) -> np.ndarray:
    """[H, W] the location each pixel belongs to: the nearest location's projection along the line's image."""
    uv = eye.project(line)[:, :2]
    direction = (uv[-1] - uv[0]) / np.linalg.norm(uv[-1] - uv[0])
    along = (uv - uv[0]) @ direction  # [L], increasing left to right
    v, u = np.mgrid[0 : eye.height, 0 : eye.width]
    pixel = (np.stack([u, v], axis=-1) - uv[0]) @ direction
    return np.abs(pixel[..., None] - along).argmin(axis=-1)


def pooled(mask: np.ndarray, region: np.ndarray, locations: int) -> np.ndarray:
    """[L] object pixels in each location's region."""
    return np.bincount(region[mask], minlength=locations).astype(float)


def bank(robot, visual, rng: np.random.Generator | None = None) -> tuple[CameraMaps, dict]:
    """Render each location's object alone at each jitter position, and check the sum of objects' maps
    against real renders of CHECK_SCENES random full scenes; returns the maps and what the check found."""
    eye = check(robot, visual)
    line = targets(robot)
    where = positions(robot, visual.scene)  # [L, J, 3]
    L, J = where.shape[:2]
    region = regions(eye, line)
    counts = np.zeros((L, J, L))
    rng = rng or np.random.default_rng(0)
    with Scene(robot, visual.scene, eye) as scene:
        for loc in range(L):
            for j in range(J):
                counts[loc, j] = pooled(scene.render(where[loc, j][None])[1], region, L)
        maps = CameraMaps.of(counts, float(visual.camera.noise))
        worst = 0.0
        for _ in range(CHECK_SCENES):
            chosen = np.zeros(L, dtype=bool)
            chosen[rng.choice(L, rng.integers(1, L + 1), replace=False)] = True
            variant = rng.integers(J, size=L)
            real = pooled(scene.render(where[np.flatnonzero(chosen), variant[chosen]])[1], region, L)
            composed = counts[np.arange(L), variant][chosen].sum(axis=0)
            worst = max(worst, float(np.abs(real / real.sum() - composed / composed.sum()).max()))
    info = {"eye": str(visual.camera.eye), "angles_deg": eye.angles, "renders": L * J,
            "object_pixels": [float(counts[loc].sum(axis=-1).mean()) for loc in range(L)],
            "checked_scenes": CHECK_SCENES, "largest_error": worst,
            "checksum": hashlib.sha256(counts.tobytes()).hexdigest()[:16]}
    return maps, info


def picture(robot, visual, objects: list[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A scene with objects at the given locations: the camera image, its object mask and its map (normalised)."""
    eye = check(robot, visual)
    line = targets(robot)
    with Scene(robot, visual.scene, eye) as scene:
        rgb, mask = scene.render(line[objects])
    counts = pooled(mask, regions(eye, line), len(line))
    return rgb, mask, counts / max(counts.sum(), 1)
