"""validation/hydro_multi.py: the coupled database of every wet hull (issue 21, item 1).

Quick tier: the spread configuration and its equilibrium, the contact faces left out of
the mesh, the one-hull mesh equal to the single-hull mesher's, the mesh's hydrostatics
against ours, the shipped database's reciprocity, damping and key, one-line errors. Slow
tier (Capytaine solves on coarse meshes): one hull = the single-hull database, hulls far
apart = each hull alone, and the Haskind relation."""
import math

import numpy as np
import pytest

cpt = pytest.importorskip("capytaine")

from hmm_core.problem.model import load_model  # noqa: E402
from validation import hydro as H  # noqa: E402
from validation import hydro_multi as HM  # noqa: E402

from conftest import PAPER, ROOT  # noqa: E402

cpt.set_logging("ERROR")
SPREAD_DB = ROOT / "models" / "paper_4body.spread.hydro.nc"
SPREAD_COARSE = ROOT / "validation" / "reference" / "paper_4body.spread.hydro-coarse.nc"
COARSE_1 = ROOT / "validation" / "reference" / "paper_4body.hydro-coarse.nc"


@pytest.fixture(scope="module")
def model():
    return load_model(PAPER)


@pytest.fixture(scope="module")
def spread(model):
    return HM.configuration(model, "spread", 0.2)


@pytest.fixture(scope="module")
def db():
    return HM.load_multi(SPREAD_DB)


def test_spread_equilibrium_is_the_issues(spread):
    # issue 21: keel 0.810 m below the water, decks over x in [-4.95, -1.65] and [1.65, 4.95]
    # with their bottoms 0.76 m above the base keel (the hull coordinates of the model file)
    base, d2, d4 = spread.hulls
    assert [h.name for h in spread.hulls] == ["base", "deck2", "deck4"]
    assert abs(base.draft - 0.810) < 5e-4
    assert abs(spread.theta) < 1e-12 and max(map(abs, spread.residual)) < 1e-6
    assert np.allclose([d2.section[:, 0].min(), d2.section[:, 0].max()], [-4.95, -1.65], atol=1e-12)
    assert np.allclose([d4.section[:, 0].min(), d4.section[:, 0].max()], [1.65, 4.95], atol=1e-12)
    for d in (d2, d4):
        assert abs((base.draft - d.draft) - 0.76) < 1e-9       # 1.64 - 0.88, exactly
    assert spread.groups == ((0, 1, 2),)                         # one touching group


def test_contact_faces_are_not_wetted(spread):
    base, d2, d4 = spread.hulls
    dd = d2.draft
    # the base: its two sides above the decks' bottoms are dry (two pieces each: cut at the lid)
    dry = sorted((round(a[0], 9), min(a[1], b[1]), max(a[1], b[1])) for a, b in base.dry)
    assert {x for x, _, _ in dry} == {-1.65, 1.65}
    for x in (-1.65, 1.65):
        lo = min(y0 for xx, y0, _ in dry if xx == x)
        hi = max(y1 for xx, _, y1 in dry if xx == x)
        assert abs(lo + dd) < 1e-12 and hi == 0.0
    # each deck: its inner side wholly dry; wetted: bottom and outer side
    for d, x_in in ((d2, -1.65), (d4, 1.65)):
        assert len(d.dry) == 1 and all(abs(p[0] - x_in) < 1e-12 for p in d.dry[0])
    # wetted area of the mesh = length x wetted perimeter + the end caps (by hand)
    L = 13.0
    perim = 3.3 + 2 * (base.draft - dd) + 2 * (3.3 + dd)
    caps = 2 * (3.3 * base.draft + 2 * 3.3 * dd)
    for size in (0.2, 0.4):
        cfg = HM.configuration(load_model(PAPER), "spread", size)
        area = 0.0
        for h in cfg.hulls:
            m = cpt.Mesh.from_list_of_faces(HM.hull_faces(h, size, half=False))
            area += m.faces_areas.sum()
        assert abs(area - (L * perim + caps)) < 1e-9 * area


