"""Workbench sessions: a JSON schema with a version, safe names, atomic writes.

A session is everything a tab needs to come back as it was: the model (a pihyst model-file
document, validated through :mod:`pihyst.files.modelfile`), the operator structure, the excitation,
the actuator settings, the loaded data, and the results of the experiments run so far. Every
field is checked at load against one schema (:mod:`app.session_schema`), so a session opens
fully or is refused with the path of the bad field; files are read through :mod:`pihyst.files`
(regular files only, size capped, strict JSON with nesting and number limits).

Size: a data record has at most :data:`pihyst.files._tables.MAX_SAMPLES` (4,000,000) rows, stored as
base64 float64 (10.7 characters a sample), so its two columns take at most
4e6 x 2 x 8 x 4/3 = 85.3 MB; :data:`MAX_BYTES` (120 MB) leaves 34.7 MB for the model, the
fits and the experiments. A validation record has the same per-column limit; the data and
the validation record together must fit in the file. :func:`dumps` refuses a document over the
limit (saying what to shorten), so every session written can be read back.

Shape (version 1)::

    {"format": "pihyst-workbench-session", "version": 1, "name": "default",
     "description": "...", "saved_at": "2026-...Z",
     "model": {"format": "pihyst-model", ...},
     "structure": {"n_play": 10, "n_deadzone": 4, "spacing": "uniform"},
     "mapping_c": 0.05,
     "excitation": {"waveform": "sine", "amplitude": 12.5, "offset": 0.0,
                    "frequency_hz": 10.0, "cycles": 2},
     "actuator": {"load_kg": 0.0, "noise_um": 0.003},
     "data": null | {"name", "source", "input_column", "output_column", "dt", "skip",
                     "lag", "x_offset", "mode", "x": [...] | {"encoding": "base64-float64-le",
                     "data": "..."}, "z": (the same), "auto_skip", "creep", "time_column", ...},
     "validation": absent | {"name", "x", "z"} (a second record with the data's columns and
                    dt, scored in the Loop view's notes; stored as the data's columns are),
     "fit": null | {...},
     "experiments": [{"name", "status", "spec", "table", ...}, ...]}
"""

from __future__ import annotations

import contextlib
import copy
import errno
import json
import math
import os
import re
import secrets
import shutil
import stat
import tempfile
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from pihyst.files import parse_json, read_json

try:  # the OS lock that keeps other processes' saves out of a check-and-write (not on Windows)
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None

from . import session_schema
from .errors import SessionError
from .session_schema import SPACINGS, WAVEFORMS, encode_array

FORMAT = "pihyst-workbench-session"
VERSION = 1
MAX_BYTES = 120_000_000
COMPACT_ABOVE = 1000  # data columns longer than this are written as base64 float64
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
#: Autosaves kept per session name (the newest; older ones are pruned after each autosave), and
#: in all: they must not use up the room an explicit save needs.
KEEP_AUTOSAVES = 10
MAX_AUTOSAVES = 100
#: An autosave is skipped when the folder would keep less free space than this after it (plus
#: the autosave's own size again, room for the explicit save it stands in for).
AUTOSAVE_RESERVE_BYTES = 64 * 2**20
# Temporary files of this module's writes: ".<file name>.<writer's pid>.<8 mkstemp characters>.tmp";
# those of pihyst.files.modelfile.write_atomic (older workbenches): ".<file name>.<8 characters>.tmp".
_TMP_PID = re.compile(r"\.[A-Za-z0-9][A-Za-z0-9_.-]{0,200}\.json\.(\d{1,10})\.[A-Za-z0-9_]{8}\.tmp")
_TMP = re.compile(r"\.[A-Za-z0-9][A-Za-z0-9_.-]{0,200}\.json\.[A-Za-z0-9_]{8}\.tmp")
_PROBE = re.compile(r"\.pihyst-probe\.(\d{1,10})\.[A-Za-z0-9_]{8}\.tmp")
# An autosave: "<session name>.<tab>.<run id>.json"; before run ids: "<session name>.<tab>.json".
_RUN = r"\d{8}T\d{6}-\d{1,10}-[0-9a-f]{6}"
_AUTOSAVE = re.compile(rf"(?P<name>[A-Za-z0-9][A-Za-z0-9_.-]{{0,63}})\.(?P<tab>[A-Za-z][A-Za-z0-9_-]{{0,31}})"
                       rf"(?:\.(?P<run>{_RUN}))?\.json")
