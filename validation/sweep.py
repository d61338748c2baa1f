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
(:func:`hmm_core.problem.scenario.load_scenario_data`). Each case is one Dask task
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
import functools
import hashlib
import itertools
import json
import logging
import math
import os
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

if __package__ in (None, ""):  # run as a script: make the repository importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    import validation  # noqa: E402,F401 - first: its start-up signal handling (_startup.py)

import numpy as np  # noqa: E402

import engines  # noqa: E402
from engines.runner import Case as RunCase  # noqa: E402
from engines.runner import Dask, Serial, run_cases, run_one  # noqa: E402
from hmm_core.problem.errors import InputError, SimulationError  # noqa: E402
from hmm_core.problem.model import Model, load_model  # noqa: E402
from hmm_core.problem.scenario import Scenario, load_scenario_data  # noqa: E402
from hmm_core.problem.tomlio import Table, read_toml  # noqa: E402
from hmm_core.problem.shipped import (FileError, check_file, closest, model_names,  # noqa: E402
                              resolve_model, resolve_scenario, scenario_names)
from validation import ROOT, OptionError, resolve_sweep  # noqa: E402
from validation.output.files import (check_out_option, OutputFolder, safe_name, write_atomic,  # noqa: E402
                              write_csv_atomic, write_text_atomic)

#: statistics of every quantity, in the order of the table's columns (``<quantity>_<stat>``)
STATS = ("peak", "t_peak", "max", "min", "mean", "std", "final")
#: statuses of a case; the finished ones are skipped when the spec is run again
FINISHED = ("ok", "stopped")
STATUSES = ("ok", "stopped", "failed")
#: the columns after the grid values, before the statistics
FIXED = ("case", "status", "error", "wall_s", "n_rows", "t_last")
RESULTS, RESULTS_CSV, SUMMARY = "results.parquet", "results.csv", "summary.md"
SUMMARY_HTML, SERIES = "summary.html", "series"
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


#: the most values one ``{ range = … }`` grid entry may give
MAX_RANGE = 100_000


def _int_range(file, key: str, v: dict) -> list[int]:
    """``{ range = [start, stop] }`` or ``[start, stop, step]``: the integers of Python's
    ``range`` (``stop`` excluded), e.g. 1,000 seeds as ``{ range = [0, 1000] }``."""
    what = ("{ range = [start, stop] } or [start, stop, step]: integers, stop excluded, "
            f"1 to {MAX_RANGE} values")
    r = v.get("range")
    if (set(v) != {"range"} or not isinstance(r, list) or len(r) not in (2, 3)
            or not all(isinstance(x, int) and not isinstance(x, bool) for x in r)
            or (len(r) == 3 and r[2] == 0)):
        raise InputError(file, key, what, v)
    n = len(range(*r))
    if not 1 <= n <= MAX_RANGE:
        raise InputError(file, key, what, v)
    return list(range(*r))


def flatten_grid(data, file) -> dict:
    """The ``[grid]`` table as ``{dotted key: [values]}`` (nested tables are joined with dots).

    Every value must be a non-empty list of distinct numbers, strings or
    booleans of one kind (finite numbers only), or ``{ range = [start, stop(, step)] }``
    for integers.
    """
    if not isinstance(data, dict):
        raise InputError(file, "grid", "a table of dotted scenario keys = [values]", data)
    out = {}

    def walk(prefix, d):
        for k, v in d.items():
            key = f"{prefix}.{k}" if prefix else k
            if isinstance(v, dict) and "range" in v:
                v = _int_range(file, f"grid.{key}", v)
            elif isinstance(v, dict):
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


#: the value tokens of the shipped scenario names (``waves-T15-tau4-H0.6``, ``wind-T30-bf4``,
#: ``static-seq-15``): token pattern -> the scenario key whose value it states
NAME_TOKENS = ((re.compile(r"^T\d+(\.\d+)?$"), "spreading.duration"),
               (re.compile(r"^\d+(\.\d+)?$"), "spreading.duration"),
               (re.compile(r"^tau\d+(\.\d+)?$"), "waves.period"),
               (re.compile(r"^H\d+(\.\d+)?$"), "waves.height"),
               (re.compile(r"^bf\d+$"), "wind.mean_speed"))


