"""The ``[hydrodynamics]`` option in every engine (hmm_core.hydrodynamics.cummins, docs/hydro.md).

* per call, every exact engine gives the same base accelerations and joint torques with the
  added mass, the radiation memory (random auxiliary states) and the BEM wave excitation on,
  on the paper's model, on it listed in another order, and on random models (property test);
* the added mass is A∞ in the mass matrix: for the stowed (rigid) system at rest in roll
  rate, ``(M_P + A∞) a_P = M_P a_P⁰``, ``a_P⁰`` the acceleration without it (closed form);
* the radiation states integrated with the base state give the convolution of the kernel
  with the velocity history of the reference point (within the fit's bound);
* trajectories of the exact engines agree to their tier; native steppers refuse the option in
  one line (``NotApplicable``) and the runner and the report mark them n/a; the batch kernel
  refuses it and the runner runs such cases alone;
* ``paper_4body_bem.toml`` is ``paper_4body.toml`` plus the table (the same bodies).
"""
from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
from pathlib import Path
import pytest
from hypothesis import assume, given, note, settings
from hypothesis import strategies as st

import engines
from hmm_core import System
from hmm_core.compiled.batch import simulate_batch
from hmm_core.hydrodynamics.cummins import HydroSpec
from hmm_core.problem.errors import InputError, NotApplicable
from hmm_core.hydrodynamics.database import rigid_body_mass_matrix
from hmm_core.reference.integrate import full_state, rk4_step, state_rate
from hmm_core.problem.model import load_model
from hmm_core.problem.scenario import load_scenario_data
from validation.reporting.agreement import TOLERANCE, compare_frames, tier

from conftest import PAPER, ROOT, examples
from strategies import build_system, cases, states

BEM = ROOT / "models" / "paper_4body_bem.toml"
DATABASE = ROOT / "models" / "paper_4body.hydro.nc"
EXACT = ["hmm", "hmm-reference", "pinocchio", "mujoco", "drake"]
PER_CALL = 1e-12


def rel_diff(a, b, floor):
    if a.size == 0:
        return 0.0
    scale = max(float(np.max(np.abs(a))), float(np.max(np.abs(b))), floor)
    return float(np.max(np.abs(a - b))) / scale


def scenario(model, *, t_end=3.0, spread=True, waves="bem", height=0.6, period=4.0):
    data = {"name": "hydro-test", "t_end": t_end, "dt": 0.005, "output_dt": 0.05}
    if spread:       # stages by joint name: the same motion whatever the listing order
        T = t_end - 0.5
        data["spreading"] = {"form": "custom", "stage": [
            {"joint": "deck2", "start": 0.0, "end": 0.5 * T, "delta_deg": 180.0},
            {"joint": "link3", "start": 0.3 * T, "end": T, "delta_deg": -90.0},
            {"joint": "deck4", "start": 0.5 * T, "end": T, "delta_deg": -90.0}]}
    if waves:
        data["waves"] = {"height": height, "period": period, "excitation": waves}
    return load_scenario_data(data, model, "hydro-test")


@pytest.fixture(scope="module")
def bem_model():
    return load_model(BEM)


@pytest.fixture(scope="module")
def bem_system(bem_model):
    return System(bem_model, scenario(bem_model))


def random_states(system, rng, k=4, offset=(0.5, 0.2, 0.2), speed=(0.5, 0.3, 0.2)):
    """``k`` draws ``(t, y, z)``: ``y`` the initial state moved by up to ``offset`` (m, m,
    rad) at speeds up to ``speed`` (m/s, m/s, rad/s)."""
    m = system.loads.aux_size
    off, v = np.asarray(offset), np.asarray(speed)
    for _ in range(k):
        t = float(rng.uniform(0.0, system.scenario.t_end))
        y = system.initial_base_state.copy()
        y[:3] += rng.uniform(-off, off)
        y[3:] = rng.uniform(-v, v)
        # radiation states of the size a motion of this speed builds up
        z = rng.normal(size=m) * 0.05
        yield t, y, z


