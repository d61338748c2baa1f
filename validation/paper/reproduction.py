"""The paper-reproduction table: our numbers beside every number the paper gives,
and each of its qualitative conclusions tested on our results (how to read it:
docs/report.md, "The paper-reproduction table").

Signs. Where the paper gives a sign, the values are compared signed, because
its conventions map onto ours one to one (see :data:`SIGN_TEXT`): heave
positive up; roll counter-clockwise positive (its static peaks of "negative
30°" and our −30…−36° agree in sign, as do its Table 4 torque extremes and
ours, so its frames are not mirrored against ours); the mean-wind sway of
Table 3 positive downwind (our wind blows towards +x). The static-water sway
peaks ("about 0.54 m") are magnitudes in the paper, so they are compared as
magnitudes; every row's ``sign`` says the convention it is read in. Because
our geometry is a reconstruction, a number is ``held`` when ours has the
paper's sign (signed items) and is within ±50 % of it, or within 10 % of the
paper's peak of the same curve (:data:`CURVE_REL`: what lets the Table 3
zeros and the small heave minima hold, scaled to the quantity instead of a
fixed 0.05 m); a conclusion is ``held`` when the stated test is true. Why an
item does not hold is :mod:`validation.paper.diagnosis`'s answer.
"""
from __future__ import annotations

import numpy as np

STATIC_T = (15, 30, 60, 90)
WAVE_T, WAVE_TAU, WAVE_H = (15, 60), (3, 4, 5), ("0.2", "0.4", "0.6", "0.8", "1.0")
WIND_T, WIND_BF = (15, 30, 60), (0, 2, 4, 6)
FLUCT_T = (15, 30, 60)

#: Table 3: sway (m) at the end of spreading, [T][beaufort]
TABLE3 = {15: {0: 0.0, 2: 0.1, 4: 0.6, 6: 1.9}, 30: {0: 0.0, 2: 0.5, 4: 2.5, 6: 7.6},
          60: {0: 0.0, 2: 1.8, 4: 10.1, 6: 30.7}}
#: Table 4: torque extremes (kN·m) under the pulse wind, [T][(torque, max|min)]
TABLE4 = {15: {("M3", "max"): 134.4, ("M3", "min"): -74.8, ("M4", "max"): 79.1, ("M4", "min"): -75.4},
          30: {("M3", "max"): 135.9, ("M3", "min"): -74.8, ("M4", "max"): 75.6, ("M4", "min"): -74.8},
          60: {("M3", "max"): 123.1, ("M3", "min"): -284.3, ("M4", "max"): 70.7, ("M4", "min"): -181.2}}
#: §4: static water peaks
STATIC = {"seq": {"sway": 0.54, "roll": -30.0,
                  "heave": {15: (0.228, -0.085), 90: (0.164, -0.022)}},
          "sync": {"sway": 0.53, "roll": -30.0,
                   "heave": {15: (0.210, -0.074), 90: (0.137, -0.017)}}}

HELD_REL = 0.5
#: the tolerance scaled to the quantity: this fraction of the paper's peak of the same curve
#: (a heave minimum: of that case's heave extremes; a Table 3 zero: of the windless sway peak)
CURVE_REL = 0.1
COLUMNS = ["item", "paper", "ours", "unit", "held", "compared", "sign"]

#: the rule of "held", in words (the report and paper_reproduction.md)
RULE_TEXT = (f"Numbers: held = within ±{int(HELD_REL * 100)} % of the paper's value (our geometry "
             "is a reconstruction: compare trends and magnitudes, not digits), with the paper's "
             f"sign where it gives one, or within {int(CURVE_REL * 100)} % of the paper's peak "
             "of the same curve (so a small heave minimum is held within 10 % of that case's "
             f"largest paper heave, a Table 3 zero within 10 % of the windless sway peak, "
             f"{CURVE_REL * STATIC['seq']['sway']:.3f} m). Conclusions: held = the stated test "
             "is true on our results.")

