"""The paper-reproduction table: its rules on synthetic results, and regression against the reference."""
import numpy as np
import pandas as pd
import pytest

import engines
from hmm_core import System
from hmm_core.problem.scenario import BEAUFORT
from validation import ROOT
from validation.paper import reproduction as paper

from conftest import PAPER, SCEN

REFERENCE = ROOT / "validation" / "reference" / "paper_reproduction.csv"


def _frame(sway, heave, roll, m3=(100.0, -50.0), m4=(60.0, -40.0)):
    t = np.linspace(0.0, 1.0, 5)
    return pd.DataFrame({"t": t, "sway": sway, "heave": heave, "roll": roll,
                         "M2": np.zeros(5), "M3": [0, m3[0], m3[1], 0, 0], "M4": [0, m4[0], m4[1], 0, 0]})


def _synthetic(sway_power=2.0):
    F = {}
    for form in ("seq", "sync"):
        for T in paper.STATIC_T:
            h = 0.3 * (15 / T) ** 0.5 * (0.9 if form == "sync" else 1.0)
            F[f"static-{form}-{T}"] = _frame([0, -0.55, -0.2, 0, 0], [0, h, -0.05, 0, 0],
                                             [0, -30, 5, 0, 0])
    for T in paper.WAVE_T:
        for tau in paper.WAVE_TAU:
            for H in paper.WAVE_H:
                r = float(H) * 10 / tau + T / 10
                F[f"waves-T{T}-tau{tau}-H{H}"] = _frame(np.zeros(5), np.zeros(5), [0, -r, 0, 0, 0])
    for T in paper.WIND_T:
        for b in paper.WIND_BF:
            end = 1e-3 * T ** sway_power * BEAUFORT[b] ** 2
            F[f"wind-T{T}-bf{b}"] = _frame([0, 0, 0, 0, end], [0, 0.3, 0, 0, 0], [0, -30, 0, 0, 0])
    for T in paper.FLUCT_T:
        F[f"fluct-T{T}"] = _frame(np.zeros(5), np.zeros(5), np.zeros(5), (250.0, -100), (150.0, -90))
    return F


def test_table_covers_every_paper_number_and_conclusion():
    rows = paper.reproduction(_synthetic())
    items = {r["item"]: r for r in rows}
    # 8 sway + 8 heave + 8 roll + 12 Table 3 + 12 Table 4 + 2 §6.1 numbers, and the conclusions
    assert sum("Table 3" in i for i in items) == 12 and sum("Table 4" in i for i in items) == 12
    assert sum(i.startswith("static") and "peak" in i and ":" in i and "T=" in i for i in items) >= 16
    r = items["mean wind Beaufort 6: end sway grows like T^2 (exponent 2 ± 0.5)"]
    assert r["held"] == "held" and r["ours"] == "exponent 2.00"
    r = items["mean wind T=30s: end sway grows like v^2 (exponent 2 ± 0.5)"]
    assert r["held"] == "held" and r["ours"] == "exponent 2.00"
    assert items["static sequential: heave peaks fall as T grows (15, 30, 60, 90 s)"]["held"] == "held"
    assert items["static T=90s: synchronous heave below sequential"]["held"] == "held"
    assert items["waves T=15s tau=3s: roll peak grows with wave height"]["held"] == "held"
    # numbers: within ±50 % of the paper's magnitude
    assert items["static sequential T=15s: sway peak"]["held"] == "held"          # 0.55 vs 0.54
    assert items["Table 4: M3 max, pulse wind, T=15s"]["held"] == "not held"     # 250 vs 134.4
    assert items["Table 3: sway at end of spreading, T=15s, Beaufort 0"]["held"] == "held"  # 0 vs 0
    md = paper.to_markdown(rows)
    assert md.count("\n|") == len(rows) + 2


