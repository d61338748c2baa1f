"""validation/compare.py: files, columns, atomic writes, stopping on runaway."""
import inspect
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import engines
from hmm_core import System
from hmm_core.problem.errors import SimulationError
from validation import compare

from conftest import DATA, PAPER

COLUMNS = ["t", "sway", "heave", "roll", "M2", "M3", "M4", "q2", "q3", "q4", "wind_speed"]


def test_compare_writes_section8_table(tmp_path, capsys):
    rc = compare.main(["--scenario", str(DATA / "short-seq.toml"), "--engines", "hmm",
                       "--out", str(tmp_path)])
    assert rc == 0
    f = pd.read_csv(tmp_path / "short-seq" / "hmm.csv")
    assert list(f.columns) == COLUMNS
    assert len(f) == 121 and f["t"].iloc[-1] == pytest.approx(6.0, abs=1e-12)
    assert np.allclose(np.diff(f["t"]), 0.05, atol=1e-9)
    assert f[["sway", "heave", "roll"]].iloc[0].abs().max() == 0.0
    # prescribed angles reach the spread state (degrees)
    assert f[["q2", "q3", "q4"]].iloc[-1].tolist() == pytest.approx([180.0, -90.0, -90.0], abs=1e-9)
    out = capsys.readouterr().out
    assert "short-seq" in out and "sway" in out and "M3" in out
    assert not list(tmp_path.rglob("*.tmp"))


def test_figure_format_svg_from_the_command_line(tmp_path):
    """--figure-format svg: figures/ holds SVGs and report.html embeds them."""
    rc = compare.main(["--scenario", str(DATA / "short-seq.toml"), "--engines", "hmm",
                       "--out", str(tmp_path), "--figure-format", "svg", "--jobs", "1"])
    assert rc == 0
    assert sorted(p.name for p in (tmp_path / "figures").iterdir()) == ["short-seq-series.svg"]
    html = (tmp_path / "report.html").read_text()
    assert html.count("data:image/svg+xml;base64,") == 1 and "data:image/png" not in html


def test_result_table_units(tmp_path):
    s = System.from_files(PAPER, DATA / "short-seq.toml")
    res = engines.run(s, "hmm")
    f = res.to_frame()
    i = 60
    assert f["roll"].iloc[i] == pytest.approx(np.degrees(res.base[i][2] - res.base[0][2]), rel=1e-12)
    assert f["M3"].iloc[i] == pytest.approx(res.torques[i][1] / 1000.0, rel=1e-12)
    assert f["sway"].iloc[i] == pytest.approx(res.base_com[i][0] - res.base_com[0][0], rel=1e-12)
    assert f["wind_speed"].iloc[i] == pytest.approx(s.loads.wind_speed(f["t"].iloc[i]), rel=1e-12)


def test_runaway_stops_with_clear_error_and_keeps_rows(tmp_path, capsys):
    s = System.from_files(PAPER, DATA / "capsize.toml")
    with pytest.raises(SimulationError) as ei:
        engines.run(s, "hmm")
    err = ei.value
    assert err.quantity == "roll" and 0.0 < err.time < 10.0
    assert len(err.partial) > 5 and err.partial.t[-1] <= err.time
    rc = compare.main(["--scenario", str(DATA / "capsize.toml"), "--engines", "hmm",
                       "--out", str(tmp_path)])
    assert rc == 1
    out = capsys.readouterr().out
    assert "STOPPED" in out and "roll" in out and "t = " in out
    f = pd.read_csv(tmp_path / "capsize" / "hmm.csv")
    assert len(f) == len(err.partial) and list(f.columns) == COLUMNS
    assert f["roll"].abs().max() <= 90.0


