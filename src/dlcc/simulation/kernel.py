"""The compiled closed loop: dlcc._kernel (C++ on Pinocchio's own ABA and RNEA) from Python.

`run_compiled` runs exactly the loop of `dlcc.simulation.closedloop.run_fixed_step` (its Python
twin) on dlcc's rigid-body plant, from the same resolved ClosedLoopSpec sent through one binding:
the sampled control law (any of dlcc.control.laws, with its state) on the controller's model,
zero-order hold,
control delay, motor clipping at every RK4 stage, the divergence test, and the logs, tool
positions included. Models are handed over as Pinocchio binary archives, so every parameter
arrives exactly; sensor noise is drawn here from the seeded generator in the order the Python
loop draws it, so both engines see the same numbers. The C++ loop releases the GIL: simulations
on several threads run in parallel.
`compiled_metrics` measures a run in the same module (cpp/metrics.hpp), bit for bit what its
Python twin, dlcc.simulation.metrics.compute_metrics, gives.

The extension is built against one Pinocchio release (the archive format and the library ABI
are that release's); importing it under another raises `KernelUnavailable` saying what to do.
"""

from __future__ import annotations

import dataclasses
import sys
from types import ModuleType

import numpy as np

from dlcc.control.motors import MotorLimits
from dlcc.dynamics.generated import (  # noqa: F401 (NATIVE_VARIABLE re-exported)
    NATIVE_VARIABLE,
    ZERO_BELOW,
    engine_library,
)
from dlcc.dynamics.parameters import geometry_key
from dlcc.dynamics.rigid_body import RigidBodyModel
from dlcc.errors import (
    CompilerUnavailable,
    GeneratedCacheUnusable,
    InputError,
    KernelUnavailable,
)
from dlcc.outcomes import RunStatus
from dlcc.simulation.closedloop import Trace, divergence_message
from dlcc.simulation.metrics import Metrics, compute_metrics
from dlcc.simulation.spec import ClosedLoopSpec

_MODULE: ModuleType | None = None
_NOTED: set[str] = set()  # the fallback notes printed in this process (each once)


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


# How the compiled engine treats every field of a ClosedLoopSpec (nested ones dotted): "sent"
# fields reach the C++ loop; the others are checked here and refused unless the loop's own
# behaviour is what they ask for. A test enumerates the spec's fields against this table, and
# the C++ side refuses keys it does not know, so no field can be dropped silently.
SPEC_FIELDS = {
    "plant_model": "sent (Pinocchio archive, tool frame; with the generated engine, the "
                   "library of its geometry)",
    "plant.kind": 'must be "dlcc"',
    "plant.viscous_friction": "must be none (MuJoCo plant only)",
    "plant.coulomb_friction": "must be none (MuJoCo plant only)",
    "plant.armature": "must be none (MuJoCo plant only)",
    "plant.friction_speed_scale": "sent (as friction.speed_scale)",
    "limits.stall_torque": "sent",
    "limits.slope": "sent",
    "law": "sent (every field of the law, by name; the C++ law refuses unknown ones)",
    "reference.t": "sent (step and step count; uniform grid)",
    "reference.q": "sent",
    "reference.qd": "sent",
    "reference.qdd": "sent",
    "trajectory": "not needed: the fixed-step loop reads the sampled reference",
    "integration.integrator": 'must be "rk4"',
    "integration.step": "sent (as reference.t's step)",
    "integration.control_every": "sent",
    "integration.delay_samples": "sent",
    "integration.speed_limit": "sent",
    "sensors.encoder_resolution": "sent",
    "sensors.position_noise": "sent (drawn here)",
    "sensors.velocity_noise": "sent (drawn here)",
    "sensors.seed": "sent (the noise is drawn here from it)",
    "q0": "sent",
    "qd0": "sent",
    "friction": "sent (viscous, coulomb, speed_scale; None: frictionless)",
}


