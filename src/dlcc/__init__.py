"""dlcc: feedback-linearization control of 6R arms and their dynamic load carrying capacity.

Top-level API: `load_robot`, `load_scenario`, `simulate(scenario)`, `capacity(scenario)`,
`tradeoff(scenario)` (the gain sweep), `controllers(scenario)` (the DLCC under each control
law), `optimal_capacity(scenario)` (the optimal-control DLCC, CasADi + IPOPT), `threshold` and
`motor_sizing`, `load_study` and `study(spec)` (sweeps, Monte Carlo, sensitivity), and every
result type they return (`SimulationResult`, `CapacityResult`, ...: each saves itself to a
folder and loads back, plots, and turns into a pandas DataFrame). Each computation takes
`progress=True` for a tqdm bar, or a callable(done, total). The control laws are
`dlcc.control.laws`. The names are resolved on first use, so `import dlcc`
does not pay for Pinocchio, SciPy, MuJoCo, Dask or matplotlib until something needs them.
"""

from __future__ import annotations

import sys
from importlib import import_module
from typing import TYPE_CHECKING

from dlcc.errors import InputError, UnreachableError

# public name -> the module that defines it (imported on first use)
_LAZY = {
    # the computations
    "load_robot": "dlcc.dynamics.robot", "Robot": "dlcc.dynamics.robot",
    "load_scenario": "dlcc.simulation.scenario", "Scenario": "dlcc.simulation.scenario",
    "simulate": "dlcc.simulation.runner", "load_run": "dlcc.simulation.runner",
    "capacity": "dlcc.analysis.capacity_search", "tradeoff": "dlcc.analysis.tradeoff",
    "controllers": "dlcc.analysis.controllers", "optimal_capacity": "dlcc.analysis.optimal",
    "threshold": "dlcc.analysis.threshold_search", "motor_sizing": "dlcc.analysis.motor_sizing",
    "compare_run": "dlcc.analysis.compare", "load_study": "dlcc.analysis.study_spec",
    "study": "dlcc.analysis.study", "run_study": "dlcc.analysis.study",
    # every result type (each: as_dict/from_dict, save/load, plot, to_pandas, repr)
    "SimulationResult": "dlcc.simulation.runner",
    "CapacityResult": "dlcc.analysis.capacity_search",
    "ConstraintCapacity": "dlcc.analysis.capacity_search",
    "Evaluation": "dlcc.analysis.evaluation",
    "TradeoffResult": "dlcc.analysis.tradeoff", "TradeoffPoint": "dlcc.analysis.tradeoff",
    "ControllersResult": "dlcc.analysis.controllers",
    "OptimalResult": "dlcc.analysis.optimal",
    "StudyResult": "dlcc.analysis.study_result", "PointResult": "dlcc.analysis.study_result",
    "ThresholdResult": "dlcc.analysis.threshold_search",
    "MotorSizing": "dlcc.analysis.motor_sizing",
    "Comparison": "dlcc.analysis.compare", "ExperimentResult": "dlcc.analysis.experiment",
    "Provenance": "dlcc.provenance",
    # outcomes
    "RunStatus": "dlcc.outcomes", "SearchStatus": "dlcc.outcomes",
    "SweepStatus": "dlcc.outcomes", "PointStatus": "dlcc.outcomes",
    "StudyStatus": "dlcc.outcomes", "ThresholdStatus": "dlcc.outcomes",
    "OptimalStatus": "dlcc.outcomes",
}

if TYPE_CHECKING:
    __version__: str
    from dlcc.analysis.capacity_search import CapacityResult, ConstraintCapacity, capacity
    from dlcc.analysis.compare import Comparison, compare_run
    from dlcc.analysis.controllers import ControllersResult, controllers
    from dlcc.analysis.evaluation import Evaluation
    from dlcc.analysis.experiment import ExperimentResult
    from dlcc.analysis.motor_sizing import MotorSizing, motor_sizing
    from dlcc.analysis.optimal import OptimalResult, optimal_capacity
    from dlcc.analysis.study import run_study, study
    from dlcc.analysis.study_result import PointResult, StudyResult
    from dlcc.analysis.study_spec import load_study
    from dlcc.analysis.threshold_search import ThresholdResult, threshold
    from dlcc.analysis.tradeoff import TradeoffPoint, TradeoffResult, tradeoff
    from dlcc.dynamics.robot import Robot, load_robot
    from dlcc.outcomes import (
        OptimalStatus,
        PointStatus,
        RunStatus,
        SearchStatus,
        StudyStatus,
        SweepStatus,
        ThresholdStatus,
    )
    from dlcc.provenance import Provenance
    from dlcc.simulation.runner import SimulationResult, load_run, simulate
    from dlcc.simulation.scenario import Scenario, load_scenario

__all__ = ["CapacityResult", "Comparison", "ConstraintCapacity", "ControllersResult", "Evaluation",
           "ExperimentResult", "InputError", "MotorSizing", "OptimalResult", "OptimalStatus",
           "PointResult", "PointStatus", "Provenance", "Robot", "RunStatus", "Scenario",
           "SearchStatus", "SimulationResult", "StudyResult", "StudyStatus", "SweepStatus",
           "ThresholdResult", "ThresholdStatus", "TradeoffPoint", "TradeoffResult",
           "UnreachableError", "capacity", "compare_run", "controllers", "load_robot", "load_run",
           "load_scenario", "load_study", "motor_sizing", "optimal_capacity", "run_study",
           "simulate", "study", "threshold", "tradeoff"]


def __getattr__(name: str):
    """Import the heavy parts (Pinocchio, numpy) on first use, so `dlcc` starts fast and a
    Ctrl-C during start-up reaches the CLI handler; `__version__` is the installed
    distribution's (pyproject.toml is the one place it is written): as the compiled kernel
    was built with it where the kernel is loaded already (sparing importlib.metadata's 15 ms),
    else from the distribution's metadata."""
    if name == "__version__":
        kernel = sys.modules.get("dlcc._kernel")
        value = getattr(kernel, "DLCC_VERSION", "") if kernel is not None else ""
        if not value:  # not loaded, or a kernel built before it carried the version
            from importlib import metadata

            try:
                value = metadata.version("dlcc")
            except metadata.PackageNotFoundError:  # a source tree, not installed
                value = "unknown"
        globals()[name] = value
        return value
    if name in _LAZY:
        value = getattr(import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'dlcc' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY) | {"__version__"})
