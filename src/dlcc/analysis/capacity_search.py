"""Dynamic load carrying capacity (DLCC): the heaviest payload meeting both constraints.

Constraints over the whole motion (dlcc.simulation.constraints; the paper's two by default): (a) the
Cartesian error of Eq. 24 stays within the bound; (b) every joint's commanded torque stays
within its speed-dependent motor bounds (Eqs. 22-23). The search knows constraints only by their
name, bound and checks, so further ones need no change here.

Search (as the paper, then refined): payloads live on a grid of `resolution_kg`. Starting at
`start_kg`, the payload is raised by `step_kg` until a constraint fails, then by doubling steps
until the other fails too (or the ceiling is reached); each constraint's first failing
interval is then bisected on the grid
until it is one resolution wide. So the capacity c passed when simulated and c + resolution
failed. Below the first scan point, payload 0 is tried. Monotonicity is not assumed: every
evaluation is recorded and the result is flagged when a larger payload passed a constraint
that a smaller one failed.

Evaluations run through an executor (serial, local processes, Dask). With more workers the scan
and the bisection evaluate ahead speculatively (the bisection along the path a linear
interpolation of the metric predicts), but only the points the serial search visits are used
and recorded, in the serial order, so every executor gives the identical result.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path

from dlcc.analysis.evaluation import Evaluation, evaluate
from dlcc.analysis.executors import make_executor
from dlcc.outcomes import SearchStatus
from dlcc.records import json_float
from dlcc.simulation.constraints import Constraint, ErrorBound, paper_constraints
from dlcc.simulation.scenario import CapacitySpec, ControllerSpec, Scenario, load_scenario


@dataclass(frozen=True)
class ConstraintCapacity:
    """Capacity under one constraint (kg) and where it binds."""

    constraint: str  # its name
    capacity_kg: float | None  # None when interrupted before it was known
    status: SearchStatus
    first_failure_kg: float | None
    joint: int | None  # 1-based joint where it binds at first_failure_kg
    time_s: float | None  # when it binds at first_failure_kg


@dataclass(frozen=True)
class CapacityResult:
    scenario: str
    dlcc_kg: float | None
    limited_by: str | None  # "error", "torque", "error and torque"; None above the ceiling
    status: SearchStatus
    constraints: tuple[ConstraintCapacity, ...]  # one per constraint, in the search's order
    error_bound_m: float | None  # the error constraint's bound (m), if it has one
    resolution_kg: float
    ceiling_kg: float
    non_monotonic: bool
    non_monotonic_notes: list[str]
    evaluations: list[Evaluation] = field(default_factory=list)

    def capacity_under(self, name: str) -> ConstraintCapacity:
        """The capacity under the constraint called `name` ("error", "torque", ...)."""
        for part in self.constraints:
            if part.constraint == name:
                return part
        raise KeyError(f"no constraint {name!r} in this search "
                       f"({', '.join(p.constraint for p in self.constraints)})")

    @property
    def error(self) -> ConstraintCapacity:
        return self.capacity_under(ErrorBound.name)

    @property
    def torque(self) -> ConstraintCapacity:
        return self.capacity_under("torque")

    @property
    def binding(self) -> ConstraintCapacity | None:
        """The constraint that sets the DLCC (the first one, if several tie)."""
        if self.limited_by is None:
            return None
        return self.capacity_under(self.limited_by.split(" and ")[0])

    def plot(self):
        """Figure of max error and torque ratio against payload, DLCC marked (dlcc.plots)."""
        from dlcc import plots

        return plots.capacity_curve(self)

    def as_dict(self) -> dict:
        binding = self.binding
        return {
            "scenario": self.scenario,
            "dlcc_kg": self.dlcc_kg,
            "limited_by": self.limited_by,
            "status": self.status,
            **{f"capacity_{p.constraint}_kg": p.capacity_kg for p in self.constraints},
            **{f"capacity_{p.constraint}_status": p.status for p in self.constraints},
            "binding_joint": binding.joint if binding else None,
            "binding_time_s": binding.time_s if binding else None,
            "binding_payload_kg": binding.first_failure_kg if binding else None,
            "error_bound_m": self.error_bound_m,
            "resolution_kg": self.resolution_kg,
            "ceiling_kg": self.ceiling_kg,
            "non_monotonic": self.non_monotonic,
            "non_monotonic_notes": self.non_monotonic_notes,
            "constraints": [asdict(part) for part in self.constraints],
            "evaluations": [e.as_dict() for e in self.evaluations],
        }

    @classmethod
    def from_dict(cls, data: dict) -> CapacityResult:
        """The result back from its `as_dict` record (as read from capacity.json)."""
        return cls(
            scenario=data["scenario"], dlcc_kg=json_float(data["dlcc_kg"]),
            limited_by=data["limited_by"], status=SearchStatus(data["status"]),
            constraints=tuple(ConstraintCapacity(**{**part, "status": SearchStatus(
                part["status"])}) for part in data["constraints"]),
            error_bound_m=data["error_bound_m"], resolution_kg=data["resolution_kg"],
            ceiling_kg=data["ceiling_kg"], non_monotonic=data["non_monotonic"],
            non_monotonic_notes=list(data["non_monotonic_notes"]),
            evaluations=[Evaluation.from_dict(e) for e in data["evaluations"]])

    def save(self, folder: str | Path) -> list[Path]:
        """capacity.json (the whole result) and capacity.png into folder (written as a unit)."""
        from dlcc.io.output import write_capacity

        return write_capacity(self, Path(folder))

    @classmethod
    def load(cls, folder: str | Path) -> CapacityResult:
        """The result a `save` (or `dlcc capacity`) wrote into folder."""
        from dlcc.io.rundir import read_result_json

        return cls.from_dict(read_result_json(Path(folder) / "capacity.json"))


class _Search:
    """Bookkeeping of one search on the integer payload grid k * resolution."""

    def __init__(self, evaluate_many: Callable[[list[float]], list[Evaluation]],
                 spec: CapacitySpec, workers: int, progress: Callable | None,
                 constraints: Sequence[Constraint]):
        self.evaluate_many = evaluate_many
        self.constraints = {c.name: c for c in constraints}
        self.resolution = spec.resolution_kg
        self.workers = max(1, workers)
        self.progress = progress
        self.k_ceiling = int(math.floor(spec.ceiling_kg / self.resolution + 1e-9))
        self.k_start = min(int(round(spec.start_kg / self.resolution)), self.k_ceiling)
        self.k_step = max(1, int(round(spec.step_kg / self.resolution)))
        self.cache: dict[int, Evaluation] = {}
        self.visited: list[int] = []
        span = max(self.k_ceiling - self.k_start, 0)
        self.estimate = span // self.k_step + 2 + 2 * math.ceil(math.log2(self.k_step + 1))

    def payload(self, k: int) -> float:
        return round(k * self.resolution, 12)

    def compute(self, ks: list[int]) -> None:
        todo = list(dict.fromkeys(k for k in ks if k not in self.cache))
        if todo:
            for k, result in zip(todo, self.evaluate_many([self.payload(k) for k in todo]),
                                 strict=True):
                self.cache[k] = result

    def visit(self, k: int) -> Evaluation:
        self.compute([k])
        if k not in self.visited:
            self.visited.append(k)
            if self.progress is not None:
                self.progress(len(self.visited), max(self.estimate, len(self.visited)))
        return self.cache[k]

    def scan(self) -> dict[str, tuple[int | None, int | None]]:
        """Raise the payload by steps; per constraint (last pass, first failure) grid indices.

        Once one constraint has failed, the step doubles at every point until the other one
        fails too (or the ceiling is reached), so a far-away second capacity costs a few
        simulations instead of a long scan.
        """
        bracket: dict[str, tuple[int | None, int | None]] = {}
        last_pass: dict[str, int | None] = {c: None for c in self.constraints}
        k, step = self.k_start, self.k_step
        while True:
            if k not in self.cache:
                self.compute(self._ahead(k, step, doubling=bool(bracket)))
            result = self.visit(k)
            for c in self.constraints:
                if c in bracket:
                    continue
                if result.passes(c):
                    last_pass[c] = k
                else:
                    bracket[c] = (last_pass[c], k)
            if len(bracket) == len(self.constraints) or k >= self.k_ceiling:
                break
            if bracket:
                step *= 2
            k = min(k + step, self.k_ceiling)
        for c in self.constraints:
            bracket.setdefault(c, (last_pass[c], None))
        return bracket

    def _ahead(self, k: int, step: int, doubling: bool) -> list[int]:
        """The next scan points (one per worker) if no constraint changes state meanwhile."""
        points = [k]
        while len(points) < self.workers and points[-1] < self.k_ceiling:
            step = step * 2 if doubling else step
            points.append(min(points[-1] + step, self.k_ceiling))
        return points

    def bisect(self, intervals: dict[str, tuple[int, int]]) -> dict[str, tuple[int, int]]:
        """Narrow each (pass, fail) interval to adjacent grid points.

        The serial order is kept: one bisection level per constraint in turn. Spare workers
        evaluate ahead along each constraint's predicted path (where the bound would be crossed
        if the metric were linear in the payload between the interval's ends); a wrong guess only
        costs a simulation that is then not used.
        """
        intervals = dict(intervals)
        pending = [c for c, (lo, hi) in intervals.items() if hi - lo > 1]
        turn = 0
        while pending:
            c = pending[turn % len(pending)]
            lo, hi = intervals[c]
            mid = (lo + hi) // 2
            if mid not in self.cache:
                share = max(1, self.workers // len(pending))
                self.compute([k for other in pending
                              for k in self._predicted_path(other, *intervals[other], share)])
            lo, hi = (mid, hi) if self.visit(mid).passes(c) else (lo, mid)
            intervals[c] = (lo, hi)
            if hi - lo <= 1:
                pending.remove(c)  # the next constraint in turn slides into this place
            else:
                turn += 1
        return intervals

    def _predicted_path(self, c: str, lo: int, hi: int, count: int) -> list[int]:
        """The next `count` bisection points of [lo, hi] if the linear prediction holds."""
        bound = self.constraints[c].bound
        low, high = self.cache[lo].check(c).value, self.cache[hi].check(c).value
        crossing = 0.5 * (lo + hi)
        if math.isfinite(low) and math.isfinite(high) and high > low:
            crossing = lo + (hi - lo) * (bound - low) / (high - low)
        path = []
        while len(path) < count and hi - lo > 1:
            mid = (lo + hi) // 2
            path.append(mid)
            lo, hi = (mid, hi) if mid <= crossing else (lo, mid)
        return path


def search_capacity(
    evaluate_many: Callable[[list[float]], list[Evaluation]],
    spec: CapacitySpec,
    constraints: Sequence[Constraint],
    scenario_name: str = "",
    workers: int = 1,
    progress: Callable | None = None,
) -> CapacityResult:
    """Run the DLCC search with a batch evaluator (payloads in kg -> Evaluations checked
    against `constraints`): the capacity under each, and the DLCC, the smallest of them."""
    search = _Search(evaluate_many, spec, workers, progress, constraints)
    try:
        bracket = search.scan()
        intervals, outcome = {}, {}
        for c, (last_pass, first_fail) in bracket.items():
            if first_fail is None:
                outcome[c] = (SearchStatus.ABOVE_CEILING, search.k_ceiling, None)
            elif last_pass is None:
                if first_fail == 0 or not search.visit(0).passes(c):
                    outcome[c] = (SearchStatus.ZERO, 0, 0)  # fails unloaded
                else:
                    intervals[c] = (0, first_fail)
            else:
                intervals[c] = (last_pass, first_fail)
        for c, (lo, hi) in search.bisect(intervals).items():
            outcome[c] = (SearchStatus.FOUND, lo, hi)
    except KeyboardInterrupt:
        return _interrupted(search, spec, scenario_name)
    per = tuple(_constraint(search, c, *outcome[c]) for c in search.constraints)
    return _result(search, spec, scenario_name, per)


def _constraint(search: _Search, c: str, status: SearchStatus, k_capacity: int,
                k_fail: int | None) -> ConstraintCapacity:
    joint = time_s = None
    if k_fail is not None:
        failing = search.cache[k_fail].check(c)
        joint, time_s = failing.joint, failing.time_s
    return ConstraintCapacity(
        constraint=c, capacity_kg=search.payload(k_capacity), status=status,
        first_failure_kg=None if k_fail is None else search.payload(k_fail),
        joint=joint, time_s=time_s)


def _non_monotonic(evaluations: list[Evaluation], names: Iterable[str]) -> list[str]:
    notes = []
    ordered = sorted(evaluations, key=lambda e: e.payload_kg)
    for c in names:
        failed_at = None
        for e in ordered:
            if not e.passes(c):
                failed_at = failed_at if failed_at is not None else e.payload_kg
            elif failed_at is not None:
                notes.append(f"{c} bound: {e.payload_kg:g} kg passes although {failed_at:g} kg "
                             "failed (capacity is not monotonic in the payload here)")
                break
    return notes


def _error_bound(search: _Search) -> float | None:
    error = search.constraints.get(ErrorBound.name)
    return None if error is None else error.bound


def _result(search: _Search, spec: CapacitySpec, name: str,
            per: tuple[ConstraintCapacity, ...]) -> CapacityResult:
    evaluations = [search.cache[k] for k in search.visited]
    candidates = [c for c in per if c.status != SearchStatus.ABOVE_CEILING]
    if not candidates:
        limited_by, status = None, SearchStatus.ABOVE_CEILING
    else:
        smallest = min(c.capacity_kg for c in candidates)
        limited_by = " and ".join(c.constraint for c in candidates if c.capacity_kg == smallest)
        status = (SearchStatus.ZERO if smallest == 0.0 and any(
            c.status == SearchStatus.ZERO for c in candidates) else SearchStatus.FOUND)
    notes = _non_monotonic(evaluations, search.constraints)
    return CapacityResult(
        scenario=name, dlcc_kg=min(c.capacity_kg for c in per),
        limited_by=limited_by, status=status, constraints=per,
        error_bound_m=_error_bound(search), resolution_kg=spec.resolution_kg,
        ceiling_kg=search.payload(search.k_ceiling), non_monotonic=bool(notes),
        non_monotonic_notes=notes, evaluations=evaluations)


def _interrupted(search: _Search, spec: CapacitySpec, name: str) -> CapacityResult:
    unknown = tuple(ConstraintCapacity(c, None, SearchStatus.INTERRUPTED, None, None, None)
                    for c in search.constraints)
    evaluations = [search.cache[k] for k in search.visited]
    return CapacityResult(
        scenario=name, dlcc_kg=None, limited_by=None, status=SearchStatus.INTERRUPTED,
        constraints=unknown, error_bound_m=_error_bound(search),
        resolution_kg=spec.resolution_kg, ceiling_kg=search.payload(search.k_ceiling),
        non_monotonic=False, non_monotonic_notes=[], evaluations=evaluations)


def scenario_capacity(scenario: Scenario, controller: ControllerSpec | None, executor,
                      progress: Callable | None = None,
                      constraints: Sequence[Constraint] | None = None) -> CapacityResult:
    """DLCC of a scenario (optionally with other gains or constraints) on a given executor."""
    constraints = tuple(constraints or paper_constraints(scenario.error_bound_m))
    task = partial(evaluate, scenario, controller, constraints=constraints)
    return search_capacity(lambda payloads: executor.map(task, payloads), scenario.capacity,
                           constraints, scenario.name, executor.workers, progress)


def capacity(scenario: Scenario | str, workers: int = 1, scheduler: str | None = None,
             progress: Callable | None = None, executor: str = "processes",
             constraints: Sequence[Constraint] | None = None) -> CapacityResult:
    """DLCC of a scenario (name, path or Scenario) on local processes or threads, or Dask.

    `constraints` default to the paper's two (the scenario's error bound and the motor
    bounds); see dlcc.simulation.constraints for adding others.
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    with make_executor(workers, scheduler, executor) as pool:
        return scenario_capacity(scenario, None, pool, progress, constraints)
