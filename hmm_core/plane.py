"""The homogeneous-matrix method in the plane, compiled: one solve of the engine question.

``hmm_core.solver.HMMSolver`` is the reference: general 4×4 matrices, numpy,
one Python operation per matrix product. This module computes the same
quantities with the same method, specialised to the plane and compiled:

* In planar motion every velocity and acceleration matrix has a zero z row
  and z column, so the 4×4 products of Legnani's method reduce exactly to
  3×3 products on the rows and columns ``(x, y, w)``: position
  ``M = [[R, t], [0, 1]]``, velocity ``W = [[ω̃, v₀], [0, 0]]``, acceleration
  ``H = [[α̃ + ω̃², a₀], [0, 0]]``, pseudo-inertia
  ``J = [[J_xx, J_xy, m c_x], [J_xy, J_yy, m c_y], [m c_x, m c_y, m]]`` and
  action ``Φ = [[0, −c_z, f_x], [c_z, 0, f_y], [−f_x, −f_y, 0]]``.
  Nothing is neglected: the dropped entries are identically zero.
* The schedule, the common loads and Eq. 23 run in one compiled call, with
  no temporary arrays per body.

The model and the case come as the packed arrays of :mod:`hmm_core.layout`
(immutable during a run); everything one solve writes lives in a
:class:`PlaneData`, named views of one flat work buffer (one buffer, so that
a compiled call unboxes one argument; :func:`plane_data` cuts it, once per
call). Agreement with the reference: ``tests/test_fast.py``.
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from .kernels import loads_into, schedule_into
from .layout import B_CX, B_CY, B_HX, B_HY, B_J, C_PROFILE
from .linalg import solve3


# ------------------------------------------------------- the plane matrices
# In the plane every velocity and acceleration matrix of the method (and
# every sum and product of them: W, L, L², H_p_k, 2 W_p W_p_k, H*, Ẇ_0_1, H)
# has the form  X = [[A, −B, C], [B, A, D], [0, 0, 0]]  on the rows and
# columns (x, y, w), so it is stored as the four numbers (A, B, C, D):
#   W = (0, ω, v₀x, v₀y),  H = (−ω², α, a₀x, a₀y),  L = (0, 1, o_y, −o_x) about o,
#   X·Y = (A₁A₂ − B₁B₂, A₁B₂ + B₁A₂, A₁C₂ − B₁D₂, B₁C₂ + A₁D₂).
# The pseudo-inertia in frame 0, J = M J_body Mᵀ, enters skew(H J) only
# through S = J_xx + J_yy, the first moments (m c_x, m c_y) and m (J_xy
# cancels), stored as (S, m c_x, m c_y, m); then
#   components (c_z, f_x, f_y) of skew(H J)
#     = (B S + D m c_x − C m c_y,  A m c_x − B m c_y + C m,  B m c_x + A m c_y + D m),
# which are the entries (1,0), (0,3), (1,3) that hmm_core.homogeneous.action_components
# reads from the 4×4 skew(H J) of the reference.

#: What one solve writes (all world frame, SI units), as views of one work buffer:
#:
#: ===========  ==========  ========================================================
#: P            (n, 4)      ``[cos θ, sin θ, o_x, o_y]`` of every ``M_0_k``
#: Wv           (n, 3)      ``[ω, v₀x, v₀y]`` of ``W_0_k``
#: Hs           (n, 4)      ``(A, B, C, D)`` of ``H*_0_k`` (then of ``H_0_k``)
#: Jd           (n, 4)      ``(S, m c_x, m c_y, m)`` of ``J_k(0)``
#: origin …     (n, 2) …    the body states handed to the loads (``BodyStates``)
#: force        (n, 2)      the loads: world force at each COM (N)
#: torque       (n,)        the loads: torque about each COM (N·m)
#: scratch      (K, 2)      world and clipped hull vertices of the loads kernel
#: q, qd, qdd   (n,)        the prescribed joint motion (entry 0 unused)
#: D            (n, 3)      action components per body, then summed over subtrees
#: B, rhs       (3, 3), (3,) the Eq. 23 system; a, r, x: the solver's work arrays
#: ===========  ==========  ========================================================
PlaneData = namedtuple("PlaneData", ["P", "Wv", "Hs", "Jd", "origin", "angle", "com", "com_vel",
                                     "omega", "force", "torque", "scratch", "q", "qd", "qdd",
                                     "D", "B", "rhs", "a", "r", "x"])

_PER_BODY = 4 + 3 + 4 + 4 + 2 + 1 + 2 + 2 + 1 + 2 + 1 + 1 + 1 + 1 + 3
_SYSTEM = 9 + 3 + 9 + 3 + 3


@njit(cache=True, error_model="numpy")
def work_buffer(n, kmax):
    """The flat work buffer of a case of ``n`` bodies whose hulls have at most ``kmax``
    vertices (see :data:`PlaneData`)."""
    return np.zeros(n * _PER_BODY + _SYSTEM + 2 * (2 * max(kmax, 1) + 2))


@njit(cache=True, error_model="numpy")
def plane_data(work, n):
    """The :class:`PlaneData` views of a work buffer (no copies)."""
    o = 0
    P = work[o:o + 4 * n].reshape((n, 4))
    o += 4 * n
    Wv = work[o:o + 3 * n].reshape((n, 3))
    o += 3 * n
    Hs = work[o:o + 4 * n].reshape((n, 4))
    o += 4 * n
    Jd = work[o:o + 4 * n].reshape((n, 4))
    o += 4 * n
    origin = work[o:o + 2 * n].reshape((n, 2))
    o += 2 * n
    angle = work[o:o + n]
    o += n
    com = work[o:o + 2 * n].reshape((n, 2))
    o += 2 * n
    com_vel = work[o:o + 2 * n].reshape((n, 2))
    o += 2 * n
    omega = work[o:o + n]
    o += n
    force = work[o:o + 2 * n].reshape((n, 2))
    o += 2 * n
    torque = work[o:o + n]
    o += n
    q = work[o:o + n]
    o += n
    qd = work[o:o + n]
    o += n
    qdd = work[o:o + n]
    o += n
    D = work[o:o + 3 * n].reshape((n, 3))
    o += 3 * n
    B = work[o:o + 9].reshape((3, 3))
    rhs = work[o + 9:o + 12]
    a = work[o + 12:o + 21].reshape((3, 3))
    r = work[o + 21:o + 24]
    x = work[o + 24:o + 27]
    o += _SYSTEM
    rest = (work.shape[0] - o) // 2
    scratch = work[o:o + 2 * rest].reshape((rest, 2))
    return PlaneData(P, Wv, Hs, Jd, origin, angle, com, com_vel, omega, force, torque, scratch,
                     q, qd, qdd, D, B, rhs, a, r, x)


@njit(cache=True, error_model="numpy")
def kinematics_into(t, state, body, topo, stages, par, work):
    """:func:`kinematics` on a work buffer (for loads evaluated outside, in Python)."""
    kinematics(t, state, body, topo, stages, par, plane_data(work, body.shape[0]))


@njit(cache=True, error_model="numpy")
def dynamics_into(state, body, topo, work, out, am):
    """:func:`dynamics` on a work buffer (kinematics and loads filled in; ``am`` the added
    mass, see :func:`dynamics`)."""
    dynamics(state, body, topo, plane_data(work, body.shape[0]), out, am)


@njit(cache=True, error_model="numpy")
def kinematics(t, state, body, topo, stages, par, d):
    """Schedule, position/velocity matrices, ``H*`` and the body states into ``d``."""
    P, Wv, Hs = d.P, d.Wv, d.Hs
    origin, angle, com, com_vel, omega = d.origin, d.angle, d.com, d.com_vel, d.omega
    q, qd, qdd = d.q, d.qd, d.qdd
    n = body.shape[0]
    schedule_into(t, stages, int(par[C_PROFILE]), q, qd, qdd)
    x, y, th, xd, yd, w = state[0], state[1], state[2], state[3], state[4], state[5]
    # base: M_0_1 = Trans(x, y) Rot_z(θ); W_0_1 = Ṁ M⁻¹ = (0, ω, ẋ + ω y, ẏ − ω x);
    # H*_0_1 = W_0_1² (Ẇ_0_1 is the unknown of Eq. 23)
    P[0, 0], P[0, 1], P[0, 2], P[0, 3] = math.cos(th), math.sin(th), x, y
    vx, vy = xd + w * y, yd - w * x
    Wv[0, 0], Wv[0, 1], Wv[0, 2] = w, vx, vy
    Hs[0, 0], Hs[0, 1], Hs[0, 2], Hs[0, 3] = -w * w, 0.0, -w * vy, w * vx
    angle[0] = th
    for k in range(1, n):
        p = topo[k]
        cp, sp, opx, opy = P[p, 0], P[p, 1], P[p, 2], P[p, 3]
        # M_0_k = M_0_p · Trans(hinge) · Rot_z(q_k)  (Eq. 2)
        cq, sq = math.cos(q[k]), math.sin(q[k])
        hx, hy = body[k, B_HX], body[k, B_HY]
        ox = opx + cp * hx - sp * hy
        oy = opy + sp * hx + cp * hy
        P[k, 0] = cp * cq - sp * sq
        P[k, 1] = sp * cq + cp * sq
        P[k, 2], P[k, 3] = ox, oy
        # L = (0, 1, o_y, −o_x): unit rotation about the hinge in frame 0 (Eq. 7)
        v, a = qd[k], qdd[k]
        wp, vpx, vpy = Wv[p, 0], Wv[p, 1], Wv[p, 2]
        # W_0_k = W_0_p + q̇ L
        Wv[k, 0] = wp + v
        Wv[k, 1] = vpx + v * oy
        Wv[k, 2] = vpy - v * ox
        # H*_0_k = H*_0_p + (q̈ L + q̇² L²) + 2 W_0_p (q̇ L);  L² = (−1, 0, o_x, o_y),
        # W_0_p (q̇ L) = (−ω_p q̇, 0, ω_p q̇ o_x, ω_p q̇ o_y)
        cor = 2.0 * wp * v
        Hs[k, 0] = Hs[p, 0] - v * v - cor
        Hs[k, 1] = Hs[p, 1] + a
        Hs[k, 2] = Hs[p, 2] + a * oy + v * v * ox + cor * ox
        Hs[k, 3] = Hs[p, 3] - a * ox + v * v * oy + cor * oy
        angle[k] = angle[p] + q[k]
    # body states for the loads: COM = M_0_k [c; 1], its velocity W_0_k [COM; 1]
    for k in range(n):
        c, s, ox, oy = P[k, 0], P[k, 1], P[k, 2], P[k, 3]
        cxb, cyb = body[k, B_CX], body[k, B_CY]
        origin[k, 0], origin[k, 1] = ox, oy
        gx = c * cxb - s * cyb + ox
        gy = s * cxb + c * cyb + oy
        com[k, 0], com[k, 1] = gx, gy
        wk = Wv[k, 0]
        com_vel[k, 0] = -wk * gy + Wv[k, 1]
        com_vel[k, 1] = wk * gx + Wv[k, 2]
        omega[k] = wk


@njit(cache=True, error_model="numpy")
def dynamics(state, body, topo, d, out, am):
    """Eq. 23 and the joint torques from ``d`` (kinematics and loads filled in) into ``out``:
    ``out[:3] = [ẍ, ÿ, θ̈]`` of the base frame origin, ``out[3:] = τ_2 … τ_n`` (N·m).

    ``am`` (12,): the base hull's added mass, ``[on, P_x, P_y, A∞ (row major)]`` with P in
    body 1's frame (``hmm_core.cummins.BaseHydro.plane``); ``am[0] = 0``: none."""
    P, Hs, Jd, D = d.P, d.Hs, d.Jd, d.D
    origin, com, force, torque = d.origin, d.com, d.force, d.torque
    B, rhs, sa, sr, sx = d.B, d.rhs, d.a, d.r, d.x
    n = body.shape[0]
    x, y = state[0], state[1]
    St = 0.0
    Mxt = 0.0
    Myt = 0.0
    mt = 0.0
    l0 = 0.0
    l1 = 0.0
    l2 = 0.0
    for k in range(n):
        # J_k(0) = M J_k Mᵀ (Eq. 14): trace, first moments and mass
        c, s, ox, oy = P[k, 0], P[k, 1], P[k, 2], P[k, 3]
        jb = B_J
        m = body[k, jb + 8]
        mcx_b, mcy_b = body[k, jb + 2], body[k, jb + 5]
        gx = c * mcx_b - s * mcy_b
        gy = s * mcx_b + c * mcy_b
        S = body[k, jb] + body[k, jb + 4] + 2.0 * (gx * ox + gy * oy) + m * (ox * ox + oy * oy)
        Mx = gx + m * ox
        My = gy + m * oy
        Jd[k, 0], Jd[k, 1], Jd[k, 2], Jd[k, 3] = S, Mx, My, m
        St += S
        Mxt += Mx
        Myt += My
        mt += m
        A, Bh, C, Dh = Hs[k, 0], Hs[k, 1], Hs[k, 2], Hs[k, 3]
        # action Φ_k: the loads as a wrench about the world origin (Eq. 9)
        tau0 = torque[k] + com[k, 0] * force[k, 1] - com[k, 1] * force[k, 0]
        # Eq. 23, left side: components of skew(H*_k J_k) − Φ_k
        l0 += Bh * S + Dh * Mx - C * My - tau0
        l1 += A * Mx - Bh * My + C * m - force[k, 0]
        l2 += Bh * Mx + A * My + Dh * m - force[k, 1]
    # right side: components of skew(−Ẇ_0_1 J_tot), Ẇ_0_1 = (0, α, a_x, a_y), linear in u
    B[0, 0], B[0, 1], B[0, 2] = -St, Myt, -Mxt
    B[1, 0], B[1, 1], B[1, 2] = Myt, -mt, 0.0
    B[2, 0], B[2, 1], B[2, 2] = -Mxt, 0.0, -mt
    rhs[0], rhs[1], rhs[2] = l0, l1, l2
    if am[0] != 0.0:
        _added_mass(P, Hs, am, B, rhs)
    solve3(B, rhs, sa, sr, sx)
    al, ax, ay = sx[0], sx[1], sx[2]
    # H_0_1 = H*_0_1 + Ẇ_0_1; base origin acceleration P̈ = H_0_1 [x, y, 1] (Eq. 6)
    A0, B0, C0, D0 = Hs[0, 0], Hs[0, 1] + al, Hs[0, 2] + ax, Hs[0, 3] + ay
    out[0] = A0 * x - B0 * y + C0
    out[1] = B0 * x + A0 * y + D0
    out[2] = al
    # joint torques: z-moment about hinge i of Σ_subtree [skew(H_k J_k) − Φ_k]
    for k in range(n):
        A, Bh, C, Dh = Hs[k, 0], Hs[k, 1] + al, Hs[k, 2] + ax, Hs[k, 3] + ay
        Hs[k, 1], Hs[k, 2], Hs[k, 3] = Bh, C, Dh
        S, Mx, My, m = Jd[k, 0], Jd[k, 1], Jd[k, 2], Jd[k, 3]
        tau0 = torque[k] + com[k, 0] * force[k, 1] - com[k, 1] * force[k, 0]
        D[k, 0] = Bh * S + Dh * Mx - C * My - tau0
        D[k, 1] = A * Mx - Bh * My + C * m - force[k, 0]
        D[k, 2] = Bh * Mx + A * My + Dh * m - force[k, 1]
    for k in range(n - 1, 0, -1):
        p = topo[k]
        D[p, 0] += D[k, 0]
        D[p, 1] += D[k, 1]
        D[p, 2] += D[k, 2]
    for i in range(1, n):
        out[2 + i] = D[i, 0] - (origin[i, 0] * D[i, 2] - origin[i, 1] * D[i, 1])


