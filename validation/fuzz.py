"""Fuzz the input side: mutated model and scenario files never get a traceback.

Usage::

    python validation/fuzz.py [--cases N] [--seed S] [--timeout SEC] [--jobs J]
                              [--run-engines all|hmm|none] [--report FILE]

Each case mutates the paper's model (``models/paper_4body.toml``) and a
scenario with every load on (1 to 3 mutations: numbers to extremes, NaN,
infinities, zero, negative; keys deleted, renamed, misspelt or added; types
swapped; values nested; names with odd characters; bodies dropped, doubled
or reordered; hulls turned, crossed or flattened; spreading forms and stages;
broken TOML text, deep nesting, bytes that are not UTF-8; a directory,
``/dev/null`` or a missing path instead of a file). ``--extras quick|deep`` adds the
other input classes (:data:`EXTRA_CLASSES`: the ``[hydrodynamics]`` table and its ``.nc``
file missing, truncated, byte-flipped or another hull's; radiation-fit cache files swapped,
truncated, foreign or a pickle; hulls near 10**4 vertices; byte-order marks and other
encodings; compare.py's options; every engine's ``accelerations()`` with wrong shapes,
dtypes, NaN, non-contiguous or read-only arrays and odd times). Then it does what a user
would: ``System.from_files``, builds every available engine, calls
``accelerations`` at two times and runs a short simulation (every engine, or
``hmm`` only). A case is *clean* when all of that works, stops cleanly
(:class:`~hmm_core.problem.errors.SimulationError`), or raises an
:class:`~hmm_core.problem.errors.InputError` whose message is one line, names the
model or the scenario file, and holds no placeholder (``<file>``) or repeated
prefix. Anything else is a finding: a traceback (any other exception), a bad
message, or a hang (no answer within ``--timeout`` seconds; every case runs
in a worker process that is killed and replaced when it hangs).

Cases are generated from ``--seed`` and the case number alone, so a finding is
reproduced with ``--seed S --only K``. Exit status 0 when every case is clean,
1 otherwise, 2 on bad options.

The mutated data is written with the small TOML writer below rather than a
library: the fuzzer must write what a careful writer refuses (NaN in odd
places, keys with control characters, 20,000 nested arrays without
recursing).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import tempfile
import time
import traceback
from pathlib import Path

if __package__ in (None, ""):  # run as a script: make the repository importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
PAPER_MODEL = ROOT / "models" / "paper_4body.toml"

#: the scenarios mutated, every load on; short, so that a clean case runs in well under a second
BASE_SCENARIOS = [
    {"name": "fuzz-seq", "t_end": 1.0, "dt": 0.005, "output_dt": 0.05,
     "spreading": {"form": "sequential", "duration": 2.0, "profile": "quintic"},
     "waves": {"height": 0.6, "period": 4.0},
     "wind": {"beaufort": 6, "shielding": True,
              "fluctuating": {"v10": 23.6, "K": 0.03, "dt": 0.1, "order": 4, "seed": 0}}},
    {"name": "fuzz-custom", "t_end": 0.5, "dt": 0.01, "output_dt": 0.05,
     "spreading": {"form": "custom", "profile": "cycloidal", "stage": [
         {"joint": "link3", "start": 0.0, "end": 0.4, "delta_deg": -90.0},
         {"joint": "deck4", "start": 0.1, "end": 0.5, "delta_deg": -90.0},
         {"joint": "deck2", "start": 0.2, "end": 0.6, "delta_deg": 180.0}]},
     "waves": {"height": 0.4, "period": 3.5, "GM": 0.3, "excitation": "eq25-shared"},
     "wind": {"mean_speed": -8.0}},
    {"name": "fuzz-still", "t_end": 0.3, "dt": 0.005, "output_dt": 0.05},
]

#: InputError texts that are placeholders, never a real file or key
PLACEHOLDERS = ("<file>", "<syntax>", "<api>", "<root>", "<columns>")
_REPEATED = re.compile(r"(?:^|\s)(\S+): \1: ")

OUTCOMES = ("ok", "stopped", "input-error", "bad-message", "traceback", "hang")
CLEAN = ("ok", "stopped", "input-error")


# ---------------------------------------------------------------------------- TOML writer

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k) -> str:
    k = str(k)
    return k if _BARE.match(k) else _string(k)


def _string(s: str) -> str:
    out = ['"']
    for ch in s:
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        elif 0xD800 <= ord(ch) <= 0xDFFF:        # a lone surrogate cannot be written: escape
            out.append("\\uFFFD")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def to_toml(data: dict) -> str:
    """TOML text of ``data``: scalars first, then ``[tables]`` and ``[[arrays of tables]]``."""
    lines: list[str] = []

    def emit(d: dict, prefix: list[str]):
        scal = {k: v for k, v in d.items() if not _is_section(v)}
        for k, v in scal.items():
            lines.append(f"{_key(k)} = {_value(v)}")
        for k, v in d.items():
            if not _is_section(v):
                continue
            path = prefix + [_key(k)]
            if isinstance(v, dict):
                lines.append("")
                lines.append("[" + ".".join(path) + "]")
                emit(v, path)
            else:
                for item in v:
                    lines.append("")
                    lines.append("[[" + ".".join(path) + "]]")
                    emit(item, path)

    emit(data, [])
    return "\n".join(lines) + "\n"


def _is_section(v) -> bool:
    return isinstance(v, dict) or (isinstance(v, list) and len(v) > 0
                                   and all(isinstance(x, dict) for x in v))


# ---------------------------------------------------------------------------- mutations

EXTREMES = [0.0, -0.0, -1.0, 1e300, -1e300, 1e-300, -1e-300, 1e-9, 1e9, 1e-7, 1e15,
            float("nan"), float("inf"), float("-inf"), 2 ** 63 - 1, -(2 ** 63), 7, 0]
ODD_STRINGS = ["", " ", "base:x", "deck2@0", "a/b", "..", "../escape", "/abs/path", "report.md",
               "x" * 300, "nul\u0000byte", "tab\there", "über", "Ωmega", "deck2 ", "1deck",
               "-", "a.b", "link3", "base", "deck4", "sequential", "custom", "quintic", "nan"]


def _paths(data, prefix=()):
    """Every ``(path, value)`` in nested dicts and lists (paths as tuples of keys/indices)."""
    out = []
    if isinstance(data, dict):
        for k, v in data.items():
            out.append((prefix + (k,), v))
            out.extend(_paths(v, prefix + (k,)))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            out.append((prefix + (i,), v))
            out.extend(_paths(v, prefix + (i,)))
    return out


def _get_parent(data, path):
    node = data
    for p in path[:-1]:
        node = node[p]
    return node


def _misspell(rng, k: str) -> str:
    if not k:
        return "x"
    i = int(rng.integers(len(k)))
    kind = int(rng.integers(5))
    if kind == 0:
        return k[:i] + k[i + 1:] or k + k
    if kind == 1:
        return k[:i] + k[i] + k[i:]
    if kind == 2 and len(k) > 1:
        j = min(i + 1, len(k) - 1)
        s = list(k)
        s[i], s[j] = s[j], s[i]
        return "".join(s) if "".join(s) != k else k + "s"
    if kind == 3:
        return k.upper() if k != k.upper() else k.lower() + "_"
    return k + "s"


def mutate_model(rng, data: dict) -> str:
    """A structural change of a model that may well stay valid (new tree, massless bodies)."""
    bodies = data.get("body")
    if not isinstance(bodies, list) or not bodies or not all(isinstance(b, dict) for b in bodies):
        return mutate(rng, data)
    kind = int(rng.integers(7))
    n = len(bodies)
    if kind == 0 and n > 1:                             # a copy of a body on a random parent
        src = json.loads(json.dumps(bodies[int(rng.integers(1, n))]))
        src["name"] = f"extra{int(rng.integers(1000))}"
        src["parent"] = bodies[int(rng.integers(n))].get("name", "base")
        bodies.insert(int(rng.integers(1, n + 1)), src)
        return f"add body {src['name']} on {src['parent']}"
    if kind == 1 and n > 1:                             # a massless body
        b = bodies[int(rng.integers(1, n))]
        b["mass"], b["inertia"] = 0.0, 0.0
        if rng.random() < 0.5:
            b.pop("com", None)
        return f"massless {b.get('name')}"
    if kind == 2:                                       # a single floating body
        del bodies[1:]
        return "single body"
    if kind == 3 and n > 2:                             # swap two bodies (parents may come late)
        i, j = sorted(int(x) for x in rng.choice(np.arange(1, n), 2, replace=False))
        bodies[i], bodies[j] = bodies[j], bodies[i]
        return f"swap bodies {i} and {j}"
    if kind == 4 and n > 1:                             # another parent
        i = int(rng.integers(1, n))
        bodies[i]["parent"] = bodies[int(rng.integers(n))].get("name", "base")
        return f"body[{i}].parent -> {bodies[i]['parent']}"
    if kind == 5:                                       # a hull moved or resized a little
        hulls = [b for b in bodies if isinstance(b.get("hull"), list)]
        if hulls:
            b = hulls[int(rng.integers(len(hulls)))]
            f, dx, dy = float(rng.uniform(0.2, 3.0)), float(rng.normal(0, 2)), float(rng.normal(0, 1))
            try:
                b["hull"] = [[x * f + dx, y * f + dy] for x, y in b["hull"]]
            except (TypeError, ValueError):
                return mutate(rng, data)
            return f"hull of {b.get('name')} * {f:.3g} + ({dx:.3g}, {dy:.3g})"
    return _gentle(rng, data)


def mutate_scenario(rng, data: dict) -> str:
    """A change of a scenario's spreading or time grid that may well stay valid."""
    kind = int(rng.integers(5))
    if kind == 0:
        data["spreading"] = {"form": str(rng.choice(["sequential", "synchronous"])),
                             "duration": float(rng.choice([0.01, 0.1, 1.0, 2.0, 15.0, 1e4])),
                             "profile": str(rng.choice(["quintic", "cycloidal"]))}
        return f"spreading {data['spreading']}"
    if kind == 1:
        joints = ["deck2", "link3", "deck4", "base", "nope"]
        stages = []
        for _ in range(int(rng.integers(0, 5))):
            t0 = float(rng.choice([0.0, 0.1, 0.5, -0.1]))
            stages.append({"joint": str(rng.choice(joints)), "start": t0,
                           "end": t0 + float(rng.choice([1e-9, 0.004, 0.05, 0.3, 2.0])),
                           "delta_deg": float(rng.uniform(-360, 360))})
        data["spreading"] = {"form": "custom", "stage": stages} if stages else {"form": "custom"}
        return f"custom stages {len(stages)}"
    if kind == 2:
        data.pop("spreading", None)
        return "no spreading"
    if kind == 3:
        dt = float(rng.choice([1e-300, 1e-9, 1e-7, 1e-5, 1e-3, 0.005, 0.02, 0.1, 1.0]))
        data["dt"] = dt
        data["output_dt"] = dt * int(rng.choice([1, 2, 10, 100]))
        data["t_end"] = float(rng.choice([data["output_dt"], 0.3, 1.0, 100.0, 1e6, 1e300]))
        return f"dt {dt:g}, output_dt {data['output_dt']:g}, t_end {data['t_end']:g}"
    return _gentle(rng, data)


