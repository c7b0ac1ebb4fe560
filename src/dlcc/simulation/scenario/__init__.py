"""Scenarios: what to simulate, as a validated TOML file (the CLI and Python API take the same).

A scenario names the robot and its true payload, the controller (its model of the payload and
its gains), the desired motion, the simulation settings, the error bound, and optional plant,
sensor, capacity-search and trade-off settings. Unknown keys are refused, so a misspelled key
never passes silently. Lengths in m, angles in rad, times in s, masses in kg.

The package: `types` (the dataclasses and limits), `overrides` (the --set mechanics),
`validation` (the tables' rules); here the Scenario itself and its loader.
"""

from __future__ import annotations

import os
import pickle
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from dlcc.errors import InputError
from dlcc.model.description import WarningCache, robot_files
from dlcc.model.payload import PayloadShape, ShapedPayload
from dlcc.records import value_type
from dlcc.schema import (
    apply_overrides,
    bundled_descriptions,
    read_toml,
    resolve_bundled,
)
from dlcc.schema.files import MAX_CSV_BYTES, MAX_TOML_BYTES, MAX_URDF_BYTES, file_digest
from dlcc.simulation.scenario.overrides import _as_word, _names_override, parse_override
from dlcc.simulation.scenario.types import (
    COMPILED_ENGINES,
    CONTROL_LAWS,
    CONTROLLER_MODELS,
    DEFAULT_SWITCHING_SHARE,
    ENGINES,
    INTEGRATORS,
    LAW_BOUNDS,
    LAW_KEYS,
    MAX_COARSE_STEPS,
    MAX_DAMPING_RATIO,
    MAX_LAW_RATE,
    MAX_MOTION_S,
    MAX_NAME_LENGTH,
    MAX_OVERRIDE_LENGTH,
    MAX_PAYLOAD_EXTENT_M,
    MAX_SENSOR_ANGLE_RAD,
    MAX_SENSOR_SPEED_RAD_S,
    MAX_STEPS,
    MAX_TRADEOFF_POINTS,
    MIN_RESOLUTION_KG,
    PLANTS,
    REMOVED_DURATION,
    ROBOT_PREFIX,
    TRAJECTORIES,
    AdaptiveSpec,
    CapacitySpec,
    CircleSpec,
    ControllerSpec,
    DutySpec,
    Endpoint,
    HoldSpec,
    JointTableSpec,
    PidSpec,
    PlantSpec,
    PointToPointSpec,
    SlidingModeSpec,
    TradeoffSpec,
    motion_duration,
)
from dlcc.simulation.scenario.validation import scenario_fields
from dlcc.simulation.sensors import Sensors

__all__ = [
    "AdaptiveSpec", "COMPILED_ENGINES", "CONTROLLER_MODELS", "CONTROL_LAWS", "CapacitySpec",
    "CircleSpec", "ControllerSpec", "DEFAULT_SWITCHING_SHARE", "DutySpec", "ENGINES",
    "Endpoint", "HoldSpec",
    "INTEGRATORS", "JointTableSpec", "LAW_BOUNDS", "LAW_KEYS", "MAX_COARSE_STEPS",
    "MAX_DAMPING_RATIO", "MAX_LAW_RATE", "MAX_MOTION_S", "MAX_NAME_LENGTH", "MAX_OVERRIDE_LENGTH",
    "MAX_PAYLOAD_EXTENT_M", "MAX_SENSOR_ANGLE_RAD", "MAX_SENSOR_SPEED_RAD_S", "MAX_STEPS",
    "MAX_TRADEOFF_POINTS", "MIN_RESOLUTION_KG", "PLANTS", "PayloadShape", "PidSpec", "PlantSpec",
    "PointToPointSpec", "REMOVED_DURATION", "ROBOT_PREFIX", "Scenario", "ShapedPayload",
    "SlidingModeSpec", "TRAJECTORIES", "TradeoffSpec", "apply_overrides", "bundled_scenarios",
    "load_scenario", "motion_duration", "parse_override", "parse_scenario",
    "resolve_scenario_path", "scenario_fields", "scenario_files",
]


