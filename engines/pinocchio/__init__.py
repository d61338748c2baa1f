"""Engine ``pinocchio``: the same problem solved with Pinocchio's RNEA and CRBA.

The model (``hmm_core.problem.model.Model``) becomes a ``pinocchio.Model``:

========================  ============================================================
base (body 1)             joint 1 = composite ``PX · PY · RZ`` on the universe,
                          ``q = v = [x, y, θ]`` of body 1's frame origin, world axes
body ``k`` (index ≥ 1)    a revolute ``RZ`` joint placed at ``hinge`` in the parent joint's
                          frame (axes parallel at ``q = 0``). Joints are added in the
                          model's depth-first order, so that each subtree's velocity
                          indices are contiguous (CRBA and RNEA assume it); for a file
                          that lists its bodies depth-first this is joint ``k + 1`` at
                          ``q``/``v`` index ``k + 2``; otherwise ``joint_ids(model)``
                          gives the joint of each body and the engine maps q, q̇, q̈ in
                          and the torques out
inertia                   ``Inertia(mass, [cx, cy, 0], diag(I/2, I/2, I))`` about the
                          COM; the out-of-plane split does not enter planar motion
                          (the same split as ``hmm_core.reference.homogeneous.pseudo_inertia``).
                          Massless bodies get a zero inertia (fine for RNEA/CRBA;
                          ABA needs every joint to carry some articulated inertia)
gravity                   ``model.gravity = 0``: gravity is one of the common loads
                          (``system.loads``) and reaches Pinocchio through ``fext``
                          like every other load, so it is never counted twice
velocities                ``data.v[j]`` (joint frame, LOCAL), rotated to world axes
                          with ``data.oMi[j]`` for the body states
``fext[j]``               the body's load wrench expressed in joint ``j``'s LOCAL
                          frame, moment about the joint origin — numerically
                          ``data.oMi[j].actInv(world wrench about the world origin)``
========================  ============================================================

One call (``accelerations``):

1. ``q_j, q̇_j, q̈_j`` from ``system.scenario.schedule(t)``;
   ``q = [x, y, θ, q_2 … q_n]``, ``v = [ẋ, ẏ, θ̇, q̇_2 … q̇_n]`` (joint entries in
   depth-first order).
2. ``forwardKinematics(q, v)``; body states (frame origin, angle, COM, COM
   velocity, angular velocity, all world) from ``data.oMi`` and ``data.v``;
   ``system.loads.evaluate(t, states)`` → world force at each COM, torque about it.
3. Hybrid dynamics with Pinocchio's sign convention
   ``rnea(q, v, a, fext) = M a + b − Σ_j J_jᵀ fext_j``:
   ``M = crba(q)``, ``r0 = rnea(q, v, [0, 0, 0, q̈_2 … q̈_n], fext)``; the base
   is unactuated, so ``0 = r0_b + M_bb a_b`` gives ``a_b = −M_bb⁻¹ r0_b``, and
   the joint torques are ``τ_j = r0_j + M_jb a_b``.
4. ``a_b = [ẍ, ÿ, θ̈]`` is directly the acceleration of body 1's frame origin
   (the PX·PY·RZ coordinates are world coordinates of that origin), and
   ``τ_j``, put back into the listing order, is the torque the parent applies to the child
   about ``+z``
   (N·m, counter-clockwise positive), as in ``HMMSolver.accelerations``.

:meth:`PinocchioEngine.solve` returns everything of one call (for tests and the
ABA round trip); :meth:`PinocchioEngine.body_states` only the states.
"""
from __future__ import annotations

from typing import NamedTuple

import math

import numpy as np
import pinocchio as pin
from numba import njit

from hmm_core.problem import checks
from hmm_core.hydrodynamics.cummins import added_mass_of
from hmm_core.compiled.linalg import solve_spd3
from hmm_core.loads.common import BodyStates

from engines.common import (Table, base_solve, case_aux_rate, case_loads, case_schedule,
                            chain_angle, checked_state, prepare_fill_state, f1, f2, fill_case,
                            frame_state_into, i1, lean_loads, moment_about, one_signature,
                            slots, state_fits, hull_joint_torques)

