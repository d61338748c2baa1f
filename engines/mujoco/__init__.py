"""Engines ``mujoco`` and ``mujoco-native``: the planar model as MJCF, loads through ``xfrc_applied``.

``mujoco`` (:class:`MuJoCoEngine`) answers the engine question (``accelerations``)
with MuJoCo's kinematics, mass matrix and bias forces; the common RK4
integrates it. ``mujoco-native`` (:class:`MuJoCoNativeEngine`) lets MuJoCo step
itself (``mj_step``, RK4), the loads and the prescription torques being set in
a control callback at every RK4 stage.

Conventions (the MJCF is documented in :mod:`engines.mujoco.mjcf`):

=====================  =======================================================================
coordinates            MuJoCo axes = the model's axes (docs/model.md §1) (x right, y up, z towards the viewer),
                       every hinge about +z, counter-clockwise positive
qpos / qvel / qacc     ``[x, y, θ]`` of body 1's frame origin (slides x, y, hinge z at the
                       base frame origin), then one hinge dof per MuJoCo joint in MJCF
                       depth-first order (:attr:`MuJoCoEngine.dof_joint` names the model
                       joint of each dof); ``qacc[0:3]`` is the engine's ``base_acc``
xfrc_applied           ``[Fx, Fy, 0, 0, 0, τz]`` per MuJoCo body, world axes, force at the COM
                       (``xipos``), torque about the COM: exactly the common loads' output
gravity                0 in MuJoCo; gravity is a common load (``(0, −m g)`` in ``xfrc_applied``)
massless bodies        no MuJoCo body; their hinge is copied into each nearest massive
                       descendant (one dof per copy, all prescribed alike, joint torque = sum
                       of the copies' generalized forces); loads on them (a hull) enter as
                       generalized forces on the dofs of their chain; a massless subtree
                       without mass is dropped and its torque is the moment of its own loads
point masses           ``Izz = 1e-6 · mass`` in MuJoCo, subtracted exactly (the rotational
                       Jacobian is constant in planar motion) from M and compensated in native
                       stepping through ``qfrc_applied``; likewise the hinge ``armature`` of a
                       body that carries several hinges (it keeps MuJoCo's forward dynamics
                       regular, where four hinges or two at one point make it singular)
hybrid solve           ``s = qfrc_smooth`` (= −bias + Jᵀ·xfrc, qfrc_applied = 0),
                       ``a_b = M_bb⁻¹ (s_b − M_bj q̈)``, ``τ = M_jb a_b + M_jj q̈ − s_j``
=====================  =======================================================================
"""
from __future__ import annotations

import contextlib
import math

import mujoco
import numpy as np
from numba import njit

from hmm_core.problem import checks
from hmm_core.hydrodynamics.cummins import added_mass_of, refuse_hydrodynamics
from hmm_core.problem.errors import SimulationError
from hmm_core.compiled.linalg import solve_spd3
from hmm_core.compiled.batchkernel import BodyArrays
from hmm_core.reference.integrate import Result, check_state, stopped
from hmm_core.compiled.layout import B_CX, B_CY, B_HX, B_HY
from hmm_core.loads.common import BodyStates

from engines.common import (Table, base_solve, c_call2, c_call3, case_aux_rate, case_loads,
                            case_schedule, checked_state, prepare_fill_state, f1, f2, f2i,
                            fill_case, i1, lean_loads, moment_about, on_branch, one_signature,
                            slots, state_fits, hull_joint_torques)

#: The table of the compiled calls (engines.common): the shared slots, then MuJoCo's own
#: ``d.qpos``, ``d.qvel`` (nv,), ``d.xmat`` (nbody, 9), ``d.xpos``, ``d.xipos`` (nbody, 3),
#: ``d.cvel`` (nbody, 6), ``d.subtree_com`` (nbody, 3), ``d.xfrc_applied`` (nbody, 6),
#: ``d.qfrc_smooth``, ``d.qfrc_applied`` (nv,); our MFULL (nv, nv) for ``mj_fullM``,
#: CFIX (nv, nv) the point-mass and armature terms removed from M, ACC (nv,) the solve's
#: accelerations, MI (nb,) model body per MuJoCo body 1…, CHAIN (nb, w) qpos entries of each
#: body's angle (−1 padded), SRC (nv − 3,) model joint per hinge dof, ROOT (1,) the root body;
#: the massless bodies (no MuJoCo body, parents first): ``d.xanchor`` (njnt, 3), AUXB (na, 4)
#: ``[model body, 0 merged | 1 dropped, MuJoCo joint, its dof]``, AUXCA / AUXCD (na, w) the
#: model joints ≥ 1 on its chain and their first dofs (−1 padded), EXTRA (nv,) the
#: generalized forces of their loads, DROPTQ (n − 1,) the torques of dropped bodies, SEFF (nv,)
#: ``qfrc_smooth + EXTRA``; CFN (4,) the addresses of MuJoCo's C entry points
#: ``mj_fwdPosition``, ``mj_fwdVelocity``, ``mj_fwdAcceleration``, ``mj_fullM`` and CPTR (3,)
#: those of the ``mjModel``, the ``mjData`` and MFULL (:func:`c_entry_points`; zeros when the
#: calls go through the Python bindings).
MjSlot = slots("MjSlot", ("QPOS", "QVEL", "XMAT", "XPOS", "XIPOS", "CVEL", "SUBCOM", "XFRC",
                          "QSMOOTH", "QAPPLIED", "XANCHOR", "MFULL", "CFIX", "ACC", "MI",
                          "CHAIN", "SRC", "ROOT", "AUXB", "AUXCA", "AUXCD", "EXTRA", "DROPTQ",
                          "SEFF", "CFN", "CPTR"))
_MJ_ARRAYS = (("QPOS", "qpos"), ("QVEL", "qvel"), ("XMAT", "xmat"), ("XPOS", "xpos"),
              ("XIPOS", "xipos"), ("CVEL", "cvel"), ("SUBCOM", "subtree_com"),
              ("XFRC", "xfrc_applied"), ("QSMOOTH", "qfrc_smooth"),
              ("QAPPLIED", "qfrc_applied"), ("XANCHOR", "xanchor"))

__all__ = ["MuJoCoEngine", "MuJoCoNativeEngine", "MJCFError", "mjcf_from_model"]


def __getattr__(name):
    # engines.mujoco.mjcf is imported lazily, so that ``python -m engines.mujoco.mjcf`` runs
    # the module once (as __main__) without a stale copy in sys.modules
    if name in ("MJCFError", "mjcf_from_model", "layout"):
        from . import mjcf
        return getattr(mjcf, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

# the native calls of one solve, bound once (module attribute lookups cost per call)
_fwd_position, _fwd_velocity = mujoco.mj_fwdPosition, mujoco.mj_fwdVelocity
_fwd_acceleration, _full_m = mujoco.mj_fwdAcceleration, mujoco.mj_fullM
_NONFINITE = object()     # marker: a stage produced non-finite forces
_BAD_WARNINGS = tuple(int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS,
                                       mujoco.mjtWarning.mjWARN_BADQVEL,
                                       mujoco.mjtWarning.mjWARN_BADQACC))


