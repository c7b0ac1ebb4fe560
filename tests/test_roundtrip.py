"""Every result type writes itself to a folder and loads back into an equal object."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dlcc.analysis.capacity_search import CapacityResult, capacity
from dlcc.analysis.compare import Comparison, JointLog, compare_logs
from dlcc.analysis.experiment import ExperimentResult, run_experiment
from dlcc.analysis.tradeoff import TradeoffResult, tradeoff
from dlcc.simulation.constraints import paper_constraints
from dlcc.simulation.runner import SimulationResult, simulate
from dlcc.simulation.scenario import CapacitySpec, TradeoffSpec, load_scenario
from tests.test_constraints import FinalErrorBound


@pytest.fixture(scope="module")
def short_ptp():
    return dataclasses.replace(load_scenario("paper-ptp"), duration=1.0)


@pytest.mark.parametrize("payload", [0.0, 1.3])
def test_simulation_round_trips(short_ptp, tmp_path, payload):
    result = simulate(short_ptp.with_payload(payload))
    result.save(tmp_path / "run")
    back = SimulationResult.load(tmp_path / "run")
    assert back == result
    assert back != dataclasses.replace(result, payload_kg=payload + 0.1)
    np.testing.assert_array_equal(back.columns()["q3_rad"], result.q[:, 2])
    assert back.robot_model().dof == 6


@pytest.mark.parametrize("law", ["pid-fl", "adaptive"])
def test_a_run_with_law_state_round_trips(short_ptp, tmp_path, law):
    """The law's own state (integrals, the mass estimate) is in timeseries.csv and back."""
    scenario = dataclasses.replace(short_ptp, controller=dataclasses.replace(
        short_ptp.controller, law=law)).with_payload(0.8)
    result = simulate(scenario)
    assert result.law == law and result.law_state.shape == (len(result.t),
                                                            len(result.law_state_names))
    result.save(tmp_path / "run")
    back = SimulationResult.load(tmp_path / "run")
    assert back == result
    assert back.summary()["law"] == law
    assert back != dataclasses.replace(result, law_state=result.law_state + 1.0)


def test_diverged_two_link_run_round_trips(tmp_path, strong_seed6r):
    """A run that stopped early (fewer rows) and a two-joint arm both read back equal."""
    for result in (simulate(dataclasses.replace(short_ptp_strong(tmp_path, strong_seed6r))),
                   simulate("twolink-ptp")):
        folder = tmp_path / result.scenario
        result.save(folder)
        assert SimulationResult.load(folder) == result


def short_ptp_strong(tmp_path, strong_seed6r):
    scenario = load_scenario("paper-ptp")
    return dataclasses.replace(scenario, robot=str(strong_seed6r(tmp_path)), control_every=200)


def test_capacity_round_trips_with_any_constraints(tmp_path):
    coarse = dataclasses.replace(load_scenario("twolink-ptp"), capacity=CapacitySpec(
        start_kg=0.2, step_kg=0.4, ceiling_kg=3.0, resolution_kg=0.05))
    for name, constraints in (("paper", None), ("third", (
            *paper_constraints(coarse.error_bound_m), FinalErrorBound(0.002)))):
        found = capacity(coarse, constraints=constraints)
        found.save(tmp_path / name)
        assert CapacityResult.load(tmp_path / name) == found


def test_tradeoff_round_trips(tmp_path):
    grid = dataclasses.replace(
        load_scenario("paper-circle-torque", {"trajectory.turns": 0.5 / (2 * np.pi)}),
        capacity=CapacitySpec(start_kg=0.2, step_kg=0.4, ceiling_kg=2.0, resolution_kg=0.1),
        tradeoff=TradeoffSpec(natural_frequency=(5.0, 25.0), damping_ratio=(1.0,)))
    sweep = tradeoff(grid)
    assert any(p.saturated for p in sweep.points)  # wn 25 saturates at the start
    sweep.save(tmp_path / "sweep")
    back = TradeoffResult.load(tmp_path / "sweep")
    assert back == sweep and back.pareto_front == sweep.pareto_front


def test_comparison_round_trips(short_ptp, tmp_path):
    run = simulate(short_ptp)
    rng = np.random.default_rng(3)
    measured = JointLog(t=run.t[::10], q=run.q[::10] + rng.normal(scale=1e-3, size=(101, 6)))
    comparison = compare_logs(run.robot_model(), JointLog(t=run.t, q=run.q), measured,
                              run.goal_position)
    comparison.save(tmp_path / "compare")
    assert Comparison.load(tmp_path / "compare") == comparison


def test_experiment_runs_on_objects_and_round_trips(tmp_path):
    scenario = dataclasses.replace(load_scenario("paper-experiment"), duration=0.5)
    in_memory = run_experiment(scenario)
    assert in_memory.out is None and not any(tmp_path.iterdir())  # nothing written
    written = run_experiment(scenario, tmp_path / "exp")
    assert written.comparison.q_measured.shape == in_memory.comparison.q_measured.shape
    np.testing.assert_array_equal(written.measured.q, in_memory.measured.q)
    assert ExperimentResult.load(tmp_path / "exp") == written


def test_robot_overrides_travel_with_the_result(short_ptp, tmp_path):
    """A run on a changed robot file remembers the change: its robot model, and the run
    folder read back, have the overridden armature."""
    changed = load_scenario("paper-ptp", {"until_s": 1.0, "robot.links[4].armature": 0.05})
    result = simulate(changed)
    assert result.robot_overrides == {"links[4].armature": 0.05}
    assert result.robot_model().model.armature[4] == 0.05
    result.save(tmp_path / "run")
    back = SimulationResult.load(tmp_path / "run")
    assert back == result and back.robot_model().model.armature[4] == 0.05
