"""Scenario files: bad input is refused with an InputError naming the field; bundled ones load."""

from __future__ import annotations

import copy
import dataclasses
import math
from importlib import resources

import numpy as np
import pytest

from dlcc.errors import InputError
from dlcc.schema import read_toml
from dlcc.simulation.runner import prepare
from dlcc.simulation.scenario import (
    apply_overrides,
    bundled_scenarios,
    load_scenario,
    parse_override,
    parse_scenario,
)

BASE = {
    "name": "test",
    "robot": "seed6r",
    "payload_kg": 0.5,
    "step": 0.001,
    "controller": {"natural_frequency": 10.0, "damping_ratio": 1.0},
    "trajectory": {
        "type": "point-to-point",
        "duration": 1.0,
        "start": {"q": [0.0, -0.3, 0.3, 0.0, -1.0, 0.0]},
        "goal": {"position": [0.5253, -0.3212, 0.3092],
                 "seed": [-0.6623, 0.0942, 0.5652, -0.5338, -1.0965, 0.3954]},
    },
}

CIRCLE = {
    "type": "circle",
    "centre": [0.655116, 0.0106, 0.532655],
    "radius": 0.15,
    "normal": [1.0, 0.0, 0.0],
    "period": 6.283185307179586,
    "orientation_q": [0.0, -0.2, 0.3, 0.0, -1.3, 0.0],
}


def edited(path: tuple[str, ...], value=None, delete: bool = False) -> dict:
    """BASE with the entry at path set to value (or removed)."""
    data = copy.deepcopy(BASE)
    table = data
    for key in path[:-1]:
        table = table[key]
    if delete:
        del table[path[-1]]
    else:
        table[path[-1]] = value
    return data


def rejected(data: dict) -> InputError:
    with pytest.raises(InputError) as caught:
        parse_scenario(data, "case.toml")
    return caught.value


def test_base_case_is_valid():
    scenario = parse_scenario(copy.deepcopy(BASE), "case.toml")
    np.testing.assert_allclose(scenario.controller.kp, 100.0)  # Kp = wn^2
    np.testing.assert_allclose(scenario.controller.kd, 20.0)  # Kd = 2 zeta wn
    assert scenario.control_every == 1 and scenario.payload_kg == 0.5
    assert scenario.step * round(scenario.duration / scenario.step) == pytest.approx(1.0)


@pytest.mark.parametrize(("path", "value", "field"), [
    (("durration",), 1.0, "durration"),
    (("controller", "dampingratio"), 1.0, "controller.dampingratio"),
    (("trajectory", "profle"), "cubic", "trajectory.profle"),
    (("trajectory", "goal", "sead"), [0.0] * 6, "trajectory.goal.sead"),
], ids=["root", "controller", "trajectory", "endpoint"])
def test_unknown_keys_are_refused(path, value, field):
    error = rejected(edited(path, value))
    assert error.field == field
    assert f"'{field}'" in str(error) and "unknown key" in str(error)


@pytest.mark.parametrize(("path", "value", "field", "rule"), [
    (("payload_kg",), -0.1, "payload_kg", ">= 0"),
    (("hold_after_s",), -0.1, "hold_after_s", ">= 0"),
    (("until_s",), 0.0, "until_s", "> 0"),
    (("until_s",), 1.5, "until_s", "<= 1.0"),
    (("control_period",), 0.0015, "control_period", "whole multiple of step"),
    (("control_period",), 0.0005, "control_period", "whole multiple of step"),
    (("controller",), {"kp": -1.0, "kd": 10.0}, "controller.kp", "left half plane"),
    (("controller",), {"kp": 100.0, "kd": 0.0}, "controller.kd", "left half plane"),
    (("controller",), {"kp": [100.0] * 5 + [-1.0], "kd": 10.0}, "controller.kp", "joint 6"),
    (("controller",), {"natural_frequency": 0.0}, "controller.natural_frequency",
     "left half plane"),
    (("controller",), {"natural_frequency": -5.0}, "controller.natural_frequency",
     "left half plane"),
    (("controller",), {"natural_frequency": 10.0, "kp": 100.0, "kd": 20.0},
     "controller.natural_frequency", "either natural_frequency"),
    (("controller",), {}, "controller.natural_frequency", "either natural_frequency"),
    (("controller", "model_payload"), "maybe", "controller.model_payload", "one of"),
    (("trajectory", "type"), "spline", "trajectory.type", "one of point-to-point, circle"),
    (("trajectory", "profile"), "sine", "trajectory.profile", "one of"),
    (("trajectory",), {**CIRCLE, "normal": [0.0, 0.0, 0.0]}, "trajectory.normal", "non-zero"),
    (("trajectory",), {**CIRCLE, "radius": -0.1}, "trajectory.radius", "> 0"),
    (("initial_joint_offset",), [0.1] * 5, "initial_joint_offset", "6 numbers"),
    (("trajectory", "start", "q"), [0.0] * 7, "trajectory.start.q", "6 numbers"),
    (("trajectory", "goal", "position"), [0.5, 0.0], "trajectory.goal.position", "3 numbers"),
    (("trajectory",), {**CIRCLE, "centre": [0.6, 0.0]}, "trajectory.centre", "3 numbers"),
    (("controller",), {"kp": [100.0] * 5, "kd": 20.0}, "controller.kp", "6 numbers"),
    (("payload_kg",), "heavy", "payload_kg", "number"),
], ids=lambda v: v if isinstance(v, str) else None)
def test_invalid_values_name_the_field(path, value, field, rule):
    error = rejected(edited(path, value))
    assert error.field == field
    assert f"'{field}'" in str(error) and rule in str(error)
    assert "case.toml" in str(error)


