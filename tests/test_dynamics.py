"""Physics of the whole solve: conservation laws, natural periods, energy, convergence."""
import numpy as np
import pytest

import engines
from hmm_core import HMMSolver, System, rk4_step, simulate
from hmm_core.problem.geometry import area_centroid, clip_below, transform

from conftest import DATA, PAPER, SCEN


def _system_com_and_momentum(solver, t, state):
    _, _, _, s, _ = solver.kinematics(t, state)
    m = np.array([b.mass for b in solver.model.bodies])
    I = np.array([b.inertia for b in solver.model.bodies])
    G = m @ s.com / m.sum()
    p = m @ s.com_vel
    # angular momentum about the world origin
    L = float(np.sum(I * s.omega + m * (s.com[:, 0] * s.com_vel[:, 1] - s.com[:, 1] * s.com_vel[:, 0])))
    return G, p, L, float(np.sum(m * np.linalg.norm(s.com_vel, axis=1)))


@pytest.mark.parametrize("engine", ["hmm", "pinocchio", "mujoco", "mujoco-native"])
def test_momentum_and_com_conserved_without_external_loads(paper_seq15, engine):
    """Gravity, water and wind off: internal joint torques cannot move G or create momentum."""
    sysf = paper_seq15.with_loads(gravity=False, hydrostatics=False, damping=False,
                                  waves=False, wind=False).with_scenario(t_end=16.0)
    sol = HMMSolver(sysf.model, sysf.scenario.schedule, sysf.loads)
    res = engines.run(sysf, engine)
    G0, _, _, _ = _system_com_and_momentum(sol, 0.0, res.base[0])
    scale = 0.0
    worst_G = worst_p = worst_L = 0.0
    for t, st in zip(res.t, res.base):
        G, p, L, internal = _system_com_and_momentum(sol, t, st)
        scale = max(scale, internal)
        worst_G = max(worst_G, np.max(np.abs(G - G0)))
        worst_p = max(worst_p, np.max(np.abs(p)))
        worst_L = max(worst_L, abs(L))
    assert scale > 1000.0                      # the bodies really move (kg m/s)
    assert worst_G <= 1e-9                     # m
    assert worst_p <= 1e-9 * scale             # kg m/s, relative to Σ m|v|
    assert worst_L <= 1e-9 * scale * 5.0       # kg m²/s, lever ~ 5 m


@pytest.mark.slow
def test_still_water_horizontal_com_fixed(paper_seq15):
    """c_x = 0 and no wind: no horizontal force at all, so G_x stays put during spreading.

    The drift that remains is RK4's O(dt⁴) truncation error of the momentum
    (measured: 2.9e-9 m at 15 s with dt = 0.005 s, 1.8e-10 m with dt = 0.0025 s),
    so this check runs at dt = 0.0025 s, through the spreading and 5 s beyond.
    """
    assert all(b.damping[0] == 0.0 for b in paper_seq15.model.bodies)
    sysf = paper_seq15.with_scenario(dt=0.0025, t_end=20.0)
    sol = HMMSolver(sysf.model, sysf.scenario.schedule, sysf.loads)
    res = simulate(sysf, sol)
    gx = [_system_com_and_momentum(sol, t, s)[0][0] for t, s in zip(res.t, res.base)]
    sway = np.array(res.base_com)[:, 0]
    assert np.ptp(sway) > 0.3                 # the base does sway (paper: ~0.5 m)
    assert np.max(np.abs(np.array(gx) - gx[0])) <= 1e-9


def _free_decay(system, state0, t_end):
    sysf = system.with_loads(damping=False).with_scenario(t_end=t_end, output_dt=0.005)
    res = simulate(sysf, engines.get_engine("hmm", sysf), initial_state=state0)
    return np.array(res.t), np.array(res.base)


def _period(t, x):
    """Mean period from upward zero crossings (linear interpolation)."""
    x = x - x.mean()
    i = np.where((x[:-1] < 0) & (x[1:] >= 0))[0]
    tc = t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i])
    return float(np.mean(np.diff(tc)))


def test_small_free_heave_period(paper_still):
    m = paper_still.model
    env = m.environment
    mass = m.total_mass
    A_wp = 3.3 * 13.0
    T_ref = 2 * np.pi * np.sqrt(mass / (env.rho_water * env.g * A_wp))
    s0 = paper_still.initial_base_state.copy()
    s0[1] += 0.01
    t, b = _free_decay(paper_still, s0, 12.0)
    assert _period(t, b[:, 1]) == pytest.approx(T_ref, rel=5e-3)


