"""Output files: atomic writes, the output folder, and safe folder names for scenarios.

* :func:`write_atomic` writes a temporary file beside the target and renames
  it, so a killed run never leaves a half-written result; the temporary file
  is removed on any exception, Ctrl-C and SIGTERM included (the CLIs turn
  SIGTERM into the same exception). A run killed hard (SIGKILL, power) can
  leave one behind: :func:`remove_stale_tmp` removes such leftovers when the
  next run starts.
* An OS error while writing (read-only folder, full disk, a folder where a
  file should be) becomes an :class:`OutputError`: one line naming the path.
* :func:`safe_name` turns a scenario's ``name`` into the name of its output
  folder: never a path outside the output folder, never the name of a file
  the report writes there.
* :class:`OutputFolder` is one run's hold on its output folder: a lock while
  the run runs (a second run into the same folder is refused), a record of
  every file the run writes through :func:`write_atomic` (``manifest.json``,
  written at the end, also after an interruption or a failure), and, for the
  tools that own the whole folder, the removal of what an earlier run wrote
  and this one did not replace (only files named in the earlier run's
  manifest whose content is still what that run wrote). See docs/cli.md,
  "The output folder".
"""
from __future__ import annotations

import datetime
import errno
import fcntl
import hashlib
import json
import os
import re
import shlex
import socket
import tempfile
import threading
import unicodedata
from pathlib import Path, PurePosixPath

from hmm_core.problem.errors import InputError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_MODE = 0o666 & ~_umask()   # what open() would give a new file (mkstemp gives 0600)

#: the temporary files of :func:`write_atomic`: ``<target name>.<8 random characters>.tmp``
TMP_PATTERN = re.compile(r"^.+\.[a-z0-9_]{8}\.tmp$")


class OutputError(InputError):
    """The output folder or a file in it cannot be written: one line naming the path.

    ``"cannot write results/report.md: No space left on device"``. It is an
    :class:`InputError` (the CLIs exit with status 2).
    """

    def __init__(self, path, reason: str, what: str = "write"):
        self.file, self.key, self.got = str(path), "out", InputError._MISSING
        self.expected = "a writable output folder"
        self.path = Path(path)
        ValueError.__init__(self, f"cannot {what} {path}: {reason}")


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc) or type(exc).__name__


def write_atomic(path, write, mode: str = "w") -> None:
    """Call ``write(fh)`` on a temporary file beside ``path``, then ``os.replace`` it.

    The file gets the permissions a plain ``open()`` would give it (``0666``
    less the umask), not ``mkstemp``'s private ``0600``. An :class:`OSError`
    (permissions, full disk, a folder in the way) is raised as
    :class:`OutputError`; the temporary file is removed whatever happens.
    """
    path = Path(path)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, mode, **({"newline": ""} if "b" not in mode else {})) as fh:
            write(fh)
        os.chmod(tmp, _MODE)
        os.replace(tmp, path)
        tmp = None
        _written(path)
    except InputError:
        raise
    except OSError as exc:
        raise OutputError(path, _reason(exc)) from None
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass


def write_csv_atomic(frame, path) -> None:
    """Write a DataFrame to ``path`` atomically (10 significant digits)."""
    write_atomic(path, lambda fh: frame.to_csv(fh, index=False, float_format="%.10g"))


def write_text_atomic(path, text: str) -> None:
    write_atomic(path, lambda fh: fh.write(text))


def regular_files(folder, depth: int, descend=lambda entry, level: True, limit=None):
    """``(entry, level)`` of every regular file in ``folder`` and its sub-folders down to
    ``depth`` levels below it (``os.DirEntry``; symbolic links are neither followed nor
    listed; folders that cannot be read are passed over). ``descend(entry, level)`` decides
    whether to enter a sub-folder; ``limit``: at most that many entries looked at."""
    pending, seen = [(Path(folder), 0)], 0
    while pending:
        d, level = pending.pop()
        try:
            entries = list(os.scandir(d))
        except OSError:
            continue
        for e in entries:
            seen += 1
            if limit is not None and seen > limit:
                return
            try:
                if e.is_dir(follow_symlinks=False):
                    if level < depth and descend(e, level):
                        pending.append((Path(e.path), level + 1))
                    continue
                if not e.is_file(follow_symlinks=False):
                    continue
            except OSError:
                continue
            yield e, level


