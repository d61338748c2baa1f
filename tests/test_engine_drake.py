"""Engines ``drake`` and ``drake-native`` against hmm, Pinocchio, MuJoCo and closed forms.

Tolerances, each stated where it is asserted:

* per call, every engine solves the same equations (docs/model.md §6) in a different order:
  base accelerations and joint torques agree to 1e-12 of each quantity's scale over
  the sample (round-off is ~1e-15; a wrong sign, frame or ordering shows at order 1);
  body states are pure kinematics, 1e-12 of max(1, |value|) in SI units;
* trajectories of ``drake`` under the common RK4 are the exact tier (1e-8 of range);
* ``drake-native`` integrates the same equations with error control (Runge–Kutta 5(4),
  target accuracy 1e-13): the difference from the RK4 engines is RK4's truncation
  error, the integration tier of ``validation.reporting.agreement``; where the loads are smooth,
  halving RK4's dt divides it by 2⁴ = 16 (band 12–20 asserted).
"""
from __future__ import annotations

import importlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import engines
from hmm_core import SimulationError, System
from hmm_core.problem.errors import InputError
from hmm_core.problem.geometry import transform

pytest.importorskip("pydrake", reason="engine drake needs the drake wheel (pip install -e .)")

from engines.drake import DrakeEngine, DrakeNativeEngine, build_plant  # noqa: E402
from validation.reporting.agreement import TOLERANCE, compare_frames, tier  # noqa: E402
from validation.integration import truncation_error  # noqa: E402

from own_loads import OwnLoads as _Loads  # noqa: E402
from own_loads import with_loads as _with_loads  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
PAPER = ROOT / "models" / "paper_4body.toml"
G = 9.81

CASES = {
    "paper": (PAPER, DATA / "paper-all-loads.toml"),
    "asym": (ROOT / "models" / "asymmetric_3body.toml", DATA / "asym-boom.toml"),
    "tree": (ROOT / "models" / "tree_6body.toml", DATA / "tree-unfold.toml"),
    "nondfs": (DATA / "models" / "heldout_5body.toml", DATA / "corner-heldout.toml"),
}
PER_CALL = 1e-12      # relative to each quantity's scale over the sample
KIN = 1e-12           # body states, relative to max(1, |value|)

# Every massless case at once: a massless hub with two massive children (one a point mass:
# mass > 0, inertia 0) and a massless child (knuckle, a chain of two massless links with
# the hub) carrying a massive finger; a massless leaf with a hull (buoyancy, damping, wind
# on a body without mass) that has a massless child with a hull (a mass-free subtree).
GENERAL_MODEL = """
[[body]]
name = "base"
mass = 20000.0
com = [0.1, 0.5]
inertia = 30000.0
hull = [[-2.0, 0.0], [2.0, 0.0], [2.0, 1.5], [-2.0, 1.5]]
length = 10.0
damping = [1.0e3, 4.0e4, 1.0e4]
[[body]]
name = "hub"
parent = "base"
hinge = [0.5, 1.5]
mass = 0.0
inertia = 0.0
com = [0.2, 0.1]
[[body]]
name = "armA"
parent = "hub"
hinge = [0.3, 0.2]
mass = 1500.0
com = [0.8, 0.1]
inertia = 500.0
hull = [[0.0, 0.0], [1.6, 0.0], [1.6, 0.3], [0.0, 0.3]]
length = 6.0
[[body]]
name = "armB"
parent = "hub"
hinge = [-0.4, 0.1]
mass = 900.0
com = [-0.6, 0.1]
inertia = 0.0
[[body]]
name = "knuckle"
parent = "hub"
hinge = [0.0, 0.4]
mass = 0.0
inertia = 0.0
[[body]]
name = "finger"
parent = "knuckle"
hinge = [0.1, 0.3]
mass = 300.0
com = [0.2, 0.05]
inertia = 40.0
[[body]]
name = "float"
parent = "base"
hinge = [-2.0, 0.3]
mass = 0.0
inertia = 0.0
hull = [[-1.0, -0.2], [0.0, -0.2], [0.0, 0.4], [-1.0, 0.4]]
length = 5.0
damping = [500.0, 2.0e3, 300.0]
[[body]]
name = "tip"
parent = "float"
hinge = [-1.0, 0.0]
mass = 0.0
inertia = 0.0
hull = [[-0.5, -0.1], [0.0, -0.1], [0.0, 0.3], [-0.5, 0.3]]
length = 5.0
"""

