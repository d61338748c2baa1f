"""Radiation memory (hmm_core.hydrodynamics.radiation): the kernel transform, the state-space fit,
and their consistency on the shipped database of the paper's model."""
import numpy as np
import pytest

from hmm_core.hydrodynamics import radiation as R
from hmm_core.hydrodynamics.database import load_hydro

from conftest import ROOT

DB = ROOT / "models" / "paper_4body.hydro.nc"


# --------------------------------------------------------------------------- closed forms

def _damped_cos(a, b):
    """K(t) = exp(−a t) cos(b t); its cosine and sine transforms in closed form."""
    def K(t):
        return np.exp(-a * t) * np.cos(b * t)

    def Bw(w):   # ∫₀^∞ K cos(ωt) dt
        return 0.5 * (a / (a * a + (w - b) ** 2) + a / (a * a + (w + b) ** 2))

    def Sw(w):   # ∫₀^∞ K sin(ωt) dt
        return 0.5 * ((w - b) / (a * a + (w - b) ** 2) + (w + b) / (a * a + (w + b) ** 2))

    return K, Bw, Sw


def test_tail_integrals_match_quadrature():
    from scipy import integrate

    for p in (2, 3):
        for t in (0.0, 0.4, 3.0):
            if t == 0.0:
                ref = integrate.quad(lambda w: w ** -p, 8.0, np.inf)[0]
            else:
                ref = integrate.quad(lambda w: w ** -p, 8.0, np.inf, weight="cos", wvar=t)[0]
            got = R._tail_cos(8.0, np.array([t]), p)[0]
            assert got == pytest.approx(ref, rel=1e-7, abs=1e-12)


def test_kernel_of_a_known_damping_is_its_cosine_transform():
    # B(ω) = ∫₀^∞ K cos(ωt) dt of K = exp(−a t) cos(b t), sampled like a BEM grid;
    # kernel() is the inverse cosine transform (2/π) ∫₀^∞ B cos(ωt) dω
    a, b = 0.6, 2.0
    K, Bw, _ = _damped_cos(a, b)
    w = 0.05 * np.arange(1, 801)          # 0.05 … 40 rad/s: B(40) is 4e-4 of its peak
    t = np.linspace(0.0, 12.0, 241)
    Kt = R.kernel(w, Bw(w), t, tail_power=2)
    # B(0) = a/(a²+b²) ≠ 0 here while kernel() assumes B(0) = 0: the first segment is
    # then wrong by ≤ ½ B(0) Δω over [0, Δω], i.e. ≤ (2/π) · ½ · 0.14 · 0.05 = 2.2e-3
    err = np.max(np.abs(Kt - K(t)))
    assert err < 4e-3 * np.max(np.abs(K(t)))


def test_ogilvie_on_a_closed_form():
    # A(ω) − A∞ = −(1/ω) ∫ K sin ωt: the Filon integration of sampled K against the closed form
    a, b = 0.5, 1.5
    K, _, Sw = _damped_cos(a, b)
    t = R.time_grid(60.0, 0.01)
    w = np.linspace(0.2, 6.0, 30)
    got = R.added_mass_from_kernel(t, K(t), 0.0, w)
    ref = -Sw(w) / w
    # piecewise-linear K: error O(dt² K'' / 12) per unit time, and exp(−30) truncation
    assert np.max(np.abs(got - ref)) < 1e-4 * np.max(np.abs(ref))


def test_era_recovers_an_exact_state_space_kernel():
    # a kernel that is exactly of order 4 (two damped modes) is realised at order 4
    t = R.time_grid(30.0, 0.05)
    k = 3.0 * np.exp(-0.4 * t) * np.cos(1.7 * t) - 1.2 * np.exp(-1.1 * t) * np.sin(0.6 * t)
    A, b, c = R.era(k, 0.05, 4)
    fit = (R._impulse(A, b, t) @ c).real
    assert np.max(np.abs(fit - k)) < 1e-8 * np.max(np.abs(k))
    assert np.all(np.linalg.eigvals(A).real < 0.0)
    assert sorted(np.round(np.linalg.eigvals(A).real, 6)) == [-1.1, -1.1, -0.4, -0.4]