@dataclass(frozen=True)
@value_type
class Scenario:
    name: str
    description: str
    robot: str  # bundled name or resolved path
    payload_kg: float
    # s simulated: the motion (motion_s), then hold_after_s; or until until_s (a partial run)
    duration: float
    step: float  # s, the largest step <= the requested one that divides the duration
    control_every: int
    integrator: str
    error_bound_m: float
    controller: ControllerSpec
    trajectory: PointToPointSpec | CircleSpec | HoldSpec | JointTableSpec
    plant: PlantSpec = field(default_factory=PlantSpec)
    duty: DutySpec = field(default_factory=DutySpec)  # the continuous rating's duty cycle
    sensors: Sensors = field(default_factory=Sensors)
    control_delay_samples: int = 0
    initial_joint_offset: np.ndarray | None = None
    speed_limit_factor: float = 3.0  # divergence: |qd| above this times the joint speed limit
    capacity: CapacitySpec = field(default_factory=CapacitySpec)
    tradeoff: TradeoffSpec = field(default_factory=TradeoffSpec)
    engine: str = "auto"  # fixed-step loop: one of ENGINES
    payload: PayloadShape = field(default_factory=PayloadShape)  # payload_kg is its mass
    file: str = "<memory>"
    # dotted key -> value, as loaded: how it was made, not what it is (left out of equality)
    overrides: dict[str, Any] = field(default_factory=dict, compare=False)
    # the robot-file paths set (without "robot."): part of what the scenario is, since the
    # robot is named by file, so two arms from one file differ only here
    robot_overrides: dict[str, Any] = field(default_factory=dict)
    hold_after_s: float = 0.0  # s simulated after the motion ends, the arm held at its end
    until_s: float | None = None  # s: the run asked to stop here, maybe before the motion ends

    @property
    def load(self) -> ShapedPayload:
        """The true payload as one value: payload_kg of the [payload] table's shape."""
        return ShapedPayload(self.payload_kg, self.payload)

    @property
    def motion_s(self) -> float:
        """The desired motion's length (s): see motion_duration."""
        return motion_duration(self.trajectory)

    @property
    def partial(self) -> bool:
        """True if the simulation ends before the motion does (until_s, or a duration set
        in Python): its numbers describe only the start of the motion."""
        return self.duration < self.motion_s * (1.0 - 1e-12)

    def require_whole_motion(self, what: str) -> None:
        """InputError if this is a partial run: `what` (a capacity search, ...) judges a
        payload by the whole motion."""
        if self.partial:
            asked = (f"until_s = {self.until_s:g} s" if self.until_s is not None
                     else f"a duration of {self.duration:g} s")
            raise InputError(self.file, "until_s", self.until_s if self.until_s is not None
                             else self.duration,
                             f"{asked} ends the simulation before the motion "
                             f"({self.motion_s:g} s); {what} judges the whole motion: remove "
                             "until_s (or shorten the motion itself, e.g. trajectory.duration)")

    @property
    def robot_assumptions(self) -> tuple[str, ...]:
        """What dlcc assumed rather than read about this scenario's robot (e.g. motors from a
        URDF's limits), as sentences; () for a robot file that gives everything."""
        from dlcc.model.description import robot_assumptions

        return tuple(robot_assumptions(self.robot, self.robot_overrides))

    @property
    def robot_motor_sources(self) -> tuple[str, ...]:
        """Where this scenario's robot's joint-side drive values came from (given, the
        datasheet's conversion, a URDF limit), one line per quantity."""
        from dlcc.model.description import robot_motor_sources

        return robot_motor_sources(self.robot, self.robot_overrides)

    @property
    def compiled_allowed(self) -> bool:
        """The compiled loop covers fixed-step RK4 on dlcc's own plant."""
        return self.integrator == "rk4" and self.plant.kind == "dlcc"

    @property
    def loop_engine(self) -> str:
        """The engine that runs this scenario: "auto" (generated, or compiled where no C
        compiler is at hand), "generated", "compiled" or "python" (InputError where the
        scenario asks for a compiled engine it cannot run on)."""
        if self.engine == "auto":
            return "auto" if self.compiled_allowed else "python"
        if self.engine in COMPILED_ENGINES and not self.compiled_allowed:
            raise InputError(self.file, "engine", self.engine, 'the compiled loop runs '
                             'integrator = "rk4" on the dlcc plant; use engine = "auto" or '
                             '"python" here')
        return self.engine

    def replace(self, path: str, value: Any) -> Scenario:
        """A copy with the parameter at a dotted path changed, validated as its file is.

        Paths are the file's keys ("trajectory.duration", "controller.natural_frequency"),
        or "robot." and a path into the robot file ("robot.links[4].armature",
        "robot.motors.stall_torque"). The scenario is re-read from its file with its
        overrides and this one, so every rule and message of the loader applies.
        """
        if self.file == "<memory>":
            raise InputError("scenario", "path", path, "replace needs a scenario loaded from a "
                             "file (load_scenario); this one was built in memory")
        if load_scenario(self.file, self.overrides) != self:
            raise InputError(self.file, "path", path, "this scenario was changed in Python "
                             "after loading (dataclasses.replace), so its file and overrides "
                             "no longer describe it: change it with replace() or overrides")
        return load_scenario(self.file, {**self.overrides, path: value})

    def with_payload(self, payload_kg: float) -> Scenario:
        """The same scenario with another true payload (kg), recorded as an override."""
        return replace(self, payload_kg=float(payload_kg),
                       overrides={**self.overrides, "payload_kg": float(payload_kg)})

    def with_gains(self, kp: np.ndarray, kd: np.ndarray) -> Scenario:
        """The same scenario with other controller gains (recorded as kp, kd overrides)."""
        kp, kd = np.asarray(kp, float), np.asarray(kd, float)
        gains = {"controller.natural_frequency": None, "controller.damping_ratio": None,
                 "controller.kp": kp.tolist(), "controller.kd": kd.tolist()}
        return replace(self, controller=replace(self.controller, kp=kp, kd=kd),
                       overrides={**self.overrides, **gains})


