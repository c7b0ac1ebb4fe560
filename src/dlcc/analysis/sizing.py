"""Design answers by threshold search: the shortest motion, the smallest motors.

`threshold` finds, by bisection, the smallest value of one scenario or robot parameter (a
dotted path, or several linked paths set together) in [low, high] at which a given payload
passes every constraint. It assumes passing is monotone in the parameter (fails below the
threshold, passes above) and evaluates ONE simulation at the target payload per step, not a
whole DLCC search: "the DLCC reaches the target" is "the target payload passes" exactly when
the capacity is monotone in the payload (every lighter load passes too), which the DLCC search
itself flags when it is not (CapacityResult.non_monotonic). A value whose scenario is refused
(for example a motion so fast that the reference leaves a joint's speed limit) counts as
failing, with the loader's reason kept. Optional scan points, evaluated first, let a
non-monotonic response show: a failing value above the smallest passing one is flagged.

`motor_sizing` answers "which motors carry this load": the smallest common factor on every
joint's stall torque Us (and no-load speed ws, with scale_speed), the factor each joint alone
would need, the DLCC gained when one joint's motor is scaled by a factor, and a physically
derived cross-check: in a run whose motors never saturate, joint j needs a factor of
max over t of its commanded torque over its available torque (Eqs. 22-23).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from functools import partial
from pathlib import Path

import numpy as np

from dlcc.analysis.capacity_search import CapacityResult, scenario_capacity
from dlcc.analysis.evaluation import Evaluation, evaluate, prepared_for
from dlcc.analysis.executors import SerialExecutor, make_executor
from dlcc.analysis.study_spec import ParameterTables, apply_spread
from dlcc.control.motors import MotorLimits
from dlcc.errors import InputError, UnreachableError
from dlcc.outcomes import ThresholdStatus
from dlcc.records import json_float
from dlcc.schema import bisection_steps, check_interval, check_number, check_tolerance
from dlcc.simulation.constraints import Constraint
from dlcc.simulation.runner import run
from dlcc.simulation.scenario import Scenario, load_scenario

SPREADS = ("value", "factor")  # the number is the value itself, or times the nominal value
REFUSED = "refused"  # the binding "constraint" of a value whose scenario is refused
DEFAULT_STEPS = 1000  # default tolerance: the search interval / this
MAX_MOTOR_FACTOR = 1e3  # a motor scaled by more (or less than its inverse) is another motor
UNSATURATED_FACTOR = 1000.0  # Us x this: motors that never saturate (physical cross-check)
STALL, SPEED = "robot.motors.stall_torque", "robot.motors.no_load_speed"


@dataclass(frozen=True)
class ThresholdPoint:
    """One evaluated value: the simulation's evaluation, or the reason it was refused."""

    value: float  # the parameter's number (its unit, or times its nominal for "factor")
    evaluation: Evaluation | None  # None: the scenario was refused at this value
    reason: str = ""  # why it was refused

    @property
    def passes(self) -> bool:
        """Every constraint holds (a refused scenario does not pass)."""
        return self.evaluation is not None and all(c.passes for _, c in self.evaluation.checks)

    @property
    def binding(self) -> str | None:
        """The failing constraints ("error", "torque", "error and torque"), "refused", or
        None when it passes."""
        if self.evaluation is None:
            return REFUSED
        failing = [name for name, check in self.evaluation.checks if not check.passes]
        return " and ".join(failing) if failing else None

    @property
    def joint(self) -> int | None:
        """The 1-based joint where the first failing constraint binds."""
        if self.evaluation is None:
            return None
        return next((c.joint for _, c in self.evaluation.checks if not c.passes), None)

    def as_dict(self) -> dict:
        return {"value": self.value, "passes": self.passes, "binding": self.binding,
                "joint": self.joint, "reason": self.reason,
                "evaluation": None if self.evaluation is None else self.evaluation.as_dict()}

    @classmethod
    def from_dict(cls, data: dict) -> ThresholdPoint:
        evaluation = data["evaluation"]
        return cls(value=json_float(data["value"]), reason=data["reason"],
                   evaluation=None if evaluation is None else Evaluation.from_dict(evaluation))


