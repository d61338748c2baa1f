"""The in-house engines: Legnani's homogeneous-matrix method.

* ``hmm`` — :class:`HMMEngine`: the method specialised to the plane (3×3
  instead of 4×4 matrices, the dropped rows and columns being identically
  zero) and compiled with numba, schedule, loads and hydrodynamics included: the batch
  kernel (:mod:`hmm_core.compiled.batchkernel`) on one case. A call, a step, a run and a batch of
  many cases are the same compiled functions (one case is a batch of one).
* ``hmm-reference`` — :class:`HMMReferenceEngine`: :class:`hmm_core.HMMSolver`,
  the plain 4×4 numpy implementation with the plain numpy schedule and loads,
  integrated by the common RK4. It is the reference the compiled path is
  tested against.

Engine ``hmm``'s per-call ``accelerations`` is one compiled call on a table
(:data:`HmSlot`); ``simulate`` is :func:`hmm_core.compiled.batch.simulate_batch` of one case.
"""
from __future__ import annotations

import math

import numpy as np

from hmm_core.compiled import batchkernel as bk
from hmm_core.problem import checks
from hmm_core.compiled.batch import pack_batch, pack_hydro, simulate_batch
from hmm_core.reference.integrate import full_state, rk4_step, state_rate
from hmm_core.reference.integrate import simulate as _rk4_simulate
from hmm_core.compiled.layout import C_PROFILE, C_SIZE
from hmm_core.loads.common import BodyStates, Loads
from hmm_core.loads.schedule import Schedule
from hmm_core.reference.solver import HMMSolver
from numba import njit

from engines.common import Table, checked_state, prepare_fill_state, f1, f2, i1, slots

#: The table of the compiled per-call solve (engines.common): the shared slots (BODY, TOPO,
#: HULL and the one-case arrays LN … CASES used), then the rest of the batch kernel's
#: one-case arrays (``batchkernel.OneCase``), Y, the full state's buffer (its length is
#: the one :func:`_solve` accepts), OUT, the answers' pool ``(POOL_ROWS, 3 + n − 1)``:
#: the solve writes ``[base_acc, τ]`` into its next unused row, and ROW, whose first
#: entry is that row's index (a count, not an address).
HmSlot = slots("HmSlot", ("ZS", "AI1", "HT1", "AR1", "BR1", "CR1", "HP2", "Y", "OUT", "ROW"))

#: Rows of one answers' pool (:meth:`HMMEngine.accelerations`): a new pool every this many
#: calls. An answer the caller keeps keeps its pool alive: ``POOL_ROWS · (n + 2) · 8`` bytes,
#: 12 KiB for four bodies.
POOL_ROWS = 256

#: :func:`_solve`'s answers besides a row index: the state or ``t`` refused, the pool used up
_REFUSED, _FULL = -1, -2


