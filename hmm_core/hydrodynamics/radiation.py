"""Radiation memory: the retardation kernel K(t) and its state-space fit (Cummins).

With the Cummins equation the radiation force on the base is

    F_rad(t) = −A∞ ẍ(t) − ∫₀ᵗ K(t − s) ẋ(s) ds,   K(t) = (2/π) ∫₀^∞ B(ω) cos(ωt) dω,

for the 3×3 sway/heave/roll block, ``ẋ = [ẋ, ẏ, θ̇]`` of the database's
reference point. This module computes K from the database's B(ω), checks it
against A(ω) (Ogilvie's relation), and replaces the convolution by a stable
linear state-space model

    ż = A_r z + B_r u,   F_mem = −C_r z,   u = ẋ,

whose impulse response ``C_r exp(A_r t) B_r`` equals K within a stated bound.
numpy and scipy only.

High-frequency tail. B is known on the database's grid up to ω_N. Beyond it
B is continued as ``B(ω_N) (ω_N / ω)^p`` with ``p = 3`` by default: the
asymptote of the radiated wave energy of a wall-sided section in sway and
roll (the radiated wave amplitude tends to a constant times the motion, so
``B ∝ g² / ω³``); heave damping of a flat-bottomed hull decays like
``exp(−2 ω² T / g)`` and is already negligible at ω_N. The tail is integrated
in closed form (cosine integral), and ``B(0) = 0``; between grid points B is
linear and the cosine transform of that piecewise-linear B is exact (Filon).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import linalg, special

#: below this fraction of ``sqrt(peak_ii peak_jj)`` an entry's fit bound is that fraction of
#: the scale, not of its own peak (the deck roll–roll coupling of the spread bay, 7 % of its
#: scale, has no stable fit within 0.3 % of its own peak up to order 40)
COUPLING_SCALE = 0.5
#: entries whose kernel peak is below this fraction of sqrt(peak_ii peak_jj) are not fitted
NEGLIGIBLE = 0.01
#: default error bound of the fit: max |K_fit − K| ≤ FIT_TOLERANCE × max |K| per entry (the
#: model files' default, ``hmm_core.hydrodynamics.spec``: 0.3 %, which the frequency-domain check needs)
from hmm_core.hydrodynamics.spec import FIT_TOLERANCE  # noqa: E402


# --------------------------------------------------------------------------- K(t)

def _tail_cos(a: float, t: np.ndarray, p: int) -> np.ndarray:
    """``∫_a^∞ ω^(−p) cos(ωt) dω`` for p = 2 or 3, t ≥ 0 (closed form with Si, Ci)."""
    t = np.asarray(t, dtype=float)
    out = np.empty_like(t)
    z = t == 0.0
    out[z] = a ** (1 - p) / (p - 1)
    tt = t[~z]
    si, ci = special.sici(a * tt)
    if p == 2:
        out[~z] = np.cos(a * tt) / a - tt * (0.5 * np.pi - si)
    elif p == 3:
        out[~z] = (np.cos(a * tt) / (2 * a * a) - tt * np.sin(a * tt) / (2 * a)
                   + 0.5 * tt * tt * ci)
    else:
        raise ValueError("tail power must be 2 or 3")
    return out


def kernel(omega, B, t, tail_power: int | None = 3) -> np.ndarray:
    """Retardation kernel ``K(t) = (2/π) ∫₀^∞ B(ω) cos(ωt) dω``.

    omega : (n,) ascending positive frequencies, rad/s
    B     : (n, ...) damping on that grid (any trailing shape, e.g. 3×3)
    t     : (m,) times ≥ 0, s
    tail_power : 2, 3 or None (no tail: B = 0 beyond the grid)

    B is taken as 0 at ω = 0, linear between grid points (its transform is
    exact), and ``B(ω_N)(ω_N/ω)^p`` beyond the last point. Returns
    ``(m, ...)``.
    """
    w = np.concatenate([[0.0], np.asarray(omega, dtype=float)])
    Bf = np.asarray(B, dtype=float)
    shape = Bf.shape[1:]
    f = np.concatenate([np.zeros((1,) + shape), Bf]).reshape(len(w), -1)
    t = np.atleast_1d(np.asarray(t, dtype=float))
    h = np.diff(w)
    s = np.diff(f, axis=0) / h[:, None]                       # slopes (n, q)
    a, b = w[:-1], w[1:]
    out = np.empty((len(t), f.shape[1]))
    z = t == 0.0
    # t = 0: trapezoid (exact for piecewise linear)
    out[z] = np.sum(0.5 * h[:, None] * (f[:-1] + f[1:]), axis=0)
    tt = t[~z]
    if len(tt):
        # Σ_k [f sin(ωt)/t]_a^b telescopes to f_N sin(ω_N t)/t
        first = np.outer(np.sin(w[-1] * tt) / tt, f[-1])
        # Σ_k s_k (cos(b t) − cos(a t)) / t² = Σ −2 s_k sin((a+b)t/2) sin(h t/2) / t²
        wgt = -2.0 * np.sin(np.outer(tt, 0.5 * (a + b))) * np.sin(np.outer(tt, 0.5 * h)) \
            / (tt * tt)[:, None]
        out[~z] = first + wgt @ s
    if tail_power is not None:
        out += np.outer(_tail_cos(w[-1], t, tail_power), f[-1] * w[-1] ** tail_power)
    return (2.0 / np.pi) * out.reshape((len(t),) + shape)


def tail_share(omega, B, tail_power: int = 3) -> np.ndarray:
    """Share of ``∫₀^∞ B dω`` (= (π/2) K(0)) that lies in the tail beyond the grid."""
    with_tail = kernel(omega, B, [0.0], tail_power)[0]
    without = kernel(omega, B, [0.0], None)[0]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(with_tail != 0.0, (with_tail - without) / with_tail, 0.0)


def time_grid(t_max: float = 30.0, dt: float = 0.02) -> np.ndarray:
    """Uniform times ``0, dt, …, t_max`` (s) on which the kernel is sampled."""
    return dt * np.arange(int(round(t_max / dt)) + 1)


def _filon_sin_cos(t, K, omega):
    """``∫ K(t) sin(ωt) dt`` and ``∫ K(t) cos(ωt) dt`` over the samples, K linear between them."""
    t = np.asarray(t, dtype=float)
    Kf = np.asarray(K, dtype=float).reshape(len(t), -1)
    h = np.diff(t)
    s = np.diff(Kf, axis=0) / h[:, None]
    w = np.atleast_1d(np.asarray(omega, dtype=float))[:, None]
    a, b = t[:-1][None, :], t[1:][None, :]
    # ∫_a^b (K_a + s (τ − a)) e^{iωτ} dτ, exactly
    ea, eb = np.exp(1j * w * a), np.exp(1j * w * b)
    iw = 1j * w
    I0 = (eb - ea) / iw                                        # ∫ e^{iωτ}
    I1 = ((b - a) * eb) / iw - (eb - ea) / (iw * iw)           # ∫ (τ − a) e^{iωτ}
    val = I0 @ Kf[:-1] + I1 @ s
    return val.imag, val.real


def added_mass_from_kernel(t, K, A_inf, omega) -> np.ndarray:
    """Ogilvie's relation ``A(ω) = A∞ − (1/ω) ∫₀^∞ K(t) sin(ωt) dt`` (shape (len(ω), …))."""
    S, _ = _filon_sin_cos(t, K, omega)
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    shape = np.asarray(K).shape[1:]
    return np.asarray(A_inf)[None] - (S / w[:, None]).reshape((len(w),) + shape)


