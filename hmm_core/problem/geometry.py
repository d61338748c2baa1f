"""Plane polygon geometry: area, centroid, clipping, waterline, simplicity.

Polygons are ``(k, 2)`` float arrays of vertices, counter-clockwise, the last
vertex not repeated. All functions are exact for straight-edged polygons (no
quadrature).
"""
from __future__ import annotations

import numpy as np
from numba import njit


def area_centroid(poly):
    """Signed area (> 0 for counter-clockwise) and centroid of a polygon.

    Returns ``(0.0, (nan, nan))`` for a degenerate polygon (fewer than three
    vertices or zero area).
    """
    p = np.asarray(poly, dtype=float)
    if len(p) < 3:
        return 0.0, np.array([np.nan, np.nan])
    x, y = p[:, 0], p[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    a = 0.5 * cross.sum()
    if a == 0.0:
        return 0.0, np.array([np.nan, np.nan])
    cx = ((x + xn) * cross).sum() / (6.0 * a)
    cy = ((y + yn) * cross).sum() / (6.0 * a)
    return a, np.array([cx, cy])


def clip_below(poly, level=0.0):
    """Sutherland–Hodgman clip of a polygon to the half-plane ``y <= level``.

    Returns the clipped polygon as a ``(k, 2)`` array (``k = 0`` when the
    polygon lies wholly above). Points on the line count as inside.
    """
    return _clip(np.asarray(poly, dtype=float), level, below=True)


def clip_above(poly, level=0.0):
    """Clip of a polygon to the half-plane ``y >= level`` (see :func:`clip_below`)."""
    return _clip(np.asarray(poly, dtype=float), level, below=False)


def _clip(p, level, below):
    d = (p[:, 1] - level) if below else (level - p[:, 1])  # <= 0 is inside
    inside = d <= 0.0
    if inside.all():
        return p.copy()
    if not inside.any():
        return np.empty((0, 2))
    out = []
    k = len(p)
    for i in range(k):
        j = (i + 1) % k
        if inside[i]:
            out.append(p[i])
        if inside[i] != inside[j]:
            t = d[i] / (d[i] - d[j])
            out.append(p[i] + t * (p[j] - p[i]))
    return np.array(out)


def waterline_segments(poly, level=0.0):
    """The segments ``[(x0, x1), ...]`` where the polygon's interior meets ``y = level``.

    Uses the half-open rule (a vertex on the line counts as above), so a
    polygon touching the line at one vertex gives no segment.
    """
    p = np.asarray(poly, dtype=float)
    xs = []
    k = len(p)
    for i in range(k):
        (x0, y0), (x1, y1) = p[i], p[(i + 1) % k]
        a0, a1 = y0 >= level, y1 >= level
        if a0 != a1:
            xs.append(x0 + (level - y0) * (x1 - x0) / (y1 - y0))
    xs.sort()
    return [(xs[i], xs[i + 1]) for i in range(0, len(xs) - 1, 2) if xs[i + 1] > xs[i]]


#: the most vertices a hull may have: the simplicity check is compiled O(k²) (about 0.2 s at
#: 10,000 vertices on this project's 2-core machine), and every load evaluation is O(k)
MAX_HULL_VERTICES = 20000


def is_simple(poly) -> bool:
    """True when no two non-adjacent edges of the polygon meet and no vertex repeats.

    Exact orientation tests on every pair of edges (compiled, O(k²) with a bounding-box
    test first; :data:`MAX_HULL_VERTICES` is the stated limit for hulls)."""
    p = np.ascontiguousarray(np.asarray(poly, dtype=float).reshape(-1, 2))
    k = len(p)
    if k < 3 or len(np.unique(p, axis=0)) != k:
        return False
    return bool(_edges_simple(p))


@njit(cache=True, error_model="numpy")
def _orient(px, py, qx, qy, rx, ry):
    v = (qx - px) * (ry - py) - (qy - py) * (rx - px)
    return (v > 0.0) - (v < 0.0)


@njit(cache=True, error_model="numpy")
def _on_seg(px, py, qx, qy, rx, ry):
    return min(px, qx) <= rx <= max(px, qx) and min(py, qy) <= ry <= max(py, qy)


@njit(cache=True, error_model="numpy")
def _edges_simple(p):
    """No two non-adjacent closed edges of ``p`` (k, 2) meet."""
    k = p.shape[0]
    for i in range(k):
        i1 = i + 1 if i + 1 < k else 0
        ax, ay, bx, by = p[i, 0], p[i, 1], p[i1, 0], p[i1, 1]
        lox, hix = min(ax, bx), max(ax, bx)
        loy, hiy = min(ay, by), max(ay, by)
        for j in range(i + 1, k):
            j1 = j + 1 if j + 1 < k else 0
            if j1 == i or j == i1:
                continue
            cx, cy, dx, dy = p[j, 0], p[j, 1], p[j1, 0], p[j1, 1]
            if (max(cx, dx) < lox or min(cx, dx) > hix or max(cy, dy) < loy
                    or min(cy, dy) > hiy):
                continue                            # the boxes are apart: no contact
            o1 = _orient(ax, ay, bx, by, cx, cy)
            o2 = _orient(ax, ay, bx, by, dx, dy)
            o3 = _orient(cx, cy, dx, dy, ax, ay)
            o4 = _orient(cx, cy, dx, dy, bx, by)
            if o1 != o2 and o3 != o4:
                return False
            if ((o1 == 0 and _on_seg(ax, ay, bx, by, cx, cy))
                    or (o2 == 0 and _on_seg(ax, ay, bx, by, dx, dy))
                    or (o3 == 0 and _on_seg(cx, cy, dx, dy, ax, ay))
                    or (o4 == 0 and _on_seg(cx, cy, dx, dy, bx, by))):
                return False
    return True


def transform(poly, origin, angle):
    """World coordinates of body-frame points: ``origin + R(angle) @ p``."""
    c, s = np.cos(angle), np.sin(angle)
    p = np.asarray(poly, dtype=float)
    return np.column_stack((origin[0] + c * p[:, 0] - s * p[:, 1],
                            origin[1] + s * p[:, 0] + c * p[:, 1]))
