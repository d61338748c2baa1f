"""Frequency-domain hydrodynamics of the base hull from Capytaine (BEM).

Usage::

    python validation/hydro.py MODEL [--mesh-size M] [--out PATH] [--omega-max W]
                               [--omega-step DW] [--water-depth H] [--no-lid]
                               [--cache DIR] [--report DIR] [--convergence PATH]

Computes, for the base hull (body 1) of MODEL at its stowed floating position,
Capytaine's added mass A(ω), radiation damping B(ω), the beam-sea excitation
F(ω) (Froude–Krylov plus diffraction) in sway, heave and roll, and the
infinite-frequency added mass A∞ (a radiation solve at ω = ∞). The result is
Capytaine's own dataset (what ``BEMSolver.fill_dataset`` gives, complex values
split by ``separate_complex_values`` as ``export_dataset`` does), written as
NetCDF3 (xarray's scipy engine) so that :mod:`hmm_core.hydrodynamics.database` reads it with
SciPy alone. Results are cached on disk under a hash of the geometry, the
mesh, the frequency grid and the solver settings: a rerun with the same inputs
costs nothing.

Then it prints and (with ``--report``) writes the frequency-domain checks:
our hydrostatic stiffness against Capytaine's, the heave and roll natural
periods, the linear RAO and the Eq. 25 roll torque against the BEM roll
excitation; with ``--convergence PATH`` also the same database at twice the
panel size (stored at PATH) and the mesh-convergence table and figure.

Coordinates (docs/hydro.md): Capytaine X = our +z (along the hull length),
Capytaine Y = our x, Capytaine Z = our y. Capytaine's Sway, Heave and Roll
are then our sway (x), heave (y) and roll (about +z, counter-clockwise), with
the same signs; the beam sea travelling towards our +x is Capytaine's
``wave_direction = π/2``. Capytaine's complex amplitudes use the time factor
``exp(−iωt)``; the incident elevation is ``η(x, t) = a cos(k x − ω t)``, a
crest at our x = 0 at t = 0.

Capytaine and xarray are imported only inside this module's functions;
``hmm_core`` never needs them.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

if __package__ in (None, ""):  # run as a script: make the repository importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from hmm_core.problem.errors import InputError  # noqa: E402
from hmm_core.hydrodynamics.database import CHECKSUM_ATTR, data_checksum  # noqa: E402
from hmm_core.problem.geometry import area_centroid, clip_below, transform, waterline_segments  # noqa: E402
from hmm_core.loads.hydrostatics import solve_equilibrium, static_states  # noqa: E402
from hmm_core.problem.model import Model, load_model  # noqa: E402

#: bump when the mesher or the dataset layout changes (part of the cache key)
MESHER_VERSION = 2
#: dofs of the database, in Capytaine's names (= our sway, heave, roll)
DOFS = ("Sway", "Heave", "Roll")
#: beam sea towards our +x (Capytaine Y)
WAVE_DIRECTION = np.pi / 2
#: defaults of the command line
DEFAULT_MESH = 0.15          # m, panel size of the shipped database
DEFAULT_OMEGA_STEP = 0.05    # rad/s
DEFAULT_OMEGA_MAX = 8.0      # rad/s (further capped by the mesh: wavelength >= 8 panel radii)
OMEGA_SWITCH = 4.0           # rad/s: the grid step doubles above this frequency
LID_DEPTH_FRACTION = 0.025   # lid at 2.5 % of the draft below the still-water line (docs/hydro.md),
LID_MIN_PANELS = 0.15        # but at least 0.15 panel sizes deep
PANELS_PER_WAVELENGTH = 8.0  # Capytaine's own rule: wavelength >= 8 x largest panel radius


# --------------------------------------------------------------------------- geometry

@dataclass(frozen=True)
class StowedHull:
    """The base hull at the stowed equilibrium, in our world frame (m, kg).

    section   : (k, 2) submerged part of the base hull section, counter-clockwise,
                its waterline edges exactly on y = 0
    length    : hull length along z (m)
    y, theta  : base frame origin height (m) and angle (rad) at the equilibrium
    draft     : depth of the deepest base-hull point (m)
    reference : (x, y) of the dofs' reference point = base COM at the equilibrium
    com       : (x, y) of the system COM (all bodies, stowed)
    mass      : total mass (kg)
    other_wet : names of other bodies whose hulls are wet in the stowed state
    """

    section: np.ndarray
    length: float
    y: float
    theta: float
    draft: float
    reference: np.ndarray
    com: np.ndarray
    mass: float
    rho: float
    g: float
    other_wet: tuple


def stowed_hull(model: Model) -> StowedHull:
    """The base hull's submerged section at the stowed equilibrium of ``model``."""
    base = model.bodies[0]
    if base.hull is None:
        raise InputError(model.source, "body[1].hull",
                         "a hull on the base body (the BEM solves for the base hull)")
    eq = solve_equilibrium(model)
    s = static_states(model, (0.0, eq.y, eq.theta))
    world = transform(base.hull, s.origin[0], s.angle[0])
    sub = clip_below(world, 0.0)
    if len(sub) < 3 or area_centroid(sub)[0] <= 0.0:
        raise InputError(model.source, "body[1].hull",
                         "a base hull that is wet at the stowed equilibrium")
    sub = np.array(sub, dtype=float)
    sub[np.abs(sub[:, 1]) < 1e-9, 1] = 0.0
    sub = _drop_repeated(sub)
    mass = np.array([b.mass for b in model.bodies])
    com = (mass[:, None] * s.com).sum(axis=0) / mass.sum()
    wet = []
    for b in model.bodies[1:]:
        if b.hull is not None:
            w = transform(b.hull, s.origin[b.index], s.angle[b.index])
            if float(w[:, 1].min()) < 0.0:
                wet.append(b.name)
    return StowedHull(section=sub, length=float(base.length), y=float(eq.y),
                      theta=float(eq.theta), draft=float(-world[:, 1].min()),
                      reference=np.array(s.com[0], dtype=float), com=com,
                      mass=float(mass.sum()), rho=model.environment.rho_water,
                      g=model.environment.g, other_wet=tuple(wet))


def _drop_repeated(poly, tol=1e-12):
    out = [poly[0]]
    for p in poly[1:]:
        if np.hypot(*(p - out[-1])) > tol:
            out.append(p)
    if len(out) > 1 and np.hypot(*(out[0] - out[-1])) <= tol:
        out.pop()
    return np.array(out)


# --------------------------------------------------------------------------- mesher

def _divisions(length: float, size: float) -> int:
    return max(1, int(np.ceil(length / size - 1e-9)))


def _x_stations(length: float, size: float, half: bool) -> np.ndarray:
    """Capytaine X stations: an even number of panels over [−L/2, L/2] (or the −X half)."""
    n = _divisions(0.5 * length, size)
    xs = np.linspace(-0.5 * length, 0.0, n + 1)
    return xs if half else np.concatenate([xs, -xs[-2::-1]])


