"""validation/sweep.py: grid expansion, dotted keys, per-case statistics, the table, reruns, CLI.

The cases are cut to t_end = 1 s (21 rows) so that the whole file runs in
seconds; all but one test use ``--serial`` (the cases in this process); one
test runs a real 2-worker LocalCluster and checks it gives the same rows.
"""
import shutil
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

import engines
from hmm_core import System
from hmm_core.problem.errors import InputError, SimulationError
from hmm_core.problem.model import load_model
from hmm_core.problem.scenario import load_scenario, load_scenario_data
from hmm_core.problem.tomlio import read_toml
from validation import sweep

from conftest import DATA, PAPER, ROOT

QS = ["sway", "heave", "roll", "M2", "M3", "M4"]
STAT_COLS = [f"{q}_{s}" for q in QS for s in sweep.STATS]


def write_spec(folder, grid: str, *, scenario=DATA / "traj-fluct.toml", model=PAPER,
               out="out", extra="") -> "Path":
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / "spec.toml"
    p.write_text(f'model = "{model}"\nscenario = "{scenario}"\nout = "{out}"\n{extra}'
                 f"[grid]\n{grid}")
    return p


MAIN_GRID = ('"wind.fluctuating.seed" = [1, 2]\n"spreading.duration" = [2.0, -1.0]\n'
             '"t_end" = [1.0]\n')


@pytest.fixture(scope="module")
def main_sweep(tmp_path_factory):
    """4 cases on traj-fluct (1 s each): seeds 1, 2 x durations 2 s (ok) and -1 s (invalid)."""
    spec = write_spec(tmp_path_factory.mktemp("sweep"), MAIN_GRID)
    report = sweep.run_sweep(spec, serial=True)
    return spec, report


def direct_frame(seed: float, duration: float, t_end: float, tmp_path):
    """The same case through a scenario *file* and engines.run (independent of the sweep)."""
    text = (DATA / "traj-fluct.toml").read_text()
    text = text.replace("seed = 4", f"seed = {seed}").replace("duration = 4.0",
                                                             f"duration = {duration}")
    text = text.replace("t_end = 6.0", f"t_end = {t_end}")
    p = tmp_path / f"direct-{seed}-{duration}.toml"
    p.write_text(text)
    return engines.run(System.from_files(PAPER, p), "hmm").to_frame()


def frame_stats(f) -> dict:
    """The statistics from the §8 DataFrame with pandas (a second implementation)."""
    out = {}
    for q in QS:
        i = f[q].abs().idxmax()
        out.update({f"{q}_peak": f[q][i], f"{q}_t_peak": f["t"][i], f"{q}_max": f[q].max(),
                    f"{q}_min": f[q].min(), f"{q}_mean": f[q].mean(),
                    f"{q}_std": f[q].std(ddof=0), f"{q}_final": f[q].iloc[-1]})
    return out


# --------------------------------------------------------------------------- the grid

def test_expand_grid_is_the_cartesian_product_first_key_slowest():
    grid = {"a": [1, 2, 3], "b.c": ["x", "y"], "d": [0.5]}
    cases = sweep.expand_grid(grid)
    assert len(cases) == 3 * 2 * 1
    assert cases == [{"a": a, "b.c": b, "d": 0.5} for a in (1, 2, 3) for b in ("x", "y")]
    assert len({tuple(c.values()) for c in cases}) == 6


def test_flatten_grid_joins_nested_tables_and_checks_lists(tmp_path):
    g = sweep.flatten_grid({"wind": {"fluctuating": {"seed": [0, 1]}}, "t_end": [3.0]}, "s.toml")
    assert g == {"wind.fluctuating.seed": [0, 1], "t_end": [3.0]}
    for bad, key, words in [({"t_end": 5.0}, "grid.t_end", "non-empty list"),
                            ({"t_end": []}, "grid.t_end", "non-empty list"),
                            ({"t_end": [1.0, "x"]}, "grid.t_end", "one kind"),
                            ({"t_end": [[1.0]]}, "grid.t_end", "one kind"),
                            ({"t_end": [1, 1.0]}, "grid.t_end", "distinct"),
                            ({"name": ["a", "b"]}, "grid.name", "other than name"),
                            ({}, "grid", "at least one")]:
        with pytest.raises(InputError) as ei:
            sweep.flatten_grid(bad, "s.toml")
        msg = str(ei.value)
        assert msg.startswith("s.toml: " + key + ": ") and words in msg, msg


