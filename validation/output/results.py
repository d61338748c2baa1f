"""A compare.py output folder read back as objects: :func:`load_results`.

A run of ``validation/compare.py --out DIR`` leaves ``DIR/<scenario>/<engine>.csv``
(the result tables), ``DIR/agreement.json`` (every number of the report: metrics,
tiers, verdicts, provenance) and ``DIR/manifest.json`` (every file the run wrote,
with its size and SHA-256). :func:`load_results` reads them into a
:class:`Results`, so that a notebook can re-plot or re-judge a run without
running it again::

    from validation import load_results

    res = load_results("results")
    res.verdict                                   # the report's verdict line
    res.frame("static-seq-15", "pinocchio")       # a pandas DataFrame
    res.judge(tiers={"exact": 1e-10}).verdict     # the same tables, other tolerances

Everything is checked before use: the folder must be a compare.py output
(``agreement.json`` of its shape, naming the tables it describes); with a
manifest, every table and ``agreement.json`` must have the size and SHA-256
the manifest records; every table must have the report's columns and the peaks
``agreement.json`` gives for it. A missing or damaged file is a one-line
:class:`~hmm_core.problem.errors.InputError` naming the file and what was expected.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from hmm_core.problem.errors import InputError

AGREEMENT_NAME = "agreement.json"
#: the tool that writes the folders :func:`load_results` reads (its manifest's ``tool``)
COMPARE_TOOL = "fmb-compare"
#: columns every result table starts with (then M2…Mn, q2…qn, wind_speed)
LEADING_COLUMNS = ("t", "sway", "heave", "roll")
_MAX_JSON_BYTES = 256 * 1024 * 1024


@dataclass(frozen=True)
class Results:
    """What one compare.py run wrote, read back and checked (see :func:`load_results`).

    Attributes
    ----------
    folder : Path
        The output folder.
    scenarios : list of str
        The scenarios, in the report's order (their folder names in ``folder``).
    tables : dict
        ``tables[scenario][engine]``: the result table as a pandas DataFrame
        (columns t, sway, heave, roll, M2…Mn, q2…qn, wind_speed; a stopped run's
        rows up to the stop). Engines that produced no table (an error, n/a)
        are absent.
    agreement : dict
        ``agreement.json`` as data: ``verdict``, ``kind``, ``tolerance``,
        ``comparisons``, ``failed``, ``worst`` and per scenario (``scenarios``)
        the status of each engine, its peaks, and per engine pair the tier, the
        tolerance and per quantity ``max_abs``, ``rel_range``, ``rms``, ``pass``.
    provenance : dict
        What the report records about the run (``command``, ``date``,
        ``machine``, ``packages`` with versions, input ``files`` with SHA-256,
        ``engines``, ``suite``) and, when the folder has a manifest,
        ``manifest``: its ``tool``, ``tool_version``, ``command``, ``argv``,
        ``host``, ``started``, ``finished`` and ``status``.
    verified : bool
        True when every table and ``agreement.json`` matched the manifest's size
        and SHA-256; False when the folder has no manifest (an older version's
        folder: the tables were checked against ``agreement.json`` only).
    """

    folder: Path
    scenarios: list
    tables: dict
    agreement: dict
    provenance: dict
    verified: bool = False
    _by_name: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def verdict(self) -> str:
        """The report's verdict line (``PASS: all 21 comparisons within tolerance (…)``)."""
        return self.agreement["verdict"]

    @property
    def kind(self) -> str:
        """``pass``, ``fail``, ``stopped``, ``interrupted`` or ``neutral``."""
        return self.agreement["kind"]

    def scenario(self, name: str) -> dict:
        """``agreement.json``'s entry of one scenario (``verdict``, ``summary``, ``pairs`` …)."""
        if name not in self._by_name:
            raise InputError(self.folder, None, "", message=f"no scenario {name!r} in this run "
                             f"(it has {', '.join(self.scenarios) or 'none'})")
        return self._by_name[name]

    def frame(self, scenario: str, engine: str):
        """The result table of ``engine`` in ``scenario`` (a pandas DataFrame)."""
        tables = self.tables.get(scenario)
        if tables is None:
            self.scenario(scenario)             # the one-line error naming the scenarios
        if engine not in tables:
            raise InputError(self.folder, None, "", message=(
                f"no table of engine {engine!r} in scenario {scenario!r} (it has "
                f"{', '.join(tables) or 'none'})"))
        return tables[engine]

    def judge(self, tiers: dict | None = None, quantities=None) -> "Judgement":
        """The run judged again from its tables, as the report judges it.

        ``tiers``: tier name -> fraction of range, replacing those tolerances of
        :data:`validation.reporting.agreement.TOLERANCE`; ``quantities``: the quantities
        compared (names such as ``"sway"``, ``"M2"``; default all). The tables are
        judged as written (10 significant digits): a difference below about 1e-10
        of range reads as the tables' resolution, not as the run's (agreement.json
        keeps the run's own numbers). Returns a
        :class:`Judgement`: ``verdict`` (the report's line) and ``agreement``
        (the data of ``agreement.json`` for these tolerances, without provenance).
        """
        from validation.reporting.report import ScenarioRuns, analyse
        from validation.testing import check_quantities, check_tiers

        tolerance = check_tiers(tiers, "Results.judge")
        runs = []
        for name in self.scenarios:
            s = self._by_name[name]
            runs.append(ScenarioRuns(
                name, s.get("duration") or 0.0, frames=dict(self.tables[name]),
                status=dict(s["status"]), stops={e: dict(v) for e, v in s["stops"].items()},
                errors=dict(s["errors"]), source=s.get("source"),
                spreading=tuple(s["spreading"]) if s.get("spreading") else None))
        available = sorted({q for t in self.tables.values() for f in t.values()
                            for q in _quantities(f)}, key=_qorder)
        only = check_quantities(quantities, available, "Results.judge")
        data = analyse(runs, tolerance=tolerance, only=only)
        return Judgement(data["verdict"], data["kind"], data)