@contextlib.contextmanager
def _no_control_callback():
    """Suspend the process-wide ``mjcb_control`` (restored on exit, also on errors)."""
    prev = mujoco.get_mjcb_control()
    if prev is None:
        yield
        return
    mujoco.set_mjcb_control(None)
    try:
        yield
    finally:
        mujoco.set_mjcb_control(prev)


def _compile(xml: str):
    """``MjModel.from_xml_string`` with the global control callback suspended, exact COMs.

    (mujoco 4.0: while a Python ``mjcb_control`` is installed, compiling any model
    fails with "engine error: Python exception raised".) ``body_sameframe`` is cleared so
    that no COM offset is rounded to zero (found by the random-model tests).
    """
    with _no_control_callback():
        m = mujoco.MjModel.from_xml_string(xml)
    # The compiler marks a body whose COM lies within a small tolerance of its frame origin
    # (seen: 1e-8 m) as "same frame" and then places the COM at the origin: a COM 1e-8 m off
    # a hinge loses its moment. Every body is computed with its exact COM offset instead.
    m.body_sameframe[:] = 0
    return m


#: the C prototypes the compiled calls rely on (checked against the installed mujoco.h)
_PROTOTYPES = {
    "mj_fwdPosition": "MJAPI void mj_fwdPosition(const mjModel* m, mjData* d);",
    "mj_fwdVelocity": "MJAPI void mj_fwdVelocity(const mjModel* m, mjData* d);",
    "mj_fwdAcceleration": "MJAPI void mj_fwdAcceleration(const mjModel* m, mjData* d);",
    "mj_fullM": "MJAPI void mj_fullM(const mjModel* m, const mjData* d, mjtNum* dst);",
}
_ENTRY = []        # [addresses or None, why not], filled once


def c_entry_points():
    """``(addresses (4,) int64 or None, reason)``: the C entry points of the four native
    calls in the libmujoco that the Python bindings load (so that one compiled call can make
    them without the bindings' per-call cost), after checking their prototypes in the
    installed ``mujoco.h``. None (with the reason) when the library or the header is not
    found or a prototype differs: the adapter then calls through the bindings."""
    if _ENTRY:
        return _ENTRY[0]
    import ctypes
    import glob
    import os

    here = os.path.dirname(mujoco.__file__)
    libs = sorted(glob.glob(os.path.join(here, "libmujoco.so*"))
                  + glob.glob(os.path.join(here, "libmujoco*.dylib")))
    header = os.path.join(here, "include", "mujoco", "mujoco.h")
    result = (None, "")
    if not libs or not os.path.exists(header):
        result = (None, "libmujoco or mujoco.h not found beside the bindings")
    else:
        with open(header, encoding="utf-8", errors="replace") as fh:
            text = " ".join(fh.read().split())
        missing = [n for n, proto in _PROTOTYPES.items() if " ".join(proto.split()) not in text]
        if missing:
            result = (None, "mujoco.h declares " + ", ".join(missing) + " differently")
        else:
            try:
                lib = ctypes.CDLL(libs[0])
                addr = np.array([ctypes.cast(getattr(lib, n), ctypes.c_void_p).value
                                 for n in _PROTOTYPES], dtype=np.int64)
                result = (addr, "")
            except (OSError, AttributeError) as exc:
                result = (None, f"libmujoco could not be loaded: {exc}")
    _ENTRY.append(result)
    return result