def test_case_names_carry_the_values_used_not_the_base_names_old_ones(tmp_path):
    """The shipped waves-T15-tau4-H0.6 with other heights and one other period: the base
    name's H0.6 and tau4 are dropped and the values used named (also the one-value period);
    T15 (duration, not in the grid) and the name of a base without value tokens stay."""
    grid = '"waves.height" = [0.2, 0.4]\n"waves.period" = [3.0]\n'
    spec = sweep.load_spec(write_spec(tmp_path, grid, scenario="waves-T15-tau4-H0.6"))
    cases = spec.cases()
    assert [c.name for c in cases] == ["waves-T15_height=0.2_period=3.0",
                                       "waves-T15_height=0.4_period=3.0"]
    assert cases[0].data["waves"]["period"] == 3.0 and cases[0].data["waves"]["height"] == 0.2
    assert sweep.case_name("fluct-T15", {"spreading.duration": 4.0, "t_end": 12.0},
                           {"spreading.duration": [4.0, 8.0], "t_end": [12.0]}) \
        == "fluct_duration=4.0"
    assert sweep.case_name("static-seq-15", {"spreading.duration": 30.0}) \
        == "static-seq_duration=30.0"
    assert sweep.case_name("wind-T30-bf4", {"wind.mean_speed": 3.0}, {"wind.mean_speed": [3.0]}) \
        == "wind-T30_mean_speed=3.0"
    assert sweep.case_name("fluct-T60", {"wind.fluctuating.seed": 3},
                           {"wind.fluctuating.seed": [1, 3]}) == "fluct-T60_seed=3"


def test_spec_cases_count_values_and_names(tmp_path):
    spec = sweep.load_spec(write_spec(tmp_path, MAIN_GRID))
    cases = spec.cases()
    assert len(cases) == 4
    assert [(c.values["wind.fluctuating.seed"], c.values["spreading.duration"]) for c in cases] \
        == [(1, 2.0), (1, -1.0), (2, 2.0), (2, -1.0)]
    # keys that take one value (t_end) are left out of the names
    assert cases[0].name == "traj-fluct_seed=1_duration=2.0"
    assert len({c.name for c in cases}) == 4 and len({c.config for c in cases}) == 4
    # the dotted keys landed in the scenario data; the base data is untouched
    d = cases[3].data
    assert d["wind"]["fluctuating"]["seed"] == 2 and d["spreading"]["duration"] == -1.0
    assert d["t_end"] == 1.0 and d["name"] == cases[3].name
    assert spec.base_data == read_toml(DATA / "traj-fluct.toml")
    assert spec.columns[:3] == ["wind.fluctuating.seed", "spreading.duration", "t_end"]


# --------------------------------------------------------------------------- dotted keys

def test_set_dotted_creates_tables_and_keeps_siblings():
    d = {"spreading": {"form": "sequential", "duration": 4.0}}
    sweep.set_dotted(d, "wind.fluctuating.seed", 3)
    sweep.set_dotted(d, "spreading.duration", 9.0)
    assert d == {"spreading": {"form": "sequential", "duration": 9.0},
                 "wind": {"fluctuating": {"seed": 3}}}
    st = {"spreading": {"form": "custom", "stage": [{"end": 1.0}, {"end": 2.0}]}}
    sweep.set_dotted(st, "spreading.stage[1].end", 5.0)
    assert st["spreading"]["stage"] == [{"end": 1.0}, {"end": 5.0}]


@pytest.mark.parametrize("key,words", [
    ("spreading.form.x", "a table at 'form'"),
    ("spreading", "a key holding a value"),
    ("spreading.stage[0].end", "an existing array 'stage'"),
    ("a..b", "a dotted scenario key"),
])
def test_set_dotted_conflicts_name_the_file_and_grid_key(key, words):
    d = {"spreading": {"form": "sequential", "duration": 4.0}}
    with pytest.raises(InputError) as ei:
        sweep.set_dotted(d, key, 1.0, "spec.toml")
    msg = str(ei.value)
    assert msg.startswith(f"spec.toml: grid.{key}: ") and words in msg, msg