class HMMEngine:
    """Engine ``hmm``: the compiled plane homogeneous-matrix solver for one System.

    ``accelerations`` answers exactly what ``HMMSolver.accelerations``
    answers; ``simulate`` is ``hmm_core.reference.integrate.simulate`` compiled (same
    steps, same rows, same stop rules and messages).

    When ``system.loads`` is the built-in :class:`~hmm_core.loads.common.Loads`, the
    loads are computed inside the compiled call (``fused``). Any other loads
    object (a user's or a test's, with its own ``evaluate``) is honoured: the
    kinematics and Eq. 23 stay compiled, the loads are called in Python
    between them, and ``simulate`` uses the common RK4 loop.
    """

    name = "hmm"

    def __init__(self, system):
        if not isinstance(system.scenario.schedule, Schedule):
            raise TypeError("engine hmm needs a hmm_core.loads.schedule.Schedule "
                            f"(got {type(system.scenario.schedule).__name__})")
        self.system = system
        self.model = system.model
        self.loads = system.loads
        builtin = type(system.loads) is Loads
        hydro = getattr(system.loads, "hydro", None)
        self.fused = builtin and hydro is None
        #: the built-in loads with the base hull's hydrodynamics: compiled too
        self.fused_hydro = builtin and hydro is not None
        n = system.model.n
        body, topo, hull = system.model.packed
        self.body = np.ascontiguousarray(body, dtype=float)
        self.topo = np.ascontiguousarray(topo, dtype=np.int64)
        self.hull = np.ascontiguousarray(hull, dtype=float).reshape(-1, 2)
        if self.fused or self.fused_hydro:
            _, PAR, VAL = pack_batch([system])
            AI, HT, AR, BR, CR, HP = pack_hydro([system])
        else:          # a user's loads: the compiled schedule and kinematics, loads in Python
            PAR, VAL = np.zeros((1, C_SIZE)), np.zeros((1, 1))
            PAR[0, C_PROFILE] = system.scenario.schedule.profile_code
            AI, HT, AR, BR, CR, HP = bk.no_hydro()
            if hydro is not None:        # the added mass stays in Eq. 23 (the loads: theirs)
                AI = np.ascontiguousarray(hydro.added)
                HT = np.ascontiguousarray(hydro.hulls_packed)
                HP = np.zeros((1, 2 + 2 * hydro.d))
        STG, MJ = bk.pack_stages([system.scenario.schedule], n)
        self._one = one = bk.OneCase(self.body, self.topo, self.hull, system.model.kmax, STG,
                                     MJ, PAR, VAL, AI, HT, AR, BR, CR, HP)
        self._m = AR.shape[0]
        if self._m:                  # radiation states: their compiled copy-in
            prepare_fill_state()
        self._nout = 3 + n - 1
        if self.fused or self.fused_hydro:
            # one table, one compiled call per accelerations(): the arguments of the solve
            # are slots, so the call unboxes one array instead of seventeen
            S = HmSlot
            self._tab = t = Table(HmSlot)
            t.put(S.BODY, self.body)
            t.put(S.TOPO, self.topo)
            t.put(S.HULL, self.hull)
            ln, cs, hy = one.ln, one.cs, one.hy
            for slot, a in ((S.MJ, cs.MJ), (S.VAL2, cs.VAL), (S.LN, ln.LN), (S.BW, ln.BW),
                            (S.TS, ln.TS), (S.VT, ln.VT), (S.SP, ln.SP), (S.ZS, ln.ZS),
                            (S.AI1, hy.AI), (S.HT1, hy.HT), (S.AR1, hy.AR), (S.BR1, hy.BR), (S.CR1, hy.CR),
                            (S.HP2, hy.HP), (S.CASES, ln.cases)):
                t.put(slot, np.ascontiguousarray(a))
            self._rows = t.rows
            self._y = np.zeros(6 + self._m)
            t.put(S.Y, self._y)
            self._new_pool()
            #: no radiation states: the public call can hand the caller's state straight to
            #: the compiled call (:func:`_solve`, which checks its length there)
            self._lean = self._m == 0
            if not _solve.signatures:
                _solve(0.0, self._y, self._rows)
                self._rows[S.ROW, 0] = 0           # that answer is nobody's
                # one signature (a float, writable C arrays): any other type raises TypeError
                # at the call instead of compiling a new kernel, and is checked in Python
                _solve.disable_compile()
        else:
            self.accelerations = self._accelerations_split

    def accelerations(self, t: float, base_state, aux=None):
        """``(base_acc (3,), joint_torques (n−1,))`` in m/s², rad/s² and N·m.

        ``aux``: the loads' auxiliary states (``Loads.aux_size``: the base hull's radiation
        memory with the ``[hydrodynamics]`` option; None: at rest). One compiled call,
        ``hmm_core.compiled.batchkernel.solve_case``. The fast path takes the state as given when
        ``t`` is a float and the state a writable float64 array (its length and ``t``'s
        finiteness checked there, in compiled code); anything else, and the radiation
        states, are checked here first (:func:`engines.common.checked_state`,
        :func:`hmm_core.problem.checks.time`: the same conversions and the same one-line errors).

        The answer is the next unused row of a pool of :data:`POOL_ROWS` answers: the compiled
        call writes it and returns the row's index, and the two arrays handed back are views
        of that row, made with the pool. A row is written once: a used-up pool is replaced by
        a new one and lives on as long as an answer of it is kept (why a pool: docs/solver.md,
        "Where the time of one call goes")."""
        if aux is None and self._lean and type(t) is float:
            try:
                i = _solve(t, base_state, self._rows)
                if i >= 0:
                    return self._pairs[i]
            except TypeError:         # not a writable float64 C array: checked below
                pass
        y = checked_state(self._y, base_state, aux)
        t = checks.time(t)
        i = _solve(t, y, self._rows)
        if i == _FULL:
            self._new_pool()
            i = _solve(t, y, self._rows)
        return self._pairs[i]

    def _new_pool(self) -> None:
        """A new answers' pool in the OUT slot, its row index (ROW) at 0, and its rows' pairs
        of views ``(base_acc, τ)``, all made once per :data:`POOL_ROWS` calls."""
        pool = np.zeros((POOL_ROWS, self._nout))
        self._tab.put_native(HmSlot.OUT, pool.ctypes.data, pool.shape, pool)
        self._rows[HmSlot.ROW, 0] = 0
        self._pairs = list(zip(pool[:, :3], pool[:, 3:]))

    def _states(self, t: float, base_state) -> BodyStates:
        n = self.model.n
        st = BodyStates(origin=np.zeros((n, 2)), angle=np.zeros(n), com=np.zeros((n, 2)),
                        com_vel=np.zeros((n, 2)), omega=np.zeros(n))
        o = self._one
        bk.kinematics_case(t, base_state, o.md, o.cs, o.ln, o.hy,
                           bk.BodyArrays(st.origin, st.angle, st.com, st.com_vel, st.omega))
        return st

    def _accelerations_split(self, t: float, base_state, aux=None):
        state = checks.base_state(base_state)
        t = checks.time(t)
        states = self._states(t, state)
        force, torque = (self.loads.evaluate(t, states) if aux is None
                         else self.loads.evaluate(t, states, aux))
        out = np.empty(self._nout)
        o = self._one
        bk.dynamics_case(state, o.md, o.ln, o.hy,
                         np.ascontiguousarray(force, dtype=float).reshape(-1, 2),
                         np.ascontiguousarray(torque, dtype=float).reshape(-1), out)
        return out[:3], out[3:]

    def step(self, t: float, base_state, h: float):
        """The state after one RK4 step of ``h`` from ``(t, base_state)``: (6,), or with the
        loads' auxiliary states ``[base (6), aux (m)]`` in and out."""
        if not (self.fused or self.fused_hydro):
            return rk4_step(state_rate(self, self.loads), t, full_state(self.loads, base_state),
                            h)
        y = full_state(self.loads, base_state) if self._m else checks.base_state(base_state)
        out = np.empty_like(y)
        o = self._one
        bk.step_case(checks.time(t), y, checks.time(h, "h"), o.md, o.cs, o.ln, o.hy, out)
        return out

    def body_states(self, t: float, base_state) -> BodyStates:
        """The :class:`~hmm_core.loads.common.BodyStates` this engine hands to the loads at ``t``."""
        return self._states(checks.time(t), checks.base_state(base_state))

    def aux_rate(self, t: float, base_state, aux):
        """The loads' auxiliary states' rates at ``(t, base_state)`` on this engine's body
        states (the hulls' velocities; the common RK4 of a user's loads)."""
        return self.loads.aux_rate(base_state, aux, self.body_states(t, base_state))

    def simulate(self, progress=None, initial_state=None):
        """Run the scenario; returns a :class:`hmm_core.reference.integrate.Result`.

        One case of the batch kernel (:func:`hmm_core.compiled.batch.simulate_batch`, with or without
        the hydrodynamics): the steps, rows and stop rules of the common RK4. Raises
        :class:`hmm_core.problem.errors.SimulationError` (rows so far in ``partial``) on a runaway
        or non-finite state, like the common RK4.
        """
        if not (self.fused or self.fused_hydro):
            return _rk4_simulate(self.system, self, initial_state=initial_state,
                                 progress=progress, name=self.name)
        y0 = None if initial_state is None else [full_state(self.loads, initial_state)]
        res = simulate_batch([self.system], progress=progress, initial_states=y0,
                             name=self.name, threads=False)[0]
        if isinstance(res, Exception):
            raise res
        return res


