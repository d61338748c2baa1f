"""Engines ``drake`` and ``drake-native``: the planar model as a Drake ``MultibodyPlant``.

``drake`` (:class:`DrakeEngine`) answers the engine question (``accelerations``)
with Drake's kinematics, its mass matrix (``CalcMassMatrix``) and its inverse
dynamics (``CalcInverseDynamics``) with the common loads as generalized forces;
the common RK4 integrates it (``rate_into``). ``drake-native``
(:class:`DrakeNativeEngine`) lets Drake's ``Simulator`` integrate the plant
with an error-controlled integrator (Drake's Runge–Kutta 5(4) at target accuracy
1e-13 by default): the integration reference of the harness.

The plant (:func:`build_plant`):

=====================  =======================================================================
plant                  ``MultibodyPlant(0.0)`` (continuous), gravity 0 (``mutable_gravity_field``):
                       gravity is a common load and arrives as a spatial force like every other
names                  generated from the body indices, never from the model file: bodies
                       ``body<k>``, joints ``joint<k>``, hinge frames ``hinge<k>`` (``k`` 0-based,
                       file order), so no user name can clash with Drake's or each other
base                   ``PlanarJoint`` between the world frame and body 0's frame:
                       ``q = [x, y, θ]`` of body 1's frame origin in world axes,
                       ``v = [ẋ, ẏ, θ̇]`` (the planar joint's rates are in the parent frame F =
                       world)
joints                 ``RevoluteJoint`` about ``+z`` between a ``FixedOffsetFrame`` at ``hinge``
                       in the parent body's frame and the child body's frame (axes parallel at
                       q = 0), counter-clockwise positive
inertia                ``SpatialInertia.MakeFromCentralInertia(m, [cx, cy, 0],
                       RotationalInertia(I/2, I/2, I))`` (the same out-of-plane split as the
                       other engines; only ``Izz`` enters planar motion). Massless bodies
                       (mass = inertia = 0): ``SpatialInertia.Zero()``, because
                       ``MakeFromCentralInertia`` refuses a zero mass. Mass 0 with inertia > 0
                       has no Drake representation (Drake stores ``I = m G``); the model
                       refuses such bodies before any engine sees them
orderings              Drake chooses its own state ordering (its spanning forest); every index
                       is taken from ``joint.position_start()`` / ``velocity_start()`` and
                       ``body.index()``, so the outputs follow the model file for any legal body
                       order (:attr:`DrakeEngine.q_index`, :attr:`DrakeEngine.v_index`)
=====================  =======================================================================

One call (``accelerations``; the lean path, for the built-in loads, ``engines.common.lean_loads``):
the inputs are checked once, then three compiled calls on one table (:data:`DkSlot`) around
the Drake calls:

1. ``_configure``: ``q, q̇, q̈`` from the schedule; Drake's ``x = [q; v]`` and ``v̇ = [0, q̈]``
   in Drake's order. A non-finite ``x`` (a NaN or infinite base state, or the schedule at a
   NaN time) stops here: the answer is NaN accelerations and torques (as the other engines
   give), because Drake's ``SetPositionsAndVelocities`` aborts the interpreter on it.
2. ``SetPositionsAndVelocities(x)``; per body one ``CalcPointsPositions`` of three points of
   its frame (origin, COM, ``L e_x``) in the world: Drake's positions of the origin and COM,
   and the body's rotation ``(p_L − p_o) / L`` (L = 1024 m: one subtraction's round-off).
3. ``_loads``: the body states (angles unwrapped to ``θ + Σ q`` along the chain; angular and
   COM velocities with the planar Jacobian on Drake's positions, ``ω_k = Σ_i u̇_i``,
   ``v_c = [ẋ, ẏ] + Σ_i u̇_i ẑ × (c_k − o_i)`` over the coordinates ``i`` on body k's chain,
   ``o_i`` the origin of the body coordinate ``i`` turns: the hinges are the children's
   frame origins), the common loads on them, and the loads as generalized forces
   ``Q = Σ_k J_kᵀ [F_k; τ_k]`` written in place into the ``MultibodyForces``'
   ``mutable_generalized_forces()`` storage (a fixed view, checked when built).
4. ``CalcMassMatrix`` and ``CalcInverseDynamics(v̇, forces) = M v̇ + C v − Q``, then
   ``_hybrid``: the base is unactuated, so ``a_b = −M_bb⁻¹ r0_b`` (with the base hull's
   added mass under ``[hydrodynamics]``, ``engines.common.base_solve``) and
   ``τ_j = r0_j + M_jb a_b``. Zero-mass bodies are fine for both (composite inertias and
   Newton–Euler recursions never invert a body's inertia); the 3×3 base block is positive
   definite as long as the system has mass.

**The raw calls** of one ``accelerations`` are the Drake calls step 2 and 4 make and
nothing else: ``SetPositionsAndVelocities``, ``n × CalcPointsPositions``, ``CalcMassMatrix``
and ``CalcInverseDynamics`` with the loads already in the ``MultibodyForces``
(:meth:`DrakeEngine.native_calls`; the adapter's cost is measured against them by
``python validation/bench.py --sections engines``, docs/bench.md). What pydrake offers and costs per call (drake
1.51, measured in one process): there is no zero-copy array of body poses or velocities —
``EvalBodyPoseInWorld``, ``get_body_poses_output_port().Eval`` (a list of copies of every
``RigidTransform``) and the spatial velocities port return copies, and reading each pose
out (``GetAsMatrix34``, ``translation()``, ``rotation().matrix()``) is another 0.4–1 µs per
body, so three points per body from ``CalcPointsPositions`` (one call, an array) is the
cheapest way to Drake's positions, and the velocities follow from them and ``v`` exactly;
``mutable_generalized_forces()`` is a writable view of fixed storage, so the loads enter
as generalized forces with no ``SpatialForce`` or ``AddInForceInWorld`` per body;
``CalcMassMatrix`` and ``CalcInverseDynamics`` have no output-argument form in pydrake
(each returns a new array, a small part of their cost); writing the state through a view
of ``context.get_mutable_continuous_state_vector()`` taken earlier leaves Drake's caches
stale (the poses of the previous state come back), and taking the view anew every call
costs as much as ``SetPositionsAndVelocities``, which also checks the state; so the state
is set with it.

Loads of one's own (an object with its own ``evaluate``, e.g. a test's) take the general
path: Drake's poses and spatial velocities (``get_body_poses_output_port``,
``get_body_spatial_velocities_output_port``; ``V_WB = [ω; v_Bo]``, COM velocity
``v_Bo + ω ẑ × (c − o)``), the loads in Python, one ``SpatialForce``
``[0, 0, τ + (c − o) × F, Fx, Fy, 0]`` per body about its frame origin added with
``AddInForceInWorld``, the same hybrid solve. Both paths agree to round-off
(tests/test_engine_drake.py).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

try:  # a missing or broken install must be one line (engines.EngineUnavailable), not a traceback
    from pydrake.math import RigidTransform
    from pydrake.multibody.math import SpatialForce
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import (FixedOffsetFrame, MultibodyForces, PlanarJoint,
                                        RevoluteJoint, RotationalInertia, SpatialInertia)
    from pydrake.systems.analysis import (GetIntegrationSchemes, ResetIntegratorFromFlags,
                                          Simulator)
    from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem
except ImportError:
    raise
except Exception as exc:  # e.g. OSError of a shared library, RuntimeError at import
    raise ImportError(f"pydrake failed to import: {type(exc).__name__}: {exc}") from exc

from hmm_core.problem import checks
from hmm_core.hydrodynamics.cummins import added_mass_of, refuse_hydrodynamics
from hmm_core.problem.errors import InputError, SimulationError
from hmm_core.reference.integrate import Result, check_state, stopped
from hmm_core.compiled.linalg import solve_spd3
from hmm_core.compiled.batchkernel import BodyArrays
from hmm_core.loads.common import BodyStates

from engines.common import (Table, base_solve, case_aux_rate, case_loads, case_schedule,
                            chain_angle, checked_state, prepare_fill_state, f1, f2, fill_case,
                            frame_state_into, i1, lean_loads, moment_about, slots,
                            hull_joint_torques)

__all__ = ["DrakeEngine", "DrakeNativeEngine", "build_plant", "Plant", "INTEGRATORS",
           "DEFAULT_INTEGRATOR", "DEFAULT_ACCURACY", "default_rotor_inertia"]



class Plant:
    """A finalized plant of a model and the Drake elements of its bodies and joints.

    plant  : MultibodyPlant (continuous, finalized)
    bodies : Drake ``RigidBody`` of model body ``k`` at ``bodies[k]``
    joints : ``joints[0]`` the ``PlanarJoint`` of the base, ``joints[k]`` the ``RevoluteJoint``
             of model body ``k ≥ 1``
    actuators : ``JointActuator`` of model joint ``k`` at ``actuators[k - 1]`` (only when built
             with a rotor inertia, else empty)
    """

    def __init__(self, plant, bodies, joints, actuators):
        self.plant = plant
        self.bodies = bodies
        self.joints = joints
        self.actuators = actuators


def _spatial_inertia(b) -> SpatialInertia:
    m, I = float(b.mass), float(b.inertia)
    if m == 0.0:           # massless link (the model refuses mass 0 with inertia > 0)
        return SpatialInertia.Zero()
    return SpatialInertia.MakeFromCentralInertia(
        m, np.array([float(b.com[0]), float(b.com[1]), 0.0]),
        RotationalInertia(0.5 * I, 0.5 * I, I))


def build_plant(model, rotor_inertia: float | None = None, builder=None) -> Plant:
    """The ``MultibodyPlant`` of ``model`` (hmm_core.problem.model.Model); see the module docstring.

    rotor_inertia : kg·m², or None. When given, every revolute joint gets a ``JointActuator``
        with this rotor inertia and gear ratio 1, i.e. a reflected inertia ``ρ`` added to the
        joint's own diagonal entry of the mass matrix (used by ``drake-native``, see
        :class:`DrakeNativeEngine`).
    builder : a ``DiagramBuilder`` to add the plant to, or None for a stand-alone plant.
    """
    plant = MultibodyPlant(0.0)
    if builder is not None:
        plant = builder.AddSystem(plant)
    bodies = [plant.AddRigidBody(f"body{b.index}", _spatial_inertia(b))
              for b in model.bodies]
    joints = []
    for b in model.bodies:
        child = bodies[b.index].body_frame()
        if b.parent < 0:
            j = PlanarJoint("joint0", plant.world_frame(), child, np.zeros(3))
        else:
            hinge = plant.AddFrame(FixedOffsetFrame(
                f"hinge{b.index}", bodies[b.parent].body_frame(),
                RigidTransform(np.array([float(b.hinge[0]), float(b.hinge[1]), 0.0]))))
            j = RevoluteJoint(f"joint{b.index}", hinge, child, np.array([0.0, 0.0, 1.0]), 0.0)
        joints.append(plant.AddJoint(j))
    actuators = []
    if rotor_inertia is not None:
        for k in range(1, model.n):
            a = plant.AddJointActuator(f"actuator{k}", joints[k])
            a.set_default_rotor_inertia(float(rotor_inertia))
            a.set_default_gear_ratio(1.0)
            actuators.append(a)
    plant.mutable_gravity_field().set_gravity_vector(np.zeros(3))
    plant.Finalize()
    return Plant(plant, bodies, joints, actuators)


#: The table of the lean calls (engines.common): the shared slots, then (N = n + 2):
#:
#: ==========  =======  ========================================================================
#: X           (2N,)    Drake's ``[q; v]``, the argument of ``SetPositionsAndVelocities``
#: U W         (N,)     the model coordinates ``[x, y, θ, q_2 … q_n]`` and their rates
#: VDOT        (N,)     Drake's ``v̇`` for ``CalcInverseDynamics``: 0 on the base, q̈ on the joints
#: POSE        (3n, 3)  Drake's world positions of three points of body k in rows 3k … 3k + 2
#:                      (x, y, z): its frame origin, its COM, the point ``L e_x`` (:data:`_LEVER`)
#: GF          (N,)     the generalized forces of the ``MultibodyForces`` (Drake's storage, in
#:                      place): the loads
#: QSRC VSRC   (N,) int the model coordinate at each Drake position / velocity
#: QIDX VIDX   (N,) int the Drake position / velocity of each model coordinate
#: PATH        (n, N)   1.0 where coordinate i is on body k's chain (θ and the joints to k)
#: CENTER      (N,) int the body whose frame origin coordinate i ≥ 2 turns about (0 for θ,
#:                      k for q_k: the hinge is the child's frame origin)
#: Y           (6,)     the base state of a ``drake-native`` stage
#: RHO         (1,)     ``drake-native``'s reflected joint inertia ρ
#: LAST        (3N+2,)  ``drake-native``'s last stage: ``[valid, t, x (2N), answer (N)]``
#: ==========  =======  ========================================================================
DkSlot = slots("DkSlot", ("X", "U", "W", "VDOT", "POSE", "GF", "QSRC", "VSRC", "QIDX", "VIDX",
                          "PATH", "CENTER", "Y", "RHO", "LAST"))

_concat = np.concatenate
#: m, the lever of the third point of each body (a power of two: ``R (L e_x)`` is exactly
#: ``L R e_x``, so the body's rotation ``(p_L − p_o) / L`` has the round-off of one subtraction)
_LEVER = 1024.0


class DrakeEngine:
    """Engine ``drake``: Drake kinematics, mass matrix and inverse dynamics, the hybrid solve.

    Parameters
    ----------
    system : hmm_core.System

    Attributes
    ----------
    plant : pydrake MultibodyPlant (finalized, continuous)
    context : its Context, reused by every call
    q_index : (n + 2,) int  Drake position index of ``[x, y, θ, q_2 … q_n]`` (model order)
    v_index : (n + 2,) int  Drake velocity index of ``[ẋ, ẏ, θ̇, q̇_2 … q̇_n]`` (model order)
    body_index : (n,) int   Drake ``BodyIndex`` of model body ``k`` (the world is 0)
    lean : bool  the built-in loads: the compiled calls of the module docstring (else the
        loads' own ``evaluate`` in Python, Drake's spatial velocities and spatial forces)

    A non-finite state (base state, or the schedule at a non-finite ``t``) returns NaN base
    accelerations and joint torques, as the other engines do; Drake is not called with it
    (its ``SetPositionsAndVelocities`` would abort the interpreter).
    """

    name = "drake"

    def __init__(self, system):
        self.system = system
        self.model = model = system.model
        self.schedule = system.scenario.schedule
        self.loads = system.loads
        self._hydro = added_mass_of(system.loads)
        self._parents = [b.parent for b in system.model.bodies]
        self._init_plant(build_plant(model))

    def _init_plant(self, p: Plant):
        model = self.model
        n = model.n
        self.n = n
        self._p = p
        self.plant = plant = p.plant
        self.context = plant.CreateDefaultContext()
        nq, nv = plant.num_positions(), plant.num_velocities()
        if nq != n + 2 or nv != n + 2:
            raise RuntimeError(f"internal: expected {n + 2} positions and velocities, "
                               f"Drake has {nq} and {nv}")
        base = p.joints[0]
        qi = [base.position_start() + i for i in range(3)]
        vi = [base.velocity_start() + i for i in range(3)]
        for j in p.joints[1:]:
            qi.append(j.position_start())
            vi.append(j.velocity_start())
        self.q_index = np.array(qi, dtype=np.int64)
        self.v_index = np.array(vi, dtype=np.int64)
        if sorted(qi) != list(range(nq)) or sorted(vi) != list(range(nv)):
            raise RuntimeError("internal: Drake's joint indices are not a permutation")
        # inverse permutations: Drake index -> model coordinate index
        self._q_src = np.argsort(self.q_index).astype(np.int64)
        self._v_src = np.argsort(self.v_index).astype(np.int64)
        self.body_index = np.array([int(b.index()) for b in p.bodies], dtype=np.int64)
        self._body_list = self.body_index.tolist()
        # unwrapping reference of body k's angle: θ + Σ q_i over the joints from the base to k,
        # as a row over the model coordinates [x, y, θ, q_2 … q_n]
        path = np.zeros((n, n + 2))
        for b in model.bodies:
            k = b.index
            while k >= 0:
                path[b.index, 2 if k == 0 else k + 2] = 1.0
                k = model.bodies[k].parent
        self._path = path
        self._com = np.array([b.com for b in model.bodies], dtype=float).reshape(n, 2)
        self._forces = MultibodyForces(plant)      # the lean path: generalized forces only
        self._forces.SetZero()
        self._spatial = MultibodyForces(plant)     # the general path: spatial forces only
        self._poses = plant.get_body_poses_output_port()
        self._vels = plant.get_body_spatial_velocities_output_port()
        self._add = [(b.AddInForceInWorld, k) for k, b in enumerate(p.bodies)]
        # work buffers of the general path (loads of one's own), reused by every call
        self._u = np.zeros(nq)
        self._origin = np.zeros((n, 2))
        self._angle = np.zeros(n)
        self._comw = np.zeros((n, 2))
        self._com_vel = np.zeros((n, 2))
        self._omega = np.zeros(n)
        self._rows = np.zeros((n, 6))
        self._ab = np.zeros(3)
        self._tau = np.zeros(n - 1)
        self._buf_states = BodyStates(origin=self._origin, angle=self._angle, com=self._comw,
                                      com_vel=self._com_vel, omega=self._omega)
        self._m = int(getattr(self.loads, "aux_size", 0))
        if self._m:                  # radiation states: their compiled copy-in
            prepare_fill_state()
        self._y = np.zeros(6 + self._m)
        self._nout = n + 2
        #: the built-in loads: compiled calls on one table around the Drake calls
        self.lean = lean_loads(self.system)
        self._table()            # the general path uses its X and VDOT buffers too
        if not self.lean:
            self.accelerations = self._accelerations_general
            self.rate_into = None

    def _table(self):
        """The compiled calls' table (:data:`DkSlot`): our buffers, the model and case, and
        the storage of the ``MultibodyForces``' generalized forces (checked to stay put)."""
        S = DkSlot
        n, N = self.n, self.n + 2
        tab = Table(S)
        if self.lean:
            fill_case(tab, self.system)
        self._x = tab.new(S.X, (2 * N,))
        tab.new(S.U, (N,))
        tab.new(S.W, (N,))
        self._vdot = tab.new(S.VDOT, (N,))
        self._pose = tab.new(S.POSE, (3 * n, 3))
        # the three points of each body, in its frame (origin, COM, L e_x), as Drake takes them
        self._points = [(b.body_frame(), np.asfortranarray(np.array(
            [[0.0, c[0], _LEVER], [0.0, c[1], 0.0], [0.0, 0.0, 0.0]])))
            for b, c in zip(self._p.bodies, self._com)]
        self._world = self.plant.world_frame()
        self._cpp = self.plant.CalcPointsPositions
        gf = self._forces.mutable_generalized_forces()
        if (gf.dtype != np.float64 or gf.shape != (N,) or not gf.flags.c_contiguous
                or self._forces.mutable_generalized_forces().ctypes.data != gf.ctypes.data):
            raise RuntimeError("engine drake: MultibodyForces.mutable_generalized_forces() of "
                               "this pydrake is not a fixed view of its storage")
        tab.put(S.GF, gf, owner=self._forces)
        tab.put(S.QSRC, self._q_src)
        tab.put(S.VSRC, self._v_src)
        tab.put(S.VIDX, self.v_index)
        tab.put(S.QIDX, self.q_index)
        tab.put(S.PATH, np.ascontiguousarray(self._path))
        center = np.zeros(N, dtype=np.int64)
        center[3:] = np.arange(1, n)
        tab.put(S.CENTER, center)
        self._ystage = tab.new(S.Y, (6,))
        tab.new(S.RHO, (1,))
        self._last = tab.new(S.LAST, (3 * N + 2,))
        self._tab = tab          # keeps every array of the table (and their owners) alive
        self._trows = tab.rows

    # ------------------------------------------------------------------ the lean call
    def _drake(self, t, y, out, rate):
        """The Drake calls and the compiled ones around them, on a configured table (X, U,
        W, VDOT filled, finite). Returns whether ``out`` is finite."""
        plant, ctx, rows = self.plant, self.context, self._trows
        plant.SetPositionsAndVelocities(ctx, self._x)
        cpp, W = self._cpp, self._world
        _concat([cpp(ctx, B, p, W) for B, p in self._points], out=self._pose)
        _loads(t, y, rows)
        return _hybrid(y, rows, plant.CalcMassMatrix(ctx),
                       plant.CalcInverseDynamics(ctx, self._vdot, self._forces), out, rate)

    def _evaluate(self, t, y, out):
        """One solve, unchecked: ``t`` a float, ``y`` the full state (float64, (6 + m,)),
        ``out`` (n + 2,) ← ``[base_acc (3), joint_torques (n − 1)]`` (NaN for a non-finite
        state)."""
        if _configure(t, y, self._trows):
            self._drake(t, y, out, 0)
        else:
            out[:] = np.nan

    def rate_into(self, t, y, dy):
        """The common RK4's right side, unchecked (``hmm_core.reference.integrate``): ``dy`` ←
        ``[ẋ, ẏ, θ̇, base_acc, aux rates]`` of the full state ``y`` at ``t`` (NaN for a
        non-finite state)."""
        if _configure(t, y, self._trows):
            self._drake(t, y, dy, 1)
        else:
            dy[:] = np.nan

    def native_calls(self):
        """For speed experiments (``validation/bench.py``): a function that makes exactly
        the Drake calls of one lean ``accelerations`` on the context as the last call left it
        (the module docstring's "raw calls")."""
        plant, ctx, x, vdot, forces = self.plant, self.context, self._x, self._vdot, self._forces
        points, W = self._points, self._world
        set_pv, cpp, mass, inv = (plant.SetPositionsAndVelocities, plant.CalcPointsPositions,
                                  plant.CalcMassMatrix, plant.CalcInverseDynamics)

        def raw():
            set_pv(ctx, x)
            for B, p in points:
                cpp(ctx, B, p, W)
            mass(ctx)
            inv(ctx, vdot, forces)
        return raw

    # ------------------------------------------------------------------ the general path
    def _set(self, base_state, q, qd, qdd) -> bool:
        """Set the context from the model coordinates; fills ``_u`` and ``_vdot``. False
        (and the context untouched) when the state is not finite."""
        _assemble(checks.base_state(base_state), q, qd, qdd, self._q_src, self._v_src,
                  self._x, self._u, self._vdot)
        if not np.all(np.isfinite(self._x)):
            return False
        self.plant.SetPositionsAndVelocities(self.context, self._x)
        return True

    def _states(self, u) -> BodyStates:
        """Body states from Drake's poses and spatial velocities (see the module docstring),
        in the engine's buffers (valid until the next call)."""
        ctx = self.context
        P = self._poses.Eval(ctx)
        V = self._vels.Eval(ctx)
        T = np.array([P[i].GetAsMatrix34() for i in self._body_list])     # (n, 3, 4) X_WB
        S = np.array([V[i].get_coeffs() for i in self._body_list])        # (n, 6) [ω; v_Bo]
        _world_states(T, S, self._path, u, self._com,
                      BodyArrays(self._origin, self._angle, self._comw, self._com_vel,
                                 self._omega))
        return self._buf_states

    def _set_forces(self, states: BodyStates, force, torque):
        """The loads as one spatial force per body (about its frame origin, world axes)."""
        rows = self._rows
        _wrenches(states.origin, states.com, force, torque, rows)
        f = self._spatial
        f.SetZero()
        ctx = self.context
        for add, k in self._add:
            add(ctx, SpatialForce(rows[k]), f)

    def _dynamics(self, t, vdot, aux=None, base_state=None):
        """Loads, mass matrix, inverse dynamics and the hybrid solve on the set context;
        fills ``_ab`` and ``_tau``; returns the loads ``(force, torque)``. ``aux``: the
        loads' auxiliary states; ``base_state``: for the base hull's added mass."""
        states = self._states(self._u)
        force, torque = (self.loads.evaluate(t, states) if aux is None
                         else self.loads.evaluate(t, states, aux))
        if self._hydro is not None:               # the hulls' added mass (cummins): −A∞ a*
            qdd = self.schedule(t)[2]
            M_add, T_add = self._hydro.added_mass_adapter(states, qdd, self._parents, force,
                                                          torque)
        self._set_forces(states, force, torque)
        plant, ctx = self.plant, self.context
        M = plant.CalcMassMatrix(ctx)
        r0 = plant.CalcInverseDynamics(ctx, vdot, self._spatial)
        if self._hydro is None:
            _hybrid_general(M, r0, self.v_index, self._ab, self._tau, _NO_ADD, _NO_R)
        else:
            _hybrid_general(M, r0, self.v_index, self._ab, self._tau, M_add, _NO_R)
            self._tau += T_add @ self._ab
        return force, torque

    def _accelerations_general(self, t: float, base_state, aux=None):
        """The same answer for loads of one's own (an object with ``evaluate``): the loads
        are called in Python on Drake's body states, and reach Drake as spatial forces."""
        t = checks.time(t)
        q, qd, qdd = self.schedule(t)
        if not self._set(base_state, q, qd, qdd):
            return np.full(3, np.nan), np.full(self.n - 1, np.nan)
        self._dynamics(t, self._vdot, aux, base_state)
        return self._ab.copy(), self._tau.copy()

    # ------------------------------------------------------------------ public API
    def accelerations(self, t: float, base_state, aux=None):
        """``(base_acc (3,), joint_torques (n−1,))`` in m/s², rad/s² and N·m (engine contract;
        ``aux``: the loads' auxiliary states, None: at rest).

        The inputs are checked here, once; then :meth:`_evaluate` (three compiled calls
        around Drake's ``SetPositionsAndVelocities``, body poses, ``CalcMassMatrix`` and
        ``CalcInverseDynamics``)."""
        y = checked_state(self._y, base_state, aux)
        out = np.empty(self._nout)
        self._evaluate(checks.time(t), y, out)
        return out[:3], out[3:]

    def body_states(self, t: float, base_state) -> BodyStates:
        """The :class:`BodyStates` this engine hands to the loads at ``(t, base_state)``."""
        t = checks.time(t)
        if not self.lean:
            q, qd, qdd = self.schedule(t)
            if not self._set(base_state, q, qd, qdd):
                return BodyStates(*(np.full_like(a, np.nan) for a in self._buf_states))
            s = self._states(self._u)
            return BodyStates(*(a.copy() for a in s))
        y = np.zeros(6 + self._m)
        y[:6] = checks.base_state(base_state)
        tab, S = self._tab, DkSlot
        slots_ = (S.ORIGIN, S.ANGLE, S.COM, S.COM_VEL, S.OMEGA)
        if not _configure(checks.time(t), y, self._trows):
            return BodyStates(*(np.full_like(tab.get(s), np.nan) for s in slots_))
        plant, ctx = self.plant, self.context
        plant.SetPositionsAndVelocities(ctx, self._x)
        cpp, W = self._cpp, self._world
        _concat([cpp(ctx, B, p, W) for B, p in self._points], out=self._pose)
        _states_kernel(self._trows)
        return BodyStates(*(tab.get(s).copy() for s in slots_))

    def drake_body_states(self, t: float, base_state) -> BodyStates:
        """The body states from Drake's own spatial velocities (``V_WB``) instead of the
        planar Jacobian on Drake's poses (for tests: the two agree to round-off)."""
        q, qd, qdd = self.schedule(t)
        if not self._set(base_state, q, qd, qdd):
            return BodyStates(*(np.full_like(a, np.nan) for a in self._buf_states))
        return BodyStates(*(a.copy() for a in self._states(self._u)))


