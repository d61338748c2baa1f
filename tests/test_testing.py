"""validation.testing.assert_engines_agree: the report's tier rules in one's own tests."""
import pytest

from hmm_core import System
from hmm_core.problem.errors import InputError
from validation.testing import assert_engines_agree

from conftest import DATA, PAPER

SCENARIO = DATA / "half-second.toml"
PAIR = ("hmm", "pinocchio")


@pytest.fixture(scope="module")
def agreed():
    """Agreeing engines pass; the scenario's agreement comes back (paths as arguments)."""
    return assert_engines_agree(PAPER, SCENARIO, engines=PAIR)


def test_agreeing_engines_pass(agreed):
    assert agreed["verdict"] == "PASS" and agreed["summary"].startswith("PASS: 6 comparisons")
    assert [(p["a"], p["b"], p["tier"]) for p in agreed["pairs"]] == [("hmm", "pinocchio",
                                                                        "exact")]
    assert agreed["worst"]["rel_range"] <= 1e-8


def test_shipped_names_and_built_objects():
    a = assert_engines_agree("paper_4body", SCENARIO, engines="hmm,pinocchio")
    s = System.from_files(PAPER, SCENARIO)
    b = assert_engines_agree(s, engines=PAIR)
    c = assert_engines_agree(s.model, s.scenario, engines=PAIR)
    assert a["pairs"][0]["metrics"] == b["pairs"][0]["metrics"] == c["pairs"][0]["metrics"]


def test_tolerance_below_the_agreement_fails_with_the_report_line(agreed):
    w = agreed["worst"]
    assert w["rel_range"] > 0            # round-off apart: a tolerance below it exists
    tol = w["rel_range"] / 10
    with pytest.raises(AssertionError) as ei:
        assert_engines_agree(PAPER, SCENARIO, engines=PAIR, tiers={"exact": tol})
    text = str(ei.value)
    assert text.startswith("half-second: FAIL: ")
    assert (f"(worst {w['quantity']} hmm vs pinocchio: {w['rel_range']:.1e} of range, "
            f"tolerance {tol:g})") in text
    # the tier that is not used changes nothing
    assert_engines_agree(PAPER, SCENARIO, engines=PAIR, tiers={"native": 1e-30})


def test_quantities_restrict_the_comparison(agreed):
    """Only the quantities asked for are compared: a tolerance below the worst of all but
    above the worst of those passes."""
    m = agreed["pairs"][0]["metrics"]
    q = min(m, key=lambda k: m[k]["rel_range"])
    w = agreed["worst"]
    if m[q]["rel_range"] == w["rel_range"]:
        pytest.fail("every quantity agrees alike: the restriction cannot be shown")
    tol = (m[q]["rel_range"] + w["rel_range"]) / 2
    data = assert_engines_agree(PAPER, SCENARIO, engines=PAIR, tiers={"exact": tol},
                                quantities=[q])
    assert list(data["pairs"][0]["metrics"]) == [q] and data["comparisons"] == 1
    with pytest.raises(AssertionError):
        assert_engines_agree(PAPER, SCENARIO, engines=PAIR, tiers={"exact": tol})


@pytest.mark.parametrize("kwargs, words", [
    ({"quantities": ["sway", "pitch"]}, ["quantities", "'pitch'", "sway, heave, roll, M2, M3, M4"]),
    ({"quantities": ["M5"]}, ["'M5'"]),
    ({"tiers": {"loose": 1e-3}}, ["tiers", "'loose'", "exact, native, integration"]),
    ({"tiers": {"exact": 0}}, ["tiers['exact']", "> 0"]),
    ({"engines": ["hmm", "warp"]}, ["engines", "'warp'"]),
    ({"engines": ["hmm"]}, ["two engine names or more"]),
])
def test_bad_arguments_are_one_line_errors(kwargs, words):
    with pytest.raises(InputError) as ei:
        assert_engines_agree(PAPER, SCENARIO, **{"engines": PAIR, **kwargs})
    text = str(ei.value)
    assert "\n" not in text and text.startswith("assert_engines_agree: ")
    for w in words:
        assert w in text


def test_unknown_scenario_name_is_an_input_error():
    with pytest.raises(InputError) as ei:
        assert_engines_agree(PAPER, "no-such-scenario", engines=PAIR)
    assert "no-such-scenario" in str(ei.value) and "\n" not in str(ei.value)
