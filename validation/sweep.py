"""Parameter sweeps on Dask: one base scenario, a grid of changed keys, one table of statistics.

Usage::

    python validation/sweep.py SPEC.toml [--workers N | --scheduler ADDRESS | --serial]
    python -m validation.sweep SPEC.toml ...

The spec (TOML, see docs/sweep.md)::

    model = "../../models/paper_4body.toml"  # relative to the spec's folder, or absolute
    scenario = "fluct-T60"                  # a path (relative to the spec's folder) or a
                                            # shipped name in validation/scenarios/
    out = "../../results/sweep-fluct-200"   # folder, relative to the spec's folder
    engine = "hmm"                          # optional, any name in engines.ENGINES
    [grid]                                  # dotted scenario key = [values]
    "wind.fluctuating.seed" = [0, 1, 2]
    "spreading.duration" = [15.0, 60.0]

Every combination of the grid's values (the Cartesian product, the first key
varying slowest) is a case: the base scenario's TOML data with the dotted keys
set, checked by the same validation as scenario files
(:func:`hmm_core.scenario.load_scenario_data`). Each case is one Dask task
that simulates it and returns per-quantity statistics. The rows land in
``out/results.parquet`` (and ``out/results.csv``), written atomically every
few seconds while the sweep runs; ``out/summary.md`` holds the summary
printed at the end. Running the same spec again skips the cases already
finished (status ``ok`` or ``stopped``) and reruns the failed ones.

Exit status: 0 when no case failed, 1 when some case failed (its error is in
the table; run again to retry it), 2 on bad input (one line on stderr naming
the file and the key), 130 when interrupted (finished cases are kept).
"""
from __future__ import annotations

import argparse
import copy
import hashlib
import itertools
import json
import logging
import math
import os
import re
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

if __package__ in (None, ""):  # run as a script: make the repository importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

import engines  # noqa: E402
from hmm_core import System  # noqa: E402
from hmm_core.errors import InputError, SimulationError  # noqa: E402
from hmm_core.model import Model, load_model  # noqa: E402
from hmm_core.scenario import Scenario, load_scenario_data  # noqa: E402
from hmm_core.tomlio import Table, read_toml  # noqa: E402
from validation import ROOT, SCENARIO_DIR, scenario_names  # noqa: E402
from validation.files import write_atomic, write_csv_atomic, write_text_atomic  # noqa: E402

#: statistics of every quantity, in the order of the table's columns (``<quantity>_<stat>``)
STATS = ("peak", "t_peak", "max", "min", "mean", "std", "final")
#: statuses of a case; the finished ones are skipped when the spec is run again
FINISHED = ("ok", "stopped")
STATUSES = ("ok", "stopped", "failed")
#: the columns after the grid values, before the statistics
FIXED = ("case", "status", "error", "wall_s", "n_rows", "t_last")
RESULTS, RESULTS_CSV, SUMMARY = "results.parquet", "results.csv", "summary.md"
#: seconds between two writes of the table while the sweep runs
FLUSH_SECONDS = 5.0

_SEGMENT = re.compile(r"^([^\[\]]+)((?:\[\d+\])*)$")


def quantities(model: Model) -> list[str]:
    """The quantities of the table: sway, heave, roll and every joint torque ``M2 … Mn``."""
    return ["sway", "heave", "roll"] + [f"M{i + 1}" for i in range(1, model.n)]


def unit(q: str) -> str:
    return {"sway": "m", "heave": "m", "roll": "deg"}.get(q, "kN·m")


def stat_columns(qs) -> list[str]:
    return [f"{q}_{s}" for q in qs for s in STATS]


# --------------------------------------------------------------------------- the grid

def parse_dotted(key: str):
    """``"spreading.stage[0].end"`` -> ``["spreading", "stage", 0, "end"]``, or None if malformed."""
    if not isinstance(key, str) or not key:
        return None
    out = []
    for seg in key.split("."):
        m = _SEGMENT.match(seg.strip())
        if m is None or seg != seg.strip():
            return None
        out.append(m.group(1))
        out.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return out


