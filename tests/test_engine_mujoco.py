"""Engines ``mujoco`` and ``mujoco-native`` against the reference ``hmm`` engine.

Every assert states a physical or numerical fact with its tolerance:

* per call (t, base state) both engines solve the same problem (docs/model.md §6), so
  base accelerations and joint torques agree to round-off (1e-9 of each
  quantity's scale) and the body states handed to the loads to 1e-12;
* MuJoCo's own forward dynamics with the computed torques reproduces the
  accelerations (round trip);
* ``mj_step`` with RK4 and the common RK4 are both 4th order at the same dt, so
  their tables agree far below the convergence tolerance of docs/model.md §7 (1e-4 of
  the range); we ask 1e-6 of each signal's range.
"""
from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

import engines
from engines.mujoco import MuJoCoEngine, MuJoCoNativeEngine
from engines.mujoco import mjcf
from hmm_core import SimulationError, System
from own_loads import OwnLoads as _Loads
from own_loads import with_loads as _with_loads

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
PAPER = ROOT / "models" / "paper_4body.toml"
G = 9.81

CASES = {
    "paper": (PAPER, DATA / "paper-all-loads-mj.toml"),
    "asym": (ROOT / "models" / "asymmetric_3body.toml", DATA / "asym-boom.toml"),
    "tree": (ROOT / "models" / "tree_6body.toml", DATA / "tree-unfold.toml"),
}

# A model that exercises every massless case of the MJCF layout: a massless hub with two
# massive children and a massless child (knuckle) that has a massive child, a point mass
# (inertia 0), and a massless leaf with a hull (buoyancy, damping and wind but no mass)
# that itself has a massless child with a hull.
GENERAL_MODEL = """
[[body]]
name = "base"
mass = 20000.0
com = [0.1, 0.5]
inertia = 30000.0
hull = [[-2.0, 0.0], [2.0, 0.0], [2.0, 1.5], [-2.0, 1.5]]
length = 10.0
damping = [1.0e3, 4.0e4, 1.0e4]
[[body]]
name = "hub"
parent = "base"
hinge = [0.5, 1.5]
mass = 0.0
inertia = 0.0
com = [0.2, 0.1]
[[body]]
name = "armA"
parent = "hub"
hinge = [0.3, 0.2]
mass = 1500.0
com = [0.8, 0.1]
inertia = 500.0
hull = [[0.0, 0.0], [1.6, 0.0], [1.6, 0.3], [0.0, 0.3]]
length = 6.0
[[body]]
name = "armB"
parent = "hub"
hinge = [-0.4, 0.1]
mass = 900.0
com = [-0.6, 0.1]
inertia = 0.0
[[body]]
name = "knuckle"
parent = "hub"
hinge = [0.0, 0.4]
mass = 0.0
inertia = 0.0
[[body]]
name = "finger"
parent = "knuckle"
hinge = [0.1, 0.3]
mass = 300.0
com = [0.2, 0.05]
inertia = 40.0
[[body]]
name = "float"
parent = "base"
hinge = [-2.0, 0.3]
mass = 0.0
inertia = 0.0
hull = [[-1.0, -0.2], [0.0, -0.2], [0.0, 0.4], [-1.0, 0.4]]
length = 5.0
damping = [500.0, 2.0e3, 300.0]
[[body]]
name = "tip"
parent = "float"
hinge = [-1.0, 0.0]
mass = 0.0
inertia = 0.0
hull = [[-0.5, -0.1], [0.0, -0.1], [0.0, 0.3], [-0.5, 0.3]]
length = 5.0
"""

