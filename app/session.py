"""Workbench sessions: a JSON schema with a version, safe names, atomic writes.

A session is everything a tab needs to come back as it was: the model (a pihyst model-file
document, validated through :mod:`pihyst.modelfile`), the operator structure, the excitation,
the actuator settings, the loaded data, and the results of the experiments run so far. Every
field is checked at load against one schema (:mod:`app.session_schema`), so a session opens
fully or is refused with the path of the bad field; files are read through :mod:`pihyst.io`
(regular files only, size capped, strict JSON with nesting and number limits).

Size: a data record has at most :data:`pihyst.data.MAX_SAMPLES` (4,000,000) rows, stored as
base64 float64 (10.7 characters a sample), so its two columns take at most
4e6 x 2 x 8 x 4/3 = 85.3 MB; :data:`MAX_BYTES` (120 MB) leaves 34.7 MB for the model, the
fits and the experiments. :func:`dumps` refuses a document over the limit, so every session
written can be read back.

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
                     "data": "..."}, "z": (the same)},
     "fit": null | {...},
     "experiments": [{"name", "status", "spec", "table", ...}, ...]}
"""

from __future__ import annotations

import copy
import json
import math
import os
import re
import stat
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from pihyst.errors import SessionError
from pihyst.io import parse_json, read_bytes
from pihyst.modelfile import write_atomic

from . import session_schema
from .session_schema import SPACINGS, WAVEFORMS, encode_array

FORMAT = "pihyst-workbench-session"
VERSION = 1
MAX_BYTES = 120_000_000
COMPACT_ABOVE = 1000  # data columns longer than this are written as base64 float64
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
# write_atomic's temporary files: ".<file name>.<8 mkstemp characters>.tmp"
_TMP = re.compile(r"\.[A-Za-z0-9][A-Za-z0-9_.-]{0,200}\.json\.[A-Za-z0-9_]{8}\.tmp")

__all__ = ["FORMAT", "MAX_BYTES", "SPACINGS", "VERSION", "WAVEFORMS", "SessionError", "SessionStore",
           "check_name", "dumps", "json_ready", "loads", "stamp", "validate"]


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
    data = doc.get("data")
    if not isinstance(data, dict):
        return copy.deepcopy(doc)
    rest = {k: v for k, v in doc.items() if k != "data"}
    out = copy.deepcopy(rest)
    out["data"] = {k: (v if k in ("x", "z") else copy.deepcopy(v)) for k, v in data.items()}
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
    data = out.get("data")
    if data:
        for k in ("x", "z"):
            a = data[k]
            data[k] = encode_array(a) if a.size > COMPACT_ABOVE else a.tolist()
    text = json.dumps(json_ready(out), indent=1, allow_nan=False) + "\n"
    if len(text) > MAX_BYTES:  # the text is ASCII (json.dumps escapes the rest)
        raise SessionError(
            f"this session would be {len(text) / 1e6:.1f} MB, over the {MAX_BYTES / 1e6:.0f} MB limit "
            "of session files: delete some experiment results or load a shorter record")
    return text


def loads(text: str | bytes) -> dict:
    """Parse and validate session text (strict JSON; deep nesting and huge numbers refused)."""
    if len(text) > MAX_BYTES:
        raise SessionError(f"a session file of {len(text)} bytes is over the {MAX_BYTES} byte limit")
    return validate(parse_json(text, what="the session", error=SessionError))


def read(path: str | os.PathLike) -> dict:
    """Read and validate the session file ``path`` (regular files only, at most :data:`MAX_BYTES`)."""
    path = Path(path)
    raw = read_bytes(path, what=f"session file {path}", max_bytes=MAX_BYTES, error=SessionError)
    try:
        return loads(raw)
    except SessionError as e:
        raise SessionError(f"{path.name}: {e}") from None


def clean_temporary(folder: str | os.PathLike, *, older_than_s: float = 60.0) -> list[Path]:
    """Delete the temporary files killed writes left in ``folder`` (not in its subfolders).

    Only regular files named as :func:`pihyst.modelfile.write_atomic` names them for a session
    (``.<name>.json.<8 characters>.tmp``) and last modified more than ``older_than_s`` seconds
    ago (a write in progress is never touched). Returns the deleted paths.
    """
    folder = Path(folder)
    removed = []
    now = time.time()
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        if not _TMP.fullmatch(entry.name):
            continue
        try:
            st = entry.stat(follow_symlinks=False)
            if stat.S_ISREG(st.st_mode) and now - st.st_mtime > older_than_s:
                os.unlink(entry.path)
                removed.append(Path(entry.path))
        except OSError:
            continue
    return removed


class SessionStore:
    """Named sessions in a folder, with read-only example sessions beside it.

    Parameters
    ----------
    folder : where sessions are saved (created if missing).
    examples : folder of shipped example sessions, listed and loadable but never written
        unless it is ``folder`` itself.
    """

    def __init__(self, folder: str | os.PathLike, examples: str | os.PathLike | None = None):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.examples = Path(examples) if examples is not None else None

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

    def save(self, name: str, doc: dict) -> Path:
        """Validate and write atomically under ``name``; returns the path.

        The example sessions are read-only: saving under one of their names is refused with a
        message asking for another name.
        """
        path = self._path(name)
        if name in self.example_names():
            raise SessionError(
                f"{name!r} is a shipped example session and is read-only; save under another name"
            )
        write_atomic(path, dumps({**doc, "name": name}))
        return path

    @property
    def autosave_folder(self) -> Path:
        """Where tabs autosave (``autosave/`` inside the sessions folder; ignored by git)."""
        return self.folder / "autosave"

    def autosave(self, name: str, tab: str, doc: dict) -> Path:
        """Write a tab's autosave of session ``name``: one file per tab, never a saved session.

        Autosaves are not listed by :meth:`names`; two tabs editing one session name write
        two files.
        """
        self.autosave_folder.mkdir(parents=True, exist_ok=True)
        path = self.autosave_folder / f"{check_name(name)}.{check_name(tab)}.json"
        write_atomic(path, dumps({**doc, "name": name}))
        return path

    def load(self, name: str) -> dict:
        """Read and validate the session ``name`` (saved ones shadow examples)."""
        path = self._path(name)
        if not path.exists() and self.examples is not None:
            path = self.examples / path.name
        if not os.path.lexists(path):
            raise SessionError(f"no session named {name!r}; known: {', '.join(self.names()) or 'none'}")
        return read(path)

    def clean_temporary(self, *, older_than_s: float = 60.0) -> list[Path]:
        """Delete leftover temporary files of killed writes in the folder and its autosaves."""
        return (clean_temporary(self.folder, older_than_s=older_than_s)
                + clean_temporary(self.autosave_folder, older_than_s=older_than_s))
