"""The agreement report: ``report.md``, a self-contained ``report.html`` and ``agreement.json``.

For each scenario, each engine pair and each quantity (sway, heave, roll,
M2…Mn): max |Δ|, max |Δ| / range, RMS Δ, pass/fail against the pair's tier
(:data:`validation.agreement.TOLERANCE`), and every engine's peaks with their
times. Figures (embedded as PNG in the HTML, files beside the Markdown): the
engines' time series overlaid and their differences on a log scale.
"""
from __future__ import annotations

import base64
import io
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from validation.agreement import TOLERANCE, compare_frames, quantities, tier
from validation.files import write_atomic, write_text_atomic

UNITS = {"sway": "m", "heave": "m", "roll": "deg"}


def unit(q: str) -> str:
    return UNITS.get(q, "kN·m")


@dataclass
class ScenarioRuns:
    """The tables of one scenario: ``frames[engine]`` and ``status[engine]`` ("ok" or why it stopped)."""

    name: str
    duration: float
    frames: dict = field(default_factory=dict)
    status: dict = field(default_factory=dict)


def peak_table(frame) -> dict:
    """Per quantity: max and min with their times (s)."""
    out = {}
    t = frame["t"].to_numpy()
    for q in quantities(frame):
        v = frame[q].to_numpy()
        if not len(v):
            continue
        i, j = int(np.argmax(v)), int(np.argmin(v))
        out[q] = {"max": float(v[i]), "t_max": float(t[i]), "min": float(v[j]), "t_min": float(t[j])}
    return out


def analyse(runs: list[ScenarioRuns]) -> dict:
    """Everything the report shows, as plain data (this is ``agreement.json``)."""
    out = {"tolerance": TOLERANCE, "scenarios": []}
    n_cmp = n_fail = 0
    worst = None
    for r in runs:
        sc = {"name": r.name, "duration": r.duration, "status": r.status,
              "peaks": {e: peak_table(f) for e, f in r.frames.items()}, "pairs": []}
        for a, b in itertools.combinations(list(r.frames), 2):
            tol = TOLERANCE[tier(a, b)]
            metrics = compare_frames(r.frames[a], r.frames[b])
            for q, m in metrics.items():
                m["pass"] = bool(m["rel_range"] <= tol) and r.status[a] == r.status[b] == "ok"
                n_cmp += 1
                n_fail += not m["pass"]
                if worst is None or m["rel_range"] / tol > worst[0]:
                    worst = (m["rel_range"] / tol, r.name, a, b, q, m["rel_range"], tol)
            sc["pairs"].append({"a": a, "b": b, "tier": tier(a, b), "tolerance": tol,
                                "metrics": metrics,
                                "pass": all(m["pass"] for m in metrics.values())})
        out["scenarios"].append(sc)
    stopped = [f"{s['name']}/{e}" for s in out["scenarios"] for e, st in s["status"].items()
               if st != "ok"]
    if n_cmp == 0:
        verdict = "NO COMPARISON: only one engine ran"
    elif n_fail == 0 and not stopped:
        verdict = (f"PASS: all {n_cmp} comparisons within tolerance "
                   f"(worst {worst[4]} {worst[2]}~{worst[3]} in {worst[1]}: "
                   f"{worst[5]:.1e} of range, tolerance {worst[6]:g})")
    else:
        verdict = (f"FAIL: {n_fail} of {n_cmp} comparisons out of tolerance"
                   + (f"; stopped early: {', '.join(stopped)}" if stopped else "")
                   + (f" (worst {worst[4]} {worst[2]}~{worst[3]} in {worst[1]}: "
                      f"{worst[5]:.1e} of range, tolerance {worst[6]:g})" if worst else ""))
    out["verdict"] = verdict
    out["comparisons"] = n_cmp
    out["failed"] = n_fail
    return out