def test_added_mass_shift_recovers_a_known_offset_of_a_inf():
    """K(t) = k e^{−αt} (order 1, exact) has ``K̂(ω) = k (α + iω)/(α² + ω²)``, so its added
    mass is ``A(ω) = A∞ − k/(α² + ω²)`` (Ogilvie). A database whose A∞ is off by δ from the
    A∞ that its A(ω) and this kernel imply gets the shift δ back, to round-off; a narrow
    resonance on fewer than half the grid's points (the gap bay's piston mode) does not move
    the median."""
    k, alpha, delta = 2.0e4, 0.8, np.array([[350.0, -40.0], [-40.0, 90.0]])
    e = R.EntryFit(0, 0, 1, k, 0.0, np.array([[-alpha]]), np.array([1.0]), np.array([k]))
    e2 = R.EntryFit(1, 1, 1, k, 0.0, np.array([[-alpha]]), np.array([1.0]), np.array([0.5 * k]))
    fit = R.RadiationStateSpace(A=np.diag([-alpha, -alpha]), B=np.eye(2),
                                C=np.diag([k, 0.5 * k]), entries=[e, e2])
    w = np.linspace(0.2, 5.0, 41)
    A_true = np.array([[6.0e3, 800.0], [800.0, 2.0e3]])
    A = np.zeros((len(w), 2, 2)) + A_true
    A[:, 0, 0] -= k / (alpha ** 2 + w ** 2)
    A[:, 1, 1] -= 0.5 * k / (alpha ** 2 + w ** 2)
    np.testing.assert_allclose(R.added_mass_shift(fit, w, A, A_true - delta), delta,
                               rtol=1e-9, atol=1e-9)
    A[15:30, 0, 0] += 3.0e3 * np.exp(-((w[15:30] - 2.7) / 0.3) ** 2)   # 15 of 41 points
    np.testing.assert_allclose(R.added_mass_shift(fit, w, A, A_true - delta)[0, 0],
                               delta[0, 0], rtol=1e-9)


def test_frequency_response_by_entries_equals_the_full_solve():
    # the block-diagonal model answered entry by entry is the full −C (A + iωI)⁻¹ B
    rng = np.random.default_rng(3)
    ents, blocks = [], []
    for i, j, n in ((0, 0, 2), (0, 1, 3), (1, 0, 3), (1, 1, 1)):
        A = -np.diag(rng.uniform(0.3, 2.0, n)) + 0.1 * np.triu(rng.normal(size=(n, n)), 1)
        ents.append(R.EntryFit(i, j, n, 1.0, 0.0, A, rng.normal(size=n), rng.normal(size=n)))
    N = sum(e.order for e in ents)
    Ar, Br, Cr, o = np.zeros((N, N)), np.zeros((N, 2)), np.zeros((2, N)), 0
    for e in ents:
        sl = slice(o, o + e.order)
        Ar[sl, sl], Br[sl, e.j], Cr[e.i, sl] = e.A, e.b, e.c
        o += e.order
    w = np.array([0.3, 1.1, 4.0])
    by_entry = R.RadiationStateSpace(A=Ar, B=Br, C=Cr, entries=ents).frequency_response(w)
    full = R.RadiationStateSpace(A=Ar, B=Br, C=Cr).frequency_response(w)
    np.testing.assert_allclose(by_entry, full, rtol=1e-12, atol=1e-14)


# --------------------------------------------------------------------------- the shipped database

@pytest.fixture(scope="module")
def db():
    return load_hydro(DB)


@pytest.fixture(scope="module")
def kernel_fit(db):
    Bs = 0.5 * (db.B + np.transpose(db.B, (0, 2, 1)))
    t = R.time_grid(30.0, 0.02)
    K = R.kernel(db.omega, Bs, t)
    return t, K, R.fit_state_space(t, K, fit_dt=0.1)


def test_fit_is_stable(kernel_fit):
    _, _, fit = kernel_fit
    assert np.all(np.linalg.eigvals(fit.A).real < 0.0)


