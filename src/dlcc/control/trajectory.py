"""Desired joint trajectories: point-to-point profiles and a Cartesian circle.

Every trajectory has ``sample(t) -> (q, qd, qdd)`` for an array of times t (s), each of shape
(len(t), dof) in rad, rad/s, rad/s^2.

Point-to-point (Sec. 3.1): q(t) = q0 + (q1 - q0) s(t / T) with a normalised profile s:
quintic 10 u^3 - 15 u^4 + 6 u^5 (zero velocity and acceleration at both ends, the default),
cubic 3 u^2 - 2 u^3 (zero velocity), or trapezoidal velocity (constant acceleration blends).

Circle (Sec. 3.2, Fig. 6): p(t) = c + r (cos phi u + sin phi v) with the tool orientation held;
joint references by inverse kinematics at each sample, qd = J^-1 V_d, qdd = J^-1 (A_d - Jdot qd).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from dlcc.dynamics.kinematics import solve_ik
from dlcc.dynamics.robot import Robot
from dlcc.errors import UnreachableError

PROFILES = ("quintic", "cubic", "trapezoidal")


def profile(kind: str, u: np.ndarray, blend: float = 0.25) -> tuple[np.ndarray, ...]:
    """Normalised profile s(u) and its u-derivatives for u in [0, 1] (clipped outside).

    `blend` is the trapezoid's acceleration phase as a fraction of the motion (0 < blend <= 0.5).
    """
    u = np.clip(u, 0.0, 1.0)
    if kind == "quintic":
        return (u**3 * (10 - 15 * u + 6 * u**2), 30 * u**2 * (1 - u) ** 2,
                60 * u * (1 - u) * (1 - 2 * u))
    if kind == "cubic":
        return u**2 * (3 - 2 * u), 6 * u * (1 - u), 6 - 12 * u
    if kind == "trapezoidal":
        peak = 1.0 / (1.0 - blend)  # cruise speed so that the area is 1
        accel = peak / blend
        s = np.where(u < blend, 0.5 * accel * u**2,
                     np.where(u <= 1 - blend, 0.5 * accel * blend**2 + peak * (u - blend),
                              1.0 - 0.5 * accel * (1 - u) ** 2))
        ds = np.where(u < blend, accel * u, np.where(u <= 1 - blend, peak, accel * (1 - u)))
        dds = np.where(u < blend, accel, np.where(u <= 1 - blend, 0.0, -accel))
        return s, ds, dds
    raise ValueError(f"unknown profile {kind!r}; expected one of {', '.join(PROFILES)}")


@dataclass(frozen=True)
class PointToPoint:
    """Joint-space motion from q_start to q_goal (rad) in `duration` s, then holding q_goal."""

    q_start: np.ndarray
    q_goal: np.ndarray
    duration: float
    kind: str = "quintic"
    blend: float = 0.25

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired (q, qd, qdd) at times t (s), each (len(t), dof)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        s, ds, dds = profile(self.kind, t / self.duration, self.blend)
        inside = (t >= 0.0) & (t <= self.duration)
        ds, dds = np.where(inside, ds, 0.0), np.where(inside, dds, 0.0)
        delta = self.q_goal - self.q_start
        return (self.q_start + np.outer(s, delta), np.outer(ds / self.duration, delta),
                np.outer(dds / self.duration**2, delta))


def _smoothstep(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic smoothstep f(u), its integral F(u) = int_0^u f, and f'(u), for u in [0, 1]."""
    return (u**3 * (10 - 15 * u + 6 * u**2), u**4 * (2.5 - 3 * u + u**2),
            30 * u**2 * (1 - u) ** 2)


