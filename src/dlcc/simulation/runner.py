"""From a scenario to a simulation result: build robot, reference, plant and controller, run.

`prepare` does the payload-independent work once (robot model, IK of the end points, joint
references along the path), so capacity searches and gain sweeps reuse it; `run` simulates
one payload and gain set; `simulate` is both in one call.
"""

from __future__ import annotations

import pickle
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from dlcc.control.motors import DriveFriction, MotorLimits
from dlcc.control.trajectory import CartesianCircle, JointTable, PointToPoint
from dlcc.dynamics.robot import Robot, load_robot
from dlcc.errors import CompilerUnavailable, GeneratedCacheUnusable, InputError, UnreachableError
from dlcc.io.output import Figures
from dlcc.model.description import (
    RobotDescription,
    WarningCache,
    load_description,
    motor_sources,
)
from dlcc.outcomes import RunStatus
from dlcc.protocol import ResultView, plotted, reports_progress, require_pandas
from dlcc.provenance import Provenance
from dlcc.records import fields_equal
from dlcc.simulation.closedloop import RigidBodyPlant, Trace, run_adaptive, run_fixed_step
from dlcc.simulation.constraints import ErrorBound, TorqueBound
from dlcc.simulation.metrics import Metrics, cartesian_error, compute_metrics
from dlcc.simulation.run_record import (
    RUN_FIGURES,
    from_records,
    payload_shape_record,
    read_simulation,
    simulation_figures,
    timeseries_table,
    write_simulation,
)
from dlcc.simulation.scenario import (
    CircleSpec,
    ControllerSpec,
    Endpoint,
    HoldSpec,
    JointTableSpec,
    PayloadShape,
    Scenario,
    load_scenario,
)
from dlcc.simulation.spec import (
    ClosedLoopSpec,
    Integration,
    Reference,
    build_law,
    controller_model,
    payload_robot,
)


@dataclass(frozen=True)
class Prepared:
    """Payload-independent parts of a scenario, computed once."""

    scenario: Scenario
    robot: Robot  # without payload
    trajectory: PointToPoint | CartesianCircle | JointTable
    reference: Reference
    tool_desired: np.ndarray  # (N, 3) m
    limits: MotorLimits
    goal_position: np.ndarray  # (3,) m: the motion's final target (FK of the goal joints)

    @property
    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """The robot's joint position limits (q_min, q_max), rad."""
        return self.robot.description.q_min, self.robot.description.q_max


