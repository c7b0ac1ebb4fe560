"""dlcc: feedback-linearization control of 6R arms and their dynamic load carrying capacity.

Top-level API: `load_robot`, `load_scenario`, `simulate(scenario)`, `capacity(scenario)`; the
gain sweep is `dlcc.tradeoff.tradeoff`. Matplotlib is imported only when a figure is written.
"""

from importlib import import_module

from dlcc.errors import InputError, UnreachableError

_LAZY = {"capacity": "dlcc.capacity_search", "Robot": "dlcc.robot", "load_robot": "dlcc.robot",
         "simulate": "dlcc.runner", "load_scenario": "dlcc.scenario"}

__all__ = ["InputError", "Robot", "UnreachableError", "capacity", "load_robot",
           "load_scenario", "simulate"]
__version__ = "0.1.0"


def __getattr__(name: str):
    """Import the heavy parts (Pinocchio, numpy) on first use, so `dlcc` starts fast and a
    Ctrl-C during start-up reaches the CLI's handler."""
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'dlcc' has no attribute {name!r}")