def _gentle(rng, data: dict) -> str:
    """A number scaled by 10**U(-3, 3) (or negated): often still a valid input."""
    nums = [(p, v) for p, v in _paths(data)
            if isinstance(v, (int, float)) and not isinstance(v, bool)]
    if not nums:
        return mutate(rng, data)
    path, value = nums[int(rng.integers(len(nums)))]
    f = float(10.0 ** rng.uniform(-3, 3)) * (-1.0 if rng.random() < 0.15 else 1.0)
    new = value * f if isinstance(value, float) else int(round(value * f))
    _get_parent(data, path)[path[-1]] = new
    return f"{'.'.join(map(str, path))}: {value!r} -> {new!r}"


def mutate(rng, data: dict) -> str:
    """Apply one random mutation to ``data`` in place; returns its description."""
    paths = _paths(data)
    kind = int(rng.integers(12))
    if not paths:
        data["x"] = 1
        return "add key x to an empty table"
    path, value = paths[int(rng.integers(len(paths)))]
    parent = _get_parent(data, path)
    last = path[-1]
    where = ".".join(str(p) for p in path)
    if kind in (0, 1, 2):                                   # numbers to extremes
        nums = [(p, v) for p, v in paths
                if isinstance(v, (int, float)) and not isinstance(v, bool)]
        if nums:
            path, value = nums[int(rng.integers(len(nums)))]
            parent = _get_parent(data, path)
            new = EXTREMES[int(rng.integers(len(EXTREMES)))]
            if kind == 2 and isinstance(value, (int, float)):
                new = value * float(10.0 ** rng.integers(-12, 13)) * float(rng.choice([-1, 1]))
            parent[path[-1]] = new
            return f"{'.'.join(map(str, path))}: {value!r} -> {new!r}"
    if kind == 3 and isinstance(parent, dict):              # delete a key
        del parent[last]
        return f"delete {where}"
    if kind == 4 and isinstance(parent, dict):              # misspell / rename a key
        new = _misspell(rng, str(last))
        parent[new] = parent.pop(last)
        return f"rename {where} -> {new!r}"
    if kind == 5:                                           # type swap
        choices = ["3.5", True, [1.0, 2.0], {"a": 1}, [], 42, "x", [[1.0, 2.0]], [1.0]]
        new = choices[int(rng.integers(len(choices)))]
        parent[last] = new
        return f"{where}: {type(value).__name__} -> {new!r}"
    if kind == 6:                                           # nest
        parent[last] = [value] if rng.random() < 0.5 else {"value": value}
        return f"nest {where}"
    if kind == 7:                                           # odd strings
        strs = [(p, v) for p, v in paths if isinstance(v, str)]
        if strs:
            path, value = strs[int(rng.integers(len(strs)))]
            new = ODD_STRINGS[int(rng.integers(len(ODD_STRINGS)))]
            _get_parent(data, path)[path[-1]] = new
            return f"{'.'.join(map(str, path))}: {value!r} -> {new!r}"
    if kind == 8 and isinstance(parent, dict):              # add an unknown or a misspelt key
        new = _misspell(rng, str(last)) if rng.random() < 0.5 else "extra"
        parent[new] = value
        return f"add {new!r} beside {where}"
    if kind == 9:                                           # lists: shorten, lengthen, reorder
        lists = [(p, v) for p, v in paths if isinstance(v, list) and v]
        if lists:
            path, value = lists[int(rng.integers(len(lists)))]
            op = int(rng.integers(4))
            lst = _get_parent(data, path)[path[-1]]
            if op == 0:
                lst.pop(int(rng.integers(len(lst))))
            elif op == 1:
                lst.append(lst[int(rng.integers(len(lst)))])
            elif op == 2:
                lst.reverse()
            else:
                lst[:] = [lst[int(i)] for i in rng.permutation(len(lst))]
            return f"{'.'.join(map(str, path))}: {['pop', 'duplicate', 'reverse', 'shuffle'][op]}"
    if kind == 10:                                          # scale a whole vector/polygon
        vecs = [(p, v) for p, v in paths if isinstance(v, list) and v
                and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)]
        if vecs:
            path, value = vecs[int(rng.integers(len(vecs)))]
            f = float(rng.choice([1e300, 1e-300, 1e6, 1e-6, -1.0, 0.0]))
            _get_parent(data, path)[path[-1]] = [x * f for x in value]
            return f"{'.'.join(map(str, path))} * {f:g}"
    # kind 11 (and fall-through): delete a whole table or list element
    if isinstance(parent, list) and len(parent) > 1:
        parent.pop(last)
        return f"drop {where}"
    if isinstance(parent, dict):
        parent.pop(last)
        return f"delete {where}"
    return "no change"


