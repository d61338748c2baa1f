"""Atomic file writes: a killed run never leaves a half-written file."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_MODE = 0o666 & ~_umask()   # what open() would give a new file (mkstemp gives 0600)


def write_atomic(path, write, mode: str = "w") -> None:
    """Call ``write(fh)`` on a temporary file beside ``path``, then ``os.replace`` it.

    The file gets the permissions a plain ``open()`` would give it (``0666``
    less the umask), not ``mkstemp``'s private ``0600``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode, **({"newline": ""} if "b" not in mode else {})) as fh:
            write(fh)
        os.chmod(tmp, _MODE)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_csv_atomic(frame, path) -> None:
    """Write a DataFrame to ``path`` atomically (10 significant digits)."""
    write_atomic(path, lambda fh: frame.to_csv(fh, index=False, float_format="%.10g"))


def write_text_atomic(path, text: str) -> None:
    write_atomic(path, lambda fh: fh.write(text))