def _tuple(value):
    """Lists (as JSON holds them) as nested tuples, so results compare and hash."""
    return tuple(_tuple(v) for v in value) if isinstance(value, list | tuple) else value


@dataclass(frozen=True)
class ThresholdResult:
    """The smallest passing value of a parameter for a payload, and every evaluation."""

    scenario: str
    paths: tuple[str, ...]  # linked: all set to the same value (or factor)
    spread: str  # "value" or "factor"
    nominal: tuple  # per path, the scenario's value there (a number or nested tuples)
    low: float
    high: float
    tolerance: float
    payload_kg: float
    error_bound_m: float  # the base scenario's (m)
    status: ThresholdStatus
    threshold: float | None  # the smallest passing value found (None: none passes)
    below: float | None  # the largest failing value under it (FOUND: within tolerance)
    evaluations: tuple[ThresholdPoint, ...]  # in the order they were computed
    non_monotonic_notes: tuple[str, ...] = ()

    @property
    def non_monotonic(self) -> bool:
        return bool(self.non_monotonic_notes)

    def point(self, value: float | None) -> ThresholdPoint | None:
        """The evaluation at a value (None if it was not evaluated)."""
        return next((p for p in self.evaluations if p.value == value), None)

    @property
    def limit(self) -> ThresholdPoint | None:
        """What fails just below the threshold (FOUND), or at high (FAILS_AT_HIGH, INVALID)."""
        return self.point(self.high if self.threshold is None else self.below)

    def value_at(self, number: float) -> list:
        """The values set at each path for a number (absolute, also for "factor")."""
        return [_apply(self.spread, nominal, number) for nominal in self.nominal]

    def describe(self) -> str:
        """One paragraph: what was searched and what was found, with what binds."""
        what = (f"{' = '.join(self.paths)}" + (" (factor on nominal)" if self.spread == "factor"
                                               else ""))
        head = (f"{self.scenario}: smallest {what} in [{self.low:g}, {self.high:g}] at which "
                f"{self.payload_kg:g} kg passes every constraint (tolerance {self.tolerance:g}, "
                f"{len(self.evaluations)} simulations): ")
        limit = self.limit
        cause = "" if limit is None else _cause(limit)
        if self.status == ThresholdStatus.FOUND:
            text = f"{self.threshold:.6g}; at {self.below:.6g} it fails: {cause}"
        elif self.status == ThresholdStatus.PASSES_AT_LOW:
            text = f"<= {self.low:g}: it passes over the whole interval"
        elif self.status == ThresholdStatus.FAILS_AT_HIGH:
            text = f"none: it fails even at {self.high:g}: {cause}"
        else:
            text = f"none: the scenario is refused at {self.high:g}: {cause}"
        notes = "".join(f" Warning: {n}." for n in self.non_monotonic_notes)
        return head + text + notes

    def plot(self):
        """Figure of the evaluations against the parameter, the threshold marked."""
        from dlcc import plots

        return plots.threshold_figure(self)

    def as_dict(self) -> dict:
        limit = self.limit
        return {f.name: getattr(self, f.name) for f in fields(self)
                if f.name not in ("evaluations", "paths", "nominal", "non_monotonic_notes")} | {
            "paths": list(self.paths), "nominal": self.nominal,
            "limit_binding": None if limit is None else limit.binding,
            "limit_joint": None if limit is None else limit.joint,
            "non_monotonic": self.non_monotonic,
            "non_monotonic_notes": list(self.non_monotonic_notes),
            "evaluations": [p.as_dict() for p in self.evaluations]}

    @classmethod
    def from_dict(cls, data: dict) -> ThresholdResult:
        return cls(
            scenario=data["scenario"], paths=tuple(data["paths"]), spread=data["spread"],
            nominal=_tuple(data["nominal"]), low=data["low"], high=data["high"],
            tolerance=data["tolerance"], payload_kg=data["payload_kg"],
            error_bound_m=data["error_bound_m"],
            status=ThresholdStatus(data["status"]), threshold=json_float(data["threshold"]),
            below=json_float(data["below"]),
            evaluations=tuple(ThresholdPoint.from_dict(p) for p in data["evaluations"]),
            non_monotonic_notes=tuple(data["non_monotonic_notes"]))

    def save(self, folder: str | Path, plots: bool = True) -> list[Path]:
        """threshold.json into folder (written as a unit), then threshold.png (unless plots
        is False)."""
        return _save(folder, "threshold", self.as_dict(), self.plot, plots)

    @classmethod
    def load(cls, folder: str | Path) -> ThresholdResult:
        """The result a `save` (or `dlcc threshold`) wrote into folder."""
        from dlcc.io.rundir import read_result_json

        return cls.from_dict(read_result_json(Path(folder) / "threshold.json"))