@dataclass(frozen=True, eq=False, repr=False)
class SimulationResult(ResultView):
    """One closed-loop run: arrays on the time grid t (s) in SI units, and its metrics."""

    scenario: str
    robot: str  # bundled name or path
    payload_kg: float
    error_bound_m: float
    goal_position: np.ndarray  # (3,) m
    status: RunStatus
    message: str
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_d: np.ndarray
    qd_d: np.ndarray
    tau_command: np.ndarray
    tau_applied: np.ndarray
    tau_min: np.ndarray
    tau_max: np.ndarray
    tool_position: np.ndarray
    tool_position_desired: np.ndarray
    metrics: Metrics
    robot_overrides: dict = field(default_factory=dict)  # dotted paths set in the robot file
    law: str = "fl"  # the control law (dlcc.control.laws)
    # (N, k): the law's own state behind each step's command, named by law_state_names
    law_state: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    law_state_names: tuple[str, ...] = ()
    # the load's shape (centre of mass, inertia per kg) carried at payload_kg
    payload_shape: PayloadShape = field(default_factory=PayloadShape)
    # where it came from (not compared: not what it is); its law is always `law`
    provenance: Provenance = field(default_factory=Provenance, compare=False)

    __eq__ = fields_equal

    def __post_init__(self) -> None:
        if self.provenance.law != self.law:
            object.__setattr__(self, "provenance", replace(self.provenance, law=self.law))

    def save(self, folder: str | Path, plots: bool = True) -> list[Path]:
        """summary.json and timeseries.csv (every array, exactly) into folder as a unit, then
        the four figures (unless plots is False)."""
        return write_simulation(self, Path(folder), plots=plots)

    def figures(self) -> Figures:
        """The figures `save` draws: (file name, a callable drawing it)."""
        return simulation_figures(self)

    @classmethod
    def load(cls, folder: str | Path) -> SimulationResult:
        """The result a `save` (or `dlcc simulate`) wrote into folder."""
        return read_simulation(cls, folder)

    def as_dict(self) -> dict:
        """The whole run as JSON-ready data: the summary record (summary.json) and every time
        series by its timeseries.csv column name."""
        return {**self.summary(), "timeseries": {k: v.tolist() for k, v in self.columns().items()}}

    @classmethod
    def from_dict(cls, data: dict) -> SimulationResult:
        """The run back from its `as_dict` record."""
        series = data.get("timeseries")
        if not isinstance(series, dict) or not series:
            raise InputError("record", "timeseries", type(series).__name__,
                             "must map timeseries.csv column names to lists of numbers")
        header = list(series)
        table = np.column_stack([np.asarray(series[name], dtype=float) for name in header])
        return from_records(cls, data, table, header, "record", "record")

    def robot_model(self) -> Robot:
        """The simulated robot with this run's payload, its shape included (for FK, dynamics,
        animations): the run's plant model."""
        return payload_robot(load_robot(self.robot, overrides=self.robot_overrides),
                             self.payload_shape, self.payload_kg)

    def columns(self) -> dict[str, np.ndarray]:
        """The time series as named columns (units in the names), as in timeseries.csv."""
        header, table = timeseries_table(self)
        return {name: table[:, i] for i, name in enumerate(header)}

    @property
    def tracking_error(self) -> np.ndarray:
        """Eq. 24: e(t), the Cartesian distance (m) of the tool from its desired point."""
        return cartesian_error(self.tool_position, self.tool_position_desired)

    @property
    def within_error_bound(self) -> bool:
        return ErrorBound(self.error_bound_m).check(self).passes

    @property
    def within_torque_bound(self) -> bool:
        return TorqueBound().check(self).passes

    def plot(self, kind: str = "tracking_error", ax=None):
        """A matplotlib Figure of the run: tracking_error, path_3d, joint_torques or
        joint_angles (dlcc.plots; matplotlib is imported only here), into `ax` if given (the
        single-axes figures)."""
        from dlcc import plots

        if kind not in RUN_FIGURES:
            raise InputError("plot", "kind", kind, f"must be one of {', '.join(RUN_FIGURES)}")
        return plotted(getattr(plots, kind), self, ax=ax)

    def headline(self) -> dict:
        m = self.metrics
        return {"scenario": self.scenario, "law": self.law, "payload_kg": self.payload_kg,
                "status": self.status, "max_error_m": m.max_error_m,
                "error_bound_m": self.error_bound_m, "max_torque_ratio": m.max_torque_ratio,
                "within_error_bound": self.within_error_bound,
                "within_torque_bound": self.within_torque_bound, "duration_s": float(self.t[-1])}

    def to_pandas(self):
        """The time series as a DataFrame: the columns of timeseries.csv (units in the
        names), one row per time step; needs pandas."""
        return require_pandas().DataFrame(self.columns())

    def run_lines(self, scenario: Scenario | None = None) -> list[str]:
        """What the run covered (of `scenario`'s motion and hold, where given) and one
        pass/fail line per constraint (and divergence), as `dlcc simulate` prints them."""
        from dlcc.simulation.constraints import paper_constraints

        m = self.metrics
        partial = scenario is not None and scenario.partial
        if scenario is None:
            lines = [f"  simulated 0 to {self.t[-1]:g} s"]
            if self.status != RunStatus.OK:
                lines = [f"  {self.message}: simulated {self.t[-1]:g} s"]
        else:
            span = (f"the whole {scenario.motion_s:g} s motion"
                    + (f" and {scenario.hold_after_s:g} s held after it"
                       if scenario.hold_after_s else ""))
            if partial:
                span = (f"PARTIAL: until_s = {scenario.duration:g} s of the "
                        f"{scenario.motion_s:g} s motion")
            lines = [f"  simulated 0 to {self.t[-1]:g} s ({span})"]
            if self.status != RunStatus.OK:  # how far it got, of what
                asked = (f"the {scenario.duration:g} s asked (until_s) of the "
                         f"{scenario.motion_s:g} s motion" if partial
                         else f"the {scenario.motion_s:g} s motion"
                         + (f" and the {scenario.hold_after_s:g} s hold"
                            if scenario.hold_after_s else ""))
                lines = [f"  {self.message}: simulated {self.t[-1]:g} s of {asked}"]
        if partial:
            lines.append("    so the verdicts below cover only that part of the motion")
        for constraint in paper_constraints(self.error_bound_m):
            check = constraint.check(self)
            verdict = "pass" if check.passes else "FAIL"
            if constraint.name == "error":
                lines.append(f"  error bound {1e3 * constraint.bound_m:g} mm: {verdict} (max "
                             f"error {1e3 * m.max_error_m:.3f} mm at {m.max_error_time_s:.3f} "
                             f"s, largest joint-angle error on joint {check.joint};")
                lines.append(f"    final {1e3 * m.final_error_m:.3f} mm, RMS "
                             f"{1e3 * m.rms_error_m:.3f} mm)")
            elif constraint.name == "torque":
                lines.append(f"  torque bound (torque / available torque <= 1): {verdict} "
                             f"(max {m.max_torque_ratio:.3f} on joint {check.joint} at "
                             f"{check.time_s:.3f} s)")
                if m.saturated:
                    lines.append(f"    beyond the bound for {m.saturated_time_s:.3f} s on "
                                 f"joint(s) {', '.join(map(str, m.saturated_joints))}")
            else:
                lines.append(f"  {constraint.name} bound {constraint.bound:g}: {verdict} "
                             f"(value {check.value:.4g}, joint {check.joint} at "
                             f"{check.time_s:.3f} s)")
        lines.append("  divergence: " + ("none (pass)" if self.status == RunStatus.OK
                                         else f"FAIL ({self.status}, see above)"))
        return lines

    def verdict_text(self, scenario: Scenario | None = None) -> str:
        """"pass" if the run met every constraint, else "FAIL (names)"; "of a PARTIAL run"
        where `scenario` (if given) ended the run before the motion."""
        from dlcc.simulation.constraints import paper_constraints

        failed = [c.name for c in paper_constraints(self.error_bound_m)
                  if not c.check(self).passes]
        if self.status != RunStatus.OK:
            failed.append("diverged")
        verdict = "pass" if not failed else f"FAIL ({', '.join(failed)})"
        return verdict + (" of a PARTIAL run" if scenario is not None and scenario.partial
                          else "")

    def conclusion(self) -> str:
        """The run's finding in plain words, one paragraph (printed after its numbers)."""
        m = self.metrics
        if str(self.status) != "ok":
            return (f"The run diverged ({self.message}) at {self.t[-1]:.3f} s: no bound is "
                    "judged.")
        fails = [name for name, ok in (("error", self.within_error_bound),
                                       ("torque", self.within_torque_bound)) if not ok]
        verdict = (f"fails its {' and '.join(fails)} bound" if fails
                   else "stays within its error and torque bounds")
        return (f"Carrying {self.payload_kg:g} kg, the arm {verdict}: the largest Cartesian "
                f"error is {1e3 * m.max_error_m:.3f} mm at t = {m.max_error_time_s:.3f} s "
                f"(bound {1e3 * self.error_bound_m:g} mm), the largest torque "
                f"{m.max_torque_ratio:.3f} x the available torque on joint "
                f"{m.max_torque_ratio_joint} at t = {m.max_torque_ratio_time_s:.3f} s.")

    def describe(self, folder: str | Path | None = None,
                 scenario: Scenario | None = None) -> str:
        """The run's findings as `dlcc simulate` prints them: verdict, what it covered (of
        `scenario`, where given), each constraint, a left joint limit, and the folder."""
        m = self.metrics
        lines = [f"{self.scenario}: payload {self.payload_kg:g} kg, verdict "
                 f"{self.verdict_text(scenario)}", *self.run_lines(scenario)]
        if m.left_position_limits:
            j = m.position_limit_joint
            lines.append(f"  warning: the simulated arm left its position limits: joint {j} "
                         f"by {m.position_limit_excess_rad[j - 1]:.4g} rad at t = "
                         f"{m.position_limit_time_s:.3f} s (dlcc's plant does not enforce "
                         "joint limits; the MuJoCo plant does, as a soft constraint)")
        if folder is not None:
            lines.append(f"  outputs in {folder}/")
        return "\n".join(lines)

    def summary(self) -> dict:
        """The run's headline numbers (JSON-ready); the payload's shape where it has one."""
        shape = payload_shape_record(self.payload_shape)
        return {
            "scenario": self.scenario,
            "robot": self.robot,
            "robot_overrides": self.robot_overrides,
            "law": self.law,
            "law_state_names": list(self.law_state_names),
            "status": self.status,
            "message": self.message,
            "payload_kg": self.payload_kg,
            **({} if shape is None else {"payload_shape": shape}),
            "goal_position_m": self.goal_position.tolist(),
            "final_distance_to_goal_m": float(
                np.linalg.norm(self.tool_position[-1] - self.goal_position)),
            "error_bound_m": self.error_bound_m,
            "within_error_bound": self.within_error_bound,
            "within_torque_bound": self.within_torque_bound,
            "duration_s": float(self.t[-1]),
            "left_position_limits": self.metrics.left_position_limits,
            **self.metrics.as_dict(),
            **self.provenance.as_dict(),  # its "law" is the run's own
        }


