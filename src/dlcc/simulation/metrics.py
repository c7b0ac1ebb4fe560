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
    above = np.subtract(q, q_max)
    np.maximum(above, np.subtract(q_min, q), out=above)
    return np.maximum(above, 0.0, out=above)


def _by_joint(values: np.ndarray) -> np.ndarray:
    """A (N, dof) array as a contiguous (dof, N) one. numpy runs an operation on a narrow
    (N, dof) array row by row wherever a (dof,) vector is broadcast along it, or it is reduced
    along its long axis, several times slower than on the wide (dof, N) layout; elementwise
    operations, max, any and argmax are exact, so either layout gives the same numbers.
    (Here and below, in-place operations spare large temporaries: each costs page faults.)"""
    return np.ascontiguousarray(values.T)


def _first_in_time(by_joint: np.ndarray, per_joint: np.ndarray) -> tuple[int, int]:
    """(sample, joint) of the largest value of a (dof, N) array whose rows' maxima are
    per_joint, the first in time order (then joint order) where it repeats: what np.argmax
    of the (N, dof) array gives."""
    largest = per_joint.max()
    if np.isnan(largest):  # argmax takes the first NaN
        return divmod(int(np.argmax(by_joint.T)), by_joint.shape[0])
    return min((int(np.argmax(by_joint[j] == largest)), int(j))
               for j in np.flatnonzero(per_joint == largest))


def _joint_errors(q: np.ndarray, q_d: np.ndarray) -> dict:
    error = _by_joint(q_d)  # (dof, N), then |q_d - q| in place
    np.abs(np.subtract(_by_joint(q), error, out=error), out=error)
    return {"max_joint_error_rad": error.max(axis=1).tolist(),
            "final_joint_error_rad": error[:, -1].tolist()}


def _torque_use(t: np.ndarray, tau_command: np.ndarray, qd: np.ndarray,
                limits: MotorLimits) -> dict:
    # The motor bounds as (dof, 1) columns, broadcast along the (dof, N) arrays.
    columns = MotorLimits(stall_torque=np.asarray(limits.stall_torque)[:, None],
                          slope=np.asarray(limits.slope)[:, None])
    ratio = columns.usage(_by_joint(tau_command), _by_joint(qd))  # (dof, N)
    per_joint = ratio.max(axis=1)
    sample, joint = _first_in_time(ratio, per_joint)
    beyond = ratio > 1.0
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    return {"max_torque_ratio": float(ratio[joint, sample]),
            "max_torque_ratio_per_joint": per_joint.tolist(),
            "max_torque_ratio_joint": joint + 1,
            "max_torque_ratio_time_s": float(t[sample]),
            "saturated": bool(beyond.any()),
            "saturated_time_s": float(np.count_nonzero(beyond.any(axis=0)) * dt),
            "saturated_joints": (np.flatnonzero(beyond.any(axis=1)) + 1).tolist()}


def _command_steps(tau_command: np.ndarray) -> list[float]:
    """The largest sample-to-sample change of the command, per joint (N m)."""
    if len(tau_command) < 2:
        return [0.0] * tau_command.shape[1]
    tau = _by_joint(tau_command)
    steps = np.subtract(tau[:, 1:], tau[:, :-1])
    return np.abs(steps, out=steps).max(axis=1).tolist()


def _position_limits(t: np.ndarray, q: np.ndarray, q_min: np.ndarray,
                     q_max: np.ndarray) -> dict:
    excess = position_limit_excess(_by_joint(q), np.asarray(q_min)[:, None],
                                   np.asarray(q_max)[:, None])  # (dof, N)
    largest = excess.max(axis=1)
    sample, joint = _first_in_time(excess, largest)
    left = bool(excess[joint, sample] > 0.0)
    return {"position_limit_excess_rad": largest.tolist(),
            "position_limit_joint": joint + 1 if left else None,
            "position_limit_time_s": float(t[sample]) if left else None}


def compute_metrics(t: np.ndarray, q: np.ndarray, q_d: np.ndarray, qd: np.ndarray,
                    tau_command: np.ndarray, tool: np.ndarray, tool_desired: np.ndarray,
                    limits: MotorLimits,
                    position_limits: tuple[np.ndarray, np.ndarray] | None = None) -> Metrics:
    """All measures of one run; arrays on the time grid t (s); position_limits (q_min, q_max)
    in rad, if given, are checked against the simulated q.

    Each group of measures is computed by its own function, so its large temporaries are
    freed before the next group allocates its own (fewer page faults)."""
    error = cartesian_error(tool, tool_desired)
    worst = int(np.argmax(error))
    return Metrics(
        max_error_m=float(error[worst]),
        max_error_time_s=float(t[worst]),
        final_error_m=float(error[-1]),
        rms_error_m=float(np.sqrt(np.mean(error**2))),
        **_joint_errors(q, q_d),
        **_torque_use(t, tau_command, qd, limits),
        max_command_step_nm=_command_steps(tau_command),
        **({} if position_limits is None else _position_limits(t, q, *position_limits)),
    )