def set_dotted(data: dict, key: str, value, file="<api>") -> None:
    """Set the dotted ``key`` of ``data`` to ``value`` in place, creating tables as needed.

    ``[i]`` addresses the i-th element of an existing array of tables
    (``spreading.stage[1].end``). A path through a value that is not a table
    is an :class:`InputError` naming ``file`` and ``grid.<key>``.
    """
    path = parse_dotted(key)
    where = f"grid.{key}"
    if path is None:
        raise InputError(file, where, "a dotted scenario key such as 'wind.fluctuating.seed'")
    node = data
    for i, seg in enumerate(path[:-1]):
        nxt = path[i + 1]
        if isinstance(seg, int):
            if not isinstance(node, list) or seg >= len(node):
                raise InputError(file, where, f"an existing array element [{seg}] in the base "
                                 "scenario")
            node = node[seg]
            continue
        if not isinstance(node, dict):
            raise InputError(file, where, "a path through tables of the base scenario "
                             f"({'.'.join(map(str, path[:i]))} is not a table)")
        if seg not in node:
            if isinstance(nxt, int):
                raise InputError(file, where, f"an existing array {seg!r} in the base scenario")
            node[seg] = {}
        elif isinstance(nxt, int) and not isinstance(node[seg], list):
            raise InputError(file, where, f"an array at {seg!r} in the base scenario", node[seg])
        elif not isinstance(nxt, int) and not isinstance(node[seg], dict):
            raise InputError(file, where, f"a table at {seg!r} in the base scenario "
                             "(it holds a value)", node[seg])
        node = node[seg]
    last = path[-1]
    if isinstance(last, int):
        raise InputError(file, where, "a key, not an array element, at the end")
    if not isinstance(node, dict):
        raise InputError(file, where, "a path through tables of the base scenario")
    if isinstance(node.get(last), (dict, list)):
        raise InputError(file, where, f"a key holding a value ({last!r} is a table or an "
                         "array in the base scenario)")
    node[last] = value


def _kind(v):
    if isinstance(v, bool):
        return "boolean"
    if isinstance(v, (int, float)):
        return "number"
    if isinstance(v, str):
        return "string"
    return None


def flatten_grid(data, file) -> dict:
    """The ``[grid]`` table as ``{dotted key: [values]}`` (nested tables are joined with dots).

    Every value must be a non-empty list of distinct numbers, strings or
    booleans of one kind (finite numbers only).
    """
    if not isinstance(data, dict):
        raise InputError(file, "grid", "a table of dotted scenario keys = [values]", data)
    out = {}

    def walk(prefix, d):
        for k, v in d.items():
            key = f"{prefix}.{k}" if prefix else k
            if isinstance(v, dict):
                walk(key, v)
                continue
            what = "a non-empty list of distinct numbers, strings or booleans of one kind"
            if not isinstance(v, list) or not v:
                raise InputError(file, f"grid.{key}", what, v)
            kinds = {_kind(x) for x in v}
            if None in kinds or len(kinds) != 1:
                raise InputError(file, f"grid.{key}", what, v)
            if kinds == {"number"} and not all(math.isfinite(x) for x in v):
                raise InputError(file, f"grid.{key}", "finite numbers", v)
            if len({_norm(x) for x in v}) != len(v):
                raise InputError(file, f"grid.{key}", "distinct values", v)
            if parse_dotted(key) is None:
                raise InputError(file, f"grid.{key}",
                                 "a dotted scenario key such as 'wind.fluctuating.seed'")
            if key == "name":
                raise InputError(file, "grid.name", "a scenario key other than name (case names "
                                 "are made from the grid values)")
            out[key] = list(v)

    walk("", data)
    if not out:
        raise InputError(file, "grid", "at least one dotted scenario key = [values]")
    return out