def _endpoint_q(robot: Robot, end: Endpoint, name: str, scenario: Scenario) -> np.ndarray:
    if end.q is not None:
        return end.q
    try:
        return robot.ik(end.position, q_seed=end.seed)
    except UnreachableError as exc:
        raise InputError(scenario.file, f"trajectory.{name}.position", end.position.tolist(),
                         str(exc)) from None


def build_trajectory(robot: Robot, scenario: Scenario
                     ) -> PointToPoint | CartesianCircle | JointTable:
    """The desired motion of a scenario (IK of Cartesian end points where needed)."""
    spec = scenario.trajectory
    if isinstance(spec, JointTableSpec):  # checked when the scenario was loaded
        return JointTable(t=spec.t, q=spec.q, qd=spec.qd, qdd=spec.qdd)
    if isinstance(spec, CircleSpec):
        return CartesianCircle(
            robot=robot, centre=spec.centre, radius=spec.radius, normal=spec.normal,
            period=spec.period, duration=scenario.motion_s,
            orientation=robot.fk(spec.orientation_q)[:3, :3], q_seed=spec.orientation_q,
            start_angle=spec.start_angle, ramp_time=spec.ramp_time,
            singularity_condition=spec.singularity_condition)
    if isinstance(spec, HoldSpec):  # a motion to itself: q_d constant, rates exactly zero
        pose = _endpoint_q(robot, spec.at, "at", scenario)
        return PointToPoint(q_start=pose, q_goal=pose, duration=spec.duration)
    return PointToPoint(
        q_start=_endpoint_q(robot, spec.start, "start", scenario),
        q_goal=_endpoint_q(robot, spec.goal, "goal", scenario),
        duration=spec.duration, kind=spec.profile, blend=spec.blend)


