"""The spread bay in the time domain against the coupled frequency domain (docs/hydro.md,
"Several hulls in the time domain").

The bay held spread (``start = "spread"``) is one rigid body with three wet hulls. Its linear
frequency-domain model, from the multi-hull database alone (A(ω), B(ω), F(ω) of every hull
and every coupling, not the time domain's fit):

* the motion ``X`` of the base frame origin O (sway, heave, roll):
  ``[−ω² (M_O + A_O) − iω (B_O + B_v) + C_O] X = F_O a``, ``A_O = Σ_kl T_kᵀ A_kl T_l`` (T_k the
  rigid map from O's velocities to hull k's reference point's), ``F_O = Σ_k T_kᵀ F_k``, M_O the
  bodies' rigid mass, C_O our exact hydrostatics' stiffness at the spread pose (central
  differences), B_v the model's linear hull damping;
* every hull's motion ``T_k X``;
* the joint torques from the subtree beyond each joint as a free body about its hinge O_j:
  ``τ_j = Σ_b [r_b × m_b a_b + I_b α] − (K_j X − iω D_j X + Σ_{k beyond j} arm_k (F_k a + (ω²
  A_kl + iω B_kl) T_l X))``, K_j and D_j the hinge moment of the subtree's static loads
  (gravity, buoyancy) and hull damping per unit displacement and velocity (central
  differences of our own loads), ``arm_k`` the moment about O_j of a force at P_k.

The result rows' sway and heave are the base COM's (``T_com X``), roll the base angle's.
The time domain: engine ``hmm`` from rest at the floating equilibrium in regular BEM waves of
small height, the first harmonic fitted over the last whole periods (``fit_sinusoid`` of
``hydro_timedomain``, sway with a drifting mean). The error is ``|TD − FD| / max(|FD|,
floor)``, floor 1 % of the quantity's largest FD amplitude over the periods.

    python validation/hydro_multi_timedomain.py models/paper_4body_spread_bem.toml
        [--periods 3,4,5,6,8,10,12] [--height 0.05] [--report docs/hydro] [--quiet]

writes ``report-<model file's stem>-td.md``.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

DEFAULT_PERIODS = (3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 12.0)
DEFAULT_HEIGHT = 0.05
QUANTITIES = ("sway", "heave", "roll")


def held_system(model, period: float | None, height: float, t_end: float, dt: float = 0.005,
                waves_on: bool = True):
    from hmm_core import System
    from hmm_core.problem.scenario import load_scenario_data

    data = {"name": f"spread-rao-{period}", "t_end": t_end, "dt": dt, "output_dt": dt * 4,
            "start": "spread"}
    if waves_on:
        data["waves"] = {"height": height, "period": period, "excitation": "bem"}
    return System(model, load_scenario_data(data, model, data["name"]))


class FrequencyModel:
    """The held bay's linear model about its base origin O (module docstring)."""

    def __init__(self, model, step: float = 1e-6):
        from hmm_core.hydrodynamics.database import load_multi, transform_matrix
        from hmm_core.loads.common import BodyStates, LoadSwitches, Loads
        from hmm_core.loads.hydrostatics import static_states

        rest = held_system(model, None, 0.0, 1.0, waves_on=False)
        self.model = model
        self.db = load_multi(model.hydrodynamics.database)
        self.q = rest.scenario.schedule(0.0)[0]
        eq = rest.equilibrium
        self.pose = np.array([0.0, eq.y, eq.theta])
        s0 = static_states(model, self.pose, self.q)
        self.O = s0.origin[0].copy()
        T = transform_matrix
        self.T_hull = [T(p, self.O) for p in self.db.references]
        self.T_com = T(s0.com[0], self.O)
        #: each hull's reference point relative to the base COM at rest (world, m): the
        #: time domain's hull motions from the base's (the bay is rigid)
        self.hull_arms = np.asarray(self.db.references, dtype=float) - s0.com[0]
        self.hull_body = np.asarray(rest.hydro.hulls)
        M = np.zeros((3, 3))
        for b in model.bodies:
            Tb = T(s0.com[b.index], self.O)
            M += Tb.T @ np.diag([b.mass, b.mass, b.inertia]) @ Tb
        self.M = M
        self.subtrees = [model.subtree(j) for j in range(1, model.n)]
        static = Loads(model, switches=LoadSwitches(damping=False, waves=False, wind=False))
        damp = Loads(model, switches=LoadSwitches(gravity=False, hydrostatics=False,
                                                  damping=True, waves=False, wind=False))

        def moments(loads, states):
            """Base generalized force about O, and each joint's hinge moment of its subtree."""
            f, tq = loads.evaluate(0.0, states)
            o = states.origin
            gen = np.array([f[:, 0].sum(), f[:, 1].sum(), float(np.sum(
                tq + (states.com[:, 0] - o[0, 0]) * f[:, 1]
                - (states.com[:, 1] - o[0, 1]) * f[:, 0]))])
            joint = np.array([sum(tq[b] + (states.com[b, 0] - o[j, 0]) * f[b, 1]
                                  - (states.com[b, 1] - o[j, 1]) * f[b, 0] for b in sub)
                              for j, sub in zip(range(1, model.n), self.subtrees)])
            return gen, joint

        def displaced(u):
            return static_states(model, self.pose + u, self.q)

        C = np.zeros((3, 3))
        K = np.zeros((model.n - 1, 3))
        D = np.zeros((model.n - 1, 3))
        Bv = np.zeros((3, 3))
        for c in range(3):
            e = np.zeros(3)
            e[c] = step
            gp, jp = moments(static, displaced(e))
            gm, jm = moments(static, displaced(-e))
            C[:, c] = -(gp - gm) / (2 * step)
            K[:, c] = (jp - jm) / (2 * step)
            v = np.zeros(3)
            v[c] = 1.0
            com_vel = np.array([(T(s0.com[b.index], self.O) @ v)[:2] for b in model.bodies])
            st = BodyStates(s0.origin, s0.angle, s0.com, com_vel, np.full(model.n, v[2]))
            gd, jd = moments(damp, st)
            Bv[:, c] = -gd
            D[:, c] = jd
        self.C, self.K, self.D, self.Bv = 0.5 * (C + C.T), K, D, Bv
        self.s0 = s0

    def collapse(self, X):
        """``Σ_kl T_kᵀ X_kl T_l`` of a (…, 3N, 3N) array."""
        N = len(self.T_hull)
        out = np.zeros(X.shape[:-2] + (3, 3), dtype=X.dtype)
        for k in range(N):
            for m in range(N):
                out += self.T_hull[k].T @ X[..., 3 * k:3 * k + 3, 3 * m:3 * m + 3] @ self.T_hull[m]
        return out

    def response(self, omega: float, a: float, fit=None) -> dict:
        """``{"X": (3,), "hulls": (N, 3), "torques": (n − 1,)}`` complex amplitudes (m, rad,
        N·m) in a regular wave of amplitude ``a`` at ``omega``; ``fit``: a radiation state
        space whose A(ω), B(ω) replace the database's (``A∞ + A_shift − Im K̂/ω``, ``Re K̂``:
        the time domain's own radiation, to tell the fit's share of a difference from the
        rest)."""
        A, B, F = _interp(self.db, omega)
        A = 0.5 * (A + A.T)
        B = 0.5 * (B + B.T)
        if fit is not None:
            Kh = fit.frequency_response([omega])[0]
            A = (0.5 * (self.db.A_inf + self.db.A_inf.T) + _shift(fit, len(A))
                 - Kh.imag / omega)
            B = Kh.real
        FO = sum(self.T_hull[k].T @ F[3 * k:3 * k + 3] for k in range(len(self.T_hull))) * a
        Z = -omega ** 2 * (self.M + self.collapse(A)) - 1j * omega * (self.collapse(B)
                                                                      + self.Bv) + self.C
        X = np.linalg.solve(Z, FO)
        hulls = np.array([Tk @ X for Tk in self.T_hull])
        # joint torques: the subtree as a free body about its hinge
        s0, model = self.s0, self.model
        from hmm_core.hydrodynamics.database import transform_matrix as T
        tau = np.zeros(model.n - 1, dtype=complex)
        hyd = np.array([F[3 * k:3 * k + 3] * a for k in range(len(self.T_hull))], dtype=complex)
        for k in range(len(self.T_hull)):
            for m in range(len(self.T_hull)):
                blk = np.s_[3 * k:3 * k + 3, 3 * m:3 * m + 3]
                hyd[k] += (omega ** 2 * A[blk] + 1j * omega * B[blk]) @ (self.T_hull[m] @ X)
        for j, sub in zip(range(1, model.n), self.subtrees):
            o = s0.origin[j]
            inertial = 0.0
            for b in sub:
                body = model.bodies[b]
                acc = -omega ** 2 * (T(s0.com[b], self.O) @ X)
                r = s0.com[b] - o
                inertial += body.mass * (r[0] * acc[1] - r[1] * acc[0]) + body.inertia * acc[2]
            ext = self.K[j - 1] @ X + self.D[j - 1] @ (-1j * omega * X)
            for k, bk in enumerate(self.hull_body):
                if bk in sub:
                    p = self.db.references[k]
                    fx, fy, mz = hyd[k]
                    ext += mz + (p[0] - o[0]) * fy - (p[1] - o[1]) * fx
            tau[j - 1] = inertial - ext
        return {"X": X, "hulls": hulls, "torques": tau}