def expand_grid(grid: dict) -> list[dict]:
    """The Cartesian product of the grid's lists, the first key varying slowest."""
    keys = list(grid)
    return [dict(zip(keys, combo)) for combo in itertools.product(*(grid[k] for k in keys))]


def _fmt(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)


def case_name(base: str, values: dict) -> str:
    """``fluct-T60_seed=3_duration=15.0``: the base name plus ``key=value`` per grid key.

    The key is shortened to its last segment unless two grid keys share it.
    """
    last = {k: k.split(".")[-1] for k in values}
    clash = {s for s in last.values() if list(last.values()).count(s) > 1}
    parts = [f"{k if last[k] in clash else last[k]}={_fmt(v)}" for k, v in values.items()]
    return "_".join([base] + parts)


def _norm(v):
    """A comparable form of a grid value, equal for 3, 3.0 and numpy.int64(3)."""
    if isinstance(v, (bool, np.bool_)):
        return ("b", bool(v))
    if isinstance(v, (int, float, np.integer, np.floating)):
        return ("n", float(v))
    return ("s", str(v))


# --------------------------------------------------------------------------- the spec

@dataclass
class Case:
    """One point of the grid: ``values`` by dotted key, ``data`` the scenario TOML data."""

    index: int
    name: str
    values: dict
    data: dict
    config: str = ""


@dataclass
class Spec:
    """A parsed sweep spec (paths resolved, model and base scenario validated)."""

    path: Path
    model_path: Path
    model: Model
    scenario_path: Path
    base_data: dict
    base: Scenario
    out: Path
    engine: str
    grid: dict
    _model_hash: str = field(default="", repr=False)

    @property
    def quantities(self) -> list[str]:
        return quantities(self.model)

    @property
    def columns(self) -> list[str]:
        return list(self.grid) + list(FIXED) + stat_columns(self.quantities) + ["config"]

    def cases(self) -> list[Case]:
        """Every case of the grid, with its scenario data (a dotted-key conflict is an InputError)."""
        out = []
        for i, values in enumerate(expand_grid(self.grid)):
            data = copy.deepcopy(self.base_data)
            for k, v in values.items():
                set_dotted(data, k, v, self.path)
            name = case_name(self.base.name, values)
            data["name"] = name
            text = json.dumps([self._model_hash, self.engine, data], sort_keys=True, default=str)
            out.append(Case(i, name, values, data, hashlib.sha256(text.encode()).hexdigest()[:16]))
        return out

    def scenario(self, case: Case) -> Scenario:
        """The case validated like a scenario file; errors name the spec file and the key."""
        return load_scenario_data(case.data, self.model, self.path)


def _resolve(spec_dir: Path, value: str) -> Path:
    p = Path(value).expanduser()
    return p if p.is_absolute() else spec_dir / p


def load_spec(path) -> Spec:
    """Read and check a sweep spec; every problem is a one-line :class:`InputError`."""
    path = Path(path)
    data = read_toml(path)
    root = Table(path, "", data)
    here = path.resolve().parent

    mval = root.string("model")
    model_path = _resolve(here, mval).resolve()
    if not model_path.is_file():
        raise root.error("model", "an existing model TOML file (relative to the spec's folder "
                         "or absolute)", mval)
    model = load_model(model_path)

    sval = root.string("scenario")
    cand = _resolve(here, sval)
    if cand.suffix == ".toml" or cand.exists():
        if not cand.is_file():
            raise root.error("scenario", "an existing scenario TOML file (relative to the spec's "
                             "folder) or the name of one in "
                             f"{SCENARIO_DIR.relative_to(ROOT)}/", sval)
        scenario_path = cand.resolve()
    elif (SCENARIO_DIR / f"{sval}.toml").is_file():
        scenario_path = SCENARIO_DIR / f"{sval}.toml"
    else:
        close = [n for n in scenario_names() if sval in n][:5]
        raise root.error("scenario", "a scenario file (relative to the spec's folder) or the "
                         f"name of one in {SCENARIO_DIR.relative_to(ROOT)}/"
                         + (f" (did you mean {', '.join(close)}?)" if close else ""), sval)
    base_data = read_toml(scenario_path)
    base = load_scenario_data(base_data, model, scenario_path)

    out = _resolve(here, root.string("out")).resolve()
    if out.exists() and not out.is_dir():
        raise root.error("out", "a folder (it is a file)", str(out))
    engine = root.string("engine", "hmm", choices=list(engines.ENGINES))
    try:
        engines.engine_class(engine)
    except InputError as exc:
        raise root.error("engine", exc.expected, engine) from None
    grid = flatten_grid(root.raw("grid"), path)
    root.finish()
    model_hash = hashlib.sha256(json.dumps(read_toml(model_path), sort_keys=True,
                                           default=str).encode()).hexdigest()
    return Spec(path=path, model_path=model_path, model=model, scenario_path=scenario_path,
                base_data=base_data, base=base, out=out, engine=engine, grid=grid,
                _model_hash=model_hash)


