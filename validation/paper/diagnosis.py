"""Why an item of the paper-reproduction table does not hold: experiments the suite reruns.

``compare.py --suite paper`` runs, besides the paper's 53 cases on every engine, these
experiments on engine hmm (all through the case runner, in batches; about 10 s on 2 cores):

* **Readings** (:data:`READINGS`): statements about the paper's equations, each the same
  for every case and expressed through existing model or scenario parameters, never a
  factor fitted to a table. The whole suite runs under each; the table gets a column of
  our numbers and a verdict per reading.
* **Sensitivities**: the hull damping (heave, roll) scaled, on the static cases; the pulse
  wind's seed, on ``fluct-T60``.
* **Independent estimates** in numpy: the stowed roll period, the effective wind area each
  table implies, the force the Table 4 extremes need, shielding (:func:`estimates`).
* **The reconstruction band** (:func:`band`, ``--band N``): N models drawn over the
  plausible ranges of what the paper leaves open (:data:`BAND`), each running the whole
  suite, on a local Dask cluster (the sweep's, :mod:`validation.sweep`).

:func:`diagnose` then gives every item a ``status`` — ``held``, ``held in band``,
``explained`` (an experiment reproduces the paper or isolates the cause) or
``unexplained`` (with what was tried) — and a ``diagnosis`` whose numbers are formatted
from the experiments' results. docs/report.md ("Why an item does not hold") reads it.
"""
from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field

import numpy as np

from validation.paper import reproduction as paper

STATUSES = ("held", "held in band", "explained", "unexplained")
#: the columns the diagnosis adds to the table
COLUMNS = ["band", "status", "diagnosis"]
ENGINE = "hmm"


# --------------------------------------------------------------------------- readings

@dataclass(frozen=True)
class Reading:
    """One reading of the paper's equations, as model and scenario parameters.

    ``rho_air_factor``: the model's ``rho_air`` times this (the wind force is
    ``0.625 rho_air v|v| · length · height``, so a reading of A or P that scales it is a
    scaling of ``rho_air``; the hydrostatics do not use it). ``pulse_mean``: the pulse-wind
    cases (``fluct-*``) get this mean speed (m/s) under their gusts. ``excitation``: the wave
    cases' ``waves.excitation`` (``"eq25-shared"``: Eq. 25's torque shared by the bodies).
    """

    name: str
    title: str
    text: str
    rho_air_factor: float = 1.0
    pulse_mean: float | None = None
    #: {body name: inertia (kg·m²)} replacing the model's
    inertia: tuple = ()
    excitation: str | None = None
    #: the wind cases' ``wind.shielding`` (True: the silhouette, hulls upwind shielding)
    shielding: bool = False

    def model(self, m):
        if self.inertia:
            m = vary(m, bodies={m.index_of(n): {"inertia": v} for n, v in self.inertia},
                     tag=self.name)
        if self.rho_air_factor == 1.0:
            return m
        lengths = {b.length for b in m.bodies if b.hull is not None}
        if self.name.startswith("area-per-metre") and lengths != {LENGTH}:
            raise ValueError(f"{self.name}: needs every hull {LENGTH} m long, got {lengths}")
        env = dataclasses.replace(m.environment,
                                  rho_air=m.environment.rho_air * self.rho_air_factor)
        return dataclasses.replace(m, environment=env, source=f"{m.source} [{self.name}]")

    def edit(self, name: str, data: dict) -> dict:
        if self.pulse_mean is not None and name.startswith("fluct-"):
            data.setdefault("wind", {})["mean_speed"] = self.pulse_mean
        if self.excitation is not None and "waves" in data:
            data["waves"]["excitation"] = self.excitation
        if self.shielding and "wind" in data:
            data["wind"]["shielding"] = True
        return data


#: the hulls' out-of-plane length of the paper's system (Table 1, L = 13 m)
LENGTH = 13.0
PULSE_MEAN = 23.6

READINGS = (
    Reading("area-per-metre", "A per metre",
            "Eq. 27's A is the section's pressure area per metre of length (its exposed "
            "height × 1 m), as a planar section model of the paper's Fig. 2 would carry it, "
            "while the masses are the whole bodies': the wind force ÷ L = 13 m (as rho_air ÷ "
            "13; nothing else uses rho_air).", 1.0 / LENGTH),
    Reading("p-0.625v2", "P = 0.625 v²",
            "Eq. 28's 0.625 already holds the air density (the code formula w = v²/1600 "
            "kN/m² of the wind-load literature the paper cites): P = 0.625 v² Pa instead of "
            "0.625 ρ v², the wind force ÷ 1.225 (as rho_air = 1).", 1.0 / 1.225),
    Reading("pulse-mean", "pulse mean 23.6",
            "The pulse wind has the 23.6 m/s mean it is quoted with (§6.2): the fluct cases' "
            "gusts ride on a 23.6 m/s mean instead of being zero-mean.", 1.0, PULSE_MEAN),
    Reading("area-per-metre+pulse-mean", "A per metre + pulse mean",
            "Both: the wind force per metre of length and the pulse wind with its 23.6 m/s "
            "mean.", 1.0 / LENGTH, PULSE_MEAN),
    Reading("inertia-Izz", "I = Table 2's Izz",
            "The planar model's moment of inertia is Table 2's I_zz column (3.96e5 and 9.83e4 "
            "kg·m², which hold the length L) instead of I_xx + I_yy (26210 and 9180 kg·m²).",
            inertia=(("base", 3.96e5), ("deck2", 9.83e4), ("deck4", 9.83e4))),
    Reading("eq25-shared", "Φ_FWA_i on every body",
            "Eq. 25's torque is the wave load Φ_FWA_i of every body i = 1…4 (as Eq. 26 writes "
            "it), shared in proportion to the bodies' masses, instead of acting on the base "
            "alone (scenario waves.excitation = \"eq25-shared\"). With the joints prescribed "
            "the base moves exactly as before; only the joint torques change.",
            excitation="eq25-shared"),
    Reading("shielding", "silhouette",
            "Eq. 27's A is the silhouette of the whole system: each hull's exposed height "
            "less the heights of the hulls upwind of it (scenario wind.shielding = true); "
            "stowed, the hulls are stacked and nothing changes, spread side by side the "
            "upwind deck shields the base and the other deck.", shielding=True),
)
BY_NAME = {r.name: r for r in READINGS}

