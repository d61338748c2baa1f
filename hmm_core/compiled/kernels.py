"""Small compiled formulas the batch kernel and the adapters share, written once.

* :func:`wind_at` (and :func:`wind_speed` on a packed case): the total wind speed;
* :func:`stacked_mass_terms`, :func:`hull_forces`, :func:`radiation_rate`: the wet hulls'
  added mass, radiation memory, BEM wave excitation and radiation-state rates
  (``hmm_core.hydrodynamics.cummins.BaseHydro``).

The schedule, the common loads, Eq. 23 and the RK4 are the batch kernel's
(:mod:`hmm_core.compiled.batchkernel`), which every engine calls for the schedule and the loads
(``Schedule.__call__``, ``Loads.evaluate`` and the adapters' tables). They import nothing of
the package but :mod:`hmm_core.compiled.layout`. Compiled once per machine (numba's on-disk cache).
"""
from __future__ import annotations

import math

import numpy as np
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


# ------------------------------------------------------- the hulls' hydrodynamics
#: the packed excitation of a case (``hmm_core.hydrodynamics.cummins.BaseHydro.packed``) for
#: ``d = 3N`` dofs (N wet hulls) and K regular components (1: regular waves; an irregular
#: sea's): ``[K, waves on (0/1), then per component ω, Re F (d), Im F (d)]``
def hy_size(d: int, K: int = 1) -> int:
    """The length of a case's packed excitation for ``d`` dofs and ``K`` components."""
    return 2 + K * (1 + 2 * d)


@njit(cache=True, error_model="numpy")
def hull_point(frame, pb):
    """World position of a hull's reference point ``pb = (P_x, P_y)`` (its body's frame),
    the body's ``frame = (ox, oy, c, s)``."""
    ox, oy, c, s = frame
    return ox + c * pb[0] - s * pb[1], oy + s * pb[0] + c * pb[1]


@njit(cache=True, error_model="numpy")
def stacked_mass_terms(AI, G, v):
    """The added mass of N hulls seen by three unknowns: ``(Gᵀ A∞ G`` as its upper triangle
    ``(m00, m01, m02, m11, m12, m22), Gᵀ A∞ v)``. ``AI`` (d, d) is the coupled A∞ of the
    hulls (d = 3N; block (i, j): the force on hull i per unit acceleration of hull j, each
    about its reference point, symmetric), ``G`` (d, 3) maps the unknowns to the hulls'
    accelerations ``a = G u + v``, ``v`` (d,) the rest. The one form of the added mass in
    every engine: the adapters take the base origin's ``(ẍ, ÿ, θ̈)`` (rows ``[[1, 0, −r_y],
    [0, 1, r_x], [0, 0, 1]]`` per hull, ``r = P − O``), the batch kernel Eq. 23's ``(α, a_x,
    a_y)`` (rows ``[[−p_y, 1, 0], [p_x, 0, 1], [1, 0, 0]]``, p the world point)."""
    d = AI.shape[0]
    m00 = m01 = m02 = m11 = m12 = m22 = 0.0
    w0 = w1 = w2 = 0.0
    for a in range(d):
        # row a of A∞ G and of A∞ v
        h0 = h1 = h2 = hv = 0.0
        for b in range(d):
            x = AI[a, b]
            h0 += x * G[b, 0]
            h1 += x * G[b, 1]
            h2 += x * G[b, 2]
            hv += x * v[b]
        g0, g1, g2 = G[a, 0], G[a, 1], G[a, 2]
        m00 += g0 * h0
        m01 += g0 * h1
        m02 += g0 * h2
        m11 += g1 * h1
        m12 += g1 * h2
        m22 += g2 * h2
        w0 += g0 * hv
        w1 += g1 * hv
        w2 += g2 * hv
    return (m00, m01, m02, m11, m12, m22), (w0, w1, w2)


@njit(cache=True, error_model="numpy")
def hull_forces(t, z, CR, hp, out):
    """The hulls' radiation memory ``−C_r z`` plus the BEM wave excitation ``Re(F e^{−iωt})``
    into ``out`` (d,): sway, heave, roll at each hull's reference point (world). ``z = (Z,
    zo, zs)``: ``z_j = Z[zo + j·zs]`` (a case's full state ``[base, z]`` with ``zo = 6, zs =
    1``, or a lane of the batch kernel); ``hp`` (:func:`hy_size`). The one compiled form of
    ``hmm_core.hydrodynamics.cummins.BaseHydro.generalized_force``, used by every engine."""
    Z, zo, zs = z
    d = out.shape[0]
    m = CR.shape[1]
    for i in range(d):
        f = 0.0
        for j in range(m):
            f -= CR[i, j] * Z[zo + j * zs]
        out[i] = f
    if hp[1] != 0.0:
        for k in range(np.int64(hp[0])):
            o = 2 + k * (1 + 2 * d)
            c, s = math.cos(hp[o] * t), math.sin(hp[o] * t)
            # Re((a + i b)(cos ωt − i sin ωt)) = a cos ωt + b sin ωt
            for i in range(d):
                out[i] += hp[o + 1 + i] * c + hp[o + 1 + d + i] * s


@njit(cache=True, error_model="numpy")
def wrench_at_com(f, p, com):
    """A force and moment ``f = (f_x, f_y, m)`` at the point ``p`` as ``(f_x, f_y, τ)`` at a
    body's COM ``com`` (the torque about it)."""
    fx, fy, mz = f
    return fx, fy, mz + (p[0] - com[0]) * fy - (p[1] - com[1]) * fx


def band(A):
    """A square matrix by rows as the compiled form of ``A_r`` (block diagonal, one block per
    fitted kernel entry): ``(m, 1 + W)``, row i ``[first column c_i, A[i, c_i], …, A[i, c_i
    + W − 1]]`` (zeros past the row's last non-zero), W the widest row; ``(0, 1)`` for m = 0."""
    A = np.asarray(A, dtype=float)
    m = A.shape[0]
    if m == 0:
        return np.zeros((0, 1))
    nz = A != 0.0
    lo = np.array([int(np.argmax(r)) if r.any() else i for i, r in enumerate(nz)])
    hi = np.array([m - int(np.argmax(r[::-1])) if r.any() else i + 1 for i, r in enumerate(nz)])
    out = np.zeros((m, 1 + int(np.max(hi - lo))))
    for i in range(m):
        out[i, 0] = lo[i]
        out[i, 1:1 + hi[i] - lo[i]] = A[i, lo[i]:hi[i]]
    return out


@njit(cache=True, error_model="numpy")
def radiation_rate(z, AR, BR, u, out):
    """``ż = A_r z + B_r u`` into ``out = (OUT, oo, os)``: ``OUT[oo + i·os]``; ``AR`` the rows of
    ``A_r`` as :func:`band` packs them, ``u`` (d,) the hulls' velocities ``[ẋ_P, ẏ_P, θ̇]``
    (world, per hull); ``z`` as in :func:`hull_forces`:
    ``hmm_core.hydrodynamics.cummins.BaseHydro.aux_rate``, every engine's."""
    Z, zo, zs = z
    OUT, oo, os = out
    m = AR.shape[0]
    W = AR.shape[1] - 1
    d = u.shape[0]
    for i in range(m):
        acc = 0.0
        for j in range(d):
            acc += BR[i, j] * u[j]
        c0 = np.int64(AR[i, 0])
        for k in range(min(W, m - c0)):
            acc += AR[i, 1 + k] * Z[zo + (c0 + k) * zs]
        OUT[oo + i * os] = acc