def _cause(point: ThresholdPoint) -> str:
    """What fails at a point: each failing constraint with its joint, or why it was refused."""
    if point.evaluation is None:
        return f"refused ({point.reason})"
    e = point.evaluation
    parts = []
    for name, check in e.checks:
        if check.passes:
            continue
        if name == "error":
            parts.append(f"error bound (max {1e3 * e.max_error_m:.2f} mm; largest joint error "
                         f"on joint {check.joint})")
        elif name == "torque":
            parts.append(f"torque bound (joint {check.joint}, ratio {check.value:.3f})")
        else:
            parts.append(f"{name} bound (joint {check.joint})")
    diverged = "" if e.status == "ok" else " (the run diverged)"
    return (" and ".join(parts) or "passes") + diverged


def _save(folder: str | Path, stem: str, record: dict, plot: Callable,
          plots: bool = True) -> list[Path]:
    """stem.json into folder as a unit, then (with plots) stem.png drawn by plot()."""
    from dlcc.io.output import draw_figures, staged_folder, write_json

    out = Path(folder)
    with staged_folder(out) as stage:
        write_json(stage / f"{stem}.json", record)
    return [out / f"{stem}.json", *(draw_figures(out, [(f"{stem}.png", plot)]) if plots else [])]


def _apply(spread: str, nominal, number: float):
    """The value a number sets at a path of this nominal value (as studies apply it)."""
    return apply_spread(spread, np.asarray(nominal, float), float(number))


def nominal_values(scenario: Scenario, paths: Sequence[str]) -> tuple:
    """The scenario's (and its robot file's) values at dotted paths; InputError naming the
    valid paths most like one the files do not hold."""
    tables = ParameterTables(scenario.file, scenario.overrides, scenario.file)
    found = []
    for path in paths:
        value = tables.value(path)
        try:
            number = np.asarray(value, float)
        except (TypeError, ValueError):
            number = None
        if value is None or number is None or number.dtype != float or isinstance(value, bool):
            raise InputError(scenario.file, "path", path,
                             "holds no number in the scenario or its robot file; valid paths "
                             f"are like: {tables.nearest(path)}")
        found.append(_tuple(number.tolist()))
    return tuple(found)


def evaluate_at(scenario: Scenario, paths: tuple[str, ...], values: tuple, payload_kg: float,
                constraints: Sequence[Constraint] | None, number: float) -> ThresholdPoint:
    """One simulation of the scenario with the paths set to their values for `number`."""
    try:
        changed = load_scenario(scenario.file, {**scenario.overrides, **{
            path: value for path, value in zip(paths, values, strict=True)}})
        evaluation = evaluate(changed, None, payload_kg, constraints)
    except (InputError, UnreachableError) as exc:
        return ThresholdPoint(value=float(number), evaluation=None, reason=str(exc))
    return ThresholdPoint(value=float(number), evaluation=evaluation)


def _non_monotonic(points: Sequence[ThresholdPoint]) -> tuple[str, ...]:
    ordered = sorted(points, key=lambda p: p.value)
    passing = [p.value for p in ordered if p.passes]
    if not passing:
        return ()
    above = [p for p in ordered if p.value > passing[0] and not p.passes]
    if not above:
        return ()
    return (f"{above[0].value:g} fails ({above[0].binding}) although {passing[0]:g} passes: "
            "passing is not monotone in this parameter here",)


