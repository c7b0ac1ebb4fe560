"""runner: references outside the joint limits are refused before simulating; plot()."""

from __future__ import annotations

import numpy as np
import pytest

from dlcc.errors import InputError
from dlcc.simulation.runner import prepare, simulate
from dlcc.simulation.scenario import load_scenario

SEED6R_Q_MAX_1 = 2.9670597283903604  # rad, seed6r.toml
SEED6R_QD_MAX_1 = 1.32  # rad/s


def test_goal_outside_position_limits_is_refused_naming_joint_time_and_value():
    goal = [9.2, 0.0, 0.0, 0.0, -1.0, 0.0]  # q1 = 9.2 rad, limit 2.967 rad
    scenario = load_scenario("paper-ptp", {"trajectory.goal": {"q": goal}})
    with pytest.raises(InputError) as caught:
        prepare(scenario)
    message = str(caught.value)
    assert "joint 1 position" in message and "position limits" in message
    value = float(message.split("joint 1 position ")[1].split(" rad")[0])
    time = float(message.split(" at t = ")[1].split(" s")[0])
    assert value > SEED6R_Q_MAX_1 and value == pytest.approx(SEED6R_Q_MAX_1, abs=1e-2)
    # The quintic crosses the limit where q1(t) = q_max; it must be inside (0, 4.5) s.
    reference = prepare("paper-ptp").reference
    assert 0.0 < time < 4.5 and reference.t[-1] == 4.5


def test_reference_faster_than_the_joint_speed_limit_is_refused():
    # paper-ptp squeezed into 0.2 s: joint 1 needs more than its 1.32 rad/s.
    scenario = load_scenario("paper-ptp", {"duration": 0.2, "trajectory.duration": 0.2})
    with pytest.raises(InputError) as caught:
        prepare(scenario)
    message = str(caught.value)
    assert "speed limits" in message and f"{SEED6R_QD_MAX_1:g}]" in message
    value = float(message.split(" speed ")[1].split(" rad/s")[0])
    assert abs(value) > SEED6R_QD_MAX_1


def test_cli_refuses_out_of_limit_goal_with_exit_2(tmp_path, capsys):
    from dlcc.cli import main

    status = main(["simulate", "paper-ptp", "--set",
                   "trajectory.goal={ q = [9.2, 0, 0, 0, -1, 0] }", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert status == 2 and "position limits" in err and "Traceback" not in err
    assert not (tmp_path / "summary.json").exists()


def test_bundled_scenarios_stay_inside_the_limits_and_report_no_excursion():
    result = simulate(load_scenario("paper-ptp", {"duration": 0.5, "trajectory.duration": 4.5}))
    m = result.metrics
    assert m.position_limit_excess_rad == [0.0] * 6 and not m.left_position_limits
    assert result.summary()["left_position_limits"] is False


def test_result_plot_returns_a_figure_of_the_run():
    from dlcc import plots

    result = simulate(load_scenario("paper-ptp", {"duration": 0.3, "trajectory.duration": 4.5}))
    figure = result.plot("tracking_error")
    try:
        line = figure.axes[0].get_lines()[0]
        np.testing.assert_allclose(line.get_ydata(), 1e3 * np.linalg.norm(
            result.tool_position_desired - result.tool_position, axis=1))
    finally:
        plots.close(figure)
    with pytest.raises(InputError, match="must be one of"):
        result.plot("nonsense")
