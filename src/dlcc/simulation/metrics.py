"""Performance measures of a closed-loop run: Eq. 24 tracking error and torque use.

e(t) = || p_d(t) - p(t) ||, the Cartesian distance (m) between desired and actual tool point.
Torque use of a joint is its command over the speed-dependent bound on that side (Eqs. 22-23):
above 1 the motor cannot deliver the command (saturation).
Joint position limits: how far (rad) the simulated arm went beyond [q_min, q_max]. dlcc's own
plant does not enforce them (a reference inside them is checked before simulating); the MuJoCo
plant does, as a soft constraint, so it may go slightly past them.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from dlcc.control.motors import MotorLimits


@dataclass(frozen=True)
class Metrics:
    max_error_m: float
    max_error_time_s: float
    final_error_m: float
    rms_error_m: float
    max_joint_error_rad: list[float]
    final_joint_error_rad: list[float]
    max_torque_ratio: float
    max_torque_ratio_per_joint: list[float]
    max_torque_ratio_joint: int  # 1-based
    max_torque_ratio_time_s: float
    saturated: bool
    saturated_time_s: float  # total time with at least one joint beyond its bound
    saturated_joints: list[int]  # 1-based
    max_command_step_nm: list[float]  # largest sample-to-sample change of the command, per joint
    # Beyond the joint position limits (not computed: None): largest excess per joint (rad),
    # and the joint (1-based) and time (s) of the largest excess (None if inside throughout).
    position_limit_excess_rad: list[float] | None = None
    position_limit_joint: int | None = None
    position_limit_time_s: float | None = None

    @property
    def left_position_limits(self) -> bool:
        """Whether the arm went beyond a joint position limit (False when not checked)."""
        return bool(self.position_limit_excess_rad) and max(self.position_limit_excess_rad) > 0

    def as_dict(self) -> dict:
        return asdict(self)


def cartesian_error(tool_position: np.ndarray, tool_position_desired: np.ndarray) -> np.ndarray:
    """Eq. 24: e(t) in m for (N, 3) actual and desired positions."""
    return np.linalg.norm(tool_position_desired - tool_position, axis=1)


def position_limit_excess(q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray) -> np.ndarray:
    """(N, dof) distance (rad) of each joint beyond its position limits, 0 inside them."""
    return np.maximum(np.maximum(q - q_max, q_min - q), 0.0)


def compute_metrics(t: np.ndarray, q: np.ndarray, q_d: np.ndarray, qd: np.ndarray,
                    tau_command: np.ndarray, tool: np.ndarray, tool_desired: np.ndarray,
                    limits: MotorLimits,
                    position_limits: tuple[np.ndarray, np.ndarray] | None = None) -> Metrics:
    """All measures of one run; arrays on the time grid t (s); position_limits (q_min, q_max)
    in rad, if given, are checked against the simulated q."""
    error = cartesian_error(tool, tool_desired)
    worst = int(np.argmax(error))
    joint_error = np.abs(q - q_d)
    ratio = limits.usage(tau_command, qd)  # (N, dof)
    per_joint = ratio.max(axis=0)
    flat = int(np.argmax(ratio))
    sample, joint = divmod(flat, ratio.shape[1])
    beyond = ratio > 1.0
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    steps = np.abs(np.diff(tau_command, axis=0)).max(axis=0) if len(t) > 1 \
        else np.zeros(q.shape[1])
    excess = {}
    if position_limits is not None:
        beyond_limits = position_limit_excess(q, *position_limits)
        worst_sample, worst_joint = divmod(int(np.argmax(beyond_limits)), q.shape[1])
        left = bool(beyond_limits[worst_sample, worst_joint] > 0.0)
        excess = {"position_limit_excess_rad": beyond_limits.max(axis=0).tolist(),
                  "position_limit_joint": worst_joint + 1 if left else None,
                  "position_limit_time_s": float(t[worst_sample]) if left else None}
    return Metrics(
        max_error_m=float(error[worst]),
        max_error_time_s=float(t[worst]),
        final_error_m=float(error[-1]),
        rms_error_m=float(np.sqrt(np.mean(error**2))),
        max_joint_error_rad=joint_error.max(axis=0).tolist(),
        final_joint_error_rad=joint_error[-1].tolist(),
        max_torque_ratio=float(ratio[sample, joint]),
        max_torque_ratio_per_joint=per_joint.tolist(),
        max_torque_ratio_joint=joint + 1,
        max_torque_ratio_time_s=float(t[sample]),
        saturated=bool(beyond.any()),
        saturated_time_s=float(beyond.any(axis=1).sum() * dt),
        saturated_joints=(np.flatnonzero(beyond.any(axis=0)) + 1).tolist(),
        max_command_step_nm=steps.tolist(),
        **excess,
    )
