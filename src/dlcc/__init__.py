"""dlcc: feedback-linearization control of 6R arms and their dynamic load carrying capacity.

Top-level API: `load_robot`, `load_scenario`, `simulate(scenario)`, `capacity(scenario)`,
`controllers(scenario)` (the DLCC under each control law), `optimal_capacity(scenario)` (the
optimal-control DLCC, CasADi + IPOPT), `load_study` and `study(spec)`
(sweeps, Monte Carlo, sensitivity); the control laws are `dlcc.control.laws`; the gain sweep is
`dlcc.analysis.tradeoff`. The names are resolved on first use, so `import dlcc`
does not pay for Pinocchio, SciPy, MuJoCo, Dask or matplotlib until something needs them.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

from dlcc.errors import InputError, UnreachableError

if TYPE_CHECKING:
    from dlcc.analysis.capacity_search import capacity
    from dlcc.analysis.controllers import ControllersResult, controllers
    from dlcc.analysis.optimal import OptimalResult, optimal_capacity
    from dlcc.analysis.study import StudyResult, study
    from dlcc.analysis.study_spec import load_study
    from dlcc.dynamics.robot import Robot, load_robot
    from dlcc.simulation.runner import simulate
    from dlcc.simulation.scenario import load_scenario

_LAZY = {"capacity": "dlcc.analysis.capacity_search", "Robot": "dlcc.dynamics.robot",
         "controllers": "dlcc.analysis.controllers",
         "ControllersResult": "dlcc.analysis.controllers",
         "optimal_capacity": "dlcc.analysis.optimal", "OptimalResult": "dlcc.analysis.optimal",
         "load_robot": "dlcc.dynamics.robot",
         "simulate": "dlcc.simulation.runner", "load_scenario": "dlcc.simulation.scenario",
         "study": "dlcc.analysis.study", "StudyResult": "dlcc.analysis.study",
         "load_study": "dlcc.analysis.study_spec"}

__all__ = ["ControllersResult", "InputError", "OptimalResult", "Robot", "StudyResult",
           "UnreachableError", "capacity", "controllers", "optimal_capacity",
           "load_robot", "load_scenario", "load_study", "simulate", "study"]
__version__ = "0.1.0"


def __getattr__(name: str):
    """Import the heavy parts (Pinocchio, numpy) on first use, so `dlcc` starts fast and a
    Ctrl-C during start-up reaches the CLI handler."""
    if name in _LAZY:
        value = getattr(import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'dlcc' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