#: readings not implemented as an option of their own
NOT_IMPLEMENTED = {
    "shen": "Shen et al.'s dynamic fluid force as added mass and radiation damping: the "
            "--bem option (the base hull's BEM hydrodynamics) is this reading for the base; "
            "its column appears with --bem.",
}


# --------------------------------------------------------------------------- running

def scenario_data(name: str) -> dict:
    from hmm_core.problem.shipped import resolve_scenario

    with open(resolve_scenario(name), "rb") as fh:
        data = tomllib.load(fh)
    data.setdefault("name", name)
    return data


def paper_model():
    from hmm_core.problem.model import load_model
    from hmm_core.problem.shipped import resolve_model

    return load_model(resolve_model("paper_4body"))


def vary(m, rho_air=None, bodies=None, tag="variant"):
    """``m`` with some environment and body fields replaced (``bodies``: {index: {field:
    value}}); validated as any model."""
    from hmm_core.problem.model import Model

    env = m.environment if rho_air is None else dataclasses.replace(m.environment,
                                                                    rho_air=rho_air)
    bs = list(m.bodies)
    for i, ch in (bodies or {}).items():
        bs[i] = dataclasses.replace(bs[i], **ch)
    return Model(bodies=tuple(bs), environment=env, source=f"{m.source} [{tag}]",
                 hydrodynamics=m.hydrodynamics)


def run_many(jobs, executor=None) -> list[dict]:
    """``jobs``: ``[(model, [(scenario name, data)])]``; returns per job ``{name: frame}``
    (a run that stopped gives its rows so far; one that failed is left out)."""
    from engines.runner import Case, run_cases
    from hmm_core.problem.scenario import load_scenario_data

    cases, where = [], []
    for j, (m, scen) in enumerate(jobs):
        for name, data in scen:
            sc = load_scenario_data(data, m, f"{name} [{m.source}]")
            cases.append(Case(m, sc, ENGINE, key=(j, name), cost=sc.t_end))
            where.append((j, name))
    outs = run_cases(cases, executor)
    frames: list[dict] = [{} for _ in jobs]
    for (j, name), o in zip(where, outs):
        if o is not None and o.result is not None and len(o.result):
            frames[j][name] = o.frame()
    return frames


def suite_jobs(m, names, edit=None):
    out = []
    for n in names:
        d = scenario_data(n)
        out.append((n, edit(n, d) if edit else d))
    return (m, out)


# --------------------------------------------------------------------------- the band

@dataclass(frozen=True)
class Range:
    """One reconstructed parameter: its plausible range and where the range comes from."""

    name: str
    lo: float
    hi: float
    unit: str
    source: str
    log: bool = False

    def value(self, u: float) -> float:
        if self.log:
            return float(self.lo * (self.hi / self.lo) ** u)
        return float(self.lo + (self.hi - self.lo) * u)


BAND = (
    Range("deck COM height", 0.35, 0.53, "m",
          "Table 1 gives the decks' h = 0.350 m without saying from which face: 0.53 m "
          "(ours: from the face that is down when stowed, 0.88 − 0.35) to 0.35 m"),
    Range("deck COM shift along the deck", -0.10, 0.10, "m",
          "Table 2 assumes uniform mass; ±0.1 m (3 % of B = 3.3 m) for fittings and hinge "
          "hardware"),
    Range("hinge height on the base", 1.59, 1.69, "m",
          "our hinges sit on the base's deck line (H = 1.64 m); ±0.05 m for hinge pins "
          "above or below it (Fig. 2 is not to scale)"),
    Range("lift of deck 4's hinge by link 3", 0.83, 0.93, "m",
          "ours: deck 2's thickness 0.88 m (Table 1), so that the stowed decks stack; ±0.05 m"),
    Range("heave damping factor", 0.5, 2.0, "×",
          "the linear hull damping c_y is not in the paper (Shen et al.'s dynamic force); a "
          "factor-2 uncertainty either way, all hulls together", log=True),
    Range("roll damping factor", 0.5, 2.0, "×",
          "c_θ likewise: a factor 2 either way", log=True),
)