def check_agreement(system, rng, names=EXACT):
    built = {e: engines.get_engine(e, system) for e in names}
    for t, y, z in random_states(system, rng):
        got = {e: tuple(map(np.asarray, eng.accelerations(t, y, z))) for e, eng in built.items()}
        for x, w in itertools.combinations(names, 2):
            ea = rel_diff(got[x][0], got[w][0], 1e-9)
            et = rel_diff(got[x][1], got[w][1], 1e-6)
            assert ea <= PER_CALL and et <= PER_CALL, (x, w, ea, et, t)
    return built


def test_the_bem_model_is_the_paper_model_plus_the_table(bem_model):
    plain = load_model(PAPER)
    assert plain.hydrodynamics is None and bem_model.hydrodynamics is not None
    assert bem_model.environment == plain.environment
    for a, b in zip(plain.bodies, bem_model.bodies, strict=True):
        for f in dataclasses.fields(a):
            va, vb = getattr(a, f.name), getattr(b, f.name)
            if isinstance(va, np.ndarray) or isinstance(vb, np.ndarray):
                assert (va is None) == (vb is None) and (va is None or np.array_equal(va, vb)), f.name
            else:
                assert va == vb, f.name
    assert bem_model.hydrodynamics.database.resolve() == DATABASE.resolve()


def test_every_exact_engine_agrees_per_call_with_hydrodynamics(bem_system):
    assert bem_system.loads.aux_size > 0 and bem_system.hydro.Fa is not None
    check_agreement(bem_system, np.random.default_rng(1))


def test_the_option_changes_the_answer(bem_system):
    """Not a no-op: the added mass and the radiation states move every engine's answer."""
    rng = np.random.default_rng(2)
    t, y, z = next(random_states(bem_system, rng))
    for e in EXACT:
        eng = engines.get_engine(e, bem_system)
        a0, _ = eng.accelerations(t, y, np.zeros_like(z))
        a1, _ = eng.accelerations(t, y, z)
        assert np.max(np.abs(a1 - a0)) > 1e-6 * max(1.0, np.max(np.abs(a0))), e


def test_listing_order_does_not_matter_with_hydrodynamics(bem_model):
    # base, deck2, link3, deck4 -> base, link3, deck4, deck2 (parent-first, not the file's)
    order = [0, 2, 3, 1]
    other = bem_model.relisted(order)
    s1 = System(bem_model, scenario(bem_model))
    s2 = System(other, scenario(other))
    back = np.array(order[1:]) - 1
    for t, y, z in random_states(s1, np.random.default_rng(3), k=3):
        for e in EXACT:
            a1, t1 = engines.get_engine(e, s1).accelerations(t, y, z)
            a2, t2 = engines.get_engine(e, s2).accelerations(t, y, z)
            mapped = np.empty_like(t1)
            mapped[back] = t2
            assert rel_diff(a1, a2, 1e-9) <= PER_CALL and rel_diff(t1, mapped, 1e-6) <= PER_CALL, e


def test_added_mass_is_a_inf_in_the_mass_matrix_closed_form(bem_model):
    """Stowed, no waves, no radiation: the system is one rigid body. With no roll rate,
    the added-mass force is −A∞ a_P, so ``(M_P + A∞) a_P = M_P a_P⁰`` exactly."""
    spec = dataclasses.replace(bem_model.hydrodynamics, radiation=False)
    with_am = dataclasses.replace(bem_model, hydrodynamics=spec)
    without = dataclasses.replace(bem_model, hydrodynamics=None)
    s1 = System(with_am, scenario(with_am, spread=False, waves=None))
    s0 = System(without, scenario(without, spread=False, waves=None))
    assert s1.loads.aux_size == 0
    P = s1.hydro.db.reference
    M = rigid_body_mass_matrix(bem_model, P)
    A = s1.hydro.A_inf
    assert np.allclose(A, A.T) and A[1, 1] > 0.5 * bem_model.total_mass   # heave A∞ ~ the displaced mass
    rng = np.random.default_rng(4)
    for _ in range(3):
        # off the equilibrium (the loads are unbalanced), moving in sway and heave, no roll rate
        y = s1.initial_base_state.copy()
        y[:2] += rng.uniform([-0.3, -0.15], [0.3, 0.15])
        y[3:5] = rng.uniform(-0.4, 0.4, 2)
        for e in EXACT:
            a1, _ = engines.get_engine(e, s1).accelerations(0.2, y)
            a0, _ = engines.get_engine(e, s0).accelerations(0.2, y)
            # base-origin accelerations -> acceleration of P (θ̇ = 0: a_P = a_O + α × r)
            _, (rx, ry) = s1.hydro.point(y)
            J = np.array([[1.0, 0.0, -ry], [0.0, 1.0, rx], [0.0, 0.0, 1.0]])
            aP1, aP0 = J @ a1, J @ a0
            lhs, rhs = (M + A) @ aP1, M @ aP0
            assert np.max(np.abs(lhs - rhs)) <= 1e-9 * np.max(np.abs(rhs)), (e, lhs, rhs)
            # and it slows heave down: the heave acceleration shrinks by about M/(M + A)
            assert abs(aP1[1]) < abs(aP0[1])


