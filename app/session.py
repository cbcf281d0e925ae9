"""Workbench sessions: a JSON schema with a version, safe names, atomic writes.

A session is everything a tab needs to come back as it was: the model (a pihyst model-file
document, kept opaque here and validated by the workbench through ``pihyst``), the operator
structure, the excitation, the actuator settings, the loaded data, and the results of the
experiments run so far. This module knows nothing of ``pihyst``; it checks the shape of the
document, names and files.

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
                     "lag", "x_offset", "mode", "x": [...], "z": [...]},
     "fit": null | {...},
     "experiments": [{"name", "status", "spec", "table", ...}, ...]}
"""

from __future__ import annotations

import copy
import json
import math
import os
import re
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from pihyst.errors import SessionError
from pihyst.modelfile import write_atomic

FORMAT = "pihyst-workbench-session"
VERSION = 1
MAX_BYTES = 50_000_000
WAVEFORMS = ("sine", "triangle", "sawtooth")
SPACINGS = ("uniform", "importance")
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


def check_name(name: str) -> str:
    """A session name, checked so it cannot leave the sessions folder.

    Letters, digits, ``_``, ``-`` and ``.``; starting with a letter or digit; at most 64
    characters; no ``..``.
    """
    if not isinstance(name, str) or not _NAME.fullmatch(name) or ".." in name:
        raise SessionError(
            f"session name {name!r} is not allowed: use 1-64 letters, digits, '_', '-' or '.', "
            "starting with a letter or digit (no folders, no '..')"
        )
    return name


def _finite(where: str, v: Any, *, positive: bool = False, minimum: float | None = None) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise SessionError(f"{where} must be a finite number; got {v!r}")
    if positive and not v > 0:
        raise SessionError(f"{where} must be positive; got {v!r}")
    if minimum is not None and v < minimum:
        raise SessionError(f"{where} must be at least {minimum}; got {v!r}")
    return float(v)


def _integer(where: str, v: Any, *, minimum: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
        raise SessionError(f"{where} must be an integer >= {minimum}; got {v!r}")
    return v


def _obj(where: str, v: Any) -> dict:
    if not isinstance(v, dict):
        raise SessionError(f"{where} must be a JSON object; got {type(v).__name__}")
    return v


def validate(doc: Any) -> dict:
    """Check a session document's shape and return a normalised deep copy.

    Raises
    ------
    SessionError
        For a document that is not a session, has a version newer than this workbench
        reads, or holds a malformed field (the message names it).
    """
    doc = _obj("a session", doc)
    if doc.get("format") != FORMAT:
        raise SessionError(
            f'not a workbench session: "format" must be "{FORMAT}"; got {doc.get("format")!r}'
        )
    version = doc.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise SessionError(f'"version" must be a positive integer; got {version!r}')
    if version > VERSION:
        raise SessionError(
            f"this session has version {version}, written by a newer workbench; this one reads "
            f"version {VERSION}: upgrade pihyst to open it"
        )
    out = copy.deepcopy(doc)
    check_name(out.get("name", ""))
    if not isinstance(out.get("description", ""), str):
        raise SessionError('"description" must be text')
    _obj('"model"', out.get("model"))
    st = _obj('"structure"', out.get("structure"))
    _integer('"structure.n_play"', st.get("n_play"), minimum=1)
    _integer('"structure.n_deadzone"', st.get("n_deadzone"), minimum=1)
    if st.get("spacing") not in SPACINGS:
        raise SessionError(f'"structure.spacing" must be one of {SPACINGS}; got {st.get("spacing")!r}')
    _finite('"mapping_c"', out.get("mapping_c"), positive=True)
    ex = _obj('"excitation"', out.get("excitation"))
    if ex.get("waveform") not in WAVEFORMS:
        raise SessionError(f'"excitation.waveform" must be one of {WAVEFORMS}; got {ex.get("waveform")!r}')
    _finite('"excitation.amplitude"', ex.get("amplitude"), positive=True)
    _finite('"excitation.offset"', ex.get("offset"))
    _finite('"excitation.frequency_hz"', ex.get("frequency_hz"), positive=True)
    _integer('"excitation.cycles"', ex.get("cycles"), minimum=1)
    act = _obj('"actuator"', out.get("actuator"))
    _finite('"actuator.load_kg"', act.get("load_kg"), minimum=0.0)
    _finite('"actuator.noise_um"', act.get("noise_um"), minimum=0.0)
    data = out.get("data")
    if data is not None:
        data = _obj('"data"', data)
        for key in ("x", "z"):
            col = data.get(key)
            if not isinstance(col, list) or len(col) < 2:
                raise SessionError(f'"data.{key}" must be a list of at least 2 numbers')
            for i, v in enumerate(col):
                _finite(f'"data.{key}[{i}]"', v)
        if len(data["x"]) != len(data["z"]):
            raise SessionError(
                f'"data.x" and "data.z" must have the same length; got {len(data["x"])} and '
                f'{len(data["z"])}'
            )
        _finite('"data.dt"', data.get("dt"), positive=True)
        _integer('"data.skip"', data.get("skip", 0), minimum=0)
    if out.get("fit") is not None:
        _obj('"fit"', out["fit"])
    exps = out.get("experiments", [])
    if not isinstance(exps, list) or not all(isinstance(e, dict) for e in exps):
        raise SessionError('"experiments" must be a list of objects')
    out["experiments"] = exps
    return out


def json_ready(obj):
    """A JSON-ready copy: numpy arrays and scalars to lists and numbers, NaN and infinities to
    ``None`` (session files are strict JSON)."""
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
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
    """Session text (validated first, so a bad document is never written)."""
    return json.dumps(validate(stamp(doc)), indent=1, allow_nan=False) + "\n"


def loads(text: str | bytes) -> dict:
    """Parse and validate session text."""
    if len(text) > MAX_BYTES:
        raise SessionError(f"a session file of {len(text)} bytes is over the {MAX_BYTES} byte limit")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise SessionError(f"not valid JSON (line {e.lineno}, column {e.colno}): {e.msg}") from None
    except UnicodeDecodeError:
        raise SessionError("not a text file (it is not valid UTF-8)") from None
    return validate(doc)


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
        if not path.exists():
            raise SessionError(f"no session named {name!r}; known: {', '.join(self.names()) or 'none'}")
        try:
            return loads(path.read_bytes())
        except SessionError as e:
            raise SessionError(f"{path.name}: {e}") from None
