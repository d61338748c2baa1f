"""Frequency-domain hydrodynamics of every wet hull of a model, coupled (Capytaine, BEM).

Usage (docs/hydro.md; every option of validation/hydro.py, and one of the two below)::

    python validation/hydro_multi.py MODEL --configuration stowed|spread | --joints=DEG,...
        [--mesh-size M] [--out PATH] [--omega-max W] [--omega-step DW] [--convergence PATH]
        [--report DIR] [--cache DIR] [--water-depth H] [--no-lid] [--quiet]

For a named configuration of MODEL -- ``stowed`` (every joint at 0) or ``spread`` (the
joints at the final angles of the paper's named spreading: q2 = +180°, q3 = q4 = −90°),
or ``--joints`` for any other set of angles -- at the floating equilibrium of the
system held rigid in that configuration, every hull that is wet becomes one body of a
single Capytaine multi-body problem. The database holds, for the N wet hulls, the
3N × 3N added mass A(ω), radiation damping B(ω), A∞ (ω = ∞) and the 3N beam-sea
excitation F(ω) (Froude–Krylov plus diffraction), each hull's sway, heave and roll
about its own reference point (its body's COM in the configuration), dofs named
``b<k>_sway``, ``b<k>_heave``, ``b<k>_roll`` (k: the body's number in the model file,
1 = the base). Couplings between hulls are the off-diagonal 3 × 3 blocks.

Hulls may touch (the paper's spread bay: decks against the base along x = ±1.65 m) or
stand apart (gaps): a piece of a hull's section edge that lies on another hull's
boundary is dry and gets no panel; hulls that overlap are refused. The meshing rules,
the frequency grid, the lid, the cache (a key over all inputs, a content checksum
checked on every read back) and the file format are those of the single-hull
database (:mod:`validation.hydro`); with one wet hull the mesh is the single-hull mesh
face for face, and the coefficients are the same (tested).

``hydrostatic_stiffness`` in the file is the buoyancy (pressure) part of each hull
alone about its reference point, from exact integrals over its panels closed by its
dry contact faces (block diagonal; the bodies' weights are not in it: they act
through the joints). ``hydrostatic_check`` compares its assembly about one point,
plus the system's gravity term, with our own hydrostatics of the rigid configuration.

Capytaine and xarray are imported inside the functions that compute; the reader
:func:`load_multi` needs SciPy alone.
"""
from __future__ import annotations

import hashlib
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

if __package__ in (None, ""):  # run as a script: make the repository importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
from scipy import optimize  # noqa: E402

from hmm_core.problem.errors import InputError  # noqa: E402
from hmm_core.problem.geometry import area_centroid, clip_below, transform, waterline_segments  # noqa: E402
from hmm_core.hydrodynamics.database import (CHECKSUM_ATTR, MultiHydroDatabase, data_checksum,  # noqa: F401
                                             load_multi, hydrostatic_stiffness,  # noqa: E402
                                             transform_matrix)
from hmm_core.loads.hydrostatics import net_static_load, solve_equilibrium, static_states  # noqa: E402
from hmm_core.problem.model import Model  # noqa: E402
from validation import hydro as H  # noqa: E402

#: bump when this module's mesh or dataset layout changes (part of the cache key)
MULTI_VERSION = 1
#: the named configurations: joint angles (degrees) by body number (1-based, the base is 1);
#: ``spread`` is where the paper's named spreading forms end (hmm_core.loads.schedule)
CONFIGURATIONS = {"stowed": {}, "spread": {2: 180.0, 3: -90.0, 4: -90.0}}
#: two hull boundaries closer than this touch (m): the piece between them is dry
TOUCH_TOL = 1e-6
#: our dof labels, per hull
DOF_LABEL = ("sway", "heave", "roll")


# --------------------------------------------------------------------------- configuration

@dataclass(frozen=True)
class WetHull:
    """One wet hull in the configuration, world frame (m).

    body      : the body's 0-based index in the model (its number in the file is body + 1)
    name      : the body's name
    section   : (k, 2) submerged section, counter-clockwise, waterline edges on y = 0
    wet       : the wetted pieces ``((a, b), ...)`` of the section's edges (no waterline, no
                contact with another hull), in edge order, each split at the lid's depth
    dry       : the pieces in contact with another hull (not meshed; they close the hull
                for its hydrostatics)
    length    : along z (m)
    reference : (x, y) of its dofs' reference point: the body's COM in the configuration
    draft     : depth of its deepest point (m)
    lid       : whether it gets an interior lid, and at what depth (m; 0: none)
    """

    body: int
    name: str
    section: np.ndarray
    wet: tuple
    dry: tuple
    length: float
    reference: np.ndarray
    draft: float
    lid_depth: float

    @property
    def label(self) -> str:
        return f"b{self.body + 1}"


@dataclass(frozen=True)
class Configuration:
    """The model held rigid in one configuration, at its floating equilibrium.

    name        : ``stowed``, ``spread`` or ``custom``
    q           : (n,) joint angles (rad; entry 0, the base, is 0)
    y, theta    : base frame origin height (m) and angle (rad) at the equilibrium (x = 0)
    hulls       : the wet hulls (:class:`WetHull`), in model order
    dry_hulls   : names of hulls wholly above the water
    com, mass   : the system's COM (world, m) and total mass (kg)
    groups      : tuples of indices into ``hulls`` of hulls that touch (connected)
    """

    name: str
    q: np.ndarray
    y: float
    theta: float
    hulls: tuple
    dry_hulls: tuple
    com: np.ndarray
    mass: float
    rho: float
    g: float
    groups: tuple
    mesh_size: float
    model_source: str = ""
    model_sha256: str = ""
    residual: tuple = (0.0, 0.0)

    @property
    def n(self) -> int:
        return len(self.hulls)

    def dof_names(self) -> list[str]:
        return [f"{h.label}_{d}" for h in self.hulls for d in DOF_LABEL]


def joint_angles(model: Model, name: str, joints=None) -> np.ndarray:
    """Joint angles (rad, one per body, the base's 0) of a named configuration.

    ``joints``: a sequence of angles in degrees for bodies 2…n (configuration ``custom``).
    """
    q = np.zeros(model.n)
    if joints is not None:
        if len(joints) != model.n - 1:
            raise InputError("--joints", "--joints", f"{model.n - 1} angles in degrees (bodies "
                             f"2…{model.n} of {Path(model.source).name})", ",".join(
                                 f"{v:g}" for v in joints))
        q[1:] = np.radians(np.asarray(joints, dtype=float))
        return q
    if name not in CONFIGURATIONS:
        raise InputError("--configuration", "--configuration", "one of " + ", ".join(
            CONFIGURATIONS), name)
    for k, deg in CONFIGURATIONS[name].items():
        if k > model.n:
            raise InputError(model.source, "body[*]", f"bodies 2, 3, 4 for the configuration "
                             f"{name!r} (the paper's joints; this model has {model.n} bodies): "
                             "use --joints")
        q[k - 1] = math.radians(deg)
    return q


