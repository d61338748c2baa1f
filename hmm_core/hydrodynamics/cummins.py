"""The wet hulls' hydrodynamics in the time domain: Cummins' equation from a BEM database.

With a ``[hydrodynamics]`` table in the model (docs/inputs.md), the hulls of its database
(the base hull alone, or every wet hull of a configuration, coupled) get, besides the exact
nonlinear hydrostatics of docs/model.md §5, per hull k at its reference point P_k (a point of
its body) in world axes:

* the **infinite-frequency added mass** A∞ (3N × 3N): the loads ``−A∞ a`` with ``a`` the
  hulls' accelerations ``[ẍ_P, ÿ_P, θ̈]``. They depend on the acceleration, so they are not
  loads: every engine adds ``Gᵀ A∞ G`` to its base block (``a = G q̈_b + a*``) and ``−A∞
  a*`` to the hulls' loads (:meth:`BaseHydro.added_mass_adapter` for the adapters' base-origin
  coordinates; the in-house Eq. 23 with its own G and a*, compiled in
  ``hmm_core.compiled.batchkernel`` and plain in ``hmm_core.reference.solver``);
* the **radiation memory** ``−∫ K(t − s) u(s) ds`` with ``u`` the hulls' velocities,
  through the stable state-space fit of the coupled K(t) (``hmm_core.hydrodynamics.radiation``):
  states ``z`` with ``ż = A_r z + B_r u``, force ``−C_r z``. The states are an
  **auxiliary state vector owned by the loads**: the integrator carries them
  beside the base state (``Loads.aux_size``, ``Loads.aux_rate``) and every
  engine hands them to the loads (``Loads.evaluate(t, states, aux)``);
* with ``waves.excitation = "bem"`` in the scenario, the **wave excitation** of a regular
  beam sea of height H and period τ, ``F(t) = Re(F(ω) (H/2) e^{−iωt})``, ω = 2π/τ, or of
  an irregular sea (the sum over its components), Froude–Krylov plus diffraction (instead
  of the paper's Eq. 25 torque).

All act as linear seakeeping does (small motions about the database's configuration): with
large motions, or while the joints move, they are the linear model's answer, not an exact
one. Hulls outside the database keep the quasi-static model (docs/hydro.md says what that
leaves out).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from hmm_core.compiled.kernels import hy_size
from hmm_core.problem.errors import InputError

from hmm_core.hydrodynamics.spec import FIT_TOLERANCE, HydroSpec  # noqa: F401 (re-exported)


#: the least share of an irregular sea's spectral area inside a database's grid
SEA_CAPTURED = 0.9


class PeriodOutsideGrid(InputError):
    """The scenario's wave period is outside the database's frequency grid: the scenario's
    ``waves.period`` is blamed (:class:`hmm_core.System`), not the database."""


_DATABASES: dict = {}
_FITS: dict = {}


def database(path):
    """The :class:`hmm_core.hydrodynamics.database.HydroDatabase` of a file (read once per process)."""
    from hmm_core.hydrodynamics.database import load_hydro

    from hmm_core.hydrodynamics.database import load_multi

    p = Path(path).resolve()
    key = (str(p), p.stat().st_mtime_ns if p.exists() else 0)
    if key not in _DATABASES:
        _DATABASES[key] = load_multi(p) if p.is_file() and _is_multi(p) else load_hydro(p)
    return _DATABASES[key]


def radiation_model(db, tolerance: float = FIT_TOLERANCE, t_max: float = 30.0,
                    dt: float = 0.02, tail_power: int = 3, tag: str = ""):
    """The radiation state space of a database: K(t) from its symmetrised B(ω) (an ω⁻³
    tail beyond the grid), sampled every ``dt`` to ``t_max`` s, fitted entry by entry within
    ``tolerance`` (:func:`hmm_core.hydrodynamics.radiation.fit_state_space`), and the shift
    of A∞ that makes the fit's A(ω) the database's (``fit.A_shift``,
    :func:`~hmm_core.hydrodynamics.radiation.added_mass_shift`); ``tag`` names a subset of a
    database's hulls. Made once per process."""
    from hmm_core.hydrodynamics import radiation

    key = (db.source, float(tolerance), float(t_max), float(dt), int(tail_power)) + \
        ((tag,) if tag else ())         # tag: a subset of a database's hulls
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
            fit.A_shift = radiation.added_mass_shift(
                fit, db.omega, 0.5 * (db.A + np.transpose(db.A, (0, 2, 1))),
                0.5 * (db.A_inf + db.A_inf.T))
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
FIT_CACHE_FORMAT = "radiation-fit/npz/2"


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
           "negligible_peak": np.array([v for _, v in neg], dtype=float),
           "A_shift": (np.zeros((0, 0)) if fit.A_shift is None else fit.A_shift)}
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
    shift = z["A_shift"]
    return RadiationStateSpace(A=z["A"], B=z["B"], C=z["C"], entries=entries,
                               tolerance=float(z["tolerance"]), t=z["t"], K=z["K"],
                               negligible=neg, A_shift=shift if shift.size else None)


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