def _token_key(token: str) -> str | None:
    for pattern, key in NAME_TOKENS:
        if pattern.match(token):
            return key
    return None


def case_name(base: str, values: dict, grid: dict | None = None) -> str:
    """``fluct_duration=4.0_seed=3``: the base name plus ``key=value`` per grid key that
    takes more than one value in ``grid`` (every key when ``grid`` is None).

    A ``-``-separated token of the base name that states a value the grid sets (``T15``
    for ``spreading.duration``, ``tau4`` ``waves.period``, ``H0.6`` ``waves.height``,
    ``bf4`` ``wind.mean_speed``, a bare number ``spreading.duration``; ``NAME_TOKENS``)
    is dropped from it, and that key is then named with its value even when it takes one
    value: ``waves-T15-tau4-H0.6`` with ``waves.height = [0.2, 0.4]`` and
    ``waves.period = [3.0]`` gives ``waves-T15_height=0.2_period=3.0``, never a name with
    the base scenario's old values. The key is shortened to its last segment unless two
    grid keys share it.
    """
    tokens = base.split("-")
    kept = [t for t in tokens if _token_key(t) not in values]
    overridden = {_token_key(t) for t in tokens} & set(values)
    base = "-".join(kept) or "sweep"
    if grid is not None:
        values = {k: v for k, v in values.items()
                  if len(grid.get(k, ())) > 1 or k in overridden}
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
            name = case_name(self.base.name, values, self.grid)
            data["name"] = name
            text = json.dumps([self._model_hash, self.engine, data], sort_keys=True, default=str)
            out.append(Case(i, name, values, data, hashlib.sha256(text.encode()).hexdigest()[:16]))
        return out

    def scenario(self, case: Case) -> Scenario:
        """The case validated like a scenario file; errors name the spec file and the key."""
        return load_scenario_data(case.data, self.model, self.path)


shipped_names = {"model file": model_names, "scenario file": scenario_names}


def _resolve(spec_dir: Path, value: str) -> Path:
    p = Path(value).expanduser()
    return p if p.is_absolute() else spec_dir / p


def _spec_file(root: Table, key: str, here: Path, resolve, what: str) -> Path:
    """A file the spec names: a path (relative to the spec's folder, or absolute) or the name of
    a shipped file (``model = "paper_4body"``, ``scenario = "fluct-T60"``)."""
    value = root.string(key)
    expected = (f"an existing {what} (a path relative to the spec's folder, or absolute) or "
                "the name of a shipped one")
    cand = _resolve(here, value)
    if Path(value).suffix == ".toml" or "/" in value or os.sep in value or cand.exists():
        try:
            return check_file(cand, what, key).resolve()
        except InputError as exc:
            raise root.error(key, f"{expected}: {exc}", value) from None
    try:
        return resolve(value, key)
    except InputError:
        hint = closest(value, shipped_names[what]())
        q = [repr(c) for c in hint]
        did = (f" (did you mean {', '.join(q[:-1]) + ' or ' if len(q) > 1 else ''}{q[-1]}?)"
               if q else "")
        raise root.error(key, expected + did, value) from None


def load_spec(path, out=None) -> Spec:
    """Read and check a sweep spec; every problem is a one-line :class:`InputError`.

    ``path`` is a spec file or the name of a shipped spec (``example``);
    ``out`` (the ``--out`` option) replaces the spec's ``out``.
    """
    path = resolve_sweep(path)
    data = read_toml(path)
    root = Table(path, "", data)
    here = path.resolve().parent

    model_path = _spec_file(root, "model", here, resolve_model, "model file")
    model = load_model(model_path)
    scenario_path = _spec_file(root, "scenario", here, resolve_scenario, "scenario file")
    base_data = read_toml(scenario_path)
    base = load_scenario_data(base_data, model, scenario_path)

    spec_out = root.string("out", None)
    if out is not None:
        check_out_option(str(out))            # not '', '/', NUL or a name the OS refuses
        out = Path(out).expanduser().resolve()
        if out.exists() and not out.is_dir():
            raise OptionError("--out", "a folder (it is a file)", str(out))
    elif spec_out is not None:
        out = _resolve(here, spec_out).resolve()
        if out.exists() and not out.is_dir():
            raise root.error("out", "a folder (it is a file)", str(out))
    else:
        out = (Path("results") / f"sweep-{path.stem}").resolve()
    engine = root.string("engine", "hmm")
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


