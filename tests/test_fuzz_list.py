"""The fuzz list of issue 18 (item 7), one test per input: a one-line error naming the file and
the key, the right blame, or a valid run; never a traceback or exit status 3.

Each test builds the input that once went wrong and asserts both the outcome (exception
type or exit status) and that the message names the right file and key.
"""
from __future__ import annotations

import pickle

import numpy as np
import pytest

import engines
from hmm_core import System
from hmm_core.problem.errors import InputError
from hmm_core.problem.model import load_model
from hmm_core.problem.scenario import load_scenario
from validation import compare

from conftest import DATA, PAPER, ROOT, SCEN

BEM = ROOT / "models" / "paper_4body_bem.toml"
DB = ROOT / "models" / "paper_4body.hydro.nc"
SHORT = DATA / "short-seq.toml"


def _model(tmp_path, old, new, name="m.toml"):
    text = PAPER.read_text()
    assert old in text
    p = tmp_path / name
    p.write_text(text.replace(old, new))
    return p


def _one_line_error(exc_info, file, key):
    msg = str(exc_info.value)
    assert "\n" not in msg
    assert msg.startswith(f"{file}: "), msg
    assert key in msg, msg
    return msg


# ------------------------------------------------------------------------ scenario values

def test_a_subnormal_dt_is_a_one_line_error_naming_dt(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('name = "tiny"\nt_end = 1.0\ndt = 5e-324\noutput_dt = 0.05\n')
    model = load_model(PAPER)
    with pytest.raises(InputError) as e:            # was OverflowError (exit 3)
        load_scenario(p, model)
    msg = _one_line_error(e, p, "t_end, dt: t_end / dt = 1 s / 4.94066e-324 s")
    assert "2**53" in msg and "raise dt" in msg


def test_a_huge_output_dt_over_a_tiny_dt_names_output_dt(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('name = "x"\nt_end = 1e300\ndt = 1e-10\noutput_dt = 1e300\n')
    with pytest.raises(InputError) as e:
        load_scenario(p, load_model(PAPER))
    _one_line_error(e, p, "dt")


@pytest.mark.parametrize("name", [" ", "\t", "  \n "])
def test_a_blank_scenario_name_is_refused(tmp_path, name):
    p = tmp_path / "s.toml"
    p.write_text(f'name = {name!r}\nt_end = 0.1\n'.replace("'", '"').replace("\n\"", '\\n"'))
    with pytest.raises(InputError) as e:
        load_scenario(p, load_model(PAPER))
    msg = _one_line_error(e, p, "name: expected a string with at least one visible character")
    assert "got" in msg


# ------------------------------------------------------------------------ model values

def test_a_base_mass_of_minus_zero_is_blamed_on_the_mass(tmp_path):
    p = _model(tmp_path, "mass = 27000.0", "mass = -0.0")
    with pytest.raises(InputError) as e:
        load_model(p)
    msg = _one_line_error(e, p, "body[0].mass: expected a floating base with mass > 0")
    assert "inertia 0 for a body of mass 0" not in msg and msg.endswith("got -0.0")


def test_a_subnormal_g_is_blamed_on_g_not_on_the_waves(tmp_path):
    p = _model(tmp_path, "g = 9.81", "g = 5e-324")
    with pytest.raises(InputError) as e:
        System.from_files(p, SCEN / "waves-T15-tau4-H0.6.toml")
    msg = _one_line_error(e, p, "environment.g: expected a number >= 0.01")
    assert "waves" not in msg


@pytest.mark.parametrize("name", ["world", "universe"])
def test_a_body_named_like_an_engine_reserved_name_is_refused(tmp_path, name):
    p = _model(tmp_path, 'name = "deck2"', f'name = "{name}"')
    with pytest.raises(InputError) as e:             # was MuJoCo's multi-line XML error
        load_model(p)
    _one_line_error(e, p, f"body[1].name: expected a name other than 'world'")
    assert repr(name) in str(e.value)


def test_a_body_named_world_exits_2_in_compare_naming_the_clash(tmp_path, capsys):
    p = _model(tmp_path, 'name = "deck4"', 'name = "world"')
    rc = compare.main(["--model", str(p), "--scenario", str(SHORT), "--engines", "mujoco",
                       "--out", str(tmp_path / "out"), "--jobs", "1", "--no-plots"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.count("\n") == 0
    assert f"{p}: body[3].name" in err and "'world'" in err


def test_mujoco_compiler_errors_are_one_line_naming_the_model(monkeypatch):
    from engines import mujoco as mj

    def fail(xml):
        raise ValueError("XML Error: repeated name 'x' in body\nElement 'body', line 24\n")

    monkeypatch.setattr(mj, "_compile", fail)
    system = System.from_files(PAPER, SHORT)
    with pytest.raises(InputError) as e:
        engines.get_engine("mujoco", system)
    msg = _one_line_error(e, PAPER, "MuJoCo cannot compile")
    assert "repeated name" in msg and "line 24" in msg


# ------------------------------------------------------------------------ TOML bytes

def test_a_utf8_byte_order_mark_is_accepted(tmp_path):
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + PAPER.read_bytes())
    assert load_model(p).names == load_model(PAPER).names


@pytest.mark.parametrize("bom,enc,words", [
    (b"\xff\xfe", "utf-16-le", "UTF-16 (little-endian) text (it starts with the byte-order mark ff fe)"),
    (b"\xfe\xff", "utf-16-be", "UTF-16 (big-endian)"),
    (b"", "utf-16-le", "line 1, column"),                 # UTF-16 without a mark
    (b"", "latin-1", "byte 0xe9 at line 1, column"),
])
def test_other_encodings_name_the_encoding_or_the_byte(tmp_path, bom, enc, words):
    p = tmp_path / "enc.toml"
    p.write_bytes(bom + '# créé\nname = "x"\nt_end = 0.1\n'.encode(enc))
    with pytest.raises(InputError) as e:
        load_scenario(p, load_model(PAPER))
    msg = _one_line_error(e, p, words)
    assert "Invalid statement" not in msg


# ------------------------------------------------------------------------ engines' doors

BAD_TIMES = ["3", b"3", True, 1 + 0j, np.array([1.0, 2.0]), np.array("3"), None,
             float("nan"), float("inf")]


@pytest.fixture(scope="module")
def short_system():
    return System.from_files(PAPER, SHORT)


@pytest.mark.parametrize("path", ["built-in loads", "own loads"])
@pytest.mark.parametrize("name", list(engines.ENGINES))
def test_every_engine_refuses_a_time_that_is_not_a_real_number(short_system, name, path):
    """On the lean path (the built-in loads) and on the general one (loads of one's own)."""
    from own_loads import OwnLoads, with_loads

    system = (short_system if path == "built-in loads"
              else with_loads(short_system, OwnLoads(short_system.loads)))
    eng = engines.get_engine(name, system)
    y = system.initial_base_state
    for t in BAD_TIMES:
        with pytest.raises((TypeError, ValueError), match=r"^t: expected a (finite )?time in s"):
            eng.accelerations(t, y)
    ref = eng.accelerations(0.5, y)[0]
    for t in (np.float32(0.5), np.float64(0.5), np.array(0.5)):
        assert np.allclose(eng.accelerations(t, y)[0], ref, rtol=1e-12, atol=1e-12)


#: the engines whose public call hands the caller's state straight to a compiled call, and
#: that call (one signature, compiling disabled: any other type takes the checked path)
FAST_ENTRY = {"hmm": ("engines.hmm", "_solve"), "pinocchio": ("engines.pinocchio", "_configure"),
              "mujoco": ("engines.mujoco", "_solve_direct")}


@pytest.mark.parametrize("name", sorted(FAST_ENTRY))
def test_odd_state_arrays_give_the_same_answer_without_recompiling(short_system, name):
    """A read-only, non-contiguous, list or tuple state, an int state, a state with one
    entry too many or too few: the same answer as the plain array (copied at the door) or the
    one-line error, and still one kernel."""
    import importlib
    eng = engines.get_engine(name, short_system)
    y = short_system.initial_base_state.copy() + np.array([0.1, 0.05, 0.02, 0.1, -0.1, 0.05])
    ref_a, ref_t = eng.accelerations(0.5, y)
    ro = y.copy()
    ro.setflags(write=False)
    strided = np.repeat(y, 2)[::2]
    for s in (ro, strided, y.tolist(), tuple(y)):
        a, tq = eng.accelerations(0.5, s)
        assert np.array_equal(a, ref_a) and np.array_equal(tq, ref_t)
    ints = np.array([0, 0, 0, 1, 0, 0])
    assert np.array_equal(eng.accelerations(0.5, ints)[0],
                          eng.accelerations(0.5, ints.astype(float))[0])
    for bad in (np.append(y, 0.0), y[:5].copy()):
        with pytest.raises(ValueError, match=r"^base_state: expected a real array of shape"):
            eng.accelerations(0.5, bad)
    module, fn = FAST_ENTRY[name]
    kernel = getattr(importlib.import_module(module), fn)
    assert len(kernel.signatures) == 1, kernel.signatures     # no second compilation
    # a time of another type is converted once at the door: every compiled call of the
    # engine gets the same float (no kernel compiles for an int, float32 or 0-d array t)
    from numba.core.registry import CPUDispatcher
    mods = [importlib.import_module(m) for m in (module, "engines.common",
                                                 "hmm_core.compiled.batchkernel")]
    kernels = {(m.__name__, k): v for m in mods for k, v in vars(m).items()
               if isinstance(v, CPUDispatcher)}
    before = {k: len(v.signatures) for k, v in kernels.items()}
    for t in (1, np.float32(0.5), np.array(0.5), np.float64(0.5)):
        a, tq = eng.accelerations(t, y)
        assert np.array_equal(a, eng.accelerations(float(t), y)[0])
    grown = [k for k, v in kernels.items() if len(v.signatures) != before[k]]
    assert not grown, grown
    # the answers are fresh arrays each call, not views of a buffer the next call rewrites
    a2, _ = eng.accelerations(1.5, y)
    assert not np.shares_memory(a2, ref_a) and np.array_equal(eng.accelerations(0.5, y)[0], ref_a)


# ------------------------------------------------------------------------ the database

def _bem_with(tmp_path, raw: bytes):
    db = tmp_path / "damaged.hydro.nc"
    db.write_bytes(raw)
    p = tmp_path / "bem.toml"
    p.write_text(BEM.read_text().replace("paper_4body.hydro.nc", str(db)))
    return p, db


def test_a_byte_flipped_database_is_blamed_on_the_database_not_the_period(tmp_path):
    raw = bytearray(DB.read_bytes())
    from scipy.io import netcdf_file
    with netcdf_file(DB, "r", mmap=False) as nc:
        omega = np.array(nc.variables["omega"].data)
    # flip the sign byte of the first finite frequency: the grid is no longer positive
    target = np.asarray(omega[np.isfinite(omega)][0], dtype=">f8").tobytes()
    at = bytes(raw).find(target)
    assert at > 0
    raw[at] ^= 0x80
    p, db = _bem_with(tmp_path, bytes(raw))
    with pytest.raises(InputError) as e:
        System.from_files(p, SCEN / "waves-T15-tau4-H0.6.toml")
    msg = _one_line_error(e, db, "data_sha256")      # the checksum of its data finds it first
    assert "damaged" in msg and "waves.period" not in msg


def _flip_in_variable(name, index, bit):
    """The shipped database's bytes with one bit of one stored value of variable ``name``
    flipped (a low mantissa bit: the value stays finite and plausible)."""
    from scipy.io import netcdf_file

    raw = bytearray(DB.read_bytes())
    with netcdf_file(DB, "r", mmap=False) as nc:
        value = np.asarray(nc.variables[name].data).ravel()[index]
    target = np.asarray(value, dtype=">f8").tobytes()
    at = bytes(raw).find(target)
    assert at > 0 and bytes(raw).count(target) >= 1
    raw[at + 7] ^= 1 << bit                          # big-endian: byte 7 is the lowest
    return bytes(raw), float(value)


@pytest.mark.parametrize("name,index,bit", [("added_mass", 40, 3), ("radiation_damping", 77, 0),
                                            ("excitation_force", 5, 6)])
def test_a_bit_flipped_in_a_databases_data_is_found_by_its_checksum(tmp_path, name, index, bit):
    """A flip that keeps the value finite and plausible (a change of a few ulps to 1e-13 of
    it) passes every range check; the checksum of the data the file records
    (``data_sha256``, written by validation/hydro.py) finds it: one line naming the file."""
    from hmm_core.hydrodynamics.cummins import _DATABASES
    from hmm_core.hydrodynamics.database import load_hydro

    raw, value = _flip_in_variable(name, index, bit)
    db = tmp_path / "flipped.hydro.nc"
    db.write_bytes(raw)
    _DATABASES.clear()
    with pytest.raises(InputError) as e:
        load_hydro(db)
    msg = _one_line_error(e, db, "data_sha256")
    assert "damaged" in msg and "validation/hydro.py" in msg


def test_a_database_without_a_checksum_is_read_as_it_is(tmp_path):
    """A database written by another tool (Capytaine's own export) records no checksum: it is
    read (its ranges and layout checked), the same numbers as with one."""
    from scipy.io import netcdf_file

    from hmm_core.hydrodynamics.database import CHECKSUM_ATTR, load_hydro

    with netcdf_file(DB, "r", mmap=False) as nc:
        assert CHECKSUM_ATTR in nc._attributes     # the shipped one has it
    raw = DB.read_bytes()
    name = CHECKSUM_ATTR.encode()
    at = raw.find(name)
    assert at > 0
    # rename the attribute in place (same length): the file then records no checksum
    db = tmp_path / "no-checksum.hydro.nc"
    db.write_bytes(raw[:at] + b"x" * len(name) + raw[at + len(name):])
    a, b = load_hydro(DB), load_hydro(db)
    assert CHECKSUM_ATTR not in b.attrs
    assert np.array_equal(a.A, b.A) and np.array_equal(a.B, b.B)


def test_a_database_whose_header_bytes_are_flipped_names_the_file(tmp_path):
    raw = DB.read_bytes()
    outcomes = set()
    for i in range(0, 400, 7):                   # the header: names, attributes, sizes
        b = bytearray(raw)
        b[i] ^= 0xFF
        p, db = _bem_with(tmp_path, bytes(b))
        try:
            from hmm_core.hydrodynamics.cummins import _DATABASES
            _DATABASES.clear()
            load_model(p)
            from hmm_core.hydrodynamics.database import load_hydro
            load_hydro(db)
            outcomes.add("ok")
        except InputError as exc:
            assert str(exc).startswith(f"{db}: ") and "\n" not in str(exc), str(exc)
            outcomes.add("error")
    assert "error" in outcomes


@pytest.mark.parametrize("cut", [0, 100, 20000])
def test_a_truncated_database_names_the_file(tmp_path, cut):
    p, db = _bem_with(tmp_path, DB.read_bytes()[:cut])
    from hmm_core.hydrodynamics.database import load_hydro
    with pytest.raises(InputError) as e:
        load_hydro(db)
    _one_line_error(e, db, "")


def test_a_pickled_dict_in_the_fit_cache_is_not_loaded_and_is_fitted_again(tmp_path,
                                                                            monkeypatch, capsys):
    """The radiation-fit cache holding a pickle (a dict): a note, a new fit, no exit 3."""
    from hmm_core.hydrodynamics import cummins

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    db = cummins.database(DB)
    key = (db.source, float(cummins.FIT_TOLERANCE), 30.0, 0.02, 3)
    path = cummins._fit_cache_path(db, key)
    path.parent.mkdir(parents=True)
    path.write_bytes(pickle.dumps({"A": [1.0], "B": "poison"}))
    notes = []
    assert cummins._read_fit(path, cummins._fit_key(db, key), notes.append) is None
    assert len(notes) == 1 and str(path) in notes[0] and "cannot be read as a fit" in notes[0]


# ------------------------------------------------------------------------ --out

@pytest.mark.parametrize("out,words", [
    ("", "--out: expected a folder name"),
    ("  ", "--out: expected a folder name"),
    ("/", "--out: expected a folder below the filesystem root"),
    ("/..", "--out: expected a folder below the filesystem root"),
])
def test_compare_refuses_an_empty_or_root_out(tmp_path, capsys, monkeypatch, out, words):
    monkeypatch.chdir(tmp_path)
    rc = compare.main(["--scenario", str(SHORT), "--engines", "hmm", "--out", out,
                       "--jobs", "1", "--no-plots"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.count("\n") == 0 and words in err, err
    assert list(tmp_path.iterdir()) == []                  # nothing written in the cwd


def test_compare_an_out_name_too_long_is_one_line_exit_2(tmp_path, capsys):
    out = tmp_path / ("x" * 300)
    rc = compare.main(["--scenario", str(SHORT), "--engines", "hmm", "--out", str(out),
                       "--jobs", "1", "--no-plots"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.count("\n") == 0, err
    assert err.startswith(f"error: cannot use {out}") and "too long" in err and "--out" in err
    assert "internal error" not in err


# ------------------------------------------------------------------------ item 8: unit slips

def _tonnes(tmp_path):
    import re

    text = re.sub(r"^mass = ([0-9.]+)", lambda m: f"mass = {float(m.group(1)) / 1000!r}",
                  PAPER.read_text(), flags=re.M)
    p = tmp_path / "tonnes.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("path", [PAPER, ROOT / "models" / "asymmetric_3body.toml",
                                  ROOT / "models" / "tree_6body.toml", BEM])
def test_the_shipped_models_get_no_plausibility_note(path):
    from hmm_core.problem.plausibility import natural_periods, plausibility_notes

    model = load_model(path)
    assert plausibility_notes(model) == []
    T = natural_periods(model)
    assert all(0.3 <= v <= 60.0 for v in T.values()), T


def test_masses_in_tonnes_get_notes_naming_the_draft_displacement_and_heave_period(tmp_path):
    from hmm_core.problem.plausibility import natural_periods, plausibility_notes

    p = _tonnes(tmp_path)
    model = load_model(p)                                       # not refused
    notes = plausibility_notes(model)
    assert len(notes) == 3, notes
    assert all(n.startswith(f"{p}: ") and "\n" not in n and "tonnes" in n for n in notes)
    assert "the draft at rest is 0.91 mm" in notes[0] and "base hull's height (1.64 m)" in notes[0]
    assert "displacement" in notes[1]
    assert "heave natural period" in notes[2]
    # heave: 2 pi sqrt(m / (rho g B L)), the box's own formula
    T = natural_periods(model)["heave"]
    assert T == pytest.approx(2 * np.pi * np.sqrt(40.0 / (1025 * 9.81 * 3.3 * 13.0)), rel=1e-4)


def test_compare_prints_the_unit_slip_note_once_and_puts_it_in_the_report(tmp_path, capsys):
    p = _tonnes(tmp_path)
    out = tmp_path / "out"
    rc = compare.main(["--model", str(p), "--scenario", str(SHORT), "--scenario",
                       str(DATA / "still.toml"), "--engines", "hmm", "--out", str(out),
                       "--jobs", "1", "--no-plots"])
    err = capsys.readouterr().err
    assert rc in (0, 1)                                         # runs (a capsize may stop it)
    draft = [ln for ln in err.splitlines() if "the draft at rest" in ln]
    assert len(draft) == 1 and draft[0].startswith(f"note: {p}: "), err
    assert "the draft at rest is 0.91 mm" in (out / "report.md").read_text()


def test_compare_with_the_shipped_model_prints_no_unit_slip_note(tmp_path, capsys):
    rc = compare.main(["--scenario", str(SHORT), "--engines", "hmm", "--out",
                       str(tmp_path / "out"), "--jobs", "1", "--no-plots"])
    err = capsys.readouterr().err
    assert rc == 0 and "units slipped" not in err
    assert "units slipped" not in (tmp_path / "out" / "report.md").read_text()
