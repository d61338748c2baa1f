"""What the established engines' adapters share: named array tables for their compiled calls,
and the compiled case (schedule, common loads, hydrodynamics) they run on the engine's own
kinematics.

Why tables. A compiled (numba) call pays for every argument it unboxes: about 0.2 µs for the
call and 0.08 µs per array on this machine's class of CPU, so a kernel with fifteen arrays
costs more than Pinocchio's ``rnea`` itself. Each adapter therefore hands its kernels one
``int64`` array, a :class:`Table`: one row ``[address, rows, cols]`` per named slot, declared
once as an :class:`enum.IntEnum` (:func:`slots`). A slot holds one of our preallocated
buffers, a packed array of the model or case, or a *native* array of the engine (MuJoCo's
``d.xpos``, Pinocchio's ``data.oMi`` storage), so a kernel reads the engine's poses and
writes its external forces in place. The table keeps a reference to every array (and to
the object that owns a native one), so no address outlives its memory.

The shared slots (:data:`CASE`) come first in every adapter's declaration, in this order, so
that the shared kernels of this module (:func:`case_schedule`, :func:`case_loads`,
:func:`base_solve`, :func:`case_aux_rate`) read them at the same positions in every
engine's table.
"""
from __future__ import annotations

import enum
import math

import numpy as np
from llvmlite import ir
from numba import carray, njit, types
from numba.extending import intrinsic

from hmm_core.problem import checks
from hmm_core.compiled import batchkernel as bk
from hmm_core.compiled.kernels import (band, hull_forces, hull_point, radiation_rate,
                                      stacked_mass_terms, wrench_at_com)
from hmm_core.compiled.linalg import cholesky_solve3
from hmm_core.loads.common import Loads


def _pointer_at(dtype):
    """An intrinsic ``address -> dtype*`` (the pointer at an integer address)."""
    def cast(typingctx, address):
        if not isinstance(address, types.Integer):
            return None
        sig = types.CPointer(dtype)(address)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(signature.return_type))
        return sig, codegen
    cast.__name__ = f"_{dtype}_at"
    return intrinsic(cast)


_f64_at = _pointer_at(types.float64)
_i64_at = _pointer_at(types.int64)


@intrinsic
def c_call2(typingctx, fn, a, b):
    """Call the C function ``void f(void*, void*)`` at address ``fn`` with the addresses
    ``a``, ``b`` (an engine library's entry point, taken at run time from a table: no
    address is compiled in, so the kernel stays cacheable)."""
    if not all(isinstance(x, types.Integer) for x in (fn, a, b)):
        return None
    sig = types.void(fn, a, b)

    def codegen(context, builder, signature, args):
        i8p = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [i8p, i8p])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], i8p), builder.inttoptr(args[2], i8p)])
        return context.get_dummy_value()
    return sig, codegen


@intrinsic
def c_call3(typingctx, fn, a, b, c):
    """Call the C function ``void f(void*, void*, void*)`` at address ``fn`` (see
    :func:`c_call2`)."""
    if not all(isinstance(x, types.Integer) for x in (fn, a, b, c)):
        return None
    sig = types.void(fn, a, b, c)

    def codegen(context, builder, signature, args):
        i8p = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [i8p, i8p, i8p])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(x, i8p) for x in args[1:]])
        return context.get_dummy_value()
    return sig, codegen


@njit(inline="always")
def f2(tab, s):
    """Slot ``s`` of a table as a 2-D float64 array (rows, cols)."""
    return carray(_f64_at(tab[s, 0]), (tab[s, 1], tab[s, 2]))


@njit(inline="always")
def f1(tab, s):
    """Slot ``s`` of a table as a flat float64 array (rows · cols)."""
    return carray(_f64_at(tab[s, 0]), (tab[s, 1] * tab[s, 2],))


@njit(inline="always")
def f2i(tab, s):
    """Slot ``s`` of a table as a 2-D int64 array (rows, cols)."""
    return carray(_i64_at(tab[s, 0]), (tab[s, 1], tab[s, 2]))


