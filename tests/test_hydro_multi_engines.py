"""Every wet hull's hydrodynamics in the time domain (hmm_core.hydrodynamics.cummins, docs/hydro.md,
"Several hulls in the time domain"): a multi-hull database in ``[hydrodynamics]``.

* the spread bay (``models/paper_4body_spread_bem.toml``, three hulls, 9 dofs): per call, every
  exact engine gives the same answer held spread in BEM waves and while the joints move;
  trajectories agree to their tier (slow);
* the spread start: the joints held at q2 = +180°, q3 = q4 = −90° from t = 0 in both
  schedules, the bay at rest at its floating equilibrium there, and the joint torques that hold
  it worked out by hand from the decks' weight and buoyancy;
* the coupled A∞ of the held (rigid) bay is the rigid-body added mass: ``(M_P + A_P) a_P = M_P
  a_P⁰`` with ``A_P = Σ_kl T_kᵀ A_kl T_l`` moved by the rigid-body transforms of the database's
  own reference points (not the engines' chain kinematics);
* random floating trees with a random choice of wet hulls, coupled by sub-blocks of the spread
  bay's database: every exact engine agrees per call (property test);
* a database of another model is refused in one line; a run that leaves the database's
  configuration says so.
"""
from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from hypothesis import assume, given, note, settings
from hypothesis import strategies as st

import engines
from hmm_core import System
from hmm_core.hydrodynamics import cummins
from hmm_core.hydrodynamics.cummins import HydroSpec
from hmm_core.hydrodynamics.database import load_multi, transform_matrix
from hmm_core.loads.hydrostatics import static_states
from hmm_core.problem.errors import InputError
from hmm_core.problem.model import load_model
from hmm_core.problem.scenario import load_scenario_data
from validation.reporting.agreement import TOLERANCE, compare_frames, tier

from conftest import PAPER, ROOT, examples
from strategies import build_system, cases, states
from test_hydro_engines import EXACT, PER_CALL, random_states, rel_diff  # the single hull's

SPREAD = ROOT / "models" / "paper_4body_spread_bem.toml"
DATABASE = ROOT / "models" / "paper_4body.spread.hydro.nc"


def held(model, *, t_end=3.0, waves="bem", height=0.2, period=4.0):
    data = {"name": "held-spread", "t_end": t_end, "start": "spread"}
    if waves:
        data["waves"] = {"height": height, "period": period, "excitation": waves}
    return load_scenario_data(data, model, "held-spread")


def spreading(model, t_end=3.0):
    T = t_end - 0.5
    data = {"name": "spreading", "t_end": t_end, "spreading": {"form": "custom", "stage": [
        {"joint": "deck2", "start": 0.0, "end": 0.5 * T, "delta_deg": 180.0},
        {"joint": "link3", "start": 0.3 * T, "end": T, "delta_deg": -90.0},
        {"joint": "deck4", "start": 0.5 * T, "end": T, "delta_deg": -90.0}]},
        "waves": {"height": 0.3, "period": 5.0, "excitation": "bem"}}
    return load_scenario_data(data, model, "spreading")


@pytest.fixture(scope="module")
def spread_model():
    return load_model(SPREAD)


def agree_per_call(system, rng, k=4):
    built = {e: engines.get_engine(e, system) for e in EXACT}
    for t, y, z in random_states(system, rng, k, offset=(0.3, 0.05, 0.05),
                                 speed=(0.3, 0.2, 0.1)):
        got = {e: tuple(map(np.asarray, eng.accelerations(t, y, z))) for e, eng in built.items()}
        assert_agree(got, t)
    return built, got


def assert_agree(got, t):
    """Every pair of engines' ``(base_acc, torques)`` within :data:`PER_CALL`."""
    for x, w in itertools.combinations(EXACT, 2):
        ea = rel_diff(got[x][0], got[w][0], 1e-9)
        et = rel_diff(got[x][1], got[w][1], 1e-6)
        assert ea <= PER_CALL and et <= PER_CALL, (x, w, ea, et, t)


def test_the_spread_model_is_the_paper_model_plus_the_table(spread_model):
    plain = load_model(PAPER)
    assert spread_model.environment == plain.environment
    for a, b in zip(plain.bodies, spread_model.bodies, strict=True):
        for f in dataclasses.fields(a):
            va, vb = getattr(a, f.name), getattr(b, f.name)
            if isinstance(va, np.ndarray) or isinstance(vb, np.ndarray):
                assert (va is None) == (vb is None) and (va is None or np.array_equal(va, vb))
            else:
                assert va == vb, f.name
    assert spread_model.hydrodynamics.database.resolve() == DATABASE.resolve()