GENERAL_SCENARIO = """
t_end = 3.0
[spreading]
form = "custom"
[[spreading.stage]]
joint = "hub"
start = 0.0
end = 2.0
delta_deg = 70.0
[[spreading.stage]]
joint = "armA"
start = 0.5
end = 2.5
delta_deg = -120.0
[[spreading.stage]]
joint = "armB"
start = 1.0
end = 3.0
delta_deg = 90.0
[[spreading.stage]]
joint = "knuckle"
start = 0.2
end = 2.0
delta_deg = 200.0
[[spreading.stage]]
joint = "finger"
start = 0.5
end = 3.0
delta_deg = -300.0
[[spreading.stage]]
joint = "float"
start = 0.0
end = 2.5
delta_deg = -40.0
[[spreading.stage]]
joint = "tip"
start = 1.0
end = 3.0
delta_deg = 60.0
[waves]
height = 0.5
period = 4.0
[wind]
mean_speed = 9.0
[wind.fluctuating]
seed = 2
"""


@pytest.fixture(scope="module")
def systems():
    return {k: System.from_files(*v) for k, v in CASES.items()}


@pytest.fixture(scope="module")
def general_system(tmp_path_factory):
    d = tmp_path_factory.mktemp("general")
    (d / "general.toml").write_text(GENERAL_MODEL)
    (d / "general-sc.toml").write_text(GENERAL_SCENARIO)
    return System.from_files(d / "general.toml", d / "general-sc.toml")


def random_inputs(system, count, seed):
    """``count`` random (t, base state): base turned by up to ±0.3 rad, moving."""
    rng = np.random.default_rng(seed)
    y0 = system.initial_base_state
    out = []
    for _ in range(count):
        t = rng.uniform(0.0, system.scenario.t_end)
        b = np.array([rng.uniform(-0.3, 0.3), y0[1] + rng.uniform(-0.3, 0.3),
                      rng.uniform(-0.3, 0.3), *rng.uniform(-0.5, 0.5, 3)])
        out.append((t, b))
    return out


def per_call_errors(system, other, count=200, seed=0):
    """Worst |Δ| of drake against ``other`` per quantity, over that quantity's scale."""
    d = engines.get_engine("drake", system)
    o = engines.get_engine(other, system)
    A, B, TA, TB = [], [], [], []
    for t, b in random_inputs(system, count, seed):
        a1, t1 = d.accelerations(t, b)
        a2, t2 = o.accelerations(t, b)
        A.append(a1), B.append(a2), TA.append(t1), TB.append(t2)
    A, B = np.array(A), np.array(B)
    TA, TB = np.array(TA).reshape(count, -1), np.array(TB).reshape(count, -1)
    scale_a = np.abs(B).max(axis=0)
    scale_t = np.abs(TB).max(axis=0)
    # the sample exercises every quantity (no trivially zero column)
    assert np.all(scale_a > 1e-3) and np.all(scale_t > 1e2)
    return (np.abs(A - B).max(axis=0) / scale_a, np.abs(TA - TB).max(axis=0) / scale_t)


# --------------------------------------------------------------------------- the plant


def test_plant_structure(systems):
    """PlanarJoint base + one revolute joint about +z per body, masses and inertias of the
    model (total 40000 kg), the out-of-plane split I/2, I/2, I, gravity off."""
    from pydrake.multibody.tree import PlanarJoint, RevoluteJoint

    system = systems["paper"]
    eng = DrakeEngine(system)
    p = eng._p
    plant = eng.plant
    assert plant.time_step() == 0.0
    assert plant.num_positions() == plant.num_velocities() == 3 + 3
    assert np.array_equal(plant.gravity_field().gravity_vector(), np.zeros(3))
    assert isinstance(p.joints[0], PlanarJoint)
    assert p.joints[0].frame_on_parent().index() == plant.world_frame().index()
    for b, j in zip(system.model.bodies[1:], p.joints[1:]):
        assert isinstance(j, RevoluteJoint)
        assert np.array_equal(j.revolute_axis(), [0.0, 0.0, 1.0])
        X = j.frame_on_parent().GetFixedPoseInBodyFrame()
        assert np.array_equal(X.translation(), [b.hinge[0], b.hinge[1], 0.0])
        assert j.frame_on_parent().body().index() == p.bodies[b.parent].index()
    masses = [bd.default_mass() for bd in p.bodies]
    assert abs(sum(masses) - 40000.0) <= 1e-9 * 40000.0
    for b, bd in zip(system.model.bodies, p.bodies):
        if b.mass > 0:
            M = bd.default_spatial_inertia()
            assert np.allclose(M.get_com(), [b.com[0], b.com[1], 0.0], rtol=0, atol=1e-12)
            I = M.Shift(M.get_com()).CalcRotationalInertia()        # about the COM
            assert np.allclose(I.get_moments(), [b.inertia / 2, b.inertia / 2, b.inertia],
                               rtol=1e-12, atol=1e-9)
        else:
            assert bd.default_mass() == 0.0


