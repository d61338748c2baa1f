"""Run scenarios on one or more engines and write the result tables.

Usage::

    python validation/compare.py [--model PATH] [--scenario PATH_OR_NAME ...]
                                 [--engines hmm,pinocchio,...] [--out DIR]

Writes ``DIR/<scenario>/<engine>.csv`` (MODEL.md §8 columns) and prints the
peaks of sway, heave, roll and the joint torques. Files are written
atomically; a run that stops (non-finite or runaway state) keeps the rows it
computed, says where and why it stopped, and the command exits with status 1.
Bad input gives one line on stderr and status 2.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a script: make the repository importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

import engines  # noqa: E402
from hmm_core import System  # noqa: E402
from hmm_core.errors import InputError, SimulationError  # noqa: E402
from hmm_core.model import load_model  # noqa: E402
from hmm_core.scenario import load_scenario  # noqa: E402
from validation import DEFAULT_SET, PAPER_MODEL, resolve_scenario  # noqa: E402
from validation.agreement import TOLERANCE, compare_frames, tier  # noqa: E402
from validation.files import write_csv_atomic  # noqa: E402
from validation.report import ScenarioRuns, write_report  # noqa: E402


def peaks(frame) -> dict:
    """Signed peak (largest |value|) of sway, heave, roll and every torque column."""
    out = {}
    for c in ["sway", "heave", "roll"] + [c for c in frame.columns if c.startswith("M")]:
        v = frame[c].to_numpy()
        out[c] = float(v[np.argmax(np.abs(v))]) if len(v) else float("nan")
    return out


def _progress_bar(label: str, total_rows: int):
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return None, None
    bar = tqdm(total=total_rows, desc=label, unit="row", leave=False, file=sys.stderr,
               disable=None, dynamic_ncols=True)
    state = {"done": 0}

    def progress(frac):
        n = int(round(frac * total_rows))
        bar.update(n - state["done"])
        state["done"] = n
    return progress, bar


def parse_args(argv=None):
    ap = argparse.ArgumentParser(
        prog="validation/compare.py",
        description="Simulate scenarios of a floating multibody model on one or more engines.")
    ap.add_argument("--model", default=str(PAPER_MODEL), help="model TOML (default: the paper's)")
    ap.add_argument("--scenario", action="append", metavar="PATH_OR_NAME",
                    help="scenario file or shipped name (repeatable; default: the default set)")
    ap.add_argument("--engines", default=",".join(engines.ENGINES),
                    help="comma-separated engines, the first is the reference of the agreement "
                         "lines (default: all of " + ",".join(engines.ENGINES) + ")")
    ap.add_argument("--out", default="results", help="output folder (default results/)")
    ap.add_argument("--no-plots", action="store_true", help="write the report without figures")
    return ap.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        names = [e.strip() for e in args.engines.split(",") if e.strip()]
        if not names:
            raise InputError("--engines", "--engines", "at least one engine name", args.engines)
        for n in names:
            engines.engine_class(n)
        model = load_model(args.model)
        scen_paths = [resolve_scenario(s) for s in (args.scenario or DEFAULT_SET)]
        scenarios = [load_scenario(p, model) for p in scen_paths]
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    failures = 0
    runs = []
    for k, sc in enumerate(scenarios, 1):
        try:
            system = System(model, sc)
        except InputError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        frames = {}
        run = ScenarioRuns(sc.name, sc.duration)
        runs.append(run)
        for name in names:
            label = f"[{k}/{len(scenarios)}] {sc.name} {name}"
            progress, bar = _progress_bar(label, sc.n_rows)
            t0 = time.perf_counter()
            status = "ok"
            try:
                res = engines.run(system, name, progress=progress)
            except SimulationError as exc:
                res = exc.partial
                status = f"STOPPED: {exc}"
                failures += 1
            finally:
                if bar is not None:
                    bar.close()
            wall = time.perf_counter() - t0
            frame = res.to_frame()
            path = out / sc.name / f"{name}.csv"
            write_csv_atomic(frame, path)
            p = peaks(frame)
            torques = "  ".join(f"{c} {v:8.1f}" for c, v in p.items() if c.startswith("M"))
            line = (f"{sc.name:24s} {name:13s} sway {p['sway']:+8.3f} m  heave {p['heave']:+7.3f} m  "
                    f"roll {p['roll']:+7.2f} deg  {torques} kN·m  ({wall:.1f} s)")
            if status != "ok":
                line += f"\n    {status} ({len(frame)} rows kept in {path})"
            print(line, flush=True)
            frames[name] = frame
            run.frames[name] = frame
            run.status[name] = status
        if len(frames) > 1:
            ref_name = names[0]
            for other in names[1:]:
                if ref_name not in frames or other not in frames:
                    continue
                agr = compare_frames(frames[ref_name], frames[other])
                worst = max(agr, key=lambda q: agr[q]["rel_range"])
                tol = TOLERANCE[tier(ref_name, other)]
                ok = all(v["rel_range"] <= tol for v in agr.values())
                print(f"    {other} vs {ref_name}: worst {worst} {agr[worst]['rel_range']:.2e} "
                      f"of range (max |Δ| {agr[worst]['max_abs']:.3g}); tolerance {tol:g}: "
                      + ("pass" if ok else "FAIL"), flush=True)
    data = write_report(out, runs, plots=not args.no_plots)
    print(data["verdict"])
    print(f"wrote {out}/report.md, report.html, agreement.json and "
          f"{out}/<scenario>/<engine>.csv for {len(scenarios)} scenario(s) x "
          f"{len(names)} engine(s)" + (f"; {failures} run(s) stopped early" if failures else ""))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
