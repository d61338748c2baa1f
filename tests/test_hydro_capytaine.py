"""validation/hydro.py with Capytaine: the extrusion mesher, the cache, the command
line, and that the shipped databases are what the current code computes."""
import numpy as np
import pytest

cpt = pytest.importorskip("capytaine")

from hmm_core.problem.errors import InputError  # noqa: E402
from hmm_core.problem.geometry import area_centroid  # noqa: E402
from hmm_core.hydrodynamics.database import load_hydro  # noqa: E402
from hmm_core.problem.model import load_model  # noqa: E402
from validation import hydro as H  # noqa: E402

from conftest import ASYM, PAPER, ROOT  # noqa: E402

cpt.set_logging("ERROR")
DB = ROOT / "models" / "paper_4body.hydro.nc"
COARSE = ROOT / "validation" / "reference" / "paper_4body.hydro-coarse.nc"


@pytest.fixture(scope="module")
def hull():
    return H.stowed_hull(load_model(PAPER))


def _sorted_faces(mesh):
    c = mesh.faces_centers
    r = np.round(c, 9)
    o = np.lexsort((r[:, 2], r[:, 1], r[:, 0]))
    return c[o], mesh.faces_normals[o], mesh.faces_areas[o]


def test_extrusion_of_the_box_is_capytaines_parallelepiped(hull):
    size = 0.3
    mesh = H.hull_mesh(hull, size, symmetry=False, grading="uniform", lid=False)
    d = hull.draft
    nx = 2 * int(np.ceil(6.5 / size))
    ref = cpt.mesh_parallelepiped(size=(13.0, 3.3, d), center=(0, 0, -d / 2),
                                  resolution=(nx, int(np.ceil(3.3 / size)), int(np.ceil(d / size))),
                                  missing_sides={"top"})
    for a, b in zip(_sorted_faces(mesh), _sorted_faces(ref)):
        assert np.max(np.abs(a - b)) < 1e-12
    # the symmetric mesh is the same surface
    sym = H.hull_mesh(hull, size, grading="uniform", lid=False).merged()
    for a, b in zip(_sorted_faces(sym), _sorted_faces(ref)):
        assert np.max(np.abs(a - b)) < 1e-12


@pytest.mark.slow
def test_extrusion_gives_the_same_coefficients_as_the_parallelepiped(hull):
    size = 0.5
    d = hull.draft
    ref = cpt.mesh_parallelepiped(size=(13.0, 3.3, d), center=(0, 0, -d / 2),
                                  resolution=(2 * int(np.ceil(6.5 / size)), int(np.ceil(3.3 / size)),
                                              int(np.ceil(d / size))), missing_sides={"top"})
    rc = (0.0, *hull.reference)
    out = []
    for mesh in (H.hull_mesh(hull, size, symmetry=False, grading="uniform", lid=False), ref):
        body = cpt.FloatingBody(mesh=mesh, dofs=cpt.rigid_body_dofs(rotation_center=rc))
        body = body.with_only_dofs(list(H.DOFS))
        pbs = [cpt.RadiationProblem(body=body, radiating_dof=dof, omega=1.5) for dof in H.DOFS]
        pbs.append(cpt.DiffractionProblem(body=body, wave_direction=np.pi / 2, omega=1.5))
        out.append(cpt.assemble_dataset(cpt.BEMSolver().solve_all(pbs, progress_bar=False),
                                        hydrostatics=False))
    for var in ("added_mass", "radiation_damping", "excitation_force"):
        a, b = out[0][var].values, out[1][var].values
        assert np.max(np.abs(a - b)) < 1e-9 * np.max(np.abs(b)), var


@pytest.mark.parametrize("poly", [
    [[0, 0], [3, 0], [3, 1], [1, 1], [1, 2.5], [0, 2.5]],            # L shape (non-convex)
    [[-2.0, -0.8], [2.0, -0.3], [2.3, 0.0], [-1.8, 0.0]],            # slanted, heeled section
    [[0, 0], [4, 0], [4, 2], [3, 2], [3, 0.7], [1, 0.7], [1, 2], [0, 2]],   # U shape
])
def test_section_faces_tile_the_polygon(poly):
    poly = np.array(poly, dtype=float)
    faces = H.section_faces(poly, 0.25)
    areas = [area_centroid(np.array(f))[0] for f in faces]
    assert min(areas) > 0.0                                # counter-clockwise, not degenerate
    assert sum(areas) == pytest.approx(area_centroid(poly)[0], rel=1e-12)
    for f in faces:
        edges = np.diff(np.vstack([f, f[:1]]), axis=0)
        assert np.max(np.hypot(edges[:, 0], edges[:, 1])) <= 0.25 + 1e-12


