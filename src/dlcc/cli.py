"""The dlcc command line: argument parsing and output files only.

Exit status: 0 success; 2 bad input (the message names file, field, value and rule);
3 a simulation diverged; 130 interrupted.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from dlcc.errors import InputError, UnreachableError

EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3
EXIT_INTERRUPTED = 130

PAPER_IK_TABLE = (  # seed paper, Sec. 3.1 and Eqs. 20-21
    ("P_i", (0.3501, 0.5119, 0.6501), (0.9534, -0.3611, 0.0314, -0.0157, -1.4994, 0.0233)),
    ("P_f", (0.5253, -0.3212, 0.3092), (-0.6623, 0.0942, 0.5652, -0.5338, -1.0965, 0.3954)),
)


def _cmd_robots(args: argparse.Namespace) -> int:
    from dlcc.model import bundled_robots

    for name, description in bundled_robots().items():
        print(f"{name:12s} {description}")
    return 0


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from dlcc.scenario import bundled_scenarios

    for name, description in bundled_scenarios().items():
        print(f"{name:24s} {description}")
    return 0


def print_ik_table() -> None:
    """The paper's FK/IK table beside dlcc's values for seed6r."""
    from dlcc.robot import load_robot

    robot = load_robot("seed6r")
    print("seed6r against the paper's inverse-kinematics table (Sec. 3.1, Eqs. 20-21)")
    for label, point, angles in PAPER_IK_TABLE:
        point, angles = np.array(point), np.array(angles)
        pose = robot.fk(angles)
        solved = robot.ik(point, pose[:3, :3], q_seed=np.zeros(6))
        print(f"  {label} paper      = {np.array2string(point, precision=4)} m")
        print(f"      FK(paper q) = {np.array2string(pose[:3, 3], precision=4)} m   "
              f"|diff| = {1e3 * np.linalg.norm(pose[:3, 3] - point):.3f} mm")
        print(f"      q paper     = {np.array2string(angles, precision=4)} rad")
        print(f"      IK(point)   = {np.array2string(solved, precision=4)} rad   "
              f"max |diff| = {np.max(np.abs(solved - angles)):.2e} rad")


def _cmd_simulate(args: argparse.Namespace) -> int:
    from dlcc.output import write_simulation
    from dlcc.runner import simulate

    result = simulate(args.scenario, progress=sys.stderr.isatty())
    out = Path(args.out or f"dlcc-out/{result.scenario}")
    write_simulation(result, out)
    m = result.metrics
    print(f"{result.scenario}: status {result.status}, payload {result.payload_kg:g} kg")
    print(f"  max error {1e3 * m.max_error_m:.3f} mm at {m.max_error_time_s:.3f} s "
          f"(bound {1e3 * result.error_bound_m:g} mm), final {1e3 * m.final_error_m:.3f} mm, "
          f"RMS {1e3 * m.rms_error_m:.3f} mm")
    print(f"  max torque ratio {m.max_torque_ratio:.3f} (joint {m.max_torque_ratio_joint} at "
          f"{m.max_torque_ratio_time_s:.3f} s), saturated: {m.saturated}")
    print(f"  outputs in {out}/")
    if result.status != "ok":
        print(f"dlcc: {result.message}", file=sys.stderr)
        return EXIT_DIVERGED
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    print_ik_table()
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dlcc", description="Feedback-linearization control and dynamic load carrying "
        "capacity (DLCC) of 6R manipulators.")
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("robots", help="list the bundled robots").set_defaults(run=_cmd_robots)
    commands.add_parser("scenarios", help="list the bundled scenarios").set_defaults(
        run=_cmd_scenarios)
    sim = commands.add_parser("simulate", help="simulate a scenario (bundled name or .toml)")
    sim.add_argument("scenario")
    sim.add_argument("--out", help="output folder (default dlcc-out/<scenario>)")
    sim.set_defaults(run=_cmd_simulate)
    commands.add_parser("demo", help="the main job on the bundled default").set_defaults(
        run=_cmd_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except (InputError, UnreachableError) as exc:
        print(f"dlcc: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("dlcc: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
