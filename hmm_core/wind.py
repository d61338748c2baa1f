"""Fluctuating wind: Davenport spectrum and its AR(p) simulation (MODEL.md §5.6)."""
from __future__ import annotations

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


def ar_coefficients(v10: float, K: float, dt: float, order: int):
    """Yule–Walker AR(p) coefficients ``ψ_1..ψ_p`` and the noise std ``σ_N``."""
    R = autocorrelation(np.arange(order + 1) * dt, v10, K)
    psi = linalg.solve_toeplitz(R[:-1], R[1:])
    var = R[0] - float(psi @ R[1:])
    if not var > 0.0:
        raise ValueError(f"AR({order}) at dt = {dt} s gives a non-positive noise variance {var}")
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