class MuJoCoEngine:
    """Engine ``mujoco``: MuJoCo kinematics and dynamics, the hybrid (prescribed-joint) solve.

    Parameters
    ----------
    system : hmm_core.System

    Attributes
    ----------
    xml : str            the MJCF the engine compiled (``mjcf_from_model(system.model)``)
    mj_model : mujoco.MjModel
    mj_data : mujoco.MjData   reused by every per-call evaluation
    dof_joint : (nv − 3,) int  model body index whose joint each hinge dof (3 …) realises
    """

    name = "mujoco"

    def __init__(self, system):
        from .mjcf import MJCFError, layout, mjcf_from_model

        self.system = system
        self.model = system.model
        self.schedule = system.scenario.schedule
        self.loads = system.loads
        self._hydro = added_mass_of(system.loads)
        model = self.model
        n = model.n
        self.layout = lay = layout(model)
        self.xml = mjcf_from_model(model, timestep=system.scenario.dt)
        try:
            m = self.mj_model = _compile(self.xml)
        except ValueError as exc:      # MuJoCo's compiler error: several lines of XML context
            from hmm_core.problem.errors import InputError

            raise InputError(model.source, None, "a model MuJoCo can compile", message="MuJoCo "
                             "cannot compile the model generated from this file: "
                             + " ".join(str(exc).split())[:200]) from None
        m.opt.timestep = system.scenario.dt
        m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
        self.mj_data = d = mujoco.MjData(m)
        nv = m.nv
        if m.nq != nv:
            raise MJCFError("internal: expected one qpos per dof")
        self.nv = nv

        # --- MuJoCo bodies <-> model bodies
        self._bid = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, mb.name)
                              for mb in lay.bodies], dtype=int)
        self._mi = np.array([mb.model_index for mb in lay.bodies], dtype=int)
        # --- dofs <-> model joints
        names = lay.base_joint_names()
        for i, nm in enumerate(names):
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, nm)
            assert m.jnt_dofadr[j] == i and m.jnt_qposadr[j] == i
        src = np.zeros(nv - 3, dtype=int)
        self._first_dof = {}                      # model joint -> its first dof
        self._mj_joint_of = {}                    # model joint -> MuJoCo joint id of that dof
        for mb in lay.bodies:
            for jt in mb.joints:
                j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, jt.name)
                dof = int(m.jnt_dofadr[j])
                assert m.jnt_qposadr[j] == dof and dof >= 3
                src[dof - 3] = jt.model_joint
                if jt.model_joint not in self._first_dof:
                    self._first_dof[jt.model_joint] = dof
                    self._mj_joint_of[jt.model_joint] = j
        self.dof_joint = src
        # torque of model joint k = sum of the generalized forces of its dofs
        S = np.zeros((n - 1, nv - 3))
        S[src - 1, np.arange(nv - 3)] = 1.0
        self._S = S
        # unwrapping reference for the body angles: θ + Σ hinge qpos along the chain
        A = np.zeros((len(lay.bodies), nv))
        row = {}
        for r, mb in enumerate(lay.bodies):
            if mb.model_index == 0:
                A[r, 2] = 1.0
            else:
                A[r] = A[row[mb.parent]]
                for jt in mb.joints:
                    A[r, m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, jt.name)]] = 1.0
            row[mb.model_index] = r
        self._root = int(m.body_rootid[self._bid[0]])
        # --- point masses: constant rotational inertia to remove from M
        C = np.zeros((nv, nv))
        if any(mb.izz_extra for mb in lay.bodies):
            mujoco.mj_fwdPosition(m, d)          # (mj_forward would run a global callback)
            jacr = np.zeros((3, nv))
            for mb, b in zip(lay.bodies, self._bid):
                if mb.izz_extra:
                    mujoco.mj_jacBody(m, d, None, jacr, int(b))
                    u = np.round(jacr[2])
                    C += mb.izz_extra * np.outer(u, u)
        # --- armature (bodies with several hinges, see mjcf): not physical, removed from M
        C[np.diag_indices(nv)] += m.dof_armature
        self._C = C if C.any() else None
        # --- bodies without a MuJoCo body (massless): merged ones and dropped ones
        bodies = model.bodies
        self._aux = sorted(lay.merged + lay.dropped)
        self._dropped = list(lay.dropped)
        self._chain_dofs = {}      # aux body -> [(model joint a, dof)] of its chain (a ≥ 1)
        for k in self._aux:
            chain = []
            a = k
            while a > 0:
                if a in self._first_dof:
                    chain.append((a, self._first_dof[a]))
                a = bodies[a].parent
            self._chain_dofs[k] = chain
        self._subtree = {k: model.subtree(k) for k in self._dropped}
        self._hinge = [(float(b.hinge[0]), float(b.hinge[1])) for b in bodies]
        self._com_local = [(float(b.com[0]), float(b.com[1])) for b in bodies]
        self._parent = [b.parent for b in bodies]
        # --- buffers
        self._M = np.zeros((nv, nv))
        self._acc = np.zeros(nv)
        self._mi_list = self._mi.tolist()
        self._chain_qpos = [np.flatnonzero(row).tolist() for row in A]
        width = max(1, max(len(c) for c in self._chain_qpos))
        self._chain_qpos_arr = np.full((len(self._chain_qpos), width), -1, dtype=np.int64)
        for r, c in enumerate(self._chain_qpos):
            self._chain_qpos_arr[r, :len(c)] = c
        self._mi = np.ascontiguousarray(self._mi, dtype=np.int64)
        assert np.array_equal(self._bid, np.arange(1, len(lay.bodies) + 1))
        #: the compiled calls for the built-in loads (loads of one's own: the general path)
        self.lean = lean_loads(system)
        self._m = int(getattr(system.loads, "aux_size", 0))
        if self._m:                  # radiation states: their compiled copy-in
            prepare_fill_state()
        self._y = np.zeros(6 + self._m)
        self._nout = n + 2
        #: the four native calls made from the compiled call itself (MuJoCo's C entry
        #: points, :func:`c_entry_points`), else through the Python bindings
        self.direct = self.lean and c_entry_points()[0] is not None
        if self.lean:
            self._tab = self._table(d, self._M)       # keeps every array of the table alive
            self._rows = self._tab.rows
            if self.direct:                           # the public call's fast path
                one_signature(_solve_direct, 0.0, self._y, self._rows,
                              np.zeros(self._nout), 0)
        else:
            self.accelerations = self._accelerations_general
            self.rate_into = None

    def _table(self, d, M) -> Table:
        """The compiled calls' table (:data:`MjSlot`) on the MjData ``d``, ``M`` (nv, nv) the
        buffer of its ``mj_fullM``."""
        S = MjSlot
        tab = Table(S)
        fill_case(tab, self.system)
        for slot, attr in _MJ_ARRAYS:
            a = getattr(d, attr)
            if a.dtype != np.float64 or not a.flags.c_contiguous:
                raise RuntimeError(f"engine mujoco: d.{attr} of this mujoco "
                                   f"({mujoco.__version__}) is not a contiguous float64 array")
            tab.put(S[slot], a, owner=d, shape=(a.shape[0], a.shape[1] if a.ndim == 2 else 1))
        tab.put(S.MFULL, M)
        tab.put(S.CFIX, np.zeros((self.nv, self.nv)) if self._C is None
                else np.ascontiguousarray(self._C))
        tab.new(S.ACC, (self.nv,))
        tab.put(S.MI, self._mi)
        tab.put(S.CHAIN, self._chain_qpos_arr)
        tab.put(S.SRC, np.ascontiguousarray(self.dof_joint, dtype=np.int64))
        tab.put(S.ROOT, np.array([self._root], dtype=np.int64))
        aux = self._aux
        width = max([1] + [len(self._chain_dofs[k]) for k in aux])
        auxb = np.full((len(aux), 4), -1, dtype=np.int64)
        ca = np.full((len(aux), width), -1, dtype=np.int64)
        cd = np.full((len(aux), width), -1, dtype=np.int64)
        for r, k in enumerate(aux):
            merged = k in self._first_dof
            auxb[r] = (k, 0 if merged else 1, self._mj_joint_of.get(k, -1),
                       self._first_dof.get(k, -1))
            for c, (a, dof) in enumerate(self._chain_dofs[k]):
                ca[r, c], cd[r, c] = a, dof
        tab.put(S.AUXB, auxb.reshape(len(aux), 4))
        tab.put(S.AUXCA, ca)
        tab.put(S.AUXCD, cd)
        tab.new(S.EXTRA, (self.nv,))
        tab.new(S.DROPTQ, (max(self.model.n - 1, 1),))
        tab.new(S.SEFF, (self.nv,))
        addr, _ = c_entry_points()
        tab.put(S.CFN, np.zeros(4, dtype=np.int64) if addr is None else addr.copy())
        tab.put(S.CPTR, np.array([self.mj_model._address, d._address, M.ctypes.data],
                                 dtype=np.int64))
        return tab

    # ------------------------------------------------------------------ state setting
    def _set_state(self, d, base_state, q, qd):
        base_state = checks.base_state(base_state)
        src = self.dof_joint
        d.qpos[:3] = base_state[:3]
        d.qpos[3:] = q[src]
        d.qvel[:3] = base_state[3:6]
        d.qvel[3:] = qd[src]

    def _forward_pv(self, d):
        """Position and velocity stages (kinematics, COM, mass matrix, cvel, bias forces)."""
        d.qfrc_applied[:] = 0.0
        mujoco.mj_fwdPosition(self.mj_model, d)
        mujoco.mj_fwdVelocity(self.mj_model, d)

    # ------------------------------------------------------------------ body states
    def _states(self, d, q, qd) -> BodyStates:
        """Body states from MuJoCo's kinematics (``xpos``, ``xmat``, ``xipos``, ``cvel``).

        Angles come from ``xmat`` (``atan2``), unwrapped to the branch of
        ``θ + Σ q`` along the chain so that they equal the model's angles, not
        their value modulo 2π. (Plain Python floats: for a handful of bodies
        The loop over the MuJoCo bodies is compiled (:func:`_body_states`).
        """
        origin, angle, com, com_vel, omega = _body_states(
            (d.xmat, d.xpos, d.xipos, d.cvel), d.subtree_com[self._root], d.qpos, self._mi,
            self._chain_qpos_arr, self.model.n)
        if self._aux:
            self._aux_states(d, q, qd, origin, angle, com, com_vel, omega)
        return BodyStates(origin=origin, angle=angle, com=com, com_vel=com_vel, omega=omega)

    def _aux_states(self, d, q, qd, origin, angle, com, com_vel, omega):
        """States of the massless bodies (no MuJoCo body), parents first."""
        for k in self._aux:
            p = self._parent[k]
            ap = angle[p]
            if k in self._first_dof:              # merged: its hinge is a MuJoCo joint
                ox, oy = d.xanchor[self._mj_joint_of[k], :2].tolist()
                dof = self._first_dof[k]
                qk, qdk = float(d.qpos[dof]), float(d.qvel[dof])
            else:                                 # dropped: placed by the schedule
                hx, hy = self._hinge[k]
                cp, sp = math.cos(ap), math.sin(ap)
                ox = origin[p][0] + cp * hx - sp * hy
                oy = origin[p][1] + sp * hx + cp * hy
                qk, qdk = float(q[k]), float(qd[k])
            ak = ap + qk
            wp = omega[p]
            wk = wp + qdk
            cpx, cpy = com[p]
            vpx, vpy = com_vel[p]
            vox = vpx - wp * (oy - cpy)           # the parent's point at the hinge
            voy = vpy + wp * (ox - cpx)
            lx, ly = self._com_local[k]
            ck, sk = math.cos(ak), math.sin(ak)
            cx = ox + ck * lx - sk * ly
            cy = oy + sk * lx + ck * ly
            origin[k] = [ox, oy]
            angle[k] = ak
            omega[k] = wk
            com[k] = [cx, cy]
            com_vel[k] = [vox - wk * (cy - oy), voy + wk * (cx - ox)]

    # ------------------------------------------------------------------ the hybrid solve
    def _solve(self, t, d, q, qd, qdd, aux=None):
        """Hybrid dynamics on ``d`` (position and velocity stages done, qfrc_applied = 0).

        Returns ``(acc (nv,), tau_mj (nv − 3,), extra (nv,) or None, joint_torques (n − 1,),
        states)``; leaves ``xfrc_applied`` set to the loads. ``aux``: the loads' auxiliary
        states (the base hull's radiation memory; None: at rest).
        """
        m = self.mj_model
        states = self._states(d, q, qd)
        force, torque = (self.loads.evaluate(t, states) if aux is None
                         else self.loads.evaluate(t, states, aux))
        T_add = None
        if self._hydro is not None:               # the hulls' added mass (cummins): −A∞ a*
            M_add, T_add = self._hydro.added_mass_adapter(states, qdd, self._parent, force,
                                                          torque)
        mi = self._mi
        xf = d.xfrc_applied
        xf[1:, 0:2] = force[mi]
        xf[1:, 5] = torque[mi]
        mujoco.mj_fwdAcceleration(m, d)           # qfrc_smooth = −bias + Jᵀ xfrc (+ 0 applied)
        s = d.qfrc_smooth.copy()
        extra = None
        tq_drop = None
        if self._aux:
            extra, tq_drop = self._aux_forces(states, force, torque)
            if extra is not None:
                s += extra
        M = self._M
        mujoco.mj_fullM(m, d, M)
        if self._C is not None:
            M -= self._C
        acc = self._acc
        acc[3:] = qdd[self.dof_joint]
        rhs = s[:3] - M[:3, 3:] @ acc[3:]
        if self._hydro is None:
            acc[:3] = solve_spd3(M[:3, :3], rhs)
        else:
            acc[:3] = solve_spd3(M[:3, :3] + M_add, rhs)
        tau_mj = M[3:] @ acc - s[3:]
        tau = self._S @ tau_mj
        if tq_drop is not None:
            tau += tq_drop
        if T_add is not None:
            tau += T_add @ acc[:3]
        return acc.copy(), tau_mj, extra, tau, states

    def _aux_forces(self, states, force, torque):
        """Generalized forces of the loads on massless bodies, torques of dropped bodies."""
        extra = None
        org = states.origin
        com = states.com
        for k in self._aux:
            fx, fy = force[k]
            tz = torque[k]
            if fx == 0.0 and fy == 0.0 and tz == 0.0:
                continue
            if extra is None:
                extra = np.zeros(self.nv)
            c = com[k]
            extra[0] += fx
            extra[1] += fy
            extra[2] += tz + (c[0] - org[0, 0]) * fy - (c[1] - org[0, 1]) * fx
            for a, dof in self._chain_dofs[k]:
                extra[dof] += tz + (c[0] - org[a, 0]) * fy - (c[1] - org[a, 1]) * fx
        tq = None
        if self._dropped:
            tq = np.zeros(self.model.n - 1)
            for k in self._dropped:
                o = org[k]
                sub = self._subtree[k]
                f = force[sub]
                tq[k - 1] = -float(np.sum(torque[sub] + (com[sub, 0] - o[0]) * f[:, 1]
                                          - (com[sub, 1] - o[1]) * f[:, 0]))
        return extra, tq

    # ------------------------------------------------------------------ public API
    def accelerations(self, t: float, base_state, aux=None):
        """``(base_acc (3,), joint_torques (n−1,))`` in m/s², rad/s² and N·m (engine contract;
        ``aux``: the loads' auxiliary states, None: at rest).

        The inputs are checked here, once; then :meth:`_evaluate` (three compiled calls
        around ``mj_fwdPosition``, ``mj_fwdVelocity``, ``mj_fwdAcceleration``, ``mj_fullM``)."""
        out = np.empty(self._nout)
        if self.direct:                            # one compiled call, MuJoCo's C inside
            # a float t and a writable float64 state of the full length go straight in
            # (the length and t's finiteness are checked there: engines.common.state_fits)
            try:
                if aux is None and type(t) is float and _solve_direct(t, base_state,
                                                                      self._rows, out, 0):
                    return out[:3], out[3:]
            except TypeError:                  # not a writable float64 C array
                pass
        y = checked_state(self._y, base_state, aux)
        self._evaluate(checks.time(t), y, out, 0)
        return out[:3], out[3:]

    def _evaluate(self, t, y, out, rate):
        """One solve on the per-call MjData, unchecked (``y`` the full state (6 + m,)):
        ``rate = 0``: ``out`` ← ``[base_acc, joint_torques]``; ``rate = 1``: ``out`` ←
        ``[ẋ, ẏ, θ̇, base_acc, aux rates]``."""
        if self.direct:
            _solve_direct(t, y, self._rows, out, rate)
            return
        m, d, rows = self.mj_model, self.mj_data, self._rows
        _configure(t, y, rows)
        _fwd_position(m, d)
        _fwd_velocity(m, d)
        _states_loads_xfrc(t, y, rows)
        _fwd_acceleration(m, d)
        _full_m(m, d, self._M)
        _hybrid(y, rows, out, rate)

    def rate_into(self, t, y, dy):
        """The common RK4's right side, unchecked (``hmm_core.reference.integrate``): ``dy`` ←
        ``[ẋ, ẏ, θ̇, base_acc, aux rates]`` of the full state ``y`` at ``t``."""
        self._evaluate(t, y, dy, 1)

    def native_calls(self, compiled: bool = False):
        """For speed experiments (``validation/bench.py``): a zero-argument call of the raw
        MuJoCo calls one :meth:`accelerations` makes (``mj_fwdPosition``,
        ``mj_fwdVelocity``, ``mj_fwdAcceleration``, ``mj_fullM``) on the per-call MjData,
        through the Python bindings; ``compiled=True``: the same four C calls made from one
        compiled call, as the adapter makes them (None when it calls through the bindings)."""
        if compiled:
            if not self.direct:
                return None
            rows = self._rows
            return lambda: _native_direct(rows)
        m, d, M = self.mj_model, self.mj_data, self._M
        pos, vel, acc, full = (mujoco.mj_fwdPosition, mujoco.mj_fwdVelocity,
                               mujoco.mj_fwdAcceleration, mujoco.mj_fullM)

        def call():
            pos(m, d)
            vel(m, d)
            acc(m, d)
            full(m, d, M)
        return call

    def _accelerations_general(self, t: float, base_state, aux=None):
        """The same answer with loads of one's own or massless bodies: states and loads in
        Python (:meth:`_solve`)."""
        t = checks.time(t)
        q, qd, qdd = self.schedule(t)
        d = self.mj_data
        self._set_state(d, base_state, q, qd)
        self._forward_pv(d)
        acc, _, _, tau, _ = self._solve(t, d, q, qd, qdd, aux)
        return acc[:3], tau

    def body_states(self, t: float, base_state) -> BodyStates:
        """The :class:`BodyStates` this engine hands to the loads at ``(t, base_state)``."""
        if self.lean:
            self.accelerations(t, base_state)      # the compiled call fills the state slots
            tab, S = self._tab, MjSlot
            return BodyStates(origin=tab.get(S.ORIGIN).copy(), angle=tab.get(S.ANGLE).copy(),
                              com=tab.get(S.COM).copy(), com_vel=tab.get(S.COM_VEL).copy(),
                              omega=tab.get(S.OMEGA).copy())
        q, qd, _ = self.schedule(t)
        d = self.mj_data
        self._set_state(d, base_state, q, qd)
        self._forward_pv(d)
        return self._states(d, q, qd)

    def generalized_forces(self, t: float, base_state):
        """``(acc (nv,), qfrc_applied (nv,))``: the accelerations of the hybrid solve and the
        ``qfrc_applied`` (joint torques per dof, plus the massless and point-mass terms) with
        which MuJoCo's forward dynamics, given the loads in ``xfrc_applied``, must reproduce them."""
        q, qd, qdd = self.schedule(t)
        d = self.mj_data
        self._set_state(d, base_state, q, qd)
        self._forward_pv(d)
        acc, tau_mj, extra, _, _ = self._solve(t, d, q, qd, qdd)
        return acc, self._applied(acc, tau_mj, extra)

    def _applied(self, acc, tau_mj, extra):
        f = np.zeros(self.nv) if extra is None else extra.copy()
        if self._C is not None:
            f += self._C @ acc
        f[3:] += tau_mj
        return f

    def roundtrip(self, t: float, base_state):
        """Forward check: ``mj_forward`` with ``qfrc_applied`` from the hybrid solve and the
        loads in ``xfrc_applied``. Returns ``(qacc of mj_forward, [a_b; q̈] of the solve)``, (nv,)."""
        acc, f = self.generalized_forces(t, base_state)
        d = self.mj_data
        d.qfrc_applied[:] = f
        with _no_control_callback():         # someone else's callback must not alter the check
            mujoco.mj_forward(self.mj_model, d)
        qacc = d.qacc.copy()
        d.qfrc_applied[:] = 0.0
        return qacc, acc


