"""Speed-dependent motor limits (Eqs. 22-23) and saturation, alone and in closed loop."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dlcc.control.controller import Gains
from dlcc.control.motors import MotorLimits
from dlcc.simulation.runner import prepare, run

# seed6r's Table 1 motors, written out here so the test does not read them through dlcc.
US = np.array([114.0, 98.0, 382.2, 40.4, 40.4, 40.4])  # stall torque, N m
WS = np.array([1.32, 1.04, 0.73, 9.01, 9.01, 9.01])  # no-load speed, rad/s


def six(low: float, high: float):
    return st.lists(st.floats(low, high, allow_nan=False), min_size=6, max_size=6).map(np.array)


@pytest.fixture(scope="module")
def limits(seed6r) -> MotorLimits:
    return MotorLimits.from_motors(seed6r.description.motors)


def test_limits_come_from_table1(limits):
    np.testing.assert_array_equal(limits.stall_torque, US)
    np.testing.assert_allclose(limits.slope, US / WS, rtol=1e-15)


@settings(deadline=None, max_examples=40)
@given(w=six(-20.0, 20.0))
def test_bounds_are_eqs_22_23(limits, w):
    lo, hi = limits.bounds(w)
    np.testing.assert_array_equal(hi, US - US / WS * w)  # Eq. 22
    np.testing.assert_array_equal(lo, -US - US / WS * w)  # Eq. 23
    assert np.all(hi - lo > 0)  # the band is 2 Us wide at every speed
    np.testing.assert_allclose(hi - lo, 2 * US, rtol=1e-12)


def test_bounds_at_landmark_speeds(limits):
    lo, hi = limits.bounds(np.zeros(6))
    np.testing.assert_array_equal(hi, US)
    np.testing.assert_array_equal(lo, -US)
    lo, hi = limits.bounds(WS)  # at no-load speed the motor can no longer push forward
    np.testing.assert_allclose(hi, 0.0, atol=1e-12)
    np.testing.assert_allclose(lo, -2 * US, rtol=1e-12)
    lo, hi = limits.bounds(np.vstack([np.zeros(6), WS]))  # broadcasts over samples
    assert lo.shape == hi.shape == (2, 6)


@settings(deadline=None, max_examples=60)
@given(tau=six(-2000.0, 2000.0), w=six(-15.0, 15.0))
def test_saturate_stays_within_bounds_and_keeps_feasible_commands(limits, tau, w):
    lo, hi = limits.bounds(w)
    out = limits.saturate(tau, w)
    assert np.all(out >= lo) and np.all(out <= hi)
    inside = (tau >= lo) & (tau <= hi)
    np.testing.assert_array_equal(out[inside], tau[inside])  # bit for bit
    # Outside, the motor gives its nearest bound.
    np.testing.assert_array_equal(out[tau > hi], hi[tau > hi])
    np.testing.assert_array_equal(out[tau < lo], lo[tau < lo])


@settings(deadline=None, max_examples=80)
@given(tau=six(-800.0, 800.0), w=six(-15.0, 15.0))
def test_usage_above_one_exactly_when_outside_bounds(limits, tau, w):
    """Including speeds beyond ws, where the whole band [U_min, U_max] lies on one side of 0."""
    lo, hi = limits.bounds(w)
    outside = (tau > hi) | (tau < lo)
    use = limits.usage(tau, w)
    np.testing.assert_array_equal(use > 1.0, outside)
    assert np.all(use >= 0.0)


def test_usage_values(limits):
    w = np.array([0.0, 0.66, 0.0, 0.0, 9.01 * 2, -9.01 * 2])
    tau = np.array([57.0, 49.0 * 0.5, -382.2, 0.0, 0.0, 0.0])
    use = limits.usage(tau, w)
    assert use[0] == pytest.approx(0.5)  # half the stall torque at rest
    assert use[1] == pytest.approx(49.0 * 0.5 / (98.0 - 98.0 / 1.04 * 0.66))
    assert use[2] == pytest.approx(1.0)  # exactly at the bound: not beyond
    assert use[3] == 0.0  # zero command at rest uses nothing
    # Zero command while driven beyond the no-load speed: the motor brakes whatever is
    # commanded, the command cannot be delivered.
    assert use[4] > 1.0 and use[5] > 1.0
    assert limits.usage(np.array([1.0] * 6), WS)[0] == np.inf  # no forward torque left at ws


@pytest.fixture(scope="module")
def saturating_run():
    """paper-ptp for 1 s from a 0.1 rad offset with huge gains (wn = 100 rad/s)."""
    prepared = prepare("paper-ptp")
    scenario = dataclasses.replace(prepared.scenario, duration=1.0,
                                   initial_joint_offset=np.full(6, 0.1))
    gains = Gains.from_frequency(100.0, 1.0)
    return run(prepare(scenario), controller=dataclasses.replace(scenario.controller, kp=gains.kp,
                                                                 kd=gains.kd))


def test_applied_torque_never_leaves_motor_band(saturating_run):
    result = saturating_run
    assert result.status == "ok"
    assert len(result.t) == 1001
    # The gains really push the motors beyond their bounds (else this test proves nothing):
    # measured max |command - applied| ~5e3 N m, saturated ~0.26 s.
    assert result.metrics.saturated
    assert np.abs(result.tau_command - result.tau_applied).max() > 100.0
    assert np.all(result.tau_applied <= result.tau_max)
    assert np.all(result.tau_applied >= result.tau_min)
    # Recorded bounds are Eqs. 22-23 at the recorded speeds.
    np.testing.assert_allclose(result.tau_max, US - US / WS * result.qd, rtol=0, atol=1e-12)
    np.testing.assert_allclose(result.tau_min, -US - US / WS * result.qd, rtol=0, atol=1e-12)
    # Applied torque is the command clipped to the band, at every sample.
    np.testing.assert_array_equal(
        result.tau_applied, np.clip(result.tau_command, result.tau_min, result.tau_max))
