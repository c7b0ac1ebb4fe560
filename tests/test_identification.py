"""Identification: the regressor, base parameters, the consistent fit, the exciting motion,
the identified robot file, the refusals, and recovery of a hidden arm in dlcc's own plant and
in MuJoCo (with friction), from logs with sensor noise."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np
import pytest

from dlcc.analysis import identification as ident
from dlcc.cli import main
from dlcc.dynamics.robot import load_robot
from dlcc.io.output import write_csv
from dlcc.schema.joint_log import TIME_COLUMN, joint_columns, torque_columns

TWOLINK = load_robot("twolink")
MOTION = ident.FourierMotion(  # a fixed exciting motion of twolink, at rest at t = 0
    period=4.0, q0=np.array([-0.8, 0.6]),
    a=np.array([[0.7, -0.4, -0.3], [0.9, -0.45, -0.45]]),
    b=np.array([[0.45, 0.3, -0.4], [-0.6, 0.6, -0.2]]))
HIDDEN = {"links[0].mass": 1.2, "links[1].mass": 0.85, "links[1].com": [-0.42, 0.0, 0.0],
          "links[0].armature": 0.04, "links[1].armature": 0.02}
VISCOUS, COULOMB = np.array([0.3, 0.15]), np.array([0.4, 0.25])
UR5 = "example-robot-data:ur5"
# a 10 s exciting motion of the UR5 (dlcc excitation's, coefficients rounded; at rest at t = 0)
UR5_MOTION = ident._motion(np.array([
    # q0 (rad), then a and b (rad/s) without their last harmonic (which puts it at rest)
    0, -0.104, -0.516, -0.165, -0.28, 0.108,
    -0.198, 0.059, 0.006, -0.132, 0.468, 0.448, -0.421, 0.187,
    1.03, 0.258, 0.3, -1.153, 0.05, -0.813, -0.281, -0.386,
    1.554, -0.125, -0.328, -0.8, -0.336, -0.524, -0.252, -0.435,
    0.211, -0.51, 0.034, 0.597, 0.008, -0.149, 0.45, 0.281,
    -0.253, -0.026, -0.115, -0.075, -0.492, 0.769, 0.39, -0.061,
    0.027, 0.366, -0.006, -0.447, -0.315, 0.489, 0.011, -0.638]), 6, 5, 10.0)
# the hidden UR5: heavier upper arm with its centre of mass moved, lighter forearm, heavier
# wrist 1, and rotor inertia on every joint (the URDF has none)
UR5_HIDDEN = {"links[1].mass": 9.2, "links[1].com": [0.01, 0.0, 0.30], "links[2].mass": 2.0,
              "links[2].com": [0.0, 0.01, 0.22], "links[3].mass": 1.4,
              "links[0].armature": 0.3, "links[1].armature": 0.3, "links[2].armature": 0.15,
              "links[3].armature": 0.05, "links[4].armature": 0.05, "links[5].armature": 0.05}
# a 10 s exciting motion of seed6r (dlcc excitation's, coefficients rounded)
SEED6R_MOTION = ident._motion(np.array([
    # q0 (rad), then a and b (rad/s) without their last harmonic
    0.023, 1.165, 0.878, -0.081, 0.261, 0.104,
    -0.431, 0.192, 0.072, 0.105, 0.521, -0.077, -0.179, -0.164,
    0.223, 0.001, -0.01, -0.171, -0.925, -0.848, -0.575, -1.404,
    -0.157, 0.085, 0.112, 0.209, -0.629, 0.23, 0.284, -0.287,
    -0.152, 0.073, -0.124, -0.19, 0.007, 0.228, -0.177, -0.12,
    0.217, -0.39, 0.044, 0.076, 0.435, 0.35, 1.327, 0.099,
    -1.063, -0.005, 0.789, -0.492, -1.207, 0.605, -0.053, 0.363]), 6, 5, 10.0)
# the hidden seed6r: link 2 15 % heavier with its centre of mass moved 2 cm, link 3 10 %
# lighter, link 4 20 % heavier, armature 20 % more + 0.01 kg m^2
SEED6R_HIDDEN = {"links[1].mass": 6.9, "links[2].mass": 3.6, "links[1].com": [-0.291, 0.02, 0.02],
                 "links[3].mass": 1.44, "links[0].armature": 1.21, "links[1].armature": 1.81,
                 "links[2].armature": 1.81, "links[3].armature": 0.226,
                 "links[4].armature": 0.226, "links[5].armature": 0.226}
SEED6R_VISCOUS = np.array([3.0, 3.0, 2.0, 0.5, 0.5, 0.5])
SEED6R_COULOMB = np.array([4.0, 4.0, 3.0, 1.0, 1.0, 1.0])
UR5_VISCOUS = np.array([2.0, 2.0, 1.5, 0.5, 0.5, 0.5])
UR5_COULOMB = np.array([3.0, 3.0, 2.0, 1.0, 1.0, 1.0])


def exciting_log(folder: Path, seed: int = 0, noise_rad: float = 1e-5, noise_nm: float = 0.02,
                 duration: float = 4.0) -> Path:
    """A measured-format CSV (t_s, q, tau) of twolink following MOTION, torques of the robot
    itself, with encoder noise on q and noise on tau: a cheap exciting log."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, 0.002)
    q, qd, qdd = MOTION.sample(t)
    tau = ident.predict_torques(TWOLINK, ident.prior_parameters(TWOLINK), q, qd, qdd)
    path = folder / "log.csv"
    write_csv(path, [TIME_COLUMN, *joint_columns(2), *torque_columns(2)],
              np.column_stack([t, q + rng.normal(scale=noise_rad, size=q.shape),
                               tau + rng.normal(scale=noise_nm, size=tau.shape)]))
    return path