def equilibrium_at(model: Model, q) -> tuple[float, float, tuple]:
    """``(y, θ, (force, moment))`` of the system held rigid at joint angles ``q``, floating
    at rest (x = 0), by our own exact hydrostatics (``net_static_load``); with every joint at
    0 it is ``hmm_core.loads.hydrostatics.solve_equilibrium``. One-line :class:`InputError` when
    none is found near upright."""
    q = np.asarray(q, dtype=float)
    if not np.any(q):
        eq = solve_equilibrium(model)
        return float(eq.y), float(eq.theta), (float(eq.residual_force),
                                              float(eq.residual_moment))
    weight = model.total_mass * model.environment.g
    span = 10.0

    def res(u):
        f, m, _ = net_static_load(model, (0.0, u[0], u[1]), q)
        return np.array([f / weight, m / (weight * span)])

    from hmm_core.loads.hydrostatics import body_poses
    origin, angle = body_poses(model, (0.0, 0.0, 0.0), q)
    pts = np.vstack([transform(b.hull, origin[b.index], angle[b.index])
                     for b in model.bodies if b.hull is not None])
    lo, hi = -pts[:, 1].max() - 1.0, -pts[:, 1].min() + 1.0
    try:
        y0 = optimize.brentq(lambda y: res((y, 0.0))[0], lo, hi, xtol=1e-14, maxiter=500)
    except ValueError:
        raise InputError(model.source, "body[*].mass", "a system that floats in the "
                         "configuration (no draft balances the weight)") from None
    sol = optimize.root(res, [y0, 0.0], method="hybr", options={"xtol": 1e-15})
    y, th = (float(v) for v in sol.x)
    f, m, _ = net_static_load(model, (0.0, y, th), q)
    if abs(f) > 1e-8 * weight or abs(m) > 1e-6 * weight * span or abs(th) > np.pi / 2:
        raise InputError(model.source, "body[*]", "a floating equilibrium in the configuration",
                         message="no floating equilibrium of the system held in the "
                         f"configuration (joints {np.degrees(q[1:]).round(3).tolist()} deg): "
                         f"the search ended at y = {y:.4g} m, roll = {math.degrees(th):.4g} deg "
                         f"(net force {f:.3g} N, moment {m:.3g} N m)")
    return y, th, (float(f), float(m))


def _ccw(poly):
    p = np.array(poly, dtype=float)
    return p if area_centroid(p)[0] > 0.0 else p[::-1].copy()


def _dist_to_boundary(pt, poly):
    d = np.inf
    k = len(poly)
    for i in range(k):
        a, b = poly[i], poly[(i + 1) % k]
        ab = b - a
        t = np.clip(np.dot(pt - a, ab) / max(np.dot(ab, ab), 1e-300), 0.0, 1.0)
        d = min(d, float(np.hypot(*(a + t * ab - pt))))
    return d


def _inside(pt, poly) -> bool:
    """Even–odd point-in-polygon test (a point on the boundary: either answer)."""
    x, y = pt
    c = False
    k = len(poly)
    for i in range(k):
        (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % k]
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            c = not c
    return c


def _breaks(a, b, others, tol):
    """Parameters in (0, 1) where the other polygons' vertices lie on the edge a→b, or their
    edges cross it."""
    ab = b - a
    L2 = float(np.dot(ab, ab))
    ts = []
    for poly in others:
        k = len(poly)
        for i in range(k):
            p = poly[i]
            t = float(np.dot(p - a, ab) / L2)
            if 0.0 < t < 1.0 and np.hypot(*(a + t * ab - p)) <= tol:
                ts.append(t)
            c, d = poly[i], poly[(i + 1) % k]
            cd = d - c
            den = ab[0] * cd[1] - ab[1] * cd[0]
            if abs(den) > 1e-14:
                w = c - a
                t = (w[0] * cd[1] - w[1] * cd[0]) / den
                s = (w[0] * ab[1] - w[1] * ab[0]) / den
                if 0.0 < t < 1.0 and 0.0 <= s <= 1.0:
                    ts.append(float(t))
    return sorted(ts)


def _overlap(p, q, tol):
    """A point where polygons ``p`` and ``q`` overlap (their interiors meet), or None: a
    vertex of one strictly inside the other (further than ``tol`` from its boundary), or two
    edges crossing at a point interior to both."""
    for a, b in ((p, q), (q, p)):
        for v in a:
            if _inside(v, b) and _dist_to_boundary(v, b) > tol:
                return v
    for i in range(len(p)):
        a, b = p[i], p[(i + 1) % len(p)]
        for j in range(len(q)):
            c, d = q[j], q[(j + 1) % len(q)]
            ab, cd, w = b - a, d - c, c - a
            den = ab[0] * cd[1] - ab[1] * cd[0]
            if abs(den) <= 1e-14 * max(np.dot(ab, ab), np.dot(cd, cd)):
                continue
            t = (w[0] * cd[1] - w[1] * cd[0]) / den
            u = (w[0] * ab[1] - w[1] * ab[0]) / den
            la, lc = math.sqrt(np.dot(ab, ab)), math.sqrt(np.dot(cd, cd))
            if tol < t * la < la - tol and tol < u * lc < lc - tol:
                return a + t * ab
    return None


def _pieces(section, others, lid_depth, tol, source, name):
    """The section's edges (waterline edges left out) cut at the lid's depth and where other
    hulls touch them: ``(wet, dry)`` lists of ``(a, b)``. Raises when hulls overlap."""
    wet, dry = [], []
    k = len(section)
    for i in range(k):
        a0, b0 = section[i], section[(i + 1) % k]
        if a0[1] == 0.0 and b0[1] == 0.0:
            continue
        parts = ([(a0, b0)] if lid_depth <= 0.0 else H._split_at_level(a0, b0, -lid_depth))
        for a, b in parts:
            ts = [0.0] + [t for t in _breaks(a, b, others, tol)] + [1.0]
            cuts = [ts[0]]
            for t in ts[1:]:
                if (t - cuts[-1]) * np.hypot(*(b - a)) > tol:
                    cuts.append(t)
            cuts[-1] = 1.0
            for t0, t1 in zip(cuts[:-1], cuts[1:]):
                p0, p1 = a + t0 * (b - a), a + t1 * (b - a)
                if t0 == 0.0:
                    p0 = a
                if t1 == 1.0:
                    p1 = b
                mid = 0.5 * (p0 + p1)
                touching = False
                for poly in others:
                    if _dist_to_boundary(mid, poly) <= tol:
                        touching = True
                    elif _inside(mid, poly):
                        raise InputError(source, "body[*].hull", "hulls that do not overlap in "
                                         f"the configuration (the hull of {name} enters "
                                         f"another hull at ({mid[0]:.4g}, {mid[1]:.4g}) m)")
                (dry if touching else wet).append((np.array(p0), np.array(p1)))
    return tuple(wet), tuple(dry)


def hull_lid_depth(section, draft, length, size, g, omega_top=H.DEFAULT_OMEGA_MAX):
    """Lid depth of one hull (0: no lid): the single-hull rule (``validation.hydro.lid_depth``)
    unless the hull's own irregular frequencies, without a lid, already lie above
    ``IRREGULAR_MARGIN × omega_top`` (a shallow hull: a deck 5 cm deep has its first near
    14 rad/s; a lid a few millimetres under its bottom would be far closer to the free
    surface than a panel is wide, the choice docs/hydro.md rejects)."""
    no_lid = _irregular(section, draft, length, g)
    if no_lid >= H.IRREGULAR_MARGIN * omega_top:
        return 0.0
    return max(H.LID_DEPTH_FRACTION * draft, H.LID_MIN_PANELS * size)


def _irregular(section, depth, length, g):
    out = np.inf
    for y0, y1 in waterline_segments(section, 0.0):
        p = np.hypot(1.0 / length, 1.0 / (y1 - y0))
        out = min(out, float(np.sqrt(np.pi * g * p / np.tanh(np.pi * depth * p))))
    return out