def plan(spec: Spec):
    """``[(case, Scenario or InputError)]``: every case validated.

    A grid key the scenario format does not know is a spec error (raised):
    it would fail every case the same way.
    """
    out = []
    for case in spec.cases():
        try:
            out.append((case, spec.scenario(case)))
        except InputError as exc:
            if exc.expected.startswith("a known key"):
                k = next((g for g in spec.grid if g == exc.key or g.startswith(exc.key + ".")
                          or g.startswith(exc.key + "[")), exc.key)
                raise InputError(spec.path, f"grid.{k}", "a known scenario key ("
                                 f"{exc.key} is not one; allowed there: "
                                 + exc.expected.split("allowed here: ", 1)[-1]) from None
            out.append((case, exc))
    return out


# --------------------------------------------------------------------------- one case

def one_line(exc: BaseException) -> str:
    """The exception as one line (no traceback); the type is named unless it is our own."""
    text = " / ".join(line.strip() for line in str(exc).splitlines() if line.strip())
    if not isinstance(exc, (InputError, SimulationError)):
        text = f"{type(exc).__name__}: {text}" if text else type(exc).__name__
    return text[:500]


def statistics(result, qs) -> dict:
    """Per quantity of ``qs``: peak (signed value of the largest |x|), its time, max, min,
    mean, std (population, ddof = 0) and final value; plus ``n_rows`` and ``t_last``.

    ``result`` is an :class:`hmm_core.Result` (or None: every statistic NaN).
    Units: sway, heave m; roll deg; M* kN·m; times s.
    """
    out = {"n_rows": 0, "t_last": math.nan}
    out.update({c: math.nan for c in stat_columns(qs)})
    if result is None or len(result) == 0:
        return out
    cols = result.columns()
    t = cols["t"]
    out["n_rows"] = int(len(t))
    out["t_last"] = float(t[-1])
    for q in qs:
        if q not in cols:
            continue
        x = np.asarray(cols[q], dtype=float)
        i = int(np.argmax(np.abs(x)))
        out.update({f"{q}_peak": float(x[i]), f"{q}_t_peak": float(t[i]),
                    f"{q}_max": float(np.max(x)), f"{q}_min": float(np.min(x)),
                    f"{q}_mean": float(np.mean(x)), f"{q}_std": float(np.std(x)),
                    f"{q}_final": float(x[-1])})
    return out


def run_case(model: Model, scenario: Scenario, engine: str) -> dict:
    """The task of one case: simulate, return status, error, wall seconds and statistics.

    Never raises for a case's own problem: a runaway (``SimulationError``) is
    ``stopped`` with the statistics of the rows computed before the stop, any
    other error ``failed`` with its message as one line.
    """
    t0 = time.perf_counter()
    status, error, result = "ok", "", None
    try:
        result = engines.run(System(model, scenario), engine)
    except SimulationError as exc:
        status, error, result = "stopped", one_line(exc), exc.partial
    except Exception as exc:  # noqa: BLE001 - a case's failure is data, the sweep goes on
        status, error = "failed", one_line(exc)
    out = {"status": status, "error": error}
    out.update(statistics(result, quantities(model)))
    out["wall_s"] = time.perf_counter() - t0
    return out


