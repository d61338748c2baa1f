"""Frequency-domain hydrodynamic database of the base hull (reader and linear checks).

The database is a NetCDF3 file in Capytaine's dataset format, computed by
``validation/hydro.py`` (docs/hydro.md). This module reads it with SciPy
alone (no Capytaine, no xarray) and gives the linear frequency-domain
quantities built on it: the rigid-body mass matrix and the hydrostatic
stiffness of the stowed system from our own model, the response amplitude
operator and the natural periods.

Conventions (docs/hydro.md):

* dofs, in this order: sway (our x), heave (our y), roll (about +z,
  counter-clockwise), of the *reference point* (the base COM at the stowed
  equilibrium unless the database says otherwise), world axes;
* ``A[k, i, j]``, ``B[k, i, j]``: force on dof i per unit acceleration
  (velocity) of dof j at ``omega[k]``; N·s²/m, N·s²/rad, N·m·s²/rad (A) and
  N·s/m … (B);
* complex amplitudes ``X`` mean ``Re(X exp(−iωt))`` (Capytaine's convention);
  ``F[k, i]`` is the excitation (Froude–Krylov plus diffraction) per unit wave
  amplitude (N/m, N·m/m) of the beam sea ``η(x, t) = a cos(k x − ω t)``
  travelling towards +x, a crest at x = 0 at t = 0.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy import optimize

from hmm_core.problem.errors import InputError
from hmm_core.loads.hydrostatics import net_static_load, solve_equilibrium, static_states
from hmm_core.problem.model import Model

#: the dofs of the database, in order
DOFS = ("sway", "heave", "roll")
_CPT_DOFS = ("Sway", "Heave", "Roll")


@dataclass(frozen=True)
class HydroDatabase:
    """Hydrodynamic coefficients of the base hull, sway/heave/roll about ``reference``.

    omega         : (n,) angular frequencies, rad/s, ascending, finite
    A, B          : (n, 3, 3) added mass and radiation damping
    F             : (n, 3) complex excitation per unit wave amplitude (FK + diffraction)
    F_FK, F_diff  : (n, 3) complex, its Froude–Krylov and diffraction parts
    A_inf         : (3, 3) infinite-frequency added mass
    C             : (3, 3) Capytaine's hydrostatic stiffness (whole stowed system's
                    mass and COM), N/m, N/rad, N·m/rad
    reference     : (2,) world (x, y) of the dofs' reference point at the stowed equilibrium, m
    system_com    : (2,) world (x, y) of the stowed system's COM, m
    total_mass    : kg
    rho, g        : kg/m³, m/s²
    water_depth   : m (inf: deep water)
    wave_direction: rad, Capytaine's (π/2: towards our +x)
    draft         : m; mesh_size: panel size, m; length: hull length, m
    source        : the file read; attrs: the file's global attributes
    """

    omega: np.ndarray
    A: np.ndarray
    B: np.ndarray
    F: np.ndarray
    F_FK: np.ndarray
    F_diff: np.ndarray
    A_inf: np.ndarray
    C: np.ndarray
    reference: np.ndarray
    system_com: np.ndarray
    total_mass: float
    rho: float
    g: float
    water_depth: float
    wave_direction: float
    draft: float
    mesh_size: float
    length: float
    source: str = "<api>"
    attrs: dict = field(default_factory=dict)

    def interp(self, omega):
        """``(A, B, F)`` at ``omega`` (scalar or array), linear in ω between grid points.

        Raises :class:`InputError` outside ``[omega[0], omega[-1]]``.
        """
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        if np.any(w < self.omega[0] - 1e-12) or np.any(w > self.omega[-1] + 1e-12):
            raise InputError(self.source, "omega",
                             f"frequencies within the database's grid [{self.omega[0]:g}, "
                             f"{self.omega[-1]:g}] rad/s", float(w.min() if np.any(
                                 w < self.omega[0]) else w.max()))
        w = np.clip(w, self.omega[0], self.omega[-1])

        def lin(Y):
            flat = Y.reshape(len(self.omega), -1)
            out = np.column_stack([np.interp(w, self.omega, flat[:, c].real)
                                   + (1j * np.interp(w, self.omega, flat[:, c].imag)
                                      if np.iscomplexobj(flat) else 0.0)
                                   for c in range(flat.shape[1])])
            return out.reshape((len(w),) + Y.shape[1:])

        A, B, F = lin(self.A), lin(self.B), lin(self.F)
        if np.ndim(omega) == 0:
            return A[0], B[0], F[0]
        return A, B, F

    def at_point(self, point) -> "HydroDatabase":
        """The same database with its dofs about another world point (x, y), m.

        Velocities transform as ``v_P = T v_Q`` (rigid body), forces as
        ``f_Q = Tᵀ f_P``, so ``A_Q = Tᵀ A_P T`` (and B, C, A∞), ``F_Q = Tᵀ F_P``.
        The stiffness transforms the same way because the system is in
        equilibrium (net force zero).
        """
        T = transform_matrix(self.reference, point)
        tt = T.T

        def mat(X):
            return tt @ X @ T

        def vec(X):
            return X @ T  # rows: (Tᵀ f)ᵀ = fᵀ T

        return replace(self, A=mat(self.A), B=mat(self.B), A_inf=mat(self.A_inf), C=mat(self.C),
                       F=vec(self.F), F_FK=vec(self.F_FK), F_diff=vec(self.F_diff),
                       reference=np.array(point, dtype=float))


def transform_matrix(from_point, to_point) -> np.ndarray:
    """``T`` with ``[ẋ, ẏ, θ̇]`` at ``from_point`` = ``T @ [ẋ, ẏ, θ̇]`` at ``to_point`` (3×3)."""
    d = np.asarray(from_point, dtype=float) - np.asarray(to_point, dtype=float)
    return np.array([[1.0, 0.0, -d[1]], [0.0, 1.0, d[0]], [0.0, 0.0, 1.0]])


# --------------------------------------------------------------------------- reader

def _text(arr) -> list[str]:
    a = np.asarray(arr)
    if a.dtype.kind == "S" and a.ndim >= 1 and a.dtype.itemsize == 1:
        a = a.reshape(a.shape[0], -1) if a.ndim > 1 else a.reshape(1, -1)
        return [b"".join(row).decode().rstrip("\x00 ") for row in a]
    return [x.decode() if isinstance(x, bytes) else str(x) for x in a.ravel()]


def _attr_text(v) -> str:
    return v.decode() if isinstance(v, bytes) else str(v)


#: the largest |value| of a database's coefficients (kg, N·s/m, N/m, N per metre of wave, and
#: their ·m forms): a barge of 10 km would stay below it; beyond it the file is damaged
MAX_COEFFICIENT = 1e15

#: the global attribute of a database holding :func:`data_checksum` of its variables
CHECKSUM_ATTR = "data_sha256"


def data_checksum(variables) -> str:
    """sha256 of a database's numeric variables as the file stores them: for each variable
    (name order) its name, its shape and its values as little-endian float64. Strings (the
    dof names, the ``complex`` coordinate) are left out. ``validation/hydro.py`` writes it
    into the file's attribute :data:`CHECKSUM_ATTR`; :func:`load_hydro` checks it, so a byte
    flipped in the data (a value still finite and plausible) is found, not used."""
    import hashlib

    h = hashlib.sha256()
    for name in sorted(variables):
        a = np.asarray(variables[name])
        if a.dtype.kind not in "biuf":
            continue
        a = np.ascontiguousarray(a, dtype="<f8")
        h.update(f"{name}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def load_hydro(path) -> HydroDatabase:
    """Read a database written by ``validation/hydro.py`` (NetCDF3, Capytaine's layout).

    Needs only SciPy (``scipy.io.netcdf_file``). Every problem with the file is
    one :class:`InputError` naming the file and the variable: a damaged file
    (truncated, bytes flipped) is blamed on the file, never on the inputs that
    use it; coefficients beyond :data:`MAX_COEFFICIENT` are taken as damage.
    """
    return read_guarded(Path(path), _load_hydro, "hydrodynamic database", "validation/hydro.py")


def read_guarded(path: Path, reader, what: str, written_by: str):
    """``reader(path)``, any failure that is not already an :class:`InputError` turned into
    one line blaming the file (bytes that scipy's reader cannot make sense of: a damaged or
    foreign file): the reading of every database file."""
    try:
        return reader(path)
    except InputError:
        raise
    except Exception as exc:  # noqa: BLE001 - bytes that scipy's reader cannot make sense of
        text = " ".join(str(exc).split())[:120]
        raise InputError(path, None, f"a {what}", message=f"cannot be read as a {what} "
                         f"({type(exc).__name__}: {text}); expected a NetCDF3 file written by "
                         f"{written_by} (a damaged or foreign file?)") from None


def _load_hydro(path: Path) -> HydroDatabase:
    from scipy.io import netcdf_file

    if not path.is_file():
        raise InputError(path, "<file>", "an existing hydrodynamic database (.nc)", "not found")
    try:
        nc = netcdf_file(path, "r", mmap=False)
    except Exception as exc:  # scipy raises TypeError/ValueError on non-NetCDF3 files
        raise InputError(path, "<file>", f"a NetCDF3 file ({type(exc).__name__}: {exc})") from None
    try:
        v = nc.variables
        for key in ("omega", "added_mass", "radiation_damping", "excitation_force",
                    "Froude_Krylov_force", "diffraction_force", "hydrostatic_stiffness",
                    "influenced_dof", "radiating_dof", "complex", "wave_direction",
                    "rotation_center", "rho", "g", "water_depth"):
            if key not in v:
                raise InputError(path, key, "a variable of Capytaine's dataset (missing)")
        omega_all = np.array(v["omega"].data, dtype=float)
        infl = _text(v["influenced_dof"].data)
        rad = _text(v["radiating_dof"].data)
        cplx = _text(v["complex"].data)
        try:
            i_infl = [infl.index(d) for d in _CPT_DOFS]
            i_rad = [rad.index(d) for d in _CPT_DOFS]
        except ValueError:
            raise InputError(path, "influenced_dof", f"the dofs {', '.join(_CPT_DOFS)}",
                             infl) from None
        if sorted(cplx) != ["im", "re"]:
            raise InputError(path, "complex", "the coordinate ['re', 'im']", cplx)

        def matrix(name, need_omega=True):
            var = v[name]
            dims = list(var.dimensions)
            want = (["omega"] if need_omega else []) + ["influenced_dof", "radiating_dof"]
            if sorted(dims) != sorted(want):
                raise InputError(path, name, f"dimensions {tuple(want)}", tuple(dims))
            a = np.transpose(np.array(var.data, dtype=float), [dims.index(d) for d in want])
            return a[..., i_infl, :][..., :, i_rad]

        def force(name):
            var = v[name]
            dims = list(var.dimensions)
            want = ["complex", "omega", "wave_direction", "influenced_dof"]
            if sorted(dims) != sorted(want):
                raise InputError(path, name, f"dimensions {tuple(want)}", tuple(dims))
            a = np.transpose(np.array(var.data, dtype=float), [dims.index(d) for d in want])
            z = a[cplx.index("re")] + 1j * a[cplx.index("im")]
            return z[:, 0, :][:, i_infl]

        A_all, B_all = matrix("added_mass"), matrix("radiation_damping")
        F_all = force("excitation_force")
        FK_all, FD_all = force("Froude_Krylov_force"), force("diffraction_force")
        C = matrix("hydrostatic_stiffness", need_omega=False)
        wdir = np.array(v["wave_direction"].data, dtype=float).ravel()
        if len(wdir) != 1:
            raise InputError(path, "wave_direction", "one wave direction", wdir.tolist())
        rc = np.array(v["rotation_center"].data, dtype=float).ravel()
        attrs = {k: (_attr_text(a) if isinstance(a, bytes) else
                     (np.array(a) if np.ndim(a) else a.item() if hasattr(a, "item") else a))
                 for k, a in nc._attributes.items()}
        scalars = {k: float(np.array(v[k].data)) for k in ("rho", "g", "water_depth")}
        stored = attrs.get(CHECKSUM_ATTR)
        if stored is not None and stored != data_checksum({k: var.data for k, var in v.items()}):
            raise InputError(path, CHECKSUM_ATTR, "the checksum of the file's data", message=(
                f"its data do not match the checksum it records ({CHECKSUM_ATTR}): the file "
                "is damaged (bytes changed after it was written); compute it again with "
                "`python validation/hydro.py MODEL --out FILE`"))
    finally:
        nc.close()

    inf = np.isinf(omega_all)
    if inf.sum() != 1:
        raise InputError(path, "omega", "the grid with one infinite frequency (A∞)",
                         omega_all.tolist())
    order = np.argsort(omega_all[~inf])
    fin = np.flatnonzero(~inf)[order]
    omega = omega_all[fin]
    if len(omega) < 2 or omega[0] <= 0.0 or np.any(np.diff(omega) <= 0.0):
        raise InputError(path, "omega", "at least two distinct positive finite frequencies",
                         omega.tolist())
    A_inf = A_all[np.flatnonzero(inf)[0]]
    arrays = dict(A=A_all[fin], B=B_all[fin], F=F_all[fin], F_FK=FK_all[fin], F_diff=FD_all[fin])
    names = dict(A="added_mass", B="radiation_damping", F="excitation_force",
                 F_FK="Froude_Krylov_force", F_diff="diffraction_force")
    for k, a in arrays.items():
        if not np.all(np.isfinite(a)):
            raise InputError(path, names[k], "finite values at every finite frequency")
    if not np.all(np.isfinite(A_inf)):
        raise InputError(path, "added_mass", "a finite added mass at omega = inf")
    for name, a in (*((names[k], v) for k, v in arrays.items()), ("added_mass", A_inf),
                    ("hydrostatic_stiffness", C)):
        big = float(np.max(np.abs(a))) if np.size(a) else 0.0
        if not big <= MAX_COEFFICIENT:
            raise InputError(path, name, f"coefficients within +-{MAX_COEFFICIENT:g} (larger "
                             "ones mean a damaged file)", big)
    for k, (lo, hi) in (("rho", (1.0, 1e5)), ("g", (0.01, 100.0)),
                        ("water_depth", (0.0, math.inf))):
        if not lo <= scalars[k] <= hi:
            raise InputError(path, k, f"a value in [{lo:g}, {hi:g}]", scalars[k])
    if rc.size != 3 or not np.all(np.isfinite(rc)) or np.max(np.abs(rc)) > 1e4:
        raise InputError(path, "rotation_center", "a finite point within +-1e4 m",
                         rc.tolist())
    # Capytaine (X, Y, Z) = our (z, x, y): the reference point is (Y, Z)
    reference = np.array([rc[1], rc[2]])
    com = np.array(attrs.get("system_com", [np.nan, np.nan]), dtype=float)
    return HydroDatabase(
        omega=omega, A_inf=A_inf, C=C, reference=reference, system_com=com,
        total_mass=float(attrs.get("total_mass", np.nan)),
        rho=scalars["rho"], g=scalars["g"], water_depth=scalars["water_depth"],
        wave_direction=float(wdir[0]), draft=float(attrs.get("draft", np.nan)),
        mesh_size=float(attrs.get("mesh_size", np.nan)), length=float(attrs.get("length", np.nan)),
        source=str(path), attrs=attrs, **arrays)


# --------------------------------------------------------------------------- our own model

def _stowed_pose(model: Model, base_pose=None):
    if base_pose is None:
        eq = solve_equilibrium(model)
        return (0.0, eq.y, eq.theta)
    return tuple(float(v) for v in base_pose)


def rigid_body_mass_matrix(model: Model, point, base_pose=None) -> np.ndarray:
    """3×3 mass matrix of the stowed system (q = 0) for sway, heave, roll about ``point``.

    ``M = Σ_k m_k Tkᵀ Tk + diag(0, 0, I_k)``: with ``r = COM_k − point``,
    ``M = [[m, 0, −Σ m r_y], [0, m, Σ m r_x], [·, ·, Σ (I_k + m_k |r|²)]]`` (kg, kg·m, kg·m²).
    ``base_pose`` defaults to the stowed equilibrium.
    """
    s = static_states(model, _stowed_pose(model, base_pose))
    P = np.asarray(point, dtype=float)
    M = np.zeros((3, 3))
    for b in model.bodies:
        r = s.com[b.index] - P
        m = b.mass
        M[0, 0] += m
        M[1, 1] += m
        M[0, 2] -= m * r[1]
        M[1, 2] += m * r[0]
        M[2, 2] += b.inertia + m * float(r @ r)
    M[2, 0], M[2, 1] = M[0, 2], M[1, 2]
    return M


def hydrostatic_stiffness(model: Model, point, base_pose=None, step: float = 1e-6,
                          q=None) -> np.ndarray:
    """Linear hydrostatic stiffness of the system held rigid about ``point`` (3×3): stowed,
    or at the joint angles ``q`` (rad, one per body; the base pose then must be given).

    Central finite differences of our exact hydrostatics (gravity plus
    buoyancy by polygon clipping, :func:`hmm_core.loads.hydrostatics.net_static_load`)
    for small rigid displacements ``(dx, dy, dθ)`` of the whole stowed system
    about ``point``: ``C[i, j] = −∂f_i/∂u_j`` with ``f = (F_x, F_y, moment
    about the displaced point)``. ``step`` in m and rad. Symmetrised: the
    two off-diagonal estimates agree to the truncation error in equilibrium.
    """
    x0, y0, th0 = _stowed_pose(model, base_pose)
    P = np.asarray(point, dtype=float)
    o0 = np.array([x0, y0])

    def gen_force(u):
        dx, dy, dth = u
        c, s = np.cos(dth), np.sin(dth)
        o = P + np.array([c * (o0[0] - P[0]) - s * (o0[1] - P[1]),
                          s * (o0[0] - P[0]) + c * (o0[1] - P[1])]) + (dx, dy)
        fy, m0, fx = net_static_load(model, (o[0], o[1], th0 + dth), q)
        Pd = P + (dx, dy)
        return np.array([fx, fy, m0 - (Pd[0] * fy - Pd[1] * fx)])

    C = np.zeros((3, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = step
        C[:, j] = -(gen_force(e) - gen_force(-e)) / (2.0 * step)
    return 0.5 * (C + C.T)


def model_damping_matrix(model: Model, point, base_pose=None) -> np.ndarray:
    """The model's own linear hull damping (docs/model.md) of the stowed system about ``point`` (3×3).

    Each body with a hull and ``damping = [c_x, c_y, c_θ]`` contributes
    ``f T_kᵀ diag(c) T_k``, ``f`` its submerged fraction in the stowed pose and
    ``T_k`` the map from the reference point's velocities to its COM's
    (:func:`transform_matrix`). N·s/m, N·s, N·m·s/rad.
    """
    from hmm_core.problem.geometry import area_centroid, clip_below, transform

    s = static_states(model, _stowed_pose(model, base_pose))
    out = np.zeros((3, 3))
    for b in model.bodies:
        if b.hull is None or not np.any(b.damping):
            continue
        sub = clip_below(transform(b.hull, s.origin[b.index], s.angle[b.index]), 0.0)
        f = area_centroid(sub)[0] / b.hull_area if len(sub) >= 3 else 0.0
        T = transform_matrix(s.com[b.index], point)
        out += f * T.T @ np.diag(b.damping) @ T
    return out


# --------------------------------------------------------------------------- linear response

def rao(db: HydroDatabase, M, C, omega=None, extra_damping=None) -> np.ndarray:
    """Linear response amplitude operator per unit wave amplitude, (n, 3) complex.

    ``X(ω) = F(ω) / (−ω² (M + A(ω)) − iω (B(ω) + B_extra) + C)`` about the
    database's reference point, ``exp(−iωt)`` convention; sway and heave in
    m/m, roll in rad/m. ``omega`` defaults to the database's grid (else A, B,
    F are interpolated linearly). ``M`` and ``C`` about the same point (from
    :func:`rigid_body_mass_matrix` and :func:`hydrostatic_stiffness`);
    ``extra_damping`` an optional 3×3 linear damping matrix (N·s/m …).
    """
    if omega is None:
        w, A, B, F = db.omega, db.A, db.B, db.F
    else:
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        A, B, F = db.interp(w)
    Be = np.zeros((3, 3)) if extra_damping is None else np.asarray(extra_damping, dtype=float)
    M = np.asarray(M, dtype=float)
    C = np.asarray(C, dtype=float)
    out = np.empty((len(w), 3), dtype=complex)
    for k, wk in enumerate(w):
        Z = -wk**2 * (M + A[k]) - 1j * wk * (B[k] + Be) + C
        out[k] = np.linalg.solve(Z, F[k])
    return out


def _modes(K, Mt):
    """Eigenvalues ω² and mode shapes of ``K v = ω² Mt v`` (ascending), symmetric parts."""
    from scipy.linalg import eigh

    lam, V = eigh(0.5 * (K + K.T), 0.5 * (Mt + Mt.T))
    return lam, V


def _mode_index(K, V, dof, lam=None):
    """Index of the mode whose potential energy is mostly in ``dof`` (1 heave, 2 roll).

    Modes without stiffness (the free sway, ``λ ≤ 1e-9 max λ``) are never chosen.
    """
    share = []
    top = None if lam is None else float(np.max(lam))
    for k in range(V.shape[1]):
        v = V[:, k]
        e = np.array([v[i] * K[i, i] * v[i] for i in range(3)])
        tot = float(e.sum())
        ok = tot > 0 and (lam is None or lam[k] > 1e-9 * top)
        share.append(e[dof] / tot if ok else -np.inf)
    return int(np.argmax(share))


def natural_periods(db: HydroDatabase, M, C) -> dict:
    """Undamped heave and roll natural periods (s), coupled sway–heave–roll problem.

    ``C v = ω² (M + A) v`` solved three ways: without added mass (A = 0), with
    A∞, and with the frequency-dependent A(ω) at the mode's own frequency
    (the root of ``ω² = λ(ω)``, by Brent's method on the database's grid).
    The mode is named by where its potential energy lies (heave or roll);
    sway has no stiffness and follows roll through the couplings.
    Returns ``{"heave": {...}, "roll": {...}}`` with keys ``dry``, ``A_inf``,
    ``A_omega`` (periods, s) and ``shape`` (the mode at A(ω), largest entry 1).
    """
    M = np.asarray(M, dtype=float)
    C = np.asarray(C, dtype=float)
    out = {}
    for name, dof in (("heave", 1), ("roll", 2)):
        res = {}
        for key, Aw in (("dry", np.zeros((3, 3))), ("A_inf", db.A_inf)):
            lam, V = _modes(C, M + Aw)
            k = _mode_index(C, V, dof, lam)
            res[key] = 2.0 * np.pi / np.sqrt(lam[k])

        def g(w):
            A, _, _ = db.interp(w)
            lam, V = _modes(C, M + A)
            return w * w - lam[_mode_index(C, V, dof, lam)]

        grid = db.omega
        vals = [g(w) for w in grid]
        root = None
        for a, b, fa, fb in zip(grid[:-1], grid[1:], vals[:-1], vals[1:]):
            if fa == 0.0:
                root = a
                break
            if fa * fb < 0.0:
                root = optimize.brentq(g, a, b, xtol=1e-12)
                break
        if root is None:
            raise InputError(db.source, "omega",
                             f"a {name} natural frequency inside the grid "
                             f"[{grid[0]:g}, {grid[-1]:g}] rad/s")
        A, _, _ = db.interp(root)
        lam, V = _modes(C, M + A)
        v = V[:, _mode_index(C, V, dof, lam)]
        res["A_omega"] = 2.0 * np.pi / root
        res["shape"] = v / v[np.argmax(np.abs(v))]
        out[name] = res
    return out


# --------------------------------------------------------------------------- several hulls
@dataclass(frozen=True)
class MultiHydroDatabase:
    """Coupled coefficients of N hulls, 3N dofs ``dofs`` (``b<k>_sway`` …), each hull about
    its own reference point ``references[i]`` (world x, y).

    omega (n,); A, B (n, 3N, 3N); F, F_FK, F_diff (n, 3N) complex; A_inf (3N, 3N);
    C (3N, 3N) the hulls' buoyancy stiffness (block diagonal)."""

    omega: np.ndarray
    A: np.ndarray
    B: np.ndarray
    F: np.ndarray
    F_FK: np.ndarray
    F_diff: np.ndarray
    A_inf: np.ndarray
    C: np.ndarray
    dofs: tuple
    hulls: tuple
    references: np.ndarray
    mesh_size: float
    source: str = "<api>"
    attrs: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.hulls)

    def block(self, X, i, j):
        """The (hull i, hull j) 3 × 3 block of a (…, 3N, 3N) array."""
        return X[..., 3 * i:3 * i + 3, 3 * j:3 * j + 3]


