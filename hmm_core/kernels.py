"""Compiled kernels every engine shares: the joint schedule, the wind and the common loads.

These are the compiled twins of ``Schedule.reference`` and
``Loads.evaluate_reference`` (tested to round-off in ``tests/test_fast.py``);
``Schedule.__call__`` and ``Loads.evaluate`` call them, so Pinocchio, MuJoCo
and the in-house solver all see exactly the same joint motion and forces.
They take the packed arrays of :mod:`hmm_core.layout` and import nothing else
of the package. Compiled once per machine (numba's on-disk cache).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .layout import (B_AREA, B_DMP, B_LEN, B_W, C_DAMP, C_GRAVITY, C_HYDRO, C_Q_AIR, C_RHO_G,
                     C_WAVE_AMP, C_WAVE_PERIOD, C_WAVES, C_WIND, C_WIND_DT, C_WIND_MEAN,
                     C_WIND_N)


@njit(cache=True, error_model="numpy")
def schedule_into(t, stages, profile, q, qd, qdd):
    """Fill ``q, q̇, q̈`` (n,) at ``t`` (as ``Schedule.reference``)."""
    q[:] = 0.0
    qd[:] = 0.0
    qdd[:] = 0.0
    for k in range(stages.shape[0]):
        j = int(stages[k, 0])
        t0 = stages[k, 1]
        dur = stages[k, 2]
        d = stages[k, 3]
        tau = (t - t0) / dur
        if tau < 0.0:
            tau = 0.0
        elif tau > 1.0:
            tau = 1.0
        active = t > t0 and t < t0 + dur
        if profile == 0:
            s = tau ** 3 * (10.0 + tau * (-15.0 + 6.0 * tau))
            ds = 30.0 * tau ** 2 * (1.0 - tau) ** 2
            dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
        else:
            w = 2.0 * np.pi
            s = tau - math.sin(w * tau) / w
            ds = 1.0 - math.cos(w * tau)
            dds = w * math.sin(w * tau)
        if not active:
            ds = 0.0
            dds = 0.0
        q[j] += d * s
        qd[j] += d * ds / dur
        qdd[j] += d * dds / dur ** 2


@njit(cache=True, error_model="numpy")
def wind_speed(t, par, values):
    """Total wind speed at ``t`` (m/s), as ``Loads.wind_speed``."""
    if par[C_WIND] == 0.0:
        return 0.0
    mean = par[C_WIND_MEAN]
    nv = int(par[C_WIND_N])
    if nv == 0:
        return mean
    u = t / par[C_WIND_DT]
    i = int(u)
    if i < 0:
        return mean + values[0]
    if i >= nv - 1:
        return mean + values[nv - 1]
    f = u - i
    return mean + ((1.0 - f) * values[i] + f * values[i + 1])


@njit(cache=True, error_model="numpy")
def loads_into(t, origin, angle, com, com_vel, omega, body, topo, hull, par, values,
               force, torque, scratch):
    """The common loads (as ``Loads.evaluate_reference``) into ``force`` (n, 2), ``torque`` (n,).

    ``scratch`` is a work array of at least (2 K_max, 2) for the clipped hulls.
    """
    n = body.shape[0]
    off = topo[n:]
    force[:, :] = 0.0
    torque[:] = 0.0
    if par[C_GRAVITY] != 0.0:
        for i in range(n):
            force[i, 1] -= body[i, B_W]
    v = wind_speed(t, par, values)
    pressure = par[C_Q_AIR] * v * abs(v)
    hydro = par[C_HYDRO] != 0.0
    damp = par[C_DAMP] != 0.0
    rho_g = par[C_RHO_G]
    for i in range(n):
        a0, a1 = off[i], off[i + 1]
        k = a1 - a0
        if k == 0:
            continue
        c = math.cos(angle[i])
        s = math.sin(angle[i])
        ox, oy = origin[i, 0], origin[i, 1]
        # world vertices into scratch[:k], the clipped polygon (if any) after them
        ymax = -np.inf
        ymin = np.inf
        n_in = 0
        for m in range(k):
            px, py = hull[a0 + m, 0], hull[a0 + m, 1]
            wx = ox + c * px - s * py
            wy = oy + s * px + c * py
            scratch[m, 0] = wx
            scratch[m, 1] = wy
            if wy > ymax:
                ymax = wy
            if wy < ymin:
                ymin = wy
            if wy <= 0.0:
                n_in += 1
        if hydro or damp:
            a = 0.0
            cx = 0.0
            if n_in == k:        # wholly submerged: the polygon itself
                a, cx = _area_cx(scratch, np.int64(0), k)  # int64, not Literal[int](0): one copy
            elif n_in > 0:       # Sutherland–Hodgman clip to y <= 0 into scratch[k:]
                r = k
                for m in range(k):
                    mm = m + 1 if m + 1 < k else 0
                    yi, yj = scratch[m, 1], scratch[mm, 1]
                    ini = yi <= 0.0
                    inj = yj <= 0.0
                    if ini:
                        scratch[r, 0] = scratch[m, 0]
                        scratch[r, 1] = yi
                        r += 1
                    if ini != inj:
                        tt = yi / (yi - yj)
                        scratch[r, 0] = scratch[m, 0] + tt * (scratch[mm, 0] - scratch[m, 0])
                        scratch[r, 1] = yi + tt * (yj - yi)
                        r += 1
                a, cx = _area_cx(scratch, k, r)
            if a > 0.0:
                if hydro:
                    fb = rho_g * body[i, B_LEN] * a
                    force[i, 1] += fb
                    torque[i] += (cx - com[i, 0]) * fb
                if damp:
                    f = a / body[i, B_AREA]
                    force[i, 0] -= f * body[i, B_DMP] * com_vel[i, 0]
                    force[i, 1] -= f * body[i, B_DMP + 1] * com_vel[i, 1]
                    torque[i] -= f * body[i, B_DMP + 2] * omega[i]
        if pressure != 0.0 and ymax > 0.0:
            y_lo = ymin if ymin > 0.0 else 0.0
            fx = pressure * body[i, B_LEN] * (ymax - y_lo)
            force[i, 0] += fx
            torque[i] -= (0.5 * (y_lo + ymax) - com[i, 1]) * fx
    if par[C_WAVES] != 0.0:
        torque[0] += par[C_WAVE_AMP] * math.cos(2.0 * np.pi * t / par[C_WAVE_PERIOD])


@njit(cache=True, error_model="numpy")
def _area_cx(p, lo, hi):
    """Signed area and centroid x of the polygon ``p[lo:hi]`` (as ``geometry.area_centroid``)."""
    k = hi - lo
    if k < 3:
        return 0.0, np.nan
    a = 0.0
    sx = 0.0
    for m in range(lo, hi):
        mm = m + 1 if m + 1 < hi else lo
        cr = p[m, 0] * p[mm, 1] - p[mm, 0] * p[m, 1]
        a += cr
        sx += (p[m, 0] + p[mm, 0]) * cr
    a *= 0.5
    if a == 0.0:
        return 0.0, np.nan
    return a, sx / (6.0 * a)


# ------------------------------------------------------- the base hull's hydrodynamics
#: the packed hydrodynamics of a case (``hmm_core.cummins.BaseHydro.packed``):
#: ``[P_x, P_y (body 1's frame), Re F (3), Im F (3), ω, waves on (0/1)]``
HY_SIZE = 10


@njit(cache=True, error_model="numpy")
def hydro_wrench(t, Z, zo, zs, CR, hp, ox, oy, c0, s0, cx, cy):
    """The base hull's radiation memory ``−C_r z`` and BEM wave excitation
    ``Re(F e^{−iωt})`` at its reference point P, as a force on body 1 at its COM ``(cx, cy)``
    and a torque about it: ``(f_x, f_y, τ)`` (world). ``z_j = Z[zo + j·zs]`` (a case's full
    state ``[base, z]`` with ``zo = 6, zs = 1``, or a lane of the batch kernel); body 1's
    frame origin ``(ox, oy)`` and rotation ``(c0, s0)``; ``hp`` (:data:`HY_SIZE`). The one
    compiled form of ``hmm_core.cummins.BaseHydro.wrench``, used by every engine."""
    m = CR.shape[1]
    f0, f1, f2 = 0.0, 0.0, 0.0
    for j in range(m):
        zj = Z[zo + j * zs]
        f0 -= CR[0, j] * zj
        f1 -= CR[1, j] * zj
        f2 -= CR[2, j] * zj
    if hp[9] != 0.0:
        c, s = math.cos(hp[8] * t), math.sin(hp[8] * t)
        # Re((a + i b)(cos ωt − i sin ωt)) = a cos ωt + b sin ωt
        f0 += hp[2] * c + hp[5] * s
        f1 += hp[3] * c + hp[6] * s
        f2 += hp[4] * c + hp[7] * s
    px = ox + c0 * hp[0] - s0 * hp[1]
    py = oy + s0 * hp[0] + c0 * hp[1]
    return f0, f1, f2 + (px - cx) * f1 - (py - cy) * f0


@njit(cache=True, error_model="numpy")
def radiation_rate(Z, zo, zs, AR, BR, hp, c0, s0, xd, yd, w, OUT, oo, os):
    """``ż = A_r z + B_r u`` into ``OUT[oo + i·os]``, ``u = [ẋ_P, ẏ_P, θ̇]`` of P (world) from
    the base velocity ``(ẋ, ẏ, θ̇)`` and rotation ``(c0, s0)``; ``z`` as in
    :func:`hydro_wrench`: ``hmm_core.cummins.BaseHydro.aux_rate``, every engine's."""
    m = AR.shape[0]
    rx = c0 * hp[0] - s0 * hp[1]
    ry = s0 * hp[0] + c0 * hp[1]
    u0, u1 = xd - w * ry, yd + w * rx
    for i in range(m):
        acc = BR[i, 0] * u0 + BR[i, 1] * u1 + BR[i, 2] * w
        for j in range(m):
            acc += AR[i, j] * Z[zo + j * zs]
        OUT[oo + i * os] = acc
