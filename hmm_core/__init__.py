"""hmm_core: the problem definition and the homogeneous-matrix solver.

numpy and scipy, with numba for the compiled kernels (``kernels``, ``batchkernel``,
``linalg``; pandas only inside ``Result.to_frame``). Never imports
``engines``, ``validation``, Pinocchio, MuJoCo or Drake.

The names below are imported on first use (PEP 562 ``__getattr__``):
``from hmm_core import System`` works as always, while ``import hmm_core.shipped``
or ``hmm_core.errors`` does not pull in scipy and the numba kernels (about 1.4 s),
so that the command-line listings (``compare.py --list-scenarios`` …) answer at once.
"""
from importlib import import_module

#: public name -> the submodule that defines it
_WHERE = {
    "InputError": "errors", "SimulationError": "errors",
    "Result": "integrate", "rk4_step": "integrate", "simulate": "integrate",
    "BodyStates": "loads", "Loads": "loads", "LoadSwitches": "loads",
    "Body": "model", "Environment": "model", "Model": "model", "load_model": "model",
    "BEAUFORT": "scenario", "Scenario": "scenario", "load_scenario": "scenario",
    "HMMSolver": "solver",
    "System": "system",
}

__all__ = ["InputError", "SimulationError", "Result", "rk4_step", "simulate", "BodyStates",
           "Loads", "LoadSwitches", "Body", "Environment", "Model", "load_model", "BEAUFORT",
           "Scenario", "load_scenario", "HMMSolver", "System"]


def __getattr__(name):
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f".{where}", __name__), name)
    globals()[name] = value            # the next look-up is an ordinary attribute
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