#: how the paper's signs map onto ours
SIGN_TEXT = ("Signs: the paper's heave is positive up and its roll counter-clockwise positive, "
             "as ours (y up, z towards the viewer): its static roll peaks of about −30° and its "
             "Table 4 torque extremes (M3, M4 positive maxima, negative minima) have the signs "
             "of ours, so its frames are not mirrored against ours. Table 3's sway is positive "
             "downwind; our positive wind blows towards +x, so downwind is +x. These are "
             "compared signed. The paper gives the static-water sway peaks (about 0.54 m and "
             "0.53 m) without a sign: compared as magnitudes (ours is negative: the base moves "
             "towards −x, the side deck 2 unfolds to).")


def required_scenarios() -> list[str]:
    """Names of every scenario the table needs (all the paper's cases)."""
    out = [f"static-{f}-{T}" for f in ("seq", "sync") for T in STATIC_T]
    out += [f"waves-T{T}-tau{tau}-H{H}" for T in WAVE_T for tau in WAVE_TAU for H in WAVE_H]
    out += [f"wind-T{T}-bf{b}" for T in WIND_T for b in WIND_BF]
    out += [f"fluct-T{T}" for T in FLUCT_T]
    return out


def _peak(f, col):
    v = f[col].to_numpy()
    return float(v[np.argmax(np.abs(v))])


def held_number(paper: float, ours: float, signed: bool, abs_tol: float = 0.0) -> bool:
    """The rule of a number: within ±50 % of the paper's value (or ``abs_tol``, which
    :func:`_num` sets to :data:`CURVE_REL` of the paper's peak of the same curve).

    ``signed``: ours with its sign against the paper's (a value of the wrong
    sign is not held unless both are within ``abs_tol`` of zero);
    otherwise magnitudes.
    """
    tol = max(HELD_REL * abs(paper), abs_tol)
    if signed:
        return abs(ours - paper) <= tol
    return abs(abs(ours) - abs(paper)) <= tol


#: the sign convention of each kind of item (the ``sign`` column)
SIGNS = {
    "sway": "paper: none (magnitude); ours − = towards −x, away from deck 4",
    "heave": "+ up (paper and ours)",
    "roll": "+ counter-clockwise; paper's −30° = ours",
    "Table 3": "+ downwind = +x",
    "Table 4": "+ counter-clockwise, parent on child",
    "test": "",
}


def _num(rows, item, paper, ours, unit, curve_peak=0.0, signed=True, sign="heave"):
    held = held_number(paper, float(ours), signed, CURVE_REL * abs(curve_peak))
    rows.append({"item": item, "paper": paper, "ours": float(ours), "unit": unit,
                 "held": "held" if held else "not held",
                 "compared": "signed" if signed else "magnitude", "sign": SIGNS[sign]})


def _claim(rows, item, paper, ours, held, unit=""):
    rows.append({"item": item, "paper": paper, "ours": ours, "unit": unit,
                 "held": "held" if held else "not held", "compared": "test", "sign": ""})


def _exponent(x, y):
    """Least-squares slope of log y against log x."""
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


class _Frames(dict):
    """Scenario frames; a missing scenario raises ``_Missing`` so its items are left out."""

    def __missing__(self, key):
        raise _Missing(key)


class _Missing(KeyError):
    pass


def reproduction(frames: dict) -> list[dict]:
    """The table's rows from ``frames[scenario name] -> DataFrame`` (result-table columns).

    Items whose scenarios are not in ``frames`` are left out (a partial suite
    gives a partial table).
    """
    F = _Frames(frames)
    rows: list[dict] = []
    for group in (_static, _tables, _conclusions):
        group(F, rows)
    return rows


class _Recording(_Frames):
    """Frames that remember which scenarios were read since :meth:`take`."""

    def __init__(self, frames):
        super().__init__(frames)
        self.read: list[str] = []

    def __getitem__(self, key):
        value = super().__getitem__(key)        # a missing one raises _Missing, as before
        if key not in self.read:
            self.read.append(key)
        return value

    def take(self) -> list[str]:
        read, self.read = self.read, []
        return read


