"""Gains of the outer loop of feedback linearization (the paper's Eqs. 16 and 19).

    U = M^(q) V + C^(q, qd) qd + G^(q),     V = qdd_d - Kd (qd - qd_d) - Kp (q - q_d)

computed with the controller's own model of the arm (^), which may differ from the plant (for
example it does not know the payload: the paper's "uncertain dynamic load"). With an exact
model the closed loop is six decoupled double integrators (Eq. 17) and every joint error obeys
e'' + Kd e' + Kp e = 0; the gains must make s^2 + Kd s + Kp Hurwitz, i.e. Kp > 0 and Kd > 0.
The laws themselves are in dlcc.control.laws.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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


def pid_gains(kp: np.ndarray, kd: np.ndarray, integral_pole: np.ndarray | None = None,
              ki: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Kp, Kd, Ki) of the PID outer loop (1/s^2, 1/s, 1/s^3) from the PD gains kp, kd.

    By pole placement, the PD polynomial s^2 + kd s + kp times (s + p) with p the integral pole
    (rad/s; default sqrt(kp), the PD loop's natural frequency, so a critically damped PD loop
    becomes a triple pole): Kd = kd + p, Kp = kp + kd p, Ki = kp p. With `ki` given instead,
    the gains are kp, kd, ki themselves. inf on overflow.
    """
    if ki is not None:
        return kp, kd, np.broadcast_to(np.asarray(ki, dtype=float), kp.shape).copy()
    pole = np.sqrt(kp) if integral_pole is None else np.broadcast_to(
        np.asarray(integral_pole, dtype=float), kp.shape)
    with np.errstate(over="ignore", invalid="ignore"):
        return kp + kd * pole, kd + pole, kp * pole


def first_unstable_pid_joint(kp: np.ndarray, kd: np.ndarray, ki: np.ndarray) -> int | None:
    """The first joint (0-based) whose s^3 + kd s^2 + kp s + ki is not Hurwitz (Routh: all
    three > 0 and kd kp > ki), or None."""
    with np.errstate(over="ignore", invalid="ignore"):
        bad = np.flatnonzero(~((kp > 0) & (kd > 0) & (ki > 0) & (kd * kp > ki)))
    return int(bad[0]) if bad.size else None