def check_reference_limits(robot: Robot, reference: Reference, scenario: Scenario) -> None:
    """InputError unless the joint reference stays inside the position and speed limits."""
    description = robot.description
    margin = 1e-9  # rad, rad/s: IK solutions are projected onto the limits themselves
    checks = (("position", reference.q, description.q_min - margin, description.q_max + margin,
               "rad"),
              ("speed", reference.qd, -description.qd_max * (1 + 1e-9),
               description.qd_max * (1 + 1e-9), "rad/s"))
    for what, values, low, high, unit in checks:
        outside = (values < low) | (values > high)
        if outside.any():
            sample, joint = divmod(int(np.argmax(outside)), values.shape[1])
            lo, hi = ((description.q_min[joint], description.q_max[joint])
                      if what == "position"
                      else (-description.qd_max[joint], description.qd_max[joint]))
            raise InputError(
                scenario.file, "trajectory", f"joint {joint + 1} {what} "
                f"{values[sample, joint]:.6g} {unit} at t = {reference.t[sample]:.4g} s",
                f"the reference leaves joint {joint + 1}'s {what} limits [{lo:.6g}, {hi:.6g}] "
                f"{unit} of robot {description.name}; dlcc refuses to simulate it")


def reference_tool_path(robot: Robot, q: np.ndarray, scenario: Scenario) -> np.ndarray:
    """The tool positions (N, 3) m of the joint reference q (N, dof): by the generated
    library of the robot's geometry where the scenario runs on it (engine "generated" or
    "auto" on the compiled loop: its own tool_position, Pinocchio's forward kinematics to
    round-off, in C), else (or where that library cannot be had) by Pinocchio's."""
    if scenario.engine in ("auto", "generated") and scenario.compiled_allowed:
        from dlcc.dynamics.generated import tool_positions

        try:
            return tool_positions(robot, q)
        except (CompilerUnavailable, GeneratedCacheUnusable):
            pass  # the run says so (or runs on the library dynamics)
    return robot.tool_positions(q)


