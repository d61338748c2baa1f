"""compare.py's choice of what to compare: --quantities, --tolerance, --quiet, and the overview
of a run with one engine (issue 22, item 4)."""
import contextlib
import io
import json
import re

import numpy as np
import pandas as pd
import pytest

from validation import compare
from validation.paper import reproduction as paper
from validation.reporting.agreement import TOLERANCE
from validation.reporting.report import ReportContext, ScenarioRuns, analyse, blocks, fmt_t, to_markdown

#: 0.3 s of a sequential spreading with waves: every quantity moves (no range is 0, so no
#: difference is "within tolerance" by being 0 / 0)
TINY = """name = "tiny"
t_end = 0.3
[spreading]
form = "sequential"
duration = 0.25
[waves]
height = 0.4
period = 3.0
"""


def run(argv) -> tuple[int, list[str], list[str]]:
    """compare.main in this process: (exit status, stdout lines, stderr lines)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = compare.main(argv)
    return rc, out.getvalue().splitlines(), err.getvalue().splitlines()


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    folder = tmp_path_factory.mktemp("scen")
    p = folder / "tiny.toml"
    p.write_text(TINY, encoding="utf-8")
    return p


def base(tiny, out, engines="hmm,hmm-reference"):
    return ["--scenario", str(tiny), "--engines", engines, "--no-plots", "--jobs", "1",
            "--out", str(out)]


def table_rows(md: str, first_cell_pattern: str) -> list[list[str]]:
    """The cells of report.md's table rows whose first cell matches."""
    rows = []
    for ln in md.splitlines():
        if ln.startswith("| "):
            cells = [c.strip() for c in ln.strip().strip("|").split("|")]
            if re.fullmatch(first_cell_pattern, cells[0]):
                rows.append(cells)
    return rows


@pytest.fixture(scope="module")
def chosen(tiny, tmp_path_factory):
    """One run with --quantities roll,M3 (lower-case m accepted) at the default tolerances."""
    out = tmp_path_factory.mktemp("chosen")
    rc, stdout, stderr = run(base(tiny, out) + ["--quantities", "roll,m3"])
    return rc, stdout, stderr, out


def test_quantities_choose_what_is_compared_and_reported(chosen):
    rc, stdout, _, out = chosen
    assert rc == 0
    data = json.loads((out / "agreement.json").read_text())
    assert data["quantities"] == ["roll", "M3"] and data["quantities_chosen"] is True
    assert data["verdict"].startswith("PASS: all 2 comparisons")
    (sc,) = data["scenarios"]
    assert [set(p["metrics"]) for p in sc["pairs"]] == [{"roll", "M3"}]
    assert {e: set(pk) for e, pk in sc["peaks"].items()} == {"hmm": {"roll", "M3"},
                                                            "hmm-reference": {"roll", "M3"}}
    md = (out / "report.md").read_text()
    # the pair table and the peak table: roll and M3 only
    pair_q = {r[1] for r in table_rows(md, r"hmm vs hmm-reference")}
    assert pair_q == {"roll (deg)", "M3 (kN·m)"}
    peak_q = {r[0] for r in table_rows(md, r"\w+ \(.*\)") if r[1] in ("max", "min")}
    assert peak_q == {"roll (deg)", "M3 (kN·m)"}
    assert table_rows(md, "quantities compared") == [["quantities compared",
                                                      "roll, M3 (chosen with --quantities)"]]
    assert "Compared: roll, M3 (chosen with --quantities)." in md
    # the run lines and the agreement line: the chosen quantities too
    run_lines = [ln for ln in stdout if ln.startswith("tiny ")]
    assert len(run_lines) == 2
    assert all("roll" in ln and "M3" in ln and "sway" not in ln and "M2" not in ln
               for ln in run_lines), run_lines
    assert any(re.search(r"worst (roll|M3) .*tolerance 1e-08: pass", ln) for ln in stdout)


def test_without_quantities_everything_is_compared(tiny, tmp_path):
    rc, _, _ = run(base(tiny, tmp_path, "hmm"))
    data = json.loads((tmp_path / "agreement.json").read_text())
    assert rc == 0
    assert data["quantities"] == ["sway", "heave", "roll", "M2", "M3", "M4"]
    assert data["quantities_chosen"] is False
    assert data["tolerance"] == TOLERANCE and data["tolerance_overridden"] == {}


