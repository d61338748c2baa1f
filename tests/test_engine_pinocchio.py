"""Engine ``pinocchio`` against the reference HMM solver, closed forms and its own ABA.

Tolerances: Pinocchio and HMM evaluate the same equations in different
orders, so they agree to rounding (~1e-13 relative); 1e-9 leaves room for
ill-conditioned states without hiding a wrong term (a wrong sign or frame
shows up at relative order 1). Body states are pure kinematics: 1e-12.
"""
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import engines
from hmm_core import System
from hmm_core.loads.common import BodyStates

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "models" / "paper_4body.toml"
ASYM = ROOT / "models" / "asymmetric_3body.toml"
TREE = ROOT / "models" / "tree_6body.toml"
DATA = ROOT / "tests" / "data"
SEQ15 = ROOT / "validation" / "scenarios" / "static-seq-15.toml"

CASES = {
    "paper-all-loads": (PAPER, DATA / "paper-all-loads.toml"),
    "asym-boom": (ASYM, DATA / "asym-boom.toml"),
    "tree-unfold": (TREE, DATA / "tree-unfold.toml"),
}
N_STATES = 200
REL = 1e-9          # relative agreement of accelerations and torques
KIN = 1e-12         # agreement of body states (m, rad, m/s, rad/s)


@pytest.fixture(scope="module", params=list(CASES))
def case(request):
    system = System.from_files(*CASES[request.param])
    return system, engines.get_engine("pinocchio", system), engines.get_engine("hmm", system)


@pytest.fixture(scope="module")
def seq15():
    return System.from_files(PAPER, SEQ15)


def random_inputs(system, n, seed=0):
    """``n`` times in ``[0, t_end]`` and base states near the stowed equilibrium."""
    rng = np.random.default_rng(seed)
    ts = rng.uniform(0.0, system.scenario.t_end, n)
    x0 = system.initial_base_state
    X = np.empty((n, 6))
    X[:, 0] = x0[0] + rng.uniform(-0.3, 0.3, n)
    X[:, 1] = x0[1] + rng.uniform(-0.3, 0.3, n)
    X[:, 2] = rng.uniform(-0.3, 0.3, n)
    X[:, 3:] = rng.uniform(-0.5, 0.5, (n, 3))
    return ts, X


def assert_close_per_quantity(got, ref, rel, what):
    """``|Δ| <= rel · (|ref| + scale)`` per column, scale = max |ref| of that column."""
    got, ref = np.asarray(got), np.asarray(ref)
    scale = np.abs(ref).max(axis=0)
    err = np.abs(got - ref) / (np.abs(ref) + scale)
    assert err.max() <= rel, f"{what}: max relative disagreement {err.max():.3g} > {rel:g}"
    return err.max()


# -- 1. agreement with the HMM reference on random states -------------------------------------

def test_agrees_with_hmm_on_random_states(case):
    system, pe, he = case
    ts, X = random_inputs(system, N_STATES)
    P = [pe.accelerations(t, x) for t, x in zip(ts, X)]
    H = [he.accelerations(t, x) for t, x in zip(ts, X)]
    # base ẍ, ÿ (m/s²), θ̈ (rad/s²), each relative to its own scale over the sample
    assert_close_per_quantity([p[0] for p in P], [h[0] for h in H], REL, "base_acc")
    # τ_2 … τ_n (N·m), per joint
    assert_close_per_quantity([p[1] for p in P], [h[1] for h in H], REL, "joint_torques")
    # the sample really exercises the loads and the spreading (not a trivially zero case)
    assert np.abs([h[1] for h in H]).max() > 1e3          # N·m
    assert np.abs([h[0] for h in H]).max() > 1e-1         # m/s², rad/s²


