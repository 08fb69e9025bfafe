"""From the robot config to the gesture table: solve, simulate, read back, reduce by PCA.

What the table is for: docs/model.md#the-gesture-signal-and-the-robot; the robot's facts: docs/robot.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from countgrid.files import write_atomic
from countgrid.robot.kinematics import Chain, urdf
from countgrid.robot.simulation import Arm
from countgrid.robot.solver import Problem, solve

RECORDED = ("torso_pitch", "torso_yaw", "shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow")


@dataclass
class Pointing:
    """Everything one regeneration produced."""

    postures: pd.DataFrame  # 21 rows (loc00..loc19, base): recorded joints (rad) and pc1..pc3
    explained: np.ndarray  # explained variance ratio of the kept components
    reach: pd.DataFrame  # per target: target, solver and simulated hand positions, errors
    picture: np.ndarray | None


def targets(cfg) -> np.ndarray:
    t = cfg.targets
    y = np.linspace(t.y_from, t.y_to, int(t.count))
    return np.column_stack([np.full_like(y, t.x), y, np.full_like(y, t.z)])


def pca(X: np.ndarray, components: int) -> tuple[np.ndarray, np.ndarray]:
    """Mean-centred, unscaled PCA: scores [n, components] and explained variance ratios.

    Signs are fixed so that each component's largest loading is positive (SVD's sign is arbitrary).
    """
    centred = X - X.mean(axis=0)
    _, s, vt = np.linalg.svd(centred, full_matrices=False)
    flip = np.sign(vt[np.arange(len(vt)), np.abs(vt).argmax(axis=1)])
    vt = vt * flip[:, None]
    explained = s**2 / np.sum(s**2)
    return centred @ vt[:components].T, explained[:components]


def problem(cfg, chain: Chain) -> Problem:
    idx = tuple(chain.joints.index(n) for n in cfg.controlled)
    lim = np.deg2rad(np.array([cfg.limits[n] for n in cfg.controlled], dtype=float))
    s = cfg.solver
    return Problem(chain, idx, lim[:, 0], lim[:, 1], s.elbow_weight, s.elbow_target_z, s.rest_weight,
                   {k: np.deg2rad(v) for k, v in s.rest_torso.items()}, bool(s.shoulder_constraints),
                   float(s.max_abduction))


def posture(chain: Chain, degrees: dict) -> np.ndarray:
    """A full posture (radians) from joint angles in degrees; joints not named are at 0."""
    q = np.zeros(len(chain.joints))
    for name, deg in degrees.items():
        q[chain.joints.index(name)] = np.deg2rad(deg)
    return q


def point(cfg, render: bool = True) -> Pointing:
    """Solve every target from the base posture, move the simulated arm there, and record the posture."""
    chain = Chain.from_config({k: list(v) for k, v in cfg.dh.items()})
    missing = [n for n in RECORDED if n not in cfg.controlled]
    if missing:
        raise ValueError(f"robot.controlled must include the recorded joints; missing: {', '.join(missing)}")
    base = posture(chain, {**cfg.fixed, **cfg.base})
    guess = None if cfg.solver.get("guess") is None else posture(chain, {**cfg.fixed, **cfg.base, **cfg.solver.guess})
    solver_record = cfg.get("record", "simulated") == "solver"
    prob = problem(cfg, chain)
    goals = targets(cfg)
    sim = cfg.simulation
    rows, reach = [], []
    with Arm(urdf(chain, dict(cfg.limits), dict(cfg.fixed)), sim.gravity) as arm:
        base_controlled = {n: base[chain.joints.index(n)] for n in arm.joints}
        for i, goal in enumerate(goals):
            q = solve(prob, goal, base, guess)  # independent solves, each from the base posture
            arm.set(base_controlled)
            read = arm.move({n: q[chain.joints.index(n)] for n in arm.joints}, sim.trajectory_time,
                            sim.settle_time, sim.max_force, sim.position_gain)
            recorded = {n: q[chain.joints.index(n)] for n in RECORDED} if solver_record else dict(zip(arm.joints, read))
            rows.append([recorded[n] for n in RECORDED])
            hand = arm.hand()
            reach.append({"location": f"loc{i:02d}", "x": goal[0], "y": goal[1], "z": goal[2],
                          "solver_error_m": float(np.linalg.norm(chain.hand(q) - goal)),
                          "hand_error_m": float(np.linalg.norm(hand - goal)),
                          **{f"solver_{n}": q[chain.joints.index(n)] for n in RECORDED}})
        picture = None
        if render:
            pic = cfg.picture
            arm.set(base_controlled)
            q = solve(prob, goals[pic.target], base, guess)
            arm.set({n: q[chain.joints.index(n)] for n in arm.joints})
            picture = arm.render(goals, pic.target, pic.width, pic.height)
    rows.append([base[chain.joints.index(n)] for n in RECORDED])
    X = np.array(rows)
    scores, explained = pca(X, int(cfg.pca_components))
    names = [f"loc{i:02d}" for i in range(len(goals))] + ["base"]
    frame = pd.DataFrame(X, index=pd.Index(names, name="name"), columns=list(RECORDED))
    for c in range(scores.shape[1]):
        frame[f"pc{c + 1}"] = scores[:, c]
    return Pointing(frame, explained, pd.DataFrame(reach), picture)


def write_table(path: Path, pointing: Pointing) -> None:
    """postures.csv with a header line recording the explained variance of the kept components."""
    ratios = ", ".join(f"pc{i + 1} {r:.6f}" for i, r in enumerate(pointing.explained))
    header = (f"# countgrid gesture table: joint angles in radians; PCA (mean-centred, unscaled) explained "
              f"variance: {ratios}; total {pointing.explained.sum():.6f}\n")
    write_atomic(path, lambda tmp: tmp.write_text(header + pointing.postures.to_csv(float_format="%.10f")))