#: error-controlled integration schemes of Drake offered by ``drake-native`` (names of
#: ``pydrake.systems.analysis.GetIntegrationSchemes``)
INTEGRATORS = ("runge_kutta5", "runge_kutta3", "bogacki_shampine3", "radau3", "radau1",
               "implicit_euler")
#: the default scheme and target accuracy of ``drake-native`` (see :class:`DrakeNativeEngine`)
DEFAULT_INTEGRATOR = "runge_kutta5"
DEFAULT_ACCURACY = 1e-13

_NONFINITE = object()     # marker: a stage produced non-finite torques or forces
_NO_ADD = np.zeros((3, 3))     # no added mass (the base block as Drake gives it)
_NO_R = np.zeros(3)


def default_rotor_inertia(model) -> float:
    """kg·m²: the stowed system's rotational inertia about its COM (q = 0, θ = 0), at least 1.

    The reflected inertia ``drake-native`` puts on every joint: of the order of the joints'
    own hinge inertias, so that the articulated-body pivots stay well conditioned.
    """
    bodies = model.bodies
    origin = np.zeros((model.n, 2))
    for b in bodies[1:]:
        origin[b.index] = origin[b.parent] + np.asarray(b.hinge, float)
    m = np.array([b.mass for b in bodies], float)
    c = origin + np.array([b.com for b in bodies], float)
    G = (m[:, None] * c).sum(axis=0) / m.sum()
    I_G = float(np.sum([b.inertia for b in bodies]) + np.sum(m * ((c - G) ** 2).sum(axis=1)))
    return max(1.0, I_G)


