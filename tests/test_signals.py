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
    from validation.files import TMP_PATTERN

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
