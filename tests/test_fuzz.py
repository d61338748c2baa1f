"""The input fuzzer (validation/fuzz.py): a few hundred mutated inputs, every one clean.

Clean: the case runs, stops cleanly (SimulationError), or raises an
InputError of one line naming the model or the scenario file. The run here
is fixed (seed, case count) and keeps the short runs to engine ``hmm`` so
that it fits the test budget; `python validation/fuzz.py --cases 2000`
runs the big one (every engine).
"""
from pathlib import Path

import pytest

from conftest import ROOT  # noqa: F401  (puts the repository on sys.path)
from validation import fuzz

SEED = 20240907
CASES = 300


@pytest.mark.slow
def test_fuzzed_inputs_never_get_a_traceback():
    records = fuzz.fuzz(cases=CASES, seed=SEED, timeout=60.0, jobs=1, run_engines="hmm")
    counts = {o: sum(r["outcome"] == o for r in records) for o in fuzz.OUTCOMES}
    bad = [r for r in records if r["outcome"] not in fuzz.CLEAN]
    assert not bad, fuzz.summary(records, SEED)
    assert len(records) == CASES
    # the cases are not all refused: a fair share loads, builds every engine and runs
    assert counts["ok"] + counts["stopped"] >= CASES // 10, counts
    assert counts["input-error"] >= CASES // 2, counts


def test_cases_are_reproducible_and_varied():
    a, b = fuzz.make_case(SEED, 17), fuzz.make_case(SEED, 17)
    assert a == b
    kinds = {fuzz.make_case(SEED, k)["model"] == fuzz.make_case(SEED, 0)["model"]
             for k in range(1, 40)}
    assert False in kinds


def test_the_checks_catch_bad_messages(tmp_path):
    f = ["m.toml", "s.toml"]
    assert fuzz._check_message("m.toml: body[0].mass: expected a number", f) is None
    assert fuzz._check_message("s.toml (changed in code: dt): dt: expected a number", f) is None
    assert "placeholder" in fuzz._check_message("m.toml: <file>: expected a TOML file", f)
    assert "several lines" in fuzz._check_message("m.toml: a\nb", f)
    assert "does not start" in fuzz._check_message("body[0].mass: expected", f)
    assert "repeated" in fuzz._check_message("m.toml: --jobs: --jobs: expected", f)


def test_a_traceback_is_a_finding(tmp_path, monkeypatch):
    from hmm_core import System

    def boom(*args, **kwargs):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(System, "from_files", classmethod(lambda cls, *a, **k: boom()))
    out = fuzz.run_case(fuzz.make_case(SEED, 0), tmp_path, run_engines="none")
    assert out["outcome"] == "traceback" and "ZeroDivisionError" in out["detail"]


@pytest.mark.parametrize("data", [
    {"a": 1, "b": [1.0, float("nan"), float("inf")], "c": {"d": "x\u0000y", "e odd": True}},
    {"body": [{"name": "a", "hull": [[0.0, 1.0]]}, {"name": "b"}], "t": {"u": {"v": -0.0}}},
])
def test_toml_writer_round_trips(data):
    import math
    import tomllib

    back = tomllib.loads(fuzz.to_toml(data))
    assert repr(back).replace("nan", "N") == repr(data).replace("nan", "N")
    assert math.isnan(back["b"][1]) if "b" in back else True


@pytest.mark.parametrize("cls", list(fuzz.EXTRA_CLASSES))
def test_the_other_input_classes_are_clean(cls):
    """Databases, fit caches, 10**4-vertex hulls, encodings, options, accelerations():
    seeded, a few cases each (``python validation/fuzz.py --extras deep`` runs more)."""
    records = fuzz.fuzz_extras(seed=SEED, per_class=fuzz.EXTRA_PROFILES["quick"], classes=[cls])
    assert len(records) == fuzz.EXTRA_PROFILES["quick"]
    bad = [r for r in records if r["outcome"] not in fuzz.CLEAN]
    assert not bad, fuzz.summary(records, SEED)


def test_the_extra_checks_catch_a_traceback_and_a_bad_message():
    out = fuzz._outcome(lambda: 1 / 0, [])
    assert out["outcome"] == "traceback" and "ZeroDivisionError" in out["detail"]
    from hmm_core.problem.errors import InputError
    out = fuzz._outcome(lambda: (_ for _ in ()).throw(InputError("x.toml", "k", "a\nb")),
                        ["y.toml"])
    assert out["outcome"] == "bad-message"