def test_wrong_trend_is_not_held():
    rows = paper.reproduction(_synthetic(sway_power=1.0))
    r = {x["item"]: x for x in rows}["mean wind Beaufort 4: end sway grows like T^2 (exponent 2 ± 0.5)"]
    assert r["held"] == "not held" and r["ours"] == "exponent 1.00"


def test_partial_results_give_partial_table():
    F = {k: v for k, v in _synthetic().items() if k.startswith("static-seq-15")}
    rows = paper.reproduction(F)
    assert [r["item"] for r in rows] == ["static sequential T=15s: sway peak",
                                         "static sequential T=15s: heave max",
                                         "static sequential T=15s: heave min",
                                         "static sequential T=15s: roll peak"]


def test_regression_against_committed_reference():
    """Our static-water numbers at T = 15 s against validation/reference/paper_reproduction.csv.

    The reference changes only on purpose: rerun
    ``python validation/compare.py --suite paper --update-reference``.
    """
    ref = pd.read_csv(REFERENCE)
    frames = {}
    for name in ("static-seq-15", "static-sync-15"):
        s = System.from_files(PAPER, SCEN / f"{name}.toml")
        frames[name] = engines.simulate(s, "mujoco")      # agrees with hmm to 1e-13 of range
    rows = paper.reproduction(frames)
    assert len(rows) == 8
    byitem = ref.set_index("item")
    for r in rows:
        assert r["item"] in byitem.index, f"{r['item']} missing from {REFERENCE}"
        want = float(byitem.loc[r["item"], "ours"])
        assert r["ours"] == pytest.approx(want, rel=1e-7, abs=1e-9), (
            f"{r['item']}: {r['ours']} != reference {want}; if intended, rerun with "
            "--update-reference")
        assert r["held"] == byitem.loc[r["item"], "held"]


def test_signed_where_the_paper_gives_a_sign():
    """Heave, roll, Table 3 and Table 4 are compared with their signs; the static sway peaks,
    which the paper gives without a sign, as magnitudes."""
    F = _synthetic()
    # static sway peak -0.55 m against the paper's 0.54 m: a magnitude, held
    rows = {r["item"]: r for r in paper.reproduction(F)}
    r = rows["static sequential T=15s: sway peak"]
    assert r["compared"] == "magnitude" and r["held"] == "held" and r["ours"] == -0.55
    # roll peak +30° against the paper's −30°: same magnitude, wrong sign, not held
    for T in paper.STATIC_T:
        F[f"static-seq-{T}"] = _frame([0, -0.55, -0.2, 0, 0], [0, 0.25, -0.05, 0, 0],
                                      [0, 30, -5, 0, 0])
    rows = {r["item"]: r for r in paper.reproduction(F)}
    r = rows["static sequential T=15s: roll peak"]
    assert r["compared"] == "signed" and r["ours"] == 30.0 and r["held"] == "not held"
    assert rows["static sequential T=15s: heave max"]["compared"] == "signed"
    # Table 4: the M3 minimum with the wrong sign is not held
    f = _frame(np.zeros(5), np.zeros(5), np.zeros(5), (134.0, -75.0), (79.0, -75.0))
    f["M3"] = [100.0, 134.0, 74.8, 100.0, 100.0]        # minimum +74.8 against the paper's −74.8
    F["fluct-T15"] = f
    rows = {r["item"]: r for r in paper.reproduction(F)}
    r = rows["Table 4: M3 min, pulse wind, T=15s"]
    assert r["ours"] == 74.8 and r["held"] == "not held"
    assert paper.held_number(-74.8, 74.8, signed=False)     # as a magnitude it would be held
    assert rows["Table 4: M4 min, pulse wind, T=15s"]["held"] == "held"
    # the Table 3 zeros: held within 0.05 m on either side
    assert paper.held_number(0.0, -0.04, signed=True, abs_tol=0.05)
    assert not paper.held_number(0.0, 0.06, signed=True, abs_tol=0.05)
    # every row says how it was compared
    assert {r["compared"] for r in rows.values()} == {"signed", "magnitude", "test"}
    assert all(r["compared"] == "test" for r in rows.values() if r["unit"] == "")