def test_load_scenario_data_matches_load_scenario_and_names_the_source():
    model = load_model(PAPER)
    a = load_scenario(DATA / "short-seq.toml", model)
    b = load_scenario_data(read_toml(DATA / "short-seq.toml"), model, DATA / "short-seq.toml")
    assert (a.name, a.t_end, a.dt, a.output_dt, a.waves, a.wind, a.source) == \
        (b.name, b.t_end, b.dt, b.output_dt, b.waves, b.wind, b.source)
    with pytest.raises(InputError) as ei:
        load_scenario_data({"spreading": {"form": "sequential", "duration": -1.0}}, model,
                           "spec.toml")
    assert str(ei.value) == "spec.toml: spreading.duration: expected a number > 0, got -1.0"


# --------------------------------------------------------------------------- one sweep

def test_one_row_per_case_and_failed_cases_recorded(main_sweep):
    spec, rep = main_sweep
    f = rep.frame
    assert len(f) == 4 and list(f["case"]) == [c.name for c in rep.spec.cases()]
    assert rep.counts == {"ok": 2, "stopped": 0, "failed": 2}
    assert rep.skipped == 0 and rep.ran == 4 and rep.failed == 2
    ok, bad = f[f["status"] == "ok"], f[f["status"] == "failed"]
    assert list(ok["spreading.duration"]) == [2.0, 2.0] and list(ok["error"]) == ["", ""]
    assert list(bad["spreading.duration"]) == [-1.0, -1.0]
    for msg in bad["error"]:
        # the validation of scenario files, naming the spec file and the grid key
        assert msg == f"{spec}: spreading.duration: expected a number > 0, got -1.0"
    assert bad[STAT_COLS].isna().all().all() and (bad["n_rows"] == 0).all()
    assert (ok["n_rows"] == 21).all() and np.allclose(ok["t_last"], 1.0, rtol=0, atol=1e-12)
    assert (ok["wall_s"] > 0).all() and (bad["wall_s"] >= 0).all()


def test_statistics_match_a_direct_run(main_sweep, tmp_path):
    _, rep = main_sweep
    ok = rep.frame[rep.frame["status"] == "ok"]
    for _, row in ok.iterrows():
        f = direct_frame(int(row["wind.fluctuating.seed"]), row["spreading.duration"], 1.0,
                         tmp_path)
        want = frame_stats(f)
        for c in STAT_COLS:
            assert row[c] == pytest.approx(want[c], rel=0, abs=1e-12), c
        assert abs(row["M3_peak"]) == pytest.approx(f["M3"].abs().max(), rel=0, abs=1e-12)


def test_table_files_and_summary(main_sweep):
    spec, rep = main_sweep
    out = spec.parent / "out"
    pq = pd.read_parquet(out / "results.parquet")
    csv = pd.read_csv(out / "results.csv", keep_default_na=False, na_values=[""])
    assert len(pq) == len(csv) == 4 and list(pq.columns) == list(csv.columns)
    assert list(pq.columns) == rep.spec.columns
    assert str(pq["wind.fluctuating.seed"].dtype) == "int64"
    num = STAT_COLS + ["wind.fluctuating.seed", "spreading.duration", "t_end"]
    np.testing.assert_allclose(csv[num].to_numpy(float), pq[num].to_numpy(float),
                               rtol=1e-9, atol=1e-12, equal_nan=True)
    assert not list(out.glob("*.tmp"))
    ok = pq[pq["status"] == "ok"]
    for q in QS:
        v = ok[f"{q}_peak"].abs().to_numpy()
        s = rep.stats[q]
        assert s["n"] == 2
        assert s["mean"] == pytest.approx(v.mean(), rel=1e-12)
        assert s["p95"] == pytest.approx(v.min() + 0.95 * (v.max() - v.min()), rel=1e-12)
        assert s["p99"] == pytest.approx(v.min() + 0.99 * (v.max() - v.min()), rel=1e-12)
        assert s["max"] == pytest.approx(v.max(), rel=1e-12)
    text = (out / "summary.md").read_text()
    assert text.startswith(rep.text.rstrip("\n"))      # the printed summary, then the figures
    assert "cases: 4: 2 ok, 0 stopped, 2 failed" in text and "0 skipped" in text
    m3 = rep.stats["M3"]
    assert (f"| M3 | kN·m | {m3['mean']:.4g} | {m3['p95']:.4g} | {m3['p99']:.4g} | "
            f"{m3['max']:.4g} |") in text


