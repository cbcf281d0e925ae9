"""Model files: plain, human-readable JSON with a format name and a version.

Minimal shape (every kind adds its own keys beside these)::

    {"format": "pihyst-model", "version": 1, "kind": "modified-pi",
     "play": {"r": [...], "w": [...], "y0": [...]},
     "saturation": {"d": [...], "w": [...]},
     "dt": 0.001, "units": {"input": "um", "output": "um"},
     "offset": {"input": 0.0, "output": 0.0}}

``units`` and ``offset`` name the input and output of the file's own kind: for
``inverse-modified-pi`` the input is the desired actuator output z. Other modules add
kinds with :func:`register_kind`; loading validates everything and raises
:class:`~pihyst.errors.ModelFileError` with a message that says what to fix.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .errors import ModelFileError, PihystError

FORMAT = "pihyst-model"
VERSION = 1
MAX_FILE_BYTES = 10_000_000

_ENCODERS: dict[str, Callable[[Any], dict]] = {}
_DECODERS: dict[str, Callable[[dict], Any]] = {}
_CLASSES: dict[type, str] = {}


def register_kind(kind: str, cls: type, encode: Callable[[Any], dict], decode: Callable[[dict], Any]):
    """Teach the model-file format a new ``kind``.

    ``encode(model)`` returns the kind's keys (merged over :func:`common_fields`);
    ``decode(doc)`` builds the model from a validated document (use :func:`numbers`,
    :func:`common_kwargs` and friends to read it).
    """
    _ENCODERS[kind] = encode
    _DECODERS[kind] = decode
    _CLASSES[cls] = kind


def kinds() -> list[str]:
    """The model kinds this pihyst can read and write."""
    _load_plugins()
    return sorted(_DECODERS)


def common_fields(model) -> dict:
    """The keys every kind shares: format, version, kind, play, saturation, dt, units, offset."""
    inverse_like = model.kind.startswith("inverse")
    offset_in, offset_out = (
        (model.z_offset, model.x_offset) if inverse_like else (model.x_offset, model.z_offset)
    )
    return {
        "format": FORMAT,
        "version": VERSION,
        "kind": model.kind,
        "play": {"r": model.r.tolist(), "w": model.w.tolist(), "y0": model.y0.tolist()},
        "saturation": {"d": model.d.tolist(), "w": model.ws.tolist()},
        "dt": model.dt,
        "units": {"input": model.input_unit, "output": model.output_unit},
        "offset": {"input": offset_in, "output": offset_out},
    }


def common_kwargs(doc: dict) -> dict:
    """Constructor keywords shared by every kind, read from a document."""
    play = section(doc, "play")
    sat = section(doc, "saturation")
    units = doc.get("units", {"input": "um", "output": "um"})
    if not isinstance(units, dict) or not all(
        isinstance(units.get(k, ""), str) for k in ("input", "output")
    ):
        raise ModelFileError('"units" must be {"input": "...", "output": "..."}')
    offset = doc.get("offset", {"input": 0.0, "output": 0.0})
    if not isinstance(offset, dict):
        raise ModelFileError('"offset" must be {"input": number, "output": number}')
    off_in = number(offset, "input", default=0.0, where="offset")
    off_out = number(offset, "output", default=0.0, where="offset")
    inverse_like = str(doc.get("kind", "")).startswith("inverse")
    x_off, z_off = (off_out, off_in) if inverse_like else (off_in, off_out)
    return dict(
        r=numbers(play, "r", where="play"),
        w=numbers(play, "w", where="play"),
        y0=numbers(play, "y0", where="play") if "y0" in play else None,
        d=numbers(sat, "d", where="saturation"),
        ws=numbers(sat, "w", where="saturation"),
        dt=number(doc, "dt", default=1e-3),
        x_offset=x_off,
        z_offset=z_off,
        input_unit=units.get("input", "um"),
        output_unit=units.get("output", "um"),
    )


def section(doc: dict, key: str) -> dict:
    """A required object-valued key of a document."""
    v = doc.get(key)
    if not isinstance(v, dict):
        raise ModelFileError(f'the model file needs a "{key}" object; got {_short(v)}')
    return v


def numbers(obj: dict, key: str, *, where: str = "") -> list[float]:
    """A required list of finite numbers."""
    label = f'"{where}.{key}"' if where else f'"{key}"'
    v = obj.get(key)
    if not isinstance(v, list) or not v:
        raise ModelFileError(f"{label} must be a non-empty list of numbers; got {_short(v)}")
    out = []
    for i, e in enumerate(v):
        if isinstance(e, bool) or not isinstance(e, (int, float)):
            raise ModelFileError(f"{label}[{i}] must be a number; got {_short(e)}")
        if not math.isfinite(e):
            raise ModelFileError(f"{label}[{i}] must be finite; got {e}")
        out.append(float(e))
    return out


def number(obj: dict, key: str, *, default: float | None = None, where: str = "") -> float:
    """A finite number, or ``default`` when the key is absent."""
    label = f'"{where}.{key}"' if where else f'"{key}"'
    if key not in obj:
        if default is None:
            raise ModelFileError(f"the model file needs {label}")
        return default
    e = obj[key]
    if isinstance(e, bool) or not isinstance(e, (int, float)) or not math.isfinite(e):
        raise ModelFileError(f"{label} must be a finite number; got {_short(e)}")
    return float(e)


def _short(v) -> str:
    s = json.dumps(v) if not isinstance(v, float) else repr(v)
    return s if len(s) <= 60 else s[:57] + "..."


def _load_plugins() -> None:
    # Kinds defined outside this module register themselves on import.
    import importlib

    for name in ("pihyst.model", "pihyst.rate", "pihyst.singular"):
        try:
            importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name != name:
                raise


def model_to_dict(model) -> dict:
    """The model-file document of a model."""
    _load_plugins()
    kind = _CLASSES.get(type(model))
    if kind is None:
        raise ModelFileError(f"cannot write a {type(model).__name__} as a model file")
    return _ENCODERS[kind](model)


def model_from_dict(doc: Any):
    """Validate a model-file document and build its model."""
    if not isinstance(doc, dict):
        raise ModelFileError(f"a model file must hold a JSON object; got {type(doc).__name__}")
    if doc.get("format") != FORMAT:
        raise ModelFileError(
            f'not a pihyst model file: "format" must be "{FORMAT}"; got {_short(doc.get("format"))}'
        )
    version = doc.get("version")
    if isinstance(version, bool) or not isinstance(version, int):
        raise ModelFileError(f'"version" must be an integer; got {_short(version)}')
    if version > VERSION:
        raise ModelFileError(
            f"this model file has version {version}, written by a newer pihyst; this pihyst reads "
            f"version {VERSION}: upgrade pihyst to load it"
        )
    if version < 1:
        raise ModelFileError(f"unknown model-file version {version}; expected {VERSION}")
    _load_plugins()
    kind = doc.get("kind")
    if kind not in _DECODERS:
        raise ModelFileError(f'unknown model "kind" {_short(kind)}; known kinds: {", ".join(kinds())}')
    try:
        return _DECODERS[kind](doc)
    except ModelFileError:
        raise
    except PihystError as e:
        raise ModelFileError(f"invalid {kind} model: {e}") from None


def dumps(model) -> str:
    """The model file as text (indented JSON)."""
    return json.dumps(model_to_dict(model), indent=2) + "\n"


def loads(text: str | bytes):
    """Build a model from model-file text."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise ModelFileError(
            f"not valid JSON (line {e.lineno}, column {e.colno}): {e.msg}"
        ) from None
    except UnicodeDecodeError:
        raise ModelFileError("not a text file (it is not valid UTF-8)") from None
    return model_from_dict(doc)


