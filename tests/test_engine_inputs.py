"""Wrong shapes and types at every engine's doors: a clear ValueError, never numbers or a crash.

Before these checks ``hmm``'s compiled ``accelerations`` read past a state of
length 2, 5 or 7 and returned numbers, and ``engines.simulate(system, "hmm",
initial_state=np.zeros(1))`` corrupted the heap. The checks live in
``hmm_core.problem.checks`` and run before any compiled kernel or backend sees the data.
"""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import engines
from hmm_core import System
from hmm_core.loads.common import BodyStates

from conftest import DATA, PAPER, ROOT

BAD_STATES = [np.zeros(0), np.zeros(2), np.zeros(5), np.zeros(7), np.zeros((1, 6)),
              np.zeros((6, 1)), np.array(["a"] * 6), np.zeros(6, dtype=complex), [[1, 2], [3]]]
IDS = ["len0", "len2", "len5", "len7", "1x6", "6x1", "strings", "complex", "ragged"]


@pytest.fixture(scope="module")
def system():
    return System.from_files(PAPER, DATA / "short-seq.toml")


@pytest.mark.parametrize("name", list(engines.ENGINES))
@pytest.mark.parametrize("state", BAD_STATES, ids=IDS)
def test_accelerations_refuse_a_bad_state(system, name, state):
    eng = engines.get_engine(name, system)
    with pytest.raises(ValueError, match=r"base_state: expected a real array of shape \(6\)"):
        eng.accelerations(1.0, state)
    a, tq = eng.accelerations(1.0, system.initial_base_state)   # still healthy afterwards
    assert np.all(np.isfinite(a)) and tq.shape == (3,)


@pytest.mark.parametrize("name", list(engines.ENGINES))
def test_simulate_refuses_a_bad_initial_state(system, name):
    with pytest.raises(ValueError, match=r"initial_state: expected a real array of shape \(6\)"):
        engines.simulate(system.with_scenario(t_end=0.1), name, initial_state=np.zeros(1))


@pytest.mark.parametrize("name", [n for n in engines.ENGINES
                                  if hasattr(engines.engine_class(n), "step")])
def test_step_refuses_a_bad_state(system, name):
    eng = engines.get_engine(name, system)
    with pytest.raises(ValueError, match="base_state"):
        eng.step(0.0, np.zeros(3), 0.005)


def test_loads_refuse_states_of_the_wrong_size(system):
    n = system.model.n
    good = engines.get_engine("hmm", system).body_states(1.0, system.initial_base_state)
    system.loads.evaluate(1.0, good)
    bad = good._replace(com=np.zeros((n - 1, 2)))
    with pytest.raises(ValueError, match=r"states\.com: expected a real array of shape \(4×2\)"):
        system.loads.evaluate(1.0, bad)
    with pytest.raises(ValueError, match=r"states\.angle"):
        system.loads.evaluate(1.0, BodyStates(good.origin, np.zeros(n + 3), good.com,
                                              good.com_vel, good.omega))


def test_batch_refuses_bad_initial_states(system):
    from hmm_core.compiled.batch import simulate_batch

    s = system.with_scenario(t_end=0.1)
    with pytest.raises(ValueError, match="initial_states"):
        simulate_batch([s, s], initial_states=np.zeros((2, 5)))


def test_the_heap_corruption_case_ends_cleanly():
    """The case that aborted the interpreter, in a fresh process: a ValueError, exit 0."""
    code = ("import numpy as np, engines\n"
            "from hmm_core import System\n"
            f"s = System.from_files({str(PAPER)!r}, {str(DATA / 'short-seq.toml')!r})\n"
            "try:\n"
            "    engines.simulate(s, 'hmm', initial_state=np.zeros(1))\n"
            "except ValueError as e:\n"
            "    print('refused:', e)\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("refused: initial_state: expected")


@pytest.mark.parametrize("name", list(engines.ENGINES))
def test_a_violent_schedule_stops_cleanly(name):
    """A stage of 3600° in 5 ms blew up hmm-reference (LinAlgError) and mujoco
    (ZeroDivisionError in the base solve); now the compiled kernels follow IEEE arithmetic
    (``error_model="numpy"``) and a singular Eq. 23 gives NaN, so the run stops on a
    non-finite state like the others."""
    from hmm_core.problem.errors import SimulationError

    s = System.from_files(PAPER, DATA / "violent-stage.toml")
    try:
        f = engines.simulate(s, name)
    except SimulationError as exc:
        assert "non-finite" in str(exc) or "runs away" in str(exc), str(exc)
        assert len(exc.partial) >= 1
    else:
        assert len(f) == s.scenario.n_rows
