"""Speed-dependent motor torque limits (Eqs. 22-23 of the paper) and torque saturation.

    U_max(w) =  Us - (Us / ws) w        U_min(w) = -Us - (Us / ws) w

Us is the stall torque (N m) and ws the no-load speed (rad/s) of each joint's drive, w the joint
speed (rad/s). The torque reaching the arm is the command clipped to [U_min(w), U_max(w)].
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dlcc.model.description import Motors


@dataclass(frozen=True)
class MotorLimits:
    """Precomputed Us and Us/ws per joint for fast evaluation of the bounds."""

    stall_torque: np.ndarray  # Us, N m
    slope: np.ndarray  # Us / ws, N m s/rad
    negative_stall_torque: np.ndarray = field(init=False, repr=False)  # -Us, cached

    def __post_init__(self) -> None:
        object.__setattr__(self, "negative_stall_torque", -np.asarray(self.stall_torque))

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
        # Clipped against the bounds themselves (not clip(tau + drop, -Us, Us) - drop, whose
        # round trip changes a feasible command in its last bits); few temporaries: this runs
        # at every RK4 stage.
        drop = self.slope * qd
        clipped = np.maximum(tau, self.negative_stall_torque - drop)
        return np.minimum(clipped, np.subtract(self.stall_torque, drop, out=drop), out=clipped)

    def usage(self, tau: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """How much of the available torque a command uses: > 1 means beyond the bound.

        tau / U_max(w) for tau >= 0 and tau / U_min(w) for tau < 0; where the bound on that side
        is zero or of the wrong sign (speed above ws) any command in that direction is infinite
        use, and a zero command is zero use. Above ws the whole band lies on one side of zero, so
        a command outside it whose ratio would not exceed 1 (zero, or a weaker torque than the
        band allows) is infinite use too: > 1 exactly when the motor cannot deliver the command.
        """
        lo, hi = self.bounds(qd)
        bound = np.where(tau >= 0.0, hi, lo)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(bound * np.sign(tau) > 0.0, tau / bound, np.inf)
        ratio = np.where(tau == 0.0, 0.0, ratio)
        return np.where(((tau > hi) | (tau < lo)) & (ratio <= 1.0), np.inf, ratio)
