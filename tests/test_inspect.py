"""dlcc inspect: a robot's masses, reach and static (holding) capacity, against the planar
two-link arm's closed form (robots/twolink.toml: 1 m, 1 kg links, centres of mass at
mid-link, gravity 9.81 m/s^2 along -y, Us = (60, 20) N m)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dlcc.cli import main
from dlcc.dynamics.inspection import holding_capacity, link_masses, reach_m
from dlcc.dynamics.robot import load_robot

G = 9.81
US = np.array([60.0, 20.0])
DATA = Path(__file__).parent / "data"


def twolink_gravity(q1: float, q2: float, m: float) -> np.ndarray:
    """Holding torques (N m) of the two-link arm with a point load m (kg) at its tip."""
    c1, c12 = math.cos(q1), math.cos(q1 + q2)
    return G * np.array([(0.5 + 1.0 + m) * c1 + (0.5 + m) * c12, (0.5 + m) * c12])


def closed_form_capacity(q1: float, q2: float) -> float | None:
    """The largest m with |G_i(q, m)| <= Us_i, G affine in m (None: not even unloaded)."""
    a, b = twolink_gravity(q1, q2, 0.0), twolink_gravity(q1, q2, 1.0) - twolink_gravity(
        q1, q2, 0.0)
    if np.any(np.abs(a) > US):
        return None
    return min(((US[i] * np.sign(b[i]) - a[i]) / b[i] for i in range(2) if b[i] != 0.0),
               default=math.inf)


@pytest.fixture(scope="module")
def twolink():
    return load_robot("twolink")


def test_stretched_out_the_elbow_binds_at_the_closed_form(twolink):
    held = holding_capacity(twolink, np.zeros(2))
    # joint 1: (60 - 2 g) / (2 g) = 2.058 kg; joint 2: (20 - g / 2) / g = 1.539 kg
    assert held.joint == 2
    assert held.payload_kg == pytest.approx((20.0 - G / 2) / G, rel=1e-12)
    np.testing.assert_allclose(held.gravity_nm, [2 * G, G / 2], rtol=1e-12)
    np.testing.assert_allclose(held.per_kg_nm, [2 * G, G], rtol=1e-12)


def test_pointing_up_holds_any_load_and_a_vertical_forearm_leaves_the_shoulder(twolink):
    up = holding_capacity(twolink, np.array([math.pi / 2, 0.0]))
    assert up.payload_kg > 1e15  # cos(pi / 2) = 6e-17: the load's torque arm is nil
    elbow_up = holding_capacity(twolink, np.array([0.0, math.pi / 2]))
    assert elbow_up.joint == 1
    assert elbow_up.payload_kg == pytest.approx(60.0 / G - 1.5, rel=1e-9)


@settings(max_examples=60, deadline=None)
@given(q1=st.floats(-math.pi, math.pi), q2=st.floats(-math.pi, math.pi))
def test_holding_capacity_is_the_closed_form_at_every_pose(q1, q2):
    robot = load_robot("twolink")
    held = holding_capacity(robot, np.array([q1, q2]))
    np.testing.assert_allclose(held.gravity_nm, twolink_gravity(q1, q2, 0.0), atol=1e-9)
    expected = closed_form_capacity(q1, q2)
    if expected is None:
        assert held.payload_kg is None
    elif math.isinf(expected) or expected > 1e9:  # a load along the gravity line
        assert held.payload_kg > 1e8
    else:
        assert held.payload_kg == pytest.approx(expected, rel=1e-7, abs=1e-9)
        loaded = robot.with_payload(held.payload_kg).gravity(np.array([q1, q2]))
        assert np.max(np.abs(loaded) - US) == pytest.approx(0.0, abs=1e-7)  # on the bound


def test_masses_and_reach(twolink):
    np.testing.assert_allclose(link_masses(twolink), [1.0, 1.0])
    assert reach_m(twolink) == pytest.approx(2.0)
    # tests/data/twolink.urdf: links of 3 and 2 kg, 0.5 and 0.4 m, the tool at the tip
    urdf = load_robot(DATA / "twolink.urdf")
    np.testing.assert_allclose(link_masses(urdf), [3.0, 2.0])
    assert reach_m(urdf) == pytest.approx(0.9)


def test_cli_inspect_prints_the_table_and_the_capacity(capsys):
    assert main(["inspect", "twolink"]) == 0
    out = capsys.readouterr().out
    assert "total mass 2 kg" in out and "reach <= 2 m" in out
    assert f"static (holding) capacity {(20.0 - G / 2) / G:.4g} kg" in out
    assert "joint 2 binds" in out
    rows = [line.split() for line in out.splitlines() if line.strip()[:1].isdigit()]
    assert [row[0] for row in rows] == ["1", "2"]  # joints counted from 1
    assert rows[1][-3:] == ["20", "3", "0"]  # Us, ws and armature of joint 2
    assert all(len(line) <= 100 for line in out.splitlines())
    assert main(["inspect", "twolink", "--pose=0,1.5707963267948966"]) == 0
    assert f"capacity {60.0 / G - 1.5:.4g} kg" in capsys.readouterr().out


@pytest.mark.parametrize(("argv", "words"), [
    (["inspect", "twolink", "--pose", "0"], ["--pose", "needs 2"]),
    (["inspect", "twolink", "--pose", "0,abc"], ["joint 2", "decimal"]),
    (["inspect", "no-such-robot"], ["no-such-robot"]),
])
def test_cli_inspect_bad_input_exits_2(argv, words, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("dlcc: error: ") and "Traceback" not in err
    for word in words:
        assert word in err


def test_the_holding_capacity_keeps_the_loads_shape(twolink):
    """A load whose centre of mass sits 0.5 m beyond the tip (along the tool's x, the last
    link) has the lever 1.5 m on the elbow: (20 - g / 2) / (1.5 g) kg, not the point load's."""
    from dlcc.model.payload import PayloadShape

    shape = PayloadShape(com=np.array([0.5, 0.0, 0.0]))
    held = holding_capacity(twolink, np.zeros(2), shape)
    assert held.joint == 2
    assert held.payload_kg == pytest.approx((20.0 - G / 2) / (1.5 * G), rel=1e-12)
    assert (held.feasible_from_kg, held.feasible_to_kg) == (0.0, held.payload_kg)