def _text_mutation(rng, text: str) -> tuple[bytes, str]:
    """A mutation of the file's text or bytes (syntax, encoding, nesting)."""
    kind = int(rng.integers(7))
    if kind == 0:
        cut = int(rng.integers(len(text)))
        return text[:cut].encode(), f"truncate at {cut}"
    if kind == 1:
        i = int(rng.integers(len(text)))
        return text[:i].encode() + b"\xff\xfe" + text[i:].encode(), f"bytes ff fe at {i}"
    if kind == 2:
        depth = int(rng.choice([100, 1000, 20000]))
        return (text + "deep = " + "[" * depth + "]" * depth + "\n").encode(), f"nest {depth} deep"
    if kind == 3:
        depth = int(rng.choice([100, 20000]))
        return (text + "deep = " + "{a = " * depth + "1" + "}" * depth + "\n").encode(), \
            f"inline tables {depth} deep"
    if kind == 4:
        i = int(rng.integers(len(text)))
        ch = str(rng.choice(list("=[]{}\"'#\n,.")))
        return (text[:i] + ch + text[i:]).encode(), f"insert {ch!r} at {i}"
    if kind == 5:
        return b"", "empty file"
    return (text + text).encode(), "file twice"


def make_case(seed: int, k: int) -> dict:
    """Case ``k`` of seed ``seed``: the bytes of both files (or a special path) and what changed."""
    import tomllib

    rng = np.random.default_rng([seed, k])
    model = tomllib.loads(PAPER_MODEL.read_text())
    scen = json.loads(json.dumps(BASE_SCENARIOS[int(rng.integers(len(BASE_SCENARIOS)))]))
    notes = []
    special = {"model": None, "scenario": None}
    texts = {}
    n = int(rng.integers(1, 4))
    for _ in range(n):
        target = "model" if rng.random() < 0.55 else "scenario"
        r = rng.random()
        if r < 0.04:
            special[target] = str(rng.choice(["directory", "/dev/null", "missing"]))
            notes.append(f"{target}: {special[target]}")
        elif r < 0.12:
            texts[target] = None  # text mutation below, applied after the data mutations
            notes.append(f"{target}: text")
        else:
            data = model if target == "model" else scen
            if rng.random() < 0.5:
                what = (mutate_model if target == "model" else mutate_scenario)(rng, data)
            else:
                what = mutate(rng, data)
            notes.append(f"{target}: {what}")
    out = {"seed": seed, "case": k, "notes": notes, "special": special}
    for target, data in (("model", model), ("scenario", scen)):
        text = to_toml(data)
        if target in texts:
            raw, what = _text_mutation(rng, text)
            notes[notes.index(f"{target}: text")] = f"{target}: text {what}"
            out[target] = raw
        else:
            out[target] = text.encode()
    return out


