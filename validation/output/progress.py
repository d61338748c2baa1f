"""Progress on stderr: a tqdm bar on a terminal, plain lines anywhere else.

A bar redraws itself with carriage returns; in a log file or a pipe that is
one endless line. So every CLI makes its progress through :class:`Progress`,
which asks ``sys.stderr.isatty()`` once:

* on a terminal: a tqdm bar (``leave`` as given);
* otherwise: no bar and never a ``\\r``; :meth:`Progress.line` prints one line
  per finished unit the caller names (``BEM 1.0 m: [3/41] ω = 0.5 rad/s in
  2.1 s``), and :meth:`Progress.update` alone prints a line each time another
  tenth of the total is done (a few lines for thousands of cases).

``enabled=False`` (``--quiet``) prints nothing either way.
"""
from __future__ import annotations

import sys
import time


def stderr_is_terminal(stream=None) -> bool:
    """Whether ``stream`` (default ``sys.stderr``) is a terminal (False when it cannot say)."""
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):      # no isatty, or a closed file
        return False


class Progress:
    """A bar on a terminal, else lines (see the module).

    total, desc, unit : as tqdm's (``unit`` also ends the lines' counts)
    enabled : False prints nothing
    tenths : in line mode, a line at each tenth of ``total`` reached by :meth:`update`
        (False: only the lines of :meth:`line`)
    bar_options : passed to tqdm (``leave``, ``bar_format``, ...)
    """

    def __init__(self, total: float, desc: str, unit: str = "", *, enabled: bool = True,
                 tenths: bool = True, stream=None, **bar_options):
        self.stream = sys.stderr if stream is None else stream
        self.total = total
        self.desc = desc
        self.unit = unit
        self.enabled = enabled
        self.tenths = tenths
        self.n = 0.0
        self.units = 0                       # finished units named by line()
        self.t0 = time.monotonic()
        self._tenth = 0
        self.bar = None
        if enabled and stderr_is_terminal(self.stream):
            from tqdm import tqdm

            bar_options.setdefault("dynamic_ncols", True)
            self.bar = tqdm(total=total, desc=desc, unit=unit, file=self.stream, **bar_options)

    @property
    def lines(self) -> bool:
        """True when progress is written as lines (enabled, not a terminal)."""
        return self.enabled and self.bar is None

    def _count(self, done: float) -> str:
        total = self.total
        if isinstance(total, float) and not float(total).is_integer():
            return f"{done:.0f}/{total:.0f}{self.unit}"
        return f"{done:.0f}/{total:.0f}"

    def update(self, k: float = 1) -> None:
        """``k`` more units done (fractions allowed)."""
        self.n += k
        if self.bar is not None:
            self.bar.update(k)
        elif self.lines and self.tenths and self.total:
            tenth = int(10 * self.n / self.total + 1e-9)
            if tenth > self._tenth:
                self._tenth = tenth
                self._print(f"{self.desc}: {self._count(self.n)} "
                            f"({min(100, 10 * tenth)} %) in {self.elapsed():.0f} s")

    def line(self, text: str) -> None:
        """One finished unit, ``text`` saying which: a line in line mode, nothing on a bar."""
        self.units += 1
        if self.lines:
            self._print(f"{self.desc}: {text} in {self.elapsed():.1f} s")

    def set_postfix(self, ordered_dict=None, **kw) -> None:
        """tqdm's postfix on a bar (nothing in line mode)."""
        if self.bar is not None:
            self.bar.set_postfix(ordered_dict, **kw)

    def write(self, text: str, file=None) -> None:
        """A message that must not break the bar (tqdm.write on a terminal, print otherwise)."""
        f = self.stream if file is None else file
        if self.bar is not None:
            self.bar.write(text, file=f)
        else:
            print(text, file=f, flush=True)

    def elapsed(self) -> float:
        return time.monotonic() - self.t0

    def _print(self, text: str) -> None:
        print(text, file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        self.enabled = False