def test_radiation_states_give_the_convolution_of_the_kernel(bem_model):
    """Integrate the stowed system in BEM waves with the states, then recompute the radiation
    force from the recorded velocity of P by direct convolution with K(t)."""
    from hmm_core.hydrodynamics import radiation

    system = System(bem_model, scenario(bem_model, t_end=20.0, spread=False, height=0.4,
                                        period=5.0))
    hy = system.hydro
    eng = engines.get_engine("hmm", system)
    f = state_rate(eng, system.loads)
    h = system.scenario.dt
    y = full_state(system.loads, system.initial_base_state)
    n = int(round(system.scenario.t_end / h))
    U = np.empty((n + 1, 3))
    Frad = np.empty((n + 1, 3))
    for k in range(n + 1):
        U[k] = hy.velocity(y[:6])
        Frad[k] = -hy.C_r @ y[6:]
        if k < n:
            y = rk4_step(f, k * h, y, h)
    Bs = 0.5 * (hy.db.B + np.transpose(hy.db.B, (0, 2, 1)))
    tk = np.arange(n + 1) * h
    K = radiation.kernel(hy.db.omega, Bs, tk, 3)          # (n+1, 3, 3)
    conv = np.zeros((n + 1, 3))
    for k in range(1, n + 1):                             # trapezoid of ∫ K(t − s) u(s) ds
        w = np.full(k + 1, h)
        w[0] = w[-1] = 0.5 * h
        conv[k] = -np.einsum("s,sij,sj->i", w, K[k::-1], U[:k + 1])
    # the fit's bound: 2 % of each entry's peak, integrated against |u|
    for i in range(3):
        scale = float(np.max(np.abs(conv[:, i])))
        assert scale > 0.0
        err = float(np.max(np.abs(Frad[:, i] - conv[:, i])))
        bound = sum(0.02 * np.max(np.abs(K[:, i, j])) * np.sum(np.abs(U[:, j])) * h
                    for j in range(3))
        assert err <= bound + 1e-3 * scale, (i, err, bound, scale)
        assert err <= 0.05 * scale, (i, err / scale)


@pytest.mark.slow
def test_exact_engines_agree_on_trajectories_with_hydrodynamics(bem_model):
    system = System(bem_model, scenario(bem_model, t_end=1.5))
    frames = {e: engines.simulate(system, e) for e in EXACT}
    for x, w in itertools.combinations(EXACT, 2):
        tol = TOLERANCE[tier(x, w)]
        for q, m in compare_frames(frames[x], frames[w]).items():
            assert m["rel_range"] <= tol, (x, w, q, m)
    # the motion is the hydrodynamic one: without the option the heave differs
    plain = dataclasses.replace(bem_model, hydrodynamics=None)
    other = engines.simulate(System(plain, scenario(plain, t_end=1.5, waves="eq25")), "hmm")
    assert np.max(np.abs(other["heave"].to_numpy() - frames["hmm"]["heave"].to_numpy())) > 1e-4


@pytest.mark.parametrize("name", ["mujoco-native", "drake-native"])
def test_native_steppers_refuse_the_option_in_one_line(bem_system, name):
    with pytest.raises(NotApplicable) as ei:
        engines.get_engine(name, bem_system)
    text = str(ei.value)
    assert "\n" not in text and "[hydrodynamics]" in text and name in text
    assert isinstance(ei.value, InputError)


