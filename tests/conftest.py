"""Shared fixtures: the bundled robots, loaded once (Robot holds a Pinocchio workspace)."""

from __future__ import annotations

import warnings
from importlib import resources
from pathlib import Path

import pytest

from dlcc.dynamics.robot import Robot, load_robot

BUNDLED = ("seed6r", "puma560")


def load_quietly(name: str) -> Robot:
    """Load a bundled robot, silencing puma560's (tested) triangle-inequality warnings."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return load_robot(name)


@pytest.fixture(scope="session", params=BUNDLED)
def robot(request) -> Robot:
    return load_quietly(request.param)


@pytest.fixture(scope="session")
def seed6r() -> Robot:
    return load_quietly("seed6r")


@pytest.fixture(scope="session")
def puma560() -> Robot:
    return load_quietly("puma560")


def planar_two_link(q, qd, m1, m2, l1, lc1, lc2, i1, i2, g):
    """Textbook planar two-link arm (Spong, Hutchinson & Vidyasagar, Robot Modeling and
    Control, Sec. 7.4), joints about z, angles from the x axis, gravity g along -y.

    Returns (M, C, G) with C the Christoffel-symbol Coriolis matrix.
    """
    import numpy as np

    c1, c2, c12 = np.cos(q[0]), np.cos(q[1]), np.cos(q[0] + q[1])
    m11 = i1 + i2 + m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2)
    m12 = i2 + m2 * (lc2**2 + l1 * lc2 * c2)
    m22 = i2 + m2 * lc2**2
    h = -m2 * l1 * lc2 * np.sin(q[1])
    mass = np.array([[m11, m12], [m12, m22]])
    coriolis = np.array([[h * qd[1], h * (qd[0] + qd[1])], [-h * qd[0], 0.0]])
    gravity = np.array([(m1 * lc1 + m2 * l1) * g * c1 + m2 * lc2 * g * c12, m2 * lc2 * g * c12])
    return mass, coriolis, gravity


@pytest.fixture(scope="session")
def two_link_closed_form():
    return planar_two_link


TABLE1_STALL_TORQUE = (114.0, 98.0, 382.2, 40.4, 40.4, 40.4)  # seed paper, Table 1, N m


def write_weakened_seed6r(folder: Path, factor: float) -> Path:
    """A copy of seed6r.toml whose stall torques are `factor` times the paper's Table 1."""
    text = (resources.files("dlcc.robots") / "seed6r.toml").read_text()
    table1 = "stall_torque = [" + ", ".join(map(str, TABLE1_STALL_TORQUE)) + "]"
    assert table1 in text
    weak = ", ".join(f"{factor * u:.6g}" for u in TABLE1_STALL_TORQUE)
    path = folder / "weak6r.toml"
    path.write_text(text.replace(table1, f"stall_torque = [{weak}]"))
    return path


def write_strong_seed6r(folder: Path) -> Path:
    """A copy of seed6r.toml with motors too strong and fast ever to saturate (Us 1e7 N m,
    ws 1e5 rad/s): with a long control period its sampled loop runs away."""
    text = (resources.files("dlcc.robots") / "seed6r.toml").read_text()
    text = text.replace("stall_torque = [114.0, 98.0, 382.2, 40.4, 40.4, 40.4]",
                        "stall_torque = [1e7, 1e7, 1e7, 1e7, 1e7, 1e7]")
    text = text.replace("no_load_speed = [1.32, 1.04, 0.73, 9.01, 9.01, 9.01]",
                        "no_load_speed = [1e5, 1e5, 1e5, 1e5, 1e5, 1e5]")
    assert "1e7" in text and "1e5" in text
    path = folder / "strong.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="session")
def strong_seed6r():
    """write_strong_seed6r(folder) -> path of a seed6r copy whose motors never saturate."""
    return write_strong_seed6r


@pytest.fixture(scope="session")
def weakened_seed6r():
    """write_weakened_seed6r(folder, factor) -> path of a seed6r copy with weaker motors."""
    return write_weakened_seed6r
