"""Small compiled linear solves the engines share (no engine imports a solver for them).

* :func:`cholesky_solve3`: Cholesky for a symmetric positive definite 3×3 (the base
  block of the mass matrix in the Pinocchio, MuJoCo and Drake engines; Eq. 23 with the
  added mass in engine ``hmm``), and :func:`solve_spd3`, the same into a new array.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def cholesky_solve3(M, b):
    """``x`` of ``M x = b`` for a symmetric positive definite 3×3 ``M`` given by its upper
    triangle ``M = (m00, m01, m02, m11, m12, m22)``, ``b = (b0, b1, b2)`` (Cholesky, no
    pivoting, no branches): the base block of the mass matrix in the Pinocchio, MuJoCo and
    Drake engines, and Eq. 23 with the added mass in engine ``hmm``. Returns ``(x0, x1,
    x2)``."""
    m00, m01, m02, m11, m12, m22 = M
    b0, b1, b2 = b
    l00 = math.sqrt(m00)
    l10 = m01 / l00
    l20 = m02 / l00
    l11 = math.sqrt(m11 - l10 * l10)
    l21 = (m12 - l20 * l10) / l11
    l22 = math.sqrt(m22 - l20 * l20 - l21 * l21)
    y0 = b0 / l00
    y1 = (b1 - l10 * y0) / l11
    y2 = (b2 - l20 * y0 - l21 * y1) / l22
    x2 = y2 / l22
    x1 = (y1 - l21 * x2) / l11
    return (y0 - l10 * x1 - l20 * x2) / l00, x1, x2


@njit(cache=True, error_model="numpy")
def solve_spd3(A, b):
    """``A x = b`` for a symmetric positive definite 3×3 ``A`` (:func:`cholesky_solve3`; only
    the upper triangle is read), as a new array: the Python paths of the adapters."""
    x = np.empty(3)
    x[0], x[1], x[2] = cholesky_solve3((A[0, 0], A[0, 1], A[0, 2], A[1, 1], A[1, 2], A[2, 2]),
                                       (b[0], b[1], b[2]))
    return x
