"""validation.load_results: a compare.py output folder read back, checked against its manifest."""
import json
import shutil

import pandas as pd
import pytest

import validation
from hmm_core.problem.errors import InputError
from validation import compare

from conftest import DATA

SCENARIO = DATA / "half-second.toml"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare") / "out"
    rc = compare.main(["--scenario", str(SCENARIO), "--engines", "hmm,pinocchio", "--jobs", "1",
                       "--no-plots", "--out", str(out)])
    assert rc == 0
    return out


@pytest.fixture
def copy(run_dir, tmp_path):
    """A copy of the run's folder that a test may damage."""
    return shutil.copytree(run_dir, tmp_path / "out")


def one_line(exc) -> str:
    text = str(exc.value)
    assert "\n" not in text and "Traceback" not in text
    return text


def test_round_trip(run_dir):
    res = validation.load_results(run_dir)
    data = json.loads((run_dir / "agreement.json").read_text())
    assert res.scenarios == ["half-second"]
    assert set(res.tables["half-second"]) == {"hmm", "pinocchio"}
    for e in ("hmm", "pinocchio"):
        pd.testing.assert_frame_equal(res.frame("half-second", e),
                                      pd.read_csv(run_dir / "half-second" / f"{e}.csv"))
    assert len(res.frame("half-second", "hmm")) == 11
    assert res.verdict == data["verdict"] and res.verdict.startswith("PASS")
    assert res.kind == "pass" and res.agreement == data
    assert res.scenario("half-second")["pairs"][0]["tier"] == "exact"
    assert res.verified
    prov = res.provenance
    assert prov["engines"] == ["hmm", "pinocchio"] and "--no-plots" in prov["command"]
    assert prov["manifest"]["tool"] == "fmb-compare" and prov["manifest"]["status"] == "complete"
    assert "pandas" in prov["packages"]


def test_judge_again(run_dir):
    """The tables judged again: the report's verdict with its tolerances (the numbers at the
    tables' 10 significant digits), FAIL once a table is off, and only the quantities asked
    for."""
    res = validation.load_results(run_dir)
    again = res.judge()
    assert again.kind == res.kind == "pass"
    for p, q in zip(again.agreement["scenarios"][0]["pairs"], res.scenario("half-second")["pairs"]):
        assert (p["a"], p["b"], p["tier"], p["pass"]) == (q["a"], q["b"], q["tier"], q["pass"])
        for k, m in p["metrics"].items():
            assert m["rel_range"] == pytest.approx(q["metrics"][k]["rel_range"], abs=1e-9)
    f = res.frame("half-second", "pinocchio")
    res.tables["half-second"]["pinocchio"] = f.assign(roll=f["roll"] + 1e-6 * f["roll"].abs().max())
    off = res.judge()
    assert off.kind == "fail"
    assert ("worst roll hmm vs pinocchio in half-second: 1.0e-06 of range, tolerance 1e-08"
            in off.verdict)
    assert res.judge(tiers={"exact": 1e-5}).kind == "pass"
    assert res.judge(quantities=["sway", "M2"]).kind == "pass"
    only = res.judge(quantities=["heave", "M2"])
    assert list(only.agreement["scenarios"][0]["pairs"][0]["metrics"]) == ["heave", "M2"]
    with pytest.raises(InputError) as ei:
        res.judge(quantities=["pitch"])
    assert "'pitch'" in one_line(ei) and "M4" in str(ei.value)


def test_unknown_scenario_or_engine(run_dir):
    res = validation.load_results(run_dir)
    with pytest.raises(InputError) as ei:
        res.frame("half-second", "mujoco")
    assert "'mujoco'" in one_line(ei) and "hmm, pinocchio" in str(ei.value)
    with pytest.raises(InputError) as ei:
        res.frame("static-seq-15", "hmm")
    assert "'static-seq-15'" in one_line(ei) and "half-second" in str(ei.value)


def test_changed_table_is_named(copy):
    path = copy / "half-second" / "pinocchio.csv"
    raw = bytearray(path.read_bytes())
    i = raw.rindex(b"1")            # a digit of the last row: same size, other bytes
    raw[i:i + 1] = b"2"
    path.write_bytes(bytes(raw))
    with pytest.raises(InputError) as ei:
        validation.load_results(copy)
    text = one_line(ei)
    assert str(path) in text and "SHA-256" in text and "changed since the run wrote it" in text


def test_truncated_table_is_named(copy):
    path = copy / "half-second" / "hmm.csv"
    path.write_bytes(path.read_bytes()[:-20])
    with pytest.raises(InputError) as ei:
        validation.load_results(copy)
    assert str(path) in one_line(ei) and "bytes, the manifest records" in str(ei.value)


def test_missing_table_is_named(copy):
    path = copy / "half-second" / "hmm.csv"
    path.unlink()
    with pytest.raises(InputError) as ei:
        validation.load_results(copy)
    assert str(path) in one_line(ei) and "no such file" in str(ei.value)


def test_without_manifest_the_tables_are_checked_against_agreement(copy):
    """An older folder (no manifest) loads, unverified; a table that is not the one
    agreement.json describes is still an error naming it."""
    (copy / "manifest.json").unlink()
    res = validation.load_results(copy)
    assert not res.verified and "manifest" not in res.provenance
    path = copy / "half-second" / "hmm.csv"
    f = pd.read_csv(path)
    f.loc[5, "heave"] = f["heave"].max() + 1.0
    f.to_csv(path, index=False)
    with pytest.raises(InputError) as ei:
        validation.load_results(copy)
    text = one_line(ei)
    assert str(path) in text and "not the table agreement.json describes: max of heave" in text


def test_damaged_manifest_is_named(copy):
    (copy / "manifest.json").write_text("{not json")
    with pytest.raises(InputError) as ei:
        validation.load_results(copy)
    text = one_line(ei)
    assert str(copy / "manifest.json") in text and "not JSON" in text


def test_not_a_compare_folder(tmp_path):
    with pytest.raises(InputError) as ei:
        validation.load_results(tmp_path)
    assert "not the output folder of a validation/compare.py run: no agreement.json" \
        in one_line(ei)
    with pytest.raises(InputError) as ei:
        validation.load_results(tmp_path / "absent")
    assert str(tmp_path / "absent") in one_line(ei)
    (tmp_path / "agreement.json").write_text(json.dumps({"verdict": "PASS", "scenarios": {}}))
    with pytest.raises(InputError) as ei:
        validation.load_results(tmp_path)
    text = one_line(ei)
    assert str(tmp_path / "agreement.json") in text and "'kind'" in text


def test_agreement_json_damaged(copy):
    path = copy / "agreement.json"
    (copy / "manifest.json").unlink()        # the shape check, not the checksum, answers
    path.write_text(path.read_text()[:-40])
    with pytest.raises(InputError) as ei:
        validation.load_results(copy)
    text = one_line(ei)
    assert str(path) in text and "(JSON)" in text