PREPARED_CACHE_SIZE = 16  # prepared scenarios kept (a study's points are others each)
_PREPARED = WarningCache(PREPARED_CACHE_SIZE)


def prepare(scenario: Scenario | str, check_limits: bool = True) -> Prepared:
    """Robot, trajectory and sampled references of a scenario (payload-independent); unless
    check_limits is False (the optimal-control DLCC, which does not follow the scenario's own
    motion), InputError where the reference leaves a joint's position or speed limits.

    Remembered: preparing an equal scenario again, on a robot whose files hold the same bytes
    (see load_description), returns the same Prepared (and says its warnings again)."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    description = load_description(scenario.robot, scenario.robot_overrides)
    # The scenario by its pickled bytes (exact, and its hash and equality cannot fail: a
    # scenario's own equality compares arrays and dicts of them, and an exception or an
    # inconsistent answer inside the cache's dictionary left it broken); the description by
    # identity: the parse cache gives the same object for the same bytes.
    try:
        key = (pickle.dumps(scenario, protocol=pickle.HIGHEST_PROTOCOL), bool(check_limits),
               id(description))
    except (pickle.PicklingError, TypeError, AttributeError):  # a value built in code
        return _prepare(scenario, description, check_limits)
    prepared, described = _PREPARED.get(
        key, lambda: (_prepare(scenario, description, check_limits), description))
    return prepared if described is description else _prepare(scenario, description,
                                                              check_limits)


def _prepare(scenario: Scenario, description: RobotDescription,
             check_limits: bool) -> Prepared:
    """prepare without its cache."""
    robot = load_robot(description)
    trajectory = build_trajectory(robot, scenario)
    steps = int(round(scenario.duration / scenario.step))
    t = np.linspace(0.0, scenario.duration, steps + 1)
    try:
        reference = Reference.from_trajectory(trajectory, t)
    except UnreachableError as exc:
        raise InputError(scenario.file, "trajectory", "circle", str(exc)) from None
    if check_limits:
        check_reference_limits(robot, reference, scenario)
    tool_desired = reference_tool_path(robot, reference.q, scenario)
    goal = (robot.tool_position(trajectory.q_goal)
            if isinstance(trajectory, PointToPoint | JointTable) else tool_desired[-1])
    return Prepared(scenario=scenario, robot=robot, trajectory=trajectory,
                    reference=reference, tool_desired=tool_desired,
                    limits=MotorLimits.from_motors(robot.description.motors), goal_position=goal)


def payload_of(scenario: Scenario, payload_kg: float | None) -> float:
    """The payload a run carries (kg): the one asked for, or the scenario's."""
    return scenario.payload_kg if payload_kg is None else float(payload_kg)


