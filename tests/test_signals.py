"""compare.py under real signals: Ctrl-C (SIGINT to the process group) and SIGTERM.

Each test starts ``python -m validation.compare`` in its own process group,
waits until some runs have finished (their CSVs exist), sends the signal to
the whole group as a terminal or a job controller would, and checks: exit
status 130 within a few seconds, no traceback, every process of the group
gone (the pool workers stopped computing), the finished runs' tables kept and
complete, a report that says it covers what finished, and no temporary file
left anywhere.

The long run is ``hmm-reference`` on an 80 s scenario (tens of seconds), the
short ones finish within a second or two.
"""
import json
import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

from conftest import ROOT

SHORT = "t_end = 0.5\n"
LONG = 't_end = 80.0\n[spreading]\nform = "sequential"\nduration = 60.0\n'


def _start(tmp_path, jobs):
    (tmp_path / "short.toml").write_text(SHORT)
    (tmp_path / "long.toml").write_text(LONG)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen(
        [sys.executable, "-m", "validation.compare", "--scenario", "short.toml",
         "--scenario", "long.toml", "--engines", "hmm,hmm-reference", "--jobs", str(jobs),
         "--out", "out"],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True)


def _wait_for_csvs(proc, out, n, timeout=180.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if proc.poll() is not None:
            pytest.fail(f"compare.py ended early: {proc.communicate()}")
        if len(list(out.rglob("*.csv"))) >= n:
            return
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGKILL)
    pytest.fail(f"fewer than {n} runs finished within {timeout} s")


def _group_gone(pgid, timeout=5.0) -> bool:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)
    return False


@pytest.mark.parametrize("sig,jobs", [
    pytest.param(signal.SIGINT, 2, id="sigint-pool", marks=pytest.mark.slow),
    pytest.param(signal.SIGTERM, 2, id="sigterm-pool", marks=pytest.mark.slow),
    pytest.param(signal.SIGINT, 1, id="sigint-in-process"),     # the quick tier's
])
def test_signal_stops_cleanly_and_keeps_what_finished(tmp_path, sig, jobs):
    out = tmp_path / "out"
    proc = _start(tmp_path, jobs)
    # pool: the long hmm-reference run starts first, the three others finish beside it;
    # in process: scenario order, the long hmm-reference run is the last
    _wait_for_csvs(proc, out, 3)
    time.sleep(0.5)
    t0 = time.monotonic()
    os.killpg(proc.pid, sig)
    try:
        stdout, stderr = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail("compare.py did not stop within 30 s of the signal")
    took = time.monotonic() - t0
    assert proc.returncode == 130, stderr
    assert took < 15.0, took                       # includes writing the report with figures
    assert _group_gone(proc.pid), "a worker process survived the signal"
    assert "Traceback" not in stderr and "Traceback" not in stdout
    assert "interrupted: 3 of 4 runs finished" in stderr
    kept = sorted(p.relative_to(out).as_posix() for p in out.rglob("*.csv"))
    assert kept == ["long/hmm.csv", "short/hmm-reference.csv", "short/hmm.csv"]
    assert len(pd.read_csv(out / "long" / "hmm.csv")) == 1601
    assert len(pd.read_csv(out / "short" / "hmm-reference.csv")) == 11
    assert not list(tmp_path.rglob("*.tmp"))
    data = json.loads((out / "agreement.json").read_text())
    assert data["verdict"].startswith("INTERRUPTED")
    long = next(s for s in data["scenarios"] if s["name"] == "long")
    assert long["status"] == {"hmm": "ok", "hmm-reference": "interrupted"}
    assert "INTERRUPTED" in (out / "report.md").read_text()


