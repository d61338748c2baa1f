"""The benchmark (validation/bench.py) and its generated chains (validation/chains.py).

No timing thresholds here: only the structure and the arithmetic of the
benchmark's output, and the validity of the generated models.
"""
import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

import engines
from hmm_core.loads.hydrostatics import solve_equilibrium
from hmm_core.problem.model import load_model
from hmm_core.problem.scenario import load_scenario

from conftest import ROOT
from validation import bench
from validation.chains import (DEFAULT_GEOMETRY, chain_model_toml, chain_system, load_chain,
                               write_chain)

AVAILABLE = engines.available_engines()


@pytest.mark.parametrize("n", [4, 8])
def test_chain_is_a_valid_floating_model(tmp_path, n):
    """A chain of n bodies loads, is serial, and floats level in its stowed state.

    The stowed chain is a rectangular pontoon (B = 4 m, H = 1.6 m, L = 10 m) with the
    planks above the water, so (docs/model.md §5.4, box barge):
    draft T = D / (ρ B L), GM = T/2 + B²/(12 T) − KG, roll 0 (symmetric).
    """
    g = DEFAULT_GEOMETRY
    text = chain_model_toml(n)
    assert text.count("[[body]]") == n
    model = load_chain(n, tmp_path)
    assert model.n == n
    assert [b.parent for b in model.bodies] == list(range(-1, n - 1))       # a serial chain
    assert all(b.mass > 0.0 and b.inertia > 0.0 and b.hull is not None for b in model.bodies)
    D = g.base_mass + g.link_mass_total
    assert model.total_mass == pytest.approx(D, rel=1e-12)
    eq = solve_equilibrium(model)
    T = D / (model.environment.rho_water * g.base_width * g.length)
    KG = (g.base_mass * g.base_com
          + g.link_mass_total * (g.base_height + g.link_thickness / 2)) / D
    assert eq.draft == pytest.approx(T, rel=1e-9)
    assert abs(eq.theta) <= 1e-9
    assert eq.GM == pytest.approx(T / 2 + g.base_width ** 2 / (12 * T) - KG, rel=1e-9)
    assert eq.GM > 1.0
    # the scenario moves every joint, the total turn is the curl (180 deg by default)
    _, scen = write_chain(n, tmp_path)
    sc = load_scenario(scen, model)
    assert sorted({s.joint for s in sc.schedule.stages}) == list(range(1, n))
    q_end = sc.schedule(sc.t_end)[0]
    assert np.degrees(q_end[1:].sum()) == pytest.approx(180.0, abs=1e-9)
    assert sc.waves is not None and sc.wind is not None and sc.wind.fluctuating is not None


def test_chain_rejects_too_few_bodies():
    with pytest.raises(ValueError, match="at least 2 bodies"):
        chain_model_toml(1)


@pytest.mark.slow
def test_engines_agree_on_a_chain(tmp_path):
    """Every registered engine gives the same accelerations() on an 8-body chain, 1e-9
    relative; an engine whose backend does not import here fails the test (never skipped)."""
    assert AVAILABLE == list(engines.ENGINES), set(engines.ENGINES) - set(AVAILABLE)
    s = chain_system(8, tmp_path)
    rng = np.random.default_rng(8)
    for _ in range(2):
        t = float(rng.uniform(0.5, 9.5))                    # joints in motion
        y = s.initial_base_state + np.r_[rng.normal(0.0, [0.3, 0.05, 0.1]),
                                         rng.normal(0.0, [0.2, 0.1, 0.05])]
        ref_name = AVAILABLE[0]
        a0, tq0 = engines.get_engine(ref_name, s).accelerations(t, y)
        assert np.max(np.abs(a0)) > 1e-3 and np.max(np.abs(tq0)) > 1.0      # not a trivial state
        for name in AVAILABLE[1:]:
            a, tq = engines.get_engine(name, s).accelerations(t, y)
            assert a.shape == (3,) and tq.shape == (7,)
            assert np.max(np.abs(a - a0)) <= 1e-9 * np.max(np.abs(a0)), (name, a, a0)
            assert np.max(np.abs(tq - tq0)) <= 1e-9 * np.max(np.abs(tq0)), (name, tq, tq0)


def test_add_ratios_and_summarize():
    rows = [{"measure": "m", "status": "ok", "median_s": 3.0e-6},
            {"measure": "m", "status": "ok", "median_s": 1.5e-6},
            {"measure": "m", "status": "n/a", "median_s": math.nan},
            {"measure": "k", "status": "ok", "median_s": 0.7}]
    bench.add_ratios(rows)
    assert [r["ratio"] for r in rows[:2]] == [2.0, 1.0]
    assert math.isnan(rows[2]["ratio"]) and rows[3]["ratio"] == 1.0
    s = bench.summarize([3.0, 1.0, 2.0, 5.0])
    assert s == {"samples": 4, "min_s": 1.0, "median_s": 2.5, "max_s": 5.0}