GENERAL_SCENARIO = """
t_end = 8.0
[spreading]
form = "custom"
[[spreading.stage]]
joint = "hub"
start = 0.0
end = 3.0
delta_deg = 70.0
[[spreading.stage]]
joint = "armA"
start = 1.0
end = 4.0
delta_deg = -120.0
[[spreading.stage]]
joint = "armB"
start = 2.0
end = 5.0
delta_deg = 90.0
[[spreading.stage]]
joint = "knuckle"
start = 0.5
end = 4.0
delta_deg = 200.0
[[spreading.stage]]
joint = "finger"
start = 1.0
end = 6.0
delta_deg = -300.0
[[spreading.stage]]
joint = "float"
start = 0.0
end = 5.0
delta_deg = -40.0
[[spreading.stage]]
joint = "tip"
start = 2.0
end = 6.0
delta_deg = 60.0
[waves]
height = 0.5
period = 4.0
[wind]
mean_speed = 9.0
[wind.fluctuating]
seed = 2
"""


@pytest.fixture(scope="module")
def systems():
    return {k: System.from_files(*v) for k, v in CASES.items()}


@pytest.fixture(scope="module")
def general_system(tmp_path_factory):
    d = tmp_path_factory.mktemp("general")
    (d / "general.toml").write_text(GENERAL_MODEL)
    (d / "general-sc.toml").write_text(GENERAL_SCENARIO)
    return System.from_files(d / "general.toml", d / "general-sc.toml")


def random_inputs(system, count, seed):
    """``count`` random (t, base state) near the stowed equilibrium, as the brief asks."""
    rng = np.random.default_rng(seed)
    y0 = system.initial_base_state
    out = []
    for _ in range(count):
        t = rng.uniform(0.0, system.scenario.t_end)
        b = np.array([rng.uniform(-0.3, 0.3), y0[1] + rng.uniform(-0.3, 0.3),
                      rng.uniform(-0.3, 0.3), *rng.uniform(-0.5, 0.5, 3)])
        out.append((t, b))
    return out


def compare_per_call(system, count, seed):
    """Worst errors of mujoco against hmm, each divided by its quantity's scale."""
    hmm = engines.get_engine("hmm", system)
    mj = engines.get_engine("mujoco", system)
    rows = []
    worst_state = 0.0
    for t, b in random_inputs(system, count, seed):
        a_h, tq_h = hmm.accelerations(t, b)
        a_m, tq_m = mj.accelerations(t, b)
        rows.append((a_h, a_m, tq_h, tq_m))
        s_h = hmm.body_states(t, b)
        s_m = mj.body_states(t, b)
        for f in s_h._fields:
            x, y = getattr(s_h, f), getattr(s_m, f)
            assert x.shape == y.shape, f
            worst_state = max(worst_state,
                              float(np.max(np.abs(x - y) / np.maximum(1.0, np.abs(x)))))
    a_h = np.array([r[0] for r in rows])
    a_m = np.array([r[1] for r in rows])
    t_h = np.array([r[2] for r in rows])
    t_m = np.array([r[3] for r in rows])
    # scales: largest linear acceleration (m/s²), angular acceleration (rad/s²), torque (N·m)
    lin = np.abs(a_h[:, :2]).max()
    ang = np.abs(a_h[:, 2]).max()
    tau = np.abs(t_h).max()
    return {
        "lin": np.abs(a_m[:, :2] - a_h[:, :2]).max() / lin,
        "ang": np.abs(a_m[:, 2] - a_h[:, 2]).max() / ang,
        "tau": np.abs(t_m - t_h).max() / tau,
        "state": worst_state,
        "scales": (lin, ang, tau),
    }


# --------------------------------------------------------------------------- the MJCF


def test_generator_reproduces_committed_xml():
    """models/paper_4body.xml is exactly what the generator makes of models/paper_4body.toml."""
    from hmm_core import load_model

    committed = (ROOT / "models" / "paper_4body.xml").read_text(encoding="utf-8")
    assert mjcf.mjcf_from_model(load_model(PAPER)) == committed


