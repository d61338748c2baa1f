"""Identities of the homogeneous-matrix method (paper Eq. 3–17) checked numerically."""
import numpy as np
import pytest

from hmm_core import HMMSolver
from hmm_core.reference import homogeneous as hm

RNG = np.random.default_rng(42)


def _random_M():
    return hm.pose(*RNG.uniform(-3, 3, 2), RNG.uniform(-np.pi, np.pi))


def _base_trajectory(t):
    """A smooth base motion with its exact rates: returns state (6,) and acc (3,)."""
    c = np.array([[0.2, 0.3, -0.1], [-0.9, 0.1, 0.05], [0.05, -0.2, 0.3]])  # x, y, θ coeffs
    w = np.array([0.7, 1.3, 0.9])
    pos = c[:, 0] + c[:, 1] * np.sin(w * t) + c[:, 2] * t ** 2
    vel = c[:, 1] * w * np.cos(w * t) + 2 * c[:, 2] * t
    acc = -c[:, 1] * w ** 2 * np.sin(w * t) + 2 * c[:, 2]
    return np.concatenate((pos, vel)), acc


def test_W_is_Mdot_Minv_and_H_is_Wdot_plus_W2_by_finite_differences(paper_seq15):
    sol = HMMSolver(paper_seq15.model, paper_seq15.scenario.schedule, paper_seq15.loads)
    h = 1e-5
    for t in (1.3, 4.0, 6.2, 9.7, 12.1):
        s, a = _base_trajectory(t)
        M, W, Hs, _, _ = sol.kinematics(t, s)
        Mp, Wp, _, _, _ = sol.kinematics(t + h, _base_trajectory(t + h)[0])
        Mm, Wm, _, _, _ = sol.kinematics(t - h, _base_trajectory(t - h)[0])
        H = Hs + hm.base_velocity_rate(s, a)
        for k in range(len(M)):
            Mdot = (Mp[k] - Mm[k]) / (2 * h)
            assert np.allclose(Mdot @ hm.inverse(M[k]), W[k], atol=1e-8)     # Eq. 3: W = Ṁ M⁻¹
            Wdot = (Wp[k] - Wm[k]) / (2 * h)
            assert np.allclose(Wdot + W[k] @ W[k], H[k], atol=1e-7)          # Eq. 5: H = Ẇ + W²


def test_velocity_and_acceleration_of_points_eq4_eq6():
    for _ in range(50):
        th, w, al = RNG.uniform(-2, 2, 3)
        v0, a0 = RNG.uniform(-2, 2, 2), RNG.uniform(-2, 2, 2)
        W = hm.velocity_matrix(w, v0)
        H = hm.acceleration_matrix(al, w, a0)
        P = np.array([*RNG.uniform(-3, 3, 2), 0.0, 1.0])
        r = P[:2]
        v_vec = v0 + w * np.array([-r[1], r[0]])
        a_vec = a0 + al * np.array([-r[1], r[0]]) - w * w * r
        assert np.allclose((W @ P)[:2], v_vec, atol=1e-13)
        assert np.allclose((H @ P)[:2], a_vec, atol=1e-13)


def test_transformation_rules_eq7_eq8():
    for _ in range(50):
        M = _random_M()
        W_s = hm.velocity_matrix(RNG.normal(), RNG.normal(size=2))
        H_s = hm.acceleration_matrix(RNG.normal(), RNG.normal(), RNG.normal(size=2))
        P_s = np.array([*RNG.normal(size=2), 0.0, 1.0])
        W_r = hm.transform_velocity(M, W_s)
        H_r = hm.transform_velocity(M, H_s)
        # the same point's velocity/acceleration, seen in r, is the rotated vector
        assert np.allclose(W_r @ (M @ P_s), M @ (W_s @ P_s), atol=1e-12)
        assert np.allclose(H_r @ (M @ P_s), M @ (H_s @ P_s), atol=1e-12)


