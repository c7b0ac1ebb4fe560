"""Control laws: the joint torque command (N m) from the measured state and the reference.

Every law is a small immutable object holding its parameters and the controller's own model of
the arm (^: it may lack the payload), with a state of its own (an integral, an estimate) that
the closed loop carries beside the plant's. With e = q - q_d and e' = qd - qd_d:

- ``fl``, input-output feedback linearization (the seed paper, Eqs. 16 and 19; Siciliano et al.,
  *Robotics: Modelling, Planning and Control*, Sec. 8.5.2, "inverse dynamics control"):
      U = M^ V + C^ qd + G^ (+ tau_f^(qd), the drives' friction, where the model holds it),
      V = qdd_d - Kd e' - Kp e.
- ``pd-gravity``, PD control with gravity compensation (Siciliano et al., Sec. 8.5.1; Takegaki
  and Arimoto 1981):  U = G^(q) - Kp_t e - Kd_t e'  with torque gains Kp_t (N m/rad), Kd_t
  (N m s/rad).
- ``pid-fl``, feedback linearization with integral action (Siciliano et al., Sec. 8.5.2 with
  the PID outer loop of Sec. 8.3): V = qdd_d - Kd e' - Kp e - Ki z, z' = e, the integral frozen
  on a joint while its motor clips the command (clamping anti-windup). The error then obeys
  e''' + Kd e'' + Kp e' + Ki e = 0 (Hurwitz iff Kd, Kp, Ki > 0 and Kd Kp > Ki), so a constant
  unknown load leaves no steady error.
- ``sliding-mode``, robust computed torque with a boundary layer (Slotine 1985; Slotine and Li,
  *Applied Nonlinear Control*, Sec. 7.4 and 9.3): qd_r = qd_d - Lambda e, s = qd - qd_r =
  e' + Lambda e,  U = M^ qdd_r + C^(q, qd) qd_r + G^ - K sat(s / phi).
- ``adaptive``, Slotine-Li adaptive computed torque (Slotine and Li 1987; *Applied Nonlinear
  Control*, Sec. 9.2) estimating the payload's mass m^ with its shape (centre of mass,
  inertia per kg) known: the torque M qdd_r + C qd_r + G is linear in the inertial parameters,
  so with the payload-free model (0) and the same model carrying 1 kg of the load (1),
  Y = tau_r1 - tau_r0 is the regressor column of the mass and
      U = tau_r0 + m^ Y - K_D s,   m^' = -gamma Y^T s  (projected so that m^ >= 0).
  With the model otherwise exact and no clipping, V = s^T M s / 2 + (m^ - m)^2 / (2 gamma) has
  V' = -s^T K_D s <= 0.
- ``lqr`` and ``sdre``, Riccati control of the error dynamics. The error model: with the
  controller's model, the feedforward tau_ff = M^(q) qdd_d + C^(q, qd) qd_d + G^(q) (the
  Slotine-Li torque at qd_r = qd_d, qdd_r = qdd_d) and U = tau_ff + u, an exact model gives
  M(q) e'' + C(q, qd) e' = u, i.e. with x = (e, e')
      x' = A(q, qd) x + B(q) u,  A = [[0, I], [0, -M^-1 C]],  B = [[0], [M^-1]]
  (a state-dependent coefficient form of the arm's own error dynamics; no inner FL loop).
  ``sdre`` solves A^T P + P A - P B R^-1 B^T P + Q = 0 at every control sample at the
  measured (q, qd) and commands u = -R^-1 B^T P x (Cloutier 1997; Cimen 2008); ``lqr`` solves
  it once at the start pose at rest (C = 0: x' = [[0, I], [0, 0]] x + [[0], [M^-1(q_0)]] u)
  and commands u = -K x with that constant K. Defaults: R = diag(M^(q_0))^-2 and
  Q = diag(Kp^2, max(Kd^2 - 2 Kp, 0)) per joint, for which a decoupled arm's LQR gain is
  exactly the outer loop's (Kp, Kd) (zeta >= 1/sqrt 2; below, Kd = sqrt(2 Kp)).

M^ qdd_r + C^ qd_r + G^ uses Pinocchio's CRBA, its Coriolis matrix (the Christoffel form, so
M' - 2C is skew) and generalized gravity; U of ``fl``/``pid-fl`` is one RNEA pass at the
acceleration V. The C++ twins in cpp/control_law.hpp keep these operation orders (but the
SDRE's Riccati solution, which each engine finds by its own solver: see Sdre).

A law is a plug-in: one class here with its settings (a dataclass of the keys of its own
scenario table [controller.LAW], their defaults and checks) and its builder from the arm, the
motor limits and the control period, registered in LAWS, the only list of laws (the scenario
reader, the CLI, the controllers study, the docs and the engine tests read it), and its C++
twin registered by the same name in cpp/control_law.hpp.
"""
from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from typing import Any, ClassVar, Protocol

import numpy as np
import pinocchio as pin

from dlcc.control.controller import first_unstable_pid_joint, pid_gains
from dlcc.control.motors import DriveFriction, MotorLimits
from dlcc.dynamics.rigid_body import RigidBodyModel
from dlcc.records import value_type