class _Rows(list):
    """The rows of :func:`reproduction`, each tagged with the scenarios read for it."""

    def __init__(self, frames: _Recording):
        super().__init__()
        self.frames = frames
        self.scenarios: dict[str, list[str]] = {}
        self._last: list[str] = []

    def append(self, row):
        # the scenarios read since the previous row; none: the previous row's (a loop over
        # one scenario's numbers, Table 4, reads its frame once for several rows)
        read = self.frames.take() or self._last
        self._last = read
        self.scenarios[row["item"]] = list(read)
        super().append(row)


def item_scenarios(frames: dict) -> dict[str, list[str]]:
    """``{item: [scenario names]}``: the scenarios each item of :func:`reproduction` is
    computed from (the report's one-engine overview counts the items per scenario)."""
    F = _Recording(frames)
    rows = _Rows(F)
    for group in (_static, _tables, _conclusions):
        F.take()
        group(F, rows)
    return rows.scenarios


def _guard(fn):
    """Run one item's code; a missing scenario skips the item."""
    try:
        fn()
    except _Missing:
        pass


def _static(F, rows):
    for form, label in (("seq", "sequential"), ("sync", "synchronous")):
        p = STATIC[form]
        for T in STATIC_T:
            _guard(lambda: _num(rows, f"static {label} T={T}s: sway peak", p["sway"],
                                _peak(F[f"static-{form}-{T}"], "sway"), "m", signed=False,
                                sign="sway"))
        for T, (hp, hm) in p["heave"].items():
            peak = max(abs(hp), abs(hm))
            _guard(lambda: _num(rows, f"static {label} T={T}s: heave max", hp,
                                F[f"static-{form}-{T}"]["heave"].max(), "m", peak))
            _guard(lambda: _num(rows, f"static {label} T={T}s: heave min", hm,
                                F[f"static-{form}-{T}"]["heave"].min(), "m", peak))
        for T in STATIC_T:
            _guard(lambda: _num(rows, f"static {label} T={T}s: roll peak", p["roll"],
                                _peak(F[f"static-{form}-{T}"], "roll"), "deg", sign="roll"))


def _tables(F, rows):
    try:
        _tables_all(F, rows)
    except _Missing:
        pass


def _tables_all(F, rows):
    # --- Table 3 ---
    for T, byb in TABLE3.items():
        for b, v in byb.items():
            f = F[f"wind-T{T}-bf{b}"]
            # a zero: within 10 % of the windless sway curve's peak (the paper's 0.54 m)
            _num(rows, f"Table 3: sway at end of spreading, T={T}s, Beaufort {b}", v,
                 float(f["sway"].iloc[-1]), "m", STATIC["seq"]["sway"] if v == 0 else 0.0,
                 sign="Table 3")
    # --- Table 4 ---
    for T, byk in TABLE4.items():
        f = F[f"fluct-T{T}"]
        for (m, k), v in byk.items():
            ours = f[m].max() if k == "max" else f[m].min()
            _num(rows, f"Table 4: {m} {k}, pulse wind, T={T}s", v, ours, "kN·m", sign="Table 4")
    # --- §6.1 figures quoted in the text ---
    f = F["wind-T60-bf6"]
    _num(rows, "mean wind T=60s Beaufort 6: heave peak", 0.35, f["heave"].max(), "m")
    _num(rows, "mean wind T=60s Beaufort 6: roll peak", -30.9, _peak(f, "roll"), "deg",
         sign="roll")


def _conclusions(F, rows):
    try:
        _conclusions_all(F, rows)
    except _Missing:
        pass


