"""A non-editable install works from any folder: package data, names, console scripts.

The test builds a wheel from a clean copy of the sources (``pip wheel``: what
``pip install .`` does), installs it with ``--no-deps`` into a fresh virtual
environment, and lends that environment the dependencies already installed
here (a ``.pth`` file naming this environment's site-packages: nothing is
downloaded, and the editable install of this checkout, if any, is *not*
carried over: its finder lives in a ``.pth`` file that is not processed).
Then, from an empty temporary folder, it runs one short comparison with the
console script, by shipped names only, and checks that everything came from
the installed copy. The fresh environment has no numba cache yet, so the
first run compiles the kernels and must say so; the second must not.

That test takes about a minute (the slow tier). The quick tier checks the same layout
without building: the files ``[tool.setuptools]`` of pyproject.toml puts into an install
(packages, package-dir, package-data), copied into a folder, give the same systems from
shipped names as the checkout.
"""
import json
import os
import shutil
import site
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hmm_core import System
from hmm_core.problem import shipped

from conftest import ROOT

SOURCES = ["pyproject.toml", "README.md", "hmm_core", "engines", "validation", "models"]


def _run(cmd, cwd, env, timeout=600):
    r = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True,
                       timeout=timeout)
    return r


def declared_layout(dest: Path) -> list[str]:
    """Copy what pyproject.toml's ``[tool.setuptools]`` installs into ``dest`` (each listed
    package's modules from its package-dir, plus its package-data globs); returns the copied
    files relative to ``dest``."""
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    cfg = cfg["tool"]["setuptools"]
    dirs, data = cfg["package-dir"], cfg["package-data"]
    copied = []
    for pkg in cfg["packages"]:
        if pkg in dirs:
            src = ROOT / dirs[pkg]
        else:
            src = ROOT / dirs.get("", ".") / pkg.replace(".", "/")
        files = sorted(src.glob("*.py"))
        files += [f for pat in data.get(pkg, []) for f in sorted(src.glob(pat))]
        for f in files:
            rel = Path(pkg.replace(".", "/")) / f.relative_to(src)
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(f, dest / rel)
            copied.append(rel.as_posix())
    return copied


def test_the_declared_install_layout_finds_the_shipped_files(tmp_path):
    """Every package of the checkout is listed, and an install's layout (models in
    hmm_core/data/models) loads the shipped models and scenarios by name with the same
    numbers as the checkout (equilibrium to 1e-12), the BEM model's database included."""
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
                 ["packages"])
    found = {p.parent.relative_to(ROOT).as_posix().replace("/", ".")
             for top in ("hmm_core", "engines", "validation")
             for p in (ROOT / top).rglob("__init__.py")}
    assert found <= listed, found - listed
    site_dir = tmp_path / "site"
    copied = declared_layout(site_dir)
    for rel in ("hmm_core/data/models/paper_4body.toml",
                "hmm_core/data/models/paper_4body.hydro.nc",
                "validation/reference/paper_reproduction.csv", "validation/sweeps/example.toml"):
        assert rel in copied, rel
    scenarios = sorted(p.name for p in (ROOT / "validation" / "scenarios").glob("*.toml"))
    assert sorted(c.split("/")[-1] for c in copied
                  if c.startswith("validation/scenarios/")) == scenarios

    code = ("import json, hmm_core\n"
            "from hmm_core import System\nfrom hmm_core.problem import shipped\n"
            "a = System.from_files('paper_4body', 'static-seq-15')\n"
            "b = System.from_files('paper_4body_bem', 'waves-T15-tau4-H0.6')\n"
            "print(json.dumps({'file': hmm_core.__file__, 'models': str(shipped.MODEL_DIR),\n"
            "                  'n': len(shipped.scenario_names()),\n"
            "                  'a': a.initial_base_state.tolist(),\n"
            "                  'b': b.initial_base_state.tolist(),\n"
            "                  'hydro': b.hydro is not None}))\n")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    # the copy's kernels run as plain Python (numba's NUMBA_DISABLE_JIT): this test is about
    # the files, and compiling the copy's kernels anew would take ten seconds; the wheel
    # test below runs a compiled install
    env["NUMBA_DISABLE_JIT"] = "1"
    r = _run([sys.executable, "-c", code], site_dir, env, timeout=300)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout.strip().splitlines()[-1])
    assert Path(got["file"]).resolve().is_relative_to(site_dir.resolve()), got["file"]
    assert Path(got["models"]) == site_dir / "hmm_core" / "data" / "models"
    assert got["n"] == len(shipped.scenario_names()) == len(scenarios)
    a = System.from_files("paper_4body", "static-seq-15")
    b = System.from_files("paper_4body_bem", "waves-T15-tau4-H0.6")
    assert got["hydro"] and b.hydro is not None
    assert np.allclose(got["a"], a.initial_base_state, rtol=0, atol=1e-12)
    assert np.allclose(got["b"], b.initial_base_state, rtol=0, atol=1e-12)


