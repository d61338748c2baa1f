"""Time domain against the frequency domain: the Cummins model of the base hull checked
against the linear RAO and the natural periods (docs/hydro.md, "Time domain against the
frequency domain").

Usage::

    python validation/hydro_timedomain.py MODEL [--report DIR] [--periods 3,4,...]
                                          [--height H] [--dt DT] [--from-rest T]
                                          [--fit-tolerance F] [--jobs N] [--quiet]

MODEL is a model with a ``[hydrodynamics]`` table (``models/paper_4body_bem.toml``). Two
checks of the stowed system (no spreading: the joints stay at 0), wind off, engine ``hmm``
on the common RK4 (``hmm_core.reference.integrate.simulate``), the model's own hull damping on:

* **RAO**: regular beam waves of height H (``waves.excitation = "bem"``) at each period;
  the steady-state amplitudes of sway, heave and roll of the database's reference point P
  by a least-squares sinusoid at ω over the last periods of the run, against the linear
  RAO ``X(ω) H/2`` (:func:`hmm_core.hydrodynamics.database.rao` with the model's linear damping). Each run
  starts from the steady state of the time-domain model's own linearisation (base state
  and radiation states, :func:`steady_initial_state`), so that only a few periods are
  needed; one run (period ``--from-rest``, 10 s) starts from rest and lasts long enough
  for the transient to die out, to show that the start does not choose the amplitude; one
  run at twice the step shows what the step does.
* **Free decay** in heave and in roll (no waves, an offset of the equilibrium, at rest):
  the damped period from the zero crossings, the damping ratio ζ from the logarithmic
  decrement of the peaks, and the undamped estimate ``T_d sqrt(1 − ζ²)``, against the
  frequency-domain natural periods (:func:`hmm_core.hydrodynamics.database.natural_periods`, A(ω) at the
  mode's own frequency).

With ``--report DIR`` the Markdown section (tables) replaces the time-domain section of
``DIR/report.md`` (or is appended to it; ``validation/hydro.py --report`` writes the rest
of that file and keeps this section when its database is the same) and the figures
``hydro_td_rao.png`` and ``hydro_td_decay.png`` are written beside it.
"""
from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

if __package__ in (None, ""):  # run as a script: make the repository importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from hmm_core.problem.errors import InputError  # noqa: E402

#: the wave periods of the RAO check (s): 3 to 12 s, with 6.5 s next to the roll resonance
DEFAULT_PERIODS = (3.0, 4.0, 5.0, 6.0, 6.5, 8.0, 10.0, 12.0)
#: the period of the run from rest (s) and its length in periods
FROM_REST_PERIOD = 10.0
FROM_REST_PERIODS = 24
#: wave height of the RAO check (m): small, so that the response is linear
DEFAULT_HEIGHT = 0.05
#: integrator step of the command (s; the scenarios' default)
DEFAULT_DT = 0.005
#: rows about every OUTPUT_DT (s; the nearest whole number of steps)
OUTPUT_DT = 0.05
#: the period of the run at twice the step (s)
DT_CHECK_PERIOD = 6.5
#: a run from the steady state: SETTLE periods, then FIT_PERIODS periods fitted
SETTLE_PERIODS = 3
FIT_PERIODS = 6
#: the requirement: |TD − FD| / max(|FD|, floor) within this, for every (period, dof)
TOLERANCE = 0.02
#: the floor of that denominator: this fraction of the dof's largest FD amplitude over the
#: periods checked (keeps an amplitude tiny by symmetry or cancellation from making a
#: relative error of round-off; with beam seas no dof is zero by symmetry)
FLOOR_FRACTION = 0.01
#: free decays: offsets from the equilibrium and run lengths (s)
DECAY = {"heave": {"offset": 0.05, "t_end": 30.0},
         "roll": {"offset": math.radians(2.0), "t_end": 80.0}}
#: rows of the free decays about every DECAY_OUTPUT_DT (s; whole steps)
DECAY_OUTPUT_DT = 0.01
#: peaks and zero crossings count while the peaks exceed this fraction of the first one
DECAY_FLOOR = 0.02

DOFS = ("sway", "heave", "roll")
UNITS = ("m", "m", "deg")


# --------------------------------------------------------------------------- systems

def scenario_data(period=None, height=DEFAULT_HEIGHT, t_end=60.0, dt=DEFAULT_DT,
                  output_dt=OUTPUT_DT, name=None) -> dict:
    """A scenario (as ``tomllib`` gives it): stowed (no ``[spreading]``: nothing moves), no
    wind, BEM beam waves of ``height`` and ``period`` (none when ``period`` is None)."""
    data = {"name": name or ("free-decay" if period is None else f"rao-T{period:g}"),
            "t_end": float(t_end), "dt": float(dt), "output_dt": float(output_dt)}
    if period is not None:
        data["waves"] = {"height": float(height), "period": float(period), "excitation": "bem"}
    return data


def make_system(model, data: dict):
    """The :class:`hmm_core.System` of ``model`` (a Model or a path) and scenario ``data``."""
    from hmm_core import System, load_model
    from hmm_core.problem.scenario import load_scenario_data

    if not hasattr(model, "bodies"):
        model = load_model(model)
    if model.hydrodynamics is None:
        raise InputError(model.source, "hydrodynamics", "a [hydrodynamics] table (the "
                         "time-domain check needs the BEM database and the Cummins model)")
    return System(model, load_scenario_data(data, model))


@dataclass
class LinearModel:
    """The linear frequency-domain model of the stowed system about the database's point P.

    M, C, Bv : rigid-body mass matrix, our hydrostatic stiffness, the model's hull damping
    (3×3 about P); db the database; hydro the time-domain model (``BaseHydro``): its
    symmetric A∞ and the radiation state space (A_r, B_r, C_r).
    """

    db: object
    hydro: object
    M: np.ndarray
    C: np.ndarray
    Bv: np.ndarray

    @property
    def P(self):
        return np.asarray(self.db.reference, dtype=float)

    def rao(self, omega) -> np.ndarray:
        """The reference: ``hmm_core.hydrodynamics.database.rao`` with the model's damping (n, 3) per metre of
        wave amplitude (A(ω), B(ω) of the database as stored)."""
        from hmm_core.hydrodynamics.database import rao

        return rao(self.db, self.M, self.C, omega, extra_damping=self.Bv)

    def _solve(self, w, A, B, F):
        return np.array([np.linalg.solve(-wk ** 2 * (self.M + A[k]) - 1j * wk * (B[k] + self.Bv)
                                          + self.C, F[k]) for k, wk in enumerate(w)])

    def rao_symmetric(self, omega) -> np.ndarray:
        """The same with the symmetric parts of A(ω) and B(ω) (reciprocity; the time domain
        can only carry those: its A∞ is symmetrised and K(t) comes from the symmetric B)."""
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        A, B, F = self.db.interp(w)
        return self._solve(w, 0.5 * (A + A.transpose(0, 2, 1)),
                           0.5 * (B + B.transpose(0, 2, 1)), F)

    def radiation_response(self, omega) -> np.ndarray:
        """``∫ K_fit(t) e^{iωt} dt = −C_r (A_r + iωI)⁻¹ B_r`` (n, 3, 3): the fitted memory."""
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        h = self.hydro
        if h.aux_size == 0:
            return np.zeros((len(w), 3, 3), dtype=complex)
        return h.fit.frequency_response(w)

    def rao_time_domain_model(self, omega) -> np.ndarray:
        """The RAO of the time-domain model itself, linearised: A∞ (symmetrised) and the
        fitted kernel instead of A(ω), B(ω): ``(−ω²(M + A∞) − iω(H(ω) + Bv) + C) X = F``,
        ``H`` :meth:`radiation_response`. What the integration should reproduce."""
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        H = self.radiation_response(w)
        F = self.db.interp(w)[2]
        A = np.broadcast_to(self.hydro.A_inf, (len(w), 3, 3))
        return self._solve(w, A, H, F)

    def state_matrix(self) -> np.ndarray:
        """The first-order matrix of the linearised time-domain model, states
        ``[x_P (3), u_P (3), z (m)]``: ``(M + A∞) u̇ = −C x − Bv u − C_r z``,
        ``ż = A_r z + B_r u``. Its eigenvalues are the free decays' poles."""
        h = self.hydro
        m = h.aux_size
        Mi = np.linalg.inv(self.M + h.A_inf)
        S = np.zeros((6 + m, 6 + m))
        S[:3, 3:6] = np.eye(3)
        S[3:6, :3] = -Mi @ self.C
        S[3:6, 3:6] = -Mi @ self.Bv
        if m:
            S[3:6, 6:] = -Mi @ h.C_r
            S[6:, 3:6] = h.B_r
            S[6:, 6:] = h.A_r
        return S