def test_one_hull_mesh_is_the_single_hull_mesh(model):
    # the stowed paper model: the base alone is wet; face for face the single-hull mesher's
    cfg = HM.configuration(model, "stowed", 0.3)
    hull = H.stowed_hull(model)
    assert cfg.n == 1 and cfg.hulls[0].body == 0
    h = cfg.hulls[0]
    assert h.lid_depth == H.lid_depth(hull, 0.3)
    mine = HM.hull_faces(h, 0.3, half=True)
    ref = H.prism_faces(hull.section, hull.length, 0.3, half=True, lid_depth=h.lid_depth)
    assert len(mine) == len(ref)
    assert np.array_equal(np.array(mine, dtype=float), np.array(ref, dtype=float))
    assert np.array_equal(np.array(HM.lid_faces(h, 0.3)),
                          np.array(H.lid_faces(hull.section, hull.length, 0.3, h.lid_depth,
                                               half=True)))
    assert abs(HM.first_irregular_frequency(cfg) - H.first_irregular_frequency(hull, True, 0.3)) \
        < 1e-12


def test_mesh_hydrostatics_against_ours(model, spread, db):
    # (d) the shipped database's buoyancy blocks (exact panel integrals) assembled about the
    # system COM, with the system's gravity, against our hydrostatics (clipped polygons;
    # central differences of net_static_load, 1e-6 m / 1e-6 rad, truncation ~1e-9): volume
    # and waterplane to 1e-12, the stiffness to 1e-7 of its diagonal
    blocks = [db.block(db.C, i, i) for i in range(db.n)]
    rows = {r["quantity"]: r for r in HM.hydrostatic_check(model, spread, blocks, db.mesh_size)}
    assert rows["displaced volume (m³)"]["rel_diff"] < 1e-12
    assert abs(rows["displaced volume (m³)"]["ours"] - model.total_mass / 1025.0) < 1e-9
    assert rows["waterplane area (m²)"]["rel_diff"] < 1e-12
    assert abs(rows["waterplane area (m²)"]["ours"] - 9.9 * 13.0) < 1e-9
    for k in ("C heave (N/m)", "C roll (N m/rad)", "C heave-roll (N/rad)"):
        assert rows[k]["rel_diff"] < 1e-7, rows[k]


def test_shipped_spread_database_reciprocity_and_damping(db):
    # (b) potential flow makes A and B symmetric (reciprocity of the radiation coefficients,
    # e.g. Newman, Marine Hydrodynamics, 1977, ch. 6); the BEM only to its discretisation.
    # Measured (docs/hydro/report-spread.md), per pair over sqrt(peak_ii peak_jj): 0.2 m mesh
    # A 2.5 %, B 5.4 %, A_inf 2.6 % (all the base's sway-roll); 0.4 m mesh 11 %, 20 %, 6 %.
    # Bounds: 3 %, 6 %, 3 %, and halving the panels at least halves each.
    sym = HM.symmetry_check(db)
    coarse = HM.symmetry_check(HM.load_multi(SPREAD_COARSE))
    for name, bound in (("A", 0.03), ("B", 0.06), ("A_inf", 0.03)):
        assert sym[name][0] < bound, (name, sym[name])
        assert sym[name][0] < 0.5 * coarse[name][0], (name, sym[name], coarse[name])
    # (c) the radiated power 1/2 w^2 v^H B v >= 0: B(w) positive semi-definite, to the BEM's
    # discretisation: the smallest eigenvalue of the symmetric part >= -0.1 % of the largest
    # (measured -0.007 %)
    lam, _ = HM.damping_definiteness(db)
    assert lam > -1e-3
    assert db.A.shape[1:] == (9, 9) and db.F.shape[1] == 9 and db.A_inf.shape == (9, 9)
    assert db.dofs[:3] == ("b1_sway", "b1_heave", "b1_roll") and db.hulls == ("b1", "b2", "b4")


