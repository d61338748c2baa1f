"""Run scenarios on several engines, write the result tables and the agreement report.

Usage::

    python validation/compare.py [--model PATH_OR_NAME] [--scenario PATH_OR_NAME ...]
                                 [--engines hmm,pinocchio,...|all] [--out DIR] [--jobs N]
    python -m validation.compare ...        # the same, from any folder
    fmb-compare ...                         # the same, once the package is installed

Writes ``DIR/<scenario>/<engine>.csv`` (the result table: t, sway, heave,
roll, M2…Mn, q2…qn, wind_speed), the report (``report.html``, ``report.md``,
``agreement.json``) and prints the peaks of sway, heave, roll and the joint
torques, in scenario order. The runs are spread over the cores (a process
pool). Files are written atomically. The run holds ``DIR`` while it runs (a
second run into it is refused), lists what it wrote in ``DIR/manifest.json``
and removes what an earlier run wrote there and this one did not (only the
files of the earlier run's manifest, unchanged): docs/cli.md, "The output
folder".

``--quantities`` and ``--tolerance TIER=VALUE`` choose what is compared and against what,
``--quiet`` leaves only the verdict line and the closing line (docs/cli.md, "Choosing what to
compare").

Exit status: 0 every run finished (whatever the agreement's verdict); 1 a run stopped (capsize, runaway,
non-finite state: its rows so far are kept); 2 bad input (one line on stderr
naming the file and the key, or the option); 3 an internal error (a bug: one
line, the traceback in ``DIR/error.log``); 130 interrupted (Ctrl-C or
SIGTERM: the finished runs' tables and a report of them are kept).
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import signal
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

if __package__ in (None, ""):  # run as a script: make the repository importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    import validation  # noqa: E402,F401 - first: its start-up signal handling (_startup.py)

# Only what the listings and --help need is imported here (they answer in a fraction of a
# second: docs/cli.md); the solver, the numba kernels, the engines' backends, pandas and the
# report's matplotlib are imported by the functions that run something.
import engines  # noqa: E402
from engines.runner import (Case, Processes, Serial, build_engine, cores, one_line,  # noqa: E402
                            run_cases)
from hmm_core.problem.errors import InputError, NotApplicable, SimulationError  # noqa: E402
from hmm_core.problem.shipped import describe  # noqa: E402
from validation import (DEFAULT_ENGINES, DEFAULT_SET, MODEL_DIR, REFERENCE_DIR,  # noqa: E402
                        SCENARIO_DIR, OptionError, model_names, resolve_model,
                        resolve_scenario, scenario_names)
from validation.reporting.agreement import TOLERANCE, model_quantities  # noqa: E402
from validation.output.files import (OutputFolder, check_out_option, remove_stale_tmp,  # noqa: E402
                              unique_names, write_csv_atomic, write_text_atomic)

EXIT_OK, EXIT_STOPPED, EXIT_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
ERROR_LOG = "error.log"
#: relative cost of one RK4 step per engine (docs/bench.md, the paper's model; used only to
#: start the longest runs first so that the cores stay busy until the end)
COST = {"hmm": 0.07, "hmm-reference": 10.0, "hmm-bem": 0.5}
#: the engine of --bem's column (the in-house solver: the fastest with the option)
BEM_ENGINE = "hmm"


def prog_name() -> str:
    """How the user called this tool (for usage lines and messages)."""
    argv0 = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else ""
    if argv0.startswith("fmb-"):
        return argv0
    spec = getattr(sys.modules.get("__main__"), "__spec__", None)
    if spec is not None and spec.name == "validation.compare":
        return "python -m validation.compare"
    return "python validation/compare.py"


EPILOG = """\
examples:
  {prog}                                  the default set on the default engines
  {prog} --scenario static-seq-90 --scenario waves-T60-tau3-H0.8
  {prog} --engines hmm,pinocchio --out results/two
  {prog} --engines all                    every engine, hmm-reference included
  {prog} --model my_model.toml --scenario my_case.toml
  {prog} --suite paper                    every case of the paper + the reproduction table
  {prog} --suite paper --bem              ... with a column of the same cases with BEM hydrodynamics
  {prog} --model paper_4body_bem --scenario static-seq-15   the BEM option (native steppers n/a)
  {prog} --quantities roll,M3 --tolerance native=1e-5   compare roll and M3 only, looser native tier
  {prog} --quiet                          the verdict line and the closing line only
  {prog} --list-scenarios                 the shipped scenarios (names for --scenario)

default set of scenarios: {default_set}
default engines: {default_engines} (the first is the reference of the agreement lines)
a failed agreement (verdict FAIL) exits 0 when every run finished: read the verdict line

exit status:
  0    every run finished
  1    a run stopped (capsize, runaway or non-finite state; its rows so far are kept)
  2    bad input: one line naming the file and the key, or the option (or the folder in use)
  3    internal error (a bug): one line; the traceback is in OUT/{log}
  130  interrupted (Ctrl-C, SIGTERM): the finished runs and a report of them are kept
