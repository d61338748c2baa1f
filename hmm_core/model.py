"""The multibody model: bodies, tree, hulls and environment (MODEL.md §2–3).

A model is read from a TOML file by :func:`load_model`; every bad input is an
:class:`~hmm_core.errors.InputError` naming the file and the key.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError
from .geometry import area_centroid, is_simple
from .tomlio import Table, read_toml


@dataclass(frozen=True)
class Environment:
    """Physical constants. ``g`` in m/s², densities in kg/m³."""

    g: float = 9.81
    rho_water: float = 1025.0
    rho_air: float = 1.225


@dataclass
class Body:
    """One rigid body, all vectors in its own frame (m, kg, kg·m²).

    ``index`` is 0-based (body 1 of the paper is index 0); ``parent`` is the
    parent's index (``-1`` for the base); ``hinge`` the joint point in the
    parent's frame. ``hull`` is a ``(k, 2)`` counter-clockwise polygon or
    ``None``; ``length`` its out-of-plane length; ``damping`` is
    ``[c_x, c_y, c_theta]`` in N·s/m, N·s/m, N·m·s/rad.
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

    @property
    def hull_area(self) -> float:
        """Area of the hull polygon (m²), 0 without a hull."""
        return 0.0 if self.hull is None else area_centroid(self.hull)[0]


@dataclass
class Model:
    """A tree of bodies; ``bodies[0]`` is the floating base."""

    bodies: list[Body]
    environment: Environment
    source: str = "<api>"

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

    def subtree(self, i: int) -> list[int]:
        """Indices of body ``i`` and all its descendants."""
        out = [i]
        for b in self.bodies[i + 1:]:
            if b.parent in out:
                out.append(b.index)
        return out

    @property
    def name(self) -> str:
        return Path(self.source).stem


def load_model(path) -> Model:
    """Read and validate a model TOML file (MODEL.md §3)."""
    path = Path(path)
    root = Table(path, "", read_toml(path))
    env_t = root.table("environment")
    if env_t is None:
        env = Environment()
    else:
        env = Environment(
            g=env_t.number("g", 9.81, min=0.0, min_open=True),
            rho_water=env_t.number("rho_water", 1025.0, min=0.0, min_open=True),
            rho_air=env_t.number("rho_air", 1.225, min=0.0),
        )
        env_t.finish()
    tables = root.table_list("body")
    root.finish()
    if not tables:
        raise InputError(path, "body", "at least one [[body]] table (the floating base)")
    bodies: list[Body] = []
    names: dict[str, int] = {}
    for i, t in enumerate(tables):
        bodies.append(_read_body(path, t, i, names))
        names[bodies[-1].name] = i
    model = Model(bodies, env, str(path))
    check_model(model, path)
    return model


def _read_body(path, t: Table, i: int, names: dict[str, int]) -> Body:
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
            raise t.error("parent", "the name of a body earlier in the file"
                          + (" (parents must come before their children)"
                             if pname != name else " (not the body itself)"), pname)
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
        pts = t.points("hull")
        hull = np.array(pts)
        if not is_simple(hull):
            raise t.error("hull", "a simple polygon (edges must not cross, vertices must not repeat)",
                          pts)
        a, _ = area_centroid(hull)
        if a <= 0.0:
            raise t.error("hull", "vertices in counter-clockwise order (the area came out "
                          f"{a:.6g} m^2)", pts)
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
        t.raw("damping", None)
        damping = np.zeros(3)
    t.finish()
    return Body(name=name, index=i, parent=parent, hinge=hinge, mass=mass, com=com,
                inertia=inertia, hull=hull, length=length, damping=damping)


def check_model(model: Model, path="<api>") -> None:
    """Whole-model checks: the dynamics must be solvable and the base must float."""
    if model.total_mass <= 0.0:
        raise InputError(path, "body[*].mass", "a total mass > 0")
    if not any(b.hull is not None for b in model.bodies):
        raise InputError(path, "body[*].hull", "at least one body with a hull (nothing would float)")