def test_mesh_of_a_heeled_hull_has_its_volume_and_outward_normals():
    h = H.stowed_hull(load_model(ASYM))            # heeled by −13.7° at its equilibrium
    assert abs(h.theta) > 0.1
    mesh = H.hull_mesh(h, 0.2, symmetry=False)
    a, c = area_centroid(h.section)
    assert mesh.volume == pytest.approx(a * h.length, rel=1e-9)
    # outward: the normals point away from the section's centroid on the sides
    side = np.abs(mesh.faces_normals[:, 0]) < 0.5
    rel = mesh.faces_centers[side, 1:] - c
    assert np.all(np.sum(rel * mesh.faces_normals[side, 1:], axis=1) > 0.0)
    lid = cpt.Mesh.from_list_of_faces(H.lid_faces(h.section, h.length, 0.2, 0.05))
    assert np.all(lid.faces_normals[:, 2] < -0.99)


def test_graded_mesh_meets_the_lid_on_panel_corners(hull):
    # cosine spacing clusters panels at the bilges and the waterline; the side edges
    # carry a line of panel corners at the lid's depth, so the lid never crosses a panel
    mesh = H.hull_mesh(hull, 0.15, symmetry=False)
    side = (np.abs(np.abs(mesh.faces_centers[:, 1]) - 1.65) < 1e-9) \
        & (np.abs(mesh.faces_normals[:, 1]) > 0.99)
    corners_z = mesh.vertices[mesh.faces[side]][:, :, 2]
    z = np.unique(np.round(corners_z, 12))
    depth = H.lid_depth(hull, 0.15)
    assert np.min(np.abs(z + depth)) < 1e-12
    steps = np.diff(z)
    assert steps.max() <= 0.15 + 1e-12 and steps.min() < 0.5 * steps.max()   # graded
    ztop, zbot = corners_z.max(axis=1), corners_z.min(axis=1)
    assert not np.any((ztop > -depth + 1e-12) & (zbot < -depth - 1e-12))  # no panel straddles it
    # the mesh still has the box's wetted area and volume
    assert mesh.faces_areas.sum() == pytest.approx(13 * 3.3 + 2 * 13 * hull.draft
                                                   + 2 * 3.3 * hull.draft, rel=1e-12)
    assert mesh.volume == pytest.approx(13 * 3.3 * hull.draft, rel=1e-12)


def test_frequency_grid():
    g = H.frequency_grid(0.05, 8.0)
    assert len(g) == 120 and g[0] == 0.05 and g[79] == 4.0 and g[80] == pytest.approx(4.1)
    assert g[-1] == 8.0
    assert set(H.frequency_grid(0.05, 6.0)) <= set(g)


def capsys_err(capfd) -> str:
    return capfd.readouterr().err


@pytest.mark.slow
def test_cache_makes_a_rerun_free(hull, tmp_path, monkeypatch, capfd):
    st = H.Settings(mesh_size=0.8, omegas=(0.5, 1.0))
    ds, path, hit = H.database(hull, st, cache_dir=tmp_path, progress=False)
    assert not hit and path.is_file() and path.stem == H.cache_key(hull, st)

    def no_solve(*a, **k):
        raise AssertionError("the cache should have answered")

    real = H.compute_dataset
    monkeypatch.setattr(H, "compute_dataset", no_solve)
    ds2, path2, hit2 = H.database(hull, st, cache_dir=tmp_path, progress=False)
    assert hit2 and path2 == path
    assert np.array_equal(ds2["added_mass"].values, ds["added_mass"].values)
    assert H._trusted(ds2, H.cache_key(hull, st)) is None

    # a cached file that lies is never used: values ×3 with the key kept (checksum), another
    # key, an empty file; each is computed again with a one-line note
    import xarray as xr

    monkeypatch.setattr(H, "compute_dataset", real)
    good = path.read_bytes()
    with xr.open_dataset(path, engine="scipy") as raw:
        raw = raw.load()
    forged = raw.copy()
    forged["added_mass"] = 3.0 * forged["added_mass"]
    other = raw.copy()
    other.attrs = dict(raw.attrs, cache_key="0" * 16)
    for name, write in (("checksum", lambda: forged.to_netcdf(path, engine="scipy")),
                        ("other inputs", lambda: other.to_netcdf(path, engine="scipy")),
                        ("cannot be read", lambda: path.write_bytes(b""))):
        path.unlink()
        write()
        ds3, _, hit3 = H.database(hull, st, cache_dir=tmp_path, progress=False)
        err = capsys_err(capfd)
        assert not hit3, name
        assert name in err and str(path) in err and err.count("\n") == 1, (name, err)
        assert np.array_equal(ds3["added_mass"].values, ds["added_mass"].values), name
        assert path.read_bytes() != b""
    assert len(good) > 0
    # any input that changes the coefficients changes the key
    keys = {H.cache_key(hull, s) for s in (st, H.Settings(0.7, (0.5, 1.0)),
                                           H.Settings(0.8, (0.5, 1.1)),
                                           H.Settings(0.8, (0.5, 1.0), water_depth=30.0),
                                           H.Settings(0.8, (0.5, 1.0), lid=False))}
    assert len(keys) == 5


