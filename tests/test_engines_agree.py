"""All engines against the homogeneous-matrix solver: trajectories, equilibrium, conservation."""
import itertools

import numpy as np
import pytest

import engines
from hmm_core import System
from hmm_core.loads.hydrostatics import solve_equilibrium, static_states

from conftest import DATA, PAPER
from validation.reporting.agreement import TOLERANCE, compare_frames, tier

ENGINES = ["hmm", "hmm-reference", "pinocchio", "mujoco", "mujoco-native"]
#: the pairs with the plain numpy reference run in the slow tier (its 6 s runs take 4–5 s
#: each); the compiled hmm is held to it per call everywhere and over whole runs in
#: tests/test_fast.py
PAIRS = [pytest.param(p, id="~".join(p),
                      marks=[pytest.mark.slow] if "hmm-reference" in p else [])
         for p in itertools.combinations(ENGINES, 2)]
CASES = ["traj-static", "traj-waves", "traj-wind", "traj-fluct"]


@pytest.fixture(scope="module")
def tables():
    """``tables(case, engine)``: the engine's table of the case, each run once, on demand."""
    done = {}

    def table(case, engine):
        if (case, engine) not in done:
            s = System.from_files(PAPER, DATA / f"{case}.toml")
            done[case, engine] = engines.simulate(s, engine)
        return done[case, engine]
    return table


@pytest.mark.parametrize("pair", PAIRS)
@pytest.mark.parametrize("case", CASES)
def test_trajectories_agree(tables, case, pair):
    """Every engine pair, every quantity, within its tier's tolerance (the report's rule)."""
    a, b = (tables(case, e) for e in pair)
    assert list(a.columns) == list(b.columns) and len(a) == len(b)
    tol = TOLERANCE[tier(*pair)]
    for q, m in compare_frames(a, b).items():
        assert m["rel_range"] <= tol, (q, m)
    # the columns the report does not rate are identical: time, prescribed angles, wind
    for col in ["t", "q2", "q3", "q4", "wind_speed"]:
        assert np.max(np.abs(a[col] - b[col])) <= 1e-12, col


def rigid_answer(system, t, base_state):
    """Closed form for the stowed system (q = q̇ = q̈ = 0) at rest in any pose: it moves as one
    rigid body, so ``M ä = Q`` with ``M`` its 3×3 mass matrix in the base-origin coordinates
    ``(x, y, θ)`` (Σ over bodies of ``[[m, 0, −m r_y], [0, m, m r_x], [−m r_y, m r_x,
    m |r|² + I]]``, ``r`` = COM − base origin) and ``Q`` the loads' force and moment about the
    base origin; then each joint torque from the angular momentum balance of its subtree
    about its hinge: ``τ_i = Σ_k [(c_k − h_i) × (m_k a_k − F_k) + I_k α − τ_k]``.
    Returns ``(base_acc, joint_torques)``."""
    model = system.model
    st = static_states(model, base_state[:3])
    F, tau = system.loads.evaluate(t, st)
    o = np.asarray(base_state[:2])
    M = np.zeros((3, 3))
    Q = np.zeros(3)
    for b in model.bodies:
        k = b.index
        rx, ry = st.com[k] - o
        m = b.mass
        M += [[m, 0.0, -m * ry], [0.0, m, m * rx], [-m * ry, m * rx, m * (rx * rx + ry * ry) + b.inertia]]
        Q += [F[k, 0], F[k, 1], tau[k] + rx * F[k, 1] - ry * F[k, 0]]
    ax, ay, al = np.linalg.solve(M, Q)
    out = np.zeros(model.n - 1)
    for i in range(1, model.n):
        h = st.origin[i]
        for k in model.subtree(i):
            b = model.bodies[k]
            rx, ry = st.com[k] - o
            a = np.array([ax - al * ry, ay + al * rx])          # COM acceleration (ω = 0)
            d = st.com[k] - h
            f = b.mass * a - F[k]
            out[i - 1] += d[0] * f[1] - d[1] * f[0] + b.inertia * al - tau[k]
    return np.array([ax, ay, al]), out


@pytest.mark.parametrize("engine", ["hmm", "hmm-reference", "pinocchio", "mujoco"])
def test_engine_holds_stowed_equilibrium_and_answers_perturbed_rest_states(engine):
    """At the stowed equilibrium nothing accelerates (draft 0.9097 m, GM 0.2728 m); displaced
    from it at rest (heave, roll and sway up to 0.1 m / 0.1 rad), every engine gives the rigid
    body's exact answer ``M⁻¹ Q`` and the subtree torques (1e-9 relative): a wrong mass, COM or
    inertia anywhere in an engine would show here, where the zero load at equilibrium hides it."""
    s = System.from_files(PAPER, DATA / "still.toml")
    eq = solve_equilibrium(s.model)
    assert eq.draft == pytest.approx(0.9097, abs=1e-4) and eq.GM == pytest.approx(0.2728, abs=1e-4)
    eng = engines.get_engine(engine, s)
    acc, tau = eng.accelerations(0.0, s.initial_base_state)
    assert np.max(np.abs(acc)) <= 1e-9
    rng = np.random.default_rng(4)
    for _ in range(6):
        y = s.initial_base_state + np.r_[rng.uniform(-0.1, 0.1, 3), 0.0, 0.0, 0.0]
        t = float(rng.uniform(0.0, 5.0))
        a, tq = eng.accelerations(t, y)
        a_ref, tq_ref = rigid_answer(s, t, y)
        assert np.max(np.abs(a_ref)) > 0.05                      # a real restoring motion
        assert np.max(np.abs(a - a_ref)) <= 1e-9 * np.max(np.abs(a_ref)), (a, a_ref)
        assert np.max(np.abs(tq - tq_ref)) <= 1e-9 * np.max(np.abs(tq_ref)), (tq, tq_ref)
    f = engines.simulate(s.with_scenario(t_end=2.0), engine)
    assert f[["sway", "heave", "roll"]].abs().to_numpy().max() <= 1e-9


@pytest.mark.parametrize("engine", ["pinocchio", "mujoco", "mujoco-native"])
def test_engine_keeps_horizontal_com_in_still_water(engine):
    """c_x = 0, no wind: the horizontal COM stays fixed (1e-9 m; dt = 0.00125 s for this fast T = 4 s case)."""
    s = System.from_files(PAPER, DATA / "traj-static.toml").with_scenario(dt=0.00125)
    res = engines.run(s, engine)
    hmm = engines.get_engine("hmm", s)
    m = np.array([b.mass for b in s.model.bodies])
    gx = []
    for t, b in zip(res.t, res.base):
        st = hmm.body_states(t, b)
        gx.append(m @ st.com[:, 0] / m.sum())
    assert np.ptp(np.array(res.base_com)[:, 0]) > 0.1
    assert np.max(np.abs(np.array(gx) - gx[0])) <= 1e-9
