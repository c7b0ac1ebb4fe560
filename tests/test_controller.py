"""Feedback linearization (Eqs. 16-19): gains, the linearizing torque, and the closed loop.

The heart of the paper: with an exact model (controller model = plant, no saturation) every
joint error e = q - q_d obeys e'' + Kd e' + Kp e = 0 (Eq. 17), whatever the arm's nonlinear
dynamics, so the simulated errors must follow the analytic solution of that linear ODE.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

from dlcc.control.controller import Gains
from dlcc.control.laws import FeedbackLinearization
from dlcc.control.motors import MotorLimits
from dlcc.control.trajectory import PointToPoint
from dlcc.simulation.closedloop import Reference, run_adaptive
from dlcc.simulation.kernel import run_compiled
from dlcc.simulation.spec import make_spec

# The paper's IK answers at P_i and P_f (Eqs. 20-21): realistic configurations of seed6r.
Q_I = np.array([0.9534, -0.3611, 0.0314, -0.0157, -1.4994, 0.0233])
Q_F = np.array([-0.6623, 0.0942, 0.5652, -0.5338, -1.0965, 0.3954])

# Different gains per joint covering all three regimes of s^2 + Kd s + Kp:
# joints 1 and 4 underdamped, 2 and 5 critically damped, 3 and 6 overdamped.
WN = np.array([8.0, 10.0, 12.0, 9.0, 11.0, 14.0])
ZETA = np.array([0.5, 1.0, 2.0, 0.7, 1.0, 1.5])
E0 = np.array([0.02, -0.015, 0.01, 0.02, -0.01, 0.015])  # initial joint offset, rad

# Motors that never saturate: the analytic result holds only without saturation.
UNLIMITED = MotorLimits(stall_torque=np.full(6, 1e12), slope=np.zeros(6))

angles = st.floats(-2.0, 2.0, allow_nan=False)
joint_vectors = st.lists(angles, min_size=6, max_size=6).map(np.array)


def error_solution(t: np.ndarray, e0: np.ndarray, v0: np.ndarray, kp: np.ndarray,
                   kd: np.ndarray) -> np.ndarray:
    """Closed-form solution of e'' + kd e' + kp e = 0, e(0) = e0, e'(0) = v0, per joint."""
    out = np.empty((len(t), len(kp)))
    for j in range(len(kp)):
        wn = np.sqrt(kp[j])
        zeta = kd[j] / (2.0 * wn)
        if abs(zeta - 1.0) < 1e-9:  # critically damped: double root -wn
            out[:, j] = (e0[j] + (v0[j] + wn * e0[j]) * t) * np.exp(-wn * t)
        elif zeta < 1.0:  # underdamped: -sigma +- i wd
            sigma, wd = zeta * wn, wn * np.sqrt(1.0 - zeta**2)
            out[:, j] = np.exp(-sigma * t) * (e0[j] * np.cos(wd * t)
                                              + (v0[j] + sigma * e0[j]) / wd * np.sin(wd * t))
        else:  # overdamped: two real roots r1 > r2
            root = wn * np.sqrt(zeta**2 - 1.0)
            r1, r2 = -zeta * wn + root, -zeta * wn - root
            c2 = (v0[j] - r1 * e0[j]) / (r2 - r1)
            out[:, j] = (e0[j] - c2) * np.exp(r1 * t) + c2 * np.exp(r2 * t)
    return out


def closed_loop_errors(seed6r, trajectory, duration: float, step: float) -> np.ndarray:
    """Simulated joint errors e = q - q_d (rad) minus the analytic solution, fixed-step RK4
    (the compiled loop, bit-identical to run_fixed_step: tests/test_kernel.py; 20 times
    faster at the 40,000 steps of dt = 1e-5 s)."""
    gains = Gains.from_frequency(WN, ZETA)
    t = np.linspace(0.0, duration, int(round(duration / step)) + 1)
    reference = Reference.from_trajectory(trajectory, t)
    law = FeedbackLinearization(model=seed6r, kp=gains.kp, kd=gains.kd)
    spec = make_spec(seed6r, UNLIMITED, law, reference, reference.q[0] + E0)
    trace = run_compiled(spec)
    assert trace.status == "ok"
    analytic = error_solution(t, E0, -reference.qd[0], gains.kp, gains.kd)
    return (trace.q - reference.q) - analytic


def test_error_solution_matches_matrix_exponential():
    """The closed forms (all three regimes) agree with expm of the companion matrix."""
    gains = Gains.from_frequency(WN, ZETA)
    v0 = np.array([0.1, -0.2, 0.3, 0.0, 0.05, -0.1])
    t = np.linspace(0.0, 1.0, 51)
    closed = error_solution(t, E0, v0, gains.kp, gains.kd)
    for j in range(6):
        a = np.array([[0.0, 1.0], [-gains.kp[j], -gains.kd[j]]])
        series = np.array([(expm(a * tk) @ [E0[j], v0[j]])[0] for tk in t])
        np.testing.assert_allclose(closed[:, j], series, rtol=0, atol=1e-12)


def test_gains_from_frequency():
    wn, zeta = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]), np.array([0.5, 1, 2, 0.7, 1, 1.5])
    gains = Gains.from_frequency(wn, zeta)
    np.testing.assert_allclose(gains.kp, wn**2, rtol=1e-15)
    np.testing.assert_allclose(gains.kd, 2.0 * zeta * wn, rtol=1e-15)
    scalar = Gains.from_frequency(15.0, 1.0)
    np.testing.assert_allclose(scalar.kp, np.full(6, 225.0))
    np.testing.assert_allclose(scalar.kd, np.full(6, 30.0))


@pytest.mark.parametrize(("kp", "kd", "joint"), [
    ([1, 1, 0, 1, 1, 1], [1] * 6, 3),
    ([1, 1, 1, 1, 1, -1], [1] * 6, 6),
    ([1] * 6, [1, 0, 1, 1, 1, 1], 2),
    ([1] * 6, [-2, 1, 1, 1, 1, 1], 1),
])
def test_gains_reject_non_hurwitz(kp, kd, joint):
    """s^2 + kd s + kp has both roots in the open left half plane iff kp > 0 and kd > 0."""
    with pytest.raises(ValueError, match=rf"joint {joint}:.*left half plane"):
        Gains(kp=np.array(kp, float), kd=np.array(kd, float))


def test_gains_reject_shape_and_non_finite():
    with pytest.raises(ValueError, match="one value per joint"):
        Gains(kp=np.ones(6), kd=np.ones(5))
    with pytest.raises(ValueError, match="finite"):
        Gains(kp=np.array([1, 1, np.inf, 1, 1, 1.0]), kd=np.ones(6))


@settings(deadline=None, max_examples=15)
@given(q=joint_vectors, qd=joint_vectors, q_d=joint_vectors, qd_d=joint_vectors,
       qdd_d=joint_vectors)
def test_fl_torque_is_eq16(seed6r, q, qd, q_d, qd_d, qdd_d):
    """U = M V + C qd + G with V of Eq. 19, and with the exact model the arm's qdd = V."""
    gains = Gains.from_frequency(WN, ZETA)
    v = qdd_d - gains.kd * (qd - qd_d) - gains.kp * (q - q_d)
    law = FeedbackLinearization(model=seed6r, kp=gains.kp, kd=gains.kd)
    u, rate = law.evaluate(q, qd, q_d, qd_d, qdd_d, law.initial_state())
    assert rate.size == 0
    expected = (seed6r.mass_matrix(q) @ v + seed6r.coriolis_matrix(q, qd) @ qd
                + seed6r.gravity(q))
    np.testing.assert_allclose(u, expected, rtol=1e-9, atol=1e-8)
    np.testing.assert_allclose(seed6r.forward_dynamics(q, qd, u), v, rtol=1e-8, atol=1e-8)


