"""The commands that compute a result from a scenario, each a Job on the one skeleton
(dlcc.cli.skeleton.produce): simulate, capacity, tradeoff, controllers, optimal-capacity,
threshold, motor-sizing, and demo (the paper's IK table and the DLCC of paper-ptp)."""

from __future__ import annotations

import argparse
import os
import sys
import warnings

from dlcc.cli.skeleton import (
    EXIT_DIVERGED,
    EXIT_INTERRUPTED,
    EXIT_NOT_SOLVED,
    Job,
    produce,
)
from dlcc.errors import InputError


def check_workers(args: argparse.Namespace) -> None:
    """InputError unless --workers, --scheduler and --connect-timeout (and
    $DLCC_CONNECT_TIMEOUT_S) are usable; sets the environment DaskExecutor reads."""
    from dlcc.analysis.executors import (
        CONNECT_TIMEOUT_ENV,
        MAX_CONNECT_TIMEOUT_S,
        MAX_LOCAL_WORKERS,
        check_scheduler_address,
        connect_timeout_s,
    )
    from dlcc.schema import check_number, parse_decimal

    if args.workers < 1:
        raise InputError("command line", "--workers", args.workers, "must be >= 1")
    if args.workers > MAX_LOCAL_WORKERS:
        raise InputError("command line", "--workers", args.workers,
                         f"must be <= {MAX_LOCAL_WORKERS} (local processes or threads)")
    if args.scheduler is not None:
        check_scheduler_address(args.scheduler)
    if args.connect_timeout is not None:
        check_number("command line", "--connect-timeout",
                     parse_decimal("command line", "--connect-timeout", args.connect_timeout),
                     exclusive_minimum=0.0, maximum=MAX_CONNECT_TIMEOUT_S)
        os.environ[CONNECT_TIMEOUT_ENV] = args.connect_timeout  # what DaskExecutor reads
    connect_timeout_s()  # a bad $DLCC_CONNECT_TIMEOUT_S: exit 2 now, not at connect time


def _workers(args: argparse.Namespace) -> dict:
    return {"workers": args.workers, "scheduler": args.scheduler, "executor": args.executor}


def _interrupted(result) -> int:
    return EXIT_INTERRUPTED if result.status == "interrupted" else 0


def _figures(result, folder):
    """The figures the result draws (its own `figures()`), into its folder."""
    return [(folder, result.figures())]


def simulate(args: argparse.Namespace) -> int:
    """Simulate a scenario; exit 3 if the run diverged."""
    from dlcc.simulation.runner import simulate as run

    def diverged(result) -> None:
        if result.status != "ok":
            print(f"dlcc: {result.message}", file=sys.stderr)

    return produce(args, Job(
        label=f"simulate {args.scenario}", unit="step",
        compute=lambda scenario, folder, progress: run(scenario, progress=progress),
        text=lambda scenario, result, folder: result.describe(folder=folder, scenario=scenario),
        figures=_figures, before_drawing=diverged,
        status=lambda result: EXIT_DIVERGED if result.status != "ok" else 0))


def run_capacity(args: argparse.Namespace) -> int:
    """DLCC search with outputs; returns the exit status."""
    from dlcc.analysis.capacity_search import capacity

    return produce(args, Job(
        label=f"DLCC {args.scenario}",
        compute=lambda scenario, folder, progress: capacity(scenario, progress=progress,
                                                            **_workers(args)),
        figures=_figures, status=_interrupted))


def capacity(args: argparse.Namespace) -> int:
    """The DLCC search of a scenario."""
    check_workers(args)
    return run_capacity(args)


def tradeoff(args: argparse.Namespace) -> int:
    """The gain sweep of a scenario: accuracy against torque."""
    from dlcc.analysis.tradeoff import tradeoff as sweep

    check_workers(args)

    def text(scenario, result, folder) -> str:
        grid = len(scenario.tradeoff.natural_frequency) * len(scenario.tradeoff.damping_ratio)
        return result.describe(folder=folder, grid=grid)

    return produce(args, Job(
        label=f"trade-off {args.scenario}", unit="point",
        compute=lambda scenario, folder, progress: sweep(scenario, progress=progress,
                                                         **_workers(args)),
        text=text, figures=_figures,
        status=lambda result: EXIT_INTERRUPTED if result.interrupted else 0))


