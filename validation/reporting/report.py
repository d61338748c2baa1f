"""The agreement report: ``report.md``, a self-contained ``report.html`` and ``agreement.json``.

:func:`analyse` turns the runs into plain data (``agreement.json``): for each
scenario, each engine pair and each quantity (sway, heave, roll, M2…Mn) over
the span both engines computed: max |Δ|, max |Δ| / range, RMS Δ, pass/fail
against the pair's tier (:data:`validation.reporting.agreement.TOLERANCE`); every
engine's peaks with their times; a verdict per scenario (PASS, STOPPED alike in
every engine, FAIL, ERROR, INTERRUPTED, ONE ENGINE) and one for the report;
provenance (command, date, versions, cores, input files with SHA-256).
:func:`blocks` describes the report once (headings, paragraphs, tables,
figures); :func:`to_markdown` and :func:`to_html` render that description, so
the two files carry the same content. How to read it: docs/report.md.
"""
from __future__ import annotations

import base64
import io
import itertools
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from validation.reporting.agreement import TOLERANCE, compare_frames, quantities, tier, tolerances
from validation.output.files import write_atomic, write_text_atomic

UNITS = {"sway": "m", "heave": "m", "roll": "deg"}


@dataclass
class ScenarioRuns:
    """The tables of one scenario.

    ``frames[engine]`` holds the result table (columns t, sway, heave, roll,
    M2…Mn, q2…qn, wind_speed; a stopped run keeps the rows computed before the
    stop); ``status[engine]`` is
    ``"ok"``, ``"stopped"``, ``"interrupted"`` or ``"error"``; ``stops[engine]``
    says where a stopped run stopped (``{"t": s, "quantity": str, "message": str}``)
    and ``errors[engine]`` why a run failed (one line).
    """

    name: str
    duration: float                       # spreading duration T (s), 0 when nothing moves
    frames: dict = field(default_factory=dict)
    status: dict = field(default_factory=dict)
    stops: dict = field(default_factory=dict)
    errors: dict = field(default_factory=dict)
    spreading: tuple[float, float] | None = None   # (t_start, t_end) of the joint motion (s)
    source: str | None = None             # scenario file path
    #: with drake-native (the integration reference): the RK4 truncation error of a fixed-step
    #: engine at dt and dt/2, ``{"engine", "dt", "quantities": {q: {"err", "err_half",
    #: "ratio"}}}`` (fractions of the reference's range; validation.integration)
    truncation: dict | None = None


@dataclass
class ReportContext:
    """What the report says about the run as a whole (provenance, suite, notes)."""

    argv: list[str]                        # the command line as given (sys.argv)
    model_path: str | None = None          # model file
    engines: list[str] = field(default_factory=list)   # engines asked for, in order
    suite: str | None = None               # "paper" or None
    reproduction: list[dict] | None = None  # rows of validation.paper.reproduction.reproduction (suite mode)
    notes: list[str] = field(default_factory=list)     # extra lines (e.g. the compile note)
    interrupted: bool = False              # Ctrl-C / SIGTERM: the report covers what finished
    reproduction_engine: str | None = None  # the engine whose tables the reproduction used
    reproduction_bem: str | None = None     # the model of the "ours with BEM" column (--bem)
    #: ``{item: [scenario names]}`` of the reproduction (validation.paper.reproduction.item_scenarios)
    reproduction_scenarios: dict | None = None
    #: the diagnosis's texts (validation.paper.diagnosis.notes): score, readings, band
    reproduction_notes: dict | None = None
    #: --quantities: the quantities compared and reported; None: every one of the tables
    quantities: list[str] | None = None
    #: --tolerance: the tiers overridden, ``{tier: fraction of range}``
    tolerance: dict = field(default_factory=dict)


def spreading_interval(scenario) -> tuple[float, float] | None:
    """``(start, end)`` of a scenario's joint motion (s), or None when nothing moves (the
    stages that hold the joints at a start other than the stowed one end before t = 0)."""
    sch = scenario.schedule
    st = list(getattr(sch, "stages", None) or [])[getattr(sch, "n_held", 0):]
    if not st:
        return None
    return (float(min(s.start for s in st)), float(max(s.end for s in st)))


def peak_table(frame, only=None) -> dict:
    """Per quantity (every one, or those of ``only``): max and min with their times (s)."""
    out = {}
    t = frame["t"].to_numpy()
    for q in quantities(frame, only):
        v = frame[q].to_numpy()
        if not len(v):
            continue
        i, j = int(np.argmax(v)), int(np.argmin(v))
        out[q] = {"max": float(v[i]), "t_max": float(t[i]), "min": float(v[j]), "t_min": float(t[j])}
    return out


#: a stopped run's reason in words, by the quantity that stopped it (hmm_core.reference.integrate.check_state)
def stop_reason(quantity: str) -> str:
    from hmm_core.reference.integrate import RUNAWAY

    if quantity == "roll":
        return f"roll beyond ±{math.degrees(RUNAWAY['roll']):g}°"
    if quantity in ("heave", "sway"):
        return f"{quantity} beyond ±{RUNAWAY[quantity]:g} m"
    return f"non-finite {quantity}" if quantity else "stopped"


def fmt_t(t) -> str:
    """A time in s for a sentence: ``3.45``, ``10``."""
    if t is None or not math.isfinite(t):
        return "?"
    return f"{t:.3f}".rstrip("0").rstrip(".")


STATUSES = ("ok", "stopped", "interrupted", "error", "n/a")


def _normalise(r: ScenarioRuns):
    """``(status, stops, errors)`` with every status one of :data:`STATUSES`.

    A legacy status string ``"STOPPED: <message>"`` counts as ``"stopped"``;
    any other unknown string as ``"error"`` with that string as its message.
    """
    status, stops, errors = {}, {}, {}
    for e in list(dict.fromkeys(list(r.frames) + list(r.status))):
        st = r.status.get(e, "ok")
        if st not in STATUSES:
            if str(st).upper().startswith("STOPPED"):
                stops[e] = {"message": str(st).split(":", 1)[-1].strip()}
                st = "stopped"
            else:
                errors[e] = str(st)
                st = "error"
        status[e] = st
    for e, v in r.stops.items():
        stops[e] = {**stops.get(e, {}), **v}
    for e, v in r.errors.items():
        errors[e] = v
    return status, stops, errors


def _split_na(status, errors):
    """``(errors, na)``: the messages of runs that failed, and of engines that refused an
    option they cannot carry exactly (status ``n/a``: marked, never a failure)."""
    na = {e: errors.get(e, "not applicable") for e, st in status.items() if st == "n/a"}
    return {e: m for e, m in errors.items() if e not in na}, na


def output_step(frames) -> float | None:
    """The scenario's output step (s), from any table with two rows or more."""
    for f in frames.values():
        if len(f) >= 2:
            return float(np.median(np.diff(f["t"].to_numpy())))
    return None


def _stop_time(e, frames, stops, step):
    t = stops.get(e, {}).get("t")
    if t is not None:
        return float(t)
    f = frames.get(e)
    if f is None or not len(f):
        return 0.0
    return float(f["t"].iloc[-1]) + (step or 0.0)


def _names(es) -> str:
    es = list(es)
    return es[0] if len(es) == 1 else ", ".join(es[:-1]) + " and " + es[-1]


SEVERITY = ("FAIL", "ERROR", "INTERRUPTED", "STOPPED", "PASS", "ONE ENGINE")


