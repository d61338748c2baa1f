"""Benchmark: the engines side by side on one machine, in one process.

Usage::

    python validation/bench.py [--engines a,b,...] [--out DIR] [--repeats N] [--quick]
                               [--sections engines,scaling] [--rounds N] [--points N]
                               [--sizes 4,8,16,32]
    python -m validation.bench ...

Sections (each writes its own files into ``--out``, default ``results/bench``):

``engines``
    Every engine on the paper model (``--model``) with every load on
    (``--scenario``, default ``validation/scenarios/all-loads-T15.toml``),
    after warm-up, measured in interleaved rounds (the measures of
    :data:`MEASURES`):

    * ``accelerations``: one ``accelerations(t, base_state)`` call, loads
      included, at ``--points`` (t, state) points taken along a trajectory of
      the scenario;
    * ``rk4_step``: one ``hmm_core.reference.integrate.rk4_step`` of
      ``f(t, y) = [y[3:], base_acc]`` at the same points with the scenario's
      ``dt``; an engine that steps itself (it has ``simulate``) is timed by its
      own ``step(t, base_state, h)`` if it has one, otherwise the row is n/a;
    * ``scenario``: the whole ``--run-scenario`` (default ``static-seq-15``)
      through :func:`engines.run` (engine construction included), ``--repeats``
      times.

    Writes ``bench.csv``, ``bench.md`` and ``bench.png``.

``scaling``
    The ``accelerations`` cost against the number of bodies: the paper model
    and generated chains of ``--sizes`` bodies (:mod:`validation.chains`).
    Writes ``scaling.csv``, ``scaling.md``, ``scaling.png`` and the chain files
    into ``chains/``.

``batch``
    Throughput of many cases (``--batch-scenario``, default ``fluct-T60`` and
    ``static-seq-15``, the wind seed varying over a batch) against the batch
    size (``--batch-sizes``): the batch kernel (``simulate_batch``) and the
    single-case path one case after the other, interleaved; simulated seconds per wall second,
    in all and per core. Writes ``batch.csv``, ``batch.md`` and ``batch.png``.

Every figure is a time per operation in seconds: a batch of operations is
timed with ``time.perf_counter`` (garbage collector off) and divided by its
count; the engines take turns batch by batch (round 1: A, B, C; round 2: B,
C, A; …) so that the machine's noise hits them alike. Each row reports the
min, median and max over the batches and the ratio of its median to the
fastest engine's median. See ``docs/bench.md``.

Extending: :data:`MEASURES` lists the per-engine measures of the ``engines``
section (add a :class:`Measure`); :data:`SECTIONS` lists the sections (add a
:class:`Section` whose ``run(options)`` writes its files and returns a
:class:`SectionResult`). :func:`interleaved`, :func:`summarize`,
:func:`add_ratios`, :func:`warm_up` and :func:`trajectory_points` are the
building blocks to reuse.

Exit status: 0; 1 when an engine failed (its rows say ``error`` and why, the
others are measured and written); 2 on bad input (one line on stderr).
"""
from __future__ import annotations

import argparse
import datetime
import gc
import io
import math
import os
import platform
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

if __package__ in (None, ""):  # run as a script: make the repository importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

import engines  # noqa: E402
from hmm_core import System  # noqa: E402
from hmm_core.problem.errors import InputError, SimulationError  # noqa: E402
from hmm_core.problem.errors import NotApplicable as EngineNotApplicable  # noqa: E402
from hmm_core.reference.integrate import rk4_step  # noqa: E402
from validation import (OptionError, PAPER_MODEL, SCENARIO_DIR, resolve_model,  # noqa: E402
                        resolve_scenario)
from validation.output.files import (OutputFolder, write_atomic, write_csv_atomic,  # noqa: E402
                              write_text_atomic)

#: default scenario of the per-call measures: the paper model with every load on
ALL_LOADS = SCENARIO_DIR / "all-loads-T15.toml"
#: default whole-scenario run
RUN_SCENARIO = "static-seq-15"
#: default chain sizes of the scaling section (and the small ones of --quick)
SIZES = (4, 8, 16, 32)
QUICK_SIZES = (4, 8)
#: default batch sizes of the batch section (and those of --quick), its scenarios, and the
#: most cases the one-by-one mode runs per size
BATCH_SIZES = (1, 8, 64, 256, 1000)
QUICK_BATCH_SIZES = (1, 2, 4)
BATCH_SCENARIOS = ("fluct-T60", "static-seq-15")
BATCH_CAP = 16

#: columns of bench.csv
BENCH_COLUMNS = ["engine", "measure", "label", "per", "detail", "samples", "ops_per_batch",
                 "min_s", "median_s", "max_s", "ratio", "status", "note"]
#: columns of scaling.csv
SCALING_COLUMNS = ["model", "n", "engine", "samples", "ops_per_batch", "min_s", "median_s",
                   "max_s", "ratio", "status", "note"]
#: columns of batch.csv
BATCH_COLUMNS = ["scenario", "mode", "batch_size", "cases_timed", "cores", "samples",
                 "sim_s_per_case", "min_s", "median_s", "max_s", "throughput", "per_core",
                 "speedup", "per_core_x", "status", "note"]


# ---------------------------------------------------------------------- options
@dataclass
class Options:
    """What to measure and how much (the CLI's arguments; :func:`options` gives the defaults).

    engines : names to measure, in order
    out : output folder
    model, scenario : model file and the all-loads scenario of the per-call measures
    run_scenario : scenario file or shipped name of the whole-scenario measure
    run_t_end : s, shorten the whole-scenario run to this (None: the scenario's own t_end)
    repeats : whole-scenario runs per engine
    rounds : batches per engine of every per-call measure
    points : (t, state) points along the trajectory
    batch_s : s, target duration of one per-call batch (passes over the points are repeated
        until a batch takes about this long; 0: one pass)
    warmup_calls : accelerations() calls of the warm-up (plus one short run)
    warmup_t_end : s, length of the warm-up run
    traj_dt : s, RK4 step of the trajectory that gives the points (only the states matter)
    sizes : chain sizes (bodies) of the scaling section
    scaling_points, scaling_rounds, scaling_warmup : the scaling section's points, rounds and
        warm-up calls per model
    batch_sizes : cases per batch of the batch section
    batch_scenarios : scenario files or shipped names of the batch section (the wind seed
        varies over a batch)
    batch_cap : the most cases the one-by-one mode runs per size (its
        throughput per case does not depend on the batch size)
    batch_t_end : s, shorten the batch section's runs to this (None: the scenario's own)
    sections : names of the sections to run (see :data:`SECTIONS`)
    quick : the smoke-test settings were applied
    """

    engines: list
    out: Path = Path("results/bench")
    model: Path = PAPER_MODEL
    scenario: Path = ALL_LOADS
    run_scenario: str = RUN_SCENARIO
    run_t_end: float | None = None
    repeats: int = 3
    rounds: int = 7
    points: int = 200
    batch_s: float = 0.1
    warmup_calls: int = 300
    warmup_t_end: float = 0.5
    traj_dt: float = 0.02
    sizes: tuple = SIZES
    scaling_points: int = 50
    scaling_rounds: int = 5
    scaling_warmup: int = 200
    batch_sizes: tuple = BATCH_SIZES
    batch_scenarios: tuple = BATCH_SCENARIOS
    batch_cap: int = BATCH_CAP
    batch_t_end: float | None = None
    sections: tuple = ()
    quick: bool = False


def quick_options(opts: Options) -> Options:
    """The ``--quick`` smoke run: few calls, one repeat, a shortened run, small chains only."""
    return replace(opts, repeats=1, rounds=2, points=12, batch_s=0.005, warmup_calls=30,
                   warmup_t_end=0.05, traj_dt=0.05, run_t_end=0.5, sizes=QUICK_SIZES,
                   scaling_points=6, scaling_rounds=2, scaling_warmup=20,
                   batch_sizes=QUICK_BATCH_SIZES, batch_scenarios=opts.batch_scenarios[:1],
                   batch_t_end=0.5, quick=True)


# ---------------------------------------------------------------------- timing blocks
@dataclass(frozen=True)
class NotApplicable:
    """A measure that does not apply to an engine (the row says n/a and ``reason``)."""

    reason: str


#: a batch: runs some operations and returns how many it ran
Batch = Callable[[], int]