def test_nondfs_listing_is_reordered_by_drake(systems):
    """The not-depth-first listing (deck2, link3, deck4, flap5) makes Drake order its
    velocities differently from the file: the map back is exercised, not the identity."""
    eng = DrakeEngine(systems["nondfs"])
    assert sorted(eng.v_index) == list(range(7))
    assert list(eng.v_index) != sorted(eng.v_index)
    assert list(eng.q_index) != sorted(eng.q_index)


# --------------------------------------------------------------------------- per call


@pytest.mark.parametrize("other", ["hmm", "pinocchio", "mujoco"])
@pytest.mark.parametrize("case", list(CASES))
def test_per_call_agrees(systems, case, other):
    """200 random (t, state), every load on: base ẍ, ÿ, θ̈ and every joint torque within
    1e-12 of its scale."""
    ea, et = per_call_errors(systems[case], other, seed=list(CASES).index(case))
    assert ea.max() <= PER_CALL, ea
    assert et.max() <= PER_CALL, et


@pytest.mark.parametrize("case", list(CASES))
def test_body_states_agree_with_hmm(systems, case):
    system = systems[case]
    d, h = engines.get_engine("drake", system), engines.get_engine("hmm", system)
    for t, b in random_inputs(system, 100, seed=11):
        sd, sh = d.body_states(t, b), h.body_states(t, b)
        for f in sh._fields:
            x, y = getattr(sd, f), getattr(sh, f)
            assert x.shape == y.shape, f
            assert np.max(np.abs(x - y) / np.maximum(1.0, np.abs(y))) <= KIN, (f, t)


def test_general_massless_model_per_call(general_system):
    """Massless chains, a massless hub with three children, a point mass, massless leaves
    with hulls: Drake's CRBA and inverse dynamics take the zero inertias as they are and
    agree with hmm and mujoco to 1e-12."""
    for other in ("hmm", "mujoco"):
        ea, et = per_call_errors(general_system, other, count=100, seed=5)
        assert ea.max() <= PER_CALL and et.max() <= PER_CALL, (other, ea, et)


def test_single_body_model(tmp_path):
    """A model of one floating body (no joints): three coordinates, no torques, the hmm answer."""
    (tmp_path / "one.toml").write_text(
        '[[body]]\nname = "pontoon"\nmass = 27000.0\ncom = [0.0, 0.491]\ninertia = 26210.0\n'
        'hull = [[-1.65, 0.0], [1.65, 0.0], [1.65, 1.64], [-1.65, 1.64]]\nlength = 13.0\n'
        'damping = [0.0, 4.7e4, 1.7e4]\n')
    (tmp_path / "one-sc.toml").write_text("t_end = 2.0\n[waves]\nheight = 0.6\nperiod = 4.0\n")
    system = System.from_files(tmp_path / "one.toml", tmp_path / "one-sc.toml")
    d, h = engines.get_engine("drake", system), engines.get_engine("hmm", system)
    assert d.plant.num_velocities() == 3
    for t, b in random_inputs(system, 20, seed=3):
        (a1, t1), (a2, t2) = d.accelerations(t, b), h.accelerations(t, b)
        assert t1.shape == t2.shape == (0,)
        assert np.max(np.abs(a1 - a2)) <= PER_CALL * max(1.0, np.max(np.abs(a2)))


# --------------------------------------------------------------------------- conventions


