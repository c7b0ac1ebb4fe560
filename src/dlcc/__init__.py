"""dlcc: feedback-linearization control of 6R arms and their dynamic load carrying capacity.

Top-level API: `load_robot`, `load_scenario`, `simulate(scenario)`, `capacity(scenario)`; the
gain sweep is `dlcc.tradeoff.tradeoff`. Matplotlib is imported only when a figure is written.
"""

from dlcc.capacity_search import capacity
from dlcc.errors import InputError, UnreachableError
from dlcc.robot import Robot, load_robot
from dlcc.runner import simulate
from dlcc.scenario import load_scenario

__all__ = ["InputError", "Robot", "UnreachableError", "capacity", "load_robot",
           "load_scenario", "simulate"]
__version__ = "0.1.0"
