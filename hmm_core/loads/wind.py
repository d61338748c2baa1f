"""Fluctuating wind: Davenport spectrum and its AR(p) simulation (docs/model.md §5.6)."""
from __future__ import annotations

import warnings

import numpy as np
from scipy import integrate, linalg, signal

BURN_IN = 1000  # AR samples discarded before t = 0


def davenport(n, v10: float, K: float):
    """One-sided Davenport spectrum ``S(n)`` (m²/s² per Hz), ``n`` in Hz (> 0)."""
    n = np.asarray(n, dtype=float)
    x = 1200.0 * n / v10
    return 4.0 * K * v10 ** 2 * x ** 2 / (n * (1.0 + x ** 2) ** (4.0 / 3.0))


def davenport_variance(v10: float, K: float) -> float:
    """Closed form ``∫ S(n) dn = 6 K v10²``."""
    return 6.0 * K * v10 ** 2


def autocorrelation(lags, v10: float, K: float):
    """``R(τ) = ∫₀^∞ S(n) cos(2π n τ) dn`` at the given lags (s).

    Written in ``x = 1200 n / v10``: ``R = 4 K v10² ∫ x (1+x²)^(-4/3) cos(ω x) dx``
    with ``ω = 2π τ v10 / 1200``; the oscillatory tail is done by QUADPACK's QAWF.
    """
    out = []
    scale = 4.0 * K * v10 ** 2
    f = lambda x: x * (1.0 + x * x) ** (-4.0 / 3.0)  # noqa: E731
    for tau in np.atleast_1d(np.asarray(lags, dtype=float)):
        if tau == 0.0:
            out.append(davenport_variance(v10, K))
            continue
        w = 2.0 * np.pi * abs(tau) * v10 / 1200.0
        val, _ = integrate.quad(f, 0.0, np.inf, weight="cos", wvar=w, limlst=200)
        out.append(scale * val)
    return np.array(out)


class ARFitError(ValueError):
    """The AR(p) model cannot be fitted to the spectrum at this step and order."""


def ar_coefficients(v10: float, K: float, dt: float, order: int):
    """Yule–Walker AR(p) coefficients ``ψ_1..ψ_p`` and the noise std ``σ_N``.

    Raises :class:`ARFitError` when the fit is not usable: an autocorrelation
    integral that QUADPACK cannot converge (very small ``v10 · dt``), a
    singular Toeplitz system, a non-positive noise variance or a
    non-stationary AR polynomial.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("error", integrate.IntegrationWarning)
        try:
            R = autocorrelation(np.arange(order + 1) * dt, v10, K)
        except integrate.IntegrationWarning:
            raise ARFitError(f"the autocorrelation integral does not converge at lags of "
                             f"{dt:g} s with v10 = {v10:g} m/s") from None
    if not np.all(np.isfinite(R)):
        raise ARFitError("the autocorrelation is not finite")
    try:
        psi = linalg.solve_toeplitz(R[:-1], R[1:])
    except (np.linalg.LinAlgError, ValueError):
        raise ARFitError(f"the Yule-Walker system of order {order} is singular at dt = "
                         f"{dt:g} s") from None
    var = R[0] - float(psi @ R[1:])
    if not (np.all(np.isfinite(psi)) and var > 0.0):
        raise ARFitError(f"AR({order}) at dt = {dt:g} s gives a non-positive noise variance "
                         f"{var:.3g}")
    roots = np.roots(np.concatenate(([1.0], -psi)))
    if roots.size and not np.max(np.abs(roots)) < 1.0:
        raise ARFitError(f"AR({order}) at dt = {dt:g} s is not stationary (a root of modulus "
                         f"{np.max(np.abs(roots)):.6g} >= 1)")
    return psi, float(np.sqrt(var))


def ar_series(v10: float, K: float, dt: float, order: int, seed: int, n_samples: int):
    """``n_samples`` values of ``v'`` at ``t = 0, dt, 2dt, …`` (m/s), after burn-in."""
    psi, sigma = ar_coefficients(v10, K, dt, order)
    noise = np.random.default_rng(seed).standard_normal(BURN_IN + n_samples)
    v = signal.lfilter([sigma], np.concatenate(([1.0], -psi)), noise)
    return v[BURN_IN:]


class WindSeries:
    """Total wind speed ``v(t) = mean + v'(t)``, ``v'`` linearly interpolated.

    Generated once per scenario for ``0 <= t <= t_end`` and shared by all engines.
    """

    def __init__(self, mean: float, fluct=None, t_end: float = 0.0):
        self.mean = float(mean)
        self.dt = None
        self.values = None
        if fluct is not None:
            n = int(np.ceil(t_end / fluct.dt)) + 3
            self.dt = float(fluct.dt)
            self.values = ar_series(fluct.v10, fluct.K, fluct.dt, fluct.order, fluct.seed, n)

    def __call__(self, t: float) -> float:
        if self.values is None:
            return self.mean
        u = t / self.dt
        i = int(u)
        if i < 0:
            return self.mean + float(self.values[0])
        if i >= len(self.values) - 1:
            return self.mean + float(self.values[-1])
        f = u - i
        return self.mean + float((1.0 - f) * self.values[i] + f * self.values[i + 1])
