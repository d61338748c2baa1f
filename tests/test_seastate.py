"""Irregular beam seas (hmm_core.loads.seastate; docs/inputs.md, ``[waves] spectrum``).

* the spectra pinned by hand: Pierson–Moskowitz's area is exactly ``H_s²/16`` and its peak
  at ``ω_p`` is ``(5/16) H_s² ω_p⁻¹ e^{−5/4}``; JONSWAP's peak is ``γ A_γ`` times it and its
  area within 1 % of ``H_s²/16`` for γ = 3.3 (DNV-RP-C205 §3.5.5);
* the components: one frequency per bin, ``Σ a²/2`` the band's area, the same seed the same
  sea, the elevation's variance that of the components;
* an irregular sea is the sum of its components' regular BEM excitations (each a regular
  wave of height ``2 a_k``, shifted by ``φ_k/ω_k``), in every exact engine per call;
* bad input is one line.
"""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import engines
from hmm_core import System
from hmm_core.loads.seastate import SeaState, spectrum
from hmm_core.problem.errors import InputError
from hmm_core.problem.model import load_model
from hmm_core.problem.scenario import load_scenario_data

from conftest import ROOT

SPREAD = ROOT / "models" / "paper_4body_spread_bem.toml"


def test_pierson_moskowitz_by_hand():
    Hs, Tp = 2.0, 8.0
    wp = 2.0 * math.pi / Tp
    # the area: with x = (5/4)(ω_p/ω)⁴ the integral is (5/16) H_s² · (1/5) ∫ e^{−x} dx = H_s²/16
    assert SeaState("pierson-moskowitz", Hs, Tp).m0() == pytest.approx(Hs ** 2 / 16.0, rel=2e-5)
    peak = (5.0 / 16.0) * Hs ** 2 / wp * math.exp(-1.25)
    assert spectrum("pierson-moskowitz", wp, Hs, Tp) == pytest.approx(peak, rel=1e-14)
    w = wp * np.array([0.999, 1.001])
    assert np.all(spectrum("pierson-moskowitz", w, Hs, Tp) < peak)


def test_jonswap_by_hand():
    Hs, Tp, g = 2.0, 8.0, 3.3
    wp = 2.0 * math.pi / Tp
    a_g = 1.0 - 0.287 * math.log(g)              # 0.657 35
    pm = spectrum("pierson-moskowitz", wp, Hs, Tp)
    assert spectrum("jonswap", wp, Hs, Tp, g) == pytest.approx(g * a_g * pm, rel=1e-14)
    assert SeaState("jonswap", Hs, Tp, gamma=g).m0() == pytest.approx(Hs ** 2 / 16.0, rel=0.01)
    # γ = 1 is Pierson–Moskowitz
    w = np.linspace(0.3, 3.0, 7)
    np.testing.assert_allclose(spectrum("jonswap", w, Hs, Tp, 1.0),
                               spectrum("pierson-moskowitz", w, Hs, Tp), rtol=1e-14)


def test_components():
    sea = SeaState("jonswap", 1.5, 7.0, seed=4, components=300)
    lo, hi = sea.band()
    w, a, ph, captured = sea.components_in(0.0, math.inf)
    edges = np.linspace(lo, hi, 301)
    assert np.all((w >= edges[:-1]) & (w < edges[1:]))            # one per bin
    ww = np.linspace(lo, hi, 200001)
    band = np.trapezoid(spectrum("jonswap", ww, 1.5, 7.0), ww)
    assert np.sum(a ** 2) / 2.0 == pytest.approx(band, rel=0.01)
    assert 0.97 < captured <= 1.0                                  # 0.5–3.5 ω_p holds most
    w2, a2, ph2, _ = SeaState("jonswap", 1.5, 7.0, seed=4, components=300).components_in(
        0.0, math.inf)
    assert np.array_equal(w, w2) and np.array_equal(ph, ph2)
    w3, _, ph3, _ = SeaState("jonswap", 1.5, 7.0, seed=5, components=300).components_in(
        0.0, math.inf)
    assert not np.allclose(ph, ph3)
    t = np.arange(0.0, 3600.0, 0.25)
    eta = sea.elevation(t)
    assert np.var(eta) == pytest.approx(np.sum(a ** 2) / 2.0, rel=0.05)
    # cut to a database's grid: fewer components, less energy
    _, _, _, cut = sea.components_in(1.0, 2.0)
    assert cut < 0.5 * captured