@njit(inline="always")
def i1(tab, s):
    """Slot ``s`` of a table as a flat int64 array."""
    return carray(_i64_at(tab[s, 0]), (tab[s, 1] * tab[s, 2],))


#: The shared slots, first in every adapter's table (shapes; n bodies, K hull vertices,
#: S stages, L wind samples, m radiation states):
#:
#: ==========  ===========  ==================================================================
#: BODY        (n, B_SIZE)  the model (hmm_core.compiled.layout)            } Model.packed
#: TOPO        (2n + 1,)    int: parents, hull offsets              }
#: HULL        (K, 2)       hull vertices, body frames              }
#: STAGES      (S, 4)       the joint schedule                      } System.packed_case
#: PAR         (C_SIZE,)    load switches and constants             }
#: VALUES      (L,)         the fluctuating wind series             }
#: QS QDS QDDS (n,)         the prescribed q, q̇, q̈ at the call's t (entry 0 unused)
#: ORIGIN …    (n, 2) …     the body states the engine's kinematics give (world): ORIGIN,
#:                          ANGLE, COM, COM_VEL, OMEGA
#: FORCE       (n, 2)       the loads: world force at each COM (N)
#: TORQUE      (n,)         the loads: torque about each COM (N·m)
#: LN BW TS    (…,)         the batch kernel's one-case work arrays (``batchkernel.OneCase``):
#: VT SP       (…,)           the schedule and the loads are the batch kernel's on lane 0
#: MJ VAL2     (n,), (1, L)   stage slots per joint, the wind series as a batch of one
#: CASES       (1,)           int: the case index of lane 0 (0)
#: HT          (N, 3)       the wet hulls ``[body, P_x, P_y]`` (BaseHydro.hulls_packed; N = 0
#:                          without the option), d = 3N their dofs
#: AI          (d, d)       their coupled A∞ ((0, 0) with the added mass off)
#: HP          (2 + 2d,)    the wave excitation (BaseHydro.packed)
#: CR AR BR    (d, m) …     the radiation state space (m = 0: none; A_r as kernels.band packs it)
#: PH UH AS GB (N, 2) …     per call: the hulls' points, velocities u (d,), a* (d,), the base
#: XH GW AL    …              Jacobian rows (d, 3), their loads and a work row (d,), α* (n,)
#: MAB         (6,)         per call: the base block of the added mass (upper triangle)
#: ==========  ===========  ==================================================================
CASE = ("BODY", "TOPO", "HULL", "STAGES", "PAR", "VALUES", "QS", "QDS", "QDDS", "ORIGIN",
        "ANGLE", "COM", "COM_VEL", "OMEGA", "FORCE", "TORQUE", "LN", "BW", "TS", "VT", "SP", "MJ",
        "VAL2", "CASES", "HT", "AI", "HP", "CR", "AR", "BR", "PH", "UH", "AS", "GB", "XH", "GW",
        "AL", "MAB")


def slots(name: str, own: tuple) -> type[enum.IntEnum]:
    """The slot declaration of an adapter: :data:`CASE`, then its own slots ``own``."""
    return enum.IntEnum(name, {s: i for i, s in enumerate(CASE + tuple(own))})


Case = slots("Case", ())