def linear_model(system) -> LinearModel:
    """:class:`LinearModel` of a system with hydrodynamics (about the database's point)."""
    from hmm_core.hydrodynamics.database import hydrostatic_stiffness, model_damping_matrix, rigid_body_mass_matrix

    h = system.hydro
    P = h.db.reference
    return LinearModel(db=h.db, hydro=h, M=rigid_body_mass_matrix(system.model, P),
                       C=hydrostatic_stiffness(system.model, P),
                       Bv=model_damping_matrix(system.model, P))


# --------------------------------------------------------------------------- kinematics of P

def base_state_of_point(system, dP, phi, vP, omega_roll) -> np.ndarray:
    """The base state ``[x, y, θ, ẋ, ẏ, θ̇]`` (body 1's frame origin O) that puts the reference
    point P at its equilibrium position plus ``dP`` (m), rolled by ``phi`` (rad) from the
    equilibrium, with P's velocity ``vP`` (m/s) and roll rate ``omega_roll`` (rad/s)."""
    h = system.hydro
    eq = system.equilibrium
    th = eq.theta + float(phi)
    c, s = math.cos(th), math.sin(th)
    rx = c * h.P_body[0, 0] - s * h.P_body[0, 1]
    ry = s * h.P_body[0, 0] + c * h.P_body[0, 1]
    P = np.asarray(h.db.reference, dtype=float) + np.asarray(dP, dtype=float)
    w = float(omega_roll)
    return np.array([P[0] - rx, P[1] - ry, th, vP[0] + w * ry, vP[1] - w * rx, w])


def point_motion(system, base) -> np.ndarray:
    """``(r, 3)``: sway and heave of P from its equilibrium position (m) and roll from the
    equilibrium angle (rad), for base states ``base`` (r, 6) of body 1's frame origin."""
    h = system.hydro
    base = np.asarray(base, dtype=float)
    th = base[:, 2]
    c, s = np.cos(th), np.sin(th)
    px = base[:, 0] + c * h.P_body[0, 0] - s * h.P_body[0, 1]
    py = base[:, 1] + s * h.P_body[0, 0] + c * h.P_body[0, 1]
    P0 = np.asarray(h.db.reference, dtype=float)
    return np.column_stack([px - P0[0], py - P0[1], th - system.equilibrium.theta])


def steady_initial_state(system, lin: LinearModel, omega: float, a: float) -> np.ndarray:
    """The full state ``[base (6), z (m)]`` at t = 0 of the steady state of the time-domain
    model's linearisation (:meth:`LinearModel.rao_time_domain_model`) in the wave of
    amplitude ``a`` (m) at ``omega``: P's motion ``Re(X a e^{−iωt})`` and the radiation
    states ``Re(Z e^{−iωt})``, ``Z = (−iωI − A_r)⁻¹ B_r U``, ``U = −iω X a``."""
    X = lin.rao_time_domain_model(omega)[0] * a
    U = -1j * omega * X
    h = system.hydro
    y = base_state_of_point(system, X[:2].real, X[2].real, U[:2].real, U[2].real)
    if h.aux_size == 0:
        return y
    Z = np.linalg.solve(-1j * omega * np.eye(h.aux_size) - h.A_r, h.B_r @ U)
    return np.concatenate((y, Z.real))


# --------------------------------------------------------------------------- signal analysis

def fit_sinusoid(t, y, omega: float, trend: int = 0) -> dict:
    """Least squares ``y ≈ p(t − t̄) + Re(Y e^{−iωt}) + Re(Y2 e^{−2iωt})`` over the samples.

    ``p`` a polynomial of degree ``trend`` (0: the mean; 2 for sway, which has no stiffness:
    its mean drifts, and a drift left from the start slows down); the second harmonic takes
    the response of the nonlinear hydrostatics and kinematics (second order in the wave
    height), which the window's whole periods keep orthogonal to the first. Returns
    ``{"Y": complex amplitude at ω, "Y2": at 2ω, "residual": RMS of the misfit / |Y|,
    "trend": the polynomial's coefficients (highest first, in units of y per s^k)}``;
    a small residual says the motion is periodic at ω: the steady state.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    tc = t - t.mean()
    cols = [np.cos(omega * t), np.sin(omega * t), np.cos(2 * omega * t), np.sin(2 * omega * t)]
    cols += [tc ** k for k in range(int(trend), -1, -1)]
    G = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(G, y, rcond=None)
    Y = coef[0] + 1j * coef[1]
    res = y - G @ coef
    rms = float(np.sqrt(np.mean(res ** 2)))
    return {"Y": Y, "Y2": coef[2] + 1j * coef[3], "residual": rms / max(abs(Y), 1e-300),
            "trend": coef[4:]}


def zero_crossings(t, x) -> np.ndarray:
    """Times where ``x`` changes sign (linear interpolation between samples)."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    k = np.flatnonzero(np.signbit(x[:-1]) != np.signbit(x[1:]))
    return t[k] - x[k] * (t[k + 1] - t[k]) / (x[k + 1] - x[k])


