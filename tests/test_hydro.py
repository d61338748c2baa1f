"""The hydrodynamic database of the paper's model (hmm_core.hydrodynamics.database) and the
frequency-domain checks on it: conventions and signs, reader, hydrostatic
stiffness, RAO, natural periods, Eq. 25, mesh convergence. None of these
needs Capytaine (tests/test_hydro_capytaine.py covers what does)."""
import subprocess
import sys

import numpy as np
import pytest

from hmm_core.hydrodynamics.database import (hydrostatic_stiffness, load_hydro, model_damping_matrix,
                            natural_periods, rao, rigid_body_mass_matrix, transform_matrix)
from hmm_core.loads.hydrostatics import solve_equilibrium, static_states
from hmm_core.problem.model import load_model

from conftest import PAPER, ROOT

DB = ROOT / "models" / "paper_4body.hydro.nc"
COARSE = ROOT / "validation" / "reference" / "paper_4body.hydro-coarse.nc"


@pytest.fixture(scope="module")
def model():
    return load_model(PAPER)


@pytest.fixture(scope="module")
def db():
    return load_hydro(DB)


@pytest.fixture(scope="module")
def eq(model):
    return solve_equilibrium(model)


# --------------------------------------------------------------------------- the file

def test_shipped_database_is_small_and_netcdf3():
    assert DB.stat().st_size < 2 * 1024 * 1024
    assert DB.read_bytes()[:3] == b"CDF"          # NetCDF classic (3) magic number


def test_database_describes_the_stowed_base_hull(db, model, eq):
    s = static_states(model, (0.0, eq.y, eq.theta))
    # reference point = base COM at the stowed equilibrium, to round-off
    assert np.allclose(db.reference, s.com[0], atol=1e-12)
    assert db.draft == pytest.approx(0.9097, abs=5e-5)            # the paper model's stowed draft (docs/model.md)
    assert db.rho == model.environment.rho_water and db.g == model.environment.g
    assert db.total_mass == pytest.approx(model.total_mass)
    assert np.isinf(db.water_depth) and db.wave_direction == pytest.approx(np.pi / 2)
    # the grid: 0.05 rad/s steps from 0.05 to 4 rad/s, 0.1 rad/s steps to 8 rad/s
    assert db.omega[0] == pytest.approx(0.05) and db.omega[-1] == pytest.approx(8.0)
    assert np.allclose(np.diff(db.omega[db.omega <= 4.0 + 1e-9]), 0.05)
    assert np.allclose(np.diff(db.omega[db.omega >= 4.0 - 1e-9]), 0.1)
    assert db.A.shape == (len(db.omega), 3, 3) and db.F.shape == (len(db.omega), 3)
    assert np.all(np.isfinite(db.A_inf))


def test_reader_matches_xarray(db):
    xr = pytest.importorskip("xarray")
    with xr.open_dataset(DB, engine="scipy") as ds:
        ds = ds.load()
    dofs = [str(d) for d in ds["influenced_dof"].values]
    assert dofs == ["Sway", "Heave", "Roll"]
    w = ds["omega"].values
    fin = np.isfinite(w)
    A = ds["added_mass"].transpose("omega", "influenced_dof", "radiating_dof").values
    B = ds["radiation_damping"].transpose("omega", "influenced_dof", "radiating_dof").values
    F = ds["excitation_force"].transpose("complex", "omega", "wave_direction", "influenced_dof")
    F = F.sel(complex="re").values[:, 0] + 1j * F.sel(complex="im").values[:, 0]
    order = np.argsort(w[fin])
    assert np.array_equal(db.omega, w[fin][order])
    assert np.array_equal(db.A, A[fin][order]) and np.array_equal(db.B, B[fin][order])
    assert np.array_equal(db.F, F[fin][order])
    assert np.array_equal(db.A_inf, A[~fin][0])
    C = ds["hydrostatic_stiffness"].transpose("influenced_dof", "radiating_dof").values
    assert np.array_equal(db.C, C)
    assert np.allclose(db.reference, ds["rotation_center"].values[1:])