def damping_from_kernel(t, K, omega) -> np.ndarray:
    """``B(ω) = ∫₀^∞ K(t) cos(ωt) dt`` (the inverse of :func:`kernel`)."""
    _, Cc = _filon_sin_cos(t, K, omega)
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    return Cc.reshape((len(w),) + np.asarray(K).shape[1:])


# --------------------------------------------------------------------------- state-space fit

def era(h, dt: float, order: int):
    """Kung's / ERA realization of a sampled impulse response ``h_k = K(k dt)``.

    Hankel matrix ``H0[i, j] = h[i + j]``, its shift ``H1[i, j] = h[i + j + 1]``,
    SVD ``H0 = U Σ Vᵀ`` truncated to ``order``: ``A_d = Σ^{-1/2} Uᵀ H1 V Σ^{-1/2}``,
    ``b = (Σ^{1/2} Vᵀ)[:, 0]``, ``c = (U Σ^{1/2})[0, :]``, so ``h_k ≈ c A_dᵏ b``.
    The continuous system has ``A = log(A_d) / dt`` (by eigen-decomposition)
    and the same b, c, so ``K(t) ≈ c exp(A t) b`` at the samples. Returns
    ``(A, b, c)`` real, or ``None`` when ``A_d`` has an eigenvalue on or
    outside the unit circle or on the negative real axis (no stable real
    continuous equivalent).
    """
    return _era_order(_hankel_svd(h), dt, order)


