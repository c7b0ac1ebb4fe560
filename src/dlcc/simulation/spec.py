"""The resolved closed loop: everything one simulation needs, built once from a scenario.

A `ClosedLoopSpec` holds the plant (the arm with its true payload, and which simulator runs it),
the motor limits, the control law (with its own model of the arm and its parameters, every
default resolved against the robot), the sampled reference, the integration settings, the
sensors and the initial state. It is the only input of the fixed-step Python loop, the
adaptive-step loop, the compiled loop (dlcc.simulation.kernel, which refuses what it does not
implement) and the MuJoCo plant, so no engine can silently ignore a setting.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from dlcc.control.laws import LAWS, ControlLaw, LawContext, LawSettingError
from dlcc.control.motors import DriveFriction, MotorLimits
from dlcc.control.trajectory import CartesianCircle, JointTable, PointToPoint
from dlcc.dynamics.robot import Robot
from dlcc.errors import InputError
from dlcc.model.description import WarningCache
from dlcc.model.payload import PayloadShape, ShapedPayload
from dlcc.simulation.scenario import ControllerSpec, PlantSpec
from dlcc.simulation.sensors import Sensors


@dataclass(frozen=True)
class Reference:
    """Desired joint trajectory sampled on the simulation time grid t (s): (N, dof) arrays."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray

    @classmethod
    def from_trajectory(cls, trajectory, t: np.ndarray) -> Reference:
        q, qd, qdd = trajectory.sample(t)
        return cls(t=t, q=q, qd=qd, qdd=qdd)


@dataclass(frozen=True)
class Integration:
    """How the loop is integrated: fixed-step RK4 (step s, the law sampled every
    `control_every` steps, its command delayed by `delay_samples` samples) or adaptive;
    a joint speed beyond `speed_limit` (rad/s) is divergence."""

    integrator: str  # "rk4" or "adaptive"
    step: float
    control_every: int
    delay_samples: int
    speed_limit: np.ndarray


@dataclass(frozen=True, eq=False)
class ClosedLoopSpec:
    """One closed-loop simulation, resolved: see the module docstring."""

    plant_model: Robot  # the arm with its true payload
    plant: PlantSpec  # dlcc's rigid-body plant or MuJoCo, with unmodelled effects
    limits: MotorLimits
    law: ControlLaw
    reference: Reference  # sampled on the simulation grid
    trajectory: PointToPoint | CartesianCircle | JointTable  # the same, continuous
    integration: Integration
    sensors: Sensors
    q0: np.ndarray  # rad
    qd0: np.ndarray  # rad/s
    friction: DriveFriction | None = None  # the drives' joint friction (None: frictionless)


PAYLOAD_ROBOTS = 16  # arms with a payload kept (a capacity search tries a few payloads)
_PAYLOAD_ROBOTS = WarningCache(PAYLOAD_ROBOTS)


def payload_robot(robot: Robot, shape: PayloadShape | ShapedPayload,
                  mass_kg: float | None = None) -> Robot:
    """The robot carrying a payload (its mass and shape as one), or mass_kg (kg) of a load
    of the given shape, at the tool frame.

    Remembered per thread (a Robot's Pinocchio workspace serves one caller at a time): the
    same robot (object) with an equal payload gives the same Robot; the entry holds the
    robot, so its id names no other while remembered."""
    load = shape if isinstance(shape, ShapedPayload) else ShapedPayload(mass_kg, shape)
    com, inertia = load.shape.com, load.shape.inertia(load.mass)
    try:
        key = (threading.get_ident(), id(robot), np.float64(load.mass).tobytes(),
               np.asarray(com, float).tobytes(), np.asarray(inertia, float).tobytes())
    except (TypeError, ValueError):  # a payload the Robot itself refuses: let it say why
        return robot.with_payload(load.mass, com, inertia)
    owner, carrying = _PAYLOAD_ROBOTS.get(
        key, lambda: (robot, robot.with_payload(load.mass, com, inertia)))
    return carrying if owner is robot else robot.with_payload(load.mass, com, inertia)


def controller_model(robot: Robot, controller: ControllerSpec, load: ShapedPayload) -> Robot:
    """The controller's own model of the arm: which payload it believes in."""
    if controller.model_payload == "true":
        return payload_robot(robot, load)
    if controller.model_payload == "mass":  # a point mass at the tool point
        return robot.with_payload(load.mass)
    if controller.model_payload == "nominal":
        return robot.with_payload(controller.nominal_payload_kg)
    return robot


def build_law(controller: ControllerSpec, model: Robot, limits: MotorLimits,
              q_start: np.ndarray, shape: PayloadShape, control_period: float = 1e-3,
              source: str = "scenario", friction: DriveFriction | None = None,
              poses: np.ndarray | None = None) -> ControlLaw:
    """The scenario's law built by its registered class (dlcc.control.laws.LAWS) with every
    default resolved against the controller's model at q_start and the control period (s);
    a setting that breaks the law's condition on this arm is an InputError of `source`. The
    drives' `friction` reaches the law's model where controller.model_friction says so;
    `poses` (N, dof) rad, the reference's, where a law's condition must hold along the
    motion."""
    law = LAWS[controller.law]  # the scenario loader refuses an unknown name first
    context = LawContext(model=model, kp=controller.kp, kd=controller.kd, limits=limits,
                         q_start=np.asarray(q_start, float), control_period=control_period,
                         unit_model=lambda: payload_robot(model, ShapedPayload(1.0, shape)),
                         friction=friction if controller.model_friction else None,
                         poses=poses)
    try:
        return law.build(controller.law_settings(), context)
    except LawSettingError as exc:
        raise InputError(source, f"controller.{exc.key}", exc.value, exc.rule) from None


def make_spec(plant_model: Robot, limits: MotorLimits, law: ControlLaw, reference: Reference,
              q0: np.ndarray, qd0: np.ndarray | None = None, *,
              trajectory: PointToPoint | CartesianCircle | JointTable | None = None,
              control_every: int = 1,
              delay_samples: int = 0, speed_limit: np.ndarray | float = np.inf,
              sensors: Sensors | None = None, integrator: str = "rk4",
              plant: PlantSpec | None = None,
              friction: DriveFriction | None = None) -> ClosedLoopSpec:
    """A closed loop put together by hand (a scenario gives one through
    dlcc.simulation.runner.closed_loop_spec); the step is the reference grid's."""
    dof = plant_model.dof
    t = reference.t
    return ClosedLoopSpec(
        plant_model=plant_model, plant=plant or PlantSpec(), limits=limits, law=law,
        reference=reference, trajectory=trajectory,
        integration=Integration(integrator=integrator, step=float(t[1] - t[0]),
                                control_every=control_every, delay_samples=delay_samples,
                                speed_limit=np.broadcast_to(np.asarray(speed_limit, float),
                                                            (dof,)).copy()),
        sensors=sensors or Sensors(), q0=np.asarray(q0, float),
        qd0=np.zeros(dof) if qd0 is None else np.asarray(qd0, float), friction=friction)
