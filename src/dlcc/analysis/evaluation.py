"""One payload evaluated against the DLCC constraints, as a small picklable record.

Workers (local processes or Dask) receive a Scenario and payloads, prepare the scenario once
per process (cached) and return Evaluations, so every executor computes exactly the same
numbers as a serial run.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields

import numpy as np

from dlcc.outcomes import RunStatus
from dlcc.records import json_float
from dlcc.simulation.constraints import Check, Constraint, paper_constraints
from dlcc.simulation.runner import Prepared, prepare, run
from dlcc.simulation.scenario import ControllerSpec, Scenario


@dataclass(frozen=True)
class Evaluation:
    """Outcome of one simulation at payload_kg (kg): its headline metrics and the verdict of
    every constraint of the search (`checks`, by constraint name)."""

    payload_kg: float
    max_error_m: float
    max_error_time_s: float
    max_torque_ratio: float
    max_torque_ratio_joint: int  # 1-based
    max_torque_ratio_time_s: float
    worst_error_joint: int  # 1-based joint with the largest joint error
    saturated: bool
    status: RunStatus
    checks: tuple[tuple[str, Check], ...]

    def check(self, name: str) -> Check:
        """The verdict of the constraint called `name`."""
        for key, verdict in self.checks:
            if key == name:
                return verdict
        raise KeyError(f"no constraint {name!r} was checked")

    def passes(self, name: str) -> bool:
        return self.check(name).passes

    def as_dict(self) -> dict:
        """Flat record: the metrics, passes_<constraint> for each constraint, then every
        check in full."""
        flat = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "checks"}
        return {**flat, **{f"passes_{name}": verdict.passes for name, verdict in self.checks},
                "checks": {name: asdict(verdict) for name, verdict in self.checks}}

    @classmethod
    def from_dict(cls, data: dict) -> Evaluation:
        """The evaluation back from its `as_dict` record."""
        values = {f.name: data[f.name] for f in fields(cls) if f.name != "checks"}
        for name in ("max_error_m", "max_error_time_s", "max_torque_ratio",
                     "max_torque_ratio_time_s"):
            values[name] = json_float(values[name])
        checks = tuple((name, Check(**{**check, "value": json_float(check["value"]),
                                       "time_s": json_float(check["time_s"])}))
                       for name, check in data["checks"].items())
        return cls(**{**values, "status": RunStatus(values["status"])}, checks=checks)


# Per thread: a Prepared holds Pinocchio workspaces, which must not be shared between threads.
_LOCAL = threading.local()


def prepared_for(scenario: Scenario) -> Prepared:
    """The scenario's payload-independent preparation, computed once per process and thread."""
    last = getattr(_LOCAL, "last", None)
    if last is not None and last[0] is scenario:  # same object again: skip hashing it
        return last[1]
    cache = _LOCAL.__dict__.setdefault("prepared", {})
    if scenario not in cache:  # scenarios are values: equal content, equal key
        if len(cache) >= 8:
            cache.clear()
        cache[scenario] = prepare(scenario)
    _LOCAL.last = (scenario, cache[scenario])
    return cache[scenario]


def evaluate(scenario: Scenario, controller: ControllerSpec | None, payload_kg: float,
             constraints: Sequence[Constraint] | None = None) -> Evaluation:
    """Simulate the scenario at payload_kg (kg), under another controller spec if given, and
    check the constraints (default: the paper's error and torque bounds)."""
    constraints = constraints or paper_constraints(scenario.error_bound_m)
    result = run(prepared_for(scenario), payload_kg=payload_kg, controller=controller)
    m = result.metrics
    return Evaluation(
        payload_kg=float(payload_kg),
        max_error_m=m.max_error_m,
        max_error_time_s=m.max_error_time_s,
        max_torque_ratio=m.max_torque_ratio,
        max_torque_ratio_joint=m.max_torque_ratio_joint,
        max_torque_ratio_time_s=m.max_torque_ratio_time_s,
        worst_error_joint=int(np.argmax(m.max_joint_error_rad)) + 1,
        saturated=m.saturated,
        status=result.status,
        checks=tuple((c.name, c.check(result)) for c in constraints),
    )