def _shift(fit, d: int) -> np.ndarray:
    """A fit's shift of A∞ (``RadiationStateSpace.A_shift``; zeros when it has none)."""
    return np.zeros((d, d)) if fit.A_shift is None else fit.A_shift


def natural_periods(fd: FrequencyModel) -> dict:
    """The held bay's undamped natural periods in heave and roll (s): ``C v = ω² (M_O +
    A_O(ω)) v`` with A_O at each mode's own frequency (fixed point on ω; sway has no
    stiffness). A mode is named by the dof its shape moves most (heave: y, roll: θ scaled by
    the half beam, 4.95 m)."""
    out = {}
    for dof, name in ((1, "heave"), (2, "roll")):
        w = 1.0
        for _ in range(60):
            A, _, _ = _interp(fd.db, float(np.clip(w, fd.db.omega[0], fd.db.omega[-1])))
            Mt = fd.M + fd.collapse(0.5 * (A + A.T))
            lam, V = np.linalg.eig(np.linalg.solve(Mt, fd.C))
            lam, V = lam.real, V.real
            ok = lam > 1e-9
            weight = np.abs(V) * np.array([[1.0], [1.0], [4.95]])
            k = [i for i in np.argsort(-weight[dof]) if ok[i]][0]
            w_new = math.sqrt(lam[k])
            if abs(w_new - w) < 1e-10:
                break
            w = w_new
        out[name] = 2.0 * math.pi / w
    return out


