"""Benchmark: DLCC of paper-ptp at 1 g resolution, serially and with local worker processes.

Run on demand: `.venv/bin/python benchmarks/bench_capacity.py [--workers 1 2]`. The cost is
bounded by (number of simulations) x (cost of one simulation); both are printed.
"""

from __future__ import annotations

import argparse
import time

from dlcc.capacity_search import capacity
from dlcc.runner import prepare, run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", default="paper-ptp")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    prepared = prepare(args.scenario)
    run(prepared)
    started = time.perf_counter()
    run(prepared, payload_kg=0.5)
    one = time.perf_counter() - started
    print(f"{args.scenario}: one simulation {one * 1e3:.0f} ms")
    reference = None
    for workers in args.workers:
        started = time.perf_counter()
        result = capacity(args.scenario, workers=workers)
        wall = time.perf_counter() - started
        n = len(result.evaluations)
        print(f"  workers {workers}: DLCC {result.dlcc_kg:.3f} kg ({result.limited_by}), "
              f"{n} simulations, wall {wall:.2f} s (serial bound {n} x {one:.3f} s = "
              f"{n * one:.2f} s)")
        if reference is None:
            reference = result.as_dict()
        elif result.as_dict() != reference:
            raise SystemExit("results differ between executors")


if __name__ == "__main__":
    main()
