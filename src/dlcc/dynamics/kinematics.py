"""Inverse kinematics on top of the forward kinematics and Jacobian of dlcc.dynamics.

Levenberg-Marquardt (damped least squares) on the tool-frame error
    e = [p* - p(q);  log3(R* R(q)^T)]     (position m; orientation rad, base-frame axes)
with the geometric Jacobian (linear rows first), q kept inside the joint limits by projection.
Position-only IK uses the three linear rows (a redundant problem: the damped step is the
minimum-norm one, so the solution stays near the seed).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from dlcc.dynamics.rigid_body import RigidBodyModel
from dlcc.errors import UnreachableError

POSITION_TOLERANCE_M = 1e-10
ORIENTATION_TOLERANCE_RAD = 1e-10


def pose_error(model: RigidBodyModel, q: np.ndarray, position: np.ndarray,
               rotation: np.ndarray | None) -> np.ndarray:
    """Tool error [p* - p, log3(R* R^T)] at q (orientation part only when rotation is given)."""
    pose = model.fk(q)
    position_error = position - pose[:3, 3]
    if rotation is None:
        return position_error
    return np.concatenate([position_error, pin.log3(rotation @ pose[:3, :3].T)])


def _solve_from(model: RigidBodyModel, q0: np.ndarray, position: np.ndarray,
                rotation: np.ndarray | None, max_iterations: int) -> tuple[np.ndarray, bool]:
    limits_lo, limits_hi = model.description.q_min, model.description.q_max
    rows = 3 if rotation is None else 6
    q = np.clip(q0, limits_lo, limits_hi)
    error = pose_error(model, q, position, rotation)
    damping = 1e-4
    for _ in range(max_iterations):
        if _converged(error):
            return q, True
        jac = model.jacobian(q)[:rows]
        step = jac.T @ np.linalg.solve(jac @ jac.T + damping * np.eye(rows), error)
        candidate = np.clip(q + step, limits_lo, limits_hi)
        candidate_error = pose_error(model, candidate, position, rotation)
        if np.linalg.norm(candidate_error) < np.linalg.norm(error):
            q, error = candidate, candidate_error
            damping = max(damping / 10.0, 1e-12)
        else:
            damping *= 10.0
            if damping > 1e6:
                break
    return q, _converged(error)


def _converged(error: np.ndarray) -> bool:
    if np.linalg.norm(error[:3]) > POSITION_TOLERANCE_M:
        return False
    return len(error) == 3 or np.linalg.norm(error[3:]) <= ORIENTATION_TOLERANCE_RAD


def solve_ik(
    model: RigidBodyModel,
    position: np.ndarray,
    orientation: np.ndarray | None = None,
    q_seed: np.ndarray | None = None,
    max_iterations: int = 200,
    restarts: int = 8,
) -> np.ndarray:
    """Joint angles (rad) putting the tool at `position` (m) and, if given, `orientation`.

    Starts from `q_seed` (default: mid joint range); if that does not converge, restarts from
    deterministic perturbations of the seed and returns the converged solution nearest the
    seed. Raises UnreachableError naming the target when none converges within the limits.
    """
    position = np.asarray(position, dtype=float).reshape(3)
    rotation = None if orientation is None else np.asarray(orientation, dtype=float).reshape(3, 3)
    lo, hi = model.description.q_min, model.description.q_max
    bounded = np.isfinite(lo) & np.isfinite(hi)  # continuous joints have no range: start at 0
    middle = 0.5 * (np.where(bounded, lo, 0.0) + np.where(bounded, hi, 0.0))
    seed = middle if q_seed is None else np.asarray(q_seed, dtype=float)
    q, ok = _solve_from(model, seed, position, rotation, max_iterations)
    if ok:
        return q
    rng = np.random.default_rng(0)
    solutions = []
    for _ in range(restarts):
        start = np.clip(seed + rng.normal(scale=0.5, size=seed.shape), lo, hi)
        q, ok = _solve_from(model, start, position, rotation, max_iterations)
        if ok:
            solutions.append(q)
    if not solutions:
        target = f"position {np.round(position, 6).tolist()} m"
        if rotation is not None:
            target += f" with orientation {np.round(rotation, 6).tolist()}"
        raise UnreachableError(
            f"inverse kinematics of {model.description.name}: no solution within joint limits "
            f"for {target} (unreachable or not converged from seed {np.round(seed, 4).tolist()})"
        )
    return min(solutions, key=lambda s: float(np.linalg.norm(s - seed)))
