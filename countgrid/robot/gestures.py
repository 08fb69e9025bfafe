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
    preprocessing: str = "mean-centred, unscaled"  # how the PCA saw the angles, as the table's header says


def targets(cfg) -> np.ndarray:
    """The line's locations, loc00 (y_from) first: spacing `ends` puts the first and last at the line's
    ends; `cells` divides the line into `count` equal cells and puts a location at each cell's centre."""
    t = cfg.targets
    count = int(t.count)
    if t.get("spacing", "ends") == "cells":
        y = t.y_from + (t.y_to - t.y_from) * (np.arange(count) + 0.5) / count
    else:
        y = np.linspace(t.y_from, t.y_to, count)
    return np.column_stack([np.full_like(y, t.x), y, np.full_like(y, t.z)])


def pca(X: np.ndarray, components: int, standardise: bool = False,
        fitted: slice = slice(None)) -> tuple[np.ndarray, np.ndarray]:
    """PCA of the rows `fitted` of X, mean-centred and (standardise) divided by each column's SD: every
    row's scores [n, components] and the fitted rows' explained variance ratios.

    Signs are fixed so that each component's largest loading is positive (SVD's sign is arbitrary).
    """
    fit = X[fitted]
    mean = fit.mean(axis=0)
    centred = X - mean
    if standardise:  # the population SD, as scikit-learn's StandardScaler; no division at all otherwise
        sd = fit.std(axis=0)
        if not (sd > 0).all():
            raise ValueError("a recorded joint does not move over the fitted postures: it cannot be standardised")
        centred = centred / sd
    _, s, vt = np.linalg.svd(centred[fitted], full_matrices=False)
    flip = np.sign(vt[np.arange(len(vt)), np.abs(vt).argmax(axis=1)])
    vt = vt * flip[:, None]
    explained = s**2 / np.sum(s**2)
    return centred @ vt[:components].T, explained[:components]


def preprocessing(cfg) -> str:
    """The PCA's preprocessing in words (the table's header)."""
    standardised = cfg.get("pca_scaling", "centred") == "standardised"
    words = "standardised per joint" if standardised else "mean-centred, unscaled"
    if cfg.get("pca_fit", "postures") == "targets":
        words += f"; fitted on the {int(cfg.targets.count)} targets, the base projected"
    return words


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
    """Solve every target (from the base posture, or from the previous pointing's: robot.solver.start), move
    the simulated arm there, record the posture, and reduce the 21 postures by PCA."""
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
    sequential = cfg.solver.get("start", "base") == "previous"
    rows, reach, solutions = [], [], []
    with Arm(urdf(chain, dict(cfg.limits), dict(cfg.fixed)), sim.gravity) as arm:
        base_controlled = {n: base[chain.joints.index(n)] for n in arm.joints}
        arm.set(base_controlled)
        start = base
        for i, goal in enumerate(goals):
            # from the base posture (the guess only there: it stands in for a base SLSQP cannot leave), or,
            # one after the other, from the posture the previous pointing left the arm in, as read back
            q = solve(prob, goal, start, guess if start is base else None)
            if not sequential:
                arm.set(base_controlled)
            read = arm.move({n: q[chain.joints.index(n)] for n in arm.joints}, sim.trajectory_time,
                            sim.settle_time, sim.max_force, sim.position_gain)
            recorded = {n: q[chain.joints.index(n)] for n in RECORDED} if solver_record else dict(zip(arm.joints, read))
            rows.append([recorded[n] for n in RECORDED])
            solutions.append(q)
            if sequential:
                start = q.copy()
                start[[chain.joints.index(n) for n in arm.joints]] = read
            hand = arm.hand()
            reach.append({"location": f"loc{i:02d}", "x": goal[0], "y": goal[1], "z": goal[2],
                          "solver_error_m": float(np.linalg.norm(chain.hand(q) - goal)),
                          "hand_error_m": float(np.linalg.norm(hand - goal)),
                          **{f"solver_{n}": q[chain.joints.index(n)] for n in RECORDED}})
        picture = None
        if render:
            pic = cfg.picture
            arm.set({n: solutions[pic.target][chain.joints.index(n)] for n in arm.joints})
            picture = arm.render(goals, pic.target, pic.width, pic.height)
    rows.append([base[chain.joints.index(n)] for n in RECORDED])
    X = np.array(rows)
    scores, explained = pca(X, int(cfg.pca_components), cfg.get("pca_scaling", "centred") == "standardised",
                            slice(0, len(goals)) if cfg.get("pca_fit", "postures") == "targets" else slice(None))
    names = [f"loc{i:02d}" for i in range(len(goals))] + ["base"]
    frame = pd.DataFrame(X, index=pd.Index(names, name="name"), columns=list(RECORDED))
    for c in range(scores.shape[1]):
        frame[f"pc{c + 1}"] = scores[:, c]
    return Pointing(frame, explained, pd.DataFrame(reach), picture, preprocessing(cfg))


def write_table(path: Path, pointing: Pointing) -> None:
    """postures.csv with a header line recording the explained variance of the kept components."""
    ratios = ", ".join(f"pc{i + 1} {r:.6f}" for i, r in enumerate(pointing.explained))
    header = (f"# countgrid gesture table: joint angles in radians; PCA ({pointing.preprocessing}) explained "
              f"variance: {ratios}; total {pointing.explained.sum():.6f}\n")
    write_atomic(path, lambda tmp: tmp.write_text(header + pointing.postures.to_csv(float_format="%.10f")))