def load_multi(path) -> MultiHydroDatabase:
    """Read a multi-hull database (NetCDF3) with SciPy; its data checksum is checked. Every
    problem is one :class:`InputError` naming the file and the variable."""
    return read_guarded(Path(path), _load_multi, "multi-hull database",
                        "validation/hydro_multi.py")


def _load_multi(path: Path) -> MultiHydroDatabase:
    if not path.is_file():
        raise InputError(path, "<file>", "an existing multi-hull database (.nc)", "not found")
    from scipy.io import netcdf_file
    try:
        nc = netcdf_file(path, "r", mmap=False)
    except Exception as exc:  # noqa: BLE001
        raise InputError(path, "<file>", f"a NetCDF3 file ({type(exc).__name__})") from None
    try:
        v = nc.variables
        attrs = {k: (a.decode() if isinstance(a, bytes) else np.array(a) if np.ndim(a) else
                     (a.item() if hasattr(a, "item") else a)) for k, a in nc._attributes.items()}
        if "dofs" not in attrs:
            raise InputError(path, "dofs", "a multi-hull database (the attribute 'dofs'; a "
                             "single-hull database is read by hmm_core.hydrodynamics.database.load_hydro)")
        stored = attrs.get(CHECKSUM_ATTR)
        if stored is None or stored != data_checksum({k: var.data for k, var in v.items()}):
            raise InputError(path, CHECKSUM_ATTR, "the checksum of the file's data", message=(
                f"its data do not match the checksum it records ({CHECKSUM_ATTR}): the file "
                "is damaged; compute it again with `python validation/hydro.py MODEL "
                "--configuration NAME --out FILE`"))
        for key in ("omega", "added_mass", "radiation_damping", "excitation_force",
                    "Froude_Krylov_force", "diffraction_force", "hydrostatic_stiffness",
                    "influenced_dof", "radiating_dof", "complex"):
            if key not in v:
                raise InputError(path, key, "a variable of Capytaine's dataset (missing)")
        dofs = tuple(str(attrs["dofs"]).split(","))
        infl, rad, cplx = (_text(v[k].data) for k in ("influenced_dof", "radiating_dof",
                                                      "complex"))
        try:
            ii, ir = [infl.index(d) for d in dofs], [rad.index(d) for d in dofs]
        except ValueError:
            raise InputError(path, "influenced_dof", f"the dofs {', '.join(dofs)}", infl) from None
        omega_all = np.array(v["omega"].data, dtype=float)

        def matrix(name, need_omega=True):
            dims = list(v[name].dimensions)
            want = (["omega"] if need_omega else []) + ["influenced_dof", "radiating_dof"]
            if sorted(dims) != sorted(want):
                raise InputError(path, name, f"dimensions {tuple(want)}", tuple(dims))
            a = np.transpose(np.array(v[name].data, dtype=float), [dims.index(d) for d in want])
            return a[..., ii, :][..., :, ir]

        def force(name):
            dims = list(v[name].dimensions)
            want = ["complex", "omega", "wave_direction", "influenced_dof"]
            if sorted(dims) != sorted(want):
                raise InputError(path, name, f"dimensions {tuple(want)}", tuple(dims))
            a = np.transpose(np.array(v[name].data, dtype=float), [dims.index(d) for d in want])
            return (a[cplx.index("re")] + 1j * a[cplx.index("im")])[:, 0, :][:, ii]

        A_all, B_all = matrix("added_mass"), matrix("radiation_damping")
        F_all, FK_all, FD_all = (force(k) for k in ("excitation_force", "Froude_Krylov_force",
                                                    "diffraction_force"))
        C = matrix("hydrostatic_stiffness", need_omega=False)
    finally:
        nc.close()
    inf = np.isinf(omega_all)
    if inf.sum() != 1:
        raise InputError(path, "omega", "the grid with one infinite frequency (A∞)")
    fin = np.flatnonzero(~inf)[np.argsort(omega_all[~inf])]
    labels = tuple(d.rsplit("_", 1)[0] for d in dofs[::3])
    refs = np.column_stack([np.atleast_1d(attrs["hull_reference_x"]),
                            np.atleast_1d(attrs["hull_reference_y"])])
    return MultiHydroDatabase(omega=omega_all[fin], A=A_all[fin], B=B_all[fin], F=F_all[fin],
                              F_FK=FK_all[fin], F_diff=FD_all[fin],
                              A_inf=A_all[np.flatnonzero(inf)[0]], C=C, dofs=dofs,
                              hulls=labels, references=refs,
                              mesh_size=float(attrs.get("mesh_size", np.nan)),
                              source=str(path), attrs=attrs)
