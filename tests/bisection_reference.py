"""The DLCC search as it was before issue 19 (scan, doubling steps, bisection on the grid),
serial and standalone: the independent reference the secant search is tested against
(tests/test_capacity_search.py) and measured against (benchmarks/bench_capacity.py).

Only dlcc's Evaluation records are used (their `passes`), none of the search's own code.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class ReferenceCapacity:
    status: str  # "found", "zero", "above-ceiling"
    capacity_kg: float
    first_failure_kg: float | None


@dataclass(frozen=True)
class ReferenceResult:
    constraints: dict[str, ReferenceCapacity]
    payloads: list[float]  # every simulated payload, in order, once

    @property
    def dlcc_kg(self) -> float:
        return min(c.capacity_kg for c in self.constraints.values())


def bisection_search(evaluate: Callable[[float], object], start_kg: float, step_kg: float,
                     ceiling_kg: float, resolution_kg: float,
                     names: Sequence[str]) -> ReferenceResult:
    """evaluate(payload_kg) -> anything with `passes(name)`; the old search's answer."""
    cache: dict[int, object] = {}
    order: list[int] = []

    def at(k: int):
        if k not in cache:
            cache[k] = evaluate(round(k * resolution_kg, 12))
            order.append(k)
        return cache[k]

    k_ceiling = int(math.floor(ceiling_kg / resolution_kg + 1e-9))
    k = min(int(round(start_kg / resolution_kg)), k_ceiling)
    step = max(1, int(round(step_kg / resolution_kg)))
    last_pass: dict[str, int | None] = {c: None for c in names}
    bracket: dict[str, tuple[int | None, int | None]] = {}
    while True:  # scan: by step_kg, then doubling steps once a constraint has failed
        result = at(k)
        for c in names:
            if c not in bracket:
                if result.passes(c):
                    last_pass[c] = k
                else:
                    bracket[c] = (last_pass[c], k)
        if len(bracket) == len(names) or k >= k_ceiling:
            break
        if bracket:
            step *= 2
        k = min(k + step, k_ceiling)
    outcome: dict[str, tuple[str, int, int | None]] = {}
    intervals: dict[str, tuple[int, int]] = {}
    for c in [*bracket, *(c for c in names if c not in bracket)]:  # in the order they failed
        lo, hi = bracket.get(c, (last_pass[c], None))
        if hi is None:
            outcome[c] = ("above-ceiling", k_ceiling, None)
        elif lo is None:
            if hi == 0 or not at(0).passes(c):
                outcome[c] = ("zero", 0, 0)
            else:
                intervals[c] = (0, hi)
        else:
            intervals[c] = (lo, hi)
    pending = [c for c, (lo, hi) in intervals.items() if hi - lo > 1]
    turn = 0
    while pending:  # bisection, one level per constraint in turn
        c = pending[turn % len(pending)]
        lo, hi = intervals[c]
        mid = (lo + hi) // 2
        intervals[c] = (mid, hi) if at(mid).passes(c) else (lo, mid)
        if intervals[c][1] - intervals[c][0] <= 1:
            pending.remove(c)
        else:
            turn += 1
    for c, (lo, hi) in intervals.items():
        outcome[c] = ("found", lo, hi)
    return ReferenceResult(
        constraints={c: ReferenceCapacity(status, round(lo * resolution_kg, 12),
                                          None if hi is None else round(hi * resolution_kg, 12))
                     for c, (status, lo, hi) in outcome.items()},
        payloads=[round(k * resolution_kg, 12) for k in order])
