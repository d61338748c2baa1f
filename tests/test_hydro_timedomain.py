"""Time domain against the frequency domain (docs/hydro.md, "Time domain against the
frequency domain"; validation/hydro_timedomain.py).

The stowed paper system with the BEM hydrodynamics of its base hull (Cummins: A∞ in the mass
matrix, the fitted radiation memory, the BEM wave excitation), engine ``hmm`` on the common
RK4, against the linear frequency-domain model from the same database.

What the command found (docs/hydro/report.md) and so what is asserted here:

* the time-domain runs reproduce the RAO of their own linearisation (A∞ and the fitted
  kernel K) to 0.5 % at every period and dof: asserted within the 2 % requirement;
* the requirement, every (period, dof) within 2 % of the reciprocal RAO (the symmetric parts
  of A(ω), B(ω), what a time-domain model carries): met, the largest 1.1 % (roll at 3 s),
  with the shipped radiation fit to 0.3 % of each kernel entry's peak (at 2 % the fit moved
  the low-frequency A(ω) by up to 4 % and roll missed by 4–16 %); against the stored,
  slightly asymmetric A, B roll differs by up to 13 % (the symmetrisation: roll about P is a
  near-cancellation of the sway force's arm and the sway–roll coupling), asserted as the sum
  of its parts; heave within 2 % of both;
* free decays within 2 % of the frequency domain's own free decay (the inverse transform of
  the BEM transfer function); roll also within 2 % of the undamped natural period; heave
  (ζ ≈ 0.19, A and B varying fast with ω) 6–10 % shorter than it.

dt = 0.01 s here (the command: 0.005 s): doubling the step from 0.005 to 0.01 s changes the
RAO amplitudes at 6.5 s by 5e-10 (report.md, "Integration step"), far under the 2 %; the
free decays here (dt 0.01 s, 15 s and 45 s long) give T_d within 1e-4 of the command's
(0.005 s, 30 s and 80 s: 2.6869 and 6.3749 s).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from validation import hydro_timedomain as htd

ROOT = Path(__file__).resolve().parent.parent
MODEL = ROOT / "models" / "paper_4body_bem.toml"
PERIODS = (4.0, 6.5, 10.0)       # 6.5 s: next to the roll resonance (6.37 s)
TOL = htd.TOLERANCE              # 2 %


@pytest.fixture(scope="module")
def check():
    # two processes, as the command; about 30 s on 2 cores
    return htd.run_check(MODEL, periods=PERIODS, dt=0.01, jobs=2, progress=False,
                         from_rest=None, dt_check=None,
                         decay_t_end={"heave": 15.0, "roll": 45.0})


def _rows(check, **match):
    return [r for r in check["rao"] if all(r[k] == v for k, v in match.items())]


@pytest.mark.slow
def test_the_runs_reach_the_steady_state(check):
    # the misfit of the sinusoid (with its 2nd harmonic and the sway trend) over the last
    # six periods: a transient left would show here
    for r in check["rao"]:
        assert r["residual"] < 0.02, r
    # started from the steady state, sway does not drift (its mean velocity, m/s)
    for r in _rows(check, dof="sway"):
        assert abs(r["drift"]) < 1e-4 * 2.0 * math.pi / r["period"], r


@pytest.mark.slow
def test_rao_matches_the_time_domain_models_linearisation(check):
    assert len(check["rao"]) == 3 * len(PERIODS)
    for r in check["rao"]:
        assert abs(r["td_vs_lin"]) <= TOL, r
        assert not r["floored"], r              # no amplitude is small enough for the floor


@pytest.mark.slow
def test_rao_within_2_percent_of_the_reciprocal_rao(check):
    # the requirement: every (period, dof) within 2 % of the RAO with the symmetric parts of
    # A(ω), B(ω) (what the time domain carries), with the shipped 0.3 % radiation fit
    assert check["fit_tolerance"] <= 0.003
    for r in check["rao"]:
        assert abs(r["error_sym"]) <= TOL, r
        assert r["ok"]
    # heave is decoupled by symmetry: within 2 % of the stored (asymmetric) RAO too
    for r in _rows(check, dof="heave"):
        assert abs(r["error"]) <= TOL and r["ok_stored"], r


@pytest.mark.slow
def test_the_gap_to_the_stored_rao_is_the_symmetrisation_and_the_fit(check):
    # error against the stored A, B = symmetrisation + radiation fit + integration (each a
    # share of the stored RAO's amplitude); the fit's share is under the 2 %
    for r in check["rao"]:
        # (td_vs_lin is relative to the linearisation, the others to the stored RAO: the sum
        # holds to second order in the shares)
        assert abs(r["error"] - r["sym"] - r["fit"] - r["td_vs_lin"]) < 2e-3, r
        assert abs(r["fit"]) <= TOL, r


@pytest.mark.slow
def test_free_decay_periods(check):
    rows = {r["dof"]: r for r in check["decay"]}
    roll, heave = rows["roll"], rows["heave"]
    # roll: the undamped estimate and the damped period within 2 % of the natural period
    assert abs(roll["err_u"]) <= TOL, roll
    assert abs(roll["err_d"]) <= TOL, roll
    assert roll["ok"] and roll["ok_natural"]
    assert 0.03 < roll["zeta"] < 0.06, roll     # hull damping: lightly damped
    assert roll["n_peaks"] >= 10
    # both: within 2 % of the frequency domain's own free decay (same measurement): the
    # requirement (``ok``)
    assert abs(heave["err_vs_fd_decay"]) <= TOL and heave["ok"], heave
    assert abs(roll["err_vs_fd_decay"]) <= TOL, roll
    assert heave["max_diff_vs_fd_decay"] < 0.02, heave    # of the 50 mm offset
    # roll, one lightly damped mode, decays as its linearisation's pole (heave is not one
    # damped mode: its peaks do not fall geometrically, so no such check there)
    assert roll["T_d"] == pytest.approx(roll["pole_T_d"], rel=1e-3), roll
    assert roll["zeta"] == pytest.approx(roll["pole_zeta"], rel=0.02), roll
    # the natural period (A(ω) at the real frequency where the reactance vanishes) is not
    # what this heavily damped mode oscillates at: both decays are 6-10 % shorter
    assert heave["zeta"] > 0.15
    assert -0.10 < heave["err_d"] < -0.05 and -0.10 < heave["fd_T_d"] / heave["T_fd"] - 1 < -0.05


def test_fit_sinusoid_recovers_a_known_signal():
    t = np.arange(0.0, 60.0, 0.05)
    w = 2.0 * math.pi / 6.0
    Y = 0.3 - 0.4j
    y = (Y * np.exp(-1j * w * t)).real + 0.01 * np.cos(2 * w * t + 0.3) + 0.2 + 1e-3 * t \
        - 2e-6 * t ** 2
    fit = htd.fit_sinusoid(t, y, w, trend=2)
    assert abs(fit["Y"] - Y) < 1e-10
    assert abs(abs(fit["Y2"]) - 0.01) < 1e-10
    assert fit["residual"] < 1e-10
    # without the trend terms the misfit shows
    assert htd.fit_sinusoid(t, y, w, trend=0)["residual"] > 1e-2


def test_decay_analysis_of_a_damped_sinusoid():
    Tn, zeta = 3.0, 0.1
    wn = 2.0 * math.pi / Tn
    wd = wn * math.sqrt(1.0 - zeta ** 2)
    t = np.arange(0.0, 40.0, 0.005)
    x = np.exp(-zeta * wn * t) * np.cos(wd * t)
    a = htd.decay_analysis(t, x)
    assert a["T_d"] == pytest.approx(2.0 * math.pi / wd, rel=1e-5)
    assert a["zeta"] == pytest.approx(zeta, rel=1e-4)
    assert a["T_undamped"] == pytest.approx(Tn, rel=1e-4)


def test_steady_initial_state_puts_P_on_the_linear_solution():
    system = htd.make_system(MODEL, htd.scenario_data(6.5, t_end=1.0, dt=0.01))
    lin = htd.linear_model(system)
    w = 2.0 * math.pi / 6.5
    a = 0.025
    y = htd.steady_initial_state(system, lin, w, a)
    assert y.shape == (6 + system.hydro.aux_size,)
    X = lin.rao_time_domain_model(w)[0] * a
    u = htd.point_motion(system, y[None, :6])[0]
    assert np.allclose(u, X.real, atol=1e-12)
    assert np.allclose(system.hydro.velocity(y[:6]), (-1j * w * X).real, atol=1e-12)
    # radiation states: the steady solution of ż = A_r z + B_r u, so the memory force is
    # −Re(H(ω) U) of the fitted kernel's frequency response
    H = lin.radiation_response(w)[0]
    assert np.allclose(-system.hydro.C_r @ y[6:], -(H @ (-1j * w * X)).real,
                       atol=1e-9 * np.abs(H @ X).max())


def test_the_report_section_is_replaced_and_kept_for_the_same_database(tmp_path, capsys):
    from types import SimpleNamespace

    from validation import hydro as vh

    text = vh.merge_time_domain_section("# Frequency-domain checks\n\nbody\n", "## TD\nold\n",
                                        "key1")
    again = vh.merge_time_domain_section(text, "## TD\nnew\n", "key1")
    assert again.count("## TD") == 1 and "new" in again and "old" not in again
    rest, section, key = vh.split_time_domain_section(again)
    assert rest.strip() == "# Frequency-domain checks\n\nbody" and key == "key1"
    # validation/hydro.py rewriting report.md keeps the section of the same database only
    path = tmp_path / "report.md"
    path.write_text(again)
    same = SimpleNamespace(attrs={"cache_key": "key1"}, source="x.nc")
    other = SimpleNamespace(attrs={"cache_key": "key2"}, source="x.nc")
    kept = vh._keep_time_domain_section(path, "# rewritten\n", same)
    assert kept.startswith("# rewritten\n") and kept.endswith(section + "\n")
    assert vh._keep_time_domain_section(path, "# rewritten\n", other) == "# rewritten\n"
    assert "dropped" in capsys.readouterr().err