def test_regressor_times_the_robots_parameters_is_its_inverse_dynamics():
    """W(q, qd, qdd) p = RNEA (armature included) for twolink and seed6r."""
    rng = np.random.default_rng(3)
    for robot in (TWOLINK, load_robot("seed6r")):
        q, qd, qdd = (rng.normal(size=(5, robot.dof)) for _ in range(3))
        predicted = ident.predict_torques(robot, ident.prior_parameters(robot), q, qd, qdd)
        rnea = np.array([robot.inverse_dynamics(*row) for row in zip(q, qd, qdd, strict=True)])
        np.testing.assert_allclose(predicted, rnea, atol=1e-9)


def test_base_parameters_of_the_planar_arm():
    """Planar two-link arm with drives: 11 base parameters of 26 (no torque from the masses'
    out-of-plane terms; Izz1 and armature 1 only in one combination), and the base regressor
    reproduces the full one."""
    base = ident.base_parameters(TWOLINK)
    assert len(base.independent) == 11
    names = base.describe(ident.parameter_names(2))
    assert sum("armature_1" in n for n in names) >= 1 and "armature_1" not in [
        ident.parameter_names(2)[i] for i in base.independent]
    rng = np.random.default_rng(1)
    w = ident.regressor(TWOLINK, *(rng.normal(size=(20, 2)) for _ in range(3)))
    p = rng.normal(size=26)
    np.testing.assert_allclose(w[:, base.independent] @ (base.matrix @ p), w @ p, atol=1e-9)


def test_log_cholesky_is_every_rigid_body_and_only_them():
    rng = np.random.default_rng(0)
    for _ in range(20):
        body = ident._body_of_theta(rng.normal(size=10))
        assert ident.is_physical(body)
        np.testing.assert_allclose(ident._body_of_theta(ident._log_cholesky(body)), body,
                                   rtol=1e-6, atol=1e-9)
    rod = ident.prior_parameters(TWOLINK)[:10].copy()
    rod[4] = rod[6] + rod[9] + 0.5  # Ixx > Iyy + Izz: no rigid body
    assert not ident.is_physical(rod)


def test_identify_recovers_a_synthetic_arm_within_its_standard_errors(tmp_path):
    """Hidden parameters, torques with 0.02 N m noise: every base parameter within 4 SE
    plus 1 % (the zero-phase filter's bias on a noiseless log)."""
    base = ident.base_parameters(TWOLINK)
    true = ident.prior_parameters(TWOLINK).copy()
    true[0], true[10], true[20:] = 1.1, 0.9, [0.05, 0.02, 0.3, 0.15, 0.4, 0.25]
    t = np.arange(0.0, 4.0, 0.002)
    q, qd, qdd = MOTION.sample(t)
    rng = np.random.default_rng(5)
    tau = ident.predict_torques(TWOLINK, true, q, qd, qdd) + rng.normal(scale=0.02,
                                                                       size=q.shape)
    result = ident.identify(TWOLINK, [ident.filtered_log("synthetic", t, q, tau, qd)])
    true_beta = base.matrix @ true
    error = np.abs(result.base_values - true_beta)
    assert np.all(error <= 4.0 * result.base_errors + 0.01 * np.abs(true_beta)), error
    assert all(ident.is_physical(result.values[10 * j:10 * j + 10]) for j in range(2))