@dataclass(frozen=True)
class Judgement:
    """:meth:`Results.judge`: the verdict line, its kind and the agreement data."""

    verdict: str
    kind: str
    agreement: dict


def _quantities(frame) -> list[str]:
    from validation.reporting.agreement import quantities

    return quantities(frame)


def _qorder(q: str):
    base = ("sway", "heave", "roll")
    return (base.index(q), 0) if q in base else (3, int(q[1:]) if q[1:].isdigit() else 0)


# ------------------------------------------------------------------------- reading


def _bad(path, expected: str, got=InputError._MISSING) -> InputError:
    return InputError(path, None, expected, got)


def _read_json(path: Path, what: str) -> dict:
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        raise _bad(path, f"{what} (no such file)") from None
    except OSError as exc:
        raise InputError(path, None, what, message=f"cannot read it: {exc.strerror or exc}") \
            from None
    if not os.path.isfile(path) or os.path.islink(path):
        raise _bad(path, f"{what} (a regular file)")
    if st.st_size > _MAX_JSON_BYTES:
        raise _bad(path, f"{what} (at most {_MAX_JSON_BYTES >> 20} MB)")
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except OSError as exc:
        raise InputError(path, None, what, message=f"cannot read it: {exc.strerror or exc}") \
            from None
    except (UnicodeDecodeError, ValueError, RecursionError):
        raise _bad(path, f"{what} (JSON)") from None
    if not isinstance(data, dict):
        raise _bad(path, f"{what} (a JSON object)")
    return data


def _is_name(x) -> bool:
    """A single safe path component (a scenario's folder, an engine's table name)."""
    return (isinstance(x, str) and bool(x) and x not in (".", "..") and "/" not in x
            and "\\" not in x and "\0" not in x)


