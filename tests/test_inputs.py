"""Every bad-input kind gives a one-line error naming the file, the key and what was expected.

The kinds are those docs/inputs.md lists (section "Errors").
"""
import re
from pathlib import Path
import subprocess
import sys

import pytest

from conftest import PAPER, ROOT
from hmm_core.problem.errors import InputError
from hmm_core.problem.model import load_model
from hmm_core.problem.scenario import load_scenario

BASE_SCEN = '[spreading]\nform = "sequential"\nduration = 15.0\n'


def _model_with(tmp_path, old, new):
    text = PAPER.read_text()
    assert old in text
    p = tmp_path / "bad_m.toml"
    p.write_text(text.replace(old, new, 1))
    return p


MODEL_CASES = [
    # (kind, old text, new text, key in message, words in message)
    ("unknown key", 'inertia = 26210.0', 'inertia = 26210.0\nmas = 3.0', "body[0]: ",
     "unknown key 'mas' (did you mean 'mass'?)"),
    ("unknown key before missing key", 'mass = 27000.0', 'masss = 27000.0', "body[0]: ",
     "unknown key 'masss' (did you mean 'mass'?)"),
    ("unknown table", '[environment]', '[enviroment]', "m.toml: unknown key",
     "'enviroment' (did you mean 'environment'?)"),
    ("parent listed later", 'parent = "base"\nhinge = [1.21, 1.64]', 'parent = "deck4"\nhinge = [1.21, 1.64]',
     "body[2].parent", "'deck4' comes later"),
    ("parent misspelt", 'parent = "link3"', 'parent = "lnk3"', "body[3].parent",
     "did you mean 'link3'?"),
    ("missing key", 'mass = 27000.0                  # kg\n', '', "body[0].mass", "required"),
    ("wrong type", 'mass = 27000.0', 'mass = "heavy"', "body[0].mass", "number"),
    ("negative mass", 'mass = 6500.0', 'mass = -6500.0', "body[1].mass", ">= 0"),
    ("negative inertia", 'inertia = 9180.0', 'inertia = -1.0', "body[1].inertia", ">= 0"),
    ("non-positive length", 'length = 13.0                   # m', 'length = 0.0  # m', "body[0].length", "> 0"),
    ("parent later", 'parent = "link3"', 'parent = "deck5"', "body[3].parent", "earlier"),
    ("clockwise hull", 'hull = [[-1.65, 0.0], [1.65, 0.0], [1.65, 1.64], [-1.65, 1.64]]',
     'hull = [[-1.65, 0.0], [-1.65, 1.64], [1.65, 1.64], [1.65, 0.0]]', "body[0].hull", "counter-clockwise"),
    ("self-intersecting hull", 'hull = [[-1.65, 0.0], [1.65, 0.0], [1.65, 1.64], [-1.65, 1.64]]',
     'hull = [[-1.65, 0.0], [1.65, 1.64], [1.65, 0.0], [-1.65, 1.64]]', "body[0].hull", "simple polygon"),
    ("length without hull", 'inertia = 0.0', 'inertia = 0.0\nlength = 2.0', "body[2].length", "hull"),
    ("damping without hull", 'inertia = 0.0', 'inertia = 0.0\ndamping = [0.0, 1.0, 1.0]', "body[2].damping", "hull"),
    ("missing hinge", 'hinge = [1.21, 1.64]\n', '', "body[2].hinge", "required"),
    ("bad vector", 'com = [1.65, 0.53]', 'com = [1.65]', "body[1].com", "2 finite numbers"),
    ("duplicate name", 'name = "deck4"', 'name = "deck2"', "body[3].name", "not used"),
    ("bad environment", 'g = 9.81            # m/s^2', 'g = -9.81', "environment.g", ">= 0.01"),
    ("huge environment", 'g = 9.81            # m/s^2', 'g = 1e300', "environment.g", "<= 100"),
    ("huge coordinate", 'com = [0.0, 0.491]', 'com = [1e300, 0.491]', "body[0].com", "10000 m"),
    ("huge mass", 'mass = 6500.0', 'mass = 1e300', "body[1].mass", "<= 1e+10"),
    # found by the fuzzer: MuJoCo cannot build a body this light
    ("tiny mass", 'mass = 27000.0', 'mass = 1e-300', "body[0].mass", "at least 1e-06 kg"),
    ("zero-area hull", 'hull = [[-1.65, 0.0], [1.65, 0.0], [1.65, 1.64], [-1.65, 1.64]]',
     'hull = [[-1e-300, 0.0], [1e-300, 0.0], [1e-300, 1e-300], [-1e-300, 1e-300]]', "body[0].hull",
     "area"),
]


