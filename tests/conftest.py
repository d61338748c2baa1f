import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from hmm_core import System  # noqa: E402

PAPER = ROOT / "models" / "paper_4body.toml"
ASYM = ROOT / "models" / "asymmetric_3body.toml"
TREE = ROOT / "models" / "tree_6body.toml"
SCEN = ROOT / "validation" / "scenarios"
DATA = ROOT / "tests" / "data"


@pytest.fixture(scope="session")
def paper_seq15():
    return System.from_files(PAPER, SCEN / "static-seq-15.toml")


@pytest.fixture(scope="session")
def paper_still():
    return System.from_files(PAPER, DATA / "still.toml")


# --- hypothesis: a fixed profile for CI ("ci", the default) and a deeper one by hand ---------
import os  # noqa: E402

from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile("ci", derandomize=True, database=None, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow,
                                                 HealthCheck.filter_too_much])
settings.register_profile("deep", derandomize=False,
                          suppress_health_check=[HealthCheck.too_slow])
PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "ci")
settings.load_profile(PROFILE)


def examples(n: int) -> int:
    """The example count of a property test: ``n`` in CI, ten times that with ``deep``."""
    return 10 * n if PROFILE == "deep" else n


def pytest_sessionstart(session):
    """Compile every numba path once, two processes side by side, before the first test
    (validation/compile.py; a no-op when its markers say it is done), so that no test pays
    for a compile that another path would have shared. With pytest-xdist (pyproject.toml's
    ``-n 2``) this runs in the main process before the workers start (xdist starts them in
    its own, ``trylast`` session start), and each worker's own call finds the markers."""
    from validation.compile import ensure

    ensure(("engines", "batch"))