def test_the_spread_bay_agrees_per_call_held_and_while_spreading(spread_model):
    s = System(spread_model, held(spread_model))
    hy = s.hydro
    assert list(hy.hulls) == [0, 1, 3] and hy.d == 9 and hy.aux_size > 0 and hy.Fa is not None
    assert s.configuration_offset is None
    agree_per_call(s, np.random.default_rng(11))
    moving = System(spread_model, spreading(spread_model))
    assert moving.configuration_offset == pytest.approx(180.0)
    agree_per_call(moving, np.random.default_rng(12))


def test_the_decks_hydrodynamics_change_the_joint_torques(spread_model):
    """Not a no-op on the decks: the coupled added mass and memory move M2–M4, and switching the
    database for the base-only one changes them too."""
    s = System(spread_model, held(spread_model))
    rng = np.random.default_rng(13)
    y = s.initial_base_state.copy()
    y[3:] = [0.2, 0.1, 0.05]
    z = rng.normal(size=s.loads.aux_size) * 0.05
    plain = dataclasses.replace(spread_model, hydrodynamics=None)
    s0 = System(plain, held(plain, waves=None))
    for e in EXACT:
        _, t1 = engines.get_engine(e, s).accelerations(1.0, y, z)
        _, t0 = engines.get_engine(e, s0).accelerations(1.0, y)
        assert np.min(np.abs(t1 - t0)) > 1e2, (e, t1, t0)      # N·m on every joint


def test_held_spread_torques_by_hand():
    """The paper's system held spread at rest (no hydrodynamics): each deck's weight and buoyancy
    about its hinge. Equilibrium by hand: ρ L B (d_b + 2 d_d) = 40 000 kg with the decks' bottoms
    0.76 m above the keel (d_d = d_b − 0.76): d_b = (40 000 / (1025 · 13 · 3.3) + 1.52) / 3.
    Deck 2 (rotated 180° about its hinge at x = −1.65) has its COM and its buoyancy centre at x
    = −3.30, 1.65 m outboard; deck 4's hinge (link3 at x = 1.21 turned −90°, 0.88 m up it) is
    at x = 2.09, its COM and buoyancy centre at x = 3.30, 1.21 m outboard; link3's hinge at x =
    1.21 carries deck 4 at 2.09 m. With W = 6500 g and F = ρ g L · 3.3 d_d, the torques that
    hold the decks are τ2 = 1.65 (F − W)·(−1)… written out below."""
    model = load_model(PAPER)
    s = System(model, held(model, waves=None))
    rho, g, L = 1025.0, 9.81, 13.0
    d_b = (40000.0 / (rho * L * 3.3) + 1.52) / 3.0
    d_d = d_b - 0.76
    assert -s.equilibrium.y == pytest.approx(d_b, rel=1e-9)
    assert s.equilibrium.theta == pytest.approx(0.0, abs=1e-12)
    W, F = 6500.0 * g, rho * g * L * 3.3 * d_d
    # moment of gravity and buoyancy about each hinge (counter-clockwise +), then τ = −moment
    tau2 = -((-1.65) * (F - W))
    tau4 = -(1.21 * (F - W))
    tau3 = -(2.09 * (F - W))
    y = s.initial_base_state
    for e in EXACT + ["mujoco-native", "drake-native"]:
        acc, tq = engines.get_engine(e, s).accelerations(0.0, y)
        np.testing.assert_allclose(acc, 0.0, atol=1e-9)
        np.testing.assert_allclose(tq, [tau2, tau3, tau4], rtol=1e-9, err_msg=e)
    # the held schedule: spread from t = 0, nothing moving, in both forms
    for t in (0.0, 0.7, 2.9):
        for q, qd, qdd in (s.scenario.schedule(t), s.scenario.schedule.reference(t)):
            np.testing.assert_allclose(np.degrees(q), [0.0, 180.0, -90.0, -90.0], atol=1e-12)
            assert not np.any(qd) and not np.any(qdd)


def test_the_held_bay_stays_at_rest(spread_model):
    s = System(spread_model, held(spread_model, waves=None))
    df = engines.simulate(s, "hmm")
    for c in ("sway", "heave", "roll"):
        assert np.max(np.abs(df[c].to_numpy())) < 1e-9, c