_TAB = re.compile(r"[A-Za-z][A-Za-z0-9_-]{0,31}")
# The umask, read once (os.umask can only be read by setting it, which is not thread-safe later):
# files written here get the user's usual permissions, as any program's new files do.
_UMASK = os.umask(0o022)
os.umask(_UMASK)
# One check-and-write at a time in this process (fcntl's lock is per process, not per thread),
# and the temporary files this process is writing now (start-up cleanup leaves them alone).
_WRITE_LOCK = threading.RLock()
_WRITING: set[str] = set()

__all__ = ["FORMAT", "MAX_BYTES", "SPACINGS", "VERSION", "WAVEFORMS", "Autosave", "SessionConflict",
           "SessionError", "SessionStore", "check_name", "dumps", "json_ready", "loads", "stamp",
           "validate"]


class SessionConflict(SessionError):
    """A save refused because the file changed since this tab last loaded or saved it."""


def check_name(name: str) -> str:
    """A session name, checked so it cannot leave the sessions folder.

    Letters, digits, ``_``, ``-`` and ``.``; starting with a letter or digit; at most 64
    characters; no ``..``.
    """
    if not isinstance(name, str) or not _NAME.fullmatch(name) or ".." in name:
        raise SessionError(
            f"session name {repr(name)[:70]} is not allowed: use 1-64 letters, digits, '_', '-' or '.', "
            "starting with a letter or digit (no folders, no '..')"
        )
    return name


def validate(doc: Any, *, figures: bool = True) -> dict:
    """Check a whole session document and return a normalised copy (``data.x``/``data.z`` as
    float arrays).

    ``figures=False`` skips rebuilding each experiment's stored Plotly figure (for documents
    the workbench wrote itself).

    Raises
    ------
    SessionError
        For a document that is not a session, has a version newer than this workbench
        reads, or holds a malformed field (the message names it).
    """
    doc = session_schema.obj("a session", doc)
    if doc.get("format") != FORMAT:
        raise SessionError(
            f'not a workbench session: "format" must be "{FORMAT}"; got {repr(doc.get("format"))[:60]}'
        )
    version = doc.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise SessionError(f'"version" must be a positive integer; got {repr(version)[:60]}')
    if version > VERSION:
        raise SessionError(
            f"this session has version {version}, written by a newer workbench; this one reads "
            f"version {VERSION}: upgrade pihyst to open it"
        )
    check_name(doc.get("name", ""))
    return session_schema.check(_copy(doc), figures=figures)


def _copy(doc: dict) -> dict:
    """A deep copy, except that the data columns are left for the schema to convert (they
    become new arrays there; copying millions of numbers twice is what this avoids)."""
    big = [k for k in ("data", "validation") if isinstance(doc.get(k), dict)]
    out = copy.deepcopy({k: v for k, v in doc.items() if k not in big})
    for k in big:
        out[k] = {c: (v if c in ("x", "z") else copy.deepcopy(v)) for c, v in doc[k].items()}
    return out


def json_ready(obj):
    """A JSON-ready copy: numpy arrays and scalars to lists and numbers, NaN and infinities to
    ``None`` (session files are strict JSON)."""
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray) and obj.dtype.kind == "f" and obj.ndim == 1:
        return [v if math.isfinite(v) else None for v in obj.tolist()]
    if hasattr(obj, "tolist"):  # numpy arrays and scalars
        return json_ready(obj.tolist())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    return obj


def stamp(doc: dict) -> dict:
    """A copy with ``format``, ``version`` and ``saved_at`` set for writing."""
    out = dict(doc)
    out["format"] = FORMAT
    out["version"] = VERSION
    out["saved_at"] = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    return out