@pytest.mark.slow
def test_next_run_removes_leftovers_of_a_killed_run(tmp_path):
    """A SIGKILL leaves no chance to clean up: the next run removes the temporary files of
    atomic writes it finds in the output folder (and only those)."""
    out = tmp_path / "out"
    proc = _start(tmp_path, 2)
    _wait_for_csvs(proc, out, 1)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=30)
    assert _group_gone(proc.pid)
    from validation.output.files import TMP_PATTERN

    killed = [p for p in out.rglob("*.tmp") if TMP_PATTERN.match(p.name)]
    (out / "long").mkdir(exist_ok=True)
    left = [out / "report.html.k3j_9xq0.tmp", out / "long" / "hmm.csv.a1b2c3d4.tmp"]
    for p in left:
        p.write_bytes(b"\0" * 100_000)
    mine = out / "my-notes.tmp"
    mine.write_text("not a leftover of compare.py")
    r = subprocess.run([sys.executable, "-m", "validation.compare", "--scenario", "short.toml",
                        "--engines", "hmm", "--no-plots", "--out", "out"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=120,
                       env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert r.returncode == 0, r.stderr
    n = len(left) + len(killed)        # the kill itself may have left one (a write under way)
    assert f"removed {n} temporary file(s)" in r.stderr
    assert not any(p.exists() for p in left + killed) and mine.exists()
    assert [p.name for p in out.rglob("*.tmp")] == ["my-notes.tmp"]


# --------------------------------------------------------------------------- start-up

#: a sitecustomize that makes one import of the package's start-up slow (a slow disk, a loaded
#: machine): it says so on stderr and sleeps, so that a signal arrives inside the import
SLOW_IMPORT = """
import importlib.abc, sys, time
class _Slow(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name == "hmm_core.problem.shipped":
            sys.stderr.write("SLOW-IMPORT\\n"); sys.stderr.flush(); time.sleep(30)
        return None
sys.meta_path.insert(0, _Slow())
"""


def _start_and_signal_while_importing(argv, cwd, sig):
    """Start ``python ARGV`` with an import of the package's start-up made slow (imported by
    ``validation/__init__.py`` after its start-up handling is installed, long before main()
    runs), and send ``sig`` to its group while the process is inside that import."""
    hook = cwd / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(SLOW_IMPORT)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(hook), str(ROOT)]))
    proc = subprocess.Popen([sys.executable, *argv], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    first = proc.stderr.readline()
    if first.strip() != "SLOW-IMPORT":
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail(f"the slow import was never reached: {first!r}")
    t0 = time.monotonic()
    os.killpg(proc.pid, sig)
    try:
        stdout, rest = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail(f"{argv} did not stop within 30 s of the signal")
    return proc.returncode, time.monotonic() - t0, stdout, rest


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["sigint", "sigterm"])
@pytest.mark.parametrize("form", ["module", "script", "sweep"])
def test_signal_while_starting_exits_130_quietly(tmp_path, sig, form):
    """Ctrl-C or SIGTERM while the CLI is still importing: exit status 130 within seconds, no
    traceback (a SIGINT would otherwise raise KeyboardInterrupt inside an import), no output
    folder, and the line that says so."""
    argv = {"module": ["-m", "validation.compare", "--out", "out"],
            "script": [str(ROOT / "validation" / "compare.py"), "--out", "out"],
            "sweep": ["-m", "validation.sweep", "missing.toml", "--out", "out"]}[form]
    rc, took, stdout, stderr = _start_and_signal_while_importing(argv, tmp_path, sig)
    assert rc == 130, stderr[-2000:]
    assert took < 5.0
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr
    assert "interrupted" in stderr.splitlines()[-1]
    assert not (tmp_path / "out").exists()
    assert not list(tmp_path.rglob("*.tmp"))