def case_row(outcome, qs, keep_series: bool = False) -> dict:
    """A case's row of the table from its runner outcome (``engines.runner.Outcome``); run
    where the case ran, so that only the statistics travel back.

    Status ``ok``; ``stopped`` (a runaway: the statistics of the rows computed
    before the stop); ``failed`` with the error as one line. ``keep_series``:
    the result table (a DataFrame, the compare.py CSV columns) is returned
    too, as ``"series"``.
    """
    status = outcome.status if outcome.status in FINISHED else "failed"
    error = ""
    if status == "stopped":
        error = outcome.stop["message"]
    elif status == "failed":
        error = outcome.error or ""
    out = {"status": status, "error": error[:500]}
    out.update(statistics(outcome.result, qs))
    if keep_series and outcome.result is not None and len(outcome.result):
        out["series"] = outcome.result.to_frame()
    out["wall_s"] = outcome.wall
    return out


def run_case(model: Model, scenario: Scenario, engine: str, keep_series: bool = False) -> dict:
    """One case alone, in this process: its row (see :func:`case_row`)."""
    return case_row(run_one(RunCase(model, scenario, engine)), quantities(model), keep_series)


def _run(spec: Spec, todo, executor, record, keep_series=False) -> None:
    """The cases ``todo`` (``(case, scenario)`` pairs) through the case runner on
    ``executor``; ``record(case, row)`` is called here as each finishes. Cases of the
    in-house engine go in batches."""
    from validation import sweep as this  # the importable module, also when run as a script

    cases = [RunCase(spec.model, scenario, spec.engine, key=case, cost=scenario.t_end)
             for case, scenario in todo]
    reduce = functools.partial(this.case_row, qs=spec.quantities, keep_series=keep_series)
    run_cases(cases, executor, reduce=reduce,
              on_outcome=lambda i, o: record(todo[i][0], o.value if o.value is not None
                                             else _lost(o, spec.quantities)))


def _lost(outcome, qs) -> dict:
    """The row of a case whose task was lost (e.g. its worker died)."""
    row = {"status": "failed", "error": outcome.error or "lost", "wall_s": math.nan}
    row.update(statistics(None, qs))
    return row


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

        what = "a results table written by validation/sweep.py"
        remedy = "remove it or choose another --out"
        try:
            old = pd.read_parquet(self.path)
        except Exception as exc:  # noqa: BLE001 - any unreadable file is the same input error
            raise FileError(self.path, "out", what, f"{self.path}: is not {what} ({remedy}): "
                            + one_line(exc)) from None
        cols = list(old.columns)
        if "case" not in cols or "status" not in cols:
            raise FileError(self.path, "out", what, f"{self.path}: is not {what} (its columns "
                            f"are {', '.join(cols[:8])}; {remedy})")
        old_keys = cols[:cols.index("case")]
        if sorted(old_keys) != sorted(self.keys):
            raise FileError(self.path, "out", what, f"{self.path}: holds a sweep over the grid "
                            f"keys {', '.join(old_keys)}, not {', '.join(self.keys)} ({remedy})")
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
    """Over the ``ok`` rows: per quantity, count, mean, 95th and 99th percentiles (linear) and max
    of |peak|, and the case of the max."""
    ok = frame[frame["status"] == "ok"]
    out = {}
    for q in qs:
        col = f"{q}_peak"
        v = np.abs(ok[col].to_numpy(dtype=float)) if col in ok else np.zeros(0)
        good = np.isfinite(v)
        v, names = v[good], ok["case"].to_numpy()[good]
        if len(v) == 0:
            out[q] = {"n": 0, "mean": math.nan, "p95": math.nan, "p99": math.nan,
                      "max": math.nan, "case": ""}
            continue
        i = int(np.argmax(v))
        out[q] = {"n": int(len(v)), "mean": float(np.mean(v)), "p95": float(np.percentile(v, 95)),
                  "p99": float(np.percentile(v, 99)), "max": float(v[i]), "case": str(names[i])}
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