def test_bem_column_merges_by_item_and_says_what_changes():
    rows = paper.reproduction(_synthetic())
    F = _synthetic()
    # the BEM results: every static sway peak 20 % smaller, the T=15 static cases missing
    bem = {k: v.assign(sway=v["sway"] * 0.8) for k, v in F.items() if not k.endswith("-15")}
    both = paper.with_bem(rows, paper.reproduction(bem))
    assert [r["item"] for r in both] == [r["item"] for r in rows]
    by = {r["item"]: r for r in both}
    r = by["static sequential T=30s: sway peak"]
    assert r["ours_bem"] == pytest.approx(0.8 * r["ours"], rel=1e-12)
    assert by["static sequential T=15s: sway peak"]["ours_bem"] == "—"
    text = paper.bem_changes(both)
    static = next(t for t in text if t.startswith("static water"))
    assert "median 0.90" in static or "median 0.80" in static or "median 1.00" in static
    assert any("items held with BEM" in t for t in text)
    md = paper.to_markdown(both)
    assert "ours with BEM" in md and md.count("\n|") == len(rows) + 2
    # the plain table is unchanged by the option
    assert "ours with BEM" not in paper.to_markdown(rows)


@pytest.mark.parametrize("argv, words", [
    (["--bem"], "--bem: expected --suite paper"),
    (["--suite", "paper", "--bem", "paper_4body"], "[hydrodynamics]"),
])
def test_bem_option_needs_the_suite_and_a_hydrodynamic_model(argv, words, capsys):
    from validation import compare

    assert compare.main(argv + ["--out", "/nonexistent/never-written"]) == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err


# --------------------------------------------------------------------------- the rules

def test_scaled_rule_for_small_minima_and_zeros():
    """A heave minimum is held within 10 % of the paper's largest heave of the same case (not
    0.05 m): at T = 90 s sequential (paper +0.164/−0.022) that is ±0.0164 m around −0.022."""
    F = _synthetic()
    for heave_min, want in ((-0.0002, "not held"), (-0.0060, "held"), (-0.0050, "not held"),
                            (-0.030, "held")):
        F["static-seq-90"] = _frame([0, -0.55, -0.2, 0, 0], [0, 0.16, heave_min, 0, 0],
                                    [0, -30, 5, 0, 0])
        r = {x["item"]: x for x in paper.reproduction(F)}["static sequential T=90s: heave min"]
        assert r["held"] == want, (heave_min, r)
    # -0.0060: |−0.006 + 0.022| = 0.016 <= 0.0164; −0.0050: 0.017 > 0.0164 (the old 0.05 m
    # rule held both, and −0.0002 too)
    assert paper.CURVE_REL == 0.1
    # a Table 3 zero: within 10 % of the windless sway peak, 0.054 m
    for end, want in ((0.05, "held"), (-0.053, "held"), (0.056, "not held")):
        F["wind-T15-bf0"] = _frame([0, 0, 0, 0, end], [0, 0.3, 0, 0, 0], [0, -30, 0, 0, 0])
        r = {x["item"]: x for x in paper.reproduction(F)}[
            "Table 3: sway at end of spreading, T=15s, Beaufort 0"]
        assert r["held"] == want, (end, r)


def test_every_row_states_its_sign_convention():
    rows = paper.reproduction(_synthetic())
    for r in rows:
        if r["compared"] == "test":
            assert r["sign"] == ""
        else:
            assert r["sign"], r["item"]
    sway = [r for r in rows if r["item"].endswith("sway peak")]
    assert sway and all(r["compared"] == "magnitude" and "none" in r["sign"] for r in sway)


