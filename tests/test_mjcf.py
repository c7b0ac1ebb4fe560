"""MJCF export: the MuJoCo model carries dlcc's dynamics (M, C qd + G, tool frame) exactly."""

from __future__ import annotations

import dataclasses
import warnings
from functools import cache
from pathlib import Path

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dlcc.dynamics.robot import Robot, load_robot
from dlcc.errors import InputError
from dlcc.simulation.mjcf import (
    MIN_MASS,
    TOOL_SITE,
    JointFriction,
    compile_exact,
    export_mjcf,
    write_mjcf,
)

DATA = Path(__file__).parent / "data"
CASES = [(name, payload) for name in ("seed6r", "puma560") for payload in (0.0, 1.5)]
CASE_IDS = [f"{name}-{payload:g}kg" for name, payload in CASES]
SAMPLES = 20
REL_TOL = 1e-8  # relative agreement of M and of C qd + G (measured: ~1e-15)


@cache
def robot_of(name: str, payload: float) -> Robot:
    """A bundled robot with a payload at the tool, puma560's triangle warnings silenced."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return load_robot(name, payload_kg=payload)


@cache
def exact_of(name: str, payload: float) -> mujoco.MjModel:
    return compile_exact(robot_of(name, payload))


def samples(robot: Robot, seed: int = 7) -> list[tuple[np.ndarray, np.ndarray]]:
    """Seeded random configurations within the joint limits and speeds within qd_max."""
    rng = np.random.default_rng(seed)
    d = robot.description
    return [(rng.uniform(d.q_min, d.q_max), rng.uniform(-d.qd_max, d.qd_max))
            for _ in range(SAMPLES)]


def mujoco_dynamics(model: mujoco.MjModel, q: np.ndarray,
                    qd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """MuJoCo's (M, qfrc_bias, tool site position) at the state (q, qd)."""
    data = mujoco.MjData(model)
    data.qpos[:] = q
    data.qvel[:] = qd
    mujoco.mj_forward(model, data)
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass)
    return mass, data.qfrc_bias.copy(), data.site_xpos[model.site(TOOL_SITE).id].copy()


def max_relative_errors(robot: Robot, model: mujoco.MjModel) -> tuple[float, float, float]:
    """Max over samples of |dM|/|M|, |d bias|/|bias| and the tool position error (m)."""
    err_m = err_b = err_x = 0.0
    for q, qd in samples(robot):
        mass, bias, tool = mujoco_dynamics(model, q, qd)
        mass_ref, bias_ref = robot.mass_matrix(q), robot.bias(q, qd)
        err_m = max(err_m, np.linalg.norm(mass - mass_ref) / np.linalg.norm(mass_ref))
        err_b = max(err_b, np.linalg.norm(bias - bias_ref) / np.linalg.norm(bias_ref))
        err_x = max(err_x, float(np.linalg.norm(tool - robot.tool_position(q))))
    return err_m, err_b, err_x


@pytest.mark.parametrize(("name", "payload"), CASES, ids=CASE_IDS)
def test_compile_exact_reproduces_mass_matrix_bias_and_tool(name: str, payload: float) -> None:
    robot = robot_of(name, payload)
    err_m, err_b, err_x = max_relative_errors(robot, exact_of(name, payload))
    assert err_m < REL_TOL, f"M differs by {err_m:.3e} (relative)"
    assert err_b < REL_TOL, f"C qd + G differs by {err_b:.3e} (relative)"
    assert err_x < 1e-12, f"tool site off by {err_x:.3e} m"


@pytest.mark.parametrize("payload", [0.0, 1.5])
def test_seed6r_file_model_is_exact(payload: float) -> None:
    """seed6r needs no changes: the XML as written compiles to the exact dynamics."""
    robot = robot_of("seed6r", payload)
    export = export_mjcf(robot)
    assert export.notes == ()
    model = mujoco.MjModel.from_xml_string(export.xml)
    expected = [robot.model.inertias[i].mass for i in range(1, robot.model.njoints)]
    np.testing.assert_allclose(model.body_mass[1:], expected, rtol=1e-15, atol=0.0)
    err_m, err_b, err_x = max_relative_errors(robot, model)
    assert err_m < REL_TOL and err_b < REL_TOL and err_x < 1e-12


