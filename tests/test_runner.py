"""runner: references outside the joint limits are refused before simulating; plot()."""

from __future__ import annotations

import os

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
    scenario = load_scenario("paper-ptp", {"trajectory.duration": 0.2})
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
    result = simulate(load_scenario("paper-ptp", {"until_s": 0.5}))
    m = result.metrics
    assert m.position_limit_excess_rad == [0.0] * 6 and not m.left_position_limits
    assert result.summary()["left_position_limits"] is False


def test_result_plot_returns_a_figure_of_the_run():
    from dlcc import plots

    result = simulate(load_scenario("paper-ptp", {"until_s": 0.3}))
    figure = result.plot("tracking_error")
    try:
        line = figure.axes[0].get_lines()[0]
        np.testing.assert_allclose(line.get_ydata(), 1e3 * np.linalg.norm(
            result.tool_position_desired - result.tool_position, axis=1))
    finally:
        plots.close(figure)
    with pytest.raises(InputError, match="must be one of"):
        result.plot("nonsense")


# ---------------------------------------------------------------- payload shape, controller models

SPHERE_PER_KG = 0.4 * 0.04**2 * np.eye(3)  # solid sphere of radius 4 cm, m^2
OFFSET = [0.05, -0.03, 0.1]  # m, tool frame
SHAPED = {"payload.com": OFFSET, "payload.inertia_per_kg": SPHERE_PER_KG.tolist()}


@pytest.mark.parametrize("model", ["none", "true", "mass", "nominal"])
def test_the_controller_model_holds_the_load_it_knows(model):
    """Held still and at rest at t = 0 the FL command is the model's gravity torque G^(q): the
    bare arm (none), the load with its shape (true), a point load of the true mass at the tool
    point (mass), or of nominal_payload_kg (nominal)."""
    scenario = load_scenario("seed6r-hold", {
        "payload_kg": 2.0, "controller.model_payload": model,
        "controller.nominal_payload_kg": 0.7, "trajectory.duration": 0.01,
        **SHAPED})
    result = simulate(scenario)
    prepared = prepare(scenario)
    bare, pose = prepared.robot, prepared.reference.q[0]
    gravity = {"none": bare.gravity(pose),
               "true": bare.with_payload(2.0, OFFSET, 2.0 * SPHERE_PER_KG).gravity(pose),
               "mass": bare.with_payload(2.0).gravity(pose),
               "nominal": bare.with_payload(0.7).gravity(pose)}
    np.testing.assert_array_equal(result.q[0], pose)  # the arm starts at the pose, at rest
    np.testing.assert_array_equal(result.qd[0], np.zeros(6))
    np.testing.assert_allclose(result.tau_command[0], gravity[model], rtol=0, atol=1e-10)
    assert all(np.max(np.abs(gravity[model] - other)) > 0.1  # N m: the four differ
               for name, other in gravity.items() if name != model)


def test_knowing_more_of_the_load_tracks_better():
    """paper-ptp with 1 kg 12 cm off the tool point: knowing mass, com and inertia the FL law
    cancels the dynamics (what remains is the sampled loop's own error, the command held over
    each 1 ms: measured 4.3 um, 3.9 um with a point load); knowing the mass only leaves the
    offset's torques unmodelled (5.0 mm); knowing nothing leaves the whole load (22 mm)."""
    errors = {}
    for model in ("true", "mass", "none"):
        result = simulate(load_scenario("paper-ptp", {
            "payload_kg": 1.0, "controller.model_payload": model, **SHAPED}))
        assert result.status == "ok" and not result.metrics.saturated
        errors[model] = result.metrics.max_error_m
    assert errors["true"] < 1e-5 and 100 * errors["true"] < errors["mass"] < 0.5 * errors["none"]


def test_without_a_payload_table_mass_and_true_are_the_same_point_load():
    runs = [simulate(load_scenario("paper-ptp", {"payload_kg": 1.0, "until_s": 1.0,
                                                 "controller.model_payload": model}))
            for model in ("true", "mass")]
    assert runs[0] == runs[1]


@pytest.mark.parametrize("engine", ["compiled", "python"])
@pytest.mark.parametrize("name", ["paper-ptp", "twolink-ptp", "seed6r-hold"])
def test_prepared_tool_path_is_the_per_sample_forward_kinematics_bit_for_bit(name, engine):
    """On Pinocchio's library dynamics the reference's tool path is Pinocchio's FK."""
    prepared = prepare(load_scenario(name, {"engine": engine}))
    robot = prepared.robot
    per_sample = np.array([robot.tool_position(q) for q in prepared.reference.q])
    np.testing.assert_array_equal(prepared.tool_desired, per_sample)