def threshold(scenario: Scenario | str, path: str | Sequence[str], low: float, high: float,
              payload_kg: float, spread: str = "value", tolerance: float | None = None,
              constraints: Sequence[Constraint] | None = None, scan: int = 0,
              executor=None, progress: Callable[[int, int], None] | None = None
              ) -> ThresholdResult:
    """The smallest value in [low, high] of the parameter at `path` (linked paths: all set
    alike; spread "factor": times each path's nominal value) at which payload_kg (kg) passes
    every constraint, by bisection to `tolerance` (default (high - low) / 1000).

    `scan` evenly spaced interior values are evaluated first (with low and high, on
    `executor` if given); the bisection then narrows the gap between the smallest passing one
    and the failing one below it.
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    scenario.require_whole_motion("a threshold search")
    paths = (path,) if isinstance(path, str) else tuple(path)
    if not paths:
        raise InputError("threshold", "path", [], "needs at least one dotted path")
    if spread not in SPREADS:
        raise InputError("threshold", "spread", spread, f"must be one of {', '.join(SPREADS)}")
    low, high = check_interval("threshold", "low", low, "high", high)
    payload_kg = check_number("threshold", "payload_kg", payload_kg, minimum=0.0)
    tolerance = check_tolerance("threshold", "tolerance", max(
        (high - low) / DEFAULT_STEPS, 4.0 * math.ulp(max(abs(low), abs(high))))
        if tolerance is None else tolerance, low, high)
    scan = int(check_number("threshold", "scan", scan, minimum=0, maximum=1000))
    nominal = nominal_values(scenario, paths)
    task = partial(_evaluate_number, scenario, paths, nominal, spread, payload_kg, constraints)
    pool = executor or SerialExecutor()
    points: dict[float, ThresholdPoint] = {}
    steps = bisection_steps(low, high, tolerance)
    estimate = scan + steps

    def compute(numbers: list[float]) -> None:
        todo = [n for n in dict.fromkeys(numbers) if n not in points]
        for number, point in zip(todo, pool.map(task, todo), strict=True):
            points[number] = point
            if progress is not None:
                progress(len(points), max(estimate, len(points)))

    first = [high, low, *np.linspace(low, high, scan + 2)[1:-1].tolist()]
    compute(first if executor is not None else [high])  # serially: low only if high passes
    status, found, below = _bracket(points, low, high, tolerance)
    if status is None:
        compute(first)
        status, found, below = _bracket(points, low, high, tolerance)
    for _ in range(steps):  # the tolerance resolves [low, high], so this many suffice
        if status is not None:
            break
        middle = 0.5 * (below + found)
        if not below < middle < found:  # the float spacing reached: the bracket is final
            status = ThresholdStatus.FOUND
            break
        compute([middle])
        status, found, below = _bracket(points, low, high, tolerance)
    if status is None:
        status = ThresholdStatus.FOUND  # narrowed as far as the bound allows
    return ThresholdResult(
        scenario=scenario.name, paths=paths, spread=spread, nominal=nominal, low=low,
        high=high, tolerance=tolerance, payload_kg=payload_kg,
        error_bound_m=scenario.error_bound_m, status=status, threshold=found,
        below=below, evaluations=tuple(points.values()),
        non_monotonic_notes=_non_monotonic(list(points.values())))


def _evaluate_number(scenario: Scenario, paths: tuple[str, ...], nominal: tuple, spread: str,
                     payload_kg: float, constraints, number: float) -> ThresholdPoint:
    values = tuple(_apply(spread, value, number) for value in nominal)
    return evaluate_at(scenario, paths, values, payload_kg, constraints, number)


def _bracket(points: dict[float, ThresholdPoint], low: float, high: float,
             tolerance: float):
    """(status, smallest passing value, largest failing value below it); status None while
    the search must go on (low not yet evaluated, or the gap wider than the tolerance)."""
    top = points[high]
    if not top.passes:
        status = ThresholdStatus.INVALID if top.evaluation is None else \
            ThresholdStatus.FAILS_AT_HIGH
        return status, None, None
    if low not in points:
        return None, high, None
    found = min(v for v, p in points.items() if p.passes)
    if found == low:
        return ThresholdStatus.PASSES_AT_LOW, low, None
    below = max(v for v, p in points.items() if v < found and not p.passes)
    return (ThresholdStatus.FOUND if found - below <= tolerance else None), found, below


# Motor sizing -----------------------------------------------------------------------------


def required_factors(tau: np.ndarray, qd: np.ndarray, motors, scale_speed: bool) -> np.ndarray:
    """Per joint, the smallest factor on Us (and ws, with scale_speed) for which commanded
    torques tau (N m, (N, dof)) at speeds qd (rad/s) stay within the motor bounds.

    Us alone scaled by k scales both bounds by k: k >= the torque use of the nominal motors.
    Us and ws both scaled: U_max = k Us - (Us/ws) w, U_min = -k Us - (Us/ws) w, so
    k >= |tau + (Us/ws) w| / Us.
    """
    limits = MotorLimits.from_motors(motors)
    if scale_speed:
        need = np.abs(tau + limits.slope * qd) / limits.stall_torque
    else:
        need = limits.usage(tau, qd)
    return np.max(need, axis=0)


@dataclass(frozen=True)
class UnsaturatedRun:
    """The physical cross-check: a run at the target with motors scaled by `factor` (Us
    only), and each joint's required factor from its commanded torques."""

    factor: float
    saturated: bool  # should be False: otherwise the commanded torques are not the free ones
    max_error_m: float
    required: tuple[float, ...]  # per joint (may be inf: speed at or beyond ws)