#: The table of the compiled calls (engines.common): the shared slots, then
#: OMI (J, 12) ``data.oMi`` storage (rotation column-major, translation) per joint id,
#: VEL (J, 6) ``data.v`` storage ``[v, ω]`` (LOCAL), FEXT (J, 6) the ``fext`` storage
#: ``[f, n]`` (LOCAL), M (nv, nv) ``data.M`` (column-major, so ``M[j, i]`` is M(i, j)),
#: TAU (nv,) ``data.tau``, Q V A (nv,) the arguments of forwardKinematics and rnea,
#: JOINTS (n,) joint id per body, PATH (n, nq) angle references, DFS (n−1,) model joint
#: per Pinocchio dof 3…, VIDX (n−1,) Pinocchio dof per model joint, COMB (n, 2) body-frame
#: COMs (J = njoints, universe included).
PinSlot = slots("PinSlot", ("OMI", "VEL", "FEXT", "M", "TAU", "Q", "V", "A", "JOINTS", "PATH",
                            "DFS", "VIDX", "COMB"))

# the native calls of one solve, bound once (module attribute lookups cost per call)
_fk, _crba, _rnea = pin.forwardKinematics, pin.crba, pin.rnea


class Solution(NamedTuple):
    """Everything one :meth:`PinocchioEngine.solve` computes.

    q, v, a       : (n+2,) Pinocchio configuration, velocity, acceleration, in Pinocchio's
                    (depth-first) order (``a`` holds the solved base accelerations and the
                    prescribed ``q̈``)
    tau           : (n+2,) generalized forces in Pinocchio's order: 0 on the base, then the
                    joint torques (N·m)
    fext          : (n+1, 6) ``[f, n]`` per Pinocchio joint id (row 0 = universe, zero), joint
                    LOCAL frame
    states        : BodyStates handed to the loads
    force, torque : the loads (world force at COM (n, 2) N, torque about COM (n,) N·m)
    base_acc      : (3,) ``[ẍ, ÿ, θ̈]`` of body 1's frame origin (m/s², rad/s²)
    joint_torques : (n−1,) ``τ_2 … τ_n`` (N·m), the model's listing order
    """

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray
    fext: np.ndarray
    states: BodyStates
    force: np.ndarray
    torque: np.ndarray
    base_acc: np.ndarray
    joint_torques: np.ndarray


def build_model(model) -> pin.Model:
    """A ``pinocchio.Model`` of a ``hmm_core.problem.model.Model`` (see the module docstring).

    The joints are added in the model's depth-first order
    (``model.depth_first``), so that every subtree's velocity indices are
    contiguous, as Pinocchio's CRBA and RNEA assume, whatever the order in
    which the model file lists its bodies. Body ``model.depth_first[p]`` is
    carried by joint ``p + 1``; :func:`joint_ids` gives the map. Zero gravity.
    """
    pm = pin.Model()
    pm.name = model.name
    joint_of = {}
    for k in model.depth_first:
        b = model.bodies[k]
        if b.parent < 0:
            jm = pin.JointModelComposite(pin.JointModelPX())
            jm.addJoint(pin.JointModelPY())
            jm.addJoint(pin.JointModelRZ())
            parent_joint, placement = 0, pin.SE3.Identity()
        else:
            jm = pin.JointModelRZ()
            parent_joint = joint_of[b.parent]
            placement = pin.SE3(np.eye(3), np.array([b.hinge[0], b.hinge[1], 0.0]))
        jid = pm.addJoint(parent_joint, jm, placement, b.name)
        joint_of[k] = jid
        I = float(b.inertia)
        inertia = pin.Inertia(float(b.mass), np.array([b.com[0], b.com[1], 0.0]),
                              np.diag([0.5 * I, 0.5 * I, I]))
        pm.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
    pm.gravity = pin.Motion.Zero()
    return pm


def joint_ids(model) -> list[int]:
    """Pinocchio joint id of every model body, in the model's listing order."""
    pos = {k: p for p, k in enumerate(model.depth_first)}
    return [pos[k] + 1 for k in range(model.n)]