def test_fit_reproduces_the_kernel_within_its_bound(kernel_fit):
    t, K, fit = kernel_fit
    Kf = fit.kernel(t)
    peak = np.max(np.abs(K), axis=0)
    fitted = {(e.i, e.j) for e in fit.entries}
    # the entries that matter: sway, heave, roll and sway–roll (the box is symmetric)
    assert {(0, 0), (1, 1), (2, 2), (0, 2), (2, 0)} <= fitted
    for i in range(3):
        for j in range(3):
            err = np.max(np.abs(Kf[:, i, j] - K[:, i, j]))
            if (i, j) in fitted:
                # the bound, on the entry itself (the fit is of the symmetric mean,
                # K_ij and K_ji differ by the BEM's reciprocity error, below 0.5 % here)
                assert err <= (R.FIT_TOLERANCE + 0.005) * peak[i, j], (i, j)
            else:   # left out: negligible against the diagonal
                assert peak[i, j] < R.NEGLIGIBLE * np.sqrt(peak[i, i] * peak[j, j])


def test_state_space_response_equals_the_convolution(kernel_fit):
    t, K, fit = kernel_fit
    # a smooth velocity history: ramped sum of sines in all three dofs (m/s, m/s, rad/s)
    tt = t[: 1001]                          # 20 s at 0.02 s
    ramp = 0.5 * (1 - np.cos(np.pi * np.clip(tt / 5.0, 0, 1)))
    u = np.column_stack([0.3 * np.sin(1.1 * tt), 0.2 * np.sin(2.3 * tt + 0.4),
                         0.05 * np.sin(1.6 * tt + 1.0)]) * ramp[:, None]
    F_ss = fit.response(tt, u)
    # against the convolution with the fitted kernel: only the trapezoid's error,
    # O(dt²) ≈ 1e-4 of the force's range
    F_fit = R.convolution(tt, fit.kernel(tt), u)
    rng = np.ptp(F_fit, axis=0)
    assert np.all(np.max(np.abs(F_ss - F_fit), axis=0) < 1e-3 * rng)
    # against the convolution with the kernel itself: within the fit's bound times ∫|u|
    F_k = R.convolution(tt, K[: len(tt)], u)
    Kf = fit.kernel(tt)
    bound = np.einsum("ij,tj->ti", np.max(np.abs(Kf - K[: len(tt)]), axis=0),
                      np.cumsum(np.abs(u), axis=0) * (tt[1] - tt[0]))
    assert np.all(np.abs(F_ss - F_k) <= bound + 1e-3 * rng)
    # and, in practice, within 2 % of each force's range
    assert np.all(np.max(np.abs(F_ss - F_k), axis=0) < 0.02 * np.ptp(F_k, axis=0))


def test_ogilvie_consistency_of_the_database(db, kernel_fit):
    # A(ω) = A∞ − (1/ω) ∫ K(t) sin(ωt) dt with K from B(ω) and A∞ from the ω = ∞ solve:
    # three independent BEM outputs agree
    t, K, _ = kernel_fit
    A_kk = R.added_mass_from_kernel(t, K, 0.5 * (db.A_inf + db.A_inf.T), db.omega)
    A = 0.5 * (db.A + np.transpose(db.A, (0, 2, 1)))
    peak = np.max(np.abs(A), axis=0)
    for i, j in ((0, 0), (1, 1), (2, 2), (0, 2)):
        scale = peak[i, j] if i == j else np.sqrt(peak[i, i] * peak[j, j])
        assert np.max(np.abs(A_kk[:, i, j] - A[:, i, j])) < 0.03 * scale, (i, j)


def test_fit_frequency_response_gives_back_the_damping(db, kernel_fit):
    # Re ∫ K_fit e^{iωt} dt = B(ω): the fitted model damps as the BEM says
    _, _, fit = kernel_fit
    H = fit.frequency_response(db.omega)
    Bs = 0.5 * (db.B + np.transpose(db.B, (0, 2, 1)))
    peak = np.max(np.abs(Bs), axis=0)
    for i in range(3):
        assert np.max(np.abs(H[:, i, i].real - Bs[:, i, i])) < 0.05 * peak[i, i]