def dumps(doc: dict) -> str:
    """Session text (validated first, so a bad document is never written).

    Data columns longer than :data:`COMPACT_ABOVE` samples are written as base64 float64
    (lossless). Raises :class:`SessionError` when the text would be over :data:`MAX_BYTES`,
    which :func:`loads` refuses.
    """
    out = validate(stamp(doc), figures=False)
    for part in ("data", "validation"):
        columns = out.get(part)
        if columns:
            for k in ("x", "z"):
                a = columns[k]
                columns[k] = encode_array(a) if a.size > COMPACT_ABOVE else a.tolist()
    text = json.dumps(json_ready(out), indent=1, allow_nan=False) + "\n"
    if len(text) > MAX_BYTES:  # the text is ASCII (json.dumps escapes the rest)
        raise SessionError(
            f"this session would be {len(text) / 1e6:.1f} MB, over the {MAX_BYTES / 1e6:.0f} MB limit "
            "of session files: delete some experiment results, or load a shorter record or "
            "validation record")
    return text


def loads(text: str | bytes) -> dict:
    """Parse and validate session text (strict JSON; deep nesting and huge numbers refused)."""
    if len(text) > MAX_BYTES:
        raise SessionError(f"a session file of {len(text)} bytes is over the {MAX_BYTES} byte limit")
    return validate(parse_json(text, what="the session", error=SessionError))


def read(path: str | os.PathLike) -> dict:
    """Read and validate the session file ``path`` (regular files only, at most :data:`MAX_BYTES`)."""
    path = Path(path)
    doc = read_json(path, what=f"session file {path}", max_bytes=MAX_BYTES, error=SessionError)
    try:
        return validate(doc)
    except SessionError as e:
        raise SessionError(f"{path.name}: {e}") from None


# -- the folder and its files ------------------------------------------------------------------
def _folder_error(e: OSError, folder: Path, consequence: str = "") -> SessionError:
    """A one-line message for an OSError in the sessions folder that names it and the cause.

    ``consequence`` (e.g. ``"; nothing was saved"``) is put between the cause and the fix.
    """
    why = e.strerror or str(e) or type(e).__name__
    if e.errno in (errno.EROFS, errno.EACCES, errno.EPERM):
        return SessionError(f"sessions folder {folder} is read-only ({why}){consequence}: choose "
                            "another with --sessions-dir")
    if e.errno in (errno.ENOSPC, getattr(errno, "EDQUOT", errno.ENOSPC)):
        return SessionError(f"sessions folder {folder} is full ({why}){consequence}: free some space "
                            "and save again, or choose another folder with --sessions-dir")
    return SessionError(f"sessions folder {folder} cannot be written ({why}){consequence}: choose "
                        "another with --sessions-dir")


def _usable_folder(folder: Path) -> Path:
    """``folder``, created if missing, after a test write: a folder that is a file, cannot be
    created or cannot be written is refused now, with its name, not at the first save."""
    try:
        if os.path.exists(folder) and not os.path.isdir(folder):  # a link to a folder is fine
            raise SessionError(f"sessions folder {folder} is a file, not a folder: choose another "
                               "with --sessions-dir")
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except (FileExistsError, NotADirectoryError):  # a dangling link, or a file in the path
            raise SessionError(f"sessions folder {folder} cannot be created: it or a folder above "
                               "it is a file or a broken link: choose another with --sessions-dir") from None
        except OSError as e:
            raise _folder_error(e, folder, ", so it cannot be created") from None
        fd, probe = tempfile.mkstemp(dir=folder, prefix=f".pihyst-probe.{os.getpid()}.", suffix=".tmp")
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise _folder_error(e, folder) from None
    except ValueError as e:  # a NUL character in the path
        if isinstance(e, SessionError):
            raise
        raise SessionError(f"sessions folder {folder!r} is not a usable path ({e}): choose another "
                           "with --sessions-dir") from None
    return folder