def bundled_scenarios() -> dict[str, str]:
    """Bundled scenario names with their one-line descriptions."""
    return bundled_descriptions("dlcc.scenarios")


def resolve_scenario_path(name_or_path: str | Path) -> Path:
    """Path of a bundled scenario by name, or of a scenario file given by path."""
    return resolve_bundled("dlcc.scenarios", "scenario", name_or_path)


def scenario_files(scenario: Scenario) -> tuple[Path, ...]:
    """Every file a scenario was read from: the scenario file, its robot's files and a joint
    table its trajectory follows."""
    own = () if scenario.file == "<memory>" else (Path(scenario.file),)
    table = ((Path(scenario.trajectory.file),)
             if isinstance(scenario.trajectory, JointTableSpec) else ())
    return own + robot_files(scenario.robot, scenario.robot_overrides) + table


LOADED_CACHE_SIZE = 32  # scenarios kept parsed (working folder, path, overrides, content)
_LOADED = WarningCache(LOADED_CACHE_SIZE)
# the largest file a scenario reads: its TOML, a robot's TOML, URDF and motors, a joint table
_MAX_READ_BYTES = max(MAX_TOML_BYTES, MAX_URDF_BYTES, MAX_CSV_BYTES)


def _digest(path: str | Path, max_bytes: int = _MAX_READ_BYTES) -> bytes | None:
    """SHA-256 of a file a scenario reads (schema's file_digest, up to the largest it reads)."""
    return file_digest(path, max_bytes)


def _read_files(scenario: Scenario) -> tuple[tuple[str, bytes | None], ...]:
    """What a scenario's parse read besides its own file, by path and content: the robot's
    files and a joint table (scenario_files), and the relative names (the robot, a URDF arm's
    motors file) that a file appearing beside the scenario would take over."""
    named = [scenario.robot, scenario.robot_overrides.get("motors")]
    shadows = tuple(Path(scenario.file).parent / name for name in named
                    if isinstance(name, str) and name.endswith((".toml", ".urdf"))
                    and not Path(name).is_absolute())
    return tuple((str(path), _digest(path)) for path in scenario_files(scenario)[1:] + shadows)