@pytest.mark.parametrize("argv,cli", [
    (["python", "-m", "validation.compare", "--out", "x"], True),
    (["python", "-X", "importtime", "-m", "validation.sweep", "s.toml"], True),
    (["python", "-mvalidation.compare"], True),
    (["/venv/bin/python", "/venv/bin/fmb-compare", "--suite", "paper"], True),
    (["python", "-u", "/repo/validation/compare.py"], True),
    (["python", "/repo/validation/sweep.py", "s.toml"], True),
    (["python", "-m", "validation.bench"], False),          # no signal handling of its own
    (["python", "-m", "pytest", "-q"], False),
    (["python", "-c", "import validation"], False),
    (["python", "my_study.py"], False),                     # a user's program importing it
    (["python", "/home/u/validation/other.py"], False),
    (["python"], False),
])
def test_startup_handler_only_in_the_clis(argv, cli):
    """The start-up handler is installed only when the process is one of the CLIs that handle
    signals themselves; a program that imports the package keeps its own signal handling."""
    from validation._startup import launched_as_cli

    assert launched_as_cli(argv) is cli


def test_importing_the_package_leaves_signal_handling_alone():
    """In this (pytest) process the package is imported as a library: SIGINT keeps Python's
    handler (KeyboardInterrupt)."""
    import validation  # noqa: F401
    from validation._startup import is_installed

    assert not is_installed(signal.SIGINT) and not is_installed(signal.SIGTERM)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


@pytest.mark.slow
def test_interrupted_suite_marks_its_table(tmp_path):
    """``--suite paper`` interrupted after a few runs: the reproduction table lists every item
    of the complete table, the ones whose scenarios did not finish as "not run (interrupted)"
    (none of them "held"), and says INTERRUPTED in its count; the report says so too."""
    from validation.paper import reproduction as paper

    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "validation.compare", "--suite", "paper", "--engines", "hmm",
         "--jobs", "1", "--no-plots", "--out", "out"], cwd=tmp_path, env=env,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    _wait_for_csvs(proc, out, 3)
    os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    table = pd.read_csv(out / "paper_reproduction.csv")
    full = paper.full_item_list()
    assert len(full) == 74
    assert list(table["item"]) == [r["item"] for r in full]
    finished = {p.parent.name for p in out.glob("*/hmm.csv")}
    not_run = table[table["held"] == paper.NOT_RUN]
    assert 0 < len(not_run) < len(table)
    # an item not run is one whose scenarios did not all finish: the static items of the
    # finished scenarios are evaluated, the wave, wind and pulse items are not
    assert not any(t.startswith("static sequential T=15s") for t in not_run["item"]) \
        or "static-seq-15" not in finished
    assert all(table.loc[table["item"].str.startswith("Table 3"), "held"] == paper.NOT_RUN)
    md = (out / "paper_reproduction.md").read_text()
    assert md.splitlines()[2].startswith("**INTERRUPTED:")
    assert f"{len(not_run)} of 74 items not run" in md
    assert "INTERRUPTED" in (out / "report.md").read_text()
    assert "INTERRUPTED" in stdout and "Traceback" not in stderr


def test_sweep_holds_signals_back_while_its_cluster_starts():
    """sweep.py's local Dask cluster start cannot be interrupted half-way (nannies that never
    started, tracebacks at exit): inside ``_Deferred`` a Ctrl-C and a SIGTERM are recorded,
    not raised; a process started meanwhile (a worker) inherits SIGINT blocked; afterwards the
    handlers and the signal mask are as before and the recorded signals are reported."""
    from validation.sweep import _Deferred

    before = signal.getsignal(signal.SIGTERM), signal.pthread_sigmask(signal.SIG_BLOCK, set())
    with _Deferred() as d:
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGTERM)
        child = subprocess.run(["grep", "SigBlk", "/proc/self/status"], capture_output=True,
                               text=True, check=True).stdout
        time.sleep(0.05)                     # a handler would have run by now
    assert sorted(d.got) == sorted([signal.SIGINT, signal.SIGTERM])
    blocked = int(child.split()[1], 16)
    assert blocked & (1 << (signal.SIGINT - 1)), child
    assert (signal.getsignal(signal.SIGTERM), signal.pthread_sigmask(signal.SIG_BLOCK, set())) \
        == before
    assert signal.SIGINT not in signal.sigpending()
