"""Benchmark: IPOPT wall time of the optimal-control DLCC per transcription and N.

Run on demand: `.venv/bin/python benchmarks/bench_optimal.py [--scenario paper-ptp ...]
[--intervals 20 40 80]`. Each solve is timed once (IPOPT's own wall time, `solver_time_s`,
and the call's), after one warm-up solve that builds the symbolic dynamics; the optimum and
the iteration count are printed beside, so a faster but different answer shows.
"""

from __future__ import annotations

import argparse
import time
import warnings

from dlcc.analysis.optimal import TRANSCRIPTIONS, SolverSettings, solve
from dlcc.simulation.runner import prepare


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", nargs="+", default=["twolink-ptp", "paper-ptp"])
    parser.add_argument("--intervals", nargs="+", type=int, default=[20, 40])
    args = parser.parse_args()
    warnings.simplefilter("ignore", UserWarning)  # puma560's published inertias
    for name in args.scenario:
        prepared = prepare(name)
        solve(prepared, 4)  # builds and caches the symbolic dynamics
        for transcription in TRANSCRIPTIONS:
            settings = SolverSettings(transcription=transcription)
            for n in args.intervals:
                start = time.perf_counter()
                found = solve(prepared, n, settings=settings)
                total = time.perf_counter() - start
                print(f"{name:12s} {transcription:11s} N = {n:4d}: {found.status:8s} "
                      f"{found.payload_kg or float('nan'):10.6f} kg  {found.iterations:3d} it  "
                      f"IPOPT {found.solver_time_s:7.2f} s  call {total:7.2f} s")


if __name__ == "__main__":
    main()