class MuJoCoNativeEngine(MuJoCoEngine):
    """Engine ``mujoco-native``: MuJoCo steps itself (``mj_step``, RK4 at the scenario's ``dt``).

    At every RK4 stage the control callback (``mujoco.set_mjcb_control``; the
    callback is global to the process, it is installed for the run only and the
    previous one restored, also on errors) takes ``d.time`` (in mujoco 4.0 it is
    the stage time: ``t``, ``t + h/2``, ``t + h/2``, ``t + h``), the stage's
    ``qpos``/``qvel``, sets the loads in ``xfrc_applied`` and the torques that
    give the prescribed ``q̈(d.time)`` in ``qfrc_applied``. MuJoCo integrates the
    joints too; with ``reset_joints=True`` (default) their ``qpos``/``qvel`` are
    set back to the exact schedule after every step, and ``d.time`` to
    ``step · dt``, so the joints cannot drift (without the reset they drift only
    by RK4's error on ``∫∫ q̈``). Rows are evaluated at the stepped state.

    ``accelerations`` is inherited from :class:`MuJoCoEngine`.
    """

    name = "mujoco-native"

    def __init__(self, system, reset_joints: bool = True):
        refuse_hydrodynamics(system, "mujoco-native", (
            "MuJoCo's own stepping has no full 3x3 added mass (dof_armature is diagonal) "
            "and no radiation memory states; engine mujoco solves the same model per call"))
        super().__init__(system)
        self.reset_joints = bool(reset_joints)
        self.step_data = mujoco.MjData(self.mj_model)
        if self.lean:
            self._step_M = np.zeros((self.nv, self.nv))
            self._step_tab = self._table(self.step_data, self._step_M)
            self._step_rows = self._step_tab.rows
            self._stage = self._stage_lean

    def _stage(self, d):
        t = d.time
        q, qd, qdd = self.schedule(t)
        d.qfrc_applied[:] = 0.0
        acc, tau_mj, extra, _, _ = self._solve(t, d, q, qd, qdd)
        d.qfrc_applied[:] = self._applied(acc, tau_mj, extra)

    def _stage_lean(self, d):
        """One RK4 stage's controls on the stepping MjData (positions and velocities done by
        ``mj_step``): the loads into ``xfrc_applied``, the hybrid solve, and the torques that
        give the prescribed ``q̈`` into ``qfrc_applied`` (three compiled calls)."""
        t = d.time
        rows = self._step_rows
        if self.direct:
            return _stage_direct(t, self._y, rows)
        _stage_loads(t, self._y, rows)
        mujoco.mj_fwdAcceleration(self.mj_model, d)
        mujoco.mj_fullM(self.mj_model, d, self._step_M)
        return _stage_applied(self._y, rows)

    def _row(self, t, d):
        """Torques at the stepped state (MuJoCo's qpos/qvel, on the per-call MjData)."""
        if self.lean and self.reset_joints:    # the joints are on the schedule: one solve
            y = np.concatenate((d.qpos[:3], d.qvel[:3]))
            out = np.empty(self.model.n + 2)
            self._evaluate(t, y, out, 0)
            return out[:3], out[3:]
        e = self.mj_data
        e.qpos[:] = d.qpos
        e.qvel[:] = d.qvel
        q, qd, qdd = self.schedule(t)
        self._forward_pv(e)
        acc, _, _, tau, _ = self._solve(t, e, q, qd, qdd)
        return acc[:3], tau

    def step(self, t: float, base_state, h: float):
        """The base state after one ``mj_step`` of ``h`` from ``(t, base_state)`` (6,).

        The joints start on the schedule at ``t``; the control callback drives the
        four RK4 stages as in :meth:`simulate` and is restored afterwards.
        """
        m, d = self.mj_model, self.step_data
        t = checks.time(t)
        q, qd, _ = self.schedule(t)
        self._set_state(d, base_state, q, qd)
        d.time = t
        prev = mujoco.get_mjcb_control()

        def control(mm, dd):
            if dd is d:
                self._stage(dd)
            elif prev is not None:
                prev(mm, dd)

        dt0 = m.opt.timestep
        m.opt.timestep = float(h)
        mujoco.set_mjcb_control(control)
        try:
            mujoco.mj_step(m, d)
        finally:
            mujoco.set_mjcb_control(prev)
            m.opt.timestep = dt0
        return np.concatenate((d.qpos[:3], d.qvel[:3]))

    def simulate(self, progress=None, initial_state=None) -> Result:
        """Step the scenario with ``mj_step``; the same :class:`hmm_core.Result` as the common RK4.

        Raises
        ------
        SimulationError
            Non-finite or runaway base state (``hmm_core.reference.integrate.RUNAWAY``), or a
            MuJoCo bad-state warning; ``partial`` holds the rows so far.
        Any exception of the loads is re-raised as it is.
        """
        system = self.system
        sc = system.scenario
        m, d = self.mj_model, self.step_data
        dt = sc.dt
        k = sc.steps_per_output
        rows = sc.n_rows
        sched = self.schedule
        src = self.dof_joint
        y0 = checks.base_state(system.initial_base_state if initial_state is None
                               else initial_state, "initial_state").copy()
        mujoco.mj_resetData(m, d)
        q0, qd0, _ = sched(0.0)
        self._set_state(d, y0, q0, qd0)
        d.time = 0.0
        res = Result(system.model.names, engine=self.name, scenario=sc.name, capacity=rows)
        failure = []        # an exception of the loads, or _NONFINITE

        prev = mujoco.get_mjcb_control()

        def control(mm, dd):
            if dd is not d:                      # someone else's model: not ours to drive
                if prev is not None:
                    prev(mm, dd)
                return
            if failure:
                dd.qfrc_applied[:] = 0.0
                dd.xfrc_applied[:] = 0.0
                return
            try:
                finite = self._stage(dd)
            except BaseException as exc:         # re-raised after mj_step returns
                failure.append(exc)
            else:
                # keep non-finite forces away from MuJoCo: it would warn, write
                # MUJOCO_LOG.TXT and silently reset the state (the lean stage checks them
                # itself and says whether they are finite)
                if finite is None:
                    finite = (np.isfinite(dd.qfrc_applied).all()
                              and np.isfinite(dd.xfrc_applied).all())
                if not finite:
                    failure.append(_NONFINITE)
            if failure:
                dd.qfrc_applied[:] = 0.0
                dd.xfrc_applied[:] = 0.0

        wn = d.warning.number                    # a view: MuJoCo's warning counters
        w0, w1, w2 = _BAD_WARNINGS
        warn_sum = int(wn[w0]) + int(wn[w1]) + int(wn[w2])
        lean, reset = self.lean, bool(self.reset_joints)
        mujoco.set_mjcb_control(control)
        try:
            step = 0
            for r in range(rows):
                t = r * k * dt
                y = np.concatenate((d.qpos[:3], d.qvel[:3]))
                a, tq = self._row(t, d)
                bad = check_state(y, y0, a, tq)
                if bad:
                    raise stopped(t, *bad, res)
                res.append(t, y, system.base_com(y), tq, sched(t)[0], system.loads.wind_speed(t))
                if progress is not None:
                    progress((r + 1) / rows)
                if r == rows - 1:
                    break
                for _ in range(k):
                    mujoco.mj_step(m, d)
                    step += 1
                    ts = step * dt
                    if failure:
                        if failure[0] is _NONFINITE:
                            raise SimulationError(f"simulation stopped at t = {ts:.4f} s: base "
                                                  "state is non-finite", ts, "base state",
                                                  partial=res)
                        raise failure[0]
                    d.time = ts
                    if lean:
                        finite = _after_step(ts, self._step_rows, reset)
                    else:
                        if reset:
                            q, qd, _ = sched(ts)
                            d.qpos[3:] = q[src]
                            d.qvel[3:] = qd[src]
                        finite = (np.all(np.isfinite(d.qpos[:3]))
                                  and np.all(np.isfinite(d.qvel[:3])))
                    warned = (int(wn[w0]) + int(wn[w1]) + int(wn[w2])) != warn_sum
                    if warned or not finite:
                        raise SimulationError(
                            f"simulation stopped at t = {ts:.4f} s: base state is non-finite"
                            + (" (MuJoCo reported a bad qpos/qvel/qacc)" if warned else ""),
                            ts, "base state", partial=res)
        finally:
            mujoco.set_mjcb_control(prev)
        return res


