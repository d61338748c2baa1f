"""The in-house engines: Legnani's homogeneous-matrix method.

* ``hmm`` — :class:`HMMEngine`: the method specialised to the plane (3×3
  instead of 4×4 matrices, the dropped rows and columns being identically
  zero) and compiled with numba, schedule and loads included
  (:mod:`hmm_core.plane`), with its own compiled RK4 (:mod:`hmm_core.stepping`,
  the same steps as the common RK4).
* ``hmm-reference`` — :class:`HMMReferenceEngine`: :class:`hmm_core.HMMSolver`,
  the plain 4×4 numpy implementation with the plain numpy schedule and loads,
  integrated by the common RK4. It is the reference the compiled path is
  tested against.

Engine ``hmm``'s per-call ``accelerations`` is one compiled call on a table
(:data:`HmSlot`); ``step`` and whole runs are the compiled RK4 of one case; batches of many
cases (sweeps) go through :mod:`hmm_core.batchkernel`.
"""
from __future__ import annotations

import math

import numpy as np

from hmm_core import checks, plane, stepping
from hmm_core.integrate import (compiled_rows, compiled_stop, full_state, rk4_step,
                                runaway_limits, state_rate)
from hmm_core.integrate import simulate as _rk4_simulate
from hmm_core.layout import C_PROFILE, C_SIZE, ST_OK
from hmm_core.loads import BodyStates, Loads
from hmm_core.schedule import Schedule
from hmm_core.solver import HMMSolver
from numba import njit

from engines.common import Table, checked_state, f1, f2, fill_case, i1, slots

#: The table of the compiled per-call solve (engines.common): the shared slots (the model,
#: the case, the hydrodynamics), then WORK, the plane solver's flat work buffer
#: (``hmm_core.plane.PlaneData``), and Y, the full state's buffer (its length is the one
#: :func:`_solve` accepts).
HmSlot = slots("HmSlot", ("WORK", "Y"))


