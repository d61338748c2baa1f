"""Error types of the project.

Every problem with a user's input is an :class:`InputError`: it carries the
file, the key and what was expected, and its ``str`` is one line that the CLI
prints as it is (never a traceback).
"""
from __future__ import annotations


class InputError(ValueError):
    """Bad model or scenario input.

    Parameters
    ----------
    file : str
        The file the bad value came from (or ``"<api>"`` for values passed in code).
    key : str
        The dotted key, e.g. ``body[2].mass`` or ``spreading.duration``.
    expected : str
        What was expected, in words.
    got : object, optional
        The offending value (shown with ``repr``); omitted when ``_MISSING``.
    """

    _MISSING = object()

    def __init__(self, file, key: str, expected: str, got=_MISSING):
        self.file = str(file)
        self.key = key
        self.expected = expected
        self.got = got
        msg = f"{self.file}: {key}: expected {expected}"
        if got is not InputError._MISSING:
            text = repr(got)
            if len(text) > 80:
                text = text[:77] + "..."
            msg += f", got {text}"
        super().__init__(msg)


class SimulationError(RuntimeError):
    """A simulation that had to stop (non-finite or runaway state).

    ``partial`` holds the result rows computed before the stop (a
    :class:`hmm_core.integrate.Result`), ``time`` the time of the failure and
    ``quantity`` the name of the offending quantity.
    """

    def __init__(self, message: str, time: float, quantity: str, partial=None):
        super().__init__(message)
        self.time = time
        self.quantity = quantity
        self.partial = partial