#: ``am`` of a solve without added mass
NO_ADDED_MASS = np.zeros(12)


@njit(cache=True, error_model="numpy")
def _added_mass(P, Hs, am, B, rhs):
    """The added mass ``−A∞ a_P`` in Eq. 23 (``hmm_core.cummins.BaseHydro.plane_terms``):
    with ``a_P = a* + G u``, ``B −= Gᵀ A∞ G`` and ``rhs += Gᵀ A∞ a*``."""
    c0, s0, ox, oy = P[0, 0], P[0, 1], P[0, 2], P[0, 3]
    px = ox + c0 * am[1] - s0 * am[2]
    py = oy + s0 * am[1] + c0 * am[2]
    A, Bh, C, D = Hs[0, 0], Hs[0, 1], Hs[0, 2], Hs[0, 3]     # H*_0_1
    a0 = A * px - Bh * py + C
    a1 = Bh * px + A * py + D
    # G = [[−py, 1, 0], [px, 0, 1], [1, 0, 0]]; GA = Gᵀ A∞ (3×3)
    GA = np.empty((3, 3))
    for j in range(3):
        r0, r1, r2 = am[3 + j], am[6 + j], am[9 + j]           # column j of A∞
        GA[0, j] = -py * r0 + px * r1 + r2
        GA[1, j] = r0
        GA[2, j] = r1
    for i in range(3):
        g0, g1, g2 = GA[i, 0], GA[i, 1], GA[i, 2]
        B[i, 0] -= -py * g0 + px * g1 + g2
        B[i, 1] -= g0
        B[i, 2] -= g1
        rhs[i] += g0 * a0 + g1 * a1


