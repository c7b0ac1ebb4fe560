"""The identification commands: `dlcc excitation` (an exciting motion for a robot, as a
scenario) and `dlcc identify` (the robot's parameters from its logs, as a robot file)."""

from __future__ import annotations

import argparse
from pathlib import Path

from dlcc.cli.skeleton import Job, check_out, mark, produce
from dlcc.stages import reach


def _reference(robot) -> str:
    """What loads the robot again from anywhere: its catalog name or its file's absolute
    path."""
    from dlcc.model import catalog
    from dlcc.model.description import robot_reference

    reference = robot_reference(robot.description)
    return reference if catalog.is_catalog_name(reference) else str(Path(reference).resolve())


def _stem(robot) -> str:
    """The robot's name fit for a folder name (a catalog arm's without its prefix)."""
    from dlcc.model import catalog

    return robot.name.removeprefix(catalog.PREFIX)


def excitation(args: argparse.Namespace) -> int:
    """Design an exciting motion for a robot; write it as a joint-table scenario."""
    from dlcc.analysis.identification import design_excitation, write_excitation
    from dlcc.dynamics.robot import load_robot
    from dlcc.io.output import write_result_folder
    from dlcc.model.description import robot_files

    reach("loading")
    robot = load_robot(args.robot)
    robot_ref = _reference(robot)
    out = Path(args.out or Path("dlcc-out") / f"{_stem(robot)}-excitation")
    check_out(out, robot_files(robot_ref), args.command)
    reach("simulating")
    found = design_excitation(robot, args.duration, harmonics=args.harmonics, seed=args.seed)
    reach("writing")
    write_result_folder(out, lambda stage: write_excitation(found, robot_ref, stage,
                                                            step=args.step),
                        lambda: [], plots=False)
    mark(out, args)
    print(f"excitation of {robot.name}: {args.duration:g} s, {args.harmonics} harmonics per "
          f"joint, condition number {found.condition:.4g} (base regressor, columns scaled), "
          f"peak torque use {found.peak_torque_use:.2f} of the motor bounds\n"
          f"written to {out}/ (dlcc simulate {out / 'excitation.toml'})")
    return 0


def identify(args: argparse.Namespace) -> int:
    """Identify a robot's parameters from logs; write identified.toml and identify.json."""
    from dlcc.analysis.identification import identify as run_identify
    from dlcc.dynamics.robot import load_robot
    from dlcc.model.description import robot_files

    def prepare(args):
        reach("loading")
        robot = load_robot(args.robot)
        out = Path(args.out or Path("dlcc-out") / f"{_stem(robot)}-identify")
        check_out(out, (*robot_files(_reference(robot)), *args.logs), args.command)
        return robot, out

    return produce(args, Job(
        prepare=prepare, unit=None, stage="simulating",
        compute=lambda robot, folder, progress: run_identify(
            robot, list(args.logs), cutoff_hz=args.cutoff_hz),
        figures=lambda result, folder: [(folder, result.figures())]))
