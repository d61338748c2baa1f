"""The compiled plane solver (engine ``hmm``) against the plain 4×4 reference (``hmm-reference``).

Every compiled kernel is checked against its numpy counterpart: the schedule,
the loads, one solve, and whole runs including their stops. The two paths
do the same arithmetic in a different order, so they agree to round-off;
the tolerances below are a few hundred ulps of each quantity's scale.
"""
import numpy as np
import pytest

import engines
from hmm_core import System
from hmm_core.problem.errors import SimulationError
from hmm_core.loads.common import BodyStates, LoadSwitches
from hmm_core.loads.schedule import Schedule, Stage

from conftest import ASYM, DATA, PAPER, SCEN, TREE

REL = 1e-12          # per-call agreement, relative to the largest entry of the quantity
TRAJ = 1e-11         # trajectory agreement, relative to each column's range

CASES = {
    "paper": (PAPER, DATA / "paper-all-loads.toml"),
    "asym": (ASYM, DATA / "asym-boom.toml"),
    "tree": (TREE, DATA / "tree-unfold.toml"),
}


@pytest.fixture(scope="module", params=list(CASES))
def system(request):
    return System.from_files(*CASES[request.param])


def random_inputs(system, count, seed):
    """Times over the whole run and base states around the stowed equilibrium, some far off."""
    rng = np.random.default_rng(seed)
    y0 = system.initial_base_state
    for _ in range(count):
        t = rng.uniform(0.0, system.scenario.t_end)
        d = rng.normal(size=6) * [0.5, 0.4, 0.3, 0.5, 0.5, 0.3]
        yield t, y0 + d


def random_states(system, count, seed):
    ref = engines.get_engine("hmm-reference", system)
    for t, y in random_inputs(system, count, seed):
        yield t, ref.body_states(t, y)


def test_schedule_kernel_matches_reference():
    """Quintic and cycloidal, overlapping stages on one joint, before, inside and after."""
    stages = [Stage(1, 0.0, 4.0, 1.2), Stage(2, 1.0, 3.0, -0.7), Stage(1, 2.0, 5.0, 0.4),
              Stage(3, 5.0, 5.5, 3.0)]
    for profile in ("quintic", "cycloidal"):
        s = Schedule(4, stages, profile)
        for t in np.concatenate((np.linspace(-1.0, 7.0, 801), [0.0, 1.0, 2.0, 3.0, 5.0, 5.5])):
            for a, b in zip(s(t), s.reference(t)):
                np.testing.assert_allclose(a, b, rtol=0.0, atol=1e-13 * max(1.0, np.abs(b).max()))


@pytest.mark.parametrize("switch", [None, "gravity", "hydrostatics", "damping", "waves", "wind"])
def test_loads_kernel_matches_reference(system, switch):
    """Hulls wholly under, partly under (every vertex pattern) and wholly above the water."""
    loads = system.loads if switch is None else system.loads.with_switches(**{switch: False})
    worst = 0.0
    for t, s in random_states(system, 300, seed=11):
        f1, m1 = loads.evaluate(t, s)
        f2, m2 = loads.evaluate_reference(t, s)
        scale = max(np.abs(f2).max(), 1.0)
        worst = max(worst, np.abs(f1 - f2).max() / scale, np.abs(m1 - m2).max() / max(np.abs(m2).max(), 1.0))
    assert worst <= REL


def test_loads_kernel_hull_cases():
    """A hull exactly on the line, wholly above and lifted in steps through the water line."""
    s = System.from_files(PAPER, DATA / "paper-all-loads.toml")
    n = s.model.n
    for dy in np.concatenate((np.linspace(-3.0, 3.0, 121), [-1.64, -0.88, 0.0, 1e-300])):
        st = BodyStates(origin=np.column_stack((np.zeros(n), np.full(n, dy))),
                        angle=np.zeros(n), com=np.zeros((n, 2)), com_vel=np.ones((n, 2)),
                        omega=np.ones(n))
        for t in (0.0, 1.3):
            f1, m1 = s.loads.evaluate(t, st)
            f2, m2 = s.loads.evaluate_reference(t, st)
            np.testing.assert_allclose(f1, f2, rtol=0.0, atol=REL * max(np.abs(f2).max(), 1.0))
            np.testing.assert_allclose(m1, m2, rtol=0.0, atol=REL * max(np.abs(m2).max(), 1.0))