def remove_stale_tmp(folder, depth: int = 2) -> list[Path]:
    """Remove the temporary files of :func:`write_atomic` left in ``folder`` (and its
    sub-folders down to ``depth``) by a run that was killed; returns what was removed."""
    folder = Path(folder)
    removed = []
    if not folder.is_dir():
        return removed
    for e, _ in regular_files(folder, depth):
        if TMP_PATTERN.match(e.name):
            try:
                os.unlink(e.path)
                removed.append(Path(e.path))
            except OSError:
                pass
    return removed


def prepare_out(out, option: str = "--out") -> Path:
    """Create the output folder and check that it can be written; one-line errors.

    ``out`` naming a file, a folder that cannot be created, or a read-only one
    is an :class:`OutputError` naming the path (and ``option``).
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputError(out, f"it is a file, not a folder ({option})", what="use")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(out, f"{_reason(exc)} ({option})", what="create") from None
    try:
        fd, probe = tempfile.mkstemp(prefix=".write-probe.", suffix=".tmp", dir=out)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(out, f"{_reason(exc)} ({option})", what="write into") from None
    return out


#: names the CLIs and the report write at the top of the output folder (never a scenario folder)
RESERVED = {"report.md", "report.html", "agreement.json", "figures", "error.log",
            "paper_reproduction.csv", "paper_reproduction.md", "results.parquet",
            "results.csv", "summary.md", "summary.html", "series"}
_RESERVED_SUFFIXES = (".md", ".html", ".json", ".csv", ".log", ".png", ".gif", ".tmp",
                      ".parquet")
_WINDOWS = {"con", "prn", "aux", "nul", *(f"com{i}" for i in range(1, 10)),
            *(f"lpt{i}" for i in range(1, 10))}
#: longest folder name made from a scenario name (characters)
MAX_NAME = 80


def safe_name(name: str) -> str:
    """The output folder name of a scenario ``name``: a single path component.

    Letters, digits and ``. _ - + = @`` are kept; anything else (``/``, ``\\``,
    NUL, spaces, control characters) becomes ``_``; leading dots and dashes are
    dropped (no ``..``, no hidden folders); a name longer than
    :data:`MAX_NAME` is cut and given a hash of the whole name; a name the
    report uses for its own files (``report.md``, ``figures``, …) gets the
    suffix ``-scenario``. Ordinary names (``static-seq-15``) are unchanged.
    """
    text = unicodedata.normalize("NFC", str(name))
    out = "".join(c if (c.isalnum() or c in "._-+=@") else "_" for c in text)
    out = re.sub(r"_+", "_", out).lstrip(".-")
    if not out.strip("_"):
        out = "scenario"
    if len(out) > MAX_NAME:
        digest = hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()[:10]
        out = out[:MAX_NAME - 11].rstrip("._-") + "-" + digest
    low = out.lower()
    if low in RESERVED or low.endswith(_RESERVED_SUFFIXES) or low.split(".")[0] in _WINDOWS:
        out += "-scenario"
    return out


def unique_names(names: list[str]) -> list[str]:
    """:func:`safe_name` of each name, made unique (case-insensitively) with ``-2``, ``-3`` …"""
    taken, out = set(), []
    for n in names:
        base = safe_name(n)
        cand, k = base, 2
        while cand.lower() in taken:
            cand, k = f"{base}-{k}", k + 1
        taken.add(cand.lower())
        out.append(cand)
    return out


# --------------------------------------------------------------------------- one run's folder

#: the lock file of a running run, inside its output folder (removed when the run ends)
LOCK_NAME = ".fmb-lock"
#: what a run wrote: relative paths, sizes and SHA-256 (written at the end of every run)
MANIFEST_NAME = "manifest.json"
MANIFEST_FORMAT = "floating-multibody output manifest"
MANIFEST_VERSION = 1
#: files that look like results (listed when no manifest names them)
RESULT_SUFFIXES = (".csv", ".png", ".gif", ".parquet", ".json", ".md", ".html", ".log",
                   ".nc")
_MAX_MANIFEST_BYTES = 64 * 1024 * 1024
_SCAN_DEPTH = 3
_SCAN_LIMIT = 20000
_SHOWN = 8

_ACTIVE: list["OutputFolder"] = []
_ACTIVE_LOCK = threading.Lock()
_HELD_FDS: set[int] = set()


def _after_fork_in_child() -> None:
    """A forked worker holds no lock and records nothing: only the run's process does."""
    global _ACTIVE
    for fd in list(_HELD_FDS):
        try:
            os.close(fd)        # flock: the parent keeps its lock (its own descriptor)
        except OSError:
            pass
    _HELD_FDS.clear()
    _ACTIVE = []


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)