def analyse_scenario(r: ScenarioRuns, tolerance: dict | None = None,
                     only: "list[str] | None" = None) -> dict:
    """One scenario's numbers and verdict (issue rules for stopped runs).

    Every engine with rows is compared with every other over the span they
    all computed, in the quantities of ``only`` (--quantities; None: every one) against
    the tiers of ``tolerance`` (:data:`TOLERANCE` with --tolerance's overrides; None: the
    defaults). Runs that all stop at the same time (within one output step)
    for the same reason and agree before it: ``STOPPED``; an engine that stops
    alone, or at another time or for another reason: ``FAIL``.

    Both arguments also serve :func:`validation.testing.assert_engines_agree` and
    ``Results.judge``.
    """
    tols = tolerances(tolerance)
    status, stops, errors = _normalise(r)
    errors, na = _split_na(status, errors)
    frames = {e: f for e, f in r.frames.items() if f is not None and len(f)}
    step = output_step(frames)
    stop_t = {e: _stop_time(e, r.frames, stops, step) for e, st in status.items() if st == "stopped"}
    for e in stop_t:
        stops[e] = {**stops.get(e, {}), "t": stop_t[e]}
        stops[e].setdefault("quantity", "")
        stops[e]["reason"] = stop_reason(stops[e]["quantity"])
    n_rows = min((len(f) for f in frames.values()), default=0)
    span = float(next(iter(frames.values()))["t"].iloc[n_rows - 1]) if n_rows else 0.0
    sc = {"name": r.name, "duration": r.duration,
          "spreading": list(r.spreading) if r.spreading else None, "source": r.source,
          "engines": list(status), "status": status, "stops": stops, "errors": errors,
          "na": na,
          "span": {"rows": n_rows, "t_end": span, "output_step": step},
          "peaks": {e: peak_table(f, only) for e, f in r.frames.items() if f is not None},
          "pairs": [], "truncation": _only_truncation(r.truncation, only)}
    worst = None
    n_cmp = n_fail = 0
    for a, b in itertools.combinations(list(frames), 2):
        tol = tols[tier(a, b)]
        metrics = compare_frames(frames[a], frames[b], only)
        for q, m in metrics.items():
            m["pass"] = bool(m["rel_range"] <= tol)
            n_cmp += 1
            n_fail += not m["pass"]
            ratio = m["rel_range"] / tol
            if worst is None or ratio > worst["ratio"]:
                worst = {"ratio": ratio, "pair": f"{a} vs {b}", "a": a, "b": b, "quantity": q,
                         "rel_range": m["rel_range"], "max_abs": m["max_abs"], "tolerance": tol}
        sc["pairs"].append({"a": a, "b": b, "tier": tier(a, b), "tolerance": tol,
                            "metrics": metrics, "pass": all(m["pass"] for m in metrics.values())})
    sc["comparisons"], sc["failed"], sc["worst"] = n_cmp, n_fail, worst
    reasons = []
    stop_problem = None
    ran = [e for e, st in status.items() if st in ("ok", "stopped")]
    stopped = [e for e in ran if status[e] == "stopped"]
    finished = [e for e in ran if status[e] == "ok"]
    alike = False
    if stopped and finished:
        stop_problem = ("; ".join(f"{e} stopped at t = {fmt_t(stop_t[e])} s ({stops[e]['reason']})"
                                 for e in stopped)
                       + f"; {_names(finished)} ran to the end"
                       + (f" (t = {fmt_t(max(float(r.frames[e]['t'].iloc[-1]) for e in finished))} s)"
                          if all(len(r.frames.get(e, ())) for e in finished) else ""))
        reasons.append(stop_problem)
    elif len(stopped) > 1:
        ts = [stop_t[e] for e in stopped]
        same_t = max(ts) - min(ts) <= (step or 0.0) * (1 + 1e-6) + 1e-12
        same_q = len({stops[e]["quantity"] for e in stopped}) == 1
        alike = same_t and same_q
        if not alike:
            stop_problem = ("engines stopped " + ("at different times" if not same_t else "")
                           + (" and " if not (same_t or same_q) else "")
                           + ("for different reasons" if not same_q else "") + ": "
                           + ", ".join(f"{e} at t = {fmt_t(stop_t[e])} s ({stops[e]['reason']})"
                                       for e in stopped))
            reasons.append(stop_problem)
    if n_fail:
        w = worst
        reasons.append(f"{n_fail} of {n_cmp} comparisons out of tolerance (worst {w['quantity']} "
                       f"{w['pair']}: {w['rel_range']:.1e} of range, tolerance {w['tolerance']:g})")
    for e, msg in errors.items():
        reasons.append(f"{e}: error: {msg}")
    for e, st in status.items():
        if st == "interrupted":
            reasons.append(f"{e}: interrupted before the end")
    if n_fail or stop_problem:
        verdict = "FAIL"
    elif errors:
        verdict = "ERROR"
    elif "interrupted" in status.values():
        verdict = "INTERRUPTED"
    elif len(frames) < 2:
        verdict = "ONE ENGINE"
    elif stopped:
        verdict = "STOPPED"
    else:
        verdict = "PASS"
    if verdict == "STOPPED":
        e0 = min(stopped, key=lambda e: stop_t[e])
        summary = (f"STOPPED at t = {fmt_t(stop_t[e0])} s ({stops[e0]['reason']}) in every engine; "
                   "agreement PASS")
    elif verdict == "PASS":
        summary = (f"PASS: {n_cmp} comparisons within tolerance (worst {worst['quantity']} "
                   f"{worst['pair']}: {worst['rel_range']:.1e} of range, tolerance "
                   f"{worst['tolerance']:g})")
    elif verdict == "ONE ENGINE":
        only = ran[0] if ran else next(iter(status), "")
        summary = f"ONE ENGINE: {only} only, nothing to compare"
        if only in stopped:
            summary += (f"; stopped at t = {fmt_t(stop_t[only])} s ({stops[only]['reason']})")
    else:
        summary = f"{verdict}: " + "; ".join(reasons)
    if na:
        summary += f"; n/a: {_names(na)} (refused an option it cannot carry exactly)"
    sc["verdict"], sc["summary"], sc["reasons"] = verdict, summary, reasons
    sc["stop_problem"] = stop_problem
    return sc


def _only_truncation(tr, only):
    if not tr or only is None:
        return tr
    return {**tr, "quantities": {q: v for q, v in tr["quantities"].items() if q in only}}


def analyse(runs: list[ScenarioRuns], context: "ReportContext | None" = None,
            tolerance: dict | None = None, only: "list[str] | None" = None) -> dict:
    """Everything the report shows, as plain data (this is ``agreement.json``).

    ``context.quantities`` and ``context.tolerance`` (--quantities, --tolerance), or the
    arguments ``only`` and ``tolerance`` (as in :func:`analyse_scenario`, for
    ``Results.judge``), choose what is compared and against what; ``quantities``,
    ``tolerance`` (the tiers used), ``tolerance_default`` and ``tolerance_overridden``
    record it."""
    if only is None and context is not None:
        only = context.quantities
    if tolerance is None and context is not None and context.tolerance:
        tolerance = context.tolerance
    overridden = dict(tolerance or {})
    tols = tolerances(overridden)
    S = [analyse_scenario(r, overridden, only) for r in runs]
    seen = [q for s in S for pk in s["peaks"].values() for q in pk]
    compared = list(only) if only is not None else list(dict.fromkeys(seen))
    out = {"tolerance": tols, "tolerance_default": dict(TOLERANCE),
           "tolerance_overridden": overridden, "quantities": compared,
           "quantities_chosen": only is not None, "scenarios": S}
    n_cmp = sum(s["comparisons"] for s in S)
    n_fail = sum(s["failed"] for s in S)
    worsts = [s["worst"] for s in S if s["worst"]]
    worst = max(worsts, key=lambda w: w["ratio"], default=None)
    if worst:
        worst = {**worst, "scenario": next(s["name"] for s in S if s["worst"] is not None
                                           and s["worst"]["ratio"] == worst["ratio"])}
    by = {k: [s for s in S if s["verdict"] == k] for k in SEVERITY}

    def worst_text(w):
        return (f"worst {w['quantity']} {w['pair']} in {w['scenario']}: "
                f"{w['rel_range']:.1e} of range, tolerance {w['tolerance']:g}")

    if by["FAIL"]:
        parts = []
        if n_fail:
            parts.append(f"{n_fail} of {n_cmp} comparisons out of tolerance")
        for s in by["FAIL"]:
            if s["stop_problem"]:
                parts.append(f"in {s['name']}: {s['stop_problem']}")
        verdict, kind = "FAIL: " + "; ".join(parts), "fail"
        if worst and n_fail:
            verdict += f" ({worst_text(worst)})"
        errs = [f"{s['name']}/{e}" for s in S for e in s["errors"]]
        if errs:
            verdict += f"; {len(errs)} run(s) could not run ({', '.join(errs)})"
    elif by["ERROR"]:
        msgs = [f"{s['name']}/{e}: {m}" for s in by["ERROR"] for e, m in s["errors"].items()]
        verdict, kind = f"ERROR: {len(msgs)} run(s) failed ({'; '.join(msgs)})", "fail"
        if n_cmp:
            verdict += f"; the rest agree: {n_cmp} comparisons within tolerance"
    elif not S:
        verdict, kind = "NO RUNS: no scenario finished", "neutral"
    elif not n_cmp:
        engines = sorted({e for s in S for e in s["status"]})
        verdict = (f"ONE ENGINE ({', '.join(engines) or 'none'}): {len(S)} scenario(s) ran; "
                   "no second engine to compare with")
        kind = "neutral"
        st = [s for s in S if s["stops"]]
        if st:
            verdict += "; stopped: " + ", ".join(
                f"{s['name']} at t = {fmt_t(v['t'])} s ({v['reason']})"
                for s in st for v in s["stops"].values())
    elif by["STOPPED"]:
        if len(S) == 1:
            verdict = S[0]["summary"] + f" ({n_cmp} comparisons within tolerance before the stop, " \
                                        f"{worst_text(worst)})"
        else:
            verdict = (f"STOPPED in every engine alike in {len(by['STOPPED'])} of {len(S)} "
                       "scenarios (" + ", ".join(
                           f"{s['name']} at t = {fmt_t(min(v['t'] for v in s['stops'].values()))} s"
                           for s in by["STOPPED"])
                       + f"); agreement PASS: all {n_cmp} comparisons within tolerance "
                       f"({worst_text(worst)})")
        kind = "stopped"
    else:
        verdict = (f"PASS: all {n_cmp} comparisons within tolerance ({worst_text(worst)})")
        kind = "pass"
    if by["ONE ENGINE"] and n_cmp:
        verdict += f"; {len(by['ONE ENGINE'])} scenario(s) ran on one engine only"
    na = sorted({e for s in S for e in s.get("na", {})})
    if na:
        verdict += (f"; n/a: {_names(na)} (cannot carry an option of the model or scenario "
                    "exactly, so not run)")
    interrupted = bool(context is not None and context.interrupted) or bool(by["INTERRUPTED"])
    if interrupted:
        verdict = "INTERRUPTED: this report covers the runs that finished; " + verdict
        if kind != "fail":
            kind = "interrupted"
    out["verdict"] = verdict
    out["kind"] = kind
    out["comparisons"] = n_cmp
    out["failed"] = n_fail
    out["worst"] = worst
    out["counts"] = {k: len(v) for k, v in by.items() if v}
    return out