class PinocchioEngine:
    """Engine ``pinocchio``: RNEA/CRBA hybrid dynamics on the system's schedule and loads.

    Parameters
    ----------
    system : hmm_core.System
    """

    name = "pinocchio"

    def __init__(self, system):
        self.system = system
        self.schedule = system.scenario.schedule
        self.loads = system.loads
        self._hydro = added_mass_of(system.loads)
        self._parents = [b.parent for b in system.model.bodies]
        model = system.model
        n = model.n
        self.n = n
        self.pmodel = build_model(model)
        self.pdata = self.pmodel.createData()
        self._oMi, self._vel = self.pdata.oMi, self.pdata.v     # live views of the data
        pm = self.pmodel
        assert pm.nq == pm.nv == n + 2 and pm.njoints == n + 1
        # joint ids of the bodies (listing order), their body-frame COMs (n, 2)
        self._joints = joint_ids(model)
        # Pinocchio's q/v index of each model joint k >= 1: idx_v of its joint
        self._vidx = np.array([pm.joints[j].idx_v for j in self._joints[1:]], dtype=np.int64)
        assert all(pm.joints[j].idx_v == pm.joints[j].idx_q for j in self._joints)
        # the model joint at each of Pinocchio's joint dofs 3.. (depth-first order)
        self._dfs = np.array(model.depth_first[1:], dtype=np.int64)
        self._com_flat = np.array([b.com for b in model.bodies], dtype=float).reshape(n, 2)
        # path matrix: (self._path @ q)[k] = θ + Σ q_i over the joints from the base to body k
        P = np.zeros((n, pm.nq))
        for b in model.bodies:
            k = b.index
            while k >= 0:
                P[b.index, 2 if k == 0 else self._vidx[k - 1]] = 1.0
                k = model.bodies[k].parent
        self._path = P
        self._a0 = np.zeros(3)
        # fext: one Force per joint (universe included), updated in place each call
        self._fext = pin.StdVec_Force()
        for _ in range(pm.njoints):
            self._fext.append(pin.Force.Zero())
        self._fext_np = [self._fext[j].np for j in self._joints]   # writable views
        #: the built-in loads: one compiled call computes them from Pinocchio's own poses
        self.lean = lean_loads(system)
        self._m = int(getattr(system.loads, "aux_size", 0))
        if self._m:                  # radiation states: their compiled copy-in
            prepare_fill_state()
        self._y = np.zeros(6 + self._m)
        self._nout = n + 2
        if self.lean:
            self._table()
        else:
            self.accelerations = self._accelerations_general
            self.rate_into = None

    def _table(self):
        """The compiled calls' table (:data:`PinSlot`): our buffers, the model and case, and
        views of Pinocchio's own ``data.oMi``, ``data.v``, ``fext``, ``data.M`` and
        ``data.tau`` storage, whose layout is checked here."""
        S = PinSlot
        pm, pd = self.pmodel, self.pdata
        nv, nj = pm.nv, pm.njoints
        tab = Table(S)
        fill_case(tab, self.system)
        self._q, self._v, self._a = (tab.new(s, (nv,)) for s in (S.Q, S.V, S.A))
        oMi, vel, fext = pd.oMi, pd.v, self._fext
        base = oMi[0].rotation.ctypes.data
        ok = (all(oMi[j].rotation.ctypes.data == base + 96 * j
                  and oMi[j].translation.ctypes.data == base + 96 * j + 72 for j in range(nj))
              and oMi[0].rotation.strides == (8, 24))
        vbase = vel[0].linear.ctypes.data
        ok = ok and all(vel[j].linear.ctypes.data == vbase + 48 * j
                        and vel[j].angular.ctypes.data == vbase + 48 * j + 24 for j in range(nj))
        fbase = fext[0].linear.ctypes.data
        ok = ok and all(fext[j].linear.ctypes.data == fbase + 48 * j
                        and fext[j].angular.ctypes.data == fbase + 48 * j + 24
                        for j in range(nj))
        M, tau = pd.M, pd.tau
        ok = (ok and M.shape == (nv, nv) and M.strides == (8, 8 * nv) and tau.shape == (nv,)
              and tau.strides == (8,))
        if not ok:
            raise RuntimeError(f"engine pinocchio: this pinocchio ({pin.__version__}) stores "
                               "data.oMi, data.v, fext, data.M or data.tau in another layout "
                               "than the one the adapter reads (engines/pinocchio)")
        tab.put_native(S.OMI, base, (nj, 12), pd)
        tab.put_native(S.VEL, vbase, (nj, 6), pd)
        tab.put_native(S.FEXT, fbase, (nj, 6), fext)
        tab.put_native(S.M, M.ctypes.data, (nv, nv), pd)
        tab.put_native(S.TAU, tau.ctypes.data, (nv, 1), pd)
        tab.put(S.JOINTS, np.array(self._joints, dtype=np.int64))
        tab.put(S.PATH, np.ascontiguousarray(self._path))
        tab.put(S.DFS, np.ascontiguousarray(self._dfs, dtype=np.int64))
        tab.put(S.VIDX, np.ascontiguousarray(self._vidx, dtype=np.int64))
        tab.put(S.COMB, np.ascontiguousarray(self._com_flat))
        self._tab = tab
        self._rows = tab.rows
        one_signature(_configure, 0.0, self._y, self._rows)   # the public call's fast path

    # -- kinematics -------------------------------------------------------------------------
    def _configuration(self, t, base_state):
        """Pinocchio ``q, v`` and ``a`` (base part 0, joints prescribed) at ``t``."""
        base_state = checks.base_state(base_state)
        qs, qds, qdds = self.schedule(t)
        q = np.empty(self.pmodel.nq)
        v = np.empty(self.pmodel.nv)
        a = np.empty(self.pmodel.nv)
        dfs = self._dfs
        q[:3] = base_state[:3]
        q[3:] = qs[dfs]
        v[:3] = base_state[3:6]
        v[3:] = qds[dfs]
        a[:3] = 0.0
        a[3:] = qdds[dfs]
        return q, v, a

    def _states(self, q, v):
        """Body states from Pinocchio's forward kinematics at ``(q, v)``.

        Returns ``(states, R)`` with ``R`` (n, 2, 2) the in-plane rotation of every joint frame.
        The poses and velocities are Pinocchio's (``data.oMi``, ``data.v``); turning them
        into world states is a small compiled loop (:func:`_world_states`).
        """
        pin.forwardKinematics(self.pmodel, self.pdata, q, v)
        oMi, vel = self._oMi, self._vel
        T = np.array([oMi[j].homogeneous for j in self._joints])     # (n, 4, 4) world pose
        V = np.array([vel[j].vector for j in self._joints])          # (n, 6) LOCAL [v, ω]
        origin, angle, com, com_vel, omega = _world_states(T, V, self._path, q, self._com_flat)
        states = BodyStates(origin=origin, angle=angle, com=com, com_vel=com_vel, omega=omega)
        return states, T

    def body_states(self, t: float, base_state) -> BodyStates:
        """The BodyStates this engine hands to the loads at ``(t, base_state)``."""
        if not self.lean:
            q, v, _ = self._configuration(t, base_state)
            return self._states(q, v)[0]
        self.accelerations(t, base_state)          # the compiled call fills the state slots
        tab, S = self._tab, PinSlot
        return BodyStates(origin=tab.get(S.ORIGIN).copy(), angle=tab.get(S.ANGLE).copy(),
                          com=tab.get(S.COM).copy(), com_vel=tab.get(S.COM_VEL).copy(),
                          omega=tab.get(S.OMEGA).copy())

    # -- loads -> fext ----------------------------------------------------------------------
    def _set_fext(self, states: BodyStates, T, force, torque):
        """Write each body's wrench into ``fext``; return the rows ``(n, 6)`` ``[f, n]``.

        Joint LOCAL frame, moment about the joint origin ``o``: the force is ``Rᵀ F``
        and, in the plane, the z-moment ``τ + (c − o) × F`` is the same in any axes;
        together this equals ``oMi[j].actInv(Force([F, 0], [0, 0, τ + c × F]))``,
        the world wrench about the world origin brought into the joint frame.
        """
        rows = _local_wrenches(T, states.origin, states.com, force, torque)
        for dst, row in zip(self._fext_np, rows):
            dst[:] = row
        return rows

    # -- dynamics ---------------------------------------------------------------------------
    def _core(self, t: float, base_state, aux=None) -> Solution:
        """The general path's evaluation (loads called in Python): a :class:`Solution`."""
        q, v, a = self._configuration(t, base_state)
        states, T = self._states(q, v)
        force, torque = (self.loads.evaluate(t, states) if aux is None
                         else self.loads.evaluate(t, states, aux))
        if self._hydro is not None:               # the hulls' added mass (cummins): −A∞ a*
            qdd = self.schedule(t)[2]
            M_add, T_add = self._hydro.added_mass_adapter(states, qdd, self._parents, force,
                                                          torque)
        rows = self._set_fext(states, T, force, torque)
        pm, d = self.pmodel, self.pdata
        # crba's upper triangle is valid in every pin version (pin 3 filled only that);
        # solve_spd3 and M_bj = M[:3, 3:] read only the upper triangle
        M = pin.crba(pm, d, q)                 # (n+2, n+2)
        r0 = pin.rnea(pm, d, q, v, a, self._fext)   # M a0 + b − Σ Jᵀ fext
        if self._hydro is None:
            a_b = solve_spd3(M[:3, :3], -r0[:3])    # the base is unactuated: τ_b = 0
        else:
            a_b = solve_spd3(M[:3, :3] + M_add, -r0[:3])
        # M_jb a_b with M_jb = M_bjᵀ, taken back from Pinocchio's order to the listing order
        tau_j = (r0 + a_b @ M[:3, :])[self._vidx]
        if self._hydro is not None:
            tau_j = tau_j + T_add @ a_b
        a[:3] = a_b
        tau = np.zeros(self.pmodel.nv)
        tau[self._vidx] = tau_j
        fext = np.zeros((self.pmodel.njoints, 6))
        fext[self._joints] = rows
        return Solution(q=q, v=v, a=a, tau=tau, fext=fext, states=states, force=force,
                        torque=torque, base_acc=a_b, joint_torques=tau_j)

    def solve(self, t: float, base_state) -> Solution:
        """One full evaluation at ``(t, base_state)``; see :class:`Solution`."""
        return self._core(t, base_state)

    def accelerations(self, t: float, base_state, aux=None):
        """``(base_acc (3,), joint_torques (n−1,))`` in m/s², rad/s² and N·m; ``aux``: the
        loads' auxiliary states (the base hull's radiation memory; None: at rest).

        Three compiled calls around Pinocchio's ``forwardKinematics``, ``crba`` and ``rnea``
        (:meth:`_evaluate`, inlined). The inputs are checked once: a float ``t`` and a
        writable float64 state of the full length go straight to the first compiled call,
        which checks the length and ``t``'s finiteness (:func:`engines.common.state_fits`);
        anything else is checked and converted here first (the same one-line errors)."""
        rows = self._rows
        y = base_state
        try:
            ok = aux is None and type(t) is float and _configure(t, y, rows)
        except TypeError:                 # not a writable float64 C array: checked below
            ok = False
        if not ok:
            y = checked_state(self._y, base_state, aux)
            t = checks.time(t)            # the later compiled calls take this float too
            _configure(t, y, rows)
        out = np.empty(self._nout)
        pm, pd, q = self.pmodel, self.pdata, self._q
        _fk(pm, pd, q, self._v)
        _loads_to_fext(t, y, rows)
        _crba(pm, pd, q)
        _rnea(pm, pd, q, self._v, self._a, self._fext)
        _hybrid(y, rows, out, 0)
        return out[:3], out[3:]

    def _evaluate(self, t, y, out, rate=0):
        """One solve, unchecked: ``t`` a float, ``y`` the full state (float64, (6 + m,));
        ``rate = 0``: ``out`` (n + 2,) ← ``[base_acc (3), joint_torques (n − 1)]``;
        ``rate = 1``: ``out`` (6 + m,) ← ``[ẋ, ẏ, θ̇, base_acc, aux rates]``."""
        pm, pd, rows = self.pmodel, self.pdata, self._rows
        _configure(t, y, rows)
        _fk(pm, pd, self._q, self._v)
        _loads_to_fext(t, y, rows)
        _crba(pm, pd, self._q)
        _rnea(pm, pd, self._q, self._v, self._a, self._fext)
        _hybrid(y, rows, out, rate)

    def rate_into(self, t, y, dy):
        """The common RK4's right side, unchecked (``hmm_core.reference.integrate``): ``dy`` ←
        ``[ẋ, ẏ, θ̇, base_acc, aux rates]`` of the full state ``y`` at ``t``."""
        self._evaluate(t, y, dy, 1)

    def native_calls(self):
        """For speed experiments (``validation/bench.py``): a zero-argument call of the raw
        Pinocchio calls one :meth:`accelerations` makes (``forwardKinematics``, ``crba``,
        ``rnea`` with ``fext``), on the engine's current ``q, v, a`` and loads."""
        pm, pd, q, v, a, fext = self.pmodel, self.pdata, self._q, self._v, self._a, self._fext
        fk, crba, rnea = pin.forwardKinematics, pin.crba, pin.rnea

        def call():
            fk(pm, pd, q, v)
            crba(pm, pd, q)
            rnea(pm, pd, q, v, a, fext)
        return call

    def _accelerations_general(self, t: float, base_state, aux=None):
        """The same answer for loads of one's own (an object with ``evaluate``): the loads
        are called in Python on the body states."""
        r = self._core(checks.time(t), base_state, aux)
        return r.base_acc, r.joint_torques


