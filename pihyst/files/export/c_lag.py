"""C pieces of a model's output lag (docs/output-lag.md), shared by the exporters.

The model's own steps (hysteresis, delay and creep) are emitted as ``<name>_hyst`` and the steps
of the header wrap them in the arithmetic of the Python kernels: the forward step returns
``z(k) = a z(k-1) + (1 - a) y(k)`` (docs eq. L1; ``z(0) = y(0)``, at rest before the first
sample), the inverse steps are driven by ``y(k) = (z(k) - a z(k-1)) / (1 - a)`` (docs eq. L2;
``y(0) = z(0)``). A tare (:mod:`pihyst.files.export.c_tare`) wraps these steps, as the Python
tare wraps the model with its lag. A header of a model without a lag is left exactly as it was.
"""

from __future__ import annotations

from typing import NamedTuple

from .c_common import c_double


class LagC(NamedTuple):
    """Static data, state fields and init lines of an output lag (empty strings without one)."""

    data: str
    fields: str
    init: str


def lag_c(p: str, lag, dt: float) -> LagC:
    """The lag's pole and its state: the forward model's previous output and the inverse's
    previous desired output, each with a flag for the first sample."""
    if lag is None:
        return LagC("", "", "")
    data = (
        f"/* output lag (docs/output-lag.md): z(k) = a z(k-1) + (1 - a) y(k), a = exp(-dt/tau), "
        f"tau = {lag.tau!r} s */\n"
        f"static const double {p}_lag_a = {c_double(lag.pole(dt))};\n"
    )
    fields = (
        "\n    double lag_fwd_prev;  /* output lag: the forward model's previous output */"
        "\n    int lag_fwd_started;"
        "\n    double lag_inv_prev;  /* output lag: the previous desired output */"
        "\n    int lag_inv_started;"
    )
    init = ("\n    st->lag_fwd_prev = 0.0;\n    st->lag_fwd_started = 0;"
            "\n    st->lag_inv_prev = 0.0;\n    st->lag_inv_started = 0;")
    return LagC(data, fields, init)


def hyst_name(name: str, lag) -> str:
    """The C name of a model step before its output lag: ``name`` itself without a lag."""
    return name if lag is None else f"{name}_hyst"


def lag_steps_c(p: str, lag, names: dict[str, str]) -> str:
    """The steps ``names`` (step -> C name) wrapping their ``_hyst`` steps ("" without a lag)."""
    if lag is None:
        return ""
    out = []
    inverse_head = (
        "    double y = z;\n"
        f"    if (st->lag_inv_started) y = (z - {p}_lag_a * st->lag_inv_prev) / (1.0 - {p}_lag_a);\n"
        "    st->lag_inv_prev = z;\n    st->lag_inv_started = 1;\n"
    )
    if "inverse_step" in names:
        n = names["inverse_step"]
        out.append(
            f"""
/* The inverse through the output lag (docs eq. L2), then the model's inverse. */
static inline double {n}({p}_state *st, double z)
{{
{inverse_head}    return {n}_hyst(st, y);
}}
"""
        )
    if "inverse_step_rate" in names:
        n = names["inverse_step_rate"]
        out.append(
            f"""
/* The same with an explicit rate v. */
static inline double {n}({p}_state *st, double z, double v)
{{
{inverse_head}    return {n}_hyst(st, y, v);
}}
"""
        )
    if "forward_step" in names:
        n = names["forward_step"]
        out.append(
            f"""
/* The forward model through the output lag (docs eq. L1). */
static inline double {n}({p}_state *st, double x)
{{
    double y = {n}_hyst(st, x);
    if (st->lag_fwd_started) y = {p}_lag_a * st->lag_fwd_prev + (1.0 - {p}_lag_a) * y;
    st->lag_fwd_prev = y;
    st->lag_fwd_started = 1;
    return y;
}}
"""
        )
    return "".join(out)
