"""The schema of a workbench session: every field, its type and the range the tab can show.

:func:`check` validates a whole session document, so a session either opens fully or is refused
with the path of the bad field (``excitation.frequency_hz must be between 0.001 and 1000; got
1e-300``). It is the one check for the browser's uploads, ``--session`` and the saved sessions.
Ranges are those of the widgets (app/panels/parameters.py): a value a widget cannot show is
refused here rather than crashing the tab. Caps bound the memory a session can ask for
(operators, periods, samples, experiments).

Data samples may be stored as lists of numbers or compactly as
``{"encoding": "base64-float64-le", "data": "..."}`` (lossless; :func:`encode_array`), and come
back as float arrays.
"""

from __future__ import annotations

import base64
import binascii
import math
from typing import Any

import numpy as np

from pihyst.errors import PihystError
from pihyst.files import modelfile
from pihyst.files._tables import MAX_SAMPLES, check_usable
from pihyst.model._delay import MAX_DELAY_S, MAX_DELAY_SAMPLES, PREDICTORS

from .errors import SessionError

WAVEFORMS = ("sine", "triangle", "sawtooth")
SPACINGS = ("uniform", "importance")
FIT_MODES = ("invertible", "unconstrained")
CREEP_CHOICES = ("auto", "off")  # the "Creep" dropdown of *Data and fit*
MODEL_KINDS = ("modified-pi", "rate-dependent-pi")
# Widget ranges (app/panels/parameters.py) and memory caps.
N_PLAY = (1, 20)  # "Play operators n+1" slider
N_DEADZONE = (1, 10)  # "Dead-zone operators m+1" slider
MAX_OPERATORS = 60  # parameter sliders a model may ask for, per part
AMPLITUDE = (1e-6, 1e6)
OFFSET = (-1e6, 1e6)
FREQUENCY_HZ = (1e-3, 1e3)
CYCLES = (1, 10)  # "Periods" slider
LOAD_KG = (0.0, 1.0)  # "Tip load" slider (its range grows to 1 kg)
NOISE_UM = (0.0, 1.0)  # "Sensor noise" slider (its range grows to 1 um)
MAPPING_C = (1e-6, 1e3)
LIVE_SIGNALS = ("sine", "triangle")  # the live tracking run (app/panels/live.py)
#: The plot panel's views (its row of view buttons, app/panels/plots.py).
VIEWS = ("Loop", "Loading curve", "Inverse", "Mapping (z-y)", "Rate", "Tracking", "Experiments")
LIVE_FREQUENCY_HZ = (0.1, 50.0)
LIVE_PP_UM = (0.5, 14.0)
LIVE_DURATION_S = (0.2, 2.0)
DT = (1e-9, 1e3)
MAX_PARAMETER = 1e30  # |model numbers|: slider bounds 1.5 x value stay finite
MAX_EXPERIMENTS = 200
MAX_TRACE_SAMPLES = 100_000
MAX_TABLE_ROWS = 10_000
MAX_TEXT = 100_000
ENCODING = "base64-float64-le"

