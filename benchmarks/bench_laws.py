"""Benchmark: one closed-loop simulation per control law on each engine, in one run.

Run on demand: `.venv/bin/python benchmarks/bench_laws.py [--scenario NAME] [--repeats N]
[--laws fl,sdre] [--engines generated,compiled]` (the Python twin of sdre, a scipy CARE per
sample, takes about 45 s a run on paper-ptp: leave it out with --engines). Times the loop
itself (`runner.run_spec` on a resolved ClosedLoopSpec, no metrics), the laws and engines
alternating so the machine's drift hits all alike; reports the best and median of
the repeats in ms, and each law's cost against FL on the same engine.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

from dlcc.simulation.runner import closed_loop_spec, prepare, run_spec
from dlcc.simulation.scenario import CONTROL_LAWS, load_scenario

ENGINES = ("generated", "compiled", "python")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", default="paper-ptp")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--payload-kg", type=float, default=0.5)
    parser.add_argument("--laws", default=",".join(CONTROL_LAWS),
                        help="comma-separated laws (fl is always timed: the reference)")
    parser.add_argument("--engines", default=",".join(ENGINES),
                        help="comma-separated engines")
    args = parser.parse_args()
    laws = ("fl", *(law for law in args.laws.split(",") if law != "fl"))
    engines = tuple(args.engines.split(","))
    for name, chosen, known in (("law", laws, CONTROL_LAWS), ("engine", engines, ENGINES)):
        unknown = [value for value in chosen if value not in known]
        if unknown:
            parser.error(f"--{name}s: unknown {name} {unknown[0]!r} (allowed: "
                         f"{', '.join(known)})")
    scenario = load_scenario(args.scenario)
    prepared = prepare(scenario)
    specs = {law: closed_loop_spec(prepared, args.payload_kg,
                                   replace(scenario.controller, law=law,
                                           model_payload="none"))
             for law in laws}
    times = {(law, engine): [] for law in laws for engine in engines}
    for spec in specs.values():  # warm-up
        for engine in engines:
            run_spec(spec, engine)
    for _ in range(args.repeats):
        for (law, engine), values in times.items():
            started = time.perf_counter()
            run_spec(specs[law], engine)
            values.append(time.perf_counter() - started)
    steps = len(prepared.reference.t) - 1
    print(f"{args.scenario}: {steps} RK4 steps, payload {args.payload_kg:g} kg (unknown to the "
          f"controller), {args.repeats} repeats; the loop alone")
    best = {key: min(values) for key, values in times.items()}
    for law in laws:
        cells = []
        for engine in engines:
            values = sorted(times[(law, engine)])
            cells.append(f"{engine} best {1e3 * best[(law, engine)]:7.1f} ms median "
                         f"{1e3 * values[len(values) // 2]:7.1f} ms "
                         f"(x{best[(law, engine)] / best[('fl', engine)]:.2f} of fl)")
        ratios = []
        if {"compiled", "generated"} <= set(engines):
            library = best[(law, "compiled")] / best[(law, "generated")]
            ratios.append(f"generated x{library:.2f} faster than the library loop")
        if {"python", "generated"} <= set(engines):
            twin = best[(law, "python")] / best[(law, "generated")]
            ratios.append(f"x{twin:.1f} than the twin")
        print(f"  {law:13s} " + "  ".join(cells) + "  " + ", ".join(ratios))


if __name__ == "__main__":
    main()
