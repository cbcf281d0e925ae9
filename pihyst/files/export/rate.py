"""C header of the rate-dependent modified PI inverse (eq. 20-21) and forward model (eq. 16-19).

With the model's loop delay and creep (docs/delay-and-creep.md), from :mod:`pihyst.files.export.c_delay`.
"""

from __future__ import annotations

import numpy as np

from ...errors import PihystError
from ...rate._model import RateDependentPI
from .c_common import c_array, c_double, c_kernels, header_close, header_open
from .c_delay import (
    creep_advance_c,
    creep_data_c,
    creep_memory_c,
    creep_update_c,
    delay_line_c,
    predictor_c,
)
from .c_lag import LagC, hyst_name, lag_c, lag_steps_c
from .c_tare import TareC, step_name, tare_c, tare_steps_c
from .text import c_comment


def _c_clip(p: str) -> str:
    return f"if ({p}_has_v_max && v > {p}_v_max) v = {p}_v_max;"


class _Extras:
    """The delay line, predictor and creep pieces of a rate-dependent header (empty when plain)."""

    def __init__(self, p: str, m) -> None:
        nc = 0 if m.creep is None else m.creep.size
        self.nc = nc
        pd, pf, pi, self.pred = predictor_c(p, m.delay, m.dt, prev="pred_prev")
        hd, hf, hi, self.line = delay_line_c(p, m.delay, m.dt, started="hist_started")
        data, fields, init = [pd, hd], [pf, hf], [pi, hi]
        if nc:
            data.append(creep_data_c(p, m.creep, m.dt))
            data.append(
                "/* reference slopes plus the creep's per-sample gain g = sum_j w_cj (1 - a_j) */\n"
                + c_array(f"{p}_W_g", m.W_hat + m.creep_gain)
            )
            fields.append(
                f"\n    double inv_c[{nc}];  /* creep states tracked by the inverse */"
                f"\n    double fwd_c[{nc}];  /* forward creep states */"
            )
            init.append(
                f"\n    for (int j = 0; j < {nc}; ++j) {{\n"
                f"        st->inv_c[j] = {p}_creep_c0[j];\n        st->fwd_c[j] = {p}_creep_c0[j];\n    }}"
            )
        self.data, self.fields, self.init = "".join(data), "".join(fields), "".join(init)
        self.zn = "zh" if self.pred else "z"
        self.xn = "xd" if self.line else "x"


def _inverse_at(p: str, n: int, nd: int, e: _Extras) -> str:
    """``<p>_inverse_at``: eq. 20-21 at rate v, with the creep's exact per-sample solve."""
    if e.nc:
        sig, slopes = "double *s, double *cs, double z, double v", f"{p}_W_g"
        u = creep_memory_c(p, "cs", e.nc) + (
            f"    double u = {p}_saturation(z - {p}_z_offset, {p}_inv_d, {p}_inv_ws, {nd}) - mem;\n"
        )
        tail = creep_advance_c(p, "cs", "acc", e.nc)
        doc = (
            "\n * With creep the slopes carry its per-sample gain g and the known creep memory is taken"
            "\n * off first; the creep states then advance with the solved input (exact per sample)."
        )
    else:
        sig, slopes = "double *s, double z, double v", f"{p}_W_hat"
        u = f"    double u = {p}_saturation(z - {p}_z_offset, {p}_inv_d, {p}_inv_ws, {nd});\n"
        tail, doc = "", ""
    return f"""
/* Eq. 20-21 at rate v: recompute W(v), w(v), r'(k), w'(k); the inverse play states are the
 * y0' formula applied to the forward play states, which then advance with the output.{doc} */
static inline double {p}_inverse_at({sig})
{{
    double W[{n}], wv[{n}], sp[{n}];
{u}    double W_prev = 0.0;
    for (int i = 0; i < {n}; ++i) {{
        W[i] = {slopes}[i] + {p}_c[i] * v;
        wv[i] = W[i] - W_prev;
        W_prev = W[i];
    }}
    double tail = 0.0;
    for (int i = {n} - 1; i >= 0; --i) {{
        sp[i] = W[i] * s[i] + tail;
        tail += wv[i] * s[i];
    }}
    double acc = u / wv[0];
    double wr = wv[0] * {p}_r[0];
    for (int i = 1; i < {n}; ++i) {{
        wr += wv[i] * {p}_r[i];
        double rp = W[i] * {p}_r[i] - wr, q = sp[i];
        if (q > u + rp) q = u + rp;
        if (q < u - rp) q = u - rp;
        acc -= wv[i] / (W[i] * W[i - 1]) * q;
    }}
    for (int i = 0; i < {n}; ++i) {{
        double lo = acc - {p}_r[i], hi = acc + {p}_r[i], q = s[i];
        if (q > hi) q = hi;
        if (q < lo) q = lo;
        s[i] = q;
    }}
{tail}    return acc + {p}_x_offset;
}}
"""