def test_coupled_added_mass_of_the_rigid_bay_closed_form(spread_model):
    """Held, no waves, no radiation: the bay is one rigid body and the coupled A∞ acts as
    ``A_P = Σ_kl T_kᵀ A_kl T_l`` about any point P (T_k the rigid transform from P to hull k's
    reference point). With no roll rate: ``(M_P + A_P) a_P = M_P a_P⁰``."""
    spec = dataclasses.replace(spread_model.hydrodynamics, radiation=False)
    with_am = dataclasses.replace(spread_model, hydrodynamics=spec)
    without = dataclasses.replace(spread_model, hydrodynamics=None)
    s1 = System(with_am, held(with_am, waves=None))
    s0 = System(without, held(without, waves=None))
    db = load_multi(DATABASE)
    A = 0.5 * (db.A_inf + db.A_inf.T)
    q = s1.scenario.schedule(0.0)[0]
    P = np.array([0.0, s1.equilibrium.y])                 # the base origin at rest
    rng = np.random.default_rng(14)
    for _ in range(3):
        y = s1.initial_base_state.copy()
        y[:2] += rng.uniform([-0.3, -0.02], [0.3, 0.02])
        y[3:5] = rng.uniform(-0.4, 0.4, 2)
        Pk = db.references + (y[:2] - s1.initial_base_state[:2])    # θ unchanged: translated
        Pn = P + (y[:2] - s1.initial_base_state[:2])
        T = [transform_matrix(p, Pn) for p in Pk]
        A_P = sum(T[i].T @ A[3 * i:3 * i + 3, 3 * j:3 * j + 3] @ T[j]
                  for i in range(3) for j in range(3))
        st_ = static_states(s1.model, (y[0], y[1], y[2]), q)
        M_P = np.zeros((3, 3))
        for b in s1.model.bodies:
            Tb = transform_matrix(st_.com[b.index], Pn)
            M_P += Tb.T @ np.diag([b.mass, b.mass, b.inertia]) @ Tb
        for e in EXACT:
            a1, _ = engines.get_engine(e, s1).accelerations(0.2, y)
            a0, _ = engines.get_engine(e, s0).accelerations(0.2, y)
            lhs, rhs = (M_P + A_P) @ a1, M_P @ a0      # a_P = a_O: P is the base origin
            assert np.max(np.abs(lhs - rhs)) <= 1e-9 * np.max(np.abs(rhs)), (e, lhs, rhs)


def test_a_database_of_another_model_is_refused_in_one_line(spread_model):
    other = dataclasses.replace(spread_model, bodies=tuple(
        dataclasses.replace(b, hull=None, damping=np.zeros(3)) if b.name == "deck4"
        else b for b in spread_model.bodies))
    with pytest.raises(InputError) as ei:
        System(other, held(other))
    text = str(ei.value)
    assert "\n" not in text and "hull_bodies" in text and "deck4" in text
    shallow = dataclasses.replace(spread_model, bodies=tuple(
        dataclasses.replace(b, hinge=np.asarray(b.hinge) + [0.0, 0.1]) if b.name == "deck2"
        else b for b in spread_model.bodies))
    with pytest.raises(InputError) as ei:
        System(shallow, held(shallow))
    assert "draft" in str(ei.value) and "hydro_multi.py" in str(ei.value)


# --------------------------------------------------------------------------- random models

def sub_database(bodies, refs, n):
    """Hulls ``bodies`` (0-based) of an n-body model, coupled by the spread bay's first
    ``len(bodies)`` hulls' blocks (a principal block of an SPD A∞ is SPD), with their
    reference points at ``refs`` (world, model at rest at the origin, q = 0)."""
    db = load_multi(DATABASE)
    N = len(bodies)
    d = 3 * N
    key = f"<spread-bay blocks of {N} hulls>"
    return dataclasses.replace(
        db, A=db.A[:, :d, :d], B=db.B[:, :d, :d], F=db.F[:, :d], F_FK=db.F_FK[:, :d],
        F_diff=db.F_diff[:, :d], A_inf=db.A_inf[:d, :d], C=db.C[:d, :d], dofs=db.dofs[:d],
        hulls=tuple(f"b{k + 1}" for k in bodies), references=np.asarray(refs, dtype=float),
        source=key, attrs={"hull_bodies": np.asarray(bodies) + 1,
                           "joint_angles_deg": np.zeros(n), "base_state": np.zeros(3),
                           "configuration": "drawn"})