"""


class _Parser(argparse.ArgumentParser):
    """argparse with errors in the one-line form of every other input error."""

    def error(self, message):
        self.exit(EXIT_INPUT, f"error: {message} (see {self.prog} --help)\n")


def parse_args(argv=None):
    prog = prog_name()
    ap = _Parser(
        prog=prog, formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Simulate scenarios of a floating multibody model on several engines, "
                    "write the result tables and a report of how far apart the engines are.",
        epilog=EPILOG.format(prog=prog, default_set=", ".join(DEFAULT_SET),
                             default_engines=",".join(DEFAULT_ENGINES), log=ERROR_LOG))
    ap.add_argument("--model", default="paper_4body", metavar="PATH_OR_NAME",
                    help="model TOML file, or the name of a shipped model (default: paper_4body, "
                         "the paper's system; see --list-models)")
    ap.add_argument("--scenario", action="append", metavar="PATH_OR_NAME",
                    help="scenario TOML file, or the name of a shipped scenario (repeatable; "
                         "default: the default set; see --list-scenarios)")
    ap.add_argument("--engines", default=",".join(DEFAULT_ENGINES), metavar="LIST",
                    help="comma-separated engine names, or 'all' (default: "
                         + ",".join(DEFAULT_ENGINES) + "; see --list-engines)")
    ap.add_argument("--out", default="results", metavar="DIR",
                    help="output folder (default: results, in the current folder)")
    ap.add_argument("--jobs", type=int, default=None, metavar="N",
                    help="worker processes (default: one per core); 1 runs everything in this "
                         "process")
    ap.add_argument("--quantities", metavar="LIST",
                    help="comma-separated quantities to compare and report: any of sway, heave, "
                         "roll, M2…Mn (the model's joint torques; default: all of them)")
    ap.add_argument("--tolerance", action="append", metavar="TIER=VALUE",
                    help="override a tier's tolerance, a positive fraction of each signal's "
                         "range (repeatable; tiers: "
                         + ", ".join(f"{k} {v:g}" for k, v in TOLERANCE.items())
                         + " by default; the last value of a tier counts)")
    ap.add_argument("--quiet", action="store_true",
                    help="print only the verdict line (stdout), the closing 'done in' line, "
                         "errors and warning notes (stderr): no run, peak or agreement lines, "
                         "no progress")
    ap.add_argument("--no-plots", action="store_true", help="write the report without figures")
    ap.add_argument("--figure-format", choices=["png", "png2x", "svg", "pdf"], default="png",
                    help="figures/ as png (default: 150 dpi, embedded in report.html), png2x "
                         "(300 dpi: sharp on high-density screens, twice the size), svg "
                         "(vector, embedded in report.html: sharp at any size and density) or "
                         "pdf (vector, for print, beside the png that report.html embeds)")
    ap.add_argument("--animate", action="store_true",
                    help="also write <scenario>/animation.gif and frames.png (a strip of frames)")
    ap.add_argument("--suite", choices=["paper"],
                    help="run a named suite: 'paper' = every case of the paper (53 scenarios) "
                         "plus the paper-reproduction table")
    ap.add_argument("--bem", nargs="?", const="paper_4body_bem", default=None,
                    metavar="MODEL",
                    help="with --suite paper: also run every case on MODEL (default "
                         "paper_4body_bem: the paper's model with the base hull's BEM "
                         "hydrodynamics), its wave cases with waves.excitation = 'bem', on "
                         "engine hmm, and add an 'ours with BEM' column to the "
                         "paper-reproduction table")
    ap.add_argument("--band", type=int, default=None, metavar="N",
                    help="with --suite paper: the reconstruction band, N variants of the "
                         "paper's model over the plausible ranges of what the paper leaves "
                         "open (COM heights, hinges, damping; docs/report.md), each running "
                         "every case on engine hmm on a local Dask cluster (default 16; 0: no "
                         "band)")
    ap.add_argument("--update-reference", action="store_true",
                    help="with --suite paper: also rewrite the regression test's reference "
                         "validation/reference/paper_reproduction.csv (only on purpose)")
    ap.add_argument("--list-scenarios", action="store_true",
                    help="list the shipped scenarios with a one-line description, then exit")
    ap.add_argument("--list-engines", action="store_true",
                    help="list the engines and whether each backend imports here, then exit")
    ap.add_argument("--list-models", action="store_true",
                    help="list the shipped models, then exit")
    return ap.parse_args(argv)


# --------------------------------------------------------------------------- listings

def _table(rows, header) -> str:
    widths = [max(len(str(r[i])) for r in rows + [header]) for i in range(len(header) - 1)]
    fmt = "  ".join(f"{{:{w}s}}" for w in widths) + "  {}"
    return "\n".join(fmt.format(*map(str, r)) for r in [header] + rows)


def list_scenarios() -> str:
    rows = [(n, "yes" if n in DEFAULT_SET else "", describe(SCENARIO_DIR / f"{n}.toml"))
            for n in scenario_names()]
    return (_table(rows, ("scenario", "default", "description"))
            + f"\n\n{len(rows)} shipped scenarios in {SCENARIO_DIR}; give a name to --scenario, "
              "or the path of your own file.")


def list_models() -> str:
    rows = [(n, describe(MODEL_DIR / f"{n}.toml")) for n in model_names()]
    return (_table(rows, ("model", "description"))
            + f"\n\nin {MODEL_DIR}; give a name to --model, or the path of your own file.")


def _engine_doc(doc, name) -> str:
    """The first line of an engine class's docstring, without its ``Engine ``name``:`` lead."""
    import re

    line = (doc or "").strip().splitlines()[0] if (doc or "").strip() else ""
    line = re.sub(rf"^Engine ``{re.escape(name)}``:\s*", "", line)
    line = re.sub(r":\w+:`~?([^`]+)`", r"\1", line).replace("``", "")
    return line


def engine_source(name) -> tuple[str, list[str]]:
    """An engine class's docstring and the third-party packages its module imports at module
    level (``import x``, ``from x.y import z``, also inside a top-level ``try``), in order,
    read from the module's source: nothing of the engine or its backend is imported."""
    import ast
    import importlib.util

    module, cls = engines.ENGINES[name].split(":")
    spec = importlib.util.find_spec(module)          # imports the parent package only
    tree = ast.parse(Path(spec.origin).read_text(encoding="utf-8"))
    doc, packages = "", []
    own = {"engines", "hmm_core", "validation", "__future__"}
    todo = list(tree.body)
    while todo:
        node = todo.pop(0)
        if isinstance(node, ast.ClassDef) and node.name == cls:
            doc = ast.get_docstring(node) or ""
        elif isinstance(node, ast.Try):
            todo[:0] = node.body
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    continue
                names = [node.module]
            else:
                names = [a.name for a in node.names]
            for top in (n.split(".")[0] for n in names):
                if top not in own and top not in sys.stdlib_module_names \
                        and top not in packages:
                    packages.append(top)
    return doc, packages


