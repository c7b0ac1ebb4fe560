"""The numbers of an arm's Pinocchio model that its symbolic and generated dynamics are built
from: the geometry (joints, placements, gravity, tool frame), which names a generated build,
and the inertial parameters theta, which are that build's input.

theta holds, for each joint, its body's mass (kg), centre of mass (3, m) and rotational
inertia about it (6, kg m^2, Pinocchio's Symmetric3 order xx, xy, yy, xz, yz, zz), in the
joint frame as Pinocchio holds `model.inertias` (a payload merged into its joint's body), then
the armature (nv, kg m^2). Nothing here needs CasADi: finding an engine library that is
already compiled costs no CasADi import.
"""

from __future__ import annotations

import hashlib

import numpy as np

from dlcc.dynamics.rigid_body import RigidBodyModel

SYMMETRIC3 = ((0, 0), (1, 0), (1, 1), (2, 0), (2, 1), (2, 2))  # Pinocchio's Symmetric3 order
_UNALIGNED = ("RevoluteUnaligned", "PrismaticUnaligned")
# the functions of a parametric build, in the order of its generated library
PARAMETRIC_FUNCTIONS = ("rnea", "aba", "gravity", "reference_torque", "tool_position")


def model_numbers(robot: RigidBodyModel, zero_below: float) -> dict:
    """The arguments of dlcc._symbolic's builders, read from the robot's Pinocchio model
    (placement entries below `zero_below` are zeroed there, not here)."""
    model = robot.model
    inertias = [[body.mass, *body.lever, *(body.inertia[r, c] for r, c in SYMMETRIC3)]
                for body in list(model.inertias)[1:]]
    return dict(
        **_geometry_numbers(robot),
        inertias=np.ascontiguousarray(inertias, dtype=float).reshape(-1, 10),
        armature=np.ascontiguousarray(model.armature, dtype=float),
        tidy_threshold=float(zero_below))


def _geometry_numbers(robot: RigidBodyModel) -> dict:
    """The joints, their placements, gravity and the tool frame: what a parametric build
    fixes."""
    model = robot.model
    kinds, parents, axes, placements = [], [], [], []
    for i in range(1, model.njoints):
        joint = model.joints[i]
        kind = joint.shortname().removeprefix("JointModel")
        kinds.append(kind)
        parents.append(int(model.parents[i]))
        axes.append(np.asarray(joint.extract().axis, dtype=float) if kind in _UNALIGNED
                    else np.zeros(3))
        placement = model.jointPlacements[i]
        placements.append(np.concatenate([placement.rotation.ravel(), placement.translation]))
    tool = model.frames[robot.tool_id]
    return dict(
        kinds=kinds, parents=parents,
        axes=np.ascontiguousarray(axes, dtype=float).reshape(-1, 3),
        placements=np.ascontiguousarray(placements, dtype=float).reshape(-1, 12),
        gravity=np.ascontiguousarray(model.gravity.vector, dtype=float),
        payload_joint=int(tool.parentJoint),
        tool_placement=np.concatenate([tool.placement.rotation.ravel(),
                                       tool.placement.translation]))


def inertial_parameters(robot: RigidBodyModel) -> np.ndarray:
    """theta of the robot as it is (kg, m, kg m^2): for each joint its body's mass, centre of
    mass and inertia about it (Symmetric3 order) in the joint frame, as Pinocchio holds them
    (the payload merged into its joint's body), then the armature (kg m^2)."""
    model = robot.model
    bodies = [[body.mass, *body.lever, *(body.inertia[r, c] for r, c in SYMMETRIC3)]
              for body in list(model.inertias)[1:]]
    return np.concatenate([np.ravel(np.asarray(bodies, dtype=float)),
                           np.asarray(model.armature, dtype=float)])


def geometry_key(robot: RigidBodyModel, zero_below: float) -> str:
    """The sha256 naming a parametric build: the geometry's numbers and zero_below."""
    numbers = _geometry_numbers(robot)
    digest = hashlib.sha256(b"parametric 2")
    for name in ("kinds", "parents", "payload_joint"):
        digest.update(repr(numbers[name]).encode())
    for name in ("axes", "placements", "gravity", "tool_placement"):
        digest.update(np.ascontiguousarray(numbers[name]).tobytes())
    digest.update(f"|zero_below {float(zero_below)!r}".encode())
    return digest.hexdigest()