def test_band_text_and_inside():
    from validation.paper.diagnosis import band_text

    row = {"paper": -0.022, "compared": "signed"}
    assert band_text(row, [-0.0003, -0.0002], 2) == ("-0.0003 … -0.0002", False)
    assert band_text(row, [-0.03, -0.01], 2)[1]
    mag = {"paper": 0.54, "compared": "magnitude"}
    assert band_text(mag, [-0.75, -0.6], 2) == ("-0.75 … -0.6", False)
    assert band_text(mag, [-0.75, -0.5], 2)[1]
    test = {"paper": "held", "compared": "test"}
    assert band_text(test, ["not held", "held", "not held"], 3) == ("holds in 1 of 3", True)
    assert band_text(test, ["not held"] * 3, 3) == ("holds in 0 of 3", False)


# --------------------------------------------------------------------------- the diagnosis

@pytest.fixture(scope="module")
def diagnosed():
    """The whole suite on engine hmm, its experiments (readings, sensitivities, seeds) and a
    band of 3 models, serially (about 15 s with compiled kernels)."""
    from validation.paper import diagnosis as D

    m = D.paper_model()
    frames = D.run_many([D.suite_jobs(m, paper.required_scenarios())])[0]
    ex = D.run(frames, band_n=3)
    return frames, ex, D.diagnose(paper.reproduction(frames), ex)


def test_every_item_not_held_has_a_diagnosis(diagnosed):
    from validation.paper import diagnosis as D

    frames, ex, rows = diagnosed
    assert len(rows) == 74
    for r in rows:
        if r["held"] == "held":
            assert r["status"] == "held" and r["diagnosis"] == ""
        else:
            assert r["status"] in ("held in band", "explained", "unexplained"), r["item"]
            assert len(r["diagnosis"]) > 40, r["item"]
            assert "could not run" not in r["diagnosis"], r["diagnosis"]
            assert "no experiment targets" not in r["diagnosis"], r["item"]
        assert r["band"], r["item"]
        for rd in D.READINGS:
            assert r[f"held [{rd.name}]"] in ("held", "not held"), (r["item"], rd.name)
    s = D.score(rows)
    assert sum(s.values()) == 74 and s["held"] == sum(r["held"] == "held" for r in rows)
    md = paper.to_markdown(rows, D.notes(rows, ex))
    assert D.score_text(rows)[1:] in md and "| diagnosis |" in md.replace("diagnosis | sign",
                                                                            "diagnosis |")
    assert md.count("\n|") == len(rows) + 2


def test_table3_is_the_wind_force_per_metre(diagnosed):
    """Table 3's nearly constant factor is L = 13 m: the reading 'A per metre' holds every
    non-zero cell within 20 % and the diagnosis quotes the mean factor from the runs."""
    frames, ex, rows = diagnosed
    by = {r["item"]: r for r in rows}
    ratios = []
    for T in paper.WIND_T:
        for b in (2, 4, 6):
            r = by[f"Table 3: sway at end of spreading, T={T}s, Beaufort {b}"]
            assert r["held"] == "not held" and r["status"] == "explained"
            assert r["held [area-per-metre]"] == "held"
            assert r["ours [area-per-metre]"] == pytest.approx(paper.TABLE3[T][b], rel=0.2)
            ratios.append(r["ours"] / paper.TABLE3[T][b])
    assert 11.0 < np.mean(ratios) < 14.0
    assert f"{np.mean(ratios):.1f} × on average" in r["diagnosis"]
    # the other readings leave Table 3 where it is, or do not fix it
    assert r["held [p-0.625v2]"] == "not held" and r["held [pulse-mean]"] == "not held"