def section_faces(section, size: float):
    """Quadrilaterals (and triangles) covering a simple polygon, as lists of (x, y) corners.

    Trapezoidal decomposition: vertical strips between the polygon's vertex
    abscissae, each split into strips narrow enough that no polygon edge is
    cut into pieces longer than ``size``; in a strip the polygon is a stack of
    trapezoids (even–odd pairing of the edges that span it), each split into
    rows no taller than ``size``. No panel edge is longer than ``size``. Exact
    for any simple polygon; corners are counter-clockwise. A trapezoid side of
    zero height gives triangles.
    """
    p = np.asarray(section, dtype=float)
    k = len(p)
    edges = [(p[i], p[(i + 1) % k]) for i in range(k)]
    breaks = np.unique(p[:, 0])
    faces = []
    def y_at(e, x):
        a, b = e
        return a[1] + (x - a[0]) * (b[1] - a[1]) / (b[0] - a[0])

    for xa, xb in zip(breaks[:-1], breaks[1:]):
        # edges spanning [xa, xb] (non-vertical), bottom to top at the middle
        span = []
        xm = 0.5 * (xa + xb)
        for a, b in edges:
            lo, hi = min(a[0], b[0]), max(a[0], b[0])
            if lo <= xa and hi >= xb and hi > lo:
                span.append((a, b))
        span.sort(key=lambda e: y_at(e, xm))
        # strips narrow enough that every edge's piece in a strip is no longer than size
        piece = max([xb - xa] + [float(np.hypot(xb - xa, y_at(e, xb) - y_at(e, xa)))
                                 for e in span])
        n_strips = _divisions(piece, size)
        us = np.linspace(xa, xb, n_strips + 1)
        for lower, upper in zip(span[0::2], span[1::2]):
            for u0, u1 in zip(us[:-1], us[1:]):
                b0, b1 = y_at(lower, u0), y_at(lower, u1)
                t0, t1 = y_at(upper, u0), y_at(upper, u1)
                n_rows = _divisions(max(t0 - b0, t1 - b1), size)
                for r in range(n_rows):
                    f0, f1 = r / n_rows, (r + 1) / n_rows
                    quad = [(u0, b0 + f0 * (t0 - b0)), (u1, b1 + f0 * (t1 - b1)),
                            (u1, b1 + f1 * (t1 - b1)), (u0, b0 + f1 * (t0 - b0))]
                    face = []
                    for q in quad:
                        if not face or np.hypot(q[0] - face[-1][0], q[1] - face[-1][1]) > 1e-12:
                            face.append(q)
                    if len(face) > 1 and np.hypot(face[0][0] - face[-1][0],
                                                  face[0][1] - face[-1][1]) <= 1e-12:
                        face.pop()
                    if len(face) >= 3:
                        faces.append(face)
    return faces


def _edge_stations(a, b, size: float, grading: str):
    """Points along the edge a→b: pieces no longer than ``size``.

    ``uniform``: equal pieces. ``cosine``: ``s_j = (1 − cos(π j / n)) / 2``,
    panels clustered at both ends (the hull's corners and the waterline,
    where the flow varies fastest), the middle piece ``≈ π ℓ / (2 n) ≤ size``.
    """
    length = float(np.hypot(*(b - a)))
    if grading == "cosine":
        n = _divisions(0.5 * np.pi * length, size)
        s = 0.5 * (1.0 - np.cos(np.pi * np.arange(n + 1) / n))
    elif grading == "uniform":
        n = _divisions(length, size)
        s = np.arange(n + 1) / n
    else:
        raise ValueError(f"grading must be 'cosine' or 'uniform', not {grading!r}")
    return [a + (b - a) * sj for sj in s]


def _split_at_level(a, b, level: float):
    """The edge a→b, cut where it crosses y = level (one or two pieces)."""
    if (a[1] - level) * (b[1] - level) < 0.0:
        t = (level - a[1]) / (b[1] - a[1])
        c = a + t * (b - a)
        c[1] = level
        return [(a, c), (c, b)]
    return [(a, b)]


def prism_faces(section, length: float, size: float, *, half: bool = False,
                grading: str = "cosine", lid_depth: float | None = None):
    """Panels of the wetted surface of a prism: the section extruded along Capytaine X.

    ``section`` is the submerged polygon in our (x, y) = Capytaine (Y, Z),
    counter-clockwise, its waterline edges on y = 0 (left open: the free
    surface). Sides: every other edge cut into pieces no longer than ``size``
    (:func:`_edge_stations`; with ``lid_depth`` each edge is first cut where it
    crosses the lid, so that the lid meets the hull on a line of panel
    corners, never across a panel), times X stations no further apart than
    ``size`` (an even number over the length, so the full mesh is the mirror
    image of its −X half). Ends: :func:`section_faces` at X = ±L/2. With
    ``half`` only the X ≤ 0 half (for Capytaine's reflection symmetry about
    the yOz plane). Normals point out of the hull, into the water. Returns a
    list of faces, each a list of (X, Y, Z) corners.
    """
    p = np.asarray(section, dtype=float)
    xs = _x_stations(length, size, half)
    faces = []
    k = len(p)
    for i in range(k):
        a0, b0 = p[i], p[(i + 1) % k]
        if a0[1] == 0.0 and b0[1] == 0.0:
            continue  # waterline: the free surface, not hull
        parts = [(a0, b0)] if lid_depth is None else _split_at_level(a0, b0, -lid_depth)
        for a, b in parts:
            pts = _edge_stations(a, b, size, grading)
            for s0, s1 in zip(pts[:-1], pts[1:]):
                for x0, x1 in zip(xs[:-1], xs[1:]):
                    # (X0, s0), (X0, s1), (X1, s1), (X1, s0): normal to the right of a→b (outward)
                    faces.append([(x0, *s0), (x0, *s1), (x1, *s1), (x1, *s0)])
    caps = section_faces(p, size)
    for face in caps:   # X = −L/2, normal −X: reverse the counter-clockwise order
        faces.append([(-0.5 * length, u, v) for (u, v) in face[::-1]])
    if not half:
        for face in caps:
            faces.append([(0.5 * length, u, v) for (u, v) in face])
    return faces


def lid_faces(section, length: float, size: float, depth: float, *, half: bool = False):
    """Panels of the interior free-surface lid at Capytaine Z = −depth.

    The lid covers the hull's interior section at that depth exactly (the
    polygon's segments at y = −depth, extruded along X), so it closes the
    interior domain whose eigenfrequencies are the irregular frequencies.
    """
    xs = _x_stations(length, size, half)
    faces = []
    for y0, y1 in waterline_segments(section, -depth):
        n = _divisions(y1 - y0, size)
        ys = np.linspace(y0, y1, n + 1)
        for u0, u1 in zip(ys[:-1], ys[1:]):
            for x0, x1 in zip(xs[:-1], xs[1:]):
                # normal down (−Z), as Capytaine wants for a lid
                faces.append([(x0, u0, -depth), (x0, u1, -depth), (x1, u1, -depth),
                              (x1, u0, -depth)])
    return faces


def _cpt():
    try:
        import capytaine as cpt
    except ImportError:  # pragma: no cover - depends on the environment
        raise InputError("<environment>", "capytaine",
                         "the capytaine package (pip install 'capytaine>=3'); only computing a "
                         "database needs it, reading one does not") from None
    return cpt


def lid_depth(hull: StowedHull, size: float) -> float:
    """Depth of the interior lid below the still-water line (m).

    ``max(LID_DEPTH_FRACTION × draft, LID_MIN_PANELS × size)``: shallow, so that
    the irregular frequencies of the thin layer left above it lie far above
    the grid, but not shallow against the panels (a lid much closer to the
    free surface than a panel is wide, and the row of hull panels above it,
    gave wrong coefficients at isolated frequencies; docs/hydro.md).
    """
    return max(LID_DEPTH_FRACTION * hull.draft, LID_MIN_PANELS * size)


def hull_mesh(hull: StowedHull, size: float, *, symmetry: bool = True, grading: str = "cosine",
              lid: bool = True):
    """Capytaine mesh of the wetted base hull (a ReflectionSymmetricMesh about yOz by default).

    With ``lid`` the side edges carry a line of panel corners at the lid's depth.
    """
    cpt = _cpt()
    faces = prism_faces(hull.section, hull.length, size, half=symmetry, grading=grading,
                        lid_depth=lid_depth(hull, size) if lid else None)
    mesh = cpt.Mesh.from_list_of_faces(faces, name="base_hull")
    return cpt.ReflectionSymmetricMesh(mesh, plane="yOz", name="base_hull") if symmetry else mesh


def lid_mesh(hull: StowedHull, size: float, *, symmetry: bool = True):
    cpt = _cpt()
    faces = lid_faces(hull.section, hull.length, size, lid_depth(hull, size), half=symmetry)
    mesh = cpt.Mesh.from_list_of_faces(faces, name="base_lid")
    return cpt.ReflectionSymmetricMesh(mesh, plane="yOz", name="base_lid") if symmetry else mesh