def _written(path: Path) -> None:
    """Tell the active output folders that ``path`` was (re)written."""
    if not _ACTIVE:
        return
    try:
        full = Path(os.path.realpath(path.parent)) / path.name
    except OSError:
        return
    with _ACTIVE_LOCK:
        for folder in _ACTIVE:
            folder._record(full)


def _now() -> str:
    return datetime.datetime.now().astimezone().isoformat(timespec="seconds")


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _shown(paths, n: int = _SHOWN) -> str:
    paths = list(paths)
    return ", ".join(paths[:n]) + (f", … ({len(paths) - n} more)" if len(paths) > n else "")


def tool_version() -> str | None:
    """The installed version of this project's package, if it is installed."""
    import importlib.metadata as md

    try:
        return md.version("floating-multibody")
    except md.PackageNotFoundError:
        return None


class FolderBusy(OutputError):
    """Another run holds the output folder's lock: one line naming the folder and that run."""


def _safe_relative(text) -> str | None:
    """``text`` as a relative POSIX path inside a folder, or None (absolute, ``..``, empty,
    NUL, not a string, the lock or the manifest)."""
    if not isinstance(text, str) or not text or "\0" in text or "\\" in text:
        return None
    p = PurePosixPath(text)
    if p.is_absolute() or any(part in ("..", "") for part in p.parts) or not p.parts:
        return None
    parts = [q for q in p.parts if q != "."]
    if not parts or parts[0] in (LOCK_NAME, MANIFEST_NAME):
        return None
    return "/".join(parts)


def read_manifest(folder) -> tuple[dict | None, str | None]:
    """The manifest of ``folder`` as ``({"tool": …, "files": {path: (size, sha256)}}, note)``.

    Read defensively: a missing manifest is ``(None, None)``; one that cannot
    be read, is not JSON, is not of this shape or is too large is ``(None,
    note)``; entries whose path would leave the folder (absolute, ``..``, a
    symbolic link out of it) or whose size or checksum is malformed are
    dropped, with a note.
    """
    folder = Path(folder)
    path = folder / MANIFEST_NAME
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return None, None
    except OSError as exc:
        return None, f"ignored {path}: {_reason(exc)}"
    ignored = f"ignored {path}: not a manifest of these tools"
    if not os.path.isfile(path) or os.path.islink(path):
        return None, f"{ignored} (not a regular file)"
    if st.st_size > _MAX_MANIFEST_BYTES:
        return None, f"{ignored} (larger than {_MAX_MANIFEST_BYTES >> 20} MB)"
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except OSError as exc:
        return None, f"ignored {path}: {_reason(exc)}"
    except (UnicodeDecodeError, ValueError, RecursionError):
        return None, f"{ignored} (not JSON)"
    if (not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT
            or data.get("version") != MANIFEST_VERSION or not isinstance(data.get("files"), list)):
        return None, (f"{ignored} (not of its format {MANIFEST_FORMAT!r}, "
                      f"version {MANIFEST_VERSION})")
    root = os.path.realpath(folder)
    entries, dropped = {}, 0
    for e in data["files"] + (data.get("earlier") if isinstance(data.get("earlier"), list) else []):
        rel = _safe_relative(e.get("path")) if isinstance(e, dict) else None
        size = e.get("size") if isinstance(e, dict) else None
        sha = e.get("sha256") if isinstance(e, dict) else None
        if (rel is None or not isinstance(size, int) or isinstance(size, bool) or size < 0
                or not isinstance(sha, str) or not re.fullmatch(r"[0-9a-f]{64}", sha)):
            dropped += 1
            continue
        real = os.path.realpath(os.path.join(root, rel))
        if os.path.commonpath([root, real]) != root or real == root:
            dropped += 1
            continue
        entries[rel] = (size, sha)
    tool = data.get("tool") if isinstance(data.get("tool"), str) else None
    note = (f"ignored {dropped} entr{'y' if dropped == 1 else 'ies'} of {path} (a path outside "
            "the folder, or a malformed size or checksum)") if dropped else None
    return {"tool": tool, "files": entries}, note