# --------------------------------------------------------------------------- the table

class ResultTable:
    """The rows of ``out/results.parquet``, keyed by their grid values; written atomically.

    Rows of the existing table whose grid values are not in the current grid
    are kept as they are (after the current grid's rows).
    """

    def __init__(self, spec: Spec, flush_seconds: float = FLUSH_SECONDS):
        self.spec = spec
        self.keys = list(spec.grid)
        self.columns = spec.columns
        self.flush_seconds = flush_seconds
        self.rows: dict = {}
        self.order: list = []   # the current grid's cases: the table's row order
        self.dirty = False
        self.last_flush = time.monotonic()
        self.path = spec.out / RESULTS
        if self.path.exists():
            self._load()

    def _load(self):
        import pandas as pd

        try:
            old = pd.read_parquet(self.path)
        except Exception as exc:  # noqa: BLE001 - any unreadable file is the same input error
            raise InputError(self.path, "<file>", "a results table written by validation/sweep.py "
                             "(remove it or choose another out)", one_line(exc)) from None
        cols = list(old.columns)
        if "case" not in cols or "status" not in cols:
            raise InputError(self.path, "<columns>", "a results table written by "
                             "validation/sweep.py (remove it or choose another out)", cols[:8])
        old_keys = cols[:cols.index("case")]
        if sorted(old_keys) != sorted(self.keys):
            raise InputError(self.path, "<columns>", "a table of a sweep over the grid keys "
                             f"{', '.join(self.keys)} (remove it or choose another out)",
                             ", ".join(old_keys))
        self.columns = self.columns + [c for c in cols if c not in self.columns]
        for rec in old.to_dict("records"):
            self.rows[self.key(rec)] = rec

    def key(self, values) -> tuple:
        return tuple(_norm(values[k]) for k in self.keys)

    def get(self, values):
        return self.rows.get(self.key(values))

    def put(self, case: Case, outcome: dict) -> None:
        row = dict(case.values)
        row.update({"case": case.name, "config": case.config})
        row.update(outcome)
        self.rows[self.key(case.values)] = row
        self.dirty = True
        if time.monotonic() - self.last_flush >= self.flush_seconds:
            self.flush()

    def frame(self, order=None):
        """The table as a DataFrame: the cases of ``order`` (default ``self.order``) first, in
        that order, then the other rows."""
        import pandas as pd

        keys = [self.key(c.values) for c in (self.order if order is None else order)]
        keys = [k for k in keys if k in self.rows]
        seen = set(keys)
        keys += [k for k in self.rows if k not in seen]
        return pd.DataFrame([self.rows[k] for k in keys], columns=self.columns)

    def flush(self) -> None:
        """Write results.parquet and results.csv atomically (nothing half-written on a kill)."""
        f = self.frame()
        write_atomic(self.path, lambda fh: f.to_parquet(fh, index=False), mode="wb")
        write_csv_atomic(f, self.spec.out / RESULTS_CSV)
        self.dirty = False
        self.last_flush = time.monotonic()


# --------------------------------------------------------------------------- summary

def summarize(frame, qs) -> dict:
    """Over the ``ok`` rows: per quantity, count, mean, 95th percentile (linear) and max of |peak|,
    and the case of the max."""
    ok = frame[frame["status"] == "ok"]
    out = {}
    for q in qs:
        col = f"{q}_peak"
        v = np.abs(ok[col].to_numpy(dtype=float)) if col in ok else np.zeros(0)
        good = np.isfinite(v)
        v, names = v[good], ok["case"].to_numpy()[good]
        if len(v) == 0:
            out[q] = {"n": 0, "mean": math.nan, "p95": math.nan, "max": math.nan, "case": ""}
            continue
        i = int(np.argmax(v))
        out[q] = {"n": int(len(v)), "mean": float(np.mean(v)), "p95": float(np.percentile(v, 95)),
                  "max": float(v[i]), "case": str(names[i])}
    return out


