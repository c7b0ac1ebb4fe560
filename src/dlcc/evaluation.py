"""One payload evaluated against the two DLCC constraints, as a small picklable record.

Workers (local processes or Dask) receive a Scenario and payloads, prepare the scenario once
per process (cached) and return Evaluations, so every executor computes exactly the same
numbers as a serial run.
"""

from __future__ import annotations

import hashlib
import pickle
import threading
from dataclasses import asdict, dataclass

import numpy as np

from dlcc.controller import Gains
from dlcc.runner import Prepared, prepare, run
from dlcc.scenario import Scenario


@dataclass(frozen=True)
class Evaluation:
    """Outcome of one simulation at payload_kg (kg) against the error and torque bounds."""

    payload_kg: float
    max_error_m: float
    max_error_time_s: float
    max_torque_ratio: float
    max_torque_ratio_joint: int  # 1-based
    max_torque_ratio_time_s: float
    worst_error_joint: int  # 1-based joint with the largest joint error
    saturated: bool
    status: str
    passes_error: bool
    passes_torque: bool

    def as_dict(self) -> dict:
        return asdict(self)


# Per thread: a Prepared holds Pinocchio workspaces, which must not be shared between threads.
_LOCAL = threading.local()


def scenario_key(scenario: Scenario) -> str:
    """A content hash of a scenario, to cache its preparation per process."""
    return hashlib.sha256(pickle.dumps(scenario)).hexdigest()


def prepared_for(scenario: Scenario) -> Prepared:
    """The scenario's payload-independent preparation, computed once per process and thread."""
    last = getattr(_LOCAL, "last", None)
    if last is not None and last[0] is scenario:  # same object again: skip hashing it
        return last[1]
    cache = _LOCAL.__dict__.setdefault("prepared", {})
    key = scenario_key(scenario)
    if key not in cache:
        if len(cache) >= 8:
            cache.clear()
        cache[key] = prepare(scenario)
    _LOCAL.last = (scenario, cache[key])
    return cache[key]


def evaluate(scenario: Scenario, gains: Gains | None, payload_kg: float) -> Evaluation:
    """Simulate the scenario at payload_kg and test both DLCC constraints."""
    result = run(prepared_for(scenario), payload_kg=payload_kg, gains=gains)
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
        passes_error=result.within_error_bound,
        passes_torque=result.within_torque_bound,
    )
