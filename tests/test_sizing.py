"""Threshold searches and motor sizing: the threshold passes and one tolerance below fails,
refused scenarios count as failing, the common motor factor equals the physically derived
torque ratio, joints that do not bind need no scaling, the torque-limited DLCC does not fall
as the motion slows, results round-trip, and bad input exits 2."""

from __future__ import annotations

import json
import re
import textwrap
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from dlcc.analysis.capacity_search import capacity, scenario_constraints
from dlcc.analysis.evaluation import evaluate
from dlcc.analysis.sizing import (
    REFUSED,
    MotorSizing,
    ThresholdResult,
    motor_sizing,
    nominal_values,
    threshold,
    unsaturated_run,
)
from dlcc.analysis.study import run_study
from dlcc.cli import main
from dlcc.errors import InputError
from dlcc.outcomes import ThresholdStatus
from dlcc.simulation.constraints import Check
from dlcc.simulation.runner import prepare, run
from dlcc.simulation.scenario import load_scenario

STALL = "robot.motors.stall_torque"
DURATION = "trajectory.duration"  # the motion time, the simulation ending with it
NO_HOLD = {"hold_after_s": 0.0}
TWOLINK_US = np.array([60.0, 20.0])  # N m, robots/twolink.toml


def known_load(**more):
    """twolink-ptp with the controller knowing the load, so the error stays small and the
    motors set the capacity."""
    return load_scenario("twolink-ptp", {"controller.model_payload": "true", **more})


def passes_everything(scenario, payload_kg: float) -> bool:
    evaluation = evaluate(scenario, None, payload_kg)
    return all(check.passes for _, check in evaluation.checks)


def test_threshold_passes_and_one_tolerance_below_fails():
    base = known_load()
    found = threshold(base, STALL, 0.5, 3.0, 0.6, spread="factor", tolerance=0.01)
    assert found.status == ThresholdStatus.FOUND
    assert found.threshold - found.below <= 0.01
    at = base.replace(STALL, (TWOLINK_US * found.threshold).tolist())
    under = base.replace(STALL, (TWOLINK_US * (found.threshold - 0.01)).tolist())
    assert passes_everything(at, 0.6)
    assert not passes_everything(under, 0.6)
    assert found.limit.binding == "torque"
    # "0.6 kg passes" stands for "the DLCC reaches 0.6 kg": the DLCC searches agree
    assert capacity(at).dlcc_kg >= 0.6 > capacity(under).dlcc_kg


def test_a_refused_duration_counts_as_failing_with_its_reason():
    # twolink's joint 1 moves 1.8 rad; a quintic's peak speed 1.875 * 1.8 / T passes its
    # 3 rad/s limit below T = 1.125 s, so those durations are refused, never simulated.
    base = load_scenario("twolink-ptp", NO_HOLD)
    found = threshold(base, DURATION, 0.5, 3.0, 0.02, tolerance=0.01)
    low = found.point(0.5)
    assert low.binding == REFUSED and low.evaluation is None and "speed" in low.reason
    assert found.status == ThresholdStatus.FOUND and found.threshold >= 1.125
    shortest = found.threshold
    assert passes_everything(base.replace("trajectory.duration", shortest), 0.02)
    assert not all(p.passes for p in found.evaluations if p.value < shortest)
    nothing = threshold(base, DURATION, 0.3, 0.6, 0.02, tolerance=0.01)
    assert nothing.status == ThresholdStatus.INVALID and nothing.threshold is None
    assert nothing.limit.binding == REFUSED and len(nothing.evaluations) == 1


def test_passes_at_low_and_fails_at_high():
    base = known_load()
    light = threshold(base, STALL, 0.9, 2.0, 0.05, spread="factor", tolerance=0.05)
    assert light.status == ThresholdStatus.PASSES_AT_LOW and light.threshold == 0.9
    heavy = threshold(base, STALL, 0.5, 1.0, 2.0, spread="factor", tolerance=0.05)
    assert heavy.status == ThresholdStatus.FAILS_AT_HIGH and heavy.threshold is None
    assert heavy.limit.binding is not None and heavy.limit.evaluation is not None