def test_convention_at_rest(systems):
    """Stowed paper model at rest in its equilibrium, t = 0, gravity and hydrostatics only:
    no base acceleration, and the decks' holding torques (deck2's COM 1.65 m on the +x side
    of its hinge: M2 = +m g 1.65; deck4's COM 1.21 m on the −x side of hinges 3 and 4:
    M3 = M4 = −m g 1.21). Equilibrium solved to ~1e-9, hence 1e-6 relative."""
    system = System.from_files(PAPER, DATA / "still.toml")
    for name in ("drake", "drake-native"):
        a, tq = engines.get_engine(name, system).accelerations(0.0, system.initial_base_state)
        assert np.max(np.abs(a)) <= 1e-9
        expected = np.array([6500 * G * 1.65, -6500 * G * 1.21, -6500 * G * 1.21])
        assert np.max(np.abs(tq / expected - 1.0)) <= 1e-6


class OneForce:
    """Loads stub: a single known world force ``F`` (N) at the COM of body ``k``, torque ``c``."""

    def __init__(self, n, k, F, c=0.0):
        self.n, self.k, self.F, self.c = n, k, np.asarray(F, dtype=float), float(c)

    def evaluate(self, t, states):
        force = np.zeros((self.n, 2))
        torque = np.zeros(self.n)
        force[self.k] = self.F
        torque[self.k] = self.c
        return force, torque

    def wind_speed(self, t):
        return 0.0




@pytest.mark.parametrize("t, k, F, c, dstate", [
    (0.0, 1, (2.0e4, 0.0), 0.0, (0, 0, 0, 0, 0, 0)),
    (0.0, 3, (-1.5e4, 0.0), 0.0, (0.1, -0.05, 0.2, 0, 0, 0)),
    (16.0, 0, (0.0, 3.0e4), 5.0e3, (0.2, 0.1, -0.25, 0.3, -0.2, 0.4)),
    (16.0, 1, (1.0e4, -2.0e4), -4.0e3, (0.0, 0.0, 0.1, 0.0, 0.0, -0.5)),
])
def test_single_known_force(t, k, F, c, dstate):
    """One known world force at one COM and a torque, joints still (stowed at t = 0, spread at
    t = 16 s > T): the system moves as one rigid body, so Newton–Euler about its COM G gives
    the acceleration of body 1's frame origin O in closed form,
    ``a_O = F/D + α ẑ × (O − G) − ω² (O − G)``, ``α = (c + (c_k − G) × F) / I_G``.
    A load in the wrong frame or about the wrong point, or base coordinates that are not the
    frame origin, fail here (1e-9 of the scale)."""
    base = System.from_files(PAPER, ROOT / "validation" / "scenarios" / "static-seq-15.toml")
    system = _with_loads(base, OneForce(base.model.n, k, F, c))
    q, qd, qdd = system.scenario.schedule(t)
    assert np.all(qd == 0.0) and np.all(qdd == 0.0)
    x = base.initial_base_state + np.array(dstate, dtype=float)
    d = DrakeEngine(system)
    a, _ = d.accelerations(t, x)
    st = d.body_states(t, x)
    m = np.array([b.mass for b in system.model.bodies])
    I = np.array([b.inertia for b in system.model.bodies])
    D = m.sum()
    Gc = (m[:, None] * st.com).sum(axis=0) / D
    I_G = float(np.sum(I + m * ((st.com - Gc) ** 2).sum(axis=1)))
    r = st.com[k] - Gc
    Fv = np.array(F, float)
    alpha = (c + r[0] * Fv[1] - r[1] * Fv[0]) / I_G
    rO = st.origin[0] - Gc
    a_O = Fv / D + alpha * np.array([-rO[1], rO[0]]) - x[5] ** 2 * rO
    expected = np.array([a_O[0], a_O[1], alpha])
    np.testing.assert_allclose(a, expected, rtol=0.0, atol=1e-9 * np.abs(expected).max())
    assert np.array_equal(st.origin[0], x[:2])          # base coordinates = frame origin


# --------------------------------------------------------------------------- native plant


