"""Prescribed joint motion (docs/model.md §4).

A stage moves one joint by ``delta`` (rad) from ``start`` to ``end`` (s) with
a normalised profile ``s(τ)``; a joint's angle is the sum of its stages.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hmm_core.compiled import batchkernel
from hmm_core.compiled.layout import C_PROFILE, C_SIZE, PROFILE_CODE

PROFILES = ("quintic", "cycloidal")
FORMS = ("sequential", "synchronous", "custom")

# (paper joint number, fraction of T at start, at end, delta in degrees)
_NAMED = {
    "sequential": [(3, 0.0, 0.25, -90.0), (4, 0.25, 0.5, -90.0), (2, 0.5, 1.0, 180.0)],
    "synchronous": [(3, 0.0, 0.5, -90.0), (4, 0.5, 1.0, -90.0), (2, 0.5, 1.0, 180.0)],
}


@dataclass(frozen=True)
class Stage:
    """One motion of one joint: ``joint`` is the child body's 0-based index."""

    joint: int
    start: float
    end: float
    delta: float  # rad


def named_stages(form: str, duration: float) -> list[Stage]:
    """The paper's sequential or synchronous stages (joints 2, 3, 4 = indices 1, 2, 3)."""
    return [Stage(j - 1, a * duration, b * duration, np.radians(d)) for j, a, b, d in _NAMED[form]]


#: the final angles of the named forms (paper joints 2, 3, 4, degrees): the spread configuration
SPREAD_DEG = {2: 180.0, 3: -90.0, 4: -90.0}


def held_stages(q_start) -> list[Stage]:
    """Stages that put each joint at ``q_start[j]`` (rad) before t = 0 and hold it there: a
    stage from −1 s to 0 s (over at t = 0, so q = q_start, q̇ = q̈ = 0 from then on, in the
    compiled schedule and in :meth:`Schedule.reference` alike)."""
    return [Stage(j, -1.0, 0.0, float(v)) for j, v in enumerate(q_start) if j > 0 and v != 0.0]


class Schedule:
    """``q(t), q̇(t), q̈(t)`` for all ``n`` bodies (entry 0, the base, stays 0).

    ``held`` (n,) rad: the angles the joints start at and keep besides the stages (a start
    other than the stowed one: :func:`held_stages`, the first ``n_held`` of ``stages``)."""

    def __init__(self, n: int, stages: list[Stage], profile: str = "quintic", held=None):
        if profile not in PROFILES:
            raise ValueError(f"unknown profile {profile!r}")
        self.n = n
        self.held = np.zeros(n) if held is None else np.asarray(held, dtype=float).copy()
        pre = held_stages(self.held)
        self.n_held = len(pre)
        self.stages = pre + list(stages)
        self.profile = profile
        self._j = np.array([s.joint for s in self.stages], dtype=int)
        self._t0 = np.array([s.start for s in self.stages], dtype=float)
        self._dur = np.array([s.end - s.start for s in self.stages], dtype=float)
        self._d = np.array([s.delta for s in self.stages], dtype=float)
        st = np.zeros((len(self.stages), 4))
        for k, s in enumerate(self.stages):
            st[k] = s.joint, s.start, s.end - s.start, s.delta
        # writable (never written): one array type for every compiled path (hmm_core.problem.model)
        #: ``stages (S, 4)``: joint index, start (s), duration (s), delta (rad), as the
        #: compiled kernels take them (hmm_core.compiled.layout); ``profile_code`` 0 quintic, 1 cycloidal
        self.packed = st
        self._lanes = None          # the compiled schedule's packed stages, made on first use
        self.profile_code = PROFILE_CODE[profile]

    @property
    def end_time(self) -> float:
        """Time at which the last stage ends (0 without stages)."""
        return float(max((s.end for s in self.stages), default=0.0))

    def __call__(self, t: float):
        """Return ``(q, qd, qdd)``, each shape ``(n,)`` in rad, rad/s, rad/s².

        The compiled schedule of every engine (``hmm_core.compiled.batchkernel.schedule_of``); it
        computes exactly what :meth:`reference` computes (tested to round-off).
        """
        if self._lanes is None:
            STG, MJ = batchkernel.pack_stages([self], self.n)
            PAR = np.zeros((1, C_SIZE))
            PAR[0, C_PROFILE] = self.profile_code
            self._lanes = (STG, MJ, PAR)
        q = np.empty(self.n)
        qd = np.empty(self.n)
        qdd = np.empty(self.n)
        batchkernel.schedule_of(float(t), *self._lanes, q, qd, qdd)
        return q, qd, qdd

    def reference(self, t: float):
        """The plain numpy schedule (the reference of ``__call__``)."""
        q = np.zeros(self.n)
        qd = np.zeros(self.n)
        qdd = np.zeros(self.n)
        if not self.stages:
            return q, qd, qdd
        tau = np.clip((t - self._t0) / self._dur, 0.0, 1.0)
        active = (t > self._t0) & (t < self._t0 + self._dur)
        if self.profile == "quintic":
            s = tau ** 3 * (10.0 + tau * (-15.0 + 6.0 * tau))
            ds = 30.0 * tau ** 2 * (1.0 - tau) ** 2
            dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
        else:
            w = 2.0 * np.pi
            s = tau - np.sin(w * tau) / w
            ds = 1.0 - np.cos(w * tau)
            dds = w * np.sin(w * tau)
        ds = np.where(active, ds, 0.0)
        dds = np.where(active, dds, 0.0)
        v, vd, vdd = self._d * s, self._d * ds / self._dur, self._d * dds / self._dur ** 2
        for k, j in enumerate(self._j):   # a joint may have several stages: they add up
            q[j] += v[k]
            qd[j] += vd[k]
            qdd[j] += vdd[k]
        return q, qd, qdd