def test_stopped_case_keeps_the_statistics_of_its_partial_rows(tmp_path, capsys):
    spec = write_spec(tmp_path, '"waves.height" = [0.0, 30.0]\n"t_end" = [1.0]\n',
                      scenario=DATA / "capsize.toml")
    assert sweep.main([str(spec), "--serial"]) == 0      # a runaway is a result, not a failure
    f = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert list(f["status"]) == ["ok", "stopped"]
    row = f.iloc[1]
    assert "roll runs away" in row["error"] and "\n" not in row["error"]
    direct = load_scenario_data({**read_toml(DATA / "capsize.toml"), "t_end": 1.0},
                                load_model(PAPER), "x.toml")
    with pytest.raises(SimulationError) as ei:
        engines.run(System(load_model(PAPER), direct), "hmm")
    part = ei.value.partial.to_frame()
    assert row["n_rows"] == len(part) and 5 < len(part) < 21
    want = frame_stats(part)
    for c in STAT_COLS:
        assert row[c] == pytest.approx(want[c], rel=0, abs=1e-12), c
    assert "1 ok, 1 stopped, 0 failed" in capsys.readouterr().out


# --------------------------------------------------------------------------- reruns

@pytest.mark.slow
def test_rerun_skips_finished_cases_and_reruns_failed_ones(tmp_path):
    spec = write_spec(tmp_path, MAIN_GRID)
    first = sweep.run_sweep(spec, serial=True)
    second = sweep.run_sweep(spec, serial=True)
    assert second.skipped == 2 and second.ran == 2 and second.changed == 0
    assert second.counts == first.counts
    a, b = first.frame.set_index("case"), second.frame.set_index("case")
    ok = a.index[a["status"] == "ok"]
    # the finished rows are the stored ones (their wall times too), not new runs
    pd.testing.assert_frame_equal(a.loc[ok], b.loc[ok], check_dtype=False)
    assert "2 skipped (finished earlier)" in second.text
    # a changed base scenario reruns the finished cases too
    base = tmp_path / "base.toml"
    base.write_text("output_dt = 0.1\n" + (DATA / "traj-fluct.toml").read_text())
    spec2 = write_spec(tmp_path, MAIN_GRID, scenario=base)
    third = sweep.run_sweep(spec2, serial=True)
    assert third.skipped == 0 and third.changed == 2 and third.ran == 4
    assert (third.frame[third.frame["status"] == "ok"]["n_rows"] == 11).all()


def test_interrupted_sweep_keeps_finished_cases(tmp_path, monkeypatch):
    spec = write_spec(tmp_path, '"wind.fluctuating.seed" = [1, 2, 3]\n"t_end" = [1.0]\n')
    real, calls = sweep.case_row, []

    def flaky(*a, **k):           # the second case's row: Ctrl-C (the three ran as one batch)
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(sweep, "case_row", flaky)
    assert sweep.main([str(spec), "--serial"]) == 130
    f = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert list(f["wind.fluctuating.seed"]) == [1] and list(f["status"]) == ["ok"]
    monkeypatch.setattr(sweep, "case_row", real)
    rep = sweep.run_sweep(spec, serial=True)
    assert rep.skipped == 1 and rep.ran == 2 and rep.counts["ok"] == 3
    assert list(rep.frame["wind.fluctuating.seed"]) == [1, 2, 3]