@settings(max_examples=examples(15), deadline=None)
@given(data=st.data())
def test_random_models_with_several_hulls_agree_per_call(data):
    """The wet hulls (one to three, any bodies with a hull of a random floating tree: any
    listing order, massless links) coupled by the spread bay's blocks: the algebra of the
    coupled option does not depend on the hulls, so every exact engine must agree per call."""
    case = data.draw(cases(max_bodies=6))
    wet = [b.index for b in case.model.bodies if b.hull is not None]
    chosen = data.draw(st.lists(st.sampled_from(wet), min_size=1, max_size=min(3, len(wet)),
                                unique=True))
    from hmm_core.loads.hydrostatics import body_poses

    origin, angle = body_poses(case.model, (0.0, 0.0, 0.0))
    refs = [origin[k] + np.array(data.draw(st.tuples(st.floats(-1.0, 1.0),
                                                     st.floats(-0.5, 0.5))))
            for k in chosen]
    db = sub_database(chosen, refs, case.model.n)
    original = cummins.database
    cummins.database = lambda path: db
    try:
        _check_random(data, case, chosen)
    finally:
        cummins.database = original


def _check_random(data, case, chosen):
    spec = HydroSpec(database=DATABASE, added_mass=data.draw(st.booleans()),
                     radiation=data.draw(st.booleans()))
    model = dataclasses.replace(case.model, hydrodynamics=spec)
    sc = dict(case.scenario)
    sc["waves"] = {**sc["waves"], "period": data.draw(st.floats(2.0, 12.0)),
                   "excitation": data.draw(st.sampled_from(["bem", "eq25"]))}
    case = dataclasses.replace(case, model=model, scenario=sc)
    system = build_system(case)
    assume(system is not None)
    note(case.describe() + f"\nwet hulls {chosen}")
    assert list(system.hydro.hulls) == chosen
    built = {e: engines.get_engine(e, system) for e in EXACT}
    m = system.loads.aux_size
    for _ in range(2):
        t, y = data.draw(states(system))
        z = np.array(data.draw(st.lists(st.floats(-0.1, 0.1), min_size=m, max_size=m)))
        got = {e: tuple(map(np.asarray, eng.accelerations(t, y, z))) for e, eng in built.items()}
        assert_agree(got, t)
    assert math.isfinite(float(np.sum(got["hmm"][0])))


@pytest.mark.slow
def test_exact_engines_agree_on_spread_bay_trajectories(spread_model):
    for sc in (held(spread_model, t_end=2.0), spreading(spread_model, t_end=2.0)):
        system = System(spread_model, sc)
        frames = {e: engines.simulate(system, e) for e in EXACT}
        for x, w in itertools.combinations(EXACT, 2):
            tol = TOLERANCE[tier(x, w)]
            for qn, mm in compare_frames(frames[x], frames[w]).items():
                assert mm["rel_range"] <= tol, (sc.name, x, w, qn, mm)


def test_a_subset_of_the_hulls_keeps_the_others_quasi_static():
    """``hulls = ["base"]`` (models/paper_4body_spread_qs.toml): the base hull's blocks of the
    coupled database alone; the decks get no hydrodynamic load; every exact engine agrees."""
    qs = load_model(ROOT / "models" / "paper_4body_spread_qs.toml")
    assert qs.hydrodynamics.hulls == ("base",)
    s = System(qs, held(qs))
    db = load_multi(DATABASE)
    assert list(s.hydro.hulls) == [0] and s.hydro.d == 3
    np.testing.assert_allclose(s.hydro.A_inf_database,
                               0.5 * (db.A_inf[:3, :3] + db.A_inf[:3, :3].T))
    np.testing.assert_allclose(s.hydro.A_inf, s.hydro.A_inf_database + s.hydro.A_shift)
    np.testing.assert_allclose(s.hydro.Fa, db.F[:, :3][np.argmin(np.abs(db.omega - 2 * math.pi
                                                                     / 4.0))] * 0.1, rtol=0.05)
    agree_per_call(s, np.random.default_rng(15), k=2)
    st_ = engines.get_engine("hmm", s).body_states(1.0, s.initial_base_state)
    z = np.random.default_rng(16).normal(size=s.loads.aux_size)
    f, tq = s.loads.evaluate(1.0, st_, z)
    plain = dataclasses.replace(qs, hydrodynamics=None)
    f0, tq0 = System(plain, held(plain, waves=None)).loads.evaluate(1.0, st_)
    np.testing.assert_array_equal(f[1:], f0[1:])          # the decks: hydrostatics alone
    np.testing.assert_array_equal(tq[1:], tq0[1:])
    assert np.max(np.abs(f[0] - f0[0])) > 1.0
    bad = dataclasses.replace(qs, hydrodynamics=dataclasses.replace(qs.hydrodynamics,
                                                                    hulls=("link3",)))
    with pytest.raises(InputError) as ei:
        System(bad, held(bad))
    assert "hydrodynamics.hulls" in str(ei.value) and "deck2" in str(ei.value)


