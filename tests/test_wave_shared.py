"""The reading ``waves.excitation = "eq25-shared"``: Eq. 25's torque shared by the bodies.

The paper writes the wave load as ``Φ_FWA_i`` (i = 1…4) on every body, but gives one torque,
``M_b = D g GM α0 cos(2π t / τ)`` with D the whole system's mass (Eq. 25). The default puts
all of it on the base; this reading gives body i the share ``m_i / D`` of it. Two facts
follow from the equations, independently of any engine:

* the base does not feel the difference: with the joints prescribed, Eq. 23 takes the sum
  of the bodies' wrenches about the world origin (Eq. 26), and a couple is the same about
  every point, so the base accelerations are the same to round-off;
* joint j carries the couple on the bodies beyond it: ``Δτ_j = −(Σ_{k beyond j} m_k / D) M_b``.
  On the paper's system (Table 2: base 2.7e4 kg, decks 2 and 4 6.5e3 kg each, joint part 3
  massless; D = 4.0e4 kg) every joint has 6.5e3 kg beyond it (deck2 beyond joint 2; the
  massless link3 and deck4 beyond joint 3; deck4 beyond joint 4), so each joint torque
  changes by −6500 / 40000 = −0.1625 of M_b.
"""
import numpy as np
import pytest

import engines
from hmm_core import System
from hmm_core.problem.errors import InputError
from hmm_core.problem.shipped import resolve_scenario
from validation import PAPER_MODEL

ENGINES = ["hmm-reference", "hmm", "pinocchio", "mujoco", "drake"]
SHARE_BEYOND_EACH_JOINT = 6500.0 / 40000.0          # Table 2 of the paper, by hand


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    d = tmp_path_factory.mktemp("shared")
    text = resolve_scenario("waves-T15-tau4-H0.6").read_text(encoding="utf-8")
    assert "[waves]\n" in text and "excitation" not in text
    (d / "on-base.toml").write_text(text)
    (d / "shared.toml").write_text(text.replace("[waves]\n",
                                                '[waves]\nexcitation = "eq25-shared"\n'))
    return (System.from_files(PAPER_MODEL, d / "on-base.toml"),
            System.from_files(PAPER_MODEL, d / "shared.toml"), d)


@pytest.mark.parametrize("name", ENGINES)
def test_shared_wave_torque_moves_only_the_joint_torques(pair, name):
    base, shared, _ = pair
    assert shared.loads.wave_shared and not base.loads.wave_shared
    a, b = engines.get_engine(name, base), engines.get_engine(name, shared)
    rng = np.random.default_rng(7)
    for t in (0.0, 1.3, 3.7, 9.1):
        y = base.initial_base_state + rng.normal(0.0, [0.1, 0.02, 0.05, 0.1, 0.1, 0.05])
        acc0, tq0 = a.accelerations(t, y)
        acc1, tq1 = b.accelerations(t, y)
        mb = base.loads.wave_torque(t)
        assert abs(mb) > 1e3 or t == 9.1                       # the torque is there
        np.testing.assert_allclose(acc1, acc0, rtol=0, atol=1e-12 * (1.0 + np.abs(acc0).max()))
        np.testing.assert_allclose(tq1 - tq0, -SHARE_BEYOND_EACH_JOINT * mb * np.ones(3),
                                   rtol=0, atol=1e-9 * (abs(mb) + np.abs(tq0).max()))


def test_shared_wave_torque_sums_to_eq25_in_the_loads(pair):
    # the bodies' torques add up to M_b: 27000/40000, 6500/40000, 0, 6500/40000 of it
    base, shared, _ = pair
    t = 1.3
    states = engines.get_engine("hmm-reference", base).body_states(t, base.initial_base_state)
    _, tq0 = base.loads.evaluate(t, states)
    _, tq1 = shared.loads.evaluate(t, states)
    mb = base.loads.wave_torque(t)
    expected = tq0 + mb * (np.array([27000.0, 6500.0, 0.0, 6500.0]) / 40000.0
                           - np.array([1.0, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(tq1, expected, rtol=0, atol=1e-9 * abs(mb))


def test_a_misspelt_excitation_names_the_three_choices(pair):
    _, _, d = pair
    p = d / "bad.toml"
    p.write_text((d / "shared.toml").read_text().replace('"eq25-shared"', '"eq25shared"'))
    with pytest.raises(InputError, match=r"waves\.excitation.*'eq25', 'eq25-shared', 'bem'"):
        System.from_files(PAPER_MODEL, p)
