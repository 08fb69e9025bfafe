"""The posture the iCub Cartesian solver would pick for a pointing target (docs/robot.md, sections 5a-5c).

iKin solves, from the current posture, with IPOPT:
    min  w2 (z_elbow - z2)^2 + w3 sum_i (qr_i - q_i)^2
    s.t. hand position = target (hard), joint limits, the shoulder's linear constraints.
PyBullet's own IK has neither the hard position constraint nor the shoulder constraints, so the same
problem is solved here with SciPy's SLSQP over the DH forward kinematics (the hand position as three
equalities, which is the same feasible set as iKin's squared-norm constraint, better conditioned).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from countgrid.robot.kinematics import Chain

SHOULDER = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw")
# iKinIpOpt.cpp: c = 1.71 and the bounds of the coupled shoulder tendons; "keep the arm off the torso"
# line through (yaw -37, roll 28) and (yaw 80, roll 23). All in degrees.
SHOULDER_C = 1.71
OFF_TORSO_M = (23.0 - 28.0) / (80.0 - (-37.0))
OFF_TORSO_N = 28.0 - OFF_TORSO_M * (-37.0)


def shoulder_margins(p: float, r: float, y: float, max_abduction: float) -> np.ndarray:
    """Each shoulder constraint as a margin that must be >= 0 (degrees in, degrees out)."""
    c = SHOULDER_C
    return np.array([
        c * (p - r) + 347.0,
        c * (p - r - y) + 366.57,
        112.42 - c * (p - r - y),
        r + y + 66.6,
        213.3 - (r + y),
        r - OFF_TORSO_M * y - OFF_TORSO_N,
        max_abduction - r,
    ])


@dataclass(frozen=True)
class Problem:
    chain: Chain
    controlled: tuple[int, ...]  # chain indices the solver moves
    lower: np.ndarray  # radians, per controlled joint
    upper: np.ndarray
    elbow_weight: float
    elbow_target_z: float
    rest_weight: float
    rest_torso: dict  # joint name -> rest angle (radians), weight 1; other controlled joints rest at start
    shoulder_constraints: bool
    max_abduction: float

    def names(self) -> list[str]:
        return [self.chain.joints[i] for i in self.controlled]


def solve(problem: Problem, target: np.ndarray, start: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
    """The full 10-joint posture (radians) reaching `target` from `start` (10 joints, radians): the rest
    posture is the start's; the optimiser's first point is `guess` (10 joints) if given, else the start."""
    chain, idx = problem.chain, list(problem.controlled)
    names = problem.names()
    rest = start[idx].copy()
    for j, name in enumerate(names):
        if name in problem.rest_torso:
            rest[j] = problem.rest_torso[name]

    def full(x):
        q = start.copy()
        q[idx] = x
        return q

    def cost(x):
        z = chain.elbow(full(x))[2]
        return problem.elbow_weight * (z - problem.elbow_target_z) ** 2 + problem.rest_weight * np.sum(
            (rest - x) ** 2
        )

    constraints = [{"type": "eq", "fun": lambda x: chain.hand(full(x)) - target}]
    if problem.shoulder_constraints and all(s in names for s in SHOULDER):
        sh = [names.index(s) for s in SHOULDER]
        constraints.append({
            "type": "ineq",
            "fun": lambda x: shoulder_margins(*np.rad2deg(x[sh]), problem.max_abduction),
        })
    x0 = np.clip((start if guess is None else guess)[idx], problem.lower, problem.upper)
    result = minimize(cost, x0, method="SLSQP", bounds=list(zip(problem.lower, problem.upper)),
                      constraints=constraints, options={"ftol": 1e-12, "maxiter": 1000})
    reach = np.linalg.norm(chain.hand(full(result.x)) - target)
    if reach > 1e-4:
        raise RuntimeError(f"the solver could not reach target {target} (error {reach:.4f} m): {result.message}")
    return full(result.x)