@njit(cache=True, error_model="numpy")
def _configure(t, y, tab):
    """The schedule at ``t``; Pinocchio's ``q, v`` and ``a`` (base part 0, joints
    prescribed) from the base state ``y[:6]``. False, and nothing done, unless ``y`` has the
    full state's length and ``t`` is finite (:func:`engines.common.state_fits`)."""
    S = PinSlot
    if not state_fits(t, y, tab):
        return False
    case_schedule(t, tab)
    qs, qds, qdds = f1(tab, S.QS), f1(tab, S.QDS), f1(tab, S.QDDS)
    q, v, a = f1(tab, S.Q), f1(tab, S.V), f1(tab, S.A)
    dfs = i1(tab, S.DFS)
    for i in range(3):
        q[i] = y[i]
        v[i] = y[3 + i]
        a[i] = 0.0
    for i in range(dfs.shape[0]):
        k = dfs[i]
        q[3 + i] = qs[k]
        v[3 + i] = qds[k]
        a[3 + i] = qdds[k]
    return True


@njit(cache=True, error_model="numpy")
def _loads_to_fext(t, y, tab):
    """Body states from Pinocchio's poses and velocities (``data.oMi``, ``data.v``), the
    common loads on them, and the loads as ``fext`` in each joint's LOCAL frame."""
    S = PinSlot
    omi, vel, fext = f2(tab, S.OMI), f2(tab, S.VEL), f2(tab, S.FEXT)
    joints, path, q, comb = i1(tab, S.JOINTS), f2(tab, S.PATH), f1(tab, S.Q), f2(tab, S.COMB)
    origin, angle, com = f2(tab, S.ORIGIN), f1(tab, S.ANGLE), f2(tab, S.COM)
    com_vel, omega = f2(tab, S.COM_VEL), f1(tab, S.OMEGA)
    n = joints.shape[0]
    for k in range(n):
        T = omi[joints[k]]
        V = vel[joints[k]]
        c, s = T[0], T[1]                                   # R(0, 0), R(1, 0)
        angle[k] = chain_angle(math.atan2(s, c), path, k, q)
        frame_state_into(k, (T[9], T[10], c, s), (comb[k, 0], comb[k, 1]),
                         (c * V[0] - s * V[1], s * V[0] + c * V[1],   # v_o, world axes
                          V[5]), origin, com, com_vel, omega)
    case_loads(t, y, tab)
    force, torque = f2(tab, S.FORCE), f1(tab, S.TORQUE)
    for k in range(n):
        T = omi[joints[k]]
        F = fext[joints[k]]
        fx, fy = force[k, 0], force[k, 1]
        F[0] = T[0] * fx + T[1] * fy                        # Rᵀ F
        F[1] = T[3] * fx + T[4] * fy
        F[2] = 0.0
        F[3] = 0.0
        F[4] = 0.0
        F[5] = moment_about(torque[k], com[k, 0], com[k, 1], fx, fy, origin[k, 0],
                            origin[k, 1])


