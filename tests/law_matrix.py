"""The (scenario, law) pairs the engine comparisons run: FL on every bundled scenario, every
other law on scenarios that between them hold every feature of the loop (point-to-point and
hold references, a circle that saturates at the start, sensors and delay, 2, 6 and 7 joints,
TOML and URDF arms). The circles left out for the other laws (their ramps, the torque case,
the UR5) add no code path, only seconds."""

from __future__ import annotations

from dlcc.simulation.scenario import CONTROL_LAWS, bundled_scenarios

EVERY_FEATURE = ("paper-ptp", "paper-circle-accuracy", "paper-experiment", "puma560-ptp",
                 "seed6r-hold", "twolink-ptp", "panda-reach")


def law_matrix() -> list[tuple[str, str]]:
    """(scenario name, law) pairs, FL first."""
    names = sorted(bundled_scenarios())
    assert set(EVERY_FEATURE) <= set(names)
    return [(name, "fl") for name in names] + [
        (name, law) for law in CONTROL_LAWS if law != "fl" for name in EVERY_FEATURE]