#: The keys each part of a session may have; any other is refused with its path, so a misspelt
#: key is never silently ignored. A field the workbench starts writing is added here (and to
#: the shipped sessions' test) in the same change. The model documents are checked by
#: :mod:`pihyst.files.modelfile`; ``fit`` and ``rate_fit`` are summaries pihyst computes, shown only.
KEYS = {
    "": ("format", "version", "name", "description", "saved_at", "origin", "model", "structure",
         "mapping_c", "excitation", "actuator", "data", "fit", "rate_fit", "rate_model",
         "experiments", "live_tracking", "tracking_signal", "tracking_protocol", "rate_records",
         "validation", "presentation"),
    "structure": ("n_play", "n_deadzone", "spacing", "mode"),
    "excitation": ("waveform", "amplitude", "offset", "frequency_hz", "cycles"),
    "actuator": ("load_kg", "noise_um"),
    "data": ("name", "source", "input_column", "output_column", "time_column", "input_unit",
             "output_unit", "dt", "skip", "lag", "x_offset", "mode", "aligned", "auto_skip", "creep",
             "x", "z"),
    # The validation record of *Data and fit*: another record with the data's columns and dt.
    "validation": ("name", "x", "z"),
    "experiments[]": ("name", "status", "finished_at", "spec", "table", "info", "figure", "traces"),
    "traces[]": ("t", "desired", "measured"),
    "live_tracking": ("signal", "predictor", "frequency_hz", "pp_um", "duration_s"),
    "rate_records": ("input_column", "output_column", "time_column", "dt", "input_unit",
                     "output_unit", "records", "fit", "model"),
    "rate_records.records[]": ("name", "rows", "rate", "x", "z"),
    # The plot panel as it was saved: presentation mode on or off, and the view on show.
    "presentation": ("on", "view"),
}


def known_keys(where: str, v: dict, part: str | None = None) -> None:
    """Refuse a key of the object ``v`` (at path ``where``) that :data:`KEYS` does not list for
    its part (``part``, default ``where``), naming it and the known keys."""
    known = KEYS[where if part is None else part]
    unknown = [k for k in v if k not in known]
    if unknown:
        paths = ", ".join(f"`{where + '.' if where else ''}{str(k)[:40]}`" for k in unknown[:5])
        raise SessionError(f"unknown key{'s' if len(unknown) > 1 else ''} {paths}; known keys"
                           f"{' of ' + where if where else ''}: {', '.join(known)}")


def _fail(where: str, what: str, v: Any) -> SessionError:
    s = repr(v) if not isinstance(v, (dict, list)) else type(v).__name__
    return SessionError(f"{where} {what}; got {s[:60]}")


def obj(where: str, v: Any) -> dict:
    """``v`` if it is a JSON object."""
    if not isinstance(v, dict):
        raise _fail(where, "must be a JSON object", v)
    return v


def text(where: str, v: Any, *, optional: bool = False) -> str | None:
    """A string (at most :data:`MAX_TEXT` characters); ``None`` allowed when optional."""
    if v is None and optional:
        return None
    if not isinstance(v, str):
        raise _fail(where, "must be text", v)
    if len(v) > MAX_TEXT:
        raise SessionError(f"{where} is {len(v)} characters long; at most {MAX_TEXT}")
    return v


def choice(where: str, v: Any, options: tuple) -> str:
    """One of ``options``."""
    if not isinstance(v, str) or v not in options:
        raise _fail(where, f"must be one of {', '.join(options)}", v)
    return v