# ---------------------------------------------------------------------------- one case

def _check_message(msg: str, files) -> str | None:
    """Why an InputError message is not acceptable, or None."""
    if "\n" in msg or "\r" in msg:
        return "message of several lines"
    if not any(msg.startswith(f"{f}: ") or msg.startswith(f"{f} (") for f in files):
        return "message does not start with the model or scenario file"
    for p in PLACEHOLDERS:
        if p in msg:
            return f"placeholder {p} in message"
    if _REPEATED.search(msg):
        return "repeated prefix in message"
    return None


def run_case(case: dict, workdir: Path, run_engines: str = "all") -> dict:
    """Run one case; returns ``{"outcome", "detail", ...}`` (never raises)."""
    import engines
    from hmm_core import System
    from hmm_core.problem.errors import InputError, SimulationError

    workdir.mkdir(parents=True, exist_ok=True)
    paths = {}
    for target in ("model", "scenario"):
        sp = case["special"][target]
        if sp == "directory":
            p = workdir / f"{target}-dir.toml"
            p.mkdir(exist_ok=True)
        elif sp == "/dev/null":
            p = Path("/dev/null")
        elif sp == "missing":
            p = workdir / f"{target}-missing.toml"
        else:
            p = workdir / f"{target}.toml"
            p.write_bytes(case[target])
        paths[target] = p
    files = [str(paths["model"]), str(paths["scenario"])]
    stage = "load"
    try:
        system = System.from_files(paths["model"], paths["scenario"])
        names = engines.available_engines()
        sc = system.scenario
        t_mid = 0.5 * sc.t_end
        y0 = system.initial_base_state
        for name in names:
            stage = f"build {name}"
            eng = engines.get_engine(name, system)
            stage = f"accelerations {name}"
            eng.accelerations(0.0, y0)
            eng.accelerations(t_mid, y0 + np.array([0.01, -0.02, 0.01, 0.1, -0.1, 0.05]))
        if run_engines != "none" and sc.output_dt / sc.dt <= 400:
            stage = "short run"
            short = system.with_scenario(t_end=sc.output_dt * max(1, min(4, sc.n_rows - 1)))
            for name in (names if run_engines == "all" else ["hmm"]):
                stage = f"run {name}"
                try:
                    engines.run(short, name)
                except SimulationError:
                    return {"outcome": "stopped", "detail": stage}
        return {"outcome": "ok", "detail": ""}
    except InputError as exc:
        msg = str(exc)
        bad = _check_message(msg, files)
        if bad is not None:
            return {"outcome": "bad-message", "detail": f"{stage}: {bad}: {msg}"}
        return {"outcome": "input-error", "detail": msg.replace(str(workdir) + "/", "")}
    except SimulationError as exc:
        return {"outcome": "stopped", "detail": f"{stage}: {exc}"}
    except BaseException as exc:   # noqa: BLE001 - every other exception is a finding
        if isinstance(exc, KeyboardInterrupt):
            raise
        tb = traceback.extract_tb(exc.__traceback__)
        where = f"{tb[-1].filename.replace(str(ROOT) + '/', '')}:{tb[-1].lineno}" if tb else ""
        text = str(exc).replace("\n", " ")[:300]
        return {"outcome": "traceback",
                "detail": f"{stage}: {type(exc).__name__}: {text} ({where})"}


