"""Benchmark: what a simulation costs outside its compiled loop, as ratios in one run.

Run on demand: `.venv/bin/python benchmarks/bench_prepare.py [--repeats N] [--profile]`.

1. `runner.run(prepared)` (what `dlcc.simulate()` costs on a prepared scenario: the payload's
   models, the loop, the metrics and the result) against `runner.run_spec` alone on a spec
   built beforehand (the loop itself, on the scenario's engine), timed alternately; issue
   19's target is <= 1.15 x.
2. The reference's tool path: the batch forward kinematics of `Robot.tool_positions` against
   one checked `tool_position` call per sample (what `prepare` did before), and `prepare` as a
   whole. The two paths give the same bits (tests/test_dynamics.py holds them to it).

This machine's speed drifts from run to run (and other work shares its cores), so only the
ratios measured side by side in one run are comparable; reported are the best and the median
of the repeats, in wall time and in process CPU time, with their ratios to the first line of
each group.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import time

import numpy as np

from dlcc.simulation.runner import closed_loop_spec, prepare, run, run_spec
from dlcc.simulation.scenario import load_scenario

SCENARIOS = ("paper-ptp", "puma560-ptp", "twolink-ptp")
CLOCKS = ("wall", "cpu")  # CPU time: less disturbed by work sharing the cores


def loop_call(prepared):
    """The loop exactly as run() calls it (runner.run_spec on the scenario's engine), on a
    spec built (and its models archived) beforehand."""
    scenario = prepared.scenario
    spec = closed_loop_spec(prepared, scenario.payload_kg)
    spec.plant_model.archive  # noqa: B018 (serialized once, outside the timing)
    engine = scenario.loop_engine
    return lambda: run_spec(spec, engine)


def alternate(calls: dict, repeats: int) -> dict[str, dict[str, list[float]]]:
    """Wall and CPU times (s) of `repeats` calls of each, alternating (after a warm-up)."""
    for call in calls.values():
        call()
    times = {clock: {name: [] for name in calls} for clock in CLOCKS}
    for _ in range(repeats):
        for name, call in calls.items():
            wall, cpu = time.perf_counter(), time.process_time()
            call()
            times["cpu"][name].append(time.process_time() - cpu)
            times["wall"][name].append(time.perf_counter() - wall)
    return times


def report(times: dict[str, dict[str, list[float]]], reference: str) -> None:
    """Best and median per clock, and their ratios to `reference`."""
    for clock, by_name in times.items():
        best = {name: min(values) for name, values in by_name.items()}
        median = {name: statistics.median(values) for name, values in by_name.items()}
        for name in by_name:
            ratio = "" if name == reference else (
                f"  {best[name] / best[reference]:5.3f} x (best)  "
                f"{median[name] / median[reference]:5.3f} x (median)")
            print(f"  {clock:4s} {name:22s} best {best[name] * 1e3:7.2f} ms  median "
                  f"{median[name] * 1e3:7.2f} ms{ratio}")


def bench_scenario(name: str, repeats: int) -> None:
    scenario = load_scenario(name)
    prepared = prepare(scenario)
    robot, qs = prepared.robot, prepared.reference.q
    print(f"{name}: {len(qs)} samples, engine {scenario.loop_engine}, {repeats} repeats")
    report(alternate({"run_spec (loop)": loop_call(prepared),
                      "run(prepared)": lambda: run(prepared)}, repeats), "run_spec (loop)")
    report(alternate({
        "tool path, per call": lambda: np.array([robot.tool_position(q) for q in qs]),
        "tool path, batch": lambda: robot.tool_positions(qs),
        "prepare(scenario)": lambda: prepare(scenario)}, repeats), "tool path, per call")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", nargs="+", default=list(SCENARIOS))
    parser.add_argument("--repeats", type=int, default=25)
    parser.add_argument("--profile", action="store_true",
                        help="profile run() outside the loop on the first scenario")
    args = parser.parse_args()
    for name in args.scenario:
        bench_scenario(name, args.repeats)
    if args.profile:
        prepared = prepare(load_scenario(args.scenario[0]))
        profiler = cProfile.Profile()
        profiler.enable()
        for _ in range(20):
            run(prepared)
        profiler.disable()
        pstats.Stats(profiler).sort_stats("tottime").print_stats(15)


if __name__ == "__main__":
    main()