def test_table_of_another_grid_is_an_input_error(tmp_path):
    spec = write_spec(tmp_path, '"t_end" = [1.0]\n')
    sweep.run_sweep(spec, serial=True)
    spec = write_spec(tmp_path, '"wind.fluctuating.seed" = [1]\n"t_end" = [1.0]\n')
    with pytest.raises(InputError) as ei:
        sweep.run_sweep(spec, serial=True)
    msg = str(ei.value)
    assert "results.parquet: holds a sweep over the grid keys t_end, not " in msg, msg
    assert "<" not in msg


# --------------------------------------------------------------------------- CLI

BAD_SPECS = [
    ("missing model", lambda d: f'scenario = "{DATA / "still.toml"}"\nout = "o"\n'
     '[grid]\n"t_end" = [1.0]\n', "model", "required"),
    ("grid value not a list", lambda d: f'model = "{PAPER}"\nscenario = "{DATA / "still.toml"}"\n'
     'out = "o"\n[grid]\n"t_end" = 1.0\n', "grid.t_end", "list"),
    ("unknown engine", lambda d: f'model = "{PAPER}"\nscenario = "{DATA / "still.toml"}"\n'
     'out = "o"\nengine = "warp"\n[grid]\n"t_end" = [1.0]\n', "engine", "one of"),
    ("unknown model file", lambda d: 'model = "nope.toml"\nscenario = "still"\nout = "o"\n'
     '[grid]\n"t_end" = [1.0]\n', "model", "existing model"),
    ("unknown scenario", lambda d: f'model = "{PAPER}"\nscenario = "no-such-case"\nout = "o"\n'
     '[grid]\n"t_end" = [1.0]\n', "scenario", "scenario file"),
    ("unknown spec key", lambda d: f'model = "{PAPER}"\nscenario = "{DATA / "still.toml"}"\n'
     'out = "o"\nworkers = 3\n[grid]\n"t_end" = [1.0]\n', "unknown key 'workers'", "allowed here"),
    ("unknown grid key", lambda d: f'model = "{PAPER}"\nscenario = "{DATA / "traj-fluct.toml"}"\n'
     'out = "o"\n[grid]\n"wind.fluctuating.sed" = [1, 2]\n', "grid.wind.fluctuating.sed",
     "known scenario key"),
    ("grid through a value", lambda d: f'model = "{PAPER}"\nscenario = "{DATA / "traj-fluct.toml"}"'
     '\nout = "o"\n[grid]\n"spreading.form.x" = [1]\n', "grid.spreading.form.x", "a table"),
    ("missing grid", lambda d: f'model = "{PAPER}"\nscenario = "{DATA / "still.toml"}"\n'
     'out = "o"\n', "grid", "required"),
    ("bad toml", lambda d: 'model = \n', "invalid TOML", "line 1"),
]


