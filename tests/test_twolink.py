"""The bundled planar two-link arm (Spong et al. Sec. 7.4): its dynamics against the closed-form
equations, and its scenario through simulate, capacity and the CLI (dlcc is not 6-joint only)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dlcc.cli import main
from dlcc.dynamics.robot import load_robot
from dlcc.errors import InputError
from dlcc.simulation.runner import prepare, run, simulate
from dlcc.simulation.scenario import load_scenario

# The textbook example: 1 m links of 1 kg, centres of mass at mid-link; Izz of a 0.02 m rod.
MASS, LENGTH, LC, IZZ, GRAVITY = 1.0, 1.0, 0.5, 1.0 * (3 * 0.02**2 + 1.0**2) / 12, 9.81

planar = st.lists(st.floats(-math.pi, math.pi), min_size=2, max_size=2).map(np.array)
rates = st.lists(st.floats(-3.0, 3.0), min_size=2, max_size=2).map(np.array)


@pytest.fixture(scope="module")
def twolink():
    return load_robot("twolink")


@settings(deadline=None, max_examples=50)
@given(q=planar, qd=rates, qdd=rates)
def test_bundled_two_link_inverse_dynamics_is_the_closed_form(twolink, two_link_closed_form, q,
                                                              qd, qdd):
    mass, coriolis, gravity = two_link_closed_form(q, qd, MASS, MASS, LENGTH, LC, LC, IZZ, IZZ,
                                                   GRAVITY)
    np.testing.assert_allclose(twolink.inverse_dynamics(q, qd, qdd),
                               mass @ qdd + coriolis @ qd + gravity, rtol=0, atol=1e-12)
    np.testing.assert_allclose(twolink.mass_matrix(q), mass, rtol=0, atol=1e-12)
    tip = [np.cos(q[0]) + np.cos(q[0] + q[1]), np.sin(q[0]) + np.sin(q[0] + q[1]), 0.0]
    np.testing.assert_allclose(twolink.tool_position(q), tip, rtol=0, atol=1e-14)


def test_two_link_scenario_simulates_and_its_dlcc_holds():
    scenario = load_scenario("twolink-ptp")
    assert scenario.controller.kp.shape == (2,)
    unloaded = simulate(scenario)
    assert unloaded.status == "ok" and unloaded.q.shape == (2501, 2)
    # Unloaded, the controller's model is exact: only the 1 ms hold remains (measured 0.083 mm).
    assert not unloaded.metrics.saturated and unloaded.metrics.max_error_m < 1e-3
    from dlcc.analysis.capacity_search import capacity

    found = capacity(scenario)
    assert found.status == "found" and found.dlcc_kg > 0
    prepared = prepare(scenario)
    binding = found.binding
    at = run(prepared, payload_kg=binding.capacity_kg)
    above = run(prepared, payload_kg=round(binding.capacity_kg + found.resolution_kg, 12))
    name = binding.constraint
    passes = {"error": lambda r: r.within_error_bound, "torque": lambda r: r.within_torque_bound}
    assert passes[name](at) and not passes[name](above)


@pytest.mark.slow
def test_two_link_cli_writes_two_joint_outputs(tmp_path):
    out = tmp_path / "run"
    assert main(["simulate", "twolink-ptp", "--set", "payload_kg=0.2", "--out", str(out)]) == 0
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert "q2_rad" in header and "q3_rad" not in header
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["max_joint_error_rad"]) == 2
    measured = tmp_path / "measured.csv"
    measured.write_text("t_s,q1_rad,q2_rad\n0,-1.2,0.4\n2.5,0.6,0.9\n")
    assert main(["compare", str(out), str(measured), "--out", str(tmp_path / "c")]) == 0


def test_per_joint_values_must_match_the_robots_joints():
    with pytest.raises(InputError) as caught:
        load_scenario("twolink-ptp", {"trajectory.goal.q": [0.1, 0.2, 0.3]})
    assert "trajectory.goal.q" in caught.value.field and "2" in caught.value.rule
