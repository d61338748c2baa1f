"""Corner cases of the model tree that must work in every engine, read from files.

* one floating body, no joints (the table has no M or q columns);
* three massless links in a row carrying one deck (in MuJoCo one body with four
  hinges: its hinge block is singular without the armature the generator adds);
* a massless hub with three children, one of them a massless leaf that carries
  a submerged hull (a float with neither mass nor inertia);
* a held-out 5-body model listed parent-first but not depth-first (Pinocchio's
  CRBA was silently wrong on it before its model was built depth-first).

Each: per call at random states and times, every pair of engines to 1e-12
(relative to the largest entry); the whole run of every engine within the
report's tiers; the output columns follow the file's numbering. And the
regression cases the random-model tests found, as plain tests.
"""
from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest

import engines
from hmm_core import System
from hmm_core.problem.errors import InputError
from hmm_core.problem.model import MIN_MASS, Body, Environment, Model
from hmm_core.problem.scenario import load_scenario_data
from validation.reporting.agreement import TOLERANCE, compare_frames, tier

from conftest import DATA

MODELS = DATA / "models"
CASES = {
    "single": ("single_body", "corner-single"),
    "chain": ("massless_chain", "corner-chain"),
    "hub": ("massless_hub", "corner-hub"),
    "heldout": ("heldout_5body", "corner-heldout"),
}
PER_CALL_ENGINES = ["hmm", "hmm-reference", "pinocchio", "mujoco", "drake"]
ALL_ENGINES = PER_CALL_ENGINES + ["mujoco-native", "drake-native"]


def _system(case):
    m, s = CASES[case]
    return System.from_files(MODELS / f"{m}.toml", DATA / f"{s}.toml")


def _rel(a, b, floor):
    if a.size == 0:
        return 0.0
    return float(np.max(np.abs(a - b))) / max(float(np.max(np.abs(a))), floor)


@pytest.fixture(scope="module", params=[pytest.param(c, marks=pytest.mark.slow)
                                        if c == "heldout" else c for c in CASES])
def case(request):
    s = _system(request.param)
    frames = {e: engines.simulate(s, e) for e in ALL_ENGINES}
    return request.param, s, frames


def test_per_call_every_pair(case):
    name, s, _ = case
    built = {e: engines.get_engine(e, s) for e in PER_CALL_ENGINES}
    rng = np.random.default_rng(11)
    for _ in range(20):
        t = float(rng.uniform(0.0, s.scenario.t_end))
        y = s.initial_base_state + np.r_[rng.normal(0.0, [0.3, 0.1, 0.1]),
                                         rng.normal(0.0, [0.3, 0.2, 0.1])]
        got = {e: eng.accelerations(t, y) for e, eng in built.items()}
        assert np.max(np.abs(got["hmm"][0])) > 1e-3                 # not a trivial state
        for x, z in itertools.combinations(PER_CALL_ENGINES, 2):
            assert _rel(got[x][0], got[z][0], 1e-9) <= 1e-12, (name, x, z, t)
            assert _rel(got[x][1], got[z][1], 1e-6) <= 1e-12, (name, x, z, t)


def test_runs_agree_within_tiers(case):
    name, s, frames = case
    n = s.model.n
    expected = (["t", "sway", "heave", "roll"] + [f"M{i}" for i in range(2, n + 1)]
                + [f"q{i}" for i in range(2, n + 1)] + ["wind_speed"])
    for e, f in frames.items():
        assert list(f.columns) == expected, e
        assert len(f) == s.scenario.n_rows
    for x, z in itertools.combinations(ALL_ENGINES, 2):
        tol = TOLERANCE[tier(x, z)]
        for q, m in compare_frames(frames[x], frames[z]).items():
            assert m["rel_range"] <= tol, (name, x, z, q, m)
    # something happened: the base moved and (with joints) the joints turned
    f = frames["hmm"]
    assert np.ptp(f["roll"]) > 1.0 and np.ptp(f["sway"]) > 0.05


def test_single_body_has_no_joint_columns():
    s = _system("single")
    f = engines.simulate(s, "hmm")
    assert not [c for c in f.columns if c[0] in "Mq"]
    a, tq = engines.get_engine("pinocchio", s).accelerations(1.0, s.initial_base_state)
    assert a.shape == (3,) and tq.shape == (0,)


def test_output_numbering_follows_the_file():
    """The held-out file lists flap5 fifth: its torque is M5 and its angle q5 in every engine,
    and q5 reaches the flap's −150° stage, q2 deck2's +180°."""
    s = _system("heldout")
    for e in ("hmm", "pinocchio", "mujoco"):
        f = engines.simulate(s.with_scenario(t_end=4.0), e)
        assert f["q5"].iloc[-1] == pytest.approx(-150.0, abs=1e-9)
        assert f["q2"].iloc[-1] == pytest.approx(180.0, abs=1e-9)
        assert f["q3"].iloc[-1] == pytest.approx(-90.0, abs=1e-9)