@njit(cache=True, error_model="numpy")
def _body_states(mjd, root_com, qpos, mi, chain_qpos, n):
    """World states of the model bodies that are MuJoCo bodies (row ``r`` = MuJoCo body ``r+1``),
    as new arrays (:func:`_mj_states_into`); rows of bodies that are not MuJoCo bodies
    (massless) are left for ``_aux_states``."""
    st = BodyArrays(np.zeros((n, 2)), np.zeros(n), np.zeros((n, 2)), np.zeros((n, 2)),
                    np.zeros(n))
    _mj_states_into(mjd, root_com, qpos, mi, chain_qpos, st)
    return st


@njit(cache=True, error_model="numpy")
def _mj_states_into(mjd, root_com, qpos, mi, chain_qpos, st):
    """The world states of the MuJoCo bodies into ``st`` (``BodyArrays``) from ``mjd = (xmat,
    xpos, xipos, cvel)`` (``mi[r]``: the model body of MuJoCo body ``r + 1``;
    ``chain_qpos[r]``: the qpos entries, −1 padded, whose sum is that body's angle): angles
    from ``xmat`` unwrapped to the branch of ``θ + Σ q``; COM velocity = velocity of the body
    point at ``root_com`` (cvel's reference point, the root's subtree COM) + ω ẑ × (c − r)."""
    xmat, xpos, xipos, cvel = mjd
    origin, angle, com, com_vel, omega = st.origin, st.angle, st.com, st.com_vel, st.omega
    rx, ry = root_com[0], root_com[1]
    for r in range(mi.shape[0]):
        k = mi[r]
        b = r + 1
        ref = 0.0
        for j in chain_qpos[r]:
            if j >= 0:
                ref += qpos[j]
        angle[k] = on_branch(math.atan2(xmat[b, 3], xmat[b, 0]), ref)
        origin[k, 0], origin[k, 1] = xpos[b, 0], xpos[b, 1]
        cx, cy = xipos[b, 0], xipos[b, 1]
        com[k, 0], com[k, 1] = cx, cy
        w, vx, vy = cvel[b, 2], cvel[b, 3], cvel[b, 4]
        omega[k] = w
        com_vel[k, 0] = vx - w * (cy - ry)
        com_vel[k, 1] = vy + w * (cx - rx)


