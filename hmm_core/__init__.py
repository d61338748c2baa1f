"""hmm_core: the problem definition and the homogeneous-matrix solver.

Pure numpy/scipy (pandas only inside ``Result.to_frame``). Never imports
``engines``, ``validation``, Pinocchio or MuJoCo.
"""
from .errors import InputError, SimulationError
from .integrate import Result, rk4_step, simulate
from .loads import BodyStates, Loads, LoadSwitches
from .model import Body, Environment, Model, load_model
from .scenario import BEAUFORT, Scenario, load_scenario
from .solver import HMMSolver
from .system import System

__all__ = ["InputError", "SimulationError", "Result", "rk4_step", "simulate", "BodyStates",
           "Loads", "LoadSwitches", "Body", "Environment", "Model", "load_model", "BEAUFORT",
           "Scenario", "load_scenario", "HMMSolver", "System"]
