"""The arm in PyBullet (DIRECT mode): moved to a posture under position control, read back, rendered."""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import numpy as np


def _quiet_import():
    """pybullet, without the build-time banner its C module writes to stderr on import: a command's error
    stays its one line."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            import pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
    return pybullet


pb = _quiet_import()

TIME_STEP = 1.0 / 240.0


class Arm:
    """A PyBullet session holding the arm URDF; use as a context manager."""

    def __init__(self, urdf_text: str, gravity: float = -9.81):
        self.client = pb.connect(pb.DIRECT)
        pb.setGravity(0, 0, gravity, physicsClientId=self.client)
        pb.setTimeStep(TIME_STEP, physicsClientId=self.client)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "icub_arm.urdf"
            path.write_text(urdf_text)
            self.body = pb.loadURDF(str(path), useFixedBase=1, physicsClientId=self.client)
        self.joints, self.links = {}, {}
        for j in range(pb.getNumJoints(self.body, physicsClientId=self.client)):
            info = pb.getJointInfo(self.body, j, physicsClientId=self.client)
            name = info[1].decode()
            self.links[info[12].decode()] = j  # link index = index of the joint whose child it is
            if info[2] == pb.JOINT_REVOLUTE:
                self.joints[name] = j

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        pb.disconnect(self.client)

    def set(self, angles: dict[str, float]) -> None:
        """Place the arm kinematically (no simulation), e.g. at the base posture."""
        for name, value in angles.items():
            pb.resetJointState(self.body, self.joints[name], value, physicsClientId=self.client)

    def angles(self, names) -> np.ndarray:
        states = pb.getJointStates(self.body, [self.joints[n] for n in names], physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def move(self, target: dict[str, float], trajectory_time: float, settle_time: float,
             max_force: float, position_gain: float) -> np.ndarray:
        """Drive the joints to `target` along a minimum-jerk path (as the iCub controller does), then
        hold for settle_time; returns the joint angles read back from the simulation."""
        names = list(target)
        ids = [self.joints[n] for n in names]
        start, goal = self.angles(names), np.array([target[n] for n in names])
        steps = round(trajectory_time / TIME_STEP)
        hold = round(settle_time / TIME_STEP)
        for i in range(1, steps + hold + 1):
            s = min(i / max(steps, 1), 1.0)
            blend = 10 * s**3 - 15 * s**4 + 6 * s**5
            pb.setJointMotorControlArray(
                self.body, ids, pb.POSITION_CONTROL, targetPositions=list(start + blend * (goal - start)),
                forces=[max_force] * len(ids), positionGains=[position_gain] * len(ids),
                physicsClientId=self.client)
            pb.stepSimulation(physicsClientId=self.client)
        return self.angles(names)

    def link_position(self, name: str) -> np.ndarray:
        state = pb.getLinkState(self.body, self.links[name], computeForwardKinematics=1,
                                physicsClientId=self.client)
        return np.array(state[4])  # the URDF link frame, not the centre of mass

    def hand(self) -> np.ndarray:
        return self.link_position("hand_link")

    def render(self, targets: np.ndarray, highlight: int, width: int, height: int) -> np.ndarray:
        """An RGB picture (TinyRenderer, offscreen) of the arm with every target drawn as a sphere."""
        c = self.client
        bodies = []
        for i, t in enumerate(targets):
            color = [0.1, 0.75, 0.2, 1] if i == highlight else [0.85, 0.15, 0.15, 1]
            shape = pb.createVisualShape(pb.GEOM_SPHERE, radius=0.007, rgbaColor=color, physicsClientId=c)
            bodies.append(pb.createMultiBody(baseMass=0, baseVisualShapeIndex=shape, basePosition=list(t),
                                             physicsClientId=c))
        # The robot faces -x (root frame: x backward, z up): look from in front, a little to its right.
        view = pb.computeViewMatrix(cameraEyePosition=[-0.75, 0.45, 0.55], cameraTargetPosition=[-0.12, 0.0, 0.1],
                                    cameraUpVector=[0, 0, 1], physicsClientId=c)
        proj = pb.computeProjectionMatrixFOV(fov=45, aspect=width / height, nearVal=0.05, farVal=5.0,
                                             physicsClientId=c)
        _, _, rgba, _, _ = pb.getCameraImage(width, height, view, proj, renderer=pb.ER_TINY_RENDERER,
                                             physicsClientId=c)
        for b in bodies:
            pb.removeBody(b, physicsClientId=c)
        return np.reshape(np.asarray(rgba, dtype=np.uint8), (height, width, 4))[:, :, :3]