def _conclusions_all(F, rows):
    for form, label in (("seq", "sequential"), ("sync", "synchronous")):
        s = np.array([abs(_peak(F[f"static-{form}-{T}"], "sway")) for T in STATIC_T])
        spread = float(np.ptp(s) / s.mean())
        _claim(rows, f"static {label}: sway peak nearly independent of T (spread over T <= 20 %)",
               "held", f"spread {100 * spread:.1f} %", spread <= 0.2)
        h = [F[f"static-{form}-{T}"]["heave"].max() for T in STATIC_T]
        _claim(rows, f"static {label}: heave peaks fall as T grows (15, 30, 60, 90 s)", "held",
               "max heave " + ", ".join(f"{v:.3f}" for v in h) + " m",
               all(a > b for a, b in zip(h, h[1:])))
        r = np.array([abs(_peak(F[f"static-{form}-{T}"], "roll")) for T in STATIC_T])
        _claim(rows, f"static {label}: roll peak does not decrease as T grows", "held",
               "|roll| " + ", ".join(f"{v:.1f}" for v in r) + " deg", bool(r[-1] >= 0.95 * r[0]))
    for T in (60, 90):
        a = F[f"static-sync-{T}"]["heave"].max()
        b = F[f"static-seq-{T}"]["heave"].max()
        _claim(rows, f"static T={T}s: synchronous heave below sequential", "held",
               f"{a:.3f} vs {b:.3f} m", a < b)
    end = {(T, b): abs(float(F[f"wind-T{T}-bf{b}"]["sway"].iloc[-1])) for T in WIND_T for b in WIND_BF}
    for b in (2, 4, 6):
        e = _exponent(WIND_T, [end[(T, b)] for T in WIND_T])
        _claim(rows, f"mean wind Beaufort {b}: end sway grows like T^2 (exponent 2 ± 0.5)", "held",
               f"exponent {e:.2f}", abs(e - 2.0) <= 0.5)
    from hmm_core.problem.scenario import BEAUFORT
    for T in WIND_T:
        e = _exponent([BEAUFORT[b] for b in (2, 4, 6)], [end[(T, b)] for b in (2, 4, 6)])
        _claim(rows, f"mean wind T={T}s: end sway grows like v^2 (exponent 2 ± 0.5)", "held",
               f"exponent {e:.2f}", abs(e - 2.0) <= 0.5)
    rp = {(T, tau, H): abs(_peak(F[f"waves-T{T}-tau{tau}-H{H}"], "roll"))
          for T in WAVE_T for tau in WAVE_TAU for H in WAVE_H}
    for T in WAVE_T:
        for tau in WAVE_TAU:
            seq = [rp[(T, tau, H)] for H in WAVE_H]
            _claim(rows, f"waves T={T}s tau={tau}s: roll peak grows with wave height", "held",
                   "|roll| " + ", ".join(f"{v:.1f}" for v in seq) + " deg",
                   all(a <= b for a, b in zip(seq, seq[1:])))
    n = sum(rp[(T, 5, H)] < rp[(T, 3, H)] for T in WAVE_T for H in WAVE_H)
    _claim(rows, "waves: roll peak under tau=5s below tau=3s (same T, H)", "held",
           f"{n} of {len(WAVE_T) * len(WAVE_H)} cases", n == len(WAVE_T) * len(WAVE_H))
    n = sum(rp[(60, tau, H)] > rp[(15, tau, H)] for tau in WAVE_TAU for H in WAVE_H)
    _claim(rows, "waves: slow spreading (60 s) rolls more than fast (15 s)", "held",
           f"{n} of {len(WAVE_TAU) * len(WAVE_H)} cases", n == len(WAVE_TAU) * len(WAVE_H))
    for m in ("M3", "M4"):
        a = F["fluct-T60"][m].abs().max()
        b = F["static-seq-60"][m].abs().max()
        _claim(rows, f"pulse wind T=60s: {m} peak about twice the windless one (ratio >= 1.5)",
               "held", f"ratio {a / b:.2f}", a / b >= 1.5)
    return rows