def test_a_tightened_tolerance_makes_an_agreeing_pair_fail(chosen, tiny, tmp_path):
    # the same run as `chosen` passes at the default tolerances ...
    assert json.loads((chosen[3] / "agreement.json").read_text())["verdict"].startswith("PASS")
    # ... and fails at exact = 1e-20 (hmm and hmm-reference differ by round-off, ~1e-16)
    rc, stdout, _ = run(base(tiny, tmp_path) + ["--quantities", "roll,M3",
                                                "--tolerance", "exact=1e-20",
                                                "--tolerance", "native=3e-6"])
    # a failed agreement exits as before: 0, every run finished (the exit status is about the
    # runs; the verdict is the report's)
    assert rc == 0
    data = json.loads((tmp_path / "agreement.json").read_text())
    assert data["verdict"].startswith("FAIL: 2 of 2 comparisons out of tolerance")
    assert data["tolerance"] == {**TOLERANCE, "exact": 1e-20, "native": 3e-6}
    assert data["tolerance_default"] == TOLERANCE
    assert data["tolerance_overridden"] == {"exact": 1e-20, "native": 3e-6}
    (pair,) = data["scenarios"][0]["pairs"]
    assert pair["tier"] == "exact" and pair["tolerance"] == 1e-20 and pair["pass"] is False
    assert data["scenarios"][0]["verdict"] == "FAIL"
    assert stdout[-2].startswith("FAIL: 2 of 2")            # the verdict line, then "wrote …"
    assert any(ln.endswith("tolerance 1e-20: FAIL") for ln in stdout)
    md = (tmp_path / "report.md").read_text()
    assert ("exact 1e-20 (--tolerance; default 1e-08), native 3e-06 (--tolerance; default "
            "1e-06), integration 0.0001") in md
    (tol_row,) = table_rows(md, "tolerances")
    assert "exact 1e-20 (--tolerance; default 1e-08)" in tol_row[1]


@pytest.mark.parametrize("argv, words", [
    (["--quantities", "roll,M9"], "--quantities: expected names of this model's quantities "
                                  "(sway, heave, roll, M2, M3, M4), got 'M9'"),
    (["--quantities", " , "], "--quantities: expected a comma-separated list"),
    (["--tolerance", "exact"], "--tolerance: expected TIER=VALUE with TIER one of exact, "
                               "native, integration, got 'exact'"),
    (["--tolerance", "exakt=1e-3"], "--tolerance: expected a tier of exact, native, "
                                    "integration before '=', got 'exakt'"),
    (["--tolerance", "exact=0"], "positive finite fraction of range for exact, got '0'"),
    (["--tolerance", "native=-1e-3"], "for native, got '-1e-3'"),
    (["--tolerance", "integration=inf"], "for integration, got 'inf'"),
    (["--tolerance", "exact=nan"], "got 'nan'"),
    (["--tolerance", "exact=tight"], "got 'tight'"),
])
def test_bad_quantities_and_tolerances_are_one_line_exit_2(argv, words, tiny, tmp_path):
    rc, stdout, stderr = run(base(tiny, tmp_path / "out", "hmm") + argv)
    assert rc == 2
    assert stdout == [] and len(stderr) == 1, stderr
    assert stderr[0].startswith("error: ") and words in stderr[0], stderr[0]
    assert not (tmp_path / "out").exists()          # refused before anything was written


def test_quiet_prints_the_verdict_and_the_closing_line_only(tiny, tmp_path):
    rc, stdout, stderr = run(base(tiny, tmp_path) + ["--quiet", "--tolerance", "exact=1e-20"])
    assert rc == 0
    data = json.loads((tmp_path / "agreement.json").read_text())
    assert stdout == [data["verdict"]] and stdout[0].startswith("FAIL: 6 of 6")
    assert len(stderr) == 1 and re.fullmatch(
        r"done in \d+ s: set-up \d+ s, 2 runs \d+ s in this process, report \d+ s", stderr[0])
    # the report is the same as without --quiet
    assert (tmp_path / "report.md").is_file() and (tmp_path / "tiny" / "hmm.csv").is_file()


def test_quiet_keeps_warnings_and_errors(tiny, tmp_path):
    rc, stdout, stderr = run(base(tiny, tmp_path, "hmm,warp") + ["--quiet"])
    assert rc == 2 and stdout == [] and len(stderr) == 1 and "warp" in stderr[0]
    # a scenario written to another folder than its name: a warning note, kept
    odd = tmp_path / "odd.toml"
    odd.write_text(TINY.replace('name = "tiny"', 'name = "../odd"'), encoding="utf-8")
    rc, stdout, stderr = run(base(odd, tmp_path / "o", "hmm") + ["--quiet"])
    assert rc == 0 and len(stdout) == 1 and stdout[0].startswith("ONE ENGINE (hmm)")
    assert stderr[0] == "note: scenario '../odd' is written to the folder '_odd' (a safe, " \
                        "unique folder name)"
    assert len(stderr) == 2 and stderr[1].startswith("done in ")