def _check_agreement(path: Path, data: dict) -> list[dict]:
    """The scenarios of agreement.json, checked for the shape write_report gives them."""
    what = "the agreement.json of a validation/compare.py run"
    for key, kind in (("verdict", str), ("kind", str), ("scenarios", list),
                      ("tolerance", dict), ("provenance", dict)):
        if not isinstance(data.get(key), kind):
            raise _bad(path, f"{what}, with {key!r} a JSON {_JSON_KIND[kind]}",
                       data.get(key, "nothing"))
    out, seen = [], set()
    for i, s in enumerate(data["scenarios"]):
        where = f"scenarios[{i}]"
        if not isinstance(s, dict) or not _is_name(s.get("name")):
            raise InputError(path, where, "an object with a 'name' that is a folder name",
                             s.get("name") if isinstance(s, dict) else s)
        if s["name"] in seen:
            raise InputError(path, where + ".name", "a scenario named once", s["name"])
        seen.add(s["name"])
        for key, kind in (("verdict", str), ("summary", str), ("status", dict), ("peaks", dict),
                          ("pairs", list), ("stops", dict), ("errors", dict)):
            if not isinstance(s.get(key), kind):
                raise InputError(path, f"{where}.{key}", f"a JSON {_JSON_KIND[kind]}",
                                 s.get(key, "nothing"))
        for e, st in s["status"].items():
            if not _is_name(e) or not isinstance(st, str):
                raise InputError(path, f"{where}.status", "engine names with a status", e)
        for key, kind in (("stops", dict), ("errors", str)):
            for e, v in s[key].items():
                if not isinstance(v, kind):
                    raise InputError(path, f"{where}.{key}.{e}", f"a JSON {_JSON_KIND[kind]}", v)
        for e, p in s["peaks"].items():
            if e not in s["status"] or not isinstance(p, dict):
                raise InputError(path, f"{where}.peaks", "peaks of engines of its status", e)
        out.append(s)
    return out


_JSON_KIND = {str: "string", list: "array", dict: "object"}
#: how agreement.json writes infinities (report._json_safe)
_JSON_FLOATS = {"inf": math.inf, "-inf": -math.inf}


def _manifest(folder: Path) -> tuple[dict | None, dict | None]:
    """``(entries, record)``: the manifest's ``{path: (size, sha256)}`` and its run record,
    or ``(None, None)`` without a manifest; a damaged one is an error."""
    from validation.output.files import MANIFEST_NAME, read_manifest

    path = folder / MANIFEST_NAME
    manifest, note = read_manifest(folder)
    if note is not None:
        # read_manifest's note says what is wrong ("ignored …: not a manifest of these tools …")
        raise InputError(path, None, "", message="expected the manifest of a compare.py run: "
                         + note.split(": ", 1)[-1])
    if manifest is None:
        return None, None
    if manifest["tool"] != COMPARE_TOOL:
        raise _bad(path, f"the manifest of a validation/compare.py run (tool {COMPARE_TOOL!r})",
                   manifest["tool"])
    raw = json.loads(path.read_bytes().decode("utf-8"))      # read_manifest checked it
    record = {k: raw.get(k) for k in ("tool", "tool_version", "command", "argv", "host",
                                      "started", "finished", "status")}
    return manifest["files"], record


def _verify(folder: Path, rel: str, entries: dict, manifest_path: Path) -> None:
    """``folder/rel`` has the size and SHA-256 the manifest records for it."""
    from validation.output.files import _sha256

    path = folder / rel
    if rel not in entries:
        raise InputError(path, None, "", message=f"not listed in {manifest_path}: expected a "
                         "file written by the run the manifest records")
    size, sha = entries[rel]
    try:
        got = os.path.getsize(path)
        if got != size:
            raise InputError(path, None, "", message=(
                f"changed since the run wrote it: {got} bytes, the manifest records {size}"))
        if _sha256(path) != sha:
            raise InputError(path, None, "", message=(
                f"changed since the run wrote it: its SHA-256 differs from the manifest's "
                f"({sha[:12]}…)"))
    except FileNotFoundError:
        raise _bad(path, f"the file {manifest_path} lists (no such file)") from None
    except OSError as exc:
        raise InputError(path, None, "", message=f"cannot read it: {exc.strerror or exc}") \
            from None


