"""Static equilibrium of the stowed system, draft and metacentric height (docs/model.md §5.4, §7)."""
from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from hmm_core.problem.errors import InputError
from hmm_core.problem.geometry import area_centroid, clip_below, transform, waterline_segments
from hmm_core.loads.common import BodyStates, Loads, LoadSwitches
from hmm_core.problem.model import Model


def body_poses(model: Model, base_pose, q=None):
    """World frame origins ``(n, 2)`` and angles ``(n,)`` for base pose ``(x, y, θ)`` and joints ``q``."""
    n = model.n
    q = np.zeros(n) if q is None else q
    origin = np.zeros((n, 2))
    angle = np.zeros(n)
    origin[0] = base_pose[0], base_pose[1]
    angle[0] = base_pose[2]
    for b in model.bodies[1:]:
        p = b.parent
        c, s = np.cos(angle[p]), np.sin(angle[p])
        origin[b.index] = origin[p] + (c * b.hinge[0] - s * b.hinge[1], s * b.hinge[0] + c * b.hinge[1])
        angle[b.index] = angle[p] + q[b.index]
    return origin, angle


def static_states(model: Model, base_pose, q=None) -> BodyStates:
    """Body states at rest in the given pose."""
    origin, angle = body_poses(model, base_pose, q)
    com = np.array([transform(b.com[None, :], origin[b.index], angle[b.index])[0]
                    for b in model.bodies])
    z2 = np.zeros((model.n, 2))
    return BodyStates(origin, angle, com, z2, np.zeros(model.n))


def net_static_load(model: Model, base_pose, q=None):
    """Net vertical force (N) and moment about the world origin (N·m) of gravity and buoyancy."""
    loads = Loads(model, switches=LoadSwitches(damping=False, waves=False, wind=False))
    s = static_states(model, base_pose, q)
    f, tau = loads.evaluate(0.0, s)
    moment = tau.sum() + float(np.sum(s.com[:, 0] * f[:, 1] - s.com[:, 1] * f[:, 0]))
    return float(f[:, 1].sum()), moment, float(f[:, 0].sum())


@dataclass(frozen=True)
class Equilibrium:
    """The stowed static equilibrium.

    y, theta : base frame origin height (m) and angle (rad), with x = 0
    draft    : depth of the deepest hull point below the still-water line (m)
    GM       : metacentric height ``(y_B − y_G) + I_wp / A_sub`` (m)
    y_B, y_G : centroid of all submerged area, system COM height (m)
    A_sub    : total submerged area (m²; hulls of unequal length weighted by
               length / the longest length)
    I_wp     : second moment of the waterline segments about their centroid (m³, same weighting)
    residual_force, residual_moment : net load left at the solution (N, N·m)
    """

    y: float
    theta: float
    draft: float
    GM: float
    y_B: float
    y_G: float
    A_sub: float
    I_wp: float
    residual_force: float
    residual_moment: float


class _NoEquilibrium(Exception):
    """Raised inside the search when it cannot go on (non-finite loads, singular Jacobian)."""


def solve_equilibrium(model: Model, q=None) -> Equilibrium:
    """Find ``(y, θ)`` of the system held with its joints at ``q`` (n,) rad (None: stowed,
    q = 0) with zero net force and moment.

    Raises :class:`InputError` (file = ``model.source``) when the system
    cannot float (its weight exceeds the buoyancy of all hulls submerged) or
    when no equilibrium with ``|roll| < 90°`` is found (it capsizes at rest,
    or the loads cannot be evaluated at these sizes); the message says where
    the search went.
    """
    key = None if q is None or not np.any(np.asarray(q, dtype=float)) else \
        tuple(float(v) for v in q)
    solved = _SOLVED.setdefault(model, {})
    eq = solved.get(key)
    if eq is None:                       # a Model is immutable: solved once, kept while it lives
        with np.errstate(all="ignore"):
            eq = _solve_equilibrium(model, None if key is None else np.array(key))
        solved[key] = eq
    return eq