def unsaturated_run(scenario: Scenario, payload_kg: float, scale_speed: bool,
                    factor: float = UNSATURATED_FACTOR) -> UnsaturatedRun:
    """Simulate at payload_kg (kg) with every Us times `factor` and read off each joint's
    required factor on its nominal motor (see required_factors)."""
    (stall,) = nominal_values(scenario, [STALL])
    big = scenario.replace(STALL, (np.asarray(stall) * factor).tolist())
    nominal_motors = prepared_for(scenario).robot.description.motors
    result = run(prepared_for(big), payload_kg=payload_kg)
    need = required_factors(result.tau_command, result.qd, nominal_motors, scale_speed)
    return UnsaturatedRun(factor=factor, saturated=result.metrics.saturated,
                          max_error_m=result.metrics.max_error_m,
                          required=tuple(float(v) for v in need))


def motor_paths(scale_speed: bool, joint: int | None = None) -> tuple[str, ...]:
    """The motor paths a factor scales: Us (and ws), of every joint or of one (0-based)."""
    index = "" if joint is None else f"[{joint}]"
    return (STALL + index, *((SPEED + index,) if scale_speed else ()))


@dataclass(frozen=True)
class MotorSizing:
    """Which motors carry a target payload: the common factor, per-joint factors, the DLCC
    gained per joint by gain_factor, and the physical cross-check."""

    scenario: str
    target_kg: float
    scale_speed: bool
    gain_factor: float
    common: ThresholdResult  # one factor on every joint's motor
    per_joint: tuple[ThresholdResult, ...]  # joint j's motor alone, the others nominal
    nominal: CapacityResult  # the DLCC with the nominal motors
    gained: tuple[CapacityResult, ...]  # joint j's motor times gain_factor
    physical: UnsaturatedRun

    @property
    def factor(self) -> float | None:
        """The smallest common factor that carries the target (None: not up to the maximum)."""
        return self.common.threshold

    @property
    def joint_factors(self) -> tuple[float | None, ...]:
        """Per joint, its factor alone (None: not reachable by this joint alone)."""
        return tuple(r.threshold for r in self.per_joint)

    @property
    def neediest_joint(self) -> int | None:
        """The 1-based joint that needs the largest factor: where the torque bound binds just
        below the common factor (else the largest physically derived factor)."""
        limit = self.common.limit
        if limit is not None and limit.binding == "torque":
            return limit.joint
        finite = np.nan_to_num(np.array(self.physical.required), posinf=np.finfo(float).max)
        return int(np.argmax(finite)) + 1

    @property
    def dlcc_gain_kg(self) -> tuple[float | None, ...]:
        """Per joint, the DLCC gained (kg) by scaling its motor alone by gain_factor."""
        base = self.nominal.dlcc_kg
        return tuple(None if g.dlcc_kg is None or base is None else g.dlcc_kg - base
                     for g in self.gained)

    def describe(self) -> str:
        """The findings in one paragraph."""
        what = "Us and ws" if self.scale_speed else "Us (ws fixed)"
        common = self.common
        if common.status == ThresholdStatus.PASSES_AT_LOW:
            head = (f"the nominal motors already carry it; even {common.low:g} x {what} "
                    "does")
        elif self.factor is None:
            head = (f"no common factor on {what} up to {common.high:g} carries it "
                    f"({_cause(common.limit)})")
        else:
            head = (f"every joint's {what} times {self.factor:.3f} carries it (at "
                    f"{common.below:.3f}: {_cause(common.limit)}); joint {self.neediest_joint} "
                    "needs it most")
        alone = []
        for j, result in enumerate(self.per_joint, start=1):
            if result.threshold is None:
                alone.append(f"{j}: not alone ({_cause(result.limit)})")
            elif result.status == ThresholdStatus.PASSES_AT_LOW:
                alone.append(f"{j}: <= {result.low:g}")
            else:
                alone.append(f"{j}: {result.threshold:.3f}")
        physical = ", ".join(f"{v:.3f}" for v in self.physical.required)
        gains = ", ".join("?" if g is None else f"{g:+.3f}" for g in self.dlcc_gain_kg)
        base = self.nominal
        searches = [("nominal motors", base), *((f"joint {j}'s motor x {self.gain_factor:g}", g)
                                               for j, g in enumerate(self.gained, start=1))]
        notes = "".join(f" Warning: with the {what} the capacity is not monotone in the "
                        "payload, so a passing target need not mean a DLCC above it."
                        for what, search in searches if search.non_monotonic)
        notes += "".join(f" Warning: {n}." for r in (self.common, *self.per_joint)
                         for n in r.non_monotonic_notes)
        return (f"{self.scenario}, target {self.target_kg:g} kg (nominal DLCC "
                f"{base.dlcc_kg:.3f} kg, {base.limited_by or 'above the ceiling'}): {head}. "
                f"Factor per joint alone (others nominal): {'; '.join(alone)}. Physically "
                f"derived per joint (commanded over available torque, unsaturated run"
                f"{', SATURATED' if self.physical.saturated else ''}): {physical}. DLCC "
                f"gained per joint with its motor x {self.gain_factor:g}: {gains} kg.{notes}")

    def plot(self):
        """Bar chart per joint: required factors and the DLCC gained (dlcc.plots)."""
        from dlcc import plots

        return plots.motor_sizing_figure(self)

    def as_dict(self) -> dict:
        return {"scenario": self.scenario, "target_kg": self.target_kg,
                "scale_speed": self.scale_speed, "gain_factor": self.gain_factor,
                "factor": self.factor, "neediest_joint": self.neediest_joint,
                "joint_factors": list(self.joint_factors),
                "dlcc_gain_kg": list(self.dlcc_gain_kg),
                "physical": {f.name: getattr(self.physical, f.name)
                             for f in fields(self.physical)},
                "common": self.common.as_dict(),
                "per_joint": [r.as_dict() for r in self.per_joint],
                "nominal": self.nominal.as_dict(),
                "gained": [g.as_dict() for g in self.gained]}

    @classmethod
    def from_dict(cls, data: dict) -> MotorSizing:
        physical = data["physical"]
        return cls(
            scenario=data["scenario"], target_kg=data["target_kg"],
            scale_speed=data["scale_speed"], gain_factor=data["gain_factor"],
            common=ThresholdResult.from_dict(data["common"]),
            per_joint=tuple(ThresholdResult.from_dict(r) for r in data["per_joint"]),
            nominal=CapacityResult.from_dict(data["nominal"]),
            gained=tuple(CapacityResult.from_dict(g) for g in data["gained"]),
            physical=UnsaturatedRun(
                factor=physical["factor"], saturated=physical["saturated"],
                max_error_m=json_float(physical["max_error_m"]),
                required=tuple(json_float(v) for v in physical["required"])))

    def save(self, folder: str | Path, plots: bool = True) -> list[Path]:
        """motor_sizing.json into folder (written as a unit), then motor_sizing.png (unless
        plots is False)."""
        return _save(folder, "motor_sizing", self.as_dict(), self.plot, plots)

    @classmethod
    def load(cls, folder: str | Path) -> MotorSizing:
        """The result a `save` (or `dlcc motor-sizing`) wrote into folder."""
        from dlcc.io.rundir import read_result_json

        return cls.from_dict(read_result_json(Path(folder) / "motor_sizing.json"))


