"""The homogeneous-matrix solver of the paper (§2–3, Eq. 23), for any tree of bodies.

Given ``t`` and the base state, the joint angles come from the schedule; the
solver composes the position, velocity and acceleration matrices along the
tree (Eq. 2, 7, 8 and Legnani's composition rules), hands the body states to
the common load interface, turns the loads into action matrices, solves
Eq. 23 for ``Ẇ_0_1`` and takes the joint torques from the action matrices of
each joint's subtree (docs/model.md §6).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hmm_core.problem import checks
from hmm_core.reference import homogeneous as hm
from hmm_core.loads.common import BodyStates, Loads


@dataclass
class Evaluation:
    """Everything one solve computes (frame 0 = world).

    M, W, H, J, Phi : (n, 4, 4) position, velocity, acceleration, pseudo-inertia
                      and action matrices of every body, in frame 0
    H_star          : (n, 4, 4) acceleration matrices with ``Ẇ_0_1`` set to zero
    Wdot_01         : (4, 4) the base's ``Ẇ_0_1``
    states          : BodyStates handed to the loads
    force, torque   : the loads (world force at COM (n, 2) N, torque about COM (n,) N·m)
    base_acc        : (3,) ``[ẍ, ÿ, θ̈]`` of the base frame origin (m/s², rad/s²)
    joint_torques   : (n−1,) ``τ_2 … τ_n`` (N·m), parent on child, counter-clockwise positive
    q, qd, qdd      : (n,) prescribed joint angles and their rates (entry 0 unused)
    """

    M: np.ndarray
    W: np.ndarray
    H: np.ndarray
    H_star: np.ndarray
    J: np.ndarray
    Phi: np.ndarray
    Wdot_01: np.ndarray
    states: BodyStates
    force: np.ndarray
    torque: np.ndarray
    base_acc: np.ndarray
    joint_torques: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


class HMMSolver:
    """Reference implementation of the homogeneous-matrix method.

    Parameters
    ----------
    model : hmm_core.problem.model.Model
    schedule : callable ``t -> (q, qd, qdd)``, each (n,)
    loads : hmm_core.loads.common.Loads
    reference : bool
        True (default): use the plain numpy schedule and loads
        (``Schedule.reference``, ``Loads.evaluate_reference``) so that this
        solver contains no compiled code at all; False: the compiled ones the
        other engines use.
    """

    def __init__(self, model, schedule, loads, reference: bool = True):
        self.model = model
        self.schedule = getattr(schedule, "reference", schedule) if reference else schedule
        self.loads = loads
        # a loads object other than the built-in one is always called as it is
        builtin = type(loads) is Loads
        self._evaluate_loads = (loads.evaluate_reference if reference and builtin
                                else loads.evaluate)
        self.parent = [b.parent for b in model.bodies]
        self.hinge_M = [hm.trans(*b.hinge) for b in model.bodies]
        self.L_local = [hm.rotation_generator(b.hinge) for b in model.bodies]
        self.J_body = [hm.pseudo_inertia(b.mass, b.com, b.inertia) for b in model.bodies]
        self.com_h = [np.array([b.com[0], b.com[1], 0.0, 1.0]) for b in model.bodies]
        self.subtree = [model.subtree(i) for i in range(model.n)]   # body indices below joint i
        # Eq. 23 right-hand side is linear in Ẇ_0_1 = α E_α + a_x E_x + a_y E_y
        E = np.zeros((3, 4, 4))
        E[0, 0, 1], E[0, 1, 0] = -1.0, 1.0
        E[1, 0, 3] = 1.0
        E[2, 1, 3] = 1.0
        self._E = E

    def kinematics(self, t: float, base_state):
        """Position and velocity matrices, ``H*`` and body states at ``t``."""
        n = self.model.n
        t = checks.time(t)
        x, y, th, xd, yd, thd = (float(v) for v in checks.base_state(base_state))
        q, qd, qdd = self.schedule(t)
        M = np.empty((n, 4, 4))
        W = np.empty((n, 4, 4))
        Hs = np.empty((n, 4, 4))
        M[0] = hm.pose(x, y, th)
        W[0] = hm.base_velocity_matrix((x, y, th, xd, yd, thd))   # W_0_1 = Ṁ M⁻¹
        Hs[0] = W[0] @ W[0]                       # H*_0_1 = W_0_1²
        angle = np.empty(n)
        angle[0] = th
        for k in range(1, n):
            p = self.parent[k]
            M_pk = self.hinge_M[k] @ hm.rot_z(q[k])     # M_p_k = Trans(hinge) · Rot_z(q)
            M[k] = M[p] @ M_pk                          # Eq. 2
            L0 = hm.transform_velocity(M[p], self.L_local[k])   # Eq. 7: generator in frame 0
            W_pk = qd[k] * L0                           # W_p_k(0)
            H_pk = qdd[k] * L0 + qd[k] ** 2 * (L0 @ L0)  # H_p_k(0) = Ẇ + W²
            W[k] = W[p] + W_pk
            Hs[k] = Hs[p] + H_pk + 2.0 * W[p] @ W_pk    # Coriolis term 2 W_0_p W_p_k
            angle[k] = angle[p] + q[k]
        com = np.einsum("kij,kj->ki", M, np.array(self.com_h))
        com_vel = np.einsum("kij,kj->ki", W, com)
        states = BodyStates(origin=M[:, :2, 3].copy(), angle=angle, com=com[:, :2].copy(),
                            com_vel=com_vel[:, :2].copy(), omega=W[:, 1, 0].copy())
        return M, W, Hs, states, (q, qd, qdd)

    def evaluate(self, t: float, base_state, aux=None) -> Evaluation:
        """One solve at ``t``; ``aux``: the loads' auxiliary states (the base hull's radiation
        memory, ``Loads.aux_size``; None: at rest)."""
        n = self.model.n
        t = checks.time(t)
        M, W, Hs, states, (q, qd, qdd) = self.kinematics(t, base_state)
        force, torque = (self._evaluate_loads(t, states) if aux is None
                         else self._evaluate_loads(t, states, aux))
        J = np.empty((n, 4, 4))
        Phi = np.empty((n, 4, 4))
        for k in range(n):
            J[k] = hm.transform_action(M[k], self.J_body[k])   # Eq. 14: J_k(0)
            c = states.com[k]
            tau0 = torque[k] + c[0] * force[k, 1] - c[1] * force[k, 0]
            Phi[k] = hm.action_matrix(force[k], tau0)
        # Eq. 23: skew(Σ H*_k J_k) − Σ Φ_k = skew(−Ẇ_0_1 J_tot)
        lhs = hm.skew(np.einsum("kij,kjl->il", Hs, J)) - Phi.sum(axis=0)
        J_tot = J.sum(axis=0)
        B = np.column_stack([hm.action_components(hm.skew(-E @ J_tot)) for E in self._E])
        rhs = hm.action_components(lhs)
        hydro = getattr(self.loads, "hydro", None)
        added = hydro is not None and hydro.spec.added_mass
        if added:
            # the added mass −A∞ a of the hulls, linear in u: each hull's a = H_0_k [P; 1]
            # (and θ̈_k) = a* + G u, H_0_k = H*_0_k + Ẇ_0_1 (Eq. 6: Ẇ_0_1 moves every body)
            G = np.zeros((hydro.d, 3))
            a_star = np.zeros(hydro.d)
            P_w = []
            for h, k in enumerate(hydro.hulls):
                p = M[k] @ np.array([hydro.P_body[h, 0], hydro.P_body[h, 1], 0.0, 1.0])
                P_w.append(p)
                a_star[3 * h:3 * h + 2] = (Hs[k] @ p)[:2]
                a_star[3 * h + 2] = Hs[k][1, 0]
                G[3 * h:3 * h + 3] = [[-p[1], 1.0, 0.0], [p[0], 0.0, 1.0], [1.0, 0.0, 0.0]]
            # the wrench −A∞ a at P has the action components (c_z, f_x, f_y) = Gᵀ (−A∞ a)
            GA = G.T @ hydro.A_inf
            B = B - GA @ G
            rhs = rhs + GA @ a_star
        try:
            u = np.linalg.solve(B, rhs)
        except np.linalg.LinAlgError:    # a non-finite or degenerate state: the run stops on it
            u = np.full(3, np.nan)
        Wdot = np.einsum("a,aij->ij", u, self._E)
        H = Hs + Wdot
        if added:                        # the hulls' added-mass loads, in the torques' Φ
            f = -(hydro.A_inf @ (a_star + G @ u))
            for h, k in enumerate(hydro.hulls):
                fx, fy, mz = f[3 * h:3 * h + 3]
                p = P_w[h]
                Phi[k] = Phi[k] + hm.action_matrix(np.array([fx, fy]),
                                                   mz + p[0] * fy - p[1] * fx)
        # base frame origin acceleration: P̈ = H_0_1 P (Eq. 6)
        P = M[0, :, 3]
        acc = H[0] @ P
        base_acc = np.array([acc[0], acc[1], u[0]])
        # joint torques: z-moment about hinge i of Σ_subtree [skew(H J) − Φ]
        D = np.array([hm.skew(H[k] @ J[k]) for k in range(n)]) - Phi
        tau = np.empty(n - 1)
        for i in range(1, n):
            S = D[self.subtree[i]].sum(axis=0)
            tau[i - 1] = hm.moment_about(S, M[i, :2, 3])
        return Evaluation(M=M, W=W, H=H, H_star=Hs, J=J, Phi=Phi, Wdot_01=Wdot, states=states,
                          force=force, torque=torque, base_acc=base_acc, joint_torques=tau,
                          q=q, qd=qd, qdd=qdd)

    def aux_rate(self, t: float, base_state, aux):
        """The loads' auxiliary states' rates at ``(t, base_state)`` on this solver's body
        states (the hulls' velocities)."""
        states = self.kinematics(t, base_state)[3]
        return self.loads.aux_rate(base_state, aux, states)

    def accelerations(self, t: float, base_state, aux=None):
        """``(base_acc (3,), joint_torques (n−1,))`` in m/s², rad/s² and N·m."""
        e = self.evaluate(t, base_state, aux)
        return e.base_acc, e.joint_torques