@pytest.mark.parametrize("key", ["name", "controller", "trajectory"])
def test_required_keys(key):
    error = rejected(edited((key,), delete=True))
    assert error.field == key and "required" in str(error)


def test_missing_trajectory_duration():
    error = rejected(edited(("trajectory", "duration"), delete=True))
    assert error.field == "trajectory.duration"


@pytest.mark.parametrize("end", ["start", "goal"])
def test_unreachable_endpoint_names_it(end):
    scenario = parse_scenario(edited(("trajectory", end), {"position": [5.0, 0.0, 0.0]}),
                              "case.toml")  # 5 m away: beyond any seed6r reach (~1.2 m)
    with pytest.raises(InputError) as caught:
        prepare(scenario)
    assert caught.value.field == f"trajectory.{end}.position"
    assert "no solution" in str(caught.value)


def test_circle_leaving_workspace_is_input_error():
    data = edited(("trajectory",), {**CIRCLE, "radius": 5.0})
    data["until_s"] = 0.01
    with pytest.raises(InputError) as caught:
        prepare(parse_scenario(data, "case.toml"))
    assert caught.value.field == "trajectory" and "t = " in str(caught.value)


def test_not_toml_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("name = 'x'\nduration = = 3\n[controller\n")
    with pytest.raises(InputError) as caught:
        load_scenario(path)
    assert "not valid TOML" in str(caught.value) and str(path) in str(caught.value)