def test_excitation_is_exciting_within_the_limits():
    """The optimised motion: at rest at both ends, inside the position and speed limits,
    torques within the margin, better conditioned than its start."""
    found = ident.design_excitation(TWOLINK, 3.0, harmonics=3, samples=30, max_iterations=25)
    np.testing.assert_allclose(found.qd[[0, -1]], 0.0, atol=1e-9)
    np.testing.assert_allclose(found.qdd[[0, -1]], 0.0, atol=1e-9)
    d = TWOLINK.description
    assert np.all(found.q >= d.q_min) and np.all(found.q <= d.q_max)
    assert np.all(np.abs(found.qd) <= d.qd_max)
    assert found.peak_torque_use <= ident.TORQUE_MARGIN + 0.05
    assert found.condition < 20.0


def test_identify_cli_writes_a_robot_every_command_takes(tmp_path):
    """identified.toml loads, predicts the identified torques, and a scenario runs on it."""
    log = exciting_log(tmp_path)
    out = tmp_path / "id"
    with contextlib.redirect_stdout(io.StringIO()) as printed:
        assert main(["identify", "twolink", str(log), "--out", str(out)]) == 0
    assert "condition number" in printed.getvalue()
    result = ident.IdentifyResult.load(out)
    robot = load_robot(out / "identified.toml")
    rng = np.random.default_rng(2)
    q, qd, qdd = (rng.normal(size=(4, 2)) for _ in range(3))
    values = result.values.copy()
    values[22:] = 0.0  # the robot file's dynamics are rigid-body and armature
    expected = ident.predict_torques(TWOLINK, values, q, qd, qdd)
    got = np.array([robot.inverse_dynamics(*row) for row in zip(q, qd, qdd, strict=True)])
    np.testing.assert_allclose(got, expected, atol=1e-8)
    text = (out / "identified.toml").read_text()
    assert "identified, SE" in text and "prior (not identifiable alone)" in text
    np.testing.assert_allclose(robot.description.motors.viscous_friction, result.values[22:24])
    assert ident.IdentifyResult.from_dict(result.as_dict()).as_dict() == result.as_dict()
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["simulate", "twolink-ptp", "--set", f'robot="{out}/identified.toml"',
                     "--no-plots", "--out", str(tmp_path / "run")]) == 0


