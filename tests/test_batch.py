"""Batches: many scenarios advanced together give the rows of their single runs."""
from dataclasses import replace

import numpy as np
import pytest

import engines
from hmm_core import System
from hmm_core.compiled.batch import simulate_batch
from hmm_core.problem.errors import InputError, SimulationError

from conftest import ASYM, DATA, PAPER


@pytest.fixture(scope="module")
def mixed():
    """Different durations, spreading, waves, wind (mean and gusts of several seeds), one capsize."""
    names = ["traj-static", "traj-waves", "traj-wind", "traj-fluct", "capsize", "still"]
    systems = [System.from_files(PAPER, DATA / f"{n}.toml") for n in names]
    f = systems[3]
    for seed in (7, 8):
        w = replace(f.scenario.wind, fluctuating=replace(f.scenario.wind.fluctuating, seed=seed))
        systems.append(System(f.model, replace(f.scenario, wind=w, name=f"fluct-{seed}")))
    systems[5] = systems[5].with_scenario(t_end=3.0)
    return systems


def test_batch_rows_equal_single_runs(mixed):
    out = simulate_batch(mixed, chunk_rows=7)
    assert len(out) == len(mixed)
    for s, o in zip(mixed, out):
        try:
            single = engines.run(s, "hmm")
        except SimulationError as e:
            assert isinstance(o, SimulationError)
            assert (o.time, o.quantity, str(o)) == (e.time, e.quantity, str(e))
            a, b = e.partial.columns(), o.partial.columns()
        else:
            assert not isinstance(o, Exception), o
            a, b = single.columns(), o.columns()
            assert len(o) == s.scenario.n_rows
        for c in a:
            assert np.max(np.abs(a[c] - b[c]), initial=0.0) <= 1e-12 * max(np.ptp(a[c]), 1.0), c


def test_one_stopped_case_does_not_stop_the_others(mixed):
    out = simulate_batch(mixed)
    stopped = [type(o) is SimulationError for o in out]
    assert stopped == [s.name == "capsize" for s in mixed]
    # the batch's gust seeds give different gusts
    g = [o.columns()["wind_speed"] for o in out[-2:]]
    assert np.max(np.abs(g[0] - g[1])) > 0.1


def test_batch_progress_is_reported(mixed):
    seen = []
    simulate_batch(mixed[:2], progress=seen.append, chunk_rows=10)
    assert seen[-1] == 1.0 and all(b >= a for a, b in zip(seen, seen[1:])) and len(seen) >= 3


def test_batch_rejects_mixed_models_and_steps(mixed):
    other = System.from_files(ASYM, DATA / "asym-boom.toml")
    with pytest.raises(InputError, match=r"systems\[1\]\.model"):
        simulate_batch([mixed[0], other])
    with pytest.raises(InputError, match=r"systems\[1\]\.scenario\.dt"):
        simulate_batch([mixed[0], mixed[1].with_scenario(dt=0.0025)])
    with pytest.raises(InputError, match="at least one"):
        simulate_batch([])
