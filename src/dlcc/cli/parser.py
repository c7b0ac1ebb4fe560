"""The argument parser of the dlcc command line (`build_parser`).

Every command is one row of COMMANDS: its name, its one-line help, the function that runs it
("module:function" below dlcc.cli.commands, imported only when the command runs) and the
function that adds its arguments. `build_parser(only=NAME)` adds the arguments of that
command alone (what `main` does: a command's defaults may come from a heavy module, e.g.
optimal-capacity's from CasADi's), the others with their help only; `build_parser()` adds
every command's arguments (the reference docs walk it).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from importlib import import_module

COMMANDS_PACKAGE = "dlcc.cli.commands"


def _runner(target: str) -> Callable[[argparse.Namespace], int]:
    """The command function "module:function" (below dlcc.cli.commands), imported on call."""
    def run(args: argparse.Namespace) -> int:
        module, name = target.split(":")
        return getattr(import_module(f"{COMMANDS_PACKAGE}.{module}"), name)(args)
    run.__qualname__ = run.__name__ = target.replace(":", ".")
    return run


def _add_set(command: argparse.ArgumentParser) -> None:
    command.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE",
        help="override a scenario value before validation, dotted key and TOML value "
             "(repeatable; a bare word is a string where the field wants one), e.g. --set "
             "payload_kg=0.5 --set controller.model_payload=true; array indices count from 0 "
             "(robot.links[1].a is joint 2's)")


def _add_until(command: argparse.ArgumentParser) -> None:
    command.add_argument(
        "--until", type=float, metavar="SECONDS",
        help="stop the simulation at this time, maybe before the motion ends: a partial run, "
             "marked so in its output (the scenario key until_s; capacity searches refuse it)")


def _add_no_plots(command: argparse.ArgumentParser) -> None:
    command.add_argument("--no-plots", action="store_true",
                         help="write the results only, no figures (matplotlib is not loaded)")


def _add_workers(command: argparse.ArgumentParser) -> None:
    from dlcc.analysis.executors import EXECUTORS

    command.add_argument("--workers", type=int, default=1, help="local workers")
    command.add_argument("--executor", choices=EXECUTORS, default="processes",
                         help="what the local workers are (default processes)")
    command.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://host:8786")
    command.add_argument("--connect-timeout", metavar="SECONDS",
                         help="longest wait for the Dask scheduler (default 10 s, or "
                         "$DLCC_CONNECT_TIMEOUT_S)")


def _out(command: argparse.ArgumentParser, default: str) -> None:
    command.add_argument("--out", help=f"output folder (default {default})")


def _simulate(sim: argparse.ArgumentParser) -> None:
    sim.add_argument("scenario")
    _out(sim, "dlcc-out/<scenario>")
    _add_until(sim)
    _add_set(sim)
    _add_no_plots(sim)


def _search(name: str) -> Callable[[argparse.ArgumentParser], None]:
    """The arguments of capacity and tradeoff (a search of the scenario on workers)."""
    def add(sub: argparse.ArgumentParser) -> None:
        sub.add_argument("scenario")
        _out(sub, f"dlcc-out/<scenario>-{name}")
        _add_workers(sub)
        _add_set(sub)
        _add_no_plots(sub)
    return add


def _controllers(laws: argparse.ArgumentParser) -> None:
    from dlcc.control.laws import LAWS  # the registry: the only list of laws

    laws.add_argument("scenario")
    laws.add_argument("--laws", help=f"comma-separated laws (default all: {', '.join(LAWS)})")
    laws.add_argument("--tuned", action="store_true",
                      help="compare the laws each at its best: tune each one first (dlcc "
                      "tune with --budget DLCC searches)")
    laws.add_argument("--budget", type=int, default=12,
                      help="DLCC searches per law with --tuned (default 12)")
    laws.add_argument("--optimal-bound", action="store_true",
                      help="also solve the optimal-control DLCC (dlcc optimal-capacity) and "
                      "compare each law with it (table and figure)")
    _out(laws, "dlcc-out/<scenario>-controllers")
    _add_workers(laws)
    _add_no_plots(laws)
    _add_set(laws)


def _tune(tune: argparse.ArgumentParser) -> None:
    from dlcc.analysis.tuning import DEFAULT_BUDGET, SETTINGS

    tune.add_argument("scenario")
    tune.add_argument("--law", required=True, choices=tuple(SETTINGS),
                      help="the control law whose settings are tuned")
    tune.add_argument("--budget", type=int, default=DEFAULT_BUDGET,
                      help=f"DLCC searches at most (default {DEFAULT_BUDGET})")
    tune.add_argument("--resume", action="store_true",
                      help="continue the tuning in --out, keeping its points")
    _out(tune, "dlcc-out/<scenario>-tune")
    _add_workers(tune)
    _add_set(tune)
    _add_no_plots(tune)


def _optimal(optimal: argparse.ArgumentParser) -> None:
    from dlcc.analysis.optimal import (
        DEFAULT_INTERVALS,
        DEFAULT_REFINEMENTS,
        HESSIANS,
        MESH_TOLERANCE,
        OBJECTIVES,
        PATHS,
        TRANSCRIPTIONS,
        SolverSettings,
    )

    solver = SolverSettings()
    optimal.add_argument("scenario")
    optimal.add_argument("--intervals", type=int, default=DEFAULT_INTERVALS,
                         help=f"intervals N of the first solve (default "
                         f"{DEFAULT_INTERVALS}); then 2N, 4N ... until converged")
    optimal.add_argument("--refinements", type=int, default=DEFAULT_REFINEMENTS,
                         help=f"at most this many solves after the first, each doubling N "
                         f"(default {DEFAULT_REFINEMENTS})")
    optimal.add_argument("--mesh-tolerance", type=float, default=MESH_TOLERANCE,
                         help=f"stop refining when a doubling moves the optimum less than this "
                         f"share (default {MESH_TOLERANCE:g}; 0: every refinement)")
    optimal.add_argument("--path", choices=PATHS, default="free",
                         help="free motion, or the scenario's joint path with its timing free")
    optimal.add_argument("--objective", choices=OBJECTIVES, default="payload",
                         help="largest payload in the scenario's time, or shortest time for "
                         "--payload-kg (default the scenario's payload_kg)")
    optimal.add_argument("--payload-kg", type=float, help="payload of --objective time (kg)")
    optimal.add_argument("--transcription", choices=TRANSCRIPTIONS,
                         default=solver.transcription,
                         help="Hermite-Simpson collocation in inverse-dynamics form (the "
                         "default: the acceleration quadratic on an interval, RNEA torques), "
                         "the acceleration constant on an interval, or multiple shooting (RK4 "
                         "of the ABA, the torque constant on an interval)")
    optimal.add_argument("--hessian", choices=HESSIANS, default=solver.hessian,
                         help="IPOPT's Hessian: exact, or limited-memory (BFGS)")
    optimal.add_argument("--rk4-steps", type=int, default=solver.rk4_steps,
                         help=f"RK4 steps per shooting interval (default {solver.rk4_steps})")
    optimal.add_argument("--max-iterations", type=int, default=solver.max_iterations,
                         help=f"IPOPT's iteration limit (default {solver.max_iterations})")
    optimal.add_argument("--no-replay", action="store_true",
                         help="skip the replay of the optimal motion through the closed loop")
    optimal.add_argument("--out", help="output folder (default dlcc-out/<scenario>-optimal)")
    _add_set(optimal)
    _add_no_plots(optimal)


def _study(study: argparse.ArgumentParser) -> None:
    study.add_argument("study")
    study.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="override a key of the study file itself (samples, seed, "
                       "parameters[0].values, ...; a TOML value); repeatable")
    _out(study, "dlcc-out/<study>")
    study.add_argument("--resume", action="store_true",
                       help="continue the unfinished study in --out, keeping its points")
    _add_workers(study)
    _add_no_plots(study)


def _threshold(limit: argparse.ArgumentParser) -> None:
    limit.add_argument("scenario")
    limit.add_argument("--path", action="append", required=True,
                       help="dotted path of the parameter (repeat to link paths, e.g. "
                       "--path robot.links[1].mass --path robot.links[2].mass)")
    limit.add_argument("--low", type=float, required=True, help="lower end of the search")
    limit.add_argument("--high", type=float, required=True, help="upper end of the search")
    limit.add_argument("--payload-kg", type=float, required=True, help="payload (kg)")
    limit.add_argument("--spread", choices=("value", "factor"), default="value",
                       help="the numbers are values, or factors on the nominal value")
    limit.add_argument("--tolerance", type=float,
                       help="bisection tolerance (default (high - low) / 1000)")
    limit.add_argument("--out", help="output folder (default dlcc-out/<scenario>-threshold)")
    _add_set(limit)
    _add_no_plots(limit)


def _motor_sizing(sizing: argparse.ArgumentParser) -> None:
    sizing.add_argument("scenario")
    sizing.add_argument("--target-kg", type=float, required=True, help="target payload (kg)")
    sizing.add_argument("--scale-speed", action="store_true",
                        help="scale the no-load speed ws with the stall torque Us")
    sizing.add_argument("--gain-factor", type=float,
                        help="factor on one joint's motor for the DLCC gained (default 1.25)")
    sizing.add_argument("--out", help="output folder (default dlcc-out/<scenario>-motor-sizing)")
    _add_workers(sizing)
    _add_set(sizing)
    _add_no_plots(sizing)


def _inspect(inspect: argparse.ArgumentParser) -> None:
    inspect.add_argument("robot", help="bundled robot name or .toml/.urdf file")
    inspect.add_argument("--pose", metavar="Q1,...", help="joint angles (rad) of the holding "
                         "capacity, comma-separated (default the zero pose, or the nearest "
                         "pose inside the limits where zero is outside them)")
    inspect.add_argument("--set", action="append", default=[], metavar="PATH=VALUE",
                         help="override a path of the robot's record (links[2].armature=0.1, "
                         "tool.mass=0.5, motors.stall_torque=[...]); repeatable")


def _export_mjcf(mjcf: argparse.ArgumentParser) -> None:
    mjcf.add_argument("robot", help="bundled robot name or .toml/.urdf file")
    mjcf.add_argument("out", help="output .xml file")
    mjcf.add_argument("--payload-kg", type=float, default=0.0, help="payload at the tool (kg)")


def _excitation(excite: argparse.ArgumentParser) -> None:
    excite.add_argument("robot", help="bundled robot name or .toml file")
    excite.add_argument("--duration", type=float, default=10.0,
                        help="the motion's period and length (s, default 10)")
    excite.add_argument("--harmonics", type=int, default=5,
                        help="Fourier harmonics per joint (default 5)")
    excite.add_argument("--seed", type=int, default=0, help="seed of the optimiser's starts")
    excite.add_argument("--step", type=float, default=0.001,
                        help="the scenario's time step (s, default 0.001)")
    _out(excite, "dlcc-out/<robot>-excitation")


def _identify(ident: argparse.ArgumentParser) -> None:
    from dlcc.analysis.identification import DEFAULT_CUTOFF_HZ

    ident.add_argument("robot", help="bundled robot name or .toml file (the prior)")
    ident.add_argument("logs", nargs="+", metavar="LOG",
                       help="dlcc simulate run folders, or CSVs with t_s, q1_rad ..., "
                       "tau1_nm ... (and optionally qd1_rad_s ...)")
    ident.add_argument("--cutoff-hz", type=float, default=DEFAULT_CUTOFF_HZ,
                       help="cut-off of the zero-phase Butterworth filter (Hz, default "
                       f"{DEFAULT_CUTOFF_HZ:g})")
    _out(ident, "dlcc-out/<robot>-identify")
    _add_no_plots(ident)


def _compare(compare: argparse.ArgumentParser) -> None:
    compare.add_argument("run_dir", help="output folder of dlcc simulate")
    compare.add_argument("measured", help="CSV with t_s, q1_rad ... q6_rad columns")
    compare.add_argument("--out", help="output folder (default RUN_DIR/compare)")
    _add_no_plots(compare)


def _experiment(experiment: argparse.ArgumentParser) -> None:
    experiment.add_argument("scenario")
    experiment.add_argument("--out", help="output folder (default "
                            "dlcc-out/<scenario>-experiment)")
    _add_until(experiment)
    _add_set(experiment)
    _add_no_plots(experiment)


def _plot(plot: argparse.ArgumentParser) -> None:
    plot.add_argument("run_dirs", nargs="+", metavar="RUN_DIR",
                      help="output folders of dlcc simulate")
    plot.add_argument("--out", help="output folder (default: the run folder if one, else "
                      "dlcc-out/plot)")


def _animate(animate: argparse.ArgumentParser) -> None:
    animate.add_argument("run_dir", help="output folder of dlcc simulate")
    animate.add_argument("--out", help="output .gif file (default RUN_DIR/animation.gif)")
    animate.add_argument("--frames", type=int, default=60,
                         help="frames, evenly spread over the run (default 60)")
    animate.add_argument("--fps", type=int, default=15, help="frames per second (default 15)")
    animate.add_argument("--size", type=float,
                         help="width and height of the frames in inches (default 8)")
    animate.add_argument("--dpi", type=int,
                         help="pixels per inch (default 100: 800 x 800 pixels)")


def _report(report: argparse.ArgumentParser) -> None:
    report.add_argument("dir", metavar="DIR", help="output folder of any dlcc command")
    report.add_argument("--out", help="output .html file (default DIR/report.html)")


def _demo(demo: argparse.ArgumentParser) -> None:
    _out(demo, "dlcc-out/paper-ptp-capacity")
    _add_no_plots(demo)


def _show(kind: str) -> Callable[[argparse.ArgumentParser], None]:
    """A listing that can print one bundled file whole (--show NAME)."""
    def add(command: argparse.ArgumentParser) -> None:
        command.add_argument("--show", metavar="NAME",
                             help=f"print the bundled {kind} file NAME (to copy and edit)")
    return add


def _nothing(command: argparse.ArgumentParser) -> None:
    """A command without arguments."""


# name, help, the function that runs it, the function that adds its arguments
COMMANDS: tuple[tuple[str, str, str, Callable[[argparse.ArgumentParser], None]], ...] = (
    ("robots", "list the bundled robots", "listing:robots", _nothing),
    ("scenarios", "list the bundled scenarios", "listing:scenarios", _show("scenario")),
    ("simulate", "simulate a scenario (bundled name or .toml)", "results:simulate", _simulate),
    ("capacity", "DLCC search of a scenario", "results:capacity", _search("capacity")),
    ("tradeoff", "gain sweep: accuracy vs torque", "results:tradeoff", _search("tradeoff")),
    ("controllers", "DLCC of a scenario under each control law: table and bar figure",
     "results:controllers", _controllers),
    ("tune", "the settings of a control law that maximise the DLCC (differential evolution "
     "over DLCC searches, inside the stability and chattering bounds)", "tune:tune", _tune),
    ("optimal-capacity", "optimal-control DLCC (CasADi + IPOPT): the heaviest payload any "
     "motion carries between the scenario's end poses in its time", "results:optimal",
     _optimal),
    ("studies", "list the bundled studies", "listing:studies", _show("study")),
    ("study", "sweep, Monte Carlo or sensitivity study of the DLCC (bundled name or .toml)",
     "study:study", _study),
    ("threshold", "smallest value of a parameter at which a payload passes every constraint "
     "(bisection)", "results:threshold", _threshold),
    ("motor-sizing", "smallest motor scaling that carries a target payload, and the DLCC "
     "gained per joint", "results:motor_sizing", _motor_sizing),
    ("inspect", "a robot's joints, limits, masses, motors, tool frame, reach and holding "
     "capacity at a pose", "robot:inspect", _inspect),
    ("export-mjcf", "write a robot as a MuJoCo MJCF file", "robot:export_mjcf", _export_mjcf),
    ("excitation", "an exciting motion for identification: a joint-table scenario optimised "
     "for the regressor's condition number", "identify:excitation", _excitation),
    ("identify", "identify a robot's masses, inertias, armature and friction from its logs "
     "(writes a robot file)", "identify:identify", _identify),
    ("compare", "compare a simulate run with measured angles", "runs:compare", _compare),
    ("experiment", "simulation vs realistic-plant workflow", "runs:experiment", _experiment),
    ("plot", "figures of one or more simulate runs, overlaid", "runs:plot", _plot),
    ("animate", "GIF of the arm moving in a simulate run", "runs:animate", _animate),
    ("report", "one-page self-contained HTML report of an output folder (verdict, numbers, "
     "assumptions, figures)", "runs:report", _report),
    ("demo", "the main job on the bundled default: the paper's IK table and the DLCC of "
     "paper-ptp", "results:demo", _demo),
)


class _Version(argparse.Action):
    """--version: dlcc's version, read (importlib.metadata) only when asked for."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help=None):
        super().__init__(option_strings, dest, nargs=0, default=default, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from dlcc import __version__

        print(f"dlcc {__version__}")  # on stdout, as argparse's own version action
        parser.exit()


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The dlcc argument parser: every command with its arguments, or (only=NAME) the
    arguments of that command alone, the others listed with their help."""
    parser = argparse.ArgumentParser(
        prog="dlcc", description="Feedback-linearization control and dynamic load carrying "
        "capacity (DLCC) of 6R manipulators.")
    parser.add_argument("--version", action=_Version, help="show the version and exit")
    commands = parser.add_subparsers(dest="command", required=True)
    for name, text, target, add_arguments in COMMANDS:
        command = commands.add_parser(name, help=text)
        if only is None or only == name:
            add_arguments(command)
        command.set_defaults(run=_runner(target))
    return parser


def command_of(argv: list[str]) -> str | None:
    """The command an argument list names (its first word that is no option), if any."""
    names = {row[0] for row in COMMANDS}
    first = next((word for word in argv if not word.startswith("-")), None)
    return first if first in names else None