def test_cli_writes_the_same_text(tmp_path):
    out = tmp_path / "p.xml"
    assert mjcf.main([str(PAPER), "-o", str(out)]) == 0
    assert out.read_text(encoding="utf-8") == (ROOT / "models" / "paper_4body.xml").read_text(
        encoding="utf-8")


def test_compiled_paper_model_conventions(systems):
    """Masses, inertias, joint order, zero gravity and disabled contacts of the compiled MJCF."""
    eng = MuJoCoEngine(systems["paper"])
    m = eng.mj_model
    # total mass 40000 kg (docs/model.md §2); the massless link3 has no MuJoCo body
    assert abs(m.body_mass.sum() - 40000.0) <= 1e-9 * 40000.0
    assert m.nbody == 1 + 3
    assert np.allclose(m.body_inertia[1:, 2], [26210.0, 9180.0, 9180.0], rtol=0, atol=1e-9)
    # qpos = [x, y, θ, q2, q3 (copy in deck4), q4]
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)]
    assert names == ["base:x", "base:y", "base:theta", "deck2", "link3@deck4", "deck4"]
    assert list(eng.dof_joint) == [1, 2, 3]
    assert list(m.jnt_type) == [int(mujoco.mjtJoint.mjJNT_SLIDE)] * 2 + [
        int(mujoco.mjtJoint.mjJNT_HINGE)] * 4
    assert np.array_equal(m.jnt_axis[2:], np.tile([0.0, 0.0, 1.0], (4, 1)))
    assert np.array_equal(m.opt.gravity, [0.0, 0.0, 0.0])
    assert m.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    assert not m.geom_contype.any() and not m.geom_conaffinity.any()
    assert m.opt.integrator == int(mujoco.mjtIntegrator.mjINT_RK4)
    assert m.opt.timestep == systems["paper"].scenario.dt


def test_massless_body_with_inertia_is_rejected(general_system):
    """Mass 0 with inertia > 0 exists in no engine: the model itself refuses it, naming the key."""
    model = general_system.model
    from dataclasses import replace

    from hmm_core.problem.errors import InputError

    bodies = list(model.bodies)
    bodies[1] = replace(bodies[1], inertia=5.0)      # hub: mass 0, inertia 5
    with pytest.raises(InputError, match=r"body\[1\]\.inertia"):
        replace(model, bodies=bodies)


# --------------------------------------------------------------------------- per call


@pytest.mark.parametrize("case", list(CASES))
def test_per_call_agrees_with_hmm(systems, case):
    """200 random states: base accelerations and joint torques to 1e-9 of their scale,
    body states to 1e-12 (relative to max(1, |value|), SI units)."""
    err = compare_per_call(systems[case], 200, seed=list(CASES).index(case))
    assert all(s > 0 for s in err["scales"])
    assert err["lin"] <= 1e-9
    assert err["ang"] <= 1e-9
    assert err["tau"] <= 1e-9
    assert err["state"] <= 1e-12


def test_general_massless_layout_agrees_with_hmm(general_system):
    """Merged hinges (one massless body with three children, a massless chain), a point
    mass and dropped massless bodies with hulls: still the hmm answer to round-off."""
    lay = mjcf.layout(general_system.model)
    assert sorted(lay.merged) == [1, 4] and sorted(lay.dropped) == [6, 7]
    err = compare_per_call(general_system, 60, seed=5)
    assert err["lin"] <= 1e-9 and err["ang"] <= 1e-9 and err["tau"] <= 1e-9
    assert err["state"] <= 1e-12