def _version(path: Path) -> tuple | None:
    """What identifies the file at ``path`` now (None when there is none): its type, device,
    inode, size and modification time. Saves replace the file (new inode) and give it a
    modification time later than the one it replaced, so no two versions of a session look alike."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return None
    return (stat.S_IFMT(st.st_mode), st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


def _kind(mode: int) -> str:
    return {stat.S_IFLNK: "a symbolic link", stat.S_IFDIR: "a folder", stat.S_IFIFO: "a named pipe",
            stat.S_IFCHR: "a device", stat.S_IFBLK: "a device", stat.S_IFSOCK: "a socket"}.get(
                mode, "not a regular file")


@contextlib.contextmanager
def _locked(folder: Path) -> Iterator[None]:
    """Hold the check-and-write lock of ``folder``: this process's lock, then an OS lock on the
    folder itself (``flock``), which other processes saving there take too."""
    with _WRITE_LOCK:
        if fcntl is None:  # pragma: no cover - Windows: this process only
            yield
            return
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | getattr(os, "O_CLOEXEC", 0))
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            yield
        finally:
            os.close(fd)  # releases the lock


_WRITING_LOCK = threading.Lock()


def _write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so a crash leaves the old file or the new one, never a mix.

    The temporary file beside it is named with this process's id (``.<name>.<pid>.<8>.tmp``) so
    that the next start can tell a killed write's leftover from a write in progress
    (:func:`clean_temporary`); it gets the permissions the user's umask gives new files.
    """
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp")
    with _WRITING_LOCK:
        _WRITING.add(tmp)
    try:
        with os.fdopen(fd, "wb") as f:
            os.fchmod(f.fileno(), 0o666 & ~_UMASK)  # mkstemp's 0600 would hide it from the group
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    finally:
        with _WRITING_LOCK:
            _WRITING.discard(tmp)


def _alive(pid: int) -> bool:
    """Whether a process ``pid`` exists (True when that cannot be told: the age rule decides)."""
    if os.name == "nt":  # os.kill(pid, 0) would send CTRL_C_EVENT there
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (OverflowError, ValueError):
        return False
    except OSError:  # EPERM: it exists, as another user
        return True
    return True


def clean_temporary(folder: str | os.PathLike, *, older_than_s: float = 60.0) -> list[Path]:
    """Delete the temporary files killed writes left in ``folder`` (not in its subfolders).

    Only regular files named as this module's writes name them (``.<name>.json.<pid>.<8
    characters>.tmp``, and the test files of ``.pihyst-probe.<pid>.<8>.tmp``): removed when the
    process ``pid`` no longer exists, or is this one and is not writing that file now, whatever
    their age; when ``pid`` is another live process (another workbench on this folder, or a
    reused pid) only once last modified more than ``older_than_s`` seconds ago. Files named as
    :func:`pihyst.files.modelfile.write_atomic` names them (``.<name>.json.<8 characters>.tmp``, older
    workbenches) keep that age rule alone. Returns the deleted paths.
    """
    folder = Path(folder)
    removed = []
    now = time.time()
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        m = _TMP_PID.fullmatch(entry.name) or _PROBE.fullmatch(entry.name)
        if m is None and not _TMP.fullmatch(entry.name):
            continue
        try:
            st = entry.stat(follow_symlinks=False)
            if not stat.S_ISREG(st.st_mode):
                continue
            old = now - st.st_mtime > older_than_s
            if m is not None:
                pid = int(m.group(1))
                if pid == os.getpid():
                    with _WRITING_LOCK:
                        stale = entry.path not in _WRITING
                else:
                    stale = old or not _alive(pid)
            else:
                stale = old
            if stale:
                os.unlink(entry.path)
                removed.append(Path(entry.path))
        except OSError:
            continue
    return removed


@dataclass(frozen=True)
class Autosave:
    """One autosave file: the session it is of, the tab and server run that wrote it, when."""

    path: Path
    name: str
    tab: str
    run: str | None  # None for autosaves of workbenches before run ids
    mtime: float

    @property
    def when(self) -> str:
        return time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(self.mtime))


