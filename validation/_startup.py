"""Ctrl-C and SIGTERM while a command-line tool is still starting.

A CLI spends its first tenths of a second importing numpy, the engines and
the solver, before its ``main()`` can install its own handling of SIGINT and
SIGTERM (``validation/compare.py`` keeps the finished runs and writes a report
of them; ``validation/sweep.py`` keeps the finished cases). A signal in that
window would give Python's ``KeyboardInterrupt`` traceback (SIGINT) or a
silent death by signal (SIGTERM, exit status -15), and a SIGINT inside an
``import`` can leave a half-imported module behind for the code that runs next.

:func:`install` is called first thing when the package ``validation`` is
imported. It does something only when this process *is* one of the CLIs
that handle signals themselves (``python -m validation.compare``,
``python validation/compare.py``, ``fmb-compare``, and the same for
``sweep``):
it installs a handler that says ``interrupted while starting: nothing was
written`` on stderr and ends the process at once with status 130. Nothing has
been written at that point, so there is nothing to clean up. The CLI's
``main()`` replaces the handler as its first step. Imported as a library
(``import validation``), nothing changes: signal handling stays the
application's.

What is not covered: the few milliseconds in which Python itself starts
(before the first line of this package runs).
"""
from __future__ import annotations

import os
import signal
import sys
import threading

#: the CLIs whose main() handles SIGINT and SIGTERM itself (module names)
CLI_MODULES = ("validation.compare", "validation.sweep")
#: their installed entry points (pyproject.toml [project.scripts])
CLI_SCRIPTS = ("fmb-compare", "fmb-sweep")

EXIT_INTERRUPTED = 130
MESSAGE = "interrupted while starting: nothing was written\n"


def launched_as_cli(orig_argv=None) -> bool:
    """Whether this interpreter was started as one of :data:`CLI_MODULES` / :data:`CLI_SCRIPTS`.

    ``orig_argv`` (default :data:`sys.orig_argv`) is the interpreter's own command line:
    ``python [options] -m validation.compare ...``, ``python path/validation/compare.py ...``
    or ``python path/bin/fmb-compare ...`` (an entry point's wrapper script).
    """
    argv = list(sys.orig_argv if orig_argv is None else orig_argv)
    for i, a in enumerate(argv[1:], start=1):
        if a == "-m":
            return i + 1 < len(argv) and argv[i + 1] in CLI_MODULES
        if a == "-c":
            return False
        if a.startswith("-m") and len(a) > 2:          # python -mvalidation.compare
            return a[2:] in CLI_MODULES
        if (a.startswith("-") and a != "-") or argv[i - 1] in ("-X", "-W"):
            continue                                   # an option, or -X's / -W's value
        # the first non-option argument: the script
        path = a.replace("\\", "/")
        name = path.rsplit("/", 1)[-1]
        if name in CLI_SCRIPTS:
            return True
        parts = path.split("/")
        return (len(parts) >= 2 and parts[-2] == "validation"
                and name.removesuffix(".py") in {m.split(".")[1] for m in CLI_MODULES})
    return False


def _stop(signum, frame):  # pragma: no cover - runs in a process being stopped
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001 - a closed or broken stream: nothing to keep
            pass
    try:
        os.write(2, MESSAGE.encode())
    except OSError:
        pass
    os._exit(EXIT_INTERRUPTED)


def spawned_by_cli(orig_argv=None, argv=None) -> bool:
    """Whether this process is a ``multiprocessing`` "spawn" child (a local Dask worker of
    ``sweep.py``) of one of the CLIs: its interpreter runs ``--multiprocessing-fork``, and
    ``sys.argv`` (which the child takes over from its parent before importing the parent's
    main module, and with it this package) is a CLI's command line."""
    orig = list(sys.orig_argv if orig_argv is None else orig_argv)
    argv = list(sys.argv if argv is None else argv)
    return ("--multiprocessing-fork" in orig and bool(argv)
            and launched_as_cli([orig[0] if orig else "python", *argv]))


def install() -> bool:
    """Install the start-up handling when this process is one of the CLIs (see the module
    docstring); returns whether it did.

    A worker process the CLI spawned (``sweep.py``'s local Dask workers) ignores SIGINT from
    its first line: the terminal's Ctrl-C goes to the whole process group, and the CLI itself
    stops its workers (otherwise each would print a KeyboardInterrupt traceback from inside
    its imports, and Dask's own shutdown would fail on a worker that never started).
    """
    if threading.current_thread() is not threading.main_thread():
        return False
    if spawned_by_cli():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        return True
    if not launched_as_cli():
        return False
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, _stop)
    return True


def is_installed(signum=signal.SIGINT) -> bool:
    """Whether the start-up handler is the current handler of ``signum``."""
    return signal.getsignal(signum) is _stop