def list_engines() -> str:
    """The engines, and whether each one's backend is found here.

    Found means :func:`importlib.util.find_spec` finds every third-party package the engine's
    module imports (:func:`engine_source`); nothing is imported, which keeps the listing
    under a second (importing every backend takes about 3 s, Drake's most of it).
    """
    import importlib.util

    rows = []
    for n in engines.ENGINES:
        doc, packages = engine_source(n)
        missing = [pkg for pkg in packages if importlib.util.find_spec(pkg) is None]
        here = "NO" if missing else "yes"
        what = (_engine_doc(doc, n) if not missing else
                f"not installed: {', '.join(missing)} (install it with 'pip install -e .')")
        rows.append((n, here, "yes" if n in DEFAULT_ENGINES else "", ", ".join(packages), what))
    return (_table(rows, ("engine", "found here", "default", "backend packages", "what it is"))
            + "\n\nfound here: every package of its backend is installed (looked up, not "
              "imported).\n--engines all runs every engine whose backend imports here (one "
              "found but failing to import is left out with a note).")


# --------------------------------------------------------------------------- one run

def peaks(frame, only=None) -> dict:
    """Signed peak (largest |value|) of sway, heave, roll and every torque column (``only``:
    those of --quantities)."""
    import numpy as np

    from validation.reporting.agreement import quantities

    out = {}
    for c in quantities(frame, only):
        v = frame[c].to_numpy()
        out[c] = float(v[np.argmax(np.abs(v))]) if len(v) else float("nan")
    return out


def _outcome_dict(o) -> dict:
    """A runner outcome as the fields this module prints and writes."""
    return {"engine": o.engine, "frame": o.frame(), "status": o.status, "stop": o.stop,
            "error": o.error, "kind": o.kind, "traceback": o.trace, "wall": o.wall,
            "batched": o.batched}


# --------------------------------------------------------------------------- signals

class Interrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM: stop, keep what finished."""


class _Signals:
    """SIGINT and SIGTERM raise :class:`Interrupted` in the main process (while installed).

    A worker process forked before its initializer ran inherits the handler:
    there SIGINT is ignored and SIGTERM ends the process at once.
    """

    def __init__(self):
        self.pid = os.getpid()
        self.received = None
        self.saved = {}

    def handler(self, signum, frame):
        if os.getpid() != self.pid:
            if signum == signal.SIGTERM:
                os._exit(128 + signum)
            return
        self.received = signum
        raise Interrupted(signal.Signals(signum).name)

    def __enter__(self):
        import threading

        if threading.current_thread() is threading.main_thread():
            for s in (signal.SIGINT, signal.SIGTERM):
                self.saved[s] = signal.signal(s, self.handler)
        return self

    def __exit__(self, *exc):
        for s, h in self.saved.items():
            signal.signal(s, h)
        return False


# --------------------------------------------------------------------------- the plan

@dataclass
class Task:
    """One run: scenario ``k`` (in scenario order) on ``engine``."""

    index: int
    k: int
    engine: str
    model_path: str
    scenario_path: str
    cost: float


@dataclass
class Plan:
    model_path: Path
    names: list
    paths: list                     # scenario files, in order
    scenarios: list                 # Scenario objects
    folders: list                   # output folder names (safe, unique)
    systems: list
    tasks: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    #: --bem: the systems of the BEM column (one per scenario, engine hmm), and its model
    bem_systems: list = field(default_factory=list)
    bem_model: Path | None = None
    #: --quantities: the quantities compared and reported (model order); None: all of them
    quantities: list | None = None
    #: --tolerance: the tiers overridden, ``{tier: fraction of range}`` ({} none)
    tolerance: dict = field(default_factory=dict)


def parse_quantities(text: str, valid: list[str]) -> list[str]:
    """``--quantities``: names of ``valid`` (case as in the tables, any case accepted), in
    ``valid``'s order; an unknown name is an :class:`OptionError` naming it and the valid ones."""
    expected = f"names of this model's quantities ({', '.join(valid)})"
    parts = [q.strip() for q in str(text).split(",") if q.strip()]
    if not parts:
        raise OptionError("--quantities", "a comma-separated list of " + expected, text)
    by_lower = {q.lower(): q for q in valid}
    chosen = []
    for q in parts:
        if q.lower() not in by_lower:
            raise OptionError("--quantities", expected, q)
        chosen.append(by_lower[q.lower()])
    return [q for q in valid if q in chosen]


def parse_tolerances(values: list[str]) -> dict:
    """``--tolerance TIER=VALUE`` (repeatable): ``{tier: value}``; the last value of a tier
    counts. A tier not of :data:`~validation.reporting.agreement.TOLERANCE` or a value that is not a
    positive finite number is an :class:`OptionError`."""
    import math

    tiers = ", ".join(TOLERANCE)
    out = {}
    for v in values or []:
        tier_name, sep, value = str(v).partition("=")
        tier_name = tier_name.strip()
        if not sep:
            raise OptionError("--tolerance", f"TIER=VALUE with TIER one of {tiers}", v)
        if tier_name not in TOLERANCE:
            raise OptionError("--tolerance", f"a tier of {tiers} before '='", tier_name)
        try:
            x = float(value)
        except ValueError:
            x = float("nan")
        if not (math.isfinite(x) and x > 0):
            raise OptionError("--tolerance", f"a positive finite fraction of range for "
                              f"{tier_name}", value.strip())
        out[tier_name] = x
    return out


def configuration_notes(systems) -> list[str]:
    """One note per BEM database whose configuration some of the runs leave (the joints move
    or are held elsewhere): which runs, how far, and what it means (docs/hydro.md)."""
    by_db: dict = {}
    for s in systems:
        if s.configuration_offset is not None:
            by_db.setdefault(Path(s.hydro.db.source).name, (s.hydro.configuration, []))[1].append(
                (s.scenario.name, s.configuration_offset))
    out = []
    for name, (cfg, runs) in by_db.items():
        worst = max(o for _, o in runs)
        shown = ", ".join(n for n, _ in runs[:3]) + (f" and {len(runs) - 3} more"
                                                     if len(runs) > 3 else "")
        out.append(f"the BEM database {name} was computed for the {cfg} configuration, but the "
                   f"joints of {shown} go up to {worst:.0f} deg away from it: its coefficients "
                   "are used as they are, valid only for small motions about that "
                   "configuration (docs/hydro.md)")
    return out


