"""C header of the modified PI model's inverse (eq. 12-14), with its forward model (eq. 9)."""

from __future__ import annotations

import io

from ...errors import PihystError
from ...model._modified import InverseModifiedPI, ModifiedPI
from .c_common import c_array, c_double, c_kernels, header_close, header_open
from .c_delay import delay_creep_c
from .c_lag import hyst_name, lag_c, lag_steps_c
from .c_tare import step_name, tare_c, tare_steps_c
from .text import c_comment


def export_c_modified(model, prefix: str, tare=None) -> str:
    """C header of a :class:`~pihyst.model.ModifiedPI` or its :class:`~pihyst.model.InverseModifiedPI`.

    ``<prefix>_inverse_step`` is the feedforward controller (eq. 12, parameters of eq. 13);
    for a forward model ``<prefix>_forward_step`` (eq. 9) is included too. With a ``tare``
    (:class:`pihyst.model.Tare`) the steps are re-zeroed (:mod:`pihyst.files.export.c_tare`); with an
    output lag (:class:`pihyst.model.Lag`) the steps run through it (:mod:`pihyst.files.export.c_lag`).

    Raises
    ------
    IllConditionedError
        For a forward model whose inverse does not exist.
    PihystError
        For forced (not-an-inverse) eq. 13 parameters.
    """
    p = prefix
    inv = model.inverse() if isinstance(model, ModifiedPI) else model
    if isinstance(inv, InverseModifiedPI) and inv.forced:
        raise PihystError(
            "refusing to export forced eq. 13 parameters of an ill-conditioned model: they are "
            "not an inverse. Export the singularity-free model instead."
        )
    out = io.StringIO()
    t = tare_c(p, tare, c_comment(inv.input_unit))
    out.write(header_open(p, model, "inverse modified PI feedforward controller (eq. 12-14)", t.note))
    n, m = inv.n_play, inv.n_deadzone
    out.write(f"#define {p.upper()}_N_PLAY {n}\n#define {p.upper()}_N_DEADZONE {m}\n\n")
    out.write(
        f"/* inverse parameters (eq. 13): input z in {c_comment(inv.input_unit)}, output x in "
        f"{c_comment(inv.output_unit)} */\n"
    )
    out.write(c_array(f"{p}_inv_r", inv.r))
    out.write(c_array(f"{p}_inv_w", inv.w))
    out.write(c_array(f"{p}_inv_y0", inv.y0))
    out.write(c_array(f"{p}_inv_d", inv.d))
    out.write(c_array(f"{p}_inv_ws", inv.ws))
    out.write(f"static const double {p}_x_offset = {c_double(inv.x_offset)};\n")
    out.write(f"static const double {p}_z_offset = {c_double(inv.z_offset)};\n")
    fwd = model if isinstance(model, ModifiedPI) else None
    if fwd is not None:
        out.write("\n/* forward parameters (eq. 9), for simulation and checks */\n")
        out.write(c_array(f"{p}_fwd_r", fwd.r))
        out.write(c_array(f"{p}_fwd_w", fwd.w))
        out.write(c_array(f"{p}_fwd_y0", fwd.y0))
        out.write(c_array(f"{p}_fwd_d", fwd.d))
        out.write(c_array(f"{p}_fwd_ws", fwd.ws))
    dc = delay_creep_c(p, inv, fwd)
    lg = lag_c(p, inv.lag, inv.dt)
    out.write(dc.data)
    out.write(lg.data)
    out.write(t.data)
    out.write(c_kernels(p))
    fwd_field = f"\n    double fwd_s[{n}];  /* forward play states */" if fwd is not None else ""
    fwd_init = f"\n        st->fwd_s[i] = {p}_fwd_y0[i];" if fwd is not None else ""
    fwd_field += dc.fields + lg.fields + t.fields
    inv_body = dc.inverse_body or (
        f"\n    double y = {p}_saturation(z - {p}_z_offset, {p}_inv_d, {p}_inv_ws, {m});\n"
        f"    return {p}_play_sum(y, {p}_inv_r, {p}_inv_w, st->inv_s, {n}) + {p}_x_offset;\n"
    )
    fwd_body = dc.forward_body or (
        f"\n    double y = {p}_play_sum(x - {p}_x_offset, {p}_fwd_r, {p}_fwd_w, st->fwd_s, {n});\n"
        f"    return {p}_saturation(y, {p}_fwd_d, {p}_fwd_ws, {m}) + {p}_z_offset;\n"
    )
    out.write(
        f"""
typedef struct {{
    double inv_s[{n}];  /* inverse play states */{fwd_field}
}} {p}_state;

static inline void {p}_init({p}_state *st)
{{
    for (int i = 0; i < {n}; ++i) {{
        st->inv_s[i] = {p}_inv_y0[i];{fwd_init}
    }}{dc.init}{lg.init}{t.init}
}}

/* Feedforward controller: desired output z -> actuator input x (eq. 12). */
static inline double {hyst_name(step_name(p, "inverse_step", tare), inv.lag)}({p}_state *st, double z)
{{{inv_body}}}
"""
    )
    if fwd is not None:
        out.write(
            f"""
/* Forward model: actuator input x -> predicted output z (eq. 9). */
static inline double {hyst_name(step_name(p, "forward_step", tare), inv.lag)}({p}_state *st, double x)
{{{fwd_body}}}
"""
        )
    steps = ("inverse_step", "forward_step") if fwd is not None else ("inverse_step",)
    out.write(lag_steps_c(p, inv.lag, {s: step_name(p, s, tare) for s in steps}))
    out.write(tare_steps_c(p, tare, steps))
    out.write(header_close(p))
    return out.getvalue()