def summary_blocks(spec: Spec, frame, counts, skipped, ran, changed, wall, stats) -> list:
    """The summary as blocks (``("h1", text)``, ``("ul", [items])``, ``("p", text)``,
    ``("table", header, rows)``), rendered to Markdown and HTML by the same code path."""
    n = sum(counts.values())
    grid = ", ".join(f"{k} ({len(v)} value{'s' if len(v) > 1 else ''})"
                     for k, v in spec.grid.items())
    case_wall = float(np.nansum(frame["wall_s"].to_numpy(dtype=float))) if len(frame) else 0.0
    blocks = [
        ("h1", f"Sweep {spec.path.stem}"),
        ("ul", [
            f"spec: `{_show(spec.path)}`",
            f"model: `{_show(spec.model_path)}`; base scenario: `{_show(spec.scenario_path)}` "
            f"({spec.base.name}); engine: {spec.engine}",
            f"grid: {grid}",
            f"cases: {n}: {counts.get('ok', 0)} ok, {counts.get('stopped', 0)} stopped, "
            f"{counts.get('failed', 0)} failed",
            f"this run: {ran} run, {skipped} skipped (finished earlier)"
            + (f", {changed} rerun because the model, base scenario or engine changed"
               if changed else "")
            + f"; wall time {wall:.1f} s (sum of the cases' own times {case_wall:.1f} s)",
            f"table: `{_show(spec.out / RESULTS)}` (and `{RESULTS_CSV}`)",
        ]),
        ("p", f"|peak| over the {counts.get('ok', 0)} ok cases:"),
        ("table", ["quantity", "unit", "mean", "95th percentile", "99th percentile", "max",
                   "case of the max"],
         [[q, unit(q), _num(st["mean"]), _num(st["p95"]), _num(st["p99"]), _num(st["max"]),
           st["case"] or "–"] for q, st in stats.items()]),
    ]
    bad = frame[frame["status"] != "ok"]
    if len(bad):
        items = [f"{r['case']}: {r['status']}: {r['error']}" for _, r in bad.head(20).iterrows()]
        if len(bad) > 20:
            items.append(f"… and {len(bad) - 20} more (see the table)")
        blocks += [("p", "Cases not ok:"), ("ul", items)]
    return blocks


def render_markdown(blocks) -> str:
    L = []
    for b in blocks:
        if b[0] == "h1":
            L += [f"# {b[1]}", ""]
        elif b[0] == "h2":
            L += [f"## {b[1]}", ""]
        elif b[0] == "p":
            L += [b[1], ""]
        elif b[0] == "ul":
            L += [f"- {x}" for x in b[1]] + [""]
        elif b[0] == "table":
            L.append("| " + " | ".join(b[1]) + " |")
            L.append("|" + "---|" * len(b[1]))
            L += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |"
                  for row in b[2]]
            L.append("")
        elif b[0] == "img":
            L += [f"![{b[1]}]({b[2]})", ""]
    while L and L[-1] == "":
        L.pop()
    return "\n".join(L) + "\n"


def render_html(blocks, images: dict) -> str:
    """A single self-contained page (figures embedded as PNG)."""
    import base64
    import html

    def inline(t):
        return re.sub(r"`([^`]+)`", r"<code>\1</code>", html.escape(str(t)))

    H = ["<!doctype html><html><head><meta charset='utf-8'>",
         f"<title>{html.escape(blocks[0][1])}</title>",
         "<style>body{font-family:sans-serif;max-width:1000px;margin:auto;padding:1em}"
         "table{border-collapse:collapse;font-size:14px}td,th{border:1px solid #bbb;"
         "padding:2px 8px;text-align:right}th{background:#eee}img{max-width:100%}</style>",
         "</head><body>"]
    for b in blocks:
        if b[0] in ("h1", "h2"):
            H.append(f"<{b[0]}>{inline(b[1])}</{b[0]}>")
        elif b[0] == "p":
            H.append(f"<p>{inline(b[1])}</p>")
        elif b[0] == "ul":
            H.append("<ul>" + "".join(f"<li>{inline(x)}</li>" for x in b[1]) + "</ul>")
        elif b[0] == "table":
            H.append("<table><tr>" + "".join(f"<th>{inline(h)}</th>" for h in b[1]) + "</tr>"
                     + "".join("<tr>" + "".join(f"<td>{inline(c)}</td>" for c in row) + "</tr>"
                               for row in b[2]) + "</table>")
        elif b[0] == "img":
            png = images.get(b[2])
            if png is not None:
                src = "data:image/png;base64," + base64.b64encode(png).decode("ascii")
                H.append(f"<p><img alt='{html.escape(b[1])}' src='{src}'></p>")
    H.append("</body></html>")
    return "\n".join(H) + "\n"


