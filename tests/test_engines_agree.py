"""All engines against the homogeneous-matrix solver: trajectories, equilibrium, conservation."""
import itertools

import numpy as np
import pytest

import engines
from hmm_core import System
from hmm_core.hydrostatics import solve_equilibrium

from conftest import DATA, PAPER
from validation.agreement import TOLERANCE, compare_frames, tier

ENGINES = ["hmm", "hmm-reference", "pinocchio", "mujoco", "mujoco-native"]
PAIRS = list(itertools.combinations(ENGINES, 2))
CASES = ["traj-static", "traj-waves", "traj-wind", "traj-fluct"]


@pytest.fixture(scope="module")
def tables():
    out = {}
    for c in CASES:
        s = System.from_files(PAPER, DATA / f"{c}.toml")
        out[c] = {e: engines.simulate(s, e) for e in ENGINES}
    return out


@pytest.mark.parametrize("pair", PAIRS, ids=["~".join(p) for p in PAIRS])
@pytest.mark.parametrize("case", CASES)
def test_trajectories_agree(tables, case, pair):
    """Every engine pair, every quantity, within its tier's tolerance (the report's rule)."""
    a, b = (tables[case][e] for e in pair)
    assert list(a.columns) == list(b.columns) and len(a) == len(b)
    tol = TOLERANCE[tier(*pair)]
    for q, m in compare_frames(a, b).items():
        assert m["rel_range"] <= tol, (q, m)
    # the columns the report does not rate are identical: time, prescribed angles, wind
    for col in ["t", "q2", "q3", "q4", "wind_speed"]:
        assert np.max(np.abs(a[col] - b[col])) <= 1e-12, col


@pytest.mark.parametrize("engine", ["hmm", "pinocchio", "mujoco"])
def test_engine_holds_stowed_equilibrium(engine):
    s = System.from_files(PAPER, DATA / "still.toml")
    eq = solve_equilibrium(s.model)
    assert eq.draft == pytest.approx(0.9097, abs=1e-4) and eq.GM == pytest.approx(0.2728, abs=1e-4)
    acc, tau = engines.get_engine(engine, s).accelerations(0.0, s.initial_base_state)
    assert np.max(np.abs(acc)) <= 1e-9
    f = engines.simulate(s.with_scenario(t_end=2.0), engine)
    assert f[["sway", "heave", "roll"]].abs().to_numpy().max() <= 1e-9


@pytest.mark.parametrize("engine", ["pinocchio", "mujoco", "mujoco-native"])
def test_engine_keeps_horizontal_com_in_still_water(engine):
    """c_x = 0, no wind: the horizontal COM stays fixed (1e-9 m; dt = 0.00125 s for this fast T = 4 s case)."""
    s = System.from_files(PAPER, DATA / "traj-static.toml").with_scenario(dt=0.00125)
    res = engines.run(s, engine)
    hmm = engines.get_engine("hmm", s)
    m = np.array([b.mass for b in s.model.bodies])
    gx = []
    for t, b in zip(res.t, res.base):
        st = hmm.body_states(t, b)
        gx.append(m @ st.com[:, 0] / m.sum())
    assert np.ptp(np.array(res.base_com)[:, 0]) > 0.1
    assert np.max(np.abs(np.array(gx) - gx[0])) <= 1e-9
