"""MJCF generation for the planar floating multibody models (engines ``mujoco``, ``mujoco-native``).

Conventions of the generated MJCF (the same as the model's, docs/model.md §1: nothing is rotated):

==========================  ==============================================================
coordinates                 MuJoCo x = model x (right), MuJoCo y = model y (up), z towards
                            the viewer; every hinge axis is ``0 0 1`` (counter-clockwise +)
base                        body ``<base>`` child of the world at the origin, joints
                            ``<base>:x`` (slide 1 0 0), ``<base>:y`` (slide 0 1 0),
                            ``<base>:theta`` (hinge 0 0 1), all at the body frame origin, so
                            ``qpos[0:3] = [x, y, θ]`` of body 1's frame origin and
                            ``qvel[0:3] = [ẋ, ẏ, θ̇]``, ``qacc[0:3]`` the base accelerations
joints                      a body's hinge at ``pos = hinge`` in its parent's frame; joint
                            named after the child body; qpos/dof order = MJCF depth-first
gravity                     ``<option gravity="0 0 0">``: gravity is one of the common loads
                            (docs/model.md §5) and enters through ``xfrc_applied``
contacts                    ``<flag contact="disable"/>`` and every geom ``contype=0
                            conaffinity=0``; geoms are visual only (``inertiafromgeom=false``)
inertia                     explicit ``<inertial pos=com mass diaginertia="I I I">``, ``I`` =
                            the model's in-plane inertia about the COM (only ``Izz`` matters
                            in planar motion; ``Ixx = Iyy = Izz`` keeps the triangle
                            inequality)
massless bodies             (mass = inertia = 0) MuJoCo rejects them. A massless body with
                            massive descendants has no MuJoCo body: its hinge is copied into
                            every nearest massive descendant (named ``<link>@<child>``, placed
                            at the link's hinge point, listed before the child's own hinge).
                            Each copy has its own dof, all copies follow the same prescribed
                            angle, and the link's joint torque is the sum of the copies'
                            generalized forces. A massless body without massive descendants
                            is dropped (its torque is computed from its own loads)
armature                    a body that carries several hinges (its own and copies) has a
                            hinge block that can be singular (four hinges, or two at one
                            point); each of its hinges gets ``armature`` = the body's inertia
                            about that hinge, which keeps MuJoCo's forward dynamics regular.
                            The engines subtract it exactly (like the point-mass inertia)
point masses                (mass > 0, inertia = 0, or an inertia below ``POINT_MASS_EPS · mass``)
                            get ``Izz = POINT_MASS_EPS · mass``; the engine subtracts the
                            added, constant rotational inertia exactly
==========================  ==============================================================

A mass-free body with inertia (``mass = 0 < inertia``) cannot be represented and is an error.

CLI::

    python -m engines.mujoco.mjcf models/paper_4body.toml -o models/paper_4body.xml
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

#: kg·m² per kg: the rotational inertia given to a point mass (mass > 0, inertia = 0)
POINT_MASS_EPS = 1.0e-6

#: default time step written into the file (s); the engines set the scenario's ``dt``
DEFAULT_TIMESTEP = 0.005


class MJCFError(ValueError):
    """A model the MJCF generator cannot represent exactly."""


@dataclass
class MJJoint:
    """One MuJoCo hinge: the model joint it realises and its anchor in the MuJoCo body frame."""

    name: str
    model_joint: int          # index of the model body whose joint this is
    pos: np.ndarray           # (2,) m, anchor in the MuJoCo body's frame
    armature: float = 0.0     # kg·m², only on bodies with several hinges (see the docstring)


@dataclass
class MJBody:
    """One MuJoCo body = one massive model body."""

    model_index: int
    name: str
    parent: int               # model index of the MuJoCo parent body, -1 for the world
    pos: np.ndarray           # (2,) m, frame origin in the MuJoCo parent's frame at qpos = 0
    joints: list[MJJoint]     # hinges (the base's slides are implicit)
    mass: float
    com: np.ndarray
    izz: float                # as written to the file (kg·m²)
    izz_extra: float = 0.0    # part of ``izz`` that is not physical (point masses, tiny inertias)


@dataclass
class Layout:
    """How a model maps onto MuJoCo bodies and joints.

    bodies  : MuJoCo bodies in MJCF (depth-first) order; ``bodies[0]`` is the base
    merged  : massless model bodies with massive descendants (their hinges are copied)
    dropped : massless model bodies without massive descendants (not in the MJCF)
    """

    bodies: list[MJBody]
    merged: list[int] = field(default_factory=list)
    dropped: list[int] = field(default_factory=list)

    def base_joint_names(self) -> tuple[str, str, str]:
        b = self.bodies[0].name
        return f"{b}:x", f"{b}:y", f"{b}:theta"


def _massless(body) -> bool:
    return body.mass == 0.0 and body.inertia == 0.0


def layout(model) -> Layout:
    """Map ``model`` (hmm_core.problem.model.Model) onto MuJoCo bodies (see the module docstring)."""
    bodies = model.bodies
    n = model.n
    for b in bodies:
        if b.mass == 0.0 and b.inertia > 0.0:
            raise MJCFError(f"body {b.name!r}: mass 0 with inertia {b.inertia:g} kg m^2 cannot be "
                            "represented in MuJoCo (give it a mass, or make it massless)")
    if _massless(bodies[0]):
        raise MJCFError(f"base body {bodies[0].name!r}: the mujoco engines need a base with mass")
    children = [[] for _ in range(n)]
    for b in bodies[1:]:
        children[b.parent].append(b.index)
    heavy_below = [False] * n            # a massive body strictly below
    for k in range(n - 1, -1, -1):
        heavy_below[k] = any((not _massless(bodies[c])) or heavy_below[c] for c in children[k])
    merged = [k for k in range(1, n) if _massless(bodies[k]) and heavy_below[k]]
    dropped = [k for k in range(1, n) if _massless(bodies[k]) and not heavy_below[k]]

    def mj_body(k: int) -> MJBody:
        b = bodies[k]
        # chain of massless ancestors between the nearest massive ancestor and k
        chain = [k]
        p = b.parent
        while p > 0 and _massless(bodies[p]):
            chain.insert(0, p)
            p = bodies[p].parent
        hinges = [np.asarray(bodies[j].hinge, float) for j in chain]
        pos = np.zeros(2)
        for h in hinges:
            pos = pos + h
        # MuJoCo needs a rotational inertia well above mjMINVAL: a point mass, or an inertia
        # below POINT_MASS_EPS · mass, gets that much; the extra is subtracted exactly
        izz = max(float(b.inertia), POINT_MASS_EPS * float(b.mass))
        extra = izz - float(b.inertia)
        com = np.asarray(b.com, float)
        joints = []
        for i, j in enumerate(chain):
            anchor = np.zeros(2)
            for h in hinges[i + 1:]:
                anchor = anchor - h
            name = bodies[j].name if j == k else f"{bodies[j].name}@{b.name}"
            # several hinges on one body: its hinge block can be singular (more than three, or
            # two at one point); an armature of the body's inertia about the hinge keeps
            # MuJoCo's forward dynamics regular, and the engines subtract it exactly
            arm = (izz + float(b.mass) * float(np.sum((com - anchor) ** 2))
                   if len(chain) > 1 else 0.0)
            joints.append(MJJoint(name, j, anchor, arm))
        return MJBody(k, b.name, p if k else -1, pos if k else np.zeros(2), joints if k else [],
                      float(b.mass), np.asarray(b.com, float), izz, extra)

    out = []

    def visit(k: int):
        out.append(mj_body(k))
        stack = list(children[k])
        heavy = []
        while stack:                       # nearest massive descendants, in model order
            c = stack.pop(0)
            if _massless(bodies[c]):
                stack = children[c] + stack
            else:
                heavy.append(c)
        for c in sorted(heavy):
            visit(c)

    visit(0)
    lay = Layout(out, merged, dropped)
    names = list(lay.base_joint_names()) + [j.name for mb in out for j in mb.joints]
    if len(set(names)) != len(names):
        raise MJCFError("joint names clash: " + ", ".join(sorted({x for x in names
                                                                   if names.count(x) > 1})))
    return lay


def _f(v) -> str:
    """Shortest round-trip text of a float (``2.52``, ``27000``, ``1e-06``)."""
    v = float(v)
    if v == 0.0:
        return "0"
    s = repr(v)
    return s[:-2] if s.endswith(".0") else s


def _v(*vals) -> str:
    return " ".join(_f(x) for x in vals)


def _triangulate(poly) -> list[tuple[int, int, int]]:
    """Ear-clipping triangulation of a simple counter-clockwise polygon (vertex indices)."""
    p = np.asarray(poly, float)
    idx = list(range(len(p)))
    tris = []

    def cross(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    guard = 0
    while len(idx) > 3 and guard < 10 * len(p) ** 2:
        guard += 1
        m = len(idx)
        for i in range(m):
            a, b, c = idx[i - 1], idx[i], idx[(i + 1) % m]
            if cross(p[a], p[b], p[c]) <= 0.0:
                continue                   # reflex or flat corner
            if any(cross(p[a], p[b], p[o]) >= 0 and cross(p[b], p[c], p[o]) >= 0
                   and cross(p[c], p[a], p[o]) >= 0 for o in idx if o not in (a, b, c)):
                continue                   # another vertex inside the ear
            tris.append((a, b, c))
            idx.pop(i)
            break
        else:
            break
    if len(idx) == 3:
        tris.append(tuple(idx))
    return tris


#: the most vertices of a hull's visual mesh (the geoms are visual only: a hull of many
#: vertices is drawn with its collinear vertices dropped, then every n-th vertex kept, so that
#: MuJoCo's mesh processing and the ear-clipping stay quick; the physics never sees the mesh)
MAX_VISUAL_VERTICES = 256


def visual_polygon(hull) -> np.ndarray:
    """The hull polygon as drawn (:data:`MAX_VISUAL_VERTICES`): the polygon itself when it
    is small, else without its collinear vertices and, if still too many, every n-th one."""
    p = np.asarray(hull, float)
    if len(p) <= MAX_VISUAL_VERTICES:
        return p
    prev, nxt = np.roll(p, 1, axis=0), np.roll(p, -1, axis=0)
    cross = ((p[:, 0] - prev[:, 0]) * (nxt[:, 1] - p[:, 1])
             - (p[:, 1] - prev[:, 1]) * (nxt[:, 0] - p[:, 0]))
    scale = np.abs(p).max() or 1.0
    q = p[np.abs(cross) > 1e-12 * scale * scale]
    if len(q) < 3:
        q = p
    if len(q) > MAX_VISUAL_VERTICES:
        q = q[np.linspace(0, len(q), MAX_VISUAL_VERTICES, endpoint=False).astype(int)]
    return q


def _hull_mesh(hull, length: float) -> tuple[str, str]:
    """Vertices and faces of the hull polygon (as drawn, :func:`visual_polygon`) extruded to
    ``z ∈ [−length/2, length/2]``."""
    p = visual_polygon(hull)
    k = len(p)
    h = 0.5 * length
    verts = [(x, y, -h) for x, y in p] + [(x, y, h) for x, y in p]
    faces = []
    for a, b, c in _triangulate(p):
        faces.append((a + k, b + k, c + k))      # front cap, normal +z
        faces.append((a, c, b))                  # back cap, normal −z
    for i in range(k):
        j = (i + 1) % k
        faces.append((i, j, j + k))              # side, normal outwards (right of the edge)
        faces.append((i, j + k, i + k))
    vtext = "  ".join(_v(*v) for v in verts)
    ftext = "  ".join(" ".join(str(i) for i in f) for f in faces)
    return vtext, ftext


def mjcf_from_model(model, timestep: float = DEFAULT_TIMESTEP) -> str:
    """The MJCF text of ``model`` (hmm_core.problem.model.Model); deterministic for a given model."""
    lay = layout(model)
    bodies = model.bodies
    src = Path(model.source).name
    lines = [
        f"<!-- Generated by engines/mujoco/mjcf.py from {src}; do not edit by hand:",
        f"     python -m engines.mujoco.mjcf {src} -o <this file>",
        "     Planar model, axes as docs/model.md §1: x right, y up, z towards the viewer.",
        "     Gravity is 0 here: it is one of the common loads, applied through xfrc_applied.",
        "     Geoms are visual only (no contacts, no mass). Massless bodies have no MuJoCo body:",
        "     their hinges are copied into their massive children (joint link@child). -->",
        f"<mujoco model={quoteattr(model.name)}>",
        '  <compiler inertiafromgeom="false" autolimits="true"/>',
        f'  <option timestep="{_f(timestep)}" integrator="RK4" gravity="0 0 0">',
        '    <flag contact="disable"/>',
        "  </option>",
    ]
    meshes = [mb for mb in lay.bodies if bodies[mb.model_index].hull is not None]
    if meshes:
        lines.append("  <asset>")
        for mb in meshes:
            b = bodies[mb.model_index]
            vtext, ftext = _hull_mesh(b.hull, b.length)
            lines.append(f"    <mesh name={quoteattr('hull:' + b.name)} vertex=\"{vtext}\" "
                         f"face=\"{ftext}\"/>")
        lines.append("  </asset>")
    lines.append("  <worldbody>")
    kids: dict[int, list[MJBody]] = {}
    for mb in lay.bodies[1:]:
        kids.setdefault(mb.parent, []).append(mb)
    bx, by, bt = lay.base_joint_names()

    def emit(mb: MJBody, depth: int):
        ind = "  " * depth
        b = bodies[mb.model_index]
        lines.append(f"{ind}<body name={quoteattr(mb.name)} pos=\"{_v(mb.pos[0], mb.pos[1], 0)}\">")
        if mb.model_index == 0:
            lines.append(f'{ind}  <joint name={quoteattr(bx)} type="slide" axis="1 0 0"/>')
            lines.append(f'{ind}  <joint name={quoteattr(by)} type="slide" axis="0 1 0"/>')
            lines.append(f'{ind}  <joint name={quoteattr(bt)} type="hinge" axis="0 0 1"/>')
        for j in mb.joints:
            pos = "" if not j.pos.any() else f' pos="{_v(j.pos[0], j.pos[1], 0)}"'
            arm = "" if j.armature == 0.0 else f' armature="{_f(j.armature)}"'
            lines.append(f'{ind}  <joint name={quoteattr(j.name)} type="hinge"{pos}{arm} '
                         'axis="0 0 1"/>')
        lines.append(f'{ind}  <inertial pos="{_v(mb.com[0], mb.com[1], 0)}" mass="{_f(mb.mass)}" '
                     f'diaginertia="{_v(mb.izz, mb.izz, mb.izz)}"/>')
        if b.hull is not None:
            lines.append(f"{ind}  <geom name={quoteattr('hull:' + b.name)} type=\"mesh\" "
                         f"mesh={quoteattr('hull:' + b.name)} contype=\"0\" conaffinity=\"0\" "
                         f"rgba=\"0.6 0.65 0.75 1\"/>")
        for c in kids.get(mb.model_index, []):
            emit(c, depth + 1)
        lines.append(f"{ind}</body>")

    emit(lay.bodies[0], 2)
    lines += ["  </worldbody>", "</mujoco>", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    from hmm_core.problem.errors import InputError
    from hmm_core.problem.model import load_model

    ap = argparse.ArgumentParser(prog="python -m engines.mujoco.mjcf",
                                 description="Write the MJCF of a model TOML file.")
    ap.add_argument("model", help="model TOML file (docs/model.md §3)")
    ap.add_argument("-o", "--output", help="output .xml file (default: standard output)")
    ap.add_argument("--timestep", type=float, default=DEFAULT_TIMESTEP,
                    help=f"<option timestep> in s (default {DEFAULT_TIMESTEP})")
    args = ap.parse_args(argv)
    try:
        text = mjcf_from_model(load_model(args.model), timestep=args.timestep)
    except (InputError, MJCFError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.output:
        Path(args.output).write_text(text, encoding="utf-8")
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