def _json_safe(x):
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, (np.floating, np.integer)):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None if math.isnan(x) else ("inf" if x > 0 else "-inf")
    return x


# ---------------------------------------------------------------- provenance

#: distributions whose versions the report gives (drake only when installed)
PACKAGES = ("floating-multibody", "numpy", "scipy", "pandas", "matplotlib", "numba", "mujoco",
            "pin", "drake")


def sha256(path) -> str | None:
    """Hex SHA-256 of a file's bytes, or None when it cannot be read."""
    import hashlib

    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def provenance(context: ReportContext | None, runs: list[ScenarioRuns]) -> dict:
    """Command line, date, machine, package versions and input files with their SHA-256."""
    import datetime
    import importlib.metadata as md
    import os
    import platform
    import shlex

    ctx = context or ReportContext(argv=[])
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = md.version(name)
        except md.PackageNotFoundError:
            if name != "drake":
                versions[name] = "not installed"
    try:
        usable = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        usable = os.cpu_count()
    files = []
    if ctx.model_path:
        files.append({"role": "model", "path": str(ctx.model_path), "sha256": sha256(ctx.model_path)})
    for r in runs:
        if r.source:
            files.append({"role": f"scenario {r.name}", "path": str(r.source),
                          "sha256": sha256(r.source)})
    return {"command": shlex.join(str(a) for a in ctx.argv) if ctx.argv else None,
            "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
            "machine": {"cores": os.cpu_count(), "usable_cores": usable,
                        "platform": platform.platform(), "python": platform.python_version()},
            "packages": versions, "files": files, "engines": list(ctx.engines),
            "suite": ctx.suite}


# ------------------------------------------------------------------- figures

#: how engines are told apart when their curves lie on top of each other: a colour and a dash
#: pattern each (seven distinct pairs), the first engine drawn wider underneath the others; no
#: markers (on a fast signal, markers of several engines turn into a hatched band)
_COLORS = ("#1f4e99", "#d1495b", "#2a9d55", "#e08a00", "#7b4fb3", "#7a5230", "#00a0b0", "#555555")
_STYLES = ("-", (0, (6, 2)), (0, (7, 2, 1.5, 2)), (0, (1.5, 1.5)), (0, (4, 1.5, 1, 1.5, 1, 1.5)),
           (0, (10, 3)), (0, (2.5, 2.5)), (0, (8, 2, 2, 2)))
_WIDTHS = (3.0, 1.6, 1.6, 1.8, 1.5, 1.5, 1.6, 1.4)
#: the tolerance lines of the difference figure: greys, so that no engine's colour is taken
_TOL_STYLE = {"exact": dict(color="#222222", ls=(0, (5, 2.5))),
              "native": dict(color="#777777", ls=(0, (6, 1.5, 1.2, 1.5))),
              "integration": dict(color="#9a9a9a", ls=(0, (1.2, 1.8)))}

#: figure width (in): displayed at DISPLAY_WIDTH CSS px in report.html, so 1 pt of the
#: figure is DISPLAY_WIDTH / FIG_WIDTH / 72 px on the page (1.67 px: 8.5 pt tick labels 14 px)
FIG_WIDTH = 9.5
#: the width (CSS px) report.html displays a figure at: the page's text column
DISPLAY_WIDTH = 1140
#: PNG resolution: 9.5 in × 150 dpi = 1425 px, 1.25 pixels per CSS px of DISPLAY_WIDTH
DPI = 150
PALETTE = 64          # colours of the quantised PNGs
#: the figure formats of ``--figure-format``: what report.html embeds and what figures/ holds
FIGURE_FORMATS = {"png": ("png",), "png2x": ("png2x",), "svg": ("svg",), "pdf": ("png", "pdf")}
#: a format's file extension (``png2x``: a PNG at twice the resolution, for high-density
#: screens: 2850 px shown at 1140 CSS px)
FIGURE_EXTENSION = {"png2x": "png"}
_FONT = {"font.size": 9, "axes.titlesize": 10, "axes.labelsize": 9, "xtick.labelsize": 8.5,
         "ytick.labelsize": 8.5, "legend.fontsize": 9, "svg.hashsalt": "fmb-report",
         "svg.fonttype": "path", "pdf.fonttype": 42}


def unit(q: str) -> str:
    if q in UNITS:
        return UNITS[q]
    if q == "wind_speed":
        return "m/s"
    if q.startswith("q"):
        return "deg"
    return "kN·m"


def _style(k: int) -> dict:
    """Line style of the k-th engine (the first drawn widest and lowest)."""
    return dict(color=_COLORS[k % len(_COLORS)], ls=_STYLES[k % len(_STYLES)],
                lw=_WIDTHS[k % len(_WIDTHS)], zorder=2 + k, solid_capstyle="butt",
                dash_capstyle="butt")


def _shade(ax, spreading, stop):
    if spreading:
        ax.axvspan(spreading[0], spreading[1], color="#8c8c8c", alpha=0.14, lw=0, zorder=0)
    if stop is not None:
        ax.axvline(stop, color="#b00020", ls=":", lw=1.2, zorder=1)