def test_shipped_spread_database_records_its_configuration(model, spread, db):
    a = db.attrs
    assert a["configuration"] == "spread"
    assert np.allclose(a["joint_angles_deg"], [0, 180, -90, -90])
    assert np.allclose(a["base_state"], [0.0, spread.y, spread.theta], atol=1e-12)
    assert np.allclose(db.references, [h.reference for h in spread.hulls], atol=1e-12)
    assert a["model_file"] == "paper_4body.toml" and len(a["model_sha256"]) == 64
    assert a["model_sha256"] == spread.model_sha256        # the shipped model is unchanged


@pytest.mark.parametrize("path, size", [(SPREAD_DB, 0.2), (SPREAD_COARSE, 0.4)])
def test_shipped_spread_databases_match_the_current_inputs(model, path, size):
    d = HM.load_multi(path)
    cfg = HM.configuration(model, "spread", size)
    st = HM.MultiSettings(mesh_size=d.mesh_size, omegas=tuple(float(w) for w in d.omega),
                          ratio=float(d.attrs["panel_length_ratio"]))
    assert d.attrs["cache_key"] == HM.cache_key(cfg, st)


def test_damaged_database_is_one_line(tmp_path):
    data = bytearray(SPREAD_COARSE.read_bytes())
    data[len(data) // 2] ^= 0x40
    bad = tmp_path / "bad.nc"
    bad.write_bytes(bytes(data))
    with pytest.raises(Exception) as exc:
        HM.load_multi(bad)
    assert "\n" not in str(exc.value) and str(bad) in str(exc.value)


@pytest.mark.parametrize("argv, key", [
    ([str(PAPER), "--configuration", "bogus"], "--configuration"),
    ([str(PAPER), "--joints", "180,-90"], "--joints"),
    ([str(PAPER), "--joints", "a,b,c"], "--joints"),
    ([str(PAPER), "--joints=-90,0,0"], "do not overlap"),      # deck2 swung into the base
    ([str(PAPER), "--configuration", "spread", "--joints", "0,0,0"], "either"),
    ([str(PAPER), "--configuration", "spread", "--mesh-size", "0.2", "--omega-max", "9"],
     "--omega-max"),
    ([str(PAPER)], "--configuration"),
    (["nope.toml", "--configuration", "spread"], "not found"),
])
def test_bad_input_is_one_line_and_exit_2(argv, key, capsys):
    assert HM.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and key in err and err.startswith("error: "), err


# --------------------------------------------------------------------------- slow: Capytaine

def _matrices(ds, w):
    sel = ds.sel(omega=w)
    A = sel["added_mass"].transpose("influenced_dof", "radiating_dof").values
    B = sel["radiation_damping"].transpose("influenced_dof", "radiating_dof").values
    return A, B


@pytest.mark.slow
def test_one_hull_is_the_single_hull_database(model):
    # (a) the stowed paper model through the multi-hull code, the single-hull database's mesh
    # settings (0.3 m, its coarse reference file): the same coefficients to round-off
    from hmm_core.hydrodynamics.database import load_hydro

    ref = load_hydro(COARSE_1)
    k = int(np.argmin(np.abs(ref.omega - 1.5)))
    cfg = HM.configuration(model, "stowed", ref.mesh_size)
    ds = HM.compute_dataset(cfg, HM.MultiSettings(mesh_size=ref.mesh_size,
                                                  omegas=(float(ref.omega[k]),)), progress=False)
    A, B = _matrices(ds, ref.omega[k])
    F = ds["excitation_force"].sel(omega=ref.omega[k]).values.ravel()
    A_inf, _ = _matrices(ds, np.inf)
    for X, Y in ((A, ref.A[k]), (B, ref.B[k]), (F, ref.F[k]), (A_inf, ref.A_inf)):
        assert np.allclose(X, Y, rtol=1e-9, atol=1e-9 * np.abs(Y).max())
    assert list(ds.influenced_dof.values) == ["b1_sway", "b1_heave", "b1_roll"]


def _two_pontoons(tmp_path, gap):
    # two equal pontoons 2 m x 1 m, 4 m long, 0.5 m draft, side by side with a gap
    x = 2.0 + gap
    text = f"""
[environment]
g = 9.81
rho_water = 1025.0
rho_air = 1.225

[[body]]
name = "left"
mass = 4100.0
com = [0.0, 0.4]
inertia = 2000.0
hull = [[-1.0, 0.0], [1.0, 0.0], [1.0, 1.0], [-1.0, 1.0]]
length = 4.0

[[body]]
name = "right"
parent = "left"
hinge = [{x}, 0.0]
mass = 4100.0
com = [0.0, 0.4]
inertia = 2000.0
hull = [[-1.0, 0.0], [1.0, 0.0], [1.0, 1.0], [-1.0, 1.0]]
length = 4.0
"""
    p = tmp_path / f"pontoons_{gap:g}.toml"
    p.write_text(text)
    return load_model(p)


@pytest.mark.slow
def test_hulls_far_apart_are_each_hull_alone(tmp_path):
    # (e) as the distance grows the interaction vanishes: at w = inf (no waves; the Green
    # function's far field decays like 1/R^3) the coupling blocks of A_inf fall below 1e-3 of
    # the diagonal at 40 m (0.5 m panels) and the diagonal blocks equal each hull alone to
    # 1e-3; at a finite frequency the waves radiated by one hull still reach the other
    # (3D far field ~ R^-1/2), so there the coupling only has to decrease with the gap
    size = 0.5
    alone = {}
    for gap in (1.0, 40.0):
        model = _two_pontoons(tmp_path, gap)
        cfg = HM.configuration(model, "stowed", size)
        assert cfg.n == 2 and cfg.groups == ((0,), (1,))
        ds = HM.compute_dataset(cfg, HM.MultiSettings(mesh_size=size, omegas=(2.0,)),
                                progress=False)
        A_inf, _ = _matrices(ds, np.inf)
        A2, B2 = _matrices(ds, 2.0)
        if not alone:
            from dataclasses import replace
            one = replace(cfg, hulls=cfg.hulls[:1], groups=((0,),))
            d1 = HM.compute_dataset(one, HM.MultiSettings(mesh_size=size, omegas=(2.0,)),
                                    progress=False)
            alone["A_inf"], _ = _matrices(d1, np.inf)
        diag = np.sqrt(np.abs(np.diag(A_inf)))
        scale = np.outer(diag, diag)
        coupling = np.max(np.abs(A_inf[:3, 3:]) / scale[:3, 3:])
        alone[gap] = (coupling, np.max(np.abs(B2[:3, 3:])) / np.max(np.abs(B2)))
        if gap == 40.0:
            assert coupling < 1e-3
            for blk in (A_inf[:3, :3], A_inf[3:, 3:]):
                assert np.max(np.abs(blk - alone["A_inf"])) < 1e-3 * np.abs(alone["A_inf"]).max()
    assert alone[40.0][0] < 0.05 * alone[1.0][0]
    assert alone[40.0][1] < alone[1.0][1]


@pytest.mark.slow
def test_haskind_relation_of_the_spread_bay(model):
    # (f) Haskind-Newman: in deep water the damping of every mode (here each hull's sway,
    # heave, roll, the others held) is fixed by its exciting force from all headings,
    #   B_ij = k / (8 pi rho g c_g) Re  int_0^2pi X_i(beta) conj(X_j(beta)) dbeta,
    # c_g = g / (2 w) (Newman, Marine Hydrodynamics, 1977, §6.18; Newman 1962, J. Ship Res. 6).
    # Coarse spread bay (0.4 m), w = 1.5 rad/s, 24 headings (trapezoid rule, periodic: 48
    # change nothing). B and X are different integrals of the discretised potentials, equal
    # only as the mesh converges: measured Bh/B on the diagonal 0.89-1.06 at 0.4 m and
    # 0.955-1.03 at 0.2 m (heave 0.98-1.04, then 0.99-1.01). Bounds: every diagonal ratio
    # within 15 % (a wrong factor of the relation or of the excitation's amplitude, a sign of
    # the coupling, would be 50 % or more), the heave-heave entries (all hull pairs) within 5 %
    # of the largest heave damping, the other entries within 10 % of sqrt(S_p S_q), S the
    # largest diagonal entry of the dof's kind (sway, heave, roll).
    size, w, n = 0.4, 1.5, 24
    cfg = HM.configuration(model, "spread", size)
    body = HM.capytaine_body(cfg, size)
    env = dict(omega=w, rho=cfg.rho, g=cfg.g)
    dofs = list(body.dofs)
    betas = 2 * np.pi * np.arange(n) / n
    pbs = [cpt.RadiationProblem(body=body, radiating_dof=d, **env) for d in dofs]
    pbs += [cpt.DiffractionProblem(body=body, wave_direction=b, **env) for b in betas]
    ds = cpt.assemble_dataset(cpt.BEMSolver().solve_all(pbs, progress_bar=False))
    B = ds["radiation_damping"].sel(omega=w).transpose("influenced_dof", "radiating_dof").values
    X = ds["excitation_force"].sel(omega=w).transpose("wave_direction", "influenced_dof").values
    k, cg = w**2 / cfg.g, cfg.g / (2 * w)
    Bh = k / (8 * np.pi * cfg.rho * cfg.g * cg) * (2 * np.pi / n) * np.real(X.T @ X.conj())
    ratio = np.diag(Bh) / np.diag(B)
    assert np.all(np.abs(ratio - 1.0) < 0.15), np.round(ratio, 3)
    S = np.array([max(np.diag(B)[j] for j in range(p % 3, 9, 3)) for p in range(9)])
    rel = np.abs(Bh - B) / np.sqrt(np.outer(S, S))
    heave = [1, 4, 7]
    assert np.max(rel[np.ix_(heave, heave)]) < 0.05, np.round(rel, 3)
    assert np.max(rel) < 0.10, np.round(rel, 3)


def _spread_argv(tmp_path, *extra):
    return [str(PAPER), "--configuration", "spread", "--mesh-size", "0.2", "--omega-max", "5",
            "--omega-step", "0.1", "--cache", str(tmp_path / "cache"), "--out",
            str(tmp_path / "spread.nc"), "--quiet", *extra]


def _no_solve(*a, **k):
    raise AssertionError("the shipped database should have answered")


def test_cli_takes_the_shipped_spread_database(tmp_path, monkeypatch, capsys):
    # a fresh cache: the database shipped beside the model has the current key: no solve
    monkeypatch.setattr(HM, "compute_dataset", _no_solve)
    assert HM.main(_spread_argv(tmp_path)) == 0
    assert "cached: " in capsys.readouterr().out
    a, b = HM.load_multi(tmp_path / "spread.nc"), HM.load_multi(SPREAD_DB)
    assert np.array_equal(a.A, b.A) and np.array_equal(a.F, b.F) and a.dofs == b.dofs


@pytest.mark.slow
def test_cli_report_of_the_shipped_spread_databases(tmp_path, monkeypatch, capsys):
    # with the coarse twin given to --convergence (a copy), --report writes the section and
    # its figures (about 5 s of plotting), still without a solve
    import shutil

    monkeypatch.setattr(HM, "compute_dataset", _no_solve)
    coarse = tmp_path / "coarse.nc"
    shutil.copy(SPREAD_COARSE, coarse)
    argv = _spread_argv(tmp_path, "--convergence", str(coarse), "--report", str(tmp_path / "rep"))
    assert HM.main(argv) == 0
    assert capsys.readouterr().out.count("cached: ") == 2
    rep = (tmp_path / "rep" / "report-spread.md").read_text()
    assert "## Mesh convergence: 0.4 m against 0.2 m" in rep
    assert (tmp_path / "rep" / "hydro_spread_coefficients.png").stat().st_size > 10000