@pytest.mark.parametrize("case", ["paper", "nondfs", "general"])
def test_native_forward_dynamics_reproduces_the_solve(systems, general_system, case):
    """Drake's forward dynamics (articulated-body algorithm) of the simulated plant, driven by
    the stage system's torques and spatial forces, returns the solved base accelerations and
    the prescribed q̈ (1e-12 of max(1, |acc|)), also with massless leaves and a mass-free
    subtree, which the reflected joint inertia keeps regular."""
    system = general_system if case == "general" else systems[case]
    eng = DrakeNativeEngine(system)
    N = eng.n + 2
    for t, b in random_inputs(system, 30, seed=4):
        eng._start(t, b)
        dx = eng.diagram.EvalTimeDerivatives(eng._sim_context).CopyToVector()
        a_b, _ = eng.accelerations(t, b)
        qdd = system.scenario.schedule(t)[2]
        ref = np.concatenate((a_b, qdd[1:]))
        got = dx[N:][eng.v_index]
        assert np.max(np.abs(got - ref)) <= 1e-12 * max(1.0, np.max(np.abs(ref)))


def test_native_result_independent_of_rotor_inertia(general_system):
    """The reflected inertia ρ is a device, not physics: ρ = default and ρ = default / 50 give
    the same 1 s table to 1e-9 of each signal's range."""
    system = general_system.with_scenario(t_end=1.0)
    e1 = DrakeNativeEngine(system)
    e2 = DrakeNativeEngine(system, rotor_inertia=e1.rotor_inertia / 50.0)
    f1, f2 = e1.simulate().to_frame(), e2.simulate().to_frame()
    for q, m in compare_frames(f1, f2).items():
        assert m["rel_range"] <= 1e-9, (q, m)


# --------------------------------------------------------------------------- trajectories


@pytest.mark.parametrize("case", ["traj-static", "traj-waves", "traj-wind", "traj-fluct"])
def test_trajectory_exact_tier(case):
    """drake under the common RK4 against hmm: the exact tier (1e-8 of range) on every
    quantity; t, q and wind columns identical."""
    system = System.from_files(PAPER, DATA / f"{case}.toml")
    a, b = engines.simulate(system, "hmm"), engines.simulate(system, "drake")
    assert tier("hmm", "drake") == "exact"
    assert list(a.columns) == list(b.columns) and len(a) == len(b) == 121
    for q, m in compare_frames(a, b).items():
        assert m["rel_range"] <= TOLERANCE["exact"], (q, m)
    for col in ["t", "q2", "q3", "q4", "wind_speed"]:
        assert np.max(np.abs(a[col] - b[col])) <= 1e-12, col


@pytest.fixture(scope="module")
def traj_static_native():
    system = System.from_files(PAPER, DATA / "traj-static.toml")
    return system, engines.run(system, "drake-native")


def test_native_within_integration_tier(traj_static_native):
    """drake-native against hmm and mujoco-native (RK4, dt = 0.005 s) on a short unfolding:
    within the integration tier; rows at the output times, the prescribed angles exact."""
    system, res = traj_static_native
    fn = res.to_frame()
    assert res.engine == "drake-native" and len(fn) == 121
    for other in ("hmm", "mujoco-native"):
        assert tier(other, "drake-native") == "integration"
        fo = engines.simulate(system, other)
        errs = compare_frames(fo, fn)
        for q, m in errs.items():
            assert m["rel_range"] <= TOLERANCE["integration"], (other, q, m)
        # and the difference is real truncation error, well above round-off
        assert max(m["rel_range"] for m in errs.values()) > 1e-8
        for col in ["t", "q2", "q3", "q4", "wind_speed"]:
            assert np.max(np.abs(fo[col] - fn[col])) <= 1e-12, col


def _waterline_crossings(system, res):
    """Rows at which some hull vertex changed side of the waterline."""
    h = engines.get_engine("hmm", system)
    prev, count = None, 0
    for t, b in zip(res.t, res.base):
        st = h.body_states(t, b)
        sides = np.concatenate([np.sign(transform(bd.hull, st.origin[bd.index],
                                                  st.angle[bd.index])[:, 1])
                                for bd in system.model.bodies if bd.hull is not None])
        if prev is not None and np.any(sides != prev):
            count += 1
        prev = sides
    return count


