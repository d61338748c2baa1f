"""Reading TOML files and checking their values, with one-line errors.

The helpers here turn every way a value can be wrong into an
:class:`~hmm_core.errors.InputError` that names the file, the dotted key and
what was expected.
"""
from __future__ import annotations

import math
import tomllib
from pathlib import Path

from .errors import InputError

_MISSING = InputError._MISSING


def read_toml(path) -> dict:
    """Parse a TOML file; a missing file or a syntax error is an InputError."""
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise InputError(p, "<file>", "an existing TOML file", "not found") from None
    except IsADirectoryError:
        raise InputError(p, "<file>", "a TOML file, not a directory") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(p, "<syntax>", f"valid TOML ({exc})") from None
    except UnicodeDecodeError:
        raise InputError(p, "<file>", "a UTF-8 text file") from None


class Table:
    """A view of one TOML table that records which keys were read.

    ``finish()`` raises on any key that was never asked for (unknown keys are
    errors, so typos cannot pass silently).
    """

    def __init__(self, file, prefix: str, data):
        self.file = file
        self.prefix = prefix
        if not isinstance(data, dict):
            raise InputError(file, prefix or "<root>", "a table", data)
        self.data = data
        self.used: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def error(self, name: str, expected: str, got=_MISSING) -> InputError:
        return InputError(self.file, self.key(name), expected, got)

    def has(self, name: str) -> bool:
        return name in self.data

    def raw(self, name: str, default=_MISSING):
        self.used.add(name)
        if name not in self.data:
            if default is _MISSING:
                raise InputError(self.file, self.key(name), "a value (required key is missing)")
            return default
        return self.data[name]

    def number(self, name, default=_MISSING, *, min=None, min_open=False, max=None):
        v = self.raw(name, default)
        if v is default and default is not _MISSING:
            return default
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.error(name, "a finite number", v)
        v = float(v)
        if min is not None:
            if min_open and not v > min:
                raise self.error(name, f"a number > {min:g}", v)
            if not min_open and not v >= min:
                raise self.error(name, f"a number >= {min:g}", v)
        if max is not None and v > max:
            raise self.error(name, f"a number <= {max:g}", v)
        return v

    def integer(self, name, default=_MISSING, *, min=None, max=None):
        v = self.raw(name, default)
        if v is default and default is not _MISSING:
            return default
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(name, "an integer", v)
        if min is not None and v < min:
            raise self.error(name, f"an integer >= {min}", v)
        if max is not None and v > max:
            raise self.error(name, f"an integer <= {max}", v)
        return v

    def string(self, name, default=_MISSING, *, choices=None):
        v = self.raw(name, default)
        if v is default and default is not _MISSING:
            return default
        if not isinstance(v, str) or not v:
            raise self.error(name, "a non-empty string", v)
        if choices is not None and v not in choices:
            raise self.error(name, "one of " + ", ".join(repr(c) for c in choices), v)
        return v

    def vector(self, name, size, default=_MISSING, *, nonneg=False):
        v = self.raw(name, default)
        if v is default and default is not _MISSING:
            return default
        what = f"a list of {size} finite numbers" + (" >= 0" if nonneg else "")
        if not isinstance(v, list) or len(v) != size:
            raise self.error(name, what, v)
        out = []
        for x in v:
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise self.error(name, what, v)
            if nonneg and x < 0:
                raise self.error(name, what, v)
            out.append(float(x))
        return out

    def points(self, name, *, min_count=3):
        v = self.raw(name)
        what = f"a list of at least {min_count} [x, y] points (m)"
        if not isinstance(v, list) or len(v) < min_count:
            raise self.error(name, what, v)
        pts = []
        for p in v:
            if (not isinstance(p, list) or len(p) != 2
                    or any(isinstance(x, bool) or not isinstance(x, (int, float))
                           or not math.isfinite(x) for x in p)):
                raise self.error(name, what, v)
            pts.append((float(p[0]), float(p[1])))
        return pts

    def table(self, name, required=False):
        self.used.add(name)
        if name not in self.data:
            if required:
                raise InputError(self.file, self.key(name), "a table (required table is missing)")
            return None
        return Table(self.file, self.key(name), self.data[name])

    def table_list(self, name):
        self.used.add(name)
        v = self.data.get(name, [])
        if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
            raise self.error(name, "an array of tables ([[...]])", v)
        return [Table(self.file, f"{self.key(name)}[{i}]", x) for i, x in enumerate(v)]

    def finish(self):
        unknown = [k for k in self.data if k not in self.used]
        if unknown:
            k = unknown[0]
            allowed = sorted(self.used)
            raise InputError(self.file, self.key(k),
                             "a known key (unknown key; allowed here: " + ", ".join(allowed) + ")")
