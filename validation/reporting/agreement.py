"""How far apart are two engines' result tables?

numpy is imported by :func:`compare_frames` only: compare.py's ``--help`` reads the tiers
from here and answers without numpy (docs/cli.md, "The listings answer at once").
"""
from __future__ import annotations

#: the quantities users read (sway and heave in m, roll in deg; M2…Mn in kN·m)
QUANTITIES = ("sway", "heave", "roll")

#: engines that integrate with error control at tight accuracy (the integration reference)
REFERENCE_INTEGRATORS = frozenset({"drake-native"})

#: agreement tiers, as a fraction of each signal's range (shared with the tests).
#: ``integration``: an RK4 engine (fixed dt = 0.005 s) against the error-controlled
#: reference; the difference is RK4's truncation error, at most 4.6e-5 of range on the
#: 53 paper cases (``python -m validation.integration --suite paper``), and 1e-4 is also the
#: convergence criterion of the results (docs/conventions.md, "Integration tier")
TOLERANCE = {"exact": 1e-8, "native": 1e-6, "integration": 1e-4}


def tier(a: str, b: str) -> str:
    """The tier of an engine pair.

    ``integration`` when exactly one of the two is an error-controlled reference
    (:data:`REFERENCE_INTEGRATORS`), ``native`` when either steps itself, else ``exact``.
    """
    if (a in REFERENCE_INTEGRATORS) != (b in REFERENCE_INTEGRATORS):
        return "integration"
    return "native" if "native" in a or "native" in b else "exact"


def quantities(frame, only=None) -> list[str]:
    """The compared quantities of a result table: sway, heave, roll, M2…Mn; with ``only`` (the
    names of ``--quantities``), those of them the table has, in the table's order."""
    qs = list(QUANTITIES) + [c for c in frame.columns if c.startswith("M")]
    return qs if only is None else [q for q in qs if q in set(only)]


def model_quantities(n_bodies: int) -> list[str]:
    """Every quantity of a model's result tables: sway, heave, roll, M2…Mn (n bodies)."""
    return list(QUANTITIES) + [f"M{i}" for i in range(2, n_bodies + 1)]


def tolerances(overrides: dict | None = None) -> dict:
    """The tiers' tolerances with ``overrides`` (``{tier: fraction of range}``) applied."""
    return {**TOLERANCE, **(overrides or {})}


def compare_frames(ref, other, only=None) -> dict:
    """Per quantity (every one, or those of ``only``): ``max_abs`` |Δ|, ``rel_range`` =
    max |Δ| / range of ``ref``, ``rms``."""
    import numpy as np

    n = min(len(ref), len(other))
    out = {}
    for q in quantities(ref, only):
        a, b = ref[q].to_numpy()[:n], other[q].to_numpy()[:n]
        d = b - a
        span = float(np.ptp(a)) if n else 0.0
        mx = float(np.max(np.abs(d))) if n else float("nan")
        out[q] = {"max_abs": mx, "rel_range": mx / span if span > 0 else (0.0 if mx == 0 else np.inf),
                  "rms": float(np.sqrt(np.mean(d * d))) if n else float("nan")}
    return out