def _worker(conn, workdir: str, run_engines: str):
    """Worker process: answer cases sent over ``conn`` until it sends None."""
    import warnings

    warnings.simplefilter("ignore")
    base = Path(workdir)
    while True:
        case = conn.recv()
        if case is None:
            return
        out = run_case(case, base / f"case{case['case']}", run_engines)
        conn.send(out)


# ---------------------------------------------------------------------------- more classes
#
# Inputs beside the model and scenario text, each case in this process (every one is short):
# the [hydrodynamics] table and its .nc file, the radiation-fit cache, hull polygons near the
# vertex limit, byte-order marks and other encodings, compare.py's options, and the engines'
# accelerations() with odd arguments. Same rule: a result or a clean one-line error.

BEM_MODEL = ROOT / "models" / "paper_4body_bem.toml"
DATABASE = ROOT / "models" / "paper_4body.hydro.nc"
STILL = {"name": "fuzz-x", "t_end": 0.1, "dt": 0.005, "output_dt": 0.05}
#: profiles of the extra classes: cases per class (the quick test tier, and by hand)
EXTRA_PROFILES = {"quick": 4, "deep": 40}


def _outcome(fn, files) -> dict:
    """Run ``fn()``; its outcome as in :func:`run_case` (``files``: what an error must name)."""
    from hmm_core.problem.errors import InputError, SimulationError

    try:
        fn()
        return {"outcome": "ok", "detail": ""}
    except InputError as exc:
        from hmm_core.problem.errors import _one_line

        bad = (_check_message(str(exc), [_one_line(f) for f in files]) if files else
               "message of several lines" if "\n" in str(exc) else None)
        return ({"outcome": "bad-message", "detail": f"{bad}: {exc}"} if bad else
                {"outcome": "input-error", "detail": str(exc)})
    except SimulationError as exc:
        return {"outcome": "stopped", "detail": str(exc)}
    except Exception as exc:  # noqa: BLE001 - a finding
        tb = traceback.extract_tb(exc.__traceback__)
        where = f"{tb[-1].filename.replace(str(ROOT) + '/', '')}:{tb[-1].lineno}" if tb else ""
        return {"outcome": "traceback",
                "detail": f"{type(exc).__name__}: {str(exc)[:200]} ({where})"}


def _hydro_case(rng, work: Path, deep: bool):
    """The [hydrodynamics] table and its database: missing, truncated, byte-flipped, another
    hull's, keys mutated. (Quick: the radiation fit off, so that no case fits a kernel.)"""
    import tomllib

    from hmm_core import System

    data = tomllib.loads(BEM_MODEL.read_text())
    ht = data["hydrodynamics"]
    raw = DATABASE.read_bytes()
    db = work / "db.hydro.nc"
    kind = int(rng.integers(6))
    if kind == 0:
        what = "database missing"
        db = work / "missing.nc"
    elif kind == 1:
        cut = int(rng.integers(len(raw)))
        db.write_bytes(raw[:cut])
        what = f"database truncated at {cut}"
    elif kind == 2:
        b = bytearray(raw)
        for _ in range(int(rng.integers(1, 4))):
            b[int(rng.integers(len(b)))] ^= int(rng.integers(1, 256))
        db.write_bytes(bytes(b))
        what = "database bytes flipped"
    elif kind == 3:                                     # another hull: the base resized
        db.write_bytes(raw)
        f = float(rng.choice([0.5, 0.9, 1.1, 2.0]))
        data["body"][0]["hull"] = [[x * f, y] for x, y in data["body"][0]["hull"]]
        what = f"base hull x{f:g} (another hull's database)"
    else:
        db.write_bytes(raw)
        what = mutate(rng, ht)
    ht["database"] = str(db)
    if not deep:
        ht["radiation"] = False
    model = work / "bem.toml"
    model.write_text(to_toml(data))
    scen = work / "s.toml"
    sc = dict(STILL, waves={"height": 0.5, "period": float(rng.choice([0.5, 4.0, 60.0])),
                           "excitation": "bem"})
    scen.write_text(to_toml(sc))
    from hmm_core.hydrodynamics import cummins
    cummins._DATABASES.clear()
    return what, (lambda: System.from_files(model, scen)), [model, scen, db]


