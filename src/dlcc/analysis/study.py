"""Running a study: every point (and the nominal scenario) computed independently on an
executor, each outcome recorded as it finishes, summarised at the end.

A point is a DLCC search (run serially inside one worker: the points are the parallel unit)
or one simulation. A point that cannot be computed is an outcome, not a crash: "invalid" when
its scenario or robot is refused (a Monte Carlo sample with a negative mass, a non-PSD inertia;
redrawn first if the study says so), "unreachable" when its motion cannot be built (IK finds
no solution, the reference leaves the joint limits), "diverged" or "zero" as the simulation
or search ends, and "error" for anything unforeseen (its message kept). Outcomes depend only
on the point, so any executor and worker count gives the same points; with an output folder
each outcome is appended to points.csv at once and `resume` skips the points already there.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from dlcc.analysis.capacity_search import scenario_capacity
from dlcc.analysis.evaluation import evaluate, prepared_for
from dlcc.analysis.executors import SerialExecutor, make_executor
from dlcc.analysis.sizing import MotorSizing, motor_sizing
from dlcc.analysis.study_spec import (
    StudyPoint,
    StudySpec,
    load_study,
    monte_carlo_point,
    study_files,
    study_points,
)
from dlcc.control.trajectory import PointToPoint
from dlcc.errors import InputError, KernelUnavailable, UnreachableError
from dlcc.outcomes import PointStatus, SearchStatus, StudyStatus
from dlcc.records import value_type
from dlcc.simulation.constraints import Constraint, paper_constraints
from dlcc.simulation.scenario import load_scenario

NOMINAL_INDEX = -1  # the base scenario itself, computed with the points
QUANTILES = (0.05, 0.50, 0.95)
# the outcomes that carry measures to summarise (a capacity, or a run that ended)
COMPUTED = frozenset({PointStatus.FOUND, PointStatus.ZERO, PointStatus.ABOVE_CEILING,
                      PointStatus.OK, PointStatus.DIVERGED})
_SEARCH_STATUS = {SearchStatus.FOUND: PointStatus.FOUND, SearchStatus.ZERO: PointStatus.ZERO,
                  SearchStatus.ABOVE_CEILING: PointStatus.ABOVE_CEILING}


def measure_columns(compute: str, constraint_names: Sequence[str]) -> list[str]:
    """The points.csv columns of a point's outcome, for a study's compute kind."""
    if compute == "capacity":
        return ["dlcc_kg", "limited_by", *(f"capacity_{c}_kg" for c in constraint_names),
                "binding_joint", "binding_time_s", "non_monotonic", "ceiling_kg"]
    return ["max_error_m", "max_error_time_s", "max_torque_ratio", "max_torque_ratio_joint",
            "saturated", *(f"passes_{c}" for c in constraint_names)]


@dataclass(frozen=True)
@value_type
class PointResult:
    """The outcome of one study point: its numbers (StudySpec.columns() order), status,
    measures (measure_columns), draws used (Monte Carlo) and why it failed, if it did."""

    index: int
    status: PointStatus
    numbers: tuple[float, ...]
    measures: dict[str, Any]
    attempts: int = 1
    varied: str = ""
    reason: str = ""

    @property
    def computed(self) -> bool:
        """Whether the point has a result to summarise (a capacity, or a finished run)."""
        return self.status in COMPUTED


def compute_point(spec: StudySpec, constraints: Sequence[Constraint] | None,
                  item: StudyPoint | int) -> PointResult:
    """Compute one point: a StudyPoint, or a Monte Carlo sample index (drawn, and redrawn
    while its scenario is refused if the study says so)."""
    attempts = 0
    while True:
        point = item if isinstance(item, StudyPoint) else monte_carlo_point(spec, item, attempts)
        attempts += 1
        try:
            scenario = load_scenario(spec.scenario, {**spec.fixed, **point.overrides})
            break
        except InputError as exc:
            if isinstance(item, StudyPoint) or spec.invalid == "report" \
                    or attempts > spec.max_redraws:
                note = f" (after {attempts} draws)" if attempts > 1 else ""
                return _failed(point, PointStatus.INVALID, f"{exc}{note}", attempts)
    names = [c.name for c in constraints or paper_constraints(scenario.error_bound_m)]
    try:
        if spec.singularity_condition is not None:
            near = _near_singularity(scenario, spec.singularity_condition)
            if near:
                return _failed(point, PointStatus.SINGULAR, near, attempts)
        if spec.compute == "capacity":
            result = scenario_capacity(scenario, None, SerialExecutor(), None, constraints)
            return _capacity_point(point, result, names, attempts)
        evaluation = evaluate(scenario, None, scenario.payload_kg, constraints)
    except KernelUnavailable:
        raise  # the installation, not the point: stop the study
    except (InputError, UnreachableError) as exc:
        return _failed(point, PointStatus.UNREACHABLE, str(exc), attempts)
    except Exception as exc:  # one odd point must not end a study of thousands
        return _failed(point, PointStatus.ERROR, f"{type(exc).__name__}: {exc}", attempts)
    measures = {"max_error_m": evaluation.max_error_m,
                "max_error_time_s": evaluation.max_error_time_s,
                "max_torque_ratio": evaluation.max_torque_ratio,
                "max_torque_ratio_joint": evaluation.max_torque_ratio_joint,
                "saturated": evaluation.saturated,
                **{f"passes_{c}": evaluation.passes(c) for c in names}}
    status = PointStatus(evaluation.status)
    return PointResult(index=point.index, status=status, numbers=point.numbers,
                       measures=measures, attempts=attempts, varied=point.varied,
                       reason="the simulation diverged" if status == PointStatus.DIVERGED
                       else "")


def _near_singularity(scenario, threshold: float) -> str:
    """Why the motion's start or goal is near a singularity (cond(J) > threshold), or ""."""
    prepared = prepared_for(scenario)
    trajectory, robot = prepared.trajectory, prepared.robot
    if not isinstance(trajectory, PointToPoint):
        return ""  # a circle checks its own path (CircleSpec.singularity_condition)
    for end, q in (("start", trajectory.q_start), ("goal", trajectory.q_goal)):
        condition = float(np.linalg.cond(robot.jacobian(q)))
        if condition > threshold:
            return (f"the motion's {end} is near a singularity: Jacobian condition number "
                    f"{condition:.3g} > {threshold:g}")
    return ""