def controllers(args: argparse.Namespace) -> int:
    """The DLCC of a scenario under each control law."""
    from dlcc.analysis.controllers import controllers as compare_laws
    from dlcc.simulation.scenario import CONTROL_LAWS

    check_workers(args)
    laws = [law.strip() for law in args.laws.split(",")] if args.laws else list(CONTROL_LAWS)
    for law in laws:
        if law not in CONTROL_LAWS:
            raise InputError("command line", "--laws", law,
                             f"each must be one of {', '.join(CONTROL_LAWS)}")
    if args.tuned:
        from dlcc.analysis.tuning import SETTINGS

        if not args.laws:  # every law dlcc can tune
            laws = [law for law in laws if law in SETTINGS]
        for law in laws:
            if law not in SETTINGS:
                raise InputError("command line", "--laws", law, "--tuned compares laws dlcc "
                                 f"can tune: each must be one of {', '.join(SETTINGS)}")
        return _tuned_controllers(args, laws)
    def compute(scenario, folder, progress):
        result = compare_laws(scenario, laws, progress=progress, **_workers(args))
        if args.optimal_bound and result.status != "interrupted":
            result = result.with_optimal_bound(scenario)
        return result

    return produce(args, Job(
        label=f"controllers {args.scenario}", unit="law", compute=compute,
        text=lambda scenario, result, folder: result.describe(
            folder=folder, asked=len(laws), scenario=scenario),
        figures=_figures, status=_interrupted))


def _tuned_controllers(args: argparse.Namespace, laws: list[str]) -> int:
    """`dlcc controllers --tuned`: each law tuned first (dlcc tune, --budget searches), the
    comparison at the tuned settings, each law's settings after the table."""
    from dlcc.analysis.tuning import tuned_controllers, tuned_lines

    if not 1 <= args.budget <= 10_000:
        raise InputError("command line", "--budget", args.budget, "must be 1 to 10000")
    tuned: list = []

    def compute(scenario, folder, progress):
        compared, found = tuned_controllers(scenario, laws, args.budget, progress=progress,
                                            **_workers(args))
        tuned.extend(found)
        return compared

    return produce(args, Job(
        label=f"controllers --tuned {args.scenario}", unit="law", compute=compute,
        text=lambda scenario, result, folder: "\n".join([result.describe(
            folder=folder, asked=len(laws), scenario=scenario), *tuned_lines(tuned)]),
        figures=_figures, status=_interrupted))


def optimal(args: argparse.Namespace) -> int:
    """The optimal-control DLCC (CasADi + IPOPT); exit 5 if the finest solve failed."""
    from dlcc.analysis.optimal import SolverSettings, optimal_capacity

    settings = SolverSettings(transcription=args.transcription, rk4_steps=args.rk4_steps,
                              max_iterations=args.max_iterations, hessian=args.hessian)

    def compute(scenario, folder, progress):
        return optimal_capacity(scenario, args.intervals, refinements=args.refinements,
                                mesh_tolerance=args.mesh_tolerance, objective=args.objective,
                                path=args.path, payload_kg=args.payload_kg,
                                check_replay=not args.no_replay, progress=progress,
                                settings=settings)

    def below_the_motion(result) -> None:
        gain = result.gain_over_motion
        if result.objective == "payload" and gain is not None and gain < 1.0:
            warnings.warn("the optimum lies below the inverse-dynamics capacity of the "
                          "scenario's own motion: IPOPT found a worse local optimum, or N is "
                          "too coarse; try more --intervals", stacklevel=1)

    def status(result) -> int:
        best = result.best
        if not best.solved:
            print(f"dlcc: optimal-capacity: not solved at N = {best.intervals}: {best.status} "
                  f"(IPOPT: {best.solver_status}): {best.message}", file=sys.stderr)
            return EXIT_NOT_SOLVED
        return 0

    return produce(args, Job(
        label=f"optimal-capacity {args.scenario}", unit="solve", compute=compute,
        figures=_figures, before_drawing=below_the_motion, status=status))


def threshold(args: argparse.Namespace) -> int:
    """The smallest value of a parameter at which a payload passes every constraint."""
    from dlcc.analysis.sizing import threshold as bisect

    return produce(args, Job(
        label=f"threshold {args.scenario}",
        compute=lambda scenario, folder, progress: bisect(
            scenario, args.path, args.low, args.high, args.payload_kg, spread=args.spread,
            tolerance=args.tolerance, progress=progress),
        figures=_figures))


def motor_sizing(args: argparse.Namespace) -> int:
    """The smallest motor scaling that carries a target payload, and the DLCC gained."""
    from dlcc.analysis.sizing import motor_sizing as size

    check_workers(args)
    gain = {} if args.gain_factor is None else {"gain_factor": args.gain_factor}
    return produce(args, Job(
        label=f"motor sizing {args.scenario}", unit="search",
        compute=lambda scenario, folder, progress: size(
            scenario, args.target_kg, scale_speed=args.scale_speed, progress=progress,
            **_workers(args), **gain),  # without --gain-factor, motor_sizing's default
        figures=_figures))


def demo(args: argparse.Namespace) -> int:
    """The main job on the bundled default: the paper's IK table and the DLCC of paper-ptp."""
    from dlcc.cli.commands.robot import print_ik_table
    from dlcc.cli.parser import build_parser

    print_ik_table()
    print()
    # the capacity command's own parser fills in every default, so the two cannot drift apart
    argv = ["capacity", "paper-ptp", *(["--out", args.out] if args.out else []),
            *(["--no-plots"] if args.no_plots else [])]
    return run_capacity(build_parser().parse_args(argv))