# Fixed-step RK4 with the controller zero-order held at every step (control_every = 1): the
# hold delays the feedback by ~dt/2, an O(dt) deviation from the continuous solution. Measured
# max deviation: hold 4.8e-5 rad at dt = 1 ms, 2.4e-5 at 0.5 ms, 4.8e-7 at dt = 1e-5 s;
# moving quintic 3.2e-5, 1.6e-5, 3.2e-7. So dt = 1e-5 s (0.4 s of motion) meets 1e-6 rad.
HOLD = PointToPoint(Q_I, Q_I, 1.0)  # constant reference: hold a configuration
MOVING = PointToPoint(Q_I, Q_F, 2.0)  # quintic P_i -> P_f in 2 s (|qd_d| up to 0.6 rad/s here)


@pytest.mark.parametrize("trajectory", [HOLD, MOVING], ids=["hold", "quintic"])
def test_exact_model_errors_follow_analytic_solution(seed6r, trajectory):
    deviation = closed_loop_errors(seed6r, trajectory, duration=0.4, step=1e-5)
    assert np.abs(deviation).max() < 1e-6, np.abs(deviation).max(axis=0)


@pytest.mark.parametrize("trajectory", [HOLD, MOVING], ids=["hold", "quintic"])
def test_zero_order_hold_deviation_is_first_order(seed6r, trajectory):
    """Halving dt halves the deviation from the continuous solution (measured ratio 2.00)."""
    coarse = np.abs(closed_loop_errors(seed6r, trajectory, 0.4, 1e-3)).max()
    fine = np.abs(closed_loop_errors(seed6r, trajectory, 0.4, 5e-4)).max()
    assert 1.8 < coarse / fine < 2.2, (coarse, fine)
    assert coarse < 1e-4


@pytest.mark.parametrize("trajectory", [HOLD, PointToPoint(Q_I, Q_F, 1.0)],
                         ids=["hold", "fast-quintic"])
def test_exact_model_continuous_controller_matches_tightly(seed6r, trajectory):
    """run_adaptive evaluates the controller continuously: measured deviation ~5e-11 rad."""
    gains = Gains.from_frequency(WN, ZETA)
    t = np.linspace(0.0, 1.0, 1001)
    q_d, qd_d, _ = trajectory.sample(t)
    law = FeedbackLinearization(model=seed6r, kp=gains.kp, kd=gains.kd)
    trace = run_adaptive(make_spec(seed6r, UNLIMITED, law, Reference.from_trajectory(
        trajectory, t), q_d[0] + E0, trajectory=trajectory))
    assert trace.status == "ok"
    analytic = error_solution(t, E0, -qd_d[0], gains.kp, gains.kd)
    deviation = np.abs((trace.q - q_d) - analytic)
    assert deviation.max() < 1e-8, deviation.max(axis=0)
    # The errors really were transients worth matching: they start at E0 and decay.
    np.testing.assert_allclose(trace.q[0] - q_d[0], E0, atol=1e-15)
    assert np.all(np.abs(trace.q[-1] - q_d[-1]) < 0.1 * np.abs(E0))
