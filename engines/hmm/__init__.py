"""The in-house engine: Legnani's homogeneous-matrix method (``hmm_core.solver``)."""
from __future__ import annotations

from hmm_core.solver import HMMSolver


class HMMEngine:
    """Engine ``hmm``: :class:`hmm_core.HMMSolver` on the system's schedule and loads."""

    name = "hmm"

    def __init__(self, system):
        self.system = system
        self.solver = HMMSolver(system.model, system.scenario.schedule, system.loads)
        self.accelerations = self.solver.accelerations
