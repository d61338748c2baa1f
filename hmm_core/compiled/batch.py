"""Many scenarios of one model advanced together (compiled, cases innermost).

:func:`simulate_batch` packs every case's schedule, loads and wind series
into arrays with a leading batch axis and advances all cases output row by
output row with the batch kernel (``hmm_core.compiled.batchkernel.run_rows_soa``): chunks of up
to ``batchkernel.LANES`` cases advance together in a structure-of-arrays layout the
compiler vectorises, the chunks spread over the cores (one kernel call per worker, the
workers on threads of their own). Each case takes exactly the steps of
``hmm_core.reference.integrate.simulate``, so a batch gives the rows of running its
cases one by one (to round-off, docs/solver.md); a case that stops (runaway,
non-finite) stops alone, with the same error the single run raises, and the
others go on.

The cases must share the model (the same bodies, hulls and environment) and
the time step and output interval; their duration, spreading, waves, wind and
load switches may all differ.
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from hmm_core.compiled import batchkernel
from hmm_core.problem.checks import float_array
from hmm_core.problem.errors import InputError
from hmm_core.reference.integrate import compiled_rows, compiled_stop, runaway_limits
from hmm_core.compiled.kernels import band
from hmm_core.compiled.layout import C_SIZE, ST_OK
from hmm_core.loads.common import Loads


def _check(systems):
    if not systems:
        raise InputError("simulate_batch", "systems", "at least one System", "an empty list")
    s0 = systems[0]
    body, topo, hull = s0.model.packed
    dt, k = s0.scenario.dt, s0.scenario.steps_per_output
    for i, s in enumerate(systems):
        if type(s.loads) is not Loads:
            raise InputError("simulate_batch", f"systems[{i}].loads",
                             "the built-in hmm_core.loads.common.Loads (custom loads: run one by one)",
                             type(s.loads).__name__)
        if (s.loads.hydro is None) != (s0.loads.hydro is None) or (
                s.loads.hydro is not None and s is not s0
                and not _same_hydro(s.loads.hydro, s0.loads.hydro)):
            raise InputError("simulate_batch", f"systems[{i}].model.hydrodynamics",
                             "the hydrodynamics of systems[0] (one database, one fit)",
                             s.model.source)
        if s is not s0 and s.model is not s0.model:
            b, tp, h = s.model.packed
            if not (np.array_equal(b, body) and np.array_equal(tp, topo)
                    and np.array_equal(h, hull)):
                raise InputError("simulate_batch", f"systems[{i}].model",
                                 f"the model of systems[0] ({s0.model.source})", s.model.source)
        if s.scenario.dt != dt or s.scenario.steps_per_output != k:
            raise InputError("simulate_batch", f"systems[{i}].scenario.dt",
                             f"dt = {dt:g} s and output_dt = {k * dt:g} s as systems[0]",
                             f"dt = {s.scenario.dt:g} s, output_dt = {s.scenario.output_dt:g} s")
    return body, topo, hull, dt, k


def _same_hydro(a, b) -> bool:
    return all(np.array_equal(x, y) for x, y in ((a.added, b.added), (a.hulls_packed,
                                                                      b.hulls_packed),
                                                 (a.A_r, b.A_r), (a.B_r, b.B_r),
                                                 (a.C_r, b.C_r)))


def pack_hydro(systems):
    """The hydrodynamics of a batch: ``(AI (d, d), HT (N, 3), AR (m, 1 + W), BR (m, d), CR (d, m),
    HP (B, 2 + 2d))`` (``hmm_core.hydrodynamics.cummins.BaseHydro``: the hulls' added mass,
    the hulls, the radiation state space shared by the cases, each case's excitation);
    ``batchkernel.no_hydro()`` without."""
    hydro = systems[0].loads.hydro
    if hydro is None:
        AI, HT, AR, BR, CR, HP1 = batchkernel.no_hydro()
        return AI, HT, AR, BR, CR, np.zeros((len(systems), HP1.shape[1]))
    d, m = hydro.d, hydro.aux_size
    rows = [s.loads.hydro.packed(s.loads.switches.waves) for s in systems]
    HP = np.zeros((len(systems), max(len(r) for r in rows)))   # padded: K is in column 0
    for b, r in enumerate(rows):
        HP[b, :len(r)] = r
    return (np.ascontiguousarray(hydro.added, dtype=float),
            np.ascontiguousarray(hydro.hulls_packed, dtype=float),
            band(np.asarray(hydro.A_r, dtype=float).reshape(m, m)),
            np.ascontiguousarray(hydro.B_r, dtype=float).reshape(m, d),
            np.ascontiguousarray(hydro.C_r, dtype=float).reshape(d, m), HP)


def pack_batch(systems):
    """Stacked case arrays ``(ST (B, S, 4), PAR (B, 13), VAL (B, L))``, padded.

    Padding stages move the base entry (index 0, never used as a joint) by 0
    rad; padding wind values lie beyond each case's ``_C_WIND_N``.
    """
    cases = [s.packed_case() for s in systems]
    B = len(cases)
    S = max(1, max(len(c[0]) for c in cases))
    L = max(len(c[2]) for c in cases)
    ST = np.zeros((B, S, 4))
    ST[:, :, 2] = 1.0
    PAR = np.zeros((B, C_SIZE))
    VAL = np.zeros((B, L))
    for b, (st, par, val) in enumerate(cases):
        ST[b, :len(st)] = st
        PAR[b] = par
        VAL[b, :len(val)] = val
    return ST, PAR, VAL


class _Batch:
    """The arrays of one batch run: inputs, running state and the rows (leading batch axis)."""

    def __init__(self, systems, initial_states):
        self.systems = systems
        self.body, self.topo, self.hull, self.dt, self.k = _check(systems)
        self.ST, self.PAR, self.VAL = pack_batch(systems)
        B = len(systems)
        n = systems[0].model.n
        self.AI, self.HT, self.AR, self.BR, self.CR, self.HP = pack_hydro(systems)
        m = self.AR.shape[0]
        self.rows = np.array([s.scenario.n_rows for s in systems], dtype=np.int64)
        self.R = R = int(self.rows.max())
        if initial_states is None:
            base = np.array([s.initial_base_state for s in systems], dtype=float)
        else:
            try:
                shape = np.shape(initial_states)
            except ValueError:            # ragged: float_array says what was expected
                shape = None
            full = m and shape == (B, 6 + m)
            base = float_array(initial_states, (B, 6 + m) if full else (B, 6), "initial_states",
                               "one base state [x, y, θ, ẋ, ẏ, θ̇] per system"
                               + (f" (or a full state, {6 + m} entries)" if m else ""))
        self.Y = np.zeros((B, 6 + m))
        self.Y[:, :base.shape[1]] = base    # the radiation memory at rest unless given
        self.Y0 = self.Y.copy()
        self.status = np.zeros(B, dtype=np.int64)
        self.nxt = np.zeros(B, dtype=np.int64)
        self.stop_step = np.zeros(B, dtype=np.int64)
        self.T, self.YY, self.COM = np.zeros((B, R)), np.zeros((B, R, 6)), np.zeros((B, R, 2))
        self.TQ, self.Q, self.V = np.zeros((B, R, n - 1)), np.zeros((B, R, n)), np.zeros((B, R))
        self.ACC = np.zeros((B, 3 + n - 1))
        self.limits = runaway_limits()
        self.kmax = systems[0].model.kmax

    def run(self, advance, progress, chunk_rows):
        R = self.R
        if chunk_rows is None:
            chunk = R if progress is None else max(1, -(-R // 100))
        else:
            chunk = max(1, int(chunk_rows))
        for r0 in range(0, R, chunk):
            advance(r0, min(r0 + chunk, R))
            if progress is not None:
                progress(min(1.0, (r0 + chunk) / R))

    def results(self, name):
        out = []
        for b, s in enumerate(self.systems):
            r = int(self.nxt[b])
            res = compiled_rows(s, name, self.T[b], self.YY[b], self.COM[b], self.TQ[b],
                                self.Q[b], self.V[b], r)
            if self.status[b] != ST_OK:
                out.append(compiled_stop(int(self.status[b]), r, int(self.stop_step[b]), self.k,
                                         self.dt, self.Y[b, :6], self.Y0[b, :6], self.ACC[b],
                                         res))
            else:
                out.append(res)
        return out


def simulate_batch(systems, progress=None, initial_states=None, chunk_rows: int | None = None,
                   name: str = "hmm", threads: bool = True, workers: int = 0):
    """Simulate every System of ``systems`` together (the batch kernel).

    Parameters
    ----------
    systems : list of hmm_core.System (one model, one dt and output_dt)
    progress : callable ``fraction -> None`` or None, called after each chunk of rows
    initial_states : (B, 6) base states at t = 0 (with the hydrodynamics also (B, 6 + m)
        full states); default each system's stowed equilibrium, the radiation memory at rest
    chunk_rows : output rows per compiled call (between progress reports); default all rows
        in one call without ``progress``, about 1 % of the rows with it
    name : engine name recorded in the results
    threads : spread the chunks over threads, one per worker (False: one thread: for worker
        processes that are themselves the parallelism)
    workers : parallel workers with ``threads`` (0: numba's thread count, the cores); the
        cases are cut into chunks of at most ``batchkernel.LANES``, at least one per worker

    Returns
    -------
    list, one entry per case: a :class:`hmm_core.reference.integrate.Result`, or the
    :class:`hmm_core.problem.errors.SimulationError` that case stopped with (its
    ``partial`` holds the rows so far), exactly as engine ``hmm``'s ``simulate``
    would return or raise.
    """
    b = _Batch(systems, initial_states)
    if not threads:
        workers = 1
    STG, MJ = batchkernel.pack_stages([s.scenario.schedule for s in systems],
                                      systems[0].model.n)
    order, bounds = batchkernel.chunks(b.rows, workers)
    workers = min(workers or batchkernel.get_num_threads(), len(bounds) - 1)
    # worker 0 on this thread, the others on threads of their own: the kernel releases the
    # GIL, so they run side by side (no compiled thread pool: one kernel serves every count)
    pool = ThreadPoolExecutor(workers - 1) if workers > 1 else None

    bk = batchkernel
    tabs = bk.CaseTables(b.PAR, STG)
    md = bk.ModelArrays(b.body, b.topo, b.hull)
    cs = bk.CaseArrays(MJ, b.VAL)
    hy = bk.HydroArrays(b.AI, b.HT, b.AR, b.BR, b.CR, b.HP)
    st = bk.RunState(b.Y, b.Y0, b.rows, b.status, b.nxt, b.stop_step, b.ACC)
    out = bk.Rows(b.T, b.YY, b.COM, b.TQ, b.Q, b.V)

    def work(w, r0, r1):
        bk.run_rows_soa(bk.Chunks(w, workers, order, bounds, b.kmax),
                        bk.Steps(b.k, b.dt, b.limits, r0, r1), md, cs, hy, st, out, tabs)

    def advance(r0, r1):
        others = [] if pool is None else [pool.submit(work, w, r0, r1)
                                          for w in range(1, workers)]
        try:
            work(0, r0, r1)
        finally:
            for f in others:
                f.result()

    try:
        b.run(advance, progress, chunk_rows)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    return b.results(name)