def test_accelerations_match_reference(system):
    """One solve: base accelerations and joint torques, and the body states handed to the loads."""
    fast = engines.get_engine("hmm", system)
    ref = engines.get_engine("hmm-reference", system)
    assert fast.fused
    A, B, TA, TB = [], [], [], []
    for t, y in random_inputs(system, 400, seed=5):
        a1, t1 = fast.accelerations(t, y)
        a2, t2 = ref.accelerations(t, y)
        A.append(a1), B.append(a2), TA.append(t1), TB.append(t2)
        s1, s2 = fast.body_states(t, y), ref.body_states(t, y)
        for f in s1._fields:
            np.testing.assert_allclose(getattr(s1, f), getattr(s2, f), rtol=0.0, atol=1e-12)
    A, B, TA, TB = map(np.array, (A, B, TA, TB))
    for col in range(3):
        assert np.abs(A[:, col] - B[:, col]).max() <= REL * np.abs(B[:, col]).max()
    assert np.abs(TA - TB).max() <= REL * np.abs(TB).max()


def test_kept_answers_are_never_rewritten(system):
    """Each answer is a row of a pool of answers (engines.hmm.POOL_ROWS): over more than two
    pools, through the fast path (a float ``t``, a float64 array) and the checked one (an
    int ``t``, a list, a refused state in between), every kept answer still holds what its
    own call computed, has its shapes, and no two answers share memory."""
    from engines.hmm import POOL_ROWS
    fast = engines.get_engine("hmm", system)
    n = system.model.n
    inputs = list(random_inputs(system, 2 * POOL_ROWS + 7, seed=11))
    kept = []
    for k, (t, y) in enumerate(inputs):
        if k % 37 == 5:
            with pytest.raises(ValueError, match="base_state"):
                fast.accelerations(t, y[:5])
        if k % 3 == 1:
            answer = fast.accelerations(float(t), list(y))
        elif k % 3 == 2:
            answer = fast.accelerations(int(t), y)
            inputs[k] = (float(int(t)), y)
        else:
            answer = fast.accelerations(float(t), np.array(y))
        kept.append(answer)
    ref = engines.get_engine("hmm-reference", system)
    for (t, y), (acc, tau) in zip(inputs, kept):
        assert acc.shape == (3,) and tau.shape == (n - 1,)
        a2, t2 = ref.accelerations(t, y)
        assert np.abs(acc - a2).max() <= REL * max(np.abs(a2).max(), 1.0)
        if n > 1:
            assert np.abs(tau - t2).max() <= REL * max(np.abs(t2).max(), 1.0)
    for (a1, t1), (a2, t2) in zip(kept, kept[1:]):
        assert not np.shares_memory(a1, a2) and not np.shares_memory(t1, t2)
        assert not np.shares_memory(a1, t1)


def test_custom_loads_are_honoured(system):
    """A loads object that is not the built-in one is called (split mode), not bypassed."""
    class Extra:
        def __init__(self, inner):
            self.inner = inner
            self.calls = 0

        def evaluate(self, t, s):
            self.calls += 1
            f, m = self.inner.evaluate(t, s)
            m = m.copy()
            m[0] += 1.0e5
            return f, m

        def __getattr__(self, name):
            return getattr(self.inner, name)

    custom = System.__new__(System)
    custom.__dict__.update(system.__dict__)
    custom.loads = Extra(system.loads)
    fast = engines.get_engine("hmm", custom)
    ref = engines.get_engine("hmm-reference", custom)
    assert not fast.fused
    plain = engines.get_engine("hmm", system)
    for t, y in random_inputs(system, 20, seed=2):
        a1, t1 = fast.accelerations(t, y)
        a2, t2 = ref.accelerations(t, y)
        np.testing.assert_allclose(a1, a2, rtol=0.0, atol=REL * np.abs(a2).max())
        np.testing.assert_allclose(t1, t2, rtol=0.0, atol=REL * np.abs(t2).max())
        assert abs(a1[2] - plain.accelerations(t, y)[0][2]) > 1e-3   # the extra torque acts
    assert custom.loads.calls == 40