def band_models(m, n: int, seed: int = 0):
    """``n`` variants of the paper's model over :data:`BAND` (a Latin hypercube,
    ``numpy.random.default_rng(seed)``), with their parameter values."""
    rng = np.random.default_rng(seed)
    k = len(BAND)
    u = (np.argsort(rng.random((k, n)), axis=1).T + rng.random((n, k))) / n
    out = []
    for row in u:
        v = [r.value(x) for r, x in zip(BAND, row)]
        yc, dx, hh, lift, ky, kt = v
        b = m.bodies
        k3 = np.array([1.0, ky, kt])
        ch = {0: {"damping": b[0].damping * k3},
              1: {"com": [b[1].com[0] + dx, yc], "hinge": [b[1].hinge[0], hh],
                  "damping": b[1].damping * k3},
              2: {"hinge": [b[2].hinge[0], hh]},
              3: {"com": [b[3].com[0] - dx, yc], "hinge": [b[3].hinge[0], lift],
                  "damping": b[3].damping * k3}}
        out.append((vary(m, bodies=ch, tag="band"), dict(zip([r.name for r in BAND], v))))
    return out


def band(n: int, executor=None, seed: int = 0) -> dict:
    """``{item: [our value in each variant]}`` over ``n`` variants (:func:`band_models`);
    for a conclusion the values are its verdicts ("held"/"not held")."""
    if n <= 0:
        return {}
    names = paper.required_scenarios()
    variants = band_models(paper_model(), n, seed)
    frames = run_many([suite_jobs(mv, names) for mv, _ in variants], executor)
    out: dict = {}
    for F in frames:
        for r in paper.reproduction(F):
            out.setdefault(r["item"], []).append(r["ours"] if r["compared"] != "test"
                                                 else r["held"])
    return out


def dask_executor(workers: int):
    """A local Dask cluster of ``workers`` processes (the sweep's) and its executor; close
    the first when done. None, None when Dask is not installed."""
    try:
        from engines.runner import Dask
        from validation.sweep import _Cluster
    except ImportError:
        return None, None
    cluster = _Cluster(workers=workers)
    return cluster, Dask(cluster.client)


# --------------------------------------------------------------------------- experiments

DAMPING_FACTORS = (2.0, 4.0, 8.0)
SEEDS = 20
STATIC_NAMES = [f"static-{f}-{T}" for f in ("seq", "sync") for T in paper.STATIC_T]


@dataclass
class Experiments:
    """Every experiment's results (frames and numbers); :func:`run` fills it."""

    frames: dict                                   # the suite's own frames (engine hmm)
    readings: dict = field(default_factory=dict)   # reading name -> frames
    reading_rows: dict = field(default_factory=dict)   # reading name -> {item: row}
    damping: dict = field(default_factory=dict)    # ("c_y"|"c_θ", factor) -> frames
    seeds: dict = field(default_factory=dict)      # reading name -> [fluct-T60 frames]
    band: dict = field(default_factory=dict)       # item -> values (:func:`band`)
    band_n: int = 0
    bem_rows: dict = field(default_factory=dict)   # item -> row of the --bem column
    est: dict = field(default_factory=dict)        # :func:`estimates`


def run(frames: dict, band_n: int = 0, executor=None, band_executor=None,
        bem_rows=None) -> Experiments:
    """Run every experiment (readings, sensitivities, seeds; the band of ``band_n`` models
    on ``band_executor``) around the suite's ``frames`` (engine hmm)."""
    m = paper_model()
    names = paper.required_scenarios()
    ex = Experiments(frames=frames, band_n=band_n,
                     bem_rows={r["item"]: r for r in (bem_rows or [])})
    jobs, keys = [], []
    for r in READINGS:
        if r.rho_air_factor != 1.0 or r.inertia:
            only = names
        elif r.excitation is not None:          # the wave cases
            only = [n for n in names if n.startswith("waves-")]
        elif r.shielding:                       # the cases with wind
            only = [n for n in names if n.startswith(("wind-", "fluct-"))]
        else:                                   # the pulse-wind cases
            only = [n for n in names if n.startswith("fluct-")]
        jobs.append(suite_jobs(r.model(m), only, r.edit))
        keys.append(("reading", r.name))
    for which, col in (("c_y", 1), ("c_θ", 2)):
        for k in DAMPING_FACTORS:
            f = np.ones(3)
            f[col] = k
            mv = vary(m, bodies={i: {"damping": m.bodies[i].damping * f}
                                 for i, b in enumerate(m.bodies) if b.hull is not None},
                      tag=f"{which} x{k:g}")
            jobs.append(suite_jobs(mv, STATIC_NAMES))
            keys.append(("damping", (which, k)))
    for rname in ("default", "pulse-mean"):
        r = BY_NAME.get(rname)
        scen = []
        for s in range(SEEDS):
            d = scenario_data("fluct-T60")
            d["wind"]["fluctuating"]["seed"] = s
            if r is not None:
                d = r.edit("fluct-T60", d)
            scen.append((f"fluct-T60-seed{s}", d))
        jobs.append((m, scen))
        keys.append(("seeds", rname))
    results = run_many(jobs, executor)
    for (kind, key), F in zip(keys, results):
        if kind == "reading":
            full = dict(frames)
            full.update(F)
            ex.readings[key] = full
            ex.reading_rows[key] = {x["item"]: x for x in paper.reproduction(full)}
        elif kind == "damping":
            ex.damping[key] = F
        else:
            ex.seeds[key] = [F[k] for k in sorted(F, key=lambda s: int(s.rsplit("d", 1)[1]))]
    if band_n > 0:
        ex.band = band(band_n, band_executor or executor)
    ex.est = estimates(m, frames)
    return ex


# --------------------------------------------------------------------------- estimates

