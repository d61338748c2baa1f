"""The design-load comparison (validation/design_loads.py, docs/design-loads/): percentiles of
the torque peaks per sea state by hand, the ratio coupled ÷ quasi-static, bad tables in one
line. The sweeps themselves are validation/sweep.py's (tests/test_sweep.py)."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from validation import design_loads as D


def frame(peaks_by_state):
    rows = []
    for (hs, tp), peaks in peaks_by_state.items():
        for k, p in enumerate(peaks):
            rows.append({"waves.height": hs, "waves.period": tp, "waves.seed": k,
                         "status": "ok", "case": f"c{hs}-{tp}-{k}", "error": "",
                         "M2_peak": p, "M3_peak": -2.0 * p})
    rows.append({"waves.height": 0.1, "waves.period": 3.0, "waves.seed": 99, "status": "failed",
                 "case": "bad", "error": "x", "M2_peak": 1e9, "M3_peak": 1e9})
    return pd.DataFrame(rows)


def test_percentiles_and_ratios_by_hand():
    # five seeds with |peaks| 1…5: numpy's linear P95 = 4 + 0.8·1 = 4.8, P99 = 4.96;
    # the quasi-static peaks twice as large: ratio 0.5 (the failed case left out)
    coupled = frame({(0.1, 3.0): [1.0, -2.0, 3.0, -4.0, 5.0]})
    qs = frame({(0.1, 3.0): [2.0, -4.0, 6.0, -8.0, 10.0]})
    t = D.percentile_table({D.SPECS[0]: coupled, D.SPECS[1]: qs}, ["M2", "M3"])
    row = t[t["Hs_m"] == 0.1].iloc[0]
    assert row[f"n_{D.SPECS[0]}"] == 5
    assert row[f"M2_P95_{D.SPECS[0]}"] == pytest.approx(4.8)
    assert row[f"M2_P99_{D.SPECS[0]}"] == pytest.approx(4.96)
    assert row[f"M3_P99_{D.SPECS[0]}"] == pytest.approx(9.92)        # |−2 p|
    assert row["M2_P99_ratio"] == pytest.approx(0.5)
    allrow = t[t["Hs_m"] == "all"].iloc[0]
    assert allrow["M2_P99_ratio"] == pytest.approx(0.5)


def test_a_missing_or_foreign_table_is_one_line(tmp_path, capsys):
    assert D.main(["--no-sweep", "--sweeps", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "no results table" in err and err.count("\n") == 1
    for spec in D.SPECS:
        (tmp_path / f"sweep-{spec}").mkdir()
        pd.DataFrame({"x": [1]}).to_parquet(tmp_path / f"sweep-{spec}" / "results.parquet")
    assert D.main(["--no-sweep", "--sweeps", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "not a table of the" in err and err.count("\n") == 1


def test_the_shipped_specs_are_twins():
    """The two sweeps differ in their model only: the same seas, the same base scenario."""
    import tomllib
    from pathlib import Path

    here = Path(D.__file__).parent / "sweeps"
    a = tomllib.loads((here / "spread-seas.toml").read_text())
    b = tomllib.loads((here / "spread-seas-qs.toml").read_text())
    assert a["grid"] == b["grid"] and a["scenario"] == b["scenario"]
    assert (a["model"], b["model"]) == ("paper_4body_spread_bem", "paper_4body_spread_qs")
    assert np.prod([len(v) if isinstance(v, list) else 8 for v in a["grid"].values()]) == 72