#: the equilibrium of every live model (a batch of a thousand scenarios of one model solves once)
_SOLVED: "weakref.WeakKeyDictionary[Model, dict]" = weakref.WeakKeyDictionary()


def _solve_equilibrium(model: Model, q=None) -> Equilibrium:
    weight = model.total_mass * model.environment.g
    rho_g = model.environment.rho_water * model.environment.g
    origin, angle = body_poses(model, (0.0, 0.0, 0.0), q)
    hulls = [transform(b.hull, origin[b.index], angle[b.index])
             for b in model.bodies if b.hull is not None]
    lengths = [b.length for b in model.bodies if b.hull is not None]
    max_buoy = rho_g * sum(L * area_centroid(h)[0] for h, L in zip(hulls, lengths))
    if not (math.isfinite(weight) and math.isfinite(max_buoy)):
        raise _no_equilibrium(model, "the weight or the buoyancy of the hulls is not a finite "
                              f"number (weight {weight:.6g} N, buoyancy {max_buoy:.6g} N)")
    if max_buoy < weight:
        raise InputError(model.source, "body[*].mass",
                         f"a system that can float: weight {weight:.6g} N exceeds the largest "
                         f"buoyancy {max_buoy:.6g} N (all hulls submerged)")
    allpts = np.vstack(hulls)
    span = float(np.ptp(allpts[:, 0])) or 1.0
    if not (math.isfinite(span) and np.all(np.isfinite(allpts))):
        raise _no_equilibrium(model, "the hulls' world coordinates are not finite numbers")
    state = {"y0": None, "y": None, "th": 0.0, "f": math.nan, "m": math.nan}

    def load(y, th):
        f, m, _ = net_static_load(model, (0.0, y, th), q)
        if not (math.isfinite(f) and math.isfinite(m)):
            raise _NoEquilibrium("the loads are not finite numbers on the way")
        state.update(y=y, th=th, f=f, m=m)
        return f, m

    def res(u):
        f, m = load(u[0], u[1])
        return [f / weight, m / (weight * span)]

    def attempt(th0):
        # heights of the base origin between "every hull above the water" and "all below"
        wy = np.sin(th0) * allpts[:, 0] + np.cos(th0) * allpts[:, 1]
        lo, hi = -wy.max() - 1.0, -wy.min() + 1.0
        try:
            y0 = optimize.brentq(lambda y: load(y, th0)[0], lo, hi, xtol=1e-14, rtol=1e-15,
                                 maxiter=500)
        except ValueError:                   # no sign change: the weight cannot be balanced
            raise _NoEquilibrium("no draft balances the weight") from None
        if th0 == 0.0:
            state["y0"] = y0
        sol = optimize.root(res, [y0, th0], method="hybr", options={"xtol": 1e-15})
        y, th = (float(v) for v in sol.x)
        # Newton polish with a central-difference Jacobian
        for _ in range(3):
            r = np.array(res([y, th]))
            if np.max(np.abs(r)) < 1e-14:
                break
            h = 1e-7
            Jm = np.column_stack([(np.array(res([y + h * e[0], th + h * e[1]]))
                                   - np.array(res([y - h * e[0], th - h * e[1]]))) / (2 * h)
                                  for e in ((1, 0), (0, 1))])
            try:
                dy, dth = np.linalg.solve(Jm, -r)
            except np.linalg.LinAlgError:
                raise _NoEquilibrium("the equilibrium equations became singular") from None
            if not (math.isfinite(dy) and math.isfinite(dth)):
                raise _NoEquilibrium("the Newton step is not finite")
            y, th = y + dy, th + dth
        th = math.atan2(math.sin(th), math.cos(th))     # the same orientation in (-pi, pi]
        f, m = load(y, th)
        if abs(f) > 1e-8 * weight or abs(m) > 1e-6 * weight * span:
            raise _NoEquilibrium("the search did not converge")
        if abs(th) > np.pi / 2:
            raise _NoEquilibrium("the only equilibrium found is capsized (beyond +-90 deg)")
        return y, th, f, m

    # from upright first (the answer for every model that has one nearby), then from heeled
    # starts, so that "no equilibrium" means none was found from 17 starts within +-80 deg
    first = None
    for th0 in [0.0] + [math.radians(s * d) for d in range(10, 90, 10) for s in (1, -1)]:
        try:
            y, th, f, m = attempt(th0)
            return _describe(model, y, th, f, m, q)
        except _NoEquilibrium as exc:
            if first is None:
                first = (str(exc), dict(state))
    raise _no_equilibrium(model, first[0], first[1], q)