def poses(m, base_xy_theta, q):
    """World (origin, angle) of every body for a base pose and joint angles ``q`` (rad, one
    per body; q[0] unused)."""
    out = [None] * m.n
    x, y, th = base_xy_theta
    out[0] = (np.array([x, y]), th)
    for i, b in enumerate(m.bodies[1:], start=1):
        o, a = out[b.parent]
        c, s = np.cos(a), np.sin(a)
        out[i] = (o + np.array([c * b.hinge[0] - s * b.hinge[1], s * b.hinge[0] + c * b.hinge[1]]),
                  a + q[i])
    return out


def world_hulls(m, pose):
    out = []
    for b, (o, a) in zip(m.bodies, pose):
        if b.hull is None:
            continue
        c, s = np.cos(a), np.sin(a)
        out.append(o + b.hull @ np.array([[c, s], [-s, c]]))
    return out


def exposed(hulls):
    """(sum of the hulls' exposed heights, height of their union) above y = 0 (m)."""
    iv = sorted((max(h[:, 1].min(), 0.0), h[:, 1].max()) for h in hulls if h[:, 1].max() > 0)
    total = sum(b - a for a, b in iv)
    union, cur = 0.0, None
    for a, b in iv:
        if cur is None or a > cur[1]:
            if cur is not None:
                union += cur[1] - cur[0]
            cur = [a, b]
        else:
            cur[1] = max(cur[1], b)
    if cur is not None:
        union += cur[1] - cur[0]
    return total, union


SPREAD_Q = {"deck2": np.pi, "link3": -np.pi / 2, "deck4": -np.pi / 2}


def estimates(m, frames) -> dict:
    """Independent numpy estimates the diagnoses quote (the paper's model ``m``)."""
    from hmm_core.loads.hydrostatics import solve_equilibrium

    eq = solve_equilibrium(m)
    env = m.environment
    D = m.total_mass
    q0 = np.zeros(m.n)
    stowed = poses(m, (0.0, eq.y, eq.theta), q0)
    # the stowed roll period: I about the system COM, restoring D g GM
    coms = [o + np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]) @ b.com
            for b, (o, a) in zip(m.bodies, stowed)]
    mass = np.array([b.mass for b in m.bodies])
    G = (mass[:, None] * np.array(coms)).sum(0) / D
    I_G = sum(b.inertia + b.mass * float(np.sum((c - G) ** 2)) for b, c in zip(m.bodies, coms))
    T_roll = 2 * np.pi * np.sqrt(I_G / (D * env.g * eq.GM))
    qs = np.array([SPREAD_Q.get(b.name, 0.0) for b in m.bodies])
    f90 = frames.get("static-seq-90")
    y_end = eq.y + (float(f90["heave"].iloc[-1]) if f90 is not None else 0.0)
    spread = poses(m, (0.0, y_end, eq.theta), qs)
    h_stowed, u_stowed = exposed(world_hulls(m, stowed))
    h_spread, u_spread = exposed(world_hulls(m, spread))
    # the spread waterline breadth: the hulls crossing y = 0
    breadth = sum(np.ptp(h[:, 0]) for h in world_hulls(m, spread)
                  if h[:, 1].min() < 0.0 < h[:, 1].max())
    # deck 4 upright (joint 3 at −90°, joint 4 not yet): its exposed area and the height of
    # its centroid above joint 3 (the arm of a horizontal force)
    i4 = m.index_of("deck4") if "deck4" in m.names else m.n - 1
    i3 = m.bodies[i4].parent
    qu = np.zeros(m.n)
    qu[i3] = -np.pi / 2
    up = poses(m, (0.0, eq.y, eq.theta), qu)
    h4 = world_hulls(m, up)[[j for j, b in enumerate(m.bodies) if b.hull is not None].index(i4)]
    arm4 = float(h4[:, 1].mean() - up[i3][0][1])
    area4 = float(np.ptp(h4[:, 1]) * m.bodies[i4].length)
    return {"T_roll": float(T_roll), "I_G": float(I_G), "GM": float(eq.GM),
            "h_stowed": h_stowed, "u_stowed": u_stowed, "h_spread": h_spread,
            "u_spread": u_spread, "breadth": float(breadth), "arm4": arm4, "area4": area4,
            "mass": float(D), "rho_air": env.rho_air, "rho_water": env.rho_water,
            "g": env.g, "length": LENGTH}


def pressure(v: float, rho_air: float) -> float:
    """The wind pressure of the loads (Pa; ``hmm_core.loads.common.WIND_PRESSURE``)."""
    from hmm_core.loads.common import WIND_PRESSURE

    return WIND_PRESSURE * rho_air * v * abs(v)


# --------------------------------------------------------------------------- diagnoses

def _f(v, d=3) -> str:
    return f"{v:.{d}g}" if isinstance(v, float) else str(v)


def _ours(ex, reading, item):
    r = ex.reading_rows.get(reading, {}).get(item)
    return (r["ours"], r["held"]) if r else ("—", "—")


def _readings_text(ex, item, names=None) -> str:
    parts = []
    for r in READINGS:
        if names is not None and r.name not in names:
            continue
        v, h = _ours(ex, r.name, item)
        parts.append(f"'{r.title}' {_f(v)} ({h})")
    return "; ".join(parts)


def _band_range(values):
    v = [x for x in values if isinstance(x, float) and np.isfinite(x)]
    return (min(v), max(v)) if v else None