@pytest.mark.slow
def test_paired_ratio_is_the_median_of_the_rounds_ratios():
    """Round 2 ran in a slow phase (both batches twice as long): the paired ratio is the
    median of [2.4, 2.3, 2.3] = 2.3, where the ratio of the medians (2.4 / 1) is not."""
    call = {"round_s": [2.4e-6, 4.6e-6, 2.3e-6]}
    native = {"round_s": [1.0e-6, 2.0e-6, 1.0e-6]}
    assert bench.paired_ratio(call, native) == pytest.approx(2.3, rel=1e-12)
    assert np.median(call["round_s"]) / np.median(native["round_s"]) == pytest.approx(2.4)
    assert math.isnan(bench.paired_ratio(call, {"round_s": [1e-6, 2e-6]}))   # other rounds
    assert math.isnan(bench.paired_ratio(call, {}))                           # not timed


def test_interleaved_rotates_the_order_and_isolates_failures():
    calls = []

    def make(name, fail_at=None):
        def batch():
            calls.append(name)
            if fail_at is not None and calls.count(name) == fail_at:
                raise RuntimeError("boom")
            return 4
        return batch

    samples, errors = bench.interleaved({"a": make("a"), "b": make("b"), "c": make("c", 2)}, 3)
    assert calls == ["a", "b", "c", "b", "c", "a", "a", "b"]    # round 3 skips the failed c
    assert {k: len(v) for k, v in samples.items()} == {"a": 3, "b": 3, "c": 1}
    assert errors == {"c": "RuntimeError: boom"}
    assert all(v >= 0.0 for vs in samples.values() for v in vs)


def test_fmt_time():
    assert bench.fmt_time(1.514e-4) == "151 µs"
    assert bench.fmt_time(1.234e-3) == "1.23 ms"
    assert bench.fmt_time(6.02) == "6.02 s"
    assert bench.fmt_time(math.nan) == "n/a"


@pytest.mark.slow
def test_quick_run_writes_consistent_tables(tmp_path):
    out = tmp_path / "bench"
    assert bench.main(["--quick", "--out", str(out)]) == 0
    for f in ["bench.csv", "bench.md", "bench.png", "scaling.csv", "scaling.md", "scaling.png",
              "batch.csv", "batch.md", "batch.png"]:
        assert (out / f).is_file(), f
    for f in ["bench.png", "scaling.png", "batch.png"]:
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.rglob("*.tmp"))

    df = pd.read_csv(out / "bench.csv", keep_default_na=False, na_values=[""])
    assert list(df.columns) == bench.BENCH_COLUMNS
    measures = [m.key for m in bench.MEASURES]
    parts = ["native", "loads", "remainder", "hydro"]   # of the accelerations() call, every engine
    with_c = set(df[df.measure == "native_c"].engine)   # native calls from compiled code
    assert with_c <= {"mujoco", "mujoco-native"}
    own = [("hmm", m) for m in bench.HMM_PARTS] if "hmm" in AVAILABLE else []  # hmm's split
    assert len(df) == len(AVAILABLE) * (len(measures) + len(parts)) + len(with_c) + len(own)
    assert sorted(zip(df.engine, df.measure)) == sorted(
        [(e, m) for e in AVAILABLE for m in measures + parts] + [(e, "native_c") for e in with_c]
        + own)
    assert set(df.status) <= {"ok", "n/a", "derived"}
    # the remainder is the call less its native calls (from compiled code where the adapter
    # makes them so) and the shared loads, to round-off of the medians
    for e in AVAILABLE:
        row = {m: df[(df.engine == e) & (df.measure == m)].iloc[0] for m in df.measure.unique()
               if ((df.engine == e) & (df.measure == m)).any()}
        rem = row["remainder"]
        assert rem.status == "derived", e
        nat = row.get("native_c") if e in with_c else row["native"]
        native = nat.median_s if nat.status == "ok" else 0.0
        assert abs(rem.median_s - (row["accelerations"].median_s - native
                                   - row["loads"].median_s)) <= 1e-12, e
        if e.startswith("hmm"):                    # no engine library: nothing native
            assert row["native"].status == "n/a", e
        if e in ("pinocchio", "mujoco", "mujoco-native", "drake", "drake-native"):
            assert row["native"].status == "ok", e
        # the same calls with the [hydrodynamics] option: measured wherever the engine takes
        # it; the native steppers refuse it (n/a, with the refusal as the note)
        assert row["hydro"].status == ("n/a" if e.endswith("-native") else "ok"), e
    df = df[df.status != "derived"]
    for m, g in df.groupby("measure"):
        ok = g[g.status == "ok"]
        assert len(ok) >= 1, m
        assert (ok.ratio >= 1.0).all() and ok.ratio.min() == 1.0, m
        assert (ok.min_s <= ok.median_s).all() and (ok.median_s <= ok.max_s).all(), m
        assert (ok.min_s > 0.0).all() and (ok.samples >= 1).all() and (ok.ops_per_batch >= 1).all()
        na = g[g.status == "n/a"]
        assert na.median_s.isna().all() and na.ratio.isna().all() and (na.note != "").all()
    # the accelerations() measure applies to every engine (the engine contract)
    assert (df[df.measure == "accelerations"].status == "ok").all()
    # quick: one repeat of the whole scenario
    assert (df[(df.measure == "scenario") & (df.status == "ok")].samples == 1).all()

    md = (out / "bench.md").read_text()
    for e in AVAILABLE:
        assert f"| {e} |" in md
    assert "× fastest" in md and "×1.00" in md

    sc = pd.read_csv(out / "scaling.csv", keep_default_na=False, na_values=[""])
    assert list(sc.columns) == bench.SCALING_COLUMNS
    assert len(sc) == len(AVAILABLE) * (1 + len(bench.QUICK_SIZES))
    assert sorted(set(sc.n)) == sorted({4, *bench.QUICK_SIZES})
    assert (sc.status == "ok").all()
    for model, g in sc.groupby("model"):
        assert sorted(g.engine) == sorted(AVAILABLE)
        assert (g.ratio >= 1.0).all() and g.ratio.min() == 1.0, model
        assert (g.min_s <= g.median_s).all() and (g.median_s <= g.max_s).all(), model
    # the generated chain files are valid models
    for n in bench.QUICK_SIZES:
        assert load_model(out / "chains" / f"chain{n}.toml").n == n

    bt = pd.read_csv(out / "batch.csv", keep_default_na=False, na_values=[""])
    assert list(bt.columns) == bench.BATCH_COLUMNS
    assert sorted(zip(bt["mode"], bt.batch_size)) == sorted(
        (m, b) for m in bench.BATCH_MODES for b in bench.QUICK_BATCH_SIZES)
    assert (bt.status == "ok").all() and (bt.sim_s_per_case == 0.5).all()
    # throughput = cases × simulated seconds / median wall time; speedup against one case alone
    np.testing.assert_allclose(bt.throughput, bt.batch_size * 0.5 / bt.median_s, rtol=1e-8)  # CSV digits
    alone = bt[(bt["mode"] == "one by one") & (bt.batch_size == 1)]
    assert float(alone.speedup.iloc[0]) == 1.0
    np.testing.assert_allclose(bt.speedup, bt.throughput / float(alone.throughput.iloc[0]),
                               rtol=1e-8)