def own_required_factor(result, stall, no_load_speed, scale_speed: bool) -> np.ndarray:
    """Eqs. 22-23 solved for the factor k on the motor, per joint, over the run:
    Us only:    tau <= k (Us - Us/ws w) and tau >= -k (Us + Us/ws w);
    Us and ws:  tau <= k Us - Us/ws w   and tau >= -k Us - Us/ws w."""
    tau, w = result.tau_command, result.qd
    drop = stall / no_load_speed * w
    if scale_speed:
        need = np.maximum((tau + drop) / stall, (-tau - drop) / stall)
    else:
        need = np.where(tau > 0, tau / (stall - drop), np.where(tau < 0, -tau / (stall + drop),
                                                                  0.0))
    return need.max(axis=0)


@pytest.mark.parametrize("scale_speed", [False, True])
def test_common_factor_equals_the_physical_torque_ratio(scale_speed):
    # 1 kg on twolink needs both motors beyond nominal; in a run whose motors never saturate
    # the commanded torques are the free ones, so the smallest common factor is the largest
    # ratio of commanded to available torque over joints and time.
    base = known_load()
    big = base.replace(STALL, (TWOLINK_US * 1000.0).tolist())
    free = run(prepare(big), payload_kg=1.0)
    assert not free.metrics.saturated
    ws = np.array([3.0, 3.0])
    own = own_required_factor(free, TWOLINK_US, ws, scale_speed)
    derived = unsaturated_run(base, 1.0, scale_speed)
    np.testing.assert_allclose(derived.required, own, rtol=1e-12)
    paths = [STALL, "robot.motors.no_load_speed"] if scale_speed else STALL
    found = threshold(base, paths, 1.0, 3.0, 1.0, spread="factor", tolerance=0.002)
    assert found.status == ThresholdStatus.FOUND and found.limit.binding == "torque"
    assert found.below < own.max() <= found.threshold
    assert found.limit.joint == int(np.argmax(own)) + 1


def test_motor_sizing_a_joint_that_does_not_bind_needs_no_scaling(tmp_path):
    # 0.6 kg on twolink: joint 1's motor binds; joint 2's would carry it as it is.
    base = known_load(**{"capacity.resolution_kg": 0.05, "capacity.step_kg": 0.2})
    sizing = motor_sizing(base, 0.6, low=0.5, high=2.0, tolerance=0.05, workers=2)
    assert sizing.nominal.dlcc_kg < 0.6 and sizing.nominal.limited_by == ("torque",)
    assert sizing.neediest_joint == 1 and sizing.factor > 1.0
    assert sizing.physical.required[1] <= 1.0 < sizing.physical.required[0]
    # joint 1 alone: the same factor as all together (the same bisection: joint 2's motor
    # never saturates at the factors tried, so each run is the same either way)
    assert sizing.joint_factors[0] == sizing.factor
    # joint 2 alone cannot help: joint 1 still saturates
    assert sizing.joint_factors[1] is None
    assert sizing.per_joint[1].status == ThresholdStatus.FAILS_AT_HIGH
    # the DLCC grows with the binding joint's motor and not at all with the other one
    gained = sizing.dlcc_gain_kg
    assert gained[0] > 0.0 and gained[1] == 0.0
    # each search runs serially inside one worker: any executor gives the same result
    assert motor_sizing(base, 0.6, low=0.5, high=2.0, tolerance=0.05, workers=1) == sizing
    sizing.save(tmp_path / "sizing")
    assert MotorSizing.load(tmp_path / "sizing") == sizing
    assert (tmp_path / "sizing" / "motor_sizing.png").stat().st_size > 10_000


def test_torque_limited_dlcc_does_not_fall_as_the_motion_slows(tmp_path):
    study = tmp_path / "duration.toml"
    study.write_text(textwrap.dedent("""
        name = "duration"
        scenario = "twolink-ptp"
        type = "grid"
        [set]
        "controller.model_payload" = "true"
        "capacity.resolution_kg" = 0.01
        "capacity.step_kg" = 0.2
        hold_after_s = 0.0
        [[parameters]]
        name = "duration"
        path = "trajectory.duration"
        values = [1.5, 2.0, 3.0, 4.0, 6.0]
        """))
    result = run_study(study)
    # at 1.5 s joint 1 saturates even unloaded (so the error fails with it): DLCC 0
    assert all("torque" in p.measures["limited_by"] for p in result.points)
    torque = result.values("capacity_torque_kg")
    assert np.all(np.diff(torque) >= 0.0) and torque[-1] > torque[1] > torque[0] == 0.0
    np.testing.assert_array_equal(torque, result.values())