def test_reader_needs_neither_capytaine_nor_xarray():
    code = ("import sys; sys.modules['capytaine'] = None; sys.modules['xarray'] = None\n"
            "from hmm_core.hydrodynamics.database import load_hydro\nfrom hmm_core.hydrodynamics import radiation\n"
            f"db = load_hydro({str(DB)!r}); print(db.A_inf[1, 1])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert float(out.stdout) > 0.0


def test_bad_file_is_one_line_input_error(tmp_path):
    from hmm_core.problem.errors import InputError

    bad = tmp_path / "x.nc"
    bad.write_text("not netcdf")
    with pytest.raises(InputError) as e:
        load_hydro(bad)
    assert "\n" not in str(e.value) and "x.nc" in str(e.value)
    with pytest.raises(InputError, match="not found"):
        load_hydro(tmp_path / "missing.nc")


# --------------------------------------------------------------------------- conventions, signs

def test_heave_froude_krylov_under_a_crest(db, model):
    # crest at x = 0 at t = 0; long waves: the FK heave force at t = 0, Re(F e^0) = Re F,
    # is upwards and equals ρ g A_wp per metre of amplitude (pressure ρ g η on the waterplane)
    rho_g = model.environment.rho_water * model.environment.g
    A_wp = 3.3 * 13.0
    F = db.F_FK[0, 1]                                     # ω = 0.05 rad/s, λ = 24.7 km
    assert F.real == pytest.approx(rho_g * A_wp, rel=1e-3)
    assert abs(F.imag) < 1e-3 * F.real


def test_roll_and_sway_excitation_when_the_crest_is_up_wave(db, model, eq):
    # At ωt = −π/2 the crest is a quarter wavelength on the up-wave side (−x; the sea
    # travels to +x): the water stands higher on the −x side, so it pushes the hull
    # towards +x and heels it clockwise (−x side up, negative roll). Re(F e^{iπ/2}) = −Im F.
    at_g = db.at_point(db.system_com)
    w = db.omega[:2]                                      # 0.05, 0.1 rad/s
    k = w**2 / model.environment.g
    sway = -at_g.F_FK[:2, 0].imag
    roll = -at_g.F_FK[:2, 2].imag
    assert np.all(sway > 0.0) and np.all(roll < 0.0)
    # long-wave limits per metre of amplitude: sway ρ g k V (the wave's pressure
    # gradient on the displaced volume), roll about G: D g GM k (= Eq. 25's torque);
    # 1 %: Capytaine integrates the pressure at panel centres (0.5 % low on ∫ x² dA
    # at 0.15 m panels, as its roll stiffness)
    D, g = model.total_mass, model.environment.g
    assert np.allclose(sway, D * g * k, rtol=0.01)
    assert np.allclose(-roll, D * g * eq.GM * k, rtol=0.01)


def test_point_transform_round_trip(db):
    other = db.at_point((0.7, 0.3)).at_point(db.reference)
    for name in ("A", "B", "F", "A_inf", "C"):
        assert np.allclose(getattr(other, name), getattr(db, name), rtol=1e-12, atol=1e-9)
    T = transform_matrix((1.0, 2.0), (0.5, -1.0))
    # velocity of the first point from the second's: v1 = v2 + θ̇ ẑ × (p1 − p2)
    assert np.allclose(T @ [0.0, 0.0, 1.0], [-3.0, 0.5, 1.0])


# --------------------------------------------------------------------------- mass, stiffness

def test_mass_matrix_of_the_stowed_system(model, db, eq):
    M = rigid_body_mass_matrix(model, db.reference)
    s = static_states(model, (0.0, eq.y, eq.theta))
    m = np.array([b.mass for b in model.bodies])
    r = s.com - db.reference
    assert M[0, 0] == M[1, 1] == pytest.approx(40000.0)
    assert M[2, 2] == pytest.approx(sum(b.inertia for b in model.bodies)
                                    + float(np.sum(m * np.sum(r * r, axis=1))))
    assert M[0, 2] == pytest.approx(-float(np.sum(m * r[:, 1])))      # COM above the base COM
    assert np.allclose(M, M.T)
    # about the system COM the translations decouple from roll
    Mg = rigid_body_mass_matrix(model, db.system_com)
    assert abs(Mg[0, 2]) < 1e-9 and abs(Mg[1, 2]) < 1e-9


def test_our_stiffness_matches_closed_forms_and_capytaine(model, db, eq):
    C = hydrostatic_stiffness(model, db.reference)
    rho_g = model.environment.rho_water * model.environment.g
    # wall-sided box: C_heave = ρ g A_wp, C_roll = D g GM (independent of the point)
    assert C[1, 1] == pytest.approx(rho_g * 3.3 * 13.0, rel=1e-6)
    assert C[2, 2] == pytest.approx(model.total_mass * model.environment.g * eq.GM, rel=1e-6)
    assert np.all(np.abs(C[0]) < 1e-6 * C[1, 1])                      # no sway stiffness
    # the 1 % tolerance against Capytaine's compute_hydrostatics (stored in the file)
    Cc = db.C
    for i, j in ((1, 1), (2, 2)):
        assert abs(C[i, j] - Cc[i, j]) < 0.01 * abs(C[i, j])
    assert abs(C[1, 2] - Cc[1, 2]) < 0.01 * np.sqrt(C[1, 1] * C[2, 2])


def test_stiffness_about_another_point_transforms_rigidly(model, db):
    P = np.array([0.4, -0.2])
    C_p = hydrostatic_stiffness(model, P)
    T = transform_matrix(db.reference, P)
    C_ref = hydrostatic_stiffness(model, db.reference)
    assert np.allclose(C_p, T.T @ C_ref @ T, rtol=1e-6, atol=1e-6 * C_ref[1, 1])
    assert C_p[1, 2] == pytest.approx(C_ref[1, 1] * (db.reference[0] - P[0]), rel=1e-6)


def test_model_damping_matrix_of_the_stowed_base(model, db, eq):
    Bv = model_damping_matrix(model, db.reference)
    f = eq.draft / 1.64                  # submerged fraction of the base (decks are dry)
    assert np.allclose(np.diag(Bv), f * np.array([0.0, 4.7e4, 1.7e4]), rtol=1e-9)
    assert np.allclose(Bv - np.diag(np.diag(Bv)), 0.0)


# --------------------------------------------------------------------------- RAO, periods, Eq. 25

def test_rao_long_wave_limit(model, db):
    M = rigid_body_mass_matrix(model, db.reference)
    C = hydrostatic_stiffness(model, db.reference)
    X = rao(db, M, C)
    # the hull rides the long wave (ω = 0.05 rad/s, λ = 25 km): heave = elevation, in
    # phase; sway = the orbital motion (amplitude 1 m/m); roll = the wave slope k sin ωt
    # at x = 0, i.e. X_roll = i k (phase +90°)
    k = db.omega[0] ** 2 / model.environment.g
    assert abs(X[0, 1]) == pytest.approx(1.0, abs=0.01)
    assert abs(np.angle(X[0, 1])) < 0.01
    assert abs(X[0, 0]) == pytest.approx(1.0, abs=0.01)
    assert X[0, 2] / (1j * k) == pytest.approx(1.0, abs=0.01)
    # and the equation of motion holds at every grid point
    k = 40
    w = db.omega[k]
    Z = -w * w * (M + db.A[k]) - 1j * w * db.B[k] + C
    assert np.allclose(Z @ X[k], db.F[k], rtol=1e-10, atol=1e-8 * np.abs(db.F[k]).max())
    # interpolation at grid points returns the grid values
    assert np.allclose(rao(db, M, C, db.omega[[5, 40]]), X[[5, 40]], rtol=1e-12)


def test_natural_periods(model, db):
    M = rigid_body_mass_matrix(model, db.reference)
    C = hydrostatic_stiffness(model, db.reference)
    nat = natural_periods(db, M, C)
    # heave decouples on the symmetric hull: closed forms without added mass and with A∞
    assert nat["heave"]["dry"] == pytest.approx(2 * np.pi * np.sqrt(M[1, 1] / C[1, 1]), rel=1e-9)
    assert nat["heave"]["A_inf"] == pytest.approx(
        2 * np.pi * np.sqrt((M[1, 1] + db.A_inf[1, 1]) / C[1, 1]), rel=1e-6)
    # the frequency-dependent period solves ω² = C / (M + A(ω)) at its own ω
    w = 2 * np.pi / nat["heave"]["A_omega"]
    A, _, _ = db.interp(w)
    assert w * w == pytest.approx(C[1, 1] / (M[1, 1] + A[1, 1]), rel=1e-8)
    # roll without added mass: sway is free, so the roll mode turns about the roll centre
    # where sway and roll decouple: ω² = C44 / (I_44 − M_13² / M_11)
    I_red = M[2, 2] - M[0, 2] ** 2 / M[0, 0]
    assert nat["roll"]["dry"] == pytest.approx(2 * np.pi * np.sqrt(I_red / C[2, 2]), rel=1e-9)
    # added mass lengthens both periods
    for mode in ("heave", "roll"):
        assert nat[mode]["A_omega"] > nat[mode]["dry"]


def test_eq25_table_and_its_long_wave_limit(model, db):
    from validation.hydro import eq25_table

    rows = eq25_table(model, db)
    assert [r["period"] for r in rows] == [3.0, 4.0, 5.0]
    for r in rows:
        assert r["eq25_per_H"] == pytest.approx(
            model.total_mass * 9.81 * solve_equilibrium(model).GM * np.pi
            / (9.81 * r["period"] ** 2 / (2 * np.pi)))
        assert 0.0 < r["ratio_G"] < 2.0
    # Eq. 25 is the long-wave limit of the Froude–Krylov roll moment about G
    long = eq25_table(model, db, periods=[2 * np.pi / 0.1])[0]
    assert long["ratio_FK_G"] == pytest.approx(1.0, abs=0.01)


# --------------------------------------------------------------------------- mesh convergence

def test_halving_the_panel_size_changes_A_and_B_by_at_most_2_percent(db):
    from validation.hydro import convergence_table

    coarse = load_hydro(COARSE)
    assert coarse.mesh_size == pytest.approx(2 * db.mesh_size)
    rows = {r["entry"]: r for r in convergence_table(coarse, db)}
    for entry in ("sway", "heave", "roll", "sway-roll"):
        assert rows[entry]["dA"] <= 0.02, entry
        assert rows[entry]["dB"] <= 0.02, entry
        assert rows[entry]["dA_inf"] <= 0.02, entry
