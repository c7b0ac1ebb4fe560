"""Benchmark: wall time of paper-ptp (4.5 s of motion, RK4 at 1 ms) on one core.

Run on demand: `.venv/bin/python benchmarks/bench_simulate.py [--profile]`. Reports the best of
several repeats, the ratio of simulated to wall time, and optionally where the time goes.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time
from dataclasses import replace

from dlcc.runner import prepare, run
from dlcc.scenario import load_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", default="paper-ptp")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--payload-kg", type=float, default=0.5)
    parser.add_argument("--plant", choices=("dlcc", "mujoco"), default="dlcc")
    parser.add_argument("--profile", action="store_true")
    args = parser.parse_args()
    scenario = load_scenario(args.scenario)
    scenario = replace(scenario, plant=replace(scenario.plant, kind=args.plant))
    started = time.perf_counter()
    prepared = prepare(scenario)
    prepare_s = time.perf_counter() - started
    run(prepared, payload_kg=args.payload_kg)  # warm-up
    times = []
    for _ in range(args.repeats):
        started = time.perf_counter()
        result = run(prepared, payload_kg=args.payload_kg)
        times.append(time.perf_counter() - started)
    simulated = float(result.t[-1])
    best = min(times)
    step_ms = prepared.scenario.step * 1e3
    print(f"{args.scenario} on the {args.plant} plant: {len(result.t) - 1} RK4 steps of "
          f"{step_ms:g} ms, {simulated:g} s simulated")
    print(f"  prepare (IK, references): {prepare_s * 1e3:.1f} ms")
    print(f"  run: best {best * 1e3:.1f} ms, median {sorted(times)[len(times) // 2] * 1e3:.1f} ms"
          f" over {args.repeats}; {simulated / best:.1f} x faster than real time; "
          f"{best / (len(result.t) - 1) * 1e6:.1f} us per step")
    if args.profile:
        profiler = cProfile.Profile()
        profiler.enable()
        run(prepared, payload_kg=args.payload_kg)
        profiler.disable()
        pstats.Stats(profiler).sort_stats("tottime").print_stats(10)


if __name__ == "__main__":
    main()
