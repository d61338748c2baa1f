"""Shape and type checks at the doors of the compiled kernels and the engines.

The compiled kernels (numba) trust their arrays: a base state of length 2
would be read past its end. Every public entry that hands arrays to them, or
to an engine, passes them through these checks first, which return a
C-contiguous float64 array of the expected shape or raise a one-line
``ValueError`` naming the argument, what was expected and what came.
"""
from __future__ import annotations

import math

import numpy as np

BASE_STATE = "[x, y, θ, ẋ, ẏ, θ̇] (m, rad, m/s, rad/s)"
_F64 = np.dtype(np.float64)
_SIX = (6,)


def _describe(x) -> str:
    a = np.asarray(x) if not isinstance(x, np.ndarray) else x
    return f"shape {a.shape} of {a.dtype}"


def float_array(x, shape: tuple, name: str, what: str = "") -> np.ndarray:
    """``x`` as a C-contiguous float64 array of ``shape``.

    Raises ``ValueError`` (``name: expected …, got shape … of …``) for another shape, a
    complex, string or object array, or anything numpy cannot turn into real numbers.
    """
    if (type(x) is np.ndarray and x.shape == shape and x.dtype == _F64
            and x.flags.c_contiguous and x.flags.writeable):
        return x                                   # the common case: a few comparisons
    want = "×".join(str(s) for s in shape) or "scalar"
    expected = f"{name}: expected a real array of shape ({want})" + (f", {what}" if what else "")
    try:
        a = np.asarray(x)
    except Exception:                              # ragged lists and the like
        raise ValueError(f"{expected}, got {type(x).__name__}") from None
    if a.dtype.kind not in "biuf":
        raise ValueError(f"{expected}, got {_describe(a)}")
    if a.shape != tuple(shape):
        raise ValueError(f"{expected}, got {_describe(a)}")
    a = np.ascontiguousarray(a, dtype=np.float64)
    # a read-only array is copied: the compiled kernels take writable arrays only (a
    # read-only one would be another type to them, compiled anew)
    return a if a.flags.writeable else a.copy()


def base_state(x, name: str = "base_state") -> np.ndarray:
    """A base state: 6 real numbers ``[x, y, θ, ẋ, ẏ, θ̇]`` as a float64 array."""
    if (type(x) is np.ndarray and x.shape == _SIX and x.dtype == _F64 and x.flags.c_contiguous
            and x.flags.writeable):
        return x
    return float_array(x, _SIX, name, BASE_STATE)


def time(t, name: str = "t") -> float:
    """A time (s): a finite real number (int, float, numpy scalar or 0-d array), as a float.

    A string (``"3"``), a bool, a complex, an array of several values or a NaN/infinity is a
    one-line ``TypeError`` / ``ValueError`` naming ``name``: no engine takes ``float(t)`` of
    whatever came."""
    if type(t) is float and t - t == 0.0:          # the common case: a finite float
        return t
    if isinstance(t, (bool, np.bool_)) or not isinstance(t, (int, float, np.integer,
                                                               np.floating, np.ndarray)):
        raise TypeError(f"{name}: expected a time in s (a real number), got "
                        f"{type(t).__name__} {t!r:.40}")
    if isinstance(t, np.ndarray):
        if t.shape != () or t.dtype.kind not in "iuf":
            raise TypeError(f"{name}: expected a time in s (a real number), got "
                            f"{_describe(t)}")
        t = t.item()
    t = float(t)
    if not math.isfinite(t):
        raise ValueError(f"{name}: expected a finite time in s, got {t!r}")
    return t
