"""The agreement report: files, numbers, verdicts (stopped runs too) and the two renderings."""
import hashlib
import html as htmllib
import json
import re
from collections import Counter

import numpy as np
import pandas as pd
import pytest

import engines
from hmm_core import System
from hmm_core.problem.errors import SimulationError
from validation.reporting.agreement import compare_frames
from validation.reporting.report import (ReportContext, ScenarioRuns, analyse, spreading_interval,
                               write_report)

from conftest import DATA, PAPER, SCEN
from figure_check import figure_problems


def _runs_of(path, names=("hmm", "pinocchio")):
    """ScenarioRuns of one scenario file, stopped runs kept as the CLI keeps them."""
    s = System.from_files(PAPER, path)
    r = ScenarioRuns(s.scenario.name, s.scenario.duration, source=str(path),
                     spreading=spreading_interval(s.scenario))
    for e in names:
        try:
            r.frames[e] = engines.simulate(s, e)
            r.status[e] = "ok"
        except SimulationError as exc:
            r.frames[e] = exc.partial.to_frame()
            r.status[e] = "stopped"
            r.stops[e] = {"t": exc.time, "quantity": exc.quantity, "message": str(exc)}
    return r


@pytest.fixture(scope="module")
def runs():
    return [_runs_of(DATA / "traj-static.toml")]


@pytest.fixture(scope="module")
def capsize():
    return _runs_of(DATA / "capsize.toml", ("hmm", "pinocchio", "mujoco"))


def _copy(r, **kw):
    out = ScenarioRuns(r.name, r.duration, dict(r.frames), dict(r.status), dict(r.stops),
                       dict(r.errors), r.spreading, r.source)
    for k, v in kw.items():
        setattr(out, k, v)
    return out


