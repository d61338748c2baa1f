r"""Engine ``hmm``'s one compiled form: the schedule, the loads, the base hull's
hydrodynamics, Eq. 23, the joint torques and the RK4, for many cases at once.

This module advances a *chunk* of up to :data:`LANES` cases of one model at once, in a
layout the compiler vectorises: every per-body and per-case quantity is a row of
``LANES`` numbers, one per case (structure of arrays, cases innermost), and the whole RK4
step, the schedule, the loads and the Eq. 23 solve are loops over bodies whose inner loop
runs over the cases. Chunks are spread over the cores (one thread per worker, each taking
every ``workers``-th chunk, in a call that releases the GIL). One case is a batch of one:
engine ``hmm``'s call, step and run, and the schedule and loads of every other engine, are
these functions on lane 0 (:class:`OneCase`, :func:`solve_case`, :func:`step_case`,
:func:`schedule_case`, :func:`loads_case`). docs/solver.md ("The batch kernel") has the
picture.

The arithmetic per case is that of the plain reference (``HMMSolver``,
``Schedule.reference``, ``Loads.evaluate_reference``, ``integrate.rk4_step``) term by
term, with these exact changes that make it branch-free or cheaper:

* **Waterline clipping without branches.** The submerged area and its first
  moment are sums over the hull's *edges*, each edge clipped on its own to
  ``y <= 0`` (:func:`_edge_sums`; the proof is in its docstring). No case
  branches on how many of its vertices are under water.
* **Eq. 23 in closed form.** Its 3×3 matrix is minus the system's mass matrix
  about the world origin (symmetric negative definite); eliminating the two
  translations first (pivot ``m``, exact) leaves the inertia about the
  system's COM as the last pivot (:func:`_solve`). No pivoting, no branches.
* **What depends on time only is computed once per time.** The schedule
  (``q, q̇, q̈`` and ``cos q, sin q``), the wind speed and the wave torque
  depend on ``t`` alone; RK4 asks for three times per step (``t``, ``t + h/2``
  twice, ``t + h``), and ``t + h`` is the next step's ``t`` whenever the two
  floating-point numbers agree (checked, so no time is ever shifted).
* **The body rotation from the kinematics.** The loads rotate a hull by the
  body's ``(cos, sin)`` of ``M_0_k`` (products of the joints' rotations)
  instead of taking ``cos, sin`` of the summed angle again; the joint torques
  (not needed inside the RK4 stages) are computed at the output rows only, and
  the output row's solve is the first RK4 stage of the next step.
* **sin and cos in loops of their own.** numba's LLVM has no vector math
  library (no SVML), so ``math.sin``/``math.cos`` are scalar calls that stop
  a loop from vectorising: they run in loops of their own (:func:`_sincos`,
  loop fission), and a joint's ``cos q, sin q`` only where its ``q`` moved.

These change round-off only (``tests/test_fast.py`` against the reference); a case
gives the same rows in any chunk, alone or among others, to a few 1e-14 of each signal's
range (``tests/test_batchkernel.py``, which also checks with ``inspect_asm`` that every lane
kernel holds packed ``ymm`` arithmetic).

**Why unsigned offsets.** Every lane loop indexes flat arrays with
``uint64`` offsets ``block + field · LANES + c``: with signed indices numba
adds a negative-index wrap-around per access, which LLVM cannot vectorise;
with the lane stride a compile-time constant, LLVM groups the fields of one
block into one address range and needs only a few run-time overlap checks per
loop (with a run-time stride it gives up: "too many memory checks").

**Why ``forceinline``.** The pieces of one solve (:func:`_deriv` and what it calls, the
schedule and wind of :func:`_times`) carry LLVM's ``alwaysinline``. Left to LLVM's cost
model the bigger ones stay calls, and a numba call passes every array of its namedtuples
as separate scalars (about a hundred ``push`` per call, a fifth of a one-case solve in a
``perf`` profile); inlined into :func:`solve_case`, the one case's lane count and offsets
are constants too, and the solve takes about half the time (1.3 → 0.7 µs on the paper
model). The RK4 stages and the batch loop call :func:`_deriv_stage` instead, one
non-inlined copy per kernel, so a step does not hold four copies of the solve (the
compile time grows by about a third, not more).
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import get_num_threads, njit

from hmm_core.compiled.layout import (B_AREA, B_CX, B_CY, B_DMP, B_HX, B_HY, B_J, B_LEN, B_W, C_DAMP, C_GRAVITY,
                     C_HYDRO, C_PROFILE, C_Q_AIR, C_RHO_G, C_WAVE_AMP, C_WAVE_PERIOD,
                     C_WAVE_SHARED, C_WAVES, C_WIND_SHIELD,
                     C_WIND, C_WIND_DT, C_WIND_MEAN, C_WIND_N, ST_BAD_ROW, ST_BAD_STEP, ST_OK)
from hmm_core.compiled.kernels import (hull_forces, hull_point, radiation_rate,
                                      stacked_mass_terms, wind_at, wrench_at_com)
from hmm_core.compiled.linalg import cholesky_solve3

U = np.uint64

# ---------------------------------------------------------------- the named inputs
# Every compiled entry point takes these few named structures (numba types a namedtuple of
# arrays as one argument; the fields are read by name); each is declared once, here.
#: the model (``Model.packed``): ``body (n, B_SIZE)``, ``topo (2n + 1,)`` int (parents, hull
#: offsets), ``hull (K, 2)`` vertices in body frames
ModelArrays = namedtuple("ModelArrays", ["body", "topo", "hull"])
#: the cases' time series: ``MJ (n,)`` int, stage slots used per joint; ``VAL (B, L)`` each
#: case's fluctuating-wind samples
CaseArrays = namedtuple("CaseArrays", ["MJ", "VAL"])
#: the wet hulls' hydrodynamics (``hmm_core.compiled.batch.pack_hydro``): ``AI (d, d)`` their
#: coupled A∞ ((0, 0): no added mass), ``HT (N, 3)`` the hulls ``[body, P_x, P_y]`` (d = 3N;
#: N = 0 without), ``AR (m, 1 + W)`` (``kernels.band``), ``BR (m, d)``, ``CR (d, m)`` the
#: radiation state space (m = 0: none), ``HP (B, 2 + 2d)`` each case's ``BaseHydro.packed``
HydroArrays = namedtuple("HydroArrays", ["AI", "HT", "AR", "BR", "CR", "HP"])
#: one worker's lane arrays (below: LN, BW, TS, VT, SP, ZS) and the chunk's case indices
Lanes = namedtuple("Lanes", ["LN", "BW", "TS", "VT", "SP", "ZS", "cases"])
#: the running state of every case of a batch: ``Y, Y0 (B, 6 + m)`` full states (now, at
#: the start), ``rows (B,)`` output rows wanted, ``status, nxt, stop_step (B,)`` int (run
#: status, next row, the step a case stopped at), ``ACC (B, 3 + n − 1)`` a stopped row's
#: accelerations and torques
RunState = namedtuple("RunState", ["Y", "Y0", "rows", "status", "nxt", "stop_step", "ACC"])
#: the output rows of every case: ``T (B, R)``, ``YY (B, R, 6)`` base states, ``COM (B, R,
#: 2)`` base COM, ``TQ (B, R, n − 1)`` joint torques, ``Q (B, R, n)`` joint angles, ``V (B,
#: R)`` wind speed
Rows = namedtuple("Rows", ["T", "YY", "COM", "TQ", "Q", "V"])
#: the time stepping of one call of :func:`run_rows_soa`: ``k`` RK4 steps of ``dt`` per
#: output row, runaway ``limits`` (3,), the output rows ``r0 … r1 − 1`` to compute
Steps = namedtuple("Steps", ["k", "dt", "limits", "r0", "r1"])
#: how a batch is cut: worker ``w`` of ``workers`` runs the chunks ``w, w + workers, …``,
#: chunk ``j`` the cases ``order[bounds[j]:bounds[j + 1]]`` (at most :data:`LANES`);
#: ``kmax`` the most vertices of a hull (it sizes the lane arrays)
Chunks = namedtuple("Chunks", ["w", "workers", "order", "bounds", "kmax"])
#: each case's inputs: ``PAR (B, C_SIZE)`` switches and constants, ``STG (B, n, M, 3)`` each
#: joint's stages ``(start, duration, delta)`` in schedule order, padded with ``(0, 1, 0)``
CaseTables = namedtuple("CaseTables", ["PAR", "STG"])
#: one RK4 step from ``t`` of ``h``: the schedule slots of ``t + h/2`` and ``t + h``
StepAt = namedtuple("StepAt", ["t", "h", "sB", "sC"])
#: some lane has: the cycloidal profile, waves, hydrodynamic loads (run-time booleans)
Switches = namedtuple("Switches", ["cyc", "waves", "hyd"])
#: body states in world axes (``hmm_core.loads.common.BodyStates``): ``origin (n, 2)``, ``angle
#: (n,)``, ``com (n, 2)``, ``com_vel (n, 2)``, ``omega (n,)``
BodyArrays = namedtuple("BodyArrays", ["origin", "angle", "com", "com_vel", "omega"])
#: where one solve reads and writes in the lane block: the base state's fields, the
#: radiation states', the slope's, the radiation slope's, and the time slot
Fields = namedtuple("Fields", ["y", "z", "k", "kz", "slot"])

#: cases per chunk (the lane count of every row; a compile-time constant of the kernels)
LANES = 32
_L = U(LANES)
_Z = U(0)
_1 = U(1)
_2 = U(2)
_3 = U(3)
_5 = U(5)
_6 = U(6)


def _f(i):
    """Offset of field ``i`` in a block (each field is one row of LANES numbers)."""
    return U(i * LANES)


class _Block:
    """One declaration of a block's layout: each :meth:`field` call takes the next ``size``
    rows (of LANES numbers) and returns their offset; :attr:`rows` is the block's size. The
    offsets follow from the order of the calls, so none is kept by hand."""

    def __init__(self):
        self.rows = 0

    def field(self, size: int = 1):
        o = _f(self.rows)
        self.rows += size
        return o


# ---------------------------------------------------------------- lane block LN
# per case: state, stage state, RK4 slopes, sums, switches, scenario constants
_ln = _Block()
_Y = _ln.field(6)            # base state [x, y, θ, ẋ, ẏ, θ̇]
_YI = _ln.field(6)           # initial state (runaway checks; a stopped case restarts from it)
_YS = _ln.field(6)           # RK4 stage state
_KK = _ln.field(24)          # k1 … k4 (6 each)
_ACC = _ln.field(3)          # base acceleration [ẍ, ÿ, θ̈]
_ARG = _ln.field()           # sin/cos work fields (cycloid, waves): argument, cosine
_COS = _ln.field()
_SS = _ln.field()            # Σ trace, Σ m c_x, Σ m c_y of J_k(0)
_SX = _ln.field()
_SY = _ln.field()
_L0 = _ln.field()            # left side of Eq. 23
_L1 = _ln.field()
_L2 = _ln.field()
_AL = _ln.field()            # Ẇ_0_1 = (0, α, a_x, a_y)
_AX = _ln.field()
_AY = _ln.field()
_AREA = _ln.field()          # one hull: 2·area, 6·moment, y range
_MOM = _ln.field()
_YMAX = _ln.field()
_YMIN = _ln.field()
_GRAV = _ln.field()          # switches (1.0 on): gravity, hydrostatics, damping, waves, wind
_HYD = _ln.field()
_DMP = _ln.field()
_WAV = _ln.field()
_WND = _ln.field()
_RHOG = _ln.field()          # constants: ρ g, q_air, wave amplitude and period, wind mean,
_QAIR = _ln.field()          # sample step and count, profile code
_WAMP = _ln.field()
_WPER = _ln.field()
_WMEAN = _ln.field()
_WDT = _ln.field()
_WN = _ln.field()
_PROF = _ln.field()
_WSH = _ln.field()            # 1.0: Eq. 25's torque shared by the bodies by weight
_WSHD = _ln.field()           # 1.0: the wind on the silhouette (wind.shielding)
_XMAX = _ln.field()           # one hull: x range (its centre orders the hulls along the wind)
_XMIN = _ln.field()
_TAU = _ln.field()           # one stage: τ and the profile s, s', s''
_SP = _ln.field()
_DSP = _ln.field()
_DDSP = _ln.field()
_BAD = _ln.field()           # 1.0: the state is non-finite
_SIN = _ln.field()           # sine of the sin/cos work fields
_NLN = _ln.rows

# ---------------------------------------------------------------- body blocks BW
# per body k at k · _FB · LANES: the plane matrices and the body's loads
_bw = _Block()
_PC, _PS, _OX, _OY = (_bw.field() for _ in range(4))    # M_0_k: cos, sin, origin
_WW, _WX, _WY = (_bw.field() for _ in range(3))         # W_0_k = (0, ω, v_x, v_y)
_HA, _HB, _HC, _HD = (_bw.field() for _ in range(4))    # H*_0_k (A, B, C, D)
_GX, _GY, _VX, _VY = (_bw.field() for _ in range(4))    # COM and its velocity
_FX, _FY, _TQ = (_bw.field() for _ in range(3))         # loads: force at the COM, torque
_JS, _JX, _JY = (_bw.field() for _ in range(3))         # J_k(0): trace, m c_x, m c_y
_D0, _D1, _D2 = (_bw.field() for _ in range(3))         # skew(H J) − Φ, summed over subtrees
_TOUT = _bw.field()                                     # joint torque (output rows)
_QL, _CQL, _SQL = (_bw.field() for _ in range(3))       # the q whose cos, sin were last taken
_WLO, _WHI, _WXC = (_bw.field() for _ in range(3))      # hull above y = 0: y range, x centre
_FB = _bw.rows

# ---------------------------------------------------------------- time slots TS
# three slots (times t, t + h/2, t + h), each: per body [q, q̇, q̈, cos q, sin q], then per
# case [wind speed, wind pressure q_air v |v|, wave torque]
_ts = _Block()
_TQ0, _TQD, _TQDD, _TCQ, _TSQ = (_ts.field() for _ in range(5))
_tc = _Block()
_TV, _TP, _TW = (_tc.field() for _ in range(3))
_TS_BODY, _TS_CASE = _ts.rows, _tc.rows    # rows per body and per case of a slot
_NTB, _NTC = U(_TS_BODY), U(_TS_CASE)

# ---------------------------------------------------------------- radiation block ZS
# the base hull's m radiation states per case (the BEM option; m = 0 without): fields
# z (m), the initial z (m), the stage z (m), then the slopes k1 … k4 (m each)
_LI = np.int64(LANES)         # the lane stride as the int64 the shared scalar kernels take


@njit(cache=True, error_model="numpy")
def _zf(i, m):
    """Offset of the ``i``-th group of ``m`` fields of the radiation block (0: z, 1: initial
    z, 2: stage z, 3 … 6: k1 … k4)."""
    return U(i) * U(m) * _L


@njit(cache=True, error_model="numpy")
def _slot_size(n):
    return (_NTB * n + _NTC) * _L


# ---------------------------------------------------------------------- sin and cos
@njit(cache=True, error_model="numpy", forceinline=True)
def _sincos(X, xo, C, co, S, so, nact):
    """``C[co + c] = cos X[xo + c]``, ``S[so + c] = sin X[xo + c]`` for the lanes ``c``.

    libm's ``cos`` and ``sin`` in a loop of their own (loop fission):
    numba's LLVM has no vector math library here (no SVML), so a call stops a loop from
    vectorising; the arithmetic around them stays in loops that do. (A vectorised
    polynomial, fdlibm's kernels, measured within 3 % of this at 32 and 256 cases per
    worker, with the joint cache below, and slower with one case, so libm stays.) ``X``,
    ``C``, ``S`` may be one array passed three times (the offsets must not overlap).
    """
    for c in range(nact):
        x = X[xo + c]
        C[co + c] = math.cos(x)
        S[so + c] = math.sin(x)


# ---------------------------------------------------------------------- time
@njit(cache=True, error_model="numpy", forceinline=True)
def _times(t, s0, nact, cyc, waves, cs, ln):
    """The schedule, wind and wave torque at ``t`` into the slot at ``s0``; ``cyc``,
    ``waves``: some case of the chunk has the cycloidal profile, waves."""
    _schedule_at(t, s0, nact, cyc, cs, ln)
    _wind_waves_at(t, s0, nact, waves, cs, ln)


@njit(cache=True, error_model="numpy", forceinline=True)
def _schedule_at(t, s0, nact, cyc, cs, ln):
    """The joint schedule at ``t`` (``q, q̇, q̈, cos q, sin q`` of every joint) into the slot
    at ``s0``: the one compiled form of ``Schedule.reference`` (docs/model.md §4)."""
    mj, LN, SP, TS, BW = cs.MJ, ln.LN, ln.SP, ln.TS, ln.BW
    n = U(mj.shape[0])
    M = _stage_count(mj.shape[0], SP)
    for k in range(_Z, n):
        qb = s0 + k * _NTB * _L
        for c in range(nact):
            TS[qb + _TQ0 + c] = 0.0
            TS[qb + _TQD + c] = 0.0
            TS[qb + _TQDD + c] = 0.0
        mk = U(mj[k])
        for j in range(_Z, mk):
            sb = (k * U(M) + j) * _3 * _L
            for c in range(nact):                      # τ and the quintic profile
                t0 = SP[sb + c]
                dur = SP[sb + _L + c]
                tau = (t - t0) / dur
                if tau < 0.0:
                    tau = 0.0
                elif tau > 1.0:
                    tau = 1.0
                LN[_TAU + c] = tau
                LN[_SP + c] = tau ** 3 * (10.0 + tau * (-15.0 + 6.0 * tau))
                LN[_DSP + c] = 30.0 * tau ** 2 * (1.0 - tau) ** 2
                LN[_DDSP + c] = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
                LN[_ARG + c] = (2.0 * np.pi) * tau
            if cyc:                                    # the cycloidal cases
                w = 2.0 * np.pi
                _sincos(LN, _ARG, LN, _COS, LN, _SIN, nact)
                for c in range(nact):
                    cyc_c = LN[_PROF + c] != 0.0
                    tau = LN[_TAU + c]
                    sw = LN[_SIN + c]
                    LN[_SP + c] = tau - sw / w if cyc_c else LN[_SP + c]
                    LN[_DSP + c] = 1.0 - LN[_COS + c] if cyc_c else LN[_DSP + c]
                    LN[_DDSP + c] = w * sw if cyc_c else LN[_DDSP + c]
            for c in range(nact):
                t0 = SP[sb + c]
                dur = SP[sb + _L + c]
                d = SP[sb + _2 * _L + c]
                ds = LN[_DSP + c]
                dds = LN[_DDSP + c]
                if not ((t > t0) & (t < t0 + dur)):
                    ds = 0.0
                    dds = 0.0
                TS[qb + _TQ0 + c] += d * LN[_SP + c]
                TS[qb + _TQD + c] += d * ds / dur
                TS[qb + _TQDD + c] += d * dds / dur ** 2
        if mk == _Z:                                   # q = 0: cos q = 1, sin q = 0 exactly
            for c in range(nact):
                TS[qb + _TCQ + c] = 1.0
                TS[qb + _TSQ + c] = 0.0
        else:                                          # cos q, sin q only where q moved
            bk = k * U(_FB) * _L
            for c in range(nact):
                q = TS[qb + _TQ0 + c]
                if q != BW[bk + _QL + c]:
                    BW[bk + _QL + c] = q
                    BW[bk + _CQL + c] = math.cos(q)
                    BW[bk + _SQL + c] = math.sin(q)
                TS[qb + _TCQ + c] = BW[bk + _CQL + c]
                TS[qb + _TSQ + c] = BW[bk + _SQL + c]


@njit(cache=True, error_model="numpy", forceinline=True)
def _wind_waves_at(t, s0, nact, waves, cs, ln):
    """The wind speed, its pressure ``q_air v |v|`` and the Eq. 25 wave torque at ``t``
    into the slot at ``s0`` (``waves``: some case of the chunk has waves)."""
    LN, TS, VAL, cases = ln.LN, ln.TS, cs.VAL, ln.cases
    n = U(cs.MJ.shape[0])
    lb = s0 + _NTB * n * _L
    for c in range(nact):                              # wind (a look-up per case) and waves
        v = wind_at(t, LN[_WND + c], LN[_WMEAN + c], LN[_WN + c], LN[_WDT + c],
                    VAL[cases[c]])
        TS[lb + _TV + c] = v
        TS[lb + _TP + c] = LN[_QAIR + c] * v * abs(v)
    if waves:
        for c in range(nact):
            LN[_ARG + c] = 2.0 * np.pi * t / LN[_WPER + c]
        _sincos(LN, _ARG, LN, _COS, LN, _SIN, nact)
        for c in range(nact):
            TS[lb + _TW + c] = LN[_WAMP + c] * LN[_COS + c] if LN[_WAV + c] != 0.0 else 0.0
    else:
        for c in range(nact):
            TS[lb + _TW + c] = 0.0


# ---------------------------------------------------------------------- one solve
@njit(cache=True, error_model="numpy", forceinline=True)
def _kinematics(ysf, s0, nact, md, ln, BWp):
    """Position, velocity and H* matrices and the body states (Eq. 2, 7; docs/solver.md).

    ``BWp`` is ``BW`` again: the parent's block is read through it, so that LLVM sees two
    arrays whose overlap it checks at run time (the blocks never overlap) instead of one
    array read and written at two unknown offsets, a loop it does not vectorise.
    """
    body, topo, LN, BW, TS = md.body, md.topo, ln.LN, ln.BW, ln.TS
    n = U(body.shape[0])
    _sincos(LN, ysf + _2 * _L, BW, _PC, BWp, _PS, nact)     # cos θ, sin θ into M_0_1
    cxb, cyb = body[0, B_CX], body[0, B_CY]
    for c in range(nact):
        x = LN[ysf + c]
        y = LN[ysf + _L + c]
        xd = LN[ysf + _3 * _L + c]
        yd = LN[ysf + U(4) * _L + c]
        w = LN[ysf + _5 * _L + c]
        cs = BW[_PC + c]
        sn = BW[_PS + c]
        BW[_OX + c] = x
        BW[_OY + c] = y
        vx = xd + w * y
        vy = yd - w * x
        BW[_WW + c] = w
        BW[_WX + c] = vx
        BW[_WY + c] = vy
        BW[_HA + c] = -w * w
        BW[_HB + c] = 0.0
        BW[_HC + c] = -w * vy
        BW[_HD + c] = w * vx
        gx = cs * cxb - sn * cyb + x
        gy = sn * cxb + cs * cyb + y
        BW[_GX + c] = gx
        BW[_GY + c] = gy
        BW[_VX + c] = -w * gy + vx
        BW[_VY + c] = w * gx + vy
    for k in range(_1, n):
        bk = k * U(_FB) * _L
        bp = U(topo[k]) * U(_FB) * _L
        qk = s0 + k * _NTB * _L
        hx, hy = body[k, B_HX], body[k, B_HY]
        cxb, cyb = body[k, B_CX], body[k, B_CY]
        for c in range(nact):
            cp = BWp[bp + _PC + c]
            sp = BWp[bp + _PS + c]
            # M_0_k = M_0_p · Trans(hinge) · Rot_z(q_k)  (Eq. 2)
            cq = TS[qk + _TCQ + c]
            sq = TS[qk + _TSQ + c]
            ox = BWp[bp + _OX + c] + cp * hx - sp * hy
            oy = BWp[bp + _OY + c] + sp * hx + cp * hy
            ck = cp * cq - sp * sq
            sk = sp * cq + cp * sq
            BW[bk + _PC + c] = ck
            BW[bk + _PS + c] = sk
            BW[bk + _OX + c] = ox
            BW[bk + _OY + c] = oy
            v = TS[qk + _TQD + c]
            a = TS[qk + _TQDD + c]
            wp = BWp[bp + _WW + c]
            # W_0_k = W_0_p + q̇ L,  L = (0, 1, o_y, −o_x)  (Eq. 7)
            wk = wp + v
            wx = BWp[bp + _WX + c] + v * oy
            wy = BWp[bp + _WY + c] - v * ox
            BW[bk + _WW + c] = wk
            BW[bk + _WX + c] = wx
            BW[bk + _WY + c] = wy
            # H*_0_k = H*_0_p + q̈ L + q̇² L² + 2 W_0_p q̇ L
            cor = 2.0 * wp * v
            BW[bk + _HA + c] = BWp[bp + _HA + c] - v * v - cor
            BW[bk + _HB + c] = BWp[bp + _HB + c] + a
            BW[bk + _HC + c] = BWp[bp + _HC + c] + a * oy + v * v * ox + cor * ox
            BW[bk + _HD + c] = BWp[bp + _HD + c] - a * ox + v * v * oy + cor * oy
            # body state for the loads: COM = M_0_k [c; 1], its velocity W_0_k [COM; 1]
            gx = ck * cxb - sk * cyb + ox
            gy = sk * cxb + ck * cyb + oy
            BW[bk + _GX + c] = gx
            BW[bk + _GY + c] = gy
            BW[bk + _VX + c] = -wk * gy + wx
            BW[bk + _VY + c] = wk * gx + wy


@njit(cache=True, error_model="numpy", forceinline=True)
def _edge_sums(VT, K, nact, LN):
    r"""Twice the area and six times the x-moment of the part of a polygon below ``y = 0``.

    ``VT`` holds the ``K`` world vertices of one hull for every case
    (``x`` of vertex ``m`` at ``2m · LANES``, ``y`` at ``(2m + 1) · LANES``); the
    sums go to ``LN[_AREA]`` and ``LN[_MOM]``, without a branch per case.

    Each edge ``(p_i, p_j)`` is clipped on its own to ``y <= 0``: both ends
    under water, the edge itself; one end, the segment from it to the
    crossing ``x_c = x_i + t (x_j − x_i)``, ``t = y_i / (y_i − y_j)`` (the
    crossing Sutherland–Hodgman computes); none, the empty segment. Its
    shoelace terms ``cr = x_1 y_2 − x_2 y_1`` and ``(x_1 + x_2) cr`` are summed.

    Why this is the area and moment of the clipped polygon, convex or not:
    by Green's theorem ``area = ∮ (x dy − y dx)/2`` and ``∫∫ x dA =
    ∮ x (x dy − y dx)/3`` over the boundary of ``P ∩ {y <= 0}``, and on a
    straight segment these integrals are exactly ``cr/2`` and
    ``(x_1 + x_2) cr/6``. That boundary is made of the parts of ``P``'s edges
    with ``y <= 0`` (the clipped edges above, in their own direction) and of
    pieces of the line ``y = 0``, where ``y = 0`` and ``dy = 0`` make both
    integrands vanish. So the sum over independently clipped edges is the
    area and first moment of ``P ∩ {y <= 0}``, exactly; the
    Sutherland–Hodgman polygon (``geometry.clip_below``, the plain reference)
    has the same edges plus segments on ``y = 0`` (which add nothing), so the
    two agree to round-off (they sum the same terms in another order, and
    Sutherland–Hodgman's crossings carry ``y = O(ε)`` instead of 0). The test
    is ``tests/test_batchkernel.py::test_edge_sums_equal_clipped_polygon``.
    """
    for c in range(nact):
        LN[_AREA + c] = 0.0
        LN[_MOM + c] = 0.0
    for m in range(_Z, K):
        mm = m + _1 if m + _1 < K else _Z
        ix, iy = _2 * m * _L, (_2 * m + _1) * _L
        jx, jy = _2 * mm * _L, (_2 * mm + _1) * _L
        for c in range(nact):
            xi = VT[ix + c]
            yi = VT[iy + c]
            xj = VT[jx + c]
            yj = VT[jy + c]
            ini = yi <= 0.0
            inj = yj <= 0.0
            den = yi - yj
            if ini == inj:
                den = 1.0
            xc = xi + (yi / den) * (xj - xi)
            x1 = xi if ini else xc
            y1 = yi if ini else 0.0
            x2 = xj if inj else xc
            y2 = yj if inj else 0.0
            cr = x1 * y2 - x2 * y1
            LN[_AREA + c] += cr
            LN[_MOM + c] += (x1 + x2) * cr


@njit(cache=True, error_model="numpy", forceinline=True)
def _loads(s0, nact, md, ln):
    """The common loads into each body's ``FX, FY, TQ`` (docs/model.md §5: weight,
    buoyancy, damping, wind; the Eq. 25 wave torque on body 1 or shared): the one compiled form of
    ``Loads.evaluate_reference``."""
    body, topo, hull, LN, BW, TS, VT = md.body, md.topo, md.hull, ln.LN, ln.BW, ln.TS, ln.VT
    n = U(body.shape[0])
    off = topo[n:]
    for k in range(_Z, n):
        bk = k * U(_FB) * _L
        wk = body[k, B_W]
        for c in range(nact):
            BW[bk + _FX + c] = 0.0
            BW[bk + _FY + c] = (0.0 - wk) if LN[_GRAV + c] != 0.0 else 0.0
            BW[bk + _TQ + c] = 0.0
    lb = s0 + _NTB * n * _L
    for k in range(_Z, n):
        a0 = U(off[k])
        K = U(off[k + _1]) - a0
        if K == _Z:
            continue
        bk = k * U(_FB) * _L
        for c in range(nact):
            LN[_YMAX + c] = -np.inf
            LN[_YMIN + c] = np.inf
            LN[_XMAX + c] = -np.inf
            LN[_XMIN + c] = np.inf
        for m in range(_Z, K):                         # world vertices and their ranges
            px, py = hull[a0 + m, 0], hull[a0 + m, 1]
            ix, iy = _2 * m * _L, (_2 * m + _1) * _L
            for c in range(nact):
                cs = BW[bk + _PC + c]
                sn = BW[bk + _PS + c]
                wx = BW[bk + _OX + c] + cs * px - sn * py
                wy = BW[bk + _OY + c] + sn * px + cs * py
                VT[ix + c] = wx
                VT[iy + c] = wy
                ymax = LN[_YMAX + c]
                ymin = LN[_YMIN + c]
                LN[_YMAX + c] = wy if wy > ymax else ymax
                LN[_YMIN + c] = wy if wy < ymin else ymin
                xmax = LN[_XMAX + c]
                xmin = LN[_XMIN + c]
                LN[_XMAX + c] = wx if wx > xmax else xmax
                LN[_XMIN + c] = wx if wx < xmin else xmin
        _edge_sums(VT, K, nact, LN)
        hl = body[k, B_LEN]                            # hull length
        ar = body[k, B_AREA]
        d0, d1, d2 = body[k, B_DMP], body[k, B_DMP + 1], body[k, B_DMP + 2]
        for c in range(nact):
            a = 0.5 * LN[_AREA + c]
            wet = a > 0.0
            cx = LN[_MOM + c] / (6.0 * a if wet else 1.0)
            fx = BW[bk + _FX + c]
            fy = BW[bk + _FY + c]
            tq = BW[bk + _TQ + c]
            gx = BW[bk + _GX + c]
            gy = BW[bk + _GY + c]
            if wet & (LN[_HYD + c] != 0.0):
                fb = LN[_RHOG + c] * hl * a
                fy += fb
                tq += (cx - gx) * fb
            if wet & (LN[_DMP + c] != 0.0):
                f = a / ar
                fx -= f * d0 * BW[bk + _VX + c]
                fy -= f * d1 * BW[bk + _VY + c]
                tq -= f * d2 * BW[bk + _WW + c]
            pressure = TS[lb + _TP + c]
            ymax = LN[_YMAX + c]
            ymin = LN[_YMIN + c]
            y_lo = ymin if ymin > 0.0 else 0.0
            BW[bk + _WLO + c] = y_lo                   # for the silhouette (_shielded_wind)
            BW[bk + _WHI + c] = ymax
            BW[bk + _WXC + c] = 0.5 * (LN[_XMIN + c] + LN[_XMAX + c])
            if (pressure != 0.0) & (ymax > 0.0) & (LN[_WSHD + c] == 0.0):
                fw = pressure * hl * (ymax - y_lo)
                fx += fw
                tq -= (0.5 * (y_lo + ymax) - gy) * fw
            BW[bk + _FX + c] = fx
            BW[bk + _FY + c] = fy
            BW[bk + _TQ + c] = tq
    _shielded_wind(lb, nact, md, ln)
    wsum = 0.0                # Eq. 25's torque: on body 1, or shared by weight ("eq25-shared")
    for k in range(_Z, n):
        wsum += body[k, B_W]
    for k in range(_Z, n):
        bk = k * U(_FB) * _L
        share = body[k, B_W] / wsum if wsum > 0.0 else 0.0
        own = 1.0 if k == _Z else 0.0
        for c in range(nact):
            f = share if LN[_WSH + c] != 0.0 else own
            BW[bk + _TQ + c] += f * TS[lb + _TW + c]


@njit(cache=True, error_model="numpy", forceinline=True)
def _cut(a, me, c, off, BW):
    """Breakpoint ``a`` of body ``me = (k, lo, hi, x_k, s)``'s exposed height ``[lo, hi]`` in
    lane ``c``: ``a = 0, 1`` its ends, ``2 + 2j``, ``3 + 2j`` the ends of hull ``j`` upwind
    of it (``s (x_j − x_k) < 0``, ``s`` the wind's sign) clipped to ``[lo, hi]``; NaN when
    ``j`` is not such a hull (itself, no hull, nothing above the water, not upwind)."""
    k, lo, hi, xk, sgn = me
    if a < 2:
        return lo if a == 0 else hi
    j = (a - 2) // 2
    if j == k or off[j + 1] == off[j]:
        return np.nan
    bj = U(j) * U(_FB) * _L
    if not ((BW[bj + _WHI + c] > 0.0) & (sgn * (BW[bj + _WXC + c] - xk) < 0.0)):
        return np.nan
    y = BW[bj + (_WLO if a % 2 == 0 else _WHI) + c]
    return lo if y < lo else (hi if y > hi else y)


@njit(cache=True, error_model="numpy", forceinline=True)
def _shielded_wind(lb, nact, md, ln):
    """The wind on the silhouette (``wind.shielding``, lanes with ``_WSHD``): each hull's
    exposed height ``[y_lo, y_max]`` less the union of the heights of the hulls upwind of
    it, on elementary segments between the breakpoints (:func:`_cut`), its force at the
    exposed part's centroid height: the one compiled form of
    ``hmm_core.loads.common.exposed_height`` in ``Loads.evaluate_reference``."""
    body, LN, BW, TS = md.body, ln.LN, ln.BW, ln.TS
    off = md.topo[body.shape[0]:]
    n = body.shape[0]
    na = 2 * n + 2
    for c in range(nact):
        pressure = TS[lb + _TP + c]
        if (LN[_WSHD + c] == 0.0) | (pressure == 0.0):
            continue
        sgn = 1.0 if pressure > 0.0 else -1.0
        for k in range(n):
            bk = U(k) * U(_FB) * _L
            if off[k + 1] == off[k] or not BW[bk + _WHI + c] > 0.0:
                continue
            me = (k, BW[bk + _WLO + c], BW[bk + _WHI + c], BW[bk + _WXC + c], sgn)
            h = 0.0
            mom = 0.0
            for a in range(na):
                ya = _cut(a, me, c, off, BW)
                if not ya < me[2]:
                    continue
                first = True                   # the first breakpoint of its value only
                for b in range(a):
                    if _cut(b, me, c, off, BW) == ya:
                        first = False
                if not first:
                    continue
                yb = me[2]                     # the next breakpoint above ya
                for b in range(na):
                    y = _cut(b, me, c, off, BW)
                    if (y > ya) & (y < yb):
                        yb = y
                mid = 0.5 * (ya + yb)
                covered = False
                for j in range(n):
                    lo_j = _cut(2 + 2 * j, me, c, off, BW)
                    if lo_j == lo_j:           # an upwind hull: its unclipped range
                        bj = U(j) * U(_FB) * _L
                        covered |= (BW[bj + _WLO + c] < mid) & (mid < BW[bj + _WHI + c])
                if not covered:
                    h += yb - ya
                    mom += (yb - ya) * mid
            yc = mom / h if h > 0.0 else 0.5 * (me[1] + me[2])
            fw = pressure * body[k, B_LEN] * h
            BW[bk + _FX + c] += fw
            BW[bk + _TQ + c] -= (yc - BW[bk + _GY + c]) * fw


@njit(cache=True, error_model="numpy", forceinline=True)
def _hull_at(h, c, HT, BW):
    """Hull ``h``'s body block offset and world reference point in lane ``c``."""
    bk = U(np.int64(HT[h, 0])) * U(_FB) * _L
    px, py = hull_point((BW[bk + _OX + c], BW[bk + _OY + c], BW[bk + _PC + c],
                         BW[bk + _PS + c]), (HT[h, 1], HT[h, 2]))
    return bk, px, py


@njit(cache=True, error_model="numpy", forceinline=True)
def _add_hull_loads(f, c, HT, BW):
    """The hull loads ``f`` (d,) at the reference points added to their bodies' loads."""
    for h in range(HT.shape[0]):
        bk, px, py = _hull_at(h, c, HT, BW)
        fx, fy, tq = wrench_at_com((f[3 * h], f[3 * h + 1], f[3 * h + 2]), (px, py),
                                   (BW[bk + _GX + c], BW[bk + _GY + c]))
        BW[bk + _FX + c] += fx
        BW[bk + _FY + c] += fy
        BW[bk + _TQ + c] += tq


@njit(cache=True, error_model="numpy", forceinline=True)
def _hydro(t, zf, nact, ln, hy):
    """The wet hulls' radiation memory and BEM wave excitation added to their bodies' loads
    in every lane (:func:`hmm_core.compiled.kernels.hull_forces`, the radiation states at
    field ``zf`` of ``ZS``)."""
    BW, ZS, CR, HP, HT, cases = ln.BW, ln.ZS, hy.CR, hy.HP, hy.HT, ln.cases
    f = np.empty(3 * HT.shape[0])
    for c in range(nact):
        hull_forces(t, (ZS, np.int64(zf + c), _LI), CR, HP[cases[c]], f)
        _add_hull_loads(f, c, HT, BW)


@njit(cache=True, error_model="numpy", forceinline=True)
def _radiation_rates(ysf, zf, kzf, nact, ln, hy):
    """``ż = A_r z + B_r u`` of every lane into the fields at ``kzf``
    (:func:`hmm_core.compiled.kernels.radiation_rate`; ``u`` the hulls' velocities from
    ``W_0_k``: ``(v_x − ω p_y, v_y + ω p_x, ω)`` at each world point p)."""
    BW, ZS, AR, BR, HT = ln.BW, ln.ZS, hy.AR, hy.BR, hy.HT
    u = np.empty(3 * HT.shape[0])
    for c in range(nact):
        for h in range(HT.shape[0]):
            bk, px, py = _hull_at(h, c, HT, BW)
            w = BW[bk + _WW + c]
            u[3 * h] = BW[bk + _WX + c] - w * py
            u[3 * h + 1] = BW[bk + _WY + c] + w * px
            u[3 * h + 2] = w
        radiation_rate((ZS, np.int64(zf + c), _LI), AR, BR, u, (ZS, np.int64(kzf + c), _LI))


@njit(inline="always", error_model="numpy")
def _skew_hj_minus_phi(H, J, F, g):
    """The components ``(c_z, f_x, f_y)`` of ``skew(H J_k(0)) − Φ_k``, Eq. 23's summand: ``H``
    as ``(A, B, C, D)``, ``J_k(0)`` as ``(S, M_x, M_y, m)``: its trace, first moments and mass
    (docs/solver.md, appendix), ``Φ_k`` the loads ``F = (f_x, f_y, tq)`` (force at the COM
    ``g = (g_x, g_y)``, torque about it) as a wrench about the world origin (Eq. 9).
    With ``H*`` it sums to Eq. 23's left side, with ``H`` to the joint torques."""
    A, B, C, D = H
    S, Mx, My, m = J
    fx, fy, tq = F
    gx, gy = g
    tau0 = tq + gx * fy - gy * fx
    return (B * S + D * Mx - C * My - tau0, A * Mx - B * My + C * m - fx,
            B * Mx + A * My + D * m - fy)


@njit(cache=True, error_model="numpy", forceinline=True)
def _dynamics(ysf, nact, md, ln, hy):
    """Eq. 23: the base acceleration into ``LN[_ACC]`` (closed form, :func:`_solve`; with the
    added mass :func:`_solve_added_mass`)."""
    body, LN, BW = md.body, ln.LN, ln.BW
    n = U(body.shape[0])
    mt = 0.0
    for c in range(nact):
        LN[_SS + c] = 0.0
        LN[_SX + c] = 0.0
        LN[_SY + c] = 0.0
        LN[_L0 + c] = 0.0
        LN[_L1 + c] = 0.0
        LN[_L2 + c] = 0.0
    for k in range(_Z, n):
        bk = k * U(_FB) * _L
        jtr = body[k, B_J] + body[k, B_J + 4]
        m = body[k, B_J + 8]
        mcx, mcy = body[k, B_J + 2], body[k, B_J + 5]
        mt += m
        for c in range(nact):
            # J_k(0) = M J_k Mᵀ (Eq. 14): trace, first moments and mass
            cs = BW[bk + _PC + c]
            sn = BW[bk + _PS + c]
            ox = BW[bk + _OX + c]
            oy = BW[bk + _OY + c]
            gx = cs * mcx - sn * mcy
            gy = sn * mcx + cs * mcy
            S = jtr + 2.0 * (gx * ox + gy * oy) + m * (ox * ox + oy * oy)
            Mx = gx + m * ox
            My = gy + m * oy
            BW[bk + _JS + c] = S
            BW[bk + _JX + c] = Mx
            BW[bk + _JY + c] = My
            LN[_SS + c] += S
            LN[_SX + c] += Mx
            LN[_SY + c] += My
            A = BW[bk + _HA + c]
            Bh = BW[bk + _HB + c]
            C = BW[bk + _HC + c]
            Dh = BW[bk + _HD + c]
            fx = BW[bk + _FX + c]
            fy = BW[bk + _FY + c]
            # left side of Eq. 23
            d0, d1, d2 = _skew_hj_minus_phi((A, Bh, C, Dh), (S, Mx, My, m),
                                            (fx, fy, BW[bk + _TQ + c]),
                                            (BW[bk + _GX + c], BW[bk + _GY + c]))
            LN[_L0 + c] += d0
            LN[_L1 + c] += d1
            LN[_L2 + c] += d2
    if hy.AI.shape[0] > 0:
        _solve_added_mass(ysf, nact, mt, LN, BW, hy)
    else:
        _solve(ysf, nact, mt, LN, BW)


@njit(cache=True, error_model="numpy", forceinline=True)
def _solve(ysf, nact, mt, LN, BW):
    """Eq. 23, ``B u = l`` with ``u = (α, a_x, a_y)`` and
    ``B = [[−S, M_y, −M_x], [M_y, −m, 0], [−M_x, 0, −m]]`` (sums over the bodies).

    ``−B`` is the system's mass matrix about the world origin for the base
    accelerations, symmetric positive definite for any body with mass.
    Eliminating ``a_x, a_y`` (pivot ``m`` each) leaves the pivot
    ``I_G = S − (M_x c_x + M_y c_y)``, ``c = M/m``: the inertia about the
    system's COM (> 0). So, without pivoting or branches:
    ``α = −(l_0 + c_y l_1 − c_x l_2)/I_G``, ``a_x = c_y α − l_1/m``,
    ``a_y = −c_x α − l_2/m``; then the base origin acceleration
    ``H_0_1 [x, y, 1]`` with ``H_0_1 = H*_0_1 + Ẇ_0_1`` (Eq. 6).
    """
    inv = 1.0 / mt
    for c in range(nact):
        Mx = LN[_SX + c]
        My = LN[_SY + c]
        cx = Mx * inv
        cy = My * inv
        ig = LN[_SS + c] - (Mx * cx + My * cy)
        l1 = LN[_L1 + c]
        l2 = LN[_L2 + c]
        al = -(LN[_L0 + c] + cy * l1 - cx * l2) / ig
        ax = cy * al - l1 * inv
        ay = -cx * al - l2 * inv
        LN[_AL + c] = al
        LN[_AX + c] = ax
        LN[_AY + c] = ay
        x = LN[ysf + c]
        y = LN[ysf + _L + c]
        A0 = BW[_HA + c]
        B0 = BW[_HB + c] + al
        C0 = BW[_HC + c] + ax
        D0 = BW[_HD + c] + ay
        LN[_ACC + c] = A0 * x - B0 * y + C0
        LN[_ACC + _L + c] = B0 * x + A0 * y + D0
        LN[_ACC + _2 * _L + c] = al


@njit(cache=True, error_model="numpy", forceinline=True)
def _solve_added_mass(ysf, nact, mt, LN, BW, hy):
    """Eq. 23 with the hulls' added mass ``−A∞ a`` (``hmm_core.hydrodynamics.cummins.BaseHydro``):
    each hull's ``a = a* + G u`` (Ẇ_0_1 moves every body: ``H_0_k = H*_0_k + Ẇ_0_1``), rows
    ``[[−p_y, 1, 0], [p_x, 0, 1], [1, 0, 0]]`` of ``G`` per hull (p its world point), ``a* =
    (H*_0_k [p; 1], B*_k)``; the system ``B u = l`` becomes ``(B − Gᵀ A∞ G) u = l + Gᵀ A∞ a*``
    (:func:`hmm_core.compiled.kernels.stacked_mass_terms`); ``Gᵀ A∞ G − B`` is the mass matrix
    with the added mass (symmetric positive definite), solved by Cholesky
    (:func:`hmm_core.compiled.linalg.cholesky_solve3`). Then the base acceleration as in
    :func:`_solve`, and the hulls' loads ``−A∞ (a* + G u)`` added to their bodies' (the
    joint torques, :func:`_torques`, read them)."""
    AI, HT = hy.AI, hy.HT
    d = AI.shape[0]
    G = np.empty((d, 3))
    v = np.empty(d)
    f = np.empty(d)
    for c in range(nact):
        for h in range(HT.shape[0]):
            bk, px, py = _hull_at(h, c, HT, BW)
            A, Bh = BW[bk + _HA + c], BW[bk + _HB + c]               # H*_0_k
            v[3 * h] = A * px - Bh * py + BW[bk + _HC + c]
            v[3 * h + 1] = Bh * px + A * py + BW[bk + _HD + c]
            v[3 * h + 2] = Bh
            G[3 * h, 0], G[3 * h, 1], G[3 * h, 2] = -py, 1.0, 0.0
            G[3 * h + 1, 0], G[3 * h + 1, 1], G[3 * h + 1, 2] = px, 0.0, 1.0
            G[3 * h + 2, 0], G[3 * h + 2, 1], G[3 * h + 2, 2] = 1.0, 0.0, 0.0
        (m00, m01, m02, m11, m12, m22), (w0, w1, w2) = stacked_mass_terms(AI, G, v)
        # K = Gᵀ A∞ G − B (upper triangle), B = [[−S, M_y, −M_x], [M_y, −m, 0], [−M_x, 0, −m]]
        Mx = LN[_SX + c]
        My = LN[_SY + c]
        al, ax, ay = cholesky_solve3((LN[_SS + c] + m00, -My + m01, Mx + m02, mt + m11, m12,
                                      mt + m22),
                                     (-(LN[_L0 + c] + w0), -(LN[_L1 + c] + w1),
                                      -(LN[_L2 + c] + w2)))
        LN[_AL + c] = al
        LN[_AX + c] = ax
        LN[_AY + c] = ay
        x = LN[ysf + c]
        y = LN[ysf + _L + c]
        A, Bh, C, Dh = BW[_HA + c], BW[_HB + c], BW[_HC + c], BW[_HD + c]   # H*_0_1
        B0 = Bh + al
        LN[_ACC + c] = A * x - B0 * y + C + ax
        LN[_ACC + _L + c] = B0 * x + A * y + Dh + ay
        LN[_ACC + _2 * _L + c] = al
        for a in range(d):
            acc = 0.0
            for b in range(d):
                acc += AI[a, b] * (v[b] + G[b, 0] * al + G[b, 1] * ax + G[b, 2] * ay)
            f[a] = -acc
        _add_hull_loads(f, c, HT, BW)


@njit(cache=True, error_model="numpy", forceinline=True)
def _torques(nact, md, ln, BWc):
    """Joint torques into ``BW[_TOUT]``: the z moment about each hinge of
    ``Σ_subtree [skew(H_k J_k) − Φ_k]``, summed leaves first;
    the child's block is read through ``BWc``, ``BW`` again (see :func:`_kinematics`)."""
    body, topo, LN, BW = md.body, md.topo, ln.LN, ln.BW
    n = U(body.shape[0])
    for k in range(_Z, n):
        bk = k * U(_FB) * _L
        m = body[k, B_J + 8]
        for c in range(nact):
            A = BW[bk + _HA + c]
            Bh = BW[bk + _HB + c] + LN[_AL + c]
            C = BW[bk + _HC + c] + LN[_AX + c]
            Dh = BW[bk + _HD + c] + LN[_AY + c]
            S = BW[bk + _JS + c]
            Mx = BW[bk + _JX + c]
            My = BW[bk + _JY + c]
            fx = BW[bk + _FX + c]
            fy = BW[bk + _FY + c]
            BW[bk + _D0 + c], BW[bk + _D1 + c], BW[bk + _D2 + c] = _skew_hj_minus_phi(
                (A, Bh, C, Dh), (S, Mx, My, m), (fx, fy, BW[bk + _TQ + c]),
                (BW[bk + _GX + c], BW[bk + _GY + c]))
    for kk in range(_1, n):
        k = n - kk
        bk = k * U(_FB) * _L
        bp = U(topo[k]) * U(_FB) * _L
        for c in range(nact):
            BW[bp + _D0 + c] += BWc[bk + _D0 + c]
            BW[bp + _D1 + c] += BWc[bk + _D1 + c]
            BW[bp + _D2 + c] += BWc[bk + _D2 + c]
    for k in range(_1, n):
        bk = k * U(_FB) * _L
        for c in range(nact):
            BW[bk + _TOUT + c] = BW[bk + _D0 + c] - (BW[bk + _OX + c] * BW[bk + _D2 + c]
                                                     - BW[bk + _OY + c] * BW[bk + _D1 + c])


@njit(cache=True, error_model="numpy", forceinline=True)
def _deriv(t, at, nact, on, md, ln, hy, rates):
    """One solve at ``t`` and the fields ``at`` (:data:`Fields`: the base state, the
    radiation states, where the slope ``[ẋ, ẏ, θ̇, ẍ, ÿ, θ̈]`` and ``ż`` go, the time slot).
    ``on``: some lane has hydrodynamic loads (radiation or BEM excitation); ``rates``: the
    radiation states' rates ``ż`` too (a step needs them, one call's answer does not)."""
    _kinematics(at.y, at.slot, nact, md, ln, ln.BW)
    _loads(at.slot, nact, md, ln)
    if on:
        _hydro(t, at.z, nact, ln, hy)
    _dynamics(at.y, nact, md, ln, hy)
    if rates and hy.AR.shape[0] > 0:
        _radiation_rates(at.y, at.z, at.kz, nact, ln, hy)
    LN, kf, ysf = ln.LN, at.k, at.y
    for c in range(nact):
        LN[kf + c] = LN[ysf + _3 * _L + c]
        LN[kf + _L + c] = LN[ysf + U(4) * _L + c]
        LN[kf + _2 * _L + c] = LN[ysf + _5 * _L + c]
        LN[kf + _3 * _L + c] = LN[_ACC + c]
        LN[kf + U(4) * _L + c] = LN[_ACC + _L + c]
        LN[kf + _5 * _L + c] = LN[_ACC + _2 * _L + c]


@njit(cache=True, error_model="numpy")
def _deriv_stage(t, at, nact, on, md, ln, hy):
    """:func:`_deriv` as one call: the RK4 stages and the batch loop call this (one copy of
    the inlined solve per kernel instead of one per call site)."""
    _deriv(t, at, nact, on, md, ln, hy, True)


@njit(cache=True, error_model="numpy")
def _stage(nact, a, i, ln, m):
    """``YS = Y + a · K_i`` (the RK4 stage state; ``a`` is ``0.5 h`` or ``h``; ``K_i`` the
    ``i``-th slope, ``i`` = 0, 1, 2, of the base and of the ``m`` radiation states)."""
    LN, ZS = ln.LN, ln.ZS
    kf = _KK + i * _6 * _L
    for j in range(_Z, _6):
        y = _Y + j * _L
        ys = _YS + j * _L
        kj = kf + j * _L
        for c in range(nact):
            LN[ys + c] = LN[y + c] + a * LN[kj + c]
    z, zs, kz = _zf(U(0), m), _zf(U(2), m), _zf(U(3) + i, m)
    for j in range(_Z, U(m)):
        for c in range(nact):
            ZS[zs + j * _L + c] = ZS[z + j * _L + c] + a * ZS[kz + j * _L + c]


@njit(cache=True, error_model="numpy")
def _advance(nact, h, ln, m):
    """``Y += h/6 (k1 + 2 k2 + 2 k3 + k4)`` (the radiation states too); ``LN[_BAD] = 1`` where
    the result is non-finite."""
    LN, ZS = ln.LN, ln.ZS
    for c in range(nact):
        LN[_BAD + c] = 0.0
    for j in range(_Z, _6):
        y = _Y + j * _L
        k1 = _KK + j * _L
        k2 = k1 + _6 * _L
        k3 = k2 + _6 * _L
        k4 = k3 + _6 * _L
        for c in range(nact):
            v = LN[y + c] + (h / 6.0) * (LN[k1 + c] + 2.0 * LN[k2 + c] + 2.0 * LN[k3 + c]
                                         + LN[k4 + c])
            LN[y + c] = v
            if not (abs(v) < np.inf):
                LN[_BAD + c] = 1.0
    z = _zf(U(0), m)
    for j in range(_Z, U(m)):
        zj = z + j * _L
        k1 = _zf(U(3), m) + j * _L
        k2 = _zf(U(4), m) + j * _L
        k3 = _zf(U(5), m) + j * _L
        k4 = _zf(U(6), m) + j * _L
        for c in range(nact):
            v = ZS[zj + c] + (h / 6.0) * (ZS[k1 + c] + 2.0 * ZS[k2 + c] + 2.0 * ZS[k3 + c]
                                          + ZS[k4 + c])
            ZS[zj + c] = v
            if not (abs(v) < np.inf):
                LN[_BAD + c] = 1.0


# ---------------------------------------------------------------------- a chunk
@njit(cache=True, error_model="numpy")
def _row_bad(c, n, ln, limits):
    """True when ``hmm_core.reference.integrate.check_state`` would stop lane ``c`` at this row
    (the same rule)."""
    LN, BW = ln.LN, ln.BW
    for j in range(_Z, _6):
        if not math.isfinite(LN[_Y + j * _L + c]):
            return True
    for j in range(_Z, _3):
        if not math.isfinite(LN[_ACC + j * _L + c]):
            return True
    for k in range(_1, n):
        if not math.isfinite(BW[k * U(_FB) * _L + _TOUT + c]):
            return True
    return (abs(LN[_Y + _2 * _L + c] - LN[_YI + _2 * _L + c]) > limits[0]
            or abs(LN[_Y + _L + c] - LN[_YI + _L + c]) > limits[1]
            or abs(LN[_Y + c] - LN[_YI + c]) > limits[2])


@njit(cache=True, error_model="numpy")
def _restart(c, ln, m):
    """A case that stopped goes on from its initial state (its rows are no longer kept), so
    that the lanes of a chunk stay finite."""
    LN, ZS = ln.LN, ln.ZS
    for j in range(_Z, _6):
        LN[_Y + j * _L + c] = LN[_YI + j * _L + c]
    for j in range(_Z, U(m)):
        ZS[_zf(U(0), m) + j * _L + c] = ZS[_zf(U(1), m) + j * _L + c]


@njit(cache=True, error_model="numpy")
def _rk4_rest(at, nact, on, md, cs, ln, hy):
    """The RK4 step ``at`` (:data:`StepAt`) after its first slope (k1, already in place):
    the stages at ``t + h/2`` (slot ``sB``) and ``t + h`` (slot ``sC``), then the advance: the
    arithmetic of ``hmm_core.reference.integrate.rk4_step``. ``on``: :data:`Switches`."""
    ts, h, sB, sC = at.t, at.h, at.sB, at.sC
    cyc, waves, hyd = on.cyc, on.waves, on.hyd
    m = hy.AR.shape[0]
    _times(ts + 0.5 * h, sB, nact, cyc, waves, cs, ln)
    _stage(nact, 0.5 * h, _Z, ln, m)
    _deriv_stage(ts + 0.5 * h, Fields(_YS, _zf(U(2), m), _KK + _6 * _L, _zf(U(4), m), sB), nact,
           hyd, md, ln, hy)
    _stage(nact, 0.5 * h, _1, ln, m)
    _deriv_stage(ts + 0.5 * h, Fields(_YS, _zf(U(2), m), _KK + U(12) * _L, _zf(U(5), m), sB), nact,
           hyd, md, ln, hy)
    tC = ts + h
    _times(tC, sC, nact, cyc, waves, cs, ln)
    _stage(nact, h, _2, ln, m)
    _deriv_stage(tC, Fields(_YS, _zf(U(2), m), _KK + U(18) * _L, _zf(U(6), m), sC), nact, hyd, md,
           ln, hy)
    _advance(nact, h, ln, m)


@njit(cache=True, error_model="numpy")
def _load_lane(c, b, live, Y, Y0, PAR, STG, ln, m):
    """Lane ``c`` from case ``b``: its state ``Y[b]`` (``live``) or initial state ``Y0[b]``,
    the load switches and constants (``PAR[b]``), the stages (``STG[b]``), the radiation
    states."""
    LN, BW, SP, ZS = ln.LN, ln.BW, ln.SP, ln.ZS
    for j in range(6):
        LN[_Y + U(j) * _L + c] = Y[b, j] if live else Y0[b, j]
        LN[_YI + U(j) * _L + c] = Y0[b, j]
    for j in range(m):
        ZS[_zf(U(0), m) + U(j) * _L + c] = Y[b, 6 + j] if live else Y0[b, 6 + j]
        ZS[_zf(U(1), m) + U(j) * _L + c] = Y0[b, 6 + j]
    par = PAR[b]
    LN[_GRAV + c] = par[C_GRAVITY]
    LN[_HYD + c] = par[C_HYDRO]
    LN[_DMP + c] = par[C_DAMP]
    LN[_WAV + c] = par[C_WAVES]
    LN[_WND + c] = par[C_WIND]
    LN[_RHOG + c] = par[C_RHO_G]
    LN[_QAIR + c] = par[C_Q_AIR]
    LN[_WAMP + c] = par[C_WAVE_AMP]
    LN[_WPER + c] = par[C_WAVE_PERIOD]
    LN[_WMEAN + c] = par[C_WIND_MEAN]
    LN[_WDT + c] = par[C_WIND_DT]
    LN[_WN + c] = par[C_WIND_N]
    LN[_PROF + c] = par[C_PROFILE]
    LN[_WSH + c] = par[C_WAVE_SHARED]
    LN[_WSHD + c] = par[C_WIND_SHIELD]
    n = U(STG.shape[1])
    M = STG.shape[2]
    for kb in range(n):
        BW[kb * U(_FB) * _L + _QL + c] = np.nan
        for j in range(M):
            sb = (kb * U(M) + U(j)) * _3 * _L
            for f in range(3):
                SP[sb + U(f) * _L + c] = STG[b, kb, j, f]


@njit(cache=True, error_model="numpy")
def _store_lane(c, b, Y, ln, m):
    """Case ``b``'s state (base and radiation) from lane ``c``."""
    for j in range(6):
        Y[b, j] = ln.LN[_Y + U(j) * _L + c]
    for j in range(m):
        Y[b, 6 + j] = ln.ZS[_zf(U(0), m) + U(j) * _L + c]


@njit(cache=True, error_model="numpy")
def _run_chunk(steps, md, cs, hy, st, out, ln, tabs):
    """Output rows ``steps.r0 … steps.r1 − 1`` of the cases ``ln.cases`` (one chunk), in lock
    step, into ``out`` (:data:`Rows`), the states in ``st`` (:data:`RunState`), the cases'
    inputs in ``tabs`` (:data:`CaseTables`).

    As ``hmm_core.reference.integrate.simulate`` case by case: at each output row the solve with the
    joint torques, the stop checks and the row; then ``steps.k`` RK4 steps of ``steps.dt``.
    The cases are sorted by decreasing row count, so the cases still running are a prefix.
    """
    body, cases, LN, BW, TS = md.body, ln.cases, ln.LN, ln.BW, ln.TS
    Y, Y0, rows, status, nxt, stop_step, ACC = st
    k, dt, limits, r0, r1 = steps.k, steps.dt, steps.limits, steps.r0, steps.r1
    PAR, STG = tabs.PAR, tabs.STG
    nl = cases.shape[0]
    n = U(body.shape[0])
    m = hy.AR.shape[0]
    ns = _slot_size(n)
    live = np.empty(nl, dtype=np.bool_)
    for c in range(U(nl)):        # load the chunk: states, stage slots, switches, constants
        b = cases[c]
        live[c] = status[b] == ST_OK and nxt[b] < rows[b]
        _load_lane(c, b, live[c], Y, Y0, PAR, STG, ln, m)
    nact = U(nl)
    waves = nl < 0                # False, typed bool (a literal False would type the callees'
    cyc = nl < 0                  # argument Literal[bool] first: a second compiled copy)
    hyd = m > 0
    for c in range(nact):
        waves |= LN[_WAV + c] != 0.0
        cyc |= LN[_PROF + c] != 0.0
        hyd |= hy.HP[cases[c], 1] != 0.0
    on = Switches(cyc, waves, hyd)
    sA, sB, sC = _Z, ns, _2 * ns                      # slots of t, t + h/2, t + h
    tA = np.nan
    h = dt
    cx0, cy0 = body[0, B_CX], body[0, B_CY]
    for r in range(r0, r1):
        while nact > _Z and rows[cases[nact - _1]] <= r:
            nact -= _1
        if nact == _Z:
            break
        nlive = 0
        for c in range(nact):
            nlive += live[c]
        if nlive == 0:
            break
        step = r * k
        t = step * dt
        if not (tA == t):
            _times(t, sA, nact, cyc, waves, cs, ln)
            tA = t
        _deriv_stage(t, Fields(_Y, _zf(U(0), m), _KK, _zf(U(3), m), sA), nact, hyd, md, ln, hy)
        _torques(nact, md, ln, BW)
        for c in range(nact):                          # stop checks and the row
            if not live[c]:
                continue
            b = cases[c]
            if _row_bad(c, n, ln, limits):
                status[b] = ST_BAD_ROW
                nxt[b] = r
                stop_step[b] = step
                _store_lane(c, b, Y, ln, m)
                for j in range(3):
                    ACC[b, j] = LN[_ACC + U(j) * _L + c]
                for kb in range(_1, n):
                    ACC[b, _2 + kb] = BW[kb * U(_FB) * _L + _TOUT + c]
                live[c] = False
                _restart(c, ln, m)
                continue
            out.T[b, r] = t
            for j in range(6):
                out.YY[b, r, j] = LN[_Y + U(j) * _L + c]
            cs0, sn0 = BW[_PC + c], BW[_PS + c]
            out.COM[b, r, 0] = LN[_Y + c] + cs0 * cx0 - sn0 * cy0
            out.COM[b, r, 1] = LN[_Y + _L + c] + sn0 * cx0 + cs0 * cy0
            for kb in range(_1, n):
                out.TQ[b, r, kb - _1] = BW[kb * U(_FB) * _L + _TOUT + c]
            for kb in range(_Z, n):
                out.Q[b, r, kb] = TS[sA + kb * _NTB * _L + _TQ0 + c]
            out.V[b, r] = TS[sA + _NTB * n * _L + _TV + c]
            nxt[b] = r + 1
            if r == rows[b] - 1:
                live[c] = False
        for mm in range(k):
            ts = (step + mm) * dt
            if mm > 0:
                if not (tA == ts):
                    _times(ts, sA, nact, cyc, waves, cs, ln)
                    tA = ts
                _deriv_stage(ts, Fields(_Y, _zf(U(0), m), _KK, _zf(U(3), m), sA), nact, hyd, md, ln,
                       hy)
            _rk4_rest(StepAt(ts, h, sB, sC), nact, on, md, cs, ln, hy)
            sA, sC = sC, sA                            # slot C holds t + h ...
            tA = ts + h                                # ... the next step's t if equal
            bad = 0.0
            for c in range(nact):
                bad += LN[_BAD + c]
            if bad > 0.0:
                for c in range(nact):
                    if live[c] and LN[_BAD + c] != 0.0:
                        b = cases[c]
                        status[b] = ST_BAD_STEP
                        nxt[b] = r + 1
                        stop_step[b] = step + mm + 1
                        _store_lane(c, b, Y, ln, m)
                        live[c] = False
                    if LN[_BAD + c] != 0.0:
                        _restart(c, ln, m)
    for c in range(U(nl)):                             # store the running states
        if live[c]:
            _store_lane(c, cases[c], Y, ln, m)


@njit(cache=True, error_model="numpy")
def _lanes(n, M, m, kmax, cases):
    """New lane arrays for ``n`` bodies, ``M`` stage slots per joint, ``m`` radiation
    states and hulls of at most ``kmax`` vertices (:data:`Lanes`)."""
    return Lanes(np.zeros(_NLN * LANES), np.zeros(n * _FB * LANES),
                 np.zeros(3 * (_TS_BODY * n + _TS_CASE) * LANES), np.zeros(2 * max(kmax, 1) * LANES),
                 np.zeros(max(n * M * 3, 1) * LANES), np.zeros(max(7 * m, 1) * LANES), cases)


@njit(cache=True, nogil=True, error_model="numpy")
def run_rows_soa(ch, steps, md, cs, hy, st, out, tabs):
    """Output rows ``steps.r0 … steps.r1 − 1`` of worker ``ch.w``'s chunks of a batch
    (:data:`Chunks`: which cases each chunk holds, which chunks this worker runs, one after
    the other). The call releases the GIL: ``hmm_core.compiled.batch`` runs the workers on
    threads of their own, side by side (one worker: on the calling thread).

    The named inputs (:data:`Steps`, :data:`ModelArrays`, :data:`CaseArrays`,
    :data:`HydroArrays`, :data:`RunState`, :data:`Rows`, :data:`CaseTables`) hold one case
    per index of their leading batch axis.
    """
    n = md.body.shape[0]
    nch = ch.bounds.shape[0] - 1
    ln = _lanes(n, tabs.STG.shape[2], hy.AR.shape[0], ch.kmax, ch.order)
    for j in range(ch.w, nch, ch.workers):
        lo, hi = ch.bounds[j], ch.bounds[j + 1]
        lj = Lanes(ln.LN, ln.BW, ln.TS, ln.VT, ln.SP, ln.ZS, ch.order[lo:hi])
        _run_chunk(steps, md, cs, hy, st, out, lj, tabs)


# ---------------------------------------------------------------------- one case
# Engine hmm's calls on one case are the batch kernel on one lane (lane 0): the same
# compiled functions as every batch, on work arrays the engine keeps (:class:`OneCase`).

@njit(cache=True, error_model="numpy", forceinline=True)
def _flags(LN, hy):
    """Lane 0's :data:`Switches` (run-time booleans)."""
    return Switches(LN[_PROF] != 0.0, LN[_WAV] != 0.0, hy.AR.shape[0] > 0 or hy.HP[0, 1] != 0.0)


@njit(cache=True, error_model="numpy", forceinline=True)
def _put_state(y, ln, m):
    for j in range(6):
        ln.LN[_Y + U(j) * _L] = y[j]
    for j in range(m):
        ln.ZS[_zf(U(0), m) + U(j) * _L] = y[6 + j]


@njit(cache=True, error_model="numpy")
def _stage_count(n, SP):
    """The stage slots per joint of a lane's ``SP`` block (see :func:`run_rows_soa`)."""
    return SP.shape[0] // (3 * n * LANES)


@njit(cache=True, error_model="numpy")
def solve_case(t, y, md, cs, ln, hy, out):
    """One solve of one case at ``(t, y)``, ``y`` the full state ``[base (6), z (m)]``:
    ``out = [ẍ, ÿ, θ̈, τ_2 … τ_n]``, exactly what ``HMMSolver.accelerations`` answers (the
    schedule, loads, hydrodynamics, Eq. 23 and the joint torques of every batch, on lane 0
    of the engine's work arrays, loaded by :func:`load_case`)."""
    n = md.body.shape[0]
    m = hy.AR.shape[0]
    cyc, waves, hyd = _flags(ln.LN, hy)
    _put_state(y, ln, m)
    _times(t, _Z, _1, cyc, waves, cs, ln)
    _deriv(t, Fields(_Y, _zf(U(0), m), _KK, _zf(U(3), m), _Z), _1, hyd, md, ln, hy, False)
    _torques(_1, md, ln, ln.BW)
    for j in range(3):
        out[j] = ln.LN[_ACC + U(j) * _L]
    for k in range(1, n):
        out[2 + k] = ln.BW[U(k) * U(_FB) * _L + _TOUT]


@njit(cache=True, error_model="numpy")
def step_case(t, y, h, md, cs, ln, hy, out):
    """One RK4 step of ``h`` of one case from ``(t, y)`` (full state) into ``out`` (may be
    ``y``): the step every batch takes (lane 0, as :func:`solve_case`)."""
    n = md.body.shape[0]
    m = hy.AR.shape[0]
    on = _flags(ln.LN, hy)
    _put_state(y, ln, m)
    _times(t, _Z, _1, on.cyc, on.waves, cs, ln)
    _deriv_stage(t, Fields(_Y, _zf(U(0), m), _KK, _zf(U(3), m), _Z), _1, on.hyd, md, ln, hy)
    ns = _slot_size(U(n))
    _rk4_rest(StepAt(t, h, ns, _2 * ns), _1, on, md, cs, ln, hy)
    for j in range(6):
        out[j] = ln.LN[_Y + U(j) * _L]
    for j in range(m):
        out[6 + j] = ln.ZS[_zf(U(0), m) + U(j) * _L]


@njit(cache=True, error_model="numpy")
def kinematics_case(t, y, md, cs, ln, hy, states):
    """The body states of one case at ``(t, y)`` (what the loads are given) into ``states``
    (:data:`BodyArrays`): the schedule and the kinematics of :func:`solve_case`, read out of
    lane 0."""
    n = md.body.shape[0]
    LN, BW, TS = ln.LN, ln.BW, ln.TS
    cyc, waves, hyd = _flags(LN, hy)
    for j in range(6):
        LN[_Y + U(j) * _L] = y[j]
    _times(t, _Z, _1, cyc, waves, cs, ln)
    _kinematics(_Y, _Z, _1, md, ln, BW)
    states.angle[0] = y[2]
    for k in range(n):
        bk = U(k) * U(_FB) * _L
        if k > 0:
            states.angle[k] = states.angle[md.topo[k]] + TS[U(k) * _NTB * _L + _TQ0]
        states.origin[k, 0], states.origin[k, 1] = BW[bk + _OX], BW[bk + _OY]
        states.com[k, 0], states.com[k, 1] = BW[bk + _GX], BW[bk + _GY]
        states.com_vel[k, 0], states.com_vel[k, 1] = BW[bk + _VX], BW[bk + _VY]
        states.omega[k] = BW[bk + _WW]


@njit(cache=True, error_model="numpy")
def dynamics_case(y, md, ln, hy, force, torque, out):
    """Eq. 23 and the joint torques of one case from given loads (``force`` (n, 2) at the
    COMs, ``torque`` (n,) about them), after :func:`kinematics_case` at the same state."""
    n = md.body.shape[0]
    BW = ln.BW
    for k in range(n):
        bk = U(k) * U(_FB) * _L
        BW[bk + _FX], BW[bk + _FY], BW[bk + _TQ] = force[k, 0], force[k, 1], torque[k]
    _dynamics(_Y, _1, md, ln, hy)
    _torques(_1, md, ln, BW)
    for j in range(3):
        out[j] = ln.LN[_ACC + U(j) * _L]
    for k in range(1, n):
        out[2 + k] = BW[U(k) * U(_FB) * _L + _TOUT]


@njit(cache=True, error_model="numpy")
def schedule_case(t, cs, ln, q, qd, qdd):
    """The joint schedule of one case at ``t`` into ``q, q̇, q̈`` (n,) (lane 0 of the case's
    work arrays): ``Schedule.__call__`` and every adapter's prescribed motion."""
    n = q.shape[0]
    _schedule_at(t, _Z, _1, ln.LN[_PROF] != 0.0, cs, ln)
    TS = ln.TS
    for k in range(n):
        qb = U(k) * _NTB * _L
        q[k] = TS[qb + _TQ0]
        qd[k] = TS[qb + _TQD]
        qdd[k] = TS[qb + _TQDD]


@njit(cache=True, error_model="numpy")
def loads_case(t, states, md, cs, ln, force, torque):
    """The common loads of one case at ``t`` on given body states (:data:`BodyArrays`,
    world) into ``force`` (n, 2) at the COMs and ``torque`` (n,) about them: the loads every
    batch computes (lane 0), for ``Loads.evaluate`` and every adapter."""
    n = md.body.shape[0]
    BW = ln.BW
    for k in range(n):
        bk = U(k) * U(_FB) * _L
        BW[bk + _PC] = math.cos(states.angle[k])
        BW[bk + _PS] = math.sin(states.angle[k])
        BW[bk + _OX], BW[bk + _OY] = states.origin[k, 0], states.origin[k, 1]
        BW[bk + _GX], BW[bk + _GY] = states.com[k, 0], states.com[k, 1]
        BW[bk + _VX], BW[bk + _VY] = states.com_vel[k, 0], states.com_vel[k, 1]
        BW[bk + _WW] = states.omega[k]
    _wind_waves_at(t, _Z, _1, ln.LN[_WAV] != 0.0, cs, ln)
    _loads(_Z, _1, md, ln)
    for k in range(n):
        bk = U(k) * U(_FB) * _L
        force[k, 0], force[k, 1] = BW[bk + _FX], BW[bk + _FY]
        torque[k] = BW[bk + _TQ]


@njit(cache=True, error_model="numpy")
def schedule_of(t, STG, MJ, PAR, q, qd, qdd):
    """:func:`schedule_case` on work arrays of its own (``Schedule.__call__``: no state kept
    between calls, so any thread may call it)."""
    n = q.shape[0]
    ln = _lanes(n, STG.shape[2], np.int64(0), np.int64(0), np.zeros(1, dtype=np.int64))
    cs = CaseArrays(MJ, np.zeros((1, 1)))
    load_case(PAR, STG, ln, np.int64(0))
    schedule_case(t, cs, ln, q, qd, qdd)


@njit(cache=True, error_model="numpy")
def loads_of(t, states, md, kmax, PAR, VAL, force, torque):
    """:func:`loads_case` on work arrays of its own (``Loads.evaluate``: no state kept
    between calls, so any thread may call it); ``PAR (1, C_SIZE)``, ``VAL (1, L)``."""
    n = md.body.shape[0]
    ln = _lanes(n, np.int64(1), np.int64(0), kmax, np.zeros(1, dtype=np.int64))
    STG = np.zeros((1, n, 1, 3))
    load_case(PAR, STG, ln, np.int64(0))
    loads_case(t, states, md, CaseArrays(np.zeros(n, dtype=np.int64), VAL), ln, force, torque)


@njit(cache=True, error_model="numpy")
def load_case(PAR, STG, ln, m):
    """Lane 0 of a case's work arrays from its packed case (``PAR (1, C_SIZE)``,
    ``STG (1, n, M, 3)``, :func:`pack_stages`; ``m`` radiation states, at rest)."""
    Y = np.zeros((1, 6 + m))
    live = m >= 0                 # True, typed bool (literals would compile second copies)
    _load_lane(_Z, np.int64(0), live, Y, Y, PAR, STG, ln, m)


class OneCase:
    """The packed inputs and work arrays of one case on the batch kernel (lane 0): what
    engine ``hmm``'s calls and every adapter's schedule and loads take
    (:func:`solve_case`, :func:`step_case`, :func:`kinematics_case`, :func:`dynamics_case`,
    :func:`schedule_case`, :func:`loads_case`) as ``md``, ``cs``, ``ln``, ``hy``."""

    def __init__(self, body, topo, hull, kmax, STG, MJ, PAR, VAL, AI, HT, AR, BR, CR, HP):
        n = body.shape[0]
        self.md = ModelArrays(body, topo, hull)
        self.cs = CaseArrays(MJ, VAL)
        self.hy = HydroArrays(AI, HT, AR, BR, CR, HP)
        self.ln = _lanes(n, STG.shape[2], AR.shape[0], kmax, np.zeros(1, dtype=np.int64))
        load_case(PAR, STG, self.ln, AR.shape[0])

    @classmethod
    def of(cls, body, topo, hull, kmax, schedule, par, values, hydro=None):
        """The one-case arrays of a model (``Model.packed``, ``kmax``), a schedule (None: no
        joint moves) and a packed case (``par (C_SIZE,)``, ``values (L,)``), with the
        hydrodynamics ``hydro = (AI, HT, AR, BR, CR, HP)`` (``hmm_core.compiled.batch.pack_hydro``;
        None: none)."""
        n = body.shape[0]
        if schedule is None:
            STG, MJ = np.zeros((1, n, 1, 3)), np.zeros(n, dtype=np.int64)
            STG[:, :, :, 1] = 1.0
        else:
            STG, MJ = pack_stages([schedule], n)
        if hydro is None:
            hydro = no_hydro()
        return cls(body, topo, hull, kmax, STG, MJ,
                   np.ascontiguousarray(par, dtype=float).reshape(1, -1),
                   np.ascontiguousarray(values, dtype=float).reshape(1, -1), *hydro)


# ---------------------------------------------------------------------- packing
def no_hydro():
    """The hydrodynamic arrays of a case without the option (N = 0 hulls, m = 0 states)."""
    return (np.zeros((0, 0)), np.zeros((0, 3)), np.zeros((0, 1)), np.zeros((0, 0)),
            np.zeros((0, 0)), np.zeros((1, 2)))


def pack_stages(schedules, n: int):
    """``(STG (B, n, M, 3), MJ (n,))``: every case's stages per joint, in schedule order
    (``schedules``: one ``hmm_core.loads.schedule.Schedule`` per case).

    A joint's angle is the sum of its stages in schedule order; slot ``j`` of
    joint ``i`` holds its ``j``-th stage ``(start, duration, delta)``. Unused
    slots hold ``(0, 1, 0)``, which add exactly 0 to ``q, q̇, q̈``, so every
    case sums exactly the terms ``Schedule.reference`` sums, in the same order.
    """
    per = []
    for sched in schedules:
        slots = [[] for _ in range(n)]
        for st in sched.stages:
            slots[st.joint].append((st.start, st.end - st.start, st.delta))
        per.append(slots)
    MJ = np.array([max(len(p[i]) for p in per) for i in range(n)], dtype=np.int64)
    M = max(1, int(MJ.max(initial=0)))
    STG = np.zeros((len(schedules), n, M, 3))
    STG[:, :, :, 1] = 1.0
    for b, slots in enumerate(per):
        for i, lst in enumerate(slots):
            for j, v in enumerate(lst):
                STG[b, i, j] = v
    return STG, MJ


def chunks(rows, workers: int = 0):
    """``(order, bounds)``: the cases sorted by decreasing row count (stable), cut into
    chunks of at most :data:`LANES`, at least one per worker when there are enough cases.

    Sorting keeps the cases of a chunk of similar length, so that the cases still running
    are a prefix of the chunk; worker ``w`` takes chunks ``w, w + workers, …``, which
    interleaves long and short chunks between the workers.
    """
    rows = np.asarray(rows)
    B = len(rows)
    workers = workers or get_num_threads()
    order = np.argsort(-rows, kind="stable").astype(np.int64)
    nch = max(-(-B // LANES), min(B, workers))
    bounds = np.linspace(0, B, nch + 1).round().astype(np.int64)
    return order, bounds
