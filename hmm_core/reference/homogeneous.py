"""Legnani's homogeneous-matrix method (paper §2–3), planar use of 4×4 matrices.

Notation (Pinocchio-style frame names): ``M_0_k`` is frame k in frame 0,
``W_0_k`` and ``H_0_k`` its velocity and acceleration matrices in frame 0,
``J_k`` the pseudo-inertia, ``Phi_k`` the action matrix.

Matrices (all 4×4):

* position ``M = [[R, t], [0, 1]]`` (Eq. 1);
* velocity ``W = Ṁ M⁻¹ = [[ω̃, v₀], [0, 0]]`` (Eq. 3), ``v₀`` the velocity of
  the body point passing through the reference origin;
* acceleration ``H = Ẇ + W² = [[ω̃̇ + ω̃², a₀], [0, 0]]`` (Eq. 5);
* pseudo-inertia ``J = ∫ [r; 1][r; 1]ᵀ dm`` (Eq. 11);
* action ``Φ = [[c̃, f], [−fᵀ, 0]]`` (Eq. 9), ``c`` the torque about the
  reference origin;
* Newton–Euler: ``Φ = skew(H J)`` with ``skew(X) = X − Xᵀ`` (Eq. 15–16).
"""
from __future__ import annotations

import numpy as np

# index helpers for the planar components of 4×4 matrices
_TZ = (1, 0)   # z-rotation entry (ω, α, c_z) in W, H, Φ
_FX = (0, 3)
_FY = (1, 3)


def skew(X):
    """``X − Xᵀ`` (the paper's skew operator)."""
    return X - X.T


def rot_z(theta: float):
    """Position matrix of a rotation by ``theta`` (rad) about z."""
    c, s = np.cos(theta), np.sin(theta)
    M = np.eye(4)
    M[0, 0], M[0, 1], M[1, 0], M[1, 1] = c, -s, s, c
    return M


def trans(x: float, y: float):
    """Position matrix of a translation by ``(x, y)`` (m)."""
    M = np.eye(4)
    M[0, 3], M[1, 3] = x, y
    return M


def pose(x: float, y: float, theta: float):
    """``M`` of a frame at ``(x, y)`` turned by ``theta``: ``trans(x, y) · rot_z(theta)``."""
    M = rot_z(theta)
    M[0, 3], M[1, 3] = x, y
    return M


def inverse(M):
    """Inverse of a position matrix: ``[[Rᵀ, −Rᵀ t], [0, 1]]``."""
    Mi = np.eye(4)
    R = M[:3, :3]
    Mi[:3, :3] = R.T
    Mi[:3, 3] = -R.T @ M[:3, 3]
    return Mi


def velocity_matrix(omega: float, v0):
    """``W`` for angular velocity ``omega`` (rad/s) and velocity ``v0`` of the point at the origin."""
    W = np.zeros((4, 4))
    W[0, 1], W[1, 0] = -omega, omega
    W[0, 3], W[1, 3] = v0[0], v0[1]
    return W


def acceleration_matrix(alpha: float, omega: float, a0):
    """``H = [[α̃ + ω̃², a0], [0, 0]]`` (Eq. 5), ``a0`` the acceleration of the point at the origin."""
    H = np.zeros((4, 4))
    H[0, 0] = H[1, 1] = -omega * omega
    H[0, 1], H[1, 0] = -alpha, alpha
    H[0, 3], H[1, 3] = a0[0], a0[1]
    return H


def rotation_generator(point):
    """``L``: the velocity matrix of a unit angular velocity about ``point`` (m).

    A joint turning at ``q̇`` about ``point`` has ``W = q̇ L`` and
    ``H = q̈ L + q̇² L²``.
    """
    return velocity_matrix(1.0, (point[1], -point[0]))


def pseudo_inertia(mass: float, com, inertia: float):
    """Pseudo-inertia ``J`` (Eq. 11) in the body's frame.

    The model gives only the in-plane polar moment ``inertia`` about the COM
    (``I_xx + I_yy`` of the paper's Table 2). Planar dynamics depend on
    ``J_xx + J_yy`` only (``J_xy`` and the split cancel in ``skew(H J)`` for
    every planar ``H``), so the split is taken as ``I/2`` each, about the COM.
    """
    cx, cy = float(com[0]), float(com[1])
    J = np.zeros((4, 4))
    J[0, 0] = 0.5 * inertia + mass * cx * cx
    J[1, 1] = 0.5 * inertia + mass * cy * cy
    J[0, 1] = J[1, 0] = mass * cx * cy
    J[0, 3] = J[3, 0] = mass * cx
    J[1, 3] = J[3, 1] = mass * cy
    J[3, 3] = mass
    return J


def action_matrix(force, torque_origin: float):
    """``Φ`` (Eq. 9) for a force ``(f_x, f_y)`` and a z-torque about the reference origin."""
    P = np.zeros((4, 4))
    P[0, 1], P[1, 0] = -torque_origin, torque_origin
    P[0, 3], P[1, 3] = force[0], force[1]
    P[3, 0], P[3, 1] = -force[0], -force[1]
    return P


def action_components(S):
    """``(c_z, f_x, f_y)`` of a skew (action-like) matrix."""
    return np.array([S[_TZ], S[_FX], S[_FY]])


def transform_velocity(M_r_s, W_s):
    """Eq. 7/8: ``W_(r) = M_r_s W_(s) M_r_s⁻¹`` (also for H)."""
    return M_r_s @ W_s @ inverse(M_r_s)


def transform_action(M_r_s, Phi_s):
    """Eq. 12–14: ``Φ_(r) = M_r_s Φ_(s) M_r_sᵀ`` (also for Γ and J)."""
    return M_r_s @ Phi_s @ M_r_s.T


def moment_about(S, point) -> float:
    """z-moment about ``point`` (world) of the wrench held in skew matrix ``S`` (about the origin)."""
    cz, fx, fy = action_components(S)
    return float(cz - (point[0] * fy - point[1] * fx))


def base_velocity_matrix(state):
    """``W_0_1 = Ṁ M⁻¹`` for a base state ``[x, y, θ, ẋ, ẏ, θ̇]``: ``v₀ = ṫ − ω × t``."""
    x, y, _, xd, yd, w = state
    return velocity_matrix(w, (xd + w * y, yd - w * x))


def base_velocity_rate(state, acc):
    """``Ẇ_0_1`` for a base state and its accelerations ``[ẍ, ÿ, θ̈]``.

    Differentiating ``W = [[ω̃, ṫ − ω̃ t]]`` gives ``[[α̃, ẗ − α̃ t − ω̃ ṫ]]``.
    """
    x, y, _, xd, yd, w = state
    ax, ay, al = acc
    Wd = np.zeros((4, 4))
    Wd[0, 1], Wd[1, 0] = -al, al
    Wd[0, 3] = ax + al * y + w * yd
    Wd[1, 3] = ay - al * x - w * xd
    return Wd
