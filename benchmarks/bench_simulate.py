"""Benchmark: one closed-loop simulation on each engine, in one run.

Run on demand: `.venv/bin/python benchmarks/bench_simulate.py [--repeats N] [--profile]`.
The engines (the compiled loop on generated dynamics, the compiled loop on Pinocchio's library,
the Python twin) are timed alternately on the same prepared scenario (this machine's speed
drifts from run to run, so only ratios measured in one run are comparable); reported are the
best and the median of the repeats, the ratios, and the speed against real time. "generated
loop" is the generated engine's loop alone (runner.run_spec on a resolved spec): what
dlcc.simulation.runner.run adds on top of it is building the spec and the metrics.

Then, on paper-ptp, `dlcc.simulate("paper-ptp")` as a user calls it (scenario, preparation,
loop, metrics, provenance) against the generated loop alone (runner.run_spec, and the kernel's
own call) and against a plain Python RK4 loop on Pinocchio doing the same work (per 1 ms step
one `pin.rnea`, the FL law, and four `pin.aba`, the RK4 stages, the command clipped to the
motor bounds at each stage): issue 28's targets are simulate <= 1.15 x the loop and >= 15 x
faster than the plain loop; and, in the same alternation, simulate measuring its run with the
Python twin of the metrics (compute_metrics, as before the compiled measures of
cpp/metrics.hpp). CPU time (less disturbed by other work on the cores), medians and bests of
alternating repeats. Then what simulate spends around the loop, phase by phase, with the page
faults of each (fresh memory).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import time
from dataclasses import replace

import numpy as np
import pinocchio as pin

import dlcc
from dlcc.simulation import kernel
from dlcc.simulation.metrics import compute_metrics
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


def plain_python_loop(spec) -> np.ndarray:
    """The reference: RK4 on Pinocchio from plain Python, 1 ms steps, the FL law (one pin.rnea
    on the controller's model per step, held over the step) and four pin.aba per step, the
    command clipped to the speed-dependent motor bounds at every stage; returns q (N, dof)."""
    plant, law = spec.plant_model, spec.law
    model, data = plant.model, plant.model.createData()
    law_model, law_data = law.model.model, law.model.model.createData()
    kp, kd = law.kp, law.kd
    stall, slope = spec.limits.stall_torque, spec.limits.slope
    reference, h = spec.reference, spec.integration.step
    q, v = spec.q0.copy(), spec.qd0.copy()
    log = np.empty((len(reference.t), len(q)))
    log[0] = q
    for k in range(len(reference.t) - 1):
        outer = reference.qdd[k] - kd * (v - reference.qd[k]) - kp * (q - reference.q[k])
        tau = pin.rnea(law_model, law_data, q, v, outer).copy()

        def rate(q_, v_, tau=tau):
            drop = slope * v_
            command = np.minimum(np.maximum(tau, -stall - drop), stall - drop)
            return v_, pin.aba(model, data, q_, v_, command).copy()

        d1q, d1v = rate(q, v)
        d2q, d2v = rate(q + 0.5 * h * d1q, v + 0.5 * h * d1v)
        d3q, d3v = rate(q + 0.5 * h * d2q, v + 0.5 * h * d2v)
        d4q, d4v = rate(q + h * d3q, v + h * d3v)
        q = q + h / 6.0 * (d1q + 2.0 * d2q + 2.0 * d3q + d4q)
        v = v + h / 6.0 * (d1v + 2.0 * d2v + 2.0 * d3v + d4v)
        log[k + 1] = q
    return log


def simulate_with_python_metrics(name: str):
    """dlcc.simulate(name) as before the compiled metrics: the runner measuring the run with
    the Python twin (compute_metrics) where it would call kernel.compiled_metrics."""
    compiled = kernel.compiled_metrics
    kernel.compiled_metrics = compute_metrics
    try:
        return dlcc.simulate(name)
    finally:
        kernel.compiled_metrics = compiled


def simulate_against_loops(name: str, repeats: int) -> None:
    """dlcc.simulate(name) against the generated loop alone and the plain Python loop."""
    scenario = load_scenario(name)
    spec = closed_loop_spec(prepare(scenario))
    spec.plant_model.archive  # noqa: B018 (serialized once, outside the timing)
    compiled = kernel.load_kernel()
    encoded = kernel.encode_spec(spec, spec.plant_model.dof, kernel.generated_libraries(spec))
    calls = {"kernel.run (the loop)": lambda: compiled.run(encoded, None),
             "run_spec (loop as run)": lambda: run_spec(spec, "generated"),
             "dlcc.simulate(name)": lambda: dlcc.simulate(name),
             "simulate, Python metrics": lambda: simulate_with_python_metrics(name),
             "plain Python loop": lambda: plain_python_loop(spec)}
    result = dlcc.simulate(name)
    plain = plain_python_loop(spec)
    print(f"{name}: dlcc.simulate against its loop and a plain Python RK4 loop on Pinocchio "
          f"(same steps; they differ by {np.abs(plain - result.q).max():.1e} rad: the library "
          f"against generated dynamics), CPU time, {repeats} repeats")
    times = {label: [] for label in calls}
    for call in calls.values():
        call()
    for _ in range(repeats):
        for label, call in calls.items():
            started = time.process_time()
            call()
            times[label].append(time.process_time() - started)
    median = {label: statistics.median(values) for label, values in times.items()}
    best = {label: min(values) for label, values in times.items()}
    for label in calls:
        print(f"  {label:24s} best {best[label] * 1e3:7.2f} ms  median {median[label] * 1e3:7.2f}"
              " ms")
    simulate = "dlcc.simulate(name)"
    for measured in (simulate, "simulate, Python metrics"):
        for loop in ("kernel.run (the loop)", "run_spec (loop as run)"):
            print(f"  {measured} / {loop}: {median[measured] / median[loop]:.3f} x (median), "
                  f"{best[measured] / best[loop]:.3f} x (best)")
    assert simulate_with_python_metrics(name).metrics == result.metrics  # the same numbers
    print(f"  plain Python loop / simulate: {median['plain Python loop'] / median[simulate]:.1f} x"
          f" (median), {best['plain Python loop'] / best[simulate]:.1f} x (best); target >= 15")


def simulate_phases(name: str, repeats: int) -> None:
    """What dlcc.simulate(name) spends around the kernel's loop, phase by phase (CPU time,
    medians of `repeats` alternating rounds of 5 calls each), and the page faults per call
    (fresh memory: the result's arrays and the temporaries around them)."""
    import resource

    from dlcc.model.description import motor_sources
    from dlcc.provenance import Provenance

    scenario = load_scenario(name)
    prepared = prepare(scenario)
    spec = closed_loop_spec(prepared)
    compiled = kernel.load_kernel()
    libraries = kernel.generated_libraries(spec)
    encoded = kernel.encode_spec(spec, spec.plant_model.dof, libraries)
    trace = kernel.run_compiled(spec, dynamics="auto")
    reference, robot = prepared.reference, prepared.robot.description
    measured = (trace.t, trace.q, reference.q, trace.qd, trace.tau_command, trace.tool_position,
                prepared.tool_desired, prepared.limits, prepared.position_limits)
    phases = {
        "load_scenario (remembered)": lambda: load_scenario(name),
        "prepare (remembered)": lambda: prepare(scenario),
        "closed_loop_spec": lambda: closed_loop_spec(prepared),
        "generated_libraries": lambda: kernel.generated_libraries(spec),
        "encode_spec": lambda: kernel.encode_spec(spec, spec.plant_model.dof, libraries),
        "kernel.run (the loop)": lambda: compiled.run(encoded, None),
        "metrics (compiled)": lambda: kernel.compiled_metrics(*measured),
        "metrics (Python twin)": lambda: compute_metrics(*measured),
        "torque bounds": lambda: prepared.limits.bounds(trace.qd),
        "provenance": lambda: Provenance.of(
            scenario, "fl", assumptions=robot.assumptions,
            motors=motor_sources(robot.motors, robot.armature)),
        "dlcc.simulate(name)": lambda: dlcc.simulate(name),
    }
    times = {label: [] for label in phases}
    faults = {label: 0 for label in phases}
    for _ in range(repeats):
        for label, call in phases.items():
            before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
            started = time.process_time()
            for _ in range(5):
                call()
            times[label].append((time.process_time() - started) / 5)
            faults[label] += resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before
    print(f"{name}: dlcc.simulate phase by phase (CPU time, median of {repeats} rounds of 5 "
          "calls; page faults per call)")
    for label, values in times.items():
        print(f"  {label:28s} {statistics.median(values) * 1e3:7.3f} ms  "
              f"{faults[label] / (5 * repeats):6.0f} faults")
    median = {label: statistics.median(values) for label, values in times.items()}
    print(f"  simulate / kernel.run: "
          f"{median['dlcc.simulate(name)'] / median['kernel.run (the loop)']:.3f} x (median)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", nargs="+", default=list(SCENARIOS))
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--payload-kg", type=float, default=0.5)
    parser.add_argument("--profile", action="store_true", help="profile one compiled run")
    parser.add_argument("--simulate-repeats", type=int, default=15,
                        help="repeats of dlcc.simulate against the loops (paper-ptp)")
    args = parser.parse_args()
    simulate_against_loops("paper-ptp", args.simulate_repeats)
    simulate_phases("paper-ptp", args.simulate_repeats)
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
    if args.profile:  # dlcc.simulate as a whole: the loop and everything around it
        profiler = cProfile.Profile()
        profiler.enable()
        for _ in range(10):
            dlcc.simulate(args.scenario[0])
        profiler.disable()
        pstats.Stats(profiler).sort_stats("tottime").print_stats(12)


if __name__ == "__main__":
    main()
