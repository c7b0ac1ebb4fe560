"""The symbolic dynamics (dlcc.dynamics.symbolic, C++ dlcc._symbolic: Pinocchio's RNEA and ABA
on casadi::SX with the payload as an input) against Pinocchio's own library on dlcc's models.

Agreement is |symbolic - pin| <= 1e-12 (1 + |pin|) per entry, on random states and payloads
(mass, centre of mass, inertia) of every bundled robot and of a URDF arm with every supported
joint type; measured: at most a few 1e-15.
"""

from __future__ import annotations

import dataclasses
import pickle
import warnings

import casadi
import numpy as np
import pinocchio as pin
import pytest

from dlcc.control.laws import reference_torque
from dlcc.dynamics.parameters import geometry_key, inertial_parameters
from dlcc.dynamics.robot import Robot, load_robot
from dlcc.dynamics.symbolic import (
    PAYLOAD_PARAMETERS,
    SymbolicDynamics,
    load_symbolic,
    parametric_dynamics,
    payload_parameters,
    symbolic_dynamics,
)
from dlcc.errors import InputError

TOLERANCE = 1e-12  # relative to 1 + |value|
ROBOTS = ("seed6r", "puma560", "twolink")


def bare(name: str) -> Robot:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # puma560's tested inertia warnings
        return load_robot(name)


@pytest.fixture(scope="module", params=ROBOTS)
def arm(request) -> Robot:
    return bare(request.param)


def random_payload(rng) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass kg, com m, inertia about the com kg m^2): a physical rigid body's."""
    mass = rng.uniform(0.0, 5.0)
    com = rng.uniform(-0.15, 0.15, 3)
    rotation = pin.exp3(rng.normal(size=3))
    principal = rng.uniform(1e-4, 1e-2, 3)
    principal[2] = min(principal[2], principal[0] + principal[1])  # triangle inequality
    return mass, com, rotation @ np.diag(principal) @ rotation.T