def encode_law(law) -> dict:
    """A law as the compiled engine takes it: its name and every field by name (models as
    Pinocchio archives, arrays as float64, nested records with dotted names)."""
    out = {"name": law.name}

    def put(name: str, value) -> None:
        if value is None:  # an optional part the law lacks (fl's friction): not sent
            return
        if isinstance(value, RigidBodyModel):
            out[name] = value.archive
        elif dataclasses.is_dataclass(value):
            for inner in dataclasses.fields(value):
                if inner.init:
                    put(f"{name}.{inner.name}", getattr(value, inner.name))
        elif isinstance(value, float | int) and not isinstance(value, bool):
            out[name] = float(value)
        else:
            out[name] = np.ascontiguousarray(value, dtype=float)

    for field in dataclasses.fields(law):
        put(field.name, getattr(law, field.name))
    return out


def generated_libraries(spec: ClosedLoopSpec) -> dict[str, str]:
    """For the plant's model and each of the law's, the path of its geometry's generated
    dynamics library (compiled at first use; CompilerUnavailable where it cannot be), built
    for this CPU (-march=native) unless DLCC_GENERATED_NATIVE=0 asks for the portable build
    (dlcc.dynamics.generated.native_default)."""
    models = {"plant_model": spec.plant_model}
    models.update((field.name, getattr(spec.law, field.name))
                  for field in dataclasses.fields(spec.law)
                  if isinstance(getattr(spec.law, field.name), RigidBodyModel))
    found: dict[str, str] = {}  # the geometry's key -> its library: each checked once
    libraries = {}
    for key, model in models.items():
        geometry = geometry_key(model, ZERO_BELOW)
        if geometry not in found:
            found[geometry] = str(engine_library(model, geometry=geometry))
        libraries[key] = found[geometry]
    return libraries


def encode_spec(spec: ClosedLoopSpec, dof: int, generated: dict[str, str] | None = None) -> dict:
    """The spec as the compiled engine's one binding takes it (see SPEC_FIELDS); `generated`
    (see generated_libraries) runs it on generated dynamics, None on Pinocchio's library."""
    plant, settings, sensors = spec.plant, spec.integration, spec.sensors
    refused = [(name, value, rule) for name, value, ok, rule in (
        ("plant.type", plant.kind, plant.kind == "dlcc", 'runs the dlcc plant, not MuJoCo'),
        ("plant friction or armature", "set",
         all(x is None or not np.any(x) for x in (plant.viscous_friction,
                                                   plant.coulomb_friction, plant.armature)),
         "has no unmodelled effects (MuJoCo plant only)"),
        ("integrator", settings.integrator, settings.integrator == "rk4",
         "integrates fixed-step RK4"))
        if not ok]
    if refused:
        name, value, rule = refused[0]
        raise InputError("compiled engine", name, value, f"the compiled loop only {rule}; use "
                         'engine = "python" (or "auto")')
    t = spec.reference.t
    steps = len(t) - 1
    samples = steps // settings.control_every + 1
    position_noise, velocity_noise = sensors.noise(samples, dof)
    return {
        "plant_model": spec.plant_model.archive, "tool_frame": spec.plant_model.tool_id,
        "stall_torque": _vector(spec.limits.stall_torque, dof),
        "slope": _vector(spec.limits.slope, dof),
        "speed_limit": _vector(settings.speed_limit, dof),
        "reference_q": _rows(spec.reference.q), "reference_qd": _rows(spec.reference.qd),
        "reference_qdd": _rows(spec.reference.qdd),
        "q0": _vector(spec.q0, dof), "qd0": _vector(spec.qd0, dof),
        "step": float(t[1] - t[0]), "steps": steps,
        "control_every": int(settings.control_every),
        "delay_samples": int(settings.delay_samples),
        "encoder_resolution": float(sensors.encoder_resolution),
        "position_noise": position_noise, "velocity_noise": velocity_noise,
        "law": encode_law(spec.law), "generated": generated,
        "friction": None if spec.friction is None else {
            "viscous": _vector(spec.friction.viscous, dof),
            "coulomb": _vector(spec.friction.coulomb, dof),
            "speed_scale": float(spec.friction.speed_scale)},
    }