def _hankel_svd(h):
    h = np.asarray(h, dtype=float)
    m = (len(h) - 1) // 2
    H0 = linalg.hankel(h[:m], h[m - 1:2 * m - 1])
    H1 = linalg.hankel(h[1:m + 1], h[m:2 * m])
    U, S, Vt = linalg.svd(H0, full_matrices=False)
    return U, S, Vt, H1


def _era_order(svd, dt, order):
    U, S, Vt, H1 = svd
    r = order
    if r > len(S) or S[r - 1] <= 0.0:
        return None
    sq = np.sqrt(S[:r])
    Ad = (U[:, :r].T @ H1 @ Vt[:r].T) / np.outer(sq, sq)
    b = sq * Vt[:r, 0]
    c = U[0, :r] * sq
    lam, V = linalg.eig(Ad)
    if np.any(np.abs(lam) >= 1.0) or np.any((np.abs(lam.imag) < 1e-12) & (lam.real <= 0.0)):
        return None
    A = (V @ np.diag(np.log(lam) / dt) @ linalg.inv(V))
    if np.max(np.abs(A.imag)) > 1e-8 * max(1.0, np.max(np.abs(A.real))):
        return None
    return A.real, b, c


def _impulse(A, b, t):
    """``exp(A t) b`` for all t, (len(t), n), by eigen-decomposition."""
    lam, V = linalg.eig(A)
    coef = linalg.solve(V, b.astype(complex))
    return (np.exp(np.outer(t, lam)) * coef[None, :]) @ V.T


@dataclass
class EntryFit:
    """The fit of one kernel entry ``K[i, j]`` (force on dof i, velocity of dof j)."""

    i: int
    j: int
    order: int
    peak: float          # max |K_ij| over the samples
    error: float         # max |K_fit − K_ij| over the samples
    A: np.ndarray
    b: np.ndarray
    c: np.ndarray