def test_atomic_write_leaves_old_file_on_failure(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text("old\n")

    class Boom:
        def to_csv(self, fh, **kw):
            fh.write("half a line")
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        compare.write_csv_atomic(Boom(), path)
    assert path.read_text() == "old\n"
    assert list(tmp_path.iterdir()) == [path]


def test_unknown_engine_and_scenario_are_one_line_errors(capsys):
    assert compare.main(["--engines", "hmm,warp"]) == 2
    assert compare.main(["--scenario", "no-such-case"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "warp" in err[0] and "no-such-case" in err[1]


def test_compare_frames_measures_known_difference():
    from validation.reporting.agreement import compare_frames, tier
    t = np.linspace(0, 1, 11)
    a = pd.DataFrame({"t": t, "sway": t * 2.0, "heave": np.zeros(11), "roll": np.sin(t), "M2": t})
    b = a.copy()
    b.loc[5, "sway"] += 1e-3
    r = compare_frames(a, b)
    assert r["sway"]["max_abs"] == pytest.approx(1e-3, rel=1e-9)
    assert r["sway"]["rel_range"] == pytest.approx(1e-3 / 2.0, rel=1e-9)
    assert r["sway"]["rms"] == pytest.approx(1e-3 / np.sqrt(11), rel=1e-9)
    assert r["heave"]["rel_range"] == 0.0 and r["M2"]["max_abs"] == 0.0
    assert tier("hmm", "mujoco-native") == "native" and tier("hmm", "pinocchio") == "exact"


@pytest.mark.slow
def test_compare_prints_agreement_between_engines(tmp_path, capsys):
    rc = compare.main(["--scenario", str(DATA / "traj-static.toml"), "--engines", "hmm,pinocchio",
                       "--out", str(tmp_path)])
    assert rc == 0
    out = capsys.readouterr().out
    assert "pinocchio vs hmm" in out and "pass" in out
    assert (tmp_path / "traj-static" / "pinocchio.csv").is_file()


def test_atomic_writes_get_ordinary_permissions(tmp_path):
    """Result files are readable by others as open() would make them (not mkstemp's 0600)."""
    import os

    from validation.output.files import write_text_atomic

    mask = os.umask(0o022)
    os.umask(mask)
    p = tmp_path / "x.md"
    write_text_atomic(p, "hello")
    assert p.read_text() == "hello"
    assert (p.stat().st_mode & 0o777) == (0o666 & ~mask)


# --------------------------------------------------------------------------- the command line

import errno  # noqa: E402
import os  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402

from hmm_core.problem.errors import InputError  # noqa: E402
from hmm_core.problem import shipped  # noqa: E402
from validation import DEFAULT_ENGINES, DEFAULT_SET  # noqa: E402
from validation.output import files  # noqa: E402

from conftest import ROOT, SCEN  # noqa: E402


def scenario_file(folder, stem, name=None, body="t_end = 0.2\n"):
    """A short still-water scenario file (t_end 0.2 s: 5 rows) with the given ``name``."""
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / f"{stem}.toml"
    text = body if name is None else f"name = {name}\n" + body
    p.write_text(text, encoding="utf-8")
    return p


def test_help_shows_examples_the_default_set_and_the_exit_codes(capsys):
    assert compare.main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "examples:" in out and "--suite paper" in out and "--list-scenarios" in out
    assert ", ".join(DEFAULT_SET) in out and ",".join(DEFAULT_ENGINES) in out
    codes = {ln.split()[0] for ln in out.split("exit status:")[1].splitlines() if ln.strip()}
    assert codes == {"0", "1", "2", "3", "130"}


def test_list_scenarios_engines_and_models(capsys):
    assert compare.main(["--list-scenarios"]) == 0
    out = capsys.readouterr().out.splitlines()
    rows = {ln.split()[0]: ln for ln in out[1:] if ln and not ln.startswith(" ")
            and ln.split()[0] in shipped.scenario_names()}
    assert set(rows) == set(shipped.scenario_names()) and len(rows) >= 53
    c_def, c_desc = out[0].index("default"), out[0].index("description")
    for name, ln in rows.items():
        assert len(ln[c_desc:].strip()) > 20, ln      # a one-line description from the file
        assert ln[c_def:c_desc].strip() == ("yes" if name in DEFAULT_SET else ""), ln
    assert "Still water, sequential spreading in T = 15 s" in rows["static-seq-15"]
    assert compare.main(["--list-engines"]) == 0
    out = capsys.readouterr().out
    for name in engines.ENGINES:
        ln = next(ln for ln in out.splitlines() if ln.split()[:1] == [name])
        assert ln.split()[1] == "yes", ln           # every backend is a dependency: found here
    backends = {ln.split()[0]: ln for ln in out.splitlines() if ln.split()[:1] in
                [[n] for n in engines.ENGINES]}
    for name, pkg in (("pinocchio", "pinocchio"), ("mujoco", "mujoco"),
                      ("mujoco-native", "mujoco"), ("drake", "pydrake"),
                      ("drake-native", "pydrake")):
        assert pkg in backends[name], backends[name]
    assert compare.main(["--list-models"]) == 0
    out = capsys.readouterr().out
    models = {ln.split()[0] for ln in out.splitlines()[1:] if ln.strip()}
    assert set(shipped.model_names()) <= models and "paper_4body" in models


def test_list_engines_reads_the_sources_as_the_imported_classes_say():
    """--list-engines reads each engine's module without importing it: the description is
    the one of the imported class, and every package it lists is one that importing the
    engine really loads (and the backends' own packages are among them)."""
    import sys as _sys

    for name in engines.ENGINES:
        doc, packages = compare.engine_source(name)
        cls = engines.engine_class(name)
        assert doc == inspect.cleandoc(cls.__doc__), name
        assert compare._engine_doc(doc, name) and "``" not in compare._engine_doc(doc, name)
        loaded = {m.split(".")[0] for m in _sys.modules}
        assert packages and set(packages) <= loaded, (name, set(packages) - loaded)
    assert compare.engine_source("pinocchio")[1].count("pinocchio") == 1
    assert "pydrake" in compare.engine_source("drake-native")[1]


def test_list_engines_says_which_backend_is_missing(monkeypatch, capsys):
    """A backend package that is not installed: its engines say NO and name the package, the
    others stay yes."""
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda n, *a: None if n == "pydrake" else real(n, *a))
    assert compare.main(["--list-engines"]) == 0
    rows = {ln.split()[0]: ln for ln in capsys.readouterr().out.splitlines() if ln.strip()}
    for name in engines.ENGINES:
        drake = name.startswith("drake")
        assert rows[name].split()[1] == ("NO" if drake else "yes"), rows[name]
        assert ("not installed: pydrake" in rows[name]) == drake, rows[name]


def test_default_engines_and_all():
    plan = compare.make_plan(compare.parse_args([]))
    assert plan.names == DEFAULT_ENGINES == ["hmm", "pinocchio", "mujoco", "mujoco-native"]
    assert [sc.name for sc in plan.scenarios] == DEFAULT_SET
    assert len(plan.tasks) == len(DEFAULT_SET) * len(DEFAULT_ENGINES)
    plan = compare.make_plan(compare.parse_args(["--engines", "all", "--scenario",
                                                 str(DATA / "still.toml")]))
    assert plan.names == list(engines.ENGINES) and "hmm-reference" in plan.names


def test_shipped_files_resolve_by_name_from_python():
    a = System.from_files("paper_4body", "static-seq-15")
    b = System.from_files(PAPER, SCEN / "static-seq-15.toml")
    assert Path(a.model.source).samefile(PAPER)
    assert a.scenario.name == b.scenario.name == "static-seq-15"
    assert np.array_equal(a.initial_base_state, b.initial_base_state)
    with pytest.raises(InputError) as ei:
        System.from_files("paper_4bdy", "static-seq-15")
    assert "did you mean 'paper_4body'" in str(ei.value)
    with pytest.raises(InputError) as ei:
        System.from_files("paper_4body", "static-seq-16")
    assert "'static-seq-15'" in str(ei.value)


def _one_error_line(capsys) -> str:
    cap = capsys.readouterr()
    lines = [ln for ln in cap.err.strip().splitlines() if ln.startswith("error")]
    assert len(lines) == 1, cap.err                  # (besides progress lines and notes)
    assert "Traceback" not in cap.err and "<file>" not in cap.err
    assert lines[0].startswith("error: ")
    return lines[0]


@pytest.mark.parametrize("argv,words", [
    (["--jobs", "x"], "argument --jobs: invalid int value: 'x'"),
    (["--jobs", "0"], "--jobs: expected an integer >= 1, got 0"),
    (["--suite", "papr"], "argument --suite: invalid choice: 'papr'"),
    (["--figure-format", "jpg"], "argument --figure-format: invalid choice: 'jpg'"),
    (["--update-reference"], "--update-reference: expected --suite paper with it"),
    (["--engines", "pinochio"], "did you mean 'pinocchio'?"),
    (["--engines", ","], "--engines: expected at least one engine name"),
    (["--scenario", "static-seq-16"], "'static-seq-15'"),
    (["--model", "paper-4body"], "did you mean 'paper_4body'"),
    (["--model", "/dev/null"], "/dev/null: is a character device, not a regular file (expected a model file)"),
    (["--nope"], "unrecognized arguments: --nope"),
])
def test_bad_options_are_one_line_without_repeated_prefixes(argv, words, capsys):
    assert compare.main(argv) == 2
    line = _one_error_line(capsys)
    assert words in line, line
    opt = next((a for a in argv if a.startswith("--")), None)
    assert line.count(opt) <= 1 + (opt in words and words.count(opt) > 1), line


def test_folder_given_as_a_file_says_what_it_is(tmp_path, capsys):
    assert compare.main(["--scenario", str(tmp_path)]) == 2
    assert f"{tmp_path}: is a directory (expected a scenario file)" in _one_error_line(capsys)
    assert compare.main(["--model", str(tmp_path)]) == 2
    assert f"{tmp_path}: is a directory (expected a model file)" in _one_error_line(capsys)


def test_spreading_shorter_than_one_step_is_refused(tmp_path, capsys):
    p = scenario_file(tmp_path, "tiny", body='[spreading]\nform = "sequential"\n'
                                            'duration = 1e-9\n')
    assert compare.main(["--scenario", str(p), "--engines", "hmm",
                         "--out", str(tmp_path / "out")]) == 2
    line = _one_error_line(capsys)
    assert f"{p}: spreading.duration: " in line and "at least one time step" in line
    assert not (tmp_path / "out").exists()


def test_out_that_is_a_file_read_only_or_full_is_one_line(tmp_path, monkeypatch, capsys):
    sc = scenario_file(tmp_path, "a")
    f = tmp_path / "a-file"
    f.write_text("x")
    assert compare.main(["--scenario", str(sc), "--engines", "hmm", "--out", str(f)]) == 2
    assert f"cannot use {f}: it is a file, not a folder" in _one_error_line(capsys)
    ro = tmp_path / "ro"
    ro.mkdir()
    real_mkstemp = files.tempfile.mkstemp

    def denied(*a, dir=None, **k):
        if dir is not None and Path(dir).resolve().is_relative_to(ro.resolve()):
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES))
        return real_mkstemp(*a, dir=dir, **k)

    monkeypatch.setattr(files.tempfile, "mkstemp", denied)
    assert compare.main(["--scenario", str(sc), "--engines", "hmm", "--out", str(ro)]) == 2
    assert f"cannot write into {ro}: Permission denied" in _one_error_line(capsys)
    monkeypatch.undo()
    full = tmp_path / "full"
    real_replace = os.replace

    def no_space(src, dst, *a, **k):
        if str(dst).startswith(str(full)):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_replace(src, dst, *a, **k)

    monkeypatch.setattr(files.os, "replace", no_space)
    assert compare.main(["--scenario", str(sc), "--engines", "hmm", "--out", str(full)]) == 2
    line = _one_error_line(capsys)
    assert f"cannot write {full / 'a' / 'hmm.csv'}: No space left on device" in line
    assert not list(full.rglob("*.tmp"))


