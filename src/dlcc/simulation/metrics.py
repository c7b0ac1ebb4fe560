"""Performance measures of a closed-loop run: Eq. 24 tracking error and torque use.

e(t) = || p_d(t) - p(t) ||, the Cartesian distance (m) between desired and actual tool point.
Torque use of a joint is its command over the speed-dependent bound on that side (Eqs. 22-23):
above 1 the motor cannot deliver the command (saturation).
Joint position limits: how far (rad) the simulated arm went beyond [q_min, q_max]. dlcc's own
plant does not enforce them (a reference inside them is checked before simulating); the MuJoCo
plant does, as a soft constraint, so it may go slightly past them.

compute_metrics is also the Python twin of the compiled measures (cpp/metrics.hpp, called by
dlcc.simulation.kernel.compiled_metrics), which measure every run the compiled kernel runs:
the same fields bit for bit (tests/test_metrics.py compares them on random and simulated runs).
"""

from __future__ import annotations

from collections.abc import Callable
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


BLOCK_SAMPLES = 512  # samples per block of the measures below (fewest page faults measured)


def _blocks(samples: int) -> list[slice]:
    """The time grid in blocks of BLOCK_SAMPLES samples. The measures below work block by
    block: their temporaries (a few dozen kB each) reuse memory freed by the block before,
    where arrays as long as the run would each take fresh memory from the system (a page
    fault per 4 kB); maxima, counts and "any" over blocks are exactly those over the run."""
    return [slice(start, start + BLOCK_SAMPLES)
            for start in range(0, max(samples, 1), BLOCK_SAMPLES)]


def _by_joint(values: np.ndarray) -> np.ndarray:
    """A (n, dof) array as a contiguous (dof, n) one. numpy runs an operation on a narrow
    (n, dof) array row by row wherever a (dof,) vector is broadcast along it, or it is reduced
    along its long axis, several times slower than on the wide (dof, n) layout; elementwise
    operations, max, any and argmax are exact, so either layout gives the same numbers.
    (Here and below, in-place operations spare temporaries: so always a copy, even of a
    block of one sample, whose transpose is contiguous already.)"""
    return np.array(values.T, order="C")


def _first_in_time(by_joint: np.ndarray, per_joint: np.ndarray) -> tuple[int, int]:
    """(sample, joint) of the largest value of a (dof, n) array whose rows' maxima are
    per_joint, the first in time order (then joint order) where it repeats: what np.argmax
    of the (n, dof) array gives."""
    largest = per_joint.max()
    if np.isnan(largest):  # argmax takes the first NaN
        return divmod(int(np.argmax(by_joint.T)), by_joint.shape[0])
    return min((int(np.argmax(by_joint[j] == largest)), int(j))
               for j in np.flatnonzero(per_joint == largest))


def _largest(blocks: list[slice], values: Callable[[slice], np.ndarray],
             visit: Callable[[np.ndarray], None] | None = None
             ) -> tuple[np.ndarray, int, int]:
    """Per-joint maxima over the run of the (dof, n) arrays values(block), and (sample,
    joint) of the largest value as _first_in_time gives it over the whole run (found in the
    first block that holds it: a later block takes over only with a larger value, or the
    first NaN); `visit` sees each block's array."""
    maxima, best, best_max, best_start = [], None, None, 0
    for block in blocks:
        array = values(block)
        block_max = array.max(axis=1)
        maxima.append(block_max)
        if visit is not None:
            visit(array)
        largest = block_max.max()
        if best is None or (not np.isnan(best_max.max())
                            and (np.isnan(largest) or largest > best_max.max())):
            best, best_max, best_start = array, block_max, block.start
    sample, joint = _first_in_time(best, best_max)
    return np.max(maxima, axis=0), best_start + sample, joint


def _joint_errors(q: np.ndarray, q_d: np.ndarray, blocks: list[slice]) -> dict:
    def error(block: slice) -> np.ndarray:  # (dof, n): |q_d - q| in place
        out = _by_joint(q_d[block])
        return np.abs(np.subtract(_by_joint(q[block]), out, out=out), out=out)

    last = error(blocks[-1])
    maxima = [error(block).max(axis=1) for block in blocks[:-1]] + [last.max(axis=1)]
    return {"max_joint_error_rad": np.max(maxima, axis=0).tolist(),
            "final_joint_error_rad": last[:, -1].tolist()}