@pytest.mark.parametrize("kind,text,key,words", BAD_SPECS, ids=[b[0] for b in BAD_SPECS])
def test_bad_spec_is_one_line_and_exit_2(tmp_path, capsys, kind, text, key, words):
    p = tmp_path / "bad.toml"
    p.write_text(text(tmp_path))
    assert sweep.main([str(p), "--serial"]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1, cap.err
    assert lines[0].startswith(f"error: {p}: {key}") and words in lines[0], lines[0]
    assert not (tmp_path / "o").exists()


def test_cli_subprocess_bad_spec_and_bad_options(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text(f'model = "{PAPER}"\nscenario = "fluct-T15"\nout = "o"\n[grid]\n"t_end" = 2.0\n')
    for cmd in ([sys.executable, "-m", "validation.sweep", str(p)],
                [sys.executable, str(ROOT / "validation" / "sweep.py"), str(p)]):
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=ROOT)
        assert r.returncode == 2, r.stderr
        assert "Traceback" not in r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and str(p) in lines[0] and "grid.t_end" in lines[0]
    good = write_spec(tmp_path / "g", '"t_end" = [1.0]\n', scenario=DATA / "still.toml")
    assert sweep.main([str(good), "--workers", "0"]) == 2
    assert sweep.main([str(good), "--serial", "--workers", "2"]) == 2


# --------------------------------------------------------------------------- Dask

@pytest.mark.slow
def test_local_cluster_gives_the_serial_rows(main_sweep, tmp_path, capsys):
    """One real LocalCluster (2 worker processes): same rows as the serial run, to 1e-12."""
    spec, serial = main_sweep
    d = tmp_path / "dask"
    d.mkdir()
    shutil.copy(spec, d / "spec.toml")
    assert sweep.main([str(d / "spec.toml"), "--workers", "2"]) == 1   # 2 cases failed
    out = capsys.readouterr()
    assert "local Dask cluster, 2 worker processes" in out.err
    assert "cases: 4: 2 ok, 0 stopped, 2 failed" in out.out
    f = pd.read_parquet(d / "out" / "results.parquet")
    s = serial.frame
    assert list(f["case"]) == list(s["case"]) and list(f["status"]) == list(s["status"])
    assert [e.replace(str(d / "spec.toml"), str(spec)) for e in f["error"]] == list(s["error"])
    np.testing.assert_allclose(f[STAT_COLS].to_numpy(float), s[STAT_COLS].to_numpy(float),
                               rtol=0, atol=1e-12, equal_nan=True)


def test_existing_cluster_that_cannot_import_the_project_is_one_input_error():
    """--scheduler: a cluster whose scheduler or workers lack the project fails once, up front
    (not as a deserialization error in every case), naming --scheduler and the remedy."""
    from validation.sweep import check_cluster

    class Future:
        def result(self, timeout=None):
            raise RuntimeError("Error during deserialization of the task graph.")

    class Client:
        def wait_for_workers(self, n, timeout=None):
            return None

        def submit(self, fn, pure=False):
            return Future()

        def scheduler_info(self):
            return {"workers": {"w1": {}}}

    with pytest.raises(InputError, match=r"--scheduler.*pip install -e.*deserialization"):
        check_cluster(Client(), "tcp://example:8786")

    class NoWorkers(Client):
        def wait_for_workers(self, n, timeout=None):
            raise TimeoutError("no workers")

    with pytest.raises(InputError, match=r"at least one worker"):
        check_cluster(NoWorkers(), "tcp://example:8786", timeout=0.1)

    class Good(Client):
        def submit(self, fn, pure=False):
            class F:
                def result(self, timeout=None):
                    return fn()
            return F()

    assert check_cluster(Good(), "tcp://example:8786") == 1


# --------------------------------------------------------------------------- outputs a user reads

def test_out_option_shipped_names_and_default_folder(tmp_path, monkeypatch, capsys):
    """--out replaces the spec's out; a spec without out writes results/sweep-<name> in the
    current folder; model and scenario may be shipped names; a shipped spec resolves by name."""
    d = tmp_path / "spec"
    d.mkdir()
    p = d / "named.toml"
    p.write_text('model = "paper_4body"\nscenario = "fluct-T15"\n'
                 '[grid]\n"t_end" = [0.2]\n"wind.fluctuating.seed" = [1, 2]\n')
    monkeypatch.chdir(tmp_path)
    spec = sweep.load_spec(p)
    assert spec.model_path.samefile(PAPER)
    assert spec.scenario_path.name == "fluct-T15.toml"
    assert spec.out == (tmp_path / "results" / "sweep-named").resolve()
    elsewhere = tmp_path / "elsewhere"
    assert sweep.main([str(p), "--serial", "--out", str(elsewhere), "--no-plots"]) == 0
    assert (elsewhere / "results.parquet").is_file() and not (tmp_path / "results").exists()
    assert sweep.load_spec("example").path.name == "example.toml"
    with pytest.raises(InputError) as ei:
        sweep.load_spec("exampel")
    assert "did you mean 'example'" in str(ei.value)
    capsys.readouterr()


def test_summary_has_the_distribution_of_every_peak(main_sweep):
    """summary.md links one figure per quantity (histogram + ECDF, 95th and 99th percentiles);
    summary.html embeds the same figures and the same table (one file that opens offline)."""
    import base64
    import io
    import re

    import matplotlib.image as mpimg

    spec, rep = main_sweep
    out = spec.parent / "out"
    md = (out / "summary.md").read_text()
    links = re.findall(r"!\[[^\]]*\]\((figures/peak-[^)]+\.png)\)", md)
    assert links == [f"figures/peak-{q}.png" for q in QS]
    html = (out / "summary.html").read_text()
    imgs = re.findall(r"src='data:image/png;base64,([^']+)'", html)
    assert len(imgs) == len(QS)
    for link, b64 in zip(links, imgs):
        png = base64.b64decode(b64)
        assert png == (out / link).read_bytes()
        h, w = mpimg.imread(io.BytesIO(png)).shape[:2]
        assert w > 2 * h > 300            # two panels side by side
    m3 = rep.stats["M3"]
    assert f"<td>{m3['p99']:.4g}</td>" in html and f"| {m3['p99']:.4g} |" in md
    assert len(html) < 1_000_000


def test_keep_series_writes_each_case_and_reruns_cases_without_one(tmp_path, capsys):
    spec = write_spec(tmp_path, '"wind.fluctuating.seed" = [1, 2]\n"spreading.duration" = [2.0]\n'
                                '"t_end" = [1.0]\n')
    assert sweep.main([str(spec), "--serial", "--no-plots"]) == 0
    assert not (tmp_path / "out" / "series").exists()
    rep = sweep.run_sweep(spec, serial=True, keep_series=True, plots=False)
    assert rep.skipped == 0 and rep.ran == 2          # finished, but no series yet: run again
    for seed in (1, 2):
        f = pd.read_parquet(tmp_path / "out" / "series" / f"traj-fluct_seed={seed}.parquet")
        want = direct_frame(seed, 2.0, 1.0, tmp_path)
        assert list(f.columns) == list(want.columns) and len(f) == len(want) == 21
        np.testing.assert_allclose(f.to_numpy(float), want.to_numpy(float), rtol=0, atol=1e-12)
    again = sweep.run_sweep(spec, serial=True, keep_series=True, plots=False)
    assert again.skipped == 2 and again.ran == 0
    capsys.readouterr()


@pytest.mark.slow
def test_stale_temporary_files_are_removed_and_progress_is_one_line_per_case(tmp_path):
    spec = write_spec(tmp_path, '"wind.fluctuating.seed" = [1, 2]\n"t_end" = [0.5]\n')
    (tmp_path / "out").mkdir()
    stale = tmp_path / "out" / "results.parquet.abcd1234.tmp"
    stale.write_bytes(b"x" * 1000)
    keep = tmp_path / "out" / "notes.tmp"          # not one of ours: left alone
    keep.write_text("mine")
    r = subprocess.run([sys.executable, "-m", "validation.sweep", str(spec), "--serial",
                        "--no-plots"], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert not stale.exists() and keep.read_text() == "mine"
    err = r.stderr.strip().splitlines()
    assert "removed 1 temporary file(s)" in err[0]
    assert [ln.split(":")[0] for ln in err[1:]] == ["[1/2] traj-fluct_seed=1",
                                                    "[2/2] traj-fluct_seed=2"]
    assert "\r" not in r.stderr


def test_grid_integer_range(tmp_path):
    """``{ range = [start, stop(, step)] }`` gives Python's integers (stop excluded); a bad
    range is one line naming the key."""
    assert sweep.flatten_grid({"wind": {"fluctuating": {"seed": {"range": [3, 9, 2]}}}},
                              "spec.toml") == {"wind.fluctuating.seed": [3, 5, 7]}
    assert sweep.flatten_grid({"x": {"range": [0, 1000]}}, "s")["x"] == list(range(1000))
    for bad in ({"range": [0, 0]}, {"range": [0, 1.5]}, {"range": [0, 5, 0]},
                {"range": [0, 5], "step": 1}, {"range": [0, 10 ** 9]}):
        with pytest.raises(InputError) as ei:
            sweep.flatten_grid({"x": bad}, "spec.toml")
        assert str(ei.value).startswith("spec.toml: grid.x: expected { range = [start, stop] }")


def test_shipped_thousand_seed_spec_plans_a_thousand_cases():
    from validation import resolve_sweep

    spec = sweep.load_spec(resolve_sweep("fluct-1000"))
    cases = sweep.plan(spec)
    assert len(cases) == 1000
    assert [c.values["wind.fluctuating.seed"] for c, _ in cases][:3] == [0, 1, 2]
