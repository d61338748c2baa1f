"""Hydrodynamics of the base hull in the time domain: Cummins' equation from a BEM database.

With a ``[hydrodynamics]`` table in the model (docs/inputs.md), the base hull
(body 1) gets, besides the exact nonlinear hydrostatics of docs/model.md §5:

* the **infinite-frequency added mass** A∞: a force ``−A∞ a_P`` on body 1,
  ``a_P = [ẍ_P, ÿ_P, θ̈]`` the acceleration of the reference point P (a point
  of body 1: the base COM at the stowed equilibrium) in world axes. It
  depends on the acceleration, so it is not a load: every engine adds it to
  the base block of its own mass matrix in the hybrid solve
  (:meth:`BaseHydro.added_mass_base` for base-origin coordinates, which
  Pinocchio, MuJoCo and Drake use; :meth:`BaseHydro.plane_terms` for the
  unknowns of the in-house Eq. 23, which ``hmm_core.compiled.batchkernel`` also
  implements compiled);
* the **radiation memory** ``−∫ K(t − s) u(s) ds`` with ``u = [ẋ_P, ẏ_P, θ̇]``,
  through the stable state-space fit of K(t) (``hmm_core.hydrodynamics.radiation``):
  states ``z`` with ``ż = A_r z + B_r u``, force ``−C_r z``. The states are an
  **auxiliary state vector owned by the loads**: the integrator carries them
  beside the base state (``Loads.aux_size``, ``Loads.aux_rate``) and every
  engine hands them to the loads (``Loads.evaluate(t, states, aux)``);
* with ``waves.excitation = "bem"`` in the scenario, the **wave excitation**
  of a regular beam sea of height H and period τ,
  ``F(t) = Re(F(ω) (H/2) e^{−iωt})``, ω = 2π/τ, Froude–Krylov plus diffraction
  (instead of the paper's Eq. 25 torque).

All three act on body 1 at P in world axes, as linear seakeeping does (small
motions about the stowed equilibrium): with large roll during spreading they
are the linear model's answer, not an exact one. The decks keep the
quasi-static model (docs/hydro.md says what that leaves out).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from hmm_core.problem.errors import InputError

from hmm_core.hydrodynamics.spec import FIT_TOLERANCE, HydroSpec  # noqa: F401 (re-exported)


class PeriodOutsideGrid(InputError):
    """The scenario's wave period is outside the database's frequency grid: the scenario's
    ``waves.period`` is blamed (:class:`hmm_core.System`), not the database."""


_DATABASES: dict = {}
_FITS: dict = {}


def database(path):
    """The :class:`hmm_core.hydrodynamics.database.HydroDatabase` of a file (read once per process)."""
    from hmm_core.hydrodynamics.database import load_hydro

    p = Path(path).resolve()
    key = (str(p), p.stat().st_mtime_ns if p.exists() else 0)
    if key not in _DATABASES:
        _DATABASES[key] = load_hydro(p)
    return _DATABASES[key]


def radiation_model(db, tolerance: float = FIT_TOLERANCE, t_max: float = 30.0,
                    dt: float = 0.02, tail_power: int = 3):
    """The radiation state space of a database: K(t) from its symmetrised B(ω) (an ω⁻³
    tail beyond the grid), sampled every ``dt`` to ``t_max`` s, fitted entry by entry within
    ``tolerance`` (:func:`hmm_core.hydrodynamics.radiation.fit_state_space`). Made once per process."""
    from hmm_core.hydrodynamics import radiation

    key = (db.source, float(tolerance), float(t_max), float(dt), int(tail_power))
    if key not in _FITS:
        full = _fit_key(db, key)
        disk = None if full is None else fit_cache_dir() / f"{full[:32]}.npz"
        fit = _read_fit(disk, full, _note)
        if fit is None:
            Bs = 0.5 * (db.B + np.transpose(db.B, (0, 2, 1)))
            t = radiation.time_grid(t_max, dt)
            K = radiation.kernel(db.omega, Bs, t, tail_power)
            try:
                fit = radiation.fit_state_space(t, K, tolerance=tolerance, fit_dt=0.1)
            except ValueError as exc:
                raise InputError(db.source, "radiation", f"a kernel that a stable state space "
                                 f"fits within {tolerance:g} of its peak ({exc})") from None
            _write_fit(disk, fit, full)
        _FITS[key] = fit
    return _FITS[key]


def fit_cache_dir() -> Path:
    """Where fits are kept between runs (``$XDG_CACHE_HOME`` or ``~/.cache``, then
    ``floating-multibody/radiation``): a fit takes seconds, every process needs it."""
    import os

    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "floating-multibody" / "radiation"


#: the format of a cached fit; a change of it (or of the fitting code) makes a new key
FIT_CACHE_FORMAT = "radiation-fit/npz/1"


def _fit_key(db, key) -> str | None:
    """The full key of a fit: the database file's bytes, the fit's settings, the source of
    the fitting code and the cache format, hashed (None when the database cannot be read)."""
    import hashlib

    from hmm_core.hydrodynamics import radiation

    try:
        h = hashlib.sha256(FIT_CACHE_FORMAT.encode())
        h.update(hashlib.sha256(Path(db.source).read_bytes()).digest())
        h.update(hashlib.sha256(Path(radiation.__file__).read_bytes()).digest())
        h.update(repr(key[1:]).encode())
        return h.hexdigest()
    except OSError:
        return None


def _fit_cache_path(db, key) -> Path | None:
    """The cache file of a fit, named by its full key (:func:`_fit_key`)."""
    full = _fit_key(db, key)
    return None if full is None else fit_cache_dir() / f"{full[:32]}.npz"


def _fit_arrays(fit) -> dict:
    """A fit as plain arrays (no objects: the file is read with ``allow_pickle=False``)."""
    entries = fit.entries
    neg = sorted(fit.negligible.items())
    out = {"A": fit.A, "B": fit.B, "C": fit.C, "tolerance": np.array(fit.tolerance),
           "t": np.zeros(0) if fit.t is None else fit.t,
           "K": np.zeros((0, 3, 3)) if fit.K is None else fit.K,
           "entry_ijo": np.array([[e.i, e.j, e.order] for e in entries],
                                 dtype=np.int64).reshape(-1, 3),
           "entry_peak_error": np.array([[e.peak, e.error] for e in entries],
                                        dtype=float).reshape(-1, 2),
           "negligible_ij": np.array([k for k, _ in neg], dtype=np.int64).reshape(-1, 2),
           "negligible_peak": np.array([v for _, v in neg], dtype=float)}
    for n, e in enumerate(entries):
        out[f"entry{n}_A"], out[f"entry{n}_b"], out[f"entry{n}_c"] = e.A, e.b, e.c
    return {k: np.asarray(v, order="C") for k, v in out.items()}


def _checksum(arrays: dict) -> str:
    """sha256 over every array's name, dtype, shape and bytes, in name order."""
    import hashlib

    h = hashlib.sha256()
    for k in sorted(arrays):
        a = np.asarray(arrays[k], order="C")
        h.update(f"{k}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _fit_from_arrays(z: dict):
    from hmm_core.hydrodynamics.radiation import EntryFit, RadiationStateSpace

    ijo, pe = z["entry_ijo"], z["entry_peak_error"]
    entries = [EntryFit(int(i), int(j), int(o), float(pk), float(er), z[f"entry{n}_A"],
                        z[f"entry{n}_b"], z[f"entry{n}_c"])
               for n, ((i, j, o), (pk, er)) in enumerate(zip(ijo, pe))]
    neg = {(int(i), int(j)): float(v) for (i, j), v in zip(z["negligible_ij"],
                                                            z["negligible_peak"])}
    return RadiationStateSpace(A=z["A"], B=z["B"], C=z["C"], entries=entries,
                               tolerance=float(z["tolerance"]), t=z["t"], K=z["K"],
                               negligible=neg)


def _read_fit(path, full_key=None, note=None):
    """The cached fit at ``path``, or None (then it is computed again). The file must be an
    ``.npz`` without pickles whose stored key equals ``full_key`` (recomputed from the
    inputs) and whose content matches its stored checksum; anything else — a fit of other
    inputs, a damaged, truncated or foreign file — is not used, and ``note(line)`` says so."""
    if path is None or not path.is_file():
        return None
    why = None
    try:
        with np.load(path, allow_pickle=False) as f:
            z = {k: f[k] for k in f.files}
        stored_key = str(z.pop("__key__", ""))
        stored_sum = str(z.pop("__checksum__", ""))
        if stored_key != (full_key or ""):
            why = "it was computed for other inputs (database, settings or fitting code)"
        elif stored_sum != _checksum(z):
            why = "its content does not match its checksum"
        else:
            return _fit_from_arrays(z)
    except Exception as exc:  # noqa: BLE001 - damaged, truncated, foreign: recomputed
        why = f"it cannot be read as a fit ({type(exc).__name__})"
    if note is not None:
        note(f"note: radiation-fit cache {path} not used: {why}; fitting again")
    return None


def _write_fit(path, fit, full_key=None) -> None:
    import os
    import tempfile

    if path is None:
        return
    try:
        arrays = _fit_arrays(fit)
        arrays["__checksum__"] = np.array(_checksum(arrays))
        arrays["__key__"] = np.array(full_key or "")
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, **arrays)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError:          # a read-only home: the fit is simply made again next time
        pass