@pytest.mark.slow
def test_wheel_install_runs_from_any_folder(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "results", "*.egg-info", "build")
    for name in SOURCES:
        p = ROOT / name
        if p.is_dir():
            shutil.copytree(p, src / name, ignore=ignore)
        else:
            shutil.copy2(p, src / name)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"

    # build the wheel as `pip install .` would (isolated build with the declared backend)
    r = _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", tmp_path / "dist",
              src], tmp_path, env)
    assert r.returncode == 0, r.stderr
    wheel = next((tmp_path / "dist").glob("floating_multibody-*.whl"))

    # a fresh venv, the wheel without dependencies, the dependencies lent from here
    venv = tmp_path / "venv"
    r = _run([sys.executable, "-m", "venv", "--without-pip", venv], tmp_path, env)
    assert r.returncode == 0, r.stderr
    py = venv / "bin" / "python"
    r = _run([sys.executable, "-m", "pip", "--python", py, "install", "--no-deps", "--no-index",
              "-q", wheel], tmp_path, env)
    assert r.returncode == 0, r.stderr
    purelib = Path(_run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                        tmp_path, env).stdout.strip())
    here = list(dict.fromkeys(site.getsitepackages() + [sysconfig.get_paths()["purelib"]]))
    lines = [str(d) for d in here]
    lines += ["import cmeel_pth" for d in here if (Path(d) / "cmeel.pth").is_file()][:1]
    (purelib / "zz_lend_dependencies.pth").write_text("\n".join(lines) + "\n")

    work = tmp_path / "elsewhere"
    work.mkdir()
    r = _run([py, "-c", "import hmm_core, validation, engines; from hmm_core.problem import shipped; "
              "print(hmm_core.__file__); print(validation.__file__); print(shipped.MODEL_DIR)"],
             work, env)
    assert r.returncode == 0, r.stderr
    for line in r.stdout.split():
        assert Path(line).resolve().is_relative_to(purelib.resolve()), line   # not the checkout
    assert (purelib / "hmm_core" / "data" / "models" / "paper_4body.toml").is_file()
    assert (purelib / "validation" / "reference" / "paper_reproduction.csv").is_file()

    # by name from Python
    r = _run([py, "-c", "from hmm_core import System; "
              "s = System.from_files('paper_4body', 'static-seq-15'); print(s.scenario.name)"],
             work, env)
    assert r.returncode == 0 and r.stdout.strip() == "static-seq-15", r.stderr

    # one short comparison with the console script, shipped names only; the first run
    # (nothing compiled yet in this environment) compiles first and says so
    cmd = [venv / "bin" / "fmb-compare", "--model", "paper_4body", "--scenario", "wind-T15-bf6",
           "--engines", "hmm,pinocchio", "--out", "out"]
    r = _run(cmd, work, env)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "first run on this machine:" in r.stderr and "compiling the numba kernels" in r.stderr
    assert "PASS" in r.stdout
    f = pd.read_csv(work / "out" / "wind-T15-bf6" / "pinocchio.csv")
    assert len(f) == 301 and f["t"].iloc[-1] == 15.0
    report = (work / "out" / "report.md").read_text(encoding="utf-8")
    assert "compiling the numba kernels" in report
    assert sorted(p.name for p in work.iterdir()) == ["out"]
    r = _run(cmd, work, env)                               # cached now: no compile note
    assert r.returncode == 0 and "compiling" not in r.stderr, r.stderr

    # the install's last step (README): fmb-compile finds the engine paths compiled and
    # compiles the batch tier, once; a second call has nothing to do
    r = _run([venv / "bin" / "fmb-compile"], work, env)
    assert r.returncode == 0 and r.stdout.startswith("compiled in "), r.stdout + r.stderr
    assert "compiling the numba kernels once (batch paths, 1 group," in r.stderr, r.stderr
    r = _run([venv / "bin" / "fmb-compile"], work, env)
    assert r.returncode == 0 and r.stdout.strip() == "kernels already compiled for this code", \
        r.stdout + r.stderr

    # the other tools from the installed copy: module form, shipped sweep spec, benchmark help
    r = _run([py, "-m", "validation.compare", "--list-scenarios"], work, env)
    assert r.returncode == 0 and "static-seq-15" in r.stdout
    r = _run([venv / "bin" / "fmb-sweep", "example", "--serial", "--no-plots", "--out", "sw"],
             work, env)
    assert r.returncode == 0, r.stderr
    assert len(pd.read_parquet(work / "sw" / "results.parquet")) == 6
    r = _run([venv / "bin" / "fmb-bench", "--help"], work, env)
    assert r.returncode == 0 and "--quick" in r.stdout