def _capacity_point(point: StudyPoint, result, names: list[str], attempts: int) -> PointResult:
    binding = result.binding
    measures = {"dlcc_kg": result.dlcc_kg, "limited_by": result.limited_by or "",
                **{f"capacity_{c}_kg": result.capacity_under(c).capacity_kg for c in names},
                "binding_joint": binding.joint if binding else None,
                "binding_time_s": binding.time_s if binding else None,
                "non_monotonic": result.non_monotonic, "ceiling_kg": result.ceiling_kg}
    reason = ""
    if result.status == SearchStatus.ZERO:
        failing = [c for c in names if result.capacity_under(c).status == SearchStatus.ZERO]
        diverged = result.evaluations and result.evaluations[-1].status != "ok"
        reason = (f"fails unloaded under the {' and '.join(failing)} bound"
                  + ("; the unloaded run diverged" if diverged else ""))
    elif result.status == SearchStatus.ABOVE_CEILING:
        reason = f"passes up to the search ceiling {result.ceiling_kg:g} kg"
    return PointResult(index=point.index, status=_SEARCH_STATUS[result.status],
                       numbers=point.numbers, measures=measures, attempts=attempts,
                       varied=point.varied, reason=reason)


def _failed(point: StudyPoint, status: PointStatus, reason: str, attempts: int) -> PointResult:
    return PointResult(index=point.index, status=status, numbers=point.numbers, measures={},
                       attempts=attempts, varied=point.varied, reason=reason)


def nominal_point(spec: StudySpec) -> StudyPoint:
    """The base scenario as a point (numbers: each parameter's neutral value)."""
    numbers = tuple(p.neutral for p in spec.parameters for _ in p.columns())
    return StudyPoint(index=NOMINAL_INDEX, numbers=numbers, overrides={})