class HMMEngine:
    """Engine ``hmm``: the compiled plane homogeneous-matrix solver for one System.

    ``accelerations`` answers exactly what ``HMMSolver.accelerations``
    answers; ``simulate`` is ``hmm_core.integrate.simulate`` compiled (same
    steps, same rows, same stop rules and messages).

    When ``system.loads`` is the built-in :class:`~hmm_core.loads.Loads`, the
    loads are computed inside the compiled call (``fused``). Any other loads
    object (a user's or a test's, with its own ``evaluate``) is honoured: the
    kinematics and Eq. 23 stay compiled, the loads are called in Python
    between them, and ``simulate`` uses the common RK4 loop.
    """

    name = "hmm"

    def __init__(self, system):
        if not isinstance(system.scenario.schedule, Schedule):
            raise TypeError("engine hmm needs a hmm_core.schedule.Schedule "
                            f"(got {type(system.scenario.schedule).__name__})")
        self.system = system
        self.model = system.model
        self.loads = system.loads
        builtin = type(system.loads) is Loads
        hydro = getattr(system.loads, "hydro", None)
        self.fused = builtin and hydro is None
        #: the built-in loads with the base hull's hydrodynamics: compiled too
        #: (``plane.solve``, ``stepping.run_rows``)
        self.fused_hydro = builtin and hydro is not None
        self._am = plane.NO_ADDED_MASS if hydro is None else hydro.plane
        if self.fused_hydro:
            self._hp = hydro.packed(system.loads.switches.waves)
            self._Ar = np.ascontiguousarray(hydro.A_r, dtype=float)
            self._Br = np.ascontiguousarray(hydro.B_r, dtype=float)
            self._Cr = np.ascontiguousarray(hydro.C_r, dtype=float)
            self._m = hydro.aux_size
        else:              # the one compiled RK4 (stepping) with no hydrodynamics: exact zeros
            self._hp = np.zeros(plane.HY_SIZE)
            self._Ar, self._Br, self._Cr = np.zeros((0, 0)), np.zeros((0, 3)), np.zeros((3, 0))
            self._m = 0
        self.body, self.topo, self.hull = system.model.packed
        if self.fused or self.fused_hydro:
            self.stages, self.par, self.values = system.packed_case()
        else:
            self.stages = system.scenario.schedule.packed
            self.par, self.values = np.zeros(C_SIZE), np.zeros(1)
            self.par[C_PROFILE] = system.scenario.schedule.profile_code
        self.work = plane.work_buffer(system.model.n, system.model.kmax)
        #: named views of the work buffer, made once (boxing them costs tens of µs a call)
        self._d = plane.plane_data(self.work, system.model.n)
        self._nout = 3 + system.model.n - 1
        if self.fused or self.fused_hydro:
            # one table, one compiled call per accelerations(): the arguments of the plane
            # solve are slots, so the call unboxes one array instead of eleven
            self._tab = Table(HmSlot)
            fill_case(self._tab, system)
            self._tab.put(HmSlot.WORK, self.work)
            self._rows = self._tab.rows
            self._m = system.loads.aux_size
            self._y = np.zeros(6 + self._m)
            self._tab.put(HmSlot.Y, self._y)
            #: no radiation states: the public call can hand the caller's state straight to
            #: the compiled call (:func:`_solve`, which checks its length there)
            self._lean = self._m == 0
            if not _solve.signatures:
                _solve(0.0, self._y, self._rows, np.zeros(self._nout))
                # one signature (a float, writable C arrays): any other type raises TypeError
                # at the call instead of compiling a new kernel, and is checked in Python
                _solve.disable_compile()
        if not (self.fused or self.fused_hydro):
            self.accelerations = self._accelerations_split

    def accelerations(self, t: float, base_state, aux=None):
        """``(base_acc (3,), joint_torques (n−1,))`` in m/s², rad/s² and N·m.

        ``aux``: the loads' auxiliary states (``Loads.aux_size``: the base hull's radiation
        memory with the ``[hydrodynamics]`` option; None: at rest). One compiled call,
        :func:`_solve`: without radiation states it takes the caller's state as it is when
        ``t`` is a float and the state a writable float64 array (its length and ``t``'s
        finiteness checked there, in compiled code); anything else, and the radiation
        states, are checked here first (:func:`engines.common.checked_state`,
        :func:`hmm_core.checks.time`: the same conversions and the same one-line errors)."""
        out = np.empty(self._nout)
        if aux is None and self._lean and type(t) is float:
            try:
                if _solve(t, base_state, self._rows, out):
                    return out[:3], out[3:]
            except TypeError:         # not a writable float64 C array: checked below
                pass
        y = checked_state(self._y, base_state, aux)
        _solve(checks.time(t), y, self._rows, out)
        return out[:3], out[3:]

    def _simulate_compiled(self, progress=None, initial_state=None):
        """The compiled RK4 of the full state (``stepping.run_rows``), row chunks for
        progress; the steps, rows and stop rules of the common RK4."""
        system = self.system
        sc = system.scenario
        n = system.model.n
        y = full_state(self.loads, system.initial_base_state if initial_state is None
                       else initial_state)
        y0 = y[:6].copy()
        R, k = sc.n_rows, sc.steps_per_output
        T, Y, COM = np.zeros(R), np.zeros((R, 6)), np.zeros((R, 2))
        TQ, Q, V = np.zeros((R, n - 1)), np.zeros((R, n)), np.zeros(R)
        acc = np.zeros(self._nout)
        limits = runaway_limits()
        chunk = R if progress is None else max(1, -(-R // 100))
        r = 0
        status, step = ST_OK, 0
        while r < R and status == ST_OK:
            status, r, step = stepping.run_rows(
                y, y0, r, min(r + chunk, R), R, k, sc.dt, limits, self.body, self.topo,
                self.hull, self.stages, self.par, self.values, self._am, self._hp, self._Ar,
                self._Br, self._Cr, self.work, T, Y, COM, TQ, Q, V, acc)
            if progress is not None:
                progress(r / R)
        res = compiled_rows(system, self.name, T, Y, COM, TQ, Q, V, r)
        if status != ST_OK:
            raise compiled_stop(int(status), r, int(step), k, sc.dt, y[:6], y0, acc, res)
        return res

    def _states_of_work(self) -> BodyStates:
        d = self._d
        return BodyStates(origin=d.origin.copy(), angle=d.angle.copy(), com=d.com.copy(),
                          com_vel=d.com_vel.copy(), omega=d.omega.copy())

    def _accelerations_split(self, t: float, base_state, aux=None):
        state = checks.base_state(base_state)
        t = checks.time(t)
        plane.kinematics_into(t, state, self.body, self.topo, self.stages, self.par,
                              self.work)
        states = self._states_of_work()
        force, torque = (self.loads.evaluate(t, states) if aux is None
                         else self.loads.evaluate(t, states, aux))
        d = self._d
        d.force[:] = force
        d.torque[:] = torque
        out = np.empty(self._nout)
        plane.dynamics_into(state, self.body, self.topo, self.work, out, self._am)
        return out[:3], out[3:]

    def step(self, t: float, base_state, h: float):
        """The state after one RK4 step of ``h`` from ``(t, base_state)``: (6,), or with the
        loads' auxiliary states ``[base (6), aux (m)]`` in and out."""
        if not (self.fused or self.fused_hydro):
            return rk4_step(state_rate(self, self.loads), t, full_state(self.loads, base_state),
                            h)
        y = full_state(self.loads, base_state) if self._m else checks.base_state(base_state)
        out = np.empty_like(y)
        stepping.rk4_step(checks.time(t), y, checks.time(h, "h"), self.body, self.topo,
                          self.hull, self.stages, self.par, self.values, self._am, self._hp,
                          self._Ar, self._Br, self._Cr, self.work, np.empty(self._nout),
                          np.empty((5, y.shape[0])), out)
        return out

    def body_states(self, t: float, base_state) -> BodyStates:
        """The :class:`~hmm_core.loads.BodyStates` this engine hands to the loads at ``t``."""
        if self.fused:
            self.accelerations(t, base_state)
        else:
            plane.kinematics_into(checks.time(t), checks.base_state(base_state), self.body,
                                  self.topo, self.stages, self.par, self.work)
        return self._states_of_work()

    def simulate(self, progress=None, initial_state=None):
        """Run the scenario; returns a :class:`hmm_core.integrate.Result`.

        The compiled RK4 of one case (:func:`hmm_core.stepping.run_rows`, with or without the
        hydrodynamics): the steps, rows and stop rules of the common RK4. Many cases at once
        go through the batch kernel instead (:func:`hmm_core.batch.simulate_batch`, the same
        rows to round-off). Raises :class:`hmm_core.errors.SimulationError` (rows so far in
        ``partial``) on a runaway or non-finite state, like the common RK4.
        """
        if not (self.fused or self.fused_hydro):
            return _rk4_simulate(self.system, self, initial_state=initial_state,
                                 progress=progress, name=self.name)
        return self._simulate_compiled(progress, initial_state)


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


@njit(cache=True, error_model="numpy")
def _solve(t, y, tab, out):
    """One solve of the plane homogeneous-matrix method from the table (:data:`HmSlot`):
    ``hmm_core.plane.solve`` (``y`` the full state ``[base, radiation states]``; without the
    hydrodynamics there are none and their terms are exact zeros). False, and nothing
    computed, unless ``y`` has the full state's length and ``t`` is finite (the public
    call's check, made here). One signature only (compiling is disabled after the first
    call, see ``HMMEngine.__init__``): a read-only or non-contiguous array raises
    ``TypeError`` at the call instead of compiling anew."""
    S = HmSlot
    if y.shape[0] != tab[S.Y, 1] or not math.isfinite(t):
        return False
    body, topo, hull = f2(tab, S.BODY), i1(tab, S.TOPO), f2(tab, S.HULL)
    stages, par, values = f2(tab, S.STAGES), f1(tab, S.PAR), f1(tab, S.VALUES)
    d = plane.plane_data(f1(tab, S.WORK), body.shape[0])
    plane.solve(t, y, body, topo, hull, stages, par, values, f1(tab, S.AM), f1(tab, S.HP),
                f2(tab, S.CR), d, out)
    return True
