"""The in-house engines: Legnani's homogeneous-matrix method.

* ``hmm`` — :class:`hmm_core.fast.FastSolver`: the method specialised to the
  plane (3×3 instead of 4×4 matrices, the dropped rows and columns being
  identically zero) and compiled with numba, schedule and loads included, with
  its own compiled RK4 loop (the same steps as the common RK4).
* ``hmm-reference`` — :class:`hmm_core.HMMSolver`: the plain 4×4 numpy
  implementation with the plain numpy schedule and loads, integrated by the
  common RK4. It is the reference the fast path is tested against.
"""
from __future__ import annotations

from hmm_core.solver import HMMSolver


class HMMEngine:
    """Engine ``hmm``: the compiled plane homogeneous-matrix solver."""

    name = "hmm"

    def __init__(self, system):
        from hmm_core.fast import FastSolver

        self.system = system
        self.solver = FastSolver(system)
        self.accelerations = self.solver.accelerations
        self.body_states = self.solver.body_states
        self.step = self.solver.step

    def simulate(self, progress=None, initial_state=None):
        """The scenario with the compiled RK4 loop (``hmm_core.integrate.simulate``'s steps)."""
        return self.solver.simulate(progress=progress, initial_state=initial_state,
                                    name=self.name)


class HMMReferenceEngine:
    """Engine ``hmm-reference``: :class:`hmm_core.HMMSolver`, numpy only."""

    name = "hmm-reference"

    def __init__(self, system):
        self.system = system
        self.solver = HMMSolver(system.model, system.scenario.schedule, system.loads)
        self.accelerations = self.solver.accelerations

    def body_states(self, t: float, base_state):
        """The :class:`~hmm_core.loads.BodyStates` this solver hands to the loads at ``t``."""
        return self.solver.kinematics(t, base_state)[3]
