"""How far the common fixed-step RK4 is from the exact solution of the same equations.

The engines ``hmm``, ``pinocchio``, ``mujoco`` and ``drake`` solve the same equations
per call to round-off; their trajectories differ from the exact solution only by
the truncation error of the classic RK4 at the scenario's ``dt``. ``drake-native``
integrates the same equations with Drake's error-controlled Runge–Kutta 5(4) at a
tight target accuracy, so its table is the integration reference: the difference
``hmm − drake-native`` *is* the RK4 truncation error, and halving ``dt`` must shrink
it by about 2⁴ = 16 (fourth order), which this module checks.

Usage::

    python -m validation.integration [--model PATH] [--scenario NAME_OR_PATH ... | --suite paper]
                                     [--engine hmm] [--accuracy A] [--check-reference]
                                     [--out FILE.csv]

From Python::

    from validation.integration import truncation_error
    te = truncation_error(system)          # hmm at dt and dt/2 against drake-native
    te.quantities["heave"].err, te.quantities["heave"].ratio

Errors are the report's measure (:func:`validation.reporting.agreement.compare_frames`): the
largest absolute difference over the rows divided by the range of the reference's
signal. A run that stops is compared over the rows every run computed.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

if __package__ in (None, ""):  # run as a script: make the repository importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import engines  # noqa: E402
from hmm_core import SimulationError, System  # noqa: E402
from hmm_core import simulate as rk4_simulate  # noqa: E402
from hmm_core.problem.errors import InputError  # noqa: E402
from validation import DEFAULT_SET, PAPER_MODEL, resolve_scenario, scenario_names  # noqa: E402
from validation.reporting.agreement import compare_frames  # noqa: E402

#: the reference engine of the integration tier
REFERENCE = "drake-native"
#: fourth order: the error ratio expected when dt is halved (where the loads are smooth)
EXPECTED_RATIO = 16.0
#: the shipped scenarios that are not cases of the paper
NOT_PAPER = ("all-loads-T15",)


@dataclass
class QuantityError:
    """One quantity's truncation error (fractions of the reference's range).

    err : at ``dt``; err_half : at ``dt / 2``; ratio : ``err / err_half`` (≈ 16 for RK4);
    max_abs, max_abs_half : the same in the quantity's own unit (m, deg, kN·m)
    """

    err: float
    err_half: float
    ratio: float
    max_abs: float
    max_abs_half: float


@dataclass
class Truncation:
    """The truncation error of ``engine`` on one system.

    scenario, engine, dt : what was measured (dt in s)
    family : ``static``, ``waves``, ``mean wind`` or ``fluctuating wind`` (:func:`family`)
    quantities : quantity -> :class:`QuantityError` (sway, heave, roll, M2 … Mn)
    rows : rows compared (fewer than the scenario's when a run stopped)
    stopped : the SimulationError messages of the runs that stopped, by run
    reference : how the reference was computed (integrator, accuracy, steps, seconds)
    reference_error : with ``check_reference``, per quantity the difference between the
        reference and a second reference at a tenth of its accuracy (fractions of range):
        an upper estimate of the reference's own error
    seconds : wall time per run
    """

    scenario: str
    engine: str
    dt: float
    family: str
    quantities: dict
    rows: int
    stopped: dict = field(default_factory=dict)
    reference: dict = field(default_factory=dict)
    reference_error: dict = field(default_factory=dict)
    seconds: dict = field(default_factory=dict)

    @property
    def worst(self) -> tuple[str, QuantityError]:
        """The quantity with the largest error at ``dt``."""
        q = max(self.quantities, key=lambda k: self.quantities[k].err)
        return q, self.quantities[q]


def family(scenario) -> str:
    """The paper's scenario family from the scenario's contents (not its name)."""
    w = scenario.wind
    if w is not None and w.fluctuating is not None:
        return "fluctuating wind"
    if w is not None and w.mean_speed != 0.0:
        return "mean wind"
    if scenario.waves is not None and scenario.waves.height > 0.0:
        return "waves"
    return "static"


def _run(system, name, **options):
    """``(frame, stop message or None, seconds, engine)``; a stopped run gives its rows."""
    t0 = time.perf_counter()
    eng = engines.engine_class(name)(system, **options)
    try:
        own = getattr(eng, "simulate", None)
        res = own() if own is not None else rk4_simulate(system, eng, name=eng.name)
        msg = None
    except SimulationError as exc:
        res, msg = exc.partial, str(exc)
    return res.to_frame(), msg, time.perf_counter() - t0, eng


def reference_run(system, accuracy: float | None = None, integrator: str | None = None):
    """The reference table (``drake-native``): ``(frame, info dict)``."""
    opts = {}
    if accuracy is not None:
        opts["accuracy"] = accuracy
    if integrator is not None:
        opts["integrator"] = integrator
    frame, msg, sec, eng = _run(system, REFERENCE, **opts)
    info = {"engine": REFERENCE, "integrator": eng.integrator_name, "accuracy": eng.accuracy,
            "steps": int(eng.integrator.get_num_steps_taken()), "stages": int(eng.stage.stages),
            "seconds": sec, "stopped": msg}
    return frame, info


def truncation_error(system, engine: str = "hmm", dt: float | None = None,
                     reference_frame=None, accuracy: float | None = None,
                     integrator: str | None = None, check_reference: bool = False) -> Truncation:
    """The RK4 truncation error of ``engine`` at ``dt`` and ``dt / 2`` against drake-native.

    Parameters
    ----------
    system : hmm_core.System (its scenario's ``output_dt`` fixes the rows)
    engine : a fixed-step engine of the registry (default ``hmm``, the fastest)
    dt : s, the step (default the scenario's ``dt``)
    reference_frame : a drake-native table of this system already computed (DataFrame), or
        None to run it here (with ``accuracy`` and ``integrator``, default the engine's)
    check_reference : also run the reference at a tenth of its accuracy and report the
        difference in :attr:`Truncation.reference_error`
    """
    sc = system.scenario
    dt = float(sc.dt if dt is None else dt)
    if not (math.isfinite(dt) and dt > 0.0):
        raise InputError("truncation_error", "dt", "a step > 0 s", dt)
    seconds, stopped = {}, {}
    ref_info = {}
    if reference_frame is None:
        reference_frame, ref_info = reference_run(system, accuracy, integrator)
        seconds[REFERENCE] = ref_info["seconds"]
        if ref_info["stopped"]:
            stopped[REFERENCE] = ref_info["stopped"]
    ref = reference_frame
    frames = {}
    for label, h in (("dt", dt), ("dt/2", dt / 2.0)):
        f, msg, sec, _ = _run(system.with_scenario(dt=h), engine)
        frames[label] = f
        seconds[f"{engine} {label}"] = sec
        if msg:
            stopped[f"{engine} {label}"] = msg
    rows = min(len(ref), *(len(f) for f in frames.values()))
    e1 = compare_frames(ref.iloc[:rows], frames["dt"].iloc[:rows])
    e2 = compare_frames(ref.iloc[:rows], frames["dt/2"].iloc[:rows])
    out = {}
    for q in e1:
        a, b = e1[q]["rel_range"], e2[q]["rel_range"]
        out[q] = QuantityError(err=a, err_half=b, ratio=a / b if b > 0 else math.inf,
                               max_abs=e1[q]["max_abs"], max_abs_half=e2[q]["max_abs"])
    ref_err = {}
    if check_reference:
        acc = ref_info.get("accuracy") or (accuracy if accuracy is not None else
                                           engines.engine_class(REFERENCE)(system).accuracy)
        tight, info2 = reference_run(system, acc / 10.0, integrator)
        seconds[REFERENCE + " tight"] = info2["seconds"]
        n = min(rows, len(tight))
        ref_err = {q: m["rel_range"]
                   for q, m in compare_frames(tight.iloc[:n], ref.iloc[:n]).items()}
    return Truncation(scenario=sc.name, engine=engine, dt=dt, family=family(sc), quantities=out,
                      rows=rows, stopped=stopped, reference=ref_info, reference_error=ref_err,
                      seconds=seconds)


#: the band of ratios read as fourth order (tests/test_engine_drake.py: 15.7–16.1 measured)
SMOOTH_BAND = (12.0, 20.0)


def ratio_note(te: Truncation) -> str | None:
    """One line explaining a worst-quantity ratio outside 12–20 (None inside it).

    Below the band: where the dt/2 error is within 10 × the reference's own error (with
    ``check_reference``) the ratio is bounded by the reference, not measured; else the loads
    are not smooth (a hull vertex crossing the waterline, the mean wind's exposed-height
    kink: an error of order dt³ per crossing, about 8 per halving asymptotically;
    docs/conventions.md, "Convergence check").
    """
    q, w = te.worst
    lo, hi = SMOOTH_BAND
    if lo <= w.ratio <= hi or not math.isfinite(w.ratio):
        return None
    ref = te.reference_error.get(q, math.nan)
    if math.isfinite(ref) and w.err_half <= 10.0 * ref:
        return (f"    note: ratio {w.ratio:.1f}, not 16: the {q} error at dt/2 ({w.err_half:.1e}) "
                f"is within 10x the reference's own ({ref:.1e}), so the ratio is bounded by the "
                "reference, not measured")
    if w.ratio < lo:
        return (f"    note: ratio {w.ratio:.1f}, not 16: 16 holds where the loads are smooth; "
                "here they are not (a hull vertex crossing the waterline, the wind's "
                "exposed-height kink: an error of order dt^3 per crossing, about 8 per halving "
                "asymptotically; docs/conventions.md, \"Convergence check\")")
    return (f"    note: ratio {w.ratio:.1f}, above 16: at a non-smooth load the error of one "
            "crossing depends on where in the step it falls, so a single halving can gain "
            "more than 16 (docs/conventions.md, \"Convergence check\")")


def table_rows(te: Truncation) -> list[dict]:
    """One flat row per quantity (for CSV files and reports)."""
    out = []
    for q, e in te.quantities.items():
        out.append({"scenario": te.scenario, "family": te.family, "engine": te.engine,
                    "dt": te.dt, "quantity": q, "err_dt": e.err, "err_dt_half": e.err_half,
                    "ratio": e.ratio, "max_abs_dt": e.max_abs, "max_abs_dt_half": e.max_abs_half,
                    "reference_error": te.reference_error.get(q, math.nan), "rows": te.rows})
    return out


def family_summary(rows) -> list[str]:
    """Per family: the largest error at dt and at dt/2 (any case, any quantity) and the
    spread of the ratio of each case's worst quantity."""
    import numpy as np

    lines = ["family             cases  max err dt  max err dt/2  ratio of each case's worst "
             "quantity (min / median / max)"]
    fams = {}
    for r in rows:
        fams.setdefault(r["family"], []).append(r)
    for fam, rs in fams.items():
        cases = {}
        for r in rs:
            if r["scenario"] not in cases or r["err_dt"] > cases[r["scenario"]]["err_dt"]:
                cases[r["scenario"]] = r
        ratios = np.array([c["ratio"] for c in cases.values()])
        lines.append(f"{fam:17s} {len(cases):6d}  {max(r['err_dt'] for r in rs):10.2e}  "
                     f"{max(r['err_dt_half'] for r in rs):12.2e}  {ratios.min():.1f} / "
                     f"{np.median(ratios):.1f} / {ratios.max():.1f}")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m validation.integration",
        description="RK4 truncation error of a fixed-step engine at dt and dt/2 against "
                    "drake-native (error-controlled), per quantity, with the ratio (≈ 16).")
    ap.add_argument("--model", default=str(PAPER_MODEL), help="model TOML (default the paper's)")
    ap.add_argument("--scenario", action="append",
                    help="scenario file or shipped name (repeatable; default the default set)")
    ap.add_argument("--suite", choices=["paper"], default=None,
                    help="every case of the paper (the 53 shipped scenarios but all-loads-T15)")
    ap.add_argument("--engine", default="hmm", help="fixed-step engine (default hmm)")
    ap.add_argument("--accuracy", type=float, default=None,
                    help="target accuracy of the reference (default drake-native's)")
    ap.add_argument("--check-reference", action="store_true",
                    help="also run the reference at a tenth of its accuracy")
    ap.add_argument("--out", default=None, help="write every row to this CSV file")
    a = ap.parse_args(argv)
    try:
        if a.suite == "paper":
            names = [n for n in scenario_names() if n not in NOT_PAPER] + (a.scenario or [])
        else:
            names = a.scenario or DEFAULT_SET
        paths = [resolve_scenario(s) for s in names]
        engines.engine_class(a.engine)
        engines.engine_class(REFERENCE)
        systems = [System.from_files(a.model, p) for p in paths]
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    rows = []
    for s in systems:
        te = truncation_error(s, engine=a.engine, accuracy=a.accuracy,
                              check_reference=a.check_reference)
        rows += table_rows(te)
        q, w = te.worst
        ref = te.reference
        line = (f"{te.scenario:24s} {te.family:17s} worst {q:5s} dt {w.err:.2e} dt/2 "
                f"{w.err_half:.2e} ratio {w.ratio:5.1f}  (reference {ref.get('integrator')} "
                f"{ref.get('accuracy'):g}, {ref.get('steps')} steps, "
                f"{ref.get('seconds', 0):.0f} s)")
        if te.reference_error:
            line += f"  reference error <= {max(te.reference_error.values()):.1e}"
        print(line, flush=True)
        note = ratio_note(te)
        if note:
            print(note, flush=True)
        for qq, e in te.quantities.items():
            print(f"    {qq:5s} {e.err:.3e} {e.err_half:.3e} ratio {e.ratio:6.2f}", flush=True)
        for k, m in te.stopped.items():
            print(f"    stopped ({k}): {m}")
    if len(systems) > 1:
        print()
        for line in family_summary(rows):
            print(line)
    if a.out:
        import pandas as pd

        from validation.output.files import write_csv_atomic
        write_csv_atomic(pd.DataFrame(rows), Path(a.out))
        print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