class HMMReferenceEngine:
    """Engine ``hmm-reference``: :class:`hmm_core.HMMSolver`, numpy only."""

    name = "hmm-reference"

    def __init__(self, system):
        self.system = system
        self.solver = HMMSolver(system.model, system.scenario.schedule, system.loads)
        self.accelerations = self.solver.accelerations
        self.aux_rate = self.solver.aux_rate

    def body_states(self, t: float, base_state):
        """The :class:`~hmm_core.loads.common.BodyStates` this solver hands to the loads at ``t``."""
        return self.solver.kinematics(t, base_state)[3]


@njit(cache=True, error_model="numpy")
def _solve(t, y, tab):
    """One solve of the plane homogeneous-matrix method from the table (:data:`HmSlot`):
    ``hmm_core.compiled.batchkernel.solve_case`` (``y`` the full state ``[base, radiation
    states]``; without the hydrodynamics there are none) into the next unused row of the
    answers' pool (OUT); returns that row's index and counts it used (ROW). Nothing is
    computed and ``_REFUSED`` returned unless ``y`` has the full state's length and ``t``
    is finite (the public call's check, made here); ``_FULL`` when every row is used. One
    signature only (compiling is disabled after the first call, see
    ``HMMEngine.__init__``): a read-only or non-contiguous array raises ``TypeError`` at
    the call instead of compiling anew."""
    S = HmSlot
    if y.shape[0] != tab[S.Y, 1] or not math.isfinite(t):
        return _REFUSED
    i = tab[S.ROW, 0]
    if i >= tab[S.OUT, 1]:
        return _FULL
    md = bk.ModelArrays(f2(tab, S.BODY), i1(tab, S.TOPO), f2(tab, S.HULL))
    cs = bk.CaseArrays(i1(tab, S.MJ), f2(tab, S.VAL2))
    ln = bk.Lanes(f1(tab, S.LN), f1(tab, S.BW), f1(tab, S.TS), f1(tab, S.VT), f1(tab, S.SP),
                  f1(tab, S.ZS), i1(tab, S.CASES))
    hy = bk.HydroArrays(f2(tab, S.AI1), f2(tab, S.HT1), f2(tab, S.AR1), f2(tab, S.BR1),
                        f2(tab, S.CR1), f2(tab, S.HP2))
    bk.solve_case(t, y, md, cs, ln, hy, f2(tab, S.OUT)[i])
    tab[S.ROW, 0] = i + 1
    return i