def test_one_engine_overview_shows_the_peaks(tiny, tmp_path):
    rc, _, _ = run(base(tiny, tmp_path, "hmm") + ["--quantities", "heave,roll,M2"])
    assert rc == 0
    md = (tmp_path / "report.md").read_text()
    overview = md.split("## Overview")[1].split("## Scenarios")[0]
    assert "— | — | —" not in overview
    head = table_rows(overview, "scenario")
    assert head == [["scenario", "verdict", "engine", "heave (m)", "roll (deg)", "M2 (kN·m)",
                     "note"]]
    (row,) = table_rows(overview, r"\[tiny\]\(#sc-tiny\)")
    f = pd.read_csv(tmp_path / "tiny" / "hmm.csv")
    for cell, q in zip(row[3:6], ("heave", "roll", "M2")):
        v = f[q].to_numpy()
        i = int(np.argmax(np.abs(v)))
        assert cell == f"{v[i]:+.4g} at {fmt_t(f['t'].iloc[i])} s", (q, cell)
    assert row[1] == "**ONE ENGINE**" and row[2] == "hmm"


def _frame(seed, n=40):
    rng = np.random.default_rng(seed)
    cols = {"t": np.arange(n) * 0.05}
    for q in ("sway", "heave", "roll", "M2", "M3", "M4"):
        cols[q] = rng.normal(size=n)
    return pd.DataFrame(cols)


def test_item_scenarios_names_the_scenarios_each_item_reads():
    frames = {name: _frame(k) for k, name in enumerate(paper.required_scenarios())}
    rows = paper.reproduction(frames)
    by_item = paper.item_scenarios(frames)
    assert set(by_item) == {r["item"] for r in rows}
    assert by_item["static sequential T=15s: sway peak"] == ["static-seq-15"]
    assert by_item["Table 4: M4 min, pulse wind, T=60s"] == ["fluct-T60"]      # one read, 4 rows
    assert by_item["mean wind T=60s Beaufort 6: roll peak"] == ["wind-T60-bf6"]
    assert sorted(by_item["pulse wind T=60s: M3 peak about twice the windless one "
                          "(ratio >= 1.5)"]) == ["fluct-T60", "static-seq-60"]
    assert sorted(by_item["static sequential: heave peaks fall as T grows (15, 30, 60, 90 s)"]) \
        == sorted(f"static-seq-{T}" for T in paper.STATIC_T)


def test_one_engine_overview_counts_the_paper_items_per_scenario():
    runs = [ScenarioRuns("static-seq-15", 15.0, frames={"hmm": _frame(1)}, status={"hmm": "ok"}),
            ScenarioRuns("fluct-T60", 60.0, frames={"hmm": _frame(2)}, status={"hmm": "ok"})]
    rows = [{"item": k, "paper": 1.0, "ours": 1.0, "unit": "m", "compared": "signed",
             "held": held} for k, held in (("a", "held"), ("b", "not held"), ("c", "held"))]
    ctx = ReportContext(argv=[], engines=["hmm"], suite="paper", reproduction=None,
                        reproduction_scenarios={"a": ["static-seq-15"],
                                                "b": ["static-seq-15", "fluct-T60"],
                                                "c": ["static-seq-15"]})
    data = analyse(runs, ctx)
    data["provenance"] = {"date": "today", "command": None, "engines": ["hmm"],
                          "machine": {"cores": 1, "usable_cores": 1, "platform": "x",
                                      "python": "3"}, "packages": {}, "files": []}
    ctx.reproduction = rows
    B = blocks(data, {}, ctx)
    md = to_markdown(B)
    overview = md.split("## Overview")[1].split("## Paper reproduction")[0]
    cells = {r[0]: r for r in table_rows(overview, r"\[.*")}
    assert cells["[static-seq-15](#sc-static-seq-15)"][-2] == "2 of 3 held"
    assert cells["[fluct-T60](#sc-fluct-T60)"][-2] == "0 of 1 held"
    assert table_rows(overview, "scenario")[0][-2:] == ["paper items", "note"]