def random_state(rng, robot: Robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    description = robot.description
    q = rng.uniform(np.maximum(description.q_min, -np.pi), np.minimum(description.q_max, np.pi))
    return q, rng.uniform(-3.0, 3.0, robot.dof), rng.uniform(-10.0, 10.0, robot.dof)


def assert_agrees(symbolic: np.ndarray, reference: np.ndarray, what: str) -> float:
    """Each entry within TOLERANCE (1 + |reference|); returns the largest relative difference."""
    error = np.abs(symbolic - reference) / (1.0 + np.abs(reference))
    assert np.all(error <= TOLERANCE), (what, symbolic, reference, error.max())
    return float(error.max())


def test_rnea_and_aba_agree_with_pinocchio_on_random_states_and_payloads(arm):
    rng = np.random.default_rng(18)
    dynamics = symbolic_dynamics(arm)
    assert isinstance(dynamics, SymbolicDynamics) and dynamics.dof == arm.dof
    for _ in range(40):
        mass, com, inertia = random_payload(rng)
        loaded = arm.with_payload(mass, com, inertia)
        p = dynamics.payload_parameters(mass, com, inertia)
        q, v, a = random_state(rng, arm)
        tau = pin.rnea(loaded.model, loaded.data, q, v, a)
        assert_agrees(dynamics.inverse_dynamics(q, v, a, p), tau, "rnea")
        torque = rng.uniform(-50.0, 50.0, arm.dof)
        assert_agrees(dynamics.forward_dynamics(q, v, torque, p),
                      pin.aba(loaded.model, loaded.data, q, v, torque), "aba")
        # and the two are each other's inverse
        assert_agrees(dynamics.forward_dynamics(q, v, tau, p), a, "aba(rnea)")


def test_zero_payload_is_the_bare_arm(arm):
    rng = np.random.default_rng(7)
    dynamics = symbolic_dynamics(arm)
    zero = np.zeros(len(PAYLOAD_PARAMETERS))
    np.testing.assert_array_equal(payload_parameters(0.0), zero)
    for _ in range(20):
        q, v, a = random_state(rng, arm)
        assert_agrees(dynamics.inverse_dynamics(q, v, a, zero),
                      pin.rnea(arm.model, arm.data, q, v, a), "rnea, p = 0")
        assert_agrees(dynamics.forward_dynamics(q, v, a, zero),
                      pin.aba(arm.model, arm.data, q, v, a), "aba, p = 0")


def test_a_point_mass_at_the_tool_is_its_mass_alone(arm):
    """p = (m, 0, ..., 0) is with_payload(m): the mass at the tool point, no rotational inertia."""
    rng = np.random.default_rng(3)
    dynamics = symbolic_dynamics(arm)
    loaded = arm.with_payload(2.5)
    q, v, a = random_state(rng, arm)
    p = np.zeros(10)
    p[0] = 2.5
    assert_agrees(dynamics.inverse_dynamics(q, v, a, p),
                  pin.rnea(loaded.model, loaded.data, q, v, a), "rnea, point mass")


def test_the_armature_is_honoured(arm):
    """M(q) from the symbolic RNEA's columns is Pinocchio's CRBA, rotor armature included."""
    rng = np.random.default_rng(11)
    dynamics = symbolic_dynamics(arm)
    q, _, _ = random_state(rng, arm)
    zero, p = np.zeros(arm.dof), payload_parameters(1.2, [0.0, 0.01, 0.05])
    loaded = arm.with_payload(1.2, [0.0, 0.01, 0.05])
    gravity = dynamics.inverse_dynamics(q, zero, zero, p)
    mass = np.column_stack([dynamics.inverse_dynamics(q, zero, column, p) - gravity
                            for column in np.eye(arm.dof)])
    crba = pin.crba(loaded.model, loaded.data, q)
    np.testing.assert_allclose(mass, crba, rtol=0, atol=TOLERANCE * (1 + np.abs(crba).max()))
    without = loaded.model.copy()
    without.armature = np.zeros(arm.dof)
    np.testing.assert_allclose(np.diag(crba - pin.crba(without, without.createData(), q)),
                               arm.model.armature, rtol=0, atol=1e-12)


def central_difference(function, inputs: list[np.ndarray], index: int, step: float) -> np.ndarray:
    """d output / d inputs[index] by central differences, (outputs, inputs[index] entries)."""
    columns = []
    for j in range(len(inputs[index])):
        plus, minus = [x.copy() for x in inputs], [x.copy() for x in inputs]
        plus[index][j] += step
        minus[index][j] -= step
        columns.append((np.asarray(function(*plus)).ravel()
                        - np.asarray(function(*minus)).ravel()) / (2.0 * step))
    return np.column_stack(columns)


@pytest.mark.parametrize("which", ["rnea", "aba"])
def test_casadi_jacobians_match_central_differences(arm, which):
    rng = np.random.default_rng(5)
    dynamics = symbolic_dynamics(arm)
    function = getattr(dynamics, which)
    jacobian = function.jacobian()  # inputs: the four, then the output; outputs: the blocks
    mass, com, inertia = random_payload(rng)
    inputs = [*random_state(rng, arm), payload_parameters(mass, com, inertia)]
    if which == "aba":
        inputs[2] = rng.uniform(-30.0, 30.0, arm.dof)
    blocks = jacobian(*inputs, function(*inputs))
    for index, name in enumerate(function.name_in()):
        exact = np.asarray(blocks[index])
        assert exact.shape == (arm.dof, len(inputs[index])), name
        numeric = central_difference(function, inputs, index, 1e-6)
        scale = 1.0 + np.abs(exact).max()
        np.testing.assert_allclose(exact, numeric, rtol=0, atol=1e-6 * scale, err_msg=name)


def test_payload_parameters_are_pinocchios_inertia_arguments():
    mass, com = 1.5, np.array([0.01, -0.02, 0.1])
    inertia = np.array([[0.01, 0.001, 0.002], [0.001, 0.02, 0.003], [0.002, 0.003, 0.025]])
    p = payload_parameters(mass, com, inertia)
    assert p.shape == (10,) and p[0] == mass
    np.testing.assert_array_equal(p[1:4], com)
    # Pinocchio's Symmetric3 order: the last six dynamic parameters of the inertia about its
    # own centre of mass
    np.testing.assert_array_equal(p[4:], pin.Inertia(mass, np.zeros(3), inertia)
                                  .toDynamicParameters()[4:])
    with pytest.raises(InputError):
        payload_parameters(-1.0)
    with pytest.raises(InputError):
        payload_parameters(1.0, com=[0.0, 0.0])


def test_payload_parameters_take_a_symbolic_mass(seed6r):
    """With a CasADi mass (as in an Opti problem) p is an expression: rnea stays exact in it."""
    dynamics = symbolic_dynamics(seed6r)
    mass = casadi.MX.sym("m")
    com = [0.0, 0.0, 0.08]
    p = payload_parameters(mass, com)
    assert isinstance(p, casadi.MX) and p.shape == (10, 1)
    q, v, a = np.full(6, 0.3), np.full(6, -0.5), np.full(6, 1.0)
    torque = casadi.Function("torque", [mass], [dynamics.rnea(q, v, a, p)])
    loaded = seed6r.with_payload(0.8, com)
    assert_agrees(np.asarray(torque(0.8)).ravel(),
                  pin.rnea(loaded.model, loaded.data, q, v, a), "rnea(m)")


def test_built_once_per_model_and_picklable(seed6r):
    first = symbolic_dynamics(seed6r)
    assert symbolic_dynamics(bare("seed6r")) is first  # same archive, same build
    assert symbolic_dynamics(seed6r.with_payload(1.0)).key != first.key
    copy = pickle.loads(pickle.dumps(first))
    q, v, a, p = np.full(6, 0.2), np.full(6, 0.1), np.full(6, -0.4), payload_parameters(0.5)
    np.testing.assert_array_equal(copy.inverse_dynamics(q, v, a, p),
                                  first.inverse_dynamics(q, v, a, p))
    assert first.rnea.name_in() == ["q", "v", "a", "p"] and first.rnea.name_out() == ["tau"]
    assert first.aba.name_in() == ["q", "v", "tau", "p"] and first.aba.name_out() == ["a"]


def test_zeroing_round_off_shrinks_the_graph_and_stays_within_tolerance(seed6r):
    rng = np.random.default_rng(2)
    exact, tidy = symbolic_dynamics(seed6r), symbolic_dynamics(seed6r, zero_below=1e-12)
    assert tidy.aba.n_instructions() < 0.85 * exact.aba.n_instructions()
    for _ in range(10):
        mass, com, inertia = random_payload(rng)
        loaded = seed6r.with_payload(mass, com, inertia)
        q, v, a = random_state(rng, seed6r)
        p = payload_parameters(mass, com, inertia)
        assert_agrees(tidy.forward_dynamics(q, v, a, p),
                      pin.aba(loaded.model, loaded.data, q, v, a), "aba, zero_below")
    with pytest.raises(ValueError):
        symbolic_dynamics(seed6r, zero_below=0.1)


JOINTS_URDF = """<?xml version="1.0"?>
<robot name="joints">
  <link name="base"/>
  {joints}
</robot>
"""
JOINT = """
  <joint name="j{i}" type="{kind}">
    <parent link="{parent}"/><child link="l{i}"/>
    <origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>
    <limit lower="-1.5" upper="1.5" effort="40" velocity="3.0"/>
  </joint>
  <link name="l{i}">
    <inertial><origin xyz="0.05 0.02 0.1" rpy="0.1 0.2 0.3"/><mass value="{mass}"/>
      <inertia ixx="0.02" ixy="0.001" ixz="0" iyy="0.03" iyz="0.002" izz="0.025"/></inertial>
  </link>"""
AXES = [("revolute", "1 0 0"), ("revolute", "0 1 0"), ("revolute", "0 0.6 0.8"),
        ("prismatic", "0 0 1"), ("prismatic", "0.6 0 0.8"), ("revolute", "0 0 1")]


def test_every_supported_joint_type_of_a_urdf_arm(tmp_path):
    joints = "".join(JOINT.format(i=i, kind=kind, axis=axis, parent="base" if i == 0 else
                                  f"l{i - 1}", xyz=f"0.1 0 {0.2 + 0.05 * i}",
                                  rpy=f"{0.3 * i} 0.1 0", mass=2.0 - 0.2 * i)
                     for i, (kind, axis) in enumerate(AXES))
    (tmp_path / "joints.urdf").write_text(JOINTS_URDF.format(joints=joints))
    (tmp_path / "joints.motors.toml").write_text(
        'tool_frame = "l5"\n[motors]\nstall_torque = [40.0, 40.0, 40.0, 40.0, 40.0, 40.0]\n'
        "no_load_speed = [3.0, 3.0, 3.0, 3.0, 3.0, 3.0]\n"
        "[tool]\ntranslation = [0.0, 0.05, 0.1]\nrpy = [0.2, -0.1, 0.4]\n")
    arm = load_robot(tmp_path / "joints.urdf")
    kinds = {arm.model.joints[i].shortname() for i in range(1, arm.model.njoints)}
    assert {"JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"} <= kinds
    assert len(kinds) >= 5, kinds
    dynamics = symbolic_dynamics(arm)
    rng = np.random.default_rng(9)
    for _ in range(10):
        mass, com, inertia = random_payload(rng)
        loaded = arm.with_payload(mass, com, inertia)
        q, v, a = random_state(rng, arm)
        p = payload_parameters(mass, com, inertia)
        tau = pin.rnea(loaded.model, loaded.data, q, v, a)
        assert_agrees(dynamics.inverse_dynamics(q, v, a, p), tau, "rnea, URDF joints")
        assert_agrees(dynamics.forward_dynamics(q, v, tau, p),
                      pin.aba(loaded.model, loaded.data, q, v, tau), "aba, URDF joints")


def test_unsupported_joints_and_bad_arrays_are_refused():
    module = load_symbolic()
    one = dict(kinds=["RZ"], parents=[0], axes=np.zeros((1, 3)),
               placements=np.array([[1.0, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0]]),
               inertias=np.array([[1.0, 0, 0, 0, 0.1, 0, 0.1, 0, 0, 0.1]]),
               armature=np.zeros(1), gravity=np.array([0, 0, -9.81, 0, 0, 0.0]),
               payload_joint=1, tool_placement=np.array([1.0, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0]))
    assert set(module.symbolic_dynamics(**one)) >= {"rnea", "aba", "nq", "nv"}
    with pytest.raises(ValueError, match="JointModelSpherical is not supported"):
        module.symbolic_dynamics(**{**one, "kinds": ["Spherical"]})
    with pytest.raises(ValueError, match="payload joint 2"):
        module.symbolic_dynamics(**{**one, "payload_joint": 2})
    with pytest.raises(ValueError, match="placements"):
        module.symbolic_dynamics(**{**one, "placements": np.zeros((2, 12))})
    with pytest.raises(ValueError, match="parent"):
        module.symbolic_dynamics(**{**one, "parents": [1]})


# -- the parametric family: every inertial parameter an input (the generated engine's) --------

def perturbed(arm: Robot, rng) -> Robot:
    """The arm with other link masses, centres of mass, inertias, armature and a payload: its
    geometry unchanged."""
    description = arm.description
    links = [dataclasses.replace(
        link, mass=link.mass * rng.uniform(0.5, 1.5), com=link.com + rng.normal(0, 0.02, 3),
        inertia=link.inertia * rng.uniform(0.5, 1.5), armature=link.armature * rng.uniform(0.5, 2))
        for link in description.links]
    changed = Robot(dataclasses.replace(description, links=tuple(links)))
    return changed.with_payload(*random_payload(rng))


def test_parametric_dynamics_agree_with_pinocchio_for_any_inertial_parameters(arm):
    """One build of the geometry, many arms: rnea, aba, gravity and the laws' reference torque
    (M a_r + C(q, v) v_r + G, Pinocchio's Coriolis matrix) of each arm's own theta."""
    rng = np.random.default_rng(19)
    dynamics = parametric_dynamics(arm)
    assert dynamics.dof == arm.dof and dynamics.parameters == 11 * arm.dof
    for _ in range(15):
        robot = perturbed(arm, rng)
        assert parametric_dynamics(robot) is dynamics  # the same geometry, the same build
        theta = inertial_parameters(robot)
        q, v, a = random_state(rng, robot)
        v_r = rng.uniform(-3.0, 3.0, robot.dof)
        model, data = robot.model, robot.data
        tau = pin.rnea(model, data, q, v, a)
        assert_agrees(np.asarray(dynamics.rnea(q, v, a, theta)).ravel(), tau, "rnea")
        assert_agrees(np.asarray(dynamics.aba(q, v, tau, theta)).ravel(), a, "aba(rnea)")
        torque = rng.uniform(-50.0, 50.0, robot.dof)
        assert_agrees(np.asarray(dynamics.aba(q, v, torque, theta)).ravel(),
                      pin.aba(model, data, q, v, torque), "aba")
        assert_agrees(np.asarray(dynamics.gravity(q, theta)).ravel(),
                      pin.computeGeneralizedGravity(model, data, q), "gravity")
        assert_agrees(np.asarray(dynamics.reference_torque(q, v, v_r, a, theta)).ravel(),
                      reference_torque(robot, q, v, v_r, a), "reference torque")


def test_inertial_parameters_are_the_bodies_pinocchio_holds(seed6r):
    loaded = seed6r.with_payload(1.5, [0.0, 0.02, 0.05])
    theta = inertial_parameters(loaded)
    model = loaded.model
    for i, body in enumerate(list(model.inertias)[1:]):
        entries = theta[10 * i:10 * i + 10]
        rebuilt = pin.Inertia(entries[0], entries[1:4], np.zeros((3, 3)))
        assert rebuilt.mass == body.mass
        np.testing.assert_array_equal(entries[1:4], body.lever)
        np.testing.assert_array_equal(
            entries[4:], pin.Inertia(1.0, np.zeros(3), body.inertia).toDynamicParameters()[4:])
    np.testing.assert_array_equal(theta[-6:], model.armature)
    # the payload sits in the last body: its mass is the link's plus the payload's
    assert theta[50] == pytest.approx(seed6r.model.inertias[6].mass + 1.5, rel=1e-15)


def test_geometry_key_names_the_geometry_only(seed6r):
    key = geometry_key(seed6r, 0.0)
    assert geometry_key(seed6r.with_payload(3.0, [0.1, 0.0, 0.0]), 0.0) == key
    assert geometry_key(seed6r, 1e-12) != key
    links = list(seed6r.description.links)
    links[1] = dataclasses.replace(links[1], a=links[1].a + 0.01)
    longer = Robot(dataclasses.replace(seed6r.description, links=tuple(links)))
    assert geometry_key(longer, 0.0) != key