# ------------------------------------------------------------------ the compiled calls
@njit(cache=True, error_model="numpy")
def _configure(t, y, tab):
    """The schedule at ``t``; ``qpos``, ``qvel`` from the base state ``y[:6]`` and the
    prescribed joints; ``qfrc_applied = 0``. False, and nothing done, unless ``y`` has the
    full state's length and ``t`` is finite (:func:`engines.common.state_fits`)."""
    S = MjSlot
    if not state_fits(t, y, tab):
        return False
    case_schedule(t, tab)
    qs, qds = f1(tab, S.QS), f1(tab, S.QDS)
    qpos, qvel, src = f1(tab, S.QPOS), f1(tab, S.QVEL), i1(tab, S.SRC)
    for i in range(3):
        qpos[i] = y[i]
        qvel[i] = y[3 + i]
    for i in range(src.shape[0]):
        qpos[3 + i] = qs[src[i]]
        qvel[3 + i] = qds[src[i]]
    f1(tab, S.QAPPLIED)[:] = 0.0
    return True


@njit(cache=True, error_model="numpy")
def _states_loads_xfrc(t, y, tab):
    """Body states from MuJoCo's kinematics (as :func:`_body_states`), the common loads on
    them, and the loads into ``xfrc_applied`` (world axes, force at the COM)."""
    S = MjSlot
    origin, angle, com = f2(tab, S.ORIGIN), f1(tab, S.ANGLE), f2(tab, S.COM)
    com_vel, omega = f2(tab, S.COM_VEL), f1(tab, S.OMEGA)
    _mj_states_into((f2(tab, S.XMAT), f2(tab, S.XPOS), f2(tab, S.XIPOS), f2(tab, S.CVEL)),
                    f2(tab, S.SUBCOM)[i1(tab, S.ROOT)[0]], f1(tab, S.QPOS), i1(tab, S.MI),
                    f2i(tab, S.CHAIN), BodyArrays(origin, angle, com, com_vel, omega))
    auxb = f2i(tab, S.AUXB)
    if auxb.shape[0]:
        _aux_states(tab, auxb, origin, angle, com, com_vel, omega)
    case_loads(t, y, tab)
    force, torque, xf = f2(tab, S.FORCE), f1(tab, S.TORQUE), f2(tab, S.XFRC)
    if auxb.shape[0]:
        _aux_forces(tab, auxb, origin, com, force, torque)
    mi = i1(tab, S.MI)
    for r in range(mi.shape[0]):
        k = mi[r]
        xf[r + 1, 0] = force[k, 0]
        xf[r + 1, 1] = force[k, 1]
        xf[r + 1, 2] = 0.0
        xf[r + 1, 3] = 0.0
        xf[r + 1, 4] = 0.0
        xf[r + 1, 5] = torque[k]