def _cache_case(rng, work: Path, deep: bool):
    """The radiation-fit cache: another fit's file (swapped), truncated, foreign bytes, a
    pickle (poisoned), or the right file: never loaded unless it is the right one."""
    import pickle

    from hmm_core.hydrodynamics import cummins

    db = cummins.database(DATABASE)
    key = (db.source, float(cummins.FIT_TOLERANCE), 30.0, 0.02, 3)
    full = cummins._fit_key(db, key)
    good = cummins.fit_cache_dir() / f"{full[:32]}.npz"
    path = work / "fit.npz"
    kind = int(rng.integers(5))
    body = good.read_bytes() if good.is_file() else b""
    if kind == 0 and body:
        path.write_bytes(body)
        full_used, what = "0" * 64, "swapped (another key)"
    elif kind == 1 and body:
        path.write_bytes(body[:int(rng.integers(len(body)))])
        full_used, what = full, "truncated"
    elif kind == 2:
        path.write_bytes(rng.bytes(int(rng.integers(0, 5000))))
        full_used, what = full, "foreign bytes"
    else:
        path.write_bytes(pickle.dumps({"A": np.eye(2), "key": full}))
        full_used, what = full, "poisoned (a pickled dict)"
    notes = []

    def run():
        fit = cummins._read_fit(path, full_used, notes.append)
        if fit is not None and what != "truncated":
            raise AssertionError(f"a {what} cache file was used")
        if fit is None and len(notes) != 1:
            raise AssertionError(f"no one-line note for a {what} cache file: {notes}")
    return f"fit cache {what}", run, [path]


def _polygon_case(rng, work: Path, deep: bool):
    """A base hull of about 10**4 vertices (an ellipse, jittered: maybe not simple)."""
    import tomllib

    from hmm_core.problem.geometry import MAX_HULL_VERTICES
    from hmm_core.problem.model import load_model

    data = tomllib.loads(PAPER_MODEL.read_text())
    n = int(rng.choice([MAX_HULL_VERTICES - 1, MAX_HULL_VERTICES, MAX_HULL_VERTICES + 1]))
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    jitter = float(rng.choice([0.0, 0.0, 1e-3, 0.2]))
    r = 1.0 + jitter * rng.standard_normal(n)
    data["body"][0]["hull"] = [[float(1.65 * r[i] * np.cos(t[i])),
                                float(0.82 + 0.82 * r[i] * np.sin(t[i]))] for i in range(n)]
    model = work / "poly.toml"
    model.write_text(to_toml(data))
    return f"hull of {n} vertices, jitter {jitter:g}", (lambda: load_model(model)), [model]


_BOMS = [b"\xef\xbb\xbf", b"\xff\xfe", b"\xfe\xff", b"\xff\xfe\x00\x00", b""]


def _encoding_case(rng, work: Path, deep: bool):
    """The model or scenario with a byte-order mark and/or another encoding."""
    from hmm_core import System

    target = str(rng.choice(["model", "scenario"]))
    text = PAPER_MODEL.read_text() if target == "model" else to_toml(STILL) + "# dé\n"
    enc = str(rng.choice(["utf-8", "utf-16-le", "utf-16-be", "utf-32", "latin-1", "cp1252"]))
    bom = _BOMS[int(rng.integers(len(_BOMS)))]
    p = work / f"{target}.toml"
    p.write_bytes(bom + text.encode(enc, errors="replace"))
    other = work / ("s.toml" if target == "model" else "m.toml")
    if target == "model":
        other.write_text(to_toml(STILL))
        files = (p, other)
    else:
        other.write_bytes(PAPER_MODEL.read_bytes())
        files = (other, p)
    return f"{target}: BOM {bom.hex()} + {enc}", (lambda: System.from_files(*files)), list(files)


OPTION_VALUES = {
    "--out": ["", " ", "/", "/..", "x" * 300, "a/" + "y" * 300 + "/b", "nul\x00", ".", "-"],
    "--jobs": ["0", "-1", "x", "1e3", "99999999999999999999", "1"],
    "--engines": ["", ",", "hmm,,", "all,hmm", "HMM", "hmm;mujoco", "hmm"],
    "--scenario": ["", "/dev/null", "nope", "static-seq-15", "x" * 300, "nul\x00.toml"],
    "--model": ["", "/", "paper-4body", "x" * 300, "paper_4body", "nul\x00.toml"],
}


def _options_case(rng, work: Path, deep: bool):
    """compare.py's options, fuzzed, up to the plan and the output-folder checks (no run)."""
    from validation import compare

    argv = ["--scenario", str(ROOT / "tests" / "data" / "short-seq.toml")]
    for opt in rng.choice(list(OPTION_VALUES), size=int(rng.integers(1, 4)), replace=False):
        vals = OPTION_VALUES[str(opt)]
        argv += [str(opt), str(vals[int(rng.integers(len(vals)))])]
    if "--out" not in argv:
        argv += ["--out", str(work / "out")]

    def run():
        try:
            args = compare.parse_args(argv)
        except SystemExit as exc:              # argparse's own one-line usage error
            if exc.code != 2:
                raise AssertionError(f"argparse exit {exc.code}") from None
            return
        compare.make_plan(args)
    return f"options {argv[2:]}", run, []     # (an option, a file or the output folder)