def _is_multi(path) -> bool:
    """True when the NetCDF file at ``path`` is a multi-hull database (its attribute
    ``dofs``, written by ``validation/hydro_multi.py``)."""
    from scipy.io import netcdf_file

    try:
        with netcdf_file(path, "r", mmap=False) as nc:
            return "dofs" in nc._attributes
    except Exception:  # noqa: BLE001 - the single-hull reader reports what is wrong
        return False


def _multi_hulls(db, model):
    """The hulls of a multi-hull database on ``model``: ``(bodies (N,) 0-based, P_body (N, 2)
    each reference point in its body's frame, q (n,) the database's joint angles, rad)``,
    from the configuration the database records (its joint angles and floating base state).
    Refused in one line: a hull body the model lacks or without a hull, a configuration of
    another model size, or a hull whose draft there is not the database's (1 mm and 1 %)."""
    from hmm_core.loads.hydrostatics import body_poses

    src = db.source
    bodies = np.atleast_1d(np.asarray(db.attrs.get("hull_bodies", []), dtype=int)) - 1
    q_deg = np.atleast_1d(np.asarray(db.attrs.get("joint_angles_deg", []), dtype=float))
    base = np.atleast_1d(np.asarray(db.attrs.get("base_state", []), dtype=float))
    cmd = (f"python validation/hydro_multi.py {model.source} --configuration NAME "
           "--out NEW.nc")
    if len(q_deg) != model.n or len(base) != 3:
        raise InputError(src, "joint_angles_deg", f"the joint angles of a model with {model.n} "
                         f"bodies and a base state (x, y, θ) (compute one with {cmd})",
                         f"{len(q_deg)} angles")
    if len(bodies) != db.n or np.any(bodies < 0) or np.any(bodies >= model.n):
        raise InputError(src, "hull_bodies", f"{db.n} body numbers of model "
                         f"{Path(str(model.source)).name} (1 … {model.n})",
                         (bodies + 1).tolist())
    q = np.radians(q_deg)
    origin, angle = body_poses(model, base, q)
    drafts = np.atleast_1d(np.asarray(db.attrs.get("hull_draft", []), dtype=float))
    P = np.zeros((db.n, 2))
    for h, k in enumerate(bodies):
        body = model.bodies[k]
        if body.hull is None:
            raise InputError(src, "hull_bodies", f"bodies with a hull in "
                             f"{Path(str(model.source)).name}", f"body {k + 1} ({body.name})")
        c, s = math.cos(angle[k]), math.sin(angle[k])
        d = np.asarray(db.references[h], dtype=float) - origin[k]
        P[h] = c * d[0] + s * d[1], -s * d[0] + c * d[1]
        if h < len(drafts) and np.isfinite(drafts[h]):
            world = origin[k] + np.asarray(body.hull, dtype=float) @ np.array([[c, s], [-s, c]])
            here = float(-world[:, 1].min())
            if abs(here - drafts[h]) > max(1e-3, 0.01 * drafts[h]):
                raise InputError(src, "hydrodynamics.database", "", message=(
                    f"the database was computed for another model: hull {body.name} has a "
                    f"draft of {drafts[h]:.4g} m in it and {here:.4g} m in "
                    f"{model.source} in the same configuration; compute a matching one "
                    f"with {cmd}"))
    return bodies, P, q