def test_rk4_fourth_order_against_drake_native():
    """Smooth loads (no hull vertex crosses the waterline): RK4's error against drake-native
    falls by 2⁴ = 16 when dt is halved, 0.05 s → 0.025 s (band 12–20 on every quantity);
    the reference's own error (its difference from a run at a tenth of its accuracy) is
    below 2 % of RK4's error at dt / 2 (measured: 0.5 %)."""
    system = System.from_files(PAPER, DATA / "smooth-short.toml")
    fine = system.with_scenario(output_dt=0.005)
    assert _waterline_crossings(fine, engines.run(fine, "hmm")) == 0
    te = truncation_error(system, dt=0.05, check_reference=True)
    assert te.rows == 121 and not te.stopped
    for q, e in te.quantities.items():
        assert 12.0 <= e.ratio <= 20.0, (q, e)
        assert te.reference_error[q] <= 0.02 * e.err_half, (q, te.reference_error[q], e)


# --------------------------------------------------------------------------- stops


@pytest.fixture(scope="module")
def short_system():
    return System.from_files(PAPER, DATA / "paper-seq-short-mj.toml").with_scenario(t_end=1.0)


@pytest.mark.slow
def test_native_stops_like_hmm(short_system):
    """Runaway roll (a 5 MN·m torque on the base from t = 0.2 s) and non-finite loads (NaN from
    t = 0.3 s): drake-native stops with a SimulationError naming the same quantity as hmm,
    within one output step of hmm's time, with the same partial rows."""
    def kick(t, force, torque):
        if t > 0.2:
            torque = torque.copy()
            torque[0] += 5.0e6
        return force, torque

    def nan(t, force, torque):
        return (force * np.nan, torque) if t > 0.3 else (force, torque)

    dt_out = short_system.scenario.output_dt
    for hook, quantity in ((kick, "roll"), (nan, "base")):
        system = _with_loads(short_system, _Loads(short_system.loads, hook))
        errors = {}
        for name in ("hmm", "drake-native"):
            with pytest.raises(SimulationError) as info:
                engines.run(system, name)
            errors[name] = info.value
        eh, ed = errors["hmm"], errors["drake-native"]
        assert eh.quantity.split()[0] == ed.quantity.split()[0] == quantity
        assert abs(eh.time - ed.time) <= dt_out
        assert len(eh.partial) == len(ed.partial) > 0
        assert str(ed).startswith("simulation stopped at t = ")


def test_native_reraises_load_exceptions(short_system):
    class Boom(RuntimeError):
        pass

    def hook(t, force, torque):
        if t > 0.3:
            raise Boom("load failure")
        return force, torque

    system = _with_loads(short_system, _Loads(short_system.loads, hook))
    with pytest.raises(Boom, match="load failure"):
        engines.run(system, "drake-native")


def test_native_step_and_initial_state(short_system):
    """``step(t, y, h)`` is one error-controlled advance: from a perturbed state it lands within
    RK4's local error (1e-10 of the state's scale) of hmm's compiled RK4 step; a run from a
    perturbed start begins at that state and reports progress every row."""
    y0 = short_system.initial_base_state + np.array([0.0, 0.05, 0.02, 0.1, 0.0, 0.0])
    d = engines.get_engine("drake-native", short_system)
    h = engines.get_engine("hmm", short_system)
    for t in (0.0, 0.4, 0.8):
        yd, yh = d.step(t, y0, 0.005), h.step(t, y0, 0.005)
        assert np.max(np.abs(yd - yh)) <= 1e-10 * max(1.0, np.max(np.abs(y0)))
        assert np.max(np.abs(yd - y0)) > 1e-5          # it moved
    fractions = []
    res = engines.run(short_system, "drake-native", progress=fractions.append, initial_state=y0)
    assert len(res) == len(fractions) == 21 and fractions[-1] == 1.0
    assert np.array_equal(res.base[0], y0)


def test_native_options_are_checked(short_system):
    with pytest.raises(InputError, match="integrator"):
        DrakeNativeEngine(short_system, integrator="euler-ish")
    with pytest.raises(InputError, match="accuracy"):
        DrakeNativeEngine(short_system, accuracy=0.0)
    e = DrakeNativeEngine(short_system, integrator="runge_kutta3", accuracy=1e-9)
    assert e.integrator_name == "runge_kutta3" and e.integrator.get_target_accuracy() == 1e-9


# --------------------------------------------------------------------------- install