def test_missing_file_and_unknown_name(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        load_scenario(tmp_path / "absent.toml")
    with pytest.raises(InputError, match="not a bundled scenario"):
        load_scenario("no-such-scenario")


def test_control_period_multiple_gives_control_every():
    data = edited(("control_period",), 0.005)
    assert parse_scenario(data, "case.toml").control_every == 5


def test_step_divides_duration():
    """The step actually used is the largest <= the requested one dividing the duration."""
    data = edited(("trajectory", "duration"), 1.0005)
    scenario = parse_scenario(data, "case.toml")
    steps = scenario.duration / scenario.step
    assert abs(steps - round(steps)) < 1e-9 and scenario.step <= 0.001
    assert scenario.duration == 1.0005


# ---------------------------------------------------------------- one motion time


def test_the_top_level_duration_is_refused_naming_the_keys_that_replace_it():
    error = rejected({**copy.deepcopy(BASE), "duration": 2.0})
    assert error.field == "duration" and error.value == 2.0
    for key in ("trajectory.duration", "hold_after_s", "until_s"):
        assert key in error.rule
    with pytest.raises(InputError) as caught:
        load_scenario("paper-ptp", {"duration": 2.0})
    assert "with override duration = 2.0" in str(caught.value)


@pytest.mark.parametrize("motion", [1.0, 1.7, 3.0])
def test_the_simulation_covers_the_motion_and_the_hold_after_it(motion):
    scenario = parse_scenario(edited(("trajectory", "duration"), motion), "case.toml")
    assert scenario.duration == scenario.motion_s == motion and not scenario.partial
    held = parse_scenario({**edited(("trajectory", "duration"), motion), "hold_after_s": 0.25},
                          "case.toml")
    assert held.duration == pytest.approx(motion + 0.25) and held.hold_after_s == 0.25
    assert not held.partial
    reference = prepare(held).reference
    assert reference.t[-1] == pytest.approx(motion + 0.25)
    after = reference.t > motion + 1e-9  # held at the goal: no speed, no acceleration
    assert after.sum() == round(0.25 / held.step)
    np.testing.assert_array_equal(reference.qd[after], 0.0)
    np.testing.assert_array_equal(reference.q[after], np.broadcast_to(reference.q[-1],
                                                                   reference.q[after].shape))


def test_changing_the_motion_time_is_one_key():
    """paper-ptp at a 3 s motion simulates 3 s of it, and so does the scenario file so edited:
    the issue's --set duration=3 simulated 3 s of a 4.5 s motion."""
    faster = load_scenario("paper-ptp", {"trajectory.duration": 3.0})
    assert faster.duration == faster.motion_s == 3.0 and not faster.partial
    reference = prepare(faster).reference
    np.testing.assert_allclose(reference.q[-1], prepare("paper-ptp").reference.q[-1])


def test_until_s_is_an_explicit_partial_run_the_capacity_search_refuses():
    from dlcc.analysis.capacity_search import capacity
    from dlcc.analysis.sizing import threshold
    from dlcc.analysis.tradeoff import tradeoff

    early = load_scenario("paper-ptp", {"until_s": 0.5})
    assert early.partial and early.duration == 0.5 and early.until_s == 0.5
    assert early.motion_s == 4.5
    assert prepare(early).reference.t[-1] == pytest.approx(0.5)
    for search in (capacity, tradeoff,
                   lambda s: threshold(s, "trajectory.duration", 3.0, 5.0, 0.1)):
        with pytest.raises(InputError) as caught:
            search(early)
        assert caught.value.field == "until_s" and "4.5 s" in caught.value.rule
    # until_s at the motion's end is the whole motion: no partial run
    assert not load_scenario("paper-ptp", {"until_s": 4.5}).partial


def test_a_circle_arc_is_its_turns_and_ends_at_rest():
    """turns < 1 gives an arc: the motion takes turns * period (+ ramp_time); after it the
    tool stays where the arc ended."""
    period = 2 * math.pi
    arc = parse_scenario({**edited(("trajectory",), {**CIRCLE, "turns": 0.25}),
                          "hold_after_s": 0.1}, "case.toml")
    assert arc.motion_s == pytest.approx(period / 4) and not arc.partial
    prepared = prepare(arc)
    spec = arc.trajectory
    after = prepared.reference.t > arc.motion_s + 1e-9
    np.testing.assert_array_equal(prepared.reference.qd[after], 0.0)
    centre_to_end = prepared.tool_desired[-1] - spec.centre
    start = prepared.tool_desired[0] - spec.centre
    assert abs(centre_to_end @ start) < 1e-6  # a quarter turn: perpendicular radii
    ramped = parse_scenario(edited(("trajectory",), {**CIRCLE, "ramp_time": 1.0}),
                            "case.toml")
    assert ramped.motion_s == pytest.approx(period + 1.0)


def test_bundled_scenarios_all_load():
    names = bundled_scenarios()
    assert {"paper-ptp", "paper-circle-accuracy", "paper-circle-torque"} <= set(names)
    for name, description in names.items():
        scenario = load_scenario(name)
        assert scenario.name == name and description
        assert np.all(scenario.controller.kp > 0) and np.all(scenario.controller.kd > 0)
        # Loading by path gives the same scenario.
        with resources.as_file(resources.files("dlcc.scenarios") / f"{name}.toml") as path:
            assert load_scenario(path).duration == scenario.duration
            assert read_toml(path)["name"] == name


def test_paper_ptp_values():
    scenario = load_scenario("paper-ptp")
    np.testing.assert_allclose(scenario.controller.kp, 225.0)
    np.testing.assert_allclose(scenario.controller.kd, 30.0)
    assert scenario.duration == 4.5 and scenario.trajectory.duration == 4.5
    assert scenario.motion_s == 4.5 and scenario.hold_after_s == 0.0 and not scenario.partial
    np.testing.assert_allclose(scenario.trajectory.goal.position, [0.5253, -0.3212, 0.3092])


# ---------------------------------------------------------------- overrides (--set)


@pytest.mark.parametrize(("text", "key", "value"), [
    ("payload_kg=0.5", "payload_kg", 0.5),
    ("controller.natural_frequency=20", "controller.natural_frequency", 20),
    ("trajectory.goal.q = [0, 0.1, 0, 0, -1, 0]", "trajectory.goal.q", [0, 0.1, 0, 0, -1, 0]),
    ('plant.type="mujoco"', "plant.type", "mujoco"),
    ("plant.type=mujoco", "plant.type", "mujoco"),  # not TOML: a plain string
    ("trajectory.goal={ q = [1, 2] }", "trajectory.goal", {"q": [1, 2]}),
])
def test_parse_override_reads_toml_values(text, key, value):
    assert parse_override(text) == (key, value)


@pytest.mark.parametrize("text", ["payload_kg", "=3", "controller..kp=1", "a.=1"])
def test_malformed_override_is_refused(text):
    with pytest.raises(InputError) as caught:
        parse_override(text)
    assert caught.value.field == "--set" and caught.value.value == text


def test_overrides_set_nested_keys_and_create_tables():
    data = apply_overrides(BASE, {"controller.natural_frequency": 20.0,
                                  "sensors.position_noise": 1e-4}, "case.toml")
    assert data["controller"]["natural_frequency"] == 20.0
    assert data["sensors"] == {"position_noise": 1e-4}
    assert BASE["controller"]["natural_frequency"] == 10.0  # the input is not changed


def test_overrides_reach_the_validated_scenario_and_are_kept():
    overrides = {"payload_kg": 0.5, "controller.natural_frequency": 20.0}
    scenario = load_scenario("paper-ptp", overrides)
    assert scenario.payload_kg == 0.5 and scenario.overrides == overrides
    np.testing.assert_allclose(scenario.controller.kp, 400.0)
    np.testing.assert_allclose(scenario.controller.kd, 40.0)
    assert load_scenario("paper-ptp").overrides == {}


@pytest.mark.parametrize(("overrides", "field", "rule"), [
    ({"payload_kg": -1.0}, "payload_kg", ">= 0"),
    ({"controller.natural_frequency": -3.0}, "natural_frequency", "left half plane"),
    ({"controller.natural_frequncy": 3.0}, "controller", "unknown key"),
    ({"integrator": "euler"}, "integrator", "one of"),
    ({"payload_kg.x": 1.0}, "payload_kg", "not a table"),
])
def test_bad_override_gets_the_loaders_message_naming_the_override(overrides, field, rule):
    with pytest.raises(InputError) as caught:
        load_scenario("paper-ptp", overrides)
    message = str(caught.value)
    (key, value), = overrides.items()
    assert f"with override {key} = {value!r}" in message
    assert field in caught.value.field and rule in message and "paper-ptp.toml" in message


def test_error_elsewhere_in_the_file_does_not_blame_an_override(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text((resources.files("dlcc.scenarios") / "paper-ptp.toml").read_text()
                    .replace("error_bound_m = 0.010", "error_bound_m = -1.0"))
    with pytest.raises(InputError) as caught:
        load_scenario(path, {"payload_kg": 0.5})
    assert caught.value.field == "error_bound_m" and "override" not in str(caught.value)


def test_circle_scenario_starts_on_the_plus_y_side():
    """The comments say so: the circle's first point is centre + radius along +y."""
    for name in ("paper-circle-torque", "paper-circle-accuracy-ramp"):
        scenario = load_scenario(name, {"until_s": 0.1})
        prepared = prepare(scenario)
        spec = scenario.trajectory
        np.testing.assert_allclose(prepared.tool_desired[0],
                                   spec.centre + [0.0, spec.radius, 0.0], atol=1e-9)
        assert prepared.tool_desired[50, 2] > spec.centre[2]  # moving up (+z) first


@pytest.mark.slow
def test_ramp_variant_starts_at_rest_and_makes_one_turn():
    prepared = prepare("paper-circle-torque-ramp")
    reference = prepared.reference
    np.testing.assert_allclose(reference.qd[0], 0.0, atol=1e-9)
    np.testing.assert_allclose(reference.qd[-1], 0.0, atol=1e-9)
    np.testing.assert_allclose(prepared.tool_desired[-1], prepared.tool_desired[0], atol=1e-9)
    assert np.abs(reference.qd).max() > 0.1
@pytest.mark.parametrize(("path", "value", "field", "rule"), [
    (("hold_after_s",), 1e9, "hold_after_s", "<= 1000000"),
    (("hold_after_s",), 2**63 - 1, "hold_after_s", "<= 1000000"),
    (("hold_after_s",), 1e4, "step", "at most 1000000 steps"),
    (("trajectory", "duration"), 1e4, "step", "at most 1000000 steps"),
    (("step",), 5e-7, "step", "at most 1000000 steps"),  # paper-ptp at 1e-6: 4.5e6 steps
    (("step",), 1e-320, "step", "at most 1000000 steps"),
    (("step",), 1e200, "trajectory.duration", ">= 1e+200"),  # the motion: at least a step
    (("until_s",), 1e-320, "step", "<= the simulated time"),
    (("control_period",), 2.0, "control_period", "<= 1.0"),
    (("control_delay_samples",), 2**62, "control_delay_samples", "<= 1000"),
    (("trajectory", "duration"), 1e200, "trajectory.duration", "<= 1000000"),
    (("trajectory", "duration"), 1e-9, "trajectory.duration", ">= 0.001"),
    (("trajectory",), {**CIRCLE, "period": 1e-300}, "trajectory.period", ">= 0.001"),
    (("controller",), {"natural_frequency": 1e200}, "controller.natural_frequency",
     "at most 10000 rad/s"),
    (("controller",), {"natural_frequency": -15.0, "damping_ratio": -1.0},
     "controller.natural_frequency", "must be > 0"),
    (("controller",), {"natural_frequency": 15.0, "damping_ratio": -1.0},
     "controller.damping_ratio", "must be > 0"),
    (("controller",), {"kp": ["1e3"] * 6, "kd": 10.0}, "controller.kp", "numbers"),
    (("capacity",), {"resolution_kg": 1e-320}, "capacity.resolution_kg", ">= 1e-06"),
    (("capacity",), {"step_kg": 1e-300}, "capacity.step_kg", "coarse steps"),
    (("tradeoff",), {"natural_frequency": [1e200]}, "tradeoff.natural_frequency",
     "at most 10000 rad/s"),
    (("tradeoff",), {"natural_frequency": [1.0] * 2000}, "tradeoff.natural_frequency",
     "at most 1000"),
    (("trajectory", "goal", "seed"), [True, False, True, False, True, False],
     "trajectory.goal.seed", "numbers"),
    (("trajectory", "start", "q"), ["\uff11", 0, 0, 0, 0, 0], "trajectory.start.q", "numbers"),
    (("sensors",), {"seed": 1.5}, "sensors.seed", "whole number"),
    (("name",), "a\0b", "name", "printable"),
    (("name",), "x" * 5000, "name", "1 to 200"),
    (("name",), "", "name", "1 to 200"),
    (("robot",), "", "robot", "must name"),
], ids=lambda v: v if isinstance(v, str) and len(v) < 40 else None)
def test_extreme_values_are_refused_with_the_bound(path, value, field, rule):
    error = rejected(edited(path, value))
    assert error.field == field and rule in error.rule
    assert error.source == "case.toml"


def test_a_path_name_is_a_valid_scenario_name_but_not_a_path(tmp_path):
    """The name is kept; the CLI makes its folder name safe (tests/test_output.py)."""
    scenario = parse_scenario(edited(("name",), "../../../escaped"), "case.toml")
    assert scenario.name == "../../../escaped"


@pytest.mark.parametrize("name", ["", "a" * 5000, "no\0such", "paper-ptp/../x"])
def test_unusable_scenario_names_are_refused(name):
    with pytest.raises(InputError) as caught:
        load_scenario(name)
    assert "not a bundled scenario" in caught.value.rule or caught.value.field == "<file>"


def test_directory_as_scenario_is_refused(tmp_path):
    with pytest.raises(InputError, match="is a directory"):
        load_scenario(tmp_path)


# ---------------------------------------------------------------- payload shape, hold motion

SPHERE_PER_KG = (0.4 * 0.05**2 * np.eye(3)).tolist()  # solid sphere of radius 5 cm, m^2


def test_payload_table_is_optional_and_defaults_to_a_point_load():
    scenario = parse_scenario(copy.deepcopy(BASE), "case.toml")
    np.testing.assert_array_equal(scenario.payload.com, np.zeros(3))
    np.testing.assert_array_equal(scenario.payload.inertia_per_kg, np.zeros((3, 3)))
    shaped = parse_scenario(edited(("payload",), {"com": [0.0, 0.02, 0.1],
                                                  "inertia_per_kg": SPHERE_PER_KG}), "case.toml")
    np.testing.assert_array_equal(shaped.payload.com, [0.0, 0.02, 0.1])
    # the load keeps its shape as its mass changes: inertia = mass * inertia_per_kg
    np.testing.assert_allclose(shaped.payload.inertia(2.0), 2.0 * 0.4 * 0.05**2 * np.eye(3))
    assert shaped.payload_kg == 0.5 and shaped != scenario


NOT_SYMMETRIC = [[1e-3, 1e-4, 0.0], [0.0, 1e-3, 0.0], [0.0, 0.0, 1e-3]]
NOT_PSD = [[1e-3, 0.0, 0.0], [0.0, 1e-3, 0.0], [0.0, 0.0, -1e-4]]
NO_TRIANGLE = [[1e-4, 0.0, 0.0], [0.0, 1e-4, 0.0], [0.0, 0.0, 1e-3]]  # 1e-4 + 1e-4 < 1e-3


@pytest.mark.parametrize(("table", "field", "rule"), [
    ({"com": [0.0, 0.0, 6.0]}, "payload.com", "within +-5 m"),
    ({"com": [math.nan, 0.0, 0.0]}, "payload.com", "finite"),
    ({"com": [0.0, 0.1]}, "payload.com", "3 numbers"),
    ({"com": 0.1}, "payload.com", "3 numbers"),
    ({"inertia_per_kg": NOT_SYMMETRIC}, "payload.inertia_per_kg", "symmetric"),
    ({"inertia_per_kg": NOT_PSD}, "payload.inertia_per_kg", "positive semi-definite"),
    ({"inertia_per_kg": NO_TRIANGLE}, "payload.inertia_per_kg", "triangle inequality"),
    ({"inertia_per_kg": [[math.nan, 0, 0], [0, 1, 0], [0, 0, 1]]}, "payload.inertia_per_kg",
     "finite"),
    ({"inertia_per_kg": [1e-3, 1e-3, 1e-3]}, "payload.inertia_per_kg", "3 x 3 numbers"),
    ({"inertia_per_kg": (30.0 * np.eye(3)).tolist()}, "payload.inertia_per_kg", "+-25 m^2"),
    ({"mass": 1.0}, "payload.mass", "unknown key"),
    ({"inertia": SPHERE_PER_KG}, "payload.inertia", "unknown key"),
], ids=["com-far", "com-nan", "com-short", "com-scalar", "not-symmetric", "not-psd",
        "triangle", "inertia-nan", "inertia-shape", "inertia-huge", "mass-key", "inertia-key"])
def test_bad_payload_shape_is_refused_naming_file_field_value_and_rule(table, field, rule):
    error = rejected(edited(("payload",), table))
    assert error.source == "case.toml" and error.field == field and rule in error.rule
    (_, value), = table.items()
    np.testing.assert_array_equal(error.value, value)  # NaN compares equal here
    assert str(error).startswith("case.toml: field '" + field + "' = ")


def test_payload_com_elements_are_replaceable_by_index(tmp_path):
    text = (resources.files("dlcc.scenarios") / "seed6r-hold.toml").read_text()
    path = tmp_path / "shaped.toml"
    path.write_text(text + "\n[payload]\ncom = [0.0, 0.0, 0.1]\n")
    scenario = load_scenario(path)
    moved = scenario.replace("payload.com[0]", 0.1)
    np.testing.assert_array_equal(moved.payload.com, [0.1, 0.0, 0.1])
    np.testing.assert_array_equal(scenario.payload.com, [0.0, 0.0, 0.1])
    assert moved.overrides == {"payload.com[0]": 0.1}
    with pytest.raises(InputError) as caught:  # validated like the file, naming the override
        scenario.replace("payload.com[2]", 9.0)
    assert "with override payload.com[2] = 9.0" in str(caught.value)
    assert caught.value.field == "payload.com" and "within +-5 m" in caught.value.rule
    with pytest.raises(InputError, match="names no existing element"):
        scenario.replace("payload.com[3]", 0.0)


def test_cli_refuses_a_bad_payload_with_exit_2_and_one_line(tmp_path, capsys):
    from dlcc.cli import main

    text = (resources.files("dlcc.scenarios") / "seed6r-hold.toml").read_text()
    path = tmp_path / "bad-payload.toml"
    path.write_text(text + "\n[payload]\ninertia_per_kg = " + str(NO_TRIANGLE) + "\n")
    status = main(["capacity", str(path), "--out", str(tmp_path / "out")])
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert status == 2 and len(lines) == 1 and captured.out == ""
    assert str(path) in lines[0] and "payload.inertia_per_kg" in lines[0]
    assert "triangle inequality" in lines[0] and "0.0001" in lines[0]
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("at", [{"q": [0.0, -0.3, 0.3, 0.0, -1.0, 0.0]},
                                {"position": [0.5253, -0.3212, 0.3092],
                                 "seed": [-0.6623, 0.0942, 0.5652, -0.5338, -1.0965, 0.3954]}],
                         ids=["q", "position"])
def test_hold_reference_is_the_pose_with_exactly_zero_rates(at):
    data = edited(("trajectory",), {"type": "hold", "duration": 1.0, "at": at})
    prepared = prepare(parse_scenario(data, "case.toml"))
    reference = prepared.reference
    pose = reference.q[0]
    assert np.array_equal(reference.q, np.broadcast_to(pose, reference.q.shape))
    assert not np.any(reference.qd) and not np.any(reference.qdd)
    if "q" in at:
        np.testing.assert_array_equal(pose, at["q"])
    else:  # IK of the position, to the solver's tolerance
        np.testing.assert_allclose(prepared.robot.tool_position(pose), at["position"], atol=1e-9)
    np.testing.assert_allclose(prepared.goal_position, prepared.tool_desired[0], atol=0)


@pytest.mark.parametrize(("trajectory", "field", "rule"), [
    ({"type": "hold", "duration": 1.0}, "trajectory.at", "required"),
    ({"type": "hold", "at": {"q": [0.0] * 6}}, "trajectory.duration", "required"),
    ({"type": "hold", "duration": 1.0, "at": {"q": [0.0] * 5}}, "trajectory.at.q", "6 numbers"),
    ({"type": "hold", "duration": 1.0, "at": {"q": [0.0] * 6}, "goal": {"q": [0.0] * 6}},
     "trajectory.goal", "unknown key"),
])
def test_bad_hold_is_refused(trajectory, field, rule):
    error = rejected(edited(("trajectory",), trajectory))
    assert error.field == field and rule in str(error)


# ---------------------------------------------------------------- replace by dotted path


def test_replace_by_path_changes_one_parameter_and_keeps_the_rest():
    scenario = load_scenario("paper-ptp")
    slower = scenario.replace("trajectory.duration", 3.0)
    assert slower.trajectory.duration == 3.0 and scenario.trajectory.duration == 4.5
    assert dataclasses.replace(slower, trajectory=scenario.trajectory, duration=4.5,
                               overrides=scenario.overrides) == scenario
    assert slower.duration == 3.0  # the simulation covers the motion
    again = slower.replace("controller.natural_frequency", 20.0)
    np.testing.assert_allclose(again.controller.kp, 400.0)
    assert again.trajectory.duration == 3.0  # earlier replacements are kept


def test_replace_validates_exactly_like_the_file(tmp_path):
    text = (resources.files("dlcc.scenarios") / "paper-ptp.toml").read_text()
    assert "error_bound_m = 0.010" in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace("error_bound_m = 0.010", "error_bound_m = -1.0"))
    with pytest.raises(InputError) as from_file:
        load_scenario(path)
    with pytest.raises(InputError) as from_replace:
        load_scenario("paper-ptp").replace("error_bound_m", -1.0)
    assert ((from_replace.value.field, from_replace.value.value, from_replace.value.rule)
            == (from_file.value.field, from_file.value.value, from_file.value.rule))
    assert "with override error_bound_m = -1.0" in str(from_replace.value)


def test_replace_reaches_the_robot_file():
    from dlcc.simulation.runner import prepare

    base = load_scenario("paper-ptp")
    scenario = base.replace("robot.links[4].armature", 0.09)
    assert scenario.robot_overrides == {"links[4].armature": 0.09}
    # another robot is another scenario (capacity searches cache preparations by scenario)
    assert scenario != base and hash(scenario) != hash(base)
    assert base.replace("robot.links[4].armature", 0.2) == base.replace(
        "robot.links[4].armature", np.float64(0.2)) != base
    armature = prepare(scenario).robot.model.armature
    assert armature[4] == 0.09 and armature[3] == 0.18
    with pytest.raises(InputError, match="no row 9"):
        scenario.replace("robot.links[9].mass", 1.0)
    with pytest.raises(InputError, match="mass"):
        scenario.replace("robot.links[0].mass", -1.0)


def test_replace_refuses_a_scenario_changed_behind_its_file():
    scenario = load_scenario("paper-ptp")
    with pytest.raises(InputError, match="changed in Python"):
        dataclasses.replace(scenario, duration=1.0).replace("payload_kg", 0.5)
    # with_payload and with_gains record themselves, so they stay replaceable
    changed = scenario.with_payload(0.5).with_gains(np.full(6, 100.0), np.full(6, 20.0))
    moved = changed.replace("trajectory.duration", 4.0)
    assert moved.payload_kg == 0.5 and moved.controller.kd[0] == 20.0


def test_robot_overrides_are_part_of_what_a_scenario_is():
    # The robot is named by file, so two arms from one file differ only in their overrides;
    # the evaluation cache keys on the scenario, and once returned the first arm for both.
    from dlcc.analysis.evaluation import evaluate

    light = load_scenario("twolink-ptp", {"robot.links[1].mass": 0.5})
    heavy = load_scenario("twolink-ptp", {"robot.links[1].mass": 2.0})
    assert light != heavy and light == load_scenario("twolink-ptp",
                                                     {"robot.links[1].mass": 0.5})
    first, second = evaluate(light, None, 0.0), evaluate(heavy, None, 0.0)
    assert first.max_torque_ratio != second.max_torque_ratio
    assert evaluate(heavy, None, 0.0) == second


# -- control laws in [controller] -----------------------------------------------------------

def with_controller(**changes) -> dict:
    data = copy.deepcopy(BASE)
    data["controller"].update(changes)
    return data


def test_the_law_defaults_to_feedback_linearization():
    spec = parse_scenario(copy.deepcopy(BASE), "base.toml").controller
    assert spec.law == "fl" and spec.pid.integral_pole is None and spec.pid.ki is None


@pytest.mark.parametrize("law", ["fl", "pd-gravity", "pid-fl", "sliding-mode", "adaptive"])
def test_every_law_loads_with_its_defaults(law):
    assert parse_scenario(with_controller(law=law), "law.toml").controller.law == law


def test_law_tables_set_their_law_and_are_kept_for_the_others():
    """A [controller.LAW] table is the law's settings; it may stand beside another law (so a
    grid over laws carries each one's settings)."""
    spec = parse_scenario(with_controller(**{
        "law": "fl", "pid-fl": {"integral_pole": 4.0},
        "sliding-mode": {"lambda": 8.0, "switching_gain": [10, 9, 8, 7, 6, 5],
                         "boundary_layer": 0.2},
        "adaptive": {"adaptation_gain": 3.0, "initial_mass_kg": 0.5, "damping": 2.0}}),
        "law.toml").controller
    np.testing.assert_array_equal(spec.pid.integral_pole, np.full(6, 4.0))
    np.testing.assert_array_equal(spec.sliding_mode.switching_gain, [10, 9, 8, 7, 6, 5])
    np.testing.assert_array_equal(spec.sliding_mode.lam, np.full(6, 8.0))
    assert spec.adaptive.adaptation_gain == 3.0 and spec.adaptive.initial_mass_kg == 0.5


@pytest.mark.parametrize("changes, field, words", [
    ({"law": "mpc"}, "controller.law", "one of fl, pd-gravity, pid-fl"),
    ({"integral_pole": 3.0}, "controller.integral_pole", "[controller.pid-fl] integral_pole"),
    ({"adaptation_gain": 3.0}, "controller.adaptation_gain", "[controller.adaptive]"),
    ({"adaptive": {"switching_gain": 3.0}}, "controller.adaptive.switching_gain",
     "a key of law sliding-mode, not adaptive"),
    ({"pid-fl": {"integral": 3.0}}, "controller.pid-fl.integral",
     "pid-fl takes integral_pole, ki"),
    ({"adaptive": {"adaptation_gain": -1.0}}, "controller.adaptive.adaptation_gain", "> 0"),
    ({"adaptive": {"initial_mass_kg": -0.1}}, "controller.adaptive.initial_mass_kg", ">= 0"),
    ({"sliding-mode": {"boundary_layer": 0.0}}, "controller.sliding-mode.boundary_layer",
     "> 0"),
    ({"sliding-mode": {"switching_gain": [1, 2, 3]}}, "controller.sliding-mode.switching_gain",
     "must have 6 numbers"),
    ({"law": "pid-fl", "pid-fl": {"ki": 1e9}}, "controller.pid-fl.ki", "Hurwitz"),
    ({"pid-fl": {"ki": 10.0, "integral_pole": 2.0}}, "controller.pid-fl.ki", "not both"),
    ({"law": "adaptive", "model_payload": "true"}, "controller.model_payload",
     "estimates the payload itself"),
])
def test_bad_law_settings_are_refused(changes, field, words):
    with pytest.raises(InputError) as caught:
        parse_scenario(with_controller(**changes), "law.toml")
    assert caught.value.field == field and words in caught.value.rule, str(caught.value)


def test_a_law_set_on_the_command_line_reaches_the_run():
    scenario = load_scenario("paper-ptp", {"controller.law": "pid-fl",
                                           "controller.pid-fl.integral_pole": 5.0})
    assert scenario.controller.law == "pid-fl"
    np.testing.assert_array_equal(scenario.controller.pid.integral_pole, np.full(6, 5.0))
    key, value = parse_override("controller.law=sliding-mode")  # a bare word: a string
    assert (key, value) == ("controller.law", "sliding-mode")


def test_the_payload_travels_with_its_shape():
    """Scenario.load is payload_kg of the [payload] shape as one value; at another mass it
    keeps the shape, and the closed loop's plant carries that body (mass, com, m x inertia
    per kg)."""
    from dlcc.simulation.runner import closed_loop_spec, prepare

    scenario = load_scenario("twolink-ptp", {"payload_kg": 0.5, "payload.com": [0.2, 0.0, 0.0],
                                             "payload.inertia_per_kg": [[0.01, 0, 0],
                                                                        [0, 0.01, 0],
                                                                        [0, 0, 0.01]]})
    load = scenario.load
    assert (load.mass, load.shape) == (0.5, scenario.payload)
    heavier = load.at(2.0)
    assert heavier.shape == load.shape and heavier.body().inertia[0, 0] == pytest.approx(0.02)
    carried = closed_loop_spec(prepare(scenario), 2.0).plant_model.description.payload
    assert carried == heavier.body()


def _scenario_copy(tmp_path, goal: str = "0.6, 0.9"):
    """twolink-ptp.toml copied into tmp_path, its goal q written as `goal`."""
    text = (resources.files("dlcc.scenarios") / "twolink-ptp.toml").read_text()
    path = tmp_path / "s.toml"
    path.write_text(text.replace("goal = { q = [0.6, 0.9] }", f"goal = {{ q = [{goal}] }}"))
    return path


def test_a_scenario_file_is_parsed_once_per_content_and_again_once_edited(tmp_path,
                                                                         monkeypatch):
    import os

    import dlcc.simulation.scenario as loader

    parses = []
    parse = loader.parse_scenario
    monkeypatch.setattr(loader, "parse_scenario", lambda *a: parses.append(1) or parse(*a))
    path = _scenario_copy(tmp_path)
    first = load_scenario(path)
    again = load_scenario(path)
    assert len(parses) == 1 and again == first  # the same bytes: not parsed again
    assert again is first  # immutable: its arrays read-only, its mappings frozen
    with pytest.raises(TypeError):
        again.robot_overrides["links[0].mass"] = 5.0
    assert load_scenario(path, {"payload_kg": 0.5}).payload_kg == 0.5  # overrides name a parse
    assert len(parses) == 2
    stat = path.stat()
    path.write_text(path.read_text().replace("0.6, 0.9", "0.7, 0.9"))  # same size
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))  # and the same time
    assert load_scenario(path).trajectory.goal.q.tolist() == [0.7, 0.9]