def _scenario(model, waves, name="sea"):
    return load_scenario_data({"name": name, "t_end": 3.0, "start": "spread", "waves": waves},
                              model, name)


def test_an_irregular_sea_is_the_sum_of_its_regular_components():
    model = load_model(SPREAD)
    sea = {"spectrum": "jonswap", "height": 0.6, "period": 6.0, "excitation": "bem",
           "seed": 2, "components": 12}
    s = System(model, _scenario(model, sea))
    hy = s.hydro
    assert len(hy.omegas) == 12 and hy.sea_captured > 0.9
    w, a, ph, _ = s.scenario.waves.sea_state().components_in(float(hy.db.omega[0]),
                                                             float(hy.db.omega[-1]))
    z = np.zeros(hy.aux_size)
    for t in (0.0, 1.3, 7.7):
        total = np.zeros(hy.d)
        for wk, ak, pk in zip(w, a, ph):
            reg = System(model, _scenario(model, {"height": 2.0 * ak, "period": 2 * math.pi / wk,
                                                  "excitation": "bem"}, "reg")).hydro
            total += reg.generalized_force(t - pk / wk, z)
        np.testing.assert_allclose(hy.generalized_force(t, z), total, rtol=1e-12,
                                   atol=1e-9 * np.max(np.abs(total)))
    # every exact engine, per call
    names = ["hmm", "hmm-reference", "pinocchio", "mujoco", "drake"]
    built = {e: engines.get_engine(e, s) for e in names}
    rng = np.random.default_rng(7)
    for _ in range(3):
        t = float(rng.uniform(0.0, 3.0))
        y = s.initial_base_state.copy()
        y[3:] = rng.uniform(-0.2, 0.2, 3)
        zz = rng.normal(size=hy.aux_size) * 0.05
        got = {e: np.concatenate(b.accelerations(t, y, zz)) for e, b in built.items()}
        for x, v in itertools.combinations(names, 2):
            scale = np.maximum(np.abs(got[x]), [1e-9] * 3 + [1e-6] * 3)
            assert np.max(np.abs(got[x] - got[v]) / scale) <= 1e-12, (x, v)


@pytest.mark.parametrize("waves, key", [
    ({"spectrum": "jonswap", "height": 1.0, "period": 6.0}, "waves.excitation"),
    ({"spectrum": "pierson-moskowitz", "height": 1.0, "period": 6.0, "excitation": "bem",
      "gamma": 2.0}, "waves.gamma"),
    ({"height": 1.0, "period": 6.0, "excitation": "bem", "seed": 3}, "waves.seed"),
    ({"spectrum": "jonswap", "height": 1.0, "period": 6.0, "excitation": "bem",
      "gamma": 20.0}, "waves.gamma"),
    ({"spectrum": "swell", "height": 1.0, "period": 6.0, "excitation": "bem"},
     "waves.spectrum"),
])
def test_bad_sea_states_are_one_line(waves, key):
    model = load_model(SPREAD)
    with pytest.raises(InputError) as ei:
        _scenario(model, waves)
    assert key in str(ei.value) and "\n" not in str(ei.value)


def test_a_sea_outside_the_database_is_refused_naming_the_period():
    model = load_model(SPREAD)
    with pytest.raises(InputError) as ei:
        System(model, _scenario(model, {"spectrum": "jonswap", "height": 0.2, "period": 0.8,
                                        "excitation": "bem"}))
    assert "waves.period" in str(ei.value) and "energy" in str(ei.value)
