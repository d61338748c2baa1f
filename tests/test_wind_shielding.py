"""The reading ``wind.shielding = true``: Eq. 27's area as the system's silhouette.

Each hull's exposed height ``[max(y_min, 0), y_max]`` is reduced by the union of the heights
of the hulls upwind of it (upwind: the smaller centre of the x range when the wind blows
towards +x); the force acts at the centroid height of what is left. Three hulls, by hand
(P = 0.625 · 1.225 kg/m³ · (10 m/s)² = 76.5625 Pa, L = 10 m each), at the states below:

* ``base`` x ∈ [−1, 1], exposed y ∈ [0, 0.5];
* ``deck`` x ∈ [1.5, 3.5] (centre 2.5), exposed [0, 0.7], COM at y = 0.2;
* ``mast`` x ∈ [−3.2, −2.8] (centre −3), exposed [0.6, 0.9], COM at y = 0.75.

Wind towards +x: the mast is upwind of both, the base of the deck. The base keeps [0, 0.5]
(the mast's [0.6, 0.9] does not overlap it): F = 76.5625 · 10 · 0.5 = 382.8125 N at y = 0.25;
the deck keeps [0.5, 0.6] (a gap between the base's top and the mast's bottom): F = 76.5625
N at y = 0.55, torque −(0.55 − 0.2) · 76.5625 = −26.796875 N·m about its COM; the mast is
unshielded: 229.6875 N at 0.75, no torque. Towards −x the deck is upwind of all: the base
is covered entirely (F = 0) and the mast keeps [0.7, 0.9]: −153.125 N at y = 0.8, torque
−(0.8 − 0.75) · (−153.125) = +7.65625 N·m.
"""
import numpy as np
import pytest

import engines
from hmm_core import System
from hmm_core.loads.common import BodyStates, exposed_height

MODEL = """
[environment]
g = 9.81
rho_water = 1025.0
rho_air = 1.225

[[body]]
name = "base"
mass = 8000.0
com = [0.0, 0.0]
inertia = 4000.0
hull = [[-1.0, -0.5], [1.0, -0.5], [1.0, 0.5], [-1.0, 0.5]]
length = 10.0

[[body]]
name = "deck"
parent = "base"
hinge = [2.5, 0.2]
mass = 100.0
com = [0.0, 0.0]
inertia = 50.0
hull = [[-1.0, -0.5], [1.0, -0.5], [1.0, 0.5], [-1.0, 0.5]]
length = 10.0

[[body]]
name = "mast"
parent = "base"
hinge = [-3.0, 0.75]
mass = 10.0
com = [0.0, 0.0]
inertia = 1.0
hull = [[-0.2, -0.15], [0.2, -0.15], [0.2, 0.15], [-0.2, 0.15]]
length = 10.0
"""


def _scenario(speed, shielding):
    return (f'name = "shield"\nt_end = 1.0\n[wind]\nmean_speed = {speed}\n'
            f'shielding = {"true" if shielding else "false"}\n')


#: the body states of the docstring: frames at the hinges, no rotation, at rest
STATES = BodyStates(origin=np.array([[0.0, 0.0], [2.5, 0.2], [-3.0, 0.75]]),
                    angle=np.zeros(3), com=np.array([[0.0, 0.0], [2.5, 0.2], [-3.0, 0.75]]),
                    com_vel=np.zeros((3, 2)), omega=np.zeros(3))


@pytest.fixture(scope="module")
def systems(tmp_path_factory):
    d = tmp_path_factory.mktemp("shield")
    (d / "m.toml").write_text(MODEL)
    out = {}
    for speed in (10.0, -10.0):
        for on in (True, False):
            p = d / f"s{speed}{on}.toml"
            p.write_text(_scenario(speed, on))
            out[speed, on] = System.from_files(d / "m.toml", p)
    return out


def _wind(system):
    """The wind's part of the loads at STATES: with the wind minus without."""
    f, t = system.loads.evaluate(0.0, STATES)
    f0, t0 = system.loads.with_switches(wind=False).evaluate(0.0, STATES)
    r, rt = system.loads.evaluate_reference(0.0, STATES)
    r0, rt0 = system.loads.with_switches(wind=False).evaluate_reference(0.0, STATES)
    return (f - f0)[:, 0], t - t0, (r - r0)[:, 0], rt - rt0


@pytest.mark.parametrize("speed, fx, tq", [
    (10.0, [382.8125, 76.5625, 229.6875], [-95.703125, -26.796875, 0.0]),
    (-10.0, [0.0, -535.9375, -153.125], [0.0, 80.390625, 7.65625])])
def test_silhouette_by_hand(systems, speed, fx, tq):
    s = systems[speed, True]
    assert s.loads.wind_shielding
    for got_f, got_t in (_wind(s)[:2], _wind(s)[2:]):          # compiled, then plain
        np.testing.assert_allclose(got_f, fx, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(got_t, tq, rtol=1e-12, atol=1e-9)


def test_without_shielding_each_hull_has_its_own_height(systems):
    # deck [0, 0.7]: 535.9375 N at 0.35 (−0.15 · F about its COM); base [0, 0.5]; mast [0.6, 0.9]
    fx, tq, rf, rt = _wind(systems[10.0, False])
    np.testing.assert_allclose(fx, [382.8125, 535.9375, 229.6875], rtol=1e-12)
    np.testing.assert_allclose(tq, [-95.703125, -80.390625, 0.0], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(rf, fx, rtol=1e-12)
    np.testing.assert_allclose(rt, tq, rtol=1e-12, atol=1e-9)


def test_exposed_height_by_hand():
    assert exposed_height(0.0, 0.7, [(0.0, 0.5), (0.6, 0.9)]) == pytest.approx((0.1, 0.55))
    assert exposed_height(0.0, 0.5, [(-1.0, 2.0)]) == (0.0, 0.25)
    assert exposed_height(0.0, 1.0, []) == (1.0, 0.5)
    # [0, 1] less [0.2, 0.5] (two overlapping covers): [0, 0.2] and [0.5, 1], 0.7 m at
    # (0.2 · 0.1 + 0.5 · 0.75) / 0.7 = 0.395 / 0.7
    assert exposed_height(0.0, 1.0, [(0.2, 0.4), (0.3, 0.5)]) == pytest.approx((0.7, 0.395 / 0.7))


@pytest.mark.parametrize("name", ["hmm", "pinocchio", "mujoco", "drake"])
def test_every_engine_gives_the_reference_answer(systems, name):
    s = systems[10.0, True]
    ref = engines.get_engine("hmm-reference", s)
    e = engines.get_engine(name, s)
    y = s.initial_base_state + np.array([0.05, 0.02, 0.03, 0.1, -0.1, 0.05])
    a0, t0 = ref.accelerations(0.3, y)
    a1, t1 = e.accelerations(0.3, y)
    np.testing.assert_allclose(a1, a0, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(t1, t0, rtol=1e-10, atol=1e-8)