@pytest.mark.parametrize("case", list(CASES) + ["general"])
def test_mj_forward_round_trip(systems, general_system, case):
    """mj_forward with qfrc_applied from the hybrid solve and the loads in xfrc_applied gives
    qacc = [a_b; q̈] (1e-9 of max(1, |acc|)). Without point masses or loaded massless
    bodies qfrc_applied is exactly [0, 0, 0, τ per dof] plus the armature's compensation
    (bodies with several hinges), and the τ per dof sum to the joint torques."""
    system = general_system if case == "general" else systems[case]
    eng = MuJoCoEngine(system)
    for t, b in random_inputs(system, 40, seed=7):
        qacc, acc = eng.roundtrip(t, b)
        assert np.max(np.abs(qacc - acc)) <= 1e-9 * max(1.0, np.max(np.abs(acc)))
        _, tq = eng.accelerations(t, b)
        assert np.array_equal(acc[3:], system.scenario.schedule(t)[2][eng.dof_joint])
        if case != "general":
            acc_all, f = eng.generalized_forces(t, b)
            arm = eng.mj_model.dof_armature
            f = f - arm * acc_all                       # the armature term is not a torque
            assert np.array_equal(f[:3], np.zeros(3))
            per_joint = np.zeros(system.model.n - 1)
            np.add.at(per_joint, eng.dof_joint - 1, f[3:])
            assert np.max(np.abs(per_joint - tq)) <= 1e-12 * max(1.0, np.max(np.abs(tq)))


@pytest.mark.parametrize("name", ["mujoco", "mujoco-native"])
def test_convention_at_rest(systems, name):
    """Stowed paper model at rest in its equilibrium, t = 0, gravity and hydrostatics only:
    no base acceleration, and each deck's weight about its hinge (deck2's COM 1.65 m on the
    +x side of its hinge: M2 > 0 holds it up counter-clockwise; deck4's COM 1.21 m on the −x
    side of hinges 3 and 4: M3 = M4 < 0)."""
    system = systems["paper"].with_loads(waves=False, wind=False)
    a, tq = engines.get_engine(name, system).accelerations(0.0, system.initial_base_state)
    assert np.max(np.abs(a)) <= 1e-9
    expected = np.array([6500 * G * 1.65, -6500 * G * 1.21, -6500 * G * 1.21])
    assert np.max(np.abs(tq / expected - 1.0)) <= 1e-6


# --------------------------------------------------------------------------- native stepping


class _Sentinel:
    """A control callback installed before a run, to check it is restored (and delegated to)."""

    def __init__(self):
        self.calls = 0

    def __call__(self, m, d):
        self.calls += 1


@pytest.fixture(scope="module")
def short_system():
    return System.from_files(PAPER, DATA / "paper-seq-short-mj.toml")


@pytest.fixture(scope="module")
def native_run(short_system):
    """hmm's RK4 table, mujoco-native's table, the stage times seen by the callback and the
    callback installed during and after the run."""
    sentinel = _Sentinel()
    prev = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(sentinel)
    try:
        eng = MuJoCoNativeEngine(short_system)
        stage_times = []
        seen = []
        stage = eng._stage

        def spy(d):
            stage_times.append(d.time)
            if not seen:
                seen.append(mujoco.get_mjcb_control())
            stage(d)

        eng._stage = spy
        native = eng.simulate()
        after = mujoco.get_mjcb_control()
    finally:
        mujoco.set_mjcb_control(prev)
    hmm = engines.run(short_system, "hmm")
    return dict(hmm=hmm, native=native, stage_times=np.array(stage_times), during=seen[0],
                after=after, sentinel=sentinel, engine=eng)


def test_native_table_agrees_with_hmm(native_run):
    """Every column of the §8 table within 1e-6 of its range (exact for t and q)."""
    fh = native_run["hmm"].to_frame()
    fn = native_run["native"].to_frame()
    assert list(fn.columns) == list(fh.columns)
    assert len(fn) == len(fh) == 121
    for c in fh.columns:
        span = fh[c].max() - fh[c].min()
        diff = np.abs(fn[c].to_numpy() - fh[c].to_numpy()).max()
        if c == "t" or c.startswith("q") or c == "wind_speed":
            assert diff <= 1e-12 * max(1.0, span), c
        else:
            assert span > 0.0, c
            assert diff <= 1e-6 * span, (c, diff / span)
    assert native_run["native"].engine == "mujoco-native"