def closed_loop_spec(prepared: Prepared, payload_kg: float | None = None,
                     controller: ControllerSpec | None = None) -> ClosedLoopSpec:
    """The resolved closed loop of a prepared scenario at a payload (kg; default the
    scenario's), optionally under another controller spec (default the scenario's)."""
    scenario = prepared.scenario
    payload = payload_of(scenario, payload_kg)
    controller = controller or scenario.controller
    reference = prepared.reference
    q0 = reference.q[0] + (scenario.initial_joint_offset
                           if scenario.initial_joint_offset is not None else 0.0)
    load = scenario.load.at(payload)
    model = controller_model(prepared.robot, controller, load)
    friction = DriveFriction.from_motors(prepared.robot.description.motors,
                                         scenario.plant.friction_speed_scale)
    plant_model = payload_robot(prepared.robot, load)
    if friction is not None and scenario.integrator == "rk4":
        stiff = friction.stiff_joint(np.diag(plant_model.mass_matrix(q0)), scenario.step)
        if stiff is not None:
            joint, needed = stiff
            raise InputError(scenario.file, "plant.friction_speed_scale",
                             friction.speed_scale, f"joint {joint + 1}'s Coulomb friction "
                             f"{friction.coulomb[joint]:g} N m over this smooth-sign scale is "
                             f"too stiff for step = {scenario.step:g} s: use at least "
                             f"{needed:.3g} rad/s (or a shorter step)")
    return ClosedLoopSpec(
        plant_model=plant_model,
        plant=scenario.plant, limits=prepared.limits,
        law=build_law(controller, model, prepared.limits, reference.q[0], load.shape,
                      scenario.step * scenario.control_every, scenario.file, friction,
                      reference.q),
        reference=reference, trajectory=prepared.trajectory,
        integration=Integration(
            integrator=scenario.integrator, step=scenario.step,
            control_every=scenario.control_every,
            delay_samples=scenario.control_delay_samples,
            speed_limit=scenario.speed_limit_factor * prepared.robot.description.qd_max),
        sensors=scenario.sensors, q0=q0, qd0=np.zeros(prepared.robot.dof), friction=friction)


def python_plant(spec: ClosedLoopSpec):
    """The plant object the Python fixed-step loop steps: dlcc's rigid-body plant or MuJoCo."""
    plant = spec.plant
    if plant.kind == "mujoco":
        from dlcc.simulation.mujoco_plant import (
            MujocoPlant,  # only MuJoCo runs pay for importing it
        )

        model = spec.plant_model
        armature = model.model.armature + (0.0 if plant.armature is None else plant.armature)
        viscous, coulomb = mujoco_friction(spec)
        return MujocoPlant(model, spec.limits, timestep=spec.integration.step,
                           viscous=viscous, coulomb=coulomb, armature=armature)
    return RigidBodyPlant(spec.plant_model, spec.limits, spec.friction)