@pytest.mark.parametrize("kind,old,new,key,words", MODEL_CASES, ids=[c[0] for c in MODEL_CASES])
def test_bad_model(tmp_path, kind, old, new, key, words):
    p = _model_with(tmp_path, old, new)
    with pytest.raises(InputError) as ei:
        load_model(p)
    msg = str(ei.value)
    assert "\n" not in msg
    assert msg.startswith(str(p) + ": ")
    assert key in msg and words in msg, msg


SCEN_CASES = [
    ("unknown key", BASE_SCEN + 'foo = 1\n', "spreading: ", "unknown key 'foo' (allowed here: "),
    ("unknown top key", 'tend = 3.0\n' + BASE_SCEN, "unknown key 'tend'", "did you mean 't_end'?"),
    ("unknown key before missing key", '[spreading]\nform = "sequential"\nduraton = 15.0\n',
     "spreading: ", "unknown key 'duraton' (did you mean 'duration'?)"),
    ("misspelt form", BASE_SCEN.replace('sequential', 'sequental'), "spreading.form",
     "did you mean 'sequential'?"),
    ("missing key", '[spreading]\nform = "sequential"\n', "spreading.duration", "required"),
    ("wrong type", BASE_SCEN.replace('15.0', '"fast"'), "spreading.duration", "number"),
    ("non-positive duration", BASE_SCEN.replace('15.0', '0.0'), "spreading.duration", "> 0"),
    ("non-positive step", 'dt = -0.01\n' + BASE_SCEN, "dt", "> 0"),
    ("non-positive period", BASE_SCEN + '[waves]\nheight = 0.5\nperiod = 0.0\n', "waves.period",
     "in [0.1, 100]"),
    ("tiny period", BASE_SCEN + '[waves]\nheight = 0.5\nperiod = 1e-300\n', "waves.period",
     "in [0.1, 100]"),
    ("huge period", BASE_SCEN + '[waves]\nheight = 0.5\nperiod = 1e300\n', "waves.period",
     "in [0.1, 100]"),
    ("huge GM", BASE_SCEN + '[waves]\nheight = 0.5\nperiod = 4.0\nGM = 1e300\n', "waves.GM",
     "in [1e-06, 100]"),
    ("non-positive AR step", BASE_SCEN + '[wind]\n[wind.fluctuating]\ndt = 0\n',
     "wind.fluctuating.dt", "in [0.001, 60]"),
    ("tiny AR step", BASE_SCEN + '[wind]\n[wind.fluctuating]\ndt = 1e-9\n',
     "wind.fluctuating.dt", "in [0.001, 60]"),
    ("huge v10", BASE_SCEN + '[wind]\n[wind.fluctuating]\nv10 = 1e300\n',
     "wind.fluctuating.v10", "in [1, 100]"),
    ("tiny v10", BASE_SCEN + '[wind]\n[wind.fluctuating]\nv10 = 1e-300\n',
     "wind.fluctuating.v10", "in [1, 100]"),
    ("huge mean wind", BASE_SCEN + '[wind]\nmean_speed = 1e300\n', "wind.mean_speed",
     "in [-100, 100]"),
    ("AR order out of range", BASE_SCEN + '[wind]\n[wind.fluctuating]\norder = 0\n',
     "wind.fluctuating.order", "from 1 to 64"),
    ("no spreading, no t_end", 'dt = 0.01\n', "t_end", "required when nothing moves"),
    ("custom without stages, no t_end", '[spreading]\nform = "custom"\n', "t_end",
     "required when nothing moves"),
    ("spreading shorter than dt", BASE_SCEN.replace('15.0', '0.01'), "spreading.duration",
     "at least one time step dt = 0.005 s"),
    ("stage shorter than dt", '[spreading]\nform = "custom"\n[[spreading.stage]]\n'
     'joint = "deck4"\nstart = 1.0\nend = 1.000000001\ndelta_deg = 10.0\n',
     "spreading.stage[0].end", "at least one time step"),
    ("stage before 0", '[spreading]\nform = "custom"\n[[spreading.stage]]\n'
     'joint = "deck4"\nstart = -1.0\nend = 2.0\ndelta_deg = 10.0\n',
     "spreading.stage[0].start", ">= 0"),
    ("stage on the base", '[spreading]\nform = "custom"\n[[spreading.stage]]\n'
     'joint = "base"\nstart = 0.0\nend = 2.0\ndelta_deg = 10.0\n',
     "spreading.stage[0].joint", "not the floating base"),
    ("joint misspelt", '[spreading]\nform = "custom"\n[[spreading.stage]]\n'
     'joint = "dek4"\nstart = 0.0\nend = 2.0\ndelta_deg = 10.0\n',
     "spreading.stage[0].joint", "did you mean 'deck4'?"),
    ("duration with custom", '[spreading]\nform = "custom"\nduration = 3.0\n',
     "spreading.duration", "no duration"),
    ("stage with a named form", BASE_SCEN + '[[spreading.stage]]\njoint = "deck4"\n'
     'start = 0.0\nend = 2.0\ndelta_deg = 10.0\n', "spreading.stage", "only with form"),
    ("t_end below output_dt", 't_end = 0.01\n' + BASE_SCEN, "t_end", ">= output_dt"),
    ("negative height", BASE_SCEN + '[waves]\nheight = -0.5\nperiod = 4.0\n', "waves.height",
     "in [0, 50]"),
    ("negative seed", BASE_SCEN + '[wind]\n[wind.fluctuating]\nseed = -1\n',
     "wind.fluctuating.seed", ">= 0"),
    ("bad form", BASE_SCEN.replace('sequential', 'zigzag'), "spreading.form", "one of"),
    ("bad profile", BASE_SCEN + 'profile = "linear"\n', "spreading.profile", "one of"),
    ("unknown joint", '[spreading]\nform = "custom"\n[[spreading.stage]]\njoint = "deck9"\n'
     'start = 0.0\nend = 2.0\ndelta_deg = 10.0\n', "spreading.stage[0].joint", "joint"),
    ("stage ends before start", '[spreading]\nform = "custom"\n[[spreading.stage]]\njoint = "deck4"\n'
     'start = 3.0\nend = 2.0\ndelta_deg = 10.0\n', "spreading.stage[0].end", "> start"),
    ("beaufort out of range", BASE_SCEN + '[wind]\nbeaufort = 13\n', "wind.beaufort", "<= 11"),
    ("beaufort and speed", BASE_SCEN + '[wind]\nbeaufort = 3\nmean_speed = 2.0\n', "wind.mean_speed", "not both"),
    ("output_dt not multiple", 'output_dt = 0.0123\n' + BASE_SCEN, "output_dt", "multiple"),
    ("bad toml", 'name = \n', "invalid TOML", "line 1, column"),
    ("deep toml", 'a = ' + '[' * 20000 + ']' * 20000 + '\n', "invalid TOML", "nested too deeply"),
    ("not utf-8", 'name = "\udcff"\n', "not a UTF-8 text file", "byte"),
]