def test_native_callback_and_stage_times(native_run, short_system):
    """Four callbacks per step at t, t + h/2, t + h/2, t + h (mujoco 4.0 sets d.time to the
    stage time); our callback is installed during the run only, the previous one restored;
    it was never called for our MjData."""
    h = short_system.scenario.dt
    st = native_run["stage_times"]
    steps = int(round(short_system.scenario.t_end / h))
    assert len(st) == 4 * steps
    t0 = h * np.arange(steps)
    expected = np.stack([t0, t0 + h / 2, t0 + h / 2, t0 + h], axis=1).ravel()
    assert np.max(np.abs(st - expected)) <= 1e-12
    assert native_run["during"] is not native_run["sentinel"]
    assert native_run["after"] is native_run["sentinel"]
    assert native_run["sentinel"].calls == 0
    assert native_run["engine"].reset_joints


def test_native_without_joint_reset_drifts_negligibly(short_system):
    """Without the reset, MuJoCo's RK4 integrates q̈(t) itself: after 3 s the joints are off
    the schedule by less than 1e-8 rad and 1e-10 rad/s."""
    system = short_system.with_scenario(t_end=3.0)
    eng = MuJoCoNativeEngine(system, reset_joints=False)
    eng.simulate()
    d = eng.step_data
    q, qd, _ = system.scenario.schedule(d.time)
    assert abs(d.time - 3.0) <= 1e-12
    assert np.max(np.abs(d.qpos[3:] - q[eng.dof_joint])) <= 1e-8
    assert np.max(np.abs(d.qvel[3:] - qd[eng.dof_joint])) <= 1e-10


def test_native_load_error_restores_callback(short_system):
    """An exception in the loads at t > 0.3 s propagates unchanged out of simulate; the previous
    callback is back afterwards, and it received the call for another model's MjData that a
    load stepped while ours was installed."""
    other_m = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><joint type="slide"/>'
        '<inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/></body></worldbody></mujoco>')
    other_d = mujoco.MjData(other_m)

    class Boom(RuntimeError):
        pass

    def hook(t, force, torque):
        if t > 0.3:
            raise Boom("load failure")
        if t == 0.0 and other_d.time == 0.0:
            mujoco.mj_step(other_m, other_d)      # global callback: must go to the sentinel
        return force, torque

    system = _with_loads(short_system, _Loads(short_system.loads, hook))
    sentinel = _Sentinel()
    prev = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(sentinel)
    try:
        with pytest.raises(Boom):
            engines.run(system, "mujoco-native")
        assert mujoco.get_mjcb_control() is sentinel
        assert sentinel.calls == 1
    finally:
        mujoco.set_mjcb_control(prev)


def test_native_simulation_errors_match_hmm(short_system, tmp_path, monkeypatch):
    """Runaway roll (a 5 MN·m torque on the base from t = 0.2 s) and non-finite loads (NaN from
    t = 0.3 s): both engines stop with a SimulationError naming the same quantity at the same
    time with the same partial rows; the previous callback is restored."""
    monkeypatch.chdir(tmp_path)         # should MuJoCo ever warn, MUJOCO_LOG.TXT lands here

    def kick(t, force, torque):
        if t > 0.2:
            torque = torque.copy()
            torque[0] += 5.0e6
        return force, torque

    def nan(t, force, torque):
        return (force * np.nan, torque) if t > 0.3 else (force, torque)

    for hook, quantity in ((kick, "roll"), (nan, "base")):
        system = _with_loads(short_system, _Loads(short_system.loads, hook))
        errors = {}
        sentinel = _Sentinel()
        prev = mujoco.get_mjcb_control()
        mujoco.set_mjcb_control(sentinel)
        try:
            for name in ("hmm", "mujoco-native"):
                with pytest.raises(SimulationError) as info:
                    engines.run(system, name)
                errors[name] = info.value
                assert mujoco.get_mjcb_control() is sentinel
        finally:
            mujoco.set_mjcb_control(prev)
        eh, en = errors["hmm"], errors["mujoco-native"]
        assert eh.quantity.split()[0] == en.quantity.split()[0] == quantity
        assert abs(eh.time - en.time) <= 1e-12
        assert len(eh.partial) == len(en.partial) > 0
        assert not list(tmp_path.iterdir())   # MuJoCo never saw the NaN (no log written)