def collapsed(fd: FrequencyModel):
    """The held bay's coefficients about its base origin as one rigid body's database
    (``hmm_core.hydrodynamics.database.HydroDatabase``): ``A_O(ω)``, ``B_O(ω)``, ``F_O(ω)``."""
    from hmm_core.hydrodynamics.database import HydroDatabase

    db = fd.db
    A = fd.collapse(0.5 * (db.A + np.transpose(db.A, (0, 2, 1))))
    B = fd.collapse(0.5 * (db.B + np.transpose(db.B, (0, 2, 1))))
    F = sum(db.F[:, 3 * k:3 * k + 3] @ fd.T_hull[k] for k in range(len(fd.T_hull)))
    env = fd.model.environment
    return HydroDatabase(omega=db.omega, A=A, B=B, F=F, F_FK=F * 0, F_diff=F * 0,
                         A_inf=fd.collapse(0.5 * (db.A_inf + db.A_inf.T)), C=fd.C,
                         reference=fd.O.copy(), system_com=fd.O.copy(),
                         total_mass=fd.model.total_mass, rho=env.rho_water, g=env.g,
                         water_depth=math.inf, wave_direction=math.pi / 2, draft=math.nan,
                         mesh_size=db.mesh_size, length=math.nan, source=db.source)


def decay_case(model, dof: str, offset: float, t_end: float = 40.0, dt: float = 0.005,
               fd: FrequencyModel | None = None) -> dict:
    """A free decay of the held bay from rest, ``offset`` m of heave or rad of roll of the
    base origin, no waves, in the time domain (engine hmm) and in the coupled frequency
    domain (``hydro_timedomain.fd_free_decay`` on the collapsed coefficients): each one's
    damped period and damping ratio (``hydro_timedomain.decay_analysis``)."""
    from types import SimpleNamespace

    from engines import simulate
    from validation.hydro_timedomain import decay_analysis, fd_free_decay

    system = held_system(model, None, 0.0, t_end, dt, waves_on=False)
    y0 = system.initial_base_state.copy()
    k = 1 if dof == "heave" else 2
    y0[k] += offset
    df = simulate(system, "hmm", initial_state=np.concatenate((y0, np.zeros(
        system.loads.aux_size))))
    t = df["t"].to_numpy()
    x = df["heave"].to_numpy() if dof == "heave" else np.radians(df["roll"].to_numpy())
    x = x - x[-int(len(x) / 10):].mean()              # about the final mean (second order)
    fd = FrequencyModel(model) if fd is None else fd
    x0 = np.zeros(3)
    x0[k] = offset
    lin = SimpleNamespace(db=collapsed(fd), M=fd.M, C=fd.C, Bv=fd.Bv)
    xf = fd_free_decay(lin, x0, t)[:, k]
    return {"td": decay_analysis(t, x), "fd": decay_analysis(t, xf)}