@pytest.mark.parametrize("engine", ["generated", "auto"])
@pytest.mark.parametrize("name", ["paper-ptp", "twolink-ptp", "puma560-ptp"])
def test_the_generated_engines_tool_path_is_pinocchios_to_round_off(name, engine):
    """On the generated engine prepare takes the tool path from the generated library's own
    tool_position (in C): Pinocchio's forward kinematics to 1e-12 m (the twin)."""
    from dlcc.dynamics import generated

    prepared = prepare(load_scenario(name, {"engine": engine}))
    robot = prepared.robot
    pinocchio_path = robot.tool_positions(prepared.reference.q)
    np.testing.assert_allclose(prepared.tool_desired, pinocchio_path, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(prepared.tool_desired,
                                  generated.tool_positions(robot, prepared.reference.q))
    assert prepared.tool_desired.shape == (len(prepared.reference.t), 3)


def _robot_copy(tmp_path, mass: str):
    """twolink.toml copied into tmp_path with its first link's mass written as `mass`."""
    from importlib import resources

    text = (resources.files("dlcc.robots") / "twolink.toml").read_text()
    assert text.count("\nmass = 1.0\n") == 2
    path = tmp_path / "arm.toml"
    path.write_text(text.replace("\nmass = 1.0\n", f"\nmass = {mass}\n", 1))
    return path


def test_a_robot_file_is_parsed_once_per_content_and_again_once_edited(tmp_path):
    from dlcc.model.description import load_description

    path = _robot_copy(tmp_path, "1.5")
    first = load_description(path)
    assert load_description(path) is first  # the same bytes: not parsed again
    assert load_description(str(path)) == first
    assert first.links[0].mass == 1.5
    stat = path.stat()
    path.write_text(path.read_text().replace("mass = 1.5", "mass = 2.5", 1))  # same size
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))  # and the same time
    assert path.stat().st_size == stat.st_size
    edited = load_description(path)
    assert edited.links[0].mass == 2.5
    # overrides are part of what names a parse
    assert load_description(path, {"links[0].mass": 3.0}).links[0].mass == 3.0
    assert load_description(path).links[0].mass == 2.5


def test_prepare_sees_an_edited_robot_file(tmp_path):
    path = _robot_copy(tmp_path, "1.5")
    scenario = load_scenario("twolink-ptp", {"robot": str(path)})
    first = prepare(scenario)
    assert first.robot.description.links[0].mass == 1.5
    assert prepare(scenario) is first  # remembered while scenario and robot file are the same
    assert prepare(scenario, check_limits=False) is not first
    path.write_text(path.read_text().replace("mass = 1.5", "mass = 0.75", 1))
    assert prepare(scenario).robot.description.links[0].mass == 0.75


def test_a_cached_robot_repeats_its_warnings():
    from dlcc.model.description import load_description

    for _ in range(2):
        with pytest.warns(UserWarning, match="triangle inequality"):
            load_description("puma560")


def test_simulate_records_the_provenance_the_scenario_alone_gives():
    """simulate takes the robot's assumptions and motor sources from the description it
    prepared on: the same record as Provenance.of(scenario), here with assumed motors."""
    from dlcc.provenance import Provenance

    scenario = load_scenario("ur5-pick", {"until_s": 0.05})
    result = simulate(scenario)
    expected = Provenance.of(scenario)
    assert result.provenance.robot_assumptions and result.provenance.robot_motors
    assert result.provenance.as_dict() == expected.as_dict()
    assert result.provenance.scenario_text == expected.scenario_text


def test_a_payload_robot_is_remembered_per_robot_payload_and_thread():
    import threading

    from dlcc.model.payload import PayloadShape, ShapedPayload
    from dlcc.simulation.spec import payload_robot

    robot = prepare("twolink-ptp").robot
    shape = PayloadShape()
    first = payload_robot(robot, ShapedPayload(0.5, shape))
    assert payload_robot(robot, shape, 0.5) is first  # the same arm, the same load
    assert first.description.payload.mass == 0.5 and robot.description.payload.mass == 0.0
    assert payload_robot(robot, shape, 0.75).description.payload.mass == 0.75
    other = []  # another thread gets its own (a Robot's workspace serves one caller)
    thread = threading.Thread(target=lambda: other.append(payload_robot(robot, shape, 0.5)))
    thread.start()
    thread.join()
    assert other[0] is not first
    np.testing.assert_array_equal(other[0].mass_matrix(np.zeros(2)),
                                  first.mass_matrix(np.zeros(2)))
