"""Fluctuating wind (docs/model.md §5.6) and prescribed spreading (§4)."""
import numpy as np
import pytest
from scipy import signal

from hmm_core.loads.schedule import Schedule, Stage, named_stages
from hmm_core.loads.wind import (WindSeries, ar_coefficients, ar_series, autocorrelation, davenport,
                           davenport_variance)
from hmm_core.problem.scenario import Fluctuating

V10, K = 23.6, 0.03


def test_autocorrelation_at_zero_is_closed_form_variance():
    # 6 K v10^2 = ∫ S(n) dn; check the quadrature of S against the closed form too
    from scipy import integrate
    num, _ = integrate.quad(lambda n: davenport(n, V10, K), 0, np.inf, limit=500)
    assert num == pytest.approx(6 * K * V10 ** 2, rel=1e-6)
    assert autocorrelation([0.0], V10, K)[0] == pytest.approx(6 * K * V10 ** 2, rel=1e-12)


def test_long_series_variance_within_10_percent():
    v = ar_series(V10, K, 0.1, 4, seed=0, n_samples=400_000)
    assert abs(v.mean()) < 0.05 * np.sqrt(davenport_variance(V10, K))
    assert v.var() == pytest.approx(davenport_variance(V10, K), rel=0.10)


def test_ar_series_reproduces_its_autocorrelation_at_fitted_lags():
    dt, p = 0.1, 4
    v = ar_series(V10, K, dt, p, seed=1, n_samples=400_000)
    R = autocorrelation(np.arange(p + 1) * dt, V10, K)
    emp = [np.mean(v[: len(v) - k] * v[k:]) for k in range(p + 1)]
    assert np.allclose(emp, R, rtol=0.1)


def test_spectrum_follows_davenport_in_band():
    """Welch PSD of the AR(4) series at dt = 0.1 s within a factor 2 of Davenport for 0.02–1 Hz.

    Band and factor are the stated acceptance of the AR(p) approximation: below
    0.02 Hz a 4th-order model fitted to lags up to 0.4 s cannot follow the
    spectrum's peak; above 1 Hz the 5 Hz Nyquist limit distorts it.
    """
    dt = 0.1
    v = ar_series(V10, K, dt, 4, seed=2, n_samples=2 ** 20)
    f, P = signal.welch(v, fs=1 / dt, nperseg=2 ** 14)
    band = (f >= 0.02) & (f <= 1.0)
    ratio = P[band] / davenport(f[band], V10, K)
    assert np.all(ratio > 0.5) and np.all(ratio < 2.0), (ratio.min(), ratio.max())


def test_same_seed_same_series_other_seed_other_series():
    a = ar_series(V10, K, 0.1, 4, seed=5, n_samples=1000)
    b = ar_series(V10, K, 0.1, 4, seed=5, n_samples=1000)
    c = ar_series(V10, K, 0.1, 4, seed=6, n_samples=1000)
    assert np.array_equal(a, b)
    assert np.max(np.abs(a - c)) > 1.0


def test_wind_series_interpolates_linearly_and_adds_mean():
    w = WindSeries(5.0, Fluctuating(seed=3), t_end=10.0)
    assert w(0.3) == pytest.approx(5.0 + w.values[3], rel=1e-12)
    assert w(0.35) == pytest.approx(5.0 + 0.5 * (w.values[3] + w.values[4]), rel=1e-12)


def test_ar_coefficients_noise_variance_positive():
    psi, sigma = ar_coefficients(V10, K, 0.1, 4)
    R = autocorrelation(np.arange(5) * 0.1, V10, K)
    assert sigma ** 2 == pytest.approx(R[0] - psi @ R[1:], rel=1e-12)
    assert sigma > 0


@pytest.mark.parametrize("profile", ["quintic", "cycloidal"])
def test_schedule_derivatives_are_exact(profile):
    sch = Schedule(4, [Stage(1, 1.0, 4.0, 2.0), Stage(1, 3.0, 5.0, -1.0), Stage(3, 0.5, 2.5, 0.7)],
                   profile)
    h = 1e-5
    for t in np.linspace(0.0, 6.0, 61):
        q, qd, qdd = sch(t)
        qp, qdp, _ = sch(t + h)
        qm, qdm, _ = sch(t - h)
        assert np.allclose((qp - qm) / (2 * h), qd, atol=1e-6)
        assert np.allclose((qdp - qdm) / (2 * h), qdd, atol=1e-4)
    q, qd, qdd = sch(10.0)
    assert np.allclose(q, [0, 1.0, 0, 0.7], atol=1e-15) and not qd.any() and not qdd.any()


def test_quintic_has_zero_rate_and_acceleration_at_ends():
    sch = Schedule(2, [Stage(1, 0.0, 2.0, 1.0)], "quintic")
    for t in (0.0, 2.0):
        _, qd, qdd = sch(t)
        assert qd[1] == 0.0 and qdd[1] == 0.0
    assert sch(1.0)[0][1] == pytest.approx(0.5, abs=1e-15)


@pytest.mark.parametrize("form,windows", [
    ("sequential", {3: (0.0, 0.25), 4: (0.25, 0.5), 2: (0.5, 1.0)}),
    ("synchronous", {3: (0.0, 0.5), 4: (0.5, 1.0), 2: (0.5, 1.0)}),
])
def test_named_forms_spread_the_paper_system(form, windows):
    """What a named form does, observed on the schedule and the geometry: each joint moves only
    inside its window (fractions of T = 60 s: q̇ ≠ 0 strictly inside, q̇ = 0 outside), and at
    t = T the paper's system is spread: q2 = +180°, q3 = q4 = −90°, and the three decks lie
    flush (tops at the base's deck height 1.64 m) side by side, deck2 over x ∈ [−4.95, −1.65],
    deck4 over [1.65, 4.95] (base frame, m)."""
    from conftest import PAPER
    from hmm_core.loads.hydrostatics import body_poses
    from hmm_core.problem.geometry import transform
    from hmm_core.problem.model import load_model
    from hmm_core.loads.schedule import Schedule

    T = 60.0
    model = load_model(PAPER)
    sch = Schedule(model.n, named_stages(form, T))
    for joint, (a, b) in windows.items():
        for u in np.linspace(0.0, 1.0, 81):
            qd = sch(u * T)[1][joint - 1]
            if a + 1e-9 < u < b - 1e-9:
                assert qd != 0.0, (joint, u)
            else:
                assert qd == 0.0, (joint, u)
    q = sch(T)[0]
    assert np.degrees(q[1:]) == pytest.approx([180.0, -90.0, -90.0], abs=1e-12)
    origin, angle = body_poses(model, (0.0, 0.0, 0.0), q)
    boxes = {}
    for b in model.bodies:
        if b.hull is not None:
            w = transform(b.hull, origin[b.index], angle[b.index])
            boxes[b.name] = (w[:, 0].min(), w[:, 0].max(), w[:, 1].max())
    assert boxes["deck2"] == pytest.approx((-4.95, -1.65, 1.64), abs=1e-12)
    assert boxes["deck4"] == pytest.approx((1.65, 4.95, 1.64), abs=1e-12)
    assert boxes["base"] == pytest.approx((-1.65, 1.65, 1.64), abs=1e-12)