@pytest.mark.parametrize("case", ["short", "nan", "still", "joints", "no-torque"])
def test_bad_logs_are_refused_with_one_line(case, tmp_path, capsys):
    t = np.arange(0.0, 4.0, 0.002)
    q, _, _ = MOTION.sample(t)
    tau = np.ones_like(q)
    header = [TIME_COLUMN, *joint_columns(2), *torque_columns(2)]
    if case == "short":
        t, q, tau = t[:50], q[:50], tau[:50]
    elif case == "still":
        q = np.tile(q[0], (len(t), 1))
    elif case == "joints":
        header = [TIME_COLUMN, *joint_columns(3), *torque_columns(2)]
        q = np.column_stack([q, q[:, 0]])
    elif case == "no-torque":
        header = [TIME_COLUMN, *joint_columns(2)]
        tau = np.zeros((len(t), 0))
    path = write_csv(tmp_path / "log.csv", header, np.column_stack([t, q, tau]))
    if case == "nan":
        lines = path.read_text().splitlines()
        lines[100] = ",".join(["0.198", "nan", "0", "1", "1"])
        path.write_text("\n".join(lines) + "\n")
    assert main(["identify", "twolink", str(path), "--out", str(tmp_path / "id")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0], err


def hidden_sets(hidden: dict = HIDDEN) -> list[str]:
    """--set arguments that make the robot the hidden true arm (twolink's: HIDDEN)."""
    return [arg for key, value in hidden.items() for arg in ("--set", f"robot.{key}={value}")]


def follow(folder: Path, plant: str, duration: float = 4.0, robot: str = "twolink",
           motion: ident.FourierMotion = MOTION, hidden: dict = HIDDEN,
           viscous: np.ndarray = VISCOUS, coulomb: np.ndarray = COULOMB) -> Path:
    """The hidden arm following a motion (a joint table) in a plant (MuJoCo's with the
    friction), its sensors noisy; the run's folder."""
    from dlcc.schema.joint_log import rate_columns

    dof = len(motion.q0)
    t = np.arange(0.0, duration + 1e-9, 0.005)
    q, qd, qdd = motion.sample(t)
    write_csv(folder / "motion.csv", [TIME_COLUMN, *joint_columns(dof), *rate_columns(dof)],
              np.column_stack([t, q, qd, qdd]))
    friction = (f"viscous_friction = {np.asarray(viscous).tolist()}\ncoulomb_friction = "
                f"{np.asarray(coulomb).tolist()}\n" if plant == "mujoco" else "")
    (folder / "follow.toml").write_text(f"""name = "follow"
description = "hidden arm follows the motion"
robot = "{robot}"
payload_kg = 0.0
step = 0.001
error_bound_m = 1.0
[controller]
natural_frequency = 15.0
damping_ratio = 1.0
[trajectory]
type = "table"
file = "motion.csv"
[plant]
type = "{plant}"
{friction}[sensors]
position_noise = 1e-5
seed = 3
""")
    run = folder / f"run-{plant}"
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["simulate", str(folder / "follow.toml"), *hidden_sets(hidden),
                     "--no-plots", "--out", str(run)]) == 0
    return run


def measured(run: Path, folder: Path, noise_rad: float = 1e-5, noise_nm: float = 0.0) -> Path:
    """The run's positions with encoder noise (the scenario's position_noise) and its applied
    torques (with noise_nm N m of torque-sensor noise), as a measured joint log (no speeds:
    identify differentiates)."""
    table = np.loadtxt(run / "timeseries.csv", delimiter=",", skiprows=1)
    header = (run / "timeseries.csv").read_text().splitlines()[0].split(",")
    col = {n: i for i, n in enumerate(header)}
    dof = sum(1 for n in header if n.startswith("tau_applied"))
    t = table[:, 0]
    q = table[:, [col[f"q{j + 1}_rad"] for j in range(dof)]]
    tau = table[:, [col[f"tau_applied{j + 1}_nm"] for j in range(dof)]]
    rng = np.random.default_rng(9)
    q = q + rng.normal(scale=noise_rad, size=q.shape)
    # the plant held row i's torque over [t_i, t_i+1]: the torque a sensor would read at t_i,
    # amid the two steps a central difference spans, is their mean (as for run folders)
    tau[1:] = 0.5 * (tau[1:] + tau[:-1])
    tau = tau + rng.normal(scale=noise_nm, size=tau.shape) if noise_nm else tau
    return write_csv(folder / "measured.csv", [TIME_COLUMN, *joint_columns(dof),
                                               *torque_columns(dof)], np.column_stack([t, q, tau]))


@pytest.mark.slow
def test_hidden_arm_in_dlcc_plant_is_recovered_and_predicts_another_motion(tmp_path):
    """dlcc's plant (no friction): the first moments gravity excites within 2 %, the inertias
    and armature within 5 %; the torques of twolink-ptp predicted within the noise."""
    run = follow(tmp_path, "dlcc")
    result = ident.identify(TWOLINK, [measured(run, tmp_path)])
    truth = load_robot("twolink", overrides=HIDDEN)
    base = ident.base_parameters(TWOLINK)
    true_beta = base.matrix @ ident.prior_parameters(truth)
    got_beta = base.matrix @ result.values
    names = result.base_names
    for k, name in enumerate(names):
        if name.startswith(("mcx_2", "m_2")) or name.startswith("mcx_1"):
            assert abs(got_beta[k] - true_beta[k]) <= 0.02 * abs(true_beta[k]), name
        if name.startswith(("Izz_2", "armature_2")):
            assert abs(got_beta[k] - true_beta[k]) <= 0.05 * abs(true_beta[k]), name
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["simulate", "twolink-ptp", *hidden_sets(), "--no-plots",
                     "--out", str(tmp_path / "other")]) == 0
    error, _ = base_errors_against_truth(result, "twolink", HIDDEN)
    assert np.all(np.abs(error) <= 3.0 * result.base_errors), error / result.base_errors
    other = ident.read_torque_log(tmp_path / "other", 2)
    predicted = ident.predict_torques(TWOLINK, result.values, other.q, other.qd, other.qdd)
    rms = np.sqrt(np.mean((predicted - other.tau) ** 2, axis=0))
    assert np.all(rms <= 2.0 * result.noise_rms + 0.01), (rms, result.noise_rms)