def _table3(ex, row):
    F = ex.frames
    from hmm_core.problem.scenario import BEAUFORT

    cells = [(T, b) for T in paper.WIND_T for b in (2, 4, 6)]
    ours = {c: float(F[f"wind-T{c[0]}-bf{c[1]}"]["sway"].iloc[-1]) for c in cells}
    ratio = np.array([ours[c] / paper.TABLE3[c[0]][c[1]] for c in cells])
    e = ex.est

    def area(s, T, b):     # the effective pressure area of s = F t² / (2 M), m²
        return 2.0 * s * e["mass"] / (pressure(BEAUFORT[b], e["rho_air"]) * T ** 2)
    a_paper = np.mean([area(paper.TABLE3[T][b], T, b) for T, b in cells])
    a_ours = np.mean([area(ours[c], *c) for c in cells])
    v, h = _ours(ex, "area-per-metre", row["item"])
    dev = max(abs(_ours(ex, "area-per-metre", f"Table 3: sway at end of spreading, T={c[0]}s, "
                                              f"Beaufort {c[1]}")[0] / paper.TABLE3[c[0]][c[1]]
                  - 1.0) for c in cells)
    vs, hs = _ours(ex, "shielding", row["item"])
    text = (f"The wind force is {row['ours'] / row['paper']:.1f} × the paper's here and "
            f"{ratio.mean():.1f} × on average over the 9 cells ({ratio.min():.1f}–"
            f"{ratio.max():.1f}), while L = {LENGTH:g} m: the effective wind area each table "
            f"implies (A = 2 s M / (P T²)) is {a_paper:.2f} m² for the paper and "
            f"{a_ours:.1f} m² for ours ({a_ours / a_paper:.1f} ×). Reading 'A per metre' "
            f"(the force ÷ L): {_f(v)} m, {h}; under it all 9 cells are within "
            f"{100 * dev:.0f} % of the paper's. Reading 'silhouette' (hulls upwind shielding "
            f"those downwind; spread, the exposed heights sum to {e['h_spread']:.2f} m, their "
            f"union is {e['u_spread']:.2f} m): {_f(vs)} m, {hs}: a factor that changes during "
            "spreading, not a constant ≈ 13.")
    return text, h == "held"


def _needed_force(ex, item, torque):
    e = ex.est
    windless = float(ex.frames["static-seq-60"][torque].min())
    paper_v = paper.TABLE4[60][(torque, "min")]
    dM = abs(paper_v - windless)                           # kN·m
    F = dM / e["arm4"]                                     # kN
    P = F * 1e3 / e["area4"]
    v = np.sqrt(P / pressure(1.0, e["rho_air"]))              # P = pressure(v) at v = 1 · v²
    return windless, dM, F, v


def _table4(ex, row):
    item = row["item"]
    torque = "M3" if "M3" in item else "M4"
    tried = _readings_text(ex, item, ["pulse-mean", "area-per-metre", "area-per-metre+pulse-mean"])
    worst = {k: min(float(f[torque].min()) for f in v) for k, v in ex.seeds.items() if v}
    windless, dM, F, v = _needed_force(ex, item, torque)
    e = ex.est
    text = (f"Unexplained. Readings: {tried}. Over {SEEDS} seeds of the pulse wind the most "
            f"negative {torque} is {worst.get('default', float('nan')):.1f} kN·m (zero-mean) "
            f"and {worst.get('pulse-mean', float('nan')):.1f} kN·m (23.6 m/s mean). The "
            f"paper's minimum is {dM:.0f} kN·m beyond our windless {windless:.1f}: a "
            f"horizontal force of {F:.0f} kN on deck 4 (its centroid {e['arm4']:.2f} m above "
            f"joint 3 when upright, exposed area {e['area4']:.1f} m²), i.e. by Eq. 27–28 a "
            f"wind of {v:.0f} m/s on it, far beyond the gusts (σ = "
            f"{np.sqrt(6 * 0.03) * PULSE_MEAN:.1f} m/s).")
    ok = any(_ours(ex, r.name, item)[1] == "held" for r in READINGS)
    return text, ok


def _doubling(ex, row):
    item = row["item"]
    torque = "M3" if "M3" in item else "M4"
    b = float(ex.frames["static-seq-60"][torque].abs().max())
    ratios = {k: max(float(f[torque].abs().max()) for f in v) / b
              for k, v in ex.seeds.items() if v}
    windless, dM, F, v = _needed_force(ex, item, torque)
    text = (f"Unexplained: the same cause as Table 4's T=60s minima. Readings: "
            f"{_readings_text(ex, item, ['pulse-mean', 'area-per-metre+pulse-mean'])}; the "
            f"largest ratio over {SEEDS} seeds is {ratios.get('default', float('nan')):.2f} "
            f"(zero-mean) and {ratios.get('pulse-mean', float('nan')):.2f} (23.6 m/s mean). "
            f"Doubling {torque} needs about {F:.0f} kN of horizontal force on deck 4 ({v:.0f} "
            "m/s by Eq. 27–28).")
    ok = any(_ours(ex, r.name, item)[1] == "held" for r in READINGS)
    return text, ok