# ------------------------------------------------------- the base hull's hydrodynamics
#: the packed hydrodynamics of :func:`hydro_into` (``hmm_core.cummins.BaseHydro.packed``):
#: ``[P_x, P_y (body 1's frame), Re F (3), Im F (3), ω, waves on (0/1)]``
HY_SIZE = 10


@njit(cache=True, error_model="numpy")
def hydro_into(t, state, hp, Cr, d):
    """The radiation memory ``−C_r z`` and the BEM wave excitation ``Re(F e^{−iωt})`` at the
    reference point P of body 1, added to body 1's load in ``d`` (force at the COM, torque
    about it). ``state`` is the full state ``[base (6), z (m)]``: exactly
    ``hmm_core.cummins.BaseHydro.wrench`` (:func:`hydro_wrench_into` on the base state)."""
    hydro_wrench_into(t, state[6:], hp, Cr, state[0], state[1], state[2], d.com[0, 0],
                      d.com[0, 1], d.force, d.torque)


@njit(cache=True, error_model="numpy")
def hydro_wrench_into(t, z, hp, Cr, ox, oy, angle, cx, cy, force, torque):
    """The base hull's radiation memory ``−C_r z`` and BEM wave excitation at P, added to
    body 1's force at its COM ``(cx, cy)`` and torque about it, given body 1's frame origin
    ``(ox, oy)`` and angle (world): the one compiled form of
    ``hmm_core.cummins.BaseHydro.wrench``, used by every engine."""
    m = Cr.shape[1]
    f0, f1, f2 = 0.0, 0.0, 0.0
    for j in range(m):
        zj = z[j]
        f0 -= Cr[0, j] * zj
        f1 -= Cr[1, j] * zj
        f2 -= Cr[2, j] * zj
    if hp[9] != 0.0:
        c, s = math.cos(hp[8] * t), math.sin(hp[8] * t)
        # Re((a + i b)(cos ωt − i sin ωt)) = a cos ωt + b sin ωt
        f0 += hp[2] * c + hp[5] * s
        f1 += hp[3] * c + hp[6] * s
        f2 += hp[4] * c + hp[7] * s
    c0, s0 = math.cos(angle), math.sin(angle)
    px = ox + c0 * hp[0] - s0 * hp[1]
    py = oy + s0 * hp[0] + c0 * hp[1]
    force[0, 0] += f0
    force[0, 1] += f1
    torque[0] += f2 + (px - cx) * f1 - (py - cy) * f0