@dataclass
class RadiationStateSpace:
    """Stable state-space model of the radiation memory (block-diagonal, one block per entry).

    ``ż = A z + B u``, ``F_mem = −C z`` with ``u = [ẋ, ẏ, θ̇]`` of the
    reference point (m/s, m/s, rad/s) and ``F_mem`` (N, N, N·m). The memory
    term is ``−∫ K(t − s) u(s) ds``; ``C exp(A t) B`` is the fitted kernel.

    A : (n, n), B : (n, d), C : (d, n); d = 3 per hull (3N for N hulls: ``u`` and
    ``F_mem`` then stack the hulls' sway, heave, roll, each at its own reference point)
    entries : the fitted entries; entries not listed were negligible (§ NEGLIGIBLE)
    tolerance : the error bound the orders were chosen for (fraction of each entry's peak)
    t, K : the kernel samples fitted (s; (m, 3, 3))
    A_shift : (d, d) the added mass the time domain adds to the database's A∞ so that
        ``A∞ + A_shift − Im K̂_fit(ω)/ω`` is the database's A(ω) on its grid
        (:func:`added_mass_shift`); None: not computed (no database A(ω) given)
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    entries: list = field(default_factory=list)
    tolerance: float = FIT_TOLERANCE
    t: np.ndarray | None = None
    K: np.ndarray | None = None
    negligible: dict = field(default_factory=dict)
    A_shift: np.ndarray | None = None

    @property
    def order(self) -> int:
        return self.A.shape[0]

    def kernel(self, t) -> np.ndarray:
        """Fitted kernel ``C exp(A t) B`` at times t, (len(t), 3, 3)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        d = self.C.shape[0]
        out = np.zeros((len(t), d, d))
        for e in self.entries:
            out[:, e.i, e.j] = (_impulse(e.A, e.b, t) @ e.c).real
        return out

    def derivative(self, z, u) -> np.ndarray:
        """``ż = A z + B u`` (the states' right-hand side for an integrator)."""
        return self.A @ z + self.B @ u

    def force(self, z) -> np.ndarray:
        """Memory force ``−C z`` on sway, heave, roll (N, N, N·m)."""
        return -(self.C @ z)

    def response(self, t, u) -> np.ndarray:
        """Memory force for a velocity history ``u`` (len(t), 3) sampled at uniform ``t``.

        Exact for ``u`` linear between samples (first-order hold: the
        augmented matrix exponential), from z(0) = 0. Returns (len(t), 3).
        """
        t = np.asarray(t, dtype=float)
        u = np.asarray(u, dtype=float)
        dt = t[1] - t[0]
        n = self.order
        d = self.C.shape[0]
        # d/dt [z, u, u̇] with u̇ constant over a step
        Maug = np.zeros((n + 2 * d, n + 2 * d))
        Maug[:n, :n] = self.A
        Maug[:n, n:n + d] = self.B
        Maug[n:n + d, n + d:] = np.eye(d)
        E = linalg.expm(Maug * dt)
        Ez, Eu, Ed = E[:n, :n], E[:n, n:n + d], E[:n, n + d:]
        z = np.zeros(n)
        out = np.zeros((len(t), d))
        for k in range(len(t) - 1):
            du = (u[k + 1] - u[k]) / dt
            z = Ez @ z + Eu @ u[k] + Ed @ du
            out[k + 1] = -(self.C @ z)
        return out

    def frequency_response(self, omega) -> np.ndarray:
        """``∫₀^∞ K_fit(t) e^{iωt} dt = −C (A + iω I)⁻¹ B`` (len(ω), d, d).

        Its real part is the fit's B(ω), its imaginary part ``ω (A∞ − A(ω))``. Computed
        entry by entry (the model is block-diagonal, one block per fitted entry)."""
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        if not self.entries and self.order:            # a bare (A, B, C): the full solve
            eye = np.eye(self.order)
            return np.array([-(self.C @ linalg.solve(self.A + 1j * wk * eye, self.B))
                             for wk in w])
        d = self.C.shape[0]
        out = np.zeros((len(w), d, d), dtype=complex)
        for e in self.entries:
            eye = np.eye(e.order)
            out[:, e.i, e.j] = [-(e.c @ linalg.solve(e.A + 1j * wk * eye, e.b)) for wk in w]
        return out


def added_mass_shift(fit, omega, A, A_inf) -> np.ndarray:
    """The constant added mass that makes a fit's A(ω) the database's on its grid.

    The time domain's added mass at ω is ``A∞ − Im K̂_fit(ω)/ω`` (Ogilvie). With A∞ from
    the BEM's infinite-frequency solve and K from B(ω) known only up to the grid's last
    frequency ω_N, the two disagree in the band by what the radiation above ω_N adds to
    A(ω) − A∞ (Kramers–Kronig: ``(2/π) ∫ B(ν) / (ν² − ω²) dν``, nearly constant for
    ω ≪ ω_N): the spread bay's 5 cm deep decks still radiate at 5 rad/s, and there the gap
    is 4 % of the base's sway and the decks' roll added mass. The shift is, entry by entry,
    the median over the grid of ``A(ω) − (A∞ − Im K̂_fit(ω)/ω)`` (a median: a lightly damped
    resonance that the kernel's window cuts, the gap bay's piston mode, does not pull it).

    omega (n,), A (n, d, d) the database's symmetrised added mass, A_inf (d, d) its
    symmetrised A∞. Returns (d, d), symmetric."""
    w = np.asarray(omega, dtype=float)
    A_fit = np.asarray(A_inf, dtype=float)[None] - fit.frequency_response(w).imag / w[:, None, None]
    S = np.median(np.asarray(A, dtype=float) - A_fit, axis=0)
    return 0.5 * (S + S.T)