def _forget_drake(monkeypatch):
    for name in list(sys.modules):
        if name == "pydrake" or name.startswith("pydrake.") or name == "engines.drake":
            monkeypatch.delitem(sys.modules, name)


class _BrokenFinder:
    """An import hook that makes ``pydrake`` fail the way a broken install does."""

    def __init__(self, exc):
        self.exc = exc

    def find_spec(self, name, path=None, target=None):
        if name == "pydrake" or name.startswith("pydrake."):
            raise self.exc
        return None


@pytest.mark.parametrize("exc", [ImportError("No module named 'pydrake'"),
                                 OSError("libdrake.so: cannot open shared object file")])
@pytest.mark.parametrize("name", ["drake", "drake-native"])
def test_missing_or_broken_install_is_one_line(monkeypatch, exc, name):
    _forget_drake(monkeypatch)
    monkeypatch.setattr(sys, "meta_path", [_BrokenFinder(exc)] + sys.meta_path)
    with pytest.raises(engines.EngineUnavailable) as info:
        engines.engine_class(name)
    msg = str(info.value)
    assert "\n" not in msg and name in msg and "pip install" in msg
    assert name not in engines.available_engines()
    monkeypatch.undo()
    importlib.import_module("engines.drake")        # the real one is back


def test_broken_install_cli_exits_2(tmp_path):
    """A ``pydrake`` that fails to import (a shadowing package raising OSError): the CLI
    prints one line naming the engine and exits 2."""
    fake = tmp_path / "pydrake"
    fake.mkdir()
    (fake / "__init__.py").write_text("raise OSError('libdrake.so: cannot open shared object')\n")
    env = {"PYTHONPATH": f"{tmp_path}:{ROOT}", "PATH": "/usr/bin:/bin"}
    r = subprocess.run([sys.executable, "-m", "validation.integration", "--scenario",
                        str(DATA / "still.toml")], cwd=ROOT, env=env, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "drake-native" in lines[0] and "libdrake.so" in lines[0]


def test_integration_cli_writes_rows(tmp_path, capsys):
    """``python -m validation.integration``: one CSV row per quantity with the errors at dt and
    dt/2 (within the integration tier) and their ratio, the family from the scenario's loads."""
    import pandas as pd

    from validation import integration

    out = tmp_path / "te.csv"
    assert integration.main(["--scenario", str(DATA / "smooth-short.toml"), "--out", str(out)]) == 0
    rows = pd.read_csv(out)
    assert list(rows["quantity"]) == ["sway", "heave", "roll", "M2", "M3", "M4"]
    assert set(rows["family"]) == {"waves"} and set(rows["dt"]) == {0.005}
    assert (rows["err_dt"] <= TOLERANCE["integration"]).all()
    assert np.allclose(rows["ratio"], rows["err_dt"] / rows["err_dt_half"], rtol=1e-12)
    assert "smooth-short" in capsys.readouterr().out


# --------------------------------------------------------------------------- non-finite input

_NAN_SCRIPT = r"""
import math, sys
import numpy as np
import engines
from hmm_core import System

ROOT = sys.argv[1]
system = System.from_files(ROOT + "/models/paper_4body.toml",
                           ROOT + "/tests/data/paper-all-loads.toml")


sys.path.insert(0, ROOT + "/tests")
from own_loads import OwnLoads, with_loads     # loads of one's own: the general path

own = with_loads(system, OwnLoads(system.loads))
y0 = system.initial_base_state + np.array([0.1, 0.05, 0.1, 0.2, -0.1, 0.1])
bad = [(1.3, y0 + np.where(np.arange(6) == i, v, 0.0)) for i in range(6)
       for v in (np.nan, np.inf, -np.inf)] + [(np.nan, y0)]
for name in ("drake", "drake-native"):
    for sy in (system, own):
        e = engines.get_engine(name, sy)
        h = engines.get_engine("hmm", sy)
        before = e.accelerations(1.3, y0)
        for t, y in bad:
            if math.isnan(t):
                # a non-finite time is refused at the public boundary, by every engine
                for f in (e.accelerations, e.body_states, h.accelerations):
                    try:
                        f(t, y)
                    except ValueError as exc:
                        assert str(exc).startswith("t: expected a finite time"), exc
                    else:
                        raise AssertionError(f"{name}: {f.__name__} took t = nan")
                if getattr(e, "rate_into", None) is not None:
                    dy = np.zeros(6)
                    e.rate_into(t, y, dy)      # the integrator's unchecked call: NaN, no abort
                    assert np.all(np.isnan(dy)), (name, dy)
                continue
            a, tq = e.accelerations(t, y)
            ah, th = h.accelerations(t, y)
            assert a.shape == (3,) and tq.shape == (3,), (name, t, y)
            assert np.all(np.isnan(a)) and np.all(np.isnan(tq)), (name, t, y, a, tq)
            assert np.all(np.isnan(ah)) and np.all(np.isnan(th))       # as hmm
            s = e.body_states(t, y)
            assert all(np.all(np.isnan(v)) for v in s), (name, t, y)
            if getattr(e, "rate_into", None) is not None:
                dy = np.zeros(6)
                e.rate_into(t, y, dy)
                assert np.all(np.isnan(dy))
        after = e.accelerations(1.3, y0)        # nothing left behind in the context
        assert all(np.array_equal(p, q) for p, q in zip(before, after))
print("ok")
"""


def test_non_finite_state_or_time_returns_nan():
    """Issue 18: a NaN or infinite base state, or a NaN time (the schedule's angles NaN), never
    reaches Drake (``SetPositionsAndVelocities`` aborts the interpreter on them): ``drake`` and
    ``drake-native`` answer NaN accelerations and torques for a non-finite state, as hmm does,
    on the lean and the general path, in ``accelerations``, ``rate_into`` and ``body_states``;
    a NaN time is refused by ``accelerations`` and ``body_states`` (ValueError, as every
    engine) and gives NaN in the integrator's unchecked ``rate_into``; a finite call
    afterwards is unchanged. Run in a subprocess, so that an abort fails the test instead of
    killing the session."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, "-c", _NAN_SCRIPT, str(ROOT)], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and r.stdout.strip().endswith("ok"), (r.returncode, r.stderr[-2000:])


def test_native_stage_never_hands_drake_a_nan(short_system):
    """A stage with a non-finite plant state stops the run (SimulationError naming the base
    state), the stage's output is zero, and Drake's integrator is not handed the NaN."""
    e = DrakeNativeEngine(short_system)
    e._start(0.0, short_system.initial_base_state)
    out = np.ones(e.n + 2)
    x = e._sim_x().copy()
    x[1] = np.nan
    assert e._stage_forces(0.1, x, out) == 0
    x[1] = 0.0
    assert e._stage_forces(0.1, x, out) == 1 and np.all(np.isfinite(out))
    again = np.zeros_like(out)
    assert e._stage_forces(0.1, x, again) == 2 and np.array_equal(again, out)    # memo


@pytest.mark.parametrize("case", list(CASES))
def test_lean_states_are_drakes_own(systems, case):
    """The lean path's body states (Drake's point positions, velocities by the planar
    Jacobian on them) against Drake's own poses and spatial velocities (``V_WB``) at the
    same state: 1e-13 of max(1, |value|)."""
    d = DrakeEngine(systems[case])
    assert d.lean
    for t, b in random_inputs(systems[case], 50, seed=12):
        s1, s2 = d.body_states(t, b), d.drake_body_states(t, b)
        for f in s1._fields:
            x, y = getattr(s1, f), getattr(s2, f)
            assert np.max(np.abs(x - y) / np.maximum(1.0, np.abs(y))) <= 1e-13, (f, t)


def test_lean_and_general_paths_agree(systems):
    """The same loads through the compiled path and through the general one (a loads object
    of one's own: Python loads, spatial forces on the bodies): 1e-12 of each scale."""
    system = systems["nondfs"]

    lean, general = DrakeEngine(system), DrakeEngine(_with_loads(system, _Loads(system.loads)))
    assert lean.lean and not general.lean
    for t, b in random_inputs(system, 50, seed=13):
        (a1, t1), (a2, t2) = lean.accelerations(t, b), general.accelerations(t, b)
        assert np.max(np.abs(a1 - a2)) <= PER_CALL * max(1.0, np.max(np.abs(a2)))
        assert np.max(np.abs(t1 - t2)) <= PER_CALL * max(1.0, np.max(np.abs(t2)))