#: the columns of a table with the BEM hydrodynamics beside (:func:`with_bem`)
COLUMNS_BEM = COLUMNS + ["ours_bem", "held_bem"]

#: what the BEM column is (the report and paper_reproduction.md)
BEM_TEXT = ("Ours with BEM: the same cases on the model with the base hull's boundary-element "
            "hydrodynamics (the infinite-frequency added mass A∞ in the mass matrix, the radiation "
            "memory, and in the wave cases the BEM excitation in sway, heave and roll instead of "
            "the paper's Eq. 25 roll torque; docs/hydro.md), judged by the same rule. The paper "
            "itself has none of this.")


def with_bem(rows, bem_rows) -> list[dict]:
    """``rows`` with the columns ``ours_bem`` and ``held_bem`` from ``bem_rows`` (the same
    items on the model with the BEM hydrodynamics; an item missing there is ``—``)."""
    by = {r["item"]: r for r in bem_rows}
    out = []
    for r in rows:
        b = by.get(r["item"])
        out.append({**r, "ours_bem": b["ours"] if b else "—", "held_bem": b["held"] if b else "—"})
    return out


def _group(item: str) -> str:
    for key, name in (("static", "static water"), ("wave", "regular waves"),
                      ("pulse", "pulse wind"), ("Table 4", "pulse wind"),
                      ("Table 3", "mean wind"), ("wind", "mean wind")):
        if key in item:
            return name
    return "other"


def bem_changes(rows) -> list[str]:
    """Sentences on what the BEM hydrodynamics change, from a table made by :func:`with_bem`:
    per group of items the median and range of |ours with BEM| / |ours| over the numbers (not
    the paper's zeros), and the items whose verdict changed."""
    ratios: dict = {}
    flips = []
    for r in rows:
        a, b = r.get("ours"), r.get("ours_bem")
        # ratios of the numbers the paper gives as non-zero (its zeros: ratios of round-off)
        if (isinstance(a, float) and isinstance(b, float) and isinstance(r.get("paper"), float)
                and r["paper"] != 0.0 and abs(a) > 0.0):
            ratios.setdefault(_group(r["item"]), []).append(abs(b) / abs(a))
        if r.get("held_bem") not in (None, "—") and r["held_bem"] != r["held"]:
            flips.append(f"{r['item']} ({r['held']} → {r['held_bem']})")
    out = []
    for g, v in ratios.items():
        v = np.asarray(v)
        out.append(f"{g}: |ours with BEM| / |ours| median {np.median(v):.2f} "
                   f"(from {v.min():.2f} to {v.max():.2f}, {len(v)} numbers)")
    held = sum(r.get("held_bem") == "held" for r in rows)
    out.append(f"{held} of {len(rows)} items held with BEM (without: "
               f"{sum(r['held'] == 'held' for r in rows)})"
               + ("; verdicts that change: " + "; ".join(flips) if flips else
                  "; no verdict changes"))
    return out


#: the verdict of an item whose scenarios did not finish (an interrupted suite)
NOT_RUN = "not run (interrupted)"


def full_item_list() -> list[dict]:
    """Every item of the complete table, in order, with the paper's number and the unit: the
    rows of the shipped regression reference (validation/reference/paper_reproduction.csv,
    columns item, paper, unit); [] when it cannot be read."""
    import csv

    from validation import REFERENCE_DIR

    try:
        with open(REFERENCE_DIR / "paper_reproduction.csv", newline="", encoding="utf-8") as fh:
            return [{"item": r["item"], "paper": r.get("paper") or "—", "unit": r.get("unit") or ""}
                    for r in csv.DictReader(fh) if r.get("item")]
    except (OSError, UnicodeDecodeError, csv.Error):
        return []


