"""hmm_core: the problem definition and the homogeneous-matrix solver.

The subpackages, read as a map: ``problem`` (the input files, the model, the scenario, the
System, checks and errors), ``loads`` (the common loads, hydrostatics, wind, the joint
schedule), ``hydrodynamics`` (the BEM database, the ``[hydrodynamics]`` option, the radiation
fit, Cummins), ``reference`` (the plain solver from the paper and the common RK4) and
``compiled`` (the numba batch kernel: engine ``hmm``'s solve and RK4, batches). numpy and
scipy, with numba for the compiled kernels (pandas only inside ``Result.to_frame``). Never
imports ``engines``, ``validation``, Pinocchio, MuJoCo or Drake.

The names below are imported on first use (PEP 562 ``__getattr__``):
``from hmm_core import System`` works as always, while ``import hmm_core.problem.shipped``
or ``hmm_core.problem.errors`` does not pull in scipy and the numba kernels (about 1.4 s),
so that the command-line listings (``compare.py --list-scenarios`` …) answer at once.
"""
from importlib import import_module

#: public name -> the submodule that defines it
_WHERE = {
    "InputError": "problem.errors", "SimulationError": "problem.errors",
    "Result": "reference.integrate", "rk4_step": "reference.integrate", "simulate": "reference.integrate",
    "BodyStates": "loads.common", "Loads": "loads.common", "LoadSwitches": "loads.common",
    "Body": "problem.model", "Environment": "problem.model", "Model": "problem.model", "load_model": "problem.model",
    "BEAUFORT": "problem.scenario", "Scenario": "problem.scenario", "load_scenario": "problem.scenario",
    "HMMSolver": "reference.solver",
    "System": "problem.system",
    "simulate_batch": "compiled.batch",
}

__all__ = ["InputError", "SimulationError", "Result", "rk4_step", "simulate", "BodyStates",
           "Loads", "LoadSwitches", "Body", "Environment", "Model", "load_model", "BEAUFORT",
           "Scenario", "load_scenario", "HMMSolver", "System", "simulate_batch"]


def __getattr__(name):
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f".{where}", __name__), name)
    globals()[name] = value            # the next look-up is an ordinary attribute
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
