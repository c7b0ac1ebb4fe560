"""Forward and inverse kinematics: the seed paper's IK table (Eqs. 20-21) and round trips."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dlcc.dynamics.kinematics import pose_error
from dlcc.errors import UnreachableError

# Seed paper, Sec. 3.1 and Eqs. 20-21: initial / final joint angles (rad) and tool points (m).
THETA_ID = np.array([0.9534, -0.3611, 0.0314, -0.0157, -1.4994, 0.0233])
THETA_FD = np.array([-0.6623, 0.0942, 0.5652, -0.5338, -1.0965, 0.3954])
P_I = np.array([0.3501, 0.5119, 0.6501])
P_F = np.array([0.5253, -0.3212, 0.3092])
PAPER = [(THETA_ID, P_I), (THETA_FD, P_F)]
PAPER_IDS = ["initial", "final"]


@pytest.mark.parametrize(("theta", "point"), PAPER, ids=PAPER_IDS)
def test_fk_of_paper_angles_is_paper_point(seed6r, theta, point):
    """FK(Theta) = P within 0.1 mm. The paper's angles are rounded to 4 digits (5e-5 rad, which
    at ~1 m reach moves the tool by up to ~0.1 mm); we measure 0.05 mm and 0.07 mm."""
    error = np.linalg.norm(seed6r.tool_position(theta) - point)
    assert error < 1e-4


@pytest.mark.parametrize(("theta", "point"), PAPER, ids=PAPER_IDS)
def test_ik_recovers_paper_angles(seed6r, theta, point):
    """IK from the paper's point with the orientation of FK(Theta) and a seed of zeros gives the
    paper's angles (within 1e-3 rad: the paper's points are rounded to 0.1 mm) and puts the tool
    at the target within 1e-9 m."""
    rotation = seed6r.fk(theta)[:3, :3]
    solution = seed6r.ik(point, rotation, np.zeros(6))
    np.testing.assert_allclose(solution, theta, rtol=0, atol=1e-3)
    assert np.linalg.norm(seed6r.tool_position(solution) - point) < 1e-9
    assert np.linalg.norm(pose_error(seed6r, solution, point, rotation)) < 1e-9


def _within_limits(robot, fractions, margin=0.05):
    lo, hi = robot.description.q_min, robot.description.q_max
    return lo + (hi - lo) * (margin + (1 - 2 * margin) * np.asarray(fractions))


fractions = st.lists(st.floats(0.0, 1.0), min_size=6, max_size=6)
nudges = st.lists(st.floats(-0.1, 0.1), min_size=6, max_size=6).map(np.array)


def _check_limits(robot, q):
    assert np.all(q >= robot.description.q_min)
    assert np.all(q <= robot.description.q_max)


@settings(deadline=None, max_examples=30)
@given(u=fractions, nudge=nudges)
def test_ik_position_round_trip(robot, u, nudge):
    """FK of random q within the limits, then position-only IK from a seed near q."""
    q = _within_limits(robot, u)
    target = robot.tool_position(q)
    solution = robot.ik(target, None, q + nudge)
    assert np.linalg.norm(robot.tool_position(solution) - target) <= 1e-9
    _check_limits(robot, solution)


@settings(deadline=None, max_examples=30)
@given(u=fractions, nudge=nudges)
def test_ik_pose_round_trip(robot, u, nudge):
    """FK of random q within the limits, then full-pose IK from a seed near q."""
    q = _within_limits(robot, u)
    pose = robot.fk(q)
    solution = robot.ik(pose[:3, 3], pose[:3, :3], q + nudge)
    assert np.linalg.norm(pose_error(robot, solution, pose[:3, 3], pose[:3, :3])) <= 1e-9
    reached = robot.fk(solution)
    assert np.linalg.norm(reached[:3, 3] - pose[:3, 3]) <= 1e-9
    np.testing.assert_allclose(reached[:3, :3], pose[:3, :3], rtol=0, atol=1e-9)
    _check_limits(robot, solution)


def test_ik_seed_outside_limits_gives_solution_inside(seed6r):
    q = np.array([0.4, -0.3, 0.5, 0.2, -0.8, 0.1])
    pose = seed6r.fk(q)
    seed = q + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 10.0])  # joint 6 seed far beyond pi
    solution = seed6r.ik(pose[:3, 3], pose[:3, :3], seed)
    _check_limits(seed6r, solution)
    assert np.linalg.norm(pose_error(seed6r, solution, pose[:3, 3], pose[:3, :3])) <= 1e-9


@pytest.mark.parametrize("target", [(5.0, 0.0, 0.0), (2.5, -1.25, 0.75), (0.0, 0.0, -3.0)])
def test_unreachable_target_raises_naming_it(robot, target):
    with pytest.raises(UnreachableError) as info:
        robot.ik(np.array(target))
    message = str(info.value)
    assert str(list(target)).strip("[]") in message
    assert robot.name in message


def test_unreachable_pose_raises_naming_position_and_orientation(seed6r):
    with pytest.raises(UnreachableError) as info:
        seed6r.ik(np.array([5.0, 0.0, 0.0]), np.eye(3), np.zeros(6))
    assert "5.0, 0.0, 0.0" in str(info.value)
    assert "orientation" in str(info.value)
