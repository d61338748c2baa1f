"""Hypothesis strategies: random floating trees and scenarios that exercise every feature.

A drawn case is a :class:`Case`: a :class:`~hmm_core.problem.model.Model` built in code
(so it goes through the same validation as a file) whose bodies are listed in
a random parent-first order (generally not depth-first), and the scenario
data (a dict, as ``tomllib`` would give it) with custom stages on random
joints, a random profile and every load on: waves, mean and fluctuating wind.

The trees are drawn so that they float upright whatever else is drawn:

* the base is a box hull ``W × H`` (3–6 m × 1–1.8 m, length 5–15 m) whose
  stowed draft is 30–50 % of ``H`` and whose COM is low (25–45 % of ``H``);
* every other body together carries at most 20 % of the mass, within a few
  metres of the base;
* a body is a massive link (mass and inertia), a massless link (mass = inertia
  = 0: chains of them, hubs with several children and leaves all occur) or a
  point mass (mass > 0, inertia 0); any body but the base may carry a small
  rectangular hull (a massless link with a hull included), above or in the water.

Hypothesis shrinks towards one body, few stages and the first parent-first
order. ``Case.relisted(order)`` gives the same physical case with the bodies
listed in another order (for the order-independence checks).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from hypothesis import strategies as st

from hmm_core import System
from hmm_core.problem.errors import InputError
from hmm_core.problem.model import Body, Environment, Model
from hmm_core.problem.scenario import load_scenario_data

RHO = 1025.0


def _f(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@dataclass
class Case:
    """A generated model (bodies in ``listing`` order) and its scenario data."""

    model: Model
    scenario: dict
    kinds: tuple          # per body (listing order): "base", "massive", "massless", "point"

    def system(self) -> System:
        return System(self.model, load_scenario_data(self.scenario, self.model, "generated"))

    def relisted(self, order) -> "Case":
        return Case(self.model.relisted(order), self.scenario,
                    tuple(self.kinds[k] for k in order))

    def features(self) -> list[str]:
        """The corner cases this case contains (for ``hypothesis.event`` statistics)."""
        m, kinds = self.model, self.kinds
        out = [f"{m.n} bodies"]
        massless = [b.index for b in m.bodies if kinds[b.index] == "massless"]
        if not m.is_depth_first:
            out.append("listed not depth-first")
        if any(m.bodies[k].parent in massless for k in massless):
            out.append("massless chain")
        if any(len(m.children(k)) >= 2 for k in massless):
            out.append("massless hub")
        if any(not m.children(k) for k in massless):
            out.append("massless leaf")
        if any(m.bodies[k].hull is not None for k in massless):
            out.append("massless link with a hull")
        if "point" in kinds:
            out.append("point mass")
        return out

    def describe(self) -> str:
        m = self.model
        rows = [f"{b.index}:{b.name}<-{b.parent} {self.kinds[b.index]} hull={b.hull is not None}"
                for b in m.bodies]
        return "; ".join(rows)


@st.composite
def parent_first_orders(draw, parents):
    """A random listing of a tree (``parents[k]`` of node ``k``, node 0 the root) in which
    every parent comes before its children; returns the node order."""
    n = len(parents)
    placed = [0]
    avail = [k for k in range(1, n) if parents[k] == 0]
    while avail:
        k = avail.pop(draw(st.integers(0, len(avail) - 1)))
        placed.append(k)
        avail += [c for c in range(1, n) if parents[c] == k]
    return placed


@st.composite
def cases(draw, max_bodies: int = 10, min_bodies: int = 1) -> Case:
    """A floating tree of ``min_bodies``–``max_bodies`` bodies and an all-loads scenario."""
    n = draw(st.integers(min_bodies, max_bodies))
    W, H, L = draw(_f(3.0, 6.0)), draw(_f(1.0, 1.8)), draw(_f(5.0, 15.0))
    m_total = RHO * L * W * H * draw(_f(0.3, 0.5))
    # the tree in generation order: node k's parent is an earlier node
    parents = [-1] + [draw(st.integers(0, k - 1)) for k in range(1, n)]
    kinds = ["base"] + [draw(st.sampled_from(["massive", "massive", "massless", "point"]))
                        for _ in range(1, n)]
    weights = [draw(_f(0.1, 1.0)) if kd in ("massive", "point") else 0.0 for kd in kinds]
    share = draw(st.one_of(st.just(0.0), _f(0.01, 0.2))) * m_total
    wsum = sum(weights)
    nodes = []
    for k in range(n):
        if k == 0:
            mass_others = share if wsum > 0 else 0.0
            mass = m_total - mass_others
            com = [draw(_f(-0.1, 0.1)) * W, draw(_f(0.25, 0.45)) * H]
            inertia = mass * (W * W + H * H) / 12.0 * draw(_f(0.5, 1.5))
            hull = [[-W / 2, 0.0], [W / 2, 0.0], [W / 2, H], [-W / 2, H]]
            damping = [draw(_f(0.0, 1e4)), draw(_f(0.0, 5e4)), draw(_f(0.0, 2e4))]
            nodes.append(dict(name="base", parent=-1, hinge=[0.0, 0.0], mass=mass, com=com,
                              inertia=inertia, hull=hull, length=L, damping=damping))
            continue
        p = parents[k]
        if p == 0:
            hinge = [draw(_f(-0.5, 0.5)) * W, draw(_f(0.5, 1.0)) * H + draw(_f(0.0, 0.5))]
        else:
            hinge = [draw(_f(-2.0, 2.0)), draw(_f(-0.3, 0.8))]
        kind = kinds[k]
        mass = share * weights[k] / wsum if kind in ("massive", "point") else 0.0
        com = [draw(_f(-1.5, 1.5)), draw(_f(-0.2, 0.5))] if mass > 0 else [0.0, 0.0]
        inertia = mass * draw(_f(0.3, 1.5)) ** 2 if kind == "massive" else 0.0
        hull = length = None
        damping = [0.0, 0.0, 0.0]
        if draw(st.booleans()):
            w, t = draw(_f(0.5, 3.0)), draw(_f(0.1, 0.6))
            x0, y0 = draw(_f(-1.0, 0.0)) * w, draw(_f(-0.5, 0.0)) * t
            hull = [[x0, y0], [x0 + w, y0], [x0 + w, y0 + t], [x0, y0 + t]]
            length = draw(_f(2.0, 15.0))
            damping = [draw(_f(0.0, 5e3)), draw(_f(0.0, 1e4)), draw(_f(0.0, 3e3))]
        nodes.append(dict(name=f"b{k}", parent=p, hinge=hinge, mass=mass, com=com,
                          inertia=inertia, hull=hull, length=length, damping=damping))
    order = draw(parent_first_orders(parents))
    pos = {k: j for j, k in enumerate(order)}
    bodies = []
    for j, k in enumerate(order):
        d = nodes[k]
        bodies.append(Body(name=d["name"], index=j, parent=-1 if k == 0 else pos[d["parent"]],
                           hinge=np.array(d["hinge"]), mass=d["mass"], com=np.array(d["com"]),
                           inertia=d["inertia"],
                           hull=None if d["hull"] is None else np.array(d["hull"]),
                           length=0.0 if d["length"] is None else d["length"],
                           damping=np.array(d["damping"])))
    model = Model(tuple(bodies), Environment(), "generated")
    return Case(model, draw(scenarios(model)), tuple(kinds[k] for k in order))


@st.composite
def scenarios(draw, model: Model) -> dict:
    """Scenario data for ``model``: custom stages (a joint may have several), every load on.

    A stage lasts 0.5–1.5 s (at least 100 steps of dt = 0.005 s). Native stepping
    (mujoco-native) integrates the joints too, so its RK4 stages see the joints off their
    schedule by about ``dt² q̈``; its difference from the common RK4 grows like
    ``(dt / stage)⁴`` and passes the native tier (1e-6 of range) for stages of this length
    (found: a 0.25 s stage of 68° gave 3.8e-6 in sway).
    """
    stages = []
    for b in model.bodies[1:]:
        for _ in range(draw(st.integers(0, 2))):
            start = draw(_f(0.0, 1.5))
            stages.append({"joint": b.name, "start": start,
                           "end": start + draw(_f(0.5, 1.5)),
                           "delta_deg": draw(_f(-120.0, 120.0))})
    t_end = max([s["end"] for s in stages], default=0.0) + 0.5
    data = {"name": "generated", "t_end": t_end, "dt": 0.005, "output_dt": 0.05,
            "waves": {"height": draw(_f(0.1, 1.0)), "period": draw(_f(2.0, 8.0)),
                      "excitation": draw(st.sampled_from(["eq25", "eq25-shared"]))},
            "wind": {"mean_speed": draw(_f(-20.0, 20.0)), "shielding": draw(st.booleans()),
                     "fluctuating": {"v10": draw(_f(10.0, 30.0)), "order": draw(st.integers(2, 4)),
                                     "seed": draw(st.integers(0, 2 ** 16))}}}
    if stages:
        data["spreading"] = {"form": "custom",
                             "profile": draw(st.sampled_from(["quintic", "cycloidal"])),
                             "stage": stages}
    return data


def build_system(case: Case):
    """The case's System, or ``None`` when it has no floating equilibrium (the draws make
    that rare; the caller rejects the example)."""
    try:
        return case.system()
    except InputError:
        return None


@st.composite
def states(draw, system: System):
    """A time within the scenario and a base state near the stowed equilibrium (joints in motion
    at most times): ``(t, base_state)``."""
    t = draw(_f(0.0, system.scenario.t_end))
    y = system.initial_base_state.copy()
    y[0] += draw(_f(-0.5, 0.5))
    y[1] += draw(_f(-0.2, 0.2))
    y[2] += draw(_f(-0.2, 0.2))
    y[3:] = [draw(_f(-0.5, 0.5)), draw(_f(-0.3, 0.3)), draw(_f(-0.2, 0.2))]
    return t, y