def test_a_batch_of_bem_cases_equals_their_single_runs(bem_model):
    """The batch kernel carries the added mass, the radiation memory and the BEM excitation:
    a batch of cases with different wave periods and excitations gives each case's single
    run (engine hmm, one case) to round-off, and the runner batches such cases."""
    from engines.runner import Case, Serial, run_cases, run_one

    systems = [System(bem_model, scenario(bem_model, t_end=2.0, waves=w, period=p))
               for w, p in (("bem", 4.0), ("eq25", 3.0), ("bem", 6.0))]
    systems.append(System(bem_model, scenario(bem_model, t_end=1.0, waves="bem", height=0.0)))
    out = simulate_batch(systems, chunk_rows=7)
    for s, r in zip(systems, out):
        one = engines.simulate(s, "hmm")
        a, b = r.to_frame().to_numpy(), one.to_numpy()
        span = np.maximum(np.ptp(b, axis=0), 1.0)
        assert a.shape == b.shape
        assert np.max(np.abs(a - b) / span) < 1e-12
    sc = scenario(bem_model, t_end=0.6)
    cases_ = [Case(bem_model, sc, "hmm", key=i) for i in range(2)]
    cases_.append(Case(bem_model, sc, "mujoco-native", key=2))
    outs = {}
    run_cases(cases_, Serial(), on_outcome=lambda i, o: outs.__setitem__(i, o))
    assert outs[0].status == "ok" and outs[0].batched
    alone = run_one(cases_[0])
    a, b = outs[0].frame().to_numpy(), alone.frame().to_numpy()
    assert np.max(np.abs(a - b) / np.maximum(np.ptp(b, axis=0), 1.0)) < 1e-12
    assert outs[2].status == "n/a" and outs[2].kind == "n/a" and "mujoco-native" in outs[2].error


def test_report_marks_a_refusing_engine_na_not_failed(bem_model):
    from validation.reporting.report import ScenarioRuns, analyse

    system = System(bem_model, scenario(bem_model, t_end=0.6))
    r = ScenarioRuns("hydro", 0.1)
    for e in ("hmm", "pinocchio"):
        r.frames[e] = engines.simulate(system, e)
        r.status[e] = "ok"
    r.status["mujoco-native"] = "n/a"
    r.errors["mujoco-native"] = "engine mujoco-native cannot carry the [hydrodynamics] option"
    data = analyse([r])
    s = data["scenarios"][0]
    assert s["verdict"] == "PASS" and "mujoco-native" in s["na"] and not s["errors"]
    assert data["verdict"].startswith("PASS") and "n/a: mujoco-native" in data["verdict"]


def test_bad_hydrodynamics_input_is_one_line(tmp_path, bem_model):
    text = BEM.read_text().replace('database = "paper_4body.hydro.nc"', 'database = "missing.nc"')
    p = tmp_path / "m.toml"
    p.write_text(text)
    with pytest.raises(InputError) as ei:
        load_model(p)
    assert "hydrodynamics" in str(ei.value) and "database" in str(ei.value)
    plain = load_model(PAPER)
    with pytest.raises(InputError) as ei:
        scenario(plain, waves="bem")
    assert "waves.excitation" in str(ei.value) and "[hydrodynamics]" in str(ei.value)
    with pytest.raises(InputError) as ei:                    # outside the database's grid
        System(bem_model, scenario(bem_model, period=0.2))
    assert "waves.period" in str(ei.value)


# --------------------------------------------------------------------------- random models

@settings(max_examples=examples(40), deadline=None)
@given(data=st.data())
def test_random_models_with_hydrodynamics_agree_per_call(data):
    """The paper's database attached to random floating trees (any listing order, massless
    links): the algebra of the option is the same whatever the hull, so every exact engine must
    agree per call with added mass, radiation states and BEM waves on."""
    case = data.draw(cases(max_bodies=6))
    spec = HydroSpec(database=DATABASE, added_mass=data.draw(st.booleans()),
                     radiation=data.draw(st.booleans()))
    model = dataclasses.replace(case.model, hydrodynamics=spec)
    sc = dict(case.scenario)
    sc["waves"] = {**sc["waves"], "excitation": data.draw(st.sampled_from(["bem", "eq25"]))}
    case = dataclasses.replace(case, model=model, scenario=sc)
    system = build_system(case)
    assume(system is not None)
    note(case.describe())
    built = {e: engines.get_engine(e, system) for e in EXACT}
    m = system.loads.aux_size
    for _ in range(2):
        t, y = data.draw(states(system))
        z = np.array(data.draw(st.lists(st.floats(-0.1, 0.1), min_size=m, max_size=m)))
        got = {e: tuple(map(np.asarray, eng.accelerations(t, y, z))) for e, eng in built.items()}
        for x, w in itertools.combinations(EXACT, 2):
            ea = rel_diff(got[x][0], got[w][0], 1e-9)
            et = rel_diff(got[x][1], got[w][1], 1e-6)
            assert ea <= PER_CALL and et <= PER_CALL, (x, w, ea, et)
    assert math.isfinite(float(np.sum(got["hmm"][0])))