def _time_batch(batch: Batch) -> float:
    """Seconds per operation of one batch (perf_counter, garbage collector off)."""
    gc.collect()
    enabled = gc.isenabled()
    gc.disable()
    try:
        t0 = time.perf_counter()
        count = batch()
        dt = time.perf_counter() - t0
    finally:
        if enabled:
            gc.enable()
    if count <= 0:
        raise ValueError("a batch must run at least one operation")
    return dt / count


def interleaved(batches: dict, rounds: int, progress=None):
    """Time ``batches`` (name -> :data:`Batch`) in ``rounds`` interleaved rounds.

    In round ``r`` the names take turns starting from the ``r``-th (rotated
    order), one batch each, so that slow phases of a shared machine hit all
    alike. Returns ``(samples, errors)``: name -> list of seconds per operation
    (one per round), and name -> message of the exception that stopped it (a
    failing name leaves the later rounds; the others go on).
    """
    names = list(batches)
    samples = {n: [] for n in names}
    errors = {}
    for r in range(rounds):
        order = names[r % len(names):] + names[:r % len(names)] if names else []
        for n in order:
            if n in errors:
                continue
            try:
                samples[n].append(_time_batch(batches[n]))
            except Exception as exc:  # an engine failing must not stop the others
                errors[n] = f"{type(exc).__name__}: {exc}"
            if progress is not None:
                progress()
    return samples, errors


def repeated(one_pass: Callable[[], int], target_s: float) -> Batch:
    """A batch of as many passes of ``one_pass`` as take about ``target_s`` seconds.

    One pass is timed first (after warm-up) to choose the count; the count is
    fixed thereafter, so every batch of an engine does the same work.
    """
    t0 = time.perf_counter()
    ops = one_pass()
    dt = time.perf_counter() - t0
    k = max(1, math.ceil(target_s / dt)) if target_s > 0 and dt > 0 else 1

    def batch():
        total = 0
        for _ in range(k):
            total += one_pass()
        return total
    batch.ops = ops * k
    return batch


def summarize(samples) -> dict:
    """``min_s``, ``median_s``, ``max_s`` and ``samples`` of a list of seconds per operation."""
    a = np.asarray(samples, dtype=float)
    return {"samples": int(a.size), "min_s": float(a.min()), "median_s": float(np.median(a)),
            "max_s": float(a.max())}


def add_ratios(rows, group: Callable = lambda r: r["measure"]) -> None:
    """Set ``ratio`` = median / fastest median within each group of rows with status ok.

    The fastest row of a group gets exactly 1.0; rows that are not ok get NaN.
    """
    best = {}
    for r in rows:
        if r["status"] == "ok":
            g = group(r)
            best[g] = min(best.get(g, math.inf), r["median_s"])
    for r in rows:
        r["ratio"] = r["median_s"] / best[group(r)] if r["status"] == "ok" else math.nan


def trajectory_points(system, count: int, engine_name: str, dt: float = 0.02):
    """``count`` realistic ``(t, base_state)`` points, evenly spaced along a trajectory.

    The trajectory is ``system``'s scenario from its stowed equilibrium,
    integrated by ``engine_name`` at step ``dt`` (a coarse step is enough: only
    realistic states are wanted, not converged ones). A run that stops early
    gives its rows so far.
    """
    sc = system.scenario
    dt = min(float(dt), sc.t_end)
    k = max(1, int(round(sc.t_end / (dt * max(count, 1)))))
    coarse = system.with_scenario(dt=dt, output_dt=dt * k)
    try:
        res = engines.run(coarse, engine_name)
    except SimulationError as exc:
        res = exc.partial
    t = np.array(res.t)
    base = np.array(res.base).reshape(-1, 6)
    if len(t) == 0:
        return [(0.0, np.array(system.initial_base_state, float))]
    idx = np.unique(np.linspace(0, len(t) - 1, count).round().astype(int))
    return [(float(t[i]), base[i].copy()) for i in idx]


def fastest_engine(system, names):
    """The name, among ``names``, whose ``accelerations`` is fastest at the initial state
    (a 20-call probe: used to integrate the trajectories cheaply); None if all fail."""
    best, best_t = None, math.inf
    y = system.initial_base_state
    for n in names:
        try:
            eng = engines.get_engine(n, system)
            for _ in range(3):
                eng.accelerations(0.0, y)
            t0 = time.perf_counter()
            for _ in range(20):
                eng.accelerations(0.0, y)
            dt = time.perf_counter() - t0
        except Exception:
            continue
        if dt < best_t:
            best, best_t = n, dt
    return best


def warm_up(eng, points, calls: int, system=None, name=None, t_end: float = 0.5) -> None:
    """Warm an engine up: ``calls`` ``accelerations()`` calls cycling over ``points``, one
    RK4 step, and (with ``system`` and ``name``) one short ``engines.run`` of ``t_end`` s,
    so that JIT compilation and caches are done before timing."""
    for i in range(calls):
        t, y = points[i % len(points)]
        eng.accelerations(t, y)
    t, y = points[0]
    step = getattr(eng, "step", None)
    if getattr(eng, "simulate", None) is not None and step is not None:
        step(t, y, 1e-3)
    else:
        rk4_step(_rhs(eng), t, y, 1e-3)
    if system is not None and name is not None:
        sc = system.scenario
        t_end = max(t_end, sc.output_dt)
        engines.run(system.with_scenario(t_end=t_end), name)


def _rhs(eng):
    acc = eng.accelerations

    def f(t, y):
        a, _ = acc(t, y)
        return np.concatenate((y[3:], a))
    return f


# ---------------------------------------------------------------------- measures
@dataclass
class EngineBench:
    """What a measure's ``prepare`` gets: the systems, the points and the options.

    system : the all-loads System of the per-call measures
    run_system : the System of the whole-scenario measure
    points : list of ``(t, base_state (6,))`` along a trajectory of ``system``
    options : :class:`Options`
    hydro_system : the same scenario on the model's ``[hydrodynamics]`` variant (the paper
        model's ``paper_4body_bem.toml``), whose call the ``hydro`` part times; None: not
        measured
    """

    system: System
    run_system: System
    points: list
    options: Options
    hydro_system: System | None = None


@dataclass(frozen=True)
class Measure:
    """One per-engine measure of the ``engines`` section.

    key : the ``measure`` column of bench.csv
    label : its title in the tables and the chart
    per : what one operation is ("call", "step", "run")
    prepare : ``(bench: EngineBench, name, engine) -> Batch | NotApplicable``, the batch of
        one engine (``engine`` is the warmed-up instance built on ``bench.system``); the
        batch returns the number of operations it ran
    rounds : ``options -> number of batches per engine``
    detail : ``bench -> str``, what exactly was timed (bench.csv's ``detail`` column)
    """

    key: str
    label: str
    per: str
    prepare: Callable
    rounds: Callable
    detail: Callable