def floating_body(hull: StowedHull, size: float, *, lid: bool = True, symmetry: bool = True,
                  grading: str = "cosine"):
    """Capytaine FloatingBody: the wetted base hull, dofs Sway, Heave, Roll about the reference.

    ``center_of_mass`` and ``mass`` are those of the whole stowed system, so
    that Capytaine's hydrostatic stiffness includes the gravity term of the
    system; the rotation centre is the reference point (base COM).
    """
    cpt = _cpt()
    mesh = hull_mesh(hull, size, symmetry=symmetry, grading=grading, lid=lid)
    lid_m = lid_mesh(hull, size, symmetry=symmetry) if lid else None
    rc = (0.0, float(hull.reference[0]), float(hull.reference[1]))
    body = cpt.FloatingBody(mesh=mesh, lid_mesh=lid_m,
                            dofs=cpt.rigid_body_dofs(rotation_center=rc),
                            center_of_mass=(0.0, float(hull.com[0]), float(hull.com[1])),
                            mass=hull.mass, name="base_hull")
    return body.with_only_dofs(list(DOFS))


# --------------------------------------------------------------------------- solving

@dataclass(frozen=True)
class Settings:
    """What a database depends on besides the hull (all part of the cache key).

    mesh_size   : panel size (m): no panel edge longer than this
    omegas      : the finite angular frequencies (rad/s), ascending; ω = ∞ is always added
    water_depth : m, ``inf`` for deep water
    lid         : interior lid for the removal of irregular frequencies
    symmetry    : Capytaine's reflection symmetry about the mid-length plane (yOz)
    grading     : panel spacing along the section's edges, ``cosine`` or ``uniform``
    """

    mesh_size: float = DEFAULT_MESH
    omegas: tuple = ()
    water_depth: float = float("inf")
    lid: bool = True
    symmetry: bool = True
    grading: str = "cosine"


def frequency_grid(step: float = DEFAULT_OMEGA_STEP, omega_max: float = DEFAULT_OMEGA_MAX,
                   switch: float = OMEGA_SWITCH):
    """The grid ``step, 2 step, …, switch`` then steps of ``2 step`` up to ``omega_max`` (rad/s).

    Fine where the coefficients and the responses vary (waves of 3–12 s,
    the natural frequencies), twice as coarse above ``switch`` where A, B and
    F vary slowly (docs/hydro.md). A grid with a smaller ``omega_max`` is a
    subset of one with a larger.
    """
    n1 = int(np.floor(min(switch, omega_max) / step + 1e-9))
    low = step * np.arange(1, n1 + 1)
    top = low[-1] if n1 else 0.0
    n2 = int(np.floor((omega_max - top) / (2.0 * step) + 1e-9))
    high = top + 2.0 * step * np.arange(1, n2 + 1)
    return tuple(float(v) for v in np.round(np.concatenate([low, high]), 12))


def max_panel_radius(hull: StowedHull, size: float, grading: str = "cosine") -> float:
    """Largest panel radius (largest corner distance from the centre) of hull and lid (m)."""
    r = 0.0
    for faces in (prism_faces(hull.section, hull.length, size, half=True, grading=grading,
                              lid_depth=lid_depth(hull, size)),
                  lid_faces(hull.section, hull.length, size, lid_depth(hull, size), half=True)):
        for f in faces:
            c = np.mean(np.array(f), axis=0)
            r = max(r, float(np.max(np.linalg.norm(np.array(f) - c, axis=1))))
    return r


def omega_limit(hull: StowedHull, size: float, g: float) -> float:
    """Highest ω the mesh resolves: deep-water wavelength ≥ 8 panel radii (rad/s)."""
    lam = PANELS_PER_WAVELENGTH * max_panel_radius(hull, size)
    return float(np.sqrt(2.0 * np.pi * g / lam))


IRREGULAR_MARGIN = 1.25


def first_irregular_frequency(hull: StowedHull, lid: bool = True, size: float = 0.0) -> float:
    """Estimate of the lowest irregular frequency (rad/s), Capytaine's formula.

    For a box of waterplane ``L × B`` and draft ``h``:
    ``ω² = π g p / tanh(π h p)``, ``p = sqrt(1/L² + 1/B²)``; with a lid, ``h``
    is the lid's depth (the interior domain left open is the thin layer above
    it), which pushes the irregular frequencies far up.
    """
    h = lid_depth(hull, size) if lid else hull.draft
    out = np.inf
    for y0, y1 in waterline_segments(hull.section, 0.0):
        p = np.hypot(1.0 / hull.length, 1.0 / (y1 - y0))
        out = min(out, float(np.sqrt(np.pi * hull.g * p / np.tanh(np.pi * h * p))))
    return out