def test_report_files_and_numbers(runs, tmp_path):
    ctx = ReportContext(argv=["compare.py", "--engines", "hmm,pinocchio"], model_path=str(PAPER),
                        engines=["hmm", "pinocchio"])
    data = write_report(tmp_path, runs, context=ctx)
    for f in ("report.md", "report.html", "agreement.json", "figures/traj-static-series.png",
              "figures/traj-static-diff.png"):
        assert (tmp_path / f).is_file(), f
    assert data["verdict"].startswith("PASS") and data["failed"] == 0 and data["kind"] == "pass"
    assert data["comparisons"] == 6                      # sway, heave, roll, M2–M4
    j = json.loads((tmp_path / "agreement.json").read_text())
    ref = compare_frames(runs[0].frames["hmm"], runs[0].frames["pinocchio"])
    got = j["scenarios"][0]["pairs"][0]["metrics"]
    for q in ref:
        assert got[q]["max_abs"] == pytest.approx(ref[q]["max_abs"], rel=1e-12, abs=1e-300)
    pk = j["scenarios"][0]["peaks"]["hmm"]["sway"]
    f = runs[0].frames["hmm"]
    assert pk["min"] == f["sway"].min() and pk["t_min"] == f["t"][f["sway"].idxmin()]
    html = (tmp_path / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 2
    assert not re.search(r"(src|href)=['\"](?!data:|#)", html)     # opens offline
    md = (tmp_path / "report.md").read_text()
    assert md.splitlines()[2] == f"> **{data['verdict']}**"         # the banner, at the top
    # provenance: the model's hash, the command line, the versions, the cores
    prov = j["provenance"]
    assert prov["files"][0]["sha256"] == hashlib.sha256(PAPER.read_bytes()).hexdigest()
    assert prov["files"][1]["path"] == str(DATA / "traj-static.toml")
    assert prov["command"] == "compare.py --engines hmm,pinocchio"
    for p in ("numpy", "scipy", "mujoco", "pin", "numba", "floating-multibody"):
        assert prov["packages"][p][0].isdigit(), p
    assert prov["machine"]["cores"] >= 1
    assert prov["files"][0]["sha256"] in html and prov["files"][0]["sha256"] in md


def test_report_fails_a_perturbed_engine(runs):
    r = runs[0]
    f = r.frames["pinocchio"].copy()
    f.loc[50, "roll"] += 1e-6 * np.ptp(f["roll"])         # 1e-6 of range > exact tier 1e-8
    bad = _copy(r, frames={**r.frames, "pinocchio": f})
    data = analyse([bad])
    assert data["verdict"].startswith("FAIL: 1 of 6")
    m = data["scenarios"][0]["pairs"][0]["metrics"]
    assert not m["roll"]["pass"] and m["sway"]["pass"]
    assert m["roll"]["rel_range"] == pytest.approx(1e-6, rel=1e-3)


def test_capsize_in_every_engine_alike_is_not_a_failure(capsize):
    """All engines capsize at the same output row for the same reason and agree before it."""
    r = capsize
    assert set(r.status.values()) == {"stopped"}
    t = {e: v["t"] for e, v in r.stops.items()}
    assert max(t.values()) - min(t.values()) <= 0.05 + 1e-12
    data = analyse([r])
    sc = data["scenarios"][0]
    assert sc["verdict"] == "STOPPED" and data["kind"] == "stopped" and data["failed"] == 0
    t0 = min(t.values())
    assert data["verdict"].startswith(
        f"STOPPED at t = {t0:.3f}".rstrip("0").rstrip(".")
        + " s (roll beyond ±90°) in every engine; agreement PASS")
    assert sc["comparisons"] == 3 * 6                        # 3 pairs over the common span
    assert sc["span"]["rows"] == len(r.frames["hmm"]) and sc["span"]["rows"] > 5


def test_an_engine_that_stops_alone_fails_naming_engines_and_times(runs):
    r = runs[0]
    f = r.frames["pinocchio"].iloc[:41]                     # rows up to t = 2.0 s
    bad = _copy(r, frames={"hmm": r.frames["hmm"], "pinocchio": f},
                status={"hmm": "ok", "pinocchio": "stopped"},
                stops={"pinocchio": {"t": 2.05, "quantity": "roll", "message": "x"}})
    data = analyse([bad])
    v = data["verdict"]
    assert v.startswith("FAIL") and data["kind"] == "fail"
    assert "pinocchio stopped at t = 2.05 s (roll beyond ±90°); hmm ran to the end (t = 6 s)" in v
    sc = data["scenarios"][0]
    assert sc["failed"] == 0 and sc["span"]["rows"] == 41    # they agree over the common span


def test_engines_that_stop_at_different_times_fail(capsize):
    r = capsize
    later = r.frames["pinocchio"]
    early = r.frames["hmm"].iloc[:-3]
    t_h = r.stops["hmm"]["t"] - 3 * 0.05
    bad = _copy(r, frames={"hmm": early, "pinocchio": later},
                status={"hmm": "stopped", "pinocchio": "stopped"},
                stops={"hmm": {**r.stops["hmm"], "t": t_h}, "pinocchio": r.stops["pinocchio"]})
    v = analyse([bad])["verdict"]
    assert v.startswith("FAIL") and "engines stopped at different times" in v
    assert f"hmm at t = {t_h:.3f}".rstrip("0").rstrip(".") in v
    # within one output step is alike
    ok = _copy(bad, stops={"hmm": {**r.stops["hmm"], "t": r.stops["pinocchio"]["t"] - 0.05},
                           "pinocchio": r.stops["pinocchio"]},
               frames={"hmm": r.frames["hmm"], "pinocchio": r.frames["pinocchio"]})
    assert analyse([ok])["scenarios"][0]["verdict"] == "STOPPED"
    other = _copy(r, stops={**r.stops, "hmm": {**r.stops["hmm"], "quantity": "heave"}})
    v = analyse([other])["verdict"]
    assert v.startswith("FAIL") and "for different reasons" in v and "heave beyond ±100 m" in v


def test_one_engine_is_a_neutral_note(runs, tmp_path):
    r = _copy(runs[0], frames={"hmm": runs[0].frames["hmm"]}, status={"hmm": "ok"})
    data = write_report(tmp_path, [r], context=ReportContext(argv=["x"], engines=["hmm"]))
    assert data["kind"] == "neutral" and data["verdict"].startswith("ONE ENGINE (hmm)")
    html = (tmp_path / "report.html").read_text()
    assert 'class="banner neutral"' in html and "NO COMPARISON" not in html
    banner = re.search(r'<div class="banner[^>]*>(.*?)</div>', html).group(1)
    assert 'class="mark fail"' not in html and "FAIL" not in banner
    assert html.count("data:image/png;base64,") == 1       # signals, no difference figure


def test_error_and_interrupted_runs_are_shown(runs, tmp_path):
    r = runs[0]
    err = _copy(r, frames={"hmm": r.frames["hmm"], "pinocchio": r.frames["pinocchio"]},
                status={"hmm": "ok", "pinocchio": "ok", "mujoco": "error"},
                errors={"mujoco": "models/x.toml: body[1].mass: expected a number"})
    cut = _copy(r, name="cut", frames={"hmm": r.frames["hmm"],
                                       "pinocchio": r.frames["pinocchio"].iloc[:30]},
                status={"hmm": "ok", "pinocchio": "interrupted"})
    data = write_report(tmp_path, [err, cut], context=ReportContext(argv=["x"], interrupted=True))
    v = [s["verdict"] for s in data["scenarios"]]
    assert v == ["ERROR", "INTERRUPTED"]
    assert data["verdict"].startswith("INTERRUPTED: this report covers the runs that finished; "
                                      "ERROR: 1 run(s) failed (traj-static/mujoco: models/x.toml")
    assert data["scenarios"][1]["span"]["rows"] == 30
    md = (tmp_path / "report.md").read_text()
    assert "**mujoco** error: models/x.toml: body[1].mass: expected a number" in md
    assert "**pinocchio** interrupted before the end" in md


def _numbers(text):
    return Counter(re.findall(r"[-+−]?\d+(?:\.\d+)?(?:e[-+]\d+)?", text))


def _md_text(md):
    md = re.sub(r"^!\[.*$", "", md, flags=re.M)                 # figure lines
    md = re.sub(r'<a id="[^"]*"></a>', "", md)
    md = re.sub(r"\]\(#[^)]*\)", "]", md)                       # link targets
    return md.replace("\\", "")


def _html_text(h):
    h = re.sub(r"<style>.*?</style>", "", h, flags=re.S)
    h = re.sub(r"<title>.*?</title>", "", h, flags=re.S)
    return htmllib.unescape(re.sub(r"<[^>]+>", " ", h))


def test_html_and_markdown_carry_the_same_numbers(runs, capsize, tmp_path):
    from validation.paper import reproduction as paper

    rows = paper.reproduction({"static-seq-15": runs[0].frames["hmm"]})  # any rows will do
    ctx = ReportContext(argv=["compare.py", "--suite", "paper"], model_path=str(PAPER),
                        engines=["hmm", "pinocchio"], suite="paper", reproduction=rows,
                        notes=["first run: 12.5 s of it compiled numba kernels"])
    write_report(tmp_path, [runs[0], capsize], context=ctx)
    md = _numbers(_md_text((tmp_path / "report.md").read_text()))
    html = _numbers(_html_text((tmp_path / "report.html").read_text()))
    assert md == html
    assert sum(md.values()) > 300
    text = (tmp_path / "report.md").read_text()
    assert "Paper reproduction" in text and "12.5 s of it compiled" in text


def test_single_body_model_has_no_torque_or_angle_columns(tmp_path):
    """A floating body with no joints: the report has no M or q columns, and works."""
    model = tmp_path / "one.toml"
    model.write_text('[[body]]\nname = "pontoon"\nmass = 27000.0\ncom = [0.0, 0.491]\n'
                     "inertia = 26210.0\nhull = [[-1.65, 0.0], [1.65, 0.0], [1.65, 1.64], "
                     "[-1.65, 1.64]]\nlength = 13.0\ndamping = [0.0, 4.7e4, 1.7e4]\n")
    scen = tmp_path / "waves.toml"
    scen.write_text('name = "one-waves"\nt_end = 4.0\n[waves]\nheight = 0.6\nperiod = 3.0\n'
                    "[wind]\nbeaufort = 4\n")
    s = System.from_files(model, scen)
    r = ScenarioRuns("one-waves", 0.0, source=str(scen), spreading=spreading_interval(s.scenario))
    for e in ("hmm", "pinocchio"):
        res = engines.run(s, e)
        com = np.array(res.base_com)
        base = np.array(res.base)
        r.frames[e] = pd.DataFrame({"t": res.t, "sway": com[:, 0] - com[0, 0],
                                    "heave": com[:, 1] - com[0, 1],
                                    "roll": np.degrees(base[:, 2] - base[0, 2]),
                                    "wind_speed": res.wind_speed})
        r.status[e] = "ok"
    data = write_report(tmp_path / "out", [r], context=ReportContext(argv=["x"],
                                                                      model_path=str(model)))
    assert r.spreading is None
    assert data["verdict"].startswith("PASS: all 3 comparisons"), data["verdict"]
    sc = data["scenarios"][0]
    assert list(sc["peaks"]["hmm"]) == ["sway", "heave", "roll"]
    md = (tmp_path / "out" / "report.md").read_text()
    assert "no joint motion" in md and "| M" not in md and "(kN·m)" not in md
    assert (tmp_path / "out" / "figures" / "one-waves-series.png").stat().st_size > 5_000
    from validation.reporting.animate import animate

    frame = r.frames["hmm"].assign(**{})
    animate(s, frame, tmp_path / "a.gif", tmp_path / "s.png", every=1.0)
    assert (tmp_path / "s.png").stat().st_size > 5_000


def test_report_size_per_scenario(tmp_path):
    """Figures are palette PNGs: a 35 s scenario on four engines costs < 150 kB of report.html
    (the default set's 7 scenarios must fit in 1.5 MB, the suite's 53 in 8 MB)."""
    s = System.from_files(PAPER, SCEN / "static-seq-15.toml")
    base = engines.simulate(s, "hmm")
    r = ScenarioRuns(s.scenario.name, s.scenario.duration, source=None,
                     spreading=spreading_interval(s.scenario))
    rng = np.random.default_rng(0)
    for k, e in enumerate(("hmm", "pinocchio", "mujoco", "mujoco-native")):
        f = base.copy()
        for q in ("sway", "heave", "roll", "M2", "M3", "M4"):     # round-off-sized differences
            f[q] = f[q] + (k > 0) * 1e-12 * np.ptp(f[q]) * rng.standard_normal(len(f))
        r.frames[e], r.status[e] = f, "ok"
    write_report(tmp_path / "one", [r])
    write_report(tmp_path / "none", [r], plots=False)
    per_scenario = ((tmp_path / "one" / "report.html").stat().st_size
                    - (tmp_path / "none" / "report.html").stat().st_size)
    assert 20_000 < per_scenario < 150_000, per_scenario


@pytest.mark.slow
def test_animation_poses_and_files(tmp_path):
    from PIL import Image
    from hmm_core.loads.hydrostatics import body_poses
    from validation.reporting.animate import animate, poses

    s = System.from_files(PAPER, DATA / "traj-static.toml")
    f = engines.simulate(s, "pinocchio")
    o, a = poses(s, f)
    y = s.initial_base_state
    o0, a0 = body_poses(s.model, y[:3])
    assert np.allclose(o[0], o0, atol=1e-9) and np.allclose(a[0], a0, atol=1e-12)
    # spread at the end: deck2 turned +180°, deck4 −180° relative to the base
    assert np.degrees(a[-1, 1] - a[-1, 0]) == pytest.approx(180.0, abs=1e-6)
    assert np.degrees(a[-1, 3] - a[-1, 0]) == pytest.approx(-180.0, abs=1e-6)
    animate(s, f, tmp_path / "a.gif", tmp_path / "s.png", every=0.5)
    with Image.open(tmp_path / "a.gif") as im:
        assert im.n_frames == len(f.iloc[::10])
    assert (tmp_path / "s.png").stat().st_size > 10_000


def test_animation_draws_massless_links_and_names_every_body(tmp_path):
    """The massless link of the paper's model is a line from its hinge to its child's hinge;
    the legend names every body."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from validation.reporting.animate import _draw, _limits, poses

    s = System.from_files(PAPER, DATA / "traj-static.toml")
    f = engines.simulate(s, "hmm").iloc[[0, 60]]
    o, a = poses(s, f)
    fig, ax = plt.subplots()
    handles = _draw(ax, s, o[1], a[1], 3.0, 0.0, _limits(s, o, a))
    labels = [h.get_label() for h in handles]
    assert labels == ["base", "deck2", "link3 (massless link)", "deck4", "hinge"]
    link = [ln for ln in ax.lines if ln.get_linewidth() == pytest.approx(3.2)]
    assert len(link) == 1
    xy = link[0].get_xydata()
    assert np.allclose(xy[0], o[1, 2]) and np.allclose(xy[1], o[1, 3])   # hinge 3 → hinge 4
    assert len(ax.patches) == 3                                           # three hulls
    plt.close(fig)


def test_animation_draws_any_tree(tmp_path):
    """A massless hub with several children, a chain of massless links and a massless leaf,
    listed parent-first but not depth-first: every link is drawn from its hinge to each
    child's hinge, the leaf as a marker, and every body is named once in the legend."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from validation.reporting.animate import _draw, _limits, poses

    box = "hull = [[-{w}, 0.0], [{w}, 0.0], [{w}, {h}], [-{w}, {h}]]\nlength = 10.0\n"
    bodies = [("base", None, (0.0, 0.0), 20000.0, box.format(w=2.0, h=1.5)),
              ("hub", "base", (0.0, 1.5), 0.0, ""),
              ("deckA", "hub", (-1.0, 0.2), 800.0, box.format(w=0.8, h=0.2)),
              ("link1", "hub", (1.0, 0.2), 0.0, ""),
              ("leaf", "base", (1.8, 1.5), 0.0, ""),
              ("link2", "link1", (0.3, 0.0), 0.0, ""),
              ("deckB", "link2", (0.3, 0.0), 700.0, box.format(w=0.6, h=0.2))]
    text = ""
    for name, parent, hinge, mass, hull in bodies:
        text += f'[[body]]\nname = "{name}"\nmass = {mass}\ncom = [0.0, 0.1]\n'
        text += f"inertia = {mass / 10}\n" + hull
        if parent:
            text += f'parent = "{parent}"\nhinge = [{hinge[0]}, {hinge[1]}]\n'
        text += "\n"
    (tmp_path / "tree.toml").write_text(text)
    (tmp_path / "s.toml").write_text('name = "s"\nt_end = 1.0\n')
    s = System.from_files(tmp_path / "tree.toml", tmp_path / "s.toml")
    names = [b.name for b in s.model.bodies]
    row = {"t": 0.0, "sway": 0.0, "heave": 0.0, "roll": 0.0, "wind_speed": 0.0}
    row.update({f"q{i + 1}": 10.0 * i for i in range(1, len(names))})
    o, a = poses(s, pd.DataFrame([row]))
    fig, ax = plt.subplots()
    handles = _draw(ax, s, o[0], a[0], 0.0, 0.0, _limits(s, o, a))
    labels = [h.get_label() for h in handles]
    assert sorted(labels[:-1]) == sorted(
        n + (" (massless link)" if n in ("hub", "link1", "leaf", "link2") else "") for n in names)
    idx = {b.name: b.index for b in s.model.bodies}
    segs = [ln.get_xydata() for ln in ax.lines if ln.get_linewidth() == pytest.approx(3.2)]
    want = [("hub", "deckA"), ("hub", "link1"), ("link1", "link2"), ("link2", "deckB")]
    assert len(segs) == len(want)
    for p, c in want:
        assert any(np.allclose(sg[0], o[0, idx[p]]) and np.allclose(sg[1], o[0, idx[c]])
                   for sg in segs), (p, c)
    leaf = [ln for ln in ax.lines if ln.get_marker() == "D"]
    assert len(leaf) == 1 and np.allclose(leaf[0].get_xydata()[0], o[0, idx["leaf"]])
    plt.close(fig)


@pytest.mark.slow
def test_truncation_section_with_drake_native(tmp_path):
    """With drake-native among the engines, compare.py measures the RK4 truncation error of
    hmm at dt and dt/2 against it and the report shows it (numbers equal to the module's)."""
    from validation import compare
    from validation.integration import truncation_error

    scen = DATA / "traj-static.toml"
    out = tmp_path / "o"
    assert compare.main(["--scenario", str(scen), "--engines", "hmm,drake-native", "--no-plots",
                         "--jobs", "1", "--out", str(out)]) == 0
    j = json.loads((out / "agreement.json").read_text())
    tr = j["scenarios"][0]["truncation"]
    assert tr["engine"] == "hmm" and tr["dt"] == 0.005
    ref = pd.read_csv(out / "traj-static" / "drake-native.csv")
    te = truncation_error(System.from_files(PAPER, scen), reference_frame=ref)
    for q, e in te.quantities.items():
        assert tr["quantities"][q]["err"] == pytest.approx(e.err, rel=1e-3)   # CSV: 10 digits
        assert tr["quantities"][q]["err_half"] < tr["quantities"][q]["err"]   # converging
        assert 1e-9 < e.err < 1e-4                        # RK4's error, within its tier
    md = (out / "report.md").read_text()
    assert "RK4 truncation error" in md and "at dt / 2 = 0.0025 s" in md


@pytest.mark.slow
def test_reused_figure_draws_what_a_fresh_one_would(runs):
    """Figures of one layout are drawn on one reused matplotlib figure: after drawing other
    scenarios on it (another engine count, a stop line, a constant wind), it gives exactly the
    pixels of a fresh figure."""
    import io

    from PIL import Image

    from validation.reporting import report

    s = System.from_files(PAPER, DATA / "traj-fluct.toml")
    other = ScenarioRuns("other", s.scenario.duration, spreading=(0.0, 4.0))
    other.frames["hmm"] = engines.simulate(s, "hmm")
    other.status["hmm"] = "ok"
    report._CANVASES.clear()
    fresh = {k: np.asarray(Image.open(io.BytesIO(v["png"])).convert("RGB"))
             for k, v in report.figures(runs[0]).items()}
    report.figures(other)
    report.figures(runs[0])
    report.figures(other)
    again = {k: np.asarray(Image.open(io.BytesIO(v["png"])).convert("RGB"))
             for k, v in report.figures(runs[0]).items()}
    assert set(fresh) == set(again) == {"series", "diff"}
    for k in fresh:
        assert fresh[k].shape == again[k].shape and np.array_equal(fresh[k], again[k]), k


SEVEN = ("hmm", "hmm-reference", "pinocchio", "mujoco", "mujoco-native", "drake", "drake-native")


def _seven(runs, scale=1.0):
    """The scenario of ``runs`` with seven engines' names (copies of hmm, perturbed so that
    every difference curve is drawn), the torques scaled by ``scale`` (long tick labels)."""
    r = runs[0]
    base = r.frames["hmm"]
    out = ScenarioRuns("seven", r.duration, spreading=r.spreading)
    rng = np.random.default_rng(1)
    for k, e in enumerate(SEVEN):
        f = base.copy()
        for q in ("sway", "heave", "roll", "M2", "M3", "M4"):
            f[q] = (f[q] + (k > 0) * 10.0 ** (-15 + k) * np.ptp(f[q])
                    * rng.standard_normal(len(f))) * (scale if q[0] == "M" else 1.0)
        out.frames[e], out.status[e] = f, "ok"
    return out


def test_figures_fit_seven_engines_and_long_tick_labels(runs):
    """Seven engines: every legend entry inside the figure (the legend wraps onto a second
    row), nothing drawn beyond the edges, no unit or tick label in the next panel; also with
    torques of 1e5 kN·m (tick labels of seven characters)."""
    import io

    from PIL import Image

    from validation.reporting import report

    for scale in (1.0, 2e3):
        report._CANVASES.clear()
        made = report.figures(_seven(runs, scale))
        assert set(made) == {"series", "diff"}
        assert len(report._CANVASES) == 2
        for (kind, *_), (fig, _axes) in report._CANVASES.items():
            assert figure_problems(fig) == [], (kind, scale)
            lg = fig.legends[0]
            assert lg._ncols < len(lg.get_texts())            # wrapped onto rows
            with Image.open(io.BytesIO(made[kind]["png"])) as im:
                assert im.size[0] == round(report.FIG_WIDTH * report.DPI)
                assert im.size[0] >= 1.2 * report.DISPLAY_WIDTH


def test_the_figure_check_finds_a_clipped_legend_and_a_collision(runs):
    """figure_problems is not blind: a legend of one row of seven engines (as the figures had
    it) runs off both ends, and a tick label pushed left reaches into the next panel."""
    from validation.reporting import report

    report._CANVASES.clear()
    report.figures(_seven(runs))
    fig, axes = report._CANVASES[("diff", 2, 3)]
    lg = fig.legends[0]
    handles = lg.legend_handles
    lg.remove()
    fig.legend(handles=handles, labels=[t.get_text() for t in lg.get_texts()],
               loc="upper center", ncol=len(handles), fontsize=9)
    assert any("legend entry" in p for p in figure_problems(fig))
    fig, axes = report._CANVASES[("series", 3, 3)]
    assert figure_problems(fig) == []
    axes[0, 1].yaxis.set_tick_params(pad=60)
    assert any("y labels reach" in p for p in figure_problems(fig))


@pytest.mark.slow
def test_figure_formats_svg_and_pdf(runs, tmp_path):
    """--figure-format svg: report.html embeds SVG and figures/ holds *.svg (the Markdown
    links them); pdf: PDFs beside the PNGs that report.html and the Markdown show."""
    write_report(tmp_path / "svg", runs, figure_format="svg")
    html = (tmp_path / "svg" / "report.html").read_text()
    assert html.count("data:image/svg+xml;base64,") == 2 and "data:image/png" not in html
    svgs = sorted(p.name for p in (tmp_path / "svg" / "figures").iterdir())
    assert svgs == ["traj-static-diff.svg", "traj-static-series.svg"]
    for p in (tmp_path / "svg" / "figures").iterdir():
        head = p.read_bytes()[:400]
        assert b"<svg" in head and b'width="684pt"' in head
    assert "(figures/traj-static-series.svg)" in (tmp_path / "svg" / "report.md").read_text()
    assert 'width="1140"' in html
    write_report(tmp_path / "pdf", runs, figure_format="pdf")
    html = (tmp_path / "pdf" / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 2 and "svg+xml" not in html
    files = sorted(p.name for p in (tmp_path / "pdf" / "figures").iterdir())
    assert files == ["traj-static-diff.pdf", "traj-static-diff.png",
                     "traj-static-series.pdf", "traj-static-series.png"]
    for name in files[::2]:
        assert (tmp_path / "pdf" / "figures" / name).read_bytes()[:5] == b"%PDF-"
    assert "(figures/traj-static-series.png)" in (tmp_path / "pdf" / "report.md").read_text()
    # the same figure gives the same bytes (no creation date in the files)
    write_report(tmp_path / "pdf2", runs, figure_format="pdf")
    assert ((tmp_path / "pdf" / "figures" / "traj-static-diff.pdf").read_bytes()
            == (tmp_path / "pdf2" / "figures" / "traj-static-diff.pdf").read_bytes())


@pytest.mark.slow
def test_figure_format_png2x_draws_the_same_figure_at_twice_the_pixels(runs, tmp_path):
    """--figure-format png2x (high-density screens): each PNG has twice the width and height
    of the default one (300 dpi instead of 150), the page shows it at the same 1140 CSS px
    (2.5 image pixels per CSS pixel); the files keep the .png names."""
    from PIL import Image

    write_report(tmp_path / "1x", runs, figure_format="png")
    write_report(tmp_path / "2x", runs, figure_format="png2x")
    for kind in ("series", "diff"):
        with Image.open(tmp_path / "1x" / "figures" / f"traj-static-{kind}.png") as a, \
                Image.open(tmp_path / "2x" / "figures" / f"traj-static-{kind}.png") as b:
            assert abs(b.size[0] - 2 * a.size[0]) <= 1 and abs(b.size[1] - 2 * a.size[1]) <= 1
    html = (tmp_path / "2x" / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 2 and 'width="1140"' in html
    assert sorted(p.name for p in (tmp_path / "2x" / "figures").iterdir()) == [
        "traj-static-diff.png", "traj-static-series.png"]
    assert "300 dpi PNG (2x" in (tmp_path / "2x" / "report.md").read_text()