@dataclass(frozen=True)
class NotBetween:
    """A test constraint that fails for motion durations inside (start, stop) s."""

    start: float
    stop: float
    name: ClassVar[str] = "window"
    bound: ClassVar[float] = 0.0

    def check(self, result) -> Check:
        inside = self.start < result.t[-1] < self.stop
        return Check(value=float(inside), passes=not inside, joint=1, time_s=0.0)


def test_a_non_monotonic_response_seen_by_the_scan_is_flagged():
    base = load_scenario("twolink-ptp", NO_HOLD)
    found = threshold(base, DURATION, 1.5, 3.0, 0.0, tolerance=0.05, scan=5,
                      constraints=[NotBetween(2.2, 2.6)])
    assert found.non_monotonic and "window" in found.non_monotonic_notes[0]
    steady = threshold(base, DURATION, 1.5, 3.0, 0.0, tolerance=0.05, scan=5,
                       constraints=[NotBetween(0.0, 2.2)])
    assert not steady.non_monotonic and 2.2 <= steady.threshold <= 2.25


def test_threshold_result_round_trips(tmp_path):
    found = threshold(load_scenario("twolink-ptp", NO_HOLD), DURATION, 0.5, 3.0, 0.02,
                      tolerance=0.05)
    found.save(tmp_path / "t")
    back = ThresholdResult.load(tmp_path / "t")
    assert back == found and back.as_dict() == found.as_dict()
    assert (tmp_path / "t" / "threshold.png").stat().st_size > 10_000


def test_bad_paths_and_values_are_refused_naming_them():
    base = load_scenario("twolink-ptp")
    with pytest.raises(InputError) as bad:
        threshold(base, "robot.motors.stall_torqe", 0.5, 2.0, 0.1, spread="factor")
    assert "robot.motors.stall_torque" in bad.value.rule
    with pytest.raises(InputError, match="must be > 2"):
        threshold(base, "trajectory.duration", 2.0, 1.0, 0.1)
    with pytest.raises(InputError, match="spread"):
        threshold(base, "trajectory.duration", 1.0, 2.0, 0.1, spread="percent")
    with pytest.raises(InputError, match="target_kg"):
        motor_sizing(base, -1.0)


