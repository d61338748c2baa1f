"""Irregular beam seas: a JONSWAP or Pierson–Moskowitz sea state as a sum of regular waves.

A sea state of significant wave height ``H_s`` and peak period ``T_p`` (``ω_p = 2π/T_p``) has
the one-sided spectrum (DNV-RP-C205, 2021, §3.5.5):

* Pierson–Moskowitz: ``S_PM(ω) = (5/16) H_s² ω_p⁴ ω⁻⁵ exp(−(5/4)(ω_p/ω)⁴)`` (m²·s/rad),
  whose area is exactly ``H_s²/16``;
* JONSWAP: ``S_J(ω) = A_γ S_PM(ω) γ^exp(−(ω − ω_p)²/(2 σ² ω_p²))``, ``σ = 0.07`` for ``ω ≤ ω_p``
  and 0.09 above, ``A_γ = 1 − 0.287 ln γ`` (the normalisation that keeps the area near
  ``H_s²/16``), peak enhancement ``γ`` (3.3 by default; γ = 1 is Pierson–Moskowitz).

The time series is ``η(0, t) = Σ_k a_k cos(ω_k t − φ_k)`` over ``n`` components: the band
``[ω_lo, ω_hi]`` cut into ``n`` equal bins of width Δω, one frequency drawn uniformly in each
bin (so the series does not repeat with the period 2π/Δω), ``a_k = sqrt(2 ∫_bin S dω)`` (the
bin's area: the components carry the band's energy exactly, whatever the draw) and random
phases ``φ_k``, all from ``numpy.random.default_rng(seed)``: the same seed, the same
sea. Each component is a regular wave of the BEM excitation (``F(ω_k) a_k e^{iφ_k}``), so
every engine sees the same sum (``hmm_core.compiled.kernels.hull_forces``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SPECTRA = ("jonswap", "pierson-moskowitz")


def spectrum(kind: str, omega, Hs: float, Tp: float, gamma: float = 3.3) -> np.ndarray:
    """The one-sided wave spectrum ``S(ω)`` (m²·s/rad) at ``omega`` (rad/s, > 0)."""
    w = np.asarray(omega, dtype=float)
    wp = 2.0 * math.pi / Tp
    pm = (5.0 / 16.0) * Hs ** 2 * wp ** 4 * w ** -5.0 * np.exp(-1.25 * (wp / w) ** 4)
    if kind == "pierson-moskowitz":
        return pm
    if kind != "jonswap":
        raise ValueError(f"unknown spectrum {kind!r}")
    sigma = np.where(w <= wp, 0.07, 0.09)
    peak = gamma ** np.exp(-((w - wp) ** 2) / (2.0 * sigma ** 2 * wp ** 2))
    return (1.0 - 0.287 * math.log(gamma)) * pm * peak


@dataclass(frozen=True)
class SeaState:
    """An irregular sea of ``spectrum`` (:data:`SPECTRA`): ``Hs`` (m), ``Tp`` (s), ``gamma``
    (JONSWAP), ``seed``, ``components``, and the band ``[omega_min, omega_max]`` (rad/s; None:
    ``0.5 ω_p`` to ``3.5 ω_p``, cut to the BEM database's grid by :meth:`components_in`)."""

    spectrum: str
    Hs: float
    Tp: float
    gamma: float = 3.3
    seed: int = 0
    components: int = 200
    omega_min: float | None = None
    omega_max: float | None = None

    def band(self) -> tuple[float, float]:
        wp = 2.0 * math.pi / self.Tp
        return (0.5 * wp if self.omega_min is None else float(self.omega_min),
                3.5 * wp if self.omega_max is None else float(self.omega_max))

    def components_in(self, lo: float, hi: float):
        """``(ω (n,), a (n,), φ (n,), captured)``: the components within the band cut to
        ``[lo, hi]`` (a database's grid), and the fraction of the spectrum's area ``m0`` they
        carry (``Σ a²/2`` against ``∫₀^∞ S dω``)."""
        w0, w1 = self.band()
        w0, w1 = max(w0, lo), min(w1, hi)
        if not w1 > w0:
            return np.zeros(0), np.zeros(0), np.zeros(0), 0.0
        n = int(self.components)
        dw = (w1 - w0) / n
        rng = np.random.default_rng(int(self.seed))
        w = w0 + dw * (np.arange(n) + rng.uniform(0.0, 1.0, n))
        phase = rng.uniform(0.0, 2.0 * math.pi, n)
        # each bin's area (32 trapezoids), so that Σ a²/2 is the band's area whatever the draw
        sub = w0 + dw * np.linspace(0.0, 1.0, 33)[None, :] + dw * np.arange(n)[:, None]
        area = np.trapezoid(spectrum(self.spectrum, sub, self.Hs, self.Tp, self.gamma), sub,
                            axis=1)
        a = np.sqrt(2.0 * area)
        return w, a, phase, float(np.sum(area) / self.m0())

    def m0(self) -> float:
        """``∫₀^∞ S dω`` (m²), by the trapezoid on a fine grid out to 20 ω_p."""
        wp = 2.0 * math.pi / self.Tp
        w = np.linspace(0.05 * wp, 20.0 * wp, 200001)
        return float(np.trapezoid(spectrum(self.spectrum, w, self.Hs, self.Tp, self.gamma), w))

    def elevation(self, t, lo: float = 0.0, hi: float = math.inf) -> np.ndarray:
        """``η(0, t)`` (m) of the components in ``[lo, hi]``."""
        w, a, ph, _ = self.components_in(lo, hi)
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return (a[None, :] * np.cos(w[None, :] * t[:, None] - ph[None, :])).sum(axis=1)
