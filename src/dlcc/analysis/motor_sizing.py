"""Motor sizing: which motors carry a target payload.

`motor_sizing` answers "which motors carry this load": the smallest common factor on every
joint's stall torque Us (and no-load speed ws, with scale_speed), the factor each joint alone
would need, the DLCC gained when one joint's motor is scaled by a factor, and a physically
derived cross-check: in a run whose motors never saturate, joint j needs a factor of
max over t of its commanded torque over its available torque (Eqs. 22-23).

A motor k times as strong is k times as strong continuously too: where the motors give a
continuous rating (`continuous_torque`), the factor scales it with Us (a motor of the same
family k times larger in torque), so the continuous bound moves with the peak one. The
winding's thermal time constant stays.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, fields
from functools import partial
from pathlib import Path

import numpy as np

from dlcc.analysis.capacity_search import CapacityResult, limited_by_text, scenario_capacity
from dlcc.analysis.evaluation import prepared_for
from dlcc.analysis.executors import ExecutorChoice, SerialExecutor, make_executor
from dlcc.analysis.threshold_search import (
    ThresholdResult,
    _apply,
    _save,
    failure_cause,
    nominal_values,
    threshold,
)
from dlcc.control.motors import MotorLimits
from dlcc.io.output import Figures
from dlcc.io.record import RecordSchema
from dlcc.io.rundir import read_result_json
from dlcc.outcomes import ThresholdStatus
from dlcc.protocol import ResultView, plotted, reports_progress
from dlcc.provenance import KEYS as PROVENANCE_KEYS
from dlcc.provenance import Provenance
from dlcc.records import json_float
from dlcc.schema import check_interval, check_number, check_tolerance
from dlcc.simulation.runner import run
from dlcc.simulation.scenario import Scenario, load_scenario

# motor_sizing.json (the whole sizing, its searches included), then motor_sizing.png.
SCHEMA = RecordSchema(
    record="motor_sizing.json",
    keys=("scenario", "target_kg", "scale_speed", "scale_rating", "gain_factor", "factor",
          "neediest_joint", "joint_factors", "dlcc_gain_kg", "physical", "common",
          "per_joint", "nominal", "gained", *PROVENANCE_KEYS),
    figures=("motor_sizing.png",))
STALL, SPEED = "robot.motors.stall_torque", "robot.motors.no_load_speed"
RATING = "robot.motors.continuous_torque"
MAX_MOTOR_FACTOR = 1e3  # a motor scaled by more (or less than its inverse) is another motor
UNSATURATED_FACTOR = 1000.0  # Us x this: motors that never saturate (physical cross-check)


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


def motor_paths(scale_speed: bool, joint: int | None = None,
                rated: bool = False) -> tuple[str, ...]:
    """The motor paths a factor scales: Us (and ws), and the continuous rating where the
    motors have one (`rated`), of every joint or of one (0-based)."""
    index = "" if joint is None else f"[{joint}]"
    return (STALL + index, *((SPEED + index,) if scale_speed else ()),
            *((RATING + index,) if rated else ()))


def has_rating(scenario: Scenario) -> bool:
    """Whether the scenario's motors give a continuous rating (which a factor then scales)."""
    return prepared_for(scenario).robot.description.motors.continuous_torque is not None


