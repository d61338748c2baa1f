"""Compile every numba kernel once, on every path, split over the cores.

Usage::

    python -m validation.compile                 # compile (or check) every path, say how long
    python -m validation.compile --tiers engines # the single-case paths only (compare.py's)
    python -m validation.compile --force         # compile again even if the markers say done

The project's compiled code (``hmm_core``'s solver, batches and loads, the adapters'
kernels in ``engines``) is cached by numba on disk (``cache=True``). A kernel compiles the
first time a path reaches it with a new combination of argument types; left to itself, a
first run compiles what it happens to reach, and later runs compile again on the paths they
reach first (a BEM model, another engine). :func:`ensure` instead *exercises every path of
a tier once* on tiny cases of the shipped models and writes a marker file keyed by the
tier, the source of every compiled module and the numba version. Later runs find the marker
and skip all this; a change of any compiled module (or of numba) makes a new key, and the
next run compiles again, once — and first removes every cached kernel of the project
(:func:`purge_stale`), because numba checks a cached kernel against its own source file
only, not against the callees it was compiled with. Every kernel has one array type per
argument on every path
(the packed model and case are writable arrays everywhere), so what one path compiled the
others load.

Two tiers: ``engines`` (every engine on the paper model and its BEM variant: one call, one
step, a short run; the in-house engine's paths and the adapters' in two processes side by
side: the in-house process builds its Systems, which compiles the loads, and the schedule,
while the adapters' process imports its engines' libraries and waits; only then does that
one build its Systems and engines, so that no kernel is compiled twice) and ``batch`` (the
batch kernel of many cases, on one thread and on several).
``validation/compare.py`` ensures ``engines`` before its runs and says so up front, with
the time it took; ``validation/sweep.py`` and the test suite (``tests/conftest.py``, once
per session) ensure both.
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
COMPILED = ("hmm_core/problem/geometry.py", "hmm_core/compiled/kernels.py", "hmm_core/compiled/batchkernel.py",
            "hmm_core/compiled/linalg.py",
            "hmm_core/reference/integrate.py", "hmm_core/compiled/layout.py", "engines/common.py",
            "engines/hmm/__init__.py", "engines/pinocchio/__init__.py",
            "engines/mujoco/__init__.py", "engines/drake/__init__.py")
#: the tiers of paths: ``engines`` (every engine, one case at a time: what compare.py and
#: the benchmark's engine section reach) in two groups run side by side, and ``batch`` (the
#: batch kernel of many cases: sweeps, the runner's batches) in one
TIERS = {"engines": ("inhouse", "adapters"), "batch": ("batch",)}


def key(tier: str = "engines") -> str:
    """The marker's key: a hash of the tier, the compiled modules' source and numba's
    version."""
    import numba

    h = hashlib.sha256((tier + numba.__version__).encode())
    for rel in COMPILED:
        p = ROOT / rel
        h.update(rel.encode())
        h.update(p.read_bytes() if p.exists() else b"-")
    return h.hexdigest()[:20]


def marker_path(tier: str = "engines") -> Path:
    """Where the marker lives: beside numba's cache of ``hmm_core`` (its ``__pycache__``, or
    ``NUMBA_CACHE_DIR`` when set), so that clearing the cache clears the marker too."""
    base = os.environ.get("NUMBA_CACHE_DIR")
    folder = Path(base) if base else ROOT / "hmm_core" / "__pycache__"
    return folder / f"floating-multibody-compiled-{tier}-{key(tier)}.ok"


def compiled(tier: str = "engines") -> bool:
    """True when the marker of ``tier`` for the current sources exists."""
    try:
        return marker_path(tier).exists()
    except OSError:
        return False


def purge_stale() -> list:
    """Remove numba's cache files of the project's modules and the markers of earlier
    versions of the code (returns the paths removed).

    numba keys a cached kernel by its own source file only: a kernel whose callee in
    *another* module changed would be loaded as it was compiled, with the old callee. So
    when the compiled sources change (a new marker key), every cached kernel of the project
    is compiled anew. Only the default cache location (``__pycache__`` beside the sources)
    is purged; with ``NUMBA_CACHE_DIR`` set, clear that folder by hand after an update."""
    removed = []
    if os.environ.get("NUMBA_CACHE_DIR"):
        return removed
    for pkg in ("hmm_core", "engines"):
        for f in (ROOT / pkg).rglob("__pycache__/*"):
            if f.suffix in (".nbi", ".nbc") or (f.name.startswith("floating-multibody-compiled-")
                                                and f.suffix == ".ok"):
                try:
                    f.unlink()
                    removed.append(f)
                except OSError:
                    pass
    return removed


def _systems():
    """The tiny cases every group exercises: the paper model in all loads and its BEM
    variant in waves, each two output rows long."""
    from hmm_core import System
    from validation import resolve_model, resolve_scenario

    plain = System.from_files(resolve_model("paper_4body"), resolve_scenario("all-loads-T15"))
    plain = plain.with_scenario(t_end=2 * plain.scenario.output_dt)
    bem = System.from_files(resolve_model("paper_4body_bem"),
                            resolve_scenario("waves-T15-tau4-H0.6"))
    bem = bem.with_scenario(t_end=2 * bem.scenario.output_dt)
    return plain, bem


def _engines(group: str, systems) -> list:
    """The engines of ``group`` built on each of ``systems`` (``[(engine, system)]``)."""
    import engines
    from hmm_core.problem.errors import NotApplicable

    # the in-house process also takes Pinocchio's few kernels: the two then take about the
    # same time (MuJoCo's and Drake's adapters have the most kernels)
    names = [n for n in engines.available_engines() if n != "hmm-reference"
             and (n in ("hmm", "pinocchio")) == (group == "inhouse")]
    built = []
    for s in systems:
        for n in names:
            try:
                built.append((engines.get_engine(n, s), s))
            except NotApplicable:
                continue
    return built


def _exercise_shared(plain) -> None:
    """The kernels every group calls first: building the Systems compiled the loads (their
    equilibrium solve calls them); the schedule here. The other process waits for these
    before it builds its Systems, and then loads them from the cache."""
    plain.scenario.schedule(0.5)


def _exercise_engines(built) -> None:
    """Every path of each built engine once: one call, its body states, one step, a run."""
    import numpy as np

    import engines
    from hmm_core.problem.errors import SimulationError

    for eng, s in built:
        y = np.array(s.initial_base_state, dtype=float)
        aux = np.zeros(s.loads.aux_size) if s.loads.aux_size else None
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


def exercise(group: str, wait=None, after_shared=None) -> None:
    """Run every path of ``group`` once on tiny cases (compiling or loading its kernels).

    ``"inhouse"``: the shared kernels first (:func:`_exercise_shared`; ``after_shared``, if
    given, is called then), then engines hmm and pinocchio (one call, one step, a run, the
    body states) on the paper model and its BEM variant;
    ``"adapters"``: the MuJoCo and Drake engines on both (``wait``, if given, is
    called after the engines' libraries are imported and before any kernel runs: the
    in-house process compiles the shared kernels meanwhile); ``"batch"``: the batch kernel
    on one thread and on several."""
    if wait is not None:
        import engines

        engines.available_engines()                 # imports the engines' libraries
        wait()
    plain, bem = _systems()
    if group == "batch":
        from hmm_core.compiled.batch import simulate_batch

        simulate_batch([plain, plain], threads=False)
        simulate_batch([plain] * 3, threads=True, workers=2)
        return
    if group == "inhouse":
        _exercise_shared(plain)
        if after_shared is not None:
            after_shared()
    _exercise_engines(_engines(group, (plain, bem)))


def _release(child) -> None:
    """Tell a waiting group's process (``--wait``) that the shared kernels are compiled."""
    try:
        child.stdin.write("go\n")
        child.stdin.flush()
    except (BrokenPipeError, ValueError):
        pass                        # it has ended already: communicate() reports how