def summary_text(spec: Spec, frame, counts, skipped, ran, changed, wall, stats) -> str:
    """The summary printed at the end (Markdown, without the figures)."""
    return render_markdown(summary_blocks(spec, frame, counts, skipped, ran, changed, wall,
                                          stats))


def peak_figures(frame, qs) -> dict[str, bytes]:
    """Per quantity, PNG bytes of the distribution of |peak| over the ok cases: a histogram and
    the empirical CDF, the 95th and 99th percentiles marked (numpy's linear interpolation, as
    in the table). Quantities with fewer than two ok cases get no figure."""
    import matplotlib

    matplotlib.use("Agg")
    import io

    import matplotlib.pyplot as plt

    ok = frame[frame["status"] == "ok"]
    out = {}
    for q in qs:
        col = f"{q}_peak"
        if col not in ok:
            continue
        v = np.abs(ok[col].to_numpy(dtype=float))
        v = np.sort(v[np.isfinite(v)])
        if len(v) < 2:
            continue
        p95, p99 = np.percentile(v, 95), np.percentile(v, 99)
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 2.8))
        a1.hist(v, bins=min(40, max(5, int(np.sqrt(len(v))) * 2)), color="#4a7ab0",
                edgecolor="white")
        a1.set_ylabel("cases")
        a2.step(v, np.arange(1, len(v) + 1) / len(v), where="post", color="#4a7ab0")
        a2.set_ylabel("fraction of cases ≤ x")
        a2.set_ylim(0, 1.02)
        for ax in (a1, a2):
            for val, lab, ls in ((p95, "95th", "--"), (p99, "99th", ":")):
                ax.axvline(val, color="#b03030", ls=ls, lw=1.2,
                           label=f"{lab} percentile {val:.4g} {unit(q)}")
            ax.set_xlabel(f"|peak {q}| ({unit(q)})")
            ax.grid(alpha=0.3)
        a2.legend(fontsize=7, loc="lower right")
        fig.suptitle(f"|peak {q}| over {len(v)} ok cases: histogram and empirical CDF",
                     fontsize=10)
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=80)
        plt.close(fig)
        out[q] = buf.getvalue()
    return out


def write_summary(spec: Spec, blocks, frame, plots: bool = True) -> list[Path]:
    """``summary.md`` (figures as files in ``figures/``) and a self-contained ``summary.html``."""
    figs = peak_figures(frame, spec.quantities) if plots else {}
    images = {}
    blocks = list(blocks)
    if figs:
        blocks.append(("h2", "Distribution of the peaks"))
        for q, png in figs.items():
            rel = f"figures/peak-{safe_name(q)}.png"
            write_atomic(spec.out / rel, lambda fh, b=png: fh.write(b), mode="wb")
            images[rel] = png
            blocks.append(("img", f"|peak {q}|: histogram and empirical CDF", rel))
    write_text_atomic(spec.out / SUMMARY, render_markdown(blocks))
    write_text_atomic(spec.out / SUMMARY_HTML, render_html(blocks, images))
    return [spec.out / SUMMARY, spec.out / SUMMARY_HTML]


# --------------------------------------------------------------------------- executors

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


def _abandon_local_clusters() -> None:
    """Close and forget the local clusters whose start failed: Dask would otherwise close
    them again when the interpreter exits and print ``AssertionError: Status.init`` for a
    worker that never started."""
    try:
        from distributed.deploy.spec import SpecCluster
    except ImportError:
        return
    instances = getattr(SpecCluster, "_instances", None)
    for c in list(instances or ()):
        try:
            c.close(timeout=5)
        except BaseException:  # noqa: BLE001 - half-started: whatever it raises, it is gone
            pass
        try:
            instances.discard(c)
        except (AttributeError, TypeError):
            pass