def configuration(model: Model, name: str = "spread", mesh_size: float = H.DEFAULT_MESH, *,
                  joints=None, lid: bool = True, omega_top: float = H.DEFAULT_OMEGA_MAX,
                  tol: float = TOUCH_TOL) -> Configuration:
    """The wet hulls of ``model`` in configuration ``name`` (or ``joints``, degrees, bodies
    2…n), at the floating equilibrium there, with their wetted and contact pieces."""
    q = joint_angles(model, name, joints)
    y, th, residual = equilibrium_at(model, q)
    s = static_states(model, (0.0, y, th), q)
    subs, dry_names = [], []
    for b in model.bodies:
        if b.hull is None:
            continue
        w = transform(b.hull, s.origin[b.index], s.angle[b.index])
        sub = clip_below(w, 0.0)
        if len(sub) < 3 or area_centroid(sub)[0] <= 0.0:
            dry_names.append(b.name)
            continue
        sub = np.array(sub, dtype=float)
        sub[np.abs(sub[:, 1]) < 1e-9, 1] = 0.0
        subs.append((b, _ccw(H._drop_repeated(sub)), float(-w[:, 1].min())))
    if not subs:
        raise InputError(model.source, "body[*].hull", "at least one hull wet in the "
                         f"configuration {name!r}")
    world = [(b, transform(b.hull, s.origin[b.index], s.angle[b.index]))
             for b in model.bodies if b.hull is not None]
    for i, (bi, pi) in enumerate(world):
        for bj, pj in world[i + 1:]:
            v = _overlap(pi, pj, tol)
            if v is not None:
                raise InputError(model.source, f"body[{bi.index + 1}].hull", "hulls that do not "
                                 f"overlap in the configuration (those of {bi.name} and "
                                 f"{bj.name} overlap at ({v[0]:.4g}, {v[1]:.4g}) m)")
    hulls = []
    for i, (b, sec, draft) in enumerate(subs):
        others = [o for j, (_, o, _) in enumerate(subs) if j != i]
        ld = hull_lid_depth(sec, draft, b.length, mesh_size, model.environment.g,
                            omega_top) if lid else 0.0
        wet, dry = _pieces(sec, others, ld, tol, model.source, b.name)
        if not wet:
            raise InputError(model.source, f"body[{b.index + 1}].hull", "a hull with a wetted "
                             "surface (all of it touches other hulls)")
        hulls.append(WetHull(body=b.index, name=b.name, section=sec, wet=wet, dry=dry,
                             length=float(b.length), reference=np.array(s.com[b.index], float),
                             draft=draft, lid_depth=float(ld)))
    # touching groups (connected components of the contact graph)
    parent = list(range(len(hulls)))

    def find(i):
        while parent[i] != i:
            i = parent[i]
        return i
    for i, hi in enumerate(hulls):
        for j in range(i + 1, len(hulls)):
            if any(_dist_to_boundary(0.5 * (a + b), hulls[j].section) <= tol for a, b in hi.dry):
                parent[find(i)] = find(j)
    groups = {}
    for i in range(len(hulls)):
        groups.setdefault(find(i), []).append(i)
    mass = np.array([b.mass for b in model.bodies])
    com = (mass[:, None] * s.com).sum(axis=0) / mass.sum()
    src = Path(model.source)
    sha = hashlib.sha256(src.read_bytes()).hexdigest() if src.is_file() else ""
    return Configuration(name="custom" if joints is not None else name, q=q, y=y, theta=th,
                         hulls=tuple(hulls), dry_hulls=tuple(dry_names), com=com,
                         mass=float(mass.sum()), rho=model.environment.rho_water,
                         g=model.environment.g, groups=tuple(tuple(v) for v in groups.values()),
                         mesh_size=float(mesh_size), model_source=str(model.source),
                         model_sha256=sha, residual=residual)


# --------------------------------------------------------------------------- mesher

def side_faces(hull: WetHull, size: float, *, half: bool = True, grading: str = "cosine",
               pieces=None, ratio: float = 1.0):
    """Side panels of a hull: every wetted piece (or ``pieces``) graded
    (``validation.hydro._edge_stations``) and extruded along Capytaine X, as
    ``validation.hydro.prism_faces`` does (for a hull with no contact the same faces in the
    same order). ``ratio``: the panels' length along the hull over ``size``."""
    xs = H._x_stations(hull.length, ratio * size, half)
    faces = []
    for a, b in (hull.wet if pieces is None else pieces):
        pts = H._edge_stations(a, b, size, grading)
        for s0, s1 in zip(pts[:-1], pts[1:]):
            for x0, x1 in zip(xs[:-1], xs[1:]):
                faces.append([(x0, *s0), (x0, *s1), (x1, *s1), (x1, *s0)])
    return faces


def cap_faces(hull: WetHull, size: float, *, half: bool = True):
    caps = H.section_faces(hull.section, size)
    faces = [[(-0.5 * hull.length, u, v) for (u, v) in f[::-1]] for f in caps]
    if not half:
        faces += [[(0.5 * hull.length, u, v) for (u, v) in f] for f in caps]
    return faces


def hull_faces(hull: WetHull, size: float, *, half: bool = True, grading: str = "cosine",
               ratio: float = 1.0):
    """The wetted panels of one hull (sides, then the end caps), Capytaine (X, Y, Z)."""
    return (side_faces(hull, size, half=half, grading=grading, ratio=ratio)
            + cap_faces(hull, size, half=half))


def lid_faces(hull: WetHull, size: float, *, half: bool = True, ratio: float = 1.0):
    """The interior lid of a hull (none for a hull with ``lid_depth`` 0):
    ``validation.hydro.lid_faces`` with the stations along the hull ``ratio × size`` apart."""
    if hull.lid_depth <= 0.0:
        return []
    xs = H._x_stations(hull.length, ratio * size, half)
    faces = []
    d = hull.lid_depth
    for y0, y1 in waterline_segments(hull.section, -d):
        n = H._divisions(y1 - y0, size)
        ys = np.linspace(y0, y1, n + 1)
        for u0, u1 in zip(ys[:-1], ys[1:]):
            for x0, x1 in zip(xs[:-1], xs[1:]):
                faces.append([(x0, u0, -d), (x0, u1, -d), (x1, u1, -d), (x1, u0, -d)])
    return faces


def max_panel_radius(cfg: Configuration, size: float, grading: str = "cosine",
                     ratio: float = 1.0) -> float:
    """Largest panel radius (corner distance from the centre) of all hulls and lids (m)."""
    r = 0.0
    for h in cfg.hulls:
        for f in hull_faces(h, size, grading=grading, ratio=ratio) + lid_faces(h, size, ratio=ratio):
            f = np.array(f)
            r = max(r, float(np.max(np.linalg.norm(f - f.mean(axis=0), axis=1))))
    return r


def panel_counts(cfg: Configuration, size: float, grading: str = "cosine", ratio: float = 1.0):
    """``(hull panels, lid panels)`` per hull, of the full (both halves) mesh."""
    return [(2 * len(hull_faces(h, size, grading=grading, ratio=ratio)),
             2 * len(lid_faces(h, size, ratio=ratio))) for h in cfg.hulls]


def first_irregular_frequency(cfg: Configuration) -> float:
    """Lowest irregular-frequency estimate (rad/s) over the groups of touching hulls: each
    group's interior is one domain (its contact faces carry no panels), taken as a box of the
    group's waterline width, its longest length and the deepest layer left open (a lidded
    hull's lid depth, an unlidded one's draft): ``validation.hydro.first_irregular_frequency``'s
    formula; for one hull the same number."""
    out = np.inf
    for grp in cfg.groups:
        hs = [cfg.hulls[i] for i in grp]
        depth = max(h.lid_depth if h.lid_depth > 0.0 else h.draft for h in hs)
        length = max(h.length for h in hs)
        if len(hs) == 1:
            out = min(out, _irregular(hs[0].section, depth, length, cfg.g))
            continue
        segs = [sg for h in hs for sg in waterline_segments(h.section, 0.0)]
        width = max(s[1] for s in segs) - min(s[0] for s in segs)
        p = np.hypot(1.0 / length, 1.0 / width)
        out = min(out, float(np.sqrt(np.pi * cfg.g * p / np.tanh(np.pi * depth * p))))
    return out