@pytest.mark.parametrize("argv, field", [
    (["threshold", "twolink-ptp", "--path", "trajectory.duratoin", "--low", "1", "--high", "2",
      "--payload-kg", "0.1"], "trajectory.duration"),
    (["threshold", "twolink-ptp", "--path", "trajectory.duration", "--low", "2", "--high", "1",
      "--payload-kg", "0.1"], "'high'"),
    (["threshold", "twolink-ptp", "--path", "trajectory.duration", "--low", "1", "--high", "2",
      "--payload-kg", "-1"], "'payload_kg'"),
    (["motor-sizing", "twolink-ptp", "--target-kg", "0"], "'target_kg'"),
    (["motor-sizing", "twolink-ptp", "--target-kg", "1", "--gain-factor", "-2"],
     "'gain_factor'"),
    (["motor-sizing", "twolink-ptp", "--target-kg", "1", "--workers", "0"], "--workers"),
    (["motor-sizing", "twolink-ptp", "--target-kg", "1", "--set", "payload_kg=-1"],
     "payload_kg"),
])
def test_cli_bad_input_exits_2_without_traceback(argv, field, tmp_path, capsys):
    assert main([*argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("dlcc: error: ") and field in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_cli_threshold_writes_its_folder(tmp_path, capsys):
    out = tmp_path / "limit"
    assert main(["threshold", "twolink-ptp", "--path", "trajectory.duration", "--low", "0.5",
                 "--high", "3", "--payload-kg", "0.02",
                 "--tolerance", "0.05", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    saved = ThresholdResult.load(out)
    assert saved.status == ThresholdStatus.FOUND and f"{saved.threshold:.6g}" in text
    record = json.loads((out / "threshold.json").read_text())
    assert record["scenario_file"].endswith("twolink-ptp.toml") and record["overrides"] == {}
    assert f"at {saved.below:.6g} it fails" in text


def test_threshold_and_sizing_run_under_another_law():
    """Under pid-fl the unknown load leaves no steady error, so 0.2 kg (beyond FL's DLCC of
    0.045 kg, within pid-fl's 0.233 kg) is carried and the motors set how small they may be:
    the threshold passes and one tolerance below fails, under pid-fl itself."""
    base = load_scenario("twolink-ptp", {"controller.law": "pid-fl"})
    found = threshold(base, STALL, 0.3, 3.0, 0.2, spread="factor", tolerance=0.01)
    assert found.status == ThresholdStatus.FOUND and found.limit.binding == "torque"
    at = base.replace(STALL, (TWOLINK_US * found.threshold).tolist())
    under = base.replace(STALL, (TWOLINK_US * (found.threshold - 0.01)).tolist())
    assert at.controller.law == "pid-fl"
    assert passes_everything(at, 0.2) and not passes_everything(under, 0.2)
    assert found.threshold < 1.0  # the bundled motors have room to spare at 0.2 kg


def test_motor_sizing_states_what_limits_in_words_with_units(tmp_path):
    """Its printed text gives every value a unit (the error in mm against the bound in mm,
    never a bare "value 0.0219"), and its conclusion says what limits: the controller when
    no motor factor helps, "the present motors suffice" when a factor below 1 carries it."""
    import dlcc

    fast = {"capacity.resolution_kg": 0.01, "capacity.step_kg": 0.2}
    heavy = dlcc.motor_sizing(dlcc.load_scenario("twolink-ptp", fast), target_kg=0.1)
    text = heavy.describe()
    assert "value 0." not in text and "error bound 10 mm" in text
    assert re.search(r"max Cartesian error \d+(\.\d+)? mm", text)
    assert heavy.conclusion().startswith("The controller, not the motors, is the limit")
    light = dlcc.motor_sizing(dlcc.load_scenario("twolink-ptp", fast), target_kg=0.02)
    assert light.factor is not None and light.factor < 1.0
    assert light.conclusion().startswith("The present motors suffice")
    assert f"{light.factor:.3f}" in light.conclusion()


@pytest.mark.slow
def test_a_stronger_motor_is_stronger_continuously_too():
    """ur5-drives with its continuous ratings cut to 15 % and a long dwell at the goal: the
    continuous bound binds (the RMS torque is the holding torque), so the common factor is
    the largest ratio of holding torque to rating; the factor scales the rating with Us, or
    no factor would ever carry the load (the rating would not move)."""
    dwell, target = 1000.0, 0.5
    nominal = load_scenario("ur5-drives")
    (rating,) = nominal_values(nominal, ["robot.motors.continuous_torque"])
    base = load_scenario("ur5-drives", {"duty.dwell_s": dwell,
                                        "robot.motors.continuous_torque":
                                            [0.15 * r for r in rating]})
    (bound,) = [c for c in scenario_constraints(base) if c.name == "continuous"]
    holding = np.abs(np.array(bound.holding_base) + target * np.array(bound.holding_per_kg))
    expected = np.max(holding / np.array(bound.rating))
    assert expected > 1.5  # the cut ratings do not carry the target as they are
    sizing = motor_sizing(base, target, low=0.5, high=10.0, tolerance=0.01, workers=2)
    assert sizing.scale_rating and sizing.nominal.limited_by == ("continuous",)
    assert sizing.common.status == ThresholdStatus.FOUND
    assert sizing.common.limit.binding == "continuous"
    # the motion's 2 s add their RMS to 1000 s of holding: a share of about 1e-3 at most
    assert sizing.common.below < expected * (1 + 1e-3) and expected <= sizing.factor + 1e-9
    assert sizing.neediest_joint == int(np.argmax(holding / np.array(bound.rating))) + 1