_BAD_ARGS = [np.zeros(5), np.zeros((6, 1)), np.zeros(6, dtype=complex), np.array(["1"] * 6),
             np.full(6, np.nan), np.full(6, np.inf), np.zeros(12)[::2], np.zeros(6, np.float32),
             np.zeros(6, dtype=">f8"), [0.0] * 6, "000000", None]
_BAD_TIMES = [0.0, "3", True, np.nan, np.inf, 1j, np.array([0.0, 1.0]), np.float32(0.25),
              np.array(0.5), -1.0, 1e300, None]


def _accelerations_case(rng, work: Path, deep: bool):
    """An engine's accelerations() with a wrong shape, dtype, NaN, a non-contiguous or
    read-only array, an odd time: a one-line TypeError/ValueError naming the argument, or
    an answer of the right shapes."""
    import engines
    from hmm_core import System

    name = str(rng.choice(sorted(engines.available_engines())))
    system = _accel_system()
    y = system.initial_base_state.copy()
    t = _BAD_TIMES[int(rng.integers(len(_BAD_TIMES)))]
    st = _BAD_ARGS[int(rng.integers(len(_BAD_ARGS)))] if rng.random() < 0.7 else y.copy()
    if isinstance(st, np.ndarray) and rng.random() < 0.3:
        st = st.copy()
        st.setflags(write=False)

    def run():
        eng = engines.get_engine(name, system)
        try:
            a, tq = eng.accelerations(t, st)
        except (TypeError, ValueError) as exc:
            msg = str(exc)
            if "\n" in msg or not re.match(r"^(t|base_state|aux): expected ", msg):
                raise AssertionError(f"unclear message: {msg}") from None
            return
        if np.shape(a) != (3,) or np.shape(tq) != (system.model.n - 1,):
            raise AssertionError(f"shapes {np.shape(a)}, {np.shape(tq)}")
        a2, _ = eng.accelerations(0.0, y)              # still healthy afterwards
        if not np.all(np.isfinite(a2)):
            raise AssertionError("the engine is broken after an odd call")
    return f"{name}.accelerations({t!r:.20}, {type(st).__name__} {np.shape(st)})", run, []


_ACCEL = {}


def _accel_system():
    if "s" not in _ACCEL:
        from hmm_core import System
        _ACCEL["s"] = System.from_files(PAPER_MODEL, ROOT / "tests" / "data" / "short-seq.toml")
    return _ACCEL["s"]


EXTRA_CLASSES = {"hydro": _hydro_case, "cache": _cache_case, "polygon": _polygon_case,
                 "encoding": _encoding_case, "options": _options_case,
                 "accelerations": _accelerations_case}


def fuzz_extras(seed: int = 0, per_class: int | None = None, profile: str = "quick",
                classes=None) -> list[dict]:
    """``per_class`` cases (default: the profile's) of every class of :data:`EXTRA_CLASSES`,
    in this process; one record per case (``class``, ``case``, ``notes``, ``outcome``)."""
    import warnings

    per_class = EXTRA_PROFILES[profile] if per_class is None else per_class
    deep = profile == "deep"
    records = []
    with tempfile.TemporaryDirectory(prefix="hmm-fuzz-x-") as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for ci, (cname, make) in enumerate(EXTRA_CLASSES.items()):
            if classes is not None and cname not in classes:
                continue
            for k in range(per_class):
                rng = np.random.default_rng([seed, 1000 + ci, k])
                work = Path(tmp) / f"{cname}{k}"
                work.mkdir()
                t0 = time.monotonic()
                try:
                    what, fn, files = make(rng, work, deep)
                except Exception as exc:  # noqa: BLE001 - the case itself could not be made
                    what, fn, files = "make", (lambda e=exc: (_ for _ in ()).throw(e)), []
                out = _outcome(fn, files)
                out.update({"class": cname, "case": k, "notes": [f"{cname}: {what}"],
                            "seconds": round(time.monotonic() - t0, 3)})
                records.append(out)
    return records


# ---------------------------------------------------------------------------- the run

