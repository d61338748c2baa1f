"""Compiled once: after the session's compile (tests/conftest.py, validation/compile.py on the
paper model and its BEM variant), no path compiles a kernel again.

A fresh process runs every engine on models the compile never saw (one body, a massless
chain, a six-body tree, the held-out five-body model, the BEM model in waves) and the batch
kernel on another size; numba must load every kernel from its cache. A new kernel
specialisation (a read-only array, an int where a float was, another layout) on any of these
paths is a cache miss and fails the test, with the names of the kernels that compiled.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

_SCRIPT = r"""
import json, sys
import numpy as np
from numba.core.registry import CPUDispatcher

import engines
from hmm_core import System
from hmm_core.compiled.batch import simulate_batch
from hmm_core.problem.errors import NotApplicable, SimulationError

DATA, MODELS = sys.argv[1], sys.argv[2]


def misses():
    out = {}
    for name, mod in list(sys.modules.items()):
        if mod is None or not name.startswith(("hmm_core", "engines")):
            continue
        for obj in list(vars(mod).values()):
            if isinstance(obj, CPUDispatcher):
                n = sum(obj.stats.cache_misses.values())
                if n:
                    f = obj.py_func
                    out[f"{f.__module__}.{f.__qualname__}"] = n
    return out


cases = [(f"{DATA}/models/single_body.toml", f"{DATA}/corner-single.toml"),
         (f"{DATA}/models/massless_chain.toml", f"{DATA}/corner-chain.toml"),
         (f"{MODELS}/tree_6body.toml", f"{DATA}/tree-unfold.toml"),
         (f"{DATA}/models/heldout_5body.toml", f"{DATA}/corner-heldout.toml"),
         (f"{MODELS}/paper_4body_bem.toml", f"{DATA}/bem-waves.toml")]
ran = []
for model, scenario in cases:
    s = System.from_files(model, scenario)
    s = s.with_scenario(t_end=3 * s.scenario.output_dt)
    y = np.array(s.initial_base_state, dtype=float)
    aux = np.zeros(s.loads.aux_size) if s.loads.aux_size else None
    for name in engines.available_engines():
        try:
            eng = engines.get_engine(name, s)
        except NotApplicable:
            continue
        eng.accelerations(0.25, y) if aux is None else eng.accelerations(0.25, y, aux)
        if hasattr(eng, "step"):
            eng.step(0.25, y, s.scenario.dt)
        try:
            engines.run(s, eng)
        except SimulationError:
            pass
        ran.append(f"{name} on {model.rsplit('/', 1)[-1]}")
tree = System.from_files(f"{MODELS}/tree_6body.toml", f"{DATA}/tree-unfold.toml")
tree = tree.with_scenario(t_end=3 * tree.scenario.output_dt)
simulate_batch([tree] * 3, threads=False)
simulate_batch([tree] * 5, threads=True, workers=2)
ran.append("the batch kernel on tree_6body, one thread and two")
print(json.dumps({"ran": ran, "misses": misses()}))
"""


def test_no_path_compiles_again_after_the_session_compile():
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-c", _SCRIPT, str(ROOT / "tests" / "data"),
                        str(ROOT / "models")], cwd=str(ROOT), env=env, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    got = json.loads(r.stdout.strip().splitlines()[-1])
    # every engine ran on every model that it accepts: 5 models, at least the four exact
    # engines on each, and the batch kernel
    assert len(got["ran"]) >= 5 * 4 + 1, got["ran"]
    assert got["misses"] == {}, ("kernels compiled again on a path the session's compile "
                                 f"did not reach: {got['misses']}")


def test_the_compile_marker_covers_every_module_with_compiled_code():
    """The marker's key hashes the source of every module holding a numba kernel (or a
    layout they compile in): a module left out could change without a new key, and its
    kernels would then compile lazily in the middle of a run."""
    from validation.compile import COMPILED

    with_kernels = {str(p.relative_to(ROOT)) for pkg in ("hmm_core", "engines")
                    for p in (ROOT / pkg).rglob("*.py") if "njit" in p.read_text("utf-8")}
    assert with_kernels, "no module with numba kernels found"
    assert with_kernels <= set(COMPILED), sorted(with_kernels - set(COMPILED))