def capytaine_body(cfg: Configuration, size: float, *, symmetry: bool = True,
                   grading: str = "cosine", ratio: float = 1.0):
    """Capytaine ``Multibody`` of the wet hulls: one FloatingBody per hull (its own mesh,
    lid, and Sway, Heave, Roll about its reference point), named ``b<k>``; its dofs are
    ``b<k>__Sway`` etc. (Capytaine's naming). With ``symmetry`` every mesh is a
    ReflectionSymmetricMesh about yOz and so is the joined one."""
    cpt = H._cpt()
    bodies = []
    for h in cfg.hulls:
        mesh = cpt.Mesh.from_list_of_faces(hull_faces(h, size, half=symmetry, grading=grading,
                                                      ratio=ratio),
                                           name=f"{h.label}_hull")
        if symmetry:
            mesh = cpt.ReflectionSymmetricMesh(mesh, plane="yOz", name=f"{h.label}_hull")
        lid = None
        lf = lid_faces(h, size, half=symmetry, ratio=ratio)
        if lf:
            lid = cpt.Mesh.from_list_of_faces(lf, name=f"{h.label}_lid")
            if symmetry:
                lid = cpt.ReflectionSymmetricMesh(lid, plane="yOz", name=f"{h.label}_lid")
        rc = (0.0, float(h.reference[0]), float(h.reference[1]))
        with np.errstate(divide="ignore"):   # Capytaine's irregular-frequency estimate of a
            # hull without a lid divides by its zero lid span; ours is first_irregular_frequency
            body = cpt.FloatingBody(mesh=mesh, lid_mesh=lid,
                                    dofs=cpt.rigid_body_dofs(rotation_center=rc),
                                    center_of_mass=rc, name=h.label)
        bodies.append(body.with_only_dofs(list(H.DOFS)))
    return cpt.Multibody(bodies, name="hulls")


# --------------------------------------------------------------------------- hydrostatics from the mesh

def _surface_integrals(faces):
    """``(∫ n_Z, ∫ Y n_Z, ∫ Y² n_Z, ∫ Z n_Z, ∫ Z²/2 n_Z)`` dS over planar panels, exact (each
    panel a fan of triangles; the edge-midpoint rule is exact for quadratics)."""
    out = np.zeros(5)
    for f in faces:
        p = np.asarray(f, dtype=float)
        for i in range(1, len(p) - 1):
            a, b, c = p[0], p[i], p[i + 1]
            nz = 0.5 * np.cross(b - a, c - a)[2]
            mids = np.array([0.5 * (a + b), 0.5 * (b + c), 0.5 * (c + a)])
            Y, Z = mids[:, 1], mids[:, 2]
            out += nz * np.array([1.0, Y.mean(), (Y**2).mean(), Z.mean(), (0.5 * Z**2).mean()])
    return out


def mesh_hydrostatics(hull: WetHull, size: float, grading: str = "cosine", ratio: float = 1.0):
    """Waterplane area, its first and second moments about x = 0, displaced volume and its
    first moment in y (m², m³, m⁴, m³, m⁴) of one hull, from its panels (the wetted ones and
    the dry contact pieces, which close it): Gauss's theorem over the closed submerged
    surface, whose waterplane lid has n = +y."""
    faces = (hull_faces(hull, size, half=False, grading=grading, ratio=ratio)
             + side_faces(hull, size, half=False, grading=grading, pieces=hull.dry, ratio=ratio))
    s = _surface_integrals(faces)
    return {"A_wp": -s[0], "S_x": -s[1], "I_x": -s[2], "V": s[3], "V_yB": s[4]}


def buoyancy_stiffness(hull: WetHull, rho: float, g: float, hs: dict) -> np.ndarray:
    """The buoyancy (pressure) part of the hydrostatic stiffness of one hull, sway, heave,
    roll about its reference point r: ``C_hh = ρ g A_wp``, ``C_hr = ρ g ∫(x − x_r) dA``,
    ``C_rr = ρ g (∫(x − x_r)² dA + V (y_B − y_r))`` (the body's weight not included)."""
    xr, yr = hull.reference
    C = np.zeros((3, 3))
    C[1, 1] = rho * g * hs["A_wp"]
    C[1, 2] = C[2, 1] = rho * g * (hs["S_x"] - xr * hs["A_wp"])
    C[2, 2] = rho * g * (hs["I_x"] - 2.0 * xr * hs["S_x"] + xr**2 * hs["A_wp"]
                         + hs["V_yB"] - yr * hs["V"])
    return C


def our_stiffness(model: Model, cfg: Configuration, point, step: float = 1e-6) -> np.ndarray:
    """Our hydrostatic stiffness of the system held rigid in ``cfg`` about ``point`` (3 × 3):
    ``hmm_core.hydrodynamics.database.hydrostatic_stiffness`` (central differences of
    gravity and exact clipped buoyancy) at the configuration's pose and joint angles."""
    return hydrostatic_stiffness(model, point, base_pose=(0.0, cfg.y, cfg.theta), step=step,
                                 q=cfg.q)


def assembled_stiffness(cfg: Configuration, C_blocks, point, volumes=None) -> np.ndarray:
    """The rigid system's stiffness about ``point`` from the hulls' buoyancy blocks (each
    about its own reference point rᵢ): ``Tᵢᵀ Cᵢ Tᵢ + ρ g Vᵢ (y_rᵢ − y_P)`` in roll (a hull's
    buoyancy ρ g Vᵢ is not balanced on its own, so its roll term V (y_B − y_ref) changes with
    the point's height), summed, plus the gravity of the whole system, ``−M g (y_G − y_P)``
    in roll. ``volumes``: the hulls' displaced volumes (default: their sections × length)."""
    P = np.asarray(point, dtype=float)
    if volumes is None:
        volumes = [h.length * area_centroid(h.section)[0] for h in cfg.hulls]
    C = np.zeros((3, 3))
    for h, Ci, Vi in zip(cfg.hulls, C_blocks, volumes):
        T = transform_matrix(h.reference, P)
        C += T.T @ Ci @ T
        C[2, 2] += cfg.rho * cfg.g * Vi * (h.reference[1] - P[1])
    C[2, 2] -= cfg.mass * cfg.g * (cfg.com[1] - P[1])
    return C


def hydrostatic_check(model: Model, cfg: Configuration, C_blocks, size, grading="cosine",
                      ratio=1.0) -> list[dict]:
    """The mesh's hydrostatics against ours, rows ``{quantity, mesh, ours, rel_diff}``:
    displaced volume and waterplane area of all hulls (ours: clipped polygons ×
    length, waterline segments × length) and the stiffness of the rigid system about its
    COM (ours: :func:`our_stiffness`)."""
    hs = [mesh_hydrostatics(h, size, grading, ratio) for h in cfg.hulls]
    V = sum(x["V"] for x in hs)
    Awp = sum(x["A_wp"] for x in hs)
    V_ours = sum(h.length * area_centroid(h.section)[0] for h in cfg.hulls)
    A_ours = sum(h.length * (b - a) for h in cfg.hulls for a, b in waterline_segments(h.section))
    mine = assembled_stiffness(cfg, C_blocks, cfg.com, [x["V"] for x in hs])
    ours = our_stiffness(model, cfg, cfg.com)
    rows = [{"quantity": "displaced volume (m³)", "mesh": V, "ours": V_ours},
            {"quantity": "waterplane area (m²)", "mesh": Awp, "ours": A_ours}]
    for (i, j), nm in (((1, 1), "C heave (N/m)"), ((2, 2), "C roll (N m/rad)"),
                       ((1, 2), "C heave-roll (N/rad)")):
        scale = abs(ours[i, j]) if i == j else math.sqrt(abs(ours[i, i] * ours[j, j]))
        rows.append({"quantity": nm, "mesh": mine[i, j], "ours": ours[i, j], "scale": scale})
    for r in rows:
        r["rel_diff"] = abs(r["mesh"] - r["ours"]) / r.get("scale", abs(r["ours"]))
    return rows


# --------------------------------------------------------------------------- solving

@dataclass(frozen=True)
class MultiSettings(H.Settings):
    """:class:`validation.hydro.Settings` and ``ratio``, the panels' length along the hull
    over the mesh size (1: the single-hull mesh)."""

    ratio: float = 1.0