class _Deferred:
    """SIGINT and SIGTERM held back while a local Dask cluster starts (a few seconds).

    A KeyboardInterrupt half-way through its start leaves nannies that failed to start,
    which Dask reports with tracebacks (``Nanny failed to start``, and again ``AssertionError:
    Status.init`` when the interpreter exits); the terminal's Ctrl-C to the process group
    would also reach the worker processes while they are being spawned, before they can
    ignore it. So: both are recorded instead of raised, and SIGINT is also blocked in this
    thread's signal mask (the threads and worker processes started now inherit the blocked
    mask: Ctrl-C never reaches the workers, the client stops them). ``got``: the signals received meanwhile; the caller
    closes the cluster and raises KeyboardInterrupt once it is up.
    """

    def __enter__(self):
        import signal
        import threading

        self.got, self.saved, self.mask = [], {}, None
        if threading.current_thread() is threading.main_thread():
            for s in (signal.SIGINT, signal.SIGTERM):
                self.saved[s] = signal.signal(s, lambda n, f: self.got.append(n))
            self.mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        return self

    def __exit__(self, *exc):
        import signal

        if self.mask is not None:
            if signal.SIGINT in signal.sigpending():     # a Ctrl-C meanwhile: take it here
                signal.sigwait({signal.SIGINT})
                self.got.append(signal.SIGINT)
            signal.pthread_sigmask(signal.SIG_SETMASK, self.mask)
        for s, h in self.saved.items():
            signal.signal(s, h)
        return False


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
            from validation import sweep as this

            self.client = None
            with _Deferred() as signals:       # a Ctrl-C now acts once the cluster is up
                try:
                    self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                                processes=True, silence_logs=logging.ERROR,
                                                dashboard_address=":0")
                    self.client = Client(self.cluster)
                    self.client.run(this._ignore_sigint)
                except Exception:
                    if not signals.got:
                        raise
                    # a SIGTERM to the process group killed a worker while it was being
                    # spawned (before it could ignore anything): an interruption, not a bug
                    _abandon_local_clusters()
                    raise KeyboardInterrupt from None
            if signals.got:
                self.close()
                raise KeyboardInterrupt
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

def series_path(spec: Spec, case: Case) -> Path:
    """Where ``--keep-series`` puts a case's time series: ``out/series/<case>.parquet``."""
    return spec.out / SERIES / f"{safe_name(case.name)}.parquet"


def run_sweep(spec_path, *, scheduler=None, workers=None, serial=False,
              flush_seconds=FLUSH_SECONDS, client=None, log=None, out=None,
              keep_series=False, plots=True, argv=None) -> SweepReport:
    """Run (or continue) the sweep of ``spec_path``; returns a :class:`SweepReport`.

    ``serial=True`` runs the cases in this process, one after another, without
    Dask; ``client`` uses an existing ``distributed.Client``; else
    ``scheduler`` (an address) or a new LocalCluster of ``workers`` processes
    (default one per core). Bad input raises :class:`InputError` before any
    case runs. ``log`` is a callable for the progress messages (default:
    print to stderr through the progress bar). ``out`` replaces the spec's
    output folder; ``keep_series`` also writes every case's time series to
    ``out/series/<case>.parquet`` (a finished case without one is run
    again); ``plots`` draws the distributions of the peaks in the summary; ``argv``: the
    command line recorded in the output folder's manifest (default ``sys.argv``).
    """
    t0 = time.perf_counter()
    spec = load_spec(spec_path, out=out)
    planned = plan(spec)
    # the run's hold on its folder: a lock (a second run into it is refused), the manifest of
    # what it wrote at the end; a sweep adds to its folder, so nothing earlier is removed
    folder = OutputFolder(spec.out, "fmb-sweep", list(sys.argv) if argv is None else argv,
                          "--out" if out is not None else f"{spec.path}: out").open()
    try:
        report = _sweep(spec, planned, folder, t0, scheduler=scheduler, workers=workers,
                        serial=serial, flush_seconds=flush_seconds, client=client, log=log,
                        keep_series=keep_series, plots=plots)
        folder.status = "complete"
        return report
    except KeyboardInterrupt:
        folder.status = "interrupted"
        raise
    finally:
        for note in folder.close():
            (log or (lambda m: print(f"note: {m}", file=sys.stderr)))(note)


