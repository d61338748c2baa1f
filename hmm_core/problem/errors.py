"""Error types of the project.

Every problem with a user's input is an :class:`InputError`: it carries the
file, the key and what was expected, and its ``str`` is one line that the CLI
prints as it is (never a traceback). docs/inputs.md lists the errors a user
can get.
"""
from __future__ import annotations

import re

#: what a model or scenario built in Python (not read from a file) is called in messages
MODEL_IN_CODE = "model built in code"
SCENARIO_IN_CODE = "scenario built in code"

_PLACEHOLDER = re.compile(r"<[^<>]*>")


def _one_line(text: str) -> str:
    """``text`` with every line break and control character turned into a space."""
    return re.sub(r"[\x00-\x1f\x7f]+", " ", str(text)).strip()


class InputError(ValueError):
    """Bad model or scenario input.

    ``str(error)`` is one line: ``<file>: <key>: expected <expected>, got <got>``
    (the parts that are empty are left out), or ``<file>: <message>`` when a
    ready message is given.

    Parameters
    ----------
    file : str or path
        The file the bad value came from, the command-line option
        (``"--jobs"``), or for values passed in code :data:`MODEL_IN_CODE` /
        :data:`SCENARIO_IN_CODE`.
    key : str or None
        The dotted key, e.g. ``body[2].mass`` or ``spreading.duration``;
        ``None`` or ``""`` for the file as a whole. A key equal to ``file`` is
        not repeated (``--jobs: expected …``, not ``--jobs: --jobs: …``).
    expected : str
        What was expected, in words.
    got : object, optional
        The offending value (shown with ``repr``, cut at 80 characters);
        omitted when not given.
    message : str, optional
        The whole text after ``file: `` (used for unknown keys and file-level
        problems); ``expected`` is then kept as an attribute only.
    """

    _MISSING = object()

    def __init__(self, file, key, expected: str, got=_MISSING, *, message: str | None = None):
        self.file = _one_line(file)
        self.key = "" if key is None else str(key)
        self.expected = expected
        self.got = got
        if message is None:
            message = f"expected {expected}"
            if got is not InputError._MISSING:
                text = repr(got)
                if len(text) > 80:
                    text = text[:77] + "..."
                message += f", got {text}"
            shown = self.key
            if shown and shown != self.file and not _PLACEHOLDER.fullmatch(shown):
                message = f"{shown}: {message}"
        self.message = _one_line(message)
        prefix = f"{self.file}: " if self.file else ""
        text = self.message if self.message.startswith(prefix) else prefix + self.message
        super().__init__(text)


class NotApplicable(InputError):
    """An engine that cannot carry an option of the model or scenario exactly (e.g. native
    stepping with the BEM hydrodynamics): it refuses in one line, and reports mark the run
    ``n/a``, never silently wrong."""


class SimulationError(RuntimeError):
    """A simulation that had to stop (non-finite or runaway state).

    ``partial`` holds the result rows computed before the stop (a
    :class:`hmm_core.reference.integrate.Result`), ``time`` the time of the failure and
    ``quantity`` the name of the offending quantity.
    """

    def __init__(self, message: str, time: float, quantity: str, partial=None):
        super().__init__(message)
        self.time = time
        self.quantity = quantity
        self.partial = partial