@pytest.mark.slow
def test_the_fit_is_cached_on_disk_and_read_back_the_same(tmp_path, monkeypatch):
    from hmm_core.hydrodynamics import cummins

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(cummins, "_FITS", {})
    db = cummins.database(DATABASE)
    fresh = cummins.radiation_model(db)
    files = list((tmp_path / "floating-multibody" / "radiation").glob("*.npz"))
    assert len(files) == 1
    monkeypatch.setattr(cummins, "_FITS", {})
    again = cummins.radiation_model(db)
    assert again is not fresh
    for name in ("A", "B", "C"):
        assert np.array_equal(getattr(again, name), getattr(fresh, name))
    files[0].write_bytes(b"damaged")                    # a damaged file is made again
    monkeypatch.setattr(cummins, "_FITS", {})
    third = cummins.radiation_model(db)
    assert np.array_equal(third.A, fresh.A)


def _small_fit():
    from hmm_core.hydrodynamics.radiation import EntryFit, RadiationStateSpace

    rng = np.random.default_rng(5)
    e = EntryFit(1, 1, 2, 3.5e4, 12.0, -np.eye(2) * 0.7, rng.normal(size=2), rng.normal(size=2))
    return RadiationStateSpace(A=-np.eye(2) * 0.7, B=rng.normal(size=(2, 3)),
                               C=rng.normal(size=(3, 2)), entries=[e], tolerance=0.003,
                               t=np.linspace(0.0, 1.0, 5), K=rng.normal(size=(5, 3, 3)),
                               negligible={(0, 2): 1.5, (2, 0): 1.5})