def _sweep(spec, planned, folder, t0, *, scheduler, workers, serial, flush_seconds, client,
           log, keep_series, plots) -> SweepReport:
    """:func:`run_sweep` in its locked output folder."""
    import pandas  # noqa: F401 - before any case runs: a Ctrl-C inside its first import (at
    import tqdm  # noqa: F401 - the table's first flush, the bar's) would leave it half-imported

    from validation.output.progress import Progress

    stale = folder.stale
    table = ResultTable(spec, flush_seconds)
    cases = [c for c, _ in planned]
    table.order = cases
    todo, invalid, skipped, changed = [], [], 0, 0
    for case, scenario in planned:
        old = table.get(case.values)
        if old is not None and old.get("status") in FINISHED and not (
                keep_series and not series_path(spec, case).is_file()):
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
    total = len(todo) + len(invalid)
    # a bar on a terminal; elsewhere one line per finished case (record(); never a "\r")
    bar = Progress(total, "sweep", "case", enabled=bool(todo or invalid), tenths=False)
    say = log or (lambda msg: bar.write(msg, file=sys.stderr))
    if stale:
        say(f"removed {len(stale)} temporary file(s) left in {_show(spec.out)} by an "
            "interrupted run")
    for note in folder.notes:                # e.g. an earlier manifest that was ignored
        say(f"note: {note}")
    folder.notes = []
    if todo:                  # every path compiled once, here, before the workers start
        from validation.compile import ensure as compile_kernels

        took = compile_kernels(("engines", "batch"), say=say)
        if took is not None:
            say(f"compiled the numba kernels in {took:.0f} s (cached: later runs skip this)")
    if cluster is not None:
        say(cluster.label)
    if skipped:
        say(f"{skipped} of {len(cases)} cases already finished in {_show(table.path)}: skipped")
    not_ok = {"failed": 0, "stopped": 0}
    done = [0]

    def record(case, outcome):
        series = outcome.pop("series", None)
        if series is not None and keep_series:
            path = series_path(spec, case)
            write_atomic(path, lambda fh: series.to_parquet(fh, index=False), mode="wb")
        table.put(case, outcome)
        done[0] += 1
        if outcome["status"] != "ok":
            not_ok[outcome["status"]] += 1
            say(f"{case.name}: {outcome['status']}: {outcome['error']}")
            bar.set_postfix(not_ok)
        elif bar.lines and log is None:
            say(f"[{done[0]}/{total}] {case.name}: ok in {outcome.get('wall_s', 0.0):.1f} s")
        bar.update(1)

    try:
        for case, exc in invalid:
            outcome = {"status": "failed", "error": one_line(exc), "wall_s": 0.0}
            outcome.update(statistics(None, spec.quantities))
            record(case, outcome)
        if todo:
            executor = Serial() if serial else Dask(client if cluster is None
                                                    else cluster.client)
            _run(spec, todo, executor, record, keep_series)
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
    blocks = summary_blocks(spec, mine, counts, skipped, len(todo) + len(invalid), changed,
                            wall, stats)
    text = render_markdown(blocks)
    write_summary(spec, blocks, mine, plots=plots)
    return SweepReport(spec=spec, frame=frame, counts=counts, skipped=skipped,
                       ran=len(todo) + len(invalid), changed=changed, wall=wall, stats=stats,
                       text=text)


class _Parser(argparse.ArgumentParser):
    """argparse with errors in the one-line form of every other input error."""

    def error(self, message):
        self.exit(2, f"error: {message} (see {self.prog} --help)\n")


def _prog() -> str:
    argv0 = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else ""
    if argv0.startswith("fmb-"):
        return argv0
    spec = getattr(sys.modules.get("__main__"), "__spec__", None)
    if spec is not None and spec.name == "validation.sweep":
        return "python -m validation.sweep"
    return "python validation/sweep.py"


