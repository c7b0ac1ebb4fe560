"""The arm's inverse and forward dynamics as CasADi functions, the payload a symbolic input.

`symbolic_dynamics(robot)` gives `rnea(q, v, a, p) -> tau` and `aba(q, v, tau, p) -> a` as
`casadi.Function`s: Pinocchio's own RNEA and ABA templates run on `casadi::SX` symbols in C++
(dlcc._symbolic, cpp/symbolic.cpp; the pin wheel has no `pinocchio.casadi` module), on the
robot's own Pinocchio model (joints, placements, inertias, armature, gravity: every double
exact) with a payload p added to the body of the joint that carries the tool frame. Being
CasADi functions they can be evaluated, differentiated (`jacobian()`, `forward`, `reverse`),
used in `casadi.Opti` problems, serialized, or turned into C by CasADi's code generator.

The payload p has 10 entries, Pinocchio's `Inertia(mass, com, inertia)` in the tool frame:

    p = (m, cx, cy, cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz)

m the mass (kg), c its centre of mass in the tool frame (m), I its rotational inertia about
c in tool-frame axes (kg m^2), the entries in Pinocchio's Symmetric3 order (that of
`Inertia.toDynamicParameters()[4:]`). These are the arguments of `Robot.with_payload(mass,
com, inertia)`; `payload_parameters(mass, com, inertia)` makes p from them (also with a CasADi
symbol as the mass). The payload is added to the joint's body the way dlcc builds a model with
a payload (Pinocchio's `Inertia +=`, the same operations in the same order), so p = 0 is the
robot as given, and with p from its arguments `robot.with_payload(...)` to round-off.

The functions add p to the robot *as given*: pass the bare arm (`load_robot(name)`, or
`robot.with_payload(0.0)`) to have p be the whole payload.
"""

from __future__ import annotations

import hashlib
import threading
from dataclasses import dataclass
from types import ModuleType
from typing import ClassVar

import casadi
import numpy as np

from dlcc.dynamics.parameters import (
    PARAMETRIC_FUNCTIONS,
    SYMMETRIC3,
    geometry_key,
    model_numbers,
)
from dlcc.dynamics.rigid_body import RigidBodyModel
from dlcc.errors import KernelUnavailable
from dlcc.model.description import make_payload

PAYLOAD_PARAMETERS = ("mass", "com_x", "com_y", "com_z",
                      "inertia_xx", "inertia_xy", "inertia_yy", "inertia_xz", "inertia_yz",
                      "inertia_zz")
"""The names of p's entries, in order (kg, m, kg m^2; the inertia about the com)."""


_MODULE: ModuleType | None = None
_CACHE: dict[tuple[str, int, float], SymbolicDynamics] = {}
_CACHE_LOCK = threading.Lock()
_PARAMETRIC: dict[str, ParametricDynamics] = {}


def load_symbolic() -> ModuleType:
    """dlcc._symbolic, checked against the Pinocchio and CasADi releases it was built with."""
    global _MODULE
    if _MODULE is None:
        import pinocchio

        try:
            from dlcc import _symbolic
        except ImportError as exc:
            raise KernelUnavailable(
                f"dlcc's symbolic dynamics (dlcc._symbolic) is not importable ({exc}); "
                "reinstall dlcc (`make demo` or `pip install -e .`), which needs a C++17 "
                "compiler") from exc
        for name, built, installed in (("Pinocchio", _symbolic.PINOCCHIO_VERSION,
                                        pinocchio.__version__),
                                       ("CasADi", _symbolic.CASADI_VERSION,
                                        casadi.__version__)):
            if built != installed:
                raise KernelUnavailable(
                    f"dlcc._symbolic was built against {name} {built} but {name} {installed} "
                    "is installed: reinstall dlcc (`pip install --force-reinstall -e .`)")
        _MODULE = _symbolic
    return _MODULE


def payload_parameters(mass, com=None, inertia=None):
    """p = (m, c, I about c in Symmetric3 order) for a payload of `mass` kg, centre of mass
    `com` (m, tool frame; default the tool point) and `inertia` about it ((3, 3) kg m^2,
    tool-frame axes; default zero): the arguments of `Robot.with_payload`.

    With numbers: a (10,) float array, checked as `with_payload` checks them (InputError).
    With a CasADi symbol or expression as the mass (an `Opti` variable, say): a 10 x 1
    `casadi` column of the same type, the mass entry being that expression; com and inertia
    are then numbers, checked likewise.
    """
    symbolic = isinstance(mass, casadi.SX | casadi.MX)
    payload = make_payload(1.0 if symbolic else mass, com, inertia)
    rest = [payload.com[0], payload.com[1], payload.com[2],
            *(payload.inertia[i, j] for i, j in SYMMETRIC3)]
    if symbolic:
        return casadi.vertcat(mass, *rest)
    return np.array([payload.mass, *rest], dtype=float)