class Table:
    """Named array slots for the compiled calls of one engine instance.

    ``Table(Slots)`` for an :func:`slots` declaration; :meth:`put` stores an array
    (C-contiguous float64 or int64, 1-D or 2-D) in a slot, :meth:`new` allocates one.
    ``table.rows`` is what the kernels take.
    """

    def __init__(self, decl):
        self.decl = decl
        self.rows = np.zeros((len(decl), 3), dtype=np.int64)
        self._keep = [None] * len(decl)

    def put(self, slot, array, owner=None, shape=None):
        """Store ``array`` in ``slot`` (``owner``: the object whose memory it views, kept
        alive with it). ``shape`` (rows, cols) overrides the array's own."""
        a = array
        if not isinstance(a, np.ndarray) or a.dtype not in (np.float64, np.int64):
            raise TypeError(f"slot {self.decl(slot).name}: a float64 or int64 array expected")
        if not a.flags.c_contiguous and not (a.ndim == 1 and a.flags.f_contiguous):
            raise TypeError(f"slot {self.decl(slot).name}: a contiguous array expected")
        if shape is None:
            shape = (a.shape[0] if a.ndim else 1, a.shape[1] if a.ndim == 2 else 1)
            if a.ndim > 2:
                raise TypeError(f"slot {self.decl(slot).name}: at most 2-D")
        if int(np.prod(shape)) > a.size:
            raise ValueError(f"slot {self.decl(slot).name}: shape {shape} exceeds the array")
        if a.size == 0:               # an empty slot still gets a valid address
            a = np.zeros(1, dtype=a.dtype)
        self.rows[slot] = (a.ctypes.data, shape[0], shape[1])
        self._keep[slot] = (a, owner)
        return a

    def put_native(self, slot, address: int, shape, owner) -> None:
        """Store ``rows × cols`` float64 at ``address``, memory that ``owner`` (an engine's
        data object) holds and keeps in place for its lifetime."""
        self.rows[slot] = (int(address), shape[0], shape[1])
        self._keep[slot] = (None, owner)

    def new(self, slot, shape, dtype=np.float64):
        """A new zero array of ``shape`` in ``slot``."""
        return self.put(slot, np.zeros(shape, dtype=dtype))

    def get(self, slot) -> np.ndarray:
        """The array stored in ``slot``."""
        return self._keep[slot][0]


def lean_loads(system) -> bool:
    """True when the adapters may compute ``system``'s loads in their compiled call: the
    built-in :class:`hmm_core.loads.common.Loads` (a user's or a test's own loads object, with its
    own ``evaluate``, is called in Python instead)."""
    return type(system.loads) is Loads


def fill_case(table: Table, system) -> None:
    """The shared slots of ``table`` for ``system`` (built-in loads)."""
    S = Case
    model = system.model
    n = model.n
    body, topo, hull = model.packed
    stages, par, values = system.packed_case()
    table.put(S.BODY, np.ascontiguousarray(body))
    table.put(S.TOPO, np.ascontiguousarray(topo, dtype=np.int64))
    table.put(S.HULL, np.ascontiguousarray(hull, dtype=float).reshape(-1, 2))
    table.put(S.STAGES, np.ascontiguousarray(stages, dtype=float).reshape(-1, 4))
    table.put(S.PAR, np.ascontiguousarray(par, dtype=float))
    table.put(S.VALUES, np.ascontiguousarray(values, dtype=float))
    for s in (S.QS, S.QDS, S.QDDS, S.ANGLE, S.OMEGA, S.TORQUE):
        table.new(s, (n,))
    for s in (S.ORIGIN, S.COM, S.COM_VEL, S.FORCE):
        table.new(s, (n, 2))
    one = bk.OneCase.of(np.ascontiguousarray(body), np.ascontiguousarray(topo, dtype=np.int64),
                        np.ascontiguousarray(hull, dtype=float).reshape(-1, 2), model.kmax,
                        system.scenario.schedule, par, values)
    ln = one.ln
    for s, a in ((S.LN, ln.LN), (S.BW, ln.BW), (S.TS, ln.TS), (S.VT, ln.VT), (S.SP, ln.SP),
                 (S.MJ, one.cs.MJ), (S.VAL2, one.cs.VAL), (S.CASES, ln.cases)):
        table.put(s, a)
    hydro = system.loads.hydro
    N = 0 if hydro is None else len(hydro.hulls)
    d, m = 3 * N, 0 if hydro is None else hydro.aux_size
    if hydro is None:
        table.new(S.HT, (0, 3))
        table.new(S.AI, (0, 0))
        table.new(S.HP, (2,))
        table.new(S.CR, (0, 0))
        table.new(S.AR, (0, 1))
        table.new(S.BR, (0, 0))
    else:
        table.put(S.HT, np.ascontiguousarray(hydro.hulls_packed, dtype=float))
        table.put(S.AI, np.ascontiguousarray(hydro.added, dtype=float))
        table.put(S.HP, np.ascontiguousarray(hydro.packed(system.loads.switches.waves)))
        for s, a, shape in ((S.CR, hydro.C_r, (d, m)), (S.BR, hydro.B_r, (m, d))):
            table.put(s, np.ascontiguousarray(a, dtype=float).reshape(shape))
        table.put(S.AR, band(hydro.A_r))
    table.new(S.PH, (N, 2))
    for s in (S.UH, S.AS, S.XH, S.GW):
        table.new(s, (d,))
    table.new(S.GB, (d, 3))
    table.new(S.AL, (n,))
    table.new(S.MAB, (6,))