@dataclass
class SweepReport:
    """What a sweep did: counts over the current grid, this run's work, the table, the summary."""

    spec: Spec
    frame: object
    counts: dict
    skipped: int
    ran: int
    changed: int
    wall: float
    stats: dict
    text: str = ""

    @property
    def failed(self) -> int:
        return self.counts.get("failed", 0)


def _show(p: Path) -> str:
    """A path for people: relative to the repository when inside it."""
    p = Path(p).resolve()
    try:
        return str(p.relative_to(ROOT))
    except ValueError:
        return str(p)


def _num(v: float) -> str:
    return "–" if not math.isfinite(v) else f"{v:.4g}"


def summary_text(spec: Spec, frame, counts, skipped, ran, changed, wall, stats) -> str:
    n = sum(counts.values())
    grid = ", ".join(f"{k} ({len(v)} value{'s' if len(v) > 1 else ''})"
                     for k, v in spec.grid.items())
    case_wall = float(np.nansum(frame["wall_s"].to_numpy(dtype=float))) if len(frame) else 0.0
    lines = [
        f"# Sweep {spec.path.stem}",
        "",
        f"- spec: `{_show(spec.path)}`",
        f"- model: `{_show(spec.model_path)}`; base scenario: `{_show(spec.scenario_path)}` "
        f"({spec.base.name}); engine: {spec.engine}",
        f"- grid: {grid}",
        f"- cases: {n}: {counts.get('ok', 0)} ok, {counts.get('stopped', 0)} stopped, "
        f"{counts.get('failed', 0)} failed",
        f"- this run: {ran} run, {skipped} skipped (finished earlier)"
        + (f", {changed} rerun because the model, base scenario or engine changed"
           if changed else "")
        + f"; wall time {wall:.1f} s (sum of the cases' own times {case_wall:.1f} s)",
        f"- table: `{_show(spec.out / RESULTS)}` (and `{RESULTS_CSV}`)",
        "",
        f"|peak| over the {counts.get('ok', 0)} ok cases:",
        "",
        "| quantity | unit | mean | 95th percentile | max | case of the max |",
        "|---|---|---|---|---|---|",
    ]
    for q, s in stats.items():
        lines.append(f"| {q} | {unit(q)} | {_num(s['mean'])} | {_num(s['p95'])} | "
                     f"{_num(s['max'])} | {s['case'] or '–'} |")
    bad = frame[frame["status"] != "ok"]
    if len(bad):
        lines += ["", "Cases not ok:", ""]
        for _, r in bad.head(20).iterrows():
            lines.append(f"- {r['case']}: {r['status']}: {r['error']}")
        if len(bad) > 20:
            lines.append(f"- … and {len(bad) - 20} more (see the table)")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- executors

def _serial(spec: Spec, todo):
    """Run the cases one after another in this process (``--serial``)."""
    for case, scenario in todo:
        yield case, run_case(spec.model, scenario, spec.engine)


def _dask(spec: Spec, todo, client):
    """Run the cases as Dask tasks on ``client``'s cluster, yielding them as they finish.

    The parsed model is scattered once to every worker (no file access on
    the workers, no parsing per case).
    """
    from distributed import as_completed

    from validation import sweep as this  # the importable module, also when run as a script

    model = client.scatter(spec.model, broadcast=True, hash=False)
    tag = uuid.uuid4().hex[:8]
    futures = {client.submit(this.run_case, model, scenario, spec.engine, pure=False,
                             key=f"sweep-{case.name}-{tag}"): case for case, scenario in todo}
    try:
        for fut in as_completed(list(futures)):
            case = futures.pop(fut)
            try:
                outcome = fut.result()
            except Exception as exc:  # noqa: BLE001 - e.g. a worker died (KilledWorker)
                outcome = {"status": "failed", "error": one_line(exc), "wall_s": math.nan}
                outcome.update(statistics(None, spec.quantities))
            yield case, outcome
    finally:
        if futures:
            client.cancel(list(futures))


