"""Speed-dependent motor torque limits (Eqs. 22-23 of the paper) and torque saturation.

    U_max(w) =  Us - (Us / ws) w        U_min(w) = -Us - (Us / ws) w

Us is the stall torque (N m) and ws the no-load speed (rad/s) of each joint's drive, w the joint
speed (rad/s). The torque reaching the arm is the command clipped to [U_min(w), U_max(w)].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dlcc.model import Motors


@dataclass(frozen=True)
class MotorLimits:
    """Precomputed Us and Us/ws per joint for fast evaluation of the bounds."""

    stall_torque: np.ndarray  # Us, N m
    slope: np.ndarray  # Us / ws, N m s/rad

    @classmethod
    def from_motors(cls, motors: Motors) -> MotorLimits:
        return cls(stall_torque=motors.stall_torque.copy(),
                   slope=motors.stall_torque / motors.no_load_speed)

    def bounds(self, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(U_min, U_max) in N m at joint speeds qd (rad/s); broadcasts over leading axes."""
        drop = self.slope * qd
        return -self.stall_torque - drop, self.stall_torque - drop

    def saturate(self, tau: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The command tau (N m) clipped to the speed-dependent bounds at qd (rad/s)."""
        drop = self.slope * qd
        return np.minimum(np.maximum(tau, -self.stall_torque - drop), self.stall_torque - drop)

    def usage(self, tau: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """How much of the available torque a command uses: > 1 means beyond the bound.

        tau / U_max(w) for tau >= 0 and tau / U_min(w) for tau < 0; where the bound on that side
        is zero or of the wrong sign (speed above ws) any command in that direction is infinite
        use, and a zero command is zero use.
        """
        lo, hi = self.bounds(qd)
        bound = np.where(tau >= 0.0, hi, lo)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(bound * np.sign(tau) > 0.0, tau / bound, np.inf)
        return np.where(tau == 0.0, 0.0, ratio)