# ----------------------------------------------------------------- the shared compiled case
_CS = Case


# ------------------------------------------------- what every adapter's kinematics shares
#: one turn (rad)
TWO_PI = 2.0 * math.pi


@njit(cache=True, error_model="numpy")
def on_branch(wrapped, ref):
    """A body angle from an engine's rotation (``wrapped``, in (−π, π]: ``atan2`` of its
    rotation matrix), on the branch of ``ref`` (the sum of the model coordinates along the
    body's chain, which fixes the revolution count): the angle ``≡ wrapped (mod 2π)``
    nearest ``ref``. Every adapter unwraps its engine's angles with it."""
    return wrapped + TWO_PI * np.round((ref - wrapped) * (1.0 / TWO_PI))


@njit(cache=True, error_model="numpy")
def chain_angle(wrapped, path, k, coords):
    """:func:`on_branch` with ``ref = Σ_j path[k, j] coords[j]`` (``path``: which model
    coordinates turn body ``k``)."""
    ref = 0.0
    for j in range(path.shape[1]):
        ref += path[k, j] * coords[j]
    return on_branch(wrapped, ref)


@njit(cache=True, error_model="numpy")
def frame_state_into(k, frame, cb, vel, origin, com, com_vel, omega):
    """Body ``k``'s world state from its ``frame = (ox, oy, c, s)``: origin and rotation,
    the COM ``cb = (cbx, cby)`` in body axes, ``vel = (vx, vy, ω)``: the origin's velocity
    (world axes) and ``ω``: ``com = o + R c_b``, ``v_c = v_o + ω ẑ × (R c_b)``."""
    ox, oy, c, s = frame
    cbx, cby = cb
    vx, vy, w = vel
    rx = c * cbx - s * cby                              # COM − origin, world axes
    ry = s * cbx + c * cby
    origin[k, 0], origin[k, 1] = ox, oy
    com[k, 0], com[k, 1] = ox + rx, oy + ry
    omega[k] = w
    com_vel[k, 0] = vx - w * ry
    com_vel[k, 1] = vy + w * rx


@njit(cache=True, error_model="numpy")
def moment_about(torque, cx, cy, fx, fy, ox, oy):
    """The moment about ``(ox, oy)`` of a load applied at ``(cx, cy)``: the torque about
    the COM plus ``(c − o) × F``. Every adapter moves the loads to its engine's points
    with it."""
    return torque + (cx - ox) * fy - (cy - oy) * fx


@njit(cache=True, error_model="numpy")
def model_arrays(tab):
    """The model of a table as the batch kernel's :data:`hmm_core.compiled.batchkernel.ModelArrays`."""
    return bk.ModelArrays(f2(tab, _CS.BODY), i1(tab, _CS.TOPO), f2(tab, _CS.HULL))


@njit(cache=True, error_model="numpy")
def _case_arrays(tab):
    return bk.CaseArrays(i1(tab, _CS.MJ), f2(tab, _CS.VAL2))