@dataclass(frozen=True, repr=False)
class MotorSizing(ResultView):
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
    scale_rating: bool = False  # the factor scaled the continuous rating too (motors with one)
    provenance: Provenance = field(default_factory=Provenance, compare=False)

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
        """The 1-based joint that needs the largest factor: where a motor bound (peak or
        continuous) binds just below the common factor (else the largest physically derived
        factor)."""
        limit = self.common.limit
        if limit is not None and limit.binding in ("torque", "continuous"):
            return limit.joint
        finite = np.nan_to_num(np.array(self.physical.required), posinf=np.finfo(float).max)
        return int(np.argmax(finite)) + 1

    @property
    def dlcc_gain_kg(self) -> tuple[float | None, ...]:
        """Per joint, the DLCC gained (kg) by scaling its motor alone by gain_factor."""
        base = self.nominal.dlcc_kg
        return tuple(None if g.dlcc_kg is None or base is None else g.dlcc_kg - base
                     for g in self.gained)

    def describe(self, folder: str | Path | None = None) -> str:
        """The findings as `dlcc motor-sizing` prints them: the nominal DLCC, the common
        factor, a table with a row per joint (1-based), the warnings, the folder (if given)."""
        what = ("Us and ws" if self.scale_speed else "Us (ws fixed)") + (
            ", with the continuous rating" if self.scale_rating else "")
        base, common = self.nominal, self.common
        binds = limited_by_text(base.limited_by) or "above the ceiling"
        bound = ("" if base.error_bound_m is None
                 else f"; error bound {1e3 * base.error_bound_m:g} mm")
        lines = [f"{self.scenario}: motor sizing for a {self.target_kg:g} kg target (nominal "
                 f"DLCC {base.dlcc_kg:.3f} kg, {binds}{bound})"]
        if common.status == ThresholdStatus.PASSES_AT_LOW:
            lines.append(f"  the nominal motors already carry it; even {common.low:g} x {what} "
                         "does")
        elif self.factor is None:
            lines.append(f"  no common factor on {what} up to {common.high:g} carries it "
                         f"({failure_cause(common.limit)})")
        else:
            lines.append(f"  common factor on every joint's {what}: {self.factor:.3f}; joint "
                         f"{self.neediest_joint} needs it most")
            lines.append(f"    at {common.below:.3f}: {failure_cause(common.limit)}")
        header = ("joint", "factor alone", "physical factor",
                  f"DLCC gained, motor x {self.gain_factor:g}")
        rows, causes = [], []
        for j, (alone, physical, gain) in enumerate(zip(self.per_joint, self.physical.required,
                                                        self.dlcc_gain_kg, strict=True),
                                                    start=1):
            if alone.threshold is None:
                text = "not alone *"
                causes.append(f"  * joint {j} alone: {failure_cause(alone.limit)}")
            elif alone.status == ThresholdStatus.PASSES_AT_LOW:
                text = f"<= {alone.low:g}"
            else:
                text = f"{alone.threshold:.3f}"
            rows.append((str(j), text, f"{physical:.3f}",
                         "?" if gain is None else f"{gain:+.3f} kg"))
        widths = [max(len(r[i]) for r in (header, *rows)) for i in range(len(header))]
        lines += ["  " + "  ".join(cell.rjust(width) for cell, width in zip(row, widths,
                                                                            strict=True))
                  for row in (header, *rows)]
        lines.append("  factor alone: on that joint's motor, the others nominal; physical "
                     "factor: commanded over")
        lines.append("  available torque along an unsaturated run"
                     + (" (SATURATED)" if self.physical.saturated else ""))
        lines += causes
        searches = [("nominal motors", base), *((f"joint {j}'s motor x {self.gain_factor:g}", g)
                                               for j, g in enumerate(self.gained, start=1))]
        lines += [f"  warning: with the {name} the capacity is not monotone in the payload, so "
                  "a passing target need not mean a DLCC above it"
                  for name, search in searches if search.non_monotonic]
        lines += [f"  warning: {note}" for r in (self.common, *self.per_joint)
                  for note in r.non_monotonic_notes]
        if folder is not None:
            lines.append(f"  outputs in {folder}/")
        return "\n".join(lines)

    def conclusion(self) -> str:
        """The finding in plain words, one paragraph (printed after the table, shown in the
        report): whether the present motors suffice, and what limits, the controller or the
        motors."""
        what = ("stall torque and no-load speed" if self.scale_speed else "stall torque") + (
            " (and continuous rating)" if self.scale_rating else "")
        common, target = self.common, f"{self.target_kg:g} kg"
        failing = ([] if common.limit is None or common.limit.evaluation is None else
                   [name for name, check in common.limit.evaluation.checks if not check.passes])
        if common.status == ThresholdStatus.PASSES_AT_LOW:
            return (f"The present motors suffice: they carry {target}, and so would motors "
                    f"of {common.low:g} times their {what}.")
        if self.factor is None:
            if "torque" in failing:
                return (f"The motors are the limit, and no common factor up to "
                        f"{common.high:g} times their {what} carries {target}: the torque "
                        "bound still fails there.")
            limit = " and ".join(failing) or "the scenario"
            return (f"The controller, not the motors, is the limit: even motors of "
                    f"{common.high:g} times their {what} do not carry {target}, because the "
                    f"{limit} bound fails (stronger motors do not make the controller track "
                    "better: change its gains or let it model the payload).")
        if self.factor <= 1.0:
            return (f"The present motors suffice: motors of {self.factor:.3f} times their "
                    f"{what} on every joint would still carry {target} (joint "
                    f"{self.neediest_joint} needs the most).")
        return (f"The motors are the limit: carrying {target} needs {self.factor:.3f} times "
                f"the present {what} on every joint (joint {self.neediest_joint} needs it "
                "most).")

    def plot(self, ax=None):
        """Bar chart per joint: required factors and the DLCC gained (dlcc.plots)."""
        from dlcc import plots

        return plotted(plots.motor_sizing_figure, self, ax=ax)

    def headline(self) -> dict:
        return {"scenario": self.scenario, "target_kg": self.target_kg,
                "nominal_dlcc_kg": self.nominal.dlcc_kg, "factor": self.factor,
                "neediest_joint": self.neediest_joint}

    def rows(self) -> list[dict]:
        """One row per joint (1-based): the factor its motor alone needs, the physically
        derived one, and the DLCC gained with its motor times gain_factor."""
        return [{"joint": j, "factor_alone": alone, "factor_physical": physical,
                 "dlcc_gain_kg": gain}
                for j, (alone, physical, gain) in enumerate(zip(
                    self.joint_factors, self.physical.required, self.dlcc_gain_kg,
                    strict=True), start=1)]

    def as_dict(self) -> dict:
        return {"scenario": self.scenario, "target_kg": self.target_kg,
                "scale_speed": self.scale_speed, "scale_rating": self.scale_rating,
                "gain_factor": self.gain_factor, "factor": self.factor,
                "neediest_joint": self.neediest_joint,
                "joint_factors": list(self.joint_factors),
                "dlcc_gain_kg": list(self.dlcc_gain_kg),
                "physical": {f.name: getattr(self.physical, f.name)
                             for f in fields(self.physical)},
                "common": self.common.as_dict(),
                "per_joint": [r.as_dict() for r in self.per_joint],
                "nominal": self.nominal.as_dict(),
                "gained": [g.as_dict() for g in self.gained],
                **self.provenance.as_dict()}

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
                required=tuple(json_float(v) for v in physical["required"])),
            scale_rating=bool(data.get("scale_rating", False)),  # absent in older records
            provenance=Provenance.from_dict(data))

    def save(self, folder: str | Path, plots: bool = True) -> list[Path]:
        """motor_sizing.json into folder (written as a unit), then motor_sizing.png (unless
        plots is False)."""
        return _save(folder, SCHEMA, self.as_dict(), self.figures, plots, self.provenance)

    def figures(self) -> Figures:
        """motor_sizing.png: the factors and gains per joint (`plot`)."""
        return [(SCHEMA.figures[0], self.plot)]

    @classmethod
    def load(cls, folder: str | Path) -> MotorSizing:
        """The result a `save` (or `dlcc motor-sizing`) wrote into folder."""
        return cls.from_dict(read_result_json(Path(folder) / SCHEMA.record))