def ensure(tiers=("engines",), force: bool = False, say=None,
           lead: str = "first run on this machine (or of this code)") -> float | None:
    """Compile every path of ``tiers`` once unless their markers say it is done; returns the
    seconds it took (None when nothing had to be done). The groups of the tiers run side by
    side, at most two at a time (one in this process). ``say``: a callable for the one line
    said up front (default: stderr), which begins with ``lead`` (why it compiles)."""
    todo = [t for t in tiers if force or not compiled(t)]
    if not todo:
        return None
    if force or not any(compiled(t) for t in TIERS):
        purge_stale()              # a new version of the code: no cached kernel survives
    say = say or (lambda line: print(line, file=sys.stderr, flush=True))
    groups = [g for t in todo for g in TIERS[t]]
    say(f"{lead}: compiling the numba kernels once (" + ", ".join(todo)
        + f" paths, {len(groups)} group{'s' if len(groups) > 1 else ''}, at most 2 at a time, "
        "about a minute on 2 cores); later runs skip it")
    t0 = time.perf_counter()
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    pending = list(groups)
    while pending:
        here = pending.pop(0)
        other = pending.pop(0) if pending else None
        child = None
        if other is not None:
            # the other group builds its engines, then waits on its stdin until this one
            # has compiled the shared kernels (see exercise)
            child = subprocess.Popen([sys.executable, "-m", "validation.compile", "--group",
                                      other, "--wait"], cwd=str(ROOT), env=env,
                                     stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.PIPE, text=True)
        try:
            if child is not None and here == "inhouse":
                exercise(here, after_shared=lambda: _release(child))
            else:
                if child is not None:
                    _release(child)
                exercise(here)
            if child is not None:
                _, err = child.communicate()
        except BaseException:
            if child is not None and child.poll() is None:   # Ctrl-C, SIGTERM or an error
                child.kill()                   # here: the other group's compilation stops too
                child.communicate()
            raise
        if child is not None and child.returncode in (-2, -15, 130, 143):
            raise KeyboardInterrupt        # the other group was stopped by Ctrl-C or SIGTERM
        if child is not None and child.returncode != 0:
            raise RuntimeError(f"compiling the kernels of group {other} failed:\n"
                               + (err or "")[-2000:])
    wall = time.perf_counter() - t0
    for t in todo:
        try:
            p = marker_path(t)
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text(f"compiled in {wall:.1f} s\n", encoding="utf-8")
        except OSError:
            pass                   # a read-only install: the kernels are still cached
    return wall


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m validation.compile",
                                 description="Compile every numba kernel once (all paths).")
    ap.add_argument("--force", action="store_true", help="compile even if already done")
    ap.add_argument("--group", choices=[g for gs in TIERS.values() for g in gs],
                    help=argparse.SUPPRESS)
    ap.add_argument("--wait", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--tiers", default="engines,batch",
                    help="comma-separated tiers of paths: engines, batch (default both)")
    a = ap.parse_args(argv)
    if a.group:
        exercise(a.group, wait=sys.stdin.readline if a.wait else None)
        return 0
    tiers = [t.strip() for t in a.tiers.split(",") if t.strip()]
    bad = [t for t in tiers if t not in TIERS]
    if bad:
        print(f"error: --tiers: unknown tier {bad[0]!r} (expected engines, batch)",
              file=sys.stderr)
        return 2
    wall = ensure(tiers, force=a.force, lead="installing")
    print("kernels already compiled for this code" if wall is None
          else f"compiled in {wall:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