class _Stage(LeafSystem):
    """Drives the simulated plant at every integrator stage (``drake-native``).

    Input ``plant_state`` (the plant's ``[q; v]``); output ``generalized_forces`` (Drake's
    velocity order), into the plant's applied generalized force input: the common loads as
    generalized forces ``Σ J_kᵀ F_k`` (:func:`_loads`) plus, on every joint, the torque
    ``τ + ρ q̈`` of one hybrid solve of the per-call plant at the stage's time and state
    (:meth:`DrakeNativeEngine._stage_forces`). One vector port, so Drake's own output cache
    makes it one solve per stage, and the plant's actuation input is left unconnected (zero).
    """

    def __init__(self, engine, sim: Plant):
        LeafSystem.__init__(self)
        self._engine = engine
        plant = sim.plant
        N = plant.num_positions() + plant.num_velocities()
        self.state_in = self.DeclareVectorInputPort("plant_state", N)
        self.forces_out = self.DeclareVectorOutputPort(
            "generalized_forces", plant.num_velocities(), self._calc_forces)
        self.failure = None           # the first exception of a stage, or _NONFINITE
        self.failure_time = None
        self.stages = 0               # stage evaluations (hybrid solves) so far

    def _evaluate(self, context, out):
        """The generalized forces of the stage at ``context`` into ``out`` (zero once a stage
        failed: Drake never sees the bad values). A stage at the time and state of the last
        one (Drake re-evaluates some after its cache was invalidated) reuses its answer."""
        if self.failure is None:
            t = context.get_time()
            try:
                done = self._engine._stage_forces(t, self.state_in.Eval(context), out)
            except BaseException as exc:         # re-raised after AdvanceTo returns
                self.failure = exc
                done = 0
            if done == 1:
                self.stages += 1
            elif done == 0:
                if self.failure is None:
                    self.failure = _NONFINITE    # a non-finite state, torque or force
                self.failure_time = t
        if self.failure is not None:
            out[:] = 0.0

    def forget(self):
        """Drop the memo (a new run starts)."""
        self._engine._forget()

    def _calc_forces(self, context, output):
        self._evaluate(context, output.get_mutable_value())