def _wind_heave(ex, row):
    e = ex.est
    windless = float(ex.frames["static-seq-60"]["heave"].max())
    dh_ours = row["ours"] - windless
    dh_paper = row["paper"] - 0.15                # "about 0.15 m under no wind loads"
    Fv = e["rho_water"] * e["g"] * e["length"] * e["breadth"] * dh_paper
    from hmm_core.problem.scenario import BEAUFORT

    Fh = pressure(BEAUFORT[6], e["rho_air"]) * e["length"] * e["h_spread"]
    text = (f"Unexplained. Our wind adds {dh_ours * 100:.1f} cm to the windless heave peak "
            f"({windless:.3f} m); the paper's adds {dh_paper * 100:.0f} cm to 'about 0.15 m'. "
            f"Readings: {_readings_text(ex, row['item'], ['area-per-metre', 'p-0.625v2'])}. "
            f"Lifting the spread base by {dh_paper * 100:.0f} cm takes a vertical force of "
            f"ρ g L B Δh = {Fv / 1e3:.0f} kN ({100 * Fv / (e['mass'] * e['g']):.0f} % of the "
            f"weight; B = {e['breadth']:.1f} m of waterline), while Eq. 27–28 give a "
            f"horizontal {Fh / 1e3:.1f} kN at Beaufort 6 (÷ 13 per metre): no reading of "
            "them lifts the base.")
    izz = ex.readings.get("inertia-Izz")
    if izz is not None:
        v, h = _ours(ex, "inertia-Izz", row["item"])
        w = float(izz["static-seq-60"]["heave"].max())
        text += (f" Reading 'I = Izz' gives {_f(v)} m ({h}), but its windless peak is {w:.3f} "
                 f"m: its wind adds {100 * (v - w):.1f} cm, the rest is its own overshoot.")
    return text, False


def _static_parts(row):
    form = "seq" if "sequential" in row["item"] else "sync"
    T = int(row["item"].split("T=")[1].split("s")[0])
    return form, T, "max" if row["item"].endswith("max") else "min"


def _damped(ex, form, T, kind):
    out = []
    for (which, k), F in ex.damping.items():
        f = F.get(f"static-{form}-{T}")
        if f is None:
            continue
        h = float(f["heave"].max() if kind == "max" else f["heave"].min())
        o = float(f["heave"].min() if kind == "max" else f["heave"].max())
        out.append((which, k, h, o))
    return out


def _static_heave(ex, row):
    form, T, kind = _static_parts(row)
    F = ex.frames
    band = ex.band.get(row["item"], [])
    p = paper.STATIC[form]["heave"]
    qs = {t: float(F[f"static-{form}-{t}"]["heave"].max()) for t in paper.STATIC_T}
    pp = p[T][0 if kind == "max" else 1]
    other = p[T][1 if kind == "max" else 0]
    peak = max(abs(x) for x in p[T])
    tol = lambda x, ref: paper.held_number(ref, x, True, paper.CURVE_REL * peak)  # noqa: E731
    tried = _damped(ex, form, T, kind)
    fits = [(w, k, h, o) for w, k, h, o in tried if tol(h, pp) and tol(o, other)]
    sens = ", ".join(f"{w} × {k:g}: {h:.4f} (other extreme {o:.3f})" for w, k, h, o in tried)
    bem = ex.bem_rows.get(row["item"])
    bem_text = f" With BEM added mass and radiation: {_f(bem['ours'])} m." if bem else ""
    if kind == "max":
        dyn_o = qs[T] - qs[90]
        dyn_p = pp - p[90][0]
        head = (f"Dynamic overshoot: ours {qs[T]:.3f} m = the quasi-static {qs[90]:.3f} m "
                f"(T = 90 s, the paper's {p[90][0]:.3f}) + {dyn_o:.3f} m; the paper's overshoot "
                f"is {dyn_p:.3f} m, {dyn_o / dyn_p:.1f} × smaller. ")
    else:
        head = (f"Quasi-static: at T = {T} s inertia is negligible (our heave maxima at 60 and "
                f"90 s: {qs[60]:.3f}, {qs[90]:.3f} m), so the paper's dip of {pp:.3f} m is a "
                f"sinking of its base below the start during spreading that ours "
                f"({row['ours']:.2g} m) does not have"
                + (f", nor any of the {ex.band_n} band models ({_band_range(band)[0]:.2g} … "
                   f"{_band_range(band)[1]:.2g} m). " if _band_range(band) else ". "))
    hi = max(r.hi for r in BAND if "damping" in r.name)
    if fits:
        w, k, h, o = fits[0]
        return (head + f"Explained by damping: with {w} × {k:g} (beyond the band's × {hi:g}) "
                f"both extremes hold ({h:.3f}, {o:.3f} m): the paper's dynamic fluid force "
                f"damps more than our hull coefficients. Tried: {sens}.{bem_text}"), True
    if kind == "min":
        v = [h for _, _, h, _ in tried]
        return (head + f"Unexplained: damping × {min(DAMPING_FACTORS):g} … "
                f"{max(DAMPING_FACTORS):g} in heave or roll leaves it at {min(v):.2g} … "
                f"{max(v):.2g} m.{bem_text}"), False
    return (head + f"Unexplained: no damping factor fits this extreme and the other one "
            f"(paper {other:.3f}) together — {sens}.{bem_text}"), False


def _roll_T(ex, row):
    form = "seq" if "sequential" in row["item"] else "sync"
    r = [abs(paper._peak(ex.frames[f"static-{form}-{T}"], "roll")) for T in paper.STATIC_T]
    holds = []
    for (which, k), F in sorted(ex.damping.items()):
        rr = [abs(paper._peak(F[f"static-{form}-{T}"], "roll")) for T in paper.STATIC_T]
        if rr[-1] >= 0.95 * rr[0]:
            holds.append(f"{which} × {k:g} ({', '.join(f'{x:.1f}' for x in rr)}°)")
    text = (f"Dynamic overshoot of fast spreading: |roll| {r[0]:.1f}° at T = 15 s against the "
            f"quasi-static {r[-1]:.1f}° at 90 s (the paper: about 30° at every T, no "
            "overshoot). ")
    if holds:
        hi = max(r.hi for r in BAND if "damping" in r.name)
        return text + ("Explained by damping: the test holds with " + "; ".join(holds[:2])
                       + f" (beyond the band's × {hi:g}): the paper's roll is more heavily "
                       "damped than our hull coefficients make it."), True
    return text + "Unexplained: no damping factor tried removes the overshoot.", False


