"""Small compiled linear solves the engines share (no engine imports a solver for them).

* :func:`solve3`: Gaussian elimination with partial pivoting, 3×3, into a given
  output (the in-house solver's Eq. 23);
* :func:`solve_spd3`: Cholesky for a symmetric positive definite 3×3 (the base
  block of the mass matrix in the Pinocchio, MuJoCo and Drake engines).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def solve3(A, b, a, r, x):
    """Gaussian elimination with partial pivoting for a 3×3 system, the answer into ``x``
    (``a``, ``r``: work arrays)."""
    for i in range(3):            # element loops: an array-to-array slice assignment would
        for j in range(3):        # make numba compile its generic setitem (seconds)
            a[i, j] = A[i, j]
        r[i] = b[i]
    for c in range(3):
        piv = c
        for i in range(c + 1, 3):
            if abs(a[i, c]) > abs(a[piv, c]):
                piv = i
        if piv != c:
            for j in range(3):
                a[c, j], a[piv, j] = a[piv, j], a[c, j]
            r[c], r[piv] = r[piv], r[c]
        for i in range(c + 1, 3):
            f = a[i, c] / a[c, c]
            for j in range(c, 3):
                a[i, j] -= f * a[c, j]
            r[i] -= f * r[c]
    for i in range(2, -1, -1):
        acc = r[i]
        for j in range(i + 1, 3):
            acc -= a[i, j] * x[j]
        x[i] = acc / a[i, i]


@njit(cache=True, error_model="numpy")
def solve_spd3(A, b):
    """``A x = b`` for a symmetric positive definite 3×3 ``A`` (Cholesky; only the upper
    triangle is read). The base block of the mass matrix in the Pinocchio and MuJoCo engines."""
    l00 = math.sqrt(A[0, 0])
    l10 = A[0, 1] / l00
    l20 = A[0, 2] / l00
    l11 = math.sqrt(A[1, 1] - l10 * l10)
    l21 = (A[1, 2] - l20 * l10) / l11
    l22 = math.sqrt(A[2, 2] - l20 * l20 - l21 * l21)
    y0 = b[0] / l00
    y1 = (b[1] - l10 * y0) / l11
    y2 = (b[2] - l20 * y0 - l21 * y1) / l22
    x = np.empty(3)
    x[2] = y2 / l22
    x[1] = (y1 - l21 * x[2]) / l11
    x[0] = (y0 - l10 * x[1] - l20 * x[2]) / l00
    return x
