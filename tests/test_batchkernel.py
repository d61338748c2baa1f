"""The batch kernel (hmm_core.compiled.batchkernel): branch-free clipping, vectorised loops, and every
row of a batch equal to its single run on the paper model and on generated models.

Agreement: a batch case and its single run (engine ``hmm``) do the same arithmetic except
for round-off-level reorderings (documented in ``hmm_core/compiled/batchkernel.py``), so their rows
agree to ``AGREE`` of each signal's range; the same case is bit for bit the same whatever
chunk, lane or worker count it runs in (lanes are independent and no FMA is contracted).
"""
from dataclasses import replace
import re

import numba
import numpy as np
import pytest
from hypothesis import given, settings

import engines
from hmm_core import System
from hmm_core.compiled import batchkernel as bk
from hmm_core.compiled.batch import simulate_batch
from hmm_core.problem.errors import SimulationError
from hmm_core.problem.geometry import area_centroid, clip_below, is_simple
from hmm_core.loads.common import LoadSwitches
from hmm_core.problem.scenario import Fluctuating, Waves, Wind
from hmm_core.loads.schedule import Schedule

from conftest import ASYM, DATA, PAPER, TREE, examples
from strategies import build_system, cases

#: batch row against single-run row, relative to each signal's range (columns of
#: ``Result.columns``: m, deg, kN·m, deg, m/s); a signal that only carries round-off (the sway
#: of a model at rest, a constant torque) is compared to 1e-2 of its largest magnitude or to
#: FLOOR instead, whichever is larger (about 50 ulps, or 1e-13 absolute)
AGREE = 1e-12
FLOOR = 0.1
MODELS = DATA / "models"


# ------------------------------------------------------------------ branch-free clipping
def _star(rng, k):
    """A random simple polygon of ``k`` vertices, counter-clockwise: star-shaped about the
    origin (random radii at sorted random angles), so generally not convex."""
    ang = np.sort(rng.uniform(0.0, 2.0 * np.pi, k))
    ang += np.linspace(0.0, 1e-3, k)            # no two equal angles
    r = rng.uniform(0.3, 2.0, k)
    return np.column_stack((r * np.cos(ang), r * np.sin(ang)))


def _edge_sums(polys):
    """Area and centroid x below y = 0 of each polygon (one per lane) by the kernel."""
    K = len(polys[0])
    nact = len(polys)
    VT = np.zeros(2 * K * bk.LANES)
    LN = np.zeros(bk._NLN * bk.LANES)
    for c, p in enumerate(polys):
        VT[2 * np.arange(K) * bk.LANES + c] = p[:, 0]
        VT[(2 * np.arange(K) + 1) * bk.LANES + c] = p[:, 1]
    bk._edge_sums(VT, np.uint64(K), np.uint64(nact), LN)
    a = 0.5 * LN[int(bk._AREA):int(bk._AREA) + nact]
    mom = LN[int(bk._MOM):int(bk._MOM) + nact]
    with np.errstate(invalid="ignore", divide="ignore"):
        return a, mom / (6.0 * a)


