"""The compiled closed loop: dlcc._kernel (C++ on Pinocchio's own ABA and RNEA) from Python.

`run_compiled` runs exactly the loop of `dlcc.simulation.closedloop.run_fixed_step` (its Python
twin) on dlcc's rigid-body plant: the sampled FL law on the controller's model, zero-order hold,
control delay, motor clipping at every RK4 stage, the divergence test, and the logs, tool
positions included. Models are handed over as Pinocchio binary archives, so every parameter
arrives exactly; sensor noise is drawn here from the seeded generator in the order the Python
loop draws it, so both engines see the same numbers. The C++ loop releases the GIL: simulations
on several threads run in parallel.

The extension is built against one Pinocchio release (the archive format and the library ABI
are that release's); importing it under another raises `KernelUnavailable` saying what to do.
"""

from __future__ import annotations

from types import ModuleType

import numpy as np

from dlcc.control.controller import Gains
from dlcc.control.motors import MotorLimits
from dlcc.dynamics.rigid_body import RigidBodyModel
from dlcc.errors import KernelUnavailable
from dlcc.outcomes import RunStatus
from dlcc.simulation.closedloop import Reference, Trace, divergence_message
from dlcc.simulation.sensors import Sensors

_MODULE: ModuleType | None = None


def load_kernel() -> ModuleType:
    """The compiled extension, checked against the Pinocchio release it was built with."""
    global _MODULE
    if _MODULE is None:
        import pinocchio  # loads libpinocchio before the extension that links it

        try:
            from dlcc import _kernel
        except ImportError as exc:
            raise KernelUnavailable(
                f"dlcc's compiled kernel (dlcc._kernel) is not importable ({exc}); reinstall "
                "dlcc (`make demo` or `pip install -e .`), which needs a C++17 compiler, or run "
                "with engine = \"python\"") from exc
        if _kernel.PINOCCHIO_VERSION != pinocchio.__version__:
            raise KernelUnavailable(
                f"dlcc's compiled kernel was built against Pinocchio {_kernel.PINOCCHIO_VERSION}"
                f" but Pinocchio {pinocchio.__version__} is installed: reinstall dlcc "
                f"(`pip install --force-reinstall -e .`) or `pip install pin=="
                f"{_kernel.PINOCCHIO_VERSION}`")
        _MODULE = _kernel
    return _MODULE


def run_compiled(
    plant_model: RigidBodyModel,
    limits: MotorLimits,
    controller_model: RigidBodyModel,
    gains: Gains,
    reference: Reference,
    q0: np.ndarray,
    qd0: np.ndarray,
    control_every: int = 1,
    sensors: Sensors | None = None,
    delay_samples: int = 0,
    speed_limit: np.ndarray | float = np.inf,
    progress=None,
) -> Trace:
    """`closedloop.run_fixed_step` on dlcc's plant, compiled; the Trace has tool positions.

    `progress(steps_done, steps_total)` is called every 20,000 steps and at the end; Ctrl-C
    (or an exception from `progress`) abandons the run at the next such point.
    """
    kernel = load_kernel()
    t = reference.t
    steps = len(t) - 1
    dof = plant_model.dof
    dt = float(t[1] - t[0])
    samples = steps // control_every + 1
    sensors = sensors or Sensors()
    position_noise, velocity_noise = sensors.noise(np.random.default_rng(sensors.seed),
                                                   samples, dof)
    out = kernel.run_feedback_linearization(
        plant_model.archive, controller_model.archive, plant_model.tool_id,
        _vector(gains.kp, dof), _vector(gains.kd, dof), _rows(reference.q),
        _rows(reference.qd), _rows(reference.qdd), _vector(q0, dof), _vector(qd0, dof), dt,
        steps, int(control_every), int(delay_samples), _vector(limits.stall_torque, dof),
        _vector(limits.slope, dof), _vector(speed_limit, dof), float(sensors.encoder_resolution),
        position_noise, velocity_noise, progress)
    filled = int(out["samples"])
    status, message = RunStatus.OK, ""
    if out["diverged"]:
        status = RunStatus.DIVERGED
        message = divergence_message(float(t[filled]), out["diverged_qd"][0], speed_limit)
    return Trace(t=t[:filled], q=out["q"], qd=out["qd"], tau_command=out["tau_command"],
                 tau_applied=out["tau_applied"], status=status, message=message,
                 samples=filled, tool_position=out["tool_position"])


def _vector(values: np.ndarray | float, dof: int) -> np.ndarray:
    return np.ascontiguousarray(np.broadcast_to(np.asarray(values, dtype=float), (dof,)))


def _rows(values: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=float)