def _forward_return(p: str, nd: int, e: _Extras) -> str:
    if not e.nc:
        return f"    return {p}_saturation(acc + v * acc_c, {p}_d, {p}_ws, {nd}) + {p}_z_offset;\n"
    return (
        "    double y = acc + v * acc_c;\n"
        + creep_update_c(p, "st->fwd_c", "xr", e.nc)
        + "    y = y + cr;\n"
        f"    return {p}_saturation(y, {p}_d, {p}_ws, {nd}) + {p}_z_offset;\n"
    )


def _rate_data(p: str, inv, e: _Extras) -> list[str]:
    """The header's static data: forward parameters, the saturation inverse, rate and offsets."""
    m = inv.model
    n, nd = m.n_play, m.n_deadzone
    d_inv, ws_inv = inv.saturation_inverse
    finite = bool(np.isfinite(m.v_max))
    return [
        f"#define {p.upper()}_N_PLAY {n}\n#define {p.upper()}_N_DEADZONE {nd}\n\n",
        f"/* forward model (eq. 17-19): x in {c_comment(m.input_unit)}, z in {c_comment(m.output_unit)}, "
        f"rate in {c_comment(m.input_unit + '/s')} */\n",
        c_array(f"{p}_r", m.r),
        c_array(f"{p}_w_hat", m.w),
        c_array(f"{p}_W_hat", m.W_hat),
        c_array(f"{p}_c", m.c),
        c_array(f"{p}_dc", m.weight_rates),
        c_array(f"{p}_y0", m.y0),
        c_array(f"{p}_d", m.d),
        c_array(f"{p}_ws", m.ws),
        "/* saturation inverse (eq. 13, rate-independent) */\n",
        c_array(f"{p}_inv_d", d_inv),
        c_array(f"{p}_inv_ws", ws_inv),
        f"static const double {p}_dt = {c_double(m.dt)};\n",
        f"static const int {p}_has_v_max = {int(finite)};\n",
        f"static const double {p}_v_max = {c_double(m.v_max if finite else 0.0)};\n",
        f"static const double {p}_x_offset = {c_double(m.x_offset)};\n",
        f"static const double {p}_z_offset = {c_double(m.z_offset)};\n",
        e.data,
    ]


def _rate_state(p: str, n: int, e: _Extras, lg: LagC, t: TareC) -> str:
    """The state struct, ``<p>_init`` and the rate of eq. 16."""
    z_what = "previous advanced desired output" if e.pred else "previous desired output"
    x_what = "previous delayed input" if e.line else "previous forward input"
    return f"""
typedef struct {{
    double inv_s[{n}];  /* forward play states as tracked by the inverse */
    double z_prev;      /* {z_what} */
    int inv_started;
    double fwd_s[{n}];  /* forward model play states */
    double x_prev;      /* {x_what} */
    int fwd_started;{e.fields}{lg.fields}{t.fields}
}} {p}_state;

static inline void {p}_init({p}_state *st)
{{
    for (int i = 0; i < {n}; ++i) {{
        st->inv_s[i] = {p}_y0[i];
        st->fwd_s[i] = {p}_y0[i];
    }}
    st->z_prev = 0.0;
    st->x_prev = 0.0;
    st->inv_started = 0;
    st->fwd_started = 0;{e.init}{lg.init}{t.init}
}}

/* v = |a(k) - a(k-1)| / T (eq. 16), 0 for the first sample, clipped to v_max. */
static inline double {p}_rate(double a, double prev, int started)
{{
    if (!started) return 0.0;
    double v = (a - prev) / {p}_dt;
    if (v < 0.0) v = -v;
    {_c_clip(p)}
    return v;
}}
"""


