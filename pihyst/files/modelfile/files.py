"""Reading and writing model files: validated documents, text, and atomic writes."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from ...errors import ModelFileError, PihystError
from ...model._tare import TaredModel, untared, with_tare
from .._outputs import write_output
from .._safe_read import parse_json, read_json
from .codecs import KINDS
from .format import FORMAT, VERSION, read_tare, short

MAX_FILE_BYTES = 10_000_000

_KIND_OF_CLASS = {codec.cls: kind for kind, codec in KINDS.items()}


def kinds() -> list[str]:
    """The model kinds this pihyst can read and write."""
    return sorted(KINDS)


def model_to_dict(model) -> dict:
    """The model-file document of a model (with its ``"tare"`` block when it has a tare)."""
    base = untared(model)
    kind = _KIND_OF_CLASS.get(type(base))
    if kind is None:
        raise ModelFileError(f"cannot write a {type(base).__name__} as a model file")
    doc = KINDS[kind].encode(base)
    if isinstance(model, TaredModel):
        doc["tare"] = model.tare.to_dict()
    return doc


def model_from_dict(doc: Any):
    """Validate a model-file document and build its model."""
    if not isinstance(doc, dict):
        raise ModelFileError(f"a model file must hold a JSON object; got {type(doc).__name__}")
    if doc.get("format") != FORMAT:
        raise ModelFileError(
            f'not a pihyst model file: "format" must be "{FORMAT}"; got {short(doc.get("format"))}'
        )
    version = doc.get("version")
    if isinstance(version, bool) or not isinstance(version, int):
        raise ModelFileError(f'"version" must be an integer; got {short(version)}')
    if version > VERSION:
        raise ModelFileError(
            f"this model file has version {version}, written by a newer pihyst; this pihyst reads "
            f"version {VERSION}: upgrade pihyst to load it"
        )
    if version < 1:
        raise ModelFileError(f"unknown model-file version {version}; expected {VERSION}")
    kind = doc.get("kind")
    if not isinstance(kind, str) or kind not in KINDS:
        raise ModelFileError(f'unknown model "kind" {short(kind)}; known kinds: {", ".join(kinds())}')
    try:
        return with_tare(KINDS[kind].decode(doc), read_tare(doc))
    except ModelFileError:
        raise
    except PihystError as e:
        raise ModelFileError(f"invalid {kind} model: {e}") from None


def dumps(model) -> str:
    """The model file as text (indented JSON).

    Raises
    ------
    ModelFileError
        The text would be over :data:`MAX_FILE_BYTES` (a model with hundreds of thousands
        of operators), which :func:`load` refuses: what is written can always be read back.
    """
    text = json.dumps(model_to_dict(model), indent=2) + "\n"
    if len(text) > MAX_FILE_BYTES:  # JSON text is ASCII: characters are bytes
        raise ModelFileError(
            f"this model's file would be {len(text)} bytes, over the {MAX_FILE_BYTES} byte limit "
            "of model files: use fewer operators"
        )
    return text


def loads(text: str | bytes):
    """Build a model from model-file text (strict JSON; deep nesting and huge numbers refused)."""
    if len(text) > MAX_FILE_BYTES:
        raise ModelFileError(f"{len(text)} bytes is too large for a model file (limit {MAX_FILE_BYTES})")
    return model_from_dict(parse_json(text, what="the model file", error=ModelFileError))


def save(model, path: str | os.PathLike) -> Path:
    """Write a model file atomically (temporary file in the same folder, then rename)."""
    return write_atomic(path, dumps(model))


def write_atomic(path: str | os.PathLike, text: str | bytes) -> Path:
    """Write ``text`` to ``path`` so a crash leaves either the old file or the new one.

    A new path is created with the user's usual permissions (umask); an existing regular file
    is replaced and keeps its permission bits. Anything else at ``path`` (a folder, a symbolic
    link, a device, a FIFO, a socket) is refused with :class:`pihyst.files._outputs.OutputError`
    rather than replaced, and so is text that cannot be encoded (a lone surrogate).
    """
    return write_output(path, text, force=True, option="path")


def load(path: str | os.PathLike):
    """Read and validate a model file; returns a callable model with ``.inverse()``."""
    path = Path(path)
    doc = read_json(path, what=f"model file {path}", max_bytes=MAX_FILE_BYTES, error=ModelFileError)
    try:
        return model_from_dict(doc)
    except ModelFileError as e:
        raise ModelFileError(f"{path}: {e}") from None