def _call(job: Callable):
    return job()


def motor_sizing(scenario: Scenario | str, target_kg: float, scale_speed: bool = False,
                 gain_factor: float = 1.25, workers: int = 1, scheduler: str | None = None,
                 executor: str = "processes", low: float = 0.1, high: float = 10.0,
                 tolerance: float = 0.005,
                 progress: Callable[[int, int], None] | None = None) -> MotorSizing:
    """Motor sizing for a target payload (kg): factors in [low, high] on Us (and ws, with
    scale_speed) to `tolerance`, common and per joint, and the DLCC gained per joint by
    gain_factor. The searches run in parallel (each serially in one worker)."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    scenario.require_whole_motion("motor sizing")
    # checked here, not in the workers (whose errors would reach us as other exceptions)
    target_kg = check_number("motor_sizing", "target_kg", target_kg, exclusive_minimum=0.0)
    gain_factor = check_number("motor_sizing", "gain_factor", gain_factor,
                               minimum=1.0 / MAX_MOTOR_FACTOR, maximum=MAX_MOTOR_FACTOR)
    low = check_number("motor_sizing", "low", low, exclusive_minimum=0.0)
    low, high = check_interval("motor_sizing", "low", low, "high", high)
    tolerance = check_tolerance("motor_sizing", "tolerance", tolerance, low, high)
    dof = len(nominal_values(scenario, [STALL])[0])
    search = partial(threshold, scenario, low=low, high=high, payload_kg=target_kg,
                     spread="factor", tolerance=tolerance)
    jobs = [partial(search, motor_paths(scale_speed)),
            *(partial(search, motor_paths(scale_speed, j)) for j in range(dof)),
            partial(scenario_capacity, scenario, None, SerialExecutor()),
            *(partial(_gained_capacity, scenario, scale_speed, gain_factor, j)
              for j in range(dof)),
            partial(unsaturated_run, scenario, target_kg, scale_speed)]
    done: dict[int, object] = {}
    with make_executor(workers, scheduler, executor) as pool:
        for index, outcome in pool.as_completed(_call, jobs):
            done[index] = outcome
            if progress is not None:
                progress(len(done), len(jobs))
    return MotorSizing(
        scenario=scenario.name, target_kg=target_kg, scale_speed=scale_speed,
        gain_factor=gain_factor, common=done[0],
        per_joint=tuple(done[1 + j] for j in range(dof)), nominal=done[1 + dof],
        gained=tuple(done[2 + dof + j] for j in range(dof)), physical=done[2 + 2 * dof])


def _gained_capacity(scenario: Scenario, scale_speed: bool, factor: float,
                     joint: int) -> CapacityResult:
    paths = motor_paths(scale_speed, joint)
    values = [_apply("factor", v, factor) for v in nominal_values(scenario, paths)]
    changed = load_scenario(scenario.file, {**scenario.overrides, **dict(zip(paths, values,
                                                                            strict=True))})
    return scenario_capacity(changed, None, SerialExecutor())