def _read_table(path: Path, peaks: dict):
    """One result table, checked: the report's columns, numbers, times increasing, and the
    peaks agreement.json gives for it (written from the same rows at 10 significant digits)."""
    import numpy as np
    import pandas as pd

    what = "a result table of validation/compare.py"
    if not os.path.isfile(path):
        raise _bad(path, f"{what} (no such file; agreement.json lists it)")
    try:
        frame = pd.read_csv(path)
    except OSError as exc:
        raise InputError(path, None, "", message=f"cannot read it: {exc.strerror or exc}") \
            from None
    except (ValueError, pd.errors.ParserError, UnicodeDecodeError):
        raise _bad(path, f"{what} (CSV)") from None
    cols = [str(c) for c in frame.columns]
    if not len(frame):                  # a run stopped before its first output row
        frame = frame.astype(float)
    if tuple(cols[:4]) != LEADING_COLUMNS:
        raise _bad(path, f"{what}, with the columns {', '.join(LEADING_COLUMNS)}, … first",
                   ", ".join(cols[:4]))
    for c in cols:
        if not pd.api.types.is_numeric_dtype(frame[c]) or pd.api.types.is_bool_dtype(frame[c]):
            raise _bad(path, f"{what}, with numbers in column {c!r}")
    t = frame["t"].to_numpy(dtype=float)
    if len(t) and (not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0)):
        raise _bad(path, f"{what}, with finite times t increasing row by row")
    for q, p in peaks.items():
        if q not in frame.columns or not len(frame):
            raise _bad(path, f"{what} with the column {q!r} agreement.json gives peaks of")
        v = frame[q].to_numpy(dtype=float)
        for key, got in (("max", np.max(v)), ("min", np.min(v))):
            want = p.get(key) if isinstance(p, dict) else None
            want = _JSON_FLOATS.get(want, want) if isinstance(want, str) else want
            if isinstance(want, (int, float)) and not math.isfinite(want) and got == want:
                continue
            if not isinstance(want, (int, float)) or not math.isclose(
                    got, want, rel_tol=1e-8, abs_tol=1e-12 * max(1.0, abs(want))):
                raise InputError(path, None, "", message=(
                    f"not the table agreement.json describes: {key} of {q} is {got:.10g}, "
                    f"agreement.json gives {want!r}"))
    return frame


def load_results(folder) -> Results:
    """Read the output folder of a ``validation/compare.py`` run (``--out DIR``).

    Returns a :class:`Results`: the result tables as DataFrames, the agreement
    (metrics, tiers, verdicts: ``agreement.json``) and the provenance. The
    folder must hold the ``agreement.json`` of a compare.py run and every
    table it describes (``DIR/<scenario>/<engine>.csv``); when the folder has
    a ``manifest.json``, every table and ``agreement.json`` must be the bytes
    the manifest records (size and SHA-256). Anything else is a one-line
    :class:`~hmm_core.problem.errors.InputError` naming the file.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise _bad(folder, "the output folder of a validation/compare.py run (a folder)")
    agreement_path = folder / AGREEMENT_NAME
    if not agreement_path.exists() and not agreement_path.is_symlink():
        raise InputError(folder, None, "", message=(
            f"not the output folder of a validation/compare.py run: no {AGREEMENT_NAME} in it"))
    entries, record = _manifest(folder)
    from validation.output.files import MANIFEST_NAME

    if entries is not None:
        _verify(folder, AGREEMENT_NAME, entries, folder / MANIFEST_NAME)
    data = _read_json(agreement_path, "the agreement.json of a validation/compare.py run")
    scenarios = _check_agreement(agreement_path, data)
    tables = {}
    for s in scenarios:
        tables[s["name"]] = {}
        for engine, peaks in s["peaks"].items():
            rel = f"{s['name']}/{engine}.csv"
            if entries is not None:
                _verify(folder, rel, entries, folder / MANIFEST_NAME)
            tables[s["name"]][engine] = _read_table(folder / rel, peaks)
    provenance = dict(data["provenance"])
    if record is not None:
        provenance["manifest"] = record
    return Results(folder, [s["name"] for s in scenarios], tables, data, provenance,
                   verified=entries is not None, _by_name={s["name"]: s for s in scenarios})


__all__ = ["load_results", "Results", "Judgement"]