def cache_key(cfg: Configuration, settings: MultiSettings) -> str:
    """SHA-256 (hex, 16 digits) of everything the coefficients depend on: every hull's wetted
    and dry pieces, section, length, reference point and lid, and the settings."""
    cpt = H._cpt()
    r = lambda a: np.round(np.asarray(a, dtype=float), 12).tolist()  # noqa: E731
    payload = {
        "multi": MULTI_VERSION, "mesher": H.MESHER_VERSION, "capytaine": cpt.__version__,
        "hulls": [{"body": h.body, "section": r(h.section), "wet": [r(p) for p in h.wet],
                   "dry": [r(p) for p in h.dry], "length": round(h.length, 12),
                   "reference": r(h.reference), "lid_depth": round(h.lid_depth, 12)}
                  for h in cfg.hulls],
        "rho": cfg.rho, "g": cfg.g,
        "mesh_size": round(settings.mesh_size, 12), "ratio": round(settings.ratio, 12),
        "omegas": [round(w, 12) for w in settings.omegas],
        "water_depth": "inf" if not np.isfinite(settings.water_depth) else settings.water_depth,
        "lid": settings.lid, "symmetry": settings.symmetry, "grading": settings.grading,
        "wave_direction": H.WAVE_DIRECTION,
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:16]


def _dof_map(cfg):
    return {f"{h.label}__{c}": f"{h.label}_{d}" for h in cfg.hulls
            for c, d in zip(H.DOFS, DOF_LABEL)}


def compute_dataset(cfg: Configuration, settings: MultiSettings, *, progress: bool = True,
                    model_name: str = ""):
    """Solve the 3N radiation problems and the beam-sea diffraction problem of the wet hulls
    together, one frequency at a time (they share the matrices), and ω = ∞ (radiation only).
    Returns Capytaine's dataset with our dof names, the hulls' buoyancy stiffness and our
    attributes."""
    cpt = H._cpt()
    import xarray as xr
    from validation.output.progress import Progress

    body = capytaine_body(cfg, settings.mesh_size, symmetry=settings.symmetry,
                          grading=settings.grading, ratio=settings.ratio)
    solver = cpt.BEMSolver()
    env = dict(rho=cfg.rho, g=cfg.g, water_depth=settings.water_depth)
    omegas = list(settings.omegas) + [float("inf")]
    bar = Progress(len(omegas), f"BEM {cfg.name} {settings.mesh_size:g} m", "ω",
                   enabled=progress, tenths=False)
    results, seconds, rss = H.solve_frequencies(cpt, solver, body, list(body.dofs), omegas,
                                                env, bar)
    ds = cpt.assemble_dataset(results, hydrostatics=False)
    names = _dof_map(cfg)
    ds = ds.assign_coords(influenced_dof=[names[str(d)] for d in ds.influenced_dof.values],
                          radiating_dof=[names[str(d)] for d in ds.radiating_dof.values])
    order = cfg.dof_names()
    ds = ds.sel(influenced_dof=order, radiating_dof=order)
    blocks = [buoyancy_stiffness(h, cfg.rho, cfg.g, mesh_hydrostatics(
        h, settings.mesh_size, settings.grading, settings.ratio)) for h in cfg.hulls]
    C = np.zeros((3 * cfg.n, 3 * cfg.n))
    for k, Ck in enumerate(blocks):
        C[3 * k:3 * k + 3, 3 * k:3 * k + 3] = Ck
    ds["hydrostatic_stiffness"] = xr.DataArray(C, dims=("influenced_dof", "radiating_dof"))
    # the hulls' reference points are attributes (a coordinate over the bodies would be a
    # "global coordinate" that NetCDF cannot give back as it was)
    ds = ds.drop_vars([v for v in ("inertia_matrix", "rotation_center", "body",
                                   "space_coordinate") if v in ds.variables])
    finite = [s for s, w in zip(seconds, omegas) if np.isfinite(w)]
    counts = panel_counts(cfg, settings.mesh_size, settings.grading, settings.ratio)
    ds.attrs.update(_attrs(cfg, settings, model_name, counts))
    ds.attrs.update({"seconds_per_frequency": float(np.median(finite)) if finite else 0.0,
                     "seconds_total": float(np.sum(seconds)),
                     "rss_first_MB": rss[0], "rss_last_MB": rss[-1]})
    return ds


def _attrs(cfg: Configuration, settings: MultiSettings, model_name: str, counts) -> dict:
    return {
        "model": model_name,
        "model_file": Path(cfg.model_source).name,
        "model_sha256": cfg.model_sha256,
        "configuration": cfg.name,
        "joint_angles_deg": np.degrees(cfg.q),
        "base_state": np.array([0.0, cfg.y, cfg.theta]),
        "equilibrium_residual": np.array(cfg.residual, dtype=float),
        "cache_key": cache_key(cfg, settings),
        "nb_hulls": cfg.n,
        "hull_bodies": np.array([h.body + 1 for h in cfg.hulls], dtype=np.int32),
        "hull_names": ",".join(h.name for h in cfg.hulls),
        "dofs": ",".join(cfg.dof_names()),
        "hull_reference_x": np.array([h.reference[0] for h in cfg.hulls]),
        "hull_reference_y": np.array([h.reference[1] for h in cfg.hulls]),
        "hull_length": np.array([h.length for h in cfg.hulls]),
        "hull_draft": np.array([h.draft for h in cfg.hulls]),
        "hull_volume": np.array([h.length * area_centroid(h.section)[0] for h in cfg.hulls]),
        "hull_lid_depth": np.array([h.lid_depth for h in cfg.hulls]),
        "hull_nb_faces": np.array([c[0] for c in counts], dtype=np.int32),
        "hull_nb_faces_lid": np.array([c[1] for c in counts], dtype=np.int32),
        "hull_contact_length": np.array([sum(float(np.hypot(*(b - a))) for a, b in h.dry)
                                         for h in cfg.hulls]),
        "dry_hulls": ",".join(cfg.dry_hulls),
        "touching_groups": ";".join(",".join(cfg.hulls[i].label for i in g) for g in cfg.groups),
        "nb_faces_hull": int(sum(c[0] for c in counts)),
        "nb_faces_lid": int(sum(c[1] for c in counts)),
        "mesh_size": settings.mesh_size,
        "panel_length_ratio": settings.ratio,
        "lid": int(settings.lid),
        "symmetry": "yOz" if settings.symmetry else "none",
        "grading": settings.grading,
        "max_panel_radius": max_panel_radius(cfg, settings.mesh_size, settings.grading,
                                             settings.ratio),
        "first_irregular_frequency": first_irregular_frequency(cfg),
        "system_com": cfg.com.copy(),
        "total_mass": cfg.mass,
        "hydrostatic_stiffness_note": "buoyancy (pressure) part of each hull alone about its "
                                      "reference point, block diagonal; no gravity; moved to "
                                      "a point P: T^T C T + rho g V (y_ref - y_P) in roll "
                                      "(V: hull_volume)",
        "coordinates": "Capytaine (X, Y, Z) = our (z, x, y); b<k>_sway, _heave, _roll = body k's "
                       "hull in our sway (x), heave (y), roll (about +z, counter-clockwise) of "
                       "its reference point (hull_reference_x, hull_reference_y), world axes",
        "time_convention": "complex amplitudes X of Re(X exp(-i omega t))",
        "wave": "beam sea towards our +x (wave_direction = pi/2); elevation a cos(k x - omega t), "
                "crest at our x = 0 at t = 0; excitation per unit amplitude a = 1 m",
        "valid_for": f"the {cfg.name} configuration only (joints held at joint_angles_deg, the "
                     "system at rest at base_state): small motions about it",
    }


