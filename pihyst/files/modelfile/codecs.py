"""The codec of every model kind: how each model class is written to and read from a document.

:data:`KINDS` lists them explicitly, kind name -> ``(class, encode, decode)``:
``encode(model)`` returns the whole document (:func:`~pihyst.files.modelfile.format.common_fields`
plus the kind's own keys), ``decode(doc)`` builds the model from it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from ...errors import ModelFileError
from ...ill_conditioned._singularity_free import SingularityFreePI
from ...model._modified import InverseModifiedPI, ModifiedPI
from ...rate._model import InverseRateDependentPI, RateDependentPI
from .format import COMMON_KEYS, check_keys, common_fields, common_kwargs, number, numbers, section, short


class Codec(NamedTuple):
    """The class of a model kind and its document encoder and decoder."""

    cls: type
    encode: Callable[[Any], dict]
    decode: Callable[[dict], Any]


def _forced(doc: dict) -> bool:
    forced = doc.get("forced", False)
    if not isinstance(forced, bool):
        raise ModelFileError(f'"forced" must be true or false; got {short(forced)}')
    return forced


# -- modified PI (eq. 9) and its inverse (eq. 12-13) -------------------------------------------
def _decode_modified(doc: dict) -> ModifiedPI:
    check_keys(doc, COMMON_KEYS)
    return ModifiedPI(**common_kwargs(doc))


def _encode_inverse_modified(m: InverseModifiedPI) -> dict:
    return {**common_fields(m), "forced": m.forced}


def _decode_inverse_modified(doc: dict) -> InverseModifiedPI:
    check_keys(doc, COMMON_KEYS | {"forced"})
    return InverseModifiedPI(**common_kwargs(doc), forced=_forced(doc))


# -- rate-dependent modified PI (eq. 17-19) and its inverse (eq. 20-21) --------------------------
def _rate_section(m: RateDependentPI) -> dict:
    return {"c": m.c.tolist(), "v_max": m.v_max if np.isfinite(m.v_max) else None}


def _read_rate(doc: dict) -> dict:
    rate = section(doc, "rate")
    check_keys(rate, {"c", "v_max"}, where="rate")
    if rate.get("v_max") is None:
        v_max = math.inf
    else:
        v_max = number(rate, "v_max", where="rate")
    return {"c": numbers(rate, "c", where="rate"), "v_max": v_max}


def _encode_rate(m: RateDependentPI) -> dict:
    return {**common_fields(m), "rate": _rate_section(m)}


def _decode_rate(doc: dict) -> RateDependentPI:
    check_keys(doc, COMMON_KEYS | {"rate"})
    return RateDependentPI(**common_kwargs(doc), **_read_rate(doc))


def _encode_inverse_rate(inv: InverseRateDependentPI) -> dict:
    # The inverse parameters change every sample (eq. 21), so the file holds the forward
    # model's zero-rate play, saturation and rate sections; units and offsets are named for
    # the inverse's own input (the desired output) and output, as for every inverse kind.
    m = inv.model
    doc = _encode_rate(m)
    doc["kind"] = inv.kind
    doc["units"] = {"input": m.output_unit, "output": m.input_unit}
    doc["offset"] = {"input": m.z_offset, "output": m.x_offset}
    doc["forced"] = inv.forced
    return doc


def _decode_inverse_rate(doc: dict) -> InverseRateDependentPI:
    check_keys(doc, COMMON_KEYS | {"rate", "forced"})
    forced = _forced(doc)
    kw = common_kwargs(doc)
    kw["input_unit"], kw["output_unit"] = kw["output_unit"], kw["input_unit"]
    return InverseRateDependentPI(RateDependentPI(**kw, **_read_rate(doc)), forced=forced)


# -- singularity-free controller (chapter section 6-7) ------------------------------------------
def _encode_singular(sf: SingularityFreePI) -> dict:
    doc = {
        **common_fields(sf.model),
        "kind": SingularityFreePI.kind,
        "c": sf.c,
        "loop": {"x_min": sf.x_min, "x_max": sf.x_max},
    }
    # The controller's own delay (it compensates it); the file holds one delay for both.
    doc.pop("delay", None)
    if sf.delay:
        doc["delay"] = sf.delay
    return doc


def _decode_singular(doc: dict) -> SingularityFreePI:
    check_keys(doc, COMMON_KEYS | {"c", "loop"})
    loop = section(doc, "loop")
    check_keys(loop, {"x_min", "x_max"}, where="loop")
    if doc.get("creep") is not None:
        raise ModelFileError('a singularity-free-pi model has no "creep" block; remove it')
    if doc.get("lag") is not None:
        raise ModelFileError('a singularity-free-pi model has no "lag" block; remove it')
    return SingularityFreePI(
        ModifiedPI(**common_kwargs(doc)),
        x_max=number(loop, "x_max", where="loop"),
        x_min=number(loop, "x_min", where="loop"),
        c=number(doc, "c"),
    )


#: Every model kind a model file can hold.
KINDS: dict[str, Codec] = {
    ModifiedPI.kind: Codec(ModifiedPI, common_fields, _decode_modified),
    InverseModifiedPI.kind: Codec(InverseModifiedPI, _encode_inverse_modified, _decode_inverse_modified),
    RateDependentPI.kind: Codec(RateDependentPI, _encode_rate, _decode_rate),
    InverseRateDependentPI.kind: Codec(InverseRateDependentPI, _encode_inverse_rate, _decode_inverse_rate),
    SingularityFreePI.kind: Codec(SingularityFreePI, _encode_singular, _decode_singular),
}
