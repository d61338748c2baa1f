"""Tolerance checks for one's own tests: :func:`assert_engines_agree`.

Runs a scenario on several engines and judges every pair exactly as the
report does (:func:`validation.reporting.report.analyse_scenario`: each pair's tier and
its tolerance as a fraction of the signal's range, over the span both engines
computed); an agreement the report would call FAIL is an ``AssertionError``
whose message is the report's line for the scenario::

    from validation.testing import assert_engines_agree

    def test_my_model_agrees():
        assert_engines_agree("models/my_crane.toml", "static-seq-15",
                             engines=("hmm", "pinocchio"))

Usable from any pytest suite (or plain ``assert`` code): nothing here depends
on this project's test set-up.
"""
from __future__ import annotations

import math
from collections.abc import Iterable

from hmm_core.problem.errors import InputError

#: the engines compared when none are given: the in-house solver and Pinocchio
DEFAULT_PAIR = ("hmm", "pinocchio")
_WHO = "assert_engines_agree"


def check_tiers(tiers, who: str = _WHO) -> dict | None:
    """``tiers`` (tier name -> fraction of range) checked: known tier names, numbers > 0."""
    from validation.reporting.agreement import TOLERANCE

    if tiers is None:
        return None
    if not isinstance(tiers, dict):
        raise InputError(who, "tiers", "a dict of tier name -> fraction of range", tiers)
    out = {}
    for name, tol in tiers.items():
        if name not in TOLERANCE:
            raise InputError(who, "tiers", f"tier names among {', '.join(TOLERANCE)}", name)
        if (isinstance(tol, bool) or not isinstance(tol, (int, float)) or not math.isfinite(tol)
                or tol <= 0):
            raise InputError(who, f"tiers[{name!r}]", "a fraction of range > 0", tol)
        out[name] = float(tol)
    return out


def check_quantities(quantities, available: list[str], who: str = _WHO) -> list[str] | None:
    """``quantities`` (names such as ``"sway"``, ``"M2"``) checked against ``available``."""
    if quantities is None:
        return None
    if isinstance(quantities, str):
        quantities = [quantities]
    quantities = list(quantities)
    if not quantities:
        raise InputError(who, "quantities", f"at least one of {', '.join(available)}", [])
    for q in quantities:
        if q not in available:
            raise InputError(who, "quantities", f"names among {', '.join(available)}", q)
    return quantities


def _system(model, scenario):
    """A :class:`hmm_core.System` from a System, or a model and a scenario: each a path, a
    shipped name or an object already loaded."""
    from hmm_core import System
    from hmm_core.problem.model import Model, load_model
    from hmm_core.problem.scenario import Scenario, load_scenario
    from validation import resolve_model, resolve_scenario

    if isinstance(model, System):
        if scenario is not None:
            raise InputError(_WHO, "scenario", "None when the model is a System (it has its "
                             "scenario)", scenario)
        return model
    if not isinstance(model, Model):
        model = load_model(resolve_model(model, "model"))
    if scenario is None:
        raise InputError(_WHO, "scenario", "a scenario file, a shipped scenario's name or a "
                         "Scenario")
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(resolve_scenario(scenario, "scenario"), model)
    return System(model, scenario)


def _engines(engines) -> list[str]:
    if isinstance(engines, str):
        engines = [e.strip() for e in engines.split(",") if e.strip()]
    if not isinstance(engines, Iterable):
        raise InputError(_WHO, "engines", "engine names", engines)
    names = list(dict.fromkeys(engines))
    if len(names) < 2 or not all(isinstance(e, str) for e in names):
        raise InputError(_WHO, "engines", "two engine names or more", engines)
    return names


def assert_engines_agree(model, scenario=None, engines=DEFAULT_PAIR, tiers: dict | None = None,
                         quantities=None) -> dict:
    """Run ``scenario`` on ``engines`` and assert that every pair agrees within its tier.

    Parameters
    ----------
    model : path, str, Model or System
        A model file, the name of a shipped model (``"paper_4body"``), a loaded
        :class:`hmm_core.problem.model.Model`, or a :class:`hmm_core.System` (then
        ``scenario`` stays None).
    scenario : path, str or Scenario
        A scenario file, the name of a shipped scenario (``"static-seq-15"``)
        or a loaded :class:`hmm_core.problem.scenario.Scenario`.
    engines : iterable of str, or a comma-separated str
        Two engines or more (``engines.ENGINES``); every pair is compared.
    tiers : dict, optional
        Tier name -> fraction of range, replacing those tolerances of
        :data:`validation.reporting.agreement.TOLERANCE` (``{"exact": 1e-10}``).
    quantities : iterable of str, optional
        The quantities compared (``"sway"``, ``"heave"``, ``"roll"``, ``"M2"`` …
        ``"Mn"``); default all of them.

    Returns
    -------
    dict
        The scenario's agreement, as in ``agreement.json`` (``verdict``,
        ``summary``, ``worst``, ``pairs`` with every metric).

    Raises
    ------
    AssertionError
        When the report would call the agreement FAIL: a quantity of a pair
        beyond its tolerance, or an engine that stopped (capsize, runaway)
        where another did not. The message is the report's line, e.g.
        ``short: FAIL: 1 of 14 comparisons out of tolerance (worst M3 hmm vs
        pinocchio: 2.1e-12 of range, tolerance 1e-12)``.
    hmm_core.problem.errors.InputError
        One line, for bad arguments (an unknown engine, tier or quantity) or
        input files; also an engine that cannot carry an option of the model
        or scenario (``NotApplicable``).
    """
    import engines as registry
    from hmm_core.problem.errors import SimulationError
    from validation.reporting.agreement import QUANTITIES
    from validation.reporting.report import ScenarioRuns, analyse_scenario, spreading_interval

    names = _engines(engines)
    for e in names:
        if e not in registry.ENGINES:
            raise InputError(_WHO, "engines", "names of engines, one of "
                             + ", ".join(registry.ENGINES), e)
    tolerance = check_tiers(tiers)
    system = _system(model, scenario)
    n = system.model.n
    only = check_quantities(quantities, list(QUANTITIES) + [f"M{i}" for i in range(2, n + 1)])
    sc = system.scenario
    runs = ScenarioRuns(sc.name, sc.duration, spreading=spreading_interval(sc),
                        source=str(sc.source))
    for e in names:
        try:
            res = registry.run(system, e)
            runs.status[e] = "ok"
        except SimulationError as exc:          # stopped: judged like the report judges it
            res = exc.partial
            runs.status[e] = "stopped"
            runs.stops[e] = {"t": float(exc.time), "quantity": exc.quantity,
                             "message": str(exc)}
        runs.frames[e] = res.to_frame() if res is not None else None
    data = analyse_scenario(runs, tolerance, only)
    if data["verdict"] == "FAIL":
        raise AssertionError(f"{sc.name}: {data['summary']}")
    return data


__all__ = ["assert_engines_agree", "DEFAULT_PAIR"]