def database(cfg: Configuration, settings: MultiSettings, *, cache_dir=None,
             progress: bool = True, model_name: str = "", candidates=()):
    """The dataset of ``cfg`` and ``settings`` from the cache (its key and content checksum
    checked), from a candidate file of the same key (e.g. the shipped one), or computed and
    cached. Returns ``(dataset, cache_file, from_cache)``."""
    cache_dir = Path(cache_dir) if cache_dir is not None else H.default_cache_dir()
    key = cache_key(cfg, settings)
    cached = cache_dir / f"{key}.nc"
    if cached.is_file():
        try:
            ds = H.read_dataset(cached)
            why = H._trusted(ds, key)
        except Exception as exc:  # noqa: BLE001 - empty, truncated, not a database
            why = f"it cannot be read as a database ({type(exc).__name__})"
        if why is None:
            return _restamp(ds, cfg), cached, True
        print(f"note: cached database {cached} not used: {why}; computing it again",
              file=sys.stderr)
    for cand in candidates:
        cand = Path(cand)
        if cand.is_file():
            try:
                ds = H.read_dataset(cand)
            except Exception:  # noqa: BLE001 - not a database: ignore it, compute
                continue
            if H._trusted(ds, key) is None:
                H.write_dataset(ds, cached)
                return _restamp(ds, cfg), cached, True
    ds = compute_dataset(cfg, settings, progress=progress, model_name=model_name)
    cache_dir.mkdir(parents=True, exist_ok=True)
    H.write_dataset(ds, cached)
    return ds, cached, False


def _restamp(ds, cfg):
    """A database of the same geometry read back: the model file's identity is this one's."""
    ds.attrs.update(model_file=Path(cfg.model_source).name, model_sha256=cfg.model_sha256)
    return ds


# --------------------------------------------------------------------------- reader (SciPy only)

# --------------------------------------------------------------------------- settings, command line

def omega_limit(cfg: Configuration, size: float, ratio: float = 1.0) -> float:
    """Highest ω the mesh resolves: deep-water wavelength ≥ 8 panel radii (rad/s)."""
    lam = H.PANELS_PER_WAVELENGTH * max_panel_radius(cfg, size, ratio=ratio)
    return float(np.sqrt(2.0 * np.pi * cfg.g / lam))


def settings_for(cfg: Configuration, mesh_size: float, omega_max=None,
                 omega_step: float = H.DEFAULT_OMEGA_STEP, water_depth: float = float("inf"),
                 lid: bool = True, source: str = "<command line>",
                 ratio: float = 1.0) -> MultiSettings:
    """Checked settings, as ``validation.hydro.settings_for``: the grid capped by the mesh
    (wavelength ≥ 8 panel radii), below the first irregular frequency of every group of
    touching hulls over 1.25, at most ``validation.hydro.MAX_PANELS`` panels."""
    omega_max = H.checked_grid(omega_limit(cfg, mesh_size, ratio), mesh_size, omega_max,
                               omega_step, source)
    H.check_irregular(first_irregular_frequency(cfg), omega_max, lid, source)
    H.check_panels(sum(a + b for a, b in panel_counts(cfg, mesh_size, ratio=ratio)), mesh_size,
                   source)
    return MultiSettings(mesh_size=mesh_size, omegas=H.frequency_grid(omega_step, omega_max),
                         water_depth=water_depth, lid=lid, ratio=ratio)


def _joints(text):
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError("--joints", "--joints", "comma-separated joint angles in degrees "
                         "(bodies 2…n)", text) from None
    if not all(np.isfinite(vals)):
        raise InputError("--joints", "--joints", "finite angles in degrees", text)
    return vals


def main(argv=None) -> int:
    """The command line: validation/hydro.py's options with ``--configuration`` or ``--joints``;
    every bad input one line, exit status 2."""
    p = H.parser("validation/hydro_multi.py", __doc__.split("\n\n")[0])
    p.add_argument("--configuration", default=None, metavar="NAME",
                   help="stowed or spread (the joints where the named spreading forms end): "
                        "every wet hull, coupled, at the floating equilibrium there")
    p.add_argument("--joints", default=None, metavar="DEG,...",
                   help="instead of --configuration: these joint angles of bodies 2..n, degrees "
                        "(write --joints=-90,0,0 for a leading minus)")
    try:
        args = p.parse_args(argv)
        if not (args.configuration or args.joints):
            raise InputError("<command line>", "--configuration", "--configuration NAME or "
                             "--joints=DEG,... (the base hull alone: validation/hydro.py)")
        path = Path(args.model)
        if not path.is_file():
            raise InputError(path, "<file>", "an existing model TOML file", "not found")
        from hmm_core.problem.model import load_model

        model = load_model(path)
        prepared = prepare(args, model, path)
        H._cpt()
        folder = H._report_folder(args.report, argv)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return H._closing(folder, lambda: run(args, path, model, prepared))


def prepare(args, model, path):
    """``(configuration, settings, coarse configuration or None, coarse settings or None)``
    from the hydro command line's arguments (``--configuration``, ``--joints``); every bad
    input one :class:`InputError`."""
    joints = _joints(args.joints) if args.joints else None
    name = args.configuration or "custom"
    if joints is not None and args.configuration:
        raise InputError("<command line>", "--joints", "either --configuration or --joints")
    lid = not args.no_lid
    top = max(H.DEFAULT_OMEGA_MAX, args.omega_max or 0.0)
    cfg = configuration(model, name, args.mesh_size, joints=joints, lid=lid, omega_top=top)
    settings = settings_for(cfg, args.mesh_size, args.omega_max, args.omega_step,
                            args.water_depth, lid)
    coarse = coarse_settings = None
    if args.convergence:
        size = 2.0 * args.mesh_size
        coarse = configuration(model, name, size, joints=joints, lid=lid, omega_top=top)
        w = min(settings.omegas[-1], omega_limit(coarse, size))
        w = H.frequency_grid(args.omega_step, w)[-1]
        coarse_settings = settings_for(coarse, size, w, args.omega_step, args.water_depth, lid)
    return cfg, settings, coarse, coarse_settings


def run(args, path, model, prepared) -> int:
    """The command line's work for a configuration: the database (cache, shipped file or
    Capytaine), the coarse one with ``--convergence``, the checks, ``--report``."""
    cfg, settings, coarse_cfg, coarse_settings = prepared
    if cfg.dry_hulls:
        print(f"note: the hulls of {', '.join(cfg.dry_hulls)} are dry in the {cfg.name} "
              "configuration", file=sys.stderr)
    tag = cfg.name
    out = (Path(args.out) if args.out else Path("results") / "hydro" /
           f"{path.stem}.{tag}.hydro.nc")
    shipped = path.with_name(f"{path.stem}.{tag}.hydro.nc")
    t0 = time.perf_counter()
    ds, cached, hit = database(cfg, settings, cache_dir=args.cache, progress=not args.quiet,
                               model_name=path.stem, candidates=(out, shipped))
    H.write_dataset(ds, out)
    print(f"{'cached' if hit else 'computed'}: {out} ({out.stat().st_size / 1024:.0f} kB, "
          f"{cfg.n} hulls ({', '.join(h.name for h in cfg.hulls)}), {len(settings.omegas)} "
          f"frequencies up to {settings.omegas[-1]:g} rad/s and inf, mesh "
          f"{settings.mesh_size:g} m, {ds.attrs['nb_faces_hull']} hull + "
          f"{ds.attrs['nb_faces_lid']} lid panels, {time.perf_counter() - t0:.1f} s; "
          f"cache {cached})")
    db = load_multi(out)
    coarse = None
    if coarse_settings is not None:
        t1 = time.perf_counter()
        cds, ccached, chit = database(coarse_cfg, coarse_settings, cache_dir=args.cache,
                                      progress=not args.quiet, model_name=path.stem,
                                      candidates=(args.convergence,))
        H.write_dataset(cds, args.convergence)
        coarse = load_multi(args.convergence)
        print(f"{'cached' if chit else 'computed'}: {args.convergence} (mesh "
              f"{coarse_settings.mesh_size:g} m, {cds.attrs['nb_faces_hull']} hull + "
              f"{cds.attrs['nb_faces_lid']} lid panels, {time.perf_counter() - t1:.1f} s)")
    text = report(model, cfg, db, coarse, args.report)
    print(text)
    return 0