class DrakeNativeEngine(DrakeEngine):
    """Engine ``drake-native``: Drake's ``Simulator`` integrates the plant with error control.

    The simulated plant is the ``drake`` plant with a ``JointActuator`` on every joint. At every
    integrator stage a Drake ``LeafSystem`` (:class:`_Stage`) reads the plant's state and the
    time, runs the per-call hybrid solve of :class:`DrakeEngine` on that state (joints at the
    stage's integrated angles and rates, ``q̈`` from the schedule at the stage time), and
    outputs one vector into the plant's applied generalized force input: the common loads as
    generalized forces (as in ``accelerations``) plus the joint torques on the joints (the
    actuation input is left unconnected: zero). Drake's forward dynamics (articulated-body
    algorithm) then returns the solved base accelerations and the prescribed ``q̈``. The
    stage's solve is the lean call of :class:`DrakeEngine` (one table, the same Drake calls);
    a stage at the last stage's time and state reuses its answer.

    Massless bodies make the plant's mass matrix singular (a massless leaf, a mass-free
    subtree), and the articulated-body algorithm fails on them. Every joint of the simulated
    plant therefore gets a reflected (rotor) inertia ``ρ`` (``rotor_inertia``, default
    :func:`default_rotor_inertia`). In Drake it adds ``ρ`` to the joint's own diagonal entry
    of the mass matrix and nothing else; the torque applied is ``τ + ρ q̈`` with ``τ`` the
    physical joint torque, so the equations of motion are exactly those without it (the
    base rows of the mass matrix do not contain ``ρ``, and the joint rows carry ``ρ q̈`` on
    both sides). The reported torques are the physical ``τ``.

    The joints are integrated too (Drake has no prescribed motion). With ``reset_joints``
    (default) their angles and rates are set back to the schedule at every output row, as in
    ``mujoco-native``; in between they follow ``∫∫ q̈`` to the integrator's accuracy.

    Parameters
    ----------
    system : hmm_core.System
    integrator : one of :data:`INTEGRATORS` (default ``"runge_kutta5"``: Drake's embedded
        5(4) Runge–Kutta pair with error control)
    accuracy : target accuracy of the error control (default 1e-13). Drake bounds the local
        error of each step, so the global error is larger: on the paper's cases 1e-10 leaves
        about 1e-6 of each signal's range (as large as RK4's own error at dt = 0.005 s),
        1e-13 about 1e-9 to 1e-8 (docs/conventions.md, "Integration tier")
    max_step : s, largest step (default: the scenario's ``output_dt``)
    rotor_inertia : kg·m², the reflected inertia ρ of every joint (default
        :func:`default_rotor_inertia`); the results do not depend on it beyond round-off
    reset_joints : bool, put the joints back on the schedule at every output row

    ``accelerations`` and ``body_states`` are those of :class:`DrakeEngine`.
    """

    name = "drake-native"

    def __init__(self, system, integrator: str = DEFAULT_INTEGRATOR,
                 accuracy: float = DEFAULT_ACCURACY, max_step: float | None = None,
                 rotor_inertia: float | None = None, reset_joints: bool = True):
        refuse_hydrodynamics(system, "drake-native", (
            "the simulated plant has no place for a full 3x3 added mass on the base nor "
            "for the radiation memory states; engine drake solves the same model per call"))
        super().__init__(system)
        if integrator not in INTEGRATORS or integrator not in GetIntegrationSchemes():
            raise InputError("DrakeNativeEngine", "integrator", "one of " + ", ".join(INTEGRATORS),
                             integrator)
        accuracy = float(accuracy)
        if not (math.isfinite(accuracy) and 0.0 < accuracy < 1.0):
            raise InputError("DrakeNativeEngine", "accuracy", "a number in (0, 1)", accuracy)
        sc = system.scenario
        max_step = float(sc.output_dt if max_step is None else max_step)
        if not (math.isfinite(max_step) and max_step > 0.0):
            raise InputError("DrakeNativeEngine", "max_step", "a step > 0 s", max_step)
        rho = default_rotor_inertia(self.model) if rotor_inertia is None else float(rotor_inertia)
        if not (math.isfinite(rho) and rho > 0.0):
            raise InputError("DrakeNativeEngine", "rotor_inertia", "an inertia > 0 kg m^2", rotor_inertia)
        self._tab.get(DkSlot.RHO)[0] = rho
        self._scratch = np.zeros(self.n + 2)
        self.integrator_name = integrator
        self.accuracy = accuracy
        self.max_step = max_step
        self.rotor_inertia = rho
        self.reset_joints = bool(reset_joints)
        builder = DiagramBuilder()
        sim = build_plant(self.model, rotor_inertia=rho, builder=builder)
        for a, b in zip(sim.joints, self._p.joints):
            if (a.position_start(), a.velocity_start()) != (b.position_start(),
                                                            b.velocity_start()):
                raise RuntimeError("internal: the simulated plant's ordering differs")
        self.sim_plant = sim.plant
        self.stage = stage = builder.AddSystem(_Stage(self, sim))
        builder.Connect(sim.plant.get_state_output_port(), stage.state_in)
        builder.Connect(stage.forces_out, sim.plant.get_applied_generalized_force_input_port())
        self.diagram = builder.Build()
        self.simulator = Simulator(self.diagram)
        integ = ResetIntegratorFromFlags(self.simulator, integrator, max_step)
        integ.set_fixed_step_mode(False)
        integ.set_target_accuracy(accuracy)
        self.integrator = integ
        self._sim_context = self.simulator.get_mutable_context()
        self._plant_context = sim.plant.GetMyMutableContextFromRoot(self._sim_context)

        def monitor(root_context):
            if stage.failure is not None:
                return EventStatus.ReachedTermination(self.diagram, "stage failure")
            return EventStatus.DidNothing()
        self.simulator.set_monitor(monitor)
        self._jq = self.q_index[3:]
        self._jv = self.v_index[3:]
        self._bq = self.q_index[:3]
        self._bv = self.v_index[:3]

    # ------------------------------------------------------------------ the stage solve
    def _solve_x(self, t, x):
        """The hybrid solve at time ``t`` on Drake's full state ``x = [q; v]`` (finite; joints
        as given, q̈ from the schedule): ``(a_b, τ)`` (τ in model joint order, N·m)."""
        if self.lean:
            out = np.empty(self._nout)
            self._forget()                        # the stage memo holds another answer
            _configure_x(float(t), x, self._trows, self._scratch)
            self._forget()
            self._drake(float(t), self._ystage, out, 0)
            return out[:3], out[3:]
        self._general_x(t, x)
        return self._ab.copy(), self._tau.copy()

    def _general_x(self, t, x):
        """:meth:`_solve_x` with loads of one's own (Python); returns ``(force, torque, q̈)``."""
        self.plant.SetPositionsAndVelocities(self.context, x)
        self._u[:] = x[self.q_index]
        _, _, qdd = self.schedule(t)
        vdot = np.zeros(self.n + 2)
        vdot[self._jv] = qdd[1:]
        force, torque = self._dynamics(t, vdot)
        return force, torque, qdd

    def _stage_forces(self, t, x, out) -> int:
        """A stage of the simulated plant at ``(t, x)``: ``out`` (Drake's velocity order) ←
        the loads as generalized forces plus ``τ + ρ q̈`` on every joint. Returns 1 (solved),
        2 (the last stage's ``(t, x)``: its answer again) or 0 (``x`` or ``out`` not finite;
        Drake not called with a non-finite state)."""
        if self.lean:
            rows = self._trows
            done = _configure_x(t, x, rows, out)
            if done != 1:
                return done
            if not self._drake(t, self._ystage, out, 2):
                return 0
            _remember(rows, out)
            return 1
        if not np.all(np.isfinite(x)):
            return 0
        force, torque, qdd = self._general_x(t, x)
        S = DkSlot
        tab = self._tab
        _gen_forces(self._origin, self._comw, np.asarray(force, dtype=float).reshape(-1, 2),
                    np.asarray(torque, dtype=float).reshape(-1), tab.get(S.PATH),
                    tab.get(S.CENTER), self.v_index, out)
        out[self._jv] += self._tau + self.rotor_inertia * qdd[1:]
        return 1 if np.all(np.isfinite(out)) else 0

    def _forget(self):
        self._last[0] = 0.0

    def _set_sim_state(self, t, base_state):
        q, qd, _ = self.schedule(t)
        x = np.zeros(2 * (self.n + 2))
        N = self.n + 2
        x[self._bq] = base_state[:3]
        x[N + self._bv] = base_state[3:6]
        x[self._jq] = q[1:]
        x[N + self._jv] = qd[1:]
        self._sim_context.SetTime(float(t))
        self.sim_plant.SetPositionsAndVelocities(self._plant_context, x)

    def _reset_joints(self, t):
        q, qd, _ = self.schedule(t)
        x = self.sim_plant.GetPositionsAndVelocities(self._plant_context)
        N = self.n + 2
        x[self._jq] = q[1:]
        x[N + self._jv] = qd[1:]
        self.sim_plant.SetPositionsAndVelocities(self._plant_context, x)
        return x

    def _sim_x(self):
        return self.sim_plant.GetPositionsAndVelocities(self._plant_context)

    def _base(self, x):
        N = self.n + 2
        return np.concatenate((x[self._bq], x[N + self._bv]))

    def _advance(self, t_to) -> bool:
        """``AdvanceTo(t_to)``; False when a stage failed or Drake's integrator gave up."""
        try:
            self.simulator.AdvanceTo(float(t_to))
        except (RuntimeError, SystemExit) as exc:
            # RuntimeError: e.g. the error control's minimum step; SystemExit: pydrake's form of
            # a failed internal condition, e.g. a non-finite angle in the plant's kinematics
            # when the state blows up within a step
            if self.stage.failure is None:
                self._integrator_error = (exc, self._sim_context.get_time())
            return False
        return self.stage.failure is None

    def _raise_failure(self, res):
        st = self.stage
        if st.failure is _NONFINITE:
            ts = st.failure_time
            raise SimulationError(f"simulation stopped at t = {ts:.4f} s: base state is "
                                  "non-finite", ts, "base state", partial=res)
        if st.failure is not None:
            raise st.failure
        exc, ts = self._integrator_error
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        if "isfinite" in first or not np.all(np.isfinite(self._sim_x())):
            raise SimulationError(f"simulation stopped at t = {ts:.4f} s: base state is "
                                  "non-finite (in Drake's integrator)", ts, "base state",
                                  partial=res)
        raise SimulationError(f"simulation stopped at t = {ts:.4f} s: Drake's integrator "
                              f"failed ({first})", ts, "base state", partial=res)

    def _start(self, t, base_state):
        st = self.stage
        st.failure = st.failure_time = None
        st.forget()
        self._integrator_error = None
        self._set_sim_state(t, np.asarray(base_state, dtype=float))
        self.simulator.Initialize()

    # ------------------------------------------------------------------ public API
    def step(self, t: float, base_state, h: float):
        """The base state (6,) after advancing ``h`` from ``(t, base_state)`` (joints on the
        schedule at ``t``) with the error-controlled integrator."""
        t, h = checks.time(t), checks.time(h, "h")
        self._start(t, checks.base_state(base_state))
        if not self._advance(t + h):
            self._raise_failure(None)
        return self._base(self._sim_x())

    def simulate(self, progress=None, initial_state=None) -> Result:
        """The scenario with Drake's ``Simulator``; the same :class:`hmm_core.Result` as the others.

        Rows at the output times (``AdvanceTo`` each of them); the stop rules of the common
        RK4 (``hmm_core.reference.integrate.check_state`` at every row, a non-finite stage stops the run).

        Raises
        ------
        SimulationError
            Non-finite or runaway base state, or an integrator failure; ``partial`` holds the
            rows so far. Any exception of the loads is re-raised as it is.
        """
        system = self.system
        sc = system.scenario
        rows = sc.n_rows
        k = sc.steps_per_output
        dt = sc.dt
        y0 = checks.base_state(system.initial_base_state if initial_state is None
                               else initial_state, "initial_state").copy()
        self._start(0.0, y0)
        self.stage.stages = 0
        res = Result(system.model.names, engine=self.name, scenario=sc.name, capacity=rows)
        sched = self.schedule
        for r in range(rows):
            t = r * k * dt
            x = self._reset_joints(t) if (self.reset_joints and r > 0) else self._sim_x()
            y = self._base(x)
            if np.all(np.isfinite(x)):
                a, tq = self._solve_x(t, x)
            else:
                a, tq = np.full(3, np.nan), np.full(self.n - 1, np.nan)
            bad = check_state(y, y0, a, tq)
            if bad:
                raise stopped(t, *bad, res)
            res.append(t, y, system.base_com(y), tq, sched(t)[0], system.loads.wind_speed(t))
            if progress is not None:
                progress((r + 1) / rows)
            if r == rows - 1:
                break
            if not self._advance((r + 1) * k * dt):
                self._raise_failure(res)
        return res