@pytest.mark.parametrize("kind,text,key,words", SCEN_CASES, ids=[c[0] for c in SCEN_CASES])
def test_bad_scenario(tmp_path, kind, text, key, words):
    model = load_model(PAPER)
    p = tmp_path / "bad_scenario.toml"
    p.write_bytes(text.encode("utf-8", "surrogateescape"))
    with pytest.raises(InputError) as ei:
        load_scenario(p, model)
    msg = str(ei.value)
    assert "\n" not in msg
    assert msg.startswith(str(p) + ": ")
    assert key in msg and words in msg, msg


def test_missing_file_is_input_error(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_model(tmp_path / "nope.toml")


def test_cli_prints_one_line_and_no_traceback(tmp_path):
    p = _model_with(tmp_path, 'mass = 6500.0', 'mass = -6500.0')
    r = subprocess.run([sys.executable, str(ROOT / "validation" / "compare.py"), "--model", str(p),
                        "--scenario", "static-seq-15", "--out", str(tmp_path / "out")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr
    assert str(p) in lines[0] and "body[1].mass" in lines[0]
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------- the documented keys

EXAMPLES = ROOT / "examples"
DOCS = ROOT / "docs" / "inputs.md"


def _table_name(prefix: str) -> str:
    """``body[3]`` -> ``[[body]]``, ``wind.fluctuating`` -> ``[wind.fluctuating]``, '' -> top level."""
    if not prefix:
        return "top level"
    plain = re.sub(r"\[\d+\]", "", prefix)
    return f"[[{plain}]]" if prefix.endswith("]") else f"[{plain}]"


def _accepted_keys(monkeypatch):
    """``{(file kind, table, key)}`` asked for and declared while loading every shipped file.

    Table is instrumented: every key a loader reads (``_ask``) and every key a
    table declares (``keys``) is recorded, with the kind of file being loaded.
    The files: the templates, every model in models/, every scenario in
    validation/scenarios/ and tests/data/ (each against the first shipped
    model it fits), every model in models/ and tests/data/models/.
    """
    from hmm_core.problem import tomlio

    asked, declared = set(), set()
    kind = {"now": None}
    init, ask = tomlio.Table.__init__, tomlio.Table._ask

    def init_(self, file, prefix, data, keys=None):
        init(self, file, prefix, data, keys)
        for k in keys or ():
            declared.add((kind["now"], _table_name(prefix), k))

    def ask_(self, name):
        ask(self, name)
        asked.add((kind["now"], _table_name(self.prefix), name))

    monkeypatch.setattr(tomlio.Table, "__init__", init_)
    monkeypatch.setattr(tomlio.Table, "_ask", ask_)
    kind["now"] = "Model"
    models = [load_model(p) for p in [EXAMPLES / "model.toml"] + sorted((ROOT / "models").glob("*.toml"))
              + sorted((ROOT / "tests" / "data" / "models").glob("*.toml"))]
    kind["now"] = "Scenario"
    scenarios = ([EXAMPLES / "scenario.toml"] + sorted((ROOT / "validation" / "scenarios").glob("*.toml"))
                 + sorted((ROOT / "tests" / "data").glob("*.toml")))
    for p in scenarios:
        for m in models:
            try:
                load_scenario(p, m)
                break
            except InputError:
                continue
        else:
            pytest.fail(f"{p} loads with none of the shipped models")
    return asked, declared


def _documented() -> dict:
    """``{(file kind, table): {keys}}`` from the key tables of docs/inputs.md."""
    out, where = {}, None
    head = re.compile(r"^### (Model|Scenario) file, (top level|`(\[\[?[a-z.]+\]\]?)`)\s*$")
    for line in DOCS.read_text().splitlines():
        m = head.match(line)
        if m:
            where = (m.group(1), m.group(3) or m.group(2))
            out[where] = set()
        elif line.startswith("#"):
            where = None
        elif where is not None:
            row = re.match(r"^\| `([A-Za-z0-9_]+)` \|", line)
            if row:
                out[where].add(row.group(1))
    return out


def test_docs_cover_every_key_the_loaders_accept(monkeypatch):
    asked, declared = _accepted_keys(monkeypatch)
    # every declared key is read by some shipped file (the files exercise every branch) ...
    assert declared - asked == set(), f"declared but never read by a shipped file: {declared - asked}"
    assert asked - declared == set()
    assert len(asked) >= 35
    # ... and every one is in docs/inputs.md's table of its table
    docs = _documented()
    missing = sorted(f"{k} {t} {key}" for k, t, key in asked if key not in docs.get((k, t), set()))
    assert not missing, "keys missing from docs/inputs.md: " + ", ".join(missing)
    extra = sorted(f"{k} {t} {key}" for (k, t), keys in docs.items() for key in keys
                   if (k, t, key) not in asked)
    assert not extra, "docs/inputs.md documents keys the loaders do not accept: " + ", ".join(extra)


def test_templates_run_and_the_custom_template_is_the_sequential_form():
    import numpy as np

    from hmm_core import System
    from hmm_core.problem.scenario import load_scenario_data

    s = System.from_files(EXAMPLES / "model.toml", EXAMPLES / "scenario.toml")
    assert s.model.names == ["base", "deck2", "link3", "deck4"]
    assert s.wind is not None and s.wind.values is not None and s.GM == pytest.approx(0.2728, abs=1e-4)
    seq = load_scenario_data({"spreading": {"form": "sequential", "duration": 15.0}}, s.model)
    for t in np.linspace(-1.0, 16.0, 341):
        for a, b in zip(s.scenario.schedule.reference(t), seq.schedule.reference(t)):
            assert np.allclose(a, b, rtol=0, atol=1e-12), t
    assert s.scenario.t_end == 35.0 == seq.t_end


# --------------------------------------------------------------------------- through the Python API

SEQ15 = ROOT / "validation" / "scenarios" / "static-seq-15.toml"
PLACEHOLDER_TEXT = ("<file>", "<syntax>", "<api>", "<root>")


def _one_line_error(exc, *starts):
    msg = str(exc)
    assert "\n" not in msg and not any(p in msg for p in PLACEHOLDER_TEXT), msg
    assert any(msg.startswith(f"{s}: ") or msg.startswith(f"{s} (") for s in starts), msg
    return msg


# the issue's fuzzed inputs that leaked other exceptions: (scenario text, words in the message)
ISSUE_SCENARIOS = [
    ('t_end = 1e300\n' + BASE_SCEN, "t_end, dt: t_end / dt"),
    ('dt = 1e-300\noutput_dt = 1e-300\n' + BASE_SCEN, "more than any run can count"),
    ('dt = 1e-7\noutput_dt = 1e-5\n' + BASE_SCEN, "more than the limit of 10,000,000"),
    (BASE_SCEN + '[wind]\n[wind.fluctuating]\ndt = 1e-9\n', "wind.fluctuating.dt"),
    (BASE_SCEN + '[waves]\nheight = 0.6\nperiod = 1e-300\n', "waves.period"),
    (BASE_SCEN + '[waves]\nheight = 0.6\nperiod = 1e300\n', "waves.period"),
    (BASE_SCEN + '[wind]\n[wind.fluctuating]\nv10 = 1e300\n', "wind.fluctuating.v10"),
    (BASE_SCEN + '[wind]\n[wind.fluctuating]\nv10 = 1e-300\n', "wind.fluctuating.v10"),
    (BASE_SCEN + '[wind]\n[wind.fluctuating]\nv10 = 1.0\ndt = 0.001\norder = 8\n',
     "no usable AR model"),
    ('x = ' + '{a = ' * 20000 + '1' + '}' * 20000 + '\n', "nested too deeply"),
    # found by the fuzzer: more rows than an integer can hold, nothing moving
    ('t_end = 1e300\ndt = 1e-9\noutput_dt = 2e-9\n', "more than any run can count"),
]


@pytest.mark.parametrize("text,words", ISSUE_SCENARIOS, ids=range(len(ISSUE_SCENARIOS)))
def test_from_files_raises_only_input_error(tmp_path, text, words):
    from hmm_core import System

    p = tmp_path / "sc.toml"
    p.write_text(text)
    with pytest.raises(InputError) as ei:
        System.from_files(PAPER, p)
    assert words in _one_line_error(ei.value, p)


def test_file_kinds_are_named(tmp_path):
    import os

    from hmm_core import System

    (tmp_path / "folder.toml").mkdir()
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    big = tmp_path / "big.toml"
    with open(big, "wb") as fh:
        fh.truncate(17 * 2 ** 20)
    for path, words in [(tmp_path / "folder.toml", "is a directory"),
                        (Path("/dev/null"), "is a character device, not a regular file"),
                        (fifo, "is a named pipe"),
                        (tmp_path / "nope.toml", "file not found"),
                        (PAPER / "x.toml", "a part of the path is a file"),
                        (big, "larger than 16 MiB")]:
        for args in ((path, SEQ15), (PAPER, path)):
            with pytest.raises(InputError) as ei:
                System.from_files(*args)
            assert words in _one_line_error(ei.value, path), (path, str(ei.value))


def test_with_scenario_validates_like_the_loader(paper_seq15):
    src = str(SEQ15)
    for changes, key, words in [({"dt": 0.0}, "dt", "> 0"), ({"dt": -0.01}, "dt", "> 0"),
                                ({"output_dt": 0.001}, "output_dt", "multiple of dt"),
                                ({"dt": 0.02}, "output_dt", "multiple of dt"),
                                ({"t_end": 0.01}, "t_end", ">= output_dt"),
                                ({"t_end": 1e300}, "t_end, dt", "integrator steps"),
                                ({"dt": float("nan")}, "dt", "finite"),
                                ({"name": ""}, "name", "visible character"), ({"name": " "}, "name", "visible character")]:
        with pytest.raises(InputError) as ei:
            paper_seq15.with_scenario(**changes)
        msg = _one_line_error(ei.value, src)
        assert f"(changed in code: {', '.join(changes)}): {key}" in msg and words in msg, msg
    with pytest.raises(InputError, match=r"unknown scenario field 'tend' \(did you mean 't_end'\?\)"):
        paper_seq15.with_scenario(tend=3.0)
    ok = paper_seq15.with_scenario(dt=0.0025).with_scenario(t_end=5.0)
    assert (ok.scenario.dt, ok.scenario.t_end, ok.scenario.n_rows) == (0.0025, 5.0, 101)
    assert ok.scenario.source == f"{src} (changed in code: dt, t_end)"


def test_scenario_and_model_built_in_code_are_checked():
    from dataclasses import replace

    from hmm_core import Model, System
    from hmm_core.problem.scenario import Scenario
    from hmm_core.loads.schedule import Schedule

    model = load_model(PAPER)
    sc = Scenario(name="code", t_end=2.0, dt=0.0, output_dt=0.05, schedule=Schedule(model.n, []))
    with pytest.raises(InputError) as ei:
        System(model, sc)
    assert _one_line_error(ei.value, "scenario built in code") == \
        "scenario built in code: dt: expected a number > 0, got 0.0"
    bodies = list(model.bodies)
    bodies[1] = replace(bodies[1], mass=-1.0)
    with pytest.raises(InputError) as ei:
        Model(tuple(bodies), model.environment)
    assert _one_line_error(ei.value, "model built in code").startswith(
        "model built in code: body[1].mass: expected")
    with pytest.raises(InputError, match="spreading: expected a schedule of the model's 4 bodies"):
        System(model, replace(sc, dt=0.005, schedule=Schedule(3, [])))


def test_run_limits_refuse_and_can_be_lifted(tmp_path):
    from hmm_core import System
    from hmm_core.problem.scenario import RunLimits, default_limits, set_default_limits

    model = load_model(PAPER)
    p = tmp_path / "long.toml"
    p.write_text("t_end = 200.0\ndt = 1e-5\noutput_dt = 0.01\n")
    sc = load_scenario(p, model)
    with pytest.raises(InputError) as ei:
        System(model, sc)
    msg = _one_line_error(ei.value, p)
    assert "t_end, dt: t_end / dt = 200 s / 1e-05 s = 2e+07 integrator steps" in msg
    assert "RunLimits" in msg
    lifted = System(model, sc, limits=RunLimits(max_steps=None))
    assert lifted.scenario.n_rows == 20001 and lifted.limits.max_steps is None
    # the limits are kept by with_scenario; the memory limit names the output keys
    with pytest.raises(InputError) as ei:
        lifted.with_scenario(t_end=1e5, dt=1e-3, output_dt=1e-3)
    msg = _one_line_error(ei.value, p)
    assert msg.startswith(f"{p} (changed in code: t_end, dt, output_dt): t_end, output_dt: ")
    assert "1e+08 output rows (t_end / output_dt)" in msg and "more than the limit of 1 GiB" in msg
    old = set_default_limits(RunLimits(max_steps=None, max_memory=None, how_to_lift="--flag"))
    try:
        assert System(model, sc).scenario.dt == 1e-5
        with pytest.raises(InputError, match="more than any run can count"):
            System(model, load_scenario_data_text(model, "t_end = 1e300\n"))
    finally:
        set_default_limits(old)
    assert default_limits() == RunLimits()
    with pytest.raises(InputError, match=r"lift the limit \(--flag\)"):
        System(model, sc, limits=RunLimits(how_to_lift="--flag"))


def load_scenario_data_text(model, text):
    import tomllib

    from hmm_core.problem.scenario import load_scenario_data

    return load_scenario_data(tomllib.loads(text), model, "text.toml")


def test_no_floating_equilibrium_is_one_line(tmp_path):
    from hmm_core import System

    far = _model_with(tmp_path, 'hinge = [-1.65, 1.64]', 'hinge = [-60.0, 1.64]')
    with pytest.raises(InputError) as ei:
        System.from_files(far, SEQ15)
    msg = _one_line_error(ei.value, far)
    assert "no floating equilibrium of the stowed system" in msg and "roll = " in msg
    heavy = _model_with(tmp_path, 'mass = 27000.0', 'mass = 270000.0')
    with pytest.raises(InputError, match="can float: weight 2.77623e\\+06 N exceeds"):
        System.from_files(heavy, SEQ15)


def test_custom_without_stages_is_no_spreading(tmp_path):
    import numpy as np

    model = load_model(PAPER)
    p = tmp_path / "empty.toml"
    p.write_text('t_end = 2.0\n[spreading]\nform = "custom"\nprofile = "cycloidal"\n')
    sc = load_scenario(p, model)
    assert (sc.form, sc.duration, sc.schedule.stages, sc.t_end) == ("none", 0.0, [], 2.0)
    assert not np.any(np.concatenate(sc.schedule(1.0)))


def test_wave_GM_override(paper_still):
    import numpy as np

    from hmm_core import System

    s = System.from_files(PAPER, ROOT / "tests" / "data" / "waves-gm.toml")
    assert s.GM == 0.5 and paper_still.GM == pytest.approx(0.2728, abs=1e-4)
    lam = 9.81 * 4.0 ** 2 / (2 * np.pi)
    assert s.loads.wave_amplitude == pytest.approx(40000.0 * 9.81 * 0.5 * np.pi * 0.6 / lam,
                                                   rel=1e-14)


def test_input_error_forms():
    assert str(InputError("--jobs", "--jobs", "an integer >= 1", 0)) == \
        "--jobs: expected an integer >= 1, got 0"
    assert str(InputError("a.toml", "<file>", "a TOML file")) == "a.toml: expected a TOML file"
    assert str(InputError("a.toml", None, "x", message="line one\nline two")) == \
        "a.toml: line one line two"
    long = str(InputError("a.toml", "k", "y", "z" * 200))
    assert long.endswith("...") and len(long) < 110