def _ignore_sigint(dask_worker=None):
    """Make a local worker process ignore Ctrl-C: the client cancels its tasks and closes it.

    (The terminal sends SIGINT to the whole process group; without this every
    worker would print a KeyboardInterrupt traceback.)
    """
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _probe():
    """Run on a worker: the project imports there (returns the engines it can build)."""
    import engines as _engines

    return _engines.available_engines()


def check_cluster(client, address, timeout: float = 30.0) -> int:
    """Check that an existing cluster can run the cases; returns its number of workers.

    The scheduler must be able to unpickle the task graph and the workers to
    import the project: both need this project installed in their environment
    (``pip install -e .``) or on their ``PYTHONPATH``. Without that Dask would
    fail every case with a deserialization error; this says so once, up front.
    """
    try:
        client.wait_for_workers(1, timeout=timeout)
    except (TimeoutError, OSError) as exc:
        raise InputError("--scheduler", address, f"a scheduler with at least one worker "
                         f"(none joined within {timeout:g} s)", one_line(exc)) from None
    from validation import sweep as this

    try:
        names = client.submit(this._probe, pure=False).result(timeout=timeout)
    except Exception as exc:  # noqa: BLE001 - whatever the remote side raised
        raise InputError("--scheduler", address,
                         "a cluster whose scheduler and workers can import this project "
                         "(install it there: pip install -e <repository>, or put the "
                         "repository on their PYTHONPATH)", one_line(exc)) from None
    del names
    return len(client.scheduler_info().get("workers", {}))


class _Cluster:
    """A Dask client: on an existing scheduler, or on a new LocalCluster (closed at exit)."""

    def __init__(self, scheduler=None, workers=None):
        from distributed import Client, LocalCluster

        self.cluster = None
        if scheduler:
            try:
                self.client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise InputError("--scheduler", scheduler, "the address of a running Dask "
                                 "scheduler", one_line(exc)) from None
            try:
                n = check_cluster(self.client, scheduler)
            except BaseException:
                self.client.close()
                raise
            self.label = f"scheduler {scheduler} ({n} workers)"
        else:
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                        silence_logs=logging.ERROR, dashboard_address=":0")
            self.client = Client(self.cluster)
            from validation import sweep as this

            self.client.run(this._ignore_sigint)
            self.label = f"local Dask cluster, {workers} worker processes"
        try:
            import bokeh  # noqa: F401 - the dashboard needs it
            self.label += f", dashboard {self.client.dashboard_link}"
        except ImportError:
            pass

    def close(self):
        try:
            self.client.close(timeout=10)
        finally:
            if self.cluster is not None:
                self.cluster.close(timeout=10)


# --------------------------------------------------------------------------- the sweep