@njit(cache=True, error_model="numpy")
def _assemble(base_state, q, qd, qdd, q_src, v_src, x, u, vdot):
    """Drake's ``x = [q; v]``, the model coordinates ``u`` and Drake's ``v̇``, into the buffers.

    ``u = [x, y, θ, q_2 … q_n]``; ``v̇`` (Drake order) holds 0 on the base and the prescribed
    ``q̈`` on the joints. ``q_src[i]``: the model coordinate at Drake position ``i`` (likewise
    ``v_src``).
    """
    N = q_src.shape[0]
    w = np.empty(N)
    a = np.zeros(N)
    for i in range(3):
        u[i] = base_state[i]
        w[i] = base_state[3 + i]
    for k in range(1, N - 2):
        u[k + 2] = q[k]
        w[k + 2] = qd[k]
        a[k + 2] = qdd[k]
    for i in range(N):
        x[i] = u[q_src[i]]
        x[N + i] = w[v_src[i]]
        vdot[i] = a[v_src[i]]


@njit(cache=True, error_model="numpy")
def _world_states(T, S, path, u, com_body, st):
    """World body states from the poses ``T`` (n, 3, 4) and spatial velocities ``S`` (n, 6),
    into ``st`` (``BodyArrays``: origin, angle, COM, COM velocity, ω).

    The rotation fixes each angle modulo 2π; the model coordinates (``path @ u``, the
    sum of the angles along the chain) fix its revolution count.
    """
    origin, angle, com, com_vel, omega = st.origin, st.angle, st.com, st.com_vel, st.omega
    n = T.shape[0]
    for k in range(n):
        c, s = T[k, 0, 0], T[k, 1, 0]
        angle[k] = chain_angle(math.atan2(s, c), path, k, u)
        frame_state_into(k, (T[k, 0, 3], T[k, 1, 3], c, s), (com_body[k, 0], com_body[k, 1]),
                         (S[k, 3], S[k, 4], S[k, 2]), origin, com, com_vel, omega)