def convolution(t, K, u) -> np.ndarray:
    """Direct memory force ``−∫₀ᵗ K(t − s) u(s) ds`` on a uniform grid (trapezoid).

    t : (m,) uniform, K : (m, 3, 3) on the same grid (K(t_k)), u : (m, 3).
    """
    t = np.asarray(t, dtype=float)
    dt = t[1] - t[0]
    K = np.asarray(K, dtype=float)
    u = np.asarray(u, dtype=float)
    out = np.zeros((len(t), K.shape[1]))
    for n in range(1, len(t)):
        Kr = K[n::-1]                       # K(t_n − s_k), k = 0..n
        w = np.full(n + 1, dt)
        w[0] = w[-1] = 0.5 * dt
        out[n] = -np.einsum("k,kij,kj->i", w, Kr, u[:n + 1])
    return out


def fit_state_space(t, K, *, tolerance: float = FIT_TOLERANCE, max_order: int = 24,
                    fit_dt: float | None = None) -> RadiationStateSpace:
    """Fit every entry of K that matters by ERA, with the smallest order meeting the bound.

    t : (m,) uniform times from 0 (s); K : (m, d, d) the kernel there (d = 3N for N hulls:
    the coupled kernel, every hull's entries and the couplings between hulls).
    An entry (i, j) matters when ``max|K_ij| ≥ NEGLIGIBLE · sqrt(max|K_ii| max|K_jj|)``;
    the others are left out (their peak is recorded in ``negligible``). For an
    entry that matters, orders 1, 2, … ``max_order`` are tried: ERA on the
    samples decimated to ``fit_dt`` (default: the samples' own step), then the
    output vector c refitted by least squares on all samples; the first order
    whose continuous system is stable and whose max |K_fit − K_ij| over all
    samples is ≤ ``tolerance`` · max(max |K_ij|, :data:`COUPLING_SCALE` · sqrt(max|K_ii|
    max|K_jj|)) is kept (a weak coupling, below half the scale of its diagonal entries, is
    bounded by that scale: the memory force it adds is what matters). Symmetric pairs
    (K_ij = K_ji by reciprocity) are fitted once, on their mean, and used for
    both. Raises ValueError when no order up to ``max_order`` meets the bound.
    """
    t = np.asarray(t, dtype=float)
    K = np.asarray(K, dtype=float)
    dt = t[1] - t[0]
    step = 1 if fit_dt is None else max(1, int(round(fit_dt / dt)))
    peak = np.max(np.abs(K), axis=0)
    d = K.shape[1]
    entries, negligible = [], {}
    for i in range(d):
        for j in range(i, d):
            scale = np.sqrt(peak[i, i] * peak[j, j])
            if scale == 0.0 or max(peak[i, j], peak[j, i]) < NEGLIGIBLE * scale:
                negligible[(i, j)] = max(peak[i, j], peak[j, i])
                if i != j:
                    negligible[(j, i)] = negligible[(i, j)]
                continue
            k_ij = 0.5 * (K[:, i, j] + K[:, j, i])
            pk = float(np.max(np.abs(k_ij)))
            bound = tolerance * max(pk, COUPLING_SCALE * scale)
            best = None
            svd = _hankel_svd(k_ij[::step])
            for order in range(1, max_order + 1):
                res = _era_order(svd, dt * step, order)
                if res is None:
                    continue
                A, b, _ = res
                Phi = _impulse(A, b, t).real
                c, *_ = linalg.lstsq(Phi, k_ij)
                err = float(np.max(np.abs(Phi @ c - k_ij)))
                if err <= bound:
                    best = (order, err, A, b, c)
                    break
            if best is None:
                raise ValueError(f"no stable fit of K[{i},{j}] within {tolerance:.0%} of its "
                                 f"peak up to order {max_order}")
            order, err, A, b, c = best
            for (p, q) in ([(i, j)] if i == j else [(i, j), (j, i)]):
                entries.append(EntryFit(p, q, order, pk, err, A, b, c))
    n = sum(e.order for e in entries)
    Ar, Br, Cr = np.zeros((n, n)), np.zeros((n, d)), np.zeros((d, n))
    k = 0
    for e in entries:
        sl = slice(k, k + e.order)
        Ar[sl, sl] = e.A
        Br[sl, e.j] = e.b
        Cr[e.i, sl] = e.c
        k += e.order
    return RadiationStateSpace(A=Ar, B=Br, C=Cr, entries=entries, tolerance=tolerance, t=t,
                               K=K, negligible=negligible)