def figures(r: ScenarioRuns, sc: dict | None = None, formats=("png",)) -> dict[str, dict]:
    """The scenario's figures, ``{kind: {format: bytes}}`` for each of ``formats`` ("png",
    "svg", "pdf"): ``series`` (every engine's signals on one time axis, the joint angles and
    the wind speed) and ``diff`` (|Δ| / range against the first engine, log scale, with the
    tolerance of each pair's tier)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with plt.rc_context(_FONT):
        return _figures(r, sc, formats, plt)


def _figures(r, sc, formats, plt) -> dict:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    from matplotlib.ticker import NullLocator

    sc = sc or analyse_scenario(r)
    frames = {e: f for e, f in r.frames.items() if f is not None and len(f)}
    if not frames:
        return {}
    engines = list(frames)
    ref = frames[engines[0]]
    qs = quantities(ref)
    angles = [c for c in ref.columns if c.startswith("q") and c[1:].isdigit()]
    stop = min((v["t"] for v in sc["stops"].values()), default=None)
    spreading = sc["spreading"]
    t_end = max([float(f["t"].iloc[-1]) for f in frames.values()] + ([stop] if stop else []))
    panels = qs + (["angles"] if angles else []) + ["wind_speed"]
    ncol = 3
    nrow = math.ceil(len(panels) / ncol)
    out = {}
    handles = [Line2D([], [], **_style(k), label=e) for k, e in enumerate(engines)]
    if spreading:
        handles.append(Patch(color="#8c8c8c", alpha=0.3, label="spreading"))
    if stop is not None:
        handles.append(Line2D([], [], color="#b00020", ls=":", label=f"stopped (t = {fmt_t(stop)} s)"))
    fig, axes = _canvas("series", nrow, ncol, 2.1, handles)
    for ax, q in zip(axes.flat, panels):
        _shade(ax, spreading, stop)
        if q == "angles":
            for k, c in enumerate(angles):
                ax.plot(ref["t"], ref[c], color=_COLORS[k % len(_COLORS)], lw=1.4, label=c)
            if all(np.ptp(ref[c].to_numpy()) == 0 for c in angles):
                v = float(ref[angles[0]].iloc[0])
                ax.set_ylim(v - 1, v + 1)
            ax.set_title("joint angles (prescribed)")
            ax.set_ylabel("deg")
            ax.legend(fontsize=8, ncol=min(4, len(angles)), loc="best", frameon=False,
                      handlelength=1.5, columnspacing=1.0)
        elif q == "wind_speed":
            v = ref["wind_speed"].to_numpy()
            ax.plot(ref["t"], v, color="#444444", lw=1.0)
            if np.ptp(v) == 0:
                ax.set_ylim(v[0] - 1, v[0] + 1)
            ax.set_title("wind speed (input)")
            ax.set_ylabel("m/s")
        else:
            for k, e in enumerate(engines):
                f = frames[e]
                ax.plot(f["t"], f[q], **_style(k))
            ax.set_title(q)
            ax.set_ylabel(unit(q))
        ax.grid(alpha=0.3)
        ax.set_xlim(0, t_end)
    _bottom_labels(axes, len(panels))
    _layout(fig, axes, len(panels))
    out["series"] = _render(fig, formats)
    if len(engines) > 1:
        qn = len(qs)
        nrow = math.ceil(qn / ncol)
        n = sc["span"]["rows"]
        tiers = {}
        for e in engines[1:]:
            tiers[tier(engines[0], e)] = TOLERANCE[tier(engines[0], e)]
        handles = [Line2D([], [], **{**_style(k), "ls": "-", "lw": 1.4},
                          label=f"{e} − {engines[0]}") for k, e in enumerate(engines) if k]
        handles += [Line2D([], [], lw=1.2, **_TOL_STYLE[name],
                           label=f"tolerance {name} {tol:g}") for name, tol in tiers.items()]
        fig, axes = _canvas("diff", nrow, ncol, 1.9, handles)
        top_of = {}
        for ax, q in zip(axes.flat, qs):
            _shade(ax, spreading, stop)
            a = ref[q].to_numpy()[:n]
            span = float(np.ptp(a)) if n else 0.0
            scale = span if span > 0 else 1.0
            for k, e in enumerate(engines[1:], 1):
                d = _envelope(np.abs(frames[e][q].to_numpy()[:n] - a) / scale, max(1, n // 100))
                if np.any(d > 0):
                    ax.plot(ref["t"].to_numpy()[:n], np.where(d > 0, d, np.nan),
                            **{**_style(k), "ls": "-", "lw": 1.4})
                top_of[q] = max(top_of.get(q, 0.0), float(np.max(d, initial=0.0)))
            for name, tol in tiers.items():
                ax.axhline(tol, lw=1.2, zorder=1, **_TOL_STYLE[name])
            ax.set_title(f"{q}" + ("" if span > 0 else " (range 0: absolute)"))
            ax.set_ylabel("|Δ| / range" if span > 0 else unit(q))
            if top_of.get(q, 0.0) == 0.0:
                ax.text(0.5, 0.5, "identical numbers", transform=ax.transAxes, ha="center",
                        va="center", fontsize=9, color="#555555")
            top = max(1.0, 10 * max(top_of.get(q, 0.0), 0.0))
            ax.set_yscale("log")
            ax.set_ylim(1e-17, top)
            ax.set_yticks([10.0 ** k for k in range(-16, int(math.log10(top)) + 1, 4)])
            ax.yaxis.set_minor_locator(NullLocator())
            ax.grid(alpha=0.3, which="major")
            ax.set_xlim(0, t_end)
        _bottom_labels(axes, qn)
        _layout(fig, axes, qn)
        out["diff"] = _render(fig, formats)
    return out


def _bottom_labels(axes, used: int):
    """Blank the unused panels; the lowest used panel of each column carries the t axis."""
    flat = list(axes.flat)
    for ax in flat[used:]:
        ax.axis("off")
    ncol = axes.shape[1]
    for c in range(ncol):
        col = [flat[k] for k in range(c, used, ncol)]
        if col:
            col[-1].xaxis.set_tick_params(labelbottom=True)
            col[-1].set_xlabel("t (s)")


def _envelope(d, n: int):
    """Running maximum of ``d`` over windows of ``n`` rows (centred): spikes to the floor
    (exact zeros) do not hide the level of a difference."""
    if n <= 1 or len(d) <= n:
        return d
    from numpy.lib.stride_tricks import sliding_window_view

    pad = np.pad(d, (n // 2, n - 1 - n // 2), mode="edge")
    return sliding_window_view(pad, n).max(axis=1)


#: figures kept for reuse, by layout: building a figure's axes and ticks costs about as much
#: as drawing it, and a report draws many figures of the same layout
_CANVASES: dict = {}


def _legend(fig, handles):
    """The shared legend row(s) above the panels: as many columns as fit the figure's width
    (measured with the renderer), the entries wrapping onto further rows beyond that."""
    renderer = fig.canvas.get_renderer()
    room = fig.bbox.width - 2 * 0.08 * fig.dpi
    n = len(handles)
    ncol = n
    while True:
        rows = math.ceil(n / ncol)
        ncol = math.ceil(n / rows)                 # rows as even as they can be
        # matplotlib fills the columns first: the order that reads row by row
        order = [r * ncol + c for c in range(ncol) for r in range(rows) if r * ncol + c < n]
        lg = fig.legend(handles=[handles[i] for i in order], loc="upper center",
                        bbox_to_anchor=(0.5, 1.0), ncol=ncol, frameon=False, handlelength=3.0,
                        columnspacing=1.4, borderaxespad=0.3)
        if ncol == 1 or lg.get_window_extent(renderer).width <= room:
            return lg
        lg.remove()
        ncol -= 1


def _canvas(kind: str, nrow: int, ncol: int, row_in: float, handles):
    """A figure of ``nrow × ncol`` panels (``row_in`` inches each row) sharing the time axis,
    with its legend of ``handles`` above them: made once per layout and process, then cleared
    of everything :func:`figures` puts on it (lines, shading, texts, legends, scales, limits,
    ticks, labels), so that a reused figure draws what a fresh one would (tests/test_report.py
    compares the pixels). The legend's rows are added to the figure's height (the panels keep
    their size); :func:`_layout` sets the margins once the panels are drawn on."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import AutoLocator, NullLocator

    key = (kind, nrow, ncol)
    got = _CANVASES.get(key)
    if got is None:
        fig, axes = plt.subplots(nrow, ncol, figsize=(FIG_WIDTH, row_in * nrow), squeeze=False,
                                 sharex=True)
        _CANVASES[key] = (fig, axes)
    else:
        fig, axes = got
        for lg in list(fig.legends):
            lg.remove()
        for ax in axes.flat:
            for art in (list(ax.lines) + list(ax.collections) + list(ax.patches)
                        + list(ax.texts)):
                art.remove()
            if ax.get_legend() is not None:
                ax.get_legend().remove()
            ax.set_axis_on()
            ax.set_yscale("linear")
            ax.yaxis.set_major_locator(AutoLocator())
            ax.yaxis.set_minor_locator(NullLocator())
            ax.set_title("")
            ax.set_xlabel("")
            ax.set_ylabel("")
            ax.grid(False)
            ax.xaxis.set_tick_params(labelbottom=False)
            ax.relim()
            ax.set_autoscale_on(True)
            ax.autoscale_view()
    fig.set_dpi(DPI)
    fig.set_size_inches(FIG_WIDTH, row_in * nrow)
    lg = _legend(fig, handles)
    legend_in = lg.get_window_extent(fig.canvas.get_renderer()).height / DPI
    fig.set_size_inches(FIG_WIDTH, row_in * nrow + legend_in + 0.1)
    fig._fmb_top_in = legend_in + 0.1
    return fig, axes


def _ylabel_room(ax, renderer) -> float:
    """Inches the y axis needs left of its panel: the widest tick label as it will be
    formatted (its locator and formatter asked directly, far cheaper than a layout pass),
    the tick, the pads and the unit label."""
    from matplotlib import cbook, rcParams
    from matplotlib.font_manager import FontProperties

    axis = ax.yaxis
    lo, hi = sorted(ax.get_ylim())
    eps = 1e-9 * (hi - lo)
    locs = [v for v in axis.get_major_locator()() if lo - eps <= v <= hi + eps]
    fmt = axis.get_major_formatter()
    labels = fmt.format_ticks(locs) if locs else [""]
    prop = FontProperties(size=rcParams["ytick.labelsize"])
    w = max((renderer.get_text_width_height_descent(s, prop, ismath=cbook.is_math_text(s))[0]
             for s in labels if s), default=0.0) / renderer.dpi
    label_pt = rcParams["axes.labelsize"] * 1.25 if ax.get_ylabel() else 0.0
    pads_pt = rcParams["ytick.major.size"] + rcParams["ytick.major.pad"] + rcParams["axes.labelpad"]
    return w + (label_pt + pads_pt) / 72


def _layout(fig, axes, used: int):
    """Margins and gaps in inches from what the panels carry: the legend above, each panel's
    title, the y tick labels as formatted and the unit label beside them, the t axis below;
    so that no label reaches into the next panel whatever the numbers (matplotlib's
    constrained layout measures the same at about the cost of drawing the figure again)."""
    from matplotlib import rcParams

    renderer = fig.canvas.get_renderer()
    W, H = fig.get_size_inches()
    nrow, ncol = axes.shape
    flat = list(axes.flat)
    room = [0.0] * ncol
    for k, ax in enumerate(flat[:used]):
        room[k % ncol] = max(room[k % ncol], _ylabel_room(ax, renderer))
    title_in = rcParams["axes.titlesize"] * 1.3 / 72 + rcParams["axes.titlepad"] / 72
    xlab_in = (rcParams["xtick.labelsize"] * 1.25 + rcParams["axes.labelsize"] * 1.25
               + rcParams["xtick.major.size"] + rcParams["xtick.major.pad"]
               + rcParams["axes.labelpad"]) / 72
    left = room[0] + 0.06
    right = 0.16                                   # half the last x tick label
    gap = max(room[1:], default=0.0) + 0.2
    panel_w = (W - left - right - gap * (ncol - 1)) / ncol
    top = fig._fmb_top_in + title_in
    bottom = xlab_in + 0.06
    # the gap under a row: the next row's titles, and the t axis of a column whose lowest
    # panel is in this row (the panel under it is blank)
    last_row = [max(r for r in range(nrow) if r * ncol + c < used) for c in range(ncol)
                if c < used]
    gaps = [title_in + 0.08 + (xlab_in if r in last_row else 0.0) for r in range(nrow - 1)]
    panel_h = (H - top - bottom - sum(gaps)) / nrow
    y = H - top
    for r in range(nrow):
        for c in range(ncol):
            x = left + c * (panel_w + gap)
            axes[r, c].set_position([x / W, (y - panel_h) / H, panel_w / W, panel_h / H])
        y -= panel_h + (gaps[r] if r < nrow - 1 else 0.0)