def _engine_names(text: str) -> tuple[list[str], list[str]]:
    """The engines asked for, and notes (engines of ``all`` that do not import here)."""
    parts = [e.strip() for e in text.split(",") if e.strip()]
    if not parts:
        raise OptionError("--engines", "at least one engine name, or 'all'", text)
    notes = []
    if parts == ["all"]:
        names = []
        for n in engines.ENGINES:
            try:
                engines.engine_class(n)
                names.append(n)
            except InputError as exc:
                notes.append(f"--engines all: {n} left out: its backend does not import here "
                             f"({exc.expected})")
        return names, notes
    names = list(dict.fromkeys(parts))
    for n in names:
        engines.engine_class(n)
    return names, notes


def make_plan(args) -> Plan:
    """Resolve and validate everything before anything runs (InputError on bad input)."""
    from hmm_core.problem.model import load_model
    from hmm_core.problem.scenario import load_scenario
    from hmm_core.problem.system import System
    from validation.paper import reproduction as paper

    names, notes = _engine_names(args.engines)
    overrides = parse_tolerances(args.tolerance)
    if args.jobs is not None and args.jobs < 1:
        raise OptionError("--jobs", "an integer >= 1", args.jobs)
    if args.update_reference and args.suite != "paper":
        raise OptionError("--update-reference", "--suite paper with it")
    if getattr(args, "band", None) is not None:
        if args.suite != "paper":
            raise OptionError("--band", "--suite paper with it")
        if args.band < 0:
            raise OptionError("--band", "an integer >= 0", args.band)
    check_out_option(args.out)
    for opt, value in [("--model", args.model), *(("--scenario", v) for v in args.scenario or [])]:
        if not str(value).strip():
            raise OptionError(opt, f"a file or the name of a shipped {opt[2:]} (see "
                              f"--list-{opt[2:]}s)", value)
    model_path = resolve_model(args.model, "--model")
    model = load_model(model_path)
    chosen = (parse_quantities(args.quantities, model_quantities(len(model.bodies)))
              if args.quantities is not None else None)
    wanted = list(args.scenario or [])
    if args.suite == "paper":
        wanted += paper.required_scenarios()
    elif not wanted:
        wanted = list(DEFAULT_SET)
    typed = {}                     # one per file; messages name it as the user typed it
    for s in wanted:
        p = resolve_scenario(s, "--scenario")
        typed.setdefault(p.resolve(), p)
    paths = list(typed.values())
    scenarios = [load_scenario(p, model) for p in paths]
    seen = {}
    for p, sc in zip(paths, scenarios):
        if sc.name in seen:
            raise InputError(p, "name", f"a scenario name that no other scenario of this run has "
                             f"({seen[sc.name]} is named {sc.name!r} too)", sc.name)
        seen[sc.name] = p
    folders = unique_names([sc.name for sc in scenarios])
    for sc, f in zip(scenarios, folders):
        if f != sc.name:
            shown = repr(sc.name) if len(sc.name) <= 60 else repr(sc.name[:57]) + "…"
            notes.append(f"scenario {shown} is written to the folder {f!r} (a safe, unique "
                         "folder name)")
    systems = [System(model, sc) for sc in scenarios]      # input errors now, not in a worker
    from hmm_core.problem.plausibility import plausibility_notes

    notes += plausibility_notes(model, systems[0].equilibrium)   # once per model: a unit slip?
    notes += configuration_notes(systems)
    bem_systems, bem_path = [], None
    if args.bem is not None:
        if args.suite != "paper":
            raise OptionError("--bem", "--suite paper with it")
        bem_path = resolve_model(args.bem, "--bem")
        bem_model = load_model(bem_path)
        if bem_model.hydrodynamics is None:
            raise OptionError("--bem", "a model with a [hydrodynamics] table (e.g. "
                              "paper_4body_bem)", args.bem)
        if Path(bem_path).resolve() != Path(model_path).resolve():
            notes += plausibility_notes(bem_model)
        for p in paths:
            sc = load_scenario(p, bem_model)
            if sc.waves is not None:
                sc = dataclasses.replace(sc, waves=dataclasses.replace(
                    sc.waves, excitation="bem", GM=None))
            bem_systems.append(System(bem_model, sc))
        notes += configuration_notes(bem_systems)
    tasks = []
    for k, (p, sc) in enumerate(zip(paths, scenarios)):
        steps = sc.t_end / sc.dt
        for e in names:
            tasks.append(Task(len(tasks), k, e, str(model_path), str(p),
                              steps * COST.get(e, 1.0)))
    return Plan(model_path, names, paths, scenarios, folders, systems, tasks, notes,
                bem_systems, bem_path, chosen, overrides)


def _cache_misses() -> int:
    """numba functions compiled (not loaded from the cache) in this process so far."""
    try:
        from numba.core.registry import CPUDispatcher
    except ImportError:  # pragma: no cover - numba is a dependency
        return 0
    n = 0
    for name, mod in list(sys.modules.items()):
        if mod is None or not (name.startswith("hmm_core") or name.startswith("engines")):
            continue
        for obj in list(vars(mod).values()):
            if isinstance(obj, CPUDispatcher):
                n += sum(obj.stats.cache_misses.values())
    return n


