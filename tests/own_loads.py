"""Loads of one's own, for the tests: the engines' general path (Python loads between the
compiled kinematics and dynamics) with the built-in loads' numbers, optionally hooked."""
from __future__ import annotations

from hmm_core.problem.system import System


class OwnLoads:
    """``inner``'s loads through an object that is not the built-in ``Loads`` (so every
    engine takes its general path); ``hook(t, force, torque)``, when given, sees (and may
    change) every evaluation."""

    def __init__(self, inner, hook=None):
        self._inner = inner
        self._hook = hook

    def evaluate(self, t, s, *aux):
        force, torque = self._inner.evaluate(t, s, *aux)
        return (force, torque) if self._hook is None else self._hook(t, force, torque)

    def __getattr__(self, name):
        return getattr(self._inner, name)


def with_loads(system, loads):
    """``system`` with ``loads`` instead of its own (everything else shared)."""
    new = System.__new__(System)
    new.__dict__.update(system.__dict__)
    new.loads = loads
    return new
