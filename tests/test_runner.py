"""The case runner: batches for the in-house engine, every executor, outcomes of every kind."""
from __future__ import annotations

import numpy as np
import pytest

import engines
from engines.runner import (Case, Dask, Processes, Serial, plan, run_cases, run_one)
from hmm_core import System
from hmm_core.problem.model import load_model
from hmm_core.problem.scenario import load_scenario

from conftest import DATA, PAPER, SCEN

#: batch rows against single runs: relative to each column's range
BATCH_TOL = 1e-12


def _cases(engine_list=("hmm", "pinocchio")):
    model = load_model(PAPER)
    out = []
    for name in ("traj-static", "traj-waves", "traj-wind", "traj-fluct"):
        sc = load_scenario(DATA / f"{name}.toml", model)
        for e in engine_list:
            out.append(Case(model, sc, e, key=(name, e), cost=sc.t_end))
    return out


def _same_rows(a, b, tol=BATCH_TOL):
    fa, fb = a.frame(), b.frame()
    assert list(fa.columns) == list(fb.columns) and len(fa) == len(fb)
    for c in fa.columns:
        span = max(float(np.ptp(fa[c])), 1e-300)
        assert float(np.max(np.abs(fa[c] - fb[c]))) <= tol * span or np.array_equal(fa[c], fb[c]), c


def test_hmm_cases_go_in_one_batch_the_others_alone():
    cases = _cases(("hmm", "pinocchio", "mujoco"))
    tasks = plan(cases)
    batches = [t for t in tasks if t.batch]
    assert len(batches) == 1 and {c.engine for c in batches[0].cases} == {"hmm"}
    assert len(batches[0].cases) == 4
    assert sorted(len(t.cases) for t in tasks if not t.batch) == [1] * 8
    # two workers: a big group is split so that both have work
    assert len([t for t in plan(cases, workers=2) if t.batch]) == 2


def test_serial_outcomes_in_case_order_and_batches_equal_single_runs():
    cases = _cases()
    seen = []
    outs = run_cases(cases, Serial(), on_outcome=lambda i, o: seen.append(i))
    assert sorted(seen) == list(range(len(cases)))
    for c, o in zip(cases, outs):
        assert o.key == c.key and o.status == "ok" and o.engine == c.engine
        assert o.batched == (c.engine == "hmm")
        alone = run_one(c)
        assert not alone.batched
        _same_rows(o, alone)
    # the batched hmm rows and pinocchio's agree within the exact tier as well
    for k in range(0, len(cases), 2):
        _same_rows(outs[k], outs[k + 1], tol=1e-8)


def test_processes_give_the_serial_outcomes():
    cases = _cases()
    serial = run_cases(cases, Serial())
    pooled = run_cases(cases, Processes(2))
    for a, b in zip(serial, pooled):
        assert a.key == b.key and a.status == b.status
        _same_rows(a, b)


def test_dask_gives_the_serial_outcomes():
    from distributed import Client

    cases = _cases()[:4]
    serial = run_cases(cases, Serial())
    with Client(processes=False, n_workers=1, threads_per_worker=2, dashboard_address=None) as c:
        out = run_cases(cases, Dask(c))
    for a, b in zip(serial, out):
        assert a.key == b.key and a.status == b.status
        _same_rows(a, b)


def test_problems_are_outcomes_and_the_others_go_on():
    model = load_model(PAPER)
    good = load_scenario(DATA / "traj-static.toml", model)
    capsize = load_scenario(DATA / "capsize.toml", model)
    bad_data = {"t_end": 2.0, "spreading": {"form": "custom", "stage": [
        {"joint": "deck9", "start": 0.0, "end": 1.0, "delta_deg": 10.0}]}}

    class Refuses:
        name = "refuses"

        def __init__(self, system):
            raise ValueError("cannot represent this model\nin two lines")

    cases = [Case(model, good, "hmm", key="good"), Case(model, capsize, "hmm", key="capsize"),
             Case(model, bad_data, "hmm", key="bad", source="bad.toml"),
             Case(model, capsize, "pinocchio", key="capsize-pin"),
             Case(model, good, Refuses, key="refuses")]
    outs = {o.key: o for o in run_cases(cases, Serial())}
    assert outs["good"].status == "ok" and len(outs["good"].result) == good.n_rows
    for k in ("capsize", "capsize-pin"):
        o = outs[k]
        assert o.status == "stopped" and o.stop["quantity"] == "roll", o
        assert 0.0 < o.stop["t"] < capsize.t_end and len(o.result) >= 1
    assert abs(outs["capsize"].stop["t"] - outs["capsize-pin"].stop["t"]) <= capsize.output_dt
    assert outs["bad"].status == "error" and outs["bad"].kind == "input"
    assert outs["bad"].error.startswith("bad.toml: ") and "deck9" in outs["bad"].error
    r = outs["refuses"]
    assert r.status == "error" and r.kind == "input" and "\n" not in r.error
    assert "cannot build this model: cannot represent this model / in two lines" in r.error


def peak_sway(outcome):
    """A reduction (module level, so that it pickles to the workers)."""
    return float(np.max(np.abs(outcome.frame()["sway"])))


@pytest.mark.slow
def test_reduce_runs_where_the_case_ran():
    cases = _cases()[:4]
    outs = run_cases(cases, Processes(2), reduce=peak_sway)
    full = run_cases(cases, Serial())
    for o, f in zip(outs, full):
        assert o.result is None
        assert o.value == pytest.approx(float(np.max(np.abs(f.frame()["sway"]))), rel=1e-12)


def test_cases_by_file_and_by_name():
    c1 = Case(str(PAPER), str(SCEN / "static-seq-15.toml"), "hmm", key=1)
    c2 = Case("paper_4body", "static-seq-15", "hmm", key=2)
    a, b = run_cases([c1, c2], Serial())
    assert a.status == b.status == "ok"
    _same_rows(a, b)
    s = System.from_files(PAPER, SCEN / "static-seq-15.toml")
    assert len(a.result) == s.scenario.n_rows
