"""Input-output feedback linearization (the paper's Eqs. 16 and 19).

    U = M^(q) V + C^(q, qd) qd + G^(q),     V = qdd_d - Kd (qd - qd_d) - Kp (q - q_d)

computed with the controller's own model of the arm (^), which may differ from the plant (for
example it does not know the payload: the paper's "uncertain dynamic load"). With an exact
model the closed loop is six decoupled double integrators (Eq. 17) and every joint error obeys
e'' + Kd e' + Kp e = 0; the gains must make s^2 + Kd s + Kp Hurwitz, i.e. Kp > 0 and Kd > 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dlcc.dynamics.rigid_body import RigidBodyModel


@dataclass(frozen=True)
class Gains:
    """Per-joint proportional (1/s^2) and derivative (1/s) gains of Eq. 19."""

    kp: np.ndarray
    kd: np.ndarray

    def __post_init__(self) -> None:
        kp, kd = np.asarray(self.kp, dtype=float), np.asarray(self.kd, dtype=float)
        if kp.shape != kd.shape or kp.ndim != 1:
            raise ValueError(f"kp and kd need one value per joint, got {kp.shape} and {kd.shape}")
        if not (np.all(np.isfinite(kp)) and np.all(np.isfinite(kd))):
            raise ValueError("gains must be finite")
        j = first_unstable_joint(kp, kd)
        if j is not None:
            raise ValueError(
                f"joint {j + 1}: kp = {kp[j]}, kd = {kd[j]} do not put both roots of "
                "s^2 + kd s + kp in the open left half plane (need kp > 0 and kd > 0)")
        object.__setattr__(self, "kp", kp)
        object.__setattr__(self, "kd", kd)

    @classmethod
    def from_frequency(cls, natural_frequency: np.ndarray | float, damping_ratio: np.ndarray
                       | float, dof: int = 6) -> Gains:
        """Kp = wn^2, Kd = 2 zeta wn from natural frequency wn (rad/s) and damping ratio zeta."""
        wn = np.broadcast_to(np.asarray(natural_frequency, dtype=float), (dof,))
        zeta = np.broadcast_to(np.asarray(damping_ratio, dtype=float), (dof,))
        kp, kd = frequency_gains(wn, zeta)
        return cls(kp=kp, kd=kd)


def frequency_gains(wn: np.ndarray, zeta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Kp = wn^2 (1/s^2) and Kd = 2 zeta wn (1/s) from wn (rad/s) and zeta; inf on overflow."""
    with np.errstate(over="ignore"):
        return wn**2, 2.0 * zeta * wn


def first_unstable_joint(kp: np.ndarray, kd: np.ndarray) -> int | None:
    """The first joint (0-based) whose s^2 + kd s + kp has a root outside the open left half
    plane (the Hurwitz test: both roots inside iff kp > 0 and kd > 0), or None."""
    bad = np.flatnonzero((kp <= 0) | (kd <= 0))
    return int(bad[0]) if bad.size else None


def outer_loop(gains: Gains, q: np.ndarray, qd: np.ndarray, q_d: np.ndarray, qd_d: np.ndarray,
               qdd_d: np.ndarray) -> np.ndarray:
    """The new input V of Eq. 19 (rad/s^2)."""
    return qdd_d - gains.kd * (qd - qd_d) - gains.kp * (q - q_d)


def fl_torque(model: RigidBodyModel, gains: Gains, q: np.ndarray, qd: np.ndarray,
              q_d: np.ndarray, qd_d: np.ndarray, qdd_d: np.ndarray) -> np.ndarray:
    """Feedback-linearizing joint torque U of Eq. 16 (N m) from the controller's model.

    M V + C qd + G is exactly inverse dynamics at acceleration V, so it is one RNEA pass.
    """
    return model.inverse_dynamics(q, qd, outer_loop(gains, q, qd, q_d, qd_d, qdd_d))