@njit(cache=True, error_model="numpy")
def _aux_states(tab, auxb, origin, angle, com, com_vel, omega):
    """States of the massless bodies, parents first (as :meth:`MuJoCoEngine._aux_states`):
    a merged body's hinge is a MuJoCo joint (``xanchor``, its qpos and qvel), a dropped one
    is placed by the schedule."""
    S = MjSlot
    body, topo = f2(tab, S.BODY), i1(tab, S.TOPO)
    xanchor, qpos, qvel = f2(tab, S.XANCHOR), f1(tab, S.QPOS), f1(tab, S.QVEL)
    qs, qds = f1(tab, S.QS), f1(tab, S.QDS)
    for r in range(auxb.shape[0]):
        k = auxb[r, 0]
        p = topo[k]
        ap = angle[p]
        if auxb[r, 1] == 0:
            ox, oy = xanchor[auxb[r, 2], 0], xanchor[auxb[r, 2], 1]
            qk, qdk = qpos[auxb[r, 3]], qvel[auxb[r, 3]]
        else:
            hx, hy = body[k, B_HX], body[k, B_HY]
            cp, sp = math.cos(ap), math.sin(ap)
            ox = origin[p, 0] + cp * hx - sp * hy
            oy = origin[p, 1] + sp * hx + cp * hy
            qk, qdk = qs[k], qds[k]
        ak = ap + qk
        wp = omega[p]
        wk = wp + qdk
        cpx, cpy = com[p, 0], com[p, 1]
        vox = com_vel[p, 0] - wp * (oy - cpy)           # the parent's point at the hinge
        voy = com_vel[p, 1] + wp * (ox - cpx)
        lx, ly = body[k, B_CX], body[k, B_CY]
        ck, sk = math.cos(ak), math.sin(ak)
        cx = ox + ck * lx - sk * ly
        cy = oy + sk * lx + ck * ly
        origin[k, 0], origin[k, 1] = ox, oy
        angle[k] = ak
        omega[k] = wk
        com[k, 0], com[k, 1] = cx, cy
        com_vel[k, 0] = vox - wk * (cy - oy)
        com_vel[k, 1] = voy + wk * (cx - ox)


@njit(cache=True, error_model="numpy")
def _aux_forces(tab, auxb, origin, com, force, torque):
    """EXTRA ← the generalized forces of the loads on massless bodies (their chains' dofs),
    DROPTQ ← the torques of dropped bodies (the moment of their subtree's loads), as
    :meth:`MuJoCoEngine._aux_forces`."""
    S = MjSlot
    extra, droptq = f1(tab, S.EXTRA), f1(tab, S.DROPTQ)
    ca, cd, topo = f2i(tab, S.AUXCA), f2i(tab, S.AUXCD), i1(tab, S.TOPO)
    extra[:] = 0.0
    droptq[:] = 0.0
    n = force.shape[0]
    for r in range(auxb.shape[0]):
        k = auxb[r, 0]
        fx, fy, tz = force[k, 0], force[k, 1], torque[k]
        if fx == 0.0 and fy == 0.0 and tz == 0.0:
            continue
        cx, cy = com[k, 0], com[k, 1]
        extra[0] += fx
        extra[1] += fy
        extra[2] += moment_about(tz, cx, cy, fx, fy, origin[0, 0], origin[0, 1])
        for c in range(ca.shape[1]):
            a = ca[r, c]
            if a < 0:
                break
            extra[cd[r, c]] += moment_about(tz, cx, cy, fx, fy, origin[a, 0], origin[a, 1])
    for r in range(auxb.shape[0]):
        k = auxb[r, 0]
        if auxb[r, 1] != 1:
            continue
        ox, oy = origin[k, 0], origin[k, 1]
        acc = 0.0
        for i in range(k, n):                 # the subtree of k: bodies with k as ancestor
            a = i
            while a > k:
                a = topo[a]
            if a == k:
                acc += moment_about(torque[i], com[i, 0], com[i, 1], force[i, 0], force[i, 1],
                                    ox, oy)
        droptq[k - 1] = -acc