@pytest.mark.slow
def test_hidden_arm_in_mujoco_with_friction_is_recovered(tmp_path):
    """MuJoCo plant with viscous and Coulomb friction: friction within 5 % from a 4 s log,
    every base parameter within 3 of its (Newey-West) standard errors."""
    run = follow(tmp_path, "mujoco")
    result = ident.identify(TWOLINK, [measured(run, tmp_path)])
    viscous, coulomb = result.values[22:24], result.values[24:26]
    np.testing.assert_allclose(viscous, VISCOUS, rtol=0.05)
    np.testing.assert_allclose(coulomb, COULOMB, rtol=0.05)
    error, _ = base_errors_against_truth(result, "twolink", HIDDEN, VISCOUS, COULOMB)
    assert np.all(np.abs(error) <= 3.0 * result.base_errors), error / result.base_errors


def test_posterior_draws_are_rigid_bodies_and_spread_as_the_covariance(tmp_path):
    log = exciting_log(tmp_path)
    result = ident.identify(TWOLINK, [log])
    paths = ident.sample_robots(result, 3, tmp_path / "samples", seed=1)
    robots = [load_robot(p) for p in paths]
    assert len({r.description.links[1].mass for r in robots}) == 3
    study = ident.write_uncertainty_study(result, tmp_path, "twolink-ptp", samples=2)
    from dlcc.analysis.study_spec import load_study

    spec = load_study(study)
    assert spec.point_count == 2


def base_errors_against_truth(result: ident.IdentifyResult, robot_name: str, hidden: dict,
                              viscous=None, coulomb=None) -> tuple[np.ndarray, np.ndarray]:
    """The consistent solution's base parameters less the hidden arm's, and the hidden ones."""
    robot = load_robot(robot_name)
    truth = ident.prior_parameters(load_robot(robot_name, overrides=hidden))
    dof = robot.dof
    if viscous is not None:
        truth[11 * dof:12 * dof], truth[12 * dof:] = viscous, coulomb
    matrix = ident.base_parameters(robot).matrix
    return matrix @ result.values - matrix @ truth, matrix @ truth


@pytest.mark.slow
def test_hidden_ur5_in_dlcc_plant_is_recovered_and_its_file_runs(tmp_path):
    """A catalog arm: the UR5 hidden in dlcc's plant (no friction) follows 10 s of the
    exciting motion, logged with 1e-5 rad encoder and 0.05 N m torque noise; every base
    parameter is within 3 of its standard errors and within 2 % + 1e-3 kg m (first moments)
    or 5 % + 2e-3 kg m^2 (inertias, armature) of the hidden arm's; identified.toml (a URDF
    robot file) has the identified dynamics and runs in capacity and simulate."""
    run = follow(tmp_path, "dlcc", 10.0, UR5, UR5_MOTION, UR5_HIDDEN)
    log = measured(run, tmp_path, noise_nm=0.05)
    out = tmp_path / "id"
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["identify", UR5, str(log), "--out", str(out)]) == 0
    result = ident.IdentifyResult.load(out)
    error, truth = base_errors_against_truth(result, UR5, UR5_HIDDEN)
    assert np.all(np.abs(error) <= 3.0 * result.base_errors), error / result.base_errors
    for name, e, t in zip(result.base_names, error, truth, strict=True):
        share, floor = (0.02, 1e-3) if name.startswith(("m", "mc")) else (0.05, 2e-3)
        assert abs(e) <= share * abs(t) + floor, (name, e, t)
    robot = load_robot(out / "identified.toml")
    assert robot.description.urdf_path is not None and robot.name == "ur5-identified"
    rng = np.random.default_rng(2)
    q, qd, qdd = (rng.normal(size=(3, 6)) for _ in range(3))
    rigid = result.values.copy()
    rigid[66:] = 0.0  # the robot file's dynamics are rigid-body and armature
    got = np.array([robot.inverse_dynamics(*row) for row in zip(q, qd, qdd, strict=True)])
    np.testing.assert_allclose(got, ident.predict_torques(robot, rigid, q, qd, qdd), atol=1e-8)
    text = (out / "identified.toml").read_text()
    assert 'urdf = "example-robot-data:ur5"' in text and "identified, SE" in text
    for command in ("capacity", "simulate"):
        with contextlib.redirect_stdout(io.StringIO()):
            assert main([command, "ur5-pick", "--set", f'robot="{out}/identified.toml"',
                         "--no-plots", "--out", str(tmp_path / command)]) == 0


