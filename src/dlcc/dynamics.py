"""Rigid-body kinematics and dynamics of a robot description, computed by Pinocchio.

This is the only module that imports Pinocchio. The Pinocchio model is built from the DH rows
programmatically: joint i is a revolute joint about z_{i-1}, placed in joint i-1's frame by the
fixed part of the previous DH transform, Tz(d_{i-1}) Tx(a_{i-1}) Rx(alpha_{i-1}), times
Rz(theta_offset_i); link i's inertia, given in DH frame i, is moved into joint i's frame by
Tz(d_i) Tx(a_i) Rx(alpha_i); each drive's reflected rotor inertia is Pinocchio's joint armature
(added to the diagonal of M by CRBA, and used by RNEA and ABA alike). The tool frame is attached
to the last joint, and the payload (if any) is rigidly added to the last body at the tool frame.

Equations of motion (Eq. 9 of the paper): M(q) qdd + C(q, qd) qd + G(q) = tau.
All quantities are SI: rad, rad/s, rad/s^2, N m, m, kg.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from dlcc.model import Link, RobotDescription, build_urdf_model

TOOL_FRAME = "dlcc_tool"


def _dh_fixed(link: Link) -> pin.SE3:
    """Tz(d) Tx(a) Rx(alpha): the constant part of a standard DH transform."""
    ca, sa = np.cos(link.alpha), np.sin(link.alpha)
    rotation = np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]])
    return pin.SE3(rotation, np.array([link.a, 0.0, link.d]))


def _rz(angle: float) -> pin.SE3:
    c, s = np.cos(angle), np.sin(angle)
    return pin.SE3(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), np.zeros(3))


def _build_dh_model(robot: RobotDescription) -> tuple[pin.Model, pin.SE3, int]:
    """Pinocchio model of a DH robot; returns (model, last link frame in last joint, joint id)."""
    model = pin.Model()
    model.name = robot.name
    parent = 0
    placement = pin.SE3.Identity()
    for index, link in enumerate(robot.links):
        joint_placement = placement * _rz(link.theta_offset)
        parent = model.addJoint(
            parent, pin.JointModelRZ(), joint_placement, f"joint{index + 1}",
            max_effort=np.array([robot.motors.stall_torque[index]]),
            max_velocity=np.array([robot.qd_max[index]]),
            min_config=np.array([robot.q_min[index]]),
            max_config=np.array([robot.q_max[index]]),
        )
        link_frame = _dh_fixed(link)
        inertia = pin.Inertia(link.mass, link.com, link.inertia)
        model.appendBodyToJoint(parent, link_frame.act(inertia), pin.SE3.Identity())
        model.addFrame(pin.Frame(f"link{index + 1}", parent, 0, link_frame, pin.FrameType.BODY))
        placement = link_frame
    model.armature = np.array([link.armature for link in robot.links])
    return model, placement, parent


def build_pinocchio_model(robot: RobotDescription) -> tuple[pin.Model, int]:
    """The Pinocchio model of `robot` with its payload, and the id of the tool frame."""
    if robot.urdf_path is not None:
        model = build_urdf_model(robot)
        parent_frame = model.frames[model.getFrameId(robot.tool_parent)]
        last_joint = parent_frame.parentJoint
        last_frame = parent_frame.placement
    else:
        model, last_frame, last_joint = _build_dh_model(robot)
    model.gravity = pin.Motion(robot.gravity, np.zeros(3))
    tool = last_frame * pin.SE3(robot.tool[:3, :3], robot.tool[:3, 3])
    payload = robot.payload
    if payload.mass > 0.0 or np.any(payload.inertia):
        model.appendBodyToJoint(
            last_joint, tool.act(pin.Inertia(payload.mass, payload.com, payload.inertia)),
            pin.SE3.Identity(),
        )
    tool_id = model.addFrame(pin.Frame(TOOL_FRAME, last_joint, 0, tool, pin.FrameType.OP_FRAME))
    return model, tool_id


class RigidBodyModel:
    """Kinematics and dynamics of one robot description (with its payload).

    Holds a Pinocchio model and a workspace; not thread-safe (give each thread its own).
    """

    def __init__(self, description: RobotDescription):
        self.description = description
        self.model, self.tool_id = build_pinocchio_model(description)
        self.data = self.model.createData()
        self.dof = self.model.nv

    # -- kinematics -------------------------------------------------------------------------
    def fk(self, q: np.ndarray) -> np.ndarray:
        """Tool frame pose in the base frame, (4, 4) homogeneous matrix (m)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.tool_id].homogeneous.copy()

    def tool_position(self, q: np.ndarray) -> np.ndarray:
        """Tool point position in the base frame, (3,) m."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.tool_id].translation.copy()

    def tool_positions(self, qs: np.ndarray) -> np.ndarray:
        """Tool positions for a (N, dof) batch of configurations, (N, 3) m."""
        return np.array([self.tool_position(q) for q in np.atleast_2d(qs)])

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian of the tool frame in base-frame axes, (6, dof), linear rows first."""
        return pin.computeFrameJacobian(
            self.model, self.data, q, self.tool_id, pin.LOCAL_WORLD_ALIGNED
        ).copy()

    def jacobian_drift(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Jdot(q, qd) qd of the tool frame (linear part is the classical acceleration), (6,)."""
        pin.forwardKinematics(self.model, self.data, q, qd, np.zeros(self.dof))
        pin.updateFramePlacements(self.model, self.data)
        return pin.getFrameClassicalAcceleration(
            self.model, self.data, self.tool_id, pin.LOCAL_WORLD_ALIGNED
        ).vector.copy()

    # -- dynamics ----------------------------------------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix M(q), (dof, dof) kg m^2."""
        return pin.crba(self.model, self.data, q).copy()

    def coriolis(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Coriolis and centrifugal torques C(q, qd) qd, (dof,) N m."""
        return pin.rnea(self.model, self.data, q, qd, np.zeros(self.dof)) - self.gravity(q)

    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Coriolis matrix C(q, qd) (Christoffel form, so Mdot - 2C is skew), (dof, dof)."""
        return pin.computeCoriolisMatrix(self.model, self.data, q, qd).copy()

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torques G(q), (dof,) N m."""
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def bias(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, qd) qd + G(q), (dof,) N m."""
        return pin.nonLinearEffects(self.model, self.data, q, qd).copy()

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Joint torques M qdd + C qd + G by the recursive Newton-Euler algorithm, (dof,) N m."""
        return pin.rnea(self.model, self.data, q, qd, qdd)

    # Pinocchio's bindings return fresh arrays from rnea and aba: no copy needed on this hot path.
    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint accelerations under torques tau, articulated-body algorithm, (dof,) rad/s^2."""
        return pin.aba(self.model, self.data, q, qd, tau)

    def kinetic_energy(self, q: np.ndarray, qd: np.ndarray) -> float:
        """Kinetic energy 0.5 qd^T M qd (rotor armature included), J."""
        return float(pin.computeKineticEnergy(self.model, self.data, q, qd))

    def potential_energy(self, q: np.ndarray) -> float:
        """Gravitational potential energy, J (zero at the base origin height)."""
        return float(pin.computePotentialEnergy(self.model, self.data, q))
