"""Benchmark: the DLCC search of paper-ptp and the trade-off sweep on each executor, and the
cost of `import dlcc`, in one run.

Run on demand: `.venv/bin/python benchmarks/bench_capacity.py [--skip-tradeoff]`. Prints the
wall time of the 1 g DLCC search serially (compiled and Python engines), on 2 threads and on 2
processes (all must give the identical result), `dlcc tradeoff paper-circle-torque` with 2
workers on threads and on processes, and `import dlcc` (fresh interpreters, best of 5).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from dataclasses import replace

from dlcc.analysis.capacity_search import capacity
from dlcc.analysis.tradeoff import tradeoff
from dlcc.simulation.scenario import load_scenario

RUNS = (("compiled", 1, "processes"), ("compiled", 2, "threads"), ("compiled", 2, "processes"),
        ("python", 1, "processes"))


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", default="paper-ptp")
    parser.add_argument("--skip-tradeoff", action="store_true")
    args = parser.parse_args()
    scenario = load_scenario(args.scenario)
    reference = None
    for engine, workers, kind in RUNS:
        started = time.perf_counter()
        result = capacity(replace(scenario, engine=engine), workers=workers, executor=kind)
        wall = time.perf_counter() - started
        n = len(result.evaluations)
        where = "serial" if workers == 1 else f"{workers} {kind}"
        print(f"DLCC {args.scenario} ({engine}, {where}): {result.dlcc_kg:.3f} kg "
              f"({result.limited_by}), {n} simulations, {wall:.2f} s "
              f"({wall / n * 1e3:.0f} ms per simulation)")
        if reference is None:
            reference = result.as_dict()
        elif result.as_dict() != reference:
            raise SystemExit("results differ between engines or executors")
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