def _wave_parts(ex):
    F = ex.frames
    w = {}
    for T in paper.WAVE_T:
        s = F[f"static-seq-{T}"]["roll"].to_numpy()
        for tau in paper.WAVE_TAU:
            for H in paper.WAVE_H:
                x = F[f"waves-T{T}-tau{tau}-H{H}"]["roll"].to_numpy()
                w[(T, tau, H)] = float(np.max(np.abs(x - s)))
    return w


def _shared_text(ex) -> str:
    """What the reading ``eq25-shared`` changed in the wave cases (roll and joint torques)."""
    R = ex.readings.get("eq25-shared")
    if not R:
        return ""
    keys = [k for k in ex.frames if k.startswith("waves-") and k in R]
    droll = max(float(np.max(np.abs(R[k]["roll"].to_numpy() - ex.frames[k]["roll"].to_numpy())))
                for k in keys)
    dm = max(float(np.max(np.abs(R[k][c].to_numpy() - ex.frames[k][c].to_numpy())))
             for k in keys for c in ("M2", "M3", "M4"))            # kN·m
    return (f" Reading 'Φ_FWA_i on every body' (Eq. 25's torque shared by mass): over the "
            f"{len(keys)} wave cases the roll changes by at most {droll:.1e}° and the joint "
            f"torques by up to {dm:.1f} kN·m, so no roll item can change with it.")


def _tau(ex, row):
    w = _wave_parts(ex)
    e = ex.est
    r = np.mean([w[(T, 5, H)] / w[(T, 3, H)] for T in paper.WAVE_T for H in paper.WAVE_H])
    parts = "; ".join(f"T = {T} s: " + ", ".join(f"{w[(T, tau, '1.0')]:.1f}"
                                                  for tau in paper.WAVE_TAU)
                      for T in paper.WAVE_T)
    ok = e["T_roll"] > max(paper.WAVE_TAU) * 0.9 and r > 1.5 * (3 / 5) ** 2
    text = (f"Resonance, not excitation: the waves' part of the roll (max |roll − roll in "
            f"still water|) at H = 1 m is {parts}° for τ = 3, 4, 5 s. Eq. 25's torque falls as "
            f"1/τ² (× {(3 / 5) ** 2:.2f} from 3 to 5 s), but the response at 5 s is "
            f"{r:.2f} × the one at 3 s on average: the stowed system's free roll period "
            f"2π√(I/(D g GM)) = {e['T_roll']:.1f} s (I = {e['I_G'] / 1e3:.1f} t·m², GM = "
            f"{e['GM']:.3f} m) is above the wave periods, so the response is "
            "inertia-controlled (∝ α0 τ², nearly the same for every τ) and the still-water "
            "peak decides. The paper's ordering needs a response that follows the excitation."
            + _shared_text(ex))
    return text, ok


def _slow_fast(ex, row):
    w = _wave_parts(ex)
    F = ex.frames
    s15 = abs(paper._peak(F["static-seq-15"], "roll"))
    s60 = abs(paper._peak(F["static-seq-60"], "roll"))
    n = sum(w[(60, tau, H)] > w[(15, tau, H)] for tau in paper.WAVE_TAU for H in paper.WAVE_H)
    N = len(paper.WAVE_TAU) * len(paper.WAVE_H)
    gap = max(w[(60, tau, H)] - w[(15, tau, H)] for tau in paper.WAVE_TAU for H in paper.WAVE_H)
    text = (f"The fast spreading's own overshoot: in still water |roll| peaks at {s15:.1f}° "
            f"(T = 15 s) and {s60:.1f}° (60 s). The waves' part of the roll is larger for slow "
            f"spreading in {n} of {N} cases (as the paper says), by at most {gap:.1f}°, but the "
            f"peak of the sum keeps the {s15 - s60:.1f}° still-water difference (the paper "
            "has none: about 30° at every T)." + _shared_text(ex))
    return text, n * 2 >= N and s15 > s60


def _grows_H(ex, row):
    T = int(row["item"].split("T=")[1].split("s")[0])
    tau = int(row["item"].split("tau=")[1].split("s")[0])
    w = _wave_parts(ex)
    seq = [w[(T, tau, H)] for H in paper.WAVE_H]
    mono = all(a <= b for a, b in zip(seq, seq[1:]))
    s = ex.frames[f"static-seq-{T}"]["roll"].to_numpy()
    i = int(np.argmax(np.abs(s)))
    at = [float(ex.frames[f"waves-T{T}-tau{tau}-H{H}"]["roll"].to_numpy()[i] - s[i])
          for H in paper.WAVE_H]
    against = [H for H, a in zip(paper.WAVE_H, at) if a * s[i] < 0]
    text = (f"Phase, not size: the waves' part of the roll (max |roll − roll in still water|) "
            f"grows with H ({', '.join(f'{x:.1f}' for x in seq)}°), but at the instant of the "
            f"still-water peak ({s[i]:.1f}°) it is {', '.join(f'{x:+.1f}' for x in at)}°: "
            + (f"against the peak for H = {', '.join(against)} m, so the peak of the sum dips "
               "before it grows." if against else "never against the peak.") + _shared_text(ex))
    return text, mono and bool(against)