# --------------------------------------------------------------------------- checks, report

def symmetry_check(db: MultiHydroDatabase) -> dict:
    """Reciprocity: ``max |X_ij − X_ji| / sqrt(max|X_ii| max|X_jj|)`` over the grid and all
    pairs, for A, B and A∞ (potential flow makes them symmetric; the BEM only to its
    discretisation), with the worst pair."""
    out = {}
    for name, X in (("A", db.A), ("B", db.B), ("A_inf", db.A_inf[None])):
        peak = np.max(np.abs(X), axis=0)
        best = (0.0, "")
        for i in range(X.shape[1]):
            for j in range(i + 1, X.shape[1]):
                scale = math.sqrt(peak[i, i] * peak[j, j])
                r = float(np.max(np.abs(X[:, i, j] - X[:, j, i])) / scale) if scale > 0 else 0.0
                if r > best[0]:
                    best = (r, f"{db.dofs[i]}–{db.dofs[j]}")
        out[name] = best
    return out


def damping_definiteness(db: MultiHydroDatabase) -> tuple[float, float]:
    """``(min over ω of the smallest eigenvalue of (B + Bᵀ)/2, divided by the largest
    eigenvalue over the grid; the frequency)``: B(ω) is positive semi-definite (the radiated
    power ½ ω² vᴴ B v ≥ 0 for every motion v)."""
    lam = np.array([np.linalg.eigvalsh(0.5 * (B + B.T)) for B in db.B])
    k = int(np.argmin(lam[:, 0]))
    return float(lam[k, 0] / lam.max()), float(db.omega[k])


def convergence_blocks(coarse: MultiHydroDatabase, fine: MultiHydroDatabase,
                       omega_max: float | None = None, norm: str = "kind") -> list[dict]:
    """Mesh convergence per 3 × 3 block (hull i, hull j): the largest over the block's entries
    of ``max_ω |X_coarse − X_fine| / sqrt(S_p S_q)`` for A, B and A∞ (over A's scales), on
    the coarse grid up to ``omega_max``, with the worst entry (``worst_A`` …). ``norm="entry"``:
    ``S_p = max_ω |X_pp|``, the single-hull table's norm; ``"kind"``: the largest such
    maximum over the hulls' dofs of the same kind (sway, heave or roll), so that an entry
    of no weight (the 5 cm decks' sway) is measured against the bay's, not its own. F per hull:
    ``max_ω |ΔF_p| / S_p``, S_p the largest ``max_ω |F|`` of that kind (or its own)."""
    if omega_max is not None:
        keep = coarse.omega <= omega_max + 1e-9
        from dataclasses import replace
        coarse = replace(coarse, omega=coarse.omega[keep], A=coarse.A[keep], B=coarse.B[keep],
                         F=coarse.F[keep])
    idx = [int(np.argmin(np.abs(fine.omega - w))) for w in coarse.omega]
    if np.max(np.abs(fine.omega[idx] - coarse.omega)) > 1e-9:
        raise InputError(coarse.source, "omega", "a grid contained in the fine database's grid")
    if coarse.dofs != fine.dofs:
        raise InputError(coarse.source, "dofs", f"the fine database's dofs {fine.dofs}",
                         coarse.dofs)
    if norm not in ("kind", "entry"):
        raise ValueError(f"norm must be 'kind' or 'entry', not {norm!r}")

    def scales(d):
        if norm == "entry":
            return d
        return np.array([max(d[k] for k in range(p % 3, len(d), 3)) for p in range(len(d))])

    rows = []
    peaks = {n: scales(np.diag(np.max(np.abs(X[idx]), axis=0)))
             for n, X in (("A", fine.A), ("B", fine.B))}
    for i in range(fine.n):
        for j in range(i, fine.n):
            row = {"block": f"{fine.hulls[i]}–{fine.hulls[j]}"}
            for name, Xf, Xc, ref in (("A", fine.A[idx], coarse.A, "A"),
                                      ("B", fine.B[idx], coarse.B, "B"),
                                      ("A_inf", fine.A_inf[None], coarse.A_inf[None], "A")):
                pk = peaks[ref]
                worst, where = 0.0, ""
                for p in range(3 * i, 3 * i + 3):
                    for q in range(3 * j, 3 * j + 3):
                        sc = math.sqrt(pk[p] * pk[q])
                        r = float(np.max(np.abs(Xf[:, p, q] - Xc[:, p, q])) / sc) if sc > 0 else 0.0
                        if r > worst:
                            worst, where = r, f"{fine.dofs[p]}–{fine.dofs[q]}"
                row[f"d{name}"], row[f"worst_{name}"] = worst, where
            rows.append(row)
    fpk = scales(np.max(np.abs(fine.F[idx]), axis=0))
    for i in range(fine.n):
        worst, where = 0.0, ""
        for p in range(3 * i, 3 * i + 3):
            if fpk[p] > 0:
                r = float(np.max(np.abs(fine.F[idx, p] - coarse.F[:, p])) / fpk[p])
                if r > worst:
                    worst, where = r, fine.dofs[p]
        rows.append({"block": f"F {fine.hulls[i]}", "dF": worst, "worst_F": where})
    return rows


#: frequency bands of the convergence table (rad/s): the paper's waves (periods of 3 s and
#: longer), then the fine part of the grid; the coarse grid's top is added
CONVERGENCE_BANDS = (2.1, 3.5)


def _fmt_table(rows, columns, formats):
    return H._md_table(rows, columns, formats)


def plot_coefficients(db, path, coarse=None, title=""):
    plt = H._plt()
    fig, ax = plt.subplots(3, 3, figsize=(13, 9), sharex=True, layout="constrained")
    for c in range(3):
        for k, lab in enumerate(db.hulls):
            p = 3 * k + c
            col = f"C{k}"
            ax[0, c].plot(db.omega, db.A[:, p, p], c=col, label=f"{lab} {db.mesh_size:g} m")
            ax[1, c].plot(db.omega, db.B[:, p, p], c=col, label=f"{lab}")
            ax[2, c].plot(db.omega, np.abs(db.F[:, p]), c=col, label=f"{lab}")
            if coarse is not None:
                ax[0, c].plot(coarse.omega, coarse.A[:, p, p], c=col, ls="--",
                              label=f"{lab} {coarse.mesh_size:g} m")
                ax[1, c].plot(coarse.omega, coarse.B[:, p, p], c=col, ls="--")
                ax[2, c].plot(coarse.omega, np.abs(coarse.F[:, p]), c=col, ls="--")
        ax[0, c].set_title(f"{DOF_LABEL[c]}: A (own dof)")
        ax[1, c].set_title(f"{DOF_LABEL[c]}: B (own dof)")
        ax[2, c].set_title(f"{DOF_LABEL[c]}: |F| per m of wave amplitude")
        ax[2, c].set_xlabel("ω (rad/s)")
        for r in range(3):
            ax[r, c].grid(alpha=0.3)
        ax[0, c].legend(fontsize=7)
    fig.suptitle(title + " (dashed: the coarse mesh)")
    H._savefig(fig, path)
    plt.close(fig)