@pytest.mark.parametrize("k", [3, 4, 5, 8, 13])
def test_edge_sums_equal_clipped_polygon(k):
    """Random simple polygons (convex and not) in random poses, wholly under the water,
    wholly above, cut by it, or with a vertex exactly on it: the sum over independently
    clipped edges gives the Sutherland–Hodgman polygon's area and centroid x to round-off."""
    rng = np.random.default_rng(k)
    polys = []
    while len(polys) < bk.LANES:
        base = _star(rng, k) if k > 3 else rng.uniform(-1.0, 1.0, (3, 2))
        e1, e2 = base[1] - base[0], base[2] - base[0]
        if k == 3 and e1[0] * e2[1] - e1[1] * e2[0] < 0:
            base = base[::-1].copy()
        if not is_simple(base):
            continue
        th = rng.uniform(-np.pi, np.pi)
        c, s = np.cos(th), np.sin(th)
        p = base @ np.array([[c, s], [-s, c]]) + [rng.uniform(-3, 3), rng.uniform(-1.5, 1.5)]
        pose = len(polys) % 4
        if pose == 0:                            # wholly under
            p[:, 1] -= p[:, 1].max() + 0.1
        elif pose == 1:                          # wholly above
            p[:, 1] -= p[:, 1].min() - 0.1
        elif pose == 2:                          # a vertex exactly on the water line
            p[:, 1] -= p[rng.integers(k), 1]
        polys.append(p)
    a, cx = _edge_sums(polys)
    cut = 0
    for p, ai, ci in zip(polys, a, cx):
        sub = clip_below(p)
        a_ref, c_ref = area_centroid(sub) if len(sub) else (0.0, (np.nan, np.nan))
        scale = max(np.abs(p).max(), 1.0)
        assert abs(ai - a_ref) <= 1e-13 * scale ** 2
        if a_ref > 1e-6 * scale ** 2:
            assert abs(ci - c_ref[0]) <= 1e-13 * scale ** 3 / a_ref
        cut += 0 < a_ref < area_centroid(p)[0] - 1e-9
    assert cut >= bk.LANES // 8