EMPTY = np.zeros(0)
DEFAULT_SWITCHING_SHARE = 0.25  # sliding mode: K = this share of Us where the file gives none
DEFAULT_BOUNDARY_LAYER = 0.1  # rad/s: sliding mode's phi where the sampled loop allows it
# Sliding mode's sampled loop inside the layer: s_{k+1} = (1 - r) s_k with
# r = T K (M^-1)_jj / phi (an exact, decoupled model). r < 2 is its stability condition, r < 1
# keeps s from flipping sign every sample (chattering); the default layer keeps r <= this,
# a third below chattering (margin for M^-1 growing along the motion beyond its start value).
# The bundled seed6r scenarios (T = 1 ms, K = 0.25 Us) have r <= 0.56 at phi = 0.1, so there
# the default layer is 0.1 rad/s on every joint, as before.
DEFAULT_LAYER_RATIO = 2.0 / 3.0
# poses along the motion where sliding mode's layer condition is checked: M^-1 changes along a
# motion (the Panda's joints 1 and 3 couple near its reach goal), so the start pose alone is not
# enough
POSE_SAMPLES = 25
MIN_INPUT_WEIGHT = 1e-24  # 1/(N m)^2: the Riccati laws' R, the mirror of its 1e24 bound
# The Riccati laws' closed-loop modes at the start pose at rest may span at most this ratio
# (fastest / slowest |pole|): the compiled engine's Newton-Kleinman solver found no solution
# from about 1e10 on (twolink-ptp, seed6r: Kp 1e-7 1/s^2 against Kd 30 1/s); this keeps a
# decade below that
MAX_RICCATI_POLE_SPREAD = 1e9
DEFAULT_ADAPTATION_GAIN = 20.0  # kg^2/J: the adaptive law's gamma where the sampled loop allows
# The adaptive law's estimate, linearised at the start pose with the tracking loop settled,
# moves as m~' = -a m~ with the adaptation rate a = gamma Y^T K_D^-1 Y (1/s), Y the gravity
# regressor there; sampled, m~_k+1 = (1 - T a) m~_k overshoots for T a >= 1. The default gamma
# keeps T a <= this (a fifth of the sampling rate), else it is DEFAULT_ADAPTATION_GAIN: the
# bundled scenarios at T = 1 ms have a = 6-121 1/s, so there it is 20 as before.
DEFAULT_ADAPTATION_SHARE = 0.2


class LawSettingError(ValueError):
    """A law setting that breaks its law's condition: the key (within [controller], e.g.
    "sliding-mode.boundary_layer"), the value and the rule."""

    def __init__(self, key: str, value: object, rule: str):
        self.key, self.value, self.rule = key, value, rule
        super().__init__(f"{key} = {value!r}: {rule}")


@dataclass(frozen=True)
class Key:
    """One key of a law's own table [controller.LAW]: the settings attribute it sets, what it
    holds and its upper bound (with the unit named in the refusal).

    kind: "joints" (a number or one per joint, each > 0), "positive" (a number > 0), "mass"
    (a number >= 0), "state-weight" (2 dof numbers, a diagonal, or a 2 dof square matrix),
    "input-weight" (a number, dof numbers or a dof square matrix)."""

    attribute: str
    kind: str
    bound: float
    unit: str
    # the least value of a "joints" key that divides (a boundary layer, a damping): a
    # subnormal one passed "> 0" and overflowed the division (found by the fuzz suite)
    minimum: float = 0.0


@dataclass(frozen=True)
class Tunable:
    """One setting `dlcc tune` searches for a law (dlcc.analysis.tuning reads a law's TUNING):
    its name, the scenario override path it sets, its unit, its scale ("log" or "linear") and
    its box [low, high]. A bound is a number or the name of one the tuning derives from the
    scenario (dlcc.analysis.tuning.derived_bound): "gain ceiling" (the loop's fastest rate
    from the control period and the command delay) or "layer ceiling" (sliding mode's
    chattering condition); `why` says where the box comes from, "{ceiling}" standing for the
    derived bound's reason."""

    name: str
    path: str
    unit: str
    scale: str
    low: float
    high: float | str
    why: str


# the outer loop's gains, shared by the laws that read them
NATURAL_FREQUENCY = Tunable("natural_frequency", "controller.natural_frequency", "rad/s", "log",
                            1.0, "gain ceiling", "1 rad/s to {ceiling}")
DAMPING_RATIO = Tunable("damping_ratio", "controller.damping_ratio", "", "linear", 0.5, 2.0,
                        "a well-damped loop")


@dataclass(frozen=True)
class LawCheck:
    """What a law's settings are checked against when the scenario is read: the outer-loop
    gains Kp (1/s^2), Kd (1/s), the joint count, the law's name, whether it is the chosen one,
    and the [controller] key the gains came from."""

    law: str
    kp: np.ndarray
    kd: np.ndarray
    dof: int
    chosen: bool
    gain_key: str


@dataclass(frozen=True, eq=False)
class LawContext:
    """What a law is built from: the controller's model of the arm (^), the outer-loop gains,
    the motor limits, the start pose, the control period (s), the controller's model
    carrying 1 kg of the payload's shape (for the adaptive law's regressor) and the drives'
    friction where the model holds it (controller.model_friction)."""

    model: RigidBodyModel
    kp: np.ndarray
    kd: np.ndarray
    limits: MotorLimits
    q_start: np.ndarray
    control_period: float
    unit_model: Callable[[], RigidBodyModel]
    friction: DriveFriction | None = None  # the drives' friction the model holds (fl only)
    # the reference's poses (N, dof) rad, where a law's condition must hold along the motion
    # (sliding mode's layer); None: the start pose alone
    poses: np.ndarray | None = None

    def inertia(self) -> np.ndarray:
        """The diagonal of M^(q_start) (kg m^2)."""
        return np.diag(self.model.mass_matrix(self.q_start))

    def sampled_poses(self, count: int = POSE_SAMPLES) -> np.ndarray:
        """At most `count` poses (rad) spread evenly over the motion, its ends included (the
        start pose alone where no reference is given)."""
        if self.poses is None or len(self.poses) == 0:
            return np.asarray(self.q_start, float)[None, :]
        rows = np.unique(np.linspace(0, len(self.poses) - 1, count).round().astype(int))
        return np.asarray(self.poses, float)[rows]


@dataclass(frozen=True)
@value_type
class NoSettings:
    """A law without settings of its own."""

    KEYS: ClassVar[dict[str, Key]] = {}

    def check(self, context: LawCheck) -> None:
        """Nothing to check."""


