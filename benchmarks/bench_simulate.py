"""Benchmark: one closed-loop simulation on each engine, in one run.

Run on demand: `.venv/bin/python benchmarks/bench_simulate.py [--repeats N] [--profile]`.
The engines (the compiled loop on generated dynamics, the compiled loop on Pinocchio's library,
the Python twin) are timed alternately on the same prepared scenario (this machine's speed
drifts from run to run, so only ratios measured in one run are comparable); reported are the
best and the median of the repeats, the ratios, and the speed against real time. "generated
loop" is the generated engine's loop alone (runner.run_spec on a resolved spec): what
dlcc.simulation.runner.run adds on top of it is building the spec and the metrics.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time
from dataclasses import replace

from dlcc.simulation.runner import closed_loop_spec, prepare, run, run_spec
from dlcc.simulation.scenario import load_scenario

SCENARIOS = ("paper-ptp", "puma560-ptp", "paper-circle-torque")
ENGINES = ("generated", "compiled", "python")


def time_runs(prepared: dict, payload_kg: float, repeats: int) -> dict[str, list[float]]:
    """Wall times (s) of `repeats` runs per engine (and of the generated loop alone), the
    engines alternating."""
    spec = closed_loop_spec(prepared["generated"], payload_kg)
    times: dict[str, list[float]] = {engine: [] for engine in (*prepared, "generated loop")}
    for _ in range(repeats):
        for engine, ready in prepared.items():
            started = time.perf_counter()
            run(ready, payload_kg=payload_kg)
            times[engine].append(time.perf_counter() - started)
        started = time.perf_counter()
        run_spec(spec, "generated")
        times["generated loop"].append(time.perf_counter() - started)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", nargs="+", default=list(SCENARIOS))
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--payload-kg", type=float, default=0.5)
    parser.add_argument("--profile", action="store_true", help="profile one compiled run")
    args = parser.parse_args()
    for name in args.scenario:
        scenario = load_scenario(name)
        prepared = {engine: prepare(replace(scenario, engine=engine)) for engine in ENGINES}
        for ready in prepared.values():
            result = run(ready, payload_kg=args.payload_kg)  # warm-up
        times = time_runs(prepared, args.payload_kg, args.repeats)
        steps, simulated = len(result.t) - 1, float(result.t[-1])
        print(f"{name}: {steps} RK4 steps of {scenario.step * 1e3:g} ms ({simulated:g} s), "
              f"payload {args.payload_kg:g} kg, {args.repeats} repeats")
        best = {engine: min(values) for engine, values in times.items()}
        for engine, values in times.items():
            median = sorted(values)[len(values) // 2]
            print(f"  {engine:14s} best {best[engine] * 1e3:7.1f} ms  median {median * 1e3:7.1f} "
                  f"ms  {best[engine] / steps * 1e6:5.1f} us/step  "
                  f"{simulated / best[engine]:6.1f} x real time")
        print(f"  generated is {best['compiled'] / best['generated']:.2f} x faster than the "
              f"library loop and {best['python'] / best['generated']:.1f} x the Python loop; "
              f"the library loop {best['python'] / best['compiled']:.1f} x the Python loop; "
              f"run() / loop alone {best['generated'] / best['generated loop']:.2f} "
              "(best against best)")
    if args.profile:
        ready = prepare(load_scenario(args.scenario[0]))
        profiler = cProfile.Profile()
        profiler.enable()
        for _ in range(10):
            run(ready, payload_kg=args.payload_kg)
        profiler.disable()
        pstats.Stats(profiler).sort_stats("tottime").print_stats(12)


if __name__ == "__main__":
    main()