def plot_couplings(db, path, coarse=None, title=""):
    plt = H._plt()
    pairs = [(p, q) for p, q in ((4, 1), (3, 0), (4, 7), (5, 2)) if max(p, q) < 3 * db.n]
    if not pairs:
        return False
    fig, ax = plt.subplots(2, len(pairs), figsize=(4 * len(pairs), 6.5), sharex=True,
                           layout="constrained", squeeze=False)
    for c, (p, q) in enumerate(pairs):
        for r, X, Xc in ((0, db.A, None if coarse is None else coarse.A),
                         (1, db.B, None if coarse is None else coarse.B)):
            ax[r, c].plot(db.omega, X[:, p, q], label=f"{db.mesh_size:g} m")
            ax[r, c].plot(db.omega, X[:, q, p], ls=":", label="transposed entry")
            if Xc is not None:
                ax[r, c].plot(coarse.omega, Xc[:, p, q], ls="--", label=f"{coarse.mesh_size:g} m")
            ax[r, c].set_title(f"{'AB'[r]} {db.dofs[p]} – {db.dofs[q]}")
            ax[r, c].grid(alpha=0.3)
            ax[r, c].legend(fontsize=7)
        ax[1, c].set_xlabel("ω (rad/s)")
    fig.suptitle(title + ": couplings between hulls")
    H._savefig(fig, path)
    plt.close(fig)
    return True


def report(model, cfg: Configuration, db: MultiHydroDatabase, coarse=None, out_dir=None) -> str:
    """The frequency-domain checks of a multi-hull database as Markdown (written, with its
    figures, into ``out_dir`` as ``report-<configuration>.md`` when given)."""
    a = db.attrs
    tag = cfg.name
    md = [f"# Multi-hull database, {tag} configuration: {Path(model.source).name}\n\n",
          "Generated by `validation/hydro_multi.py --configuration`; "
          "see [docs/hydro.md](../hydro.md#several-hulls-the-multi-hull-database).\n\n",
          f"Database `{Path(db.source).name}`: {db.n} hulls, {len(db.omega)} frequencies "
          f"{db.omega[0]:g} … {db.omega[-1]:g} rad/s and ∞, mesh {db.mesh_size:g} m "
          f"({a.get('nb_faces_hull')} hull + {a.get('nb_faces_lid')} lid panels), "
          f"{float(a.get('seconds_per_frequency', np.nan)):.1f} s per frequency, "
          f"{float(a.get('seconds_total', np.nan)) / 60:.1f} min in all"]
    if coarse is not None:
        ca = coarse.attrs
        md.append(f"; coarse `{Path(coarse.source).name}`: mesh {coarse.mesh_size:g} m "
                  f"({ca.get('nb_faces_hull')} + {ca.get('nb_faces_lid')} panels), "
                  f"{float(ca.get('seconds_per_frequency', np.nan)):.1f} s per frequency, "
                  f"{float(ca.get('seconds_total', np.nan)) / 60:.1f} min")
    md.append(".\n\n## Configuration and equilibrium\n\n")
    md.append(f"Joint angles (bodies 1…{model.n}): "
              + ", ".join(f"{v:g}°" for v in np.degrees(cfg.q)) +
              f"; the system held rigid floats at base origin y = {cfg.y:.4f} m, roll "
              f"{math.degrees(cfg.theta):.2e}° (residual force {cfg.residual[0]:.1e} N, moment "
              f"{cfg.residual[1]:.1e} N·m); system COM ({cfg.com[0]:.4f}, {cfg.com[1]:.4f}) m.\n\n")
    md.append("| hull | body | x span (m) | draft (m) | reference point (m) | lid depth (m) | "
              "panels (+ lid) | contact (m of section edge) |\n|---|---|---|---|---|---|---|---|\n")
    counts = panel_counts(cfg, db.mesh_size)
    for h, (nh, nl) in zip(cfg.hulls, counts):
        contact = sum(float(np.hypot(*(b - p))) for p, b in h.dry)
        md.append(f"| {h.label} | {h.name} | [{h.section[:, 0].min():.3f}, "
                  f"{h.section[:, 0].max():.3f}] | {h.draft:.4f} | ({h.reference[0]:.4f}, "
                  f"{h.reference[1]:.4f}) | {h.lid_depth:.4f} | {nh} (+ {nl}) | {contact:.4f} |\n")
    md.append("\n## Hydrostatics: the mesh against ours\n\n")
    blocks = [db.block(db.C, i, i) for i in range(db.n)]
    hc = hydrostatic_check(model, cfg, blocks, db.mesh_size)
    md.append(_fmt_table(hc, ["quantity", "mesh", "ours", "rel_diff"],
                         ["{}", "{:.6g}", "{:.6g}", "{:.1e}"]))
    md.append("\nMesh: exact integrals over each hull's panels closed by its contact faces, the "
              "blocks assembled about the system COM with the system's gravity; ours: clipped "
              "polygons, and central differences of `net_static_load` at the configuration.\n")
    sym = symmetry_check(db)
    lam, w_lam = damping_definiteness(db)
    md.append("\n## Reciprocity and damping\n\n")
    md.append("| matrix | max asymmetry / sqrt(peak_ii peak_jj) | worst pair |\n|---|---|---|\n")
    for k, (v, pair) in sym.items():
        md.append(f"| {k} | {v:.2e} | {pair} |\n")
    md.append(f"\nSmallest eigenvalue of the symmetric part of B(ω) over the largest: "
              f"{lam:.2e} (at ω = {w_lam:g} rad/s).\n")
    md.append("\n## A∞ (3 × 3 blocks per hull pair, each hull about its reference point)\n\n")
    md.append("| | " + " | ".join(db.dofs) + " |\n|" + "---|" * (len(db.dofs) + 1) + "\n")
    for i, d in enumerate(db.dofs):
        md.append(f"| {d} | " + " | ".join(f"{db.A_inf[i, j]:.0f}" for j in range(len(db.dofs)))
                  + " |\n")
    out = None if out_dir is None else Path(out_dir)
    title = f"{Path(model.source).stem}, {tag}"
    if coarse is not None:
        md.append(f"\n## Mesh convergence: {coarse.mesh_size:g} m against {db.mesh_size:g} m\n\n")
        bands = [w for w in CONVERGENCE_BANDS if w < coarse.omega[-1]] + [float(coarse.omega[-1])]
        tables = [convergence_blocks(coarse, db, w) for w in bands]
        cols = ["block"] + [f"{q} ω≤{w:g}" for w in bands for q in ("dA", "dB", "dF")] + ["dA_inf"]
        rows = []
        for k, base in enumerate(tables[0]):
            row = {"block": base["block"], "dA_inf": base.get("dA_inf", np.nan)}
            for w, t in zip(bands, tables):
                for q in ("dA", "dB", "dF"):
                    if q in t[k]:
                        row[f"{q} ω≤{w:g}"] = t[k][q]
            rows.append(row)
        md.append(_fmt_table(rows, cols, ["{}"] + ["{:.4f}"] * (len(cols) - 1)))
        md.append("\nPer block the largest entry's `max_ω |Δ_pq| / sqrt(S_p S_q)`, S_p the largest "
                  "`max_ω |X_pp|` over the hulls' dofs of p's kind (sway, heave, roll); F per hull "
                  "`max_ω |ΔF_p| / S_p` likewise; bands in rad/s "
                  f"({CONVERGENCE_BANDS[0]:g}: waves of 3 s and longer). With each entry's own "
                  f"scale (the single-hull norm), ω ≤ {bands[0]:g} rad/s: ")
        own = convergence_blocks(coarse, db, bands[0], norm="entry")
        worst = {q: max((r for r in own if f"d{q}" in r), key=lambda r: r[f"d{q}"])
                 for q in ("A", "B", "F")}
        md.append("; ".join(f"{q} worst {worst[q][f'd{q}']:.1%} ({worst[q][f'worst_{q}']})"
                            for q in ("A", "B", "F")) + ".\n")
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        plot_coefficients(db, out / f"hydro_{tag}_coefficients.png", coarse, title)
        md.append(f"\n![coefficients](hydro_{tag}_coefficients.png)\n")
        if plot_couplings(db, out / f"hydro_{tag}_couplings.png", coarse, title):
            md.append(f"\n![couplings](hydro_{tag}_couplings.png)\n")
        from validation.output.files import write_text_atomic
        write_text_atomic(out / f"report-{tag}.md", "".join(md))
    return "".join(md)


if __name__ == "__main__":
    sys.exit(main())