def test_diagnosis_numbers_come_from_the_runs(diagnosed):
    frames, ex, rows = diagnosed
    by = {r["item"]: r for r in rows}
    r = by["static sequential T=15s: heave max"]
    h15, h90 = frames["static-seq-15"]["heave"].max(), frames["static-seq-90"]["heave"].max()
    assert f"ours {h15:.3f} m = the quasi-static {h90:.3f} m" in r["diagnosis"]
    r = by["waves: roll peak under tau=5s below tau=3s (same T, H)"]
    assert r["status"] == "explained" and f"{ex.est['T_roll']:.1f} s" in r["diagnosis"]
    assert 5.0 < ex.est["T_roll"] < 6.5          # 2π √(86.5e3 / (40000 · 9.81 · 0.2728))
    r = by["Table 4: M3 min, pulse wind, T=60s"]
    assert r["status"] == "unexplained" and f"over {len(ex.seeds['default'])} seeds" in \
        r["diagnosis"].replace("Over", "over")


def test_a_failing_experiment_is_unexplained_not_silent(diagnosed):
    """An item whose experiment raises is 'unexplained' and says so (never left empty)."""
    from validation.paper import diagnosis as D

    frames, ex, rows = diagnosed
    broken = D.Experiments(frames={k: v for k, v in frames.items() if k != "static-seq-90"},
                           est=ex.est)
    out = D.diagnose(paper.reproduction(frames), broken)
    r = {x["item"]: x for x in out}["static sequential T=15s: heave max"]
    assert r["status"] == "unexplained" and "could not run" in r["diagnosis"]


def test_shared_wave_torque_reading_moves_only_the_joint_torques(diagnosed):
    """Reading 'eq25-shared' (Eq. 25's torque on every body, by mass) over the suite's wave
    cases: the base's roll is the default's to round-off (a couple acts on the floating
    system the same on whichever body, the joints being prescribed), and every joint torque
    moves by 6500/40000 of the torque's amplitude (Table 2's masses: 6500 kg beyond each
    joint of D = 40000 kg; the amplitude D g GM π H / λ = 2π² D GM H / τ², λ = g τ² / 2π,
    reached at the row t = 0); the wave items' diagnoses quote it."""
    frames, ex, rows = diagnosed
    R = ex.readings["eq25-shared"]
    waves = [k for k in frames if k.startswith("waves-")]
    assert len(waves) == 30 and all(k in R for k in waves)   # T = 15, 60 s; τ = 3, 4, 5 s; 5 H
    for k in waves:
        a, b = frames[k], R[k]
        rng = float(a["roll"].max() - a["roll"].min())
        assert float((b["roll"] - a["roll"]).abs().max()) <= 1e-9 * rng, k
        H, tau = float(k.split("-H")[1]), float(k.split("-tau")[1].split("-")[0])
        amp = 2 * np.pi ** 2 * 40000.0 * ex.est["GM"] * H / tau ** 2 / 1e3      # kN·m
        for c in ("M2", "M3", "M4"):
            assert float((b[c] - a[c]).abs().max()) == pytest.approx(6500 / 40000 * amp,
                                                                     rel=1e-6), (k, c)
    r = {x["item"]: x for x in rows}["waves: roll peak under tau=5s below tau=3s (same T, H)"]
    assert "Reading 'Φ_FWA_i on every body'" in r["diagnosis"]


def test_silhouette_reading_only_lowers_the_wind_sway(diagnosed):
    """Reading 'shielding' over the wind cases: a hull's silhouette share is at most its own
    exposed height, so the mean-wind sway at the end of spreading is at most the default's
    in every Table 3 cell (and lower where the hulls stand side by side at the end); the
    Table 3 diagnosis quotes it."""
    frames, ex, rows = diagnosed
    R = ex.readings["shielding"]
    for T in paper.WIND_T:
        for b in (2, 4, 6):
            k = f"wind-T{T}-bf{b}"
            a, s = float(frames[k]["sway"].iloc[-1]), float(R[k]["sway"].iloc[-1])
            assert 0.0 < s < a, (k, a, s)
    r = {x["item"]: x for x in rows}["Table 3: sway at end of spreading, T=15s, Beaufort 6"]
    assert "Reading 'silhouette'" in r["diagnosis"]
