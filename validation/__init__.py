"""Validation: the paper's scenarios, the comparison CLI, reports, benchmarks and sweeps."""
from __future__ import annotations

from validation import _startup

_startup.install()   # first: Ctrl-C / SIGTERM while a CLI is still importing (_startup.py)

from importlib import import_module  # noqa: E402
from pathlib import Path  # noqa: E402

from hmm_core.problem import shipped  # noqa: E402
from hmm_core.problem.errors import InputError  # noqa: E402

#: the folder holding this package (the repository root in a checkout, site-packages when
#: installed); paths for people are shown relative to it
ROOT = Path(__file__).resolve().parent.parent
HERE = Path(__file__).resolve().parent
SCENARIO_DIR = shipped.SCENARIO_DIR
MODEL_DIR = shipped.MODEL_DIR
SWEEP_DIR = HERE / "sweeps"
REFERENCE_DIR = HERE / "reference"
PAPER_MODEL = MODEL_DIR / "paper_4body.toml"

#: the default set of validation/compare.py: still water sequential and synchronous at
#: T = 15 s and 60 s, one wave, one mean-wind and one fluctuating-wind case
DEFAULT_SET = ["static-seq-15", "static-sync-15", "static-seq-60", "static-sync-60",
               "waves-T15-tau4-H0.6", "wind-T15-bf6", "fluct-T15"]

#: the default engines of validation/compare.py: the fast in-house solver and the established
#: engines (the plain reference ``hmm-reference`` runs by name or with ``--engines all``)
DEFAULT_ENGINES = ["hmm", "pinocchio", "mujoco", "mujoco-native"]


class OptionError(InputError):
    """A bad command-line value, as one line without a file: ``--jobs: expected an integer >= 1,
    got 0``. It is an :class:`InputError` (``file`` and ``key`` are the option)."""

    def __init__(self, option: str, expected: str, got=InputError._MISSING):
        self.file, self.key, self.expected, self.got = option, option, expected, got
        msg = f"{option}: expected {expected}"
        if got is not InputError._MISSING:
            text = repr(got)
            msg += f", got {text if len(text) <= 80 else text[:77] + '...'}"
        ValueError.__init__(self, msg)


def scenario_names() -> list[str]:
    """Names of the shipped scenarios."""
    return shipped.scenario_names()


def model_names() -> list[str]:
    """Names of the shipped models."""
    return shipped.model_names()


def sweep_names() -> list[str]:
    """Names of the shipped sweep specs."""
    return sorted(p.stem for p in SWEEP_DIR.glob("*.toml"))


def resolve_scenario(path_or_name, key: str = "--scenario") -> Path:
    """A scenario file path, or the name of a shipped scenario, to a path (one-line errors)."""
    return shipped.resolve_scenario(path_or_name, key)


def resolve_model(path_or_name, key: str = "--model") -> Path:
    """A model file path, or the name of a shipped model, to a path (one-line errors)."""
    return shipped.resolve_model(path_or_name, key)


def resolve_sweep(path_or_name, key: str = "spec") -> Path:
    """A sweep spec path, or the name of a shipped spec (``example``), to a path."""
    return shipped.resolve_named(path_or_name, SWEEP_DIR, sweep_names, "sweep spec file", key)


#: public names imported on first use (PEP 562 ``__getattr__``), so that ``import validation``
#: (and with it every CLI's ``--help`` and listings) does not pull in pandas and the report:
#: ``validation.load_results`` (docs/python-api.md) and the module ``validation.testing``
_LAZY = {"load_results": "output.results", "Results": "output.results", "testing": None}


def __getattr__(name):
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    module = import_module(f".{_LAZY[name] or name}", __name__)
    value = module if _LAZY[name] is None else getattr(module, name)
    globals()[name] = value            # the next look-up is an ordinary attribute
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
