"""Stowed equilibrium, draft, GM (docs/model.md §2, §5.4, §7) and hydrostatics on random poses."""
import numpy as np
import pytest

from conftest import ASYM, PAPER, TREE
from hmm_core.problem.geometry import area_centroid, clip_above, clip_below, transform
from hmm_core.loads.hydrostatics import net_static_load, solve_equilibrium, static_states
from hmm_core.loads.common import BodyStates, Loads, LoadSwitches
from hmm_core.problem.model import load_model


def test_paper_draft_gm_mass_roll():
    m = load_model(PAPER)
    eq = solve_equilibrium(m)
    assert m.total_mass == pytest.approx(40000.0, abs=1e-9)
    assert eq.draft == pytest.approx(0.9097, abs=1e-4)          # docs/model.md §2
    assert eq.GM == pytest.approx(0.2728, abs=1e-4)             # docs/model.md §2
    assert abs(eq.theta) < 1e-12                                 # symmetric: upright
    # closed form for a box: draft = m / (rho L B)
    assert eq.draft == pytest.approx(40000.0 / (1025.0 * 13.0 * 3.3), rel=1e-12)


@pytest.mark.parametrize("path", [ASYM, TREE])
def test_heeled_equilibrium_balances(path):
    m = load_model(path)
    eq = solve_equilibrium(m)
    W = m.total_mass * m.environment.g
    span = 5.0  # m, a length of the size of these hulls
    fy, mz, fx = net_static_load(m, (0.0, eq.y, eq.theta))
    assert abs(eq.theta) > 0.01                  # these models really heel
    assert abs(fy) <= 1e-9 * W
    assert abs(mz) <= 1e-9 * W * span
    assert fx == 0.0
    # at equilibrium the centre of buoyancy lies on the vertical through G
    s = static_states(m, (0.0, eq.y, eq.theta))
    masses = np.array([b.mass for b in m.bodies])
    x_G = masses @ s.com[:, 0] / masses.sum()
    vol, mx = 0.0, 0.0
    for b in m.bodies:
        if b.hull is not None:
            sub = clip_below(transform(b.hull, s.origin[b.index], s.angle[b.index]))
            if len(sub):
                a, c = area_centroid(sub)
                vol += b.length * a
                mx += b.length * a * c[0]
    assert abs(mx / vol - x_G) <= 1e-9 * span


def test_random_poses_buoyancy_equals_rho_g_L_clipped_area():
    m = load_model(PAPER)
    loads = Loads(m, switches=LoadSwitches(gravity=False, damping=False, waves=False, wind=False))
    rng = np.random.default_rng(7)
    env = m.environment
    for _ in range(300):
        pose = (rng.uniform(-3, 3), rng.uniform(-4.0, 1.0), rng.uniform(-np.pi, np.pi))
        q = np.concatenate(([0.0], rng.uniform(-np.pi, np.pi, m.n - 1)))
        s = static_states(m, pose, q)
        f, tau = loads.evaluate(0.0, s)
        for b in m.bodies:
            if b.hull is None:
                assert f[b.index, 1] == 0.0
                continue
            world = transform(b.hull, s.origin[b.index], s.angle[b.index])
            below, above = clip_below(world), clip_above(world)
            a_b = area_centroid(below)[0] if len(below) else 0.0
            a_a, c_a = area_centroid(above) if len(above) else (0.0, np.zeros(2))
            a_h, c_h = area_centroid(world)
            assert -1e-12 <= a_b <= b.hull_area * (1 + 1e-12)
            # the two clipped parts make up the hull: areas and first moments
            assert a_b + a_a == pytest.approx(a_h, rel=1e-12, abs=1e-12)
            assert f[b.index, 1] == pytest.approx(env.rho_water * env.g * b.length * a_b,
                                                  rel=1e-12, abs=1e-9)
            if a_b > 1e-9:
                c_b = area_centroid(below)[1]
                assert np.allclose(a_b * c_b + a_a * c_a, a_h * c_h, atol=1e-9)
                # torque about the COM of a vertical force at c_b
                assert tau[b.index] == pytest.approx((c_b[0] - s.com[b.index, 0]) * f[b.index, 1],
                                                     rel=1e-12, abs=1e-6)


def test_full_immersion_gives_hull_centroid():
    m = load_model(PAPER)
    b = m.bodies[0]
    for ang in np.linspace(-3, 3, 13):
        world = transform(b.hull, (0.3, -10.0), ang)
        sub = clip_below(world)
        a, c = area_centroid(sub)
        a_h, c_h = area_centroid(world)
        assert a == pytest.approx(b.hull_area, rel=1e-13)
        assert np.allclose(c, c_h, atol=1e-12)


def test_clip_of_tilted_square_closed_form():
    # unit square turned 45 deg with its centre on the line: exactly half submerged,
    # the submerged triangle's centroid 1/(3 sqrt 2) below the line.
    sq = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
    w = transform(sq, (0.0, 0.0), np.pi / 4)
    a, c = area_centroid(clip_below(w))
    assert a == pytest.approx(0.5, rel=1e-14)
    assert c[1] == pytest.approx(-np.sqrt(2) / 6, rel=1e-12)
    assert c[0] == pytest.approx(0.0, abs=1e-14)


def test_cannot_float_is_clear_error(tmp_path):
    from hmm_core.problem.errors import InputError
    text = PAPER.read_text().replace("mass = 27000.0", "mass = 270000.0")
    p = tmp_path / "heavy.toml"
    p.write_text(text)
    with pytest.raises(InputError, match="can float"):
        solve_equilibrium(load_model(p))