@njit(cache=True, error_model="numpy")
def _lanes(tab):
    """The one-case lane arrays of a table (no radiation block: the schedule and the loads
    never read it, so LN stands in for it)."""
    return bk.Lanes(f1(tab, _CS.LN), f1(tab, _CS.BW), f1(tab, _CS.TS), f1(tab, _CS.VT),
                    f1(tab, _CS.SP), f1(tab, _CS.LN), i1(tab, _CS.CASES))


@njit(cache=True, error_model="numpy")
def case_schedule(t, tab):
    """The prescribed ``q, q̇, q̈`` at ``t`` into the QS, QDS, QDDS slots."""
    bk.schedule_case(t, _case_arrays(tab), _lanes(tab), f1(tab, _CS.QS), f1(tab, _CS.QDS),
                     f1(tab, _CS.QDDS))


@njit(cache=True, error_model="numpy")
def case_loads(t, y, tab):
    """The common loads on the body states in the state slots into FORCE and TORQUE, and,
    with the hydrodynamics (``len(y) > 6`` or BEM excitation), the base hull's radiation
    memory and wave excitation on body 1 (``y``: the full state ``[base, z]``)."""
    origin, angle, com = f2(tab, _CS.ORIGIN), f1(tab, _CS.ANGLE), f2(tab, _CS.COM)
    force, torque = f2(tab, _CS.FORCE), f1(tab, _CS.TORQUE)
    bk.loads_case(t, bk.BodyArrays(origin, angle, com, f2(tab, _CS.COM_VEL),
                                   f1(tab, _CS.OMEGA)),
                  model_arrays(tab), _case_arrays(tab), _lanes(tab), force, torque)
    if tab[_CS.HT, 1] > 0:
        _hull_loads(t, y, tab)


@njit(cache=True, error_model="numpy")
def _hull_loads(t, y, tab):
    """The wet hulls' loads on the engine's body states: their points, velocities (the
    radiation input, UH) and base Jacobian rows (GB); the radiation memory and the wave
    excitation; with the added mass ``−A∞ a*`` (a*: the hulls' accelerations at zero base
    acceleration, from the chain of hinges: ``Σ_i (α*_i ẑ × s_i − ω_i² s_i)``) and the base
    block ``Gᵀ A∞ G`` (MAB). The loads go to the hulls' bodies (FORCE, TORQUE)."""
    ht, ai = f2(tab, _CS.HT), f2(tab, _CS.AI)
    origin, angle, com = f2(tab, _CS.ORIGIN), f1(tab, _CS.ANGLE), f2(tab, _CS.COM)
    com_vel, omega = f2(tab, _CS.COM_VEL), f1(tab, _CS.OMEGA)
    force, torque = f2(tab, _CS.FORCE), f1(tab, _CS.TORQUE)
    ph, uh, ast, gb, xh = (f2(tab, _CS.PH), f1(tab, _CS.UH), f1(tab, _CS.AS), f2(tab, _CS.GB),
                           f1(tab, _CS.XH))
    N = ht.shape[0]
    for h in range(N):
        k = np.int64(ht[h, 0])
        px, py = hull_point((origin[k, 0], origin[k, 1], math.cos(angle[k]),
                             math.sin(angle[k])), (ht[h, 1], ht[h, 2]))
        ph[h, 0], ph[h, 1] = px, py
        w = omega[k]
        uh[3 * h] = com_vel[k, 0] - w * (py - com[k, 1])
        uh[3 * h + 1] = com_vel[k, 1] + w * (px - com[k, 0])
        uh[3 * h + 2] = w
        rx, ry = px - origin[0, 0], py - origin[0, 1]
        gb[3 * h, 0], gb[3 * h, 1], gb[3 * h, 2] = 1.0, 0.0, -ry
        gb[3 * h + 1, 0], gb[3 * h + 1, 1], gb[3 * h + 1, 2] = 0.0, 1.0, rx
        gb[3 * h + 2, 0], gb[3 * h + 2, 1], gb[3 * h + 2, 2] = 0.0, 0.0, 1.0
    hull_forces(t, (y, np.int64(6), np.int64(1)), f2(tab, _CS.CR), f1(tab, _CS.HP), xh)
    d = ai.shape[0]
    if d > 0:
        topo, qdds, al = i1(tab, _CS.TOPO), f1(tab, _CS.QDDS), f1(tab, _CS.AL)
        al[0] = 0.0
        for k in range(1, al.shape[0]):
            al[k] = al[topo[k]] + qdds[k]
        for h in range(N):
            k = np.int64(ht[h, 0])
            x, yy = ph[h, 0], ph[h, 1]
            ax, ay = 0.0, 0.0
            i = k
            while i >= 0:
                sx = x - origin[i, 0]
                sy = yy - origin[i, 1]
                w2 = omega[i] * omega[i]
                ax += -al[i] * sy - w2 * sx
                ay += al[i] * sx - w2 * sy
                x, yy = origin[i, 0], origin[i, 1]
                i = topo[i] if i > 0 else -1
            ast[3 * h], ast[3 * h + 1], ast[3 * h + 2] = ax, ay, al[k]
        for a in range(d):
            acc = 0.0
            for b in range(d):
                acc += ai[a, b] * ast[b]
            xh[a] -= acc
        (m00, m01, m02, m11, m12, m22), _w = stacked_mass_terms(ai, gb, ast)
        mab = f1(tab, _CS.MAB)
        mab[0], mab[1], mab[2], mab[3], mab[4], mab[5] = m00, m01, m02, m11, m12, m22
    for h in range(N):
        k = np.int64(ht[h, 0])
        fx, fy, tq = wrench_at_com((xh[3 * h], xh[3 * h + 1], xh[3 * h + 2]),
                                   (ph[h, 0], ph[h, 1]), (com[k, 0], com[k, 1]))
        force[k, 0] += fx
        force[k, 1] += fy
        torque[k] += tq