def test_engine_works_while_a_callback_is_installed(systems):
    """With someone's mjcb_control installed, the engine still compiles its model (mujoco 4.0
    cannot compile while a Python callback is set; the engine suspends it), its round trip
    does not run the foreign callback, and the callback stays installed."""
    sentinel = _Sentinel()
    prev = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(sentinel)
    try:
        eng = MuJoCoEngine(systems["asym"])
        qacc, acc = eng.roundtrip(1.0, systems["asym"].initial_base_state)
        assert np.max(np.abs(qacc - acc)) <= 1e-9 * max(1.0, np.max(np.abs(acc)))
        assert mujoco.get_mjcb_control() is sentinel
        assert sentinel.calls == 0
    finally:
        mujoco.set_mjcb_control(prev)


def test_native_initial_state_and_progress(short_system):
    """A perturbed start (heave +0.05 m, roll 0.02 rad, sway speed 0.1 m/s) over 1 s: same
    rows as hmm to 1e-6 of each signal's range; progress reports every row, ending at 1."""
    system = short_system.with_scenario(t_end=1.0)
    y0 = system.initial_base_state + np.array([0.0, 0.05, 0.02, 0.1, 0.0, 0.0])
    fractions = []
    res_n = engines.run(system, "mujoco-native", progress=fractions.append, initial_state=y0)
    res_h = engines.run(system, "hmm", initial_state=y0)
    assert len(fractions) == len(res_n) == 21 and fractions[-1] == 1.0
    assert np.array_equal(res_n.base[0], y0)
    bh, bn = np.array(res_h.base), np.array(res_n.base)
    span = bh.max(axis=0) - bh.min(axis=0)
    assert np.all(span > 0)
    assert np.all(np.abs(bn - bh).max(axis=0) <= 1e-6 * span)
    th, tn = np.array(res_h.torques), np.array(res_n.torques)
    assert np.all(np.abs(tn - th).max(axis=0) <= 1e-6 * (th.max(axis=0) - th.min(axis=0)))


def test_the_bindings_path_gives_the_direct_path_s_answers(monkeypatch):
    """The adapter makes MuJoCo's four native calls from its compiled call through MuJoCo's C
    entry points (prototypes checked against mujoco.h); where that is not possible it calls
    the Python bindings. Both paths answer the same to 1e-13 of each vector's size, and the
    massless link of the paper model (a merged hinge) is in both."""
    import engines.mujoco as em

    system = System.from_files(PAPER, ROOT / "validation" / "scenarios" / "all-loads-T15.toml")
    direct = MuJoCoEngine(system)
    assert direct.direct and direct.lean
    monkeypatch.setattr(em, "_ENTRY", [(None, "disabled by the test")])
    bound = MuJoCoEngine(system)
    assert not bound.direct and bound.lean
    rng = np.random.default_rng(4)
    for _ in range(20):
        t = float(rng.uniform(0.0, 15.0))
        y = system.initial_base_state + rng.normal(0.0, 0.1, 6)
        (a1, t1), (a2, t2) = direct.accelerations(t, y), bound.accelerations(t, y)
        assert np.max(np.abs(a1 - a2)) <= 1e-13 * max(1.0, np.max(np.abs(a1)))
        assert np.max(np.abs(t1 - t2)) <= 1e-13 * max(1.0, np.max(np.abs(t1)))