@dataclass(frozen=True)
@value_type
class StudyResult:
    """A study's spec, its nominal outcome, the outcome of every finished point (by index)
    and whether it ran to the end."""

    spec: StudySpec
    status: StudyStatus
    nominal: PointResult | None
    points: tuple[PointResult, ...]
    constraint_names: tuple[str, ...] = ("error", "torque")

    @property
    def measure(self) -> str:
        """The headline measure: the DLCC (kg) or, for simulations, the largest error (m)."""
        return "dlcc_kg" if self.spec.compute == "capacity" else "max_error_m"

    def values(self, measure: str | None = None) -> np.ndarray:
        """A measure over the computed points, in index order (NaN where a point has none)."""
        key = measure or self.measure
        return np.array([np.nan if not p.computed or p.measures.get(key) is None
                         else float(p.measures[key]) for p in self.points])

    def summary(self) -> dict:
        """Summary statistics (see dlcc.analysis.study.summarise)."""
        return summarise(self)

    def point_scenario(self, index: int):
        """The scenario of point `index` (its redraws replayed), or the nominal for -1."""
        if index == NOMINAL_INDEX:
            return self.spec.base_scenario()
        point = next(p for p in self.points if p.index == index)
        if self.spec.kind == "monte-carlo":
            drawn = monte_carlo_point(self.spec, index, point.attempts - 1)
        else:
            drawn = study_points(self.spec)[index]
        return load_scenario(self.spec.scenario, {**self.spec.fixed, **drawn.overrides})

    def plot(self):
        """The study's figure (dlcc.plots.study_figure), or None for a grid of 3+ parameters."""
        from dlcc import plots

        return plots.study_figure(self)

    def save(self, folder: str | Path, plots: bool = True) -> list[Path]:
        """study.json and points.csv into folder (written as a unit), then the figure (unless
        plots is False)."""
        from dlcc.io.study_folder import write_study

        return write_study(self, Path(folder), plots=plots)

    @classmethod
    def load(cls, folder: str | Path) -> StudyResult:
        """The result a `save` (or `dlcc study`) wrote into folder."""
        from dlcc.io.study_folder import read_study

        return read_study(Path(folder))


def _stats(values: np.ndarray) -> dict:
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return {"count": 0}
    quantiles = np.quantile(finite, QUANTILES)
    # in units of the largest magnitude, so values near the float maximum (1e308) do not
    # overflow the sums (a standard deviation beyond it is reported as inf)
    scale = float(np.max(np.abs(finite))) or 1.0
    with np.errstate(over="ignore"):
        mean = float(np.mean(finite / scale) * scale)
        std = float(np.std(finite / scale, ddof=1) * scale) if finite.size > 1 else 0.0
    return {"count": int(finite.size), "mean": mean, "std": std,
            "min": float(np.min(finite)), "max": float(np.max(finite)),
            **{f"q{round(q * 100):02d}": float(v) for q, v in zip(QUANTILES, quantiles,
                                                                  strict=True)}}


def summarise(result: StudyResult) -> dict:
    """Counts by status, statistics of the headline measure and of each constraint's
    capacity (mean, std, min, max, 5/50/95 % quantiles; `at_ceiling` counts the points whose
    value is the search ceiling, a lower bound only), and by kind: for Monte Carlo the
    share of points limited by each constraint, for sensitivity the parameters ranked by
    their effect, for a grid the best and worst points."""
    spec, points = result.spec, result.points
    statuses = {s.value: sum(p.status == s for p in points) for s in PointStatus}
    summary: dict[str, Any] = {
        "points": len(points), "of": spec.point_count,
        "by_status": {k: v for k, v in statuses.items() if v},
        result.measure: _stats(result.values())}
    if spec.compute == "capacity":
        ceiling = result.values("ceiling_kg")
        for key in (result.measure, *(f"capacity_{c}_kg" for c in result.constraint_names)):
            values = result.values(key)
            summary[key] = {**_stats(values),  # a value at the ceiling is only a lower bound
                            "at_ceiling": int(np.sum(values >= ceiling))}
        limited = [p.measures.get("limited_by") or "none (above ceiling)" for p in points
                   if p.computed]
        summary["limited_by_share"] = {name: limited.count(name) / len(limited)
                                       for name in sorted(set(limited))} if limited else {}
    nominal = result.nominal
    nominal_value = (None if nominal is None or not nominal.computed
                     else nominal.measures.get(result.measure))
    summary["nominal"] = nominal_value
    if spec.kind == "sensitivity":
        summary["ranking"] = _ranking(result, nominal_value)
    elif spec.kind == "grid":
        values = result.values()
        if np.any(np.isfinite(values)):
            best, worst = int(np.nanargmax(values)), int(np.nanargmin(values))
            summary["best"] = {"index": points[best].index, result.measure: values[best],
                               **spec.labelled(points[best].numbers)}
            summary["worst"] = {"index": points[worst].index, result.measure: values[worst],
                                **spec.labelled(points[worst].numbers)}
    return summary