class _Poison:
    """A pickle that would run code on load (it must never be loaded)."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (Path(self.marker),))


def test_fit_cache_holds_plain_arrays_checked_against_their_key(tmp_path):
    """The radiation-fit cache (hmm_core.hydrodynamics.cummins): a fit written and read back is the same
    fit; a file of other inputs (another key), a changed byte, a truncated file, a pickle
    (which would run code) and a foreign file are each refused with a one-line note and
    never used."""
    import pickle

    from hmm_core.hydrodynamics import cummins

    fit, key, path = _small_fit(), "k" * 64, tmp_path / "fit.npz"
    cummins._write_fit(path, fit, key)
    back = cummins._read_fit(path, key)
    for name in ("A", "B", "C", "t", "K"):
        assert np.array_equal(getattr(back, name), getattr(fit, name)), name
    assert back.tolerance == fit.tolerance and back.negligible == fit.negligible
    e0, e1 = fit.entries[0], back.entries[0]
    assert (e1.i, e1.j, e1.order, e1.peak, e1.error) == (e0.i, e0.j, e0.order, e0.peak, e0.error)
    assert np.array_equal(e1.A, e0.A) and np.array_equal(e1.c, e0.c)

    notes = []
    assert cummins._read_fit(path, "x" * 64, notes.append) is None        # other inputs
    assert "other inputs" in notes[-1] and str(path) in notes[-1]

    raw = bytearray(path.read_bytes())                   # one byte of one array changed
    with np.load(path) as f:
        block = np.ascontiguousarray(f["B"]).tobytes()
    at = bytes(raw).find(block)
    assert at > 0
    raw[at + 3] ^= 0x40
    bad = tmp_path / "flipped.npz"
    bad.write_bytes(bytes(raw))
    assert cummins._read_fit(bad, key, notes.append) is None
    assert "checksum" in notes[-1] or "cannot be read" in notes[-1]

    with np.load(path) as f:                             # values ×3, key and checksum kept
        z = {k: f[k] for k in f.files}
    z["B"] = 3.0 * z["B"]
    forged = tmp_path / "forged.npz"
    np.savez(forged, **z)
    assert cummins._read_fit(forged, key, notes.append) is None
    assert "checksum" in notes[-1]

    cut = tmp_path / "truncated.npz"
    cut.write_bytes(path.read_bytes()[:200])
    assert cummins._read_fit(cut, key, notes.append) is None
    assert "cannot be read" in notes[-1]

    marker = tmp_path / "ran"
    poison = tmp_path / "poison.npz"
    poison.write_bytes(pickle.dumps(_Poison(marker)))
    assert cummins._read_fit(poison, key, notes.append) is None
    assert not marker.exists()                           # the pickle's code never ran
    assert len(notes) == 5 and all(n.count("\n") == 0 for n in notes)


@pytest.mark.parametrize("change, quantity", [
    (("hull = [[-1.65, 0.0], [1.65, 0.0], [1.65, 1.64], [-1.65, 1.64]]",
      "hull = [[-4.0, 0.0], [4.0, 0.0], [4.0, 1.64], [-4.0, 1.64]]"), "draft"),   # 8 m wide
    (("mass = 27000.0", "mass = 18900.0"), "draft"),                             # 30 % lighter
    (("length = 13.0                   # m, out of plane",
      "length = 13.5                   # m, out of plane"), "hull length"),
])
def test_a_database_of_another_hull_is_refused_in_one_line(tmp_path, change, quantity):
    """The [hydrodynamics] database records the hull it was computed for (length, draft,
    reference point, submerged section); a model whose base hull differs beyond the stated
    tolerances (hmm_core.hydrodynamics.cummins.HULL_TOLERANCE: 1 mm, 1 % of the draft) is refused with one
    line naming the database, the quantity, both values and the command that computes a
    matching one."""
    from hmm_core.problem.errors import InputError

    src = (ROOT / "models" / "paper_4body_bem.toml").read_text(encoding="utf-8")
    old, new = change
    assert src.count(old) >= 1
    text = src.replace(old, new, 1).replace('database = "paper_4body.hydro.nc"',
                                            f'database = "{DATABASE.as_posix()}"')
    path = tmp_path / "other_hull.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(InputError) as err:
        System.from_files(path, ROOT / "validation" / "scenarios" / "static-seq-15.toml")
    msg = str(err.value)
    assert "\n" not in msg and quantity in msg, msg
    assert DATABASE.name in msg and "validation/hydro.py" in msg and "other_hull.toml" in msg


def test_the_shipped_database_belongs_to_the_shipped_hull():
    """The paper's database against the paper's base hull: within every tolerance."""
    from hmm_core.hydrodynamics import cummins
    from hmm_core.loads.hydrostatics import solve_equilibrium

    sysm = System.from_files(ROOT / "models" / "paper_4body_bem.toml",
                             ROOT / "validation" / "scenarios" / "static-seq-15.toml")
    db = cummins.database(DATABASE)
    cummins.check_hull(db, sysm.model, solve_equilibrium(sysm.model))
    assert abs(db.length - 13.0) < 1e-9


def test_the_a_inf_shift_is_used_only_when_it_keeps_the_added_mass_positive(bem_model,
                                                                            monkeypatch, capsys):
    """docs/hydro.md, "A∞ of the time domain": the engines' A∞ is the database's plus the fit's
    shift; a shift that would leave it not positive definite is not used, and the run says so."""
    import copy

    from hmm_core.hydrodynamics import cummins

    s = System(bem_model, scenario(bem_model))
    fit = s.hydro.fit
    np.testing.assert_allclose(s.hydro.A_inf, s.hydro.A_inf_database + fit.A_shift, rtol=1e-15)
    assert np.any(fit.A_shift)
    bad = copy.copy(fit)
    bad.A_shift = -2.0 * s.hydro.A_inf_database
    monkeypatch.setattr(cummins, "radiation_model", lambda *a, **k: bad)
    capsys.readouterr()
    s2 = System(bem_model, scenario(bem_model))
    assert not np.any(s2.hydro.A_shift)
    np.testing.assert_array_equal(s2.hydro.A_inf, s2.hydro.A_inf_database)
    assert "is not positive definite" in capsys.readouterr().err