def _hull_subset(db, model, bodies, names):
    """The database restricted to the hulls of the bodies ``names`` (``[hydrodynamics]
    hulls``): their blocks of A, B, A∞, C and F; ``(database, kept (N',) bool)``."""
    from dataclasses import replace

    want = [model.index_of(nm) for nm in names]
    missing = [nm for nm, k in zip(names, want) if k not in set(int(b) for b in bodies)]
    if missing:
        raise InputError(model.source, "hydrodynamics.hulls", "bodies whose hulls the database "
                         "holds (" + ", ".join(model.bodies[int(b)].name for b in bodies) + ")",
                         missing)
    keep = np.array([int(b) in want for b in bodies])
    idx = np.concatenate([np.arange(3 * h, 3 * h + 3) for h in np.flatnonzero(keep)])
    sq = np.ix_(idx, idx)
    return replace(db, A=db.A[:, idx][:, :, idx], B=db.B[:, idx][:, :, idx],
                   F=db.F[:, idx], F_FK=db.F_FK[:, idx], F_diff=db.F_diff[:, idx],
                   A_inf=db.A_inf[sq], C=db.C[sq], dofs=tuple(db.dofs[i] for i in idx),
                   hulls=tuple(db.hulls[h] for h in np.flatnonzero(keep)),
                   references=db.references[keep]), keep