@pytest.mark.parametrize(("name", "payload"), CASES, ids=CASE_IDS)
def test_export_round_trips_structure(name: str, payload: float) -> None:
    robot = robot_of(name, payload)
    model = mujoco.MjModel.from_xml_string(export_mjcf(robot, timestep=2e-3).xml)
    d = robot.description
    assert (model.nq, model.nv, model.nu, model.njnt) == (6, 6, 6, 6)
    assert model.nbody == 7 and model.nsite == 1
    # Visual geometry only: drawn by the viewer, never in contact.
    assert model.ngeom > 0 and np.all(model.geom_contype == 0)
    assert np.all(model.geom_conaffinity == 0)
    assert np.all(model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE)
    assert np.all(model.jnt_limited == 1)
    np.testing.assert_array_equal(model.jnt_range, np.column_stack([d.q_min, d.q_max]))
    np.testing.assert_array_equal(model.dof_armature, robot.model.armature)
    np.testing.assert_array_equal(model.dof_damping, 0.0)
    np.testing.assert_array_equal(model.dof_frictionloss, 0.0)
    np.testing.assert_array_equal(model.opt.gravity, d.gravity)
    assert model.opt.timestep == 2e-3
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    np.testing.assert_array_equal(model.actuator_gear[:, 0], 1.0)
    assert np.all(model.actuator_ctrllimited == 0)
    np.testing.assert_array_equal(model.actuator_trnid[:, 0], np.arange(6))
    # total moving mass, payload included (puma560's massless link 1 gets MIN_MASS in the file)
    total = sum(robot.model.inertias[i].mass for i in range(1, 7))
    extra = MIN_MASS if name == "puma560" else 0.0
    assert model.body_mass.sum() == pytest.approx(total + extra, rel=1e-14)
    assert model.body_mass[-1] == pytest.approx(robot.model.inertias[6].mass, rel=1e-15)


@pytest.mark.parametrize("payload", [0.0, 1.5])
def test_puma560_notes_name_the_changed_bodies(payload: float) -> None:
    robot = robot_of("puma560", payload)
    export = export_mjcf(robot)
    assert len(export.notes) == 3
    link1 = [note for note in export.notes if note.startswith("body link1:")]
    link3 = [note for note in export.notes if note.startswith("body link3:")]
    assert len(link1) == 2 and len(link3) == 1
    assert any("mass 0.0 kg" in note for note in link1)
    assert all("principal moments" in note for note in (link1 + link3) if "mass" not in note)
    header = export.xml[: export.xml.index("<mujoco")]
    assert header.startswith("<!--") and all(note in header for note in export.notes)
    # the file model is a compilable approximation; compile_exact restores the published values
    approx = mujoco.MjModel.from_xml_string(export.xml)
    exact = exact_of("puma560", payload)
    assert approx.body_mass[1] == MIN_MASS and exact.body_mass[1] == 0.0
    moments = np.sort(exact.body_inertia[3])
    assert moments[0] + moments[1] < moments[2]  # link 3 keeps its impossible published inertia
    np.testing.assert_allclose(np.sort(exact.body_inertia[1]), [0.0, 0.0, 0.35], atol=1e-15)
    # bodies 2, 4, 5, 6 are written as given
    for body in (2, 4, 5, 6):
        assert approx.body_mass[body] == exact.body_mass[body]
        np.testing.assert_allclose(np.sort(approx.body_inertia[body]),
                                   np.sort(exact.body_inertia[body]), rtol=1e-12)


def test_write_mjcf_is_atomic_and_compiles(tmp_path: Path) -> None:
    export = export_mjcf(robot_of("puma560", 1.5))
    target = tmp_path / "puma560.xml"
    target.write_text("old contents")
    assert write_mjcf(export, target) == target
    assert target.read_text() == export.xml
    assert [p.name for p in tmp_path.iterdir()] == ["puma560.xml"]  # no temp file left
    model = mujoco.MjModel.from_xml_path(str(target))
    assert model.nq == 6 and model.nsite == 1


def test_friction_and_armature_reach_the_joints() -> None:
    robot = robot_of("seed6r", 0.0)
    friction = JointFriction.of(6, viscous=np.arange(6) + 1.0, coulomb=np.full(6, 0.5),
                                armature=np.full(6, 0.25))
    model = compile_exact(robot, friction)
    np.testing.assert_array_equal(model.dof_damping, np.arange(6) + 1.0)
    np.testing.assert_array_equal(model.dof_frictionloss, 0.5)
    np.testing.assert_array_equal(model.dof_armature, 0.25)
    q = np.array([0.3, -0.4, 0.5, 0.2, -0.6, 0.1])
    mass, _, _ = mujoco_dynamics(model, q, np.zeros(6))
    expected = robot.mass_matrix(q) - np.diag(robot.model.armature) + 0.25 * np.eye(6)
    assert np.linalg.norm(mass - expected) / np.linalg.norm(expected) < REL_TOL


def test_bad_arguments_are_refused() -> None:
    robot = robot_of("seed6r", 0.0)
    with pytest.raises(InputError, match="one value per joint"):
        JointFriction.of(6, viscous=np.ones(5))
    with pytest.raises(InputError, match=">= 0"):
        JointFriction.of(6, coulomb=-np.ones(6))
    with pytest.raises(InputError, match="integrator"):
        export_mjcf(robot, integrator="RK45")
    with pytest.raises(InputError, match="timestep"):
        export_mjcf(robot, timestep=0.0)


