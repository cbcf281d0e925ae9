"""C pieces of a model's re-zeroing (tare, :mod:`pihyst.model._tare`), shared by the exporters.

A header of a tared model keeps the tare in its state, set by ``<prefix>_init`` to the model
file's gain and offset; ``<prefix>_set_tare(&st, gain, offset)`` re-zeroes it at start-up (or
between samples) without a new header. The model's own steps become ``<prefix>_*_raw`` and the
public steps wrap them in the Python arithmetic, one rounding each: the inverse steps are driven
by ``(z - offset) / gain``, the forward step returns ``gain * y + offset``. A header of a model
without a tare is left exactly as it was (every piece is empty and the names are unchanged).
"""

from __future__ import annotations

from typing import NamedTuple

from .c_common import c_double

#: The public step functions and the name each model step takes in a tared header.
RAW_NAMES = {
    "inverse_step": "inverse_raw",
    "inverse_step_rate": "inverse_rate_raw",
    "forward_step": "forward_raw",
}


class TareC(NamedTuple):
    """Header note, static data, state fields and init lines of a tare (empty strings without)."""

    note: str
    data: str
    fields: str
    init: str


def step_name(p: str, step: str, tare) -> str:
    """The C name of a model step: ``<p>_<step>`` without a tare, its ``_raw`` name with one."""
    return f"{p}_{RAW_NAMES[step] if tare is not None else step}"


def tare_c(p: str, tare, output_unit: str) -> TareC:
    """The tare's pieces; ``output_unit`` (already comment-safe) is the forward model's output unit."""
    if tare is None:
        return TareC("", "", "", "")
    note = (
        f" * Re-zeroing (tare): output = gain * model output + offset (offset in {output_unit}); the\n"
        f" * inverse steps take (z - offset) / gain. <prefix>_init() sets gain {tare.gain!r}, offset\n"
        f" * {tare.offset!r} (the model file's); call <prefix>_set_tare(&st, gain, offset) after it to\n"
        " * re-zero a new session (it returns -1 and keeps the old tare for a zero or non-finite gain).\n"
    )
    data = (
        "/* default tare (the model file's): output = gain * model output + offset */\n"
        f"static const double {p}_tare_gain0 = {c_double(tare.gain)};\n"
        f"static const double {p}_tare_offset0 = {c_double(tare.offset)};\n"
    )
    fields = "\n    double tare_gain;    /* re-zeroing: output = gain * model output + offset */\n" \
             "    double tare_offset;"
    init = f"\n    st->tare_gain = {p}_tare_gain0;\n    st->tare_offset = {p}_tare_offset0;"
    return TareC(note, data, fields, init)


def tare_steps_c(p: str, tare, steps: tuple[str, ...]) -> str:
    """``<p>_set_tare`` and the public ``steps`` wrapping their raw model steps ("" without a tare)."""
    if tare is None:
        return ""
    out = [
        f"""
/* Re-zero: gain (nonzero, finite) and offset (finite); returns 0, or -1 and keeps the old tare. */
static inline int {p}_set_tare({p}_state *st, double gain, double offset)
{{
    if (!(gain - gain == 0.0) || !(offset - offset == 0.0) || gain == 0.0) return -1;
    st->tare_gain = gain;
    st->tare_offset = offset;
    return 0;
}}
"""
    ]
    raw = {s: step_name(p, s, tare) for s in steps}
    if "inverse_step" in steps:
        out.append(
            f"""
/* Feedforward controller of the tared model: the model's inverse of (z - offset) / gain. */
static inline double {p}_inverse_step({p}_state *st, double z)
{{
    return {raw["inverse_step"]}(st, (z - st->tare_offset) / st->tare_gain);
}}
"""
        )
    if "inverse_step_rate" in steps:
        out.append(
            f"""
/* The same with an explicit rate v. */
static inline double {p}_inverse_step_rate({p}_state *st, double z, double v)
{{
    return {raw["inverse_step_rate"]}(st, (z - st->tare_offset) / st->tare_gain, v);
}}
"""
        )
    if "forward_step" in steps:
        out.append(
            f"""
/* Forward model of the tared model: gain * model output + offset. */
static inline double {p}_forward_step({p}_state *st, double x)
{{
    return st->tare_gain * {raw["forward_step"]}(st, x) + st->tare_offset;
}}
"""
        )
    return "".join(out)