def cache_key(hull: StowedHull, settings: Settings) -> str:
    """SHA-256 (hex, 16 digits) of everything the coefficients depend on."""
    cpt = _cpt()
    payload = {
        "mesher": MESHER_VERSION,
        "capytaine": cpt.__version__,
        "section": np.round(hull.section, 12).tolist(),
        "length": round(hull.length, 12),
        "reference": np.round(hull.reference, 12).tolist(),
        "com": np.round(hull.com, 12).tolist(),
        "mass": round(hull.mass, 9),
        "rho": hull.rho, "g": hull.g,
        "mesh_size": round(settings.mesh_size, 12),
        "omegas": [round(w, 12) for w in settings.omegas],
        "water_depth": "inf" if not np.isfinite(settings.water_depth) else settings.water_depth,
        "lid": settings.lid,
        "lid_depth_fraction": round(lid_depth(hull, settings.mesh_size) / hull.draft, 12),
        "symmetry": settings.symmetry,
        "grading": settings.grading,
        "wave_direction": WAVE_DIRECTION,
    }
    text = json.dumps(payload, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _rss_mb() -> float:
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except OSError:  # pragma: no cover - not Linux
        return float("nan")


def solve_frequencies(cpt, solver, body, dofs, omegas, env, bar):
    """Every frequency of ``omegas`` in turn (:func:`solve_frequency`), each timed, with the
    process's memory after it, on the progress ``bar`` (closed at the end): ``(results,
    seconds, rss_mb)``. The single- and the multi-hull databases' loop."""
    results, seconds, rss = [], [], []
    for w in omegas:
        t0 = time.perf_counter()
        results.extend(solve_frequency(cpt, solver, body, dofs, w, env))
        seconds.append(time.perf_counter() - t0)
        rss.append(_rss_mb())
        bar.set_postfix(s=f"{seconds[-1]:.1f}", rss=f"{rss[-1]:.0f}MB")
        bar.update(1)
        bar.line(f"[{bar.units + 1}/{len(omegas)}] ω = {w:g} rad/s ({seconds[-1]:.1f} s, "
                 f"{rss[-1]:.0f} MB)")
    bar.close()
    return results, seconds, rss


def solve_frequency(cpt, solver, body, dofs, w: float, env: dict) -> list:
    """Capytaine's radiation problems of every dof in ``dofs`` and (finite ``w``) the beam-sea
    diffraction problem at ``w``, solved; a failed problem raises ``RuntimeError``."""
    pbs = [cpt.RadiationProblem(body=body, radiating_dof=d, omega=w, **env) for d in dofs]
    if np.isfinite(w):
        pbs.append(cpt.DiffractionProblem(body=body, wave_direction=WAVE_DIRECTION, omega=w,
                                          **env))
    res = solver.solve_all(pbs, progress_bar=False, keep_details=False)
    for r in res:
        if not hasattr(r, "forces") or getattr(r, "exception", None) is not None:
            raise RuntimeError(f"Capytaine failed at omega = {w}: {getattr(r, 'exception', r)}")
    return res


def compute_dataset(hull: StowedHull, settings: Settings, *, progress: bool = True,
                    model_name: str = ""):
    """Solve the radiation (Sway, Heave, Roll) and beam-sea diffraction problems.

    One frequency at a time (three radiation problems and one diffraction
    problem share the matrices), with a progress bar; ω = ∞ adds the
    radiation problems only (A∞). Returns Capytaine's dataset
    (``assemble_dataset``, hydrostatics included) with our attributes.
    """
    cpt = _cpt()
    from validation.output.progress import Progress

    body = floating_body(hull, settings.mesh_size, lid=settings.lid, symmetry=settings.symmetry,
                         grading=settings.grading)
    solver = cpt.BEMSolver()
    env = dict(rho=hull.rho, g=hull.g, water_depth=settings.water_depth)
    omegas = list(settings.omegas) + [float("inf")]
    # a bar on a terminal; elsewhere one line per frequency (never a carriage return)
    bar = Progress(len(omegas), f"BEM {settings.mesh_size:g} m", "ω", enabled=progress,
                   tenths=False)
    results, seconds, rss = solve_frequencies(cpt, solver, body, DOFS, omegas, env, bar)
    ds = cpt.assemble_dataset(results, hydrostatics=True)
    if "inertia_matrix" in ds:
        # Capytaine's estimate for a homogeneous hull; our mass matrix comes from the model
        ds = ds.drop_vars("inertia_matrix")
    n_hull = body.mesh.nb_faces
    n_lid = 0 if body.lid_mesh is None else body.lid_mesh.nb_faces
    finite = [s for s, w in zip(seconds, omegas) if np.isfinite(w)]
    ds.attrs.update({
        "model": model_name,
        "cache_key": cache_key(hull, settings),
        "mesh_size": settings.mesh_size,
        "lid": int(settings.lid),
        "lid_depth": lid_depth(hull, settings.mesh_size) if settings.lid else 0.0,
        "symmetry": "yOz" if settings.symmetry else "none",
        "grading": settings.grading,
        "nb_faces_hull": int(n_hull),
        "nb_faces_lid": int(n_lid),
        "max_panel_radius": max_panel_radius(hull, settings.mesh_size, settings.grading),
        "first_irregular_frequency": float(body.first_irregular_frequency_estimate(g=hull.g)),
        "length": hull.length,
        "draft": hull.draft,
        "stowed_y": hull.y,
        "stowed_theta": hull.theta,
        "section_x": hull.section[:, 0].copy(),
        "section_y": hull.section[:, 1].copy(),
        "reference_point": hull.reference.copy(),
        "system_com": hull.com.copy(),
        "total_mass": hull.mass,
        "other_wet_hulls": ",".join(hull.other_wet),
        "coordinates": "Capytaine (X, Y, Z) = our (z, x, y); Sway, Heave, Roll = our sway (x), "
                       "heave (y), roll (about +z, counter-clockwise)",
        "time_convention": "complex amplitudes X of Re(X exp(-i omega t))",
        "wave": "beam sea towards our +x (wave_direction = pi/2); elevation a cos(k x - omega t), "
                "crest at our x = 0 at t = 0; excitation per unit amplitude a = 1 m",
        "seconds_per_frequency": float(np.median(finite)) if finite else 0.0,
        "rss_first_MB": rss[0],
        "rss_last_MB": rss[-1],
    })
    return ds


def content_checksum(ds) -> str:
    """sha256 over every numeric data variable of a dataset (name, shape and values as
    float64 or complex128, in name order): stored as the ``content_sha256`` attribute when a
    database is written, checked when a cached one is read back."""
    import hashlib

    h = hashlib.sha256()
    for name in sorted(ds.data_vars):
        v = np.asarray(ds[name].values)
        if v.dtype.kind not in "biufc":
            continue
        v = np.ascontiguousarray(v, dtype=complex if v.dtype.kind == "c" else float)
        h.update(f"{name}|{v.dtype.str}|{v.shape}|".encode())
        h.update(v.tobytes())
    return h.hexdigest()


def _trusted(ds, key: str, require_checksum: bool = True) -> str | None:
    """Why ``ds`` cannot be used as the database of cache key ``key`` (None: it can): its
    recorded key must be ``key`` and its content must match its recorded checksum
    (``require_checksum=False``: a file without one, such as a shipped database, is taken on
    its key)."""
    if ds.attrs.get("cache_key") != key:
        return "it was computed for other inputs (another cache key)"
    stored = ds.attrs.get("content_sha256")
    if stored is None:
        return "it has no checksum of its content" if require_checksum else None
    if stored != content_checksum(ds):
        return "its content does not match its checksum"
    return None


def write_dataset(ds, path) -> None:
    """Write a Capytaine dataset as NetCDF3 (what ``export_dataset`` writes, scipy engine).

    Complex arrays are split by Capytaine's ``separate_complex_values`` (a
    ``complex`` dimension ``re``, ``im``), the dof names are written as
    strings, as in ``capytaine.io.xarray.save_dataset_as_netcdf``; the scipy
    engine makes the file NetCDF3 so that ``scipy.io.netcdf_file`` reads it.
    Written to a temporary file and moved into place.
    """
    from capytaine.io.xarray import separate_complex_values

    path = Path(path)
    ds = ds.copy()
    ds.attrs = dict(ds.attrs, content_sha256=content_checksum(ds))
    out = separate_complex_values(ds)
    out["radiating_dof"] = out["radiating_dof"].astype("str")
    out["influenced_dof"] = out["influenced_dof"].astype("str")
    # the checksum of the variables as the file stores them, which hmm_core.hydrodynamics.database.load_hydro
    # checks on every load (a byte flipped in the data is found there)
    out.attrs[CHECKSUM_ATTR] = data_checksum({k: out[k].values for k in out.variables})
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
    try:
        out.to_netcdf(tmp, engine="scipy", format="NETCDF3_64BIT")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def read_dataset(path):
    """Read a database back into Capytaine's dataset (complex values merged)."""
    import xarray as xr
    from capytaine.io.xarray import merge_complex_values

    with xr.open_dataset(path, engine="scipy") as ds:
        return merge_complex_values(ds.load())


def default_cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "floating-multibody" / "hydro"


def database(hull: StowedHull, settings: Settings, *, cache_dir=None, progress: bool = True,
             model_name: str = "", candidates=()):
    """The dataset for ``hull`` and ``settings``, from the cache or computed (then cached).

    ``candidates``: existing database files (e.g. the one shipped beside the
    model) used instead of a computation when their ``cache_key`` matches.
    Returns ``(dataset, cache_file, from_cache)``.
    """
    cache_dir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    key = cache_key(hull, settings)
    cached = cache_dir / f"{key}.nc"
    if cached.is_file():
        try:
            ds = read_dataset(cached)
            why = _trusted(ds, key)
        except Exception as exc:  # noqa: BLE001 - empty, truncated, not a database
            why = f"it cannot be read as a database ({type(exc).__name__})"
        if why is None:
            return ds, cached, True
        print(f"note: cached database {cached} not used: {why}; computing it again",
              file=sys.stderr)
    for cand in candidates:
        cand = Path(cand)
        if cand.is_file():
            try:
                ds = read_dataset(cand)
            except Exception:  # not a database: ignore it, compute
                continue
            if _trusted(ds, key, require_checksum=False) is None:
                write_dataset(ds, cached)
                return ds, cached, True
    ds = compute_dataset(hull, settings, progress=progress, model_name=model_name)
    write_dataset(ds, cached)
    return ds, cached, False


# --------------------------------------------------------------------------- checks (no Capytaine)

DOF_LABEL = ("sway", "heave", "roll")
ENTRIES = ((0, 0), (1, 1), (2, 2), (0, 2), (1, 2), (0, 1))


def _entry_name(i, j):
    return DOF_LABEL[i] if i == j else f"{DOF_LABEL[i]}-{DOF_LABEL[j]}"


def stiffness_comparison(model: Model, db) -> list[dict]:
    """Our hydrostatic stiffness (finite differences of the exact hydrostatics) against Capytaine's.

    Both about the database's reference point, whole stowed system (total
    mass, system COM). Diagonal entries relative to themselves, couplings
    relative to ``sqrt(C_ii C_jj)``.
    """
    from hmm_core.hydrodynamics.database import hydrostatic_stiffness

    ours = hydrostatic_stiffness(model, db.reference)
    cpt_c = 0.5 * (db.C + db.C.T)
    rows = []
    for i, j in ((1, 1), (2, 2), (1, 2)):
        scale = abs(ours[i, j]) if i == j else np.sqrt(abs(ours[i, i] * ours[j, j]))
        rows.append({"entry": _entry_name(i, j), "ours": float(ours[i, j]),
                     "capytaine": float(cpt_c[i, j]),
                     "rel_diff": float(abs(ours[i, j] - cpt_c[i, j]) / scale)})
    return rows


def convergence_table(coarse, fine) -> list[dict]:
    """Mesh convergence: the coarse database against the fine one, on the coarse grid.

    Per entry: ``max_ω |ΔA_ij| / max_ω |A_ij|`` (fine mesh's maximum), the same
    for B, and ``|ΔA∞_ij| / max_ω |A_ij|``; per dof ``max_ω |ΔF_i| / max_ω |F_i|``.
    Couplings are normalised by ``sqrt(max|X_ii| max|X_jj|)`` (a coupling that
    vanishes by symmetry has no maximum of its own to compare with).
    """
    idx = [int(np.argmin(np.abs(fine.omega - w))) for w in coarse.omega]
    if np.max(np.abs(fine.omega[idx] - coarse.omega)) > 1e-9:
        raise InputError(coarse.source, "omega", "a grid contained in the fine database's grid")
    rows = []
    for i, j in ENTRIES:
        row = {"entry": _entry_name(i, j)}
        for name, Xf, Xc in (("A", fine.A[idx], coarse.A), ("B", fine.B[idx], coarse.B)):
            peak = np.max(np.abs(Xf), axis=0)
            scale = peak[i, j] if i == j else np.sqrt(peak[i, i] * peak[j, j])
            row[f"d{name}"] = float(np.max(np.abs(Xf[:, i, j] - Xc[:, i, j])) / scale)
            if name == "A":
                row["dA_inf"] = float(abs(fine.A_inf[i, j] - coarse.A_inf[i, j]) / scale)
        rows.append(row)
    for i in range(3):
        peak = np.max(np.abs(fine.F[idx, i]))
        rows.append({"entry": f"F {DOF_LABEL[i]}",
                     "dF": float(np.max(np.abs(fine.F[idx, i] - coarse.F[:, i])) / peak)})
    return rows


def eq25_table(model: Model, db, periods=(3.0, 4.0, 5.0)) -> list[dict]:
    """Eq. 25's roll torque amplitude against the BEM roll excitation, per wave period.

    Eq. 25: ``D g GM α0`` with ``α0 = π H / λ``, ``λ = g τ² / (2π)``; BEM:
    ``|F_roll(ω)| H / 2``. The ratio BEM / Eq. 25 does not depend on H. The
    roll moment is taken about the system COM G (where a force has no roll
    arm; the long-wave limit of the Froude–Krylov moment about G is exactly
    Eq. 25's) and about the database's reference point (base COM).
    """
    eq = solve_equilibrium(model)
    D, g = model.total_mass, model.environment.g
    at_g = db.at_point(db.system_com)
    rows = []
    for tau in periods:
        w = 2.0 * np.pi / tau
        lam = g * tau**2 / (2.0 * np.pi)
        per_h = D * g * eq.GM * np.pi / lam            # Eq. 25 amplitude per metre of H
        _, _, F_g = at_g.interp(w)
        _, _, F_p = db.interp(w)
        k = int(np.argmin(np.abs(db.omega - w)))
        fk_g = np.interp(w, db.omega, np.abs(at_g.F_FK[:, 2]))
        rows.append({"period": tau, "omega": w, "wavelength": lam,
                     "eq25_per_H": per_h, "bem_G_per_H": abs(F_g[2]) / 2.0,
                     "ratio_G": abs(F_g[2]) / 2.0 / per_h,
                     "ratio_FK_G": fk_g / 2.0 / per_h,
                     "ratio_ref": abs(F_p[2]) / 2.0 / per_h,
                     "phase_G_deg": float(np.degrees(np.angle(F_g[2]))),
                     "grid_omega": float(db.omega[k])})
    return rows


def radiation_fit(db, *, t_max: float = 30.0, dt: float = 0.02, tail_power: int = 3,
                  tolerance: float | None = None):
    """Kernel K(t) of the database (symmetrised B), its state-space fit and Ogilvie's check.

    Returns ``(t, K, fit, ogilvie)`` where ``ogilvie[i, j]`` is
    ``max_ω |A_KK − A_BEM| / max_ω |A_BEM|`` (couplings by ``sqrt`` of the
    diagonal maxima), ``A_KK = A∞ − (1/ω) ∫ K sin ωt dt``.
    """
    from hmm_core.hydrodynamics import radiation

    Bs = 0.5 * (db.B + np.transpose(db.B, (0, 2, 1)))
    t = radiation.time_grid(t_max, dt)
    K = radiation.kernel(db.omega, Bs, t, tail_power)
    kw = {} if tolerance is None else {"tolerance": tolerance}
    fit = radiation.fit_state_space(t, K, fit_dt=0.1, **kw)
    A_sym = 0.5 * (db.A_inf + db.A_inf.T)
    A_kk = radiation.added_mass_from_kernel(t, K, A_sym, db.omega)
    A_bem = 0.5 * (db.A + np.transpose(db.A, (0, 2, 1)))
    peak = np.max(np.abs(A_bem), axis=0)
    og = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            scale = peak[i, j] if i == j else np.sqrt(peak[i, i] * peak[j, j])
            og[i, j] = np.max(np.abs(A_kk[:, i, j] - A_bem[:, i, j])) / scale
    return t, K, fit, og, A_kk


# --------------------------------------------------------------------------- report

def _md_table(rows, columns, formats):
    head = "| " + " | ".join(columns) + " |\n|" + "---|" * len(columns) + "\n"
    body = ""
    for r in rows:
        body += "| " + " | ".join(fmt.format(r[c]) if c in r else "–"
                                  for c, fmt in zip(columns, formats)) + " |\n"
    return head + body


def _savefig(fig, path):
    from validation.output.files import write_atomic

    def w(fh):
        fig.savefig(fh, format="png", dpi=110, bbox_inches="tight")

    write_atomic(path, w, mode="wb")


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_coefficients(db, path, coarse=None):
    plt = _plt()
    fig, ax = plt.subplots(3, 3, figsize=(13, 9), sharex=True, layout="constrained")
    units_a = ("kg", "kg", "kg m²")
    for c, (i, j) in enumerate(((0, 0), (1, 1), (2, 2))):
        ax[0, c].plot(db.omega, db.A[:, i, j], label=f"{db.mesh_size:g} m")
        ax[0, c].axhline(db.A_inf[i, j], ls=":", c="k", label="A∞")
        ax[1, c].plot(db.omega, db.B[:, i, j], label=f"{db.mesh_size:g} m")
        ax[2, c].plot(db.omega, np.abs(db.F[:, i]), label="|F| (FK + diffraction)")
        ax[2, c].plot(db.omega, np.abs(db.F_FK[:, i]), ls="--", label="|F_FK|")
        if coarse is not None:
            ax[0, c].plot(coarse.omega, coarse.A[:, i, j], ls="--", label=f"{coarse.mesh_size:g} m")
            ax[1, c].plot(coarse.omega, coarse.B[:, i, j], ls="--", label=f"{coarse.mesh_size:g} m")
        ax[0, c].set_title(f"{DOF_LABEL[i]}: A ({units_a[c]})")
        ax[1, c].set_title(f"{DOF_LABEL[i]}: B")
        ax[2, c].set_title(f"{DOF_LABEL[i]}: excitation per m of wave amplitude")
        ax[2, c].set_xlabel("ω (rad/s)")
        for r in range(3):
            ax[r, c].grid(alpha=0.3)
            ax[r, c].legend(fontsize=7)
    fig.suptitle("Base hull, stowed: Capytaine coefficients about the base COM")
    _savefig(fig, path)
    plt.close(fig)


def plot_convergence(coarse, fine, path):
    plt = _plt()
    fig, ax = plt.subplots(2, 4, figsize=(15, 6.5), sharex=True, layout="constrained")
    for c, (i, j) in enumerate(((0, 0), (1, 1), (2, 2), (0, 2))):
        for r, (name, get) in enumerate((("A", lambda d: d.A), ("B", lambda d: d.B))):
            a = ax[r, c]
            a.plot(fine.omega, get(fine)[:, i, j], label=f"fine {fine.mesh_size:g} m")
            a.plot(coarse.omega, get(coarse)[:, i, j], ls="--", label=f"coarse {coarse.mesh_size:g} m")
            a.set_title(f"{name} {_entry_name(i, j)}")
            a.grid(alpha=0.3)
            a.legend(fontsize=7)
        ax[1, c].set_xlabel("ω (rad/s)")
    fig.suptitle("Mesh convergence: panel size halved")
    _savefig(fig, path)
    plt.close(fig)


def plot_rao(periods, X, path, X_damped=None):
    plt = _plt()
    fig, ax = plt.subplots(1, 3, figsize=(14, 4), layout="constrained")
    scale = (1.0, 1.0, 180.0 / np.pi)
    units = ("m/m", "m/m", "deg/m")
    for i in range(3):
        ax[i].plot(periods, np.abs(X[:, i]) * scale[i], label="potential flow (A, B from BEM)")
        if X_damped is not None:
            ax[i].plot(periods, np.abs(X_damped[:, i]) * scale[i], ls="--",
                       label="+ the model's linear damping")
        ax[i].set_title(f"{DOF_LABEL[i]} RAO ({units[i]} of wave amplitude)")
        if i == 2:
            ax[i].set_yscale("log")
        ax[i].set_xlabel("wave period (s)")
        ax[i].grid(alpha=0.3)
        ax[i].legend(fontsize=7)
    fig.suptitle("Stowed system in beam seas: linear RAO about the base COM")
    _savefig(fig, path)
    plt.close(fig)


def plot_eq25(model, db, path, rows):
    plt = _plt()
    periods = np.linspace(2.0 * np.pi / db.omega[-1] * 1.0001, 12.0, 300)
    periods = periods[2 * np.pi / periods >= db.omega[0]]
    ratio = eq25_table(model, db, periods)
    fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
    ax.plot(periods, [r["ratio_G"] for r in ratio], label="BEM (FK + diffraction) about G")
    ax.plot(periods, [r["ratio_FK_G"] for r in ratio], ls="--", label="Froude–Krylov only, about G")
    ax.plot(periods, [r["ratio_ref"] for r in ratio], ls=":", label="BEM about the base COM")
    ax.plot([r["period"] for r in rows], [r["ratio_G"] for r in rows], "o", c="C0",
            label="the paper's periods")
    ax.axhline(1.0, c="k", lw=0.8)
    ax.set_xlabel("wave period τ (s)")
    ax.set_ylabel("|F_roll| (H/2) / (D g GM π H/λ)")
    ax.set_xlim(2.0, 12.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Roll excitation: BEM against the paper's Eq. 25")
    _savefig(fig, path)
    plt.close(fig)


def plot_kernel(db, t, K, fit, A_kk, path):
    plt = _plt()
    Kf = fit.kernel(t)
    fig, ax = plt.subplots(2, 4, figsize=(15, 6.5), layout="constrained")
    for c, (i, j) in enumerate(((0, 0), (1, 1), (2, 2), (0, 2))):
        a = ax[0, c]
        a.plot(t, K[:, i, j], label="K(t) from B(ω)")
        a.plot(t, Kf[:, i, j], ls="--", label="state-space fit")
        a.set_xlim(0, 15)
        a.set_title(f"K {_entry_name(i, j)}")
        a.set_xlabel("t (s)")
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
        b = ax[1, c]
        b.plot(db.omega, 0.5 * (db.A[:, i, j] + db.A[:, j, i]), label="A(ω) BEM")
        b.plot(db.omega, A_kk[:, i, j], ls="--", label="A∞ − (1/ω)∫K sin ωt")
        b.set_xlabel("ω (rad/s)")
        b.set_title(f"A {_entry_name(i, j)}: Ogilvie")
        b.grid(alpha=0.3)
        b.legend(fontsize=7)
    fig.suptitle(f"Radiation memory kernel and its fit (order {fit.order})")
    _savefig(fig, path)
    plt.close(fig)


def _kernel_section(fit, og) -> str:
    md = [f"Total order {fit.order} (a coupling entry's block serves both of its entries, "
          f"so it counts twice); bound: max over t of the fit's error ≤ {fit.tolerance:.1%} of "
          "each entry's peak.\n\n| entry | order | peak of K | max error / peak | Ogilvie: "
          "max ΔA / max A |\n|---|---|---|---|---|\n"]
    for e in fit.entries:
        if e.i <= e.j:
            md.append(f"| {_entry_name(e.i, e.j)} | {e.order} | {e.peak:.4g} | "
                      f"{e.error / e.peak:.4f} | {og[e.i, e.j]:.4f} |\n")
    for (i, j), pk in sorted(fit.negligible.items()):
        if i <= j:
            md.append(f"| {_entry_name(i, j)} | – (negligible) | {pk:.3g} | – | – |\n")
    ev = np.linalg.eigvals(fit.A)
    md.append(f"\nLargest real part of the fit's eigenvalues: {ev.real.max():.4g} 1/s. "
              "Figure: `hydro_kernel.png`.\n")
    return "".join(md)


def frequency_domain_report(model: Model, db, out_dir, coarse=None) -> str:
    """Write the checks' tables (Markdown, CSV) and figures into ``out_dir``; return the Markdown."""
    import pandas as pd

    from hmm_core.hydrodynamics.database import (hydrostatic_stiffness, model_damping_matrix, natural_periods,
                                rao, rigid_body_mass_matrix)
    from validation.output.files import write_csv_atomic, write_text_atomic

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    M = rigid_body_mass_matrix(model, db.reference)
    C = hydrostatic_stiffness(model, db.reference)
    Bv = model_damping_matrix(model, db.reference)
    md = [f"# Frequency-domain checks: {Path(model.source).name}\n",
          f"Database: `{Path(db.source).name}` (mesh {db.mesh_size:g} m, "
          f"{db.attrs.get('nb_faces_hull', '?')} hull + {db.attrs.get('nb_faces_lid', '?')} lid "
          f"panels, ω = {db.omega[0]:g} … {db.omega[-1]:g} rad/s in {len(db.omega)} "
          f"frequencies and ∞, reference point (x, y) = ({db.reference[0]:.4f}, "
          f"{db.reference[1]:.4f}) m, {db.attrs.get('seconds_per_frequency', float('nan')):.2f} s "
          "per frequency).\n"]
    # A_inf
    md.append("## Infinite-frequency added mass A∞ (about the reference point)\n")
    md.append("| | sway | heave | roll |\n|---|---|---|---|\n" + "".join(
        f"| {DOF_LABEL[i]} | " + " | ".join(f"{db.A_inf[i, j]:.1f}" for j in range(3)) + " |\n"
        for i in range(3)))
    md.append("\nUnits kg, kg·m (couplings), kg·m² (roll). Rigid-body mass matrix M of the "
              "stowed system about the same point: " + ", ".join(
                  f"M[{_entry_name(i, j)}] = {M[i, j]:.1f}" for i, j in ((0, 0), (2, 2), (0, 2)))
              + ".\n")
    # stiffness
    st = stiffness_comparison(model, db)
    md.append("\n## Hydrostatic stiffness: ours (finite differences) against Capytaine\n")
    md.append(_md_table(st, ["entry", "ours", "capytaine", "rel_diff"],
                        ["{}", "{:.6g}", "{:.6g}", "{:.2e}"]))
    wet = db.attrs.get("other_wet_hulls", "")
    if wet:
        md.append(f"\nThe hulls of {wet} are wet in the stowed state: ours includes them, "
                  "Capytaine's (base hull only) does not, and neither does the BEM excitation.\n")
    # natural periods
    md.append("\n## Natural periods (undamped, coupled sway–heave–roll)\n")
    try:
        nat = natural_periods(db, M, C)
    except InputError as exc:
        md.append(f"Not available: {exc}\n")
    else:
        md.append("| mode | no added mass (s) | with A∞ (s) | with A(ω) (s) | mode shape (sway, "
                  "heave, roll) |\n|---|---|---|---|---|\n")
        for name in ("heave", "roll"):
            r = nat[name]
            md.append(f"| {name} | {r['dry']:.3f} | {r['A_inf']:.3f} | {r['A_omega']:.3f} | "
                      + ", ".join(f"{v:+.3f}" for v in r["shape"]) + " |\n")
    # RAO
    lo, hi = 2.0 * np.pi / db.omega[-1], 2.0 * np.pi / db.omega[0]
    periods = np.linspace(max(3.0, lo), min(12.0, hi), 181)
    X = rao(db, M, C, 2.0 * np.pi / periods)
    Xd = rao(db, M, C, 2.0 * np.pi / periods, extra_damping=Bv)
    frame = pd.DataFrame({"period": periods, "omega": 2.0 * np.pi / periods,
                          **{f"{d}_abs": np.abs(X[:, i]) for i, d in enumerate(DOF_LABEL)},
                          **{f"{d}_phase_deg": np.degrees(np.angle(X[:, i]))
                             for i, d in enumerate(DOF_LABEL)},
                          **{f"{d}_abs_damped": np.abs(Xd[:, i]) for i, d in enumerate(DOF_LABEL)}})
    write_csv_atomic(frame, out / "rao.csv")
    plot_rao(periods, X, out / "hydro_rao.png", Xd)
    sel = [T for T in (3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 12.0) if lo <= T <= hi]
    Xs = rao(db, M, C, 2.0 * np.pi / np.array(sel))
    md.append("\n## Linear RAO (potential flow), per metre of wave amplitude\n")
    md.append("| period (s) | sway (m/m) | heave (m/m) | roll (deg/m) |\n|---|---|---|---|\n")
    for T, x in zip(sel, Xs):
        md.append(f"| {T:g} | {abs(x[0]):.4f} | {abs(x[1]):.4f} | {np.degrees(abs(x[2])):.3f} |\n")
    md.append("\nFigure: `hydro_rao.png` (dashed: with the model's linear damping of the "
              "wetted hulls added); table: `rao.csv`.\n")
    # Eq. 25
    e25 = eq25_table(model, db, [T for T in (3.0, 4.0, 5.0) if lo <= T <= hi])
    md.append("\n## Eq. 25 against the BEM roll excitation\n")
    md.append(_md_table(e25, ["period", "wavelength", "eq25_per_H", "bem_G_per_H", "ratio_G",
                              "ratio_FK_G", "ratio_ref", "phase_G_deg"],
                        ["{:g}", "{:.2f}", "{:.1f}", "{:.1f}", "{:.3f}", "{:.3f}", "{:.3f}",
                         "{:.1f}"]))
    md.append("\nAmplitudes in N·m per metre of wave height H. `ratio_G`: BEM (FK + "
              "diffraction) about the system COM G over Eq. 25; `ratio_FK_G`: Froude–Krylov "
              "only; `ratio_ref`: BEM about the base COM. Figure: `hydro_eq25.png`.\n")
    plot_eq25(model, db, out / "hydro_eq25.png", e25)
    # kernel
    md.append("\n## Radiation memory kernel and state-space fit\n")
    try:
        t, K, fit, og, A_kk = radiation_fit(db)
    except ValueError as exc:
        md.append(f"Not available: {exc}.\n")
        fit = None
    if fit is not None:
        md.append(_kernel_section(fit, og))
        plot_kernel(db, t, K, fit, A_kk, out / "hydro_kernel.png")
    plot_coefficients(db, out / "hydro_coefficients.png", coarse)
    if coarse is not None:
        conv = convergence_table(coarse, db)
        md.append(f"\n## Mesh convergence: {coarse.mesh_size:g} m against {db.mesh_size:g} m\n")
        md.append(f"On the coarse grid (ω ≤ {coarse.omega[-1]:g} rad/s) and at ω = ∞.\n\n")
        md.append(_md_table(conv, ["entry", "dA", "dB", "dA_inf", "dF"],
                            ["{}", "{:.4f}", "{:.4f}", "{:.4f}", "{:.4f}"]))
        plot_convergence(coarse, db, out / "hydro_convergence.png")
        md.append("\nFigure: `hydro_convergence.png`.\n")
    text = "".join(md)
    write_text_atomic(out / "report.md", _keep_time_domain_section(out / "report.md", text, db))
    return text


#: the markers of the time-domain section of report.md (validation/hydro_timedomain.py
#: writes it; frequency_domain_report keeps it when it is of the same database)
TD_BEGIN = "<!-- time-domain section: validation/hydro_timedomain.py, database {key} -->"
TD_END = "<!-- end of the time-domain section -->"


def split_time_domain_section(text: str):
    """``(text without the time-domain section, the section with its markers or None, its
    database key or None)``."""
    start = text.find(TD_BEGIN.split("{")[0].rsplit(", database", 1)[0])
    if start < 0:
        return text, None, None
    end = text.find(TD_END, start)
    end = len(text) if end < 0 else end + len(TD_END)
    first = text[start:text.find("\n", start)]
    key = first.split("database ", 1)[1].rsplit(" -->", 1)[0] if "database " in first else None
    rest = text[:start].rstrip("\n") + "\n" + text[end:].lstrip("\n")
    return rest, text[start:end], key


def merge_time_domain_section(text: str, section: str, key: str) -> str:
    """``text`` (report.md) with its time-domain section replaced by ``section`` (or
    ``section`` appended), between the markers, for the database of cache key ``key``."""
    head = split_time_domain_section(text)[0].rstrip("\n")
    return f"{head}\n\n{TD_BEGIN.format(key=key)}\n{section.rstrip()}\n{TD_END}\n"


def _keep_time_domain_section(path, text: str, db) -> str:
    """``text`` followed by the time-domain section of the report.md being replaced when that
    section is of the same database (its cache key); one of another database is dropped,
    with a note."""
    path = Path(path)
    if not path.exists():
        return text
    _, section, key = split_time_domain_section(path.read_text())
    if section is None:
        return text
    if key != str(db.attrs.get("cache_key", Path(db.source).name)):
        print(f"note: {path}: its time-domain section was of another database ({key}); "
              "dropped: rerun validation/hydro_timedomain.py --report", file=sys.stderr)
        return text
    return text.rstrip("\n") + "\n\n" + section.rstrip("\n") + (
        "" if section.endswith(TD_END) else "\n" + TD_END) + "\n"


# --------------------------------------------------------------------------- command line

def _positive(name):
    def parse(text):
        try:
            v = float(text)
        except ValueError:
            raise InputError(name, name, "a number", text) from None
        if not np.isfinite(v) or v <= 0.0:
            raise InputError(name, name, "a positive finite number", text)
        return v
    return parse


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        raise InputError("<command line>", "arguments", message)


MAX_PANELS = 20000


def checked_grid(limit: float, mesh_size: float, omega_max, omega_step: float,
                 source: str) -> float:
    """The grid's top frequency: ``omega_max`` checked against the mesh's ``limit`` (the
    shortest wavelength spans :data:`PANELS_PER_WAVELENGTH` panel radii) and two grid steps,
    or (None) the highest the mesh resolves. One-line :class:`InputError` otherwise."""
    if omega_max is None:
        grid = frequency_grid(omega_step, min(DEFAULT_OMEGA_MAX, limit))
        omega_max = grid[-1] if grid else omega_step
    elif omega_max > limit * (1 + 1e-9):
        raise InputError(source, "--omega-max",
                         f"at most {limit:.3f} rad/s for mesh size {mesh_size:g} m (the shortest "
                         f"wavelength must span {PANELS_PER_WAVELENGTH:g} panel radii)", omega_max)
    if omega_max < 2 * omega_step:
        raise InputError(source, "--omega-max", f"at least two grid steps ({2 * omega_step:g} "
                         "rad/s)", omega_max)
    return omega_max


def check_irregular(irr: float, omega_max: float, lid: bool, source: str) -> None:
    """Refuse a grid within :data:`IRREGULAR_MARGIN` of the first irregular frequency."""
    if irr < IRREGULAR_MARGIN * omega_max:
        raise InputError(source, "--omega-max",
                         f"at most {irr / IRREGULAR_MARGIN:.3f} rad/s: the first irregular frequency "
                         f"is about {irr:.3f} rad/s" + ("" if lid else " (try with the lid)"),
                         omega_max)


def check_panels(n_faces: int, mesh_size: float, source: str) -> None:
    """Refuse a mesh of more than :data:`MAX_PANELS` panels (dense BEM matrices)."""
    if n_faces > MAX_PANELS:
        raise InputError(source, "--mesh-size", f"a panel size giving at most {MAX_PANELS} panels "
                         f"(dense BEM matrices; this one gives {n_faces})", mesh_size)


def settings_for(hull: StowedHull, mesh_size: float, omega_max=None,
                 omega_step: float = DEFAULT_OMEGA_STEP, water_depth: float = float("inf"),
                 lid: bool = True, source: str = "<command line>") -> Settings:
    """Checked settings: the grid capped by the mesh (wavelength ≥ 8 panel radii)."""
    omega_max = checked_grid(omega_limit(hull, mesh_size, hull.g), mesh_size, omega_max,
                             omega_step, source)
    check_irregular(first_irregular_frequency(hull, lid, mesh_size), omega_max, lid, source)
    n_faces = 2 * (len(prism_faces(hull.section, hull.length, mesh_size, half=True,
                                   lid_depth=lid_depth(hull, mesh_size) if lid else None))
                   + (len(lid_faces(hull.section, hull.length, mesh_size, lid_depth(hull, mesh_size),
                                    half=True)) if lid else 0))
    check_panels(n_faces, mesh_size, source)
    return Settings(mesh_size=mesh_size, omegas=frequency_grid(omega_step, omega_max),
                    water_depth=water_depth, lid=lid)


def parser(prog: str = "validation/hydro.py", description: str | None = None) -> argparse.ArgumentParser:
    """The command line's options (shared with validation/hydro_multi.py, which adds its own)."""
    p = _Parser(prog=prog, description=description or __doc__.split("\n\n")[0])
    p.add_argument("model", help="model TOML file")
    p.add_argument("--mesh-size", type=_positive("--mesh-size"), default=DEFAULT_MESH,
                   help=f"panel size, m (default {DEFAULT_MESH})")
    p.add_argument("--omega-max", type=_positive("--omega-max"), default=None,
                   help=f"highest finite frequency, rad/s (default {DEFAULT_OMEGA_MAX:g}, or "
                        "less when the mesh cannot resolve it)")
    p.add_argument("--omega-step", type=_positive("--omega-step"), default=DEFAULT_OMEGA_STEP,
                   help=f"frequency step up to {OMEGA_SWITCH:g} rad/s, twice that above, rad/s "
                        f"(default {DEFAULT_OMEGA_STEP})")
    p.add_argument("--water-depth", type=_positive("--water-depth"), default=float("inf"),
                   help="water depth, m (default: deep water)")
    p.add_argument("--no-lid", action="store_true",
                   help="no interior lid (irregular frequencies are then not removed)")
    p.add_argument("--out", default=None,
                   help="database file to write (default results/hydro/<model>.hydro.nc)")
    p.add_argument("--cache", default=None, help=f"cache folder (default {default_cache_dir()})")
    p.add_argument("--report", default=None,
                   help="folder for the checks' tables and figures (default: print only)")
    p.add_argument("--convergence", default=None, metavar="PATH",
                   help="also compute the database at twice the panel size, write it to PATH "
                        "and report the mesh convergence")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def main(argv=None) -> int:
    p = parser()
    try:
        args = p.parse_args(argv)
        path = Path(args.model)
        if not path.is_file():
            raise InputError(path, "<file>", "an existing model TOML file", "not found")
        model = load_model(path)
        hull = stowed_hull(model)
        settings = settings_for(hull, args.mesh_size, args.omega_max, args.omega_step,
                                args.water_depth, not args.no_lid)
        coarse_settings = None
        if args.convergence:
            coarse_settings = settings_for(hull, 2.0 * args.mesh_size, None, args.omega_step,
                                           args.water_depth, not args.no_lid)
        _cpt()
        folder = _report_folder(args.report, argv)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return _closing(folder, lambda: _compute(args, path, model, hull, settings,
                                             coarse_settings))


def _report_folder(report, argv):
    """``--report DIR`` as an open :class:`~validation.output.files.OutputFolder` (locked: a second
    run into it is refused), or None. Shared by hydro.py and hydro_timedomain.py (one tool
    name: they write one report.md together), and nothing earlier is removed."""
    from validation.output.files import OutputFolder

    if not report:
        return None
    cmd = list(sys.argv) if argv is None else [sys.argv[0] or "hydro", *argv]
    return OutputFolder(report, "fmb-hydro", cmd, option="--report").open()


def _closing(folder, work) -> int:
    """``work()`` with ``folder`` closed (manifest, lock) on every exit path."""
    try:
        code = work()
        if folder is not None:
            folder.status = "complete"
        return code
    except KeyboardInterrupt:
        if folder is not None:
            folder.status = "interrupted"
        raise
    finally:
        if folder is not None:
            for note in folder.close():
                print(f"note: {note}", file=sys.stderr)


def a_inf_asymmetry(A_inf, names=("sway", "heave", "roll")) -> str:
    """One line on the BEM's asymmetry of A∞ and what the time domain keeps of it.

    The largest ``|A_ij − A_ji|`` relative to ``sqrt(A_ii A_jj)`` (potential flow makes A∞
    symmetric; the BEM only to its discretisation). The time domain
    (``hmm_core/hydrodynamics/cummins.py``) uses the symmetric part ``(A∞ + A∞ᵀ) / 2``: the mean of the
    two entries, none of the difference (docs/hydro.md).
    """
    A = np.asarray(A_inf, dtype=float)
    best = None
    for i in range(3):
        for j in range(i + 1, 3):
            scale = math.sqrt(abs(A[i, i] * A[j, j]))
            rel = abs(A[i, j] - A[j, i]) / scale if scale > 0 else 0.0
            if best is None or rel > best[0]:
                best = (rel, i, j)
    rel, i, j = best
    pair = f"{names[i]}–{names[j]}"
    if rel == 0.0:
        return "A_inf is symmetric; the time domain uses it as it is"
    return (f"A_inf is asymmetric (the BEM's discretisation): the {pair} entries "
            f"{A[i, j]:.1f} and {A[j, i]:.1f} differ by {100 * rel:.2g} % of "
            f"sqrt(A_{names[i]} A_{names[j]}) = {math.sqrt(abs(A[i, i] * A[j, j])):.1f}; the time "
            f"domain keeps the symmetric part, their mean {0.5 * (A[i, j] + A[j, i]):.1f}, "
            "and none of the difference (hmm_core/hydrodynamics/cummins.py)")


def _compute(args, path, model, hull, settings, coarse_settings) -> int:
    from hmm_core.hydrodynamics.database import load_hydro

    if hull.other_wet:
        print(f"note: hulls of {', '.join(hull.other_wet)} are wet in the stowed state; the BEM "
              "solves for the base hull only", file=sys.stderr)
    out = Path(args.out) if args.out else Path("results") / "hydro" / f"{path.stem}.hydro.nc"
    t0 = time.perf_counter()
    shipped = path.with_name(f"{path.stem}.hydro.nc")
    ds, cached, hit = database(hull, settings, cache_dir=args.cache, progress=not args.quiet,
                               model_name=path.stem, candidates=(out, shipped))
    write_dataset(ds, out)
    print(f"{'cached' if hit else 'computed'}: {out} ({out.stat().st_size / 1024:.0f} kB, "
          f"{len(settings.omegas)} frequencies up to {settings.omegas[-1]:g} rad/s and inf, "
          f"mesh {settings.mesh_size:g} m, {ds.attrs['nb_faces_hull']} hull + "
          f"{ds.attrs['nb_faces_lid']} lid panels, {time.perf_counter() - t0:.1f} s; "
          f"cache {cached})")
    db = load_hydro(out)
    coarse = None
    if coarse_settings is not None:
        cds, ccached, chit = database(hull, coarse_settings, cache_dir=args.cache,
                                      progress=not args.quiet, model_name=path.stem,
                                      candidates=(args.convergence,))
        write_dataset(cds, args.convergence)
        coarse = load_hydro(args.convergence)
        print(f"{'cached' if chit else 'computed'}: {args.convergence} (mesh "
              f"{coarse_settings.mesh_size:g} m)")
    np.set_printoptions(precision=1, suppress=True, linewidth=120)
    print("A_inf (sway, heave, roll about the reference point):\n", db.A_inf)
    print(a_inf_asymmetry(db.A_inf))
    if args.report:
        text = frequency_domain_report(model, db, args.report, coarse)
        print(text)
    else:
        for r in stiffness_comparison(model, db):
            print(f"stiffness {r['entry']}: ours {r['ours']:.6g}, capytaine {r['capytaine']:.6g}, "
                  f"rel. diff {r['rel_diff']:.2e}")
        if coarse is not None:
            for r in convergence_table(coarse, db):
                print("convergence", r)
    return 0


if __name__ == "__main__":
    sys.exit(main())
