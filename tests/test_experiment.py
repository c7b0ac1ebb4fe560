"""MuJoCo as the plant in closed loop, and the simulation-against-experiment workflow."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from dlcc.cli import main
from dlcc.simulation.runner import simulate
from dlcc.simulation.scenario import PlantSpec, load_scenario

P_F = np.array([0.5253, -0.3212, 0.3092])


@pytest.mark.parametrize("payload", [0.0, 0.8])
def test_closed_loop_on_mujoco_matches_dlcc_plant_without_unmodelled_effects(payload):
    """paper-ptp with an unknown payload: MuJoCo (RK4, same step) and dlcc's own plant give the
    same trajectory. Measured: 1e-16 rad; asserted 1e-9 rad (no saturation occurs, so the
    once-per-step clipping of the MuJoCo plant and the per-stage clipping agree)."""
    scenario = load_scenario("paper-ptp").with_payload(payload)
    ours = simulate(scenario)
    theirs = simulate(replace(scenario, plant=PlantSpec(kind="mujoco")))
    assert not ours.metrics.saturated
    np.testing.assert_allclose(theirs.q, ours.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(theirs.tool_position, ours.tool_position, rtol=0, atol=1e-9)


@pytest.fixture(scope="module")
def experiment_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("experiment")
    assert main(["experiment", "paper-experiment", "--out", str(out)]) == 0
    return out


@pytest.mark.slow
def test_experiment_reaches_the_target_but_differs_from_the_simulation(experiment_out):
    """The paper's Sec. 4 observation: with friction, armature, noise and one sample of delay
    the FL controller still brings the arm to P_f, and simulation and experiment differ."""
    experiment = json.loads((experiment_out / "experiment" / "summary.json").read_text())
    simulation = json.loads((experiment_out / "simulation" / "summary.json").read_text())
    compare = json.loads((experiment_out / "compare" / "compare.json").read_text())
    assert experiment["status"] == "ok"
    assert experiment["duration_s"] == pytest.approx(4.34)
    measured_final = compare["final_distance_to_target_m"]["measured"]
    simulated_final = compare["final_distance_to_target_m"]["simulated"]
    assert measured_final < 5e-3  # reaches P_f within 5 mm despite friction and delay
    assert simulated_final < 1e-3  # the ideal run is at the goal (the quintic ends at 4.5 s)
    assert measured_final > simulated_final  # friction leaves a steady error FL cannot see
    assert compare["cartesian_difference_m"]["max"] > 1e-4  # they do differ
    assert np.allclose(experiment["goal_position_m"], P_F, atol=1e-3)
    assert simulation["robot"] == "seed6r"


def test_measured_log_is_encoder_quantised(experiment_out):
    data = np.loadtxt(experiment_out / "measured.csv", delimiter=",", skiprows=1)
    header = (experiment_out / "measured.csv").read_text().splitlines()[0].split(",")
    assert header == ["t_s"] + [f"q{j}_rad" for j in range(1, 7)]
    counts = data[:, 1:] / 1e-4
    # quantised to 1e-4 rad counts plus 2e-5 rad noise: residuals are not all zero but small
    residual = counts - np.round(counts)
    assert 0 < np.abs(residual).max() < 0.5
    assert len(data) == 4341


def test_closed_loop_on_mujoco_carries_the_shaped_payload_too():
    """seed6r held at P_f with 3 kg 10 cm off the tool point, the controller knowing the mass
    only: the offset pulls the arm away and the FL law pulls it back, the same on both plants
    (asserted as the point-load comparison above), unlike the run of a point load."""
    shape = {"payload.com": [0.06, 0.0, 0.08],
             "payload.inertia_per_kg": (0.4 * 0.05**2 * np.eye(3)).tolist()}
    runs = {}
    for name, extra in (("shaped", shape), ("point", {})):
        scenario = load_scenario("seed6r-hold", {"payload_kg": 3.0,
                                                 "controller.model_payload": "mass", **extra})
        mujoco = replace(scenario, plant=PlantSpec(kind="mujoco"))
        runs[name] = (simulate(scenario), simulate(mujoco))
    ours, theirs = runs["shaped"]
    assert not ours.metrics.saturated and ours.metrics.max_error_m > 1e-4
    np.testing.assert_allclose(theirs.q, ours.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(theirs.tool_position, ours.tool_position, rtol=0, atol=1e-9)
    assert runs["point"][0].metrics.max_error_m < 1e-6  # the point load is known exactly
    assert np.max(np.abs(runs["point"][1].q - theirs.q)) > 1e-5