def _urdf_robot(tmp_path: Path, axis: str) -> Robot:
    """tests/data/twolink with its second joint axis replaced (copied into tmp_path)."""
    urdf = (DATA / "twolink.urdf").read_text()
    first = urdf.index('<axis xyz="0 0 1"/>', urdf.index('name="joint2"'))
    urdf = urdf[:first] + f'<axis xyz="{axis}"/>' + urdf[first + len('<axis xyz="0 0 1"/>'):]
    (tmp_path / "twolink.urdf").write_text(urdf)
    (tmp_path / "twolink.motors.toml").write_text((DATA / "twolink.motors.toml").read_text())
    return load_robot(tmp_path / "twolink.urdf", payload_kg=0.7)


@pytest.mark.parametrize("axis", ["0 0 1", "0 0.6 0.8"])
def test_urdf_robot_exports_exactly(tmp_path: Path, axis: str) -> None:
    robot = _urdf_robot(tmp_path, axis)
    model = compile_exact(robot)
    assert model.nq == 2
    rng = np.random.default_rng(3)
    for _ in range(10):
        q, qd = rng.uniform(-2.0, 2.0, 2), rng.uniform(-3.0, 3.0, 2)
        mass, bias, tool = mujoco_dynamics(model, q, qd)
        mass_ref, bias_ref = robot.mass_matrix(q), robot.bias(q, qd)
        assert np.linalg.norm(mass - mass_ref) / np.linalg.norm(mass_ref) < REL_TOL
        assert np.linalg.norm(bias - bias_ref) / np.linalg.norm(bias_ref) < REL_TOL
        assert np.linalg.norm(tool - robot.tool_position(q)) < 1e-12


def _rotation(angles: tuple[float, float, float]) -> np.ndarray:
    a, b, c = angles
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    return rz @ ry @ rx


moment = st.one_of(st.just(0.0), st.floats(1e-4, 1.0))
angle = st.floats(-np.pi, np.pi)


@settings(max_examples=15, deadline=None)
@given(mass=st.one_of(st.just(0.0), st.floats(0.1, 20.0)),
       moments=st.tuples(moment, moment, moment), angles=st.tuples(angle, angle, angle))
def test_any_psd_link_inertia_exports_and_compiles_exactly(
        mass: float, moments: tuple[float, float, float],
        angles: tuple[float, float, float]) -> None:
    """Any mass >= 0 and PSD inertia on link 3 (even impossible ones) compiles, noted iff
    MuJoCo would refuse it, and compile_exact still reproduces dlcc's M and bias."""
    base = robot_of("seed6r", 0.0).description
    rotation = _rotation(angles)
    inertia = rotation @ np.diag(moments) @ rotation.T
    links = list(base.links)
    links[2] = dataclasses.replace(links[2], mass=mass, inertia=0.5 * (inertia + inertia.T))
    robot = Robot(dataclasses.replace(base, links=tuple(links)))
    export = export_mjcf(robot)
    mujoco.MjModel.from_xml_string(export.xml)  # compiles
    low, mid, high = np.sort(moments)
    if mass == 0.0 or low == 0.0 or low + mid < high * (1.0 - 1e-6):
        assert export.notes  # MuJoCo would refuse it as given
    elif low + mid > high * (1.0 + 1e-6):
        assert not export.notes  # valid: written unchanged
    assert all(note.startswith("body link3:") for note in export.notes)
    err_m, err_b, err_x = max_relative_errors(robot, compile_exact(robot))
    assert err_m < REL_TOL and err_b < REL_TOL and err_x < 1e-12


@pytest.mark.parametrize("name", ["seed6r", "puma560"])
def test_link_capsules_join_the_joint_origins(name: str) -> None:
    """The viewer's arm: every capsule runs between two of dlcc's joint origins (or the tool)
    at an arbitrary configuration, and every joint origin is on some capsule."""
    robot = robot_of(name, 0.0)
    model = mujoco.MjModel.from_xml_string(export_mjcf(robot).xml)
    data = mujoco.MjData(model)
    q = np.array([0.3, -0.7, 0.4, 1.1, -0.5, 0.9])
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    points = robot.joint_origins(q)
    capsules = np.flatnonzero(model.geom_type == mujoco.mjtGeom.mjGEOM_CAPSULE)
    assert len(capsules) >= 3
    touched = set()
    for g in capsules:
        axis = data.geom_xmat[g].reshape(3, 3)[:, 2]
        for end in (data.geom_xpos[g] + model.geom_size[g, 1] * axis,
                    data.geom_xpos[g] - model.geom_size[g, 1] * axis):
            distance = np.linalg.norm(points - end, axis=1)
            assert distance.min() < 1e-9, f"capsule {g} ends {distance.min():.3e} m off"
            touched.add(int(np.argmin(distance)))
    distinct = {tuple(np.round(p, 9)) for p in points}
    assert len({tuple(np.round(points[i], 9)) for i in touched}) == len(distinct)