# ------------------------------------------------------------------ shrunk random-model failures


def _bodies(*rows):
    out = []
    for i, r in enumerate(rows):
        d = dict(hull=None, length=0.0, damping=np.zeros(3), index=i)
        d.update(r)
        out.append(Body(**d))
    return tuple(out)


BASE = dict(name="base", parent=-1, hinge=[0.0, 0.0], mass=6726.5625, com=[0.0, 0.25],
            inertia=5605.46875, hull=[[-1.5, 0.0], [1.5, 0.0], [1.5, 1.0], [-1.5, 1.0]],
            length=5.0)
SCEN = {"name": "regression", "t_end": 0.5, "waves": {"height": 1.0, "period": 2.0},
        "wind": {"mean_speed": 5.0, "fluctuating": {"v10": 10.0, "order": 2, "seed": 0}}}


def _per_call_spread(model, t=0.0, dy=-0.5):
    s = System(model, load_scenario_data(SCEN, model, "regression"))
    y = s.initial_base_state + np.array([0.0, dy, 0.0, 0.0, 0.0, 0.0])
    got = {e: engines.get_engine(e, s).accelerations(t, y) for e in PER_CALL_ENGINES}
    worst = 0.0
    for x, z in itertools.combinations(PER_CALL_ENGINES, 2):
        worst = max(worst, _rel(got[x][0], got[z][0], 1e-9), _rel(got[x][1], got[z][1], 1e-6))
    return worst, got


def test_point_mass_a_hair_off_its_hinge():
    """A point mass whose COM is 1e-8 m from its hinge: MuJoCo's compiler took the COM for the
    frame origin ("same frame") and lost its moment (1e-9 relative in the base acceleration,
    the joint torque 2.6e-5 N·m became 0). The engine clears ``body_sameframe``."""
    model = Model(_bodies(BASE,
                          dict(name="b1", parent=0, hinge=[0.0, 1.0], mass=480.46875,
                               com=[0.0, 0.0], inertia=480.46875),
                          dict(name="b2", parent=0, hinge=[0.0, 1.0], mass=480.46875,
                               com=[0.0, 1e-8], inertia=0.0),
                          dict(name="b3", parent=1, hinge=[0.0, 0.0], mass=0.0, com=[0.0, 0.0],
                               inertia=0.0)), Environment(), "regression")
    worst, got = _per_call_spread(model)
    assert worst <= 1e-12
    assert got["mujoco"][1][1] == pytest.approx(got["hmm"][1][1], rel=1e-6)
    assert abs(got["hmm"][1][1]) > 1e-5                       # the moment of the 1e-8 m offset


def test_tiny_inertia_is_represented_exactly():
    """A body with mass but an inertia far below MuJoCo's minimum (1e-20 kg m²): MuJoCo gets
    POINT_MASS_EPS · mass and the engine subtracts the difference."""
    model = Model(_bodies(BASE, dict(name="b1", parent=0, hinge=[0.5, 1.0], mass=300.0,
                                     com=[0.4, 0.1], inertia=1e-20)), Environment(), "regression")
    worst, _ = _per_call_spread(model, t=0.2, dy=0.05)
    assert worst <= 1e-12


@pytest.mark.parametrize("mass", [1e-304, 0.5 * MIN_MASS])
def test_tiny_mass_is_an_input_error(mass):
    """A positive mass below MIN_MASS is a data error (found as 1.7e-304 kg, which MuJoCo
    rejects with "mass and inertia of moving bodies must be larger than mjMINVAL")."""
    with pytest.raises(InputError, match=r"body\[1\]\.mass.*massless link"):
        Model(_bodies(BASE, dict(name="b1", parent=0, hinge=[0.0, 1.0], mass=mass,
                                 com=[0.0, 0.0], inertia=mass)), Environment(), "regression")


def test_model_checks_apply_to_models_built_in_code():
    """The tree is validated however the model is made: a parent listed after its child."""
    good = Model(_bodies(BASE, dict(name="b1", parent=0, hinge=[0.5, 1.0], mass=300.0,
                                    com=[0.4, 0.1], inertia=20.0)), Environment(), "in code")
    bodies = list(good.bodies)
    with pytest.raises(InputError, match=r"body\[1\]\.parent.*earlier"):
        replace(good, bodies=(bodies[0], replace(bodies[1], parent=1)))
    with pytest.raises(InputError, match=r"body\[0\]\.mass.*floating base"):
        replace(good, bodies=(replace(bodies[0], mass=0.0, inertia=0.0), bodies[1]))
    with pytest.raises(InputError, match=r"body\[1\]\.index"):
        replace(good, bodies=(bodies[0], replace(bodies[1], index=4)))
    with pytest.raises(InputError, match=r"body\[1\]\.name"):
        replace(good, bodies=(bodies[0], replace(bodies[1], name="base:x")))