@pytest.mark.parametrize("scenario", [DATA / "traj-waves.toml", DATA / "traj-fluct.toml",
                                      pytest.param(SCEN / "static-sync-15.toml",
                                                   marks=pytest.mark.slow)])   # 15 s: ~10 s
def test_compiled_run_matches_common_rk4(scenario):
    """The compiled RK4 loop gives the rows of the common RK4 on the reference solver."""
    s = System.from_files(PAPER, scenario)
    if s.scenario.t_end > 20.0:
        s = s.with_scenario(t_end=20.0)
    a = engines.simulate(s, "hmm")
    b = engines.simulate(s, "hmm-reference")
    assert list(a.columns) == list(b.columns) and len(a) == len(b) == s.scenario.n_rows
    for c in a.columns:
        scale = max(np.ptp(b[c].to_numpy()), 1e-300)
        assert np.abs(a[c] - b[c]).max() <= TRAJ * scale, c


def test_compiled_run_stops_like_common_rk4():
    """Capsize: the same quantity, time, message and partial rows as the common RK4."""
    s = System.from_files(PAPER, DATA / "capsize.toml")
    errs = {}
    for name in ("hmm", "hmm-reference"):
        with pytest.raises(SimulationError) as info:
            engines.run(s, name)
        errs[name] = info.value
    a, b = errs["hmm"], errs["hmm-reference"]
    assert a.quantity == b.quantity == "roll"
    assert a.time == b.time and str(a).split("(")[0] == str(b).split("(")[0]
    assert len(a.partial) == len(b.partial) > 0
    np.testing.assert_allclose(np.array(a.partial.base), np.array(b.partial.base), rtol=0, atol=1e-9)


def test_compiled_run_reports_progress():
    s = System.from_files(PAPER, DATA / "traj-static.toml")
    seen = []
    engines.get_engine("hmm", s).simulate(progress=seen.append)
    assert seen[-1] == pytest.approx(1.0, abs=1e-12) and len(seen) >= 10
    assert all(b >= a for a, b in zip(seen, seen[1:]))


def test_load_switches_reach_the_kernel():
    """Gravity off alone: the stowed equilibrium is lost upwards (buoyancy only)."""
    s = System(System.from_files(PAPER, DATA / "still.toml").model,
               System.from_files(PAPER, DATA / "still.toml").scenario,
               LoadSwitches(gravity=False))
    a, _ = engines.get_engine("hmm", s).accelerations(0.0, s.initial_base_state)
    a_ref, _ = engines.get_engine("hmm-reference", s).accelerations(0.0, s.initial_base_state)
    assert a[1] == pytest.approx(s.model.environment.g, rel=1e-9)
    np.testing.assert_allclose(a, a_ref, rtol=0, atol=1e-12 * np.abs(a_ref).max())


def test_single_step_matches_common_rk4(system):
    """``hmm``'s compiled step and ``mujoco-native``'s mj_step against rk4_step on the reference."""
    from hmm_core.reference.integrate import rk4_step

    ref = engines.get_engine("hmm-reference", system)
    fast = engines.get_engine("hmm", system)
    native = engines.get_engine("mujoco-native", system)

    def f(t, y):
        a, _ = ref.accelerations(t, y)
        return np.concatenate((y[3:], a))

    h = system.scenario.dt
    for t, y in random_inputs(system, 20, seed=9):
        y1 = rk4_step(f, t, y, h)
        scale = np.abs(y1 - y).max()
        np.testing.assert_allclose(fast.step(t, y, h), y1, rtol=0, atol=1e-12 * max(scale, 1.0))
        # MuJoCo integrates the joints too within the step (seen: 5e-11 of the step)
        np.testing.assert_allclose(native.step(t, y, h), y1, rtol=0, atol=1e-9 * scale)
