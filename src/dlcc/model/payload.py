"""Payloads: a validated rigid body at the tool frame, attached to a new description."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from dlcc.errors import InputError
from dlcc.model.checks import check_inertia
from dlcc.model.types import Payload, RobotDescription
from dlcc.schema import check_array


def make_payload(mass_kg: float, com: np.ndarray | None = None,
                 inertia: np.ndarray | None = None, source: str = "payload") -> Payload:
    """Validated payload: mass >= 0 kg, offset from the tool frame (m), inertia about its com."""
    if isinstance(mass_kg, bool) or not isinstance(mass_kg, int | float | np.floating):
        raise InputError(source, "payload_kg", mass_kg, "must be a number")
    if not np.isfinite(mass_kg) or mass_kg < 0:
        raise InputError(source, "payload_kg", mass_kg, "payload mass must be finite and >= 0 kg")
    com_array = np.zeros(3) if com is None else check_array(source, "payload_com", com, (3,))
    inertia_array = (np.zeros((3, 3)) if inertia is None
                     else check_array(source, "payload_inertia", inertia, (3, 3)))
    check_inertia(source, "payload_inertia", inertia_array)
    return Payload(mass=float(mass_kg), com=com_array, inertia=inertia_array)


def with_payload(robot: RobotDescription, payload: Payload) -> RobotDescription:
    """A new description carrying `payload` at the tool frame (the original is unchanged)."""
    return replace(robot, payload=payload)
