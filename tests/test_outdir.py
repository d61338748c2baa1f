"""One run owns its output folder (validation/output/files.py, OutputFolder).

* a lock while a run runs: a second run into the same folder is refused (one line naming the
  folder and the running process, exit 2); a lock left by a SIGKILLed run does not block;
* a manifest of what the run wrote (``manifest.json``: relative paths, sizes, SHA-256);
* what an earlier run of the same tool wrote and this one did not is removed, when its content
  is still what the manifest says; a user's own files, files edited since, and files no
  manifest lists are kept (and the result-like ones listed);
* a damaged or foreign manifest is ignored with a note, and nothing outside the folder is ever
  touched.

The runs are tiny (``t_end = 0.5``: 11 rows) on engine ``hmm`` (and ``mujoco``,
``pinocchio`` where two engines' files are needed), without figures unless a test needs them.
"""
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from validation import compare, sweep
from validation.output import files
from validation.output.files import LOCK_NAME, MANIFEST_NAME, OutputFolder, write_text_atomic

from conftest import ROOT

TINY = "t_end = 0.5\n"


@pytest.fixture
def tiny(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    return p


def run(out, scenario, engines, *extra):
    return compare.main(["--scenario", str(scenario), "--engines", engines, "--jobs", "1",
                         "--no-plots", "--out", str(out), *extra])


def manifest(out) -> dict:
    return json.loads((out / MANIFEST_NAME).read_text())


def listed(out) -> set[str]:
    return {e["path"] for e in manifest(out)["files"]}


def csvs(out) -> set[str]:
    return {p.relative_to(out).as_posix() for p in out.rglob("*.csv")}


def reported_csvs(out) -> set[str]:
    """The result tables agreement.json reports (scenario folder / engine)."""
    data = json.loads((out / "agreement.json").read_text())
    return {f"{s['name']}/{e}.csv" for s in data["scenarios"] for e in s["status"]}


def sha(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _start(tmp_path, scenario, engines, out="out"):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen(
        [sys.executable, "-m", "validation.compare", "--scenario", str(scenario), "--engines",
         engines, "--jobs", "1", "--out", out], cwd=tmp_path, env=env,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def _wait_for_lock(proc, out, timeout=120.0) -> dict:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if proc.poll() is not None:
            pytest.fail(f"compare.py ended before taking the lock: {proc.communicate()}")
        try:
            info = json.loads((out / LOCK_NAME).read_text())
            if info.get("pid") == proc.pid:
                return info
        except (OSError, ValueError):
            pass
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    pytest.fail("compare.py did not take the lock")


# --------------------------------------------------------------------------- the lock

def test_second_run_into_a_running_folder_is_refused(tmp_path, tiny, capsys):
    """(a) Run A holds the folder (stopped with SIGSTOP so that it cannot finish meanwhile);
    run B into it is refused with one line naming the folder and A's pid, exit 2, touching
    nothing; A then finishes with a complete report and manifest."""
    out = tmp_path / "out"
    a = _start(tmp_path, tiny, "hmm")
    try:
        _wait_for_lock(a, out)
        os.kill(a.pid, signal.SIGSTOP)
        before = {p: p.stat().st_mtime_ns for p in out.rglob("*")}
        assert run(out, tiny, "hmm,mujoco") == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1, err
        assert err[0].startswith(f"error: cannot use {out}: another run is writing into it "
                                 f"(pid {a.pid}")
        assert "--engines hmm --jobs 1 --out out" in err[0]          # A's command
        assert {p: p.stat().st_mtime_ns for p in out.rglob("*")} == before
    finally:
        os.kill(a.pid, signal.SIGCONT)
    stdout, stderr = a.communicate(timeout=120)
    assert a.returncode == 0, stderr
    assert reported_csvs(out) == csvs(out) == {"tiny/hmm.csv"}
    got = listed(out)
    assert {"tiny/hmm.csv", "report.md", "report.html", "agreement.json"} <= got
    assert any(p.startswith("figures/") for p in got)
    assert manifest(out)["status"] == "complete"
    assert not (out / LOCK_NAME).exists()                # released and removed at the end
    assert "INTERRUPTED" not in (out / "report.md").read_text()


@pytest.mark.slow
def test_lock_of_a_killed_run_does_not_block(tmp_path, tiny, capsys):
    """(f) A run killed with SIGKILL leaves its lock file; the next run goes ahead."""
    out = tmp_path / "out"
    a = _start(tmp_path, tiny, "hmm,mujoco")
    _wait_for_lock(a, out)
    os.killpg(a.pid, signal.SIGKILL)
    a.communicate(timeout=30)
    assert json.loads((out / LOCK_NAME).read_text())["pid"] == a.pid       # left behind
    assert run(out, tiny, "hmm") == 0
    assert "another run" not in capsys.readouterr().err
    assert manifest(out)["status"] == "complete" and "tiny/hmm.csv" in listed(out)
    assert not (out / LOCK_NAME).exists()


def test_lock_refuses_in_process_too_and_sweep_and_bench_honour_it(tmp_path, capsys):
    """flock is per open file: a folder held by an OutputFolder refuses another one (also in
    the same process), and sweep.py, bench.py and hydro_timedomain.py (--report) take the same
    lock (exit 2, one line), before any computation."""
    out = tmp_path / "held"
    holder = OutputFolder(out, "test", ["holder", "--out", str(out)]).open()
    try:
        with pytest.raises(files.FolderBusy) as ei:
            OutputFolder(out, "test").open()
        assert str(ei.value).startswith(f"cannot use {out}: another run is writing into it "
                                        f"(pid {os.getpid()}")
        assert sweep.main(["example", "--serial", "--no-plots", "--out", str(out)]) == 2
        from validation import bench

        assert bench.main(["--quick", "--sections", "engines", "--engines", "hmm",
                           "--out", str(out)]) == 2
        from validation import hydro_timedomain

        assert hydro_timedomain.main([str(ROOT / "models" / "paper_4body_bem.toml"),
                                      "--report", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 3 and all(f"cannot use {out}: another run" in ln for ln in err), err
        assert err[2].endswith("choose another --report")
        assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]
    finally:
        holder.close("complete")
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST_NAME]


# --------------------------------------------------------------------------- manifest, clean-up

def test_second_run_removes_what_the_first_wrote_and_did_not_rewrite(tmp_path, tiny, capsys):
    """(b) Run A hmm,mujoco then run B hmm,pinocchio into one folder: A's mujoco.csv is gone
    (it is in A's manifest, unchanged), and every CSV left is in B's report and manifest."""
    out = tmp_path / "out"
    other = tmp_path / "other.toml"
    other.write_text(TINY)
    assert run(out, tiny, "hmm,mujoco", "--scenario", str(other)) == 0
    assert csvs(out) == {"tiny/hmm.csv", "tiny/mujoco.csv", "other/hmm.csv", "other/mujoco.csv"}
    m = manifest(out)
    assert m["tool"] == "fmb-compare" and m["status"] == "complete"
    assert m["argv"][1:5] == ["--scenario", str(tiny), "--engines", "hmm,mujoco"]
    assert m["started"] <= m["finished"] and m["tool_version"]
    entry = next(e for e in m["files"] if e["path"] == "tiny/mujoco.csv")
    assert entry["sha256"] == sha(out / "tiny" / "mujoco.csv")
    assert entry["size"] == (out / "tiny" / "mujoco.csv").stat().st_size
    capsys.readouterr()
    assert run(out, tiny, "hmm,pinocchio") == 0
    err = capsys.readouterr().err
    assert csvs(out) == {"tiny/hmm.csv", "tiny/pinocchio.csv"}
    assert not (out / "other").exists()                    # emptied by the removal: removed
    assert csvs(out) == reported_csvs(out) == {p for p in listed(out) if p.endswith(".csv")}
    assert sorted(manifest(out)["removed"]) == ["other/hmm.csv", "other/mujoco.csv",
                                                "tiny/mujoco.csv"]
    assert "note: removed 3 file(s) an earlier run wrote" in err


def test_user_files_survive_and_unlisted_results_are_listed(tmp_path, tiny, capsys):
    """(c) A user's notes.txt and a CSV no manifest lists are never removed; the CSV is named in
    the report's notes and the manifest (not_listed); notes.txt is not a result (not listed)."""
    out = tmp_path / "out"
    assert run(out, tiny, "hmm,mujoco") == 0
    (out / "notes.txt").write_text("my notes")
    (out / "tiny" / "mine.csv").write_text("a,b\n1,2\n")
    (out / "mine").mkdir()
    (out / "mine" / "table.csv").write_text("x\n")
    capsys.readouterr()
    assert run(out, tiny, "hmm") == 0
    assert (out / "notes.txt").read_text() == "my notes"
    assert (out / "tiny" / "mine.csv").read_text() == "a,b\n1,2\n"
    assert (out / "mine" / "table.csv").is_file()
    assert not (out / "tiny" / "mujoco.csv").exists()
    assert manifest(out)["not_listed"] == ["mine/table.csv", "tiny/mine.csv"]
    report = (out / "report.md").read_text()
    assert "2 files in this folder not from this run" in report
    assert "mine/table.csv, tiny/mine.csv" in report and "notes.txt" not in report
    assert "2 file(s) in" in capsys.readouterr().err


def test_folder_without_a_manifest_is_never_cleaned(tmp_path, tiny):
    """A folder of results with no manifest (a version before manifests, or the user's):
    nothing is removed; the results this run did not write are listed."""
    out = tmp_path / "out"
    assert run(out, tiny, "hmm,mujoco") == 0
    (out / MANIFEST_NAME).unlink()
    assert run(out, tiny, "hmm") == 0
    assert csvs(out) == {"tiny/hmm.csv", "tiny/mujoco.csv"}
    assert manifest(out)["not_listed"] == ["tiny/mujoco.csv"]
    assert manifest(out)["removed"] == []


def test_file_edited_since_the_earlier_run_is_kept(tmp_path, tiny, capsys):
    """(d) A file run A wrote and the user then changed is not removed by run B (listed)."""
    out = tmp_path / "out"
    assert run(out, tiny, "hmm,mujoco") == 0
    edited = out / "tiny" / "mujoco.csv"
    edited.write_text(edited.read_text() + "# checked by hand\n")
    capsys.readouterr()
    assert run(out, tiny, "hmm,pinocchio") == 0
    assert edited.read_text().endswith("# checked by hand\n")
    assert manifest(out)["changed"] == ["tiny/mujoco.csv"] and manifest(out)["removed"] == []
    assert "kept 1 file(s) of an earlier run" in capsys.readouterr().err


@pytest.mark.parametrize("content, note", [
    (b"\x00\xffgarbage{", "not JSON"),
    (b'[{"path": "tiny/mujoco.csv"}]', "not of its format"),
    (b'{"files": [{"path": "tiny/mujoco.csv", "size": 1, "sha256": "00"}]}',
     "not of its format"),
], ids=["garbage", "a-list", "no-format"])
def test_damaged_manifest_is_ignored_with_a_note(tmp_path, tiny, capsys, content, note):
    """(e) A manifest that is not one is ignored: a note, and nothing is removed."""
    out = tmp_path / "out"
    assert run(out, tiny, "hmm,mujoco") == 0
    (out / MANIFEST_NAME).write_bytes(content)
    capsys.readouterr()
    assert run(out, tiny, "hmm") == 0
    err = capsys.readouterr().err
    assert f"note: ignored {out.resolve() / MANIFEST_NAME}: not a manifest of these tools" in err
    assert note in err and "Traceback" not in err
    assert (out / "tiny" / "mujoco.csv").is_file()
    assert manifest(out)["status"] == "complete"               # replaced by this run's


def test_manifest_paths_outside_the_folder_are_ignored(tmp_path, tiny, capsys):
    """(e) Entries with absolute paths, ``..`` or a symbolic link out of the folder are
    dropped (with a note) even when their size and checksum match a file out there."""
    out = tmp_path / "out"
    assert run(out, tiny, "hmm") == 0
    outside = tmp_path / "outside"
    outside.mkdir()
    victims = [outside / f"v{i}.csv" for i in range(4)]
    for v in victims:
        v.write_text(f"precious {v.name}\n")
    (out / "link").symlink_to(outside, target_is_directory=True)
    m = manifest(out)
    rel = os.path.relpath(outside, out)                      # ../outside
    bad = [str(victims[0]), f"{rel}/v1.csv", "tiny/../../outside/v2.csv", "link/v3.csv"]
    m["files"] += [{"path": p, "size": v.stat().st_size, "sha256": sha(v)}
                   for p, v in zip(bad, victims)]
    m["files"].append({"path": "tiny/hmm.csv", "size": -1, "sha256": "zz"})     # malformed
    (out / MANIFEST_NAME).write_text(json.dumps(m))
    capsys.readouterr()
    assert run(out, tiny, "mujoco") == 0
    err = capsys.readouterr().err
    assert all(v.read_text() == f"precious {v.name}\n" for v in victims)
    assert f"ignored 5 entries of {out.resolve() / MANIFEST_NAME}" in err
    assert not (out / "tiny" / "hmm.csv").exists()  # its own, valid entry was still honoured
    assert (out / "link").is_symlink()


def test_interrupted_run_keeps_the_earlier_files_for_the_next_complete_run(tmp_path):
    """A run that does not complete removes nothing of the earlier run; it carries the earlier
    run's unchanged files in its manifest (``earlier``), and the next complete run removes
    them. (OutputFolder directly: what compare.py does on exit status 130.)"""
    out = tmp_path / "out"
    with OutputFolder(out, "t", ["first"], replaces_earlier=True) as f:
        write_text_atomic(out / "a" / "x.csv", "1\n")
        write_text_atomic(out / "b" / "y.csv", "2\n")
    assert f.status == "complete" and listed(out) == {"a/x.csv", "b/y.csv"}
    f = OutputFolder(out, "t", ["second"], replaces_earlier=True).open()
    write_text_atomic(out / "a" / "x.csv", "3\n")
    notes = f.close("interrupted")
    m = manifest(out)
    assert m["status"] == "interrupted" and listed(out) == {"a/x.csv"}
    assert [e["path"] for e in m["earlier"]] == ["b/y.csv"] and (out / "b" / "y.csv").is_file()
    assert any("the next complete run removes them" in n for n in notes)
    with pytest.raises(KeyboardInterrupt):          # an exception: also closed, not complete
        with OutputFolder(out, "t", ["third"], replaces_earlier=True):
            raise KeyboardInterrupt
    assert manifest(out)["status"] == "interrupted" and (out / "b" / "y.csv").is_file()
    with OutputFolder(out, "t", ["fourth"], replaces_earlier=True):
        write_text_atomic(out / "a" / "x.csv", "4\n")
    assert not (out / "b").exists() and listed(out) == {"a/x.csv"}
    assert manifest(out)["removed"] == ["b/y.csv"]
    # another tool's manifest is never used to remove anything
    with OutputFolder(out, "other-tool", ["fifth"], replaces_earlier=True) as g:
        pass
    assert (out / "a" / "x.csv").read_text() == "4\n"
    assert any("was written by t, not other-tool" in n for n in g.notes)