def parse_args(argv=None):
    prog = _prog()
    ap = _Parser(
        prog=prog, formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Run a parameter sweep (a grid of scenario keys) on Dask; one table of "
                    "per-case statistics, a summary with the distributions of the peaks.",
        epilog=f"""\
examples:
  {prog} example                        the shipped 6-case example (validation/sweeps/)
  {prog} fluct-200 --out results/f200   200 fluctuating-wind seeds, into results/f200
  {prog} my_spec.toml --keep-series     also keep every case's time series (Parquet)
  {prog} my_spec.toml --scheduler tcp://host:8786

outputs (in --out, else the spec's out, else results/sweep-<spec name>):
  results.parquet, results.csv, summary.md, summary.html, figures/, series/ (--keep-series),
  manifest.json (what the run wrote; a second run into the same folder meanwhile is refused)

exit status: 0 no case failed; 1 some case failed (run again to retry it); 2 bad input
(one line); 130 interrupted (Ctrl-C, SIGTERM: finished cases are kept)
""")
    ap.add_argument("spec", help="sweep spec TOML, or the name of a shipped one (example, "
                                 "fluct-200; see docs/sweep.md)")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--scheduler", metavar="ADDRESS",
                      help="run on an existing Dask cluster (e.g. tcp://host:8786); its workers "
                           "must be able to import this project")
    mode.add_argument("--serial", action="store_true",
                      help="no Dask: run the cases one after another in this process "
                           "(debugging, tests)")
    ap.add_argument("--workers", type=int, metavar="N",
                    help="worker processes of the local cluster (default: one per core)")
    ap.add_argument("--out", metavar="DIR",
                    help="output folder (default: the spec's out, relative to the spec's folder; "
                         "without one, results/sweep-<spec name> in the current folder)")
    ap.add_argument("--keep-series", action="store_true",
                    help="also write every case's time series to OUT/series/<case>.parquet")
    ap.add_argument("--no-plots", action="store_true",
                    help="no distribution plots in the summary")
    return ap.parse_args(argv)


def main(argv=None) -> int:
    import signal
    import threading

    saved = {}
    received = []
    if threading.current_thread() is threading.main_thread():
        def _interrupt(signum, frame):
            received.append(signum)
            raise KeyboardInterrupt
        # first (before the option parsing): Ctrl-C raises KeyboardInterrupt again (it replaces
        # the start-up handler of validation/_startup.py) and SIGTERM behaves like Ctrl-C
        saved = {signal.SIGTERM: signal.signal(signal.SIGTERM, _interrupt),
                 signal.SIGINT: signal.signal(signal.SIGINT, _interrupt)}
    try:
        try:
            args = parse_args(argv)
        except SystemExit as exc:           # --help (0) or a one-line usage error (2)
            return int(exc.code or 0)
        if args.workers is not None and args.workers < 1:
            raise OptionError("--workers", "an integer >= 1", args.workers)
        if args.workers is not None and (args.scheduler or args.serial):
            raise OptionError("--workers", "no --scheduler or --serial with it (it sizes the "
                              "local cluster)", args.workers)
        report = run_sweep(args.spec, scheduler=args.scheduler, workers=args.workers,
                           serial=args.serial, out=args.out, keep_series=args.keep_series,
                           plots=not args.no_plots,
                           argv=list(sys.argv) if argv is None else [_prog(), *argv])
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: the finished cases are in the table; run the same command again "
              "to continue", file=sys.stderr)
        return 130
    except Exception as exc:
        if not received:
            raise
        # an error that the signal caused (a KeyboardInterrupt inside a library's C code or an
        # import comes back as SystemError or a half-imported module): an interruption
        print(f"interrupted ({one_line(exc)}): the finished cases are in the table; run the "
              "same command again to continue", file=sys.stderr)
        return 130
    finally:
        for s, h in saved.items():
            signal.signal(s, h)
    print(report.text, end="")
    return 1 if report.failed else 0


if __name__ == "__main__":
    from validation.sweep import main as _main  # tasks pickle by reference to validation.sweep

    sys.exit(_main())