def load_scenario(name_or_path: str | Path,
                  overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Load and validate a scenario by bundled name or path.

    `overrides` maps dotted keys to values, e.g. {"payload_kg": 0.5,
    "controller.natural_frequency": 20.0}; they are set in the file's table before it is
    validated, so the file's rules apply to them, and they are kept in `Scenario.overrides`.

    Parsed once per working folder, path, overrides and content: a later call whose files
    (the scenario's, its robot's, a joint table) hold the same bytes (SHA-256) returns the
    same (immutable) scenario and repeats its warnings; an edited file is parsed again.
    """
    path = resolve_scenario_path(name_or_path)
    overrides = dict(overrides or {})
    try:
        key = (os.getcwd(), str(path), _digest(path, MAX_TOML_BYTES),
               pickle.dumps(sorted(overrides.items()), protocol=pickle.HIGHEST_PROTOCOL))
    except (InputError, OSError, TypeError, ValueError, AttributeError, pickle.PicklingError):
        return _load_with_words(path, overrides)  # the parse says what is wrong, if anything

    def parsed() -> tuple[Scenario, tuple | None]:
        scenario = _load_with_words(path, overrides)
        try:
            return scenario, _read_files(scenario)
        except (InputError, OSError):  # a file gone meanwhile: checked again next time
            return scenario, None

    scenario, read = _LOADED.get(key, parsed)
    if read is None:
        return _load_with_words(path, overrides)
    try:  # the same files (their paths resolved once: bundled ones stay where they are)
        now = tuple((file, _digest(file)) for file, _ in read)
    except (InputError, OSError):
        return _load_with_words(path, overrides)
    if now == read:
        return scenario
    # a robot file or joint table edited since: parsed again, and remembered as it is now
    return _LOADED.get((key, now), parsed)[0]


def _load_with_words(path: Path, overrides: dict[str, Any]) -> Scenario:
    """load_scenario without its cache: a bare word given for a string field is retried as
    that string."""
    for _ in range(len(overrides)):
        try:
            return _load_scenario(path, overrides)
        except InputError as exc:  # a bare word read as TOML where the field wants a string
            key = next((k for k, v in overrides.items() if _as_word(v) is not None
                        and exc.field in (k, k.removeprefix(ROBOT_PREFIX))
                        and exc.rule == "must be a string"), None)
            if key is None:
                raise
            overrides[key] = _as_word(overrides[key])
    return _load_scenario(path, overrides)


def _load_scenario(path: Path, overrides: dict[str, Any]) -> Scenario:
    own = {k: v for k, v in overrides.items() if not k.startswith(ROBOT_PREFIX)}
    robot = {k[len(ROBOT_PREFIX):]: v.tolist() if isinstance(v, np.ndarray) else v
             for k, v in overrides.items() if k.startswith(ROBOT_PREFIX)}  # lists compare
    try:
        scenario = parse_scenario(apply_overrides(read_toml(path), own, path), path, robot)
    except InputError as exc:
        named = [k for k in overrides if _names_override(exc.field, k)
                 or (k.startswith(ROBOT_PREFIX) and _names_override(exc.field,
                                                                    k[len(ROBOT_PREFIX):]))]
        if not named:
            raise
        shown = ", ".join(f"{k} = {overrides[k]!r}" for k in named)
        raise InputError(f"{exc.source} with override {shown}", exc.field, exc.value,
                         exc.rule) from None
    return replace(scenario, overrides=overrides)  # robot_overrides: parse_scenario's


def parse_scenario(data: dict, source: str | Path,
                   robot_overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Validate a scenario table (as read from TOML); robot_overrides are dotted paths into
    the robot file (e.g. {"links[4].armature": 0.1}), validated with it. A [robot] table's
    entries (a URDF arm's tip, locked_joints, motors; tool, links, motors values as --set
    robot.... sets them) join them, beneath them, in Scenario.robot_overrides."""
    fields, root = scenario_fields(data, source, robot_overrides, Scenario)
    scenario = Scenario(**fields)
    scenario.loop_engine  # noqa: B018 (validates the engine against integrator and plant)
    root.finish()
    return scenario
