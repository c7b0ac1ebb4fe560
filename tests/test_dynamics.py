"""Physics of the rigid-body model: structure of M, C, G, energy, inverse/forward dynamics,
closed-form two-link arm, published PUMA 560 gravity torques, Jacobians (issue #2)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dlcc.dynamics.robot import Robot
from dlcc.errors import InputError
from dlcc.model.description import parse_description

angles = st.lists(st.floats(-math.pi, math.pi), min_size=6, max_size=6).map(np.array)
speeds = st.lists(st.floats(-2.0, 2.0), min_size=6, max_size=6).map(np.array)
accels = st.lists(st.floats(-10.0, 10.0), min_size=6, max_size=6).map(np.array)
SETTINGS = settings(deadline=None, max_examples=30)


def _vee(skew: np.ndarray) -> np.ndarray:
    return np.array([skew[2, 1], skew[0, 2], skew[1, 0]])


# -- structure of M, C, G -----------------------------------------------------------------------
@SETTINGS
@given(q=angles)
def test_mass_matrix_symmetric_positive_definite(robot, q):
    mass = robot.mass_matrix(q)
    scale = np.max(np.abs(mass))
    np.testing.assert_allclose(mass, mass.T, rtol=0, atol=1e-14 * scale)
    assert np.min(np.linalg.eigvalsh(mass)) > 1e-6 * scale


@SETTINGS
@given(q=angles, qd=speeds)
def test_kinetic_energy_is_half_qd_m_qd(robot, q, qd):
    expected = 0.5 * qd @ robot.mass_matrix(q) @ qd
    assert robot.kinetic_energy(q, qd) == pytest.approx(expected, rel=1e-12, abs=1e-14)


@SETTINGS
@given(q=angles, qd=speeds)
def test_mdot_minus_2c_is_skew_symmetric(robot, q, qd):
    """Mdot - 2C skew, Mdot by central differences along q(t) = q + t qd (h = 1e-5: truncation
    ~h^2 |M'''| ~ 1e-10, rounding ~eps |M| / h ~ 1e-11)."""
    h = 1e-5
    mdot = (robot.mass_matrix(q + h * qd) - robot.mass_matrix(q - h * qd)) / (2 * h)
    skew = mdot - 2.0 * robot.coriolis_matrix(q, qd)
    scale = 1.0 + np.max(np.abs(mdot))
    np.testing.assert_allclose(skew + skew.T, 0.0, rtol=0, atol=1e-8 * scale)


@SETTINGS
@given(q=angles, qd=speeds)
def test_coriolis_vector_is_matrix_times_qd(robot, q, qd):
    vector = robot.coriolis(q, qd)
    scale = 1e-12 * (1.0 + np.max(np.abs(vector)))
    np.testing.assert_allclose(vector, robot.coriolis_matrix(q, qd) @ qd, rtol=0, atol=scale)
    # C(q, qd) qd is quadratic in qd and zero at rest
    np.testing.assert_allclose(robot.coriolis(q, 3.0 * qd), 9.0 * vector, rtol=0, atol=9 * scale)
    np.testing.assert_allclose(robot.coriolis(q, np.zeros(6)), 0.0, rtol=0, atol=1e-12)


@SETTINGS
@given(q=angles, qd=speeds)
def test_bias_is_coriolis_plus_gravity(robot, q, qd):
    np.testing.assert_allclose(robot.bias(q, qd), robot.coriolis(q, qd) + robot.gravity(q),
                               rtol=1e-12, atol=1e-11)


@SETTINGS
@given(q=angles)
def test_gravity_is_gradient_of_potential_energy(robot, q):
    """G = +dV/dq, by central differences (h = 1e-5; |V| ~ 100 J, so rounding ~1e-9 N m)."""
    h = 1e-5
    grad = np.array([
        (robot.potential_energy(q + h * e) - robot.potential_energy(q - h * e)) / (2 * h)
        for e in np.eye(6)
    ])
    np.testing.assert_allclose(robot.gravity(q), grad, rtol=0, atol=1e-6)


# -- energy conservation ----------------------------------------------------------------------
def _rk4_energy(robot: Robot, q: np.ndarray, qd: np.ndarray, dt: float, steps: int):
    """Integrate torque-free motion with RK4; return kinetic and potential energy per step."""
    tau = np.zeros(robot.dof)

    def f(x):
        return np.concatenate([x[6:], robot.forward_dynamics(x[:6], x[6:], tau)])

    x = np.concatenate([q, qd])
    kinetic, potential = [], []
    for _ in range(steps + 1):
        kinetic.append(robot.kinetic_energy(x[:6], x[6:]))
        potential.append(robot.potential_energy(x[:6]))
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.array(kinetic), np.array(potential)


ENERGY_SEEDS = [0, 1, 2]


@pytest.mark.parametrize("seed", ENERGY_SEEDS)
def test_kinetic_energy_conserved_without_gravity(robot, seed):
    """Zero gravity, zero torque: T is constant. RK4 at dt = 1e-3 s over 2.5 s; the relative
    drift of T must stay below 1e-9 (measured ~1e-14: RK4's global error ~dt^4 is tiny, so
    any error in M, C or the forward dynamics would show as drift)."""
    rng = np.random.default_rng(seed)
    free = Robot(dataclasses.replace(robot.description, gravity=np.zeros(3)))
    q, qd = rng.uniform(-math.pi, math.pi, 6), rng.uniform(-1.5, 1.5, 6)
    kinetic, potential = _rk4_energy(free, q, qd, 1e-3, 2500)
    np.testing.assert_array_equal(potential, 0.0)
    assert np.max(np.abs(kinetic - kinetic[0])) <= 1e-9 * kinetic[0]


@pytest.mark.parametrize("seed", ENERGY_SEEDS)
def test_total_energy_conserved_with_gravity(robot, seed):
    """With gravity, T + V is constant (relative to the largest kinetic energy reached, the
    energy that is exchanged): RK4 at dt = 5e-4 s over 2 s, drift below 1e-9 (measured
    ~1e-13; an error in G relative to V, or in M, C, would break it)."""
    rng = np.random.default_rng(100 + seed)
    q, qd = rng.uniform(-math.pi, math.pi, 6), rng.uniform(-1.0, 1.0, 6)
    kinetic, potential = _rk4_energy(robot, q, qd, 5e-4, 4000)
    total = kinetic + potential
    assert np.ptp(potential) > 1.0  # the arm really moved under gravity
    assert np.max(np.abs(total - total[0])) <= 1e-9 * np.max(kinetic)


# -- inverse and forward dynamics -----------------------------------------------------------
@SETTINGS
@given(q=angles, qd=speeds, qdd=accels)
def test_forward_dynamics_inverts_inverse_dynamics(robot, q, qd, qdd):
    tau = robot.inverse_dynamics(q, qd, qdd)
    back = robot.forward_dynamics(q, qd, tau)
    np.testing.assert_allclose(back, qdd, rtol=0, atol=1e-9 * (1.0 + np.max(np.abs(qdd))))
    # and the equation of motion M qdd + C qd + G = tau
    expected = robot.mass_matrix(q) @ qdd + robot.coriolis(q, qd) + robot.gravity(q)
    np.testing.assert_allclose(tau, expected, rtol=0, atol=1e-10 * (1 + np.max(np.abs(tau))))


@SETTINGS
@given(q=angles, qd=speeds, tau=st.lists(st.floats(-50.0, 50.0), min_size=6,
                                         max_size=6).map(np.array))
def test_inverse_dynamics_inverts_forward_dynamics(robot, q, qd, tau):
    qdd = robot.forward_dynamics(q, qd, tau)
    back = robot.inverse_dynamics(q, qd, qdd)
    np.testing.assert_allclose(back, tau, rtol=0, atol=1e-9 * (1.0 + np.max(np.abs(tau))))
    np.testing.assert_allclose(robot.mass_matrix(q) @ qdd, tau - robot.bias(q, qd),
                               rtol=0, atol=1e-9 * (1.0 + np.max(np.abs(tau))))


# -- closed-form planar two-link arm (DH description) ---------------------------------------
M1, M2, L1, L2, LC1, LC2, I1, I2, G0 = 2.3, 1.7, 0.45, 0.35, 0.2, 0.12, 0.05, 0.02, 9.81


@pytest.fixture(scope="module")
def two_link() -> Robot:
    """Two DH rows with alpha = 0: the arm moves in the x-y plane, gravity along -y. In DH frame
    i (at the far end of link i, x along the link) the com of link i is at -(a_i - lc_i) x."""
    def row(a, lc, mass, izz):
        return {"a": a, "alpha": 0.0, "d": 0.0, "q_min": -math.pi, "q_max": math.pi,
                "qd_max": 5.0, "mass": mass, "com": [-(a - lc), 0.0, 0.0],
                "inertia": [[1e-4, 0.0, 0.0], [0.0, izz, 0.0], [0.0, 0.0, izz]]}

    data = {"name": "planar2", "description": "planar two-link", "source": "test",
            "gravity": [0.0, -G0, 0.0],
            "motors": {"stall_torque": [10.0, 10.0], "no_load_speed": [5.0, 5.0]},
            "links": [row(L1, LC1, M1, I1), row(L2, LC2, M2, I2)]}
    return Robot(parse_description(data, "planar2.toml"))


planar = st.lists(st.floats(-math.pi, math.pi), min_size=2, max_size=2).map(np.array)
planar_speed = st.lists(st.floats(-3.0, 3.0), min_size=2, max_size=2).map(np.array)


@settings(deadline=None, max_examples=40)
@given(q=planar, qd=planar_speed, qdd=planar_speed)
def test_two_link_matches_closed_form(two_link, two_link_closed_form, q, qd, qdd):
    mass, coriolis, gravity = two_link_closed_form(q, qd, M1, M2, L1, LC1, LC2, I1, I2, G0)
    np.testing.assert_allclose(two_link.mass_matrix(q), mass, rtol=0, atol=1e-12)
    np.testing.assert_allclose(two_link.gravity(q), gravity, rtol=0, atol=1e-12)
    np.testing.assert_allclose(two_link.coriolis(q, qd), coriolis @ qd, rtol=0, atol=1e-12)
    # the Christoffel-symbol Coriolis matrix is unique: compare the matrix itself
    np.testing.assert_allclose(two_link.coriolis_matrix(q, qd), coriolis, rtol=0, atol=1e-12)
    np.testing.assert_allclose(two_link.inverse_dynamics(q, qd, qdd),
                               mass @ qdd + coriolis @ qd + gravity, rtol=0, atol=1e-12)
    tip = [L1 * np.cos(q[0]) + L2 * np.cos(q[0] + q[1]),
           L1 * np.sin(q[0]) + L2 * np.sin(q[0] + q[1]), 0.0]
    np.testing.assert_allclose(two_link.tool_position(q), tip, rtol=0, atol=1e-14)


# -- published PUMA 560 gravity torques -------------------------------------------------------
@pytest.mark.parametrize(
    ("q", "expected"),
    [
        ([0.0, math.pi / 4, math.pi, 0.0, math.pi / 4, 0.0],
         [0.0, 31.6399, 6.0351, 0.0, 0.0283, 0.0]),
        ([0.0] * 6, [0.0, 37.4837, 0.2489, 0.0, 0.0, 0.0]),
    ],
    ids=["qn", "qz"],
)
def test_puma560_gravity_matches_published_values(puma560, q, expected):
    """Gravity torques of the PUMA 560 (Armstrong-Khatib-Burdick parameters) as published by
    P. Corke, "Robotics, Vision and Control", and the Robotics Toolbox's test_rne / gravload
    tests: G(qn) = [0, 31.6399, 6.0351, 0, 0.0283, 0] N m, G(qz) = [0, 37.4837, 0.2489, 0, 0, 0]
    N m. The published values have 4 decimals, hence atol = 1e-4 N m."""
    np.testing.assert_allclose(puma560.gravity(np.array(q)), expected, rtol=0, atol=1e-4)


def test_puma560_mass_matrix_matches_published_values(puma560):
    """Joint-space inertia of the PUMA 560 at qn = [0, pi/4, pi, 0, pi/4, 0], including the
    motor armature Jm G^2, as printed by P. Corke, "Robotics, Vision and Control" (p560.inertia(qn),
    4 decimals, hence atol = 1e-4 kg m^2)."""
    published = np.array([
        [3.6594, -0.4044, 0.1006, -0.0025, 0.0000, 0.0000],
        [-0.4044, 4.4137, 0.3509, 0.0000, 0.0024, 0.0000],
        [0.1006, 0.3509, 0.9378, 0.0000, 0.0015, 0.0000],
        [-0.0025, 0.0000, 0.0000, 0.1925, 0.0000, 0.0000],
        [0.0000, 0.0024, 0.0015, 0.0000, 0.1713, 0.0000],
        [0.0000, 0.0000, 0.0000, 0.0000, 0.0000, 0.1941],
    ])
    qn = np.array([0.0, math.pi / 4, math.pi, 0.0, math.pi / 4, 0.0])
    np.testing.assert_allclose(puma560.mass_matrix(qn), published, rtol=0, atol=1e-4)


# -- Jacobians --------------------------------------------------------------------------------
@SETTINGS
@given(q=angles)
def test_jacobian_linear_rows_are_derivative_of_tool_position(robot, q):
    h = 1e-6
    numeric = np.column_stack([
        (robot.tool_position(q + h * e) - robot.tool_position(q - h * e)) / (2 * h)
        for e in np.eye(6)
    ])
    np.testing.assert_allclose(robot.jacobian(q)[:3], numeric, rtol=0, atol=1e-8)


@SETTINGS
@given(q=angles)
def test_jacobian_angular_rows_are_rotation_rate(robot, q):
    """(R(q + h e_i) - R(q - h e_i)) R(q)^T / (2h) = [w_i]x + O(h^2), w_i in base axes."""
    h = 1e-6
    rotation = robot.fk(q)[:3, :3]
    numeric = []
    for e in np.eye(6):
        rate = (robot.fk(q + h * e)[:3, :3] - robot.fk(q - h * e)[:3, :3]) / (2 * h)
        skew = rate @ rotation.T
        np.testing.assert_allclose(skew, -skew.T, rtol=0, atol=1e-8)
        numeric.append(_vee(skew))
    np.testing.assert_allclose(robot.jacobian(q)[3:], np.column_stack(numeric), rtol=0,
                               atol=1e-8)


@SETTINGS
@given(q=angles, qd=speeds)
def test_jacobian_drift_is_jdot_qd(robot, q, qd):
    """jacobian_drift(q, qd) = d/dt (J(q(t)) qd) at t = 0 along q(t) = q + t qd (all six rows);
    its linear part is also the tool acceleration d^2 p / dt^2 along that path (qdd = 0)."""
    h = 1e-6
    jdot_qd = (robot.jacobian(q + h * qd) @ qd - robot.jacobian(q - h * qd) @ qd) / (2 * h)
    drift = robot.jacobian_drift(q, qd)
    scale = 1.0 + np.max(np.abs(jdot_qd))
    np.testing.assert_allclose(drift, jdot_qd, rtol=0, atol=1e-7 * scale)
    h2 = 1e-4
    accel = (robot.tool_position(q + h2 * qd) - 2 * robot.tool_position(q)
             + robot.tool_position(q - h2 * qd)) / h2**2
    np.testing.assert_allclose(drift[:3], accel, rtol=0, atol=1e-5 * scale)


# ---------------------------------------------------------------- inputs of the public API

Q = [0.3, -0.7, 0.4, 1.1, -0.5, 0.9]
QD = [0.1, 0.2, -0.3, 0.4, -0.5, 0.6]


@pytest.mark.parametrize("method", ["fk", "tool_position", "jacobian", "mass_matrix",
                                    "gravity", "potential_energy", "joint_origins"])
def test_lists_and_tuples_give_the_array_result(seed6r, method):
    expected = getattr(seed6r, method)(np.array(Q))
    for like in (Q, tuple(Q)):
        np.testing.assert_array_equal(getattr(seed6r, method)(like), expected)


@pytest.mark.parametrize("method", ["coriolis", "coriolis_matrix", "bias", "kinetic_energy",
                                    "jacobian_drift"])
def test_state_methods_accept_lists(seed6r, method):
    expected = getattr(seed6r, method)(np.array(Q), np.array(QD))
    np.testing.assert_array_equal(getattr(seed6r, method)(Q, QD), expected)


def test_dynamics_hot_path_accepts_lists(seed6r):
    tau = seed6r.inverse_dynamics(Q, QD, [0.0] * 6)
    np.testing.assert_array_equal(tau, seed6r.inverse_dynamics(np.array(Q), np.array(QD),
                                                               np.zeros(6)))
    np.testing.assert_allclose(seed6r.forward_dynamics(Q, QD, list(tau)), 0.0, atol=1e-9)


@pytest.mark.parametrize(("call", "field"), [
    (lambda r: r.fk(Q[:5]), "q"),
    (lambda r: r.gravity(Q + [0.0]), "q"),
    (lambda r: r.mass_matrix([[0.0] * 6]), "q"),
    (lambda r: r.coriolis(Q, QD[:2]), "qd"),
    (lambda r: r.forward_dynamics(Q, QD, [1.0] * 5), "tau"),
    (lambda r: r.inverse_dynamics(Q[:3], QD, QD), "q"),
    (lambda r: r.jacobian("abc"), "q"),
    (lambda r: r.ik([0.5, 0.0]), "position"),
    (lambda r: r.ik([0.5, 0.0, 0.3], np.ones((3, 3))), "orientation"),
    (lambda r: r.ik([0.5, 0.0, 0.3], q_seed=[0.0] * 4), "q_seed"),
])
def test_wrong_shapes_raise_dlccs_input_error(seed6r, call, field):
    with pytest.raises(InputError) as caught:
        call(seed6r)
    assert caught.value.field == field and "seed6r" in caught.value.source


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_inputs_are_refused(seed6r, bad):
    q = list(Q)
    q[2] = bad
    for call in (seed6r.fk, seed6r.gravity, seed6r.mass_matrix, seed6r.jacobian):
        with pytest.raises(InputError, match="finite"):
            call(q)
    with pytest.raises(InputError, match="finite"):
        seed6r.ik([0.5, bad, 0.3])


def test_joint_origins_run_from_the_base_to_the_tool(seed6r):
    points = seed6r.joint_origins(Q)
    assert points.shape == (seed6r.dof + 2, 3)
    np.testing.assert_array_equal(points[0], 0.0)
    np.testing.assert_allclose(points[-1], seed6r.tool_position(Q), atol=1e-15)
    # Joint 1 turns about the base z axis: joint 2's origin keeps its height and radius.
    turned = seed6r.joint_origins([Q[0] + 1.0, *Q[1:]])
    assert turned[2][2] == pytest.approx(points[2][2], abs=1e-12)
    assert np.hypot(*turned[2][:2]) == pytest.approx(np.hypot(*points[2][:2]), abs=1e-12)


# -- payload shape ------------------------------------------------------------------------------
@SETTINGS
@given(q=angles, mass=st.floats(0.1, 10.0), along=st.floats(-0.3, 0.3), off=st.floats(0.02, 0.3))
def test_a_load_on_joint_6s_axis_leaves_joint_6s_gravity_torque_unchanged(robot, q, mass, along,
                                                                           off):
    """Joint 6 turns about the tool z axis through the tool point (both bundled 6R arms): a
    load whose centre of mass is on it has no lever about joint 6; off it, its lever gives
    G_6 = axis . (r x m (-g)) more, r from the tool point to the load."""
    pose = robot.fk(q)
    rotation, origin = pose[:3, :3], pose[:3, 3]
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    joint6 = data.oMi[6]  # joint 6 turns about its own z axis
    axis = joint6.rotation[:, 2]
    np.testing.assert_allclose(np.abs(axis @ rotation[:, 2]), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.cross(axis, origin - joint6.translation), 0.0, atol=1e-12)
    bare = robot.gravity(q)
    inertia = mass * 0.4 * 0.05**2 * np.eye(3)  # a 5 cm solid sphere: inertia adds no torque
    on_axis = robot.with_payload(mass, [0.0, 0.0, along], inertia).gravity(q)
    assert on_axis[5] == pytest.approx(bare[5], abs=1e-9)
    com = np.array([off, 0.0, along])  # off the axis by `off` m along the tool x axis
    off_axis = robot.with_payload(mass, com, inertia).gravity(q)
    lever = rotation @ com
    weight = -mass * robot.model.gravity.linear
    np.testing.assert_allclose(off_axis[5] - bare[5], axis @ np.cross(lever, weight), atol=1e-9)


def test_a_load_off_joint_6s_axis_does_change_its_gravity_torque(robot):
    """2 kg 0.1 m off the axis, along tool x and along tool y: the two changes of G_6 are the
    weight's moment about the axis in two perpendicular directions, so together they are
    m g 0.1 sin(angle of the axis from the vertical); along the axis there is none."""
    q = np.array([0.3, -0.5, 0.6, 0.4, -1.0, 0.0])  # rad
    mass, offset, g = 2.0, 0.1, np.linalg.norm(robot.model.gravity.linear)
    axis = robot.fk(q)[:3, 2]
    sine = np.linalg.norm(np.cross(axis, [0.0, 0.0, 1.0]))
    assert sine > 0.5  # the axis is tilted: a lever exists
    bare = robot.gravity(q)
    change = {name: robot.with_payload(mass, com).gravity(q) - bare for name, com in
              (("x", [offset, 0.0, 0.0]), ("y", [0.0, offset, 0.0]), ("z", [0.0, 0.0, offset]))}
    assert np.hypot(change["x"][5], change["y"][5]) == pytest.approx(mass * g * offset * sine,
                                                                     rel=1e-9)
    assert abs(change["z"][5]) < 1e-9
    assert np.max(np.abs(change["z"][:5])) > 0.5  # N m: the other joints carry it anyway


# -- batch forward kinematics -------------------------------------------------------------------
def _per_call(robot: Robot, qs: np.ndarray) -> np.ndarray:
    return np.array([robot.tool_position(q) for q in qs]).reshape(-1, 3)


def test_batch_tool_positions_are_the_per_call_ones_bit_for_bit(robot):
    rng = np.random.default_rng(19)
    description = robot.description
    qs = rng.uniform(description.q_min, description.q_max, (400, robot.dof))
    robot.jacobian_drift(qs[0], qs[1])  # a workspace left with velocities and accelerations
    np.testing.assert_array_equal(robot.tool_positions(qs), _per_call(robot, qs))
    np.testing.assert_array_equal(robot.tool_positions(qs.tolist()), _per_call(robot, qs))
    np.testing.assert_array_equal(robot.tool_positions(qs[::3]), _per_call(robot, qs[::3]))
    np.testing.assert_array_equal(robot.tool_positions(np.asfortranarray(qs)),
                                  _per_call(robot, qs))


def test_batch_tool_positions_of_a_urdf_robot_are_the_per_call_ones():
    from pathlib import Path

    from dlcc.dynamics.robot import load_robot

    twolink = load_robot(Path(__file__).parent / "data" / "twolink.urdf")
    qs = np.random.default_rng(3).uniform(-3.0, 3.0, (200, twolink.dof))
    np.testing.assert_array_equal(twolink.tool_positions(qs), _per_call(twolink, qs))


def test_batch_tool_positions_shapes(seed6r):
    assert seed6r.tool_positions(np.zeros((0, 6))).shape == (0, 3)
    np.testing.assert_array_equal(seed6r.tool_positions(Q), [seed6r.tool_position(Q)])


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_batch_tool_positions_refuse_a_non_finite_row_as_one_call_would(seed6r, bad):
    qs = np.zeros((50, 6))
    qs[17, 2] = bad
    with pytest.raises(InputError, match="finite") as caught:
        seed6r.tool_positions(qs)
    with pytest.raises(InputError) as single:
        seed6r.tool_position(qs[17])
    assert str(caught.value) == str(single.value)


@pytest.mark.parametrize("qs", [np.zeros((4, 5)), [[0.0] * 6, [0.0] * 5], "abc",
                                np.zeros((2, 3, 6))])
def test_batch_tool_positions_refuse_rows_of_the_wrong_length(seed6r, qs):
    with pytest.raises(InputError) as caught:
        seed6r.tool_positions(qs)
    assert caught.value.field == "q" and "seed6r" in caught.value.source