@njit(cache=True, error_model="numpy")
def _wrenches(origin, com, force, torque, rows):
    """Rows ``[0, 0, τ + (c − o) × F, Fx, Fy, 0]`` (n, 6) into ``rows``: the loads about each
    frame origin, world axes."""
    n = origin.shape[0]
    for k in range(n):
        fx, fy = force[k, 0], force[k, 1]
        rows[k, 2] = moment_about(torque[k], com[k, 0], com[k, 1], fx, fy, origin[k, 0],
                                  origin[k, 1])
        rows[k, 3] = fx
        rows[k, 4] = fy


@njit(cache=True, error_model="numpy")
def _hybrid_general(M, r0, v_index, a_out, tau, M_add, r_add):
    """``a_b = (M_bb + M_add)⁻¹ (r_add − r0_b)``, ``τ_j = r0_j + M_jb a_b`` into ``a_out``
    (3,) and ``tau`` (n − 1,), model joint order (``M_add``, ``r_add``: the base hull's added
    mass in base coordinates, zero without)."""
    Mbb = np.empty((3, 3))
    rb = np.empty(3)
    for i in range(3):
        rb[i] = r_add[i] - r0[v_index[i]]
        for j in range(3):
            Mbb[i, j] = M[v_index[i], v_index[j]] + M_add[i, j]
    a_b = solve_spd3(Mbb, rb)
    for i in range(3):
        a_out[i] = a_b[i]
    m = v_index.shape[0] - 3
    for k in range(m):
        r = v_index[3 + k]
        acc = r0[r]
        for i in range(3):
            acc += M[r, v_index[i]] * a_b[i]
        tau[k] = acc