@pytest.mark.parametrize("argv, key", [(["--engines", "nope"], "--engines"),
                                       (["--sizes", "1,4"], "--sizes"),
                                       (["--sections", "engines,bogus"], "--sections"),
                                       (["--repeats", "0"], "--repeats"),
                                       (["--batch-sizes", "0,2"], "--batch-sizes"),
                                       (["--batch-scenario", "nope"], "nope")])
def test_bad_arguments_are_one_line_errors(argv, key, tmp_path, capsys):
    assert bench.main(argv + ["--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and key in err and "\n" not in err
    assert not any(tmp_path.iterdir())


@pytest.mark.slow
def test_script_and_module_entry_points():
    for cmd in ([sys.executable, "validation/bench.py", "--help"],
                [sys.executable, "-m", "validation.bench", "--help"]):
        p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
        assert p.returncode == 0, p.stderr
        assert "--quick" in p.stdout and "--engines" in p.stdout


def test_hmm_call_split_is_the_differences_of_its_parts():
    """The table 'engine hmm, one call': solve = the compiled loop's time, entry = direct −
    solve, Python side = call − direct, each with its share of the call; nothing when a
    part is missing."""
    from validation.bench import hmm_markdown

    def row(measure, s, status="ok"):
        return {"engine": "hmm", "measure": measure, "median_s": s, "status": status}
    rows = [row("accelerations", 4e-6), row("direct", 2e-6), row("solve", 1.5e-6),
            row("entry", 4e-7), dict(row("accelerations", 9e-6), engine="pinocchio")]
    md = hmm_markdown(rows)
    lines = md.splitlines()
    assert "| 1.5 µs | 38% |" in lines[2]            # the solve: 1.5 of 4 µs
    assert "| 500 ns | 12% |" in lines[3]            # the entry: 2 − 1.5 µs
    assert "| 400 ns | 10% |" in lines[4]            # the no-op call, measured alone
    assert "| 2 µs | 50% |" in lines[5]              # the Python side: 4 − 2 µs
    assert "| 4 µs | 100% |" in lines[6]
    assert hmm_markdown(rows[:3]) == ""              # 'entry' not measured