class BaseHydro:
    """The time-domain hydrodynamics of one system (model + scenario): N wet hulls.

    A single-hull database (``validation/hydro.py``) gives the base hull alone (N = 1, body
    1, about the base COM at the stowed equilibrium); a multi-hull database
    (``validation/hydro_multi.py``) every wet hull of its configuration, coupled (d = 3N
    dofs, each hull's sway, heave, roll at its own reference point, a point of its body).

    Attributes
    ----------
    hulls : (N,) int, the body (0-based) of each hull
    P_body : (N, 2) each reference point in its body's frame (m)
    A_inf : (d, d) symmetric coupled added mass (kg, kg·m, kg·m²) the engines use: the
        database's, plus the radiation fit's ``A_shift`` (docs/hydro.md, "A∞ of the time
        domain"); zeros when switched off
    A_r, B_r, C_r : the radiation state space ((m, m), (m, d), (d, m)); m = 0 when off
    omega : rad/s of the BEM wave excitation, ``Fa`` (d,) complex its amplitude (N, N, N·m)
        per the scenario's wave (``a = H/2``); None without
    configuration : the database's configuration name; ``q_config`` (n,) its joint angles
    """

    def __init__(self, spec: HydroSpec, model, equilibrium, waves=None):
        db = database(spec.database)
        self.db = db
        self.spec = spec
        tag = ""
        if getattr(db, "dofs", None) is not None:            # several hulls
            self.hulls, self.P_body, self.q_config = _multi_hulls(db, model)
            self.configuration = str(db.attrs.get("configuration", "joints"))
            if spec.hulls is not None:
                db, keep = _hull_subset(db, model, self.hulls, spec.hulls)
                self.hulls, self.P_body = self.hulls[keep], self.P_body[keep]
                tag = ",".join(spec.hulls)
        elif spec.hulls is not None and tuple(spec.hulls) != (model.bodies[0].name,):
            raise InputError(model.source, "hydrodynamics.hulls", "the base alone with a "
                             "single-hull database (validation/hydro.py: the base hull's)",
                             list(spec.hulls))
        else:
            if Path(str(model.source)).is_file():   # a model file: its database, its hull's
                check_hull(db, model, equilibrium)
            th = equilibrium.theta
            c, s = math.cos(th), math.sin(th)
            d = np.asarray(db.reference, dtype=float) - np.array([0.0, equilibrium.y])
            self.hulls = np.zeros(1, dtype=int)
            self.P_body = np.array([[c * d[0] + s * d[1], -s * d[0] + c * d[1]]])
            self.q_config = np.zeros(model.n)
            self.configuration = "stowed"
        dd = 3 * len(self.hulls)
        self.d = dd
        #: the database's A∞ (symmetrised) and the shift the radiation fit adds to it
        #: (``radiation_model``; zeros without the radiation memory or the added mass)
        self.A_inf_database = 0.5 * (db.A_inf + db.A_inf.T)
        self.A_shift = np.zeros((dd, dd))
        if spec.radiation:
            fit = radiation_model(db, spec.fit_tolerance, tag=tag)
            self.A_r, self.B_r, self.C_r = fit.A, fit.B, fit.C
            self.fit = fit
            if spec.added_mass and fit.A_shift is not None:
                shifted = self.A_inf_database + fit.A_shift
                if np.linalg.eigvalsh(shifted).min() > 0.0:
                    self.A_shift = np.array(fit.A_shift, dtype=float)
                else:          # an added mass that is not positive: the database's alone
                    _note(f"note: {db.source}: A∞ shifted to the database's A(ω) is not "
                          "positive definite; the time domain uses the database's A∞ as it "
                          "is (docs/hydro.md, \"A∞ of the time domain\")")
        else:
            self.A_r, self.B_r, self.C_r = np.zeros((0, 0)), np.zeros((0, dd)), np.zeros((dd, 0))
            self.fit = None
        self.A_inf = (self.A_inf_database + self.A_shift if spec.added_mass
                      else np.zeros((dd, dd)))
        self.omega = None
        self.Fa = None
        #: the excitation's components: ω (K,) rad/s and complex amplitudes (K, d); K = 1 in
        #: regular waves, the sea state's components in an irregular sea, 0 without
        self.omegas = np.zeros(0)
        self.amplitudes = np.zeros((0, dd), dtype=complex)
        #: an irregular sea's share of its spectrum's area inside the database's grid
        self.sea_captured = None
        sea = None if waves is None else getattr(waves, "sea_state", lambda: None)()
        if waves is not None and getattr(waves, "excitation", "eq25") == "bem" \
                and waves.height > 0.0 and sea is not None:
            w, a, ph, captured = sea.components_in(float(db.omega[0]), float(db.omega[-1]))
            if captured < SEA_CAPTURED:
                raise PeriodOutsideGrid(db.source, "omega", "a sea state whose spectrum lies "
                                        f"in the database's grid ({db.omega[0]:.3g} to "
                                        f"{db.omega[-1]:.3g} rad/s): at least "
                                        f"{SEA_CAPTURED:.0%} of its energy, not "
                                        f"{captured:.1%}", waves.period)
            self.sea_captured = captured
            self.omegas = w
            self.amplitudes = np.array([_interp_force(db, wk) * (ak * np.exp(1j * pk))
                                        for wk, ak, pk in zip(w, a, ph)]).reshape(-1, dd)
        elif waves is not None and getattr(waves, "excitation", "eq25") == "bem" \
                and waves.height > 0.0:
            w = 2.0 * math.pi / waves.period
            if not db.omega[0] <= w <= db.omega[-1]:
                raise PeriodOutsideGrid(db.source, "omega", "a wave period whose frequency "
                                        "lies in the database's grid ("
                                        f"{2 * math.pi / db.omega[-1]:.3g} to "
                                        f"{2 * math.pi / db.omega[0]:.3g} s)", waves.period)
            self.omega = w
            self.Fa = _interp_force(db, w) * (0.5 * waves.height)
            self.omegas = np.array([w])
            self.amplitudes = self.Fa.reshape(1, dd)
        self.aux_size = self.A_r.shape[0]
        #: the compiled forms: ``hulls_packed (N, 3)`` = [body, P_x, P_y]; ``added (d, d)``
        #: A∞ ((0, 0) when the added mass is off)
        self.hulls_packed = np.column_stack((self.hulls.astype(float), self.P_body))
        self.added = (np.ascontiguousarray(self.A_inf) if spec.added_mass
                      else np.zeros((0, 0)))

    def packed(self, waves_on: bool = True) -> np.ndarray:
        """The compiled form of the excitation (``hmm_core.compiled.kernels.hull_forces``):
        ``[K, waves on, then per component ω, Re F (d), Im F (d)]`` (K = 0 without)."""
        d, K = self.d, len(self.omegas)
        hp = np.zeros(hy_size(d, max(K, 1)))
        if K:
            hp[0] = K
            hp[1] = 1.0 if waves_on else 0.0
            rows = np.column_stack((self.omegas, self.amplitudes.real, self.amplitudes.imag))
            hp[2:2 + K * (1 + 2 * d)] = rows.ravel()
        return hp

    # ------------------------------------------------------------------ kinematics of the points
    def points(self, states) -> np.ndarray:
        """World positions (N, 2) of the reference points, from body states."""
        out = np.empty((len(self.hulls), 2))
        for h, k in enumerate(self.hulls):
            c, s = math.cos(states.angle[k]), math.sin(states.angle[k])
            pb = self.P_body[h]
            out[h] = (states.origin[k][0] + c * pb[0] - s * pb[1],
                      states.origin[k][1] + s * pb[0] + c * pb[1])
        return out

    def velocities(self, states) -> np.ndarray:
        """``u`` (d,): ``[ẋ_P, ẏ_P, θ̇]`` of every hull (world), from body states."""
        P = self.points(states)
        u = np.empty(self.d)
        for h, k in enumerate(self.hulls):
            w = float(states.omega[k])
            r = P[h] - states.com[k]
            u[3 * h:3 * h + 3] = (states.com_vel[k][0] - w * r[1],
                                  states.com_vel[k][1] + w * r[0], w)
        return u

    def base_only(self) -> bool:
        """True when the only hull is body 1's (its velocity follows from the base state)."""
        return len(self.hulls) == 1 and int(self.hulls[0]) == 0

    def point(self, base_state) -> tuple:
        """A base-only database: the world position of P and ``r = P − O`` (O the base
        frame origin), from a base state."""
        if not self.base_only():
            raise ValueError("the hulls' points need the body states (several hulls)")
        x, y, th = float(base_state[0]), float(base_state[1]), float(base_state[2])
        c, s = math.cos(th), math.sin(th)
        rx = c * self.P_body[0, 0] - s * self.P_body[0, 1]
        ry = s * self.P_body[0, 0] + c * self.P_body[0, 1]
        return (x + rx, y + ry), (rx, ry)

    def velocity(self, base_state) -> np.ndarray:
        """``u`` of a base-only database from a base state ``[x, y, θ, ẋ, ẏ, θ̇]``."""
        _, (rx, ry) = self.point(base_state)
        w = float(base_state[5])
        return np.array([base_state[3] - w * ry, base_state[4] + w * rx, w])

    # ------------------------------------------------------------------ the loads part
    def aux_rate(self, base_state, aux, states=None) -> np.ndarray:
        """``ż = A_r z + B_r u``: the radiation states' rates (``states``: the body states;
        needed unless the only hull is body 1's)."""
        if self.aux_size == 0:
            return np.zeros(0)
        u = self.velocity(base_state) if states is None else self.velocities(states)
        return self.A_r @ aux + self.B_r @ u

    def generalized_force(self, t: float, aux, waves_on: bool = True) -> np.ndarray:
        """The radiation memory and wave excitation (d,) at every hull's reference point."""
        f = np.zeros(self.d)
        if self.aux_size:
            f -= self.C_r @ aux
        if len(self.omegas) and waves_on:
            f += (np.exp(-1j * self.omegas * t) @ self.amplitudes).real
        return f

    def add_wrenches(self, f, states, force, torque) -> None:
        """Add the hull loads ``f`` (d,) at the reference points to ``force`` (n, 2) at the
        COMs and ``torque`` (n,) about them, in place."""
        P = self.points(states)
        for h, k in enumerate(self.hulls):
            fx, fy, m = f[3 * h:3 * h + 3]
            force[k, 0] += fx
            force[k, 1] += fy
            torque[k] += m + (P[h, 0] - states.com[k][0]) * fy - (P[h, 1] - states.com[k][1]) * fx

    # ------------------------------------------------------------------ the mass part
    def chain_terms(self, states, qdd, parents):
        """For the adapters (base-origin coordinates ``q_b = (x, y, θ)``): ``(G (d, 3), a*
        (d,))`` with the hulls' accelerations ``a = G q̈_b + a*``: ``G``'s rows per hull
        ``[[1, 0, −r_y], [0, 1, r_x], [0, 0, 1]]`` (``r = P − O``, O body 1's origin), ``a*``
        the accelerations when ``q̈_b = 0``: ``Σ_i (α*_i ẑ × s_i − ω_i² s_i)`` over the bodies
        i from the hull's to body 1, ``s_i`` from body i's origin (its hinge) to the next
        hinge towards the hull (or to P), ``α*_i`` the prescribed ``Σ q̈`` along the chain."""
        n = len(parents)
        alpha = np.zeros(n)
        for k in range(1, n):
            alpha[k] = alpha[parents[k]] + qdd[k]
        P = self.points(states)
        G = np.zeros((self.d, 3))
        a = np.zeros(self.d)
        o1 = states.origin[0]
        for h, k in enumerate(self.hulls):
            r = P[h] - o1
            G[3 * h:3 * h + 3] = [[1.0, 0.0, -r[1]], [0.0, 1.0, r[0]], [0.0, 0.0, 1.0]]
            x = P[h].copy()
            i = int(k)
            while i >= 0:
                sv = x - states.origin[i]
                w = float(states.omega[i])
                a[3 * h] += -alpha[i] * sv[1] - w * w * sv[0]
                a[3 * h + 1] += alpha[i] * sv[0] - w * w * sv[1]
                x = np.asarray(states.origin[i], dtype=float)
                i = int(parents[i]) if i > 0 else -1
            a[3 * h + 2] = alpha[k]
        return G, a

    def joint_moments(self, g, states, parents) -> np.ndarray:
        """The generalized forces (n − 1,) on the joints 2 … n of hull loads ``g`` (d,) at
        the reference points: ``Σ_hulls beyond joint j`` of ``g_roll + (P − O_j) × g``."""
        P = self.points(states)
        out = np.zeros(len(parents) - 1)
        for h, k in enumerate(self.hulls):
            gx, gy, gm = g[3 * h:3 * h + 3]
            i = int(k)
            while i > 0:
                o = states.origin[i]
                out[i - 1] += gm + (P[h, 0] - o[0]) * gy - (P[h, 1] - o[1]) * gx
                i = int(parents[i])
        return out

    def added_mass_adapter(self, states, qdd, parents, force, torque):
        """The added mass for a Python adapter path: adds ``−A∞ a*`` to the loads (in place)
        and returns ``(M_add (3, 3), T (n − 1, 3))``: the base block ``Gᵀ A∞ G`` and the
        joint rows ``τ_j += T a_b`` (the joint moments of ``A∞ G a_b``)."""
        G, a = self.chain_terms(states, qdd, parents)
        self.add_wrenches(-(self.A_inf @ a), states, force, torque)
        AG = self.A_inf @ G
        T = np.column_stack([self.joint_moments(AG[:, c], states, parents) for c in range(3)])
        return G.T @ AG, T


def _interp_force(db, w):
    """The excitation (d,) complex of a database at ω (linear in ω on its grid)."""
    F = np.asarray(db.F)
    return (np.array([np.interp(w, db.omega, F[:, c].real) for c in range(F.shape[1])])
            + 1j * np.array([np.interp(w, db.omega, F[:, c].imag) for c in range(F.shape[1])]))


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
