"""Reading TOML files and checking their values, with one-line errors.

The helpers here turn every way a value can be wrong into an
:class:`~hmm_core.problem.errors.InputError` that names the file, the dotted key and
what was expected (docs/inputs.md lists them).
"""
from __future__ import annotations

import difflib
import math
import os
import stat
import tomllib
from pathlib import Path

from hmm_core.problem.errors import InputError

_MISSING = InputError._MISSING

#: the largest file read (bytes): a model or scenario is a few kB, anything this big is a mistake
MAX_FILE_BYTES = 16 * 1024 * 1024

_KINDS = ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISFIFO, "a named pipe"), (stat.S_ISSOCK, "a socket"))


def check_file(path, what: str = "a TOML file") -> Path:
    """``path`` as a :class:`Path` if it names a readable regular file, else an InputError.

    The error says what the path is instead: not found, a directory, a device
    (``/dev/null``), a pipe, unreadable, or larger than :data:`MAX_FILE_BYTES`.
    """
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise InputError(p, None, what, message=f"file not found (expected {what})") from None
    except NotADirectoryError:
        raise InputError(p, None, what, message="file not found (a part of the path is a file, "
                         f"not a folder; expected {what})") from None
    except PermissionError:
        raise InputError(p, None, what, message=f"cannot be read (permission denied; expected "
                         f"{what})") from None
    except (OSError, ValueError) as exc:   # a NUL byte in the name, a name too long, ...
        reason = getattr(exc, "strerror", None) or str(exc)
        raise InputError(p, None, what, message=f"cannot be read ({reason}; expected "
                         f"{what})") from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(p, None, what, message=f"is a directory (expected {what})")
    for test, kind in _KINDS:
        if test(st.st_mode):
            raise InputError(p, None, what, message=f"is {kind}, not a regular file (expected "
                             f"{what})")
    if st.st_size > MAX_FILE_BYTES:
        raise InputError(p, None, what, message=f"is {st.st_size / 2**20:.0f} MiB, larger than "
                         f"{MAX_FILE_BYTES // 2**20} MiB (expected {what})")
    return p


#: byte-order marks of encodings other than UTF-8 (a TOML file is UTF-8): named, refused
_FOREIGN_BOMS = ((b"\x00\x00\xfe\xff", "UTF-32 (big-endian)"),
                 (b"\xff\xfe\x00\x00", "UTF-32 (little-endian)"),
                 (b"\xfe\xff", "UTF-16 (big-endian)"), (b"\xff\xfe", "UTF-16 (little-endian)"))
_UTF8_BOM = b"\xef\xbb\xbf"


def _decode(p: Path, raw: bytes) -> str:
    """The text of a TOML file's bytes: UTF-8, a leading UTF-8 byte-order mark dropped (some
    editors write one; TOML has no use for it). A UTF-16/32 mark or a byte that is not UTF-8
    is a one-line InputError naming the encoding or the line and column of the byte."""
    if raw.startswith(_UTF8_BOM):
        raw = raw[len(_UTF8_BOM):]
    else:
        for bom, enc in _FOREIGN_BOMS:
            if raw.startswith(bom):
                raise InputError(p, None, "a UTF-8 text file", message=f"is {enc} text (it "
                                 f"starts with the byte-order mark {bom.hex(' ')}); expected a "
                                 "UTF-8 TOML file: save it as UTF-8")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        col = exc.start - (raw.rfind(b"\n", 0, exc.start) + 1) + 1
        raise InputError(p, None, "a UTF-8 text file", message=f"not a UTF-8 text file (byte "
                         f"0x{raw[exc.start]:02x} at line {line}, column {col}; expected a TOML "
                         "file in UTF-8)") from None
    nul = text.find("\x00")
    if nul >= 0:                       # valid UTF-8, but no text: UTF-16 without a mark?
        line = text.count("\n", 0, nul) + 1
        col = nul - (text.rfind("\n", 0, nul) + 1) + 1
        raise InputError(p, None, "a UTF-8 text file", message=f"not a text file (a NUL byte "
                         f"at line {line}, column {col}: UTF-16 text, or binary?); expected a "
                         "TOML file in UTF-8")
    return text