def test_scenario_names_never_leave_the_output_folder(tmp_path, capsys):
    names = ['"../escape"', '".."', '"/abs/x"', '"report.md"', '"a\\u0000b"', '"' + "x" * 300 + '"',
             '"figures"', '"Same"', '"same"']
    scen = [scenario_file(tmp_path / "in", f"s{i}", n) for i, n in enumerate(names)]
    out = tmp_path / "deep" / "out"
    argv = [a for p in scen for a in ("--scenario", str(p))]
    assert compare.main(argv + ["--engines", "hmm", "--no-plots", "--out", str(out),
                                "--jobs", "1"]) == 0
    written = [p for p in tmp_path.rglob("*") if p.is_file() and "in" not in p.parts]
    assert written and all(p.resolve().is_relative_to(out.resolve()) for p in written)
    folders = sorted(d.name for d in out.iterdir() if d.is_dir())
    assert sorted(folders) == sorted(["_escape", "scenario", "_abs_x", "report.md-scenario",
                                      "a_b", "figures-scenario", "Same", "same-2",
                                      next(d for d in folders if d.startswith("xxx"))])
    assert max(len(d) for d in folders) <= files.MAX_NAME
    assert (out / "report.md").is_file() and (out / "report.md-scenario" / "hmm.csv").is_file()
    err = capsys.readouterr().err
    assert "'../escape' is written to the folder '_escape'" in err
    # a second, different scenario of the same name is refused, naming both files
    dup = scenario_file(tmp_path / "in", "dup", '"../escape"')
    assert compare.main(["--scenario", str(scen[0]), "--scenario", str(dup), "--engines", "hmm",
                         "--out", str(out)]) == 2
    line = _one_error_line(capsys)
    assert f"{dup}: name: " in line and str(scen[0]) in line