def test_body_states_agree_with_hmm(case):
    system, pe, he = case
    ts, X = random_inputs(system, N_STATES, seed=1)
    for t, x in zip(ts, X):
        sp = pe.body_states(t, x)
        sh = he.body_states(t, x)
        assert isinstance(sp, BodyStates)
        for field in BodyStates._fields:
            a, b = getattr(sp, field), getattr(sh, field)
            assert a.shape == b.shape, field
            # m, rad, m/s, rad/s: values are O(1-10), so an absolute bound is a relative one
            assert np.abs(a - b).max() <= KIN * (1.0 + np.abs(b).max()), (field, t)


# -- 2. ABA round trip --------------------------------------------------------------------------

def test_aba_round_trip(case):
    """``aba(q, v, τ, fext)`` with τ = [0, 0, 0, τ_j] returns the solved base and prescribed q̈."""
    system, pe, _ = case
    ts, X = random_inputs(system, 50, seed=2)
    fext = pin.StdVec_Force()
    for _ in range(pe.pmodel.njoints):
        fext.append(pin.Force.Zero())
    for t, x in zip(ts, X):
        s = pe.solve(t, x)
        for j, row in enumerate(s.fext):
            fext[j] = pin.Force(row)
        assert np.all(s.tau[:3] == 0.0)
        a = pin.aba(pe.pmodel, pe.pdata, s.q, s.v, s.tau, fext)
        q, qd, qdd = system.scenario.schedule(t)
        assert np.allclose(a[3:], qdd[1:], rtol=0.0, atol=1e-9 * (1.0 + np.abs(qdd).max()))
        assert np.allclose(a[:3], s.base_acc, rtol=0.0,
                           atol=1e-9 * (1.0 + np.abs(s.base_acc).max()))


# -- 3. conventions -----------------------------------------------------------------------------

def test_stowed_rest_torques_closed_form(seq15):
    """At rest, stowed, θ = 0: joint torques hold the decks against gravity (docs/model.md §2 table).

    Deck 2's COM is 1.65 m in +x of hinge 2, so gravity turns it clockwise and the base
    must apply +m g 1.65; deck 4's COM is 1.21 m in −x of hinges 3 and 4: −m g 1.21.
    """
    pe = engines.get_engine("pinocchio", seq15)
    assert seq15.initial_base_state[2] == 0.0
    base_acc, tau = pe.accelerations(0.0, seq15.initial_base_state)
    mg = 6500.0 * 9.81
    expected = np.array([mg * 1.65, -mg * 1.21, -mg * 1.21])      # N·m
    np.testing.assert_allclose(tau, expected, rtol=1e-6, atol=0.0)
    assert np.abs(base_acc).max() <= 1e-9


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


def with_loads(system, loads):
    new = System.__new__(System)
    new.__dict__.update(system.__dict__)
    new.loads = loads
    return new


def rigid_base_acceleration(system, states, F, k, c, base_state):
    """Closed form for a rigid system (q̇ = q̈ = 0): Newton–Euler about the system COM G.

    ``a_G = F / D``, ``α = (τ + (c_k − G) × F) / I_G``,
    ``a_O = a_G + α ẑ × (O − G) − ω² (O − G)``, ``I_G = Σ I_i + m_i |c_i − G|²``.
    """
    m = np.array([b.mass for b in system.model.bodies])
    I = np.array([b.inertia for b in system.model.bodies])
    D = m.sum()
    G = (m[:, None] * states.com).sum(axis=0) / D
    d = states.com - G
    I_G = float(np.sum(I + m * (d ** 2).sum(axis=1)))
    r = states.com[k] - G
    alpha = (c + r[0] * F[1] - r[1] * F[0]) / I_G
    omega = base_state[5]
    rO = states.origin[0] - G
    a_O = F / D + alpha * np.array([-rO[1], rO[0]]) - omega ** 2 * rO
    return np.array([a_O[0], a_O[1], alpha])