@njit(cache=True, error_model="numpy")
def hull_joint_torques(tab, a_b, out, o):
    """The joint torques' added-mass part that depends on the base acceleration ``a_b =
    (ẍ, ÿ, θ̈)``: ``out[o + j − 1] += Σ_hulls beyond joint j`` of the moment about hinge j of
    ``A∞ G a_b`` (the generalized force ``−Jᵀ A∞ G a_b`` moved to the left side), after
    :func:`_hull_loads` of the same call (joints in the model's listing order)."""
    ai = f2(tab, _CS.AI)
    d = ai.shape[0]
    if d == 0:
        return
    gb, ph, gw, ht = f2(tab, _CS.GB), f2(tab, _CS.PH), f1(tab, _CS.GW), f2(tab, _CS.HT)
    origin, topo = f2(tab, _CS.ORIGIN), i1(tab, _CS.TOPO)
    a0, a1, a2 = a_b
    for a in range(d):
        acc = 0.0
        for b in range(d):
            acc += ai[a, b] * (gb[b, 0] * a0 + gb[b, 1] * a1 + gb[b, 2] * a2)
        gw[a] = acc
    for h in range(ht.shape[0]):
        j = np.int64(ht[h, 0])
        gx, gy, gm = gw[3 * h], gw[3 * h + 1], gw[3 * h + 2]
        while j > 0:
            out[o + j - 1] += gm + (ph[h, 0] - origin[j, 0]) * gy - (ph[h, 1] - origin[j, 1]) * gx
            j = topo[j]


@njit(cache=True, error_model="numpy")
def case_aux_rate(y, tab, out):
    """The radiation states' rates ``ż = A_r z + B_r u`` of the full state ``y`` into
    ``out[6:]`` (nothing without radiation states)."""
    if y.shape[0] > 6:
        radiation_rate((y, np.int64(6), np.int64(1)), f2(tab, _CS.AR), f2(tab, _CS.BR),
                       f1(tab, _CS.UH), (out, np.int64(6), np.int64(1)))