@njit(cache=True, error_model="numpy")
def _solve_acc(tab):
    """The hybrid solve on ``qfrc_smooth`` and ``mj_fullM``'s M (less CFIX): ACC ←
    ``[a_b, q̈ per dof]`` with ``a_b = (M_bb [+ M_add])⁻¹ (s_b − M_bj q̈ [+ r_add])``."""
    S = MjSlot
    s, M, C, acc = f1(tab, S.SEFF), f2(tab, S.MFULL), f2(tab, S.CFIX), f1(tab, S.ACC)
    qdds, src, qpos, qvel = f1(tab, S.QDDS), i1(tab, S.SRC), f1(tab, S.QPOS), f1(tab, S.QVEL)
    nv = acc.shape[0]
    smooth = f1(tab, S.QSMOOTH)
    if f2i(tab, S.AUXB).shape[0]:
        extra = f1(tab, S.EXTRA)
        for i in range(nv):
            s[i] = smooth[i] + extra[i]
    else:
        for i in range(nv):
            s[i] = smooth[i]
    for i in range(nv):
        for j in range(nv):
            M[i, j] -= C[i, j]
    for i in range(src.shape[0]):
        acc[3 + i] = qdds[src[i]]
    b = np.empty(3)
    for i in range(3):
        r = 0.0
        for j in range(3, nv):
            r += M[i, j] * acc[j]
        b[i] = s[i] - r
    base_solve((M[0, 0], M[0, 1], M[0, 2], M[1, 1], M[1, 2], M[2, 2]), (b[0], b[1], b[2]), tab,
               acc[0:3])


@njit(cache=True, error_model="numpy")
def _hybrid(y, tab, out, rate):
    """:func:`_solve_acc`, then ``rate = 0``: ``out`` ← ``[a_b, τ_2 … τ_n]`` with
    ``τ = S (M_j· acc − s_j)`` (the dofs of each model joint summed); ``rate = 1``: ``out``
    ← ``[ẋ, ẏ, θ̇, a_b, aux rates]``."""
    S = MjSlot
    _solve_acc(tab)
    acc = f1(tab, S.ACC)
    if rate:
        for i in range(3):
            out[i] = y[3 + i]
            out[3 + i] = acc[i]
        case_aux_rate(y, tab, out)
        return
    s, M, src = f1(tab, S.SEFF), f2(tab, S.MFULL), i1(tab, S.SRC)
    nv = acc.shape[0]
    for i in range(3):
        out[i] = acc[i]
    for i in range(3, out.shape[0]):
        out[i] = 0.0
    for d in range(src.shape[0]):
        r = 0.0
        for j in range(nv):
            r += M[3 + d, j] * acc[j]
        out[2 + src[d]] += r - s[3 + d]
    auxb = f2i(tab, S.AUXB)
    if auxb.shape[0]:
        droptq = f1(tab, S.DROPTQ)
        for r in range(auxb.shape[0]):
            if auxb[r, 1] == 1:
                k = auxb[r, 0]
                out[2 + k] += droptq[k - 1]
    hull_joint_torques(tab, (acc[0], acc[1], acc[2]), out, 3)


@njit(cache=True, error_model="numpy")
def _stage_loads(t, y, tab):
    """Native stepping, one RK4 stage: the schedule at the stage time, ``qfrc_applied = 0``,
    the states (MuJoCo's stage kinematics) and the loads into ``xfrc_applied``."""
    case_schedule(t, tab)
    f1(tab, MjSlot.QAPPLIED)[:] = 0.0
    _states_loads_xfrc(t, y, tab)


@njit(cache=True, error_model="numpy")
def _stage_applied(y, tab):
    """Native stepping, one RK4 stage: the hybrid solve, then ``qfrc_applied`` ←
    ``CFIX acc + [0, 0, 0, τ per dof]`` (what makes MuJoCo's forward dynamics give the
    prescribed ``q̈``; as :meth:`MuJoCoEngine._applied`). Returns whether ``qfrc_applied``
    and ``xfrc_applied`` are finite."""
    S = MjSlot
    _solve_acc(tab)
    acc, s, M, C = f1(tab, S.ACC), f1(tab, S.SEFF), f2(tab, S.MFULL), f2(tab, S.CFIX)
    f = f1(tab, S.QAPPLIED)
    nv = acc.shape[0]
    aux = f2i(tab, S.AUXB).shape[0] > 0
    extra = f1(tab, S.EXTRA)
    for i in range(nv):
        r = 0.0
        for j in range(nv):
            r += C[i, j] * acc[j]
        f[i] = extra[i] + r if aux else r
    for d in range(3, nv):
        r = 0.0
        for j in range(nv):
            r += M[d, j] * acc[j]
        f[d] += r - s[d]
    finite = True
    for i in range(nv):
        if not math.isfinite(f[i]):
            finite = False
    xf = f2(tab, S.XFRC)
    for i in range(xf.shape[0]):
        for j in range(6):
            if not math.isfinite(xf[i, j]):
                finite = False
    return finite


@njit(cache=True, error_model="numpy")
def _after_step(ts, tab, reset):
    """Native stepping, after a step to ``ts``: the joints back on the schedule (``reset``);
    whether the base ``qpos``, ``qvel`` are finite."""
    S = MjSlot
    qpos, qvel = f1(tab, S.QPOS), f1(tab, S.QVEL)
    if reset:
        case_schedule(ts, tab)
        qs, qds, src = f1(tab, S.QS), f1(tab, S.QDS), i1(tab, S.SRC)
        for i in range(src.shape[0]):
            qpos[3 + i] = qs[src[i]]
            qvel[3 + i] = qds[src[i]]
    for i in range(3):
        if not (math.isfinite(qpos[i]) and math.isfinite(qvel[i])):
            return False
    return True


@njit(cache=True, error_model="numpy")
def _solve_direct(t, y, tab, out, rate):
    """One whole solve in one compiled call: :func:`_configure`, MuJoCo's ``mj_fwdPosition``
    and ``mj_fwdVelocity`` (C, through the table's CFN and CPTR), the states and loads into
    ``xfrc_applied``, ``mj_fwdAcceleration`` and ``mj_fullM``, then :func:`_hybrid`. False,
    and nothing computed, when :func:`_configure` refuses ``(t, y)``."""
    fn, p = i1(tab, MjSlot.CFN), i1(tab, MjSlot.CPTR)
    if not _configure(t, y, tab):
        return False
    c_call2(fn[0], p[0], p[1])
    c_call2(fn[1], p[0], p[1])
    _states_loads_xfrc(t, y, tab)
    c_call2(fn[2], p[0], p[1])
    c_call3(fn[3], p[0], p[1], p[2])
    _hybrid(y, tab, out, rate)
    return True


@njit(cache=True, error_model="numpy")
def _stage_direct(t, y, tab):
    """One RK4 stage of native stepping in one compiled call (:func:`_stage_loads`,
    ``mj_fwdAcceleration``, ``mj_fullM``, :func:`_stage_applied`); whether the applied forces
    are finite."""
    fn, p = i1(tab, MjSlot.CFN), i1(tab, MjSlot.CPTR)
    _stage_loads(t, y, tab)
    c_call2(fn[2], p[0], p[1])
    c_call3(fn[3], p[0], p[1], p[2])
    return _stage_applied(y, tab)


@njit(cache=True, error_model="numpy")
def _native_direct(tab):
    """The four native calls of :func:`_solve_direct` alone (for the benchmark)."""
    fn, p = i1(tab, MjSlot.CFN), i1(tab, MjSlot.CPTR)
    c_call2(fn[0], p[0], p[1])
    c_call2(fn[1], p[0], p[1])
    c_call2(fn[2], p[0], p[1])
    c_call3(fn[3], p[0], p[1], p[2])