@njit(cache=True, error_model="numpy")
def _hybrid(y, tab, out, rate):
    """The hybrid solve on ``data.M`` (upper triangle) and ``r0 = data.tau``: ``a_b`` from
    ``(M_bb [+ M_add]) a_b = −r0_b [+ r_add]``, ``τ_j = r0_j + M_jb a_b``. ``rate = 0``:
    ``out = [a_b, τ_2 … τ_n]``; ``rate = 1``: ``out = [ẋ, ẏ, θ̇, a_b, aux rates]``."""
    S = PinSlot
    Mt, r0, vidx = f2(tab, S.M), f1(tab, S.TAU), i1(tab, S.VIDX)
    o = 3 * rate                  # M(i, j) = Mt[j, i] (column-major storage), i ≤ j
    base_solve((Mt[0, 0], Mt[1, 0], Mt[2, 0], Mt[1, 1], Mt[2, 1], Mt[2, 2]),
               (-r0[0], -r0[1], -r0[2]), tab, out[o:o + 3])
    if rate:
        for i in range(3):
            out[i] = y[3 + i]
        case_aux_rate(y, tab, out)
        return
    a0, a1, a2 = out[0], out[1], out[2]
    for i in range(vidx.shape[0]):
        c = vidx[i]
        out[3 + i] = r0[c] + (a0 * Mt[c, 0] + a1 * Mt[c, 1] + a2 * Mt[c, 2])
    hull_joint_torques(tab, (a0, a1, a2), out, 3)


