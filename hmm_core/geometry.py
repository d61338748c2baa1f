"""Plane polygon geometry: area, centroid, clipping, waterline, simplicity.

Polygons are ``(k, 2)`` float arrays of vertices, counter-clockwise, the last
vertex not repeated. All functions are exact for straight-edged polygons (no
quadrature).
"""
from __future__ import annotations

import numpy as np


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


def _segments_cross(a, b, c, d):
    """True when the closed segments ab and cd intersect (exact orientation tests)."""
    def orient(p, q, r):
        v = (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])
        return (v > 0) - (v < 0)

    def on_seg(p, q, r):
        return (min(p[0], q[0]) <= r[0] <= max(p[0], q[0])
                and min(p[1], q[1]) <= r[1] <= max(p[1], q[1]))

    o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
    if o1 != o2 and o3 != o4:
        return True
    return ((o1 == 0 and on_seg(a, b, c)) or (o2 == 0 and on_seg(a, b, d))
            or (o3 == 0 and on_seg(c, d, a)) or (o4 == 0 and on_seg(c, d, b)))


def is_simple(poly) -> bool:
    """True when no two non-adjacent edges of the polygon meet and no vertex repeats."""
    p = [(float(v[0]), float(v[1])) for v in np.asarray(poly, dtype=float)]
    k = len(p)
    if k < 3 or len(set(p)) != k:
        return False
    for i in range(k):
        a, b = p[i], p[(i + 1) % k]
        for j in range(i + 1, k):
            if j == i or (j + 1) % k == i or j == (i + 1) % k:
                continue
            if _segments_cross(a, b, p[j], p[(j + 1) % k]):
                return False
    return True


def transform(poly, origin, angle):
    """World coordinates of body-frame points: ``origin + R(angle) @ p``."""
    c, s = np.cos(angle), np.sin(angle)
    p = np.asarray(poly, dtype=float)
    return np.column_stack((origin[0] + c * p[:, 0] - s * p[:, 1],
                            origin[1] + s * p[:, 0] + c * p[:, 1]))