def _ranking(result: StudyResult, nominal: float | None) -> list[dict]:
    """Sensitivity: per parameter its low and high outcome, their change from the nominal and
    the normalised sensitivity (relative change of the outcome per relative change of the
    parameter, for factor spreads), largest effect first."""
    by_side = {p.varied: p for p in result.points}
    columns = result.spec.columns()
    rows = []
    for parameter in result.spec.parameters:
        low, high = by_side.get(f"{parameter.name} low"), by_side.get(f"{parameter.name} high")
        value = {}
        for side, point in (("low", low), ("high", high)):
            ok = point is not None and point.computed
            value[side] = float(point.measures[result.measure]) if ok else None
        changes = [abs(v - nominal) for v in value.values() if v is not None
                   and nominal is not None]
        row = {"parameter": parameter.name, "low": value["low"], "high": value["high"],
               "effect": max(changes) if changes else None}
        if (parameter.spread == "factor" and nominal and value["low"] is not None
                and value["high"] is not None and low is not None and high is not None):
            column = columns.index(parameter.name)  # this parameter's number, not the first's
            span = high.numbers[column] - low.numbers[column]
            if span:
                row["elasticity"] = (value["high"] - value["low"]) / nominal / span
        rows.append(row)
    return sorted(rows, key=lambda r: -1.0 if r["effect"] is None else r["effect"],
                  reverse=True)


def _items(spec: StudySpec) -> list[StudyPoint | int]:
    return (list(range(spec.samples)) if spec.kind == "monte-carlo" else study_points(spec))


def run_study(spec: StudySpec | str | Path, workers: int = 1, scheduler: str | None = None,
              executor: str = "processes", out: str | Path | None = None, resume: bool = False,
              progress: Callable[[int, int], None] | None = None,
              constraints: Sequence[Constraint] | None = None,
              plots: bool = True) -> StudyResult | MotorSizing:
    """Compute a study (spec, bundled name or file) on local processes or threads, or Dask.

    `progress(done, total)` counts the points this call computes (the nominal among them).
    A motor-sizing study returns its dlcc.analysis.sizing.MotorSizing instead.

    With `out`, every finished point is appended to out/points.csv at once and the complete
    result written there at the end, its figure last (none with plots=False); `resume`
    continues the study already in out (its spec must be unchanged), computing only the points
    it lacks. Ctrl-C stops the study, keeps every finished point and returns a result with
    status "interrupted".
    """
    if not isinstance(spec, StudySpec):
        spec = load_study(spec)
    if spec.kind == "motor-sizing":
        return _motor_sizing(spec, workers, scheduler, executor, out, resume, progress, plots)
    if resume and out is None:
        raise InputError("study", "resume", True, "needs an output folder to resume from")
    names = tuple(c.name for c in constraints) if constraints else ("error", "torque")
    log = None
    if out is not None:
        from dlcc.io.study_folder import StudyLog

        log = StudyLog(Path(out), spec, names, resume)
    done: dict[int, PointResult] = dict(log.finished) if log else {}
    items = [nominal_point(spec), *_items(spec)]
    todo = [item for item in items
            if (item.index if isinstance(item, StudyPoint) else item) not in done]
    task = partial(compute_point, spec, constraints)
    status = StudyStatus.COMPLETE
    try:
        with make_executor(workers, scheduler, executor) as pool:
            if progress is not None:  # this run's points only, so its rate and ETA are true
                progress(0, len(todo))
            for finished, (_, outcome) in enumerate(pool.as_completed(task, todo), 1):
                done[outcome.index] = outcome
                if log is not None:
                    log.append(outcome)
                if progress is not None:
                    progress(finished, len(todo))
    except KeyboardInterrupt:
        status = StudyStatus.INTERRUPTED
    result = StudyResult(spec=spec, status=status, nominal=done.pop(NOMINAL_INDEX, None),
                         points=tuple(done[i] for i in sorted(done)), constraint_names=names)
    if log is not None:
        log.close(result, plots=plots)
    return result


def _motor_sizing(spec: StudySpec, workers: int, scheduler: str | None, executor: str,
                  out: str | Path | None, resume: bool, progress,
                  plots: bool = True) -> MotorSizing:
    """A motor-sizing study: one answer (written to out), not a table of points."""
    if resume:
        raise InputError(spec.file, "type", spec.kind, "a motor-sizing study is one answer of "
                         "a few dozen simulations; run it again instead of --resume")
    if out is not None:  # before the work: a folder dlcc may replace, none of the inputs
        from dlcc.io.output import check_output_folder

        check_output_folder(Path(out), inputs=study_files(spec))
    try:
        result = motor_sizing(spec.base_scenario(), workers=workers, scheduler=scheduler,
                              executor=executor, progress=progress, **spec.sizing)
    except InputError as exc:
        if exc.source != "motor_sizing":
            raise
        raise InputError(spec.file, f"motor_sizing.{exc.field}", exc.value, exc.rule) from None
    if out is not None:
        result.save(out, plots=plots)
    return result


study = run_study  # dlcc.study(...)
