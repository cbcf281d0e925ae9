"""The model-file document: its format name, version and the keys every kind shares.

Readers of each key validate it and raise :class:`~pihyst.errors.ModelFileError` with a
message that names the key and quotes the bad value. Keys are strict at every level: an unknown
or misspelt key (``"Delay"`` for ``"delay"``) is refused with its name and the known keys, since
ignoring it would silently load a different model than the file's author meant.
"""

from __future__ import annotations

import difflib
import json
import math

from ...errors import ModelFileError
from ...model._creep import Creep
from ...model._lag import Lag
from ...model._tare import Tare
from ...validate import unit_label

FORMAT = "pihyst-model"
VERSION = 1

#: The top-level keys every kind shares; each codec adds its own (:mod:`pihyst.files.modelfile.codecs`).
COMMON_KEYS = frozenset(
    {"format", "version", "kind", "play", "saturation", "dt", "units", "offset", "delay", "creep", "tare",
     "lag"}
)


def check_keys(obj: dict, known, *, where: str = "") -> None:
    """Refuse keys of ``obj`` outside ``known``, naming them, a close match and the known keys."""
    unknown = [k for k in obj if k not in known]
    if not unknown:
        return
    label = f'"{where}"' if where else "the model file"
    names = []
    for k in unknown[:5]:
        close = difflib.get_close_matches(str(k).lower(), sorted(known), n=1, cutoff=0.6)
        names.append(short(k) + (f' (did you mean "{close[0]}"?)' if close else ""))
    more = f" and {len(unknown) - 5} more" if len(unknown) > 5 else ""
    raise ModelFileError(
        f"{label} has unknown key(s) {', '.join(names)}{more}; known keys: {', '.join(sorted(known))}"
    )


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
        **delay_creep_fields(model),
    }


def delay_creep_fields(model) -> dict:
    """The optional ``"delay"`` (s, only when nonzero), ``"creep"`` and ``"lag"`` blocks (only when
    present: a file of a model without them is unchanged)."""
    out = {}
    delay = getattr(model, "delay", 0.0)
    if delay:
        out["delay"] = delay
    creep = getattr(model, "creep", None)
    if creep is not None:
        out["creep"] = creep.to_dict()
    lag = getattr(model, "lag", None)
    if lag is not None:
        out["lag"] = lag.to_dict()
    return out


def read_delay(doc: dict) -> float:
    """The optional ``"delay"`` key: seconds >= 0, default 0."""
    delay = number(doc, "delay", default=0.0)
    if delay < 0:
        raise ModelFileError(f'"delay" must be a number of seconds >= 0; got {short(doc["delay"])}')
    return delay


def read_creep(doc: dict):
    """The optional ``"creep"`` block ``{"tau": [...], "w": [...], "c0": [...]}`` as a Creep, or None."""
    if "creep" not in doc or doc["creep"] is None:
        return None
    block = section(doc, "creep")
    check_keys(block, {"tau", "w", "c0"}, where="creep")
    tau = numbers(block, "tau", where="creep")
    w = numbers(block, "w", where="creep")
    c0 = numbers(block, "c0", where="creep") if "c0" in block else None
    for name, v in (("w", w), ("c0", c0)):
        if v is not None and len(v) != len(tau):
            raise ModelFileError(
                f'"creep.{name}" must have one value per time constant in "creep.tau" ({len(tau)}); '
                f"got {len(v)}"
            )
    bad = [t for t in tau if not t > 0]
    if bad:
        raise ModelFileError(f'"creep.tau" must be time constants > 0 s; got {bad[0]!r}')
    return Creep(tau=tau, w=w, c0=c0)


def read_lag(doc: dict):
    """The optional ``"lag"`` block ``{"tau": seconds > 0}`` (the first-order output lag of
    docs/output-lag.md) as a Lag, or None (absent: no lag)."""
    if "lag" not in doc or doc["lag"] is None:
        return None
    block = section(doc, "lag")
    check_keys(block, {"tau"}, where="lag")
    tau = number(block, "tau", where="lag")
    if not tau > 0:
        raise ModelFileError(f'"lag.tau" must be a time constant > 0 s; got {short(block["tau"])}')
    return Lag(tau)


def read_tare(doc: dict):
    """The optional ``"tare"`` block ``{"gain": g, "offset": o}`` as a Tare, or None (absent: no tare).

    ``gain`` is nonzero (default 1), ``offset`` in the forward model's output units (default 0):
    see :mod:`pihyst.model._tare`.
    """
    if "tare" not in doc or doc["tare"] is None:
        return None
    block = section(doc, "tare")
    check_keys(block, {"gain", "offset"}, where="tare")
    gain = number(block, "gain", default=1.0, where="tare")
    if gain == 0.0:
        raise ModelFileError('"tare.gain" must be nonzero; got 0')
    return Tare(gain, number(block, "offset", default=0.0, where="tare"))


def common_kwargs(doc: dict) -> dict:
    """Constructor keywords shared by every kind, read from a document."""
    play = section(doc, "play")
    check_keys(play, {"r", "w", "y0"}, where="play")
    sat = section(doc, "saturation")
    check_keys(sat, {"d", "w"}, where="saturation")
    units = doc.get("units", {"input": "um", "output": "um"})
    if not isinstance(units, dict) or not all(
        isinstance(units.get(k, ""), str) for k in ("input", "output")
    ):
        raise ModelFileError('"units" must be {"input": "...", "output": "..."}')
    check_keys(units, {"input", "output"}, where="units")
    for k in ("input", "output"):
        unit_label(f"units.{k}", units.get(k, "um"), error=ModelFileError)
    offset = doc.get("offset", {"input": 0.0, "output": 0.0})
    if not isinstance(offset, dict):
        raise ModelFileError('"offset" must be {"input": number, "output": number}')
    check_keys(offset, {"input", "output"}, where="offset")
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
        delay=read_delay(doc),
        creep=read_creep(doc),
        lag=read_lag(doc),
    )


def section(doc: dict, key: str) -> dict:
    """A required object-valued key of a document."""
    v = doc.get(key)
    if not isinstance(v, dict):
        raise ModelFileError(f'the model file needs a "{key}" object; got {short(v)}')
    return v


def numbers(obj: dict, key: str, *, where: str = "") -> list[float]:
    """A required list of finite numbers."""
    label = f'"{where}.{key}"' if where else f'"{key}"'
    v = obj.get(key)
    if not isinstance(v, list) or not v:
        raise ModelFileError(f"{label} must be a non-empty list of numbers; got {short(v)}")
    out = []
    for i, e in enumerate(v):
        if isinstance(e, bool) or not isinstance(e, (int, float)):
            raise ModelFileError(f"{label}[{i}] must be a number; got {short(e)}")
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
        raise ModelFileError(f"{label} must be a finite number; got {short(e)}")
    return float(e)


def short(v) -> str:
    """``v`` as JSON for an error message, cut to 60 characters."""
    s = json.dumps(v) if not isinstance(v, float) else repr(v)
    return s if len(s) <= 60 else s[:57] + "..."