def mujoco_friction(spec: ClosedLoopSpec) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The MuJoCo plant's joint damping (N m s/rad) and frictionloss (N m): the drives' own
    friction (the motors file's) plus the [plant] table's deviations from it."""
    def total(drive: np.ndarray | None, deviation: np.ndarray | None) -> np.ndarray | None:
        if drive is None or deviation is None:
            return drive if deviation is None else deviation
        return drive + deviation

    drive = spec.friction
    return (total(None if drive is None else drive.viscous, spec.plant.viscous_friction),
            total(None if drive is None else drive.coulomb, spec.plant.coulomb_friction))


def on_kernel(spec: ClosedLoopSpec, engine: str) -> bool:
    """Whether run_spec runs the spec on the compiled kernel (fixed-step on a compiled
    engine), whose module then measures the run too."""
    return spec.integration.integrator != "adaptive" and engine in ("auto", "generated",
                                                                     "compiled")


def run_spec(spec: ClosedLoopSpec, engine: str,
             progress: Callable[[int, int], None] | None = None) -> Trace:
    """Simulate a resolved closed loop on an engine: "generated" or "compiled" (the compiled
    loop on generated or on Pinocchio's library dynamics), "python" (its twin), or "auto"
    (generated, or compiled where no C compiler is at hand). Adaptive integration always runs
    in Python."""
    if not on_kernel(spec, engine):
        return (run_adaptive(spec) if spec.integration.integrator == "adaptive"
                else run_fixed_step(spec, python_plant(spec), progress=progress))
    from dlcc.simulation.kernel import run_compiled

    return run_compiled(spec, progress=progress, dynamics=engine)


def run(prepared: Prepared, payload_kg: float | None = None,
        controller: ControllerSpec | None = None,
        progress: Callable[[int, int], None] | None = None) -> SimulationResult:
    """Simulate a prepared scenario with a payload (kg; default the scenario's), optionally
    under another controller spec.

    `progress(steps_done, steps_total)` is called now and then during fixed-step runs.
    """
    scenario = prepared.scenario
    spec = closed_loop_spec(prepared, payload_kg, controller)
    engine = scenario.loop_engine  # InputError where the choice does not fit the scenario
    trace = run_spec(spec, engine, progress)
    reference = prepared.reference
    payload = payload_of(scenario, payload_kg)
    plant_model = spec.plant_model
    n = trace.samples
    tool = (trace.tool_position if trace.tool_position is not None
            else plant_model.tool_positions(trace.q))
    tool_desired = prepared.tool_desired[:n]
    tau_min, tau_max = prepared.limits.bounds(trace.qd)
    measure = compute_metrics  # the Python twin, where the run did not need the kernel
    if on_kernel(spec, engine):
        from dlcc.simulation.kernel import compiled_metrics as measure
    metrics = measure(trace.t, trace.q, reference.q[:n], trace.qd, trace.tau_command, tool,
                      tool_desired, prepared.limits, prepared.position_limits)
    return SimulationResult(
        scenario=scenario.name, robot=scenario.robot, robot_overrides=scenario.robot_overrides,
        payload_kg=payload, payload_shape=scenario.payload, law=spec.law.name,
        error_bound_m=scenario.error_bound_m, goal_position=prepared.goal_position,
        status=trace.status, message=trace.message, t=trace.t, q=trace.q, qd=trace.qd,
        q_d=reference.q[:n], qd_d=reference.qd[:n], tau_command=trace.tau_command,
        tau_applied=trace.tau_applied, tau_min=tau_min, tau_max=tau_max, tool_position=tool,
        tool_position_desired=tool_desired, metrics=metrics,
        law_state=trace.law_state, law_state_names=tuple(spec.law.state_names))


@reports_progress("step")
def simulate(scenario: Scenario | str,
             progress: Callable[[int, int], None] | None = None) -> SimulationResult:
    """Load (if given a name or path), prepare and simulate a scenario."""
    prepared = prepare(scenario)
    result = run(prepared, progress=progress)
    robot = prepared.robot.description  # the scenario's: no second look-up of the robot
    return replace(result, provenance=Provenance.of(
        prepared.scenario, result.law, assumptions=robot.assumptions,
        motors=motor_sources(robot.motors, robot.armature)))


def load_run(run_dir: str | Path) -> SimulationResult:
    """Read summary.json and timeseries.csv of a simulate output folder."""
    return read_simulation(SimulationResult, run_dir)