def test_a_remembered_scenario_sees_its_robot_file_and_joint_table_edited(tmp_path):
    robot = (resources.files("dlcc.robots") / "twolink.toml").read_text()
    (tmp_path / "arm.toml").write_text(robot)
    t = np.linspace(0.0, 2.0, 401)
    q = 0.1 * (1.0 - np.cos(np.pi * t / 2.0))  # to 0.2 rad, at rest at both ends
    rows = "\n".join(f"{a:.6f},{b:.9f},{-b:.9f}" for a, b in zip(t, q, strict=True))
    (tmp_path / "q.csv").write_text("t_s,q1_rad,q2_rad\n" + rows + "\n")
    path = tmp_path / "s.toml"
    path.write_text('name = "table"\nrobot = "arm.toml"\n[controller]\nnatural_frequency = '
                    '15.0\n[trajectory]\ntype = "table"\nfile = "q.csv"\n')
    assert load_scenario(path).trajectory.q[-1].tolist() == [0.2, -0.2]
    (tmp_path / "q.csv").write_text("t_s,q1_rad,q2_rad\n" + rows.replace(",-", ",+") + "\n")
    assert load_scenario(path).trajectory.q[-1].tolist() == [0.2, 0.2]
    (tmp_path / "arm.toml").write_text(robot.replace("[[links]]", "[[links]]\nnope = 1", 1))
    with pytest.raises(InputError, match="nope"):  # the robot file is read again: refused
        load_scenario(path)


def test_a_remembered_scenario_repeats_its_robot_warnings():
    for _ in range(2):
        with pytest.warns(UserWarning, match="triangle inequality"):
            load_scenario("puma560-hold")


def test_a_remembered_scenario_sees_a_robot_file_appear_beside_it(tmp_path, monkeypatch):
    """robot = "arm.toml" is the scenario's neighbour where one exists, else the working
    folder's: a neighbour written after the first load takes over, as a fresh parse has it."""
    robot = (resources.files("dlcc.robots") / "twolink.toml").read_text()
    (tmp_path / "arm.toml").write_text(robot)
    folder = tmp_path / "scenarios"
    folder.mkdir()
    text = (resources.files("dlcc.scenarios") / "twolink-ptp.toml").read_text()
    (folder / "s.toml").write_text(text.replace('robot = "twolink"', 'robot = "arm.toml"'))
    monkeypatch.chdir(tmp_path)
    assert load_scenario(folder / "s.toml").robot == "arm.toml"  # the working folder's
    (folder / "arm.toml").write_text(robot)
    assert load_scenario(folder / "s.toml").robot == str((folder / "arm.toml").resolve())
