"""Small compiled formulas the batch kernel and the adapters share, written once.

* :func:`wind_at` (and :func:`wind_speed` on a packed case): the total wind speed;
* :func:`hydro_wrench`, :func:`radiation_rate`: the base hull's radiation memory, BEM wave
  excitation and radiation-state rates (``hmm_core.hydrodynamics.cummins.BaseHydro``).

The schedule, the common loads, Eq. 23 and the RK4 are the batch kernel's
(:mod:`hmm_core.compiled.batchkernel`), which every engine calls for the schedule and the loads
(``Schedule.__call__``, ``Loads.evaluate`` and the adapters' tables). They import nothing of
the package but :mod:`hmm_core.compiled.layout`. Compiled once per machine (numba's on-disk cache).
"""
from __future__ import annotations

import math

from numba import njit

from hmm_core.compiled.layout import C_WIND, C_WIND_DT, C_WIND_MEAN, C_WIND_N


@njit(cache=True, error_model="numpy")
def wind_speed(t, par, values):
    """Total wind speed at ``t`` (m/s) of a packed case (``par``, ``values``)."""
    return wind_at(t, par[C_WIND], par[C_WIND_MEAN], par[C_WIND_N], par[C_WIND_DT], values)


@njit(cache=True, error_model="numpy")
def wind_at(t, on, mean, count, dt, values):
    """Total wind speed at ``t`` (m/s): 0 unless ``on``; the mean plus the fluctuation
    sampled every ``dt`` (``count`` samples in ``values``, linear between them, held at the
    ends; none: the mean alone). The one compiled form of ``Loads.wind_speed``."""
    if on == 0.0:
        return 0.0
    nv = int(count)
    if nv == 0:
        return mean
    u = t / dt
    i = int(u)
    if i < 0:
        return mean + values[0]
    if i >= nv - 1:
        return mean + values[nv - 1]
    f = u - i
    return mean + ((1.0 - f) * values[i] + f * values[i + 1])


# ------------------------------------------------------- the base hull's hydrodynamics
#: the packed hydrodynamics of a case (``hmm_core.hydrodynamics.cummins.BaseHydro.packed``):
#: ``[P_x, P_y (body 1's frame), Re F (3), Im F (3), ω, waves on (0/1)]``
HY_SIZE = 10


@njit(cache=True, error_model="numpy")
def added_mass_terms(am, r, v):
    """The base hull's added mass seen from a point O of body 1: ``(Jᵀ A∞ J`` as its upper
    triangle ``(m00, m01, m02, m11, m12, m22), Jᵀ A∞ [v0, v1, 0])`` with ``J = [[1, 0, −r_y],
    [0, 1, r_x], [0, 0, 1]]``, ``r = (r_x, r_y) = P − O`` (world axes), ``v = (v0, v1)``;
    ``am`` is ``BaseHydro.plane`` (``[on, P_x, P_y, A∞ row major]``, A∞ symmetric). ``J``
    maps O's accelerations ``(ẍ_O, ÿ_O, θ̈)`` to P's: ``a_P = J a_O + [v]`` with ``v`` P's
    velocity-dependent acceleration. The one form of the added mass in every engine: the
    adapters take O = body 1's origin (``v = −θ̇² r``), the batch kernel O = the world origin
    with Eq. 23's unknowns ``(α, a_x, a_y)`` (a permutation of J's columns, ``v = a*``)."""
    rx, ry = r
    v0, v1 = v
    a00, a01, a02 = am[3], am[4], am[5]
    a10, a11, a12 = am[6], am[7], am[8]
    a20, a21, a22 = am[9], am[10], am[11]
    # row 2 of Jᵀ A∞ (rows 0 and 1 are A∞'s): −r_y A∞[0] + r_x A∞[1] + A∞[2]
    g20 = -ry * a00 + rx * a10 + a20
    g21 = -ry * a01 + rx * a11 + a21
    g22 = -ry * a02 + rx * a12 + a22
    # (Jᵀ A∞) J: columns 0 and 1 stay, column 2 is −r_y col 0 + r_x col 1 + col 2
    return ((a00, a01, -ry * a00 + rx * a01 + a02, a11, -ry * a10 + rx * a11 + a12,
             -ry * g20 + rx * g21 + g22),
            (a00 * v0 + a01 * v1, a10 * v0 + a11 * v1, g20 * v0 + g21 * v1))


@njit(cache=True, error_model="numpy")
def hydro_wrench(t, z, CR, hp, frame, com):
    """The base hull's radiation memory ``−C_r z`` and BEM wave excitation
    ``Re(F e^{−iωt})`` at its reference point P, as a force on body 1 at its COM ``com =
    (cx, cy)`` and a torque about it: ``(f_x, f_y, τ)`` (world). ``z = (Z, zo, zs)``: ``z_j =
    Z[zo + j·zs]`` (a case's full state ``[base, z]`` with ``zo = 6, zs = 1``, or a lane of
    the batch kernel); body 1's ``frame = (ox, oy, c0, s0)``, origin and rotation; ``hp``
    (:data:`HY_SIZE`). The one compiled form of
    ``hmm_core.hydrodynamics.cummins.BaseHydro.wrench``, used by every engine."""
    Z, zo, zs = z
    ox, oy, c0, s0 = frame
    cx, cy = com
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
def radiation_rate(z, AR, BR, hp, rot, vel, out):
    """``ż = A_r z + B_r u`` into ``out = (OUT, oo, os)``: ``OUT[oo + i·os]``, ``u = [ẋ_P,
    ẏ_P, θ̇]`` of P (world) from the base velocity ``vel = (ẋ, ẏ, θ̇)`` and rotation ``rot =
    (c0, s0)``; ``z`` as in :func:`hydro_wrench`:
    ``hmm_core.hydrodynamics.cummins.BaseHydro.aux_rate``, every engine's."""
    Z, zo, zs = z
    c0, s0 = rot
    xd, yd, w = vel
    OUT, oo, os = out
    m = AR.shape[0]
    rx = c0 * hp[0] - s0 * hp[1]
    ry = s0 * hp[0] + c0 * hp[1]
    u0, u1 = xd - w * ry, yd + w * rx
    for i in range(m):
        acc = BR[i, 0] * u0 + BR[i, 1] * u1 + BR[i, 2] * w
        for j in range(m):
            acc += AR[i, j] * Z[zo + j * zs]
        OUT[oo + i * os] = acc