@njit(cache=True, error_model="numpy")
def _world_states(T, V, path, q, com_body):
    """World body states from joint poses ``T`` (n, 4, 4) and LOCAL velocities ``V`` (n, 6).

    The rotation fixes each angle modulo 2π; the configuration (``path @ q``,
    the sum of the angles along the chain) fixes its revolution count.
    """
    n = T.shape[0]
    origin = np.empty((n, 2))
    angle = np.empty(n)
    com = np.empty((n, 2))
    com_vel = np.empty((n, 2))
    omega = np.empty(n)
    for k in range(n):
        c, s = T[k, 0, 0], T[k, 1, 0]
        angle[k] = chain_angle(math.atan2(s, c), path, k, q)
        frame_state_into(k, (T[k, 0, 3], T[k, 1, 3], c, s), (com_body[k, 0], com_body[k, 1]),
                         (c * V[k, 0] - s * V[k, 1], s * V[k, 0] + c * V[k, 1],  # v_o, world
                          V[k, 5]), origin, com, com_vel, omega)
    return origin, angle, com, com_vel, omega


@njit(cache=True, error_model="numpy")
def _local_wrenches(T, origin, com, force, torque):
    """Rows ``[Rᵀ F, 0, 0, 0, τ + (c − o) × F]`` (n, 6) of the loads in the joint frames."""
    n = T.shape[0]
    rows = np.zeros((n, 6))
    for k in range(n):
        fx, fy = force[k, 0], force[k, 1]
        rows[k, 0] = T[k, 0, 0] * fx + T[k, 1, 0] * fy
        rows[k, 1] = T[k, 0, 1] * fx + T[k, 1, 1] * fy
        rows[k, 5] = moment_about(torque[k], com[k, 0], com[k, 1], fx, fy, origin[k, 0],
                                  origin[k, 1])
    return rows