# ------------------------------------------------------------------ the lean calls
_S = DkSlot


@njit(inline="always")
def _to_drake(tab):
    """Drake's ``x = [q; v]`` and ``v̇`` (0 on the base, the prescribed q̈ on the joints)
    from the model coordinates U, W and QDDS; whether ``x`` is finite."""
    u, w, qdds = f1(tab, _S.U), f1(tab, _S.W), f1(tab, _S.QDDS)
    x, vdot = f1(tab, _S.X), f1(tab, _S.VDOT)
    qsrc, vsrc = i1(tab, _S.QSRC), i1(tab, _S.VSRC)
    N = qsrc.shape[0]
    finite = True
    for i in range(N):
        a = u[qsrc[i]]
        k = vsrc[i]
        b = w[k]
        x[i] = a
        x[N + i] = b
        vdot[i] = qdds[k - 2] if k >= 3 else 0.0
        if not (math.isfinite(a) and math.isfinite(b)):
            finite = False
    return finite


@njit(cache=True, error_model="numpy")
def _configure(t, y, tab):
    """The schedule at ``t``; the model coordinates from the base state ``y[:6]`` and the
    prescribed joints; Drake's ``x`` and ``v̇``. Returns whether Drake may be called (``x``
    finite: never hand ``SetPositionsAndVelocities`` a NaN, it aborts)."""
    case_schedule(t, tab)
    qs, qds = f1(tab, _S.QS), f1(tab, _S.QDS)
    u, w = f1(tab, _S.U), f1(tab, _S.W)
    for i in range(3):
        u[i] = y[i]
        w[i] = y[3 + i]
    for k in range(1, u.shape[0] - 2):
        u[k + 2] = qs[k]
        w[k + 2] = qds[k]
    return _to_drake(tab)


@njit(cache=True, error_model="numpy")
def _configure_x(t, xin, tab, out):
    """A ``drake-native`` stage at ``t`` on the simulated plant's state ``xin = [q; v]``
    (joints as integrated). Returns 0 when ``xin`` is not finite; 2 when ``(t, xin)`` is
    the last stage's (its answer copied into ``out``, nothing else done); else 1, with the
    schedule at ``t`` (for q̈), the model coordinates, Drake's ``x`` and ``v̇`` and the base
    state Y filled, and the stage remembered as the last (its answer by :func:`_remember`)."""
    last = f1(tab, _S.LAST)
    M = xin.shape[0]
    same = last[0] == 1.0 and last[1] == t
    i = 0
    while same and i < M:
        same = last[2 + i] == xin[i]
        i += 1
    if same:
        for j in range(out.shape[0]):
            out[j] = last[2 + M + j]
        return 2
    last[0] = 0.0
    case_schedule(t, tab)
    u, w, y = f1(tab, _S.U), f1(tab, _S.W), f1(tab, _S.Y)
    qidx, vidx = i1(tab, _S.QIDX), i1(tab, _S.VIDX)
    N = u.shape[0]
    for j in range(N):
        u[j] = xin[qidx[j]]
        w[j] = xin[N + vidx[j]]
    for i in range(3):
        y[i] = u[i]
        y[3 + i] = w[i]
    if not _to_drake(tab):
        return 0
    last[1] = t
    for j in range(M):
        last[2 + j] = xin[j]
    return 1