class OutputFolder:
    """One run's output folder: lock, record of what it writes, manifest, clean-up.

    ``open()`` creates and checks the folder (:func:`prepare_out`), takes its
    lock (``DIR/.fmb-lock``, an ``fcntl.flock`` that dies with the process: a
    run killed with SIGKILL never blocks the next one) or raises
    :class:`FolderBusy`, and removes the temporary files a killed run left.
    While it is open every :func:`write_atomic` into the folder is recorded.
    ``close(status)`` — on every exit path — writes ``DIR/manifest.json``
    (atomically) listing what this run wrote, with sizes and SHA-256; when
    ``replaces_earlier`` and the run is ``complete``, removes the files the
    earlier run's manifest lists that this run did not write and that are
    unchanged (then empty folders left by that); releases the lock; and
    returns notes (removed files, files kept because they changed, files no
    manifest lists).

    ``tool`` names the writer; an earlier manifest of another tool is never
    used to remove anything. Without ``replaces_earlier`` (tools that add to
    their folder) the earlier run's unchanged files that this run did not
    rewrite are carried into the new manifest (``earlier``).
    """

    def __init__(self, path, tool: str, argv=None, option: str = "--out",
                 replaces_earlier: bool = False):
        self.given = Path(path)
        self.tool = tool
        self.argv = [str(a) for a in (argv if argv is not None else [])]
        self.option = option
        self.replaces_earlier = replaces_earlier
        self.path: Path | None = None
        self.root: Path | None = None
        self.status: str | None = None
        self.notes: list[str] = []
        self.stale: list[Path] = []
        self.earlier: dict | None = None
        self._recorded: set[str] = set()
        self._fd: int | None = None
        self._closed = False
        self._started = None
        self._earlier_state: dict[str, str] = {}

    # ------------------------------------------------------------------ open
    def __enter__(self):
        return self.open()

    def __exit__(self, exc_type, exc, tb):
        if self.status is None:
            self.status = ("complete" if exc_type is None else "interrupted"
                           if issubclass(exc_type, KeyboardInterrupt) else "failed")
        self.close()
        return False

    def open(self) -> "OutputFolder":
        self.path = prepare_out(self.given, self.option)
        self.root = Path(os.path.realpath(self.path))
        self._started = _now()
        self._lock()
        try:
            self.stale = remove_stale_tmp(self.path)
            self.earlier, note = read_manifest(self.root)
            if note:
                self.notes.append(note)
            if self.earlier is not None and self.earlier["tool"] != self.tool:
                self.notes.append(f"{self.path / MANIFEST_NAME} was written by "
                                  f"{self.earlier['tool'] or 'another tool'}, not {self.tool}: "
                                  "nothing it lists is removed")
            with _ACTIVE_LOCK:
                _ACTIVE.append(self)
        except BaseException:
            self._unlock()
            raise
        return self

    def _lock_info(self) -> str:
        return json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                           "started": self._started, "tool": self.tool,
                           "command": shlex.join(self.argv)[:300]}) + "\n"

    def _lock(self) -> None:
        lock = self.root / LOCK_NAME
        for _ in range(20):
            try:
                fd = os.open(lock, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), _MODE)
            except OSError as exc:
                raise OutputError(lock, f"{_reason(exc)} ({self.option})", what="create") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                os.close(fd)
                if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise FolderBusy(self.path, self._holder(lock), what="use") from None
                raise OutputError(lock, f"{_reason(exc)} ({self.option})", what="lock") from None
            try:       # the file may have been removed by the run that held it: lock anew
                same = os.path.samestat(os.fstat(fd), os.lstat(lock))
            except OSError:
                same = False
            if not same:
                os.close(fd)
                continue
            try:
                os.ftruncate(fd, 0)
                os.write(fd, self._lock_info().encode("utf-8"))
            except OSError:
                pass            # the lock holds; only the message of a refused run is poorer
            self._fd = fd
            _HELD_FDS.add(fd)
            return
        raise OutputError(lock, f"could not take the lock ({self.option})", what="lock")

    def _holder(self, lock: Path) -> str:
        """'another run is writing into it (pid …)': from the lock file's content."""
        import time

        info = None
        for _ in range(10):          # the holder writes its content just after locking
            try:
                info = json.loads(lock.read_text(encoding="utf-8")[:4096])
                if isinstance(info, dict):
                    break
            except (OSError, ValueError, UnicodeDecodeError):
                pass
            info = None
            time.sleep(0.05)
        text = "another run is writing into it"
        if info:
            def clean(v):
                return " ".join(str(v).split())[:300]
            text += f" (pid {clean(info.get('pid', '?'))}"
            if info.get("host") and info.get("host") != socket.gethostname():
                text += f" on {clean(info['host'])}"
            if info.get("started"):
                text += f", started {clean(info['started'])}"
            if info.get("command"):
                text += f": {clean(info['command'])}"
            text += ")"
        return text + f"; wait for it to end, or choose another {self.option}"

    def _unlock(self) -> None:
        if self._fd is None:
            return
        try:
            os.unlink(self.root / LOCK_NAME)     # while still holding it (see _lock)
        except OSError:
            pass
        _HELD_FDS.discard(self._fd)
        try:
            os.close(self._fd)
        except OSError:
            pass
        self._fd = None

    # ------------------------------------------------------------------ record
    def _record(self, full: Path) -> None:
        try:
            rel = full.relative_to(self.root)
        except ValueError:
            return
        text = rel.as_posix()
        if text not in (LOCK_NAME, MANIFEST_NAME):
            self._recorded.add(text)

    @property
    def written(self) -> list[str]:
        """Relative paths of the files this run wrote so far."""
        return sorted(self._recorded)

    def _state(self, rel: str) -> str:
        """An earlier manifest's file: 'same' (unchanged), 'changed' or 'missing'."""
        if rel not in self._earlier_state:
            size, sha = self.earlier["files"][rel]
            full = self.root / rel
            try:
                st = os.lstat(full)
                if not os.path.isfile(full) or os.path.islink(full):
                    state = "changed"
                elif st.st_size != size:
                    state = "changed"
                else:
                    state = "same" if _sha256(full) == sha else "changed"
            except FileNotFoundError:
                state = "missing"
            except OSError:
                state = "changed"
            self._earlier_state[rel] = state
        return self._earlier_state[rel]

    def _owned_earlier(self) -> dict:
        """The earlier manifest's entries this tool may act on."""
        if self.earlier is None or self.earlier["tool"] != self.tool:
            return {}
        return self.earlier["files"]

    def unlisted(self, skip=(), skip_dirs=()) -> list[str]:
        """Files in the folder that look like results (:data:`RESULT_SUFFIXES`) and that neither
        this run wrote nor an earlier manifest of this tool lists unchanged; relative paths,
        sorted (hidden names and ``skip``, ``skip_dirs`` at the top left out)."""
        earlier = self._owned_earlier()
        out = []

        def descend(e, level):
            return not e.name.startswith(".") and not (level == 0 and e.name in skip_dirs)

        for e, level in regular_files(self.root, _SCAN_DEPTH - 1, descend, _SCAN_LIMIT):
            rel = Path(e.path).relative_to(self.root).as_posix()
            if (e.name.startswith(".") or rel in self._recorded or rel == MANIFEST_NAME
                    or (level == 0 and rel in skip)
                    or not e.name.lower().endswith(RESULT_SUFFIXES)):
                continue
            if rel in earlier and self._state(rel) == "same":
                continue
            out.append(rel)
        return sorted(out)

    # ------------------------------------------------------------------ close
    def _entry(self, rel: str) -> dict | None:
        full = self.root / rel
        try:
            if not os.path.isfile(full) or os.path.islink(full):
                return None
            return {"path": rel, "size": os.path.getsize(full), "sha256": _sha256(full)}
        except OSError:
            return None

    def close(self, status: str | None = None) -> list[str]:
        """Write the manifest, clean up (see the class), release the lock; returns the notes
        (never raises for a manifest that cannot be written: that is a note too)."""
        if self._closed or self.root is None:
            return []
        self._closed = True
        status = status or self.status or "failed"
        notes = list(self.notes)
        with _ACTIVE_LOCK:
            if self in _ACTIVE:
                _ACTIVE.remove(self)
        try:
            files = [e for e in (self._entry(r) for r in self.written) if e is not None]
            removed, changed, carried = [], [], []
            remove = self.replaces_earlier and status == "complete"
            for rel, (size, sha) in sorted(self._owned_earlier().items()):
                if rel in self._recorded:
                    continue
                state = self._state(rel)
                if state == "changed":
                    changed.append(rel)
                elif state == "same" and remove:
                    try:
                        os.unlink(self.root / rel)
                        removed.append(rel)
                    except FileNotFoundError:
                        pass
                    except OSError:
                        carried.append({"path": rel, "size": size, "sha256": sha})
                elif state == "same":
                    carried.append({"path": rel, "size": size, "sha256": sha})
            for d in sorted({PurePosixPath(r).parent for r in removed},
                            key=lambda p: -len(p.parts)):
                while d.parts:              # empty folders left by the removal (not the root)
                    try:
                        os.rmdir(self.root / d)
                    except OSError:
                        break
                    d = d.parent
            carried_paths = {c["path"] for c in carried}
            other = [r for r in self.unlisted() if r not in carried_paths and r not in changed]
            if removed:
                notes.append(f"removed {len(removed)} file(s) an earlier run wrote in {self.path} "
                             f"and this run did not: {_shown(removed)}")
            if changed:
                notes.append(f"kept {len(changed)} file(s) of an earlier run in {self.path} that "
                             f"were changed since it wrote them: {_shown(changed)}")
            if carried and self.replaces_earlier:
                notes.append(f"kept {len(carried)} file(s) of an earlier run in {self.path} "
                             f"(this run is {status}; the next complete run removes them): "
                             f"{_shown(r['path'] for r in carried)}")
            if other:
                notes.append(f"{len(other)} file(s) in {self.path} are not from this run and no "
                             f"manifest lists them (left as they are): {_shown(other)}")
            manifest = {
                "format": MANIFEST_FORMAT, "version": MANIFEST_VERSION, "tool": self.tool,
                "tool_version": tool_version(), "command": shlex.join(self.argv),
                "argv": self.argv, "pid": os.getpid(), "host": socket.gethostname(),
                "started": self._started, "finished": _now(), "status": status,
                "files": files, "earlier": carried,
                "removed": removed, "changed": changed, "not_listed": other}
            text = json.dumps(manifest, indent=1) + "\n"
            write_atomic(self.root / MANIFEST_NAME, lambda fh: fh.write(text))
        except (OSError, InputError) as exc:
            notes.append(f"could not write {self.path / MANIFEST_NAME}: {exc}")
        finally:
            self._unlock()
        return notes


def _option_error(option, expected, got):
    from validation import OptionError

    return OptionError(option, expected, got)


def check_out_option(text: str, option: str = "--out") -> None:
    """Refuse an output folder that cannot be meant: an empty name (it would be the current
    folder; ``--out .`` says so), the filesystem root, or a path the OS cannot even look up
    (a name longer than the file system allows): one line each, exit status 2."""
    if not text.strip():
        raise _option_error(option, "a folder name (an empty one would write into the "
                            "current folder: say --out . for that)", text)
    if "\x00" in text:
        raise _option_error(option, "a folder name without NUL bytes", text)
    p = Path(text).expanduser()
    if p.resolve() == Path(p.resolve().anchor):
        raise _option_error(option, "a folder below the filesystem root (the results would "
                            "be written into the root itself)", text)
    try:
        os.stat(p)
    except (FileNotFoundError, NotADirectoryError):
        pass                                  # created (or refused) by prepare_out
    except OSError as exc:                    # ENAMETOOLONG, ELOOP, ...
        raise OutputError(p, f"{exc.strerror or exc} ({option})", what="use") from None