def _no_equilibrium(model: Model, why: str, state=None, q=None) -> InputError:
    """The one-line error of an equilibrium search that failed, saying where it went."""
    where = ""
    if state is not None and state.get("y") is not None:
        start = (f"started upright at y = {state['y0']:.4g} m (weight balanced) and "
                 if state.get("y0") is not None else "")
        th = state["th"]
        roll = math.degrees(math.atan2(math.sin(th), math.cos(th))) if math.isfinite(th) else th
        where = (f"; the search {start}ended at y = {state['y']:.4g} m, roll = "
                 f"{roll:.4g} deg (net force {state['f']:.3g} N, moment "
                 f"{state['m']:.3g} N m)")
    return InputError(model.source, "body[*]", "a floating equilibrium",
                      message=f"no floating equilibrium of the {_held(q)}|roll| < 90 deg, "
                      f"searched from 17 starts): {why}{where}; check the masses,"
                      " COM, hinge and hull coordinates (units: kg, m)")


def _held(q) -> str:
    """How an equilibrium's configuration is named in messages."""
    if q is None or not np.any(q):
        return "stowed system (all joints at 0, "
    return ("system held with its joints at " + ", ".join(f"{math.degrees(v):.4g}" for v in
                                                           q[1:]) + " deg (")


def _describe(model: Model, y: float, th: float, f: float, m: float, q=None) -> Equilibrium:
    s = static_states(model, (0.0, y, th), q)
    mass = np.array([b.mass for b in model.bodies])
    y_G = float(mass @ s.com[:, 1] / mass.sum())
    # Areas and waterline segments are weighted by each hull's length, so hulls
    # of unequal length count by volume; for equal lengths this is exactly
    # docs/model.md's per-metre formula.
    vol, my, deepest, L_ref = 0.0, 0.0, 0.0, 0.0
    segs, seg_len = [], []
    for b in model.bodies:
        if b.hull is None:
            continue
        w = transform(b.hull, s.origin[b.index], s.angle[b.index])
        deepest = min(deepest, float(w[:, 1].min()))
        sub = clip_below(w, 0.0)
        if len(sub):
            a, c = area_centroid(sub)
            if a > 0.0:
                vol += b.length * a
                my += b.length * a * c[1]
                L_ref = max(L_ref, b.length)
        for sg in waterline_segments(w, 0.0):
            segs.append(sg)
            seg_len.append(b.length)
    y_B = my / vol
    seg = np.array(segs, dtype=float).reshape(-1, 2)
    Ls = np.array(seg_len, dtype=float)
    widths = seg[:, 1] - seg[:, 0]
    if np.sum(Ls * widths) > 0.0:
        x_f = float(np.sum(Ls * widths * 0.5 * (seg[:, 0] + seg[:, 1])) / np.sum(Ls * widths))
        # ∫ (x − x_f)² dx over each segment, exactly
        I_len = float(np.sum(Ls * ((seg[:, 1] - x_f) ** 3 - (seg[:, 0] - x_f) ** 3) / 3.0))
    else:                                    # no hull cuts the water line: no waterplane
        I_len = 0.0
    GM = (y_B - y_G) + I_len / vol
    a_sub, I_wp = vol / L_ref, I_len / L_ref
    return Equilibrium(y=y, theta=th, draft=-deepest, GM=GM, y_B=y_B, y_G=y_G, A_sub=a_sub,
                       I_wp=I_wp, residual_force=f, residual_moment=m)
