"""Compiled RK4 runs of the plane solver: one step, one case row by row (engine ``hmm``).

One form for every single case, with or without the base hull's hydrodynamics (without
them the radiation states are none and the hydrodynamic terms exact zeros). The same
steps, rows and stop rules as ``hmm_core.integrate.simulate`` (the common RK4 every other
engine uses); the stop messages come from ``hmm_core.integrate.check_state`` so that every
engine words a stop alike. Many cases at once: ``hmm_core.batchkernel``.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .kernels import schedule_into, wind_speed
from .layout import B_CX, B_CY, C_PROFILE, ST_BAD_ROW, ST_BAD_STEP, ST_OK
from .plane import aux_rate_into, plane_data, solve


@njit(cache=True, error_model="numpy")
def _row_bad(y, y0, acc, lim_roll, lim_heave, lim_sway):
    """True when ``check_state`` would stop the run at this output row."""
    for v in y:
        if not math.isfinite(v):
            return True
    for v in acc:
        if not math.isfinite(v):
            return True
    return (abs(y[2] - y0[2]) > lim_roll or abs(y[1] - y0[1]) > lim_heave
            or abs(y[0] - y0[0]) > lim_sway)


@njit(cache=True, error_model="numpy")
def _record(r, t, y, body, stages, par, values, acc, d, T, Y, COM, TQ, Q, V):
    """Output row ``r`` at ``t``: the base state (first 6 entries of ``y``), the base COM,
    the joint torques (``acc[3:]``), the joint angles and the wind speed."""
    n = body.shape[0]
    T[r] = t
    for j in range(6):
        Y[r, j] = y[j]
    c, s = math.cos(y[2]), math.sin(y[2])
    COM[r, 0] = y[0] + c * body[0, B_CX] - s * body[0, B_CY]
    COM[r, 1] = y[1] + s * body[0, B_CX] + c * body[0, B_CY]
    for j in range(n - 1):
        TQ[r, j] = acc[3 + j]
    schedule_into(t, stages, int(par[C_PROFILE]), d.q, d.qd, d.qdd)
    for j in range(n):
        Q[r, j] = d.q[j]
    V[r] = wind_speed(t, par, values)


# ------------------------------------------------------- the RK4 of the full state

@njit(cache=True, error_model="numpy")
def _deriv(t, y, body, topo, hull, stages, par, values, am, hp, Ar, Br, Cr, d, acc, dy):
    solve(t, y, body, topo, hull, stages, par, values, am, hp, Cr, d, acc)
    dy[0], dy[1], dy[2] = y[3], y[4], y[5]
    dy[3], dy[4], dy[5] = acc[0], acc[1], acc[2]
    aux_rate_into(y, hp, Ar, Br, dy[6:])


@njit(cache=True, error_model="numpy")
def rk4_step(t, y, h, body, topo, hull, stages, par, values, am, hp, Ar, Br, Cr, work, acc, K,
             out):
    """One RK4 step of the full state ``[base (6), radiation states (m)]`` into ``out``
    (which may be ``y`` itself; ``K`` (5, 6 + m) holds k1…k4 and the stage state; ``work``
    the plane solver's work buffer): the arithmetic of ``hmm_core.integrate.rk4_step``.
    Without the hydrodynamics ``m = 0`` and the hydrodynamic terms are exact zeros. Engine
    ``hmm``'s ``step`` calls it directly; :func:`run_rows` for every step of a run."""
    d = plane_data(work, body.shape[0])
    k1, k2, k3, k4, ys = K[0], K[1], K[2], K[3], K[4]
    N = y.shape[0]
    _deriv(t, y, body, topo, hull, stages, par, values, am, hp, Ar, Br, Cr, d, acc, k1)
    for j in range(N):
        ys[j] = y[j] + 0.5 * h * k1[j]
    _deriv(t + 0.5 * h, ys, body, topo, hull, stages, par, values, am, hp, Ar, Br, Cr, d, acc,
             k2)
    for j in range(N):
        ys[j] = y[j] + 0.5 * h * k2[j]
    _deriv(t + 0.5 * h, ys, body, topo, hull, stages, par, values, am, hp, Ar, Br, Cr, d, acc,
             k3)
    for j in range(N):
        ys[j] = y[j] + h * k3[j]
    _deriv(t + h, ys, body, topo, hull, stages, par, values, am, hp, Ar, Br, Cr, d, acc, k4)
    for j in range(N):
        out[j] = y[j] + (h / 6.0) * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


@njit(cache=True, error_model="numpy")
def run_rows(y, y0, r0, r1, rows, k, dt, limits, body, topo, hull, stages, par, values,
                   am, hp, Ar, Br, Cr, work, T, Y, COM, TQ, Q, V, acc):
    """Advance one case from output row ``r0`` to ``r1`` (exclusive) with RK4, mirroring
    ``hmm_core.integrate.simulate`` step for step: at each output row the accelerations and
    the stop checks, then ``k`` RK4 steps of ``dt``. ``y`` (6 + m,) is the full state (the
    base hull's radiation states integrated with the base, the same stages; m = 0 and zero
    ``am``, ``hp`` without the hydrodynamics), updated in place; rows record the base.
    Returns ``(status, next_row, step)``; with ``ST_BAD_ROW`` the offending row is *not*
    recorded and ``acc`` holds its accelerations; with ``ST_BAD_STEP`` the state went
    non-finite at step number ``step``."""
    n = body.shape[0]
    K = np.empty((5, y.shape[0]))
    d = plane_data(work, n)
    for r in range(r0, r1):
        step = r * k
        t = step * dt
        solve(t, y, body, topo, hull, stages, par, values, am, hp, Cr, d, acc)
        if _row_bad(y[:6], y0, acc, limits[0], limits[1], limits[2]):
            return ST_BAD_ROW, r, step
        _record(r, t, y, body, stages, par, values, acc, d, T, Y, COM, TQ, Q, V)
        if r == rows - 1:
            return ST_OK, r + 1, step
        for m in range(k):
            rk4_step((step + m) * dt, y, dt, body, topo, hull, stages, par, values, am, hp, Ar,
                     Br, Cr, work, acc, K, y)
            for j in range(y.shape[0]):
                if not math.isfinite(y[j]):
                    return ST_BAD_STEP, r + 1, step + m + 1
    return ST_OK, r1, r1 * k