def test_transformation_rules_eq12_to_14():
    for _ in range(50):
        M = _random_M()
        R, t = M[:2, :2], M[:2, 3]
        f_s, c_s = RNG.normal(size=2), RNG.normal()
        Phi_r = hm.transform_action(M, hm.action_matrix(f_s, c_s))
        f_r = R @ f_s
        c_r = c_s + t[0] * f_r[1] - t[1] * f_r[0]          # torque about the new origin
        assert np.allclose(hm.action_components(Phi_r), [c_r, *f_r], atol=1e-12)
        # J: pseudo-inertia of point masses, computed directly in r
        pts = RNG.normal(size=(4, 2))
        ms = RNG.uniform(0.5, 2.0, 4)
        J_s = sum(m * np.outer([*p, 0, 1], [*p, 0, 1]) for m, p in zip(ms, pts))
        J_r = sum(m * np.outer(M @ [*p, 0, 1], M @ [*p, 0, 1]) for m, p in zip(ms, pts))
        assert np.allclose(hm.transform_action(M, J_s), J_r, atol=1e-12)
        # Γ = skew(W J) (Eq. 17) transforms like Φ (Eq. 13)
        W_s = hm.velocity_matrix(RNG.normal(), RNG.normal(size=2))
        G_s = hm.skew(W_s @ J_s)
        G_r = hm.skew(hm.transform_velocity(M, W_s) @ J_r)
        assert np.allclose(hm.transform_action(M, G_s), G_r, atol=1e-11)


def test_skew_HJ_of_one_body_is_newton_euler_by_hand():
    for _ in range(50):
        m, I = RNG.uniform(1, 100), RNG.uniform(1, 50)
        com = RNG.normal(size=2)
        M = _random_M()
        J0 = hm.transform_action(M, hm.pseudo_inertia(m, com, I))
        al, w = RNG.normal(size=2)
        a0 = RNG.normal(size=2)
        H = hm.acceleration_matrix(al, w, a0)
        rG = (M @ [*com, 0, 1])[:2]
        aG = a0 + al * np.array([-rG[1], rG[0]]) - w * w * rG
        F = m * aG
        tau_O = I * al + rG[0] * F[1] - rG[1] * F[0]      # about the world origin
        assert np.allclose(hm.action_components(hm.skew(H @ J0)), [tau_O, *F],
                           rtol=1e-12, atol=1e-10)


def test_pseudo_inertia_split_does_not_matter():
    """Planar dynamics depend on J_xx + J_yy only (the I/2 split is a free choice)."""
    J = hm.pseudo_inertia(3.0, (0.4, -0.2), 2.0)
    J2 = J.copy()
    J2[0, 0] += 0.7
    J2[1, 1] -= 0.7
    J2[0, 1] = J2[1, 0] = J[0, 1] + 0.3
    for _ in range(20):
        H = hm.acceleration_matrix(*RNG.normal(size=2), RNG.normal(size=2))
        assert np.allclose(hm.skew(H @ J), hm.skew(H @ J2), atol=1e-13)


def test_base_velocity_rate_matches_finite_difference():
    h = 1e-6
    for t in (0.3, 2.0, 5.5):
        s, a = _base_trajectory(t)
        Wd = (hm.base_velocity_matrix(_base_trajectory(t + h)[0])
              - hm.base_velocity_matrix(_base_trajectory(t - h)[0])) / (2 * h)
        assert np.allclose(Wd, hm.base_velocity_rate(s, a), atol=1e-8)


def test_eq23_solution_satisfies_eq18(paper_seq15):
    """Σ_k [−skew(H_0_k J_k) + Φ_k] = 0 (Eq. 18) with the solved Ẇ_0_1."""
    sol = HMMSolver(paper_seq15.model, paper_seq15.scenario.schedule, paper_seq15.loads)
    for t in (0.0, 3.0, 7.5, 11.0):
        s, _ = _base_trajectory(t)
        s[1] -= 0.9
        e = sol.evaluate(t, s)
        total = sum(-hm.skew(e.H[k] @ e.J[k]) + e.Phi[k] for k in range(len(e.H)))
        scale = paper_seq15.model.total_mass * 9.81 * 5.0
        assert np.max(np.abs(total)) <= 1e-12 * scale
        # and H_0_1 applied to the base origin is the returned acceleration (Eq. 6)
        assert np.allclose((e.H[0] @ e.M[0][:, 3])[:2], e.base_acc[:2], atol=1e-12)