def test_small_free_roll_period(paper_still):
    m = paper_still.model
    eq = paper_still.equilibrium
    sol = HMMSolver(m, paper_still.scenario.schedule, paper_still.loads)
    _, _, _, s, _ = sol.kinematics(0.0, paper_still.initial_base_state)
    masses = np.array([b.mass for b in m.bodies])
    G = masses @ s.com / masses.sum()
    I_G = sum(b.inertia + b.mass * np.sum((s.com[b.index] - G) ** 2) for b in m.bodies)
    T_ref = 2 * np.pi * np.sqrt(I_G / (m.total_mass * m.environment.g * eq.GM))
    # turn the stowed system by 0.005 rad about G
    phi = 0.005
    s0 = paper_still.initial_base_state.copy()
    o = s0[:2] - G
    c, sn = np.cos(phi), np.sin(phi)
    s0[:2] = G + (c * o[0] - sn * o[1], sn * o[0] + c * o[1])
    s0[2] += phi
    t, b = _free_decay(paper_still, s0, 3.5 * T_ref)
    assert _period(t, b[:, 2]) == pytest.approx(T_ref, rel=5e-3)


def _energy(system, solver, t, state):
    m = system.model
    env = m.environment
    _, _, _, s, _ = solver.kinematics(t, state)
    E = 0.0
    for b in m.bodies:
        k = b.index
        E += 0.5 * b.mass * s.com_vel[k] @ s.com_vel[k] + 0.5 * b.inertia * s.omega[k] ** 2
        E += b.mass * env.g * s.com[k, 1]
        if b.hull is not None:
            sub = clip_below(transform(b.hull, s.origin[k], s.angle[k]))
            if len(sub):
                a, c = area_centroid(sub)
                if a > 0:
                    E -= env.rho_water * env.g * b.length * a * c[1]   # buoyancy potential
    return E


@pytest.mark.slow
def test_energy_change_equals_joint_work(paper_seq15):
    """No damping, wind or waves: ΔE (kinetic + gravity + buoyancy potential) = ∫ Σ τ_i q̇_i dt.

    The work is integrated by the same RK4 as the state. Where a hull edge
    crosses the waterline the buoyancy is only continuous (its stiffness jumps
    by ρ g L × edge length), and RK4 loses order at those instants: over the
    spreading the balance is 2.4e-6 of the work at dt = 0.005 s and 5e-7 at
    dt = 0.00125 s, which this check uses.
    """
    sysf = paper_seq15.with_loads(damping=False, waves=False, wind=False)
    sol = HMMSolver(sysf.model, sysf.scenario.schedule, sysf.loads)
    sched = sysf.scenario.schedule

    def f(t, y):
        a, tau = sol.accelerations(t, y[:6])
        qd = sched(t)[1]
        return np.concatenate((y[3:6], a, [tau @ qd[1:]]))

    dt = 0.00125
    y = np.concatenate((sysf.initial_base_state, [0.0]))
    E0 = _energy(sysf, sol, 0.0, y[:6])
    worst, work_max = 0.0, 0.0
    n = int(round(15.0 / dt))
    for i in range(n):
        y = rk4_step(f, i * dt, y, dt)
        if (i + 1) % 40 == 0:
            t = (i + 1) * dt
            dE = _energy(sysf, sol, t, y[:6]) - E0
            worst = max(worst, abs(dE - y[6]))
            work_max = max(work_max, abs(y[6]))
    assert work_max > 1e4                    # J: the joints do real work
    assert worst <= 1e-6 * work_max


def test_halving_dt_changes_outputs_below_1e4_of_range(paper_seq15):
    a = engines.simulate(paper_seq15, "hmm")
    b = engines.simulate(paper_seq15.with_scenario(dt=paper_seq15.scenario.dt / 2), "hmm")
    assert len(a) == len(b) == 701
    for c in a.columns:
        rng = np.ptp(a[c].to_numpy())
        if rng == 0.0:
            assert np.max(np.abs(b[c] - a[c])) == 0.0
            continue
        assert np.max(np.abs(b[c] - a[c])) <= 1e-4 * rng, c


def test_stowed_equilibrium_is_at_rest():
    s = System.from_files(PAPER, DATA / "still.toml")
    acc, tau = engines.get_engine("hmm", s).accelerations(0.0, s.initial_base_state)
    assert np.max(np.abs(acc)) <= 1e-9
    g = 9.81
    # holding torques of the folded decks (parent on child, counter-clockwise +)
    assert tau[0] == pytest.approx(6500 * g * 1.65, rel=1e-9)
    assert tau[1] == pytest.approx(-6500 * g * 1.21, rel=1e-9)
    assert tau[2] == pytest.approx(-6500 * g * 1.21, rel=1e-9)