@dataclass(frozen=True)
class SymbolicDynamics:
    """An arm's RNEA and ABA as CasADi functions of the state and the payload p.

    rnea(q, v, a, p) -> tau: joint torques (N m) for joint angles q (rad), speeds v (rad/s),
        accelerations a (rad/s^2) and payload p (see `payload_parameters`);
    aba(q, v, tau, p) -> a: joint accelerations under torques tau.
    Inputs and outputs are named ("q", "v", "a"/"tau", "p"); call them with numbers (a
    `casadi.DM` comes back), with symbols (an expression), or by name (`aba(q=..., ...)`).
    """

    rnea: casadi.Function
    aba: casadi.Function
    dof: int  # joint speeds (nv); joint angles nq = dof for dlcc's 1-dof joints
    payload_joint: int  # the Pinocchio joint whose body carries the payload
    key: str  # sha256 of the model archive, tool frame and zero_below: names this build

    @staticmethod
    def payload_parameters(mass, com=None, inertia=None):
        """See the module-level `payload_parameters`."""
        return payload_parameters(mass, com, inertia)

    def inverse_dynamics(self, q, v, a, p) -> np.ndarray:
        """rnea on numbers, as a (dof,) float array (N m)."""
        return np.asarray(self.rnea(q, v, a, p), dtype=float).reshape(self.dof)

    def forward_dynamics(self, q, v, tau, p) -> np.ndarray:
        """aba on numbers, as a (dof,) float array (rad/s^2)."""
        return np.asarray(self.aba(q, v, tau, p), dtype=float).reshape(self.dof)


def symbolic_dynamics(robot: RigidBodyModel, zero_below: float = 0.0) -> SymbolicDynamics:
    """The robot's RNEA and ABA as CasADi functions with a payload p at its tool frame.

    Built once per model (its Pinocchio archive), tool frame and `zero_below`, then cached in
    the process (thread-safe). `zero_below` > 0 zeroes the joint and tool placement entries
    smaller than it in magnitude first (1e-12 drops the 6e-17 of cos(90 deg) in a DH arm's
    placements: seed6r's ABA has 22 % fewer operations, its RNEA 15 %; the results then differ
    from Pinocchio's by round-off of that size); the default keeps every double of the model.
    """
    if not (np.isfinite(zero_below) and 0.0 <= zero_below < 1e-6):
        raise ValueError(f"zero_below must be in [0, 1e-6), got {zero_below!r}")
    digest = hashlib.sha256(robot.archive)
    digest.update(f"|tool {robot.tool_id}|zero_below {float(zero_below)!r}".encode())
    cache_key = (digest.hexdigest(), int(robot.tool_id), float(zero_below))
    with _CACHE_LOCK:
        cached = _CACHE.get(cache_key)
    if cached is not None:
        return cached
    built = load_symbolic().symbolic_dynamics(**model_numbers(robot, zero_below))
    dynamics = SymbolicDynamics(
        rnea=casadi.Function.deserialize(built["rnea"]),
        aba=casadi.Function.deserialize(built["aba"]),
        dof=int(built["nv"]), payload_joint=int(robot.model.frames[robot.tool_id].parentJoint),
        key=cache_key[0])
    with _CACHE_LOCK:
        return _CACHE.setdefault(cache_key, dynamics)


@dataclass(frozen=True)
class ParametricDynamics:
    """An arm's dynamics as CasADi functions of the state and its inertial parameters theta.

    theta (see `inertial_parameters`) holds every body's inertia and the armature, so only the
    geometry is fixed: one build serves every payload, mass, centre of mass, inertia and rotor
    inertia of the arm. Functions (inputs and outputs named):
    rnea(q, v, a, theta) -> tau (N m); aba(q, v, tau, theta) -> a (rad/s^2);
    gravity(q, theta) -> G(q) (N m);
    reference_torque(q, v, v_r, a_r, theta) -> M(q) a_r + C(q, v) v_r + G(q) (N m), C
    Pinocchio's Coriolis matrix (the torque of dlcc.control.laws.reference_torque);
    tool_position(q) -> the tool frame's origin (m, world frame).
    """

    rnea: casadi.Function
    aba: casadi.Function
    gravity: casadi.Function
    reference_torque: casadi.Function
    tool_position: casadi.Function
    dof: int
    parameters: int  # len(theta)
    key: str  # sha256 of the geometry (joints, placements, gravity, tool frame), zero_below

    FUNCTIONS: ClassVar[tuple[str, ...]] = PARAMETRIC_FUNCTIONS


def parametric_dynamics(robot: RigidBodyModel, zero_below: float = 0.0) -> ParametricDynamics:
    """The robot's RNEA, ABA, gravity and reference torque with theta symbolic (cached in the
    process by geometry; `zero_below` as in `symbolic_dynamics`)."""
    if not (np.isfinite(zero_below) and 0.0 <= zero_below < 1e-6):
        raise ValueError(f"zero_below must be in [0, 1e-6), got {zero_below!r}")
    key = geometry_key(robot, zero_below)
    with _CACHE_LOCK:
        cached = _PARAMETRIC.get(key)
    if cached is not None:
        return cached
    numbers = model_numbers(robot, zero_below)
    built = load_symbolic().parametric_dynamics(
        kinds=numbers["kinds"], parents=numbers["parents"], axes=numbers["axes"],
        placements=numbers["placements"], armature_size=len(numbers["armature"]),
        gravity=numbers["gravity"], tool_joint=numbers["payload_joint"],
        tool_placement=numbers["tool_placement"], tidy_threshold=numbers["tidy_threshold"])
    dynamics = ParametricDynamics(
        **{name: casadi.Function.deserialize(built[name])
           for name in ParametricDynamics.FUNCTIONS},
        dof=int(built["nv"]), parameters=int(built["parameters"]), key=key)
    with _CACHE_LOCK:
        return _PARAMETRIC.setdefault(key, dynamics)