@pytest.mark.parametrize("t, k, F, c, dstate", [
    (0.0, 1, (2.0e4, 0.0), 0.0, (0, 0, 0, 0, 0, 0)),              # stowed, pure horizontal force on deck 2
    (0.0, 3, (-1.5e4, 0.0), 0.0, (0.1, -0.05, 0.2, 0, 0, 0)),     # stowed, on deck 4, tilted base
    (16.0, 0, (0.0, 3.0e4), 5.0e3, (0.2, 0.1, -0.25, 0.3, -0.2, 0.4)),  # spread, turning
    (16.0, 1, (1.0e4, -2.0e4), -4.0e3, (0.0, 0.0, 0.1, 0.0, 0.0, -0.5)),
])
def test_single_known_force(seq15, t, k, F, c, dstate):
    """One known world force (and torque) on one body: a wrong fext sign or frame fails here.

    At t = 0 (stowed) and t = 16 s (spread, after T = 15 s) the joints are still, so the
    system moves as one rigid body and the base acceleration has a closed form.
    """
    system = with_loads(seq15, OneForce(seq15.model.n, k, F, c))
    q, qd, qdd = system.scenario.schedule(t)
    assert np.all(qd == 0.0) and np.all(qdd == 0.0)
    x = seq15.initial_base_state + np.array(dstate, dtype=float)
    pe = engines.get_engine("pinocchio", system)
    he = engines.get_engine("hmm", system)
    a_p, tau_p = pe.accelerations(t, x)
    a_h, tau_h = he.accelerations(t, x)
    a_c = rigid_base_acceleration(system, pe.body_states(t, x), np.array(F, float), k, c, x)
    scale = np.abs(a_c).max()
    np.testing.assert_allclose(a_p, a_c, rtol=0.0, atol=1e-9 * scale)
    np.testing.assert_allclose(a_p, a_h, rtol=0.0, atol=1e-9 * scale)
    np.testing.assert_allclose(tau_p, tau_h, rtol=0.0, atol=1e-9 * np.abs(tau_h).max())


def test_fext_is_actinv_of_world_wrench(case):
    """``fext[j]`` equals ``oMi[j].actInv`` of the world wrench about the world origin."""
    system, pe, _ = case
    ts, X = random_inputs(system, 20, seed=3)
    for t, x in zip(ts, X):
        s = pe.solve(t, x)
        for k in range(system.model.n):
            c, F, tau = s.states.com[k], s.force[k], s.torque[k]
            world = pin.Force(np.array([F[0], F[1], 0.0]),
                              np.array([0.0, 0.0, tau + c[0] * F[1] - c[1] * F[0]]))
            local = pe.pdata.oMi[k + 1].actInv(world).vector
            scale = 1.0 + np.abs(s.fext[k + 1]).max()
            assert np.abs(local - s.fext[k + 1]).max() <= 1e-12 * scale


def test_generalized_load_is_virtual_work(seq15):
    """rnea's fext sign: ``rnea(q, v, a, 0) − rnea(q, v, a, fext) = Σ_k J_kᵀ wrench_k``.

    The right side by virtual work with finite-difference Jacobians of the COM positions
    and angles (central differences, step 1e-6: truncation ~1e-12 relative).
    """
    pe = engines.get_engine("pinocchio", seq15)
    s = pe.solve(9.0, seq15.initial_base_state + np.array([0.1, 0.05, 0.2, 0.3, -0.1, 0.2]))
    zero = pin.StdVec_Force()
    for _ in range(pe.pmodel.njoints):
        zero.append(pin.Force.Zero())
    gen = (pin.rnea(pe.pmodel, pe.pdata, s.q, s.v, s.a, zero)
           - pin.rnea(pe.pmodel, pe.pdata, s.q, s.v, s.a, pe._fext))
    h = 1e-6
    vw = np.empty(pe.pmodel.nv)
    for i in range(pe.pmodel.nv):
        dq = np.zeros(pe.pmodel.nq)
        dq[i] = h
        sp, _ = pe._states(s.q + dq, s.v)
        sm, _ = pe._states(s.q - dq, s.v)
        dc = (sp.com - sm.com) / (2 * h)
        dth = (sp.angle - sm.angle) / (2 * h)
        vw[i] = np.sum(dc * s.force) + np.sum(dth * s.torque)
    np.testing.assert_allclose(gen, vw, rtol=0.0, atol=1e-7 * np.abs(vw).max())