def extrema(t, x):
    """``(times, values)`` of the local extrema of ``x`` (a parabola through 3 samples)."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    d = np.diff(x)
    k = np.flatnonzero((d[:-1] * d[1:] < 0.0)) + 1
    tt, vv = [], []
    for i in k:
        y0, y1, y2 = x[i - 1], x[i], x[i + 1]
        den = y0 - 2.0 * y1 + y2
        s = 0.5 * (y0 - y2) / den if den != 0.0 else 0.0
        h = t[i + 1] - t[i]
        tt.append(t[i] + s * h)
        vv.append(y1 - 0.25 * (y0 - y2) * s)
    return np.array(tt), np.array(vv)


def decay_analysis(t, x) -> dict:
    """Damped period, damping ratio and undamped estimate of a free decay ``x(t)`` about 0.

    The peaks (extrema, alternating in sign) count from the first one while ``|peak|`` stays
    above ``DECAY_FLOOR`` times the first; the zero crossings between them. ``T_d``: twice
    the least-squares slope of the crossing times against their index; the logarithmic
    decrement δ per period: twice the slope of ``ln|peak|`` against the peak index (a half
    period apart); ``ζ = δ / sqrt(4π² + δ²)``; undamped estimate ``T_d sqrt(1 − ζ²)``.
    """
    tp, vp = extrema(t, x)
    keep = np.abs(vp) >= DECAY_FLOOR * abs(vp[0])
    stop = len(vp) if keep.all() else int(np.argmin(keep))
    tp, vp = tp[:stop], vp[:stop]
    tz = zero_crossings(t, x)
    tz = tz[(tz > tp[0]) & (tz < tp[-1])] if len(tp) > 1 else tz[:0]
    if len(tz) < 2 or len(tp) < 3:
        raise ValueError(f"a free decay needs at least 3 peaks and 2 zero crossings above "
                         f"{DECAY_FLOOR:.0%} of the first peak (got {len(tp)} and {len(tz)})")
    k = np.arange(len(tz))
    half = np.polyfit(k, tz, 1)[0]
    Td = 2.0 * half
    j = np.arange(len(tp))
    slope, intercept = np.polyfit(j, np.log(np.abs(vp)), 1)
    delta = -2.0 * slope
    zeta = delta / math.sqrt(4.0 * math.pi ** 2 + delta ** 2)
    return {"T_d": Td, "delta": delta, "zeta": zeta, "T_undamped": Td * math.sqrt(1.0 - zeta ** 2),
            "crossings": tz, "peak_t": tp, "peak_x": vp, "log_peak0": intercept,
            "half_periods": np.diff(tz), "n_peaks": len(tp)}


# --------------------------------------------------------------------------- the runs

def rao_case(model, period: float, height: float = DEFAULT_HEIGHT, dt: float = DEFAULT_DT,
             start: str = "steady", periods: int | None = None, fit_periods: int = FIT_PERIODS,
             progress=None) -> dict:
    """One regular-wave run of engine ``hmm`` (common RK4) and its steady-state amplitudes.

    ``start``: ``"steady"`` (the linearised steady state, :func:`steady_initial_state`,
    then ``SETTLE_PERIODS + fit_periods`` periods) or ``"rest"`` (the equilibrium at rest,
    radiation states 0, ``periods`` periods, default ``FROM_REST_PERIODS``). The amplitudes
    are the sinusoid at ω fitted over the last ``fit_periods`` periods (:func:`fit_sinusoid`:
    with a quadratic trend in sway, which has no stiffness; a constant in heave and roll).

    Returns ``{"period", "omega", "height", "dt", "start", "t_end", "fit_from", "X" (3,)
    complex, TD amplitudes per metre of wave amplitude of P's sway, heave (m/m) and roll
    (rad/m), "residual" (3,), "second_harmonic" (3,) (|Y2|/|Y|, :func:`fit_sinusoid`),
    "drift" (the mean sway velocity over the window, m/s), "wall" (s), "steps", "t",
    "motion" (the rows' P motion, :func:`point_motion`)}``.
    """
    T = float(period)
    n = (SETTLE_PERIODS + fit_periods) if start == "steady" else (periods or FROM_REST_PERIODS)
    t_end = n * T
    out_dt = max(1, round(OUTPUT_DT / dt)) * dt        # rows on steps, about OUTPUT_DT apart
    system = make_system(model, scenario_data(T, height, t_end, dt, out_dt))
    omega = 2.0 * math.pi / T
    a = 0.5 * height
    y0 = None
    if start == "steady":
        y0 = steady_initial_state(system, linear_model(system), omega, a)
    elif start != "rest":
        raise ValueError(f"start must be 'steady' or 'rest', got {start!r}")
    res, wall, u = _run(system, y0, progress)
    sel = res.t >= res.t[-1] - fit_periods * T - 1e-9
    X = np.zeros(3, dtype=complex)
    resid = np.zeros(3)
    second = np.zeros(3)
    drift = 0.0
    for i in range(3):
        fit = fit_sinusoid(res.t[sel], u[sel, i], omega, trend=2 if i == 0 else 0)
        X[i], resid[i] = fit["Y"] / a, fit["residual"]
        second[i] = abs(fit["Y2"]) / abs(fit["Y"])
        if i == 0:
            drift = float(fit["trend"][1])           # the mean sway velocity over the window
    return {"period": T, "omega": omega, "height": float(height), "dt": float(dt),
            "start": start, "t_end": t_end, "fit_from": res.t[-1] - fit_periods * T,
            "X": X, "residual": resid, "second_harmonic": second, "drift": drift,
            "wall": wall, "steps": int(round(t_end / dt)), "t": res.t, "motion": u}


def _run(system, y0, progress):
    """Engine ``hmm`` on the common RK4 from ``y0``: ``(result, wall s, motion of P)``."""
    import engines
    from hmm_core.reference.integrate import simulate

    t0 = time.perf_counter()
    res = simulate(system, engines.get_engine("hmm", system), initial_state=y0,
                   progress=progress, name="hmm")
    return res, time.perf_counter() - t0, point_motion(system, res.base)


def free_decay_case(model, dof: str, offset: float | None = None, t_end: float | None = None,
                    dt: float = DEFAULT_DT, output_dt: float = DECAY_OUTPUT_DT,
                    progress=None) -> dict:
    """A free decay from rest: P raised by ``offset`` (m, ``dof = "heave"``) or the system
    rolled about P by ``offset`` (rad, ``"roll"``), radiation states 0, no waves.

    Returns ``{"dof", "offset", "t", "x" (the dof's motion about the equilibrium: m or rad),
    "analysis" (:func:`decay_analysis`), "wall"}``."""
    spec = DECAY[dof]
    offset = spec["offset"] if offset is None else float(offset)
    t_end = spec["t_end"] if t_end is None else float(t_end)
    output_dt = max(1, round(output_dt / dt)) * dt
    system = make_system(model, scenario_data(None, t_end=t_end, dt=dt, output_dt=output_dt,
                                              name=f"free-decay-{dof}"))
    zero = np.zeros(2)
    if dof == "heave":
        y0 = base_state_of_point(system, (0.0, offset), 0.0, zero, 0.0)
    elif dof == "roll":
        y0 = base_state_of_point(system, zero, offset, zero, 0.0)
    else:
        raise ValueError(f"dof must be 'heave' or 'roll', got {dof!r}")
    res, wall, u = _run(system, y0, progress)
    x = u[:, DOFS.index(dof)]
    return {"dof": dof, "offset": offset, "t": res.t.copy(), "x": x, "motion": u,
            "analysis": decay_analysis(res.t, x), "wall": wall, "dt": dt, "t_end": t_end}


def decay_poles(lin: LinearModel, natural: dict) -> dict:
    """The heave and roll poles of the linearised time-domain model (eigenvalues of
    :meth:`LinearModel.state_matrix`): for each dof the oscillatory eigenvalue λ (Im λ > 0)
    nearest ``i 2π/T`` (T: ``natural[dof]["A_omega"]``) among those whose position part is
    mostly in that dof. ``{dof: {"T_d": 2π/Im λ, "zeta": −Re λ/|λ|, "T_undamped": 2π/|λ|,
    "lambda": λ}}``."""
    lam, V = np.linalg.eig(lin.state_matrix())
    out = {}
    for dof in ("heave", "roll"):
        i = DOFS.index(dof)
        target = 2j * math.pi / natural[dof]["A_omega"]
        cand = [k for k in range(len(lam)) if lam[k].imag > 1e-6
                and abs(V[i, k]) >= 0.5 * np.linalg.norm(V[:3, k])]
        k = min(cand, key=lambda k: abs(lam[k] - target))
        best = lam[k]
        out[dof] = {"T_d": 2.0 * math.pi / best.imag, "zeta": -best.real / abs(best),
                    "T_undamped": 2.0 * math.pi / abs(best), "lambda": best}
    return out


def fd_free_decay(lin: LinearModel, x0, t, omega_max: float = 400.0, d_omega: float = 5e-4):
    """The free decay of the linear frequency-domain model from the BEM coefficients alone:
    the motion of P (len(t), 3) from the offset ``x0`` (3,) at rest (radiation at rest).

    With ``H(ω) = Z(ω)⁻¹``, ``Z = −ω²(M + A(ω)) − iω(B(ω) + Bv) + C`` (A, B as stored, linear
    between grid points, A(ω₀), B(ω₀) ω/ω₀ below the first point ω₀ and A∞, B = 0 above
    the last), the free decay is the equilibrium shifted by x0 less the step response to the
    force ``C x0``: ``x(t) = x0 − (2/π) ∫₀^∞ Re H(ω) C x0 sin(ωt)/ω dω`` (causality: the
    impulse response is ``(2/π) ∫ Re H cos ωt dω``). Integrated by the trapezoid on a grid
    of ``d_omega`` up to the database's end, then coarser up to ``omega_max``.
    """
    db = lin.db
    x0 = np.asarray(x0, dtype=float)
    f = lin.C @ x0
    w_lo, w_hi = db.omega[0], db.omega[-1]
    w1 = np.arange(0.0, w_hi, d_omega)
    w2 = np.geomspace(w_hi, omega_max, 4000)
    w = np.concatenate((w1, w2))
    A = np.empty((len(w), 3, 3))
    B = np.empty((len(w), 3, 3))
    inside = (w >= w_lo) & (w <= w_hi)
    A[inside], B[inside], _ = db.interp(w[inside])
    low = (w < w_lo) & (w > 0.0)
    A0, B0, _ = db.interp(w_lo)
    A[low] = A0
    A[w == 0.0] = A0
    B[w == 0.0] = 0.0
    B[low] = B0[None] * (w[low] / w_lo)[:, None, None]
    A[w > w_hi] = db.A_inf
    B[w > w_hi] = 0.0
    Z = (-(w ** 2)[:, None, None] * (lin.M[None] + A) - 1j * w[:, None, None] * (B + lin.Bv[None])
         + lin.C[None])
    G = np.empty((len(w), 3))
    G[1:] = np.linalg.solve(Z[1:], np.broadcast_to(f, (len(w) - 1, 3))[..., None])[..., 0].real
    # ω = 0: the static response to C x0 is x0 (in heave and roll; sway, free, is not used)
    G[0] = x0
    # trapezoid weights on the non-uniform grid
    dw = np.diff(w)
    wt = np.zeros(len(w))
    wt[:-1] += 0.5 * dw
    wt[1:] += 0.5 * dw
    t = np.asarray(t, dtype=float)
    out = np.empty((len(t), 3))
    g = G * wt[:, None]
    for s in range(0, len(t), 256):
        tt = t[s:s + 256]
        wtt = np.outer(tt, w)
        # sin(ωt)/ω, with its limit t at ω = 0
        kern = np.sinc(wtt / np.pi) * tt[:, None]
        out[s:s + 256] = x0[None] - (2.0 / np.pi) * (kern @ g)
    return out


# --------------------------------------------------------------------------- the whole check

def with_fit_tolerance(model, tolerance):
    """``model`` (a Model) with its radiation fit's error bound replaced (None: as it is)."""
    from dataclasses import replace

    from hmm_core import Model

    if tolerance is None:
        return model
    return Model(model.bodies, model.environment, model.source,
                 hydrodynamics=replace(model.hydrodynamics, fit_tolerance=float(tolerance)))


class _Progress:
    """``progress(fraction)`` of one run, sent as ``(job, fraction)`` to a queue (or to a
    function) every 2 % of the run."""

    def __init__(self, job, sink):
        self.job, self.sink, self.last = job, sink, 0.0

    def __call__(self, fraction):
        if fraction - self.last >= 0.02 or fraction >= 1.0:
            self.last = fraction
            if hasattr(self.sink, "put"):
                self.sink.put((self.job, fraction))
            else:
                self.sink(self.job, fraction)


def _job(kind, model, args, job=0, sink=None):
    """One run (in a worker process: the pool's unit of work); ``sink`` gets its progress."""
    progress = None if sink is None else _Progress(job, sink)
    if kind == "rao":
        out = rao_case(model, progress=progress, **args)
        out.pop("motion")
        out.pop("t")
        return out
    return free_decay_case(model, progress=progress, **args)


def run_check(model, periods=DEFAULT_PERIODS, height: float = DEFAULT_HEIGHT,
              dt: float = DEFAULT_DT, jobs: int = 2, progress: bool = True,
              from_rest: float | None = FROM_REST_PERIOD, decays: bool = True,
              fit_tolerance=None, dt_check: float | None = DT_CHECK_PERIOD,
              decay_t_end: dict | None = None) -> dict:
    """Every run of the check and its comparison with the frequency domain.

    ``model``: a path or Model with ``[hydrodynamics]``; ``periods`` the RAO's wave periods
    (runs from the steady state); ``from_rest``: the period of the extra run from rest
    (None: none); ``decays``: the heave and roll free decays; ``dt_check``: the period of
    a run at twice the step (None: none); ``decay_t_end``: the free decays' lengths (s) by
    dof (default ``DECAY``); ``jobs`` worker processes
    (1: in this process); ``fit_tolerance`` overrides the model's radiation fit bound.

    Returns ``{"model", "height", "dt", "fit_tolerance", "order", "rao" (rows, one per
    period and dof), "from_rest" (rows or []), "decay" (rows), "runs" (the decay runs, with
    their time series), "natural", "poles", "lin" (LinearModel), "wall" (s), "cpu" (s of the
    runs)}`` (:func:`rao_rows`, :func:`decay_rows`).
    """
    from hmm_core import load_model
    from hmm_core.hydrodynamics.database import natural_periods

    if not hasattr(model, "bodies"):
        model = load_model(model)
    model = with_fit_tolerance(model, fit_tolerance)
    t_start = time.perf_counter()
    probe = make_system(model, scenario_data(None, t_end=1.0, dt=dt))
    lin = linear_model(probe)
    todo = []
    if from_rest is not None:
        todo.append(("rao", {"period": float(from_rest), "height": height, "dt": dt,
                             "start": "rest"}, FROM_REST_PERIODS * float(from_rest)))
    if decays:
        for dof, spec in DECAY.items():
            t_end = (decay_t_end or {}).get(dof, spec["t_end"])
            todo.append(("decay", {"dof": dof, "dt": dt, "t_end": t_end}, t_end))
    if dt_check is not None:
        todo.append(("rao", {"period": float(dt_check), "height": height, "dt": 2.0 * dt,
                             "start": "steady"}, (SETTLE_PERIODS + FIT_PERIODS) * float(dt_check)))
    for T in periods:
        todo.append(("rao", {"period": float(T), "height": height, "dt": dt},
                     (SETTLE_PERIODS + FIT_PERIODS) * float(T)))
    todo.sort(key=lambda j: -j[2])                       # longest first: the pool ends together
    total = sum(j[2] for j in todo)
    from validation.output.progress import Progress

    # a bar on a terminal; elsewhere one line per finished run (never a carriage return)
    bar = Progress(total, f"time-domain runs ({len(todo)}, {jobs} processes)",
                   " s simulated", enabled=progress, tenths=False, leave=False,
                   bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f}{unit} [{elapsed}<{remaining}]")
    results = [None] * len(todo)
    done = [0.0] * len(todo)

    def advance(k, fraction):
        finishing = fraction >= 1.0 > done[k]
        bar.update(todo[k][2] * (fraction - done[k]))
        done[k] = fraction
        if finishing:
            kind, a, sim = todo[k]
            what = (f"decay {a['dof']}" if kind == "decay" else
                    f"RAO T = {a['period']:g} s, dt = {a['dt']:g} s"
                    + (", from rest" if a.get("start") == "rest" else ""))
            bar.line(f"[{bar.units + 1}/{len(todo)}] {what} ({sim:.0f} s simulated)")

    jobs = max(1, min(int(jobs), len(todo)))
    try:
        if jobs == 1:
            for k, (kind, args, sim) in enumerate(todo):
                results[k] = _job(kind, model, args, k, advance if bar.bar is not None else None)
                advance(k, 1.0)
        else:
            import queue as queue_mod
            from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

            from engines.runner import mp_context

            ctx = mp_context()
            with ctx.Manager() as manager, ProcessPoolExecutor(max_workers=jobs,
                                                               mp_context=ctx) as pool:
                q = manager.Queue() if bar.bar is not None else None
                futs = {pool.submit(_job, kind, model, args, k, q): k
                        for k, (kind, args, sim) in enumerate(todo)}
                pending = set(futs)
                while pending:
                    finished, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
                    while q is not None:
                        try:
                            advance(*q.get_nowait())
                        except queue_mod.Empty:
                            break
                    for f in finished:
                        results[futs[f]] = f.result()
                        advance(futs[f], 1.0)
    finally:
        bar.close()
    steady = sorted((r for (kind, a, _), r in zip(todo, results)
                     if kind == "rao" and a.get("start", "steady") == "steady"
                     and a["dt"] == dt), key=lambda r: r["period"])
    coarse = [r for (kind, a, _), r in zip(todo, results) if kind == "rao" and a["dt"] != dt]
    rest = [r for (kind, a, _), r in zip(todo, results) if kind == "rao" and a.get("start") == "rest"]
    runs = {r["dof"]: r for (kind, _, _), r in zip(todo, results) if kind == "decay"}
    natural = natural_periods(lin.db, lin.M, lin.C)
    poles = decay_poles(lin, natural)
    rows = rao_rows(lin, steady)
    rest_rows = []
    if rest:
        match = {r["period"]: r for r in steady}
        rest_rows = from_rest_rows(lin, rest[0], match.get(rest[0]["period"]))
    drows = decay_rows(lin, runs, natural, poles) if runs else []
    dt_rows = []
    if coarse:
        match = {r["period"]: r for r in steady}
        c = coarse[0]
        ref = match.get(c["period"])
        if ref is None:
            ref = rao_case(model, c["period"], height, dt)
        dt_rows = [{"period": c["period"], "dof": dof, "dt": c["dt"], "dt_ref": dt,
                    "change": abs(c["X"][i]) / abs(ref["X"][i]) - 1.0}
                   for i, dof in enumerate(DOFS)]
    return {"model": model, "height": height, "dt": dt,
            "fit_tolerance": model.hydrodynamics.fit_tolerance, "order": lin.hydro.aux_size,
            "rao": rows, "from_rest": rest_rows, "decay": drows, "runs": runs,
            "dt_check": dt_rows,
            "steady_runs": steady, "natural": natural, "poles": poles, "lin": lin,
            "wall": time.perf_counter() - t_start,
            "cpu": sum(r["wall"] for r in results)}


def _scale(i):
    return 180.0 / math.pi if i == 2 else 1.0


def rao_rows(lin: LinearModel, runs, tight_tolerance: float = 0.003) -> list[dict]:
    """One row per (period, dof): the time-domain amplitude of the run, the frequency-domain
    references ``|X| H/2`` and their relative errors ``|TD − FD| / max(|FD|, floor)`` (floor:
    ``FLOOR_FRACTION`` of the dof's largest FD amplitude over the periods): ``fd_sym`` /
    ``error_sym`` (``ok``: the requirement) with the symmetric parts of A(ω), B(ω) (BEM
    reciprocity: what a time-domain model carries), ``fd`` / ``error`` with the stored
    (slightly asymmetric) ones, the amplitude
    of the time-domain model's linearisation and the parts of the difference: symmetrising
    A and B (``sym``), the radiation fit (``fit``; and ``fit_tight`` with a fit of
    ``tight_tolerance``, frequency domain only), and the integration (``td_vs_lin``).
    Amplitudes in m (sway, heave of P) and degrees (roll), for the runs' wave height."""
    from hmm_core.hydrodynamics.cummins import radiation_model

    if not runs:
        return []
    w = np.array([r["omega"] for r in runs])
    a = np.array([0.5 * r["height"] for r in runs])
    X = lin.rao(w)
    Xs = lin.rao_symmetric(w)
    Xl = lin.rao_time_domain_model(w)
    try:
        tight = radiation_model(lin.db, tight_tolerance)
        H = tight.frequency_response(w)
        A_t = lin.hydro.A_inf - lin.hydro.A_shift + (0.0 if tight.A_shift is None
                                                      else tight.A_shift)
        Xt = lin._solve(w, np.broadcast_to(A_t, (len(w), 3, 3)), H, lin.db.interp(w)[2])
    except InputError:
        Xt = np.full_like(X, np.nan)
    floor = FLOOR_FRACTION * np.max(np.abs(X) * a[:, None], axis=0)
    floor_s = FLOOR_FRACTION * np.max(np.abs(Xs) * a[:, None], axis=0)
    rows = []
    for k, r in enumerate(runs):
        for i, dof in enumerate(DOFS):
            td = abs(r["X"][i]) * a[k]
            fd = abs(X[k, i]) * a[k]
            den = max(fd, floor[i])
            err = (td - fd) / den
            fs = abs(Xs[k, i]) * a[k]
            den_s = max(fs, floor_s[i])
            err_s = (td - fs) / den_s
            rows.append({
                "period": r["period"], "dof": dof, "unit": UNITS[i],
                "td": td * _scale(i), "fd": fd * _scale(i), "error": err,
                # the requirement: against the reciprocal RAO (symmetric parts of A, B)
                "fd_sym": fs * _scale(i), "error_sym": err_s,
                "floored": den > fd or den_s > fs, "ok": abs(err_s) <= TOLERANCE,
                "ok_stored": abs(err) <= TOLERANCE,
                "phase_diff_deg": math.degrees(np.angle(r["X"][i] / X[k, i])),
                "td_lin": abs(Xl[k, i]) * a[k] * _scale(i),
                "td_vs_lin": (td - abs(Xl[k, i]) * a[k]) / max(abs(Xl[k, i]) * a[k], floor[i]),
                "sym": (abs(Xs[k, i]) - abs(X[k, i])) * a[k] / den,
                "fit": (abs(Xl[k, i]) - abs(Xs[k, i])) * a[k] / den,
                "fit_tight": (abs(Xt[k, i]) - abs(Xs[k, i])) * a[k] / den,
                "residual": r["residual"][i], "second_harmonic": r["second_harmonic"][i],
                "drift": r["drift"] if i == 0 else 0.0,
                "t_end": r["t_end"], "start": r["start"], "wall": r["wall"]})
    return rows


def from_rest_rows(lin: LinearModel, rest: dict, steady: dict | None) -> list[dict]:
    """The run from rest against the run from the steady state at the same period (rows per
    dof): amplitudes (m, deg), their relative difference, residuals, the sway drift."""
    a = 0.5 * rest["height"]
    X = lin.rao(rest["omega"])[0]
    rows = []
    for i, dof in enumerate(DOFS):
        fr = abs(rest["X"][i]) * a
        st = abs(steady["X"][i]) * a if steady is not None else float("nan")
        fd = abs(X[i]) * a
        rows.append({"period": rest["period"], "dof": dof, "unit": UNITS[i],
                     "rest": fr * _scale(i), "steady": st * _scale(i), "fd": fd * _scale(i),
                     "rest_vs_steady": fr / st - 1.0, "rest_vs_fd": fr / fd - 1.0,
                     "residual": rest["residual"][i],
                     "residual_steady": steady["residual"][i] if steady is not None else np.nan,
                     "drift": rest["drift"] if i == 0 else 0.0,
                     "t_end": rest["t_end"], "fit_from": rest["fit_from"], "wall": rest["wall"]})
    return rows


def decay_rows(lin: LinearModel, runs: dict, natural: dict, poles: dict) -> list[dict]:
    """One row per free decay: the measured damped period T_d, ζ, ``T_d sqrt(1 − ζ²)``, the
    frequency-domain natural period (A(ω)) and the errors of both periods against it; the
    same measurement on the frequency domain's own free decay (:func:`fd_free_decay`, BEM
    coefficients) and the pole of the time-domain model's linearisation."""
    rows = []
    for dof in [d for d in DECAY if d in runs]:
        r = runs[dof]
        an = r["analysis"]
        i = DOFS.index(dof)
        x0 = np.zeros(3)
        x0[i] = r["offset"]
        xf = fd_free_decay(lin, x0, r["t"])[:, i]
        fa = decay_analysis(r["t"], xf)
        Tn = natural[dof]["A_omega"]
        rows.append({
            "dof": dof, "offset": r["offset"] * _scale(i), "unit": UNITS[i],
            "T_d": an["T_d"], "zeta": an["zeta"], "T_u": an["T_undamped"], "T_fd": Tn,
            "err_d": an["T_d"] / Tn - 1.0, "err_u": an["T_undamped"] / Tn - 1.0,
            # the requirement: the period of the frequency domain's own free decay (the
            # undamped natural period is a different quantity for a heavily damped mode)
            "ok": abs(an["T_d"] / fa["T_d"] - 1.0) <= TOLERANCE,
            "ok_natural": abs(an["T_undamped"] / Tn - 1.0) <= TOLERANCE,
            "n_peaks": an["n_peaks"],
            "fd_T_d": fa["T_d"], "fd_zeta": fa["zeta"], "fd_T_u": fa["T_undamped"],
            "err_vs_fd_decay": an["T_d"] / fa["T_d"] - 1.0,
            "max_diff_vs_fd_decay": float(np.max(np.abs(r["x"] - xf)) / abs(r["offset"])),
            "pole_T_d": poles[dof]["T_d"], "pole_zeta": poles[dof]["zeta"],
            "pole_T_u": poles[dof]["T_undamped"], "t_end": r["t_end"], "wall": r["wall"],
            "fd_x": xf, "fd_analysis": fa})
    return rows


# --------------------------------------------------------------------------- report

RAO_FIGURE = "hydro_td_rao.png"
DECAY_FIGURE = "hydro_td_decay.png"
RAO_CSV = "td_rao.csv"


def _pct(x, digits=2):
    return "–" if x is None or not np.isfinite(x) else f"{100.0 * x:+.{digits}f} %"


def _amp(v, unit):
    return f"{v * 1000.0:.3f} mm" if unit == "m" else f"{v:.4f}°"


def section_markdown(check: dict) -> str:
    """The Markdown section of a :func:`run_check` result (tables and what they mean)."""
    lin = check["lin"]
    H = check["height"]
    md = [f"## Time domain against the frequency domain\n\n"
          f"Model `{Path(check['model'].source).name}`: stowed (joints at 0), wind off, the "
          f"model's hull damping on, engine `hmm` on the common RK4 (dt = {check['dt']:g} s), "
          f"radiation memory fitted to {check['fit_tolerance']:.3g} of each kernel entry's "
          f"peak (order {check['order']}), A∞ symmetrised. RAO runs: BEM beam waves of "
          f"H = {H:g} m, started from the steady state of the time-domain model's "
          f"linearisation (base state and radiation states), {SETTLE_PERIODS} periods to "
          f"settle, then a sinusoid at ω (with its second harmonic; a quadratic trend in "
          f"sway, a constant in heave and roll) fitted to the last {FIT_PERIODS} periods of "
          f"the reference point P = ({lin.P[0]:.4f}, {lin.P[1]:.4f}) m. Frequency domain: "
          f"`rao(db, M, C, ω, extra_damping=model_damping_matrix(...))` times H/2. Error: "
          f"(TD − FD) / max(FD, floor), floor {100 * FLOOR_FRACTION:g} % of the dof's largest FD "
          f"amplitude over these periods (it applies nowhere: in beam seas no dof vanishes "
          f"by symmetry). Wall time {check['wall']:.0f} s ({check['cpu']:.0f} s of runs).\n\n"]
    md.append("### RAO: steady-state amplitudes\n\n"
              "The requirement (within 2 %) is against the RAO with the symmetric parts of "
              "A(ω) and B(ω): potential flow makes both symmetric (reciprocity), the BEM "
              "solution is so only to its discretisation, and a time-domain model carries the "
              "symmetric part (its A∞ is symmetrised, K(t) comes from the symmetric B). The "
              "error against the stored A, B is shown beside it: their difference is what "
              "the database's asymmetry leaves uncertain.\n\n")
    md.append("| period (s) | dof | time domain | frequency domain (symmetric A, B) | error | "
              "within 2 % | frequency domain (stored A, B) | error | TD vs its linearisation "
              "| 2nd harmonic | fit residual |\n"
              "|---|---|---|---|---|---|---|---|---|---|---|\n")
    for r in check["rao"]:
        md.append(f"| {r['period']:g} | {r['dof']} | {_amp(r['td'], r['unit'])} | "
                  f"{_amp(r['fd_sym'], r['unit'])} | {_pct(r['error_sym'])} | "
                  f"{'yes' if r['ok'] else '**no**'} | {_amp(r['fd'], r['unit'])} | "
                  f"{_pct(r['error'])} | {_pct(r['td_vs_lin'])} | "
                  f"{r['second_harmonic']:.1e} | {r['residual']:.1e} |\n")
    bad = [r for r in check["rao"] if not r["ok"]]
    md.append(f"\n{len(check['rao']) - len(bad)} of {len(check['rao'])} (period, dof) within "
              f"2 % of the reciprocal RAO" + (": not " + ", ".join(
                  f"{r['dof']} at {r['period']:g} s" for r in bad) if bad else "")
              + f"; against the stored A, B: "
              f"{sum(r['ok_stored'] for r in check['rao'])} of {len(check['rao'])}.\n\n")
    tight = check["fit_tolerance"] > 0.003 + 1e-12
    md.append("Where the differences from the stored RAO come from (each a share of the FD "
              "amplitude; the first three add up to the error against the stored A, B): "
              "*symmetric A, B*: the RAO with the symmetric parts of A(ω), B(ω) against the "
              "stored ones; *radiation fit*: the time-domain model's linearisation (A∞ and "
              "the fitted kernel) against that; *integration*: the run against its "
              "linearisation (nonlinear hydrostatics and kinematics, the step, the fit of the "
              "sinusoid)" + ("; last column: the radiation fit's share with a fit to 0.3 % "
                             "(frequency domain only)" if tight else "") + ".\n\n"
              "| period (s) | dof | symmetric A, B | radiation fit | integration |"
              + (" radiation fit at 0.3 % |\n|---|---|---|---|---|---|\n" if tight
                 else "\n|---|---|---|---|---|\n"))
    for r in check["rao"]:
        md.append(f"| {r['period']:g} | {r['dof']} | {_pct(r['sym'])} | {_pct(r['fit'])} | "
                  f"{_pct(r['td_vs_lin'], 3)} |" + (f" {_pct(r['fit_tight'])} |\n" if tight
                                                     else "\n"))
    if check["from_rest"]:
        fr = check["from_rest"][0]
        md.append(f"\n### From rest\n\nThe same wave at {fr['period']:g} s from the "
                  f"equilibrium at rest (radiation states 0), {fr['t_end']:g} s, fitted from "
                  f"{fr['fit_from']:g} s:\n\n| dof | from rest | from the steady state | "
                  f"difference | fit residual (from rest) | fit residual (steady) |\n"
                  f"|---|---|---|---|---|---|\n")
        for r in check["from_rest"]:
            md.append(f"| {r['dof']} | {_amp(r['rest'], r['unit'])} | "
                      f"{_amp(r['steady'], r['unit'])} | {_pct(r['rest_vs_steady'], 3)} | "
                      f"{r['residual']:.1e} | {r['residual_steady']:.1e} |\n")
        md.append(f"\nSway drifts (no stiffness, and no damping at zero frequency): "
                  f"{fr['drift'] * 1000.0:+.2f} mm/s over the fitted window, slowing down "
                  f"(hence the quadratic trend).\n")
    if check["dt_check"]:
        d = check["dt_check"]
        md.append(f"\n### Integration step\n\nAt {d[0]['period']:g} s, dt = {d[0]['dt']:g} s "
                  f"against {d[0]['dt_ref']:g} s changes the amplitudes by "
                  + ", ".join(f"{r['change']:.1e} ({r['dof']})" for r in d) + ".\n")
    if check["decay"]:
        md.append("\n### Free decay\n\nFrom rest at an offset of the equilibrium (P raised, or "
                  "the system rolled about P), no waves. T_d: twice the least-squares slope of "
                  "the zero crossings; ζ from the logarithmic decrement of the peaks (those "
                  f"above {100 * DECAY_FLOOR:g} % of the first); frequency domain: "
                  "`natural_periods(...)[dof][\"A_omega\"]` (undamped, A(ω) at the mode's "
                  "own frequency), compared with the undamped estimate T_d √(1 − ζ²). "
                  "The 2 % requirement is judged in the second table, against the frequency "
                  "domain's own free decay: for a heavily damped mode whose A(ω), B(ω) change "
                  "across its bandwidth (heave) the undamped natural period is not the period "
                  "a decay shows.\n\n"
                  "| dof | offset | T_d (s) | ζ | T_d √(1 − ζ²) (s) | FD natural period (s) | "
                  "error of T_d | error of T_d √(1 − ζ²) | within 2 % of it |\n"
                  "|---|---|---|---|---|---|---|---|---|\n")
        for r in check["decay"]:
            off = f"{r['offset'] * 1000:.0f} mm" if r["unit"] == "m" else f"{r['offset']:g}°"
            md.append(f"| {r['dof']} | {off} | {r['T_d']:.4f} | {r['zeta']:.4f} | "
                      f"{r['T_u']:.4f} | {r['T_fd']:.4f} | {_pct(r['err_d'])} | "
                      f"{_pct(r['err_u'])} | {'yes' if r['ok_natural'] else 'no'} |\n")
        md.append("\nThe same measurement on the frequency domain's own free decay (the step "
                  "response of `Z(ω)⁻¹` from the stored A(ω), B(ω), by the inverse Fourier "
                  "transform; no fit, no time stepping) and the pole of the time-domain "
                  "model's linearisation:\n\n"
                  "| dof | FD free decay T_d (s) | its ζ | its T_d √(1 − ζ²) (s) | TD T_d "
                  "against it | within 2 % | largest TD − FD gap / offset | pole: T_d (s) | "
                  "pole: ζ |\n"
                  "|---|---|---|---|---|---|---|---|---|\n")
        for r in check["decay"]:
            md.append(f"| {r['dof']} | {r['fd_T_d']:.4f} | {r['fd_zeta']:.4f} | "
                      f"{r['fd_T_u']:.4f} | {_pct(r['err_vs_fd_decay'])} | "
                      f"{'yes' if r['ok'] else '**no**'} | "
                      f"{r['max_diff_vs_fd_decay']:.3f} | {r['pole_T_d']:.4f} | "
                      f"{r['pole_zeta']:.4f} |\n")
    md.append(f"\nFigures: `{RAO_FIGURE}`, `{DECAY_FIGURE}`; table: `{RAO_CSV}`.\n")
    return "".join(md)


def plot_rao_td(check: dict, path) -> None:
    """RAO curves (FD, per metre of wave amplitude) with the time-domain points, and the
    relative errors against the 2 % band."""
    from validation.hydro import _plt, _savefig

    plt = _plt()
    lin = check["lin"]
    rows = check["rao"]
    a = 0.5 * check["height"]
    lo, hi = 2.0 * np.pi / lin.db.omega[-1], 2.0 * np.pi / lin.db.omega[0]
    T = np.linspace(max(2.5, lo), min(13.0, hi), 400)
    w = 2.0 * np.pi / T
    X, Xs, Xl = lin.rao(w), lin.rao_symmetric(w), lin.rao_time_domain_model(w)
    fig, ax = plt.subplots(2, 3, figsize=(15, 7.5), sharex=True, layout="constrained",
                           gridspec_kw={"height_ratios": [2.2, 1.0]})
    units = ("m/m", "m/m", "deg/m")
    for i, dof in enumerate(DOFS):
        sc = _scale(i)
        top, bot = ax[0, i], ax[1, i]
        top.plot(T, np.abs(X[:, i]) * sc, c="C0", label="frequency domain: BEM A(ω), B(ω) "
                 "+ hull damping")
        top.plot(T, np.abs(Xs[:, i]) * sc, c="C2", ls=":", lw=1.5,
                 label="the same, symmetric parts of A(ω), B(ω)")
        top.plot(T, np.abs(Xl[:, i]) * sc, c="C1", ls="--", lw=1.2,
                 label="time-domain model linearised (A∞ + fitted K)")
        mine = [r for r in rows if r["dof"] == dof]
        top.plot([r["period"] for r in mine], [r["td"] / a for r in mine], "o", c="k", ms=6,
                 mfc="none", mew=1.5, label=f"time domain (H = {check['height']:g} m, from the "
                 "steady state)")
        rest = [r for r in check["from_rest"] if r["dof"] == dof]
        if rest:
            top.plot([r["period"] for r in rest], [r["rest"] / a for r in rest], "x", c="C3",
                     ms=9, mew=2, label="time domain, from rest")
        top.set_title(f"{dof} of P ({units[i]} of wave amplitude)")
        if i == 2:
            top.set_yscale("log")
        top.grid(alpha=0.3)
        top.legend(fontsize=7, loc="lower right" if i == 2 else "best")
        bot.axhspan(-100 * TOLERANCE, 100 * TOLERANCE, color="C2", alpha=0.15,
                    label="±2 % requirement")
        bot.axhline(0.0, c="k", lw=0.6)
        bot.plot([r["period"] for r in mine], [100 * r["error_sym"] for r in mine], "o-",
                 c="k", mfc="none", lw=0.8, label="time domain vs FD, symmetric A, B "
                 "(the requirement)")
        bot.plot([r["period"] for r in mine], [100 * r["error"] for r in mine], "^:", c="C0",
                 ms=4, lw=0.8, label="time domain vs FD, stored A, B")
        bot.plot([r["period"] for r in mine], [100 * r["td_vs_lin"] for r in mine], "s", c="C1",
                 ms=4, label="time domain vs its linearisation")
        bot.set_xlabel("wave period (s)")
        bot.set_ylabel("error (%)")
        bot.grid(alpha=0.3)
        bot.legend(fontsize=7, loc="best")
    fig.suptitle("Stowed system in regular beam waves: time domain (engine hmm, Cummins) "
                 "against the linear RAO, about P (base COM at the stowed equilibrium)")
    _savefig(fig, path)
    plt.close(fig)


def plot_decay(check: dict, path) -> None:
    """The heave and roll free decays: time domain, frequency-domain free decay, peaks."""
    from validation.hydro import _plt, _savefig

    plt = _plt()
    rows = {r["dof"]: r for r in check["decay"]}
    fig, ax = plt.subplots(1, len(rows), figsize=(7.5 * len(rows), 4.2), layout="constrained",
                           squeeze=False)
    for c, (dof, r) in enumerate(rows.items()):
        run = check["runs"][dof]
        i = DOFS.index(dof)
        sc = 1000.0 if i < 2 else 180.0 / np.pi
        unit = "mm" if i < 2 else "deg"
        a = ax[0, c]
        an = run["analysis"]
        a.plot(run["t"], run["x"] * sc, c="k", lw=1.2,
               label=f"time domain (engine hmm, dt = {run['dt']:g} s)")
        a.plot(run["t"], r["fd_x"] * sc, c="C1", ls="--", lw=1.0,
               label=f"frequency domain: inverse transform of Z(ω)⁻¹ (T_d = {r['fd_T_d']:.3f} s, "
                     f"ζ = {r['fd_zeta']:.3f})")
        a.plot(an["peak_t"], an["peak_x"] * sc, "o", c="C3", ms=4, mfc="none",
               label="peaks used for ζ")
        te = run["t"][run["t"] >= an["peak_t"][0]]
        env = np.exp(an["log_peak0"] - (an["delta"] / an["T_d"]) * (te - an["peak_t"][0]))
        a.plot(te, env * sc, c="C3", lw=0.6, alpha=0.7,
               label="envelope of that ζ (least squares on ln|peak|)")
        a.plot(te, -env * sc, c="C3", lw=0.6, alpha=0.7)
        a.axhline(0.0, c="k", lw=0.5)
        a.set_xlim(0.0, min(run["t"][-1], an["peak_t"][-1] + 2 * an["T_d"]))
        a.set_xlabel("t (s)")
        a.set_ylabel(f"{dof} of P ({unit})")
        a.set_title(f"{dof}: T_d = {r['T_d']:.3f} s, ζ = {r['zeta']:.3f}, T_d√(1−ζ²) = "
                    f"{r['T_u']:.3f} s; FD natural period (undamped, A(ω_n)) "
                    f"{r['T_fd']:.3f} s", fontsize=9)
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.suptitle("Free decays of the stowed system from an offset (no waves)")
    _savefig(fig, path)
    plt.close(fig)


def rao_frame(check: dict):
    import pandas as pd

    return pd.DataFrame([{k: v for k, v in r.items() if np.ndim(v) == 0} for r in check["rao"]])


def database_key(check: dict) -> str:
    return str(check["lin"].db.attrs.get("cache_key", Path(check["lin"].db.source).name))


def write_report(check: dict, out_dir) -> str:
    """Figures, ``td_rao.csv`` and the section into ``out_dir/report.md``; returns the section."""
    from validation.output.files import write_csv_atomic, write_text_atomic
    from validation.hydro import merge_time_domain_section

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    section = section_markdown(check)
    plot_rao_td(check, out / RAO_FIGURE)
    if check["decay"]:
        plot_decay(check, out / DECAY_FIGURE)
    write_csv_atomic(rao_frame(check), out / RAO_CSV)
    path = out / "report.md"
    old = path.read_text() if path.exists() else ""
    write_text_atomic(path, merge_time_domain_section(old, section, database_key(check)))
    return section


# --------------------------------------------------------------------------- command line

def _periods(text):
    try:
        out = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise InputError("--periods", "--periods", "comma-separated periods in s", text) from None
    if not out or any(not np.isfinite(v) or v <= 0 for v in out):
        raise InputError("--periods", "--periods", "positive periods in s", text)
    return out


def main(argv=None) -> int:
    from validation.hydro import _Parser, _positive

    p = _Parser(prog="validation/hydro_timedomain.py", description=__doc__.split("\n\n")[0])
    p.add_argument("model", help="model TOML file with a [hydrodynamics] table")
    p.add_argument("--report", default=None, metavar="DIR",
                   help="folder of report.md: write the section there, and the figures")
    p.add_argument("--periods", type=_periods, default=DEFAULT_PERIODS,
                   help="wave periods of the RAO check, s (default "
                        + ",".join(f"{v:g}" for v in DEFAULT_PERIODS) + ")")
    p.add_argument("--height", type=_positive("--height"), default=DEFAULT_HEIGHT,
                   help=f"wave height, m (default {DEFAULT_HEIGHT:g})")
    p.add_argument("--dt", type=_positive("--dt"), default=DEFAULT_DT,
                   help=f"integrator step, s (default {DEFAULT_DT:g})")
    p.add_argument("--from-rest", type=float, default=FROM_REST_PERIOD, metavar="T",
                   help=f"wave period of the run from rest, s (default {FROM_REST_PERIOD:g}; "
                        "0: none)")
    p.add_argument("--fit-tolerance", type=_positive("--fit-tolerance"), default=None,
                   help="override the model's radiation fit bound (fraction of each kernel "
                        "entry's peak)")
    p.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                   help="worker processes (default: 2 or the cores)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    try:
        args = p.parse_args(argv)
        path = Path(args.model)
        if not path.is_file():
            raise InputError(path, "<file>", "an existing model TOML file", "not found")
        from hmm_core import load_model

        model = load_model(path)
        if model.hydrodynamics is None:
            raise InputError(path, "hydrodynamics", "a [hydrodynamics] table (e.g. "
                             "models/paper_4body_bem.toml)")
        from validation.hydro import _closing, _report_folder

        folder = _report_folder(args.report, argv)     # locked before the long computation
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2

    def work() -> int:
        check = run_check(model, args.periods, args.height, args.dt, jobs=max(1, args.jobs),
                          progress=not args.quiet, fit_tolerance=args.fit_tolerance,
                          from_rest=args.from_rest if args.from_rest > 0 else None)
        if args.report:
            text = write_report(check, args.report)
        else:
            text = section_markdown(check)
        print(text)
        return 0

    try:
        return _closing(folder, work)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
