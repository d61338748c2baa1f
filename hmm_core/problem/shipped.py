"""The model and scenario files shipped with the package, found by name.

``resolve_model("paper_4body")`` and ``resolve_scenario("static-seq-15")``
give the shipped files; a path (anything with a ``.toml`` suffix or a folder
separator, or an existing file) is used as it is. Every problem is a one-line
:class:`~hmm_core.problem.errors.InputError`: a misspelt name gets the closest shipped
names, a folder or a device given as a file is called what it is.

Where the files are. From a source checkout (``python validation/compare.py``,
``pip install -e .``) the models are ``models/*`` and the scenarios
``validation/scenarios/*.toml`` of the repository. An ordinary install
(``pip install .``) copies the models into ``hmm_core/data/models/`` (see
``[tool.setuptools]`` in pyproject.toml) and the scenarios stay package data
of ``validation``. This module is the one place that knows both layouts; it
imports nothing from ``validation``.
"""
from __future__ import annotations

import difflib
import os
from pathlib import Path

from hmm_core.problem.errors import InputError
from hmm_core.problem.tomlio import check_file as tomlio_check_file

_PKG = Path(__file__).resolve().parent.parent   # hmm_core/
_TOP = _PKG.parent                              # the repository, or site-packages


def _first_dir(*candidates: Path) -> Path:
    for c in candidates:
        if c.is_dir():
            return c
    return candidates[-1]


#: the shipped models (``*.toml``, with the files they refer to)
MODEL_DIR = _first_dir(_PKG / "data" / "models", _TOP / "models")
#: the shipped scenarios: every case of the paper and the benchmark's all-loads case
SCENARIO_DIR = _TOP / "validation" / "scenarios"


class FileError(InputError):
    """An :class:`InputError` given as one ready line (``"models/x.toml: is a directory …"``)."""

    def __init__(self, file, key: str, expected: str, message: str):
        super().__init__(file, key, expected, message=message)


def model_names() -> list[str]:
    """Names of the shipped models (file stems), sorted."""
    return sorted(p.stem for p in MODEL_DIR.glob("*.toml"))


def scenario_names() -> list[str]:
    """Names of the shipped scenarios (file stems), sorted."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def check_file(path, what: str, key: str) -> Path:
    """``path`` if it is an existing, readable regular file, else a one-line InputError saying
    what it is instead (:func:`hmm_core.problem.tomlio.check_file`; ``what`` names the kind of file,
    ``key`` the option it came from)."""
    try:
        return tomlio_check_file(path, f"a {what}")
    except InputError as exc:
        exc.key = key
        raise


def closest(name: str, names: list[str], n: int = 3) -> list[str]:
    """The shipped names closest to ``name`` (difflib), then those containing it."""
    close = difflib.get_close_matches(name, names, n=n, cutoff=0.6)
    close += [c for c in names if name and name in c and c not in close]
    return close[:n]


def resolve_named(value, folder: Path, names, what: str, key: str) -> Path:
    """``value`` as a path, or as the name of a ``*.toml`` file in ``folder`` (``names()`` lists
    them for suggestions)."""
    if isinstance(value, Path):
        return check_file(value, what, key)
    text = str(value)
    p = Path(text).expanduser()
    looks_like_path = (p.suffix == ".toml" or os.sep in text or (os.altsep or os.sep) in text
                       or text in (".", ".."))

    def exists(path) -> bool:             # a name too long or with a NUL byte: no such file
        try:
            return path.exists()
        except (OSError, ValueError):
            return False

    if looks_like_path or exists(p):
        if not exists(p) and p.suffix == ".toml" and p.stem in names() and os.sep not in text:
            raise FileError(p, key, f"an existing {what}",
                            f"{p}: no such file (the shipped {what} is named {p.stem!r}, "
                            "without .toml)")
        return check_file(p, what, key)
    q = folder / f"{text}.toml"
    if exists(q) and q.is_file():
        return q
    hint = closest(text, names())
    q = [repr(c) for c in hint]
    did = f" (did you mean {', '.join(q[:-1]) + ' or ' if len(q) > 1 else ''}{q[-1]}?)" if q else ""
    raise FileError(text, key, f"a {what} or the name of a shipped one",
                           f"{key}: {text!r} is neither a {what} nor the name of a shipped one"
                           + did)


def resolve_model(value, key: str = "model") -> Path:
    """A model file path, or the name of a shipped model (``"paper_4body"``), to a path."""
    return resolve_named(value, MODEL_DIR, model_names, "model file", key)


def resolve_scenario(value, key: str = "scenario") -> Path:
    """A scenario file path, or the name of a shipped scenario (``"static-seq-15"``), to a path."""
    return resolve_named(value, SCENARIO_DIR, scenario_names, "scenario file", key)


def describe(path) -> str:
    """One line about a shipped file: the first sentence of its leading ``#`` comment."""
    lines = []
    try:
        with open(path, encoding="utf-8") as fh:
            for line in fh:
                s = line.strip()
                if not s.startswith("#"):
                    break
                s = s.lstrip("#").strip()
                if not s:
                    if lines:
                        break
                    continue
                lines.append(s)
    except (OSError, UnicodeDecodeError):
        return ""
    text = " ".join(lines)
    depth = 0
    for i, ch in enumerate(text):          # the first full stop outside parentheses
        depth += (ch == "(") - (ch == ")")
        if ch == "." and depth == 0 and (i + 1 == len(text) or text[i + 1] == " "):
            text = text[:i + 1]
            break
    return text if len(text) <= 110 else text[:109].rstrip() + "…"