def with_not_run(rows) -> list[dict]:
    """An interrupted suite's table: ``rows`` (the items whose scenarios finished) and, in the
    complete table's order, a row for every other item (the paper's number, ``ours`` "—",
    ``held`` :data:`NOT_RUN`), so that the table says what it does not cover."""
    by = {r["item"]: r for r in rows}
    bem = any("ours_bem" in r for r in rows)
    out = []
    for ref in full_item_list():
        if ref["item"] in by:
            out.append(by.pop(ref["item"]))
            continue
        paper_value = ref["paper"]
        try:
            paper_value = float(paper_value)
        except ValueError:
            pass                                # a conclusion's text
        row = {"item": ref["item"], "paper": paper_value, "ours": "—", "unit": ref["unit"],
               "held": NOT_RUN, "compared": ""}
        if bem:
            row.update(ours_bem="—", held_bem=NOT_RUN)
        out.append(row)
    return out + list(by.values())      # items the reference does not know (a newer table)


def count_text(rows) -> str:
    """``"54 of 74 items held"``, with the items not run of an interrupted suite."""
    held = sum(r["held"] == "held" for r in rows)
    not_run = sum(r["held"] == NOT_RUN for r in rows)
    if not_run:
        return (f"INTERRUPTED: {held} of {len(rows) - not_run} evaluated items held; "
                f"{not_run} of {len(rows)} items not run (their scenarios did not finish)")
    return f"{held} of {len(rows)} items held"


def _cell(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _reading_names(rows) -> list[str]:
    """The readings whose columns ``rows`` carry (``ours [name]``), in order."""
    if not rows:
        return []
    return [k[6:-1] for k in rows[0] if k.startswith("ours [")]


def to_markdown(rows, notes: dict | None = None) -> str:
    """The table as Markdown; with the diagnosis (``status`` in the rows; ``notes`` from
    :func:`validation.paper.diagnosis.notes`) the score first, then the readings, the band and
    the columns band, status, diagnosis and one per reading."""
    bem = any("ours_bem" in r for r in rows)
    diag = any("status" in r for r in rows)
    readings = _reading_names(rows) if diag else []
    L = ["# Paper reproduction", ""]
    if diag and notes:
        L += ["**" + notes["score"][0].upper() + notes["score"][1:] + "** (held: by our point "
              "value; held in band: the paper's value inside the reconstruction band; "
              "explained: an experiment below reproduces it or isolates the cause; "
              "unexplained: what was tried is said).", ""]
    L += [RULE_TEXT, "", SIGN_TEXT, ""]
    if diag and notes:
        L += ["Readings of the paper (each the same for every case; the whole suite runs "
              "under each):", ""] + [f"* {t}" for t in notes["readings"]]
        L += ["", "Readings not run as an option of their own, and where they are:", ""]
        L += [f"* {t}" for t in notes["not_implemented"]]
        L += ["", notes["band"], ""] + [f"* {t}" for t in notes["band_ranges"]] + [""]
    head = ["item", "paper", "ours", "unit", "compared", "held"]
    if bem:
        L += [BEM_TEXT, "", "What changes with BEM:", ""] + [f"* {t}" for t in bem_changes(rows)]
        L += [""]
        head += ["ours with BEM", "held with BEM"]
    if diag:
        head += ["band", "status"] + [f"ours [{n}]" for n in readings] + ["diagnosis", "sign"]
    L += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["item"], r["paper"], _cell(r["ours"]), r["unit"], r.get("compared", ""),
                 r["held"]]
        if bem:
            cells += [_cell(r.get("ours_bem", "—")), r.get("held_bem", "—")]
        if diag:
            cells += [r.get("band", ""), r.get("status", "")]
            cells += [f"{_cell(r.get(f'ours [{n}]', '—'))} ({r.get(f'held [{n}]', '—')})"
                      for n in readings]
            cells += [r.get("diagnosis", ""), r.get("sign", "")]
        L.append("| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |")
    L += ["", count_text(rows) + ".", ""]
    if any(r["held"] == NOT_RUN for r in rows):
        L[1:1] = ["", "**" + count_text(rows) + ".**"]
    return "\n".join(L)
