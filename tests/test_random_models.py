"""Every engine on random models: any tree, any legal listing order, every load on.

The models come from :mod:`strategies`: floating trees of 1–10 bodies listed
parent-first in a random (generally not depth-first) order, with massless
links (chains, hubs, leaves, links carrying a hull), point masses, hulls on
some bodies, random hinges and COMs, random custom stages and profiles,
waves, mean and fluctuating wind; states near the equilibrium at random
times. Checks:

* per call, every pair of engines gives the same base accelerations and joint
  torques to ``PER_CALL`` relative (of the largest entry of the vector);
* the answer does not depend on the listing order: the same model listed in
  another parent-first order gives the same numbers after mapping the joints
  back, in every engine;
* short trajectories of every engine agree to the report's tiers (``exact``
  1e-8, native stepping 1e-6, of each signal's range).

The example counts are fixed and the draws derandomized (``conftest.py``'s
hypothesis profile ``ci``), so CI runs the same cases every time; set
``HYPOTHESIS_PROFILE=deep`` for ten times as many, freshly drawn. The slow tier
(``-m slow``) runs every example; the quick tier (``*_quick``, the end of this file) the
first fifth of them, with the same checks and tolerances.
``hypothesis.target`` steers the search towards the largest disagreement.
"""
from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import assume, event, given, note, settings, target
from hypothesis import strategies as st

import engines
from validation.reporting.agreement import REFERENCE_INTEGRATORS, TOLERANCE, compare_frames, tier

from conftest import examples
from strategies import build_system, cases, parent_first_orders, states

#: engines with an ``accelerations`` of their own (mujoco-native's is mujoco's)
PER_CALL_ENGINES = ["hmm", "hmm-reference", "pinocchio", "mujoco", "drake"]
#: engines that produce a trajectory in their own way (hmm's compiled loop, the common RK4,
#: MuJoCo's mj_step, Drake's error-controlled Simulator: the integration tier against the others)
TRAJECTORY_ENGINES = ["hmm", "hmm-reference", "pinocchio", "mujoco", "mujoco-native", "drake",
                      "drake-native"]
#: per-call agreement, relative to the largest entry of each vector
PER_CALL = 1e-12
#: floor of the scale of a vector (m/s², rad/s² for accelerations; N·m for torques), so that an
#: exactly zero answer is compared absolutely. For the accelerations 1e-3 g (the generated
#: models' g, 9.81 m/s²): near equilibrium the base accelerations are small residuals of weight
#: and buoyancy per mass, terms of about g each, and carry their round-off, about 1e-16 g per
#: term (found by the property tests: a chain of massless links and point masses with a
#: massless hull, 1.2e-3 m/s² out of terms of about 10 m/s², 1.9e-15 m/s² apart in hmm and
#: hmm-reference); against this floor the per-call limit is 1e-14 m/s², a few ulps of g,
#: while an acceleration of 0.01 m/s² or more is still compared to 1e-12 of itself. (A
#: constant, not a function of the model, so that the test functions' source, from which
#: hypothesis derives the derandomized draws, stays as it is; the torques' floor is
#: :func:`torque_floor`.)
ACC_FLOOR, TORQUE_FLOOR = 1e-3 * 9.81, 1e-6


def torque_floor(system) -> float:
    """The scale floor of the joint torques of ``system`` (N·m): :data:`TORQUE_FLOOR`, or
    1e-3 of the model's moment scale ``W L`` (total weight, N, times its largest extent from
    the base origin, m) when that is larger. A joint torque can be a small residual of large
    moments (a massless hull's buoyancy about its hinge, found by the property tests: 0.10 N·m
    out of terms of about 1e4 N·m), and then it carries their round-off, about 1e-16 W L per
    term; against this floor the per-call limit is 1e-15 W L, a few ulps of the moment scale,
    while a torque of the system's own size is still compared to 1e-12 of itself."""
    m = system.model
    weight = m.environment.g * sum(b.mass for b in m.bodies)
    reach = 0.0
    for b in m.bodies:
        r = float(np.hypot(*b.hinge)) + float(np.hypot(*b.com))
        if b.hull is not None:
            r += float(np.max(np.hypot(b.hull[:, 0], b.hull[:, 1])))
        reach += r
    return max(TORQUE_FLOOR, 1e-3 * weight * reach)