def warm_up(plan: Plan, jobs: int = 1) -> str | None:
    """Build and run every engine once on a one-step cut of the first scenario.

    This compiles (or loads from numba's cache) every kernel once, in this
    process, before the workers start (forked workers inherit them), and it
    raises the InputError of an engine that refuses the model (e.g. a model
    the MJCF generator cannot express) before anything runs. Returns the
    first-run note when kernels had to be compiled.
    """
    system = plan.systems[0]
    short = system.with_scenario(t_end=system.scenario.output_dt)
    before = _cache_misses()
    t0 = time.perf_counter()
    for e in plan.names:
        try:
            eng = build_engine(e, short)
        except NotApplicable:        # the engine refuses an option: each run says so (n/a)
            continue
        try:
            engines.run(short, eng)
        except SimulationError:
            pass
    for bs in plan.bem_systems[:1]:          # --bem: the hydrodynamic kernels too
        b_short = bs.with_scenario(t_end=bs.scenario.output_dt)
        engines.run(b_short, build_engine(BEM_ENGINE, b_short))
    wall = time.perf_counter() - t0
    if _cache_misses() > before:
        return (f"first run on this machine: {wall:.0f} s compiling the numba kernels "
                "(cached: later runs skip this)")
    return None


# --------------------------------------------------------------------------- output

def _summary_line(name, engine, outcome, path, only=None) -> str:
    wall = outcome["wall"]
    if outcome["status"] == "error":
        return f"{name:24s} {engine:13s} ERROR: {outcome['error']}  ({wall:.1f} s)"
    if outcome["status"] == "n/a":
        return f"{name:24s} {engine:13s} n/a: {outcome['error']}"
    frame = outcome["frame"]
    p = peaks(frame, only)
    torques = "  ".join(f"{c} {v:8.1f}" for c, v in p.items() if c.startswith("M"))
    motion = "  ".join(text for q, text in (
        ("sway", f"sway {p.get('sway', 0.0):+8.3f} m"),
        ("heave", f"heave {p.get('heave', 0.0):+7.3f} m"),
        ("roll", f"roll {p.get('roll', 0.0):+7.2f} deg")) if q in p)
    line = (f"{name:24s} {engine:13s} " + "  ".join(x for x in (
        motion, f"{torques} kN·m" if torques else "") if x) + f"  ({wall:.1f} s)")
    if outcome["status"] == "stopped":
        line += f"\n    STOPPED: {outcome['stop']['message']} ({len(frame)} rows kept in {path})"
    return line


def _agreement_lines(run, names, only=None, overrides=None) -> list[str]:
    """One line per engine against the first: the worst of the quantities compared (``only``:
    those of --quantities) against the pair tier's tolerance (with --tolerance's
    ``overrides``)."""
    from validation.reporting.agreement import compare_frames, tier, tolerances

    tols = tolerances(overrides)
    out = []
    ref = names[0]
    for other in names[1:]:
        a, b = run.frames.get(ref), run.frames.get(other)
        if a is None or b is None or not len(a) or not len(b):
            continue
        agr = compare_frames(a, b, only)
        if not agr:
            continue
        worst = max(agr, key=lambda q: agr[q]["rel_range"])
        tol = tols[tier(ref, other)]
        ok = all(v["rel_range"] <= tol for v in agr.values())
        out.append(f"    {run.name}: {other} vs {ref}: worst {worst} {agr[worst]['rel_range']:.2e} "
                   f"of range (max |Δ| {agr[worst]['max_abs']:.3g}); tolerance {tol:g}: "
                   + ("pass" if ok else "FAIL"))
    return out