def fuzz(cases: int = 200, seed: int = 0, timeout: float = 60.0, jobs: int = 1,
         run_engines: str = "all", only=None, progress=None) -> list[dict]:
    """Run the cases in ``jobs`` worker processes; returns one record per case.

    A case that does not answer within ``timeout`` seconds is a ``hang``: its
    worker is killed and replaced.
    """
    import multiprocessing as mp
    from multiprocessing.connection import wait

    ctx = mp.get_context("spawn")
    todo = list(only) if only is not None else list(range(cases))
    records: dict[int, dict] = {}
    with tempfile.TemporaryDirectory(prefix="hmm-fuzz-") as tmp:
        def start():
            a, b = ctx.Pipe()
            p = ctx.Process(target=_worker, args=(b, tmp, run_engines), daemon=True)
            p.start()
            b.close()
            return {"proc": p, "conn": a, "case": None, "t0": 0.0, "warm": False}

        workers = [start() for _ in range(max(1, min(jobs, len(todo))))]
        queue = list(todo)
        while queue or any(w["case"] is not None for w in workers):
            for w in workers:
                if w["case"] is None and queue:
                    k = queue.pop(0)
                    case = make_case(seed, k)
                    w["conn"].send(case)
                    w["case"] = case
                    w["t0"] = time.monotonic()
            busy = [w for w in workers if w["case"] is not None]
            ready = wait([w["conn"] for w in busy], timeout=1.0)
            now = time.monotonic()
            for w in busy:
                case = w["case"]
                # a worker's first answer includes its imports and the kernels' compilation
                limit = timeout + (0.0 if w["warm"] else 120.0)
                if w["conn"] in ready:
                    try:
                        out = w["conn"].recv()
                    except EOFError:
                        out = {"outcome": "traceback",
                               "detail": f"worker died (exit code {w['proc'].exitcode})"}
                        w.update(start())
                    else:
                        w["warm"] = True
                elif now - w["t0"] > limit or not w["proc"].is_alive():
                    alive = w["proc"].is_alive()
                    w["proc"].kill()
                    w["proc"].join()
                    out = {"outcome": "hang" if alive else "traceback",
                           "detail": (f"no answer within {limit:.0f} s" if alive else
                                      f"worker died (exit code {w['proc'].exitcode})")}
                    w.update(start())
                else:
                    continue
                out.update(case=case["case"], notes=case["notes"],
                           seconds=round(now - w["t0"], 3))
                records[case["case"]] = out
                w["case"] = None
                if progress is not None:
                    progress(len(records), len(todo))
        for w in workers:
            try:
                w["conn"].send(None)
            except (BrokenPipeError, OSError):
                pass
            w["proc"].join(timeout=10)
            if w["proc"].is_alive():
                w["proc"].kill()
    return [records[k] for k in todo]


def summary(records: list[dict], seed: int) -> str:
    counts = {o: sum(r["outcome"] == o for r in records) for o in OUTCOMES}
    clean = sum(counts[o] for o in CLEAN)
    lines = [f"fuzz: {len(records)} cases (seed {seed}): {clean} clean ("
             + ", ".join(f"{counts[o]} {o}" for o in CLEAN) + "); "
             + ", ".join(f"{counts[o]} {o}" for o in OUTCOMES if o not in CLEAN)]
    for r in records:
        if r["outcome"] not in CLEAN:
            lines.append(f"  case {r['case']} [{r['outcome']}] {'; '.join(r['notes'])}: "
                         f"{r['detail']}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="validation/fuzz.py",
                                 description="Fuzz model and scenario inputs; every case must end "
                                             "in a result, a clean stop or a one-line input error.")
    ap.add_argument("--cases", type=int, default=200, help="number of cases (default 200)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the cases (default 0)")
    ap.add_argument("--only", type=str, default=None,
                    help="comma-separated case numbers to run (to reproduce a finding)")
    ap.add_argument("--timeout", type=float, default=60.0,
                    help="seconds a case may take before it counts as a hang (default 60)")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    ap.add_argument("--run-engines", choices=["all", "hmm", "none"], default="all",
                    help="engines of the short run of each loadable case (default all)")
    ap.add_argument("--report", type=str, default=None, help="also write every record as JSON")
    ap.add_argument("--extras", choices=["none", *EXTRA_PROFILES], default="none",
                    help="also run the other input classes (databases, caches, 10**4-vertex "
                         "hulls, encodings, options, accelerations()): 'quick' "
                         f"({EXTRA_PROFILES['quick']} cases each) or 'deep' "
                         f"({EXTRA_PROFILES['deep']} each, the radiation fit on)")
    try:
        args = ap.parse_args(argv)
    except SystemExit as exc:
        return 2 if exc.code else 0
    if args.cases < 1 or args.jobs < 1 or not args.timeout > 0:
        print("error: --cases and --jobs must be >= 1 and --timeout > 0", file=sys.stderr)
        return 2
    only = None
    if args.only:
        try:
            only = [int(x) for x in args.only.split(",") if x.strip()]
        except ValueError:
            print(f"error: --only: expected comma-separated integers, got {args.only!r}",
                  file=sys.stderr)
            return 2
    from validation.output.progress import Progress

    # a bar on a terminal, else a line at each tenth of the cases
    bar = Progress(len(only) if only else args.cases, "fuzz", "case")

    def progress(done, total):
        bar.update(done - bar.n)

    t0 = time.monotonic()
    records = fuzz(args.cases, args.seed, args.timeout, args.jobs, args.run_engines, only,
                   progress)
    bar.close()
    if args.extras != "none":
        records += fuzz_extras(args.seed, profile=args.extras)
    print(summary(records, args.seed))
    print(f"({time.monotonic() - t0:.0f} s)")
    if args.report:
        Path(args.report).write_text(json.dumps(records, indent=1) + "\n")
    return 0 if all(r["outcome"] in CLEAN for r in records) else 1


if __name__ == "__main__":
    sys.exit(main())