def _prepare_accelerations(bench: EngineBench, name, eng):
    """The accelerations() call and its parts, timed interleaved with each other and with
    the other engines (a dict: part -> batch; see :data:`PARTS`)."""
    acc = eng.accelerations
    pts = bench.points

    def one_pass():
        for t, y in pts:
            acc(t, y)
        return len(pts)
    parts = {"accelerations": repeated(one_pass, bench.options.batch_s)}
    native = getattr(eng, "native_calls", None)
    if native is None:
        parts["native"] = NotApplicable("no engine library: every part of the call is the "
                                        "project's own (its loads are measured alone)")
    else:
        parts["native"] = _repeat_call(native(), len(pts), bench.options.batch_s)
        try:
            compiled = native(compiled=True)
        except TypeError:
            compiled = None
        if compiled is not None:
            parts["native_c"] = _repeat_call(compiled, len(pts), bench.options.batch_s)
    parts["loads"] = _repeat_call(shared_loads_call(bench.system, pts[len(pts) // 2]),
                                  len(pts), bench.options.batch_s)
    parts["hydro"] = _hydro_part(bench, name, pts)
    if name == "hmm" and getattr(eng, "_lean", False):
        parts.update(hmm_parts(eng, pts, bench.options.batch_s))
    return parts


def _hydro_part(bench: EngineBench, name, pts):
    """The same calls on the ``[hydrodynamics]`` variant of the model (its radiation states
    at rest, ``aux`` None: the cost does not depend on their values), on an instance of its
    own warmed up here; n/a without a variant or where the engine refuses the option."""
    if bench.hydro_system is None:
        return NotApplicable("no [hydrodynamics] variant of this model to measure")
    try:
        eng = engines.get_engine(name, bench.hydro_system)
    except EngineNotApplicable as exc:
        return NotApplicable(str(exc))
    acc = eng.accelerations
    for t, y in pts[:20]:
        acc(t, y)

    def one_pass():
        for t, y in pts:
            acc(t, y)
        return len(pts)
    return repeated(one_pass, bench.options.batch_s)


def hmm_parts(eng, pts, target_s: float) -> dict:
    """Engine hmm's call split where its time goes (docs/solver.md): the compiled solve
    called from Python (``direct``: the compiled call's entry and the solve), the same
    solves in one compiled loop (``solve``: the solve alone), and a compiled call that does
    nothing with the same three arguments (``entry``). The two
    helpers compile here, before any timing, and are not cached (the benchmark's own). They
    run on a copy of the engine's table with an answers' pool of their own, one row per
    point, used again by every pass (the engine's own pool is left alone)."""
    from numba import njit

    from engines.hmm import HmSlot, _solve

    @njit
    def solve_loop(ts, Y, rows):
        rows[HmSlot.ROW, 0] = 0
        k = 0
        for i in range(ts.shape[0]):
            k += _solve(ts[i], Y[i], rows) >= 0
        return k

    @njit
    def entry(t, y, rows):
        return y.shape[0] == rows[0, 1]

    ts = np.array([float(t) for t, _ in pts])
    Y = np.ascontiguousarray([np.asarray(y, dtype=float)[:6] for _, y in pts])
    # the copy's pool lives as long as the two closures that write it (they run later, in
    # the interleaved rounds): it is one of their free variables
    rows = eng._rows.copy()
    pool = np.zeros((len(pts), eng._nout))
    rows[HmSlot.OUT] = (pool.ctypes.data, *pool.shape)
    if solve_loop(ts, Y, rows) != len(pts):
        raise RuntimeError("engine hmm's solve refused a point of the benchmark")
    entry(0.0, Y[0], rows)
    ys = list(Y)

    def direct():
        rows[HmSlot.ROW, 0] = 0
        for t, y in zip(ts.tolist(), ys):
            _solve(t, y, rows)
        return pool.shape[0]

    def loop():
        solve_loop(ts, Y, rows)
        return pool.shape[0]

    def noop():
        y = ys[0]
        for _ in range(len(ys)):
            entry(0.5, y, rows)
        return len(ys)
    return {"direct": repeated(direct, target_s), "solve": repeated(loop, target_s),
            "entry": repeated(noop, target_s)}


def _repeat_call(call, count: int, target_s: float) -> Batch:
    """A batch of ``call()`` run ``count`` times per pass (the engine's native calls at one
    state: their cost does not depend on the state for these models, no contacts)."""
    def one_pass():
        for _ in range(count):
            call()
        return count
    return repeated(one_pass, target_s)


def shared_loads_call(system, point):
    """A zero-argument call of the shared compiled loads (``engines.common.case_loads``) at
    ``point = (t, base_state)``, on body states from engine hmm, exactly as every adapter
    makes it inside its call (a table of the shared slots, one dispatch)."""
    from engines.common import Case, Table, case_loads, fill_case

    t, y = float(point[0]), np.array(point[1], dtype=float)
    tab = Table(Case)
    fill_case(tab, system)
    st = engines.get_engine("hmm", system).body_states(t, y)
    for slot, a in ((Case.ORIGIN, st.origin), (Case.ANGLE, st.angle), (Case.COM, st.com),
                    (Case.COM_VEL, st.com_vel), (Case.OMEGA, st.omega)):
        tab.get(slot)[...] = a
    full = np.zeros(6 + system.loads.aux_size)
    full[:6] = y
    rows = tab.rows

    def call():
        case_loads(t, full, rows)
    call.table = tab                      # keeps the table's arrays alive with the call
    return call


#: the parts of the accelerations() call in bench.csv's ``measure`` column: the whole call,
#: the engine's raw native calls alone (``engine.native_calls()``), the shared compiled loads
#: alone, and the remainder (call − native − loads: the adapter's own glue)
PARTS = ("accelerations", "native", "native_c", "loads", "remainder", "hydro")
#: engine hmm's own parts of the call (:func:`hmm_parts`; a table of their own, not charted)
HMM_PARTS = ("direct", "solve", "entry")


def _prepare_rk4_step(bench: EngineBench, name, eng):
    pts = bench.points
    h = bench.system.scenario.dt
    if getattr(eng, "simulate", None) is not None:
        step = getattr(eng, "step", None)
        if step is None:
            return NotApplicable("steps itself (simulate) and exposes no step(t, base_state, h)")

        def own_pass():
            for t, y in pts:
                step(t, y, h)
            return len(pts)
        return repeated(own_pass, bench.options.batch_s)
    f = _rhs(eng)

    def one_pass():
        for t, y in pts:
            rk4_step(f, t, y, h)
        return len(pts)
    return repeated(one_pass, bench.options.batch_s)


def _prepare_scenario(bench: EngineBench, name, eng):
    system = bench.run_system

    def batch():
        engines.run(system, name)
        return 1
    batch.ops = 1
    return batch


def _detail_points(bench):
    sc = bench.system.scenario
    return (f"{len(bench.points)} points along {sc.name} (t = {bench.points[0][0]:g} to "
            f"{bench.points[-1][0]:g} s)")


def _detail_step(bench):
    return _detail_points(bench) + f", h = {bench.system.scenario.dt:g} s"


def _detail_run(bench):
    sc = bench.run_system.scenario
    steps = int(round(sc.t_end / sc.dt))
    return (f"{sc.name}, t_end = {sc.t_end:g} s, dt = {sc.dt:g} s ({steps} steps), "
            "construction included")


#: the per-engine measures of the ``engines`` section, in table order
MEASURES: list = [
    Measure("accelerations", "accelerations() call", "call", _prepare_accelerations,
            lambda o: o.rounds, _detail_points),
    Measure("rk4_step", "RK4 step", "step", _prepare_rk4_step, lambda o: o.rounds, _detail_step),
    Measure("scenario", "whole scenario", "run", _prepare_scenario, lambda o: o.repeats,
            _detail_run),
]


# ---------------------------------------------------------------------- sections
@dataclass
class SectionResult:
    """What a section hands back: ``files`` written, ``lines`` to print, ``failed`` engines."""

    files: list = field(default_factory=list)
    lines: list = field(default_factory=list)
    failed: bool = False


@dataclass(frozen=True)
class Section:
    """A part of the benchmark: ``run(options) -> SectionResult`` writes its own files."""

    name: str
    run: Callable
    help: str = ""


def _bar(total: int, desc: str):
    """A bar on a terminal, else a line at each tenth of the batches (validation/output/progress.py)."""
    from validation.output.progress import Progress

    return Progress(total, desc, "batch", leave=False)


def _build_and_warm(names, system, points, calls, run_t_end=None):
    """Build and warm up every engine on ``system``: ``(instances, errors)``."""
    inst, errors = {}, {}
    for n in names:
        try:
            eng = engines.get_engine(n, system)
            warm_up(eng, points, calls, system if run_t_end is not None else None, n,
                    run_t_end or 0.0)
            inst[n] = eng
        except EngineNotApplicable as exc:      # refuses an option of the model: n/a
            errors[n] = NA_PREFIX + str(exc)
        except Exception as exc:
            errors[n] = f"{type(exc).__name__}: {exc}"
    return inst, errors


#: a build error that is an engine's refusal of an option (reported n/a, not a failure)
NA_PREFIX = "n/a: "


def _build_status(note: str) -> dict:
    if note.startswith(NA_PREFIX):
        return {"status": "n/a", "note": note[len(NA_PREFIX):]}
    return {"status": "error", "note": note}


def _time_rows(names, pre, batches, rounds, bar) -> list:
    """Time ``batches`` interleaved and fill each name's prepared row ``pre[name]``
    (its summary, or the error that stopped it); rows in ``names`` order."""
    samples, errors = interleaved(batches, rounds,
                                  None if bar is None else lambda: bar.update(1))
    rows = []
    for n in names:
        r = pre[n]
        if n in errors:
            r.update(status="error", note=errors[n])
        elif n in batches:
            r.update(summarize(samples[n]))
            r["round_s"] = list(samples[n])     # per round, for paired ratios (not in the CSV)
        rows.append(r)
    return rows


def paired_ratio(a: dict, b: dict) -> float:
    """The median over the rounds of ``a``'s time ÷ ``b``'s time in the same round (two rows
    of one interleaved timing): on a shared machine a slow phase hits both batches of a
    round alike, so the ratio holds where each median alone moves. NaN unless both rows
    were timed in the same rounds."""
    ra, rb = a.get("round_s"), b.get("round_s")
    if not ra or not rb or len(ra) != len(rb):
        return math.nan
    return float(np.median(np.asarray(ra) / np.asarray(rb)))


def _hydro_variant(opts: Options) -> System | None:
    """The per-call scenario on the paper model's ``[hydrodynamics]`` variant
    (``models/paper_4body_bem.toml``) when the per-call model is the paper's; else None."""
    if Path(opts.model).resolve() != Path(PAPER_MODEL).resolve():
        return None
    return System.from_files(Path(PAPER_MODEL).with_name("paper_4body_bem.toml"), opts.scenario)


def run_engines_section(opts: Options) -> SectionResult:
    """The side-by-side table: every measure of :data:`MEASURES` for every engine."""
    system = System.from_files(opts.model, opts.scenario)
    run_system = System.from_files(opts.model, resolve_scenario(opts.run_scenario))
    if opts.run_t_end is not None and opts.run_t_end < run_system.scenario.t_end:
        run_system = run_system.with_scenario(t_end=opts.run_t_end)
    names = list(opts.engines)
    traj_engine = fastest_engine(system, names)
    if traj_engine is None:
        points = [(0.0, np.array(system.initial_base_state, float))]
    else:
        points = trajectory_points(system, opts.points, traj_engine, opts.traj_dt)
    bench = EngineBench(system, run_system, points, opts, _hydro_variant(opts))
    inst, build_errors = _build_and_warm(names, system, points, opts.warmup_calls,
                                         opts.warmup_t_end)
    rows = []
    total = (sum(m.rounds(opts) for m in MEASURES) + 2 * opts.rounds) * len(names)
    bar = _bar(total, "engines")
    for m in MEASURES:
        detail = m.detail(bench)
        batches, pre = {}, {}
        for n in names:
            base = {"engine": n, "measure": m.key, "label": m.label, "per": m.per,
                    "detail": detail, "samples": 0, "ops_per_batch": 0, "min_s": math.nan,
                    "median_s": math.nan, "max_s": math.nan, "ratio": math.nan,
                    "status": "ok", "note": ""}
            pre[n] = base
            if n in build_errors:
                base.update(**_build_status(build_errors[n]))
                continue
            try:
                b = m.prepare(bench, n, inst[n])
            except Exception as exc:
                base.update(status="error", note=f"{type(exc).__name__}: {exc}")
                continue
            if isinstance(b, NotApplicable):
                base.update(status="n/a", note=b.reason)
                continue
            if isinstance(b, dict):              # the call and its parts, interleaved
                for part, pb in b.items():
                    key = n if part == m.key else f"{n}:{part}"
                    if key != n:
                        pre[key] = dict(base, measure=part, label=PART_LABELS[part],
                                        detail=detail + PART_DETAILS[part])
                    if isinstance(pb, NotApplicable):
                        pre[key].update(status="n/a", note=pb.reason)
                        continue
                    batches[key] = pb
                    pre[key]["ops_per_batch"] = int(getattr(pb, "ops", 0))
                continue
            batches[n] = b
            base["ops_per_batch"] = int(getattr(b, "ops", 0))
        keys = [k for n in names for k in pre if k == n or k.startswith(n + ":")]
        rows += _time_rows(keys, pre, batches, m.rounds(opts), bar)
        if m.key == "accelerations":
            rows += remainder_rows(rows, names, detail)
    if bar is not None:
        bar.close()
    add_ratios(rows)
    out = Path(opts.out)
    import pandas as pd
    frame = pd.DataFrame(rows, columns=BENCH_COLUMNS)
    write_csv_atomic(frame, out / "bench.csv")
    table = bench_markdown(rows, names)
    write_text_atomic(out / "bench.md", bench_report(rows, names, bench, traj_engine, table))
    write_png(out / "bench.png", lambda: bench_figure(rows, names))
    res = SectionResult(files=[out / "bench.csv", out / "bench.md", out / "bench.png"])
    res.lines = [f"engines on {system.model.name} / {system.scenario.name} "
                 f"(medians, × fastest; machine load {_load()}):", "", table, "",
                 "one accelerations() call, part by part (medians):", "",
                 breakdown_markdown(rows, names)] + (["", hmm_markdown(rows)]
                                                     if hmm_markdown(rows) else [])
    res.failed = any(r["status"] == "error" for r in rows)
    return res


PART_LABELS = {"native": "native calls alone", "native_c": "native calls from compiled code",
               "loads": "shared loads alone", "remainder": "adapter remainder",
               "hydro": "the call with [hydrodynamics]",
               "direct": "hmm: compiled call from Python", "solve": "hmm: solve alone",
               "entry": "hmm: compiled call entry alone"}
PART_DETAILS = {"native": "; the engine's raw native calls of one call (engine.native_calls), "
                          "at one state",
                "native_c": "; the same C calls made from one compiled call, as the adapter "
                            "makes them (engine.native_calls(compiled=True))",
                "loads": "; engines.common.case_loads at the middle point, one dispatch",
                "hydro": "; the same calls on the model's [hydrodynamics] variant "
                         "(paper_4body_bem.toml: the base hull's added mass, radiation states "
                         "and BEM excitation), an instance of its own",
                "remainder": "; accelerations() − native (from compiled code where the "
                             "adapter calls the C entry points) − loads (medians)",
                "direct": "; engines.hmm._solve(t, y, table) called from Python (no "
                          "checks, no answer handed back; a table of its own)",
                "solve": "; the same solves in one compiled loop over the points (no call "
                         "entry)",
                "entry": "; a compiled call with _solve's three arguments that does nothing "
                         "(numba's dispatch: type checks and unboxing)"}


def remainder_rows(rows, names, detail) -> list:
    """One ``remainder`` row per engine: the median call less its native calls and loads."""
    by = {(r["engine"], r["measure"]): r for r in rows}
    out = []
    for n in names:
        r = dict(by[(n, "accelerations")], measure="remainder",
                 label=PART_LABELS["remainder"], detail=detail + PART_DETAILS["remainder"],
                 samples=0, ops_per_batch=0, min_s=math.nan, max_s=math.nan, ratio=math.nan)
        if r["status"] != "ok" or by.get((n, "loads"), {}).get("status") != "ok":
            r.update(status="n/a", note="the call or its loads were not measured",
                     median_s=math.nan)
        else:
            nat = by.get((n, "native_c")) or by.get((n, "native"))   # what the adapter pays
            native = nat["median_s"] if nat is not None and nat["status"] == "ok" else 0.0
            r.update(median_s=r["median_s"] - native - by[(n, "loads")]["median_s"],
                     status="derived", note=(
                         "" if native else "no native calls: the solver's own work is in "
                         "the remainder"))
        out.append(r)
    return out


def breakdown_markdown(rows, names) -> str:
    """Per engine: the call, its native calls, the shared loads, the adapter's remainder, the
    call with the ``[hydrodynamics]`` option, then the call ÷ its native calls and the call with
    the option ÷ the plain call, each the median of the rounds' ratios (:func:`paired_ratio`;
    the lean targets: at most 2.5 and 2 for an established engine)."""
    by = {(r["engine"], r["measure"]): r for r in rows}
    body = []
    for n in names:
        cells = []
        for part in PARTS:
            r = by.get((n, part))
            ok = (r is not None and r["status"] in ("ok", "derived")
                  and math.isfinite(r["median_s"]))
            cells.append(fmt_time(r["median_s"]) if ok else (r["status"] if r else "—"))
        a, nat = by.get((n, "accelerations")), by.get((n, "native"))
        q = (paired_ratio(a, nat) if a and nat and a["status"] == "ok" and nat["status"] == "ok"
             else math.nan)
        ratio = f"{q:.2f}" if math.isfinite(q) else "—"
        h = by.get((n, "hydro"))
        qh = (paired_ratio(h, a) if a and h and a["status"] == "ok" and h["status"] == "ok"
              else math.nan)
        body.append([n] + cells + [ratio, f"{qh:.2f}" if math.isfinite(qh) else "—"])
    return _md_table(["engine", "accelerations() call", "native calls alone",
                      "native calls from compiled code", "shared loads alone",
                      "adapter remainder", "call with [hydrodynamics]", "call ÷ native",
                      "[hydrodynamics] ÷ plain call"], body)


def hmm_markdown(rows) -> str:
    """Where engine hmm's call goes (medians): the solve, the compiled call's entry, the
    Python side; empty when the parts were not measured."""
    from engines.hmm import POOL_ROWS
    by = {r["measure"]: r for r in rows if r["engine"] == "hmm" and r["status"] == "ok"}
    if not all(k in by for k in ("accelerations", "direct", "solve", "entry")):
        return ""
    a, d, s, e = (by[k]["median_s"] for k in ("accelerations", "direct", "solve", "entry"))
    body = [["the solve (schedule, kinematics, loads, Eq. 23, torques), in a compiled loop",
             fmt_time(s), f"{s / a:.0%}"],
            ["the compiled call's entry (direct call − solve)", fmt_time(d - s),
             f"{(d - s) / a:.0%}"],
            ["(measured alone: a compiled call with the same three arguments that does "
             "nothing, numba's dispatch)", fmt_time(e), f"{e / a:.0%}"],
            ["the Python side: the method, the answer's two views, a new pool of them every "
             f"{POOL_ROWS} calls (call − direct)",
             fmt_time(a - d), f"{(a - d) / a:.0%}"],
            ["accelerations(), the whole call", fmt_time(a), "100%"]]
    return _md_table(["engine hmm, one call", "median", "share"], body)


def run_scaling_section(opts: Options) -> SectionResult:
    """accelerations() cost against the number of bodies: the paper model and chains."""
    from validation.chains import chain_system

    out = Path(opts.out)
    names = list(opts.engines)
    cases = [("paper_4body", lambda: System.from_files(opts.model, opts.scenario))]
    for n in opts.sizes:
        cases.append((f"chain{n}", lambda n=n: chain_system(n, out / "chains")))
    rows = []
    bar = _bar(len(cases) * len(names) * opts.scaling_rounds, "scaling")
    for label, make in cases:
        system = make()
        nb = system.model.n
        traj_engine = fastest_engine(system, names)
        if traj_engine is None:
            points = [(0.0, np.array(system.initial_base_state, float))]
        else:
            points = trajectory_points(system, opts.scaling_points, traj_engine, opts.traj_dt)
        inst, build_errors = _build_and_warm(names, system, points, opts.scaling_warmup)
        bench = EngineBench(system, system, points, opts)
        batches = {}
        pre = {}
        for n in names:
            r = {"model": label, "n": nb, "engine": n, "samples": 0, "ops_per_batch": 0,
                 "min_s": math.nan, "median_s": math.nan, "max_s": math.nan,
                 "ratio": math.nan, "status": "ok", "note": ""}
            pre[n] = r
            if n in build_errors:
                r.update(**_build_status(build_errors[n]))
                continue
            try:
                b = _prepare_accelerations(bench, n, inst[n])["accelerations"]
            except Exception as exc:
                r.update(status="error", note=f"{type(exc).__name__}: {exc}")
                continue
            batches[n] = b
            r["ops_per_batch"] = int(b.ops)
        rows += _time_rows(names, pre, batches, opts.scaling_rounds, bar)
    if bar is not None:
        bar.close()
    add_ratios(rows, group=lambda r: r["model"])
    import pandas as pd
    write_csv_atomic(pd.DataFrame(rows, columns=SCALING_COLUMNS), out / "scaling.csv")
    slopes = fitted_slopes(rows, names)
    table = scaling_markdown(rows, names, slopes)
    write_text_atomic(out / "scaling.md", scaling_report(table, opts))
    write_png(out / "scaling.png", lambda: scaling_figure(rows, names))
    res = SectionResult(files=[out / "scaling.csv", out / "scaling.md", out / "scaling.png"])
    res.lines = ["accelerations() per call against the number of bodies (medians, × fastest):",
                 "", table]
    res.failed = any(r["status"] == "error" for r in rows)
    return res


BATCH_MODES = {
    "batch": "hmm_core.compiled.batch.simulate_batch: the batch kernel (hmm_core.compiled.batchkernel), chunks "
             "of up to 32 cases advanced together in vectorised loops (cases innermost), the "
             "chunks over the cores",
    "one by one": "engines.run(system, 'hmm') for each case in turn (the batch kernel on one "
                  "case: one lane, one core)",
}


def batch_systems(opts: Options, scenario: str, size: int) -> list:
    """``size`` cases of ``scenario``, wind seeds 0 … size − 1 (one model, one dt)."""
    base = System.from_files(opts.model, resolve_scenario(scenario))
    sc = base.scenario
    if opts.batch_t_end is not None:
        sc = replace(sc, t_end=min(sc.t_end, opts.batch_t_end))
    out = []
    for seed in range(size):
        wind = sc.wind
        if wind is not None and wind.fluctuating is not None:
            wind = replace(wind, fluctuating=replace(wind.fluctuating, seed=seed))
        out.append(System(base.model, replace(sc, wind=wind, name=f"{sc.name}-seed{seed}")))
    return out


def batch_cores(mode: str, systems) -> int:
    """Cores a mode keeps busy for these cases: the batch kernel's chunks (at most one per
    thread), one for one by one."""
    from hmm_core.compiled import batchkernel

    threads = batchkernel.get_num_threads()
    if mode == "batch":
        _, bounds = batchkernel.chunks([s.scenario.n_rows for s in systems])
        return min(threads, len(bounds) - 1)
    return 1


def run_batch_section(opts: Options) -> SectionResult:
    """Throughput (simulated seconds per wall second, and per core) against batch size: the
    batch kernel and the single-case path, interleaved."""
    from hmm_core.compiled.batch import simulate_batch

    out = Path(opts.out)
    sizes = sorted(set(opts.batch_sizes))
    rows = []
    bar = _bar(len(opts.batch_scenarios) * len(sizes) * len(BATCH_MODES) * opts.repeats,
               "batch")
    first = None
    for scenario in opts.batch_scenarios:
        systems = batch_systems(opts, scenario, max(sizes))
        first = first or systems[0]
        sim_s = systems[0].scenario.t_end
        # warm-up: compile and load every path once (the batch kernel's serial and parallel)
        for few in (systems[:1], systems[:2]):
            simulate_batch(few)
        engines.run(systems[0], "hmm")
        for size in sizes:
            chosen = {m: systems[:size] if m == "batch" else systems[:min(size, opts.batch_cap)]
                      for m in BATCH_MODES}

            def batched(run, cases):
                def batch():
                    bad = [r for r in run(cases) if isinstance(r, Exception)]
                    if bad:
                        raise bad[0]
                    return 1
                return batch

            def one_by_one(cases=chosen["one by one"]):
                for s in cases:
                    engines.run(s, "hmm")
                return 1

            batches = {"batch": batched(simulate_batch, chosen["batch"]),
                       "one by one": one_by_one}
            samples, errors = interleaved(batches, opts.repeats,
                                          None if bar is None else lambda: bar.update(1))
            for mode in BATCH_MODES:
                timed = len(chosen[mode])
                r = {"scenario": scenario, "mode": mode, "batch_size": size,
                     "cases_timed": timed, "cores": batch_cores(mode, chosen[mode]),
                     "samples": 0, "sim_s_per_case": sim_s, "min_s": math.nan,
                     "median_s": math.nan, "max_s": math.nan, "throughput": math.nan,
                     "per_core": math.nan, "speedup": math.nan, "per_core_x": math.nan,
                     "status": "ok", "note": ""}
                if timed < size:
                    r["note"] = (f"timed on the first {timed} of the {size} cases (its "
                                 "throughput per case does not depend on the batch size)")
                if mode in errors:
                    r.update(status="error", note=errors[mode])
                else:
                    r.update(summarize(samples[mode]))
                    r["throughput"] = timed * sim_s / r["median_s"]
                    r["per_core"] = r["throughput"] / r["cores"]
                rows.append(r)
        alone = [r["throughput"] for r in rows if r["scenario"] == scenario
                 and r["mode"] == "one by one" and r["batch_size"] == sizes[0]]
        single = alone[0] if alone and math.isfinite(alone[0]) else math.nan
        for r in rows:
            if r["scenario"] == scenario:
                r["speedup"] = r["throughput"] / single
                r["per_core_x"] = r["per_core"] / single
    if bar is not None:
        bar.close()
    import pandas as pd
    write_csv_atomic(pd.DataFrame(rows, columns=BATCH_COLUMNS), out / "batch.csv")
    table = batch_markdown(rows)
    write_text_atomic(out / "batch.md", batch_report(table, opts, first, sizes))
    write_png(out / "batch.png", lambda: batch_figure(rows))
    res = SectionResult(files=[out / "batch.csv", out / "batch.md", out / "batch.png"])
    res.lines = ["throughput against batch size (simulated s per wall s, medians; per core; "
                 "× one by one per core):", "", table]
    res.failed = any(r["status"] == "error" for r in rows)
    return res


def batch_markdown(rows) -> str:
    body = []
    for r in rows:
        head = [r["scenario"], r["mode"], str(r["batch_size"]),
                str(r["cases_timed"]) + ("*" if r["cases_timed"] < r["batch_size"] else "")]
        if r["status"] != "ok":
            body.append(head + ["error", "", "", "", "", r["note"]])
            continue
        body.append(head + [fmt_time(r["median_s"]),
                            f"{fmt_time(r['min_s'])} – {fmt_time(r['max_s'])}",
                            f"{r['throughput']:.0f}", str(r["cores"]), f"{r['per_core']:.0f}",
                            f"×{r['per_core_x']:.2f}"])
    return _md_table(["scenario", "mode", "cases", "timed", "wall (median)", "min – max",
                      "sim s / wall s", "cores", "per core", "per core × one by one"], body)


def batch_report(table, opts: Options, system, sizes) -> str:
    sc = system.scenario
    lines = ["# Batches: throughput against batch size", "",
             f"Model `{Path(opts.model).name}`, scenarios "
             + ", ".join(f"`{s}`" for s in opts.batch_scenarios)
             + f" (dt = {sc.dt:g} s), the fluctuating wind's seed 0 … B − 1 across a batch "
             "(a scenario without gusts repeats one case). The modes ran the same cases, "
             f"interleaved, {opts.repeats} times per size; throughput = cases timed × simulated "
             "seconds / median wall time, per core = throughput / cores kept busy (System "
             "construction excluded: it is the same for every mode; building the results is "
             "included). `*`: timed on the first "
             f"{opts.batch_cap} cases of the batch.", ""]
    lines += [f"* **{m}**: {d}" for m, d in BATCH_MODES.items()]
    lines += ["", table, "", *machine_lines(), ""]
    return "\n".join(lines)


def batch_figure(rows):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FixedLocator, NullLocator

    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    fig, axes = plt.subplots(1, len(scenarios), figsize=(6.4 * len(scenarios), 4.2),
                             squeeze=False)
    sizes = sorted({r["batch_size"] for r in rows})
    for ax, scenario in zip(axes[0], scenarios):
        for mode in BATCH_MODES:
            pts = [(r["batch_size"], r["per_core"]) for r in rows
                   if r["scenario"] == scenario and r["mode"] == mode and r["status"] == "ok"]
            if pts:
                x, y = zip(*pts)
                ax.plot(x, y, "o-", label=mode)
        ax.set_xscale("log")
        ax.xaxis.set_major_locator(FixedLocator(sizes))
        ax.xaxis.set_minor_locator(NullLocator())
        ax.set_xticklabels([str(v) for v in sizes])
        ax.set_yscale("log")
        _plain_log_ticks(ax.yaxis)
        ax.set_xlabel("cases in the batch")
        ax.set_ylabel("simulated seconds per wall second, per core")
        ax.set_title(f"{scenario} ({os.cpu_count()} cores)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.suptitle("engine hmm: throughput per core against batch size")
    fig.tight_layout()
    return fig


#: the sections of the benchmark, in run order (``--sections`` picks some)
SECTIONS: list = [
    Section("engines", run_engines_section,
            "accelerations() call, RK4 step and whole scenario, engine by engine"),
    Section("scaling", run_scaling_section,
            "accelerations() cost against the number of bodies (generated chains)"),
    Section("batch", run_batch_section,
            "throughput of batches of scenarios against batch size (engine hmm)"),
]


# ---------------------------------------------------------------------- tables and figures
def fmt_time(s: float) -> str:
    """Seconds with a readable unit: ``151 µs``, ``1.23 ms``, ``6.02 s``."""
    if s is None or not math.isfinite(s):
        return "n/a"
    for scale, unit in ((1.0, "s"), (1e-3, "ms"), (1e-6, "µs"), (1e-9, "ns")):
        if abs(s) >= scale:
            v = s / scale
            return f"{v:.3g} {unit}" if v < 100 else f"{v:.0f} {unit}"
    return f"{s * 1e9:.3g} ns"


def _md_table(header, body) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |" for row in body]
    return "\n".join(lines)


def _cell(r) -> str:
    if r["status"] == "derived" and math.isfinite(r["median_s"]):
        return fmt_time(r["median_s"])
    if r["status"] != "ok":
        return r["status"]
    return f"{fmt_time(r['median_s'])} (×{r['ratio']:.2f})"


def bench_markdown(rows, names) -> str:
    """The compact table: one row per engine, one column per measure, ``median (× fastest)``
    (engine hmm's own parts have a table of their own, :func:`hmm_markdown`)."""
    keys = [k for k in dict.fromkeys(r["measure"] for r in rows) if k not in HMM_PARTS]
    labels = {r["measure"]: f"{r['label']} / {r['per']}" for r in rows}
    by = {(r["engine"], r["measure"]): r for r in rows}
    body = [[n] + [_cell(by[(n, k)]) if (n, k) in by else "—" for k in keys] for n in names]
    return _md_table(["engine"] + [labels[k] for k in keys], body)


def bench_long_markdown(rows) -> str:
    """Every row: min, median, max, ratio, batches and ops per batch, notes."""
    body = []
    for r in rows:
        ok = r["status"] == "ok"
        body.append([r["measure"], r["engine"], fmt_time(r["min_s"]), fmt_time(r["median_s"]),
                     fmt_time(r["max_s"]), f"{r['ratio']:.3f}" if ok else r["status"],
                     r["samples"], r["ops_per_batch"], r["note"]])
    return _md_table(["measure", "engine", "min", "median", "max", "× fastest", "batches",
                      "ops/batch", "note"], body)


def _load() -> str:
    try:
        return " / ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:  # pragma: no cover - not on every platform
        return "unknown"


def machine_lines() -> list:
    """Machine and library versions, for the reports."""
    vers = {"python": platform.python_version(), "numpy": np.__version__}
    for mod, key in (("mujoco", "mujoco"), ("pinocchio", "pin"), ("numba", "numba")):
        try:
            vers[key] = __import__(mod).__version__
        except Exception:
            pass
    try:                                   # pydrake has no __version__; the wheel's metadata
        from importlib.metadata import version
        vers["drake"] = version("drake")
    except Exception:
        pass
    return [f"- date: {datetime.datetime.now().isoformat(timespec='seconds')}",
            f"- machine: {platform.platform()}, {platform.processor() or platform.machine()}, "
            f"{os.cpu_count()} logical cores, load average (1/5/15 min) {_load()}",
            "- versions: " + ", ".join(f"{k} {v}" for k, v in vers.items())]


def bench_report(rows, names, bench: EngineBench, traj_engine, table) -> str:
    o = bench.options
    lines = ["# Engine benchmark", "",
             f"Model `{Path(bench.system.model.source).name}`, per-call scenario "
             f"`{bench.system.scenario.name}` (every load on), whole-scenario run "
             f"`{bench.run_system.scenario.name}`."
             + (" **Quick smoke run** (`--quick`): few calls, figures are rough." if o.quick
                else ""),
             "",
             *machine_lines(),
             f"- points: {len(bench.points)} (t, state) along a trajectory integrated by "
             f"`{traj_engine}` at dt = {o.traj_dt:g} s; per-call batches of about "
             f"{o.batch_s:g} s, {o.rounds} rounds; whole scenario {o.repeats} repeat(s); "
             f"warm-up {o.warmup_calls} calls and a {o.warmup_t_end:g} s run per engine",
             "",
             "## Medians and ratio to the fastest engine", "",
             table, "",
             "## What one accelerations() call is made of", "",
             breakdown_markdown(rows, names), "",
             *([hmm_markdown(rows), ""] if hmm_markdown(rows) else []),
             "`native calls alone`: the raw calls of the engine's library that answer the "
             "question (`engine.native_calls()`: Pinocchio `forwardKinematics` + `crba` + "
             "`rnea`; MuJoCo `mj_fwdPosition` + `mj_fwdVelocity` + `mj_fwdAcceleration` + "
             "`mj_fullM`; Drake as its adapter states), called from Python at one state; "
             "`native calls from compiled code`: the same C calls made from one compiled "
             "call, as the MuJoCo adapter makes them (it calls MuJoCo's C entry points "
             "directly, so it does not pay the bindings' per-call cost); "
             "`shared loads alone`: the compiled common loads the adapters call "
             "(`engines.common.case_loads`); `adapter remainder`: the call less both, i.e. "
             "our glue (input check, schedule, states from the engine's arrays, the loads "
             "into the engine's form, the hybrid solve). For `hmm` there is no engine "
             "library: its remainder is the whole solver. All three are timed in the same "
             "interleaved rounds as the call.", "",
             "## Every measure: min, median, max", "",
             bench_long_markdown(rows), "",
             "Times are per operation (a call, a step, a run). The engines took turns batch "
             "by batch; × fastest is the median over the fastest engine's median for that "
             "measure (1 = fastest). n/a: the measure does not apply to that engine (the note "
             "says why). The machine may be shared: compare the engines within one run, not "
             "runs of different days. See docs/bench.md.", ""]
    per_step = scenario_per_step(rows, bench.run_system.scenario)
    if per_step:
        lines += ["Whole scenario per integration step (median run / steps, construction "
                  "and output rows included): " + ", ".join(f"{e} {fmt_time(v)}"
                                                          for e, v in per_step.items()) + ".",
                  ""]
    details = dict.fromkeys((r["measure"], r["detail"]) for r in rows)
    lines += ["Measures:", ""] + [f"- `{k}`: {d}" for k, d in details] + [""]
    return "\n".join(lines)


def scenario_per_step(rows, scenario) -> dict:
    """Engine -> median whole-scenario time divided by the run's number of steps (s)."""
    steps = max(1, int(round(scenario.t_end / scenario.dt)))
    return {r["engine"]: r["median_s"] / steps for r in rows
            if r["measure"] == "scenario" and r["status"] == "ok"}


def write_png(path, make_figure) -> None:
    """Render ``make_figure()`` (a matplotlib Figure, Agg backend) and write it atomically."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = make_figure()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    write_atomic(path, lambda fh: fh.write(buf.getvalue()), mode="wb")


def _unit_for(values):
    v = [x for x in values if math.isfinite(x) and x > 0]
    lo = min(v) if v else 1.0
    for scale, unit in ((1.0, "s"), (1e-3, "ms"), (1e-6, "µs")):
        if lo >= scale:
            return scale, unit
    return 1e-9, "ns"


def bench_figure(rows, names):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [k for k in dict.fromkeys(r["measure"] for r in rows) if k not in PARTS[1:] + HMM_PARTS]
    by = {(r["engine"], r["measure"]): r for r in rows}
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    fig, axes = plt.subplots(1, len(keys), figsize=(4.2 * len(keys), 4.0), squeeze=False)
    for ax, k in zip(axes[0], keys):
        rs = [by[(n, k)] for n in names]
        med = np.array([r["median_s"] for r in rs], float)
        scale, unit = _unit_for(med)
        x = np.arange(len(names))
        ok = np.isfinite(med)
        lo = np.array([r["min_s"] for r in rs], float)
        hi = np.array([r["max_s"] for r in rs], float)
        if k == "accelerations":       # stacked: native calls, shared loads, remainder
            base = np.zeros(len(names))
            for part, shade in (("native", "0.25"), ("loads", "0.55"), ("remainder", "0.82")):
                def part_of(n, part=part):
                    r = by.get((n, "native_c" if part == "native" else part), {})
                    if part == "native" and r.get("status") != "ok":
                        r = by.get((n, "native"), {})
                    good = r.get("status") in ("ok", "derived")
                    return r.get("median_s", math.nan) if good else 0.0
                v = np.array([part_of(n) for n in names], float)
                v = np.nan_to_num(np.clip(v, 0.0, None))
                ax.bar(x[ok], v[ok] / scale, bottom=base[ok] / scale, color=shade,
                       edgecolor="black", lw=0.5, label=PART_LABELS[part])
                base += v
            ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.32), ncol=3,
                      frameon=False)
        else:
            ax.bar(x[ok], med[ok] / scale, color=[colors[i % len(colors)] for i in x[ok]])
        ax.errorbar(x[ok], med[ok] / scale,
                    yerr=[(med[ok] - lo[ok]) / scale, (hi[ok] - med[ok]) / scale],
                    fmt="none", ecolor="black", capsize=3, lw=1)
        good = med[ok]
        if len(good) and good.max() / good.min() > 10.0:
            ax.set_yscale("log")
        top = (hi[ok].max() / scale) if ok.any() else 1.0
        for i in x:
            r = rs[i]
            if r["status"] == "ok":
                ax.annotate(f"×{r['ratio']:.2f}", (i, hi[i] / scale), ha="center",
                            va="bottom", fontsize=8, xytext=(0, 2), textcoords="offset points")
            else:
                ylo = ax.get_ylim()[0]
                ax.text(i, ylo * 1.15 if ax.get_yscale() == "log" else ylo + 0.02 * top,
                        r["status"], ha="center", va="bottom", fontsize=9, color="gray")
        lo_y, hi_y = ax.get_ylim()
        ax.set_ylim(lo_y, hi_y * (1.6 if ax.get_yscale() == "log" else 1.08))
        ax.set_xticks(x)
        ax.set_xticklabels(names, rotation=30, ha="right")
        ax.set_xlim(-0.6, len(names) - 0.4)
        if ax.get_yscale() == "log":
            _plain_log_ticks(ax.yaxis)
        ax.set_title(f"{rs[0]['label']} (per {rs[0]['per']})")
        ax.set_ylabel(f"{unit} per {rs[0]['per']}")
        ax.grid(axis="y", alpha=0.3, which="both")
    fig.suptitle("median per operation; bars min–max over batches")
    fig.tight_layout()
    return fig


def _plain_log_ticks(axis) -> None:
    """Label a log axis with plain numbers (``200``, not ``2×10²``), minor ticks unlabelled."""
    import matplotlib.ticker as mt

    axis.set_major_locator(mt.LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(mt.FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_formatter(mt.NullFormatter())


def fitted_slopes(rows, names) -> dict:
    """Per engine, the least-squares slope of log(median) against log(n) over the chains."""
    out = {}
    for n in names:
        pts = [(r["n"], r["median_s"]) for r in rows
               if r["engine"] == n and r["status"] == "ok" and r["model"].startswith("chain")]
        if len(pts) >= 2 and len({p[0] for p in pts}) >= 2:
            x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
            out[n] = float(np.polyfit(x, y, 1)[0])
    return out


def scaling_markdown(rows, names, slopes) -> str:
    models = list(dict.fromkeys((r["model"], r["n"]) for r in rows))
    by = {(r["model"], r["engine"]): r for r in rows}
    body = [[m, nb] + [_cell(by[(m, e)]) for e in names] for m, nb in models]
    body.append(["log-log slope (chains)", ""] +
                [f"{slopes[e]:.2f}" if e in slopes else "n/a" for e in names])
    return _md_table(["model", "bodies"] + names, body)


def scaling_report(table, opts: Options) -> str:
    lines = ["# accelerations() cost against the number of bodies", "",
             *machine_lines(),
             f"- per model {opts.scaling_points} (t, state) points along a trajectory of its "
             f"all-loads scenario, {opts.scaling_rounds} interleaved rounds, warm-up "
             f"{opts.scaling_warmup} calls" + (" (**quick smoke run**)" if opts.quick else ""),
             "- chains: validation/chains.py (a floating base and a serial chain of n − 1 links, "
             "every joint moving, every load on); files in chains/",
             "", table, "",
             "Cells: median per call (× the fastest engine on that model). The slope is fitted "
             "to log(median) against log(n) over the chains: 1 means the cost grows like n, "
             "0 that a fixed overhead dominates. See docs/bench.md.", ""]
    return "\n".join(lines)


def scaling_figure(rows, names):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    import matplotlib.ticker  # noqa: F401

    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    ref = None
    others = set()
    for i, e in enumerate(names):
        c = colors[i % len(colors)]
        ch = sorted((r["n"], r["median_s"], r["min_s"], r["max_s"]) for r in rows
                    if r["engine"] == e and r["status"] == "ok" and r["model"].startswith("chain"))
        if ch:
            n, med, lo, hi = (np.array(v, float) for v in zip(*ch))
            ax.errorbar(n, med * 1e6, yerr=[(med - lo) * 1e6, (hi - med) * 1e6], color=c,
                        marker="o", capsize=2, label=e)
            if ref is None or med[0] < ref[1]:
                ref = (n[0], med[0], n[-1])
        for r in rows:
            if r["engine"] == e and r["status"] == "ok" and not r["model"].startswith("chain"):
                ax.plot([r["n"]], [r["median_s"] * 1e6], marker="*", markersize=13, color=c,
                        markeredgecolor="black", markeredgewidth=0.5, linestyle="none")
                others.add(r["model"])
    if ref is not None and ref[2] > ref[0]:
        n0, t0, n1 = ref
        xs = np.array([n0, n1])
        ax.plot(xs, t0 * 1e6 * xs / n0, "k--", lw=1, label="∝ n (slope 1)")
    for m in sorted(others):
        ax.plot([], [], marker="*", markersize=11, color="gray", linestyle="none",
                label=f"{m} (same colours)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ns = sorted({int(r["n"]) for r in rows})
    ax.set_xticks(ns)
    ax.set_xticklabels([str(v) for v in ns])
    ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
    _plain_log_ticks(ax.yaxis)
    ax.set_xlabel("bodies n")
    ax.set_ylabel("µs per accelerations() call (median)")
    ax.set_title("cost against the number of bodies")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=2, loc="best")
    fig.tight_layout()
    return fig


# ---------------------------------------------------------------------- CLI
def _int_list(text: str, flag: str) -> tuple:
    try:
        vals = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise OptionError(flag, "comma-separated integers", text) from None
    if not vals or min(vals) < 2:
        raise OptionError(flag, "comma-separated integers >= 2 (bodies of a chain)", text)
    return vals


def parse_args(argv=None) -> Options:
    """Options from the command line (bad values are InputError)."""
    argv0 = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else ""
    spec = getattr(sys.modules.get("__main__"), "__spec__", None)
    prog = (argv0 if argv0.startswith("fmb-") else "python -m validation.bench"
            if spec is not None and spec.name == "validation.bench" else "python validation/bench.py")
    ap = argparse.ArgumentParser(
        prog=prog,
        description="Benchmark the engines side by side: accelerations() call, RK4 step, "
                    "whole scenario, and cost against the number of bodies.")
    ap.add_argument("--engines", default=None,
                    help="comma-separated engines (default: every engine whose backend imports: "
                         + ",".join(engines.ENGINES) + ")")
    ap.add_argument("--out", default="results/bench", help="output folder (default results/bench)")
    ap.add_argument("--repeats", type=int, default=None,
                    help="whole-scenario runs per engine (default 3; 1 with --quick)")
    ap.add_argument("--rounds", type=int, default=None,
                    help="batches per engine of the per-call measures (default 7)")
    ap.add_argument("--points", type=int, default=None,
                    help="(t, state) points along the trajectory (default 200)")
    ap.add_argument("--sizes", default=None,
                    help="chain sizes of the scaling section (default 4,8,16,32; 4,8 with --quick)")
    ap.add_argument("--sections", default=",".join(s.name for s in SECTIONS),
                    help="comma-separated sections to run: "
                         + ", ".join(f"{s.name} ({s.help})" for s in SECTIONS))
    ap.add_argument("--model", default=str(PAPER_MODEL),
                    help="model TOML or shipped name (default the paper's; paper_4body_bem: the "
                         "BEM hydrodynamics option, per call with its radiation states)")
    ap.add_argument("--scenario", default=str(ALL_LOADS),
                    help="scenario of the per-call measures (default all-loads-T15)")
    ap.add_argument("--run-scenario", default=RUN_SCENARIO,
                    help="scenario file or shipped name of the whole-scenario measure "
                         "(default static-seq-15)")
    ap.add_argument("--batch-sizes", default=None,
                    help="cases per batch of the batch section (default "
                         + ",".join(map(str, BATCH_SIZES)) + "; "
                         + ",".join(map(str, QUICK_BATCH_SIZES)) + " with --quick)")
    ap.add_argument("--batch-scenario", default=None,
                    help="comma-separated scenario files or shipped names of the batch section "
                         "(default " + ",".join(BATCH_SCENARIOS) + "; the first only with "
                         "--quick; the fluctuating wind's seed varies over a batch)")
    ap.add_argument("--batch-cap", type=int, default=None,
                    help=f"most cases the one-by-one mode runs per batch size "
                         f"(default {BATCH_CAP})")
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: few calls, one repeat, a 0.5 s run, chains 4 and 8 only")
    a = ap.parse_args(argv)
    if a.engines is None:
        names = engines.available_engines()
    else:
        names = list(dict.fromkeys(e.strip() for e in a.engines.split(",") if e.strip()))
    if not names:
        raise OptionError("--engines", "at least one engine name", a.engines or "")
    for n in names:
        engines.engine_class(n)
    known = {s.name for s in SECTIONS}
    sections = tuple(dict.fromkeys(s.strip() for s in a.sections.split(",") if s.strip()))
    bad = [s for s in sections if s not in known]
    if bad or not sections:
        raise OptionError("--sections", "comma-separated names of "
                          + ", ".join(known), a.sections)
    opts = Options(engines=names, out=Path(a.out), model=resolve_model(a.model),
                   scenario=resolve_scenario(a.scenario), run_scenario=a.run_scenario,
                   sections=sections)
    if a.quick:
        opts = quick_options(opts)
    for flag, val, attr in (("--repeats", a.repeats, "repeats"), ("--rounds", a.rounds, "rounds"),
                            ("--points", a.points, "points")):
        if val is not None:
            if val < 1:
                raise OptionError(flag, "an integer >= 1", val)
            setattr(opts, attr, val)
    if a.sizes is not None:
        opts.sizes = _int_list(a.sizes, "--sizes")
    if a.batch_sizes is not None:
        try:
            bs = tuple(int(v) for v in a.batch_sizes.split(",") if v.strip())
        except ValueError:
            bs = ()
        if not bs or min(bs) < 1:
            raise OptionError("--batch-sizes", "comma-separated integers >= 1", a.batch_sizes)
        opts.batch_sizes = bs
    if a.batch_scenario is not None:
        names = tuple(dict.fromkeys(v.strip() for v in a.batch_scenario.split(",") if v.strip()))
        if not names:
            raise OptionError("--batch-scenario", "comma-separated scenario files or names",
                              a.batch_scenario)
        opts.batch_scenarios = names[:1] if a.quick else names
    if a.batch_cap is not None:
        if a.batch_cap < 1:
            raise OptionError("--batch-cap", "an integer >= 1", a.batch_cap)
        opts.batch_cap = a.batch_cap
    resolve_scenario(opts.run_scenario)
    for name in opts.batch_scenarios:
        resolve_scenario(name)
    return opts


def main(argv=None) -> int:
    try:
        opts = parse_args(argv)
        # input errors of the files now, before any timing
        System.from_files(opts.model, opts.scenario)
        System.from_files(opts.model, resolve_scenario(opts.run_scenario))
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    # the run's hold on its folder: a lock (a second run into it is refused) and the manifest
    # of what it wrote; the sections are independent, so an earlier run's files are kept
    try:
        folder = OutputFolder(opts.out, "fmb-bench",
                              list(sys.argv) if argv is None else ["fmb-bench", *argv]).open()
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    failed = False
    written = []
    try:
        for s in SECTIONS:
            if s.name not in opts.sections:
                continue
            res = s.run(opts)
            for line in res.lines:
                print(line)
            print()
            failed |= res.failed
            written += res.files
        folder.status = "complete"
    except KeyboardInterrupt:
        folder.status = "interrupted"
        raise
    finally:
        for note in folder.close():
            print(f"note: {note}", file=sys.stderr)
    print("wrote " + ", ".join(str(p) for p in written))
    if failed:
        print("some engines failed: see the 'error' rows and their notes", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