def _settings_of(db):
    return H.Settings(mesh_size=db.mesh_size, omegas=tuple(float(w) for w in db.omega),
                      water_depth=db.water_depth, lid=bool(db.attrs["lid"]),
                      symmetry=db.attrs["symmetry"] == "yOz", grading=db.attrs["grading"])


@pytest.mark.parametrize("path", [DB, COARSE])
def test_shipped_databases_match_the_current_inputs(hull, path):
    db = load_hydro(path)
    assert db.attrs["cache_key"] == H.cache_key(hull, _settings_of(db))


@pytest.mark.slow
def test_stored_coarse_database_is_reproduced(hull):
    # recompute one frequency of the stored coarse database with the current code
    db = load_hydro(COARSE)
    k = int(np.argmin(np.abs(db.omega - 1.5)))
    st = H.Settings(mesh_size=db.mesh_size, omegas=(float(db.omega[k]),))
    ds = H.compute_dataset(hull, st, progress=False)
    A = ds["added_mass"].sel(omega=db.omega[k]).transpose("influenced_dof", "radiating_dof").values
    F = ds["excitation_force"].sel(omega=db.omega[k]).values.ravel()
    assert np.allclose(A, db.A[k], rtol=1e-8, atol=1e-8 * np.abs(db.A[k]).max())
    assert np.allclose(F, db.F[k], rtol=1e-8, atol=1e-8 * np.abs(db.F[k]).max())
    A_inf = ds["added_mass"].sel(omega=np.inf).transpose("influenced_dof", "radiating_dof").values
    assert np.allclose(A_inf, db.A_inf, rtol=1e-8, atol=1e-8 * np.abs(db.A_inf).max())


@pytest.mark.parametrize("argv, key", [
    (["nope.toml"], "not found"),
    ([str(PAPER), "--mesh-size", "-1"], "--mesh-size"),
    ([str(PAPER), "--mesh-size", "abc"], "--mesh-size"),
    ([str(PAPER), "--mesh-size", "0.3", "--omega-max", "9"], "--omega-max"),
    pytest.param([str(PAPER), "--mesh-size", "0.02"], "at most 20000 panels",
                 marks=pytest.mark.slow),          # meshes the hull before refusing: ~5 s
    ([str(PAPER), "--bogus"], "arguments"),
])
def test_bad_input_is_one_line_and_exit_2(argv, key, capsys):
    assert H.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and key in err and err.startswith("error: ")


def test_cli_rerun_from_cache_writes_the_database(tmp_path, capsys):
    out = tmp_path / "db.nc"
    argv = [str(PAPER), "--mesh-size", "0.8", "--omega-max", "0.2", "--omega-step", "0.1",
            "--cache", str(tmp_path / "cache"), "--out", str(out), "--quiet"]
    assert H.main(argv) == 0
    assert "computed" in capsys.readouterr().out
    assert H.main(argv) == 0
    assert "cached" in capsys.readouterr().out
    db = load_hydro(out)
    assert np.allclose(db.omega, [0.1, 0.2]) and db.mesh_size == 0.8
    # the checksum of the data written with it is the one the reader computes (load_hydro
    # checked it above: a database whose data do not match it is refused)
    assert len(db.attrs["data_sha256"]) == 64


def test_cli_takes_the_shipped_database_instead_of_computing(tmp_path, monkeypatch, capsys):
    # a fresh cache: the database shipped beside the model has the same key, so no solve
    def no_solve(*a, **k):
        raise AssertionError("the shipped database should have answered")

    monkeypatch.setattr(H, "compute_dataset", no_solve)
    out = tmp_path / "paper.nc"
    assert H.main([str(PAPER), "--cache", str(tmp_path / "cache"), "--out", str(out),
                   "--quiet"]) == 0
    assert "cached" in capsys.readouterr().out
    a, b = load_hydro(out), load_hydro(DB)
    assert np.array_equal(a.A, b.A) and np.array_equal(a.F, b.F)
