"""Compile every numba kernel once, on every path, split over the cores.

Usage::

    python -m validation.compile            # compile (or check) the kernels, say how long
    python -m validation.compile --force    # compile again even if the marker says done

The project's compiled code (``hmm_core``'s solver, batches and loads, the adapters'
kernels in ``engines``) is cached by numba on disk (``cache=True``). A kernel compiles the
first time a path reaches it with a new combination of argument types; left to itself, a
first run compiles what it happens to reach, and later runs compile again on the paths they
reach first (a BEM model, the batch kernel on threads, another engine). :func:`ensure`
instead *exercises every path once* on tiny cases of the shipped models (the plain paper
model and its BEM variant, every engine: one call, one step, a short run, batches on one
thread and on several), in two groups run side by side in two processes, and then writes a
marker file keyed by the source of every compiled module and the numba version. Later runs
find the marker and skip all this; a change of any compiled module (or of numba) makes a
new key, and the next run compiles again, once.

``validation/compare.py`` calls :func:`ensure` before its runs and prints, up front, that
it is compiling and how long it took; the test suite's ``conftest.py`` does the same once
per session.
"""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a script: make the repository importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

ROOT = Path(__file__).resolve().parent.parent
#: the modules whose compiled functions the marker covers (their source is the key)
COMPILED = ("hmm_core/kernels.py", "hmm_core/plane.py", "hmm_core/stepping.py",
            "hmm_core/batchkernel.py", "hmm_core/linalg.py", "hmm_core/integrate.py",
            "hmm_core/layout.py", "engines/common.py", "engines/pinocchio/__init__.py",
            "engines/mujoco/__init__.py", "engines/drake/__init__.py")
#: the two groups of paths, one per process
GROUPS = ("inhouse", "adapters")


def key() -> str:
    """The marker's key: a hash of the compiled modules' source and numba's version."""
    import numba

    h = hashlib.sha256(numba.__version__.encode())
    for rel in COMPILED:
        p = ROOT / rel
        h.update(rel.encode())
        h.update(p.read_bytes() if p.exists() else b"-")
    return h.hexdigest()[:20]


def marker_path() -> Path:
    """Where the marker lives: beside numba's cache of ``hmm_core`` (its ``__pycache__``, or
    ``NUMBA_CACHE_DIR`` when set), so that clearing the cache clears the marker too."""
    base = os.environ.get("NUMBA_CACHE_DIR")
    folder = Path(base) if base else ROOT / "hmm_core" / "__pycache__"
    return folder / f"floating-multibody-compiled-{key()}.ok"


def compiled() -> bool:
    """True when the marker of the current sources exists (every path compiled)."""
    try:
        return marker_path().exists()
    except OSError:
        return False


def exercise(group: str) -> None:
    """Run every path of ``group`` once on tiny cases (compiling or loading its kernels)."""
    import numpy as np

    import engines
    from hmm_core import System
    from hmm_core.batch import simulate_batch
    from hmm_core.errors import NotApplicable, SimulationError
    from validation import resolve_model, resolve_scenario

    plain = System.from_files(resolve_model("paper_4body"), resolve_scenario("all-loads-T15"))
    bem = System.from_files(resolve_model("paper_4body_bem"),
                            resolve_scenario("waves-T15-tau4-H0.6"))
    cases = []
    for s in (plain, bem):
        cases.append(s.with_scenario(t_end=2 * s.scenario.output_dt))
    if group == "inhouse":
        names = ("hmm",)
    else:
        names = [n for n in engines.available_engines() if n not in ("hmm", "hmm-reference")]
    for s in cases:
        y = np.array(s.initial_base_state, dtype=float)
        aux = np.zeros(s.loads.aux_size) if s.loads.aux_size else None
        for n in names:
            try:
                eng = engines.get_engine(n, s)
            except NotApplicable:
                continue
            eng.accelerations(0.5, y) if aux is None else eng.accelerations(0.5, y, aux)
            if hasattr(eng, "body_states"):
                eng.body_states(0.5, y)
            step = getattr(eng, "step", None)
            if step is not None:
                step(0.5, y, s.scenario.dt)
            try:
                engines.run(s, eng)
            except SimulationError:
                pass
        if group == "inhouse":
            s.loads.evaluate(0.5, engines.get_engine("hmm", s).body_states(0.5, y))
            s.scenario.schedule(0.5)
    if group == "inhouse":
        short = cases[0]
        simulate_batch([short, short], threads=False)
        simulate_batch([short] * 3, threads=True, workers=2)


def ensure(force: bool = False, say=None) -> float | None:
    """Compile every path once unless the marker says it is done; returns the seconds it
    took (None when nothing had to be done). ``say``: a callable for the one line said up
    front (default: stderr)."""
    if not force and compiled():
        return None
    say = say or (lambda line: print(line, file=sys.stderr, flush=True))
    say("first run on this machine (or of this code): compiling the numba kernels once, "
        "on every path, in 2 processes; this takes a minute or two on 2 cores, later runs "
        "skip it")
    t0 = time.perf_counter()
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    child = subprocess.Popen([sys.executable, "-m", "validation.compile", "--group",
                              GROUPS[0]], cwd=str(ROOT), env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        exercise(GROUPS[1])
    finally:
        _, err = child.communicate()
    if child.returncode != 0:
        raise RuntimeError("compiling the in-house kernels failed:\n" + (err or "")[-2000:])
    wall = time.perf_counter() - t0
    try:
        p = marker_path()
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(f"compiled in {wall:.1f} s\n", encoding="utf-8")
    except OSError:
        pass                       # a read-only install: the kernels are still cached
    return wall


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m validation.compile",
                                 description="Compile every numba kernel once (all paths).")
    ap.add_argument("--force", action="store_true", help="compile even if already done")
    ap.add_argument("--group", choices=GROUPS, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.group:
        exercise(a.group)
        return 0
    wall = ensure(force=a.force)
    print("kernels already compiled for this code" if wall is None
          else f"compiled in {wall:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
