"""The multibody model: bodies, tree, hulls and environment (docs/model.md, docs/inputs.md).

A model is read from a TOML file by :func:`load_model` or built in code as
``Model(bodies, environment)``; either way :class:`Model` validates it once
(:func:`check_model`) and offers the tree's topology. Every bad input is an
:class:`~hmm_core.problem.errors.InputError` naming the file and the key.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path

import numpy as np

from hmm_core.problem.errors import MODEL_IN_CODE, InputError
from hmm_core.problem.geometry import MAX_HULL_VERTICES, area_centroid, is_simple
from hmm_core.problem.tomlio import Table, read_toml, suggest


@dataclass(frozen=True)
class Environment:
    """Physical constants. ``g`` in m/s², densities in kg/m³."""

    g: float = 9.81
    rho_water: float = 1025.0
    rho_air: float = 1.225


#: What a body name may look like: it names joints in scenarios and bodies in the generated
#: MuJoCo and Pinocchio models, whose own generated names use ``:`` and ``@`` (never in a name).
NAME_PATTERN = re.compile(r"[A-Za-z][A-Za-z0-9_.-]{0,63}")

#: Names an engine keeps for itself: MuJoCo's world body (``world``), Pinocchio's root joint
#: (``universe``). A body of that name would clash in the generated model: refused.
RESERVED_NAMES = {"world": "MuJoCo's world body", "universe": "Pinocchio's root joint"}


#: The smallest mass a body may have (kg), unless it is a massless link (mass 0): lighter
#: bodies are input errors, not physics (and MuJoCo cannot represent them).
MIN_MASS = 1e-6


def _frozen(a, shape=None) -> np.ndarray:
    """A read-only float64 copy of ``a`` (the model is immutable)."""
    out = np.array(a, dtype=np.float64)
    if shape is not None and out.shape != shape:
        raise ValueError(f"expected shape {shape}, got {out.shape}")
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class Body:
    """One rigid body, all vectors in its own frame (m, kg, kg·m²).

    ``index`` is 0-based and equals the body's position in the model (body 1
    of the paper is index 0); ``parent`` is the parent's index (``-1`` for the
    base); ``hinge`` the joint point in the parent's frame. ``hull`` is a
    ``(k, 2)`` counter-clockwise polygon or ``None``; ``length`` its
    out-of-plane length; ``damping`` is ``[c_x, c_y, c_theta]`` in N·s/m,
    N·s/m, N·m·s/rad. Arrays are read-only float64 copies.
    """

    name: str
    index: int
    parent: int
    hinge: np.ndarray
    mass: float
    com: np.ndarray
    inertia: float
    hull: np.ndarray | None = None
    length: float = 0.0
    damping: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "hinge", _frozen(self.hinge))
        set_(self, "com", _frozen(self.com))
        set_(self, "damping", _frozen(self.damping))
        if self.hull is not None:
            set_(self, "hull", _frozen(self.hull))
        set_(self, "mass", float(self.mass))
        set_(self, "inertia", float(self.inertia))
        set_(self, "length", float(self.length))

    @property
    def massless(self) -> bool:
        """True for a massless link (mass 0 and inertia 0)."""
        return self.mass == 0.0 and self.inertia == 0.0

    @property
    def hull_area(self) -> float:
        """Area of the hull polygon (m²), 0 without a hull."""
        return 0.0 if self.hull is None else area_centroid(self.hull)[0]


@dataclass(frozen=True, eq=False)
class Model:
    """A validated, immutable tree of bodies; ``bodies[0]`` is the floating base.

    Whether read from a file (:func:`load_model`) or built in code, the tree
    is checked once, here: ``bodies[i].index == i``, the base (index 0) has
    no parent and every other body's parent comes before it in the list
    (so there is one root and no cycle). The listing need not be depth-first
    (``base, deck2, link3, deck4 on link3, flap5 on deck2`` is legal); the
    topology every engine needs is offered here: :attr:`parents`,
    :meth:`children`, :meth:`subtree`, :attr:`depth_first`. Body and joint
    numbering everywhere (outputs ``M2…Mn``, ``q2…qn``) is the listing order.

    Raises :class:`~hmm_core.problem.errors.InputError` (file = ``source``, key =
    ``body[i].…``) for a model that is not a valid tree or cannot be
    simulated (see :func:`check_model`).
    """

    bodies: tuple
    environment: Environment = Environment()
    source: str = MODEL_IN_CODE
    #: the ``[hydrodynamics]`` table (``hmm_core.hydrodynamics.cummins.HydroSpec``), None without
    hydrodynamics: object = None

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "bodies", tuple(self.bodies))
        set_(self, "source", str(self.source))
        check_model(self, self.source)
        n = len(self.bodies)
        parents = tuple(b.parent for b in self.bodies)
        kids = [[] for _ in range(n)]
        for b in self.bodies[1:]:
            kids[b.parent].append(b.index)
        children = tuple(tuple(k) for k in kids)
        order = []
        stack = [0]
        while stack:                     # pre-order, children in listing order
            k = stack.pop()
            order.append(k)
            stack.extend(reversed(children[k]))
        subtrees = [None] * n
        for k in reversed(range(n)):     # children come after their parent
            sub = [k]
            for c in children[k]:
                sub.extend(subtrees[c])
            subtrees[k] = tuple(sorted(sub))
        set_(self, "parents", parents)
        set_(self, "_children", children)
        set_(self, "depth_first", tuple(order))
        set_(self, "_subtrees", tuple(subtrees))

    @property
    def n(self) -> int:
        return len(self.bodies)

    @property
    def names(self) -> list[str]:
        return [b.name for b in self.bodies]

    @property
    def total_mass(self) -> float:
        return float(sum(b.mass for b in self.bodies))

    def index_of(self, name: str) -> int:
        return self.names.index(name)

    def children(self, i: int) -> tuple:
        """Indices of the bodies whose parent is ``i``, in listing order."""
        return self._children[i]

    def subtree(self, i: int) -> list:
        """Indices of body ``i`` and all its descendants, in listing order."""
        return list(self._subtrees[i])

    @property
    def is_depth_first(self) -> bool:
        """True when the listing order is the depth-first (pre-order) order."""
        return self.depth_first == tuple(range(self.n))

    def relisted(self, order) -> "Model":
        """The same physical model with its bodies listed in ``order`` (old indices).

        ``order[0]`` must be 0 (the base) and every parent must come before its
        children. Body ``order[j]`` of this model is body ``j`` of the new one,
        so its joint torque is ``M{j+1}`` there. Used to check that results do
        not depend on the listing.
        """
        order = [int(k) for k in order]
        if sorted(order) != list(range(self.n)):
            raise ValueError(f"order must be a permutation of 0..{self.n - 1}, got {order}")
        new_index = {old: j for j, old in enumerate(order)}
        bodies = []
        for j, old in enumerate(order):
            b = self.bodies[old]
            parent = -1 if b.parent < 0 else new_index[b.parent]
            bodies.append(replace(b, index=j, parent=parent))
        return Model(tuple(bodies), self.environment, self.source, self.hydrodynamics)

    @property
    def name(self) -> str:
        return Path(self.source).stem

    @cached_property
    def packed(self):
        """``(body (n, B_SIZE), topo (2n + 1,), hull (K, 2))``: the model as the compiled
        kernels take it (columns in :mod:`hmm_core.compiled.layout`); made once, never written."""
        return _pack(self)

    @property
    def kmax(self) -> int:
        """The largest number of vertices of a hull (0 without hulls)."""
        return max((len(b.hull) for b in self.bodies if b.hull is not None), default=0)


def _pack(model: Model):
    from hmm_core.compiled import layout as L
    from hmm_core.reference.homogeneous import pseudo_inertia

    n = model.n
    g = model.environment.g
    body = np.zeros((n, L.B_SIZE))
    parent = np.zeros(n, dtype=np.int64)
    offsets = np.zeros(n + 1, dtype=np.int64)
    verts = []
    for b in model.bodies:
        i = b.index
        row = body[i]
        row[L.B_HX], row[L.B_HY] = b.hinge
        row[L.B_CX], row[L.B_CY] = b.com
        J4 = pseudo_inertia(b.mass, b.com, b.inertia)
        row[L.B_J:L.B_J + 9] = J4[np.ix_([0, 1, 3], [0, 1, 3])].ravel()
        row[L.B_W] = b.mass * g
        if b.hull is not None:
            row[L.B_LEN] = b.length
            row[L.B_AREA] = b.hull_area
            row[L.B_DMP:L.B_DMP + 3] = b.damping
            verts.append(np.asarray(b.hull, dtype=float))
        parent[i] = b.parent
        offsets[i + 1] = offsets[i] + (0 if b.hull is None else len(b.hull))
    hull = np.ascontiguousarray(np.concatenate(verts) if verts else np.zeros((0, 2)))
    topo = np.concatenate((parent, offsets)).astype(np.int64)
    # writable on purpose: the compiled kernels never write them, and every path (the
    # in-house solver's, the adapters' tables) then hands numba one array type, so each
    # kernel compiles once instead of once per writability
    return body, topo, hull


#: the keys of a model file, per table (docs/inputs.md documents each; a test checks it)
MODEL_KEYS = ("environment", "body", "hydrodynamics")
HYDRODYNAMICS_KEYS = ("database", "added_mass", "radiation", "fit_tolerance", "hulls")
ENVIRONMENT_KEYS = ("g", "rho_water", "rho_air")
BODY_KEYS = ("name", "parent", "hinge", "mass", "com", "inertia", "hull", "length", "damping")


def load_model(path) -> Model:
    """Read and validate a model TOML file (see docs/inputs.md)."""
    path = Path(path)
    root = Table(path, "", read_toml(path), MODEL_KEYS)
    env_t = root.table("environment", keys=ENVIRONMENT_KEYS)
    if env_t is None:
        env = Environment()
    else:
        d = Environment()
        env = Environment(g=env_t.number("g", d.g),
                          rho_water=env_t.number("rho_water", d.rho_water),
                          rho_air=env_t.number("rho_air", d.rho_air))
    tables = root.table_list("body", keys=BODY_KEYS)
    if not tables:
        raise InputError(path, "body", "at least one [[body]] table (the floating base)")
    bodies: list[Body] = []
    names: dict[str, int] = {}
    listed = [t.data.get("name") for t in tables]
    for i, t in enumerate(tables):
        bodies.append(_read_body(t, i, names, listed))
        names[bodies[-1].name] = i
    hydro = None
    ht = root.table("hydrodynamics", keys=HYDRODYNAMICS_KEYS)
    if ht is not None:
        from hmm_core.hydrodynamics.spec import FIT_TOLERANCE, HydroSpec
        from hmm_core.problem.tomlio import check_file

        db = Path(ht.string("database")).expanduser()
        db = db if db.is_absolute() else path.parent / db
        try:
            check_file(db, "a hydrodynamic database (.nc, written by validation/hydro.py)")
        except InputError as exc:
            raise ht.error("database", f"a hydrodynamic database file ({exc.message})",
                           ht.raw("database")) from None
        hulls = None
        if ht.has("hulls"):
            raw = ht.raw("hulls")
            if (not isinstance(raw, list) or not raw or len(set(map(str, raw))) != len(raw)
                    or any(not isinstance(x, str) or x not in names for x in raw)):
                raise ht.error("hulls", "a non-empty list of distinct body names of this model "
                               "(" + ", ".join(names) + ")", raw)
            hulls = tuple(raw)
        hydro = HydroSpec(database=db, added_mass=ht.boolean("added_mass", True),
                          radiation=ht.boolean("radiation", True),
                          fit_tolerance=ht.number("fit_tolerance", FIT_TOLERANCE, min=0.0,
                                                  min_open=True, max=0.5), hulls=hulls)
    return Model(tuple(bodies), env, str(path), hydrodynamics=hydro)


def _read_body(t: Table, i: int, names: dict[str, int], listed=()) -> Body:
    """One ``[[body]]`` table: types and names here, the physics in :func:`check_model`.

    ``names`` maps the earlier bodies' names to their indices; ``listed`` is
    every name in the file (to tell a parent listed too late from a typo).
    """
    name = t.string("name")
    if name in names:
        raise t.error("name", "a name not used by an earlier body", name)
    if i == 0:
        if t.has("parent"):
            raise t.error("parent", "no parent on the first body (it is the floating base)",
                          t.raw("parent"))
        if t.has("hinge"):
            raise t.error("hinge", "no hinge on the first body (it is the floating base)",
                          t.raw("hinge"))
        parent, hinge = -1, np.zeros(2)
    else:
        pname = t.string("parent")
        if pname not in names:
            if pname == name:
                why = " (not the body itself)"
            elif pname in listed:
                why = (f" ({pname!r} comes later: list every parent before its children)")
            else:
                close = suggest(pname, list(names))
                why = (f" (no body is named {pname!r}"
                       + (f"; did you mean {close!r}?)" if close else ")"))
            raise t.error("parent", "the name of a body earlier in the file" + why, pname)
        parent = names[pname]
        hinge = np.array(t.vector("hinge", 2))
    mass = t.number("mass", min=0.0)
    inertia = t.number("inertia", min=0.0)
    if mass > 0.0:
        com = np.array(t.vector("com", 2))
    else:
        com = np.array(t.vector("com", 2, [0.0, 0.0]))
    hull = None
    length = 0.0
    if t.has("hull"):
        hull = np.array(t.points("hull"))
        length = t.number("length", min=0.0, min_open=True)
    elif t.has("length"):
        raise t.error("length", "a hull for the length to apply to (no hull on this body)",
                      t.raw("length"))
    if t.has("damping"):
        if hull is None:
            raise t.error("damping", "a hull (damping acts on the submerged hull; none given)",
                          t.raw("damping"))
        damping = np.array(t.vector("damping", 3, nonneg=True))
    else:
        damping = np.zeros(3)
    return Body(name=name, index=i, parent=parent, hinge=hinge, mass=mass, com=com,
                inertia=inertia, hull=hull, length=length, damping=damping)


#: the largest |coordinate| of a hinge, COM or hull point (m): beyond it the numbers are a unit
#: slip (and the runaway limit of a run is 10 km)
MAX_COORDINATE = 1e4
#: ``(low, high)`` of the model's values (low exclusive for g and rho_water); docs/inputs.md
#: (mass and inertia: 0, the smallest positive value, the largest)
MODEL_RANGES = {
    "mass": (0.0, MIN_MASS, 1e10),  # kg
    "inertia": (0.0, 0.0, 1e16),    # kg m^2
    "length": (0.0, 1e4),         # m (> 0)
    "damping": (0.0, 1e12),       # N s/m, N s/m, N m s/rad
    "g": (0.01, 100.0),           # m/s^2 (>= 0.01: the Moon's 1.6, Ceres' 0.28 fit)
    "rho_water": (0.0, 1e5),      # kg/m^3 (> 0)
    "rho_air": (0.0, 1e3),        # kg/m^3
}
_UNITS = {"g": "m/s^2", "rho_water": "kg/m^3", "rho_air": "kg/m^3"}
_RANGE_NOTE = " (physical range, docs/inputs.md)"


def _finite(x) -> bool:
    return bool(np.all(np.isfinite(x)))


def check_model(model: Model, path=MODEL_IN_CODE) -> None:
    """Every check of a model, whether it comes from a file or from code.

    The tree: ``bodies[i].index == i``, unique names of the form
    :data:`NAME_PATTERN`, the base first without a parent, every other
    parent earlier in the list. Each body: finite values, ``mass`` 0 or at
    least :data:`MIN_MASS`,
    ``inertia ≥ 0``, not ``mass = 0`` with ``inertia > 0`` (no such body
    exists), a simple counter-clockwise hull with ``length > 0``, damping
    ``≥ 0`` only on a hull. Physical ranges (:data:`MAX_COORDINATE`,
    :data:`MODEL_RANGES`): coordinates within ±10 km, the environment's
    constants, the largest masses, inertias, lengths and damping. The whole:
    the base has mass and inertia (it carries the free coordinates of the
    system), and some body has a hull. Raises :class:`InputError` naming
    ``path`` and the key.
    """
    env = model.environment
    if not isinstance(env, Environment):
        raise InputError(path, "environment", "a hmm_core.problem.model.Environment", type(env).__name__)
    for attr in ("g", "rho_water", "rho_air"):
        v = getattr(env, attr)
        lo, hi = MODEL_RANGES[attr]
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        if not ok or not ((v > lo if attr == "rho_water" else v >= lo) and v <= hi):
            raise InputError(path, f"environment.{attr}", ("a number > " if attr == "rho_water"
                             else "a number >= ") + f"{lo:g} and <= {hi:g} ({_UNITS[attr]})", v)
    bodies = model.bodies
    if not bodies:
        raise InputError(path, "body", "at least one body (the floating base)")
    seen = set()
    for i, b in enumerate(bodies):
        key = f"body[{i}]"
        if not isinstance(b, Body):
            raise InputError(path, key, "a hmm_core.problem.model.Body", type(b).__name__)
        if b.index != i:
            raise InputError(path, f"{key}.index", f"the body's position in the list ({i})",
                             b.index)
        if not isinstance(b.name, str) or not NAME_PATTERN.fullmatch(b.name):
            raise InputError(path, f"{key}.name", "a name of 1 to 64 letters, digits, '_', '-' "
                             "or '.', starting with a letter", b.name)
        if b.name in RESERVED_NAMES:
            raise InputError(path, f"{key}.name", "a name other than "
                             + ", ".join(f"{n!r} ({w})" for n, w in RESERVED_NAMES.items())
                             + ": an engine keeps it for itself", b.name)
        if b.name in seen:
            raise InputError(path, f"{key}.name", "a name not used by an earlier body", b.name)
        seen.add(b.name)
        if i == 0:
            if b.parent != -1:
                raise InputError(path, f"{key}.parent", "no parent (-1): the first body is the "
                                 "floating base", b.parent)
        elif not (isinstance(b.parent, (int, np.integer)) and 0 <= b.parent < i):
            raise InputError(path, f"{key}.parent", f"the index of an earlier body (0 to {i - 1}):"
                             " parents come before their children", b.parent)
        for attr, shape in (("hinge", (2,)), ("com", (2,)), ("damping", (3,))):
            v = getattr(b, attr)
            if v.shape != shape or not _finite(v):
                raise InputError(path, f"{key}.{attr}", f"{shape[0]} finite numbers", v.tolist())
        for attr in ("hinge", "com"):
            v = getattr(b, attr)
            if np.max(np.abs(v)) > MAX_COORDINATE:
                raise InputError(path, f"{key}.{attr}", f"coordinates within +-{MAX_COORDINATE:g} m"
                                 + _RANGE_NOTE, v.tolist())
        for attr in ("mass", "inertia"):
            v = getattr(b, attr)
            if not (math.isfinite(v) and v >= 0.0):
                raise InputError(path, f"{key}.{attr}", "a finite number >= 0", v)
            lo, hi = MODEL_RANGES[attr][1], MODEL_RANGES[attr][2]
            if v > hi:
                raise InputError(path, f"{key}.{attr}", f"a number <= {hi:g}" + _RANGE_NOTE, v)
            if 0.0 < v < lo:
                raise InputError(path, f"{key}.{attr}", f"0 (a massless link) or at least {lo:g} "
                                 "kg (lighter bodies are data errors, and MuJoCo cannot hold "
                                 "them)", v)
        if i == 0 and not (b.mass > 0.0 and b.inertia > 0.0):   # before the massless-link rule
            bad = "mass" if not b.mass > 0.0 else "inertia"
            raise InputError(path, f"{key}.{bad}", "a floating base with mass > 0 and inertia > 0 "
                             "(it carries the system's free coordinates)", getattr(b, bad))
        if b.mass == 0.0 and b.inertia > 0.0:
            raise InputError(path, f"{key}.inertia", "0 for a body of mass 0 (a massless link has "
                             "neither mass nor inertia)", b.inertia)
        if b.hull is None:
            if b.damping.any():
                raise InputError(path, f"{key}.damping", "a hull (damping acts on the submerged "
                                 "hull; none given)", b.damping.tolist())
        else:
            h = b.hull
            pts = h.tolist()
            if h.ndim != 2 or h.shape[1] != 2 or len(h) < 3 or not _finite(h):
                raise InputError(path, f"{key}.hull", "a list of at least 3 [x, y] points (m)", pts)
            if len(h) > MAX_HULL_VERTICES:
                raise InputError(path, f"{key}.hull", f"at most {MAX_HULL_VERTICES} vertices "
                                 "(the stated limit of the polygon checks)", f"{len(h)} vertices")
            if not is_simple(h):
                raise InputError(path, f"{key}.hull", "a simple polygon (edges must not cross, "
                                 "vertices must not repeat)", pts)
            a = area_centroid(h)[0]
            if a == 0.0 or not math.isfinite(a):
                raise InputError(path, f"{key}.hull", "a polygon whose area is a finite number "
                                 f"> 0 m^2 (it came out {a:.6g} m^2)", pts)
            if not a > 0.0:
                raise InputError(path, f"{key}.hull", "vertices in counter-clockwise order (the "
                                 f"area came out {a:.6g} m^2)", pts)
            if np.max(np.abs(h)) > MAX_COORDINATE:
                raise InputError(path, f"{key}.hull", f"coordinates within +-{MAX_COORDINATE:g} m"
                                 + _RANGE_NOTE, pts)
            if not (math.isfinite(b.length) and b.length > 0.0):
                raise InputError(path, f"{key}.length", "a number > 0 (m, out of plane)", b.length)
            if b.length > MODEL_RANGES["length"][1]:
                raise InputError(path, f"{key}.length", f"a number <= "
                                 f"{MODEL_RANGES['length'][1]:g} m" + _RANGE_NOTE, b.length)
            if np.any(b.damping < 0.0):
                raise InputError(path, f"{key}.damping", "3 finite numbers >= 0", b.damping.tolist())
            if np.any(b.damping > MODEL_RANGES["damping"][1]):
                raise InputError(path, f"{key}.damping", f"3 numbers <= "
                                 f"{MODEL_RANGES['damping'][1]:g}" + _RANGE_NOTE,
                                 b.damping.tolist())
    base = bodies[0]
    if not (base.mass > 0.0 and base.inertia > 0.0):
        raise InputError(path, "body[0].mass" if base.mass <= 0.0 else "body[0].inertia",
                         "a floating base with mass > 0 and inertia > 0 (it carries the system's "
                         "free coordinates)", base.mass if base.mass <= 0.0 else base.inertia)
    if not any(b.hull is not None for b in bodies):
        raise InputError(path, "body[*].hull", "at least one body with a hull (nothing would float)")
