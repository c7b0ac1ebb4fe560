"""URDF robot files: a TOML robot file whose `urdf` names a URDF arm (a catalog name or a .urdf
beside it) and whose other keys set the arm's choices and values as a scenario's [robot] table
does; loaded, cached, refused and overridden like every robot."""

from __future__ import annotations

import contextlib
import io
import shutil
from pathlib import Path

import numpy as np
import pytest

from dlcc.cli import main
from dlcc.dynamics.robot import load_robot
from dlcc.errors import InputError
from dlcc.model.description import (
    is_urdf_robot,
    load_description,
    robot_entry,
    robot_files,
    robot_reference,
    urdf_source,
)

DATA = Path(__file__).parent / "data"
UR5_FILE = """urdf = "example-robot-data:ur5"
name = "my-ur5"
description = "a UR5 with its own masses"
tip = "tool0"
motors = "urdf-limits"
"motors.viscous_friction" = [1.5, 1.5, 1.0, 0.4, 0.4, 0.3]

[[links]]
joint = "shoulder_pan_joint"
mass = 4.2
armature = 0.2

[[links]]
mass = 9.0
com = [0.0, 0.01, 0.3]
"""
SET = {"links[0].mass": 4.2, "links[0].armature": 0.2, "links[1].mass": 9.0,
       "links[1].com": [0.0, 0.01, 0.3], "motors.viscous_friction": [1.5, 1.5, 1.0, 0.4, 0.4, 0.3]}


def test_a_urdf_robot_file_is_the_arm_with_its_values_set(tmp_path):
    """The file's values give the same arm as the catalog arm with them set by overrides, under
    the file's own name and description."""
    path = tmp_path / "my-ur5.toml"
    path.write_text(UR5_FILE)
    robot = load_robot(path)
    same = load_robot("example-robot-data:ur5", overrides=SET)
    rng = np.random.default_rng(0)
    q, qd, qdd = (rng.normal(size=6) for _ in range(3))
    np.testing.assert_allclose(robot.inverse_dynamics(q, qd, qdd),
                               same.inverse_dynamics(q, qd, qdd), atol=1e-12)
    plain = load_robot("example-robot-data:ur5")
    assert not np.allclose(plain.inverse_dynamics(q, qd, qdd), robot.inverse_dynamics(q, qd, qdd))
    d = robot.description
    assert (d.name, d.description, d.file) == ("my-ur5", "a UR5 with its own masses", str(path))
    np.testing.assert_allclose(d.motors.viscous_friction, SET["motors.viscous_friction"])
    assert d.bodies[1].mass == 9.0 and d.armature[0] == 0.2
    assert is_urdf_robot(path) and robot_reference(d) == str(path)
    assert urdf_source(path) == ("example-robot-data:ur5", "urdf-limits")


def copied_twolink(folder: Path) -> Path:
    """tests/data's twolink URDF and its motors file, copied into folder; the URDF's path."""
    for name in ("twolink.urdf", "twolink.motors.toml"):
        shutil.copy(DATA / name, folder / name)
    return folder / "twolink.urdf"


def test_a_relative_urdf_its_motors_file_and_the_cache_of_both(tmp_path):
    """`urdf` relative to the file; the files read are the TOML, the URDF and its motors file;
    an edit of the URDF or of the TOML is read again (the cache keys both)."""
    urdf = copied_twolink(tmp_path)
    path = tmp_path / "arm.toml"
    path.write_text('urdf = "twolink.urdf"\n\n[[links]]\narmature = 0.05\n')
    assert robot_files(path) == (path, urdf, tmp_path / "twolink.motors.toml")
    first = load_description(path)
    assert first.armature[0] == 0.05 and first.tool_parent == "link2"
    assert first.bodies[1].mass == 2.0
    text = urdf.read_text()
    assert text.count('<mass value="2.0"') == 1
    urdf.write_text(text.replace('<mass value="2.0"', '<mass value="2.5"'))
    assert load_description(path).bodies[1].mass == pytest.approx(2.5)
    path.write_text('urdf = "twolink.urdf"\n\n[[links]]\narmature = 0.07\n')
    assert load_description(path).armature[0] == 0.07


@pytest.mark.parametrize(("text", "field"), [
    ('urdf = "example-robot-data:ur5"\nlinkz = 1\n', "linkz"),
    ('urdf = 3\n', "urdf"),
    ('urdf = "arm.sdf"\n', "urdf"),
    ('urdf = "example-robot-data:ur55"\n', "urdf"),
    ('urdf = "example-robot-data:ur5"\n[[links]]\njoint = "elbow_joint"\n', "joint"),
    ('urdf = "example-robot-data:ur5"\n[[links]]\nmass = -1.0\n', "mass"),
    ('urdf = "example-robot-data:ur5"\ntip = "nowhere"\n', "tip"),
    ('urdf = "missing.urdf"\n', ""),
    # the motors choice: a file or "urdf-limits" (the fuzz suite found both named "1" as the
    # file at fault, not the robot file)
    ('urdf = "example-robot-data:ur5"\nmotors = 1\n', "motors"),
    ('urdf = "example-robot-data:ur5"\nmotors = "1"\n', "motors"),
])
def test_a_bad_urdf_robot_file_is_refused_in_one_line(tmp_path, capsys, text, field):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(InputError) as caught:
        load_description(path)
    assert field in caught.value.field
    if field == "motors":
        assert caught.value.source == str(path)
    assert main(["inspect", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err


def test_a_scenario_robot_table_sets_values_over_the_files(tmp_path):
    """robot = { name = FILE, links = ... }: the table's values over the file's, as --set."""
    path = tmp_path / "my-ur5.toml"
    path.write_text(UR5_FILE)
    name, overrides = robot_entry({"name": str(path), "tool": {"mass": 0.5},
                                   "links[1].mass": 7.5}, tmp_path / "scenario.toml")
    assert name == str(path) and overrides["links[1].mass"] == 7.5
    d = load_description(name, overrides)
    assert d.bodies[1].mass == 7.5 and d.bodies[0].mass == 4.2 and d.tool_body.mass == 0.5
    with contextlib.redirect_stdout(io.StringIO()) as printed:
        assert main(["inspect", str(path), "--set", "links[0].mass=5.0"]) == 0
    assert "my-ur5" in printed.getvalue()


def test_the_generated_file_reference_lists_a_urdf_robot_files_keys():
    """docs/hooks.py traces the URDF robot file's reader: its own keys are in the reference."""
    from test_readme import _hooks

    hooks = _hooks()
    keys = hooks.traced_keys()["urdf-file"][""]
    assert {"urdf", "name", "description", "source"} <= set(keys)
    assert keys["urdf"].required
    assert "URDF robot files" in hooks.file_reference()