def test_safe_names():
    assert files.safe_name("static-seq-15") == "static-seq-15"
    assert files.safe_name("waves-T15-tau4-H0.6") == "waves-T15-tau4-H0.6"
    for bad in ["..", ".", "../x", "/", "a/../../b", "\0", "-rf", ".hidden", "C:\\x", "a\nb"]:
        s = files.safe_name(bad)
        assert s and "/" not in s and "\\" not in s and "\0" not in s and "\n" not in s
        assert not s.startswith((".", "-")) and s not in (".", "..")
    assert files.unique_names(["a/b", "a_b", "A_B"]) == ["a_b", "a_b-2", "A_B-3"]
    long = files.safe_name("y" * 1000)
    assert len(long) == files.MAX_NAME and long != files.safe_name("y" * 999)


def test_internal_error_exits_3_with_the_traceback_in_a_log(tmp_path, monkeypatch, capsys):
    real = engines.run

    def buggy(system, name, **kw):
        if system.scenario.t_end > 0.1:           # the real runs, not the one-step warm-up
            raise ZeroDivisionError("float division by zero")
        return real(system, name, **kw)

    monkeypatch.setattr(compare.engines, "run", buggy)
    a = scenario_file(tmp_path, "a")
    out = tmp_path / "out"
    assert compare.main(["--scenario", str(a), "--engines", "hmm", "--no-plots",
                         "--out", str(out)]) == 3
    line = _one_error_line(capsys)
    assert "internal error" in line and str(out / "error.log") in line
    assert "a/hmm: internal error: ZeroDivisionError: float division by zero" in line
    log = (out / "error.log").read_text()
    assert "Traceback" in log and "ZeroDivisionError: float division by zero" in log
    assert "ERROR" in (out / "report.md").read_text()
    # a later good run removes the old log
    monkeypatch.undo()
    assert compare.main(["--scenario", str(a), "--engines", "hmm", "--no-plots",
                         "--out", str(out)]) == 0
    assert not (out / "error.log").exists()