@dataclass(frozen=True)
class CartesianCircle:
    """Tool point on a circle (m) with fixed orientation; joint references by IK.

    The angle advances at 2 pi / period rad/s; with ramp_time > 0 the angular speed rises
    smoothly (quintic) from zero over ramp_time and falls back to zero before `duration`.
    """

    robot: Robot
    centre: np.ndarray
    radius: float
    normal: np.ndarray
    period: float
    duration: float
    orientation: np.ndarray  # (3, 3) tool orientation held along the path
    q_seed: np.ndarray
    start_angle: float = 0.0
    ramp_time: float = 0.0
    singularity_condition: float = 1e3  # warn when cond(J) exceeds this
    _plane: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        normal = self.normal / np.linalg.norm(self.normal)
        helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        u = np.cross(normal, helper)
        u /= np.linalg.norm(u)
        object.__setattr__(self, "_plane", (u, np.cross(normal, u)))

    def angle(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Circle angle phi (rad) and its first two time derivatives at times t (s)."""
        rate = 2.0 * np.pi / self.period
        t = np.clip(t, 0.0, self.duration)
        ramp = self.ramp_time
        if ramp <= 0.0:
            return self.start_angle + rate * t, np.full_like(t, rate), np.zeros_like(t)
        up_f, up_int, up_df = _smoothstep(np.clip(t / ramp, 0.0, 1.0))
        down_u = np.clip((self.duration - t) / ramp, 0.0, 1.0)
        down_f, down_int, down_df = _smoothstep(down_u)
        travelled = np.where(
            t < ramp, ramp * up_int,
            np.where(t <= self.duration - ramp, 0.5 * ramp + (t - ramp),
                     (self.duration - ramp) - ramp * down_int))
        speed = np.where(t < ramp, up_f, np.where(t <= self.duration - ramp, 1.0, down_f))
        accel = np.where(t < ramp, up_df / ramp,
                         np.where(t <= self.duration - ramp, 0.0, -down_df / ramp))
        return self.start_angle + rate * travelled, rate * speed, rate * accel

    def cartesian(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired tool position (m), velocity (m/s), acceleration (m/s^2), each (len(t), 3)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        phi, dphi, ddphi = self.angle(t)
        u, v = self._plane
        radial = np.outer(np.cos(phi), u) + np.outer(np.sin(phi), v)
        tangent = np.outer(-np.sin(phi), u) + np.outer(np.cos(phi), v)
        position = self.centre + self.radius * radial
        velocity = self.radius * dphi[:, None] * tangent
        acceleration = self.radius * (ddphi[:, None] * tangent - (dphi**2)[:, None] * radial)
        return position, velocity, acceleration

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint references (q, qd, qdd) at times t (s) by IK along the path, in time order."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        position, velocity, acceleration = self.cartesian(t)
        dof = self.robot.dof
        q, qd, qdd = np.empty((len(t), dof)), np.empty((len(t), dof)), np.empty((len(t), dof))
        guess = self.q_seed
        worst = 0.0
        for i in range(len(t)):
            try:
                q[i] = solve_ik(self.robot, position[i], self.orientation, guess, restarts=0)
            except UnreachableError:
                raise UnreachableError(
                    f"circle leaves the workspace of {self.robot.name} at t = {t[i]:.4f} s: "
                    f"point {np.round(position[i], 6).tolist()} m is not reachable with the "
                    "held orientation within the joint limits") from None
            jac = self.robot.jacobian(q[i])
            worst = max(worst, float(np.linalg.cond(jac)))
            twist = np.concatenate([velocity[i], np.zeros(3)])
            qd[i] = np.linalg.solve(jac, twist)
            drift = self.robot.jacobian_drift(q[i], qd[i])
            qdd[i] = np.linalg.solve(jac, np.concatenate([acceleration[i], np.zeros(3)]) - drift)
            guess = q[i] + qd[i] * (t[i + 1] - t[i]) if i + 1 < len(t) else q[i]
        if worst > self.singularity_condition:
            warnings.warn(
                f"circle passes near a singularity of {self.robot.name}: Jacobian condition "
                f"number reaches {worst:.3g} (threshold {self.singularity_condition:.3g})",
                stacklevel=2)
        return q, qd, qdd