class ControlLaw(Protocol):
    """What the closed loop asks of a law: its state's names and start, the command (N m) with
    the state's rate of change, and how the state advances over a control period; and what
    the registry asks of its class: its settings and its builder."""

    name: ClassVar[str]
    Settings: ClassVar[type]
    # the settings `dlcc tune` searches and their box (empty: not tunable), and the keys of
    # [controller.LAW] that must keep their defaults for that box to mean what it says
    TUNING: ClassVar[tuple[Tunable, ...]]
    TUNING_NEEDS_DEFAULT: ClassVar[tuple[str, ...]]
    # whether the compiled twin reproduces this law's commands bit for bit (False: to its
    # solver's precision; see Sdre)
    exact_twin: ClassVar[bool]

    @classmethod
    def build(cls, settings: Any, context: LawContext) -> ControlLaw: ...

    @property
    def state_names(self) -> tuple[str, ...]: ...

    def initial_state(self) -> np.ndarray: ...

    def evaluate(self, q: np.ndarray, qd: np.ndarray, q_d: np.ndarray, qd_d: np.ndarray,
                 qdd_d: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def advance(self, state: np.ndarray, rate: np.ndarray, dt: float) -> np.ndarray: ...


class _Stateless:
    """The state handling of a law without state."""

    state_names: tuple[str, ...] = ()
    exact_twin: ClassVar[bool] = True
    TUNING_NEEDS_DEFAULT: ClassVar[tuple[str, ...]] = ()

    def initial_state(self) -> np.ndarray:
        return EMPTY

    def advance(self, state: np.ndarray, rate: np.ndarray, dt: float) -> np.ndarray:
        return state


def matvec(matrix: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """matrix @ vector summed column by column, left to right: the order of the C++ twin
    (cpp/control_law.hpp), so both round alike to the last bit (BLAS and Eigen each choose
    their own order, and a 1e-16 difference grows without bound in a run that diverges)."""
    out = matrix[:, 0] * vector[0]
    for j in range(1, len(vector)):
        out = out + matrix[:, j] * vector[j]
    return out


def dot(a: np.ndarray, b: np.ndarray) -> float:
    """a . b summed left to right (the C++ twin's order)."""
    total = float(a[0]) * float(b[0])
    for j in range(1, len(a)):
        total = total + float(a[j]) * float(b[j])
    return total


def reference_torque(model: RigidBodyModel, q: np.ndarray, qd: np.ndarray, qd_r: np.ndarray,
                     qdd_r: np.ndarray) -> np.ndarray:
    """M(q) qdd_r + C(q, qd) qd_r + G(q) (N m), C in the Christoffel form (Pinocchio)."""
    pin_model, data = model.model, model.data
    inertial = matvec(pin.crba(pin_model, data, q), qdd_r)
    coriolis = matvec(pin.computeCoriolisMatrix(pin_model, data, q, qd), qd_r)
    return inertial + coriolis + pin.computeGeneralizedGravity(pin_model, data, q)


def sliding_surface(lam: np.ndarray, q: np.ndarray, qd: np.ndarray, q_d: np.ndarray,
                    qd_d: np.ndarray, qdd_d: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(qd_r, qdd_r, s): the reference rate qd_d - Lambda e (rad/s), its derivative
    (rad/s^2) and the sliding variable s = e' + Lambda e = qd - qd_r (rad/s)."""
    error, rate_error = q - q_d, qd - qd_d
    return qd_d - lam * error, qdd_d - lam * rate_error, rate_error + lam * error


def _lambda(lam: np.ndarray | None, kp: np.ndarray) -> np.ndarray:
    """Lambda (1/s) of the sliding surface: as given, or sqrt(Kp) (the PD natural frequency)."""
    return np.sqrt(kp) if lam is None else lam


@dataclass(frozen=True, eq=False)
class FeedbackLinearization(_Stateless):
    """U = M^ V + C^ qd + G^ (+ tau_f^(qd)), V = qdd_d - Kd e' - Kp e; Kp in 1/s^2, Kd in
    1/s; `friction` the drives' friction in the model (None: unknown to the controller)."""

    name: ClassVar[str] = "fl"
    summary: ClassVar[str] = "M^ V + C^ qd + G^, V = qdd_d - Kd e' - Kp e (the paper)"
    Settings: ClassVar[type] = NoSettings
    TUNING: ClassVar[tuple[Tunable, ...]] = (NATURAL_FREQUENCY, DAMPING_RATIO)
    model: RigidBodyModel
    kp: np.ndarray
    kd: np.ndarray
    friction: DriveFriction | None = None

    @classmethod
    def build(cls, settings: NoSettings, context: LawContext) -> FeedbackLinearization:
        """The outer loop's gains as they are; the model's friction, if it holds any."""
        return cls(model=context.model, kp=context.kp, kd=context.kd, friction=context.friction)

    def evaluate(self, q, qd, q_d, qd_d, qdd_d, state):
        outer = qdd_d - self.kd * (qd - qd_d) - self.kp * (q - q_d)
        tau = self.model.inverse_dynamics(q, qd, outer)
        if self.friction is not None:  # the model's C term holds the friction
            tau = tau + self.friction.torque(qd)
        return tau, EMPTY


@dataclass(frozen=True, eq=False)
class PdGravity(_Stateless):
    """U = G^(q) - Kp e - Kd e'; Kp in N m/rad, Kd in N m s/rad."""

    name: ClassVar[str] = "pd-gravity"
    summary: ClassVar[str] = "G^(q) - Kp_t e - Kd_t e', Kp_t, Kd_t = Kp, Kd times diag M^(q_0)"
    Settings: ClassVar[type] = NoSettings
    TUNING: ClassVar[tuple[Tunable, ...]] = (NATURAL_FREQUENCY, DAMPING_RATIO)
    model: RigidBodyModel
    kp: np.ndarray
    kd: np.ndarray

    @classmethod
    def build(cls, settings: NoSettings, context: LawContext) -> PdGravity:
        """Torque gains: Kp, Kd scaled by the diagonal of M^ at the start (1/s^2 -> N m/rad)."""
        inertia = context.inertia()
        return cls(model=context.model, kp=context.kp * inertia, kd=context.kd * inertia)

    def evaluate(self, q, qd, q_d, qd_d, qdd_d, state):
        gravity = pin.computeGeneralizedGravity(self.model.model, self.model.data, q)
        return gravity - self.kp * (q - q_d) - self.kd * (qd - qd_d), EMPTY


@dataclass(frozen=True)
@value_type
class PidSettings:
    """pid-fl: the integral pole p (rad/s; None: sqrt(Kp)), or Ki (1/s^3) itself."""

    KEYS: ClassVar[dict[str, Key]] = {
        "integral_pole": Key("integral_pole", "joints", 1e4, "rad/s"),
        "ki": Key("ki", "joints", 1e12, "1/s^3")}
    integral_pole: np.ndarray | None = None
    ki: np.ndarray | None = None

    def check(self, context: LawCheck) -> None:
        """Not both keys; under pid-fl, s^3 + Kd s^2 + Kp s + Ki Hurwitz on every joint."""
        if self.integral_pole is not None and self.ki is not None:
            raise LawSettingError("pid-fl.ki", self.ki.tolist(), "give integral_pole (rad/s) "
                                  "or ki (1/s^3), not both")
        if not context.chosen:
            return
        gains = pid_gains(context.kp, context.kd, self.integral_pole, self.ki)
        joint = first_unstable_pid_joint(*gains)
        if joint is not None:
            key = ("pid-fl.ki" if self.ki is not None else "pid-fl.integral_pole"
                   if self.integral_pole is not None else context.gain_key)
            raise LawSettingError(
                key, [float(g[joint]) for g in gains],
                f"joint {joint + 1}: the PID gains (Kp, Kd, Ki) = ({gains[0][joint]:.6g}, "
                f"{gains[1][joint]:.6g}, {gains[2][joint]:.6g}) must make "
                "s^3 + Kd s^2 + Kp s + Ki Hurwitz: Kp, Kd, Ki > 0 and Kd Kp > Ki")


@dataclass(frozen=True, eq=False)
class PidFeedbackLinearization:
    """FL with V = qdd_d - Kd e' - Kp e - Ki z, z' = e unless the joint's motor clips.

    Kp in 1/s^2, Kd in 1/s, Ki in 1/s^3; the state z is the error integral (rad s).
    """

    name: ClassVar[str] = "pid-fl"
    summary: ClassVar[str] = ("FL with V = ... - Ki z, z' = e, z frozen on a joint while its "
                              "motor clips (anti-windup)")
    Settings: ClassVar[type] = PidSettings
    exact_twin: ClassVar[bool] = True
    # with wn, zeta > 0 the PID polynomial (s^2 + 2 zeta wn s + wn^2)(s + p) is Hurwitz for
    # every p > 0 (Kd Kp > Ki holds), so the box is its stability region; ki given would
    # override the pole
    TUNING: ClassVar[tuple[Tunable, ...]] = (
        NATURAL_FREQUENCY, DAMPING_RATIO,
        Tunable("integral_pole", "controller.pid-fl.integral_pole", "rad/s", "log", 0.1,
                "gain ceiling", "Hurwitz for every p > 0; at most {ceiling}"))
    TUNING_NEEDS_DEFAULT: ClassVar[tuple[str, ...]] = ("ki",)
    model: RigidBodyModel
    kp: np.ndarray
    kd: np.ndarray
    ki: np.ndarray
    limits: MotorLimits  # anti-windup: is the command beyond the bounds at the measured speed

    @classmethod
    def build(cls, settings: PidSettings, context: LawContext) -> PidFeedbackLinearization:
        """The PID gains by pole placement (dlcc.control.controller.pid_gains)."""
        kp3, kd3, ki3 = pid_gains(context.kp, context.kd, settings.integral_pole, settings.ki)
        return cls(model=context.model, kp=kp3, kd=kd3, ki=ki3, limits=context.limits)

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(f"integral_error_{j + 1}_rad_s" for j in range(len(self.kp)))

    def initial_state(self) -> np.ndarray:
        return np.zeros(len(self.kp))

    def evaluate(self, q, qd, q_d, qd_d, qdd_d, state):
        error = q - q_d
        outer = qdd_d - self.kd * (qd - qd_d) - self.kp * error - self.ki * state
        tau = self.model.inverse_dynamics(q, qd, outer)
        low, high = self.limits.bounds(qd)
        return tau, np.where((tau < low) | (tau > high), 0.0, error)

    def advance(self, state, rate, dt):
        return state + dt * rate


@dataclass(frozen=True)
@value_type
class SlidingModeSettings:
    """sliding-mode: Lambda (1/s; None: sqrt(Kp)), switching gain K (N m; None: a share
    DEFAULT_SWITCHING_SHARE of each joint's stall torque) and boundary layer phi (rad/s; None:
    DEFAULT_BOUNDARY_LAYER, widened on a joint where the sampled loop needs it: see
    SlidingMode.layer_ratio)."""

    KEYS: ClassVar[dict[str, Key]] = {
        "lambda": Key("lam", "joints", 1e4, "1/s"),
        "switching_gain": Key("switching_gain", "joints", 1e6, "N m"),
        "boundary_layer": Key("boundary_layer", "joints", 1e3, "rad/s", minimum=1e-6)}
    lam: np.ndarray | None = None
    switching_gain: np.ndarray | None = None
    boundary_layer: np.ndarray | None = None

    def check(self, context: LawCheck) -> None:
        """Nothing beyond each key's range here: the chattering condition needs the arm
        (checked when the law is built)."""


@dataclass(frozen=True, eq=False)
class SlidingMode(_Stateless):
    """U = M^ qdd_r + C^ qd_r + G^ - K sat(s / phi), s = e' + Lambda e.

    Lambda in 1/s, K in N m, phi (the boundary layer's half width in s) in rad/s.
    """

    name: ClassVar[str] = "sliding-mode"
    summary: ClassVar[str] = ("M^ qdd_r + C^ qd_r + G^ - K sat(s / phi), qd_r = qd_d - Lambda e,"
                              " s = e' + Lambda e (Slotine 1985)")
    Settings: ClassVar[type] = SlidingModeSettings
    # K as a share of each joint's stall torque and phi from the layer's bandwidth
    # K / (phi m_j): dlcc.analysis.tuning turns both into one value per joint
    TUNING: ClassVar[tuple[Tunable, ...]] = (
        Tunable("lambda", "controller.sliding-mode.lambda", "1/s", "log", 1.0, "gain ceiling",
                "1/s to {ceiling}"),
        Tunable("switching_share", "controller.sliding-mode.switching_gain",
                "of the stall torque", "log", 0.01, 0.5,
                "1 % to 50 % of each joint's stall torque"),
        Tunable("layer_bandwidth", "controller.sliding-mode.boundary_layer", "1/s", "log", 1.0,
                "layer ceiling", "chattering: {ceiling}"))
    model: RigidBodyModel
    lam: np.ndarray
    switching_gain: np.ndarray
    boundary_layer: np.ndarray

    @staticmethod
    def layer_ratio(switching_gain: np.ndarray, boundary_layer: np.ndarray,
                    inverse_mass: np.ndarray, period: float) -> float:
        """r, the largest eigenvalue of T M^-1 diag(K / phi): inside the layer the sampled
        loop is s_{k+1} = (I - T M^-1 diag(K / phi)) s_k (the coupled joints, linearised at
        the start pose), stable iff r < 2 and free of sign flips (chattering) iff r < 1. Its
        eigenvalues are real and positive (those of the symmetric D^1/2 M^-1 D^1/2, D =
        diag(K / phi)); the diagonal alone, T K (M^-1)_jj / phi, misses the coupling (the
        Panda's joints 1 and 3 chattered at a diagonal ratio of 2/3)."""
        root = np.sqrt(switching_gain / boundary_layer)
        scaled = root[:, None] * inverse_mass * root[None, :]
        return period * float(np.max(np.linalg.eigvalsh(scaled)))

    @staticmethod
    def default_layer(switching_gain: np.ndarray, inverse_mass: np.ndarray,
                      period: float) -> np.ndarray:
        """phi_j = max(0.1 rad/s, T K_j sum_i |(M^-1)_ij| / (2/3)): by Gershgorin's theorem
        (on the columns of T M^-1 diag(K / phi)) every eigenvalue is then at most 2/3, a third
        below chattering, joint by joint (the layer widens only where a joint needs it)."""
        coupling = np.abs(inverse_mass).sum(axis=0)
        return np.maximum(DEFAULT_BOUNDARY_LAYER,
                          period * switching_gain * coupling / DEFAULT_LAYER_RATIO)

    @classmethod
    def build(cls, settings: SlidingModeSettings, context: LawContext) -> SlidingMode:
        """K = 0.25 Us and phi by default_layer, each at its largest over the motion's poses
        (LawContext.sampled_poses); a K and phi with r >= 2 at some pose (the sampled layer
        unstable, layer_ratio) are refused, r >= 1 (chattering) warned."""
        switching = (DEFAULT_SWITCHING_SHARE * context.limits.stall_torque
                     if settings.switching_gain is None else settings.switching_gain)
        switching = np.broadcast_to(switching, context.kp.shape).copy()
        inverses = [np.linalg.inv(context.model.mass_matrix(q))
                    for q in context.sampled_poses()]
        period = context.control_period
        if settings.boundary_layer is None:
            layer = np.max([cls.default_layer(switching, inverse, period)
                            for inverse in inverses], axis=0)
        else:
            layer = np.broadcast_to(settings.boundary_layer, context.kp.shape).copy()
        ratios = [cls.layer_ratio(switching, layer, inverse, period) for inverse in inverses]
        ratio, inverse = max(zip(ratios, inverses, strict=True), key=lambda pair: pair[0])
        if ratio >= 1.0:
            key = ("sliding-mode.boundary_layer" if settings.boundary_layer is not None
                   else "sliding-mode.switching_gain")
            # the joint whose column weighs most in the ratio (Gershgorin), to name it
            worst = int(np.argmax(period * switching * np.abs(inverse).sum(axis=0) / layer))
            rule = (f"the sampled layer's ratio r = the largest eigenvalue of T M^-1 "
                    f"diag(K / phi) = {ratio:.3g} (T = {period:g} s; joint {worst + 1} weighs "
                    f"most: K = {switching[worst]:.4g} N m, phi = {layer[worst]:.4g} rad/s)")
            if ratio >= 2.0:
                raise LawSettingError(key, float(layer[worst] if "layer" in key
                                                 else switching[worst]),
                                      rule + " >= 2: the sampled loop inside the boundary "
                                      "layer (s_k+1 = (I - T M^-1 K / phi) s_k) is unstable; "
                                      "widen phi or lower K")
            warnings.warn(f"controller.{key}: {rule} >= 1: s flips sign every sample inside "
                          "the boundary layer (chattering); widen phi or lower K",
                          stacklevel=2)
        return cls(model=context.model, lam=_lambda(settings.lam, context.kp),
                   switching_gain=switching, boundary_layer=layer)

    def evaluate(self, q, qd, q_d, qd_d, qdd_d, state):
        qd_r, qdd_r, surface = sliding_surface(self.lam, q, qd, q_d, qd_d, qdd_d)
        tau_r = reference_torque(self.model, q, qd, qd_r, qdd_r)
        return tau_r - self.switching_gain * np.clip(surface / self.boundary_layer, -1.0,
                                                     1.0), EMPTY


@dataclass(frozen=True)
@value_type
class AdaptiveSettings:
    """adaptive: Lambda (1/s; None: sqrt(Kp)), K_D (N m s/rad; None: Kd times the diagonal of
    M^ at the start), adaptation gain gamma (kg^2/J; None: DEFAULT_ADAPTATION_GAIN, lowered
    where the regressor's scale needs it: see AdaptiveMass.adaptation_rate) and the initial
    mass estimate (kg)."""

    KEYS: ClassVar[dict[str, Key]] = {
        "lambda": Key("lam", "joints", 1e4, "1/s"),
        "damping": Key("damping", "joints", 1e6, "N m s/rad", minimum=1e-9),
        "adaptation_gain": Key("adaptation_gain", "positive", 1e6, "kg^2/J"),
        "initial_mass_kg": Key("initial_mass_kg", "mass", 1e4, "kg")}
    lam: np.ndarray | None = None
    damping: np.ndarray | None = None
    adaptation_gain: float | None = None
    initial_mass_kg: float = 0.0

    def check(self, context: LawCheck) -> None:
        """Every value is checked by its key's range."""


@dataclass(frozen=True, eq=False)
class AdaptiveMass:
    """Slotine-Li adaptive computed torque estimating the payload mass m^ (kg).

    U = tau_r0 + m^ Y - K_D s, m^' = -gamma Y^T s (zero where it would take m^ below 0);
    Lambda in 1/s, K_D in N m s/rad, gamma in kg^2/J.
    """

    name: ClassVar[str] = "adaptive"
    summary: ClassVar[str] = ("tau_r0 + m^ Y - K_D s, m^' = -gamma Y^T s, m^ >= 0 (Slotine and "
                              "Li 1987): the payload's mass estimated online, its shape known")
    Settings: ClassVar[type] = AdaptiveSettings
    exact_twin: ClassVar[bool] = True
    TUNING: ClassVar[tuple[Tunable, ...]] = (
        NATURAL_FREQUENCY, DAMPING_RATIO,
        Tunable("adaptation_gain", "controller.adaptive.adaptation_gain", "kg^2/J", "log", 1e-2,
                1e4, "kg^2/J, log scale"))
    TUNING_NEEDS_DEFAULT: ClassVar[tuple[str, ...]] = ()
    model: RigidBodyModel  # the payload-free controller model
    unit_model: RigidBodyModel  # the same carrying 1 kg of the load (its shape)
    lam: np.ndarray
    damping: np.ndarray
    adaptation_gain: float
    initial_mass_kg: float

    state_names: ClassVar[tuple[str, ...]] = ("payload_mass_estimate_kg",)

    @staticmethod
    def adaptation_scale(model: RigidBodyModel, unit_model: RigidBodyModel, q: np.ndarray,
                         damping: np.ndarray) -> float:
        """Y^T K_D^-1 Y (J/(kg^2 s)) with Y = G_1(q) - G_0(q), the gravity regressor of the
        payload's mass at q: gamma times it is the estimate's adaptation rate (1/s)."""
        regressor = unit_model.gravity(q) - model.gravity(q)
        return float(np.sum(regressor * regressor / damping))

    @classmethod
    def build(cls, settings: AdaptiveSettings, context: LawContext) -> AdaptiveMass:
        """K_D = Kd diag M^(q_0) and gamma = min(20, 0.2 / (T Y^T K_D^-1 Y)) by default (the
        regressor's scale normalised by the control period); a gamma with T a >= 1 is warned
        (the start pose's linearisation: a sufficient picture, not a bound)."""
        unit_model = context.unit_model()
        damping = (context.kd * context.inertia() if settings.damping is None
                   else np.broadcast_to(settings.damping, context.kp.shape).copy())
        scale = cls.adaptation_scale(context.model, unit_model, context.q_start, damping)
        period = context.control_period
        gamma = settings.adaptation_gain
        if gamma is None:
            gamma = DEFAULT_ADAPTATION_GAIN
            if period * gamma * scale > DEFAULT_ADAPTATION_SHARE:
                gamma = DEFAULT_ADAPTATION_SHARE / (period * scale)
        elif period * gamma * scale >= 1.0:
            warnings.warn(f"controller.adaptive.adaptation_gain: T gamma Y^T K_D^-1 Y = "
                          f"{period:g} s x {gamma:g} kg^2/J x {scale:.4g} J/(kg^2 s) = "
                          f"{period * gamma * scale:.3g} >= 1 at the start pose: the sampled "
                          "estimate overshoots (m~_k+1 = (1 - T a) m~_k); lower gamma",
                          stacklevel=2)
        return cls(model=context.model, unit_model=unit_model,
                   lam=_lambda(settings.lam, context.kp), damping=damping,
                   adaptation_gain=float(gamma), initial_mass_kg=settings.initial_mass_kg)

    def initial_state(self) -> np.ndarray:
        return np.array([self.initial_mass_kg])

    def evaluate(self, q, qd, q_d, qd_d, qdd_d, state):
        qd_r, qdd_r, surface = sliding_surface(self.lam, q, qd, q_d, qd_d, qdd_d)
        tau_r0 = reference_torque(self.model, q, qd, qd_r, qdd_r)
        regressor = reference_torque(self.unit_model, q, qd, qd_r, qdd_r) - tau_r0
        tau = tau_r0 + state[0] * regressor - self.damping * surface
        rate = -self.adaptation_gain * dot(regressor, surface)
        if state[0] <= 0.0 and rate < 0.0:
            rate = 0.0
        return tau, np.array([rate])

    def advance(self, state, rate, dt):
        return np.maximum(state + dt * rate, 0.0)


# -- Riccati laws ------------------------------------------------------------------------------

def error_dynamics(mass: np.ndarray, coriolis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of x = (e, e'): x' = A x + B u with A = [[0, I], [0, -M^-1 C]],
    B = [[0], [M^-1]] (the model docstring's error dynamics)."""
    n = len(mass)
    inverse = np.linalg.inv(mass)
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, n:] = -inverse @ coriolis
    b = np.zeros((2 * n, n))
    b[n:] = inverse
    return a, b


def riccati(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The stabilising solution P of A^T P + P A - P B R^-1 B^T P + Q = 0 (scipy's Schur
    method on the Hamiltonian pencil, balanced; imported here: a run without a Riccati law
    needs no scipy)."""
    import scipy.linalg

    return scipy.linalg.solve_continuous_are(a, b, q, r)


def riccati_residual(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray,
                     p: np.ndarray) -> np.ndarray:
    """A^T P + P A - P B R^-1 B^T P + Q."""
    return a.T @ p + p @ a - p @ b @ np.linalg.solve(r, b.T @ p) + q


def _weight(value: np.ndarray | None, default: np.ndarray) -> np.ndarray:
    """A weight matrix: the default, a diagonal from a vector, or the matrix itself."""
    if value is None:
        return default
    value = np.asarray(value, dtype=float)
    return np.diag(value) if value.ndim == 1 else value.copy()


@dataclass(frozen=True)
@value_type
class RiccatiSettings:
    """lqr and sdre: the state weight Q (on x = (e, e'): 2 dof numbers, a diagonal, or a
    2 dof square matrix; None: diag(Kp^2, max(Kd^2 - 2 Kp, 0))) and the input weight R (on u,
    N m: a number, dof numbers or a dof square matrix; None: diag(M^(q_0))^-2)."""

    KEYS: ClassVar[dict[str, Key]] = {
        "q": Key("q", "state-weight", 1e24, "(the unit of the input weight times (N m)^2)"),
        "r": Key("r", "input-weight", 1e24, "1/(N m)^2")}
    q: np.ndarray | None = None
    r: np.ndarray | None = None

    def check(self, context: LawCheck) -> None:
        """Q symmetric positive semi-definite with its position block (the first dof rows and
        columns) positive definite: the only way (A, Q^1/2) is detectable at rest, i.e. the
        Riccati solution stabilises every joint; R symmetric positive definite."""
        n, law = context.dof, context.law
        for key, value, size in (("q", self.q, 2 * n), ("r", self.r, n)):
            if value is None:
                continue
            matrix = _weight(np.broadcast_to(value, (size,)) if np.ndim(value) == 0 else value,
                             np.eye(size))
            if not np.allclose(matrix, matrix.T, rtol=1e-12, atol=0.0):
                raise LawSettingError(f"{law}.{key}", value.tolist(), "must be symmetric")
            eigenvalues = np.linalg.eigvalsh(matrix)
            if key == "r" and eigenvalues[0] < MIN_INPUT_WEIGHT:
                raise LawSettingError(f"{law}.{key}", value.tolist(), "must be positive "
                                      f"definite, every eigenvalue at least {MIN_INPUT_WEIGHT:g} "
                                      "1/(N m)^2 (the command's cost; R^-1 enters the gain)")
            if key == "q":
                if eigenvalues[0] < -1e-12 * max(abs(eigenvalues[-1]), 1.0):
                    raise LawSettingError(f"{law}.{key}", value.tolist(), "must be positive "
                                          "semi-definite (every eigenvalue >= 0)")
                if np.linalg.eigvalsh(matrix[:n, :n])[0] <= 0:
                    raise LawSettingError(
                        f"{law}.{key}", value.tolist(), "its position block (the first "
                        f"{n} rows and columns, on e) must be positive definite: a joint error "
                        "it does not weight is not detectable at rest, and no Riccati solution "
                        "then stabilises it")

    def weights(self, context: LawContext) -> tuple[np.ndarray, np.ndarray]:
        """(Q, R) with the defaults resolved against the arm and the outer loop."""
        n = len(context.kp)
        default_q = np.diag(np.concatenate([context.kp**2,
                                            np.maximum(context.kd**2 - 2.0 * context.kp, 0.0)]))
        r = self.r
        if r is not None and np.ndim(r) == 0:
            r = np.full(n, float(r))
        elif r is not None and np.size(r) == 1 and n > 1:
            r = np.full(n, float(np.ravel(r)[0]))
        return (_weight(self.q, default_q),
                _weight(r, np.diag(1.0 / context.inertia() ** 2)))


# The Riccati laws are tuned through their default weights, R = diag(M^(q_0))^-2 and
# Q = diag(wn^4, wn^2 (4 zeta^2 - 2)) from the outer loop's wn and zeta: for each decoupled
# joint (M_jj e'' = u) that LQR gain is Kp = wn^2, Kd = 2 zeta wn in 1/s^2, 1/s, so wn is the
# closed-loop bandwidth (held under the same gain ceiling as every law's rates) and zeta its
# damping; Q's velocity weight is >= 0 only for zeta >= 1/sqrt 2, below which every zeta gives
# the same Q (a flat objective), so the box starts there. Two numbers for 2 dof weights plus
# dof input weights: a search differential evolution covers in tens of DLCC searches, each
# point a loop of stated bandwidth. Their own q and r must be left out of [controller.LAW]
# (they would override the weights that wn and zeta set).
RICCATI_TUNING: tuple[Tunable, ...] = (
    NATURAL_FREQUENCY,
    Tunable("damping_ratio", "controller.damping_ratio", "", "linear", 1.0 / np.sqrt(2.0), 2.0,
            "Q's velocity weight wn^2 (4 zeta^2 - 2) >= 0: each decoupled joint's LQR has "
            "zeta >= 1/sqrt 2"))


def start_pose_riccati(settings: RiccatiSettings, context: LawContext, law: str
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(Q, R, B0, P0): the weights and the CARE's solution of the error dynamics at the start
    pose at rest (C = 0), refused (LawSettingError) where their closed loop has a mode beyond
    the Nyquist rate pi / T of the control period (the sampled law cannot hold the loop it
    was designed for) or modes spread by more than MAX_RICCATI_POLE_SPREAD (beyond the
    Riccati solvers' precision: the compiled engine's finds no solution)."""
    n = len(context.kp)
    q_weight, r_weight = settings.weights(context)
    a, b = error_dynamics(context.model.mass_matrix(context.q_start), np.zeros((n, n)))
    p = riccati(a, b, q_weight, r_weight)
    speeds = np.abs(np.linalg.eigvals(a - b @ np.linalg.solve(r_weight, b.T @ p)))
    fastest, slowest = float(speeds.max()), float(speeds.min())
    nyquist = np.pi / context.control_period
    given = "r" if settings.r is not None else "q"
    value = getattr(settings, given)
    value = (np.diag(q_weight) if value is None else np.asarray(value)).tolist()
    default = "" if settings.q is not None else " (Q by default from Kp and Kd)"
    if fastest >= nyquist:
        raise LawSettingError(
            f"{law}.{given}", value, f"the closed loop at the start pose has a mode at "
            f"{fastest:.4g} rad/s{default}, beyond the Nyquist rate pi / T = {nyquist:.4g} "
            f"rad/s (T = {context.control_period:g} s): the sampled law cannot hold it; raise "
            "r or lower q")
    if fastest > MAX_RICCATI_POLE_SPREAD * slowest:
        raise LawSettingError(
            f"{law}.q", np.diag(q_weight).tolist() if settings.q is None else value,
            f"the closed loop at the start pose has modes from {slowest:.3g} to {fastest:.3g} "
            f"rad/s{default}, a ratio above {MAX_RICCATI_POLE_SPREAD:g}: beyond the Riccati "
            "solvers' precision; weight the position errors more against the speed errors")
    return q_weight, r_weight, b, p


def _feedforward(model: RigidBodyModel, q, qd, qd_d, qdd_d) -> np.ndarray:
    """M^(q) qdd_d + C^(q, qd) qd_d + G^(q) (N m)."""
    return reference_torque(model, q, qd, qd_d, qdd_d)


@dataclass(frozen=True, eq=False)
class Lqr(_Stateless):
    """U = M^ qdd_d + C^ qd_d + G^ - K (e, e'), K = R^-1 B0^T P0 from the error dynamics at
    the start pose at rest (see the module docstring); K in N m/rad and N m s/rad."""

    name: ClassVar[str] = "lqr"
    summary: ClassVar[str] = ("M^ qdd_d + C^ qd_d + G^ - K (e, e'), K constant: the Riccati "
                              "gain of the error dynamics at the start pose at rest")
    Settings: ClassVar[type] = RiccatiSettings
    TUNING: ClassVar[tuple[Tunable, ...]] = RICCATI_TUNING
    TUNING_NEEDS_DEFAULT: ClassVar[tuple[str, ...]] = ("q", "r")
    model: RigidBodyModel
    gain: np.ndarray  # (dof, 2 dof)

    @classmethod
    def build(cls, settings: RiccatiSettings, context: LawContext) -> Lqr:
        """K from the CARE at (q_0, qd = 0); weights whose loop the sampler or the solvers
        cannot hold are refused (start_pose_riccati)."""
        _, r_weight, b, p = start_pose_riccati(settings, context, cls.name)
        return cls(model=context.model, gain=np.linalg.solve(r_weight, b.T @ p))

    def evaluate(self, q, qd, q_d, qd_d, qdd_d, state):
        x = np.concatenate([q - q_d, qd - qd_d])
        return _feedforward(self.model, q, qd, qd_d, qdd_d) - matvec(self.gain, x), EMPTY


@dataclass(frozen=True, eq=False)
class Sdre(_Stateless):
    """U = M^ qdd_d + C^ qd_d + G^ - R^-1 B(q)^T P x, P the stabilising CARE solution of the
    error dynamics (A(q, qd), B(q)) at every control sample (see the module docstring).

    The two engines solve the CARE each with its own method (here scipy's Schur method; the
    C++ twin Newton-Kleinman iterations warm-started from the previous sample's P), so the
    SDRE's commands agree to the solvers' precision (about 1e-12 relative), not bit for bit.
    """

    name: ClassVar[str] = "sdre"
    summary: ClassVar[str] = ("M^ qdd_d + C^ qd_d + G^ - R^-1 B(q)^T P x, P the Riccati solution "
                              "of the error dynamics at every control sample")
    Settings: ClassVar[type] = RiccatiSettings
    TUNING: ClassVar[tuple[Tunable, ...]] = RICCATI_TUNING
    TUNING_NEEDS_DEFAULT: ClassVar[tuple[str, ...]] = ("q", "r")
    exact_twin: ClassVar[bool] = False
    model: RigidBodyModel
    state_weight: np.ndarray  # Q (2 dof, 2 dof)
    input_weight: np.ndarray  # R (dof, dof)

    @classmethod
    def build(cls, settings: RiccatiSettings, context: LawContext) -> Sdre:
        """Q and R resolved (and checked at the start pose at rest, as lqr's:
        start_pose_riccati); nothing else is fixed in advance."""
        q_weight, r_weight, _, _ = start_pose_riccati(settings, context, cls.name)
        return cls(model=context.model, state_weight=q_weight, input_weight=r_weight)

    def matrices(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(A(q, qd), B(q)) of the error dynamics on the controller's model."""
        pin_model, data = self.model.model, self.model.data
        return error_dynamics(pin.crba(pin_model, data, q),
                              pin.computeCoriolisMatrix(pin_model, data, q, qd))

    def evaluate(self, q, qd, q_d, qd_d, qdd_d, state):
        a, b = self.matrices(q, qd)
        p = riccati(a, b, self.state_weight, self.input_weight)
        x = np.concatenate([q - q_d, qd - qd_d])
        gain = np.linalg.solve(self.input_weight, b.T @ p)
        return _feedforward(self.model, q, qd, qd_d, qdd_d) - gain @ x, EMPTY


LAWS: Mapping[str, type] = {law.name: law for law in (
    FeedbackLinearization, PdGravity, PidFeedbackLinearization, SlidingMode, AdaptiveMass,
    Lqr, Sdre)}
"""The registry of control laws, by the name a scenario gives `[controller] law`: the only
list (scenario reader, CLI, controllers study, docs and engine tests read it)."""


def default_settings() -> dict[str, Any]:
    """Each law's settings at their defaults, by law name."""
    return {name: law.Settings() for name, law in LAWS.items()}


def law_keys() -> dict[str, tuple[str, ...]]:
    """The keys of each law's own table [controller.LAW], for the laws that have one."""
    return {name: tuple(law.Settings.KEYS) for name, law in LAWS.items() if law.Settings.KEYS}


def settings_fields(settings: Any) -> dict[str, Any]:
    """A settings record's values by attribute."""
    return {f.name: getattr(settings, f.name) for f in fields(settings)}