def run_compiled(spec: ClosedLoopSpec, progress=None, dynamics: str = "compiled") -> Trace:
    """`closedloop.run_fixed_step` of the spec on dlcc's plant, compiled; the Trace has tool
    positions.

    dynamics: "compiled" (Pinocchio's library: the Python twin's numbers bit for bit),
    "generated" (CasADi C of the arm's geometry, compiled at first use: agrees to round-off,
    CompilerUnavailable where no C compiler works, GeneratedCacheUnusable where the cache may
    not be loaded from) or "auto" (generated, else compiled: a cache that may not be loaded
    from gives one `note:` line on stderr).
    `progress(steps_done, steps_total)` is called every 20,000 steps and at the end; Ctrl-C
    (or an exception from `progress`) abandons the run at the next such point.
    """
    kernel = load_kernel()
    t = spec.reference.t
    generated = None
    if dynamics in ("auto", "generated"):
        try:
            generated = generated_libraries(spec)
        except GeneratedCacheUnusable as exc:  # "auto": one note, then the library dynamics
            if dynamics == "generated":
                raise
            _note_once(f"note: {exc}; running on Pinocchio's library dynamics instead")
        except CompilerUnavailable:
            if dynamics == "generated":
                raise
    try:
        out = kernel.run(encode_spec(spec, spec.plant_model.dof, generated), progress)
    except ValueError as exc:  # the C++ side's invalid_argument
        if isinstance(exc, InputError):
            raise
        raise InputError("compiled engine", "spec", spec.law.name, str(exc)) from None
    filled = int(out["samples"])
    status, message = RunStatus.OK, ""
    if out["diverged"]:
        status = RunStatus.DIVERGED
        message = divergence_message(float(t[filled]), out["diverged_qd"][0],
                                     spec.integration.speed_limit)
    return Trace(t=t[:filled], q=out["q"], qd=out["qd"], tau_command=out["tau_command"],
                 tau_applied=out["tau_applied"], status=status, message=message,
                 samples=filled, tool_position=out["tool_position"],
                 law_state=out["law_state"])


def compiled_metrics(t: np.ndarray, q: np.ndarray, q_d: np.ndarray, qd: np.ndarray,
                     tau_command: np.ndarray, tool: np.ndarray, tool_desired: np.ndarray,
                     limits: MotorLimits,
                     position_limits: tuple[np.ndarray, np.ndarray] | None = None) -> Metrics:
    """dlcc.simulation.metrics.compute_metrics (its Python twin) in the compiled module
    (cpp/metrics.hpp): the same Metrics from the same arguments, bit for bit, in a tenth of
    the time (one pass over the arrays where numpy makes dozens of calls). A kernel built
    before it had them (sources updated, module not rebuilt) measures with the twin."""
    measure = getattr(load_kernel(), "metrics", None)
    if measure is None:
        return compute_metrics(t, q, q_d, qd, tau_command, tool, tool_desired, limits,
                               position_limits)
    dof = q.shape[1]
    low, high = (None, None) if position_limits is None else (
        _vector(bound, dof) for bound in position_limits)
    return Metrics(**measure(
        t, q, q_d, qd, tau_command, tool, tool_desired, _vector(limits.stall_torque, dof),
        _vector(limits.slope, dof), low, high))


def _note_once(note: str) -> None:
    """Print a note on stderr the first time it arises in this process (a capacity search's
    hundred runs give one line)."""
    if note not in _NOTED:
        _NOTED.add(note)
        print(note, file=sys.stderr)


def _vector(values: np.ndarray | float, dof: int) -> np.ndarray:
    return np.ascontiguousarray(np.broadcast_to(np.asarray(values, dtype=float), (dof,)))


def _rows(values: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=float)
