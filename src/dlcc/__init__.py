"""dlcc: feedback-linearization control of 6R arms and their dynamic load carrying capacity."""

from dlcc.errors import InputError, UnreachableError
from dlcc.robot import Robot, load_robot

__all__ = ["InputError", "Robot", "UnreachableError", "load_robot"]
__version__ = "0.1.0"
