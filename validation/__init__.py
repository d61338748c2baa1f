"""Validation: the paper's scenarios, the comparison CLI, reports."""
from __future__ import annotations

from pathlib import Path

from hmm_core.errors import InputError

ROOT = Path(__file__).resolve().parent.parent
SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"
PAPER_MODEL = ROOT / "models" / "paper_4body.toml"

#: the default set of validation/compare.py (MODEL.md, issue "core")
DEFAULT_SET = ["static-seq-15", "static-sync-15", "static-seq-60", "static-sync-60",
               "waves-T15-tau4-H0.6", "wind-T15-bf6", "fluct-T15"]


def scenario_names() -> list[str]:
    """Names of the scenario files shipped in validation/scenarios/."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def resolve_scenario(path_or_name) -> Path:
    """A scenario file path, or the name of a shipped scenario, to a path."""
    p = Path(path_or_name)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise InputError(p, "<file>", "an existing scenario TOML file", "not found")
        return p
    q = SCENARIO_DIR / f"{path_or_name}.toml"
    if q.is_file():
        return q
    close = [n for n in scenario_names() if str(path_or_name) in n][:5]
    hint = f" (did you mean {', '.join(close)}?)" if close else ""
    raise InputError("--scenario", str(path_or_name),
                     f"a scenario file or the name of one in {SCENARIO_DIR.relative_to(ROOT)}/"
                     + hint)