@pytest.mark.slow
def test_hidden_ur5_in_mujoco_with_friction_is_recovered(tmp_path):
    """The UR5 hidden in MuJoCo with viscous and Coulomb friction: friction within 2 %,
    armature within 2 %, the gravity moments within 0.1 %, every base parameter within 3 of
    its standard errors (the rows near zero speed, where MuJoCo's frictionloss is not the
    fit's tanh, are left out)."""
    run = follow(tmp_path, "mujoco", 10.0, UR5, UR5_MOTION, UR5_HIDDEN, UR5_VISCOUS,
                 UR5_COULOMB)
    result = ident.identify(UR5, [measured(run, tmp_path, noise_nm=0.05)])
    np.testing.assert_allclose(result.values[66:72], UR5_VISCOUS, rtol=0.02)
    np.testing.assert_allclose(result.values[72:78], UR5_COULOMB, rtol=0.02)
    error, truth = base_errors_against_truth(result, UR5, UR5_HIDDEN, UR5_VISCOUS,
                                             UR5_COULOMB)
    assert np.all(np.abs(error) <= 3.0 * result.base_errors), error / result.base_errors
    for name, e, t in zip(result.base_names, error, truth, strict=True):
        if name.startswith(("mcz_2", "mcz_3", "armature")):
            share = 0.001 if name.startswith("mcz") else 0.02
            assert abs(e) <= share * abs(t), (name, e, t)


def test_a_catalog_arm_gets_an_exciting_motion_it_can_follow(tmp_path):
    """design_excitation on the UR5 (few iterations): within its limits, at rest at both
    ends; the scenario written names the catalog arm and loads."""
    ur5 = load_robot(UR5)
    found = ident.design_excitation(ur5, 2.0, harmonics=2, samples=12, max_iterations=2)
    d = ur5.description
    assert np.all(found.q >= d.q_min) and np.all(found.q <= d.q_max)
    assert np.all(np.abs(found.qd) <= d.qd_max)
    np.testing.assert_allclose(found.qd[[0, -1]], 0.0, atol=1e-9)
    assert found.peak_torque_use <= ident.TORQUE_MARGIN + 0.05
    from dlcc.cli.commands.identify import _reference
    from dlcc.simulation.scenario import load_scenario

    ident.write_excitation(found, _reference(ur5), tmp_path)
    scenario = load_scenario(tmp_path / "excitation.toml")
    assert scenario.robot == UR5


@pytest.mark.slow
def test_hidden_seed6r_in_mujoco_is_recovered_within_its_standard_errors(tmp_path):
    """seed6r hidden in MuJoCo with friction, 10 s of its exciting motion with 1e-5 rad and
    0.05 N m of noise: friction within 5 %, every base parameter within 3.5 of its (Newey-West)
    standard errors (with the white-noise covariance the largest miss is over 4)."""
    run = follow(tmp_path, "mujoco", 10.0, "seed6r", SEED6R_MOTION, SEED6R_HIDDEN,
                 SEED6R_VISCOUS, SEED6R_COULOMB)
    result = ident.identify("seed6r", [measured(run, tmp_path, noise_nm=0.05)])
    np.testing.assert_allclose(result.values[66:72], SEED6R_VISCOUS, rtol=0.05)
    np.testing.assert_allclose(result.values[72:78], SEED6R_COULOMB, rtol=0.05)
    error, _ = base_errors_against_truth(result, "seed6r", SEED6R_HIDDEN, SEED6R_VISCOUS,
                                         SEED6R_COULOMB)
    assert np.all(np.abs(error) <= 3.5 * result.base_errors), error / result.base_errors