def test_the_held_bay_rides_long_waves_in_the_frequency_domain(spread_model):
    """The coupled frequency-domain model of the held bay (validation/hydro_multi_timedomain.py)
    in the longest waves of the grid (62.8 s): the bay rides the wave (heave amplitude = wave
    amplitude, roll = the wave slope k a, within 3 %), and the joint torques nearly vanish: each
    deck's Froude–Krylov pressure balances the change of its buoyancy as it rides the wave,
    ρ g A_wp a at the deck's centre, 1.65 m (M2), 2.09 m (M3), 1.21 m (M4) from the hinge; what
    is left is below 1.5 % of that moment (the mesh's pressure against our exact clipping)."""
    from validation.hydro_multi_timedomain import FrequencyModel

    fd = FrequencyModel(spread_model)
    w, a = 0.1, 1.0
    r = fd.response(w, a)
    Xc = fd.T_com @ r["X"]
    assert abs(Xc[1]) == pytest.approx(a, rel=0.03)
    assert abs(r["X"][2]) == pytest.approx(w * w / 9.81 * a, rel=0.03)
    buoyancy = 1025.0 * 9.81 * 3.3 * 13.0 * a
    for tau, arm in zip(r["torques"], (1.65, 2.09, 1.21)):
        assert abs(tau) < 0.015 * buoyancy * arm, (tau, buoyancy * arm)


@pytest.mark.slow
def test_the_spread_bay_time_domain_against_the_coupled_frequency_domain(spread_model):
    """docs/hydro/report-paper_4body_spread_bem-td.md at 4 and 10 s, and the free decays: the
    time domain equals its own frequency-domain model (the fit's radiation) to 0.1 % in every
    motion and torque, and the database's frequency domain within 2 % in every motion and in
    M2–M4 and in every hull's sway, heave and roll (0.3 % at 4 s and 10 s with A∞ shifted to
    the database's band; 2.3 % and 3.2 % without: docs/hydro.md, "A∞ of the time domain"). The
    report's shift is the engines'."""
    from validation.hydro_multi_timedomain import run_check

    check = run_check(spread_model, periods=(4.0, 10.0))
    for r in check["rows"]:
        assert max(r["rest_part"].values()) <= 1e-3, (r["period"], r["rest_part"])
        assert max(r["error"].values()) <= 0.02, (r["period"], r["error"])
        # every hull's sway, heave and roll (the decks' heave carries the roll's lever arm)
        assert np.max(r["hulls_error"]) <= 0.02, (r["period"], r["hulls_error"])
        np.testing.assert_allclose(r["hulls_td"][:, 2], r["td"]["roll"], rtol=1e-12)
    np.testing.assert_array_equal(check["A_shift"], System(spread_model, held(
        spread_model)).hydro.A_shift)
    # free decays: the damped periods of the coupled frequency domain's own decay within 2 %
    for d, r in check["decays"].items():
        assert r["td"]["T_d"] == pytest.approx(r["fd"]["T_d"], rel=0.02), d
        assert r["td"]["zeta"] == pytest.approx(r["fd"]["zeta"], abs=0.03), d


def test_the_gap_model_is_the_paper_model_with_its_decks_moved_out():
    """models/paper_4body_gap.toml: each deck's hull and COM 0.5 m further along the deck (the
    rest as paper_4body.toml); spread, 0.5 m of open water between the base and each deck;
    paper_4body_gap_bem.toml is it plus its database, and every exact engine agrees per call
    on it (hulls apart: the gap resonance's coefficients)."""
    plain, gap = load_model(PAPER), load_model(ROOT / "models" / "paper_4body_gap.toml")
    bem = load_model(ROOT / "models" / "paper_4body_gap_bem.toml")
    for a, b, c in zip(plain.bodies, gap.bodies, bem.bodies, strict=True):
        assert b.mass == a.mass and b.inertia == a.inertia and np.array_equal(b.hinge, a.hinge)
        assert np.array_equal(c.com, b.com) and (c.hull is None) == (b.hull is None)
        shift = {"deck2": 0.5, "deck4": -0.5}.get(a.name, 0.0)
        np.testing.assert_allclose(b.com, a.com + [shift, 0.0])
        if a.hull is not None:
            np.testing.assert_allclose(b.hull, a.hull + [shift, 0.0])
    s = System(bem, held(bem))
    P = s.hydro.points(engines.get_engine("hmm", s).body_states(0.0, s.initial_base_state))
    np.testing.assert_allclose(np.abs(P[1:, 0]), 3.8, atol=1e-9)     # the decks' centres
    agree_per_call(s, np.random.default_rng(17), k=2)