def _note(line: str) -> None:
    import sys

    print(line, file=sys.stderr)


#: how far a database's recorded hull may be from the model's (see :func:`check_hull`)
HULL_TOLERANCE = {"length": 1e-3, "draft_fraction": 0.01, "point": 1e-3,
                  "area_fraction": 0.01}


def check_hull(db, model, equilibrium) -> None:
    """Raise a one-line :class:`InputError` when the database ``db`` was computed for
    another hull than ``model``'s base hull at its stowed equilibrium (for every model read
    from a file; a model built in code takes its database as given, as the studies of the
    option's algebra on random hulls do on purpose): its recorded hull
    length (1 mm), draft (1 % of it), reference point (the base COM, 1 mm) and submerged
    section (its extent to 1 mm, its area to 1 %) are compared with the model's. The message
    names the database, the quantity, both values and the command that computes a matching
    database."""
    from hmm_core.problem.geometry import area_centroid, clip_below, transform

    base = model.bodies[0]
    if base.hull is None:
        raise InputError(model.source, "hydrodynamics", "a model whose base body has a hull")
    th = equilibrium.theta
    world = transform(base.hull, np.array([0.0, equilibrium.y]), th)
    c, s = math.cos(th), math.sin(th)
    com = np.array([-s * base.com[1] + c * base.com[0], equilibrium.y + s * base.com[0]
                    + c * base.com[1]])
    draft = float(-world[:, 1].min())
    tol = HULL_TOLERANCE
    cmd = f"python validation/hydro.py {model.source} --out NEW.nc"

    def refuse(what, recorded, here):
        raise InputError(db.source, "hydrodynamics.database", "", message=(
            f"the database was computed for another hull: {what} {recorded} in the database, "
            f"{here} for the base hull of {model.source} at its stowed equilibrium; compute "
            f"a matching one with {cmd}"))

    if math.isfinite(db.length) and abs(db.length - float(base.length)) > tol["length"]:
        refuse("hull length", f"{db.length:.4g} m", f"{float(base.length):.4g} m")
    if math.isfinite(db.draft) and abs(db.draft - draft) > tol["draft_fraction"] * draft:
        refuse("draft", f"{db.draft:.4g} m", f"{draft:.4g} m")
    ref = np.asarray(db.reference, dtype=float)
    if np.all(np.isfinite(ref)) and float(np.hypot(*(ref - com))) > tol["point"]:
        refuse("reference point", f"({ref[0]:.4g}, {ref[1]:.4g}) m",
               f"({com[0]:.4g}, {com[1]:.4g}) m")
    sx, sy = db.attrs.get("section_x"), db.attrs.get("section_y")
    if sx is not None and sy is not None:
        rec = np.column_stack((np.atleast_1d(np.asarray(sx, float)),
                               np.atleast_1d(np.asarray(sy, float))))
        sub = np.asarray(clip_below(world, 0.0), dtype=float)
        if len(rec) >= 3 and len(sub) >= 3:
            ext = lambda p: np.array([p[:, 0].min(), p[:, 0].max(), p[:, 1].min()])  # noqa: E731
            a_rec, a_sub = abs(area_centroid(rec)[0]), abs(area_centroid(sub)[0])
            if float(np.abs(ext(rec) - ext(sub)).max()) > tol["point"]:
                e1, e2 = ext(rec), ext(sub)
                refuse("submerged section x from … to, keel y", f"{e1[0]:.4g} … {e1[1]:.4g}, "
                       f"{e1[2]:.4g} m", f"{e2[0]:.4g} … {e2[1]:.4g}, {e2[2]:.4g} m")
            if abs(a_rec - a_sub) > tol["area_fraction"] * a_sub:
                refuse("submerged section area", f"{a_rec:.4g} m²", f"{a_sub:.4g} m²")


