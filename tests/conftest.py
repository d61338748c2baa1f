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