@pytest.mark.slow
def test_engine_that_refuses_the_model_is_an_input_error(tmp_path, monkeypatch, capsys):
    """An error while an engine is built (here MuJoCo's MJCF generator refusing a model) is one
    line and exit 2: in this process before anything runs, or in a worker for one scenario."""
    from engines.mujoco import MuJoCoEngine, MJCFError

    real_init = MuJoCoEngine.__init__

    def refuse_all(self, system):
        raise MJCFError("body 'deck2': mass 0 with inertia 9180 kg m^2 cannot be represented")

    monkeypatch.setattr(MuJoCoEngine, "__init__", refuse_all)
    a = scenario_file(tmp_path, "a")
    assert compare.main(["--scenario", str(a), "--engines", "hmm,mujoco",
                         "--out", str(tmp_path / "o1")]) == 2
    line = _one_error_line(capsys)
    assert f"{PAPER}: the mujoco engine cannot build this model: body 'deck2'" in line

    # in a worker: a fresh process whose MuJoCo engine refuses scenario b only (the main
    # process builds the engines on the first scenario; forked workers inherit the patch)
    monkeypatch.setattr(MuJoCoEngine, "__init__", real_init)
    b = scenario_file(tmp_path, "b")
    out = tmp_path / "o2"
    code = ("import sys\n"
            "from engines.mujoco import MuJoCoEngine\n"
            "from hmm_core.problem.errors import InputError\n"
            "real = MuJoCoEngine.__init__\n"
            "def refuse_b(self, system):\n"
            "    if system.scenario.name == 'b':\n"
            "        raise InputError(system.scenario.source, 'name', 'a scenario mujoco accepts',"
            " 'b')\n"
            "    real(self, system)\n"
            "MuJoCoEngine.__init__ = refuse_b\n"
            "from validation import compare\n"
            f"sys.exit(compare.main(['--scenario', {str(a)!r}, '--scenario', {str(b)!r}, "
            f"'--engines', 'hmm,mujoco', '--no-plots', '--jobs', '2', '--out', {str(out)!r}]))\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 2, r.stderr
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("error:")]
    assert errors == [f"error: {b}: name: expected a scenario mujoco accepts, got 'b'"], r.stderr
    assert "Traceback" not in r.stderr
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*.csv")) == \
        ["a/hmm.csv", "a/mujoco.csv", "b/hmm.csv"]