def _rate_steps(p: str, m, e: _Extras, tare) -> str:
    """The model's steps: desired-rate and explicit-rate inverse (eq. 20-21), forward (eq. 19)."""
    n, nd = m.n_play, m.n_deadzone
    zn, xn = e.zn, e.xn
    inv_s = "st->inv_s, st->inv_c" if e.nc else "st->inv_s"
    name = {s: hyst_name(step_name(p, s, tare), m.lag)
            for s in ("inverse_step", "inverse_step_rate", "forward_step")}
    return f"""
/* Feedforward controller with the desired trajectory's rate: desired z -> actuator input x. */
static inline double {name["inverse_step"]}({p}_state *st, double z)
{{
{e.pred}    double v = {p}_rate({zn}, st->z_prev, st->inv_started);
    st->z_prev = {zn};
    st->inv_started = 1;
    return {p}_inverse_at({inv_s}, {zn}, v);
}}

/* The same with an explicit rate v ({c_comment(m.input_unit + '/s')}, clipped to [0, v_max]). */
static inline double {name["inverse_step_rate"]}({p}_state *st, double z, double v)
{{
{e.pred}    if (v < 0.0) v = 0.0;
    {_c_clip(p)}
    st->z_prev = {zn};
    st->inv_started = 1;
    return {p}_inverse_at({inv_s}, {zn}, v);
}}

/* Forward model (eq. 19): actuator input x -> predicted output z. */
static inline double {name["forward_step"]}({p}_state *st, double x)
{{
{e.line}    double v = {p}_rate({xn}, st->x_prev, st->fwd_started);
    st->x_prev = {xn};
    st->fwd_started = 1;
    double xr = {xn} - {p}_x_offset, acc = 0.0, acc_c = 0.0;
    for (int i = 0; i < {n}; ++i) {{
        double lo = xr - {p}_r[i], hi = xr + {p}_r[i], q = st->fwd_s[i];
        if (q > hi) q = hi;
        if (q < lo) q = lo;
        st->fwd_s[i] = q;
        acc += {p}_w_hat[i] * q;
        acc_c += {p}_dc[i] * q;
    }}
{_forward_return(p, nd, e)}}}
"""


def export_c_rate(model, prefix: str, tare=None) -> str:
    """C header of the rate-dependent inverse (eq. 20-21) and forward model (eq. 19).

    The step functions repeat the compiled kernels operation by operation: the desired-rate
    inverse ``<prefix>_inverse_step``, the explicit-rate ``<prefix>_inverse_step_rate`` and
    the forward ``<prefix>_forward_step``, each recomputing ``W(v)``, ``w(v)``, ``r'(k)`` and
    ``w'(k)`` every sample; :func:`pihyst.files.export.export_c` dispatches here. A model's loop delay
    and creep (docs/delay-and-creep.md) are included: the forward model's delay line (its rate is
    that of the delayed input), the inverse's causal predictor (its rate is that of the advanced
    desired output) and the creep states with the inverse's exact per-sample solve. With a
    ``tare`` (:class:`pihyst.model.Tare`) the steps are re-zeroed (:mod:`pihyst.files.export.c_tare`);
    with an output lag the steps run through it (:mod:`pihyst.files.export.c_lag`).
    """
    inv = model.inverse() if isinstance(model, RateDependentPI) else model
    if inv.forced:
        raise PihystError(
            "refusing to export a forced rate-dependent inverse of an ill-conditioned model: it "
            "is not an inverse. Refit with positive slopes (fit_rate(positive=True)) or lower v_max."
        )
    m = inv.model
    p = prefix
    e = _Extras(p, m)
    lg = lag_c(p, m.lag, m.dt)
    t = tare_c(p, tare, c_comment(m.output_unit))
    steps = ("inverse_step", "inverse_step_rate", "forward_step")
    out = [
        header_open(p, model, "rate-dependent modified PI feedforward controller (eq. 16-21)", t.note),
        *_rate_data(p, inv, e),
        lg.data,
        t.data,
        c_kernels(p),
        _rate_state(p, m.n_play, e, lg, t),
        _inverse_at(p, m.n_play, m.n_deadzone, e),
        _rate_steps(p, m, e, tare),
        lag_steps_c(p, m.lag, {s: step_name(p, s, tare) for s in steps}),
        tare_steps_c(p, tare, steps),
        header_close(p),
    ]
    return "".join(out)