class SessionStore:
    """Named sessions in a folder, with read-only example sessions beside it.

    Parameters
    ----------
    folder : where sessions are saved (created if missing).
    examples : folder of shipped example sessions, listed and loadable but never written
        unless it is ``folder`` itself.

    Raises
    ------
    SessionError
        ``folder`` is a file, cannot be created, or cannot be written (read-only, full); the
        message names it and the cause.

    Notes
    -----
    Several tabs (and several workbench processes) may save into one folder. A tab passes its
    own ``seen`` dictionary to :meth:`load` and :meth:`save`: the version of each session file as
    the tab last loaded or saved it (start it from :meth:`versions`). A save whose file changed
    since, or was created meanwhile, is refused (:class:`SessionConflict`), under a lock held
    across the check and the write, so that no save reported as done is silently replaced.
    """

    def __init__(self, folder: str | os.PathLike, examples: str | os.PathLike | None = None):
        self.folder = _usable_folder(Path(folder))
        self.examples = Path(examples) if examples is not None else None
        #: This server run's id in the autosave names: tab ids restart at 0 with every run, and
        #: a new run must not overwrite the autosaves of the one before (after a crash, the only
        #: copy of unsaved work).
        self.run_id = f"{time.strftime('%Y%m%dT%H%M%S')}-{os.getpid()}-{secrets.token_hex(3)}"

    def _path(self, name: str) -> Path:
        return self.folder / f"{check_name(name)}.json"

    def names(self) -> list[str]:
        """Sorted names of every loadable session (saved and examples)."""
        found = {p.stem for p in self.folder.glob("*.json")}
        if self.examples is not None and self.examples.is_dir():
            found |= {p.stem for p in self.examples.glob("*.json")}
        return sorted(n for n in found if _NAME.fullmatch(n) and ".." not in n)

    def example_names(self) -> list[str]:
        """Names of the shipped example sessions (read-only)."""
        if self.examples is None or not self.examples.is_dir():
            return []
        return sorted(p.stem for p in self.examples.glob("*.json"))

    def versions(self) -> dict[str, tuple]:
        """The version of every session file in the folder now: what a new tab knows exists
        (saving over one of these by name is the user's choice; one created later is not)."""
        out = {}
        for p in self.folder.glob("*.json"):
            if _NAME.fullmatch(p.stem) and ".." not in p.stem:
                with contextlib.suppress(OSError):
                    v = _version(p)
                    if v is not None:
                        out[p.stem] = v
        return out

    def save(self, name: str, doc: dict, *, seen: dict | None = None) -> Path:
        """Validate and write atomically under ``name``; returns the path.

        The example sessions are read-only: saving under one of their names is refused with a
        message asking for another name. With ``seen`` (a tab's versions, see the class notes),
        a file that changed since the tab last loaded or saved it, or that was created after the
        tab started, is not overwritten: :class:`SessionConflict` says who saved it when, and
        ``seen`` is updated with the version written.

        Raises
        ------
        SessionError
            A bad name or document, an example's name, a path that is not a regular file, or a
            folder that is read-only or full (nothing was written).
        SessionConflict
            Another tab or program saved ``name`` meanwhile (nothing was written).
        """
        path = self._path(name)
        if name in self.example_names():
            raise SessionError(
                f"{name!r} is a shipped example session and is read-only; save under another name"
            )
        data = dumps({**doc, "name": name}).encode()
        try:
            with _locked(self.folder):
                current = _version(path)
                if current is not None and current[0] != stat.S_IFREG:
                    raise SessionError(f"{path} is {_kind(current[0])}, not a session file; nothing was "
                                       "saved: save under another name")
                if seen is not None and current is not None and seen.get(name) != current:
                    at = time.strftime("%H:%M:%S", time.localtime(current[4] / 1e9))
                    raise SessionConflict(
                        f"session {name!r} was saved by another tab at {at}, after this tab loaded or "
                        "saved it; nothing was saved: save under another name, or load it again")
                _write(path, data)
                with contextlib.suppress(OSError):  # a time no earlier version had (coarse clocks)
                    ns = max(time.time_ns(), current[4] + 1 if current else 0)
                    os.utime(path, ns=(ns, ns))
                if seen is not None:
                    seen[name] = _version(path)
        except OSError as e:
            raise _folder_error(e, self.folder, "; nothing was saved") from None
        return path

    def load(self, name: str, *, seen: dict | None = None) -> dict:
        """Read and validate the session ``name`` (saved ones shadow examples); with ``seen``,
        record the version read (see :meth:`save`)."""
        path = self._path(name)
        if not path.exists() and self.examples is not None:
            path = self.examples / path.name
        if not os.path.lexists(path):
            raise SessionError(f"no session named {name!r}; known: {', '.join(self.names()) or 'none'}")
        if seen is None or path.parent != self.folder:
            return read(path)
        seen.pop(name, None)
        for _ in range(3):  # the version around the read is the version read (saves replace files)
            before = _version(path)
            doc = read(path)
            if _version(path) == before:
                seen[name] = before
                break
        return doc

    # -- autosaves ---------------------------------------------------------------------------
    @property
    def autosave_folder(self) -> Path:
        """Where tabs autosave (``autosave/`` inside the sessions folder; ignored by git)."""
        return self.folder / "autosave"

    def autosave(self, name: str, tab: str, doc: dict) -> Path:
        """Write a tab's autosave of session ``name``: one file per server run and tab
        (``<name>.<tab>.<run id>.json``), never a saved session.

        Autosaves are not listed by :meth:`names`. After each, the older autosaves of ``name``
        beyond the newest :data:`KEEP_AUTOSAVES` (and any beyond :data:`MAX_AUTOSAVES` in all)
        are deleted, and an autosave that would leave less free space than an explicit save of
        it needs (:data:`AUTOSAVE_RESERVE_BYTES` besides) is not written.

        Raises
        ------
        SessionError
            A bad name or document, too little free space, or a folder that cannot be written.
        """
        check_name(name)
        if not isinstance(tab, str) or not _TAB.fullmatch(tab):
            raise SessionError(f"autosave tab label {tab!r:.60} is not allowed: use 1-32 letters, digits, "
                               "'_' or '-', starting with a letter")
        data = dumps({**doc, "name": name}).encode()
        folder = self.autosave_folder
        try:
            folder.mkdir(parents=True, exist_ok=True)
            free = shutil.disk_usage(folder).free
            if free - len(data) < len(data) + AUTOSAVE_RESERVE_BYTES:
                raise SessionError(
                    f"not autosaved: {folder} has {free / 2**20:.0f} MB free, which an explicit save "
                    "of this session needs; save it under a name, or free some space")
            path = folder / f"{name}.{tab}.{self.run_id}.json"
            _write(path, data)
        except OSError as e:
            raise _folder_error(e, self.folder, "; not autosaved") from None
        self.prune_autosaves(name, keep=path)
        return path

    def autosaves(self) -> list[Autosave]:
        """Every autosave in the folder, newest first."""
        out = []
        try:
            entries = list(os.scandir(self.autosave_folder))
        except OSError:
            return out
        for entry in entries:
            m = _AUTOSAVE.fullmatch(entry.name)
            if m is None or ".." in m["name"]:
                continue
            try:
                st = entry.stat(follow_symlinks=False)
            except OSError:
                continue
            if stat.S_ISREG(st.st_mode):
                out.append(Autosave(Path(entry.path), m["name"], m["tab"], m["run"], st.st_mtime))
        out.sort(key=lambda a: (a.mtime, a.path.name), reverse=True)
        return out

    def prune_autosaves(self, name: str, *, keep: Path | None = None) -> list[Path]:
        """Delete the autosaves of ``name`` older than its newest :data:`KEEP_AUTOSAVES`, and the
        oldest of all beyond :data:`MAX_AUTOSAVES` (never ``keep``); returns the deleted paths."""
        every = self.autosaves()
        mine = [a for a in every if a.name == name]
        drop = {a.path for a in mine[KEEP_AUTOSAVES:]} | {a.path for a in every[MAX_AUTOSAVES:]}
        drop.discard(keep)
        removed = []
        for p in sorted(drop):
            with contextlib.suppress(OSError):
                p.unlink()
                removed.append(p)
        return removed

    def load_autosave(self, autosave: Autosave) -> dict:
        """Read and validate an autosave listed by :meth:`autosaves`."""
        if autosave.path.parent != self.autosave_folder or not _AUTOSAVE.fullmatch(autosave.path.name):
            raise SessionError(f"{autosave.path} is not an autosave of this sessions folder")
        return read(autosave.path)

    def clean_temporary(self, *, older_than_s: float = 60.0) -> list[Path]:
        """Delete leftover temporary files of killed writes in the folder and its autosaves."""
        return (clean_temporary(self.folder, older_than_s=older_than_s)
                + clean_temporary(self.autosave_folder, older_than_s=older_than_s))