def read_toml(path) -> dict:
    """Parse a TOML file; every way the file can be unreadable is a one-line InputError.

    The file is UTF-8; a leading UTF-8 byte-order mark is dropped (docs/inputs.md)."""
    p = check_file(path)
    try:
        with open(p, "rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
        return tomllib.loads(_decode(p, raw))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(p, None, "valid TOML", message=f"invalid TOML: {exc}") from None
    except RecursionError:
        raise InputError(p, None, "valid TOML", message="invalid TOML: arrays or tables nested "
                         "too deeply to parse") from None
    except UnicodeDecodeError as exc:
        raise InputError(p, None, "a UTF-8 text file", message="not a UTF-8 text file (byte "
                         f"{exc.start}; expected a TOML file)") from None
    except PermissionError:
        raise InputError(p, None, "a TOML file", message="cannot be read (permission "
                         "denied)") from None
    except OSError as exc:
        raise InputError(p, None, "a TOML file",
                         message=f"cannot be read ({exc.strerror or exc})") from None


def suggest(name: str, allowed) -> str | None:
    """The allowed key closest to ``name`` (same letters in another case first), or None."""
    allowed = list(allowed)
    low = {a.lower(): a for a in allowed}
    if name.lower() in low:
        return low[name.lower()]
    plain = {a.replace("_", "").replace("-", "").lower(): a for a in allowed}
    squashed = name.replace("_", "").replace("-", "").replace(" ", "").lower()
    if squashed in plain:
        return plain[squashed]
    close = difflib.get_close_matches(name, allowed, n=1, cutoff=0.6)
    return close[0] if close else None


def unknown_key_error(file, prefix: str, name: str, allowed) -> InputError:
    """The error of an unknown key: ``body[0]: unknown key 'masss' (did you mean 'mass'?)``.

    ``key`` is the full dotted key; ``expected`` keeps the allowed keys
    (``"a known key (unknown key; allowed here: …)"``) for callers that
    re-word it (the sweep's grid keys).
    """
    allowed = sorted(allowed)
    shown = repr(name) if len(repr(name)) <= 42 else repr(name)[:39] + "...'"
    close = suggest(name, allowed)
    hint = (f"did you mean {close!r}?" if close is not None
            else "allowed here: " + ", ".join(allowed))
    where = f"{prefix}: " if prefix else ""
    full = f"{prefix}.{name}" if prefix else name
    return InputError(file, full, "a known key (unknown key; allowed here: "
                      + ", ".join(allowed) + ")",
                      message=f"{where}unknown key {shown} ({hint})")


class Table:
    """A view of one TOML table that checks its keys and records which were read.

    With ``keys`` (the keys this table may hold), an unknown key is an error
    as soon as the table is opened, before any value is read, so that a typo
    is reported as a typo and not as the missing key it causes. Without
    ``keys``, ``finish()`` raises on any key that was never asked for.
    Reading a key that is not in ``keys`` is a programming error
    (``KeyError``): ``keys`` is the complete list of what the loader reads.
    """

    def __init__(self, file, prefix: str, data, keys=None):
        self.file = file
        self.prefix = prefix
        if not isinstance(data, dict):
            raise InputError(file, prefix or None, "a table" if prefix else
                             "a table of keys and values", data)
        self.data = data
        self.keys = None if keys is None else tuple(keys)
        self.used: set[str] = set()
        if self.keys is not None:
            for k in data:
                if k not in self.keys:
                    raise unknown_key_error(file, prefix, k, self.keys)

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def error(self, name: str, expected: str, got=_MISSING) -> InputError:
        return InputError(self.file, self.key(name), expected, got)

    def _ask(self, name: str) -> None:
        if self.keys is not None and name not in self.keys:
            raise KeyError(f"{self.key(name)!r} is read but not among the declared keys "
                           f"{self.keys} (a bug of the loader)")
        self.used.add(name)

    def has(self, name: str) -> bool:
        return name in self.data

    def raw(self, name: str, default=_MISSING):
        self._ask(name)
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

    def boolean(self, name, default=_MISSING):
        v = self.raw(name, default)
        if v is default and default is not _MISSING:
            return default
        if not isinstance(v, bool):
            raise self.error(name, "true or false", v)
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
            close = suggest(v, choices)
            raise self.error(name, "one of " + ", ".join(repr(c) for c in choices)
                             + (f" (did you mean {close!r}?)" if close else ""), v)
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
        for i, p in enumerate(v):
            if (not isinstance(p, list) or len(p) != 2
                    or any(isinstance(x, bool) or not isinstance(x, (int, float))
                           or not math.isfinite(x) for x in p)):
                raise self.error(f"{name}[{i}]", "a point [x, y] of two finite numbers (m)", p)
            pts.append((float(p[0]), float(p[1])))
        return pts

    def table(self, name, required=False, keys=None):
        self._ask(name)
        if name not in self.data:
            if required:
                raise InputError(self.file, self.key(name), "a table (required table is missing)")
            return None
        return Table(self.file, self.key(name), self.data[name], keys)

    def table_list(self, name, keys=None):
        self._ask(name)
        v = self.data.get(name, [])
        if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
            raise self.error(name, "an array of tables ([[...]])", v)
        return [Table(self.file, f"{self.key(name)}[{i}]", x, keys) for i, x in enumerate(v)]

    def finish(self):
        """Raise on the first key never read (tables without declared ``keys``)."""
        unknown = [k for k in self.data if k not in self.used]
        if unknown:
            raise unknown_key_error(self.file, self.prefix, unknown[0], sorted(self.used))