def run_sweep(spec_path, *, scheduler=None, workers=None, serial=False,
              flush_seconds=FLUSH_SECONDS, client=None, log=None) -> SweepReport:
    """Run (or continue) the sweep of ``spec_path``; returns a :class:`SweepReport`.

    ``serial=True`` runs the cases in this process, one after another, without
    Dask; ``client`` uses an existing ``distributed.Client``; else
    ``scheduler`` (an address) or a new LocalCluster of ``workers`` processes
    (default one per core). Bad input raises :class:`InputError` before any
    case runs. ``log`` is a callable for the progress messages (default:
    print to stderr through the progress bar).
    """
    from tqdm import tqdm

    t0 = time.perf_counter()
    spec = load_spec(spec_path)
    planned = plan(spec)
    table = ResultTable(spec, flush_seconds)
    cases = [c for c, _ in planned]
    table.order = cases
    todo, invalid, skipped, changed = [], [], 0, 0
    for case, scenario in planned:
        old = table.get(case.values)
        if old is not None and old.get("status") in FINISHED:
            if old.get("config") == case.config:
                skipped += 1
                continue
            changed += 1
        (invalid if isinstance(scenario, InputError) else todo).append((case, scenario))

    cluster = None
    if todo and not serial and client is None:
        # connect (and check an existing cluster) before any file is written
        n = workers or os.cpu_count() or 1
        cluster = _Cluster(scheduler, None if scheduler else min(n, len(todo)))
    bar = tqdm(total=len(todo) + len(invalid), desc="sweep", unit="case", file=sys.stderr,
               dynamic_ncols=True, disable=not (todo or invalid))
    say = log or (lambda msg: bar.write(msg, file=sys.stderr))
    if cluster is not None:
        say(cluster.label)
    if skipped:
        say(f"{skipped} of {len(cases)} cases already finished in {_show(table.path)}: skipped")
    not_ok = {"failed": 0, "stopped": 0}

    def record(case, outcome):
        table.put(case, outcome)
        if outcome["status"] != "ok":
            not_ok[outcome["status"]] += 1
            say(f"{case.name}: {outcome['status']}: {outcome['error']}")
            bar.set_postfix(not_ok)
        bar.update(1)

    try:
        for case, exc in invalid:
            outcome = {"status": "failed", "error": one_line(exc), "wall_s": 0.0}
            outcome.update(statistics(None, spec.quantities))
            record(case, outcome)
        if todo:
            if serial:
                stream = _serial(spec, todo)
            else:
                stream = _dask(spec, todo, client if cluster is None else cluster.client)
            for case, outcome in stream:
                record(case, outcome)
    finally:
        bar.close()
        if table.dirty or not table.path.exists():
            table.flush()
        if cluster is not None:
            cluster.close()

    frame = table.frame()
    current = {table.key(c.values) for c in cases}
    mine = frame[[table.key(r) in current for r in frame.to_dict("records")]]
    counts = {s: int((mine["status"] == s).sum()) for s in STATUSES}
    stats = summarize(mine, spec.quantities)
    wall = time.perf_counter() - t0
    text = summary_text(spec, mine, counts, skipped, len(todo) + len(invalid), changed, wall,
                        stats)
    write_text_atomic(spec.out / SUMMARY, text)
    return SweepReport(spec=spec, frame=frame, counts=counts, skipped=skipped,
                       ran=len(todo) + len(invalid), changed=changed, wall=wall, stats=stats,
                       text=text)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(
        prog="validation/sweep.py",
        description="Run a parameter sweep (a grid of scenario keys) on Dask; one table of "
                    "per-case statistics in the spec's out folder.")
    ap.add_argument("spec", help="sweep spec TOML (see docs/sweep.md)")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--scheduler", metavar="ADDRESS",
                      help="run on an existing Dask cluster (e.g. tcp://host:8786); its workers "
                           "must be able to import this project")
    mode.add_argument("--serial", action="store_true",
                      help="no Dask: run the cases one after another in this process "
                           "(debugging, tests)")
    ap.add_argument("--workers", type=int, metavar="N",
                    help="worker processes of the local cluster (default: one per core)")
    return ap.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        if args.workers is not None and args.workers < 1:
            raise InputError("--workers", "--workers", "an integer >= 1", args.workers)
        if args.workers is not None and (args.scheduler or args.serial):
            raise InputError("--workers", "--workers", "no --scheduler or --serial with it "
                             "(it sizes the local cluster)", args.workers)
        report = run_sweep(args.spec, scheduler=args.scheduler, workers=args.workers,
                           serial=args.serial)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: the finished cases are in the table; run the same command again "
              "to continue", file=sys.stderr)
        return 130
    print(report.text, end="")
    return 1 if report.failed else 0


if __name__ == "__main__":
    from validation.sweep import main as _main  # tasks pickle by reference to validation.sweep

    sys.exit(_main())
