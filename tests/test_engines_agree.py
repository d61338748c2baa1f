"""All engines against the homogeneous-matrix solver: trajectories, equilibrium, conservation."""
import numpy as np
import pytest

import engines
from hmm_core import System
from hmm_core.hydrostatics import solve_equilibrium

from conftest import DATA, PAPER
from validation.agreement import TOLERANCE, tier

#: tolerance of each engine against hmm, as a fraction of each signal's range
TOL = {e: TOLERANCE[tier("hmm", e)] for e in ("pinocchio", "mujoco", "mujoco-native")}
CASES = ["traj-static", "traj-waves", "traj-wind", "traj-fluct"]


@pytest.fixture(scope="module")
def reference():
    out = {}
    for c in CASES:
        s = System.from_files(PAPER, DATA / f"{c}.toml")
        out[c] = (s, engines.simulate(s, "hmm"))
    return out


@pytest.mark.parametrize("engine", list(TOL))
@pytest.mark.parametrize("case", CASES)
def test_trajectories_agree_with_hmm(reference, case, engine):
    s, ref = reference[case]
    got = engines.simulate(s, engine)
    assert list(got.columns) == list(ref.columns) and len(got) == len(ref)
    for col in ref.columns:
        r = ref[col].to_numpy()
        span = np.ptp(r)
        d = np.max(np.abs(got[col].to_numpy() - r))
        if span == 0.0:
            assert d <= 1e-12, col
        else:
            assert d <= TOL[engine] * span, (col, d / span)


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
    hmm = engines.get_engine("hmm", s).solver
    m = np.array([b.mass for b in s.model.bodies])
    gx = []
    for t, b in zip(res.t, res.base):
        st = hmm.kinematics(t, b)[3]
        gx.append(m @ st.com[:, 0] / m.sum())
    assert np.ptp(np.array(res.base_com)[:, 0]) > 0.1
    assert np.max(np.abs(np.array(gx) - gx[0])) <= 1e-9