@njit(cache=True, error_model="numpy")
def base_solve(Mbb, b, tab, out):
    """``out[:3] = (M_bb [+ M_add])⁻¹ b`` by Cholesky, given the upper triangle ``Mbb =
    (m00, m01, m02, m11, m12, m22)`` of the base block and the right side ``b = (b0, b1, b2)``
    (as ``hmm_core.compiled.linalg.cholesky_solve3``); ``M_add = Gᵀ A∞ G``, the hulls' added
    mass in base-origin coordinates (MAB, made by :func:`_hull_loads` of the same call, which
    put the rest, ``−A∞ a*``, into the loads: ``hmm_core.hydrodynamics.cummins.BaseHydro.
    added_mass_adapter``)."""
    m00, m01, m02, m11, m12, m22 = Mbb
    if tab[_CS.AI, 1] > 0:
        mab = f1(tab, _CS.MAB)
        m00 += mab[0]
        m01 += mab[1]
        m02 += mab[2]
        m11 += mab[3]
        m12 += mab[4]
        m22 += mab[5]
    out[0], out[1], out[2] = cholesky_solve3((m00, m01, m02, m11, m12, m22), b)


@njit(cache=True, error_model="numpy")
def state_fits(t, y, tab):
    """The public call's check, made inside its first compiled call: ``y`` has the full
    state's length ``6 + m`` (m radiation states, the AR slot's rows) and ``t`` is finite.
    False: the adapter checks the inputs in Python instead (:func:`checked_state`,
    ``checks.time``), which either converts them or raises the one-line error."""
    return y.shape[0] == 6 + tab[_CS.AR, 1] and math.isfinite(t)


def one_signature(fn, *args) -> None:
    """Compile (or load from the cache) the dispatcher ``fn`` for ``args`` (a float, writable
    C arrays), then forbid it any other: a call with another type (a read-only, strided or
    int array, a numpy scalar) raises ``TypeError`` at the call instead of compiling a new
    kernel, and the adapter takes its checked path. This is what lets a public call hand the
    caller's state straight to compiled code."""
    if not fn.signatures:
        fn(*args)
    fn.disable_compile()


@njit(cache=True, error_model="numpy")
def fill_state(base, aux, y, rest):
    """``y[:6] = base``, ``y[6:] = aux`` (``rest``: zeros, the memory at rest; ``aux`` not
    read), in one compiled call; False, and ``y`` untouched, unless ``base`` has 6 entries
    and ``aux`` the m = ``len(y) − 6`` of ``y``'s rest. The fast path of
    :func:`checked_state` (one signature: :func:`prepare_fill_state`)."""
    m = y.shape[0] - 6
    if base.shape[0] != 6 or (not rest and aux.shape[0] != m):
        return False
    for i in range(6):
        y[i] = base[i]
    for i in range(m):
        y[6 + i] = 0.0 if rest else aux[i]
    return True


def prepare_fill_state() -> None:
    """:func:`fill_state` compiled (or loaded) for writable float64 arrays and a bool, and
    for nothing else (:func:`one_signature`): an engine with radiation states calls this
    once."""
    z = np.zeros(6)
    one_signature(fill_state, z, z, np.zeros(7), True)


def checked_state(buffer, base_state, aux):
    """The full state ``[base (6), aux (m)]`` of a public call, checked once: the base state
    alone when ``buffer`` has no room for auxiliary states (m = 0), else copied into
    ``buffer`` (6 + m,) with ``aux`` (None: the memory at rest). Writable float64 arrays of
    the right lengths are copied by one compiled call (:func:`fill_state`); anything else is
    converted and checked here (the one-line errors of ``hmm_core.problem.checks``)."""
    if buffer.shape[0] == 6:
        return checks.base_state(base_state)
    try:
        if fill_state(base_state, base_state if aux is None else aux, buffer, aux is None):
            return buffer
    except TypeError:             # not writable float64 C arrays: converted below
        pass
    buffer[:6] = checks.base_state(base_state)
    buffer[6:] = 0.0 if aux is None else checks.float_array(
        aux, (buffer.shape[0] - 6,), "aux", "the loads' auxiliary states")
    return buffer