def test_relisting_keeps_the_physics():
    """The held-out model relisted depth-first: the same answers after mapping the joints."""
    s = _system("heldout")
    order = list(s.model.depth_first)
    assert order != list(range(s.model.n))
    other_model = s.model.relisted(order)
    assert other_model.is_depth_first
    from hmm_core.problem.scenario import load_scenario
    other = System(other_model, load_scenario(DATA / "corner-heldout.toml", other_model))
    t, y = 2.3, s.initial_base_state + np.array([0.1, 0.05, 0.05, 0.2, -0.1, 0.1])
    for e in PER_CALL_ENGINES:
        a1, t1 = engines.get_engine(e, s).accelerations(t, y)
        a2, t2 = engines.get_engine(e, other).accelerations(t, y)
        mapped = np.empty_like(t1)
        mapped[np.array(order[1:]) - 1] = t2
        assert _rel(a1, a2, 1e-9) <= 1e-12 and _rel(t1, mapped, 1e-6) <= 1e-12, e


# --- hulls of many vertices (the polygon checks are compiled O(k²) with a stated limit) ------

def _edge_points(count: int) -> list:
    """The paper's base rectangle with ``count`` vertices, evenly along its four edges."""
    corners = np.array([[-1.65, 0.0], [1.65, 0.0], [1.65, 1.64], [-1.65, 1.64]])
    per = count // 4
    pts = []
    for a, b in zip(corners, np.roll(corners, -1, axis=0)):
        pts += [a + (b - a) * i / per for i in range(per)]
    return pts


def _big_hull_model(tmp_path, count: int):
    from conftest import PAPER

    src = PAPER.read_text(encoding="utf-8")
    square = "hull = [[-1.65, 0.0], [1.65, 0.0], [1.65, 1.64], [-1.65, 1.64]]"
    text = "[" + ", ".join(f"[{p[0]:.17g}, {p[1]:.17g}]" for p in _edge_points(count)) + "]"
    path = tmp_path / f"hull{count}.toml"
    path.write_text(src.replace(square, "hull = " + text, 1), encoding="utf-8")
    return path


@pytest.mark.parametrize("names", [
    ["hmm"],
    pytest.param(["pinocchio", "mujoco", "mujoco-native"], marks=pytest.mark.slow),
])
def test_a_hull_of_ten_thousand_vertices_runs_as_its_four_corners(tmp_path, names):
    """The paper's base hull with 10,000 vertices along its edges (the same polygon) loads
    (the simplicity check compiled) and runs 2 s of spreading with the same rows as the
    4-vertex hull, to 1e-10 of each signal's range (only round-off differs: the submerged
    area is summed over 10,000 edges instead of 4)."""
    from conftest import PAPER, SCEN

    big = System.from_files(_big_hull_model(tmp_path, 10000), SCEN / "static-seq-15.toml")
    assert len(big.model.bodies[0].hull) == 10000
    small = System.from_files(PAPER, SCEN / "static-seq-15.toml")
    big, small = (s.with_scenario(t_end=2.0) for s in (big, small))
    for name in names:
        a, b = engines.simulate(big, name), engines.simulate(small, name)
        span = (b.max() - b.min()).replace(0.0, 1.0)
        assert float(((a - b).abs().max() / span).max()) <= 1e-10, name


def test_a_hull_above_the_vertex_limit_is_one_line(tmp_path):
    """Above the stated limit (hmm_core.problem.geometry.MAX_HULL_VERTICES) a hull is refused with
    one line naming the limit, before any O(k²) check runs."""
    from hmm_core.problem.geometry import MAX_HULL_VERTICES
    from hmm_core.problem.model import load_model

    path = _big_hull_model(tmp_path, 4 * (MAX_HULL_VERTICES // 4 + 1))
    with pytest.raises(InputError) as err:
        load_model(path)
    msg = str(err.value)
    assert "\n" not in msg and f"at most {MAX_HULL_VERTICES} vertices" in msg
    assert "body[0].hull" in msg


def test_the_compiled_simplicity_check_finds_a_crossing_among_many_vertices():
    """A bow tie hidden in a 4,000-vertex polygon (two vertices swapped) is not simple; the
    same polygon in order is; a repeated vertex is not."""
    from hmm_core.problem.geometry import is_simple

    p = np.array(_edge_points(4000))
    assert is_simple(p)
    q = p.copy()
    q[[10, 2500]] = q[[2500, 10]]
    assert not is_simple(q)
    r = p.copy()
    r[7] = r[3]
    assert not is_simple(r)
