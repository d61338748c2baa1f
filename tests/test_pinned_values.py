"""Every physical constant and formula of the loads pinned to an independent number.

The other tests compare implementations with each other (the reference loads with the
compiled kernels, engine with engine); a number that is wrong in all of them alike passes
them. Here each formula of docs/model.md §5 is held against a value computed by hand or
taken from the literature, written as a literal with its source in a comment, through
every path that computes it:

* ``reference``: ``Loads.evaluate_reference`` (plain numpy);
* ``kernel``: ``Loads.evaluate`` = ``hmm_core.compiled.batchkernel.loads_of``, the compiled loads
  of engine ``hmm`` and of the Pinocchio, MuJoCo and Drake adapters, fed the body states
  of engine ``hmm``'s own compiled kinematics;
* ``batch``: the same compiled form's lane functions called directly on one lane
  (``hmm_core.compiled.batchkernel._times`` for the wind pressure and the wave torque,
  ``_kinematics`` and ``_loads`` for the rest).

The hand computations use two small bodies whose geometry makes the numbers exact: a
right-triangle "wedge" (legs 2 m, length 10 m) and a 2 m × 1 m box (length 10 m).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate

import engines
from hmm_core import System
from hmm_core.hydrodynamics import cummins
from hmm_core.loads import wind
from hmm_core.compiled import batchkernel as bk
from hmm_core.compiled import kernels
from hmm_core.hydrodynamics.database import HydroDatabase
from hmm_core.loads.hydrostatics import solve_equilibrium
from hmm_core.compiled.layout import (C_DAMP, C_GRAVITY, C_HYDRO, C_PROFILE, C_Q_AIR, C_RHO_G,
                             C_WAVE_AMP, C_WAVE_PERIOD, C_WAVES, C_WIND, C_WIND_DT,
                             C_WIND_MEAN, C_WIND_N)
from hmm_core.problem.model import load_model
from hmm_core.problem.scenario import BEAUFORT, load_scenario

EXACT = 1e-12       # relative tolerance of a closed-form value (a few ulps of round-off)
PATHS = ("reference", "kernel", "batch")

ENV = """
[environment]
g = 9.81            # m/s^2
rho_water = 1025.0  # kg/m^3
rho_air = 1.225     # kg/m^3
"""

#: a right triangle with legs of 2 m along the body's x and y axes; its COM is not its
#: centroid, so that buoyancy has a moment about it
WEDGE = ENV + """
[[body]]
name = "wedge"
mass = 10000.0
com = [0.5, 0.5]
inertia = 5000.0
hull = [[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]]
length = 10.0
damping = [2000.0, 3000.0, 4000.0]
"""

#: a 2 m wide, 1 m high box whose mass floats it at exactly half its height
BOX = ENV + """
[[body]]
name = "box"
mass = 10250.0
com = [0.0, 0.5]
inertia = 4000.0
hull = [[-1.0, 0.0], [1.0, 0.0], [1.0, 1.0], [-1.0, 1.0]]
length = 10.0
"""

SCENARIO = """
name = "pinned"
t_end = 8.0
[waves]
height = 0.6
period = 4.0
GM = 0.25
[wind]
mean_speed = 10.0
"""

#: the wedge's base state [x, y, θ, ẋ, ẏ, θ̇] for the hand computations: keel 1 m under the
#: still water, upright, moving
WEDGE_STATE = np.array([0.0, -1.0, 0.0, 0.2, -0.1, 0.05])
#: its COM velocity there: v_O + ω ẑ × (G − O), G − O = (0.5, 0.5)
#: = (0.2 − 0.05·0.5, −0.1 + 0.05·0.5) = (0.175, −0.075) m/s


def _write(tmp, name, text):
    p = tmp / name
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("pinned")
    return {k: _write(tmp, f"{k}.toml", v) for k, v in
            (("wedge", WEDGE), ("box", BOX), ("scenario", SCENARIO))}


@pytest.fixture(scope="module")
def wedge(files):
    return System.from_files(files["wedge"], files["scenario"])


def _batch_loads(loads, model, t, base_state):
    """Force (n, 2) and torque (n,) of the batch kernel's copy, one lane: ``_times`` (wind
    pressure, wave torque), ``_kinematics`` (body states), ``_loads``; as ``_run_chunk``
    sets them up."""
    U = np.uint64
    L = bk.LANES
    body, topo, hull = model.packed
    par, values = loads.packed
    n = model.n
    LN = np.zeros(bk._NLN * L)
    BW = np.zeros(n * bk._FB * L)
    TS = np.zeros(3 * (5 * n + 3) * L)
    VT = np.zeros(2 * max(model.kmax, 1) * L)
    SP = np.zeros(max(n * 3, 1) * L)
    for j in range(6):
        LN[int(bk._Y) + j * L] = base_state[j]
    for field, col in ((bk._GRAV, C_GRAVITY), (bk._HYD, C_HYDRO), (bk._DMP, C_DAMP),
                       (bk._WAV, C_WAVES), (bk._WND, C_WIND), (bk._RHOG, C_RHO_G),
                       (bk._QAIR, C_Q_AIR), (bk._WAMP, C_WAVE_AMP),
                       (bk._WPER, C_WAVE_PERIOD), (bk._WMEAN, C_WIND_MEAN),
                       (bk._WDT, C_WIND_DT), (bk._WN, C_WIND_N), (bk._PROF, C_PROFILE)):
        LN[int(field)] = par[col]
    for k in range(n):
        BW[k * bk._FB * L + int(bk._QL)] = np.nan
    MJ = np.zeros(n, dtype=np.int64)
    cases = np.zeros(1, dtype=np.int64)
    md = bk.ModelArrays(body, topo, hull)
    cs = bk.CaseArrays(MJ, np.ascontiguousarray(values[None, :]))
    ln = bk.Lanes(LN, BW, TS, VT, SP, np.zeros(L), cases)
    bk._times(float(t), U(0), U(1), False, bool(par[C_WAVES] != 0.0), cs, ln)
    bk._kinematics(bk._Y, U(0), U(1), md, ln, BW)
    bk._loads(U(0), U(1), md, ln)
    force = np.array([[BW[k * bk._FB * L + int(bk._FX)], BW[k * bk._FB * L + int(bk._FY)]]
                      for k in range(n)])
    torque = np.array([BW[k * bk._FB * L + int(bk._TQ)] for k in range(n)])
    return force, torque, TS[5 * n * L + int(bk._TV)]


def _loads(system, path, t, base_state, **switches):
    """``(force, torque)`` of all loads but those switched off, by one path."""
    loads = system.loads.with_switches(**switches) if switches else system.loads
    if path == "batch":
        return _batch_loads(loads, system.model, t, base_state)[:2]
    s = engines.get_engine("hmm", system).body_states(t, base_state)
    if path == "kernel":
        return loads.evaluate(t, s)
    return loads.evaluate_reference(t, s)


ONLY = {k: {s: s == k for s in ("gravity", "hydrostatics", "damping", "waves", "wind")}
        for k in ("gravity", "hydrostatics", "damping", "waves", "wind")}


def _check(got, force, torque):
    f, tq = got
    np.testing.assert_allclose(f[0], force, rtol=EXACT, atol=1e-9)
    np.testing.assert_allclose(tq[0], torque, rtol=EXACT, atol=1e-9)


# ------------------------------------------------------------------ gravity and hydrostatics
@pytest.mark.parametrize("path", PATHS)
def test_gravity_is_m_g(wedge, path):
    # 10000 kg · 9.81 m/s² = 98100 N down, at the COM (no torque)
    _check(_loads(wedge, path, 0.0, WEDGE_STATE, **ONLY["gravity"]), (0.0, -98100.0), 0.0)


@pytest.mark.parametrize("path", PATHS)
def test_buoyancy_is_archimedes_at_the_clipped_centroid(wedge, path):
    # Keel at y = −1: the part of the wedge x ≥ 0, y ≥ 0, x + y ≤ 2 (body frame) under water
    # is its slice 0 ≤ y ≤ 1, a trapezoid of width 2 − y, by hand:
    #   A = ∫₀¹ (2 − y) dy = 1.5 m²,  ∫∫ x dA = ∫₀¹ (2 − y)²/2 dy = 7/6 m³,  c_x = 7/9 m.
    # Archimedes: F = ρ g L A = 1025 · 9.81 · 10 · 1.5 = 150828.75 N, up, through the
    # centroid of the displaced water: torque about the COM (x = 0.5 m)
    # (7/9 − 1/2) · F = 5/18 · 150828.75 = 41896.875 N·m.
    _check(_loads(wedge, path, 0.0, WEDGE_STATE, **ONLY["hydrostatics"]), (0.0, 150828.75),
           41896.875)


@pytest.mark.parametrize("path", PATHS)
def test_damping_is_submerged_fraction_times_coefficients(wedge, path):
    # f = A / A_hull = 1.5 / 2 = 0.75; COM velocity (0.175, −0.075) m/s, ω = 0.05 rad/s:
    # F = −0.75 · (2000 · 0.175, 3000 · (−0.075)) = (−262.5, 168.75) N,
    # torque −0.75 · 4000 · 0.05 = −150 N·m
    _check(_loads(wedge, path, 0.0, WEDGE_STATE, **ONLY["damping"]), (-262.5, 168.75), -150.0)


def test_box_equilibrium_draft_and_gm_by_hand(files):
    # Archimedes: draft T = m / (ρ L B) = 10250 / (1025 · 10 · 2) = 0.5 m.
    # Box GM (any naval-architecture text, e.g. Rawson & Tupper, Basic Ship Theory, §4):
    # KB = T/2 = 0.25 m, BM = I/V = B²/(12 T) = 4/6 m, KG = 0.5 m,
    # GM = 0.25 + 2/3 − 0.5 = 5/12 m.
    eq = solve_equilibrium(load_model(files["box"]))
    assert eq.draft == pytest.approx(0.5, rel=1e-12)
    assert eq.y == pytest.approx(-0.5, rel=1e-12)
    assert eq.theta == pytest.approx(0.0, abs=1e-12)
    assert eq.A_sub == pytest.approx(1.0, rel=1e-12)
    assert eq.y_B == pytest.approx(-0.25, rel=1e-12)
    assert eq.I_wp == pytest.approx(2.0 ** 3 / 12.0, rel=1e-12)
    assert eq.GM == pytest.approx(5.0 / 12.0, rel=1e-12)


# ------------------------------------------------------------------ waves (Eq. 25)
def test_wave_torque_amplitude_eq25(wedge, files):
    # M_b = D g GM α0 with α0 = π H / λ, λ = g τ² / (2π): g cancels,
    # M_b = 2π² D GM H / τ² = 2π² · 10000 · 0.25 · 0.6 / 16 = 187.5 π² N·m (GM from the
    # scenario); with the box's own GM = 5/12 m (test above), D = 10250 kg:
    # 2π² · 10250 · 5/12 · 0.6 / 16 = 10250 π² / 32 N·m.
    assert wedge.loads.wave_amplitude == pytest.approx(187.5 * math.pi ** 2, rel=EXACT)
    text = SCENARIO.replace("GM = 0.25\n", "")
    p = files["scenario"].with_name("no-gm.toml")
    p.write_text(text)
    box = System.from_files(files["box"], p)
    assert box.loads.wave_amplitude == pytest.approx(10250.0 * math.pi ** 2 / 32.0, rel=1e-11)


@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("t, cos", [(0.0, 1.0), (4.0 / 3.0, -0.5), (1.0, 0.0)])
def test_wave_torque_eq25_in_time(wedge, path, t, cos):
    # M(t) = 187.5 π² · cos(2π t / 4 s): cos 0 = 1, cos(2π/3) = −1/2, cos(π/2) = 0
    _check(_loads(wedge, path, t, WEDGE_STATE, **ONLY["waves"]), (0.0, 0.0),
           187.5 * math.pi ** 2 * cos)


# ------------------------------------------------------------------ mean wind (Eq. 27–28)
@pytest.mark.parametrize("path", PATHS)
def test_wind_force_and_moment(wedge, path):
    # P = ½ c_P ρ_air v² with the pressure coefficient c_P = 1.25 (Yuan et al. 2007, as
    # quoted by Eq. 28 of the source paper: P = 0.625 ρ v²):
    # ½ · 1.25 · 1.225 kg/m³ · (10 m/s)² = 76.5625 Pa.
    # The wedge above the water spans y ∈ [0, 1] m: F = 76.5625 · 10 m · 1 m = 765.625 N at
    # y_c = 0.5 m, 1 m above the COM (y = −0.5 m): torque −1 m · 765.625 N.
    _check(_loads(wedge, path, 0.0, WEDGE_STATE, **ONLY["wind"]), (765.625, 0.0), -765.625)


@pytest.mark.parametrize("path", PATHS)
def test_wind_from_the_other_side(wedge, files, path):
    # v = −10 m/s: P = 0.625 ρ v |v| = −76.5625 Pa, the force towards −x
    p = files["scenario"].with_name("west.toml")
    p.write_text(SCENARIO.replace("mean_speed = 10.0", "mean_speed = -10.0"))
    west = System(wedge.model, load_scenario(p, wedge.model))
    _check(_loads(west, path, 0.0, WEDGE_STATE, **ONLY["wind"]), (-765.625, 0.0), 765.625)


@pytest.mark.parametrize("path", PATHS)
def test_all_loads_add_up(wedge, path):
    # the five hand values above together at t = 0 (waves at their crest, cos 0 = 1)
    fx = 765.625 - 262.5
    fy = -98100.0 + 150828.75 + 168.75
    tq = 41896.875 - 150.0 + 187.5 * math.pi ** 2 - 765.625
    _check(_loads(wedge, path, 0.0, WEDGE_STATE), (fx, fy), tq)


#: WMO Beaufort scale (WMO-No. 306 / Met Office): upper bound of each force's wind speed
#: range at 10 m, m/s; force 0 ("calm", < 0.3 m/s) is taken as no wind
WMO_BEAUFORT_UPPER = {0: 0.0, 1: 1.5, 2: 3.3, 3: 5.4, 4: 7.9, 5: 10.7, 6: 13.8, 7: 17.1,
                      8: 20.7, 9: 24.4, 10: 28.4, 11: 32.6}


def test_beaufort_table_is_the_wmo_scale():
    assert BEAUFORT == WMO_BEAUFORT_UPPER


@pytest.mark.parametrize("path", PATHS)
def test_beaufort_6_reaches_the_loads(wedge, files, path):
    # Beaufort 6 = 13.8 m/s (WMO): P = 0.625 · 1.225 · 13.8² = 0.765625 · 190.44 = 145.805625 Pa,
    # F = 145.805625 · 10 · 1 = 1458.05625 N, 1 m above the COM
    p = files["scenario"].with_name("bft6.toml")
    p.write_text(SCENARIO.replace("mean_speed = 10.0", "beaufort = 6"))
    bft = System(wedge.model, load_scenario(p, wedge.model))
    assert bft.loads.wind_speed(0.0) == 13.8
    par, values = bft.loads.packed
    assert kernels.wind_speed(0.0, par, values) == 13.8
    _check(_loads(bft, path, 0.0, WEDGE_STATE, **ONLY["wind"]), (1458.05625, 0.0), -1458.05625)


# ------------------------------------------------------------------ fluctuating wind (Eq. 29)
def test_davenport_spectrum_by_hand():
    # Davenport (1961), S(n) = 4 K v10² x² / (n (1 + x²)^(4/3)), x = 1200 n / v10.
    # v10 = 12 m/s, K = 0.03, n = 0.01 Hz: x = 1, S = 4 · 0.03 · 144 / (0.01 · 2^(4/3))
    # = 1728 / 2.5198420997897464 = 685.7572544502622 m²/s² per Hz
    assert wind.davenport(0.01, 12.0, 0.03) == pytest.approx(685.7572544502622, rel=EXACT)
    # n = 0.1 Hz: x = 10, S = 0.12 · 144 · 100 / (0.1 · 101^(4/3)) = 17280 / 468.1846...
    assert wind.davenport(0.1, 12.0, 0.03) == pytest.approx(17280.0 / 101.0 ** (4.0 / 3.0),
                                                             rel=EXACT)


def test_davenport_variance_by_hand():
    # ∫₀^∞ S dn = 4 K v10² ∫₀^∞ x (1 + x²)^(−4/3) dx = 4 K v10² · 3/2 = 6 K v10²
    # (dn/n = dx/x); v10 = 12, K = 0.03: 6 · 0.03 · 144 = 25.92 m²/s²
    assert wind.davenport_variance(12.0, 0.03) == pytest.approx(25.92, rel=EXACT)
    assert wind.autocorrelation([0.0], 12.0, 0.03)[0] == pytest.approx(25.92, rel=EXACT)
    # and the spectrum itself integrates to it (quadrature in ln n, independent of the code)
    val, _ = integrate.quad(lambda u: math.exp(u) * float(wind.davenport(math.exp(u), 12.0,
                                                                             0.03)),
                            -30.0, 60.0, limit=400, epsabs=0.0, epsrel=1e-12)
    assert val == pytest.approx(25.92, rel=1e-8)


#: R(τ) of the Davenport spectrum, v10 = 12 m/s, K = 0.03, from the integral integrated by
#: parts, R = 4 K v10² (3/2 − (3ω/2) ∫₀^∞ (1 + x²)^(−1/3) sin(ωx) dx), ω = 2π τ v10 / 1200
#: (a sine transform, QUADPACK QAWF; the code does the cosine transform of the other form)
R_HAND = {0.0: 25.92, 0.5: 22.481417265768563, 1.0: 20.503031038804167}


def test_autocorrelation_against_the_integral_by_parts():
    R = wind.autocorrelation([0.5, 1.0], 12.0, 0.03)
    np.testing.assert_allclose(R, [R_HAND[0.5], R_HAND[1.0]], rtol=1e-9)


def test_yule_walker_by_hand():
    R0, R1, R2 = R_HAND[0.0], R_HAND[0.5], R_HAND[1.0]
    # AR(1): ψ1 = R1/R0 = 0.8673386290798, σ_N² = R0 (1 − ψ1²), σ_N = 2.5339688966
    psi, sigma = wind.ar_coefficients(12.0, 0.03, 0.5, 1)
    np.testing.assert_allclose(psi, [0.8673386290798109], rtol=1e-9)
    assert sigma == pytest.approx(2.5339688966035743, rel=1e-8)
    # AR(2), the 2×2 Yule–Walker system solved by Cramer's rule:
    # ψ1 = R1 (R0 − R2) / (R0² − R1²) = 0.731715873861,
    # ψ2 = (R0 R2 − R1²) / (R0² − R1²) = 0.156366557042,
    # σ_N² = R0 − ψ1 R1 − ψ2 R2, σ_N = 2.50279878282
    psi, sigma = wind.ar_coefficients(12.0, 0.03, 0.5, 2)
    np.testing.assert_allclose(psi, [0.731715873860897, 0.15636655704220206], rtol=1e-8)
    assert sigma == pytest.approx(2.5027987828227323, rel=1e-8)
    assert R1 * (R0 - R2) / (R0 ** 2 - R1 ** 2) == pytest.approx(psi[0], rel=1e-8)


def test_ar_recursion_two_steps_by_hand():
    # v'_m = ψ1 v'_{m−1} + ψ2 v'_{m−2} + σ_N N_m, N from default_rng(seed), the first
    # 1000 samples (burn-in, started from rest) discarded: worked out step by step
    psi, sigma = wind.ar_coefficients(12.0, 0.03, 0.5, 2)
    v = wind.ar_series(12.0, 0.03, 0.5, 2, seed=7, n_samples=4)
    N = np.random.default_rng(7).standard_normal(1000 + 4)
    hand = [0.0, 0.0]
    for m in range(1000 + 4):
        hand.append(psi[0] * hand[-1] + psi[1] * hand[-2] + sigma * N[m])
    np.testing.assert_allclose(v, hand[-4:], rtol=1e-11, atol=1e-12)
    # the last two steps written out
    assert v[2] == pytest.approx(psi[0] * v[1] + psi[1] * v[0] + sigma * N[1002], rel=1e-11)
    assert v[3] == pytest.approx(psi[0] * v[2] + psi[1] * v[1] + sigma * N[1003], rel=1e-11)


def test_ar_series_has_the_davenport_variance():
    # a long AR(4) series at 0.5 s: its variance is R(0) = 6 K v10² = 25.92 m²/s² (random:
    # 2·10⁵ samples, correlation time ~ 100 s, so a few % of statistical scatter)
    v = wind.ar_series(12.0, 0.03, 0.5, 4, seed=11, n_samples=200_000)
    assert abs(float(v.mean())) < 0.5
    assert float(v.var()) == pytest.approx(25.92, rel=0.1)


@pytest.fixture(scope="module")
def gusty(wedge, files):
    p = files["scenario"].with_name("gusty.toml")
    p.write_text(SCENARIO + "[wind.fluctuating]\nv10 = 12.0\nK = 0.03\ndt = 0.5\n"
                 "order = 2\nseed = 5\n")
    return System(wedge.model, load_scenario(p, wedge.model))


@pytest.mark.parametrize("path", PATHS)
def test_fluctuating_wind_is_interpolated_linearly(gusty, path):
    # t = 1.125 s = 2.25 Δt: v = 10 + 0.75 v'_2 + 0.25 v'_3 (linear interpolation), and the
    # wind force on the wedge 0.625 · 1.225 · v |v| · 10 m · 1 m
    vals = gusty.wind.values
    v = 10.0 + 0.75 * vals[2] + 0.25 * vals[3]
    assert vals[2] != vals[3]
    fx = 0.625 * 1.225 * v * abs(v) * 10.0
    if path == "batch":
        f, tq, vb = _batch_loads(gusty.loads.with_switches(**ONLY["wind"]), gusty.model,
                                 1.125, WEDGE_STATE)
        assert vb == pytest.approx(v, rel=EXACT)
        got = (f, tq)
    else:
        par, values = gusty.loads.packed
        assert gusty.loads.wind_speed(1.125) == pytest.approx(v, rel=EXACT)
        assert kernels.wind_speed(1.125, par, values) == pytest.approx(v, rel=EXACT)
        got = _loads(gusty, path, 1.125, WEDGE_STATE, **ONLY["wind"])
    _check(got, (fx, 0.0), -fx)


# ------------------------------------------------------------------ added mass (Cummins)
#: a literal A∞ (sway, heave, roll about P): kg, kg, kg·m²
A_INF = np.diag([3000.0, 5000.0, 2000.0])


@pytest.fixture(scope="module")
def box_am(files, monkeypatch_module):
    """The box with ``[hydrodynamics]`` (added mass only) whose database holds A_INF, its
    reference point P at the box's COM at equilibrium, (0, 0)."""
    text = BOX + ('\n[hydrodynamics]\ndatabase = "db.nc"\nadded_mass = true\n'
                  "radiation = false\n")
    p = files["box"].with_name("box-am.toml")
    p.write_text(text)
    (p.parent / "db.nc").write_bytes(b"")
    z3 = np.zeros((2, 3, 3))
    db = HydroDatabase(omega=np.array([1.0, 2.0]), A=z3, B=z3, F=np.zeros((2, 3), complex),
                       F_FK=np.zeros((2, 3), complex), F_diff=np.zeros((2, 3), complex),
                       A_inf=A_INF, C=np.zeros((3, 3)), reference=np.array([0.0, 0.0]),
                       system_com=np.array([0.0, 0.0]), total_mass=10250.0, rho=1025.0,
                       g=9.81, water_depth=math.inf, wave_direction=math.pi / 2,
                       draft=0.5, mesh_size=math.nan, length=10.0, source="<literal>")
    monkeypatch_module.setattr(cummins, "database", lambda path: db)
    sc = files["scenario"].with_name("windy.toml")
    sc.write_text('name = "windy"\nt_end = 1.0\n[wind]\nmean_speed = 10.0\n')
    return System.from_files(p, sc)