@pytest.mark.slow
def test_progress_without_a_terminal_and_results_in_scenario_order(tmp_path):
    """stderr not a terminal: one line per finished run with its time, no bar redraws; the
    result lines on stdout come in scenario order whatever order the pool finishes them in."""
    scen = [scenario_file(tmp_path, s, body=f"t_end = {t}\n") for s, t in
            (("c", 2.0), ("a", 0.2), ("b", 1.0))]
    argv = [a for p in scen for a in ("--scenario", str(p))]
    r = subprocess.run([sys.executable, "-m", "validation.compare", *argv, "--engines",
                        "hmm,pinocchio", "--jobs", "2", "--no-plots", "--out", "out"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "\r" not in r.stderr and "Traceback" not in r.stderr
    prog = [ln for ln in r.stderr.splitlines() if ln.startswith("[")]
    assert len(prog) == 6 and all(ln.endswith(" s") and ": ok in " in ln for ln in prog)
    assert sorted(ln.split("] ")[1].split(":")[0] for ln in prog) == sorted(
        f"{s} {e}" for s in "cab" for e in ("hmm", "pinocchio"))
    rows = [ln.split()[:2] for ln in r.stdout.splitlines() if " m  heave " in ln]
    assert rows == [[s, e] for s in "cab" for e in ("hmm", "pinocchio")]
    assert "6 runs (3 scenarios x 2 engines) on 2 worker processes" in r.stderr