@njit(cache=True, error_model="numpy")
def _remember(tab, out):
    """The last stage's answer ``out`` (see :func:`_configure_x`)."""
    last = f1(tab, _S.LAST)
    M = 2 * out.shape[0]
    for j in range(out.shape[0]):
        last[2 + M + j] = out[j]
    last[0] = 1.0


@njit(inline="always")
def _body_states(tab):
    """Body states from Drake's point positions (POSE): origin and COM as Drake gives them, the
    angle of ``p(L e_x) − p(o)`` (unwrapped with the chain's coordinates); the velocities with the planar Jacobian on those poses:
    ``ω_k = Σ_i P_ki u̇_i``, ``v_c = [ẋ, ẏ] + Σ_i P_ki u̇_i ẑ × (c_k − o_i)`` (``o_i`` the
    frame origin of the body that coordinate ``i`` turns, P = PATH)."""
    pose, path = f2(tab, _S.POSE), f2(tab, _S.PATH)
    center, u, w = i1(tab, _S.CENTER), f1(tab, _S.U), f1(tab, _S.W)
    origin, angle, com = f2(tab, _S.ORIGIN), f1(tab, _S.ANGLE), f2(tab, _S.COM)
    com_vel, omega = f2(tab, _S.COM_VEL), f1(tab, _S.OMEGA)
    n, N = origin.shape[0], u.shape[0]
    for k in range(n):
        r = 3 * k
        ox, oy = pose[r, 0], pose[r + 1, 0]
        angle[k] = chain_angle(math.atan2(pose[r + 1, 2] - oy, pose[r, 2] - ox), path, k, u)
        origin[k, 0], origin[k, 1] = ox, oy
        com[k, 0], com[k, 1] = pose[r, 1], pose[r + 1, 1]
    for k in range(n):
        om, vx, vy = 0.0, w[0], w[1]
        for j in range(2, N):
            if path[k, j] != 0.0:
                b = center[j]
                wj = w[j]
                om += wj
                vx -= wj * (com[k, 1] - origin[b, 1])
                vy += wj * (com[k, 0] - origin[b, 0])
        omega[k] = om
        com_vel[k, 0] = vx
        com_vel[k, 1] = vy


@njit(cache=True, error_model="numpy")
def _states_kernel(tab):
    """:func:`_body_states` alone (``body_states``)."""
    _body_states(tab)


@njit(cache=True, error_model="numpy")
def _loads(t, y, tab):
    """Body states from Drake's poses, the common loads on them, and the loads as Drake's
    generalized forces (GF, Drake's velocity order): ``Q = Σ_k J_kᵀ [F_k; τ_k]`` with the
    planar Jacobian of each COM, ``Q_x = Σ F_x``, ``Q_y = Σ F_y``, and for coordinate ``i``
    (θ or a joint) ``Q_i = Σ_k P_ki (τ_k + (c_k − o_i) × F_k)``."""
    _body_states(tab)
    case_loads(t, y, tab)
    _gen_forces(f2(tab, _S.ORIGIN), f2(tab, _S.COM), f2(tab, _S.FORCE), f1(tab, _S.TORQUE),
                f2(tab, _S.PATH), i1(tab, _S.CENTER), i1(tab, _S.VIDX), f1(tab, _S.GF))


@njit(cache=True, error_model="numpy")
def _gen_forces(origin, com, force, torque, path, center, vidx, gf):
    """The loads (world force at each COM, torque about it) as generalized forces ``gf`` in
    Drake's velocity order (see :func:`_loads`)."""
    n, N = force.shape[0], vidx.shape[0]
    fx = 0.0
    fy = 0.0
    for k in range(n):
        fx += force[k, 0]
        fy += force[k, 1]
    gf[vidx[0]] = fx
    gf[vidx[1]] = fy
    for j in range(2, N):
        b = center[j]
        ox, oy = origin[b, 0], origin[b, 1]
        acc = 0.0
        for k in range(n):
            if path[k, j] != 0.0:
                acc += moment_about(torque[k], com[k, 0], com[k, 1], force[k, 0], force[k, 1],
                                    ox, oy)
        gf[vidx[j]] = acc


@njit(cache=True, error_model="numpy")
def _hybrid(y, tab, M, r0, out, rate):
    """The hybrid solve on Drake's ``M = CalcMassMatrix`` and ``r0 = CalcInverseDynamics(v̇,
    loads) = M v̇ + C v − Q``: ``a_b`` from ``(M_bb [+ M_add]) a_b = −r0_b [+ r_add]``,
    ``τ_j = r0_j + M_jb a_b``. ``rate = 0``: ``out = [a_b, τ_2 … τ_n]``; ``rate = 1``:
    ``out = [ẋ, ẏ, θ̇, a_b, aux rates]``; ``rate = 2`` (a ``drake-native`` stage): ``out``
    (Drake's velocity order) ← the generalized forces to apply to the simulated plant, the
    loads ``Q`` plus ``τ_j + ρ q̈_j`` on each joint. Returns whether ``out`` is finite."""
    vidx = i1(tab, _S.VIDX)
    v0, v1, v2 = vidx[0], vidx[1], vidx[2]
    ab = np.empty(3)
    base_solve((M[v0, v0], M[v0, v1], M[v0, v2], M[v1, v1], M[v1, v2], M[v2, v2]),
               (-r0[v0], -r0[v1], -r0[v2]), tab, ab)
    a0, a1, a2 = ab[0], ab[1], ab[2]
    if rate == 1:
        for i in range(3):
            out[i] = y[3 + i]
            out[3 + i] = ab[i]
        case_aux_rate(y, tab, out)
    elif rate == 0:
        out[0], out[1], out[2] = a0, a1, a2
        for k in range(vidx.shape[0] - 3):
            r = vidx[3 + k]
            out[3 + k] = r0[r] + M[r, v0] * a0 + M[r, v1] * a1 + M[r, v2] * a2
        hull_joint_torques(tab, (a0, a1, a2), out, 3)
    else:
        gf, qdds, rho = f1(tab, _S.GF), f1(tab, _S.QDDS), f1(tab, _S.RHO)[0]
        for i in range(3):
            out[vidx[i]] = gf[vidx[i]]
        for k in range(vidx.shape[0] - 3):
            r = vidx[3 + k]
            tau = r0[r] + M[r, v0] * a0 + M[r, v1] * a1 + M[r, v2] * a2
            out[r] = gf[r] + (tau + rho * qdds[k + 1])
    finite = True
    for i in range(out.shape[0]):
        if not math.isfinite(out[i]):
            finite = False
    return finite