@njit(cache=True, error_model="numpy")
def aux_rate_into(state, hp, Ar, Br, out):
    """``ż = A_r z + B_r u`` into ``out`` (m,), ``u = [ẋ_P, ẏ_P, θ̇]`` of P (world), from the
    full state ``[base (6), z (m)]``: ``hmm_core.cummins.BaseHydro.aux_rate``."""
    m = Ar.shape[0]
    c0, s0 = math.cos(state[2]), math.sin(state[2])
    rx = c0 * hp[0] - s0 * hp[1]
    ry = s0 * hp[0] + c0 * hp[1]
    w = state[5]
    u0, u1 = state[3] - w * ry, state[4] + w * rx
    for i in range(m):
        acc = Br[i, 0] * u0 + Br[i, 1] * u1 + Br[i, 2] * w
        for j in range(m):
            acc += Ar[i, j] * state[6 + j]
        out[i] = acc


@njit(cache=True, error_model="numpy")
def solve(t, state, body, topo, hull, stages, par, values, am, hp, Cr, d, out):
    """One solve on the data ``d``: kinematics, the common loads, the base hull's radiation
    memory and BEM excitation (:func:`hydro_into`), Eq. 23 with its added mass ``am``, and
    the joint torques into ``out`` (``[ẍ, ÿ, θ̈, τ_2 … τ_n]``, exactly the quantities of
    ``HMMSolver.accelerations``). ``state`` is the full state ``[base (6), radiation states
    (m)]``; without the hydrodynamics m = 0 and ``am``, ``hp`` are zeros (their terms are
    exact zeros)."""
    kinematics(t, state, body, topo, stages, par, d)
    loads_into(t, d.origin, d.angle, d.com, d.com_vel, d.omega, body, topo, hull, par, values,
               d.force, d.torque, d.scratch)
    hydro_into(t, state, hp, Cr, d)
    dynamics(state, body, topo, d, out, am)