def num(where: str, v: Any, lo: float | None = None, hi: float | None = None, *,
        positive: bool = False) -> float:
    """A finite number in ``[lo, hi]`` (``> 0`` as well when positive)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise _fail(where, "must be a number", v)
    try:
        f = float(v)
    except OverflowError:
        raise _fail(where, "must be a finite number", v) from None
    if not math.isfinite(f):
        raise _fail(where, "must be a finite number", v)
    if positive and not f > 0:
        raise _fail(where, "must be positive", v)
    if (lo is not None and f < lo) or (hi is not None and f > hi):
        raise _fail(where, f"must be between {lo:g} and {hi:g}", v)
    return f


def integer(where: str, v: Any, lo: int, hi: int | None = None) -> int:
    """An integer in ``[lo, hi]``."""
    if isinstance(v, bool) or not isinstance(v, int):
        raise _fail(where, "must be an integer", v)
    if v < lo or (hi is not None and v > hi):
        raise _fail(where, f"must be an integer >= {lo}" if hi is None
                    else f"must be an integer between {lo} and {hi}", v)
    return v


def numbers(where: str, v: Any, *, length: int | None = None, nonempty: bool = True,
            limit: int | None = None) -> np.ndarray:
    """A list of finite numbers (or the compact encoding) as a float array (at most ``limit``,
    default :data:`pihyst.files._tables.MAX_SAMPLES`, the data's limit)."""
    limit = MAX_SAMPLES if limit is None else limit
    if isinstance(v, dict):
        if v.get("encoding") != ENCODING or not isinstance(v.get("data"), str):
            raise SessionError(f'{where} must be a list of numbers or {{"encoding": "{ENCODING}", '
                               '"data": "..."}')
        if len(v["data"]) > 4 * (8 * limit + 2) // 3 + 4:
            raise SessionError(f"{where} holds more than {limit} numbers")
        try:
            raw = base64.b64decode(v["data"], validate=True)
        except (binascii.Error, ValueError):
            raise SessionError(f"{where}.data is not valid base64") from None
        if len(raw) % 8:
            raise SessionError(f"{where}.data is not a whole number of float64 values")
        a = np.frombuffer(raw, dtype="<f8").astype(float)
    elif isinstance(v, np.ndarray):  # a document validated before
        if v.ndim != 1 or v.size > limit or v.dtype.kind not in "fiu":
            raise SessionError(f"{where} must be a 1-D array of at most {limit} numbers")
        a = np.array(v, dtype=float)
    elif isinstance(v, list):
        if len(v) > limit:
            raise SessionError(f"{where} holds {len(v)} numbers; at most {limit}")
        for i, e in enumerate(v):
            if isinstance(e, bool) or not isinstance(e, (int, float)):
                raise _fail(f"{where}[{i}]", "must be a number", e)
        try:
            a = np.asarray(v, dtype=float)
        except OverflowError:
            raise SessionError(f"{where} holds a number too large for a float") from None
    else:
        raise _fail(where, "must be a list of numbers", v)
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise SessionError(f"{where}[{bad[0]}] must be a finite number; got {a[bad[0]]}")
    if nonempty and a.size == 0:
        raise SessionError(f"{where} must not be empty")
    if length is not None and a.size != length:
        raise SessionError(f"{where} must hold {length} numbers; got {a.size}")
    return a


def encode_array(a) -> dict:
    """The compact, lossless form of a float array in a session file."""
    raw = np.ascontiguousarray(a, dtype="<f8").tobytes()
    return {"encoding": ENCODING, "data": base64.b64encode(raw).decode("ascii")}


# -- the parts ---------------------------------------------------------------------------------
def _model(where: str, doc: Any, kinds: tuple = MODEL_KINDS) -> dict:
    doc = obj(where, doc)
    kind = doc.get("kind")
    if not isinstance(kind, str) or kind not in kinds:
        raise _fail(f"{where}.kind", f"must be one of {', '.join(kinds)} in the workbench", kind)
    for part, keys in (("play", ("r", "w", "y0")), ("saturation", ("d", "w"))):
        block = obj(f"{where}.{part}", doc.get(part))
        for k in keys:
            if k in block and isinstance(block[k], list) and len(block[k]) > MAX_OPERATORS:
                raise SessionError(f"{where}.{part}.{k} has {len(block[k])} operators; the workbench "
                                   f"shows at most {MAX_OPERATORS}")
    try:
        m = modelfile.model_from_dict(doc)
    except PihystError as e:
        raise SessionError(f"{where}: {e}") from None
    values = [m.r, m.w, m.y0, m.d, m.ws, [m.x_offset, m.z_offset]]
    if hasattr(m, "c"):
        values.append(m.c)
    top = max(float(np.max(np.abs(np.asarray(v, dtype=float)))) for v in values)
    if top > MAX_PARAMETER:
        raise SessionError(f"{where} has a parameter of magnitude {top:.3g}; the workbench's sliders "
                           f"take at most {MAX_PARAMETER:g}")
    check_delay(where, float(getattr(m, "delay", 0.0) or 0.0), float(m.dt))
    return doc


def check_delay(where: str, delay: float, dt: float) -> None:
    """Refuse a loop delay over :data:`MAX_DELAY_S` seconds or :data:`MAX_DELAY_SAMPLES` samples
    of ``dt`` (a delay line that long would take gigabytes)."""
    if delay > MAX_DELAY_S:
        raise SessionError(f"{where}.delay must be at most {MAX_DELAY_S:g} s; got {delay:.6g} s")
    if dt > 0 and delay / dt > MAX_DELAY_SAMPLES:
        raise SessionError(f"{where}.delay must be at most {MAX_DELAY_SAMPLES} samples of dt = {dt:.6g} s "
                           f"({MAX_DELAY_SAMPLES * dt:.6g} s); got {delay:.6g} s ({delay / dt:.6g} samples)")


def _structure(st: Any) -> None:
    st = obj("structure", st)
    known_keys("structure", st)
    integer("structure.n_play", st.get("n_play"), *N_PLAY)
    integer("structure.n_deadzone", st.get("n_deadzone"), *N_DEADZONE)
    choice("structure.spacing", st.get("spacing"), SPACINGS)
    if "mode" in st:
        choice("structure.mode", st["mode"], FIT_MODES)


def _excitation(ex: Any) -> None:
    ex = obj("excitation", ex)
    known_keys("excitation", ex)
    choice("excitation.waveform", ex.get("waveform"), WAVEFORMS)
    num("excitation.amplitude", ex.get("amplitude"), *AMPLITUDE)
    num("excitation.offset", ex.get("offset"), *OFFSET)
    num("excitation.frequency_hz", ex.get("frequency_hz"), *FREQUENCY_HZ)
    integer("excitation.cycles", ex.get("cycles"), *CYCLES)


def _actuator(act: Any) -> None:
    act = obj("actuator", act)
    known_keys("actuator", act)
    num("actuator.load_kg", act.get("load_kg"), *LOAD_KG)
    num("actuator.noise_um", act.get("noise_um"), *NOISE_UM)


def _data(d: Any) -> None:
    d = obj("data", d)
    known_keys("data", d)
    x = check_column("data.x", d.get("x"))
    z = check_column("data.z", d.get("z"))
    if x.size != z.size:
        raise SessionError(f"data.x and data.z must have the same length; got {x.size} and {z.size}")
    if x.size < 2:
        raise SessionError(f"data.x must hold at least 2 samples; got {x.size}")
    d["x"], d["z"] = x, z
    num("data.dt", d.get("dt"), *DT)
    integer("data.skip", d.get("skip", 0), 0, x.size - 1)
    integer("data.lag", d.get("lag", 0), 0, (x.size - 1) // 2)
    for key in ("name", "source", "input_unit", "output_unit", "mode"):
        if key in d:
            text(f"data.{key}", d[key], optional=key not in ("input_unit", "output_unit"))
    for key in ("input_column", "output_column", "time_column"):
        v = d.get(key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, (str, int))):
            raise _fail(f"data.{key}", "must be a column name or number", v)
    for key in ("aligned", "auto_skip"):
        if not isinstance(d.get(key, False), bool):
            raise _fail(f"data.{key}", "must be true or false", d[key])
    if "creep" in d:
        choice("data.creep", d["creep"], CREEP_CHOICES)
    if "x_offset" in d and d["x_offset"] != "auto" and d["x_offset"] is not None:
        num("data.x_offset", d["x_offset"], -MAX_PARAMETER, MAX_PARAMETER)


def _validation(v: Any, data: Any) -> None:
    """The validation record: a name and two columns of the same length, each under the same
    limits as the data's (:data:`pihyst.files._tables.MAX_SAMPLES`, finite, usable), read with
    the data's columns and dt (so there is none without data)."""
    v = obj("validation", v)
    known_keys("validation", v)
    if not data:
        raise SessionError("validation holds a validation record but the session has no data: it "
                           "is read with the data's columns and sample period; remove it or add the data")
    text("validation.name", v.get("name", ""))
    x = check_column("validation.x", v.get("x"))
    z = check_column("validation.z", v.get("z"))
    if x.size != z.size:
        raise SessionError(f"validation.x and validation.z must have the same length; got {x.size} "
                           f"and {z.size}")
    if x.size < 2:
        raise SessionError(f"validation.x must hold at least 2 samples; got {x.size}")
    v["x"], v["z"] = x, z


def check_column(where: str, v: Any) -> np.ndarray:
    """A data column: finite numbers the library can compute with (:func:`pihyst.files.check_usable`)."""
    a = numbers(where, v)
    try:
        return check_usable(a, where)
    except PihystError as e:
        raise SessionError(str(e)) from None


_FIT_NUMBERS = ("train_rmse", "train_rmse_pct", "train_max_error", "train_max_error_pct")


def _fit(f: Any) -> None:
    f = obj("fit", f)
    text("fit.mode", f.get("mode"))
    integer("fit.n_play", f.get("n_play"), 1)
    integer("fit.n_deadzone", f.get("n_deadzone"), 1)
    integer("fit.lag_samples", f.get("lag_samples"), 0)
    for k in _FIT_NUMBERS:
        num(f"fit.{k}", f.get(k))
    if f.get("holdout_rmse") is not None:
        num("fit.holdout_rmse", f["holdout_rmse"])
        num("fit.holdout_rmse_pct", f.get("holdout_rmse_pct"))
    for k in ("holdout_max_error", "holdout_max_error_pct", "output_range"):
        if f.get(k) is not None:
            num(f"fit.{k}", f[k])


def _rate_fit(rf: Any, where: str = "rate_fit") -> None:
    rf = obj(where, rf)
    n = integer(f"{where}.n_play", rf.get("n_play"), 1, MAX_OPERATORS)
    rates = numbers(f"{where}.rates", rf.get("rates"), limit=10_000)
    slopes = rf.get("slopes_per_rate")
    if not isinstance(slopes, list) or len(slopes) != rates.size:
        raise SessionError(f"{where}.slopes_per_rate must be a list of {rates.size} lists (one per rate)")
    for i, row in enumerate(slopes):
        numbers(f"{where}.slopes_per_rate[{i}]", row, length=n)
    for k in ("intercepts", "coefficients", "r_squared"):
        numbers(f"{where}.{k}", rf.get(k), length=n)
    for k in ("record_rmse", "line_rmse"):
        if rf.get(k) is not None:
            if not isinstance(rf[k], list) or any(e is not None and (isinstance(e, bool) or not
                                                  isinstance(e, (int, float))) for e in rf[k]):
                raise _fail(f"{where}.{k}", "must be a list of numbers", rf[k])
    for k in ("v_max",):
        if rf.get(k) is not None:
            num(f"{where}.{k}", rf[k])


def _scalar(where: str, v: Any) -> None:
    if v is not None and not isinstance(v, (str, int, float, bool)):
        raise _fail(where, "must be a number, text, true/false or null", v)
    if isinstance(v, str):
        text(where, v)


def _experiment(where: str, e: Any, *, figures: bool) -> None:
    e = obj(where, e)
    known_keys(where, e, "experiments[]")
    text(f"{where}.name", e.get("name"))
    if not e["name"]:
        raise SessionError(f"{where}.name must not be empty")
    text(f"{where}.finished_at", e.get("finished_at"))
    if "status" in e:
        text(f"{where}.status", e["status"])
    table = e.get("table")
    if not isinstance(table, list) or len(table) > MAX_TABLE_ROWS:
        raise _fail(f"{where}.table", f"must be a list of at most {MAX_TABLE_ROWS} rows", table)
    for i, row in enumerate(table):
        row = obj(f"{where}.table[{i}]", row)
        for k, v in row.items():
            _scalar(f"{where}.table[{i}].{k}", v)
    for k in ("spec", "info"):
        if e.get(k) is not None:
            obj(f"{where}.{k}", e[k])
    if e.get("figure") is not None:
        obj(f"{where}.figure", e["figure"])
        if figures:
            import plotly.graph_objects as go

            try:
                go.Figure(e["figure"])
            except (ValueError, TypeError) as err:
                msg = str(err).strip().splitlines()[0][:120]
                raise SessionError(f"{where}.figure is not a Plotly figure: {msg}") from None
    traces = e.get("traces")
    if traces is not None:
        traces = obj(f"{where}.traces", traces)
        for key, tr in traces.items():
            w = f"{where}.traces[{key[:40]!r}]"
            if len(key.split(" | ")) != 3:
                raise SessionError(f"{w}: a trace key is 'signal | protocol | controller'")
            tr = obj(w, tr)
            known_keys(w, tr, "traces[]")
            t = numbers(f"{w}.t", tr.get("t"), limit=MAX_TRACE_SAMPLES)
            numbers(f"{w}.desired", tr.get("desired"), length=t.size, limit=MAX_TRACE_SAMPLES)
            numbers(f"{w}.measured", tr.get("measured"), length=t.size, limit=MAX_TRACE_SAMPLES)


def _live(live: Any) -> None:
    """The live tracking run's settings: any of its keys, each within its widget's range."""
    live = obj("live_tracking", live)
    known_keys("live_tracking", live)
    if "signal" in live:
        choice("live_tracking.signal", live["signal"], LIVE_SIGNALS)
    if "predictor" in live:
        choice("live_tracking.predictor", live["predictor"], tuple(PREDICTORS))
    for key, (lo, hi) in (("frequency_hz", LIVE_FREQUENCY_HZ), ("pp_um", LIVE_PP_UM),
                          ("duration_s", LIVE_DURATION_S)):
        if key in live:
            num(f"live_tracking.{key}", live[key], lo, hi)


#: Rate records a session holds (the Rate tab's uploads); together at most MAX_SAMPLES rows,
#: the limit of one uploaded record.
MAX_RATE_RECORDS = 12


def _presentation(v: Any) -> None:
    """The plot panel's mode when saved: ``{"on": true|false, "view": one of VIEWS}``."""
    obj("presentation", v)
    known_keys("presentation", v)
    for k in ("on", "view"):
        if k not in v:
            raise SessionError(f"presentation.{k} is missing: give presentation.on (true or false) "
                               "and presentation.view (a view's name)")
    if not isinstance(v["on"], bool):
        raise _fail("presentation.on", "must be true or false", v["on"])
    choice("presentation.view", v["view"], VIEWS)


def _rate_records(rr: Any) -> None:
    """The Rate tab's uploaded records: one column choice for all, each record's samples (kept
    in the compact encoding), and the fit from them (a pihyst summary) with its model."""
    rr = obj("rate_records", rr)
    known_keys("rate_records", rr)
    for key in ("input_column", "output_column", "time_column"):
        v = rr.get(key)
        if v is None and key == "time_column":
            continue
        if isinstance(v, bool) or not isinstance(v, (str, int)):
            raise _fail(f"rate_records.{key}", "must be a column name or number", v)
    num("rate_records.dt", rr.get("dt"), *DT)
    for key in ("input_unit", "output_unit"):
        text(f"rate_records.{key}", rr.get(key))
    recs = rr.get("records")
    if not isinstance(recs, list) or len(recs) > MAX_RATE_RECORDS:
        raise _fail("rate_records.records", f"must be a list of at most {MAX_RATE_RECORDS} records", recs)
    total, names = 0, []
    for i, r in enumerate(recs):
        where = f"rate_records.records[{i}]"
        r = obj(where, r)
        known_keys(where, r, "rate_records.records[]")
        names.append(text(f"{where}.name", r.get("name")))
        x = check_column(f"{where}.x", r.get("x"))
        z = check_column(f"{where}.z", r.get("z"))
        if x.size != z.size or x.size < 2:
            raise SessionError(f"{where}.x and .z must hold the same number (2 or more) of samples; "
                               f"got {x.size} and {z.size}")
        integer(f"{where}.rows", r.get("rows"), x.size, x.size)
        num(f"{where}.rate", r.get("rate"), 0.0)
        total += x.size
        r["x"], r["z"] = encode_array(x), encode_array(z)
    if total > MAX_SAMPLES:
        raise SessionError(f"rate_records hold {total} samples in all; at most {MAX_SAMPLES}")
    if len(set(names)) != len(names):
        raise SessionError("rate_records.records: two records have the same name")
    if rr.get("fit") is not None:
        fit = obj("rate_records.fit", rr["fit"])
        cmp = obj("rate_records.fit.comparison", fit.get("comparison"))
        if cmp.get("names") != names:
            raise SessionError("rate_records.fit.comparison.names must name the records in order; "
                               f"got {str(cmp.get('names'))[:60]}")
        for k in ("rates", "output_range"):
            numbers(f"rate_records.fit.comparison.{k}", cmp.get(k), length=len(names))
        for k, v in cmp.items():
            if k.endswith("_pct") and v is not None:
                if not isinstance(v, list) or len(v) != len(names) or any(
                        e is not None and (isinstance(e, bool) or not isinstance(e, (int, float)))
                        for e in v):
                    raise _fail(f"rate_records.fit.comparison.{k}",
                                f"must be a list of {len(names)} numbers", v)
            elif isinstance(v, str):
                text(f"rate_records.fit.comparison.{k}", v)
        _rate_fit(fit, "rate_records.fit")
        if rr.get("model") is None:
            raise SessionError("rate_records.model is missing: a fit from the records keeps its model")
    if rr.get("model") is not None:
        rr["model"] = _model("rate_records.model", rr["model"])


def check(out: dict, *, figures: bool = True) -> dict:
    """Validate the session fields of ``out`` (a copy the caller owns) in place and return it.

    ``data.x`` and ``data.z`` become float arrays. ``figures=False`` skips building each
    experiment's stored Plotly figure (the documents the workbench writes itself).
    """
    known_keys("", out)
    text("description", out.get("description", ""))
    out["model"] = _model("model", out.get("model"))
    _structure(out.get("structure"))
    num("mapping_c", out.get("mapping_c"), *MAPPING_C)
    _excitation(out.get("excitation"))
    _actuator(out.get("actuator"))
    if out.get("data") is not None:
        _data(out["data"])
        model = modelfile.model_from_dict(out["model"])
        check_delay("model", float(getattr(model, "delay", 0.0) or 0.0), float(out["data"]["dt"]))
    if out.get("validation") is not None:
        _validation(out["validation"], out.get("data"))
    if out.get("fit") is not None:
        _fit(out["fit"])
    if out.get("rate_fit") is not None:
        _rate_fit(out["rate_fit"])
    if out.get("rate_model") is not None:
        _model("rate_model", out["rate_model"], ("rate-dependent-pi",))
    if out.get("rate_records") is not None:
        _rate_records(out["rate_records"])
    exps = out.get("experiments", [])
    if not isinstance(exps, list):
        raise _fail("experiments", "must be a list of objects", exps)
    if len(exps) > MAX_EXPERIMENTS:
        raise SessionError(f"experiments holds {len(exps)} results; at most {MAX_EXPERIMENTS}: "
                           "delete some")
    for i, e in enumerate(exps):
        _experiment(f"experiments[{i}]", e, figures=figures)
    out["experiments"] = exps
    if out.get("live_tracking") is not None:
        _live(out["live_tracking"])
    if "presentation" in out:
        _presentation(out["presentation"])
    for k in ("tracking_signal", "tracking_protocol", "saved_at", "origin"):
        if k in out:
            text(k, out[k], optional=True)
    return out