def _call(job: Callable):
    return job()


@reports_progress("search")
def motor_sizing(scenario: Scenario | str, target_kg: float, scale_speed: bool = False,
                 gain_factor: float = 1.25, workers: int = 1, scheduler: str | None = None,
                 executor: ExecutorChoice = "processes", low: float = 0.1, high: float = 10.0,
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
    rated = has_rating(scenario)
    search = partial(threshold, scenario, low=low, high=high, payload_kg=target_kg,
                     spread="factor", tolerance=tolerance)
    jobs = [partial(search, motor_paths(scale_speed, rated=rated)),
            *(partial(search, motor_paths(scale_speed, j, rated)) for j in range(dof)),
            partial(scenario_capacity, scenario, None, SerialExecutor()),
            *(partial(_gained_capacity, scenario, motor_paths(scale_speed, j, rated),
                      gain_factor) for j in range(dof)),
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
        gained=tuple(done[2 + dof + j] for j in range(dof)), physical=done[2 + 2 * dof],
        scale_rating=rated, provenance=Provenance.of(scenario))


def _gained_capacity(scenario: Scenario, paths: tuple[str, ...],
                     factor: float) -> CapacityResult:
    values = [_apply("factor", v, factor) for v in nominal_values(scenario, paths)]
    changed = load_scenario(scenario.file, {**scenario.overrides, **dict(zip(paths, values,
                                                                            strict=True))})
    return scenario_capacity(changed, None, SerialExecutor())