def save(model, path: str | os.PathLike) -> Path:
    """Write a model file atomically (temporary file in the same folder, then rename)."""
    return write_atomic(path, dumps(model))


def write_atomic(path: str | os.PathLike, text: str | bytes) -> Path:
    """Write ``text`` to ``path`` so a crash leaves either the old file or the new one."""
    path = Path(path)
    data = text.encode() if isinstance(text, str) else text
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o644)  # mkstemp creates 0600, which would hide the file from other users
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load(path: str | os.PathLike):
    """Read and validate a model file; returns a callable model with ``.inverse()``."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ModelFileError(f"{path}: {size} bytes is too large for a model file")
        text = path.read_bytes()
    except OSError as e:
        raise ModelFileError(f"cannot read model file {path}: {e.strerror}") from None
    try:
        return loads(text)
    except ModelFileError as e:
        raise ModelFileError(f"{path}: {e}") from None


def _register_builtin() -> None:
    from .model import InverseModifiedPI, ModifiedPI

    register_kind("modified-pi", ModifiedPI, common_fields, lambda doc: ModifiedPI(**common_kwargs(doc)))

    def encode_inverse(m):
        return {**common_fields(m), "forced": m.forced}

    def decode_inverse(doc):
        forced = doc.get("forced", False)
        if not isinstance(forced, bool):
            raise ModelFileError(f'"forced" must be true or false; got {_short(forced)}')
        return InverseModifiedPI(**common_kwargs(doc), forced=forced)

    register_kind("inverse-modified-pi", InverseModifiedPI, encode_inverse, decode_inverse)