@pytest.fixture(scope="module")
def monkeypatch_module():
    mp = pytest.MonkeyPatch()
    yield mp
    mp.undo()


def test_added_mass_base_is_jt_a_j():
    # a_P = J q̈_b + a* with J = [[1, 0, −r_y], [0, 1, r_x], [0, 0, 1]], r = P − O = (0, 1) m
    # at θ = 0: M_add = Jᵀ A∞ J = [[a1, 0, −a1], [0, a2, 0], [−a1, 0, a1 + a3]] by hand;
    # θ̇ = 2 rad/s: a* = −θ̇² (r_x, r_y, 0) = (0, −4, 0), so the load −A∞ a* = (0, 4 a2, 0)
    # at P, i.e. 20 kN up at the COM (here P) and no torque
    from hmm_core.loads.common import BodyStates

    h = cummins.BaseHydro.__new__(cummins.BaseHydro)
    h.A_inf = A_INF
    h.d = 3
    h.hulls = np.zeros(1, dtype=int)
    h.P_body = np.array([[0.0, 1.0]])
    st = BodyStates(origin=np.zeros((1, 2)), angle=np.zeros(1), com=np.array([[0.0, 1.0]]),
                    com_vel=np.zeros((1, 2)), omega=np.array([2.0]))
    force, torque = np.zeros((1, 2)), np.zeros(1)
    M, T = h.added_mass_adapter(st, np.zeros(1), [-1], force, torque)
    np.testing.assert_allclose(M, [[3000.0, 0.0, -3000.0], [0.0, 5000.0, 0.0],
                                   [-3000.0, 0.0, 5000.0]], rtol=EXACT)
    np.testing.assert_allclose(force, [[0.0, 20000.0]], rtol=EXACT, atol=1e-9)
    assert torque[0] == pytest.approx(0.0, abs=1e-9)
    assert T.shape == (0, 3)
    # the same in the unknowns (α, a_x, a_y) of Eq. 23: G = [[−P_y, 1, 0], [P_x, 0, 1],
    # [1, 0, 0]] with P = (0, 1): Gᵀ A∞ G = [[a1 + a3, −a1, 0], [−a1, a1, 0], [0, 0, a2]]
    G = np.array([[-1.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    GAG, _ = kernels.stacked_mass_terms(A_INF, G, np.zeros(3))
    assert GAG == pytest.approx((5000.0, -3000.0, 0.0, 3000.0, 0.0, 5000.0), rel=EXACT,
                                abs=1e-12)


def test_compiled_added_mass_terms_by_hand():
    # The one compiled form of the added mass (every engine's): A∞ = [[1, 0, 0.5], [0, 2, 0],
    # [0.5, 0, 3]], r = P − O = (1, 2) m, so J = [[1, 0, −2], [0, 1, 1], [0, 0, 1]]:
    # A∞ J has columns (1, 0, 0.5), (0, 2, 0), A∞ (−2, 1, 1) = (−1.5, 2, 2); then Jᵀ (A∞ J)
    # has the upper triangle 1, 0, −1.5 / 2, 2 / (−2)(−1.5) + 2 + 2 = 7. With v = (1, 1, 0):
    # A∞ (1, 1, 0) = (1, 2, 0.5) and Jᵀ of it = (1, 2, −2 + 2 + 0.5) = (1, 2, 0.5).
    A = np.array([[1.0, 0.0, 0.5], [0.0, 2.0, 0.0], [0.5, 0.0, 3.0]])
    J = np.array([[1.0, 0.0, -2.0], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]])
    M, w = kernels.stacked_mass_terms(A, J, np.array([1.0, 1.0, 0.0]))
    assert M == pytest.approx((1.0, 0.0, -1.5, 2.0, 2.0, 7.0), rel=EXACT, abs=1e-15)
    assert w == pytest.approx((1.0, 2.0, 0.5), rel=EXACT, abs=1e-15)


def test_compiled_added_mass_of_two_coupled_hulls_by_hand():
    # Two hulls, no added mass of their own, their heaves coupled by 1 kg (A∞ blocks A11 =
    # A22 = 0, A12 = A21 = [[0, 0, 0], [0, 1, 0], [0, 0, 0]]); hull 1 at the origin O (J1 =
    # I), hull 2 1 m to its right (J2 = [[1, 0, 0], [0, 1, 1], [0, 0, 1]]: its heave follows
    # the roll). M = J1ᵀ A12 J2 + J2ᵀ A21 J1 = A12 J2 + (A12 J2)ᵀ, A12 J2 = [[0, 0, 0], [0, 1,
    # 1], [0, 0, 0]]: M = [[0, 0, 0], [0, 2, 1], [0, 1, 0]]. With v = (0, 0, 0, 0, 1, 0) (hull
    # 2 heaving): A∞ v = (0, 1, 0, 0, 0, 0), and the generalized force J1ᵀ of it = (0, 1, 0).
    A = np.zeros((6, 6))
    A[1, 4] = A[4, 1] = 1.0
    G = np.vstack((np.eye(3), [[1.0, 0.0, 0.0], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]]))
    M, w = kernels.stacked_mass_terms(A, G, np.array([0.0, 0.0, 0.0, 0.0, 1.0, 0.0]))
    assert M == pytest.approx((0.0, 0.0, 0.0, 2.0, 1.0, 0.0), abs=1e-15)
    assert w == pytest.approx((0.0, 1.0, 0.0), abs=1e-15)


@pytest.mark.parametrize("engine", ["hmm", "hmm-reference", "pinocchio", "mujoco", "drake"])
def test_added_mass_in_the_equations_of_motion(box_am, engine):
    # The box at rest 0.1 m below its equilibrium (keel at y = −0.6), 10 m/s of wind.
    # Heave: extra buoyancy ρ g L B · 0.1 = 1025 · 9.81 · 10 · 2 · 0.1 = 20110.5 N on
    # m + A22 = 10250 + 5000 kg: ÿ = 20110.5 / 15250 m/s².
    # Wind: P = 76.5625 Pa on the 0.4 m freeboard: F = 76.5625 · 10 · 0.4 = 306.25 N at
    # y = 0.2 m, COM (= P) at y = −0.1 m: torque −0.3 · 306.25 = −91.875 N·m.
    # Sway of P: 306.25 / (m + A11) = 306.25 / 13250; roll: −91.875 / (I + A33) =
    # −91.875 / 6000 rad/s². The base origin O is 0.5 m under P: at rest
    # ẍ_O = ẍ_P + θ̈ · 0.5 (ẑ × (O − P) = (0.5, 0)).
    if engine not in engines.available_engines():
        pytest.skip(f"{engine} not installed")
    assert box_am.equilibrium.y == pytest.approx(-0.5, rel=1e-12)
    state = np.array([0.0, -0.6, 0.0, 0.0, 0.0, 0.0])
    acc, _ = engines.get_engine(engine, box_am).accelerations(0.0, state)
    alpha = -91.875 / 6000.0
    np.testing.assert_allclose(acc, [306.25 / 13250.0 + 0.5 * alpha, 20110.5 / 15250.0,
                                     alpha], rtol=1e-10)