def test_the_optimal_bound_at_rest_is_the_inspection_holding_capacity():
    """dlcc.analysis.optimal's holding bound is this function with the scenario's shape."""
    from dlcc.analysis.optimal import holding_capacity as optimal_holding
    from dlcc.simulation.runner import prepare
    from dlcc.simulation.scenario import load_scenario

    scenario = load_scenario("twolink-ptp", {"payload.com": [0.3, 0.1, 0.0]})
    prepared = prepare(scenario)
    for pose in (np.array([0.6, 0.9]), np.array([-1.2, 0.4])):
        bound = optimal_holding(prepared, pose)
        held = holding_capacity(prepared.robot, pose, scenario.payload)
        assert (bound.payload_kg, bound.joint, bound.time_s) == (held.payload_kg, held.joint, 0.0)
        assert (bound.feasible_from_kg, bound.feasible_to_kg) == (held.feasible_from_kg,
                                                                   held.feasible_to_kg)


def test_inspect_of_an_arm_whose_zero_pose_is_outside_its_limits_says_so(capsys):
    """The Kinova's zero pose is outside the limits of joints 2, 3 and 5: `dlcc inspect`
    says so and shows the nearest pose inside them, whose holding capacity is finite (at
    zero it printed 2.682e+13 kg without a word)."""
    from dlcc.cli.commands.robot import default_pose

    robot = load_robot("example-robot-data:kinova")
    pose, note = default_pose(robot)
    d = robot.description
    assert np.all((d.q_min <= pose) & (pose <= d.q_max)) and "joints 2, 3, 5" in note
    assert main(["inspect", "example-robot-data:kinova"]) == 0
    out = capsys.readouterr().out
    assert "zero pose is outside the limits of joints 2, 3, 5" in out
    held = holding_capacity(robot, pose)
    assert held.payload_kg is not None and held.payload_kg < 100.0
    assert f"static (holding) capacity {held.payload_kg:.4g} kg" in out
    assert "warning" not in out  # the pose shown is inside the limits
    assert main(["inspect", "twolink"]) == 0  # zero inside: no note
    assert "note:" not in capsys.readouterr().out


def test_inspect_flags_a_pose_given_outside_the_limits_in_python():
    from dlcc.cli import inspect_lines

    robot = load_robot("example-robot-data:kinova")
    lines = inspect_lines(robot, np.zeros(6))
    assert any("outside the limits of joints 2, 3, 5" in line for line in lines)


def test_inspect_takes_set_and_shows_armature_and_the_tool(capsys):
    """--set overrides robot paths; the table has an armature column; the tool is shown
    (its body, or that it has none)."""
    assert main(["inspect", "twolink", "--set", "links[1].armature=0.25", "--set",
                 "tool.mass=0.7"]) == 0
    out = capsys.readouterr().out
    header = next(line for line in out.splitlines() if "armature kg m^2" in line)
    row = out.splitlines()[out.splitlines().index(header) + 2]  # joint 2
    assert row.split()[0] == "2" and row.split()[-1] == "0.25"
    assert "tool body 0.7 kg" in out
    assert main(["inspect", "twolink"]) == 0
    assert "tool body: none" in capsys.readouterr().out
    assert main(["inspect", "twolink", "--set", "link[1].armature=0.25"]) == 2
    assert "unknown key 'link'" in capsys.readouterr().err


def test_inspect_says_what_each_drive_field_does(capsys):
    """A motors file with friction, a continuous rating and gears: inspect says each value's
    role (friction is in the plant, the rating is a bound), never that it is unused."""
    motors = Path(__file__).parents[1] / "src/dlcc/scenarios/drives/ur5.motors.toml"
    assert main(["inspect", "example-robot-data:ur5", "--set", f"motors={motors}"]) == 0
    out = capsys.readouterr().out
    lines = {line.split(":")[0].strip(): line for line in out.splitlines() if ":" in line}
    assert "in both plants" in lines["coulomb_friction N m"]
    assert "in both plants" in lines["viscous_friction N m s/rad"]
    assert "a DLCC bound" in lines["continuous_torque N m"]
    assert "<dcmotor> gear" in lines["gear_ratio"]
    assert "not yet" not in out
