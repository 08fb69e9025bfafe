"""The iCub arm chain from its DH table: forward kinematics in numpy, and a URDF written from it.

Conventions (docs/robot.md#1-root-frame-and-dh-convention): standard DH, A_i = Rz(q_i + offset_i) Tz(d_i)
Tx(a_i) Rx(alpha_i); T_root_hand = H0 A_0 ... A_9. In the URDF, joint k is a revolute joint about its
local z whose origin is H0 (k = 0) or Rz(offset) Tz(d) Tx(a) Rx(alpha) of DH row k-1; a joint held at
a fixed angle becomes a fixed joint with that rotation folded into its origin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

H0 = np.array([[0.0, -1, 0, 0], [0, 0, -1, 0], [1, 0, 0, 0], [0, 0, 0, 1]])
ELBOW_FRAME = 6  # the solver's elbow point: origin of DH frame 6 (after the three shoulder links)


def rot_z(q: float) -> np.ndarray:
    c, s = np.cos(q), np.sin(q)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def dh_link(a: float, d: float, alpha: float, offset: float) -> np.ndarray:
    """Rz(offset) Tz(d) Tx(a) Rx(alpha): the fixed part of a DH link (offset in radians)."""
    ca, sa, co, so = np.cos(alpha), np.sin(alpha), np.cos(offset), np.sin(offset)
    return np.array([
        [co, -so * ca, so * sa, a * co],
        [so, co * ca, -co * sa, a * so],
        [0, sa, ca, d],
        [0, 0, 0, 1.0],
    ])


@dataclass(frozen=True)
class Chain:
    """The 10-joint torso + right-arm chain; angles in radians, in chain order."""

    joints: tuple[str, ...]
    links: tuple[np.ndarray, ...]  # fixed DH part of each link, 4 x 4

    @classmethod
    def from_config(cls, dh: dict) -> Chain:
        joints = tuple(dh)
        links = tuple(dh_link(a, d, alpha, np.deg2rad(off)) for a, d, alpha, off in dh.values())
        return cls(joints, links)

    def frames(self, q: np.ndarray) -> list[np.ndarray]:
        """Root-frame poses of DH frames 1..10 (frame 10 = the palm) for joint angles q [10]."""
        T, out = H0, []
        for qi, link in zip(q, self.links):
            T = T @ rot_z(qi) @ link
            out.append(T)
        return out

    def hand(self, q: np.ndarray) -> np.ndarray:
        return self.frames(q)[-1][:3, 3]

    def elbow(self, q: np.ndarray) -> np.ndarray:
        return self.frames(q)[ELBOW_FRAME - 1][:3, 3]

    def joint_origin(self, k: int) -> np.ndarray:
        """Origin of URDF joint k in its parent link's frame (before the joint's own rotation)."""
        return H0 if k == 0 else self.links[k - 1]


def xyz_rpy(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A 4 x 4 pose as URDF xyz and fixed-axis roll, pitch, yaw (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    R = T[:3, :3]
    pitch = np.arcsin(np.clip(-R[2, 0], -1.0, 1.0))
    if abs(R[2, 0]) < 1 - 1e-9:
        roll, yaw = np.arctan2(R[2, 1], R[2, 2]), np.arctan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: only a combination of roll and yaw is defined; put it all in roll
        yaw = 0.0
        roll = np.arctan2(-R[1, 2], R[1, 1])
    return T[:3, 3].copy(), np.array([roll, pitch, yaw])


def rpy_matrix(rpy) -> np.ndarray:
    r, p, y = rpy
    Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _fmt(v) -> str:
    return " ".join(f"{x:.9g}" for x in v)


def _segment_visual(vector: np.ndarray, radius: float, rgba: str) -> str:
    """A cylinder from the link origin along `vector` (in the link frame)."""
    length = float(np.linalg.norm(vector))
    if length < 1e-6:
        return ""
    z = vector / length
    # Rotation taking the cylinder's z axis onto `vector`.
    x = np.cross([0.0, 0.0, 1.0], z) if abs(z[2]) < 0.999 else np.array([1.0, 0.0, 0.0])
    x = x / np.linalg.norm(x) if np.linalg.norm(x) > 0 else np.array([1.0, 0, 0])
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, y, z])
    T[:3, 3] = vector / 2
    xyz, rpy = xyz_rpy(T)
    return (f'<visual><origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>'
            f'<geometry><cylinder radius="{radius}" length="{length:.6f}"/></geometry>'
            f'<material name="m{rgba.replace(" ", "_")}"><color rgba="{rgba}"/></material></visual>')


def urdf(chain: Chain, limits: dict, fixed: dict, mass: float = 0.3) -> str:
    """A primitive-shape URDF of the chain: controlled joints revolute with limits (degrees in `limits`),
    joints in `fixed` (degrees) frozen at their angle; a fixed `hand` link at the palm frame."""
    inertial = (f'<inertial><mass value="{mass}"/><origin xyz="0 0 0"/>'
                '<inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>')
    parts = ['<?xml version="1.0"?>', '<robot name="icub_right_arm">',
             '<link name="root_link">' + inertial
             # torso, head and hips: only for the picture
             + '<visual><origin xyz="0.02 0 0.1"/><geometry><box size="0.09 0.16 0.2"/></geometry>'
             '<material name="torso"><color rgba="0.75 0.75 0.8 1"/></material></visual>'
             '<visual><origin xyz="0.0 0 0.32"/><geometry><sphere radius="0.07"/></geometry>'
             '<material name="torso"/></visual>'
             '<visual><origin xyz="0.0 0 -0.07"/><geometry><box size="0.08 0.2 0.08"/></geometry>'
             '<material name="torso"/></visual></link>']
    names = list(chain.joints) + ["hand"]
    for k, name in enumerate(names):
        origin = chain.joint_origin(k) if name != "hand" else chain.links[-1]
        parent = "root_link" if k == 0 else f"{names[k - 1]}_link"
        if name in fixed:
            origin = origin @ rot_z(np.deg2rad(fixed[name]))
        # Visual of the parent side: a segment from this joint's parent origin to this joint.
        xyz, rpy = xyz_rpy(origin)
        if name in fixed or name == "hand":
            joint = f'<joint name="{name}" type="fixed">'
        else:
            lo, hi = np.deg2rad(limits[name])
            joint = (f'<joint name="{name}" type="revolute"><axis xyz="0 0 1"/>'
                     f'<limit lower="{lo:.9g}" upper="{hi:.9g}" effort="100" velocity="10"/>')
        parts.append(joint + f'<parent link="{parent}"/><child link="{name}_link"/>'
                     f'<origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/></joint>')
        next_origin = (chain.joint_origin(k + 1) if k + 1 < len(chain.joints)
                       else chain.links[-1] if k + 1 == len(chain.joints) else None)
        visual = ""
        if next_origin is not None:
            visual = _segment_visual(next_origin[:3, 3], 0.02, "0.2 0.35 0.8 1")
        else:  # the pointing finger
            visual = _segment_visual(np.array([0.05, 0.0, 0.0]), 0.008, "0.9 0.7 0.5 1")
        parts.append(f'<link name="{name}_link">{inertial}{visual}</link>')
    parts.append("</robot>")
    return "\n".join(parts)