def _interp(db, w):
    """``(A, B, F)`` of a multi-hull database at ω, linear on its grid."""
    def lin(Y):
        flat = Y.reshape(len(db.omega), -1)
        out = np.array([np.interp(w, db.omega, flat[:, c].real)
                        + (1j * np.interp(w, db.omega, flat[:, c].imag)
                           if np.iscomplexobj(flat) else 0.0) for c in range(flat.shape[1])])
        return out.reshape(Y.shape[1:])
    return lin(db.A), lin(db.B), lin(db.F)


def td_case(model, period: float, height: float, periods_run: int = 40, fit_periods: int = 10,
            dt: float = 0.005, arms=None) -> dict:
    """The time domain's first harmonics (complex, ``exp(−iωt)``): base sway, heave (m) of the
    base COM, roll (rad), and M2 … Mn (N·m); with ``arms`` (N, 2), each hull's reference point
    relative to the base COM at rest, also ``hulls`` (N, 3): each hull's sway, heave, roll (the
    bay held rigid: the point carried by the base's motion, ``R(θ − θ₀) arm``)."""
    from engines import simulate
    from validation.hydro_timedomain import fit_sinusoid

    t_end = periods_run * period
    system = held_system(model, period, height, t_end, dt)
    df = simulate(system, "hmm")
    w = 2.0 * math.pi / period
    t = df["t"].to_numpy()
    keep = t >= t_end - fit_periods * period - 1e-9
    out, res = {}, {}
    series = {"sway": df["sway"].to_numpy(), "heave": df["heave"].to_numpy(),
              "roll": np.radians(df["roll"].to_numpy())}
    for j in range(2, model.n + 1):
        series[f"M{j}"] = df[f"M{j}"].to_numpy() * 1e3
    for q, y in series.items():
        fit = fit_sinusoid(t[keep], y[keep], w, trend=2 if q == "sway" else 0)
        out[q], res[q] = fit["Y"], fit["residual"]              # Re(Y e^{−iωt})
    hulls = None
    if arms is not None:
        dth = series["roll"] - series["roll"][0]          # from rest at the equilibrium
        c, s_ = np.cos(dth), np.sin(dth)
        hulls = np.zeros((len(arms), 3), dtype=complex)
        for k, (ax, ay) in enumerate(np.asarray(arms, dtype=float)):
            xk = series["sway"] + c * ax - s_ * ay
            yk = series["heave"] + s_ * ax + c * ay
            for c3, yy in enumerate((xk, yk, series["roll"])):
                hulls[k, c3] = fit_sinusoid(t[keep], yy[keep], w,
                                            trend=2 if c3 == 0 else 0)["Y"]
    return {"period": period, "td": out, "residual": res, "hulls": hulls}


