"""Checks of the lean ``drake`` adapter (issue 17): agreement with ``hmm`` per call, and the
per-call cost of the adapter against the raw Drake calls it makes.

``python -m validation.drake_lean compare``  every shipped paper model (plain, [hydrodynamics])
    and every test model in tests/data/models: ``drake`` (and ``drake-native``'s per-call path)
    against ``hmm`` at random states and times, the worst relative difference per model.
``python -m validation.drake_lean time [--baseline ROOT]``  the adapter against the raw calls,
    interleaved in one process after warm-up (see engines/drake's module docstring for what
    "raw" is), plain and with the hydrodynamics; with ``--baseline`` another checkout's
    adapter (e.g. a worktree of the commit before) in the same rounds.
``python -m validation.drake_lean native [--baseline ROOT]``  drake-native's cost per
    integrator stage and the share of it in the stage system's callback.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _scenario(model, waves="eq25"):
    """A scenario that exercises every load: every joint moves, waves, fluctuating wind."""
    from hmm_core.scenario import load_scenario_data

    stages = []
    for k, b in enumerate(model.bodies[1:], start=1):
        stages.append({"joint": b.name, "start": 0.1 * k, "end": 0.1 * k + 2.0,
                       "delta_deg": (-1) ** k * (60.0 + 20.0 * k)})
    data = {"name": "drake-lean", "t_end": 3.0, "dt": 0.005, "output_dt": 0.05,
            "waves": {"height": 0.6, "period": 4.0, "excitation": waves},
            "wind": {"mean_speed": 9.0, "fluctuating": {"seed": 3}}}
    if stages:
        data["spreading"] = {"form": "custom", "stage": stages}
    return load_scenario_data(data, model, "drake-lean")


def systems():
    """``{name: System}``: the paper model, its BEM twin, the test models."""
    from hmm_core import System
    from hmm_core.model import load_model

    out = {}
    for path, waves in [(ROOT / "models" / "paper_4body.toml", "eq25"),
                        (ROOT / "models" / "paper_4body_bem.toml", "bem")]:
        m = load_model(path)
        out[path.stem] = System(m, _scenario(m, waves))
    for path in sorted((ROOT / "tests" / "data" / "models").glob("*.toml")):
        m = load_model(path)
        out[path.stem] = System(m, _scenario(m))
    return out


def _rel(a, b, floor):
    if a.size == 0:
        return 0.0
    scale = max(float(np.max(np.abs(a))), float(np.max(np.abs(b))), floor)
    return float(np.max(np.abs(a - b))) / scale


def compare(count=300, seed=0, names=("drake", "drake-native")):
    import engines
    from hmm_core.errors import NotApplicable

    rng = np.random.default_rng(seed)
    worst = 0.0
    for label, system in systems().items():
        ref = engines.get_engine("hmm", system)
        m = system.loads.aux_size
        built = {}
        for n in names:
            try:
                built[n] = engines.get_engine(n, system)
            except NotApplicable:
                pass
        errs = {n: [0.0, 0.0] for n in built}
        y0 = system.initial_base_state
        for _ in range(count):
            t = float(rng.uniform(0.0, system.scenario.t_end))
            y = y0 + np.concatenate((rng.uniform([-0.5, -0.3, -0.4], [0.5, 0.3, 0.4]),
                                     rng.uniform(-0.6, 0.6, 3)))
            z = rng.normal(size=m) * 0.05 if m else None
            a0, t0 = (ref.accelerations(t, y, z) if m else ref.accelerations(t, y))
            for n, e in built.items():
                a1, t1 = (e.accelerations(t, y, z) if m else e.accelerations(t, y))
                errs[n][0] = max(errs[n][0], _rel(np.asarray(a1), a0, 1e-9))
                errs[n][1] = max(errs[n][1], _rel(np.asarray(t1), t0, 1e-6))
        for n, (ea, et) in errs.items():
            worst = max(worst, ea, et)
            print(f"{label:18s} {n:13s} n={system.model.n} aux={m:3d}  "
                  f"base acc {ea:9.2e}  torques {et:9.2e}")
        for n in names:
            if n not in built:
                print(f"{label:18s} {n:13s} n/a (refuses the model's option)")
    print(f"worst relative difference: {worst:.2e}")
    return worst


def _interleaved(funcs: dict, rounds=15, number=2000):
    """Median µs per call of each function, timed in interleaved rounds after warm-up."""
    for f in funcs.values():
        for _ in range(200):
            f()
    samples = {k: [] for k in funcs}
    for _ in range(rounds):
        for k, f in funcs.items():
            t0 = time.perf_counter()
            for _ in range(number):
                f()
            samples[k].append((time.perf_counter() - t0) / number * 1e6)
    return {k: float(np.median(v)) for k, v in samples.items()}


def _old_module(path):
    """The ``engines.drake`` module of another checkout (``path``: its root), loaded beside
    this one as ``drake_baseline`` (for before/after timings in one process)."""
    import importlib.util
    import shutil
    import tempfile

    # a copy in a temporary folder: numba's on-disk cache of the copy (under this module
    # name) must not land beside the other checkout's own module
    tmp = Path(tempfile.mkdtemp(prefix="drake_baseline_"))
    shutil.copy(Path(path) / "engines" / "drake" / "__init__.py", tmp / "drake_baseline.py")
    spec = importlib.util.spec_from_file_location("drake_baseline", tmp / "drake_baseline.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["drake_baseline"] = mod
    spec.loader.exec_module(mod)
    return mod


def time_per_call(rounds=15, number=2000, baseline=None):
    """µs per ``accelerations`` call of the adapter and of its raw Drake calls
    (``DrakeEngine.raw_calls``), interleaved in rounds; with ``baseline`` (another
    checkout's root) its adapter in the same rounds."""
    import engines

    old = _old_module(baseline) if baseline else None
    out = {}
    sy = systems()
    for label in ("paper_4body", "paper_4body_bem"):
        system = sy[label]
        e = engines.get_engine("drake", system)
        m = system.loads.aux_size
        rng = np.random.default_rng(1)
        t = 1.3
        y = system.initial_base_state + np.array([0.1, 0.05, 0.1, 0.2, -0.1, 0.1])
        z = rng.normal(size=m) * 0.05 if m else None
        funcs = {"adapter": (lambda e=e: e.accelerations(t, y, z)) if m
                 else (lambda e=e: e.accelerations(t, y))}
        funcs["adapter"]()
        funcs["raw"] = e.raw_calls()
        if old is not None:
            eo = old.DrakeEngine(system)
            funcs["before"] = ((lambda: eo.accelerations(t, y, z)) if m
                               else (lambda: eo.accelerations(t, y)))
        out[label] = r = _interleaved(funcs, rounds, number)
        line = (f"{label:18s} adapter {r['adapter']:7.2f} us  raw {r['raw']:7.2f} us  "
                f"ratio {r['adapter'] / r['raw']:5.2f}")
        if old is not None:
            line += f"  (before: {r['before']:7.2f} us, {r['before'] / r['raw']:5.2f} x raw)"
        print(line)
    h = out["paper_4body_bem"]["adapter"] / out["paper_4body"]["adapter"]
    print(f"hydrodynamics / plain (adapter): {h:5.2f}")
    return out


def time_native(t_end=2.0, rounds=3, baseline=None):
    """drake-native on the paper model (all loads, ``t_end`` s): wall time per integrator
    stage, and the share of a run spent in the stage system's callback (``_Stage._evaluate``
    and what it calls); with ``baseline``, the other checkout's engine in the same rounds."""
    from hmm_core import System

    system = System.from_files(ROOT / "models" / "paper_4body.toml",
                               ROOT / "tests" / "data" / "paper-all-loads.toml"
                               ).with_scenario(t_end=t_end)
    import engines.drake as new
    mods = {"after": new}
    if baseline:
        mods = {"before": _old_module(baseline), **mods}
    res = {k: {"per_stage": [], "share": []} for k in mods}
    for mod in mods.values():
        mod.DrakeNativeEngine(system).simulate()          # warm-up (compiled kernels)
    for _ in range(rounds):
        for k, mod in mods.items():
            e = mod.DrakeNativeEngine(system)
            t0 = time.perf_counter()
            e.simulate()
            wall = time.perf_counter() - t0
            st = e.stage.stages
            spent = [0.0]
            inner = mod._Stage._evaluate

            def timed(self, *args, inner=inner):
                t1 = time.perf_counter()
                try:
                    return inner(self, *args)
                finally:
                    spent[0] += time.perf_counter() - t1
            mod._Stage._evaluate = timed
            try:
                e2 = mod.DrakeNativeEngine(system)
                t0 = time.perf_counter()
                e2.simulate()
                total = time.perf_counter() - t0
            finally:
                mod._Stage._evaluate = inner
            res[k]["per_stage"].append(wall / st * 1e6)
            res[k]["share"].append(spent[0] / total)
            res[k]["stages"] = st
    for k, r in res.items():
        print(f"drake-native {k:6s} {t_end} s all loads: {r['stages']} stages, "
              f"{np.median(r['per_stage']):7.1f} us per stage, in _Stage._evaluate "
              f"{100 * np.median(r['share']):4.1f} % of the run")
    return res


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("what", choices=["compare", "time", "native"])
    p.add_argument("--count", type=int, default=300)
    p.add_argument("--rounds", type=int, default=15)
    p.add_argument("--baseline", help="root of another checkout whose drake adapter is timed "
                   "in the same rounds (before/after)")
    a = p.parse_args(argv)
    if a.what == "compare":
        return 0 if compare(a.count) <= 1e-12 else 1
    if a.what == "time":
        time_per_call(a.rounds, baseline=a.baseline)
        return 0
    time_native(rounds=max(1, a.rounds // 5), baseline=a.baseline)
    return 0


if __name__ == "__main__":
    sys.exit(main())