class BaseHydro:
    """The time-domain hydrodynamics of one system (model + scenario).

    Attributes
    ----------
    P_body : (2,) the reference point in body 1's frame (m)
    A_inf : (3, 3) symmetric added mass about P (kg, kg·m, kg·m²), zeros when switched off
    A_r, B_r, C_r : the radiation state space ((m, m), (m, 3), (3, m)); m = 0 when off
    omega : rad/s of the BEM wave excitation, ``Fa`` (3,) complex its amplitude (N, N, N·m)
        per the scenario's wave (``a = H/2``); None without
    """

    def __init__(self, spec: HydroSpec, model, equilibrium, waves=None):
        db = database(spec.database)
        if Path(str(model.source)).is_file():   # a model file: its database, its hull's
            check_hull(db, model, equilibrium)
        th = equilibrium.theta
        c, s = math.cos(th), math.sin(th)
        d = np.asarray(db.reference, dtype=float) - np.array([0.0, equilibrium.y])
        self.P_body = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
        self.db = db
        self.spec = spec
        self.A_inf = (0.5 * (db.A_inf + db.A_inf.T) if spec.added_mass else np.zeros((3, 3)))
        if spec.radiation:
            fit = radiation_model(db, spec.fit_tolerance)
            self.A_r, self.B_r, self.C_r = fit.A, fit.B, fit.C
            self.fit = fit
        else:
            self.A_r, self.B_r, self.C_r = np.zeros((0, 0)), np.zeros((0, 3)), np.zeros((3, 0))
            self.fit = None
        self.omega = None
        self.Fa = None
        if waves is not None and getattr(waves, "excitation", "eq25") == "bem" \
                and waves.height > 0.0:
            w = 2.0 * math.pi / waves.period
            if not db.omega[0] <= w <= db.omega[-1]:
                raise PeriodOutsideGrid(db.source, "omega", "a wave period whose frequency "
                                        "lies in the database's grid ("
                                        f"{2 * math.pi / db.omega[-1]:.3g} to "
                                        f"{2 * math.pi / db.omega[0]:.3g} s)", waves.period)
            self.omega = w
            self.Fa = db.interp(w)[2] * (0.5 * waves.height)
        self.aux_size = self.A_r.shape[0]
        # the packed form for the compiled plane solve: [on, P_x, P_y, A∞ (9)]
        self.plane = np.zeros(12)
        if spec.added_mass:
            self.plane[0] = 1.0
            self.plane[1:3] = self.P_body
            self.plane[3:] = self.A_inf.ravel()

    def packed(self, waves_on: bool = True) -> np.ndarray:
        """The compiled form (``hmm_core.compiled.kernels.hydro_wrench``): ``[P_x, P_y (body 1's frame),
        Re F (3), Im F (3), ω, waves on]`` (F the wave excitation amplitude; zeros without)."""
        hp = np.zeros(10)
        hp[0:2] = self.P_body
        if self.Fa is not None:
            hp[2:5] = self.Fa.real
            hp[5:8] = self.Fa.imag
            hp[8] = self.omega
            hp[9] = 1.0 if waves_on else 0.0
        return hp

    # ------------------------------------------------------------------ kinematics of P
    def point(self, base_state) -> tuple:
        """World position of P and ``r = P − O`` (O the base frame origin), from a base state."""
        x, y, th = float(base_state[0]), float(base_state[1]), float(base_state[2])
        c, s = math.cos(th), math.sin(th)
        rx = c * self.P_body[0] - s * self.P_body[1]
        ry = s * self.P_body[0] + c * self.P_body[1]
        return (x + rx, y + ry), (rx, ry)

    def velocity(self, base_state) -> np.ndarray:
        """``u = [ẋ_P, ẏ_P, θ̇]`` (world axes) of a base state ``[x, y, θ, ẋ, ẏ, θ̇]``."""
        _, (rx, ry) = self.point(base_state)
        w = float(base_state[5])
        return np.array([base_state[3] - w * ry, base_state[4] + w * rx, w])

    # ------------------------------------------------------------------ the loads part
    def aux_rate(self, base_state, aux) -> np.ndarray:
        """``ż = A_r z + B_r u``: the radiation states' rates."""
        if self.aux_size == 0:
            return np.zeros(0)
        return self.A_r @ aux + self.B_r @ self.velocity(base_state)

    def generalized_force(self, t: float, aux, waves_on: bool = True) -> np.ndarray:
        """The radiation memory and wave excitation on (sway, heave, roll) at P (N, N, N·m)."""
        f = np.zeros(3)
        if self.aux_size:
            f -= self.C_r @ aux
        if self.Fa is not None and waves_on:
            f += (self.Fa * np.exp(-1j * self.omega * t)).real
        return f

    def wrench(self, t: float, aux, origin, angle, com, waves_on: bool = True):
        """``(fx, fy, torque about the COM)`` on body 1 of :meth:`generalized_force`, given
        body 1's world frame origin, angle and COM (the engine's own kinematics)."""
        f = self.generalized_force(t, aux, waves_on)
        c, s = math.cos(angle), math.sin(angle)
        px = origin[0] + c * self.P_body[0] - s * self.P_body[1]
        py = origin[1] + s * self.P_body[0] + c * self.P_body[1]
        tq = f[2] + (px - com[0]) * f[1] - (py - com[1]) * f[0]
        return f[0], f[1], tq

    # ------------------------------------------------------------------ the mass part
    def added_mass_base(self, base_state):
        """The added mass in base-origin coordinates ``q_b = (x, y, θ)``: ``(M_add (3, 3),
        r_add (3,))`` with ``M_add = Jᵀ A∞ J``, ``r_add = −Jᵀ A∞ c``, where
        ``a_P = J q̈_b + c``, ``J = [[1, 0, −r_y], [0, 1, r_x], [0, 0, 1]]``,
        ``c = −θ̇² [r_x, r_y, 0]``. The hybrid solve becomes
        ``(M_bb + M_add) q̈_b = Q_b + r_add`` (the generalized force ``−Jᵀ A∞ a_P``)."""
        _, (rx, ry) = self.point(base_state)
        w = float(base_state[5])
        J = np.array([[1.0, 0.0, -ry], [0.0, 1.0, rx], [0.0, 0.0, 1.0]])
        cvec = np.array([-w * w * rx, -w * w * ry, 0.0])
        JA = J.T @ self.A_inf
        return JA @ J, -(JA @ cvec)

    def plane_terms(self, P_world, a_star):
        """The added mass in the unknowns ``u = (α, a_x, a_y)`` of Eq. 23 (``Ẇ_0_1``):
        ``(Gᵀ A∞ G, Gᵀ A∞ a*)``, to subtract from Eq. 23's matrix and add to its right
        side. ``a_P = a* + G u`` with ``a*`` the acceleration of P when ``Ẇ_0_1 = 0``
        (``H*_0_1 [P; 1]``, and 0 for θ̈) and ``G = [[−P_y, 1, 0], [P_x, 0, 1], [1, 0, 0]]``
        (P in world coordinates); the wrench ``−A∞ a_P`` at P has the action components
        ``(c_z, f_x, f_y) = Gᵀ (−A∞ a_P)`` about the world origin."""
        px, py = float(P_world[0]), float(P_world[1])
        G = np.array([[-py, 1.0, 0.0], [px, 0.0, 1.0], [1.0, 0.0, 0.0]])
        GA = G.T @ self.A_inf
        return GA @ G, GA @ np.asarray(a_star, dtype=float)


def added_mass_of(loads):
    """The :class:`BaseHydro` of ``loads`` when its added mass is on (an engine adds it to
    its mass matrix), else None."""
    hydro = getattr(loads, "hydro", None)
    return hydro if hydro is not None and hydro.spec.added_mass else None


def refuse_hydrodynamics(system, engine: str, why: str) -> None:
    """Raise the one-line :class:`hmm_core.problem.errors.NotApplicable` of an engine that cannot
    carry the ``[hydrodynamics]`` option exactly (``why``: what it lacks), if the system has
    it."""
    from hmm_core.problem.errors import NotApplicable

    if getattr(system.loads, "hydro", None) is not None:
        raise NotApplicable(system.model.source, "hydrodynamics", "a model without "
                            f"[hydrodynamics] for engine {engine}", message=(
                                f"engine {engine} cannot carry the [hydrodynamics] option "
                                f"exactly: {why}"))