def rel_diff(a, b, floor):
    """``max |a − b| / max(|a|, |b|, floor)`` over the entries (0 for empty vectors)."""
    if a.size == 0:
        return 0.0
    scale = max(float(np.max(np.abs(a))), float(np.max(np.abs(b))), floor)
    return float(np.max(np.abs(a - b))) / scale


def answers(system, names, t, y):
    out = {}
    for name in names:
        a, tq = engines.get_engine(name, system).accelerations(t, y)
        assert a.shape == (3,) and tq.shape == (system.model.n - 1,)
        assert np.all(np.isfinite(a)) and np.all(np.isfinite(tq))
        out[name] = (np.asarray(a), np.asarray(tq))
    return out


@settings(max_examples=examples(200), deadline=None)
@given(data=st.data())
def test_every_engine_pair_agrees_per_call(data):
    case = data.draw(cases())
    system = build_system(case)
    assume(system is not None)
    note(case.describe())
    for f in case.features():
        event(f)
    built = {e: engines.get_engine(e, system) for e in PER_CALL_ENGINES}
    worst = {}
    for _ in range(3):
        t, y = data.draw(states(system))
        got = {e: tuple(map(np.asarray, eng.accelerations(t, y))) for e, eng in built.items()}
        for e, (a, tq) in got.items():
            assert a.shape == (3,) and tq.shape == (system.model.n - 1,), e
            assert np.all(np.isfinite(a)) and np.all(np.isfinite(tq)), e
        for x, z in itertools.combinations(PER_CALL_ENGINES, 2):
            ea = rel_diff(got[x][0], got[z][0], ACC_FLOOR)
            et = rel_diff(got[x][1], got[z][1], torque_floor(system))
            worst[f"{x}~{z}"] = max(worst.get(f"{x}~{z}", 0.0), ea, et)
            assert ea <= PER_CALL, (x, z, "base acceleration", ea, t, y)
            assert et <= PER_CALL, (x, z, "joint torques", et, t, y)
    for pair, w in worst.items():            # the statistics show the worst case of each pair
        target(w, label=pair)


@settings(max_examples=examples(100), deadline=None)
@given(data=st.data())
def test_answer_does_not_depend_on_the_listing_order(data):
    case = data.draw(cases(min_bodies=3))
    system = build_system(case)
    assume(system is not None)
    parents = list(case.model.parents)
    order = data.draw(parent_first_orders(parents))
    assume(order != list(range(case.model.n)))
    other = case.relisted(order).system()
    note(case.describe() + f" | relisted as {order}")
    # body order[j] of the first listing is body j of the second
    back = np.array(order[1:]) - 1          # torque of new joint j+1 is old joint order[j]'s
    worst = 0.0
    for _ in range(2):
        t, y = data.draw(states(system))
        first = answers(system, PER_CALL_ENGINES, t, y)
        second = answers(other, PER_CALL_ENGINES, t, y)
        for e in PER_CALL_ENGINES:
            (a1, t1), (a2, t2) = first[e], second[e]
            mapped = np.empty_like(t1)
            mapped[back] = t2
            ea, et = rel_diff(a1, a2, ACC_FLOOR), rel_diff(t1, mapped, torque_floor(system))
            worst = max(worst, ea, et)
            assert ea <= PER_CALL and et <= PER_CALL, (e, ea, et, order)
    target(worst, label="listing order, worst engine")


def _short(system):
    """At most 0.6 s of the scenario, rows every 0.05 s (120 RK4 steps)."""
    return system.with_scenario(t_end=min(system.scenario.t_end, 0.6))


#: a signal's range is floored at this fraction of the largest range of its family (the torques
#: M2…Mn together; sway and heave together; roll), so that a torque that stays at zero is judged
#: against the torques' size, not against its own round-off
FAMILY_FLOOR = 1e-6


def spans(frame) -> dict:
    """Per quantity: its range, floored at ``FAMILY_FLOOR`` of its family's largest range."""
    qs = [c for c in frame.columns if c.startswith("M")]
    fam = {"sway": ["sway", "heave"], "heave": ["sway", "heave"], "roll": ["roll"]}
    rng = {q: float(np.ptp(frame[q].to_numpy())) for q in ["sway", "heave", "roll"] + qs}
    out = {}
    for q, r in rng.items():
        family = fam.get(q, qs)
        out[q] = max(r, FAMILY_FLOOR * max(rng[f] for f in family), 1e-300)
    return out