def run_check(model, periods=DEFAULT_PERIODS, height: float = DEFAULT_HEIGHT,
              progress=None) -> dict:
    from hmm_core.hydrodynamics.cummins import radiation_model

    fd = FrequencyModel(model)
    fit = radiation_model(fd.db, model.hydrodynamics.fit_tolerance)
    rows = []

    def named(r):
        Xc = fd.T_com @ r["X"]                 # the result rows' sway, heave: of the base COM
        f = {"sway": Xc[0], "heave": Xc[1], "roll": r["X"][2]}
        for j in range(2, model.n + 1):
            f[f"M{j}"] = r["torques"][j - 2]
        return f

    for i, T in enumerate(periods):
        w = 2.0 * math.pi / T
        r = fd.response(w, 0.5 * height)
        td = td_case(model, T, height, arms=fd.hull_arms[:, :2])
        rows.append({"period": T, "fd": named(r), "fd_fit": named(fd.response(
            w, 0.5 * height, fit)), "td": td["td"], "residual": td["residual"],
            "hulls": r["hulls"], "hulls_td": td["hulls"]})
        if progress is not None:
            progress(i + 1, len(periods), T)
    natural = natural_periods(fd)
    decays = {}
    for d, off in (("heave", 0.01), ("roll", math.radians(0.2))):
        try:
            decays[d] = decay_case(model, d, off, fd=fd)
        except ValueError as exc:      # too damped to count periods: said in the report
            decays[d] = {"why": str(exc)}
    qs = list(rows[0]["fd"])
    peak = {q: max(abs(r["fd"][q]) for r in rows) for q in qs}
    for r in rows:
        scale = {q: max(abs(r["fd"][q]), 0.01 * peak[q]) for q in qs}
        r["error"] = {q: abs(r["td"][q] - r["fd"][q]) / scale[q] for q in qs}
        # its parts: the radiation fit (FD with the fit's A, B against the database's) and the
        # rest (time stepping, nonlinear hydrostatics and kinematics: TD against that FD)
        r["fit_part"] = {q: abs(r["fd_fit"][q] - r["fd"][q]) / scale[q] for q in qs}
        r["rest_part"] = {q: abs(r["td"][q] - r["fd_fit"][q]) / scale[q] for q in qs}
    # every hull's sway, heave, roll: the same error, floor 1 % of its largest FD amplitude
    hpeak = np.max([np.abs(r["hulls"]) for r in rows], axis=0)
    for r in rows:
        r["hulls_error"] = (np.abs(r["hulls_td"] - r["hulls"])
                            / np.maximum(np.abs(r["hulls"]), 0.01 * hpeak))
    return {"rows": rows, "quantities": qs, "height": height, "fd": fd, "natural": natural,
            "decays": decays, "title": f"The held spread bay of {Path(str(model.source)).name}",
            "A_inf": 0.5 * (fd.db.A_inf + fd.db.A_inf.T),
            "A_shift": _shift(fit, len(fd.db.A_inf)),
            "hulls": [model.bodies[int(b)].name for b in fd.hull_body]}


