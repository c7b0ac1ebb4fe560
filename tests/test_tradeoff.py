"""The accuracy / torque trade-off over a gain grid (issue #4, the paper's Sec. 3.2)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import dlcc.analysis.tradeoff as tradeoff_module
from dlcc.analysis.capacity_search import capacity
from dlcc.analysis.tradeoff import TradeoffPoint, pareto_flags, tradeoff
from dlcc.simulation.scenario import CapacitySpec, TradeoffSpec, load_scenario

CIRCLE_WN = (5.0, 11.0, 17.0, 20.0)


# ---------------------------------------------------------------- Pareto flags


def test_dominated_point_is_not_pareto():
    errors = [1.0, 2.0, 3.0, 2.5]
    ratios = [3.0, 2.0, 1.0, 2.5]  # the last is beaten by (2, 2) in both
    assert pareto_flags(errors, ratios) == [True, True, True, False]


def test_pareto_ties():
    # Identical points do not dominate each other.
    assert pareto_flags([1.0, 1.0], [2.0, 2.0]) == [True, True]
    # Equal in one objective and worse in the other: dominated.
    assert pareto_flags([1.0, 1.0], [2.0, 3.0]) == [True, False]
    assert pareto_flags([1.0, 2.0], [2.0, 2.0]) == [True, False]
    # A duplicate of a dominated point stays dominated.
    assert pareto_flags([1.0, 2.0, 2.0], [1.0, 2.0, 2.0]) == [True, False, False]


def test_pareto_trivial_sizes():
    assert pareto_flags([], []) == []
    assert pareto_flags([0.5], [7.0]) == [True]
    with pytest.raises(ValueError):
        pareto_flags([1.0, 2.0], [1.0])


def test_pareto_against_brute_force():
    rng = np.random.default_rng(4)
    errors = rng.integers(0, 5, 40).astype(float).tolist()  # many ties
    ratios = rng.integers(0, 5, 40).astype(float).tolist()
    flags = pareto_flags(errors, ratios)
    for i, flag in enumerate(flags):
        beaten = any(errors[j] <= errors[i] and ratios[j] <= ratios[i]
                     and (errors[j], ratios[j]) != (errors[i], ratios[i]) for j in range(40))
        assert flag == (not beaten)


# ---------------------------------------------------------------- real grids


@pytest.fixture(scope="module")
def ptp_sweep():
    scenario = replace(load_scenario("paper-ptp").with_payload(0.5),
                       tradeoff=TradeoffSpec(natural_frequency=(8.0, 15.0, 25.0),
                                             damping_ratio=(1.0,), capacity=False))
    return tradeoff(scenario)


@pytest.fixture(scope="module")
def circle():
    """paper-circle-torque geometry for 1 s (its torque peak is at the start)."""
    scenario = load_scenario("paper-circle-torque", {"trajectory.turns": 1.0 / (2 * np.pi)})
    return replace(scenario,
                   capacity=CapacitySpec(start_kg=0.1, step_kg=0.2, ceiling_kg=3.0,
                                         resolution_kg=0.02),
                   tradeoff=TradeoffSpec(natural_frequency=CIRCLE_WN, damping_ratio=(1.0,),
                                         capacity=True))


@pytest.fixture(scope="module")
def circle_sweep(circle):
    return tradeoff(circle)


def test_ptp_error_falls_as_gains_rise(ptp_sweep):
    points = ptp_sweep.points
    assert ptp_sweep.payload_kg == 0.5 and len(points) == 3
    assert [p.natural_frequency for p in points] == [8.0, 15.0, 25.0]
    assert all(p.status == "ok" for p in points)
    assert np.all(np.diff([p.max_error_m for p in points]) < 0)
    # Gains as the module states: Kp = wn^2, Kd = 2 zeta wn.
    for p in points:
        assert p.kp == pytest.approx(p.natural_frequency**2)
        assert p.kd == pytest.approx(2 * p.damping_ratio * p.natural_frequency)
    # No DLCC asked for: none reported.
    assert all(p.dlcc_kg is None and p.limited_by == () for p in points)
    assert ptp_sweep.best_capacity is None


def test_circle_accuracy_and_torque_sides(circle_sweep):
    points = circle_sweep.points
    assert [p.natural_frequency for p in points] == list(CIRCLE_WN)
    assert all(p.status == "ok" for p in points)
    # Accuracy side: stiffer gains track better. Torque side: and ask more of the motors.
    assert np.all(np.diff([p.max_error_m for p in points]) < 0)
    assert np.all(np.diff([p.max_torque_ratio for p in points]) > 0)
    # With error and torque moving in opposite directions every point is Pareto-optimal.
    assert all(p.pareto for p in points)
    front = circle_sweep.pareto_front
    assert [p.max_torque_ratio for p in front] == sorted(p.max_torque_ratio for p in points)


def test_circle_best_capacity_balances_the_bounds(circle_sweep):
    points = circle_sweep.points
    best = circle_sweep.best_capacity
    assert best is not None and best.dlcc_kg == max(p.dlcc_kg for p in points)
    assert best in points and best.dlcc_kg > 0.0
    soft, stiff = points[0], points[-1]
    # Soft gains: the error bound limits; the stiffest gains saturate the motors.
    assert soft.limited_by == ("error",) and not soft.saturated
    assert stiff.saturated and stiff.limited_by == ("torque",)
    # So the largest DLCC lies strictly inside the gain range.
    assert soft.dlcc_kg < best.dlcc_kg and stiff.dlcc_kg < best.dlcc_kg


def test_grid_point_capacity_is_the_scenario_capacity_with_those_gains(circle, circle_sweep):
    point = circle_sweep.points[1]
    direct = capacity(circle.with_gains(np.full(6, point.kp), np.full(6, point.kd)))
    assert direct.dlcc_kg == point.dlcc_kg and direct.limited_by == point.limited_by


def test_grid_order_and_damping_axis(circle, monkeypatch):
    seen = []

    def fake_point(scenario, with_capacity, gain_point):
        seen.append(gain_point)
        wn, zeta = gain_point
        return TradeoffPoint(natural_frequency=wn, damping_ratio=zeta, kp=wn**2,
                             kd=2 * zeta * wn, max_error_m=1.0 / (wn * zeta),
                             max_torque_ratio=wn, saturated=False, status="ok", dlcc_kg=wn * zeta,
                             limited_by=("error",))

    monkeypatch.setattr(tradeoff_module, "evaluate_gain_point", fake_point)
    scenario = replace(circle, tradeoff=TradeoffSpec(natural_frequency=(4.0, 8.0),
                                                     damping_ratio=(0.7, 1.5), capacity=True))
    result = tradeoff(scenario)
    assert seen == [(4.0, 0.7), (8.0, 0.7), (4.0, 1.5), (8.0, 1.5)]
    assert result.best_capacity.natural_frequency == 8.0
    assert result.best_capacity.damping_ratio == 1.5
    # zeta 0.7 has the torque of zeta 1.5 at the same wn and a larger error: dominated.
    flags = {(p.natural_frequency, p.damping_ratio): p.pareto for p in result.points}
    assert flags == {(4.0, 0.7): False, (8.0, 0.7): False, (4.0, 1.5): True, (8.0, 1.5): True}


def test_failed_points_are_not_on_the_front_and_interrupt_keeps_finished(circle, monkeypatch):
    calls = []

    def fake_point(scenario, with_capacity, gain_point):
        calls.append(gain_point)
        if len(calls) == 4:
            raise KeyboardInterrupt
        wn, zeta = gain_point
        diverged = wn == 11.0
        return TradeoffPoint(natural_frequency=wn, damping_ratio=zeta, kp=wn**2,
                             kd=2 * zeta * wn, max_error_m=1e-6 if diverged else 1.0 / wn,
                             max_torque_ratio=0.1 if diverged else wn, saturated=False,
                             status="diverged" if diverged else "ok",
                             dlcc_kg=None if diverged else wn / 100, limited_by=())

    monkeypatch.setattr(tradeoff_module, "evaluate_gain_point", fake_point)
    result = tradeoff(circle)
    assert result.interrupted and result.as_dict()["interrupted"] is True
    assert [p.natural_frequency for p in result.points] == [5.0, 11.0, 17.0]
    flags = {p.natural_frequency: p.pareto for p in result.points}
    # The diverged point would dominate everything were it counted.
    assert flags == {5.0: True, 11.0: False, 17.0: True}
    assert result.best_capacity.natural_frequency == 17.0


def test_ctrl_c_inside_a_points_capacity_search_stops_the_sweep(circle, monkeypatch):
    """The DLCC search keeps a Ctrl-C to itself (it returns what it finished); the sweep must
    still stop there and say it was interrupted, not go on and report that point."""
    import dlcc.analysis.capacity_search as capacity_module

    real = capacity_module.evaluate
    calls = []

    def interrupted_later(scenario, gains, payload_kg, constraints=None):
        calls.append(payload_kg)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(scenario, gains, payload_kg, constraints)

    monkeypatch.setattr(capacity_module, "evaluate", interrupted_later)
    result = tradeoff(circle)
    assert result.interrupted
    assert all(p.dlcc_kg is not None for p in result.points)  # only finished searches kept
    assert len(result.points) < len(circle.tradeoff.natural_frequency) * len(
        circle.tradeoff.damping_ratio)


def test_a_sweep_under_another_law_sweeps_that_laws_gains(ptp_sweep):
    """Under pid-fl the grid's wn, zeta set the PD part and the integral pole follows (its
    default sqrt(Kp)): each point is the scenario under pid-fl at those gains, and the
    integral removes the unknown load's steady error that FL leaves at every gain."""
    base = load_scenario("paper-ptp").with_payload(0.5)
    pid = replace(base, controller=replace(base.controller, law="pid-fl"),
                  tradeoff=TradeoffSpec(natural_frequency=(8.0, 15.0), damping_ratio=(1.0,),
                                        capacity=False))
    swept = tradeoff(pid)
    for point, fl_point in zip(swept.points, ptp_sweep.points[:2], strict=True):
        direct = tradeoff_module.evaluate(pid, replace(pid.controller, kp=np.full(6, point.kp),
                                                       kd=np.full(6, point.kd)), 0.5)
        assert direct.max_error_m == point.max_error_m
        assert point.max_error_m < 0.5 * fl_point.max_error_m


def test_a_fixed_ki_that_is_unstable_somewhere_on_the_grid_is_refused():
    from dlcc.errors import InputError

    base = load_scenario("paper-ptp", {"controller.law": "pid-fl",
                                       "controller.pid-fl.ki": 2000.0})
    swept = replace(base, tradeoff=TradeoffSpec(natural_frequency=(4.0, 15.0),
                                                damping_ratio=(1.0,), capacity=False))
    with pytest.raises(InputError, match="Hurwitz"):
        tradeoff(swept)