@settings(max_examples=examples(20), deadline=None)
@given(case=cases())
def test_short_trajectories_agree_within_tiers(case):
    system = build_system(case)
    assume(system is not None)
    system = _short(system)
    note(case.describe())
    frames = {}
    for e in TRAJECTORY_ENGINES:
        try:
            frames[e] = engines.simulate(system, e)
        except Exception as exc:           # a stop must happen in every engine alike
            frames[e] = type(exc).__name__
    kinds = {e: isinstance(f, str) for e, f in frames.items()}
    assert len(set(kinds.values())) == 1, {e: (f if isinstance(f, str) else "ok")
                                           for e, f in frames.items()}
    assume(not any(kinds.values()))
    worst = 0.0
    for x, z in itertools.combinations(TRAJECTORY_ENGINES, 2):
        fa, fb = frames[x], frames[z]
        assert list(fa.columns) == list(fb.columns) and len(fa) == len(fb)
        tol = TOLERANCE[tier(x, z)]
        span = spans(fa)
        for q, m in compare_frames(fa, fb).items():
            rel = m["max_abs"] / span[q]
            if rel > tol and tier(x, z) == "integration":
                rel = _truncation_only(system, x, z, frames, q, rel, span[q], tol)
            worst = max(worst, rel / tol)
            assert rel <= tol, (x, z, q, m)
    target(worst, label="trajectory, worst pair / tolerance")


def _truncation_only(system, x, z, frames, q, rel, span, tol) -> float:
    """A fixed-step RK4 engine against the error-controlled reference beyond the integration
    tier: the tier is RK4's truncation error at the scenarios' dt on the paper's models, and
    a generated model with faster modes (light links with no inertia far from their joints)
    can exceed it. Then the difference must *be* truncation error: with dt halved it shrinks
    at least 8-fold (RK4, order 4: 16-fold where the loads are smooth) and falls within the
    tier. Returns the halved-dt difference / span (what the tier then applies to), or fails."""
    from hypothesis import event

    fixed, ref = (x, z) if z in REFERENCE_INTEGRATORS else (z, x)
    half = engines.simulate(system.with_scenario(dt=system.scenario.dt / 2), fixed)
    rel_half = compare_frames(half, frames[ref])[q]["max_abs"] / span
    event("integration tier reached only with dt halved")
    assert rel_half <= rel / 8.0, (fixed, ref, q, "does not converge like RK4", rel, rel_half)
    return rel_half


# --- the two tiers ---------------------------------------------------------------------------
# The properties above, with all their examples, are the slow tier. The quick tier runs the
# same test functions (hence the same derandomized draws, the first ones first) on a fifth of
# the examples. The slow mark is given by assignment, not as a decorator: the functions'
# source, decorators included, is what hypothesis derives the derandomized seed from, and a
# changed seed draws other cases than the ones CI has always run.
QUICK_PER_CALL, QUICK_ORDER, QUICK_TRAJECTORIES = 40, 20, 4

test_every_engine_pair_agrees_per_call_quick = settings(
    max_examples=examples(QUICK_PER_CALL), deadline=None)(
    given(data=st.data())(test_every_engine_pair_agrees_per_call.hypothesis.inner_test))
test_answer_does_not_depend_on_the_listing_order_quick = settings(
    max_examples=examples(QUICK_ORDER), deadline=None)(
    given(data=st.data())(test_answer_does_not_depend_on_the_listing_order.hypothesis.inner_test))
test_short_trajectories_agree_within_tiers_quick = settings(
    max_examples=examples(QUICK_TRAJECTORIES), deadline=None)(
    given(case=cases())(test_short_trajectories_agree_within_tiers.hypothesis.inner_test))

test_every_engine_pair_agrees_per_call = pytest.mark.slow(
    test_every_engine_pair_agrees_per_call)
test_answer_does_not_depend_on_the_listing_order = pytest.mark.slow(
    test_answer_does_not_depend_on_the_listing_order)
test_short_trajectories_agree_within_tiers = pytest.mark.slow(
    test_short_trajectories_agree_within_tiers)