def _render(fig, formats) -> dict:
    """The figure in each of ``formats``: a palette PNG (a few colours suffice for line plots:
    3–4× smaller), SVG, PDF (without a creation date: the same figure gives the same bytes)."""
    out = {}
    for fmt in formats:
        if fmt in ("png", "png2x"):
            out[fmt] = _png(fig, 2.0 if fmt == "png2x" else 1.0)
        else:
            buf = io.BytesIO()
            meta = {"Date": None} if fmt == "svg" else {"CreationDate": None}
            fig.savefig(buf, format=fmt, metadata=meta)
            out[fmt] = buf.getvalue()
    return out


def _png(fig, scale: float = 1.0) -> bytes:
    """The figure as a palette PNG at ``scale`` × :data:`DPI` (the layout, made at DPI, is
    in figure fractions: a larger scale draws the same figure with more pixels)."""
    from PIL import Image

    fig.set_dpi(DPI * scale)
    fig.canvas.draw()                          # straight to pixels: no PNG encoded and decoded
    im = Image.fromarray(np.asarray(fig.canvas.buffer_rgba())).convert("RGB")
    fig.set_dpi(DPI)
    im = im.quantize(colors=PALETTE, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
    out = io.BytesIO()
    im.save(out, format="PNG", compress_level=6)
    return out.getvalue()


def figure_name(name: str, kind: str, fmt: str = "png") -> str:
    """File name of a scenario's figure in ``figures/`` (a safe slug of the name)."""
    return f"{slug(name)}-{kind}.{fmt}"


def slug(name: str) -> str:
    s = re.sub(r"[^A-Za-z0-9._-]+", "-", str(name)).strip("-.") or "scenario"
    return s[:80]


def unique_slugs(names) -> dict:
    """``name -> slug``, unique (a numeric suffix where two names give the same slug)."""
    out, seen = {}, set()
    for n in names:
        s = base = slug(n)
        k = 2
        while s.lower() in seen:
            s = f"{base}-{k}"
            k += 1
        seen.add(s.lower())
        out[n] = s
    return out


# ------------------------------------------- one description, two renderers
#
# The report is a list of blocks (headings, paragraphs, tables, figures) built
# once by :func:`blocks`; :func:`to_markdown` and :func:`to_html` only render
# them, so the two files carry the same words and numbers.

@dataclass(frozen=True)
class Link:
    text: str
    anchor: str


@dataclass(frozen=True)
class Strong:
    text: str


@dataclass(frozen=True)
class Code:
    text: str


@dataclass(frozen=True)
class Mark:
    """A verdict word: coloured in HTML, bold in Markdown."""

    kind: str
    text: str


@dataclass
class Heading:
    level: int
    text: str
    anchor: str | None = None


@dataclass
class Banner:
    kind: str
    text: str


@dataclass
class Para:
    text: object
    cls: str | None = None


@dataclass
class Bullets:
    items: list


@dataclass
class Table:
    header: list
    rows: list
    caption: object = None
    cls: str | None = None


@dataclass
class Figure:
    key: tuple
    file: str
    alt: str
    caption: object = None


#: the colour class of a verdict word
VERDICT_KIND = {"PASS": "pass", "FAIL": "fail", "ERROR": "fail", "STOPPED": "stopped",
                "INTERRUPTED": "interrupted", "ONE ENGINE": "neutral", "held": "pass",
                "not held": "miss", "not run (interrupted)": "interrupted",
                "held in band": "stopped", "explained": "neutral", "unexplained": "fail"}


def _num(x, fmt=".3e") -> str:
    if x is None:
        return "—"
    if isinstance(x, str):
        return x
    if not math.isfinite(x):
        return "inf" if x > 0 else ("−inf" if x < 0 else "—")
    return format(x, fmt)


def _qlabel(q: str) -> str:
    return f"{q} ({unit(q)})"


def _rest(summary: str, verdict: str) -> str:
    return summary[len(verdict):].lstrip(":").strip() if summary.startswith(verdict) else summary


def _quantities_text(data) -> str:
    qs = ", ".join(data.get("quantities") or []) or "none"
    return f"{qs} (chosen with --quantities)" if data.get("quantities_chosen") else f"all: {qs}"


def _tolerance_text(data) -> str:
    over = data.get("tolerance_overridden") or {}
    default = data.get("tolerance_default") or TOLERANCE
    return ", ".join(f"{k} {v:g}" + (f" (--tolerance; default {default[k]:g})" if k in over
                                      else "")
                     for k, v in data["tolerance"].items())


def _settings_caption(data) -> str:
    return (f" Compared: {_quantities_text(data)}. Tolerances (fraction of range): "
            f"{_tolerance_text(data)}.")


def _signed_peak(pk: dict):
    """The value of largest magnitude (signed) of a peak_table entry, and its time."""
    if abs(pk["max"]) >= abs(pk["min"]):
        return pk["max"], pk["t_max"]
    return pk["min"], pk["t_min"]


def _notes_of(s) -> list[str]:
    note = []
    for e, v in s["stops"].items():
        note.append(f"{e} stopped at t = {fmt_t(v['t'])} s ({v['reason']})")
    for e, m in s["errors"].items():
        note.append(f"{e}: error")
    for e in s.get("na", {}):
        note.append(f"{e}: n/a")
    for e, st in s["status"].items():
        if st == "interrupted":
            note.append(f"{e}: interrupted")
    return note


def _overview_one_engine(data, anchors, ctx) -> list:
    """The overview of a run in which nothing was compared (one engine): per scenario the
    signed peak of every reported quantity from the engine that ran and, in the paper suite,
    how many of the reproduction items computed from that scenario held."""
    qs = list(data.get("quantities") or [])
    by_item = (ctx.reproduction_scenarios or {}) if ctx is not None else {}
    repro = ctx.reproduction if ctx is not None and ctx.reproduction is not None else None
    rows = []
    for s in data["scenarios"]:
        ran = [e for e, pk in s["peaks"].items() if pk]
        e = ran[0] if ran else None
        pk = s["peaks"][e] if e else {}
        row = [Link(s["name"], anchors[s["name"]]), Mark(VERDICT_KIND[s["verdict"]], s["verdict"]),
               e or "—"]
        for q in qs:
            if q in pk:
                v, t = _signed_peak(pk[q])
                row.append(f"{v:+.4g} at {fmt_t(t)} s")
            else:
                row.append("—")
        if repro is not None:
            items = [r for r in repro if s["name"] in by_item.get(r["item"], ())]
            held = sum(r["held"] == "held" for r in items)
            row.append(f"{held} of {len(items)} held" if items else "—")
        row.append("; ".join(_notes_of(s)))
        rows.append(row)
    head = ["scenario", "verdict", "engine"] + [_qlabel(q) for q in qs]
    cap = ("One row per scenario. Only one engine ran, so nothing was compared: each quantity "
           "column gives that engine's signed peak (the value of largest magnitude) and when it "
           "occurs (t in s); the scenario's section has the largest and smallest values.")
    if repro is not None:
        head.append("paper items")
        cap += (" paper items: the items of the paper-reproduction table computed from this "
                "scenario's table, and how many of them held (an item computed from several "
                "scenarios counts in each of them).")
    cap += f" Reported: {_quantities_text(data)}."
    return [Table(head + ["note"], rows, cap, "overview")]


def _overview(data, anchors, ctx=None) -> list:
    if data["scenarios"] and not any(s["pairs"] for s in data["scenarios"]):
        return _overview_one_engine(data, anchors, ctx)
    rows = []
    for s in data["scenarios"]:
        w = s["worst"]
        note = _notes_of(s)
        if s["verdict"] == "STOPPED":
            v0 = min(s["stops"].values(), key=lambda v: v["t"])
            note = [f"every engine stopped at t = {fmt_t(v0['t'])} s ({v0['reason']})"]
        rows.append([Link(s["name"], anchors[s["name"]]),
                     Mark(VERDICT_KIND[s["verdict"]], s["verdict"]),
                     w["pair"] if w else "—", _qlabel(w["quantity"]) if w else "—",
                     _num(w["rel_range"], ".1e") if w else "—",
                     format(w["tolerance"], "g") if w else "—",
                     "; ".join(note)])
    cap = ("One row per scenario. worst: the engine pair and quantity whose max |Δ| / range is "
           "closest to (or furthest beyond) the tolerance of the pair's tier. PASS: every pair "
           "within tolerance; STOPPED: every engine stopped at the same time (within one output "
           "step) for the same reason and agreed until then; FAIL: a pair out of tolerance, or "
           "engines that stopped alone, at other times or for other reasons; ERROR: a run could "
           "not be done; ONE ENGINE: nothing to compare." + _settings_caption(data))
    return [Table(["scenario", "verdict", "worst pair", "worst quantity", "max |Δ| / range",
                   "tolerance", "note"], rows, cap, "overview")]


def _reproduction(ctx) -> list:
    from validation.paper import reproduction as paper

    rows = ctx.reproduction or []
    engine = ctx.reproduction_engine or ("hmm" if "hmm" in ctx.engines or not ctx.engines
                                         else ctx.engines[0])
    notes = getattr(ctx, "reproduction_notes", None)
    diag = any("status" in r for r in rows)
    B = [Heading(2, "Paper reproduction", "reproduction")]
    if diag and notes:
        B.append(Para([Strong(notes["score"][0].upper() + notes["score"][1:] + "."),
                       " Held: by our point value; held in band: the paper's value lies inside "
                       "the reconstruction band; explained: an experiment the suite reruns "
                       "reproduces it or isolates the cause; unexplained: the diagnosis says "
                       "what was tried."]))
    B += [Para([Strong(paper.count_text(rows)),
                f" (our numbers from engine {engine} beside every number "
                "the paper gives, and each of its conclusions tested on our results)."]),
          Para(paper.RULE_TEXT),
          Para(paper.SIGN_TEXT)]
    bem = any("ours_bem" in r for r in rows)
    if bem:
        B.append(Para(paper.BEM_TEXT + (f" Model: {ctx.reproduction_bem}."
                                        if getattr(ctx, "reproduction_bem", None) else "")))
        B.append(Bullets([[t] for t in paper.bem_changes(rows)]))
    T = []
    for r in rows:
        ours = r["ours"]
        ours = f"{ours:.4g}" if isinstance(ours, float) else str(ours)
        paper_v = r["paper"]
        paper_v = f"{paper_v:g}" if isinstance(paper_v, float) else str(paper_v)
        row = [r["item"], paper_v, ours, r["unit"], r.get("compared", ""),
               Mark(VERDICT_KIND.get(r["held"], "neutral"), r["held"])]
        if bem:
            ob = r.get("ours_bem", "—")
            row += [f"{ob:.4g}" if isinstance(ob, float) else str(ob),
                    Mark(VERDICT_KIND.get(r.get("held_bem"), "neutral"), r.get("held_bem", "—"))]
        if diag:
            row += [r.get("band", ""), Mark(VERDICT_KIND.get(r.get("status"), "neutral"),
                                            r.get("status", ""))]
        row.append(r.get("sign", ""))
        T.append(row)
    head = ["item", "paper", "ours", "unit", "compared", "held"]
    if bem:
        head += ["ours with BEM", "held with BEM"]
    if diag:
        head += ["band", "status"]
    head.append("sign")
    B.append(Table(head, T,
                   "compared: signed = our value with its sign against the paper's; magnitude = "
                   "|ours| against |paper| (the paper gives no sign); test = a conclusion checked "
                   "on our results. band: min … max over the reconstruction band (a conclusion: "
                   "in how many variants it holds); status: see the score above; sign: the "
                   "convention the item is read in.",
                   "reproduction"))
    if diag:
        B += _diagnosis_blocks(rows, notes)
    return B


def _diagnosis_blocks(rows, notes) -> list:
    from validation.paper import reproduction as paper

    B = [Heading(3, "Why an item does not hold", "diagnosis"),
         Para("Every item that does not hold by our point value, with the cause the suite's "
              "own experiments find (validation/paper/diagnosis.py; the numbers are computed "
              "by this run).")]
    D = [[r["item"], Mark(VERDICT_KIND.get(r["status"], "neutral"), r["status"]),
          r["diagnosis"]] for r in rows if r.get("status") not in ("held", "", None)]
    B.append(Table(["item", "status", "diagnosis"], D, "Diagnoses, in the table's order.",
                   "diagnoses"))
    if notes:
        B += [Heading(3, "Readings of the paper", "readings"),
              Para("Each reading is a statement about the paper's equations, the same for every "
                   "case, expressed through model or scenario parameters; the whole suite runs "
                   "under each (engine hmm)."),
              Bullets([[t] for t in notes["readings"]])]
    names = paper._reading_names(rows)
    R = []
    for r in rows:
        if r.get("status") == "held" and all(r.get(f"held [{n}]") == "held" for n in names):
            continue
        cells = [r["item"], f"{r['paper']:g}" if isinstance(r["paper"], float) else
                 str(r["paper"]), f"{r['ours']:.4g}" if isinstance(r["ours"], float)
                 else str(r["ours"])]
        for n in names:
            v, h = r.get(f"ours [{n}]", "—"), r.get(f"held [{n}]", "—")
            cells.append(Mark(VERDICT_KIND.get(h, "neutral"),
                              f"{v:.4g}" if isinstance(v, float) else str(v)))
        R.append(cells)
    B.append(Table(["item", "paper", "ours"] + names, R,
                   "Items whose verdict is not 'held' under every reading; a cell is our value "
                   "under that reading, marked by its verdict.", "reading-table"))
    if notes:
        B += [Para("Readings not run as an option of their own, and where they are:"),
              Bullets([[t] for t in notes["not_implemented"]]),
              Heading(3, "The reconstruction band", "band"), Para(notes["band"])]
        if notes["band_ranges"]:
            B.append(Bullets([[t] for t in notes["band_ranges"]]))
    return B


def _figure_text(fmt: str) -> str:
    png = f"{DPI} dpi PNG, {PALETTE}-colour palette"
    return {"svg": "SVG", "pdf": f"{png}; PDF beside for print",
            "png2x": f"{2 * DPI} dpi PNG (2x, for high-density screens), {PALETTE}-colour "
                     "palette"}.get(fmt, png)


def _provenance(prov, fig_seconds, data=None, fig_format="png") -> list:
    rows = [["command line", Code(prov["command"] or "(not given)")],
            ["date", prov["date"]],
            ["engines", ", ".join(prov["engines"]) or "—"]]
    if data is not None:
        rows += [["quantities compared", _quantities_text(data)],
                 ["tolerances", _tolerance_text(data) + " (fraction of each signal's range)"]]
    rows += [
            ["machine", f"{prov['machine']['cores']} cores ({prov['machine']['usable_cores']} "
                        f"usable), {prov['machine']['platform']}, Python "
                        f"{prov['machine']['python']}"]]
    for k, v in prov["packages"].items():
        rows.append([f"package {k}", v])
    if fig_seconds is not None:
        rows.append(["figures", f"drawn in {fig_seconds:.1f} s ({_figure_text(fig_format)})"])
    files = [[f["role"], Code(f["path"]), Code(f["sha256"] or "(unreadable)")]
             for f in prov["files"]]
    B = [Heading(2, "Provenance", "provenance"),
         Table(["what", "value"], rows, None, "kv")]
    if files:
        B.append(Table(["file", "path", "SHA-256"], files,
                       "The input files as they were read (SHA-256 of their bytes).", "files"))
    return B


def _scenario(s, anchors, figs) -> list:
    name = s["name"]
    B = [Heading(3, name, anchors[name]),
         Para([Mark(VERDICT_KIND[s["verdict"]], s["verdict"]), " ",
               _rest(s["summary"], s["verdict"])])]
    facts = []
    if s["spreading"]:
        facts.append(f"spreading {fmt_t(s['spreading'][0])}–{fmt_t(s['spreading'][1])} s "
                     "(shaded in the figures)")
    else:
        facts.append("no joint motion")
    sp = s["span"]
    if sp["rows"]:
        facts.append(("compared over" if len(s["peaks"]) > 1 else "computed")
                     + f" t = 0–{fmt_t(sp['t_end'])} s ({sp['rows']} rows"
                     + (f", one every {fmt_t(sp['output_step'])} s" if sp["output_step"] else "")
                     + ")")
    if s["source"]:
        facts.append(f"scenario file {s['source']}")
    B.append(Para("; ".join(facts) + "."))
    notes = []
    for e, v in s["stops"].items():
        notes.append([Strong(e), f" stopped at t = {fmt_t(v['t'])} s ({v['reason']})"
                      + (f": {v['message']}" if v.get("message") else "")])
    for e, m in s["errors"].items():
        notes.append([Strong(e), f" error: {m}"])
    for e, m in s.get("na", {}).items():
        notes.append([Strong(e), f" n/a (not run; never compared): {m}"])
    for e, st in s["status"].items():
        if st == "interrupted":
            notes.append([Strong(e), " interrupted before the end (the rows it computed are "
                                     "compared)"])
    if notes:
        B.append(Bullets(notes))
    engines = [e for e, pk in s["peaks"].items() if pk]
    if engines:
        rows = []
        for q in s["peaks"][engines[0]]:
            for k in ("max", "min"):
                rows.append([_qlabel(q), k] + [
                    f"{s['peaks'][e][q][k]:+.6g} at {fmt_t(s['peaks'][e][q]['t_' + k])} s"
                    if q in s["peaks"][e] else "—" for e in engines])
        B.append(Table(["quantity (unit)", "peak"] + engines, rows,
                       "Peaks of every engine: the largest and smallest value and when it "
                       "occurs (t in s).", "peaks"))
    if s["pairs"]:
        rows = []
        for p in s["pairs"]:
            for q, m in p["metrics"].items():
                rows.append([f"{p['a']} vs {p['b']}", _qlabel(q), _num(m["max_abs"]),
                             _num(m["rel_range"]), _num(m["rms"]),
                             f"{p['tolerance']:g} ({p['tier']})",
                             Mark("pass" if m["pass"] else "fail",
                                  "pass" if m["pass"] else "FAIL")])
        B.append(Table(["pair", "quantity (unit)", "max |Δ|", "max |Δ| / range", "RMS Δ",
                        "tolerance", "result"], rows,
                       "max |Δ|: the largest absolute difference between the two engines' "
                       "signals over the compared span, in the quantity's unit; max |Δ| / range: "
                       "that difference divided by the range (max − min) of the first engine's "
                       "signal over the same span, the number the tolerance applies to; RMS Δ: "
                       "root mean square of the difference, in the quantity's unit.", "pairs"))
    tr = s.get("truncation")
    if tr:
        rows = [[_qlabel(q), _num(v["err"]), _num(v["err_half"]),
                 "∞" if not math.isfinite(v["ratio"]) else f"{v['ratio']:.1f}"]
                for q, v in tr["quantities"].items()]
        B.append(Table(["quantity (unit)", f"{tr['engine']} − drake-native, dt = "
                        f"{tr['dt']:g} s", f"at dt / 2 = {tr['dt'] / 2:g} s", "ratio"], rows,
                       "RK4 truncation error: drake-native integrates the same equations with an "
                       "error-controlled Runge–Kutta 5(4) at tight accuracy, so the difference of "
                       f"the fixed-step {tr['engine']} from it (max |Δ| / range) is the error of "
                       "the classic RK4 at the scenario's dt; halving dt shrinks a fourth-order "
                       "error about 16 times where the loads are smooth, less where a hull "
                       "vertex crosses the waterline (the buoyancy is then only continuous). "
                       "Errors of about 1e-8 of range and below are the reference's own accuracy "
                       "(drake-native's default target 1e-13 per step): there the ratio says "
                       "nothing.", "truncation"))
    if (name, "series") in figs:
        w = s["worst"]
        if w and s["verdict"] in ("PASS", "STOPPED"):
            cap = (f"All {len(engines)} engines coincide within tolerance (worst "
                   f"{w['quantity']} {w['pair']}: {w['rel_range']:.1e} of range): their curves "
                   "lie on top of each other, told apart by colour and line style (the first "
                   f"engine, {engines[0]}, widest, underneath); the "
                   "differences are in the next figure.")
        elif len(engines) > 1:
            cap = "Every engine's signals, told apart by colour and line style."
        else:
            cap = f"The signals of {engines[0] if engines else 'the engine'}."
        cap += (" Joint angles (prescribed) and wind speed are inputs, the same for every "
                "engine. Shaded: the spreading interval.")
        B.append(Figure((name, "series"), figs[(name, "series")], f"{name}: time series", cap))
    if (name, "diff") in figs:
        B.append(Figure((name, "diff"), figs[(name, "diff")], f"{name}: differences",
                        f"|Δ| / range of every engine against {engines[0]} on a log scale: the "
                        "largest value in each 1 % of the run (round-off is about 1e-16; where "
                        "two engines give identical numbers there is no line), with the "
                        "tolerance of each tier dashed."))
    return B


def _reading(data) -> list:
    tol = _tolerance_text(data)
    return [Heading(2, "How to read this report", "reading"),
            Bullets([
                f"Tolerances, as a fraction of each signal's range: {tol}. exact: both engines "
                "are integrated by the common RK4 at the same step, so they agree to round-off; "
                "native: an engine steps itself (MuJoCo's own RK4), which differs at the order "
                "of its step.",
                "Signs: sway positive towards +x (the direction a positive wind blows), heave "
                "positive up, roll counter-clockwise positive (z towards the viewer), joint "
                "torques Mi the torque the parent applies to the child at joint i, "
                "counter-clockwise positive, in kN·m; joint angles qi in deg.",
                "A run that stops (roll beyond ±90°, heave beyond ±100 m, sway beyond ±10 km, "
                "or a non-finite state) keeps the rows it computed; engines are compared over "
                "the span they all computed.",
                "agreement.json beside this report holds every number of it as data."])]


#: up to this many scenarios are listed one by one in the contents
TOC_SCENARIOS = 12


def blocks(data: dict, figs: dict, context: ReportContext | None = None) -> list:
    """The whole report as a list of blocks (rendered by :func:`to_markdown`, :func:`to_html`)."""
    ctx = context or ReportContext(argv=[])
    anchors = {n: "sc-" + s for n, s in unique_slugs([s["name"] for s in data["scenarios"]]).items()}
    S = data["scenarios"]
    engines = list(dict.fromkeys([*ctx.engines, *(e for s in S for e in s["status"])]))
    B = [Heading(1, "Agreement report"), Banner(data["kind"], data["verdict"])]
    rn = getattr(ctx, "reproduction_notes", None)
    if rn and rn.get("score"):
        # the paper suite's reproduction score, under the engines' verdict
        B.append(Banner("neutral", "Paper " + rn["score"] + " (section Paper reproduction)"))
    B.append(Para(f"{len(S)} scenario(s) × {len(engines)} engine(s) ({', '.join(engines)})"
                  + (f", model {ctx.model_path}" if ctx.model_path else "")
                  + (f", suite {ctx.suite}" if ctx.suite else "")
                  + f"; {data['provenance']['date']}."))
    if data["kind"] == "neutral":
        B.append(Para("Only one engine ran, so there is no agreement to check: the tables give "
                      "its peaks and the figures its signals. Add a second engine (for example "
                      "--engines hmm,pinocchio) for a verdict.", "note"))
    notes = list(ctx.notes)
    if ctx.interrupted:
        notes.append("The run was interrupted: scenarios and engines that had not finished are "
                     "missing or marked as interrupted.")
    if notes:
        B.append(Bullets(notes))
    toc = [[Link("Overview", "overview")]]
    if ctx.reproduction is not None:
        toc.append([Link("Paper reproduction", "reproduction")])
    scen = []
    if len(S) <= TOC_SCENARIOS:
        for k, s in enumerate(S):
            scen += ([", "] if k else []) + [Link(s["name"], anchors[s["name"]])]
        scen = [" ("] + scen + [")"] if scen else []
    else:
        scen = [f" ({len(S)} sections, each linked from the overview table)"]
    toc += [[Link("Scenarios", "scenarios")] + scen,
            [Link("How to read this report", "reading")], [Link("Provenance", "provenance")]]
    B += [Heading(2, "Contents", "contents"), Bullets(toc)]
    B += [Heading(2, "Overview", "overview")] + _overview(data, anchors, ctx)
    if ctx.reproduction is not None:
        B += _reproduction(ctx)
    B.append(Heading(2, "Scenarios", "scenarios"))
    for s in S:
        B += _scenario(s, anchors, figs)
    B += _reading(data)
    B += _provenance(data["provenance"], data.get("figure_seconds"), data,
                     data.get("figure_format", "png"))
    return B


def _md_inline(x, cell=False) -> str:
    if isinstance(x, list):
        return "".join(_md_inline(v, cell) for v in x)
    if isinstance(x, Link):
        return f"[{_md_text(x.text, cell)}](#{x.anchor})"
    if isinstance(x, Strong):
        return f"**{_md_text(x.text, cell)}**"
    if isinstance(x, Mark):
        return f"**{_md_text(x.text, cell)}**"
    if isinstance(x, Code):
        return f"`{x.text}`"
    return _md_text(str(x), cell)


def _md_text(s: str, cell: bool) -> str:
    # "_" stays: GitHub-flavoured Markdown never reads it as emphasis inside a word
    s = s.replace("\\", "\\\\").replace("*", "\\*").replace("~", "\\~")
    return s.replace("|", "\\|") if cell else s


def to_markdown(B: list) -> str:
    L = []
    for b in B:
        if isinstance(b, Heading):
            if b.anchor:
                L.append(f'<a id="{b.anchor}"></a>')
            L += ["#" * b.level + " " + _md_text(b.text, False), ""]
        elif isinstance(b, Banner):
            L += [f"> **{_md_text(b.text, False)}**", ""]
        elif isinstance(b, Para):
            L += [_md_inline(b.text), ""]
        elif isinstance(b, Bullets):
            L += ["- " + _md_inline(i) for i in b.items] + [""]
        elif isinstance(b, Table):
            if b.caption:
                L += ["*" + _md_inline(b.caption) + "*", ""]
            L.append("| " + " | ".join(_md_text(h, True) for h in b.header) + " |")
            L.append("|" + "|".join("---" for _ in b.header) + "|")
            for r in b.rows:
                L.append("| " + " | ".join(_md_inline(c, True) for c in r) + " |")
            L.append("")
        elif isinstance(b, Figure):
            L += [f"![{_md_text(b.alt, False)}](figures/{b.file})", ""]
            if b.caption:
                L += ["*" + _md_inline(b.caption) + "*", ""]
    return "\n".join(L).rstrip() + "\n"


_CSS = """
:root{--pass:#1b7a3a;--fail:#b00020;--stopped:#a35a00;--neutral:#33557a;--miss:#6b6b6b}
body{font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;max-width:1180px;
margin:0 auto;padding:0 1.2em 3em;color:#1d1d1d}
h1{font-size:1.5em;margin:.6em 0 .3em}h2{margin-top:1.6em;border-bottom:1px solid #ccc}
h3{margin-top:1.8em;padding-top:.3em;border-top:3px solid #e4e4e4}
.banner{padding:.7em 1em;border-radius:6px;font-weight:600;font-size:1.08em;color:#fff;
margin:.4em 0 .8em}
.banner.pass{background:var(--pass)}.banner.fail{background:var(--fail)}
.banner.stopped,.banner.interrupted{background:var(--stopped)}
.banner.neutral{background:var(--neutral)}
.mark{font-weight:700}.mark.pass{color:var(--pass)}.mark.fail{color:var(--fail)}
.mark.stopped,.mark.interrupted{color:var(--stopped)}.mark.neutral{color:var(--neutral)}
.mark.miss{color:var(--miss)}
p.note{background:#eef3f8;border-left:4px solid var(--neutral);padding:.4em .8em}
table{border-collapse:collapse;font-size:12.5px;margin:.4em 0 1em}
p.caption{color:#444;font-size:12px;margin:.8em 0 .3em;max-width:1100px}
li a{white-space:nowrap}
td,th{border:1px solid #c8c8c8;padding:2px 7px;text-align:left;vertical-align:top}
th{background:#eef0f2}td.n,th.n{text-align:right;font-variant-numeric:tabular-nums}
tr:nth-child(even) td{background:#fafafa}
code{font-size:12px;word-break:break-all}
figure{margin:.6em 0 1.2em}figure img{max-width:100%;height:auto;border:1px solid #e2e2e2}
figcaption{color:#444;font-size:12px;max-width:1100px}
a{color:#1f4e99}
"""


def _h_inline(x) -> str:
    import html

    if isinstance(x, list):
        return "".join(_h_inline(v) for v in x)
    if isinstance(x, Link):
        return f'<a href="#{html.escape(x.anchor)}">{html.escape(x.text)}</a>'
    if isinstance(x, Strong):
        return f"<strong>{html.escape(x.text)}</strong>"
    if isinstance(x, Mark):
        return f'<span class="mark {x.kind}">{html.escape(x.text)}</span>'
    if isinstance(x, Code):
        return f"<code>{html.escape(x.text)}</code>"
    return html.escape(str(x))


_NUMERIC = re.compile(r"^[+\-−]?(\d|inf\b)")


def _numeric_column(cells) -> bool:
    """True when every cell of a column reads as a number (right-aligned in HTML)."""
    texts = [_plain(c) for c in cells]
    texts = [t for t in texts if t not in ("", "—")]
    return bool(texts) and all(_NUMERIC.match(t) for t in texts)


def _plain(x) -> str:
    if isinstance(x, list):
        return "".join(_plain(v) for v in x)
    if isinstance(x, (Link, Strong, Code, Mark)):
        return x.text
    return str(x)


def _svg_size(data: bytes) -> tuple[float, float]:
    """Width and height (pt) of an SVG written by matplotlib."""
    m = re.search(rb'<svg[^>]*?width="([0-9.]+)pt"[^>]*?height="([0-9.]+)pt"', data)
    if m is None:
        raise ValueError("an SVG figure without a width and height in pt")
    return float(m.group(1)), float(m.group(2))


def to_html(B: list, pngs: dict) -> str:
    """A self-contained page: the figures are embedded as data URIs (``pngs[key]``: PNG or
    SVG bytes)."""
    import html

    title = next((b.text for b in B if isinstance(b, Heading) and b.level == 1), "Report")
    H = ["<!doctype html>", '<html lang="en"><head><meta charset="utf-8">',
         '<meta name="viewport" content="width=device-width, initial-scale=1">',
         f"<title>{html.escape(title)}</title>", f"<style>{_CSS}</style></head><body>"]
    banners = 0
    for b in B:
        if isinstance(b, Heading):
            anchor = f' id="{html.escape(b.anchor)}"' if b.anchor else ""
            H.append(f"<h{b.level}{anchor}>{html.escape(b.text)}</h{b.level}>")
        elif isinstance(b, Banner):           # the first banner is the verdict (#verdict)
            bid = "verdict" if banners == 0 else f"banner-{banners + 1}"
            banners += 1
            H.append(f'<div class="banner {b.kind}" id="{bid}" role="status">'
                     f"{html.escape(b.text)}</div>")
        elif isinstance(b, Para):
            cls = f' class="{b.cls}"' if b.cls else ""
            H.append(f"<p{cls}>{_h_inline(b.text)}</p>")
        elif isinstance(b, Bullets):
            H.append("<ul>" + "".join(f"<li>{_h_inline(i)}</li>" for i in b.items) + "</ul>")
        elif isinstance(b, Table):
            cls = f' class="{b.cls}"' if b.cls else ""
            if b.caption:
                H.append(f'<p class="caption">{_h_inline(b.caption)}</p>')
            H.append(f"<table{cls}>")
            num = [' class="n"' if _numeric_column([r[k] for r in b.rows]) else ""
                   for k in range(len(b.header))]
            H.append("<thead><tr>" + "".join(f"<th{n}>{html.escape(h)}</th>"
                                             for n, h in zip(num, b.header))
                     + "</tr></thead><tbody>")
            for r in b.rows:
                H.append("<tr>" + "".join(f"<td{n}>{_h_inline(c)}</td>" for n, c in zip(num, r))
                         + "</tr>")
            H.append("</tbody></table>")
        elif isinstance(b, Figure):
            data = pngs[b.key]
            if data[:8] == b"\x89PNG\r\n\x1a\n":
                from PIL import Image

                with Image.open(io.BytesIO(data)) as im:
                    w, h = im.size
                mime = "image/png"
            else:
                w, h = _svg_size(data)
                mime = "image/svg+xml"
            # shown at the text column's width (a PNG of 1.25 pixels per CSS px; an SVG at
            # any density); a narrower window scales it down (max-width in the style sheet)
            b64 = base64.b64encode(data).decode("ascii")
            fid = "fig-" + b.file.rsplit(".", 1)[0]
            H.append(f'<figure id="{html.escape(fid)}"><img alt="{html.escape(b.alt)}" '
                     f'width="{DISPLAY_WIDTH}" '
                     f'height="{round(h * DISPLAY_WIDTH / w)}" src="data:{mime};base64,{b64}">'
                     + (f"<figcaption>{_h_inline(b.caption)}</figcaption>" if b.caption else "")
                     + "</figure>")
    H.append("</body></html>")
    return "\n".join(H) + "\n"


def _quiet_worker():
    """Figure workers leave Ctrl-C to the main process (no traceback per worker)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _all_figures(runs, scenarios, jobs: int, formats=("png",)):
    """``figures(r, sc, formats)`` of every scenario, over ``jobs`` processes when there are
    several."""
    jobs = max(1, min(int(jobs or 1), len(runs)))
    if jobs == 1:
        return [figures(r, sc, formats) for r, sc in zip(runs, scenarios)]
    from concurrent.futures import ProcessPoolExecutor

    from engines.runner import mp_context

    pool = ProcessPoolExecutor(max_workers=jobs, initializer=_quiet_worker, mp_context=mp_context())
    try:
        futs = [pool.submit(figures, r, sc, formats) for r, sc in zip(runs, scenarios)]
        return [f.result() for f in futs]
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def write_report(out, runs: list[ScenarioRuns], plots: bool = True,
                 context: ReportContext | None = None, jobs: int = 1,
                 figure_format: str = "png") -> dict:
    """Write ``report.md``, ``report.html``, ``agreement.json`` (and ``figures/``) into ``out``.

    ``jobs``: processes that draw the figures (one scenario each at a time).
    ``figure_format``: ``png`` (``figures/*.png``, embedded in report.html), ``svg``
    (``figures/*.svg``, embedded) or ``pdf`` (``figures/*.pdf`` for print beside the
    ``*.png`` that report.html embeds); see :data:`FIGURE_FORMATS`.
    Returns the data of ``agreement.json`` (``verdict``, ``kind``, ``comparisons``,
    ``failed``, ``scenarios`` …).
    """
    import time

    out = Path(out)
    data = analyse(runs, context)
    data["provenance"] = provenance(context, runs)
    figs, pngs = {}, {}
    if plots:
        t0 = time.perf_counter()
        names = unique_slugs([r.name for r in runs])
        formats = FIGURE_FORMATS[figure_format]
        drawn = _all_figures(runs, data["scenarios"], jobs, formats)
        for r, made in zip(runs, drawn):
            for kind, files in made.items():
                for fmt, b in files.items():
                    ext = FIGURE_EXTENSION.get(fmt, fmt)
                    write_atomic(out / "figures" / f"{names[r.name]}-{kind}.{ext}",
                                 lambda fh, b=b: fh.write(b), mode="wb")
                # the page and the Markdown show the first format: PNG (with pdf, the PDFs
                # are beside, for print) or SVG
                first = FIGURE_EXTENSION.get(formats[0], formats[0])
                figs[(r.name, kind)] = f"{names[r.name]}-{kind}.{first}"
                pngs[(r.name, kind)] = files[formats[0]]
        data["figure_seconds"] = time.perf_counter() - t0
        data["figure_format"] = figure_format
    B = blocks(data, figs, context)
    write_text_atomic(out / "agreement.json", json.dumps(_json_safe(data), indent=1) + "\n")
    write_text_atomic(out / "report.md", to_markdown(B))
    write_text_atomic(out / "report.html", to_html(B, pngs))
    return data
