"""The commands on a robot: `dlcc inspect`, `dlcc export-mjcf`, and the seed paper's
inverse-kinematics table that `dlcc demo` prints."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from dlcc.errors import InputError

# what each optional motors-file field does in dlcc (dlcc.control.motors, simulation.constraints,
# simulation.mujoco_plant), as `dlcc inspect` says it beside the values
MOTOR_FIELD_ROLES = (
    ("gear_ratio", "", "the MuJoCo <dcmotor> gear"),
    ("efficiency", "", "with gear_ratio, Us from the motor side"),
    ("continuous_torque", " N m", "the continuous rating: a DLCC bound"),
    ("coulomb_friction", " N m", "in both plants, after the envelope"),
    ("viscous_friction", " N m s/rad", "in both plants, after the envelope"),
)
PAPER_IK_TABLE = (  # seed paper, Sec. 3.1 and Eqs. 20-21
    ("P_i", (0.3501, 0.5119, 0.6501), (0.9534, -0.3611, 0.0314, -0.0157, -1.4994, 0.0233)),
    ("P_f", (0.5253, -0.3212, 0.3092), (-0.6623, 0.0942, 0.5652, -0.5338, -1.0965, 0.3954)),
)



def print_ik_table() -> None:
    """The paper's FK/IK table beside dlcc's values for seed6r."""
    import numpy as np

    from dlcc.dynamics.robot import load_robot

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



def parse_pose(text: str | list | None, robot):
    """--pose "q1,...,qn" (rad, within the joint limits) as an array, or the zero pose; any
    other value is one InputError naming --pose, the value and the form expected."""
    import math

    import numpy as np

    from dlcc.schema import DECIMAL

    if text is None:
        return default_pose(robot)[0]
    if not isinstance(text, str):  # argparse drops a value "--" and passes [] instead
        text = "--"
    d = robot.description
    form = (f"needs {d.dof} joint angles (rad) separated by commas, each within the joint's "
            f"limits, e.g. --pose={','.join(['0'] * d.dof)}")
    cells = text.split(",")
    if len(cells) != d.dof:
        raise InputError("command line", "--pose", text, f"{form}; got {len(cells)} value(s)")
    pose = np.zeros(d.dof)
    for j, cell in enumerate(cells):
        cell = cell.strip(" \t\r\n")
        if not DECIMAL.fullmatch(cell) or not math.isfinite(float(cell)):
            raise InputError("command line", "--pose", text, f"{form}; joint {j + 1}'s "
                             f"{cell!r} is not a finite plain decimal number")
        pose[j] = float(cell)
        if not d.q_min[j] <= pose[j] <= d.q_max[j]:
            raise InputError("command line", "--pose", text, f"{form}; joint {j + 1}'s "
                             f"{cell} is outside its limits [{d.q_min[j]:.4g}, "
                             f"{d.q_max[j]:.4g}]")
    return pose


def default_pose(robot):
    """The pose `dlcc inspect` uses without --pose: zero, or where zero is outside a joint's
    limits, the nearest pose inside them (each such joint at its nearer limit); with a note
    saying which joints moved (None when zero is inside)."""
    import numpy as np

    d = robot.description
    pose = np.clip(np.zeros(d.dof), d.q_min, d.q_max)
    moved = [j + 1 for j in range(d.dof) if pose[j] != 0.0]
    if not moved:
        return pose, None
    from dlcc.model.checks import joint_list

    return pose, (f"the zero pose is outside the limits of {joint_list(moved)}: shown at the "
                  f"nearest pose inside them, q = {np.array2string(pose, precision=4)} rad "
                  "(--pose to choose one)")


def inspect_lines(robot, pose) -> list[str]:
    """What `dlcc inspect` prints about a robot at a pose (rad): joints, masses, motors, tool
    frame, reach and the holding capacity, joints counted from 1."""
    import numpy as np
    import pinocchio as pin

    from dlcc.dynamics.inspection import holding_capacity, link_masses, reach_m
    from dlcc.model.description import motor_sources

    d = robot.description
    masses = link_masses(robot)
    names = [robot.model.names[i] for i in range(1, robot.model.njoints)]
    lines = [f"{d.name}: {d.dof} joints, {d.description}".rstrip(", "),
             f"  file {d.file}" + (f" (URDF {d.urdf_path})" if d.urdf_path else ""),
             f"  total mass {masses.sum():.4g} kg (links moved by the joints; no payload)"]
    header = ("joint", "name", "q_min rad", "q_max rad", "qd_max rad/s", "mass kg", "Us N m",
              "ws rad/s", "armature kg m^2")
    armature = d.armature
    rows = [(str(j + 1), names[j], f"{d.q_min[j]:.4g}", f"{d.q_max[j]:.4g}",
             f"{d.qd_max[j]:.4g}", f"{masses[j]:.4g}", f"{d.motors.stall_torque[j]:.4g}",
             f"{d.motors.no_load_speed[j]:.4g}", f"{armature[j]:.4g}") for j in range(d.dof)]
    widths = [max(len(r[i]) for r in (header, *rows)) for i in range(len(header))]
    lines += ["  " + "  ".join(c.rjust(w) for c, w in zip(row, widths, strict=True))
              for row in (header, *rows)]
    lines += [f"  {line}" for line in motor_sources(d.motors, d.armature)]
    for key, unit, role in MOTOR_FIELD_ROLES:
        values = getattr(d.motors, key)
        if values is not None:
            lines.append(f"  {key}{unit}: {np.array2string(values, precision=4)} ({role})")
    rpy = pin.rpy.matrixToRpy(d.tool[:3, :3])
    parent = d.tool_parent or f"joint {d.dof}'s (last) link frame"
    lines.append(f"  tool frame in {parent}: translation "
                 f"{np.array2string(d.tool[:3, 3], precision=4)} m, rpy "
                 f"{np.array2string(rpy, precision=4)} rad")
    body = d.tool_body
    if body.mass > 0.0 or np.any(body.inertia):
        lines.append(f"  tool body {body.mass:.4g} kg, com {np.array2string(body.com, precision=4)}"
                     f" m in the tool frame, inertia about it "
                     f"{np.array2string(body.inertia.ravel(), precision=4)} kg m^2 (part of the "
                     f"arm: in joint {d.dof}'s mass above, known to the controller)")
    else:
        lines.append("  tool body: none (tool.mass 0: the tool frame is a point, no mass)")
    outside = [j + 1 for j in range(d.dof) if not d.q_min[j] <= pose[j] <= d.q_max[j]]
    if outside:
        from dlcc.model.checks import joint_list

        lines.append(f"  warning: the pose is outside the limits of {joint_list(outside)}: "
                     "the numbers below are of a pose the arm cannot reach")
    tool = robot.tool_position(pose)
    lines.append(f"  reach <= {reach_m(robot):.4g} m from joint 1 (the lengths between joint "
                 "origins and the tool point)")
    held = holding_capacity(robot, pose)
    lines.append(f"  at the pose q = {np.array2string(pose, precision=4)} rad: tool point "
                 f"{np.array2string(tool, precision=4)} m")
    def shown(values) -> str:
        return np.array2string(np.where(np.abs(values) < 1e-9, 0.0, values), precision=4,
                               suppress_small=True, max_line_width=200)

    lines.append(f"  gravity torque unloaded {shown(held.gravity_nm)} N m")
    lines.append(f"  gravity torque per kg at the tool point {shown(held.per_kg_nm)} N m/kg")
    if held.payload_kg is None:
        worst = int(np.argmax(np.abs(held.gravity_nm) / held.stall_torque_nm)) + 1
        lines.append(f"  static (holding) capacity: none: the unloaded arm needs more than "
                     f"joint {worst}'s stall torque")
    elif held.joint is None:
        lines.append("  static (holding) capacity: unbounded (no joint's gravity torque grows "
                     "with a load at the tool point at this pose)")
    else:
        lines.append(f"  static (holding) capacity {held.payload_kg:.4g} kg: a point load at the "
                     f"tool point, |G(q, m)| <= Us; joint {held.joint} binds")
    return lines



def inspect(args: argparse.Namespace) -> int:
    """A robot's joints, limits, masses, motors, tool frame, reach and holding capacity."""
    from dlcc.dynamics.robot import load_robot
    from dlcc.simulation.scenario import parse_override

    overrides = dict(parse_override(text) for text in args.set)
    robot = load_robot(args.robot, overrides=overrides)
    pose = parse_pose(args.pose, robot)
    note = default_pose(robot)[1] if args.pose is None else None
    lines = inspect_lines(robot, pose)
    print("\n".join(lines[:1] + ([f"  note: {note}"] if note else []) + lines[1:]))
    for assumed in robot.description.assumptions:
        print(f"note: robot {args.robot}: {assumed}", file=sys.stderr)
    return 0



def export_mjcf(args: argparse.Namespace) -> int:
    """Write a robot as a MuJoCo MJCF file."""
    from dlcc.dynamics.robot import load_robot
    from dlcc.io.output import check_output_file
    from dlcc.model.description import robot_files
    from dlcc.simulation.mjcf import export_mjcf as exported
    from dlcc.simulation.mjcf import write_mjcf

    robot = load_robot(args.robot, payload_kg=args.payload_kg)
    check_output_file(Path(args.out), field="out", inputs=robot_files(args.robot))
    export = exported(robot)
    path = write_mjcf(export, args.out)
    print(f"wrote {path}")
    for note in export.notes:
        print(f"  changed for MuJoCo's compiler: {note}")
    return 0

