"""Benchmark: the DLCC search, old (scan + bisection) against new (secant) on the bundled
scenarios; the search of paper-ptp and the trade-off sweep on each executor; the cost of
`import dlcc`; in one run.

Run on demand: `.venv/bin/python benchmarks/bench_capacity.py [--all] [--skip-tradeoff]`.
Prints, per scenario (the issue's five; `--all`: every bundled one), the simulations per 1 g
search and the serial wall time of the old search (tests/bisection_reference.py, the search
before issue 19) and of the secant search side by side, checking that both give the same
capacity, status and first failure under each constraint; then the wall time of the 1 g
search serially (generated, compiled and Python engines), on 2 threads and on 2 processes
(identical results on each executor; the same DLCC on every engine, whose metrics differ by
round-off between generated and library dynamics; how many simulations each computed, the
look-ahead's included, and in how many batches), `dlcc tradeoff paper-circle-torque` with 2
workers on threads and on processes, and `import dlcc` (fresh interpreters, best of 5).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
import warnings
from dataclasses import replace
from functools import partial
from pathlib import Path

from dlcc.analysis.capacity_search import capacity, scenario_capacity
from dlcc.analysis.evaluation import evaluate, prepared_for
from dlcc.analysis.executors import make_executor
from dlcc.analysis.tradeoff import tradeoff
from dlcc.simulation.constraints import paper_constraints
from dlcc.simulation.scenario import bundled_scenarios, load_scenario

SCENARIOS = ("paper-ptp", "puma560-ptp", "paper-circle-torque-ramp", "paper-circle-accuracy-ramp",
             "twolink-ptp")
RUNS = (("generated", 1, "processes"), ("generated", 2, "threads"),
        ("generated", 2, "processes"), ("compiled", 1, "processes"), ("python", 1, "processes"))


def import_time(statement: str, repeats: int = 5) -> float:
    """Best wall time (s) of `statement` in a fresh interpreter, less the bare interpreter's."""
    def best(code: str) -> float:
        times = []
        for _ in range(repeats):
            started = time.perf_counter()
            subprocess.run([sys.executable, "-c", code], check=True)
            times.append(time.perf_counter() - started)
        return min(times)

    return best(statement) - best("pass")


class Counting:
    """An executor that counts what it is asked to compute (speculative points included)."""

    def __init__(self, pool):
        self.pool, self.workers, self.computed, self.batches = pool, pool.workers, 0, 0

    def map(self, function, items):
        items = list(items)
        self.computed, self.batches = self.computed + len(items), self.batches + 1
        return self.pool.map(function, items)


def old_search():
    """The search before issue 19, kept with the tests as their independent reference."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from bisection_reference import bisection_search

    return bisection_search


def old_against_new(names) -> None:
    """Simulations and serial wall time per 1 g search, old and new, same answers."""
    bisection_search = old_search()
    print("DLCC search at 1 g, serial: old (scan + bisection) against new (secant)")
    print(f"{'scenario':28s} {'DLCC':>9s}  {'old':>5s} {'wall':>7s}  {'new':>5s} {'wall':>7s}")
    totals = [0, 0.0, 0, 0.0]
    for name in names:
        scenario = load_scenario(name)
        constraints = paper_constraints(scenario.error_bound_m)
        prepared_for(scenario)  # prepared once (IK, reference) for both, outside the timing
        spec = scenario.capacity
        started = time.perf_counter()
        old = bisection_search(partial(evaluate, scenario, None, constraints=constraints),
                               spec.start_kg, spec.step_kg, spec.ceiling_kg, spec.resolution_kg,
                               [c.name for c in constraints])
        old_wall = time.perf_counter() - started
        started = time.perf_counter()
        new = capacity(scenario, workers=1)
        new_wall = time.perf_counter() - started
        for part in new.constraints:
            was = old.constraints[part.constraint]
            if (part.status, part.capacity_kg, part.first_failure_kg) != (
                    was.status, was.capacity_kg, was.first_failure_kg):
                raise SystemExit(f"{name}: the {part.constraint} bound differs: new {part}, "
                                 f"old {was}")
        print(f"{name:28s} {new.dlcc_kg:7.3f} kg  {len(old.payloads):5d} {old_wall:6.2f}s  "
              f"{len(new.evaluations):5d} {new_wall:6.2f}s", flush=True)
        totals = [totals[0] + len(old.payloads), totals[1] + old_wall,
                  totals[2] + len(new.evaluations), totals[3] + new_wall]
    print(f"{'total':28s} {'':9s}  {totals[0]:5d} {totals[1]:6.2f}s  {totals[2]:5d} "
          f"{totals[3]:6.2f}s (same answers)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", default="paper-ptp")
    parser.add_argument("--all", action="store_true", help="old against new on every bundled "
                        "scenario, not only the issue's five")
    parser.add_argument("--skip-tradeoff", action="store_true")
    args = parser.parse_args()
    warnings.simplefilter("ignore", UserWarning)  # puma560's published inertias
    old_against_new(sorted(bundled_scenarios()) if args.all else SCENARIOS)
    scenario = load_scenario(args.scenario)
    reference, answer = {}, None
    for engine, workers, kind in RUNS:
        started = time.perf_counter()
        with make_executor(workers, None, kind) as pool:
            counted = Counting(pool)
            result = scenario_capacity(replace(scenario, engine=engine), None, counted)
        wall = time.perf_counter() - started
        n = len(result.evaluations)
        where = "serial" if workers == 1 else f"{workers} {kind}"
        print(f"DLCC {args.scenario} ({engine}, {where}): {result.dlcc_kg:.3f} kg "
              f"({result.limited_by}), {n} simulations ({counted.computed} computed in "
              f"{counted.batches} batches), {wall:.2f} s ({wall / n * 1e3:.0f} ms per simulation)")
        family = "generated" if engine == "generated" else "library"  # compiled = python
        if reference.setdefault(family, result.as_dict()) != result.as_dict():
            raise SystemExit(f"results differ between executors on the {engine} engine")
        if answer is None:
            answer = (result.dlcc_kg, result.limited_by)
        elif (result.dlcc_kg, result.limited_by) != answer:
            raise SystemExit(f"the {engine} engine finds another DLCC")
    if not args.skip_tradeoff:
        for kind in ("threads", "processes"):
            started = time.perf_counter()
            sweep = tradeoff("paper-circle-torque", workers=2, executor=kind)
            wall = time.perf_counter() - started
            best = sweep.best_capacity
            print(f"tradeoff paper-circle-torque (2 {kind}): {len(sweep.points)} gain points, "
                  f"largest DLCC {best.dlcc_kg:.3f} kg at wn {best.natural_frequency:g}, zeta "
                  f"{best.damping_ratio:g}; {wall:.1f} s")
    bare = import_time("import dlcc")
    with_robot = import_time("import dlcc; dlcc.load_robot('seed6r')")
    print(f"import dlcc: {bare * 1e3:.0f} ms; with its first robot (Pinocchio loaded): "
          f"{with_robot * 1e3:.0f} ms")


if __name__ == "__main__":
    main()