def _torque_use(t: np.ndarray, tau_command: np.ndarray, qd: np.ndarray,
                limits: MotorLimits, blocks: list[slice]) -> dict:
    # The motor bounds as (dof, 1) columns, broadcast along the (dof, n) blocks.
    columns = MotorLimits(stall_torque=np.asarray(limits.stall_torque)[:, None],
                          slope=np.asarray(limits.slope)[:, None])
    beyond_samples, beyond_joints = [0], np.zeros(tau_command.shape[1], bool)

    def ratio(block: slice) -> np.ndarray:  # (dof, n)
        return columns.usage(_by_joint(tau_command[block]), _by_joint(qd[block]))

    def count_beyond(use: np.ndarray) -> None:  # samples and joints beyond the bound
        if not use.max() <= 1.0:  # (a NaN anywhere is not beyond: look)
            beyond = use > 1.0
            beyond_samples[0] += int(np.count_nonzero(beyond.any(axis=0)))
            beyond_joints[:] |= beyond.any(axis=1)

    per_joint, sample, joint = _largest(blocks, ratio, count_beyond)
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    return {"max_torque_ratio": float(per_joint[joint]),
            "max_torque_ratio_per_joint": per_joint.tolist(),
            "max_torque_ratio_joint": joint + 1,
            "max_torque_ratio_time_s": float(t[sample]),
            "saturated": bool(beyond_joints.any()),
            "saturated_time_s": float(beyond_samples[0] * dt),
            "saturated_joints": (np.flatnonzero(beyond_joints) + 1).tolist()}


def _command_steps(tau_command: np.ndarray, blocks: list[slice]) -> list[float]:
    """The largest sample-to-sample change of the command, per joint (N m)."""
    if len(tau_command) < 2:
        return [0.0] * tau_command.shape[1]

    def steps(block: slice) -> np.ndarray:  # the changes into this block's samples
        tau = _by_joint(tau_command[max(block.start - 1, 0):block.stop])
        change = np.subtract(tau[:, 1:], tau[:, :-1])
        return np.abs(change, out=change).max(axis=1)

    return np.max([steps(block) for block in blocks if block.stop > 1], axis=0).tolist()


def _position_limits(t: np.ndarray, q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray,
                     blocks: list[slice]) -> dict:
    low, high = np.asarray(q_min)[:, None], np.asarray(q_max)[:, None]

    def excess(block: slice) -> np.ndarray:  # (dof, n)
        return position_limit_excess(_by_joint(q[block]), low, high)

    largest, sample, joint = _largest(blocks, excess)
    left = bool(largest[joint] > 0.0)
    return {"position_limit_excess_rad": largest.tolist(),
            "position_limit_joint": joint + 1 if left else None,
            "position_limit_time_s": float(t[sample]) if left else None}


def compute_metrics(t: np.ndarray, q: np.ndarray, q_d: np.ndarray, qd: np.ndarray,
                    tau_command: np.ndarray, tool: np.ndarray, tool_desired: np.ndarray,
                    limits: MotorLimits,
                    position_limits: tuple[np.ndarray, np.ndarray] | None = None) -> Metrics:
    """All measures of one run; arrays on the time grid t (s); position_limits (q_min, q_max)
    in rad, if given, are checked against the simulated q.

    Each group of measures is computed by its own function, block by block (see _blocks)."""
    error = cartesian_error(tool, tool_desired)
    worst = int(np.argmax(error))
    blocks = _blocks(len(t))
    return Metrics(
        max_error_m=float(error[worst]),
        max_error_time_s=float(t[worst]),
        final_error_m=float(error[-1]),
        rms_error_m=float(np.sqrt(np.mean(error**2))),
        **_joint_errors(q, q_d, blocks),
        **_torque_use(t, tau_command, qd, limits, blocks),
        max_command_step_nm=_command_steps(tau_command, blocks),
        **({} if position_limits is None
           else _position_limits(t, q, *position_limits, blocks)),
    )