def test_edge_sums_exact_cases():
    """A unit square lifted through the water: area and centroid in closed form; a square
    with an edge on the line and one touching it at a vertex."""
    sq = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]])
    polys = [sq + [1.0, -d] for d in (0.0, 0.25, 0.5, 1.0, 1.5)]
    diamond = np.array([[0.0, -1.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]]) + [0.0, 1.0]
    a, cx = _edge_sums(polys + [diamond])
    np.testing.assert_allclose(a, [0.0, 0.5, 1.0, 2.0, 2.0, 0.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(cx[1:5], 2.0, rtol=0, atol=1e-15)


# ------------------------------------------------------------------ vectorisation
def _packed_ops(asm):
    """Packed double-precision arithmetic on 256-bit (ymm) or 512-bit (zmm) registers."""
    return len(re.findall(r"\bv(?:mul|add|sub|div|fmadd\w*)pd\s[^\n]*[yz]mm", asm))


@pytest.mark.slow
def test_hot_loops_are_vectorised():
    """Each lane kernel, compiled afresh here, contains packed arithmetic on ymm/zmm registers
    (4 cases per instruction with AVX2), at least 150 such instructions in all."""
    b = _one_batch(PAPER, DATA / "traj-fluct.toml", 3)
    counts = {}
    for name in ("_kinematics", "_edge_sums", "_loads", "_dynamics", "_solve", "_torques",
                 "_stage", "_advance"):
        f = getattr(bk, name)
        fresh = numba.njit(error_model="numpy")(f.py_func)
        args = b[name]
        fresh(*args)
        asm = "".join(fresh.inspect_asm().values())
        counts[name] = _packed_ops(asm)
    assert min(counts.values()) >= 3, counts
    assert sum(counts.values()) >= 150, counts


def _one_batch(model, scenario, nact):
    """The arguments of each lane kernel for a chunk of ``nact`` copies of a case, states set
    by one solve (so that every kernel sees realistic numbers)."""
    s = System.from_files(model, scenario)
    body, topo, hull = s.model.packed
    n = s.model.n
    U = np.uint64
    L = bk.LANES
    LN = np.zeros(bk._NLN * L)
    BW = np.zeros(n * bk._FB * L)
    TS = np.zeros(3 * (5 * n + 3) * L)
    VT = np.zeros(2 * s.model.kmax * L)
    y = s.initial_base_state
    for j in range(6):
        LN[int(bk._Y) + j * L:int(bk._Y) + j * L + nact] = y[j]
    LN[int(bk._GRAV):int(bk._GRAV) + nact] = 1.0
    LN[int(bk._HYD):int(bk._HYD) + nact] = 1.0
    LN[int(bk._DMP):int(bk._DMP) + nact] = 1.0
    LN[int(bk._RHOG):int(bk._RHOG) + nact] = s.loads._rho_g
    for k in range(n):
        TS[(5 * k + 3) * L:(5 * k + 3) * L + nact] = 1.0      # cos q = 1
    u = U(nact)
    md = bk.ModelArrays(body, topo, hull)
    ln = bk.Lanes(LN, BW, TS, VT, np.zeros(n * 3 * L), np.zeros(L), np.zeros(1, dtype=np.int64))
    kin = (bk._Y, U(0), u, md, ln, BW)
    bk._kinematics(*kin)
    loads = (U(0), u, md, ln)
    bk._loads(*loads)
    none = np.int64(0)
    return {"_kinematics": kin, "_loads": loads, "_edge_sums": (VT, U(4), u, LN),
            "_dynamics": (bk._Y, u, md, ln, bk.HydroArrays(*bk.no_hydro())),
            "_solve": (bk._Y, u, float(s.model.total_mass), LN, BW),
            "_torques": (u, md, ln, BW),
            "_stage": (u, 0.0025, U(0), ln, none), "_advance": (u, 0.005, ln, none)}


# ------------------------------------------------------------------ rows against single runs
def _check_rows(systems, out):
    worst = 0.0
    for s, o in zip(systems, out):
        try:
            single = engines.run(s, "hmm")
        except SimulationError as e:
            assert isinstance(o, SimulationError), (s.name, o)
            assert (o.time, o.quantity, str(o)) == (e.time, e.quantity, str(e))
            a, b = e.partial.columns(), o.partial.columns()
        else:
            assert not isinstance(o, Exception), (s.name, o)
            a, b = single.columns(), o.columns()
            assert len(o) == s.scenario.n_rows
        assert list(a) == list(b) and len(a["t"]) == len(b["t"])
        for c in a:
            assert np.array_equal(np.isfinite(a[c]), np.isfinite(b[c])), (s.name, c)
            scale = max(float(np.ptp(a[c])), 1e-2 * float(np.abs(a[c]).max(initial=0.0)), FLOOR)
            d = float(np.max(np.abs(a[c] - b[c]), initial=0.0)) / scale
            worst = max(worst, d)
            assert d <= AGREE, (s.name, c, d)
    return worst


def _variants(system, t_end=None):
    """A mix of scenarios of one model: its own, shorter, the other profile, waves, wind
    (mean only, gusts of another seed, none), a load switched off."""
    sc = system.scenario
    if t_end is not None:
        sc = replace(sc, t_end=min(sc.t_end, t_end))
    m = system.model
    other = "cycloidal" if sc.schedule.profile == "quintic" else "quintic"
    out = [System(m, sc),
           System(m, replace(sc, t_end=0.55 * sc.t_end, name=sc.name + "-short")),
           System(m, replace(sc, schedule=Schedule(m.n, sc.schedule.stages, other),
                             name=sc.name + "-" + other)),
           System(m, replace(sc, waves=Waves(0.7, 3.5), wind=Wind(mean_speed=9.0),
                             name=sc.name + "-waves-mean")),
           System(m, replace(sc, waves=None, wind=Wind(mean_speed=-4.0,
                                                       fluctuating=Fluctuating(seed=11)),
                             name=sc.name + "-gusts")),
           System(m, replace(sc, waves=None, wind=None, schedule=Schedule(m.n, []),
                             form="none", duration=0.0, name=sc.name + "-still")),
           System(m, sc, LoadSwitches(damping=False))]
    return out


GENERATED = {
    "paper": (PAPER, DATA / "paper-all-loads.toml", 8.0),
    "tree": (TREE, DATA / "tree-unfold.toml", 8.0),
    "asym": (ASYM, DATA / "asym-boom.toml", None),
    "single": (MODELS / "single_body.toml", DATA / "corner-single.toml", None),
    "massless-chain": (MODELS / "massless_chain.toml", DATA / "corner-chain.toml", None),
    "hub": (MODELS / "massless_hub.toml", DATA / "corner-hub.toml", None),
    "not-depth-first": (MODELS / "heldout_5body.toml", DATA / "corner-heldout.toml", None),
}


@pytest.mark.parametrize("key", list(GENERATED))
def test_batch_rows_equal_single_runs_on_models(key):
    model, scenario, t_end = GENERATED[key]
    systems = _variants(System.from_files(model, scenario), t_end)
    out = simulate_batch(systems, chunk_rows=13)
    _check_rows(systems, out)


def test_batch_rows_equal_single_runs_on_chains(tmp_path):
    from validation.chains import chain_system

    for n in (4, 8):
        systems = _variants(chain_system(n, tmp_path), 4.0)
        _check_rows(systems, simulate_batch(systems))


@settings(max_examples=examples(6), deadline=None)
@given(case=cases(max_bodies=7))
def test_batch_rows_equal_single_runs_on_random_trees(case):
    """Random floating trees (any parent-first listing, massless links, point masses, hulls
    on any body, random stages, profile, waves and wind)."""
    s = build_system(case)
    if s is None:
        return
    s = s.with_scenario(t_end=min(s.scenario.t_end, 3.0))
    systems = [s, s.with_scenario(t_end=1.5), System(s.model, s.scenario,
                                                      LoadSwitches(waves=False))]
    _check_rows(systems, simulate_batch(systems))


def test_a_case_is_the_same_in_any_chunk():
    """One case alone, among 70 (three chunks, cases of different lengths), with one worker,
    two, or without threads: bit for bit the same rows."""
    base = System.from_files(PAPER, DATA / "traj-fluct.toml")
    sc = base.scenario
    systems = []
    for i in range(70):
        w = replace(sc.wind, fluctuating=replace(sc.wind.fluctuating, seed=i % 5))
        systems.append(System(base.model, replace(sc, wind=w, t_end=1.0 + (i % 7) * 0.35,
                                                  name=f"c{i}")))
    alone = simulate_batch([systems[41]])[0]
    for kw in ({"workers": 1}, {"workers": 2}, {"threads": False}):
        out = simulate_batch(systems, chunk_rows=9, **kw)
        got = out[41]
        for f in ("t", "base", "base_com", "torques", "q", "wind_speed"):
            assert np.array_equal(np.array(getattr(alone, f)), np.array(getattr(got, f))), f
        assert [len(o) for o in out] == [s.scenario.n_rows for s in systems]


def test_initial_states_are_used():
    s = System.from_files(PAPER, DATA / "traj-waves.toml")
    y0 = s.initial_base_state + [0.1, 0.05, 0.02, 0.0, 0.1, 0.0]
    out = simulate_batch([s, s], initial_states=[s.initial_base_state, y0])
    ref = engines.run(s, "hmm", initial_state=y0)
    a, b = ref.columns(), out[1].columns()
    for c in a:
        assert np.max(np.abs(a[c] - b[c])) <= AGREE * max(np.ptp(a[c]), 1e-12), c
    assert np.max(np.abs(out[0].columns()["heave"] - a["heave"])) > 1e-3


def test_a_numerical_blow_up_stops_alone():
    """3600° in 5 ms: the state overflows within a few steps. The case stops on a non-finite
    state like its single run (possibly a step apart: past the first step the two codes'
    round-off is amplified by ~1e9 per step), and the case beside it runs on unharmed."""
    violent = System.from_files(PAPER, DATA / "violent-stage.toml")
    calm = System.from_files(PAPER, DATA / "traj-static.toml")
    out = simulate_batch([violent, calm])
    assert isinstance(out[0], SimulationError)
    assert "non-finite" in str(out[0]) or "runs away" in str(out[0])
    assert 1 <= len(out[0].partial) and out[0].time <= 0.05
    _check_rows([calm], out[1:])