class _Progress:
    """Progress on stderr: a bar on a terminal, else one line per finished run with its time.

    The result lines go to stdout in scenario order (a run's line waits for the
    runs before it).
    """

    def __init__(self, total: int, quiet: bool = False):
        self.total = total
        self.done = 0
        self.quiet = quiet             # --quiet: no bar, no per-run lines
        self.tty = sys.stderr.isatty() and not quiet
        self.bar = None
        if self.tty:
            try:
                from tqdm import tqdm

                self.bar = tqdm(total=total, desc="runs", unit="run", file=sys.stderr,
                                dynamic_ncols=True, leave=False)
            except ImportError:  # pragma: no cover - tqdm is a dependency
                self.bar = None
        self.partial = 0.0

    def say(self, text: str, err: bool = False) -> None:
        if self.quiet:
            return
        f = sys.stderr if err else sys.stdout
        if self.bar is not None:
            self.bar.write(text, file=f)
        else:
            print(text, file=f, flush=True)

    def fraction(self, frac: float) -> None:
        """Within-run progress of the run in this process (``--jobs 1``)."""
        if self.bar is not None:
            step = (self.done + frac) - self.bar.n
            if step > 0:
                self.bar.update(step)

    def finished(self, task: Task, name: str, outcome: dict) -> None:
        self.done += 1
        if self.bar is not None:
            self.bar.update(self.done - self.bar.n)
        elif not self.quiet:
            status = outcome["status"]
            print(f"[{self.done}/{self.total}] {name} {task.engine}: {status} in "
                  f"{outcome['wall']:.1f} s", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def _log_internal(out: Path | None, entries: list[str]) -> Path:
    """Write the tracebacks of internal errors to ``out/error.log`` (or a temporary file when
    the output folder cannot be written); returns the path."""
    text = "\n".join(entries)
    if out is not None:
        try:
            write_text_atomic(out / ERROR_LOG, text)
            return out / ERROR_LOG
        except InputError:
            pass
    fd, p = tempfile.mkstemp(prefix="fmb-compare-", suffix="-error.log")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    return Path(p)


def _internal_message(what: str, log: Path) -> str:
    return (f"internal error (a bug; please report it with the log): {what}; "
            f"the traceback is in {log}")


# --------------------------------------------------------------------------- main

def main(argv=None) -> int:
    state = {"out": None, "folder": None}
    signals = _Signals()
    try:
        # the signal handling covers everything main does, the option parsing, the listings
        # and the manifest included (before main, validation/_startup.py covers the imports)
        with signals:
            try:
                return _main(argv, state)
            finally:
                if state["folder"] is not None and not _close_folder(state):
                    return EXIT_INTERRUPTED        # noqa: B012 - instead of a traceback
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except Exception as exc:  # noqa: BLE001 - a bug: one line, the traceback in the log
        if signals.received is not None:
            # an error that a signal caused (KeyboardInterrupt inside a library's C code or an
            # import comes back as SystemError or a half-imported module): an interruption
            print(f"interrupted ({one_line(exc)})", file=sys.stderr)
            return EXIT_INTERRUPTED
        log = _log_internal(state["out"], [traceback.format_exc()])
        print(f"error: {_internal_message(one_line(exc), log)}", file=sys.stderr)
        return EXIT_INTERNAL


def _main(argv, state: dict) -> int:
    """main() inside its signal handling; ``state`` receives the output folder once open."""
    try:
        args = parse_args(argv)
    except SystemExit as exc:          # --help (0) or a one-line usage error (2)
        return int(exc.code or 0)
    args.argv = list(sys.argv) if argv is None else [prog_name(), *argv]
    args.t_main = time.perf_counter()
    if args.list_scenarios or args.list_engines or args.list_models:
        blocks = []
        if args.list_scenarios:
            blocks.append(list_scenarios())
        if args.list_models:
            blocks.append(list_models())
        if args.list_engines:
            blocks.append(list_engines())
        print("\n\n".join(blocks))
        return EXIT_OK
    folder = None
    try:
        plan = make_plan(args)
        # the run's hold on its folder: a lock (a second run into it is refused), the record
        # of what it writes, the manifest and the clean-up at the end (files.py)
        folder = state["folder"] = OutputFolder(args.out, "fmb-compare", args.argv,
                                                replaces_earlier=True).open()
        out = state["out"] = folder.path
        code = _run(args, plan, out, folder)
        folder.status = "interrupted" if code == EXIT_INTERRUPTED else "complete"
        return code
    except Interrupted:
        if folder is not None:
            folder.status = "interrupted"
        print("interrupted before any run started", file=sys.stderr)
        return EXIT_INTERRUPTED


def _close_folder(state: dict) -> bool:
    """On every exit path: the manifest, the lock released; False when a second Ctrl-C came
    while the manifest was being written (the lock is released all the same)."""
    try:
        for note in state["folder"].close():
            print(f"note: {note}", file=sys.stderr)
        return True
    except KeyboardInterrupt:
        print(f"interrupted again: {state['out'] / 'manifest.json'} was not written",
              file=sys.stderr)
        return False


def _run(args, plan: Plan, out: Path, folder: OutputFolder | None = None) -> int:
    """Warm up, run every task, then :func:`_finish` (the report, the exit status).

    ``folder``: the run's :class:`~validation.output.files.OutputFolder` (open, locked); None: the
    temporary files of a killed run are removed here.
    """
    from validation.reporting.report import ScenarioRuns, spreading_interval

    stale = folder.stale if folder is not None else remove_stale_tmp(out)
    if (out / ERROR_LOG).is_file():                  # the log of an earlier run's bug
        (out / ERROR_LOG).unlink()
    folder_notes = list(folder.notes) if folder is not None else []
    if folder is not None:
        folder.notes = []                  # printed here (close() would print them again)
    for n in plan.notes + folder_notes:
        print(f"note: {n}", file=sys.stderr)
    if stale:
        print(f"note: removed {len(stale)} temporary file(s) left in {out} by an interrupted "
              "run", file=sys.stderr)
    notes = list(plan.notes) + folder_notes
    jobs = min(args.jobs or cores(), len(plan.tasks))
    from validation.compile import ensure as compile_kernels

    quiet = bool(getattr(args, "quiet", False))
    # --quiet: the compilation's progress and time are not warnings (they stay in the
    # report's notes); every other note is printed
    compiled_in = compile_kernels(say=lambda line: quiet or print(
        f"note: {line}", file=sys.stderr, flush=True))
    if compiled_in is not None:
        note = (f"first run on this machine: {compiled_in:.0f} s compiling the numba kernels "
                "on every path (cached: later runs skip this)")
        if not quiet:
            print(f"note: {note}", file=sys.stderr)
        notes.append(note)
    compile_note = warm_up(plan, jobs)
    if compile_note and compiled_in is None:
        if not quiet:
            print(f"note: {compile_note}", file=sys.stderr)
        notes.append(compile_note)
    tasks = plan.tasks
    names = plan.names
    runs = [ScenarioRuns(folder, sc.duration, source=str(Path(p).resolve()), spreading=spreading_interval(sc))
            for folder, sc, p in zip(plan.folders, plan.scenarios, plan.paths)]
    outcomes: dict[int, dict] = {}
    internal: list[str] = []
    progress = _Progress(len(tasks), quiet=quiet)
    printed = 0

    def line(i: int) -> str:
        t = tasks[i]
        return _summary_line(runs[t.k].name, t.engine, outcomes[i],
                             out / runs[t.k].name / f"{t.engine}.csv", plan.quantities)

    def record(task: Task, outcome: dict) -> None:
        nonlocal printed
        r = runs[task.k]
        path = out / r.name / f"{task.engine}.csv"
        if outcome["frame"] is not None:
            write_csv_atomic(outcome["frame"], path)
            r.frames[task.engine] = outcome["frame"]
        r.status[task.engine] = outcome["status"]
        if outcome["stop"]:
            r.stops[task.engine] = outcome["stop"]
        if outcome["error"]:
            r.errors[task.engine] = outcome["error"]
        if outcome["traceback"]:
            internal.append(f"{r.name} / {task.engine}:\n{outcome['traceback']}")
        outcomes[task.index] = outcome
        progress.finished(task, r.name, outcome)
        while printed < len(tasks) and printed in outcomes:
            progress.say(line(printed))
            printed += 1

    interrupted = False
    t_start = time.perf_counter()
    if jobs > 1 and not quiet:
        print(f"{len(tasks)} runs ({_n(len(runs), 'scenario')} x {_n(len(names), 'engine')}) "
              f"on {jobs} worker processes", file=sys.stderr)
    cases = [Case(plan.systems[t.k].model, plan.systems[t.k].scenario, t.engine, key=t.index,
                  cost=t.cost) for t in tasks]
    bem_frames: dict = {}
    n_main = len(cases)
    for k, bs in enumerate(plan.bem_systems):          # --bem: engine hmm on the BEM model
        cases.append(Case(bs.model, bs.scenario, BEM_ENGINE, key=n_main + k,
                          cost=bs.scenario.t_end / bs.scenario.dt * COST.get("hmm-bem", 1.0)))

    def on_outcome(i, o):
        if i < n_main:
            record(tasks[i], _outcome_dict(o))
            return
        k = i - n_main
        name = plan.folders[k]
        d = _outcome_dict(o)
        if d["frame"] is not None:
            write_csv_atomic(d["frame"], out / "bem" / f"{name}.csv")
            if d["status"] == "ok":
                bem_frames[name] = d["frame"]
        if d["status"] != "ok":
            msg = d["error"] or (d["stop"] or {}).get("message", "")
            notes.append(f"--bem: {name} on {BEM_ENGINE}: {d['status']}: {msg} (left out of "
                         "the BEM column)")
        progress.say(f"{name:24s} {BEM_ENGINE + ' (BEM)':13s} {d['status']} in {d['wall']:.1f} s")

    executor = Processes(jobs) if jobs > 1 else Serial(progress=lambda c, f: progress.fraction(f))
    try:
        # every case alone: the single-case paths of the engines are what is compared (the
        # batch kernel of many cases is tested against them, tests/test_batchkernel.py), and
        # each run line then shows that run's own time
        run_cases(cases, executor, batch=False, on_outcome=on_outcome)
    except Interrupted:
        interrupted = True
    finally:
        progress.close()
    for i in range(printed, len(tasks)):      # finished after a gap (interrupted)
        if i in outcomes and not quiet:
            print(line(i))
    wall = time.perf_counter() - t_start
    args.timing = {"set-up": t_start - args.t_main, "runs": wall, "jobs": jobs}
    args.bem_frames = bem_frames
    try:
        return _finish(args, plan, out, runs, outcomes, internal, notes, interrupted, wall,
                       folder)
    except Interrupted:
        print(f"interrupted again: the report was not written; the finished runs' tables are "
              f"in {out}", file=sys.stderr)
        return EXIT_INTERRUPTED


def _n(k: int, word: str) -> str:
    return f"{k} {word}" + ("" if k == 1 else "s")


def _truncation(runs, plan, names) -> None:
    """With drake-native (the integration reference) and a fixed-step engine among the engines:
    each scenario's RK4 truncation error at dt and dt/2 (the fixed-step engine run again at
    dt/2, here; hmm when it ran, being the fastest) into ``ScenarioRuns.truncation``."""
    from validation.integration import REFERENCE, truncation_error

    fixed = [e for e in ("hmm", "pinocchio", "mujoco", "drake", "hmm-reference") if e in names]
    if REFERENCE not in names or not fixed:
        return
    for r, system in zip(runs, plan.systems):
        ref = r.frames.get(REFERENCE)
        if ref is None or r.status.get(REFERENCE) != "ok" or r.status.get(fixed[0]) != "ok":
            continue
        te = truncation_error(system, engine=fixed[0], reference_frame=ref)
        r.truncation = {"engine": te.engine, "dt": te.dt,
                        "quantities": {q: {"err": e.err, "err_half": e.err_half,
                                           "ratio": e.ratio} for q, e in te.quantities.items()}}


#: the reconstruction band's size without --band (docs/report.md)
DEFAULT_BAND = 16


def _diagnosed(args, rows, frames, say):
    """The table's rows with the diagnosis columns (validation.paper.diagnosis): its
    experiments on engine hmm in this process, the band on a local Dask cluster."""
    from validation.paper import diagnosis as paper_diagnosis

    n = DEFAULT_BAND if getattr(args, "band", None) is None else args.band
    t0 = time.perf_counter()
    cluster = executor = None
    try:
        if n > 0:
            cluster, executor = paper_diagnosis.dask_executor(args.jobs or cores())
        ex = paper_diagnosis.run(frames, band_n=n, band_executor=executor,
                                 bem_rows=[{"item": r["item"], "ours": r.get("ours_bem")}
                                           for r in rows if "ours_bem" in r])
    finally:
        if cluster is not None:
            cluster.close()
    out = paper_diagnosis.diagnose(rows, ex)
    say(f"paper diagnosis: readings, sensitivities and a band of {n} models in "
        f"{time.perf_counter() - t0:.0f} s")
    return out, paper_diagnosis.notes(out, ex)


def _finish(args, plan, out, runs, outcomes, internal, notes, interrupted, wall,
            folder=None) -> int:
    from validation.paper import reproduction as paper
    from validation.reporting.report import ReportContext, write_report

    names = plan.names
    tasks = plan.tasks
    quiet = bool(getattr(args, "quiet", False))

    def say(text: str) -> None:            # a line --quiet leaves out
        if not quiet:
            print(text)
    # any run that had not finished
    if interrupted:
        for t in tasks:
            if t.index not in outcomes:
                runs[t.k].status.setdefault(t.engine, "interrupted")
        missing = [t for t in tasks if t.index not in outcomes]
        print(f"interrupted: {len(outcomes)} of {len(tasks)} runs finished; their tables are "
              f"kept in {out}", file=sys.stderr)
        notes.append(f"interrupted after {wall:.0f} s: {len(outcomes)} of {len(tasks)} runs "
                     f"finished; not finished: "
                     + ", ".join(f"{runs[t.k].name}/{t.engine}" for t in missing[:20])
                     + (" …" if len(missing) > 20 else ""))
    ordered = []
    for r in runs:
        if interrupted and not any(st != "interrupted" for st in r.status.values()):
            continue
        r.frames = {e: r.frames[e] for e in names if e in r.frames}
        r.status = {e: r.status[e] for e in names if e in r.status}
        r.stops = {e: r.stops[e] for e in names if e in r.stops}
        r.errors = {e: r.errors[e] for e in names if e in r.errors}
        ordered.append(r)
        for line in _agreement_lines(r, names, plan.quantities, plan.tolerance):
            say(line)
    if not interrupted:
        _truncation(ordered, plan, names)
    context = ReportContext(argv=list(args.argv), model_path=str(plan.model_path),
                            engines=list(names), suite=args.suite, notes=notes,
                            interrupted=interrupted, quantities=plan.quantities,
                            tolerance=dict(plan.tolerance))
    ref = "hmm" if "hmm" in names else names[0]
    rows = None
    if args.suite == "paper":
        ref_frames = {r.name: r.frames[ref] for r in ordered if ref in r.frames}
        rows = paper.reproduction(ref_frames)
        context.reproduction_scenarios = paper.item_scenarios(ref_frames)
        if plan.bem_systems:
            rows = paper.with_bem(rows, paper.reproduction(getattr(args, "bem_frames", {})))
            context.reproduction_bem = f"{plan.bem_model.name} on engine {BEM_ENGINE}"
        if interrupted:
            # a partial table says what it leaves out; none at all when no item could be
            # evaluated (interrupted before any of its scenarios finished)
            rows = paper.with_not_run(rows) if rows else None
        elif rows:
            rows, context.reproduction_notes = _diagnosed(args, rows, ref_frames, say)
        context.reproduction = rows
        context.reproduction_engine = ref
    log = _log_internal(out, internal) if internal else None
    if folder is not None:
        # result-like files no manifest lists (a folder of a version without manifests, or the
        # user's): listed, never removed; the report's own files and figures are rewritten
        other = folder.unlisted(skip={"report.md", "report.html", "agreement.json"},
                                skip_dirs={"figures"})
        if other:
            notes.append(f"{_n(len(other), 'file')} in this folder not from this run (no "
                         "manifest lists them; left as they are): " + ", ".join(other[:20])
                         + (" …" if len(other) > 20 else ""))
    plots = not args.no_plots
    if interrupted and plots and ordered:
        # the figures take about half a second per scenario: an interrupted run exits within
        # seconds with the tables and the numbers of the report, without its figures
        plots = False
        notes.append("figures left out: the run was interrupted (run it again, or with "
                     "--scenario for the finished ones, to get them)")
    data = (write_report(out, ordered, plots=plots, context=context,
                         jobs=args.jobs or cores(), figure_format=args.figure_format)
            if ordered else None)
    if args.animate and not interrupted:
        from validation.reporting.animate import animate

        for r, system in zip(runs, plan.systems):
            if r.frames:
                f = next(iter(r.frames.values()))
                animate(system, f, out / r.name / "animation.gif", out / r.name / "frames.png")
        say(f"wrote {len(ordered)} animation(s): {out / ordered[0].name / 'animation.gif'} …"
              if ordered else "no animation (nothing ran)")
    if rows is not None:
        import pandas as pd

        from validation.paper import diagnosis as paper_diagnosis

        cols = paper.COLUMNS_BEM if plan.bem_systems else list(paper.COLUMNS)
        if any("status" in r for r in rows):
            cols += paper_diagnosis.COLUMNS + paper_diagnosis.reading_columns()
        write_csv_atomic(pd.DataFrame(rows, columns=cols), out / "paper_reproduction.csv")
        write_text_atomic(out / "paper_reproduction.md", paper.to_markdown(
            rows, context.reproduction_notes))
        if args.update_reference and not interrupted:
            ref_path = REFERENCE_DIR / "paper_reproduction.csv"
            write_csv_atomic(pd.DataFrame(rows, columns=paper.COLUMNS), ref_path)
            say(f"updated the regression reference {ref_path}")
        if any("status" in r for r in rows):
            say(f"paper reproduction: {paper_diagnosis.score_text(rows)}")
        say(f"paper reproduction ({ref}): {paper.count_text(rows)}; "
              f"wrote {out / 'paper_reproduction.csv'} and .md")
    elif args.suite == "paper":
        say("paper reproduction: not written (interrupted before any of its items could be "
              "evaluated)")
    if data is not None:
        print(data["verdict"])
    n_tables = sum(len(r.frames) for r in ordered)
    stopped = sum(o["status"] == "stopped" for o in outcomes.values())
    errors = [o for o in outcomes.values() if o["status"] == "error"]
    if data is not None:
        say(f"wrote {out / 'report.html'} (and report.md, agreement.json) and "
            f"{_n(n_tables, 'result table')} for {_n(len(ordered), 'scenario')} x "
            f"{_n(len(names), 'engine')} in {out}"
            + (f"; {stopped} run(s) stopped early" if stopped else ""))
    else:                                 # the closing line, --quiet too: there is no verdict
        print(f"nothing finished: no report written in {out}")
    sys.stdout.flush()
    tm = args.timing
    total = time.perf_counter() - args.t_main
    print(f"done in {total:.0f} s: set-up {tm['set-up']:.0f} s"
          + (" (with the first-run compilation)" if any("compiling" in n for n in notes) else "")
          + f", {_n(len(outcomes), 'run')} {tm['runs']:.0f} s "
          + (f"on {tm['jobs']} worker processes" if tm["jobs"] > 1 else "in this process")
          + f", report {total - tm['set-up'] - tm['runs']:.0f} s", file=sys.stderr)
    if interrupted:
        return EXIT_INTERRUPTED
    if log is not None:
        bad = [(t, outcomes[t.index]) for t in tasks if t.index in outcomes
               and outcomes[t.index]["kind"] == "internal"]
        t, o = bad[0]
        what = (f"{_n(len(bad), 'run')} failed (" + ("first: " if len(bad) > 1 else "")
                + f"{runs[t.k].name}/{t.engine}: {o['error']})")
        print(f"error: {_internal_message(what, log)}", file=sys.stderr)
        return EXIT_INTERNAL
    if errors:
        for o in errors:
            print(f"error: {o['error']}", file=sys.stderr)
        return EXIT_INPUT
    return EXIT_STOPPED if stopped else EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