DIAGNOSES = (
    (lambda i: i.startswith("Table 3") and "Beaufort 0" not in i, _table3),
    (lambda i: i.startswith("Table 4"), _table4),
    (lambda i: "about twice the windless" in i, _doubling),
    (lambda i: i == "mean wind T=60s Beaufort 6: heave peak", _wind_heave),
    (lambda i: i.startswith("static") and (": heave max" in i or ": heave min" in i),
     _static_heave),
    (lambda i: "roll peak does not decrease" in i, _roll_T),
    (lambda i: "under tau=5s below tau=3s" in i, _tau),
    (lambda i: "slow spreading" in i, _slow_fast),
    (lambda i: "roll peak grows with wave height" in i, _grows_H),
)


def _generic(ex, row):
    return ("Unexplained: no experiment targets this item; readings: "
            + _readings_text(ex, row["item"]) + "."), False


def band_text(row, values, n) -> tuple[str, bool]:
    """The band column and whether the paper's value is inside it."""
    if not values:
        return "", False
    if row.get("compared") == "test":
        k = sum(v == "held" for v in values)
        return f"holds in {k} of {len(values)}", k > 0
    rng = _band_range(values)
    if rng is None:
        return "", False
    lo, hi = rng
    p = row["paper"]
    if row.get("compared") == "magnitude":
        inside = min(abs(lo), abs(hi)) <= abs(p) <= max(abs(lo), abs(hi)) or lo <= 0 <= hi
    else:
        inside = lo <= p <= hi
    return f"{lo:.4g} … {hi:.4g}", bool(inside)


def diagnose(rows, ex: Experiments) -> list[dict]:
    """``rows`` with ``band``, ``status``, ``diagnosis`` and a pair of columns per reading
    (``ours [name]``, ``held [name]``)."""
    out = []
    for r in rows:
        r = dict(r)
        for rd in READINGS:
            v, h = _ours(ex, rd.name, r["item"])
            r[f"ours [{rd.name}]"] = v
            r[f"held [{rd.name}]"] = h
        text, inside = band_text(r, ex.band.get(r["item"]), ex.band_n)
        r["band"] = text
        if r["held"] == "held":
            r["status"], r["diagnosis"] = "held", ""
        elif r["held"] == paper.NOT_RUN:
            r["status"], r["diagnosis"] = "", ""
        else:
            fn = next((f for match, f in DIAGNOSES if match(r["item"])), _generic)
            try:
                text, ok = fn(ex, r)
            except Exception as exc:  # noqa: BLE001 - a missing experiment is said, not fatal
                text, ok = (f"Unexplained: the experiment could not run ({type(exc).__name__}: "
                            f"{exc}).", False)
            r["diagnosis"] = text
            r["status"] = "held in band" if inside else ("explained" if ok else "unexplained")
        out.append(r)
    return out


def reading_columns() -> list[str]:
    return [c for rd in READINGS for c in (f"ours [{rd.name}]", f"held [{rd.name}]")]


def score(rows) -> dict:
    """``{status: count}`` over the rows (every status, zeros included)."""
    out = {s: 0 for s in STATUSES}
    for r in rows:
        if r.get("status") in out:
            out[r["status"]] += 1
    return out


def score_text(rows) -> str:
    s = score(rows)
    n = sum(s.values())
    return (f"reproduction score over {n} items: {s['held']} held, {s['held in band']} held in "
            f"band, {s['explained']} explained, {s['unexplained']} unexplained")


def readings_held(rows) -> list[str]:
    """Per reading: how many items hold under it (the default's count beside)."""
    base = sum(r["held"] == "held" for r in rows)
    out = []
    for rd in READINGS:
        k = sum(r.get(f"held [{rd.name}]") == "held" for r in rows)
        out.append(f"{rd.title} ({rd.name}): {k} of {len(rows)} items held (default: {base}). "
                   + rd.text)
    return out


def band_sources() -> list[str]:
    return [f"{r.name}: {r.lo:g} … {r.hi:g} {r.unit}{' (log-uniform)' if r.log else ''} — "
            f"{r.source}" for r in BAND]


def not_implemented_text(ex: Experiments) -> list[str]:
    """The readings that are not an option of their own, each with where it is run."""
    return [NOT_IMPLEMENTED["shen"]]


def notes(rows, ex: Experiments) -> dict:
    """What the table's text says about the diagnosis: the score, the readings with their
    counts, the band's ranges, the readings not implemented (the report and the .md)."""
    return {"score": score_text(rows),
            "readings": readings_held(rows),
            "band": (f"Band: {ex.band_n} variants of the paper's model (a Latin hypercube, seed "
                     "0) over these ranges, each running every case on engine hmm; the band "
                     "column is the min … max of our value over them (a conclusion: in how "
                     "many it holds). An item holds in band when the paper's value lies "
                     "inside (a conclusion: when it holds in at least one variant). Not swept: "
                     "what Tables 1–2 give (B, H, L, masses, inertias, the base's COM height "
                     "h = 0.491 m)." if ex.band_n else "Band: not run (--band 0)."),
            "band_ranges": band_sources() if ex.band_n else [],
            "not_implemented": not_implemented_text(ex)}