def _json_safe(x):
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_json_safe(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None if math.isnan(x) else ("inf" if x > 0 else "-inf")
    return x


def figures(r: ScenarioRuns) -> dict[str, bytes]:
    """PNG bytes: ``series`` (engines overlaid, as the paper's Figs. 3–12) and ``diff`` (log |Δ|)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    engines = list(r.frames)
    ref = r.frames[engines[0]]
    qs = quantities(ref)
    T = r.duration if r.duration > 0 else float(ref["t"].iloc[-1]) or 1.0
    styles = ["-", "--", ":", "-."]
    out = {}
    ncol = 3
    nrow = math.ceil(len(qs) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(12, 3.0 * nrow), squeeze=False)
    for ax, q in zip(axes.flat, qs):
        for k, e in enumerate(engines):
            f = r.frames[e]
            x = f["t"] / T if q in UNITS else f["t"]
            ax.plot(x, f[q], styles[k % 4], lw=1.4 if k == 0 else 1.0, label=e)
        ax.set_title(q)
        ax.set_xlabel("t / T" if q in UNITS else "t (s)")
        ax.set_ylabel(unit(q))
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(qs):]:
        ax.axis("off")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"{r.name}: time series of every engine")
    fig.tight_layout()
    out["series"] = _png(fig, plt)
    if len(engines) > 1:
        fig, axes = plt.subplots(nrow, ncol, figsize=(12, 3.0 * nrow), squeeze=False)
        for ax, q in zip(axes.flat, qs):
            for k, e in enumerate(engines[1:], 1):
                f = r.frames[e]
                n = min(len(f), len(ref))
                d = np.abs(f[q].to_numpy()[:n] - ref[q].to_numpy()[:n])
                ax.semilogy(ref["t"].to_numpy()[:n], np.maximum(d, 1e-18), styles[k % 4],
                            label=f"{e} − {engines[0]}")
            ax.set_title(f"|Δ {q}|")
            ax.set_xlabel("t (s)")
            ax.set_ylabel(unit(q))
            ax.grid(alpha=0.3, which="both")
        for ax in list(axes.flat)[len(qs):]:
            ax.axis("off")
        axes[0, 0].legend(fontsize=8)
        fig.suptitle(f"{r.name}: differences from {engines[0]} (floor 1e-18)")
        fig.tight_layout()
        out["diff"] = _png(fig, plt)
    return out


def _png(fig, plt) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    return buf.getvalue()


def _markdown(data: dict, figs: dict) -> str:
    L = ["# Agreement report", "", f"**{data['verdict']}**", "",
         "Tolerances (fraction of each signal's range of the first engine of a pair): "
         + ", ".join(f"{k} {v:g}" for k, v in data["tolerance"].items())
         + " (native = an engine that steps itself).", ""]
    for sc in data["scenarios"]:
        L += [f"## {sc['name']}", ""]
        bad = {e: s for e, s in sc["status"].items() if s != "ok"}
        for e, s in bad.items():
            L += [f"- **{e}** {s}", ""]
        L += ["### Peaks", "", "| engine | quantity | max | at t (s) | min | at t (s) |",
              "|---|---|---|---|---|---|"]
        for e, pk in sc["peaks"].items():
            for q, p in pk.items():
                L.append(f"| {e} | {q} ({unit(q)}) | {p['max']:.6g} | {p['t_max']:.2f} | "
                         f"{p['min']:.6g} | {p['t_min']:.2f} |")
        if sc["pairs"]:
            L += ["", "### Differences", "",
                  "| pair | quantity | max abs Δ | max abs Δ / range | RMS Δ | tolerance | result |",
                  "|---|---|---|---|---|---|---|"]
            for p in sc["pairs"]:
                for q, m in p["metrics"].items():
                    L.append(f"| {p['a']} ~ {p['b']} | {q} ({unit(q)}) | {m['max_abs']:.3e} | "
                             f"{m['rel_range']:.3e} | {m['rms']:.3e} | {p['tolerance']:g} | "
                             f"{'pass' if m['pass'] else 'FAIL'} |")
        for kind in ("series", "diff"):
            if (sc["name"], kind) in figs:
                L += ["", f"![{sc['name']} {kind}](figures/{sc['name']}-{kind}.png)"]
        L.append("")
    return "\n".join(L) + "\n"


def _html(md_data: dict, figs: dict) -> str:
    import html

    def esc(x):
        return html.escape(str(x))

    H = ["<!doctype html><html><head><meta charset='utf-8'><title>Agreement report</title>",
         "<style>body{font-family:sans-serif;max-width:1200px;margin:auto;padding:1em}"
         "table{border-collapse:collapse;font-size:13px;margin:0.5em 0}"
         "td,th{border:1px solid #bbb;padding:2px 6px;text-align:right}"
         "th{background:#eee}.fail{color:#b00;font-weight:bold}.pass{color:#070}"
         "img{max-width:100%}</style></head><body>",
         "<h1>Agreement report</h1>",
         f"<p class='{'pass' if md_data['verdict'].startswith('PASS') else 'fail'}'>"
         f"{esc(md_data['verdict'])}</p>",
         "<p>Tolerances (fraction of each signal's range): "
         + esc(", ".join(f"{k} {v:g}" for k, v in md_data["tolerance"].items())) + "</p>"]
    for sc in md_data["scenarios"]:
        H.append(f"<h2>{esc(sc['name'])}</h2>")
        for e, s in sc["status"].items():
            if s != "ok":
                H.append(f"<p class='fail'>{esc(e)}: {esc(s)}</p>")
        H.append("<table><tr><th>engine</th><th>quantity</th><th>max</th><th>at t (s)</th>"
                 "<th>min</th><th>at t (s)</th></tr>")
        for e, pk in sc["peaks"].items():
            for q, p in pk.items():
                H.append(f"<tr><td>{esc(e)}</td><td>{esc(q)} ({esc(unit(q))})</td>"
                         f"<td>{p['max']:.6g}</td><td>{p['t_max']:.2f}</td>"
                         f"<td>{p['min']:.6g}</td><td>{p['t_min']:.2f}</td></tr>")
        H.append("</table>")
        if sc["pairs"]:
            H.append("<table><tr><th>pair</th><th>quantity</th><th>max |Δ|</th>"
                     "<th>max |Δ| / range</th><th>RMS Δ</th><th>tolerance</th><th>result</th></tr>")
            for p in sc["pairs"]:
                for q, m in p["metrics"].items():
                    cls = "pass" if m["pass"] else "fail"
                    H.append(f"<tr><td>{esc(p['a'])} ~ {esc(p['b'])}</td><td>{esc(q)}</td>"
                             f"<td>{m['max_abs']:.3e}</td><td>{m['rel_range']:.3e}</td>"
                             f"<td>{m['rms']:.3e}</td><td>{p['tolerance']:g}</td>"
                             f"<td class='{cls}'>{'pass' if m['pass'] else 'FAIL'}</td></tr>")
            H.append("</table>")
        for kind in ("series", "diff"):
            png = figs.get((sc["name"], kind))
            if png:
                b64 = base64.b64encode(png).decode("ascii")
                H.append(f"<p><img alt='{esc(sc['name'])} {kind}' src='data:image/png;base64,{b64}'></p>")
    H.append("</body></html>")
    return "\n".join(H) + "\n"


def write_report(out, runs: list[ScenarioRuns], plots: bool = True) -> dict:
    """Write ``report.md``, ``report.html``, ``agreement.json`` (and ``figures/``) into ``out``."""
    out = Path(out)
    data = analyse(runs)
    figs = {}
    if plots:
        for r in runs:
            if r.frames:
                for kind, png in figures(r).items():
                    figs[(r.name, kind)] = png
                    write_atomic(out / "figures" / f"{r.name}-{kind}.png",
                                 lambda fh, b=png: fh.write(b), mode="wb")
    write_text_atomic(out / "agreement.json", json.dumps(_json_safe(data), indent=1) + "\n")
    write_text_atomic(out / "report.md", _markdown(data, figs))
    write_text_atomic(out / "report.html", _html(data, figs))
    return data