def section_markdown(check: dict) -> str:
    qs = check["quantities"]
    units = {"sway": ("mm", 1e3), "heave": ("mm", 1e3), "roll": ("deg", 180 / math.pi)}
    lines = [f"# {check['title']}: time domain against the coupled frequency domain", "",
             f"Held spread, regular BEM beam waves of height {check['height']:g} m; engine hmm "
             "from rest, first harmonic of the last 10 of 40 periods; the frequency domain from "
             "the multi-hull database alone (`validation/hydro_multi_timedomain.py`). Amplitudes "
             "per wave: TD / FD, and the error (of the larger of |FD| and 1 % of the "
             "quantity's largest FD amplitude). The last column splits the worst error: "
             "*radiation*, the frequency domain with the time domain's own radiation (the "
             "state-space fit's A(ω), B(ω)) against the database's; *rest*, the time domain "
             "against that frequency domain (time stepping, nonlinear hydrostatics and "
             "kinematics, the coupled added mass and joint torques of the engine).", ""]
    head = ["T (s)"] + [f"{q} ({units.get(q, ('kN·m', 1e-3))[0]})" for q in qs] + ["worst"]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in check["rows"]:
        cells = [f"{r['period']:g}"]
        for q in qs:
            u, s = units.get(q, ("kN·m", 1e-3))
            cells.append(f"{abs(r['td'][q]) * s:.4g} / {abs(r['fd'][q]) * s:.4g} "
                         f"({100 * r['error'][q]:.2f} %)")
        cells.append(f"{100 * max(r['error'].values()):.2f} % (radiation "
                     f"{100 * max(r['fit_part'].values()):.2f} %, rest "
                     f"{100 * max(r['rest_part'].values()):.2f} %)")
        lines.append("| " + " | ".join(cells) + " |")
    worst = max(max(r["error"].values()) for r in check["rows"])
    rest = max(max(r["rest_part"].values()) for r in check["rows"])
    motion = max(r["error"][q] for r in check["rows"] for q in QUANTITIES)
    lines += ["", f"Worst error over every period and quantity: {100 * worst:.2f} % "
              f"(motions {100 * motion:.2f} %); of the time domain against its own "
              f"frequency-domain model: {100 * rest:.3f} %.", ""]
    if check["rows"] and check["rows"][0].get("hulls_error") is not None:
        names = check["hulls"]
        lines += ["## Every hull's motion", "",
                  "Each hull's sway and heave (mm) of its reference point (the database's) and "
                  "roll (deg): TD / FD (error, floor 1 % of the largest FD amplitude). The bay is "
                  "held rigid, so every hull rolls with the base; the time domain's hull motions "
                  "are the base's carried to each point (`td_case`), the frequency domain's "
                  "`T_k X`.", ""]
        head = ["T (s)"] + [f"{nm} {q}" for nm in names for q in ("sway", "heave", "roll")]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        sc = (1e3, 1e3, 180 / math.pi)
        for r in check["rows"]:
            cells = [f"{r['period']:g}"]
            for k in range(len(names)):
                for c in range(3):
                    cells.append(f"{abs(r['hulls_td'][k, c]) * sc[c]:.4g} / "
                                 f"{abs(r['hulls'][k, c]) * sc[c]:.4g} "
                                 f"({100 * r['hulls_error'][k, c]:.2f} %)")
            lines.append("| " + " | ".join(cells) + " |")
        worst_h = max(float(np.max(r["hulls_error"])) for r in check["rows"])
        lines += ["", f"Worst error of a hull's motion: {100 * worst_h:.2f} %.", ""]
    if check.get("A_shift") is not None:
        A0, S = check["A_inf"], check["A_shift"]
        lines += ["## A∞ of the time domain", "",
                  "The database's A∞ (its infinite-frequency solve) plus the shift that makes "
                  "the fit's added mass `A∞ + shift − Im K̂(ω)/ω` the database's A(ω) on its "
                  "grid (the median over the grid, `radiation.added_mass_shift`; docs/hydro.md, "
                  "\"A∞ of the time domain\"): the diagonal, per hull (kg; kg·m² in roll).", "",
                  "| hull | dof | A∞ of the database | shift | shift / A∞ |", "|---|---|---|---|---|"]
        for k, name in enumerate(check["hulls"]):
            for c, dof in enumerate(("sway", "heave", "roll")):
                i = 3 * k + c
                lines.append(f"| {name} | {dof} | {A0[i, i]:.4g} | {S[i, i]:+.4g} | "
                             f"{100 * S[i, i] / A0[i, i]:+.2f} % |")
        lines.append("")
    if check.get("decays"):
        lines += ["## Free decays against the coupled natural periods", "",
                  "From rest, 10 mm of heave or 0.2° of roll of the base origin, no waves: the "
                  "time domain (engine hmm) against the coupled frequency domain's own free "
                  "decay (the step response of `Z(ω)⁻¹` of the collapsed coefficients, "
                  "`hydro_timedomain.fd_free_decay`); the damped period T_d from the zero "
                  "crossings, ζ from the logarithmic decrement. The undamped natural period "
                  "(`C v = ω² (M_O + A_O(ω)) v`, A at the mode's own frequency) for reference: "
                  "the decays are heavily damped, so it is not their period.", "",
                  "| dof | T_d TD (s) | T_d FD (s) | difference | ζ TD | ζ FD | natural "
                  "period (s) |", "|---|---|---|---|---|---|---|"]
        for d, r in check["decays"].items():
            if "why" in r:
                lines.append(f"| {d} | — | — | — | — | — | {check['natural'][d]:.4g} |")
                lines.append(f"|  | ({r['why']}) | | | | | |")
                continue
            a, b = r["td"], r["fd"]
            lines.append(f"| {d} | {a['T_d']:.4g} | {b['T_d']:.4g} | "
                         f"{100 * (a['T_d'] / b['T_d'] - 1):+.2f} % | {a['zeta']:.3f} | "
                         f"{b['zeta']:.3f} | {check['natural'][d]:.4g} |")
        lines.append("")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="validation/hydro_multi_timedomain.py",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("model", help="a model whose [hydrodynamics] names a multi-hull database")
    ap.add_argument("--periods", default=",".join(f"{p:g}" for p in DEFAULT_PERIODS))
    ap.add_argument("--height", type=float, default=DEFAULT_HEIGHT)
    ap.add_argument("--report", default=None,
                    help="folder: write report-<model file's stem>-td.md there")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    from hmm_core.problem.errors import InputError
    from hmm_core.problem.model import load_model

    try:
        model = load_model(args.model)
        if model.hydrodynamics is None:
            raise InputError(args.model, "hydrodynamics", "a [hydrodynamics] table naming a "
                             "multi-hull database")
        periods = [float(p) for p in args.periods.split(",") if p.strip()]
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except ValueError:
        print(f"error: --periods: expected numbers separated by commas, got {args.periods!r}",
              file=sys.stderr)
        return 2
    say = (lambda i, n, T: None) if args.quiet else (
        lambda i, n, T: print(f"[{i}/{n}] T = {T:g} s", file=sys.stderr, flush=True))
    check = run_check(model, periods, args.height, progress=say)
    text = section_markdown(check)
    if args.report:
        out = Path(args.report)
        out.mkdir(parents=True, exist_ok=True)
        name = f"report-{Path(args.model).stem}-td.md"
        (out / name).write_text(text)
        print(f"wrote {out / name}")
    else:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
