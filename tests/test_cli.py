"""validation/compare.py: files, columns, atomic writes, stopping on runaway."""
import numpy as np
import pandas as pd
import pytest

import engines
from hmm_core import System
from hmm_core.errors import SimulationError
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
    from validation.agreement import compare_frames, tier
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

    from validation.files import write_text_atomic

    mask = os.umask(0o022)
    os.umask(mask)
    p = tmp_path / "x.md"
    write_text_atomic(p, "hello")
    assert p.read_text() == "hello"
    assert (p.stat().st_mode & 0o777) == (0o666 & ~mask)
