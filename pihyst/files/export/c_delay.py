"""C pieces for a model's loop delay and creep (docs/delay-and-creep.md), shared by the exporters.

Forward: a ring buffer of the last ``history_length`` inputs and the two-tap fractional
interpolation of :func:`pihyst.model.delayed` (the input held at its first value before the
first sample), then the creep states updated inside the sample. Inverse: the causal
second-order predictor of :func:`pihyst.model.predict_ahead` (two previous samples) and the
exact per-sample creep solve. Every operation is in the order of the Python kernels. For a
model with ``delay = 0`` and no creep nothing is emitted, so those headers stay as they were.
"""

from __future__ import annotations

from typing import NamedTuple

from ...errors import PihystError
from ...model._delay import check_delay, history_length, split_delay
from .c_common import c_array, c_double


class DelayCreepC(NamedTuple):
    """Static data, state fields, init lines and step bodies (empty strings when not needed)."""

    data: str
    fields: str
    init: str
    inverse_body: str
    forward_body: str


def _creep_data(p: str, tag: str, creep, dt: float) -> str:
    return (
        f"/* {tag} creep operators: c_j(k) = a_j c_j(k-1) + (1 - a_j) u(k), a_j = exp(-dt/tau_j) */\n"
        + c_array(f"{p}_{tag}_creep_a", creep.poles(dt))
        + c_array(f"{p}_{tag}_creep_w", creep.w)
        + c_array(f"{p}_{tag}_creep_c0", creep.c0)
    )


def _checked_delay(delay: float, dt: float) -> float:
    """``delay`` within :func:`pihyst.model._delay.max_delay` of ``dt``: the header's delay line is a static
    array of one double per sample of delay, so an unbounded delay would declare gigabytes."""
    return check_delay(delay, dt, error=PihystError)


def creep_data_c(p: str, creep, dt: float) -> str:
    """The poles, weights and initial states of one set of creep operators, ``<p>_creep_*``."""
    return (
        "/* creep operators: c_j(k) = a_j c_j(k-1) + (1 - a_j) u(k), a_j = exp(-dt/tau_j) */\n"
        + c_array(f"{p}_creep_a", creep.poles(dt))
        + c_array(f"{p}_creep_w", creep.w)
        + c_array(f"{p}_creep_c0", creep.c0)
    )


def creep_memory_c(p: str, cs: str, nc: int) -> str:
    """``double mem = sum_j w_cj (a_j c_j(k-1))`` in the order of :func:`pihyst.model.creep_memory`."""
    return (
        "    double mem = 0.0;\n"
        f"    for (int j = 0; j < {nc}; ++j)\n"
        f"        mem += {p}_creep_w[j] * ({p}_creep_a[j] * {cs}[j]);\n"
    )


def creep_update_c(p: str, cs: str, u: str, nc: int) -> str:
    """``c_j <- a_j c_j + (1 - a_j) u``, then ``double cr = sum_j w_cj c_j`` (as ``creep_update``)."""
    return (
        "    double cr = 0.0;\n"
        f"    for (int j = 0; j < {nc}; ++j) {{\n"
        f"        {cs}[j] = {p}_creep_a[j] * {cs}[j] + (1.0 - {p}_creep_a[j]) * {u};\n"
        f"        cr += {p}_creep_w[j] * {cs}[j];\n    }}\n"
    )


def creep_advance_c(p: str, cs: str, u: str, nc: int) -> str:
    """``c_j <- a_j c_j + (1 - a_j) u`` once ``u`` is solved (:func:`pihyst.model.creep_advance`)."""
    return (
        f"    for (int j = 0; j < {nc}; ++j)\n"
        f"        {cs}[j] = {p}_creep_a[j] * {cs}[j] + (1.0 - {p}_creep_a[j]) * {u};\n"
    )


def predictor_c(
    p: str, delay: float, dt: float, *, prev: str = "z_prev", u: str = "z", out: str = "zh",
    what: str = "desired samples",
) -> tuple[str, str, str, str]:
    """Data, fields, init and the statement ``double <out> = ...`` of the causal predictor (or empties).

    The second-order extrapolation of :func:`pihyst.model.predict_ahead`, in its order of
    operations: ``d1 = u - u(k-1)``, ``d0 = u(k-1) - u(k-2)``, ``out = u + q d1 + c (d1 - d0)``
    with ``q = delay/dt`` and ``c = q (q + 1) / 2``. ``prev`` names the state field holding the two
    previous samples of ``u``, oldest first (the rate-dependent header already has a ``z_prev``,
    the previous advanced sample its rate is taken from); both are ``u`` itself before the first
    sample (at rest). ``what`` names ``u`` in the field's comment.
    """
    if not delay > 0:
        return "", "", "", ""
    q = _checked_delay(delay, dt) / dt
    data = (
        "/* causal predictor of the delay (second-order extrapolation, q = delay/dt, c = q(q+1)/2):\n"
        f" * {out}(k) = {u}(k) + q d1(k) + c (d1(k) - d1(k-1)), d1(k) = {u}(k) - {u}(k-1) */\n"
        f"static const double {p}_pred_q = {c_double(q)};\n"
        f"static const double {p}_pred_c = {c_double(q * (q + 1.0) / 2.0)};\n"
    )
    fields = (
        f"\n    double {prev}[2];  /* predictor: the two previous {what}, oldest first */"
        "\n    int pred_started;"
    )
    init = f"\n    st->{prev}[0] = 0.0;\n    st->{prev}[1] = 0.0;\n    st->pred_started = 0;"
    h = f"st->{prev}"
    stmt = (
        f"    if (!st->pred_started) {{\n        {h}[0] = {u};\n        {h}[1] = {u};\n"
        f"        st->pred_started = 1;\n    }}\n"
        f"    double pred_d1 = {u} - {h}[1];\n"
        f"    double pred_d0 = {h}[1] - {h}[0];\n"
        f"    double {out} = {u} + {p}_pred_q * pred_d1 + {p}_pred_c * (pred_d1 - pred_d0);\n"
        f"    {h}[0] = {h}[1];\n    {h}[1] = {u};\n"
    )
    return data, fields, init, stmt


def delay_line_c(
    p: str, delay: float, dt: float, *, started: str = "fwd_started"
) -> tuple[str, str, str, str]:
    """Data, fields, init and the statement ``xd = ...`` of the forward delay line (or empties).

    ``started`` names the flag set by the first sample (the rate-dependent header already has a
    ``fwd_started``, the rate's own).
    """
    h = history_length(_checked_delay(delay, dt), dt)
    if h == 0:
        return "", "", "", ""
    L, f = split_delay(delay, dt)
    data = (
        f"/* delay line: xd(k) = (1 - f) x(k - L) + f x(k - L - 1), L = {L}, f = {f!r} */\n"
        f"#define {p.upper()}_DELAY_HIST {h}\n"
        f"static const double {p}_delay_f = {c_double(f)};\n"
    )
    fields = (
        f"\n    double fwd_hist[{h}];  /* delay line: last inputs, ring buffer */"
        f"\n    int fwd_pos;\n    int {started};"
    )
    init = f"\n    st->fwd_pos = 0;\n    st->{started} = 0;"
    # x(k - j) sits at hist[(pos - j) mod h] for j = 1..h (pos = next slot to write).
    a = "x" if L == 0 else f"st->fwd_hist[(st->fwd_pos + {h - L}) % {h}]"
    interp = (
        f"    double xa = {a};\n"
        + (
            f"    double xb = st->fwd_hist[(st->fwd_pos + {h - L - 1}) % {h}];\n"
            f"    double xd = (1.0 - {p}_delay_f) * xa + {p}_delay_f * xb;\n"
            if f > 0
            else "    double xd = xa;\n"
        )
    )
    stmt = (
        f"    if (!st->{started}) {{\n"
        f"        for (int i = 0; i < {h}; ++i) st->fwd_hist[i] = x;\n"
        f"        st->{started} = 1;\n    }}\n"
        + interp
        + f"    st->fwd_hist[st->fwd_pos] = x;\n    st->fwd_pos = (st->fwd_pos + 1) % {h};\n"
    )
    return data, fields, init, stmt


def delay_creep_c(p: str, inv, fwd) -> DelayCreepC:
    """The pieces for a modified PI inverse ``inv`` and (optionally) its forward model ``fwd``."""
    if inv.delay == 0 and inv.creep is None and (fwd is None or (fwd.delay == 0 and fwd.creep is None)):
        return DelayCreepC("", "", "", "", "")
    n, m = inv.n_play, inv.n_deadzone
    data, fields, init = [], [], []
    pd, pf, pi, pstmt = predictor_c(p, inv.delay, inv.dt)
    data.append(pd)
    fields.append(pf)
    init.append(pi)
    zname = "zh" if pstmt else "z"
    if inv.creep is not None:
        nc = inv.creep.size
        data.append(_creep_data(p, "inv", inv.creep, inv.dt))
        fields.append(f"\n    double inv_c[{nc}];  /* creep states tracked by the inverse */")
        init.append(f"\n    for (int j = 0; j < {nc}; ++j) st->inv_c[j] = {p}_inv_creep_c0[j];")
        inverse_body = (
            "\n" + pstmt
            + f"    double y = {p}_saturation({zname} - {p}_z_offset, {p}_inv_d, {p}_inv_ws, {m});\n"
            f"    double mem = 0.0;\n"
            f"    for (int j = 0; j < {nc}; ++j)\n"
            f"        mem += {p}_inv_creep_w[j] * ({p}_inv_creep_a[j] * st->inv_c[j]);\n"
            f"    double u = {p}_play_sum(y - mem, {p}_inv_r, {p}_inv_w, st->inv_s, {n});\n"
            f"    for (int j = 0; j < {nc}; ++j)\n"
            f"        st->inv_c[j] = {p}_inv_creep_a[j] * st->inv_c[j] + (1.0 - {p}_inv_creep_a[j]) * u;\n"
            f"    return u + {p}_x_offset;\n"
        )
    else:
        inverse_body = (
            "\n" + pstmt
            + f"    double y = {p}_saturation({zname} - {p}_z_offset, {p}_inv_d, {p}_inv_ws, {m});\n"
            f"    return {p}_play_sum(y, {p}_inv_r, {p}_inv_w, st->inv_s, {n}) + {p}_x_offset;\n"
        )
    forward_body = ""
    if fwd is not None:
        fd, ff, fi, fstmt = delay_line_c(p, fwd.delay, fwd.dt)
        data.append(fd)
        fields.append(ff)
        init.append(fi)
        xname = "xd" if fstmt else "x"
        body = ["\n", fstmt, f"    double u = {xname} - {p}_x_offset;\n",
                f"    double y = {p}_play_sum(u, {p}_fwd_r, {p}_fwd_w, st->fwd_s, {n});\n"]
        if fwd.creep is not None:
            nc = fwd.creep.size
            data.append(_creep_data(p, "fwd", fwd.creep, fwd.dt))
            fields.append(f"\n    double fwd_c[{nc}];  /* forward creep states */")
            init.append(f"\n    for (int j = 0; j < {nc}; ++j) st->fwd_c[j] = {p}_fwd_creep_c0[j];")
            body.append(
                "    double cr = 0.0;\n"
                f"    for (int j = 0; j < {nc}; ++j) {{\n"
                f"        st->fwd_c[j] = {p}_fwd_creep_a[j] * st->fwd_c[j]"
                f" + (1.0 - {p}_fwd_creep_a[j]) * u;\n"
                f"        cr += {p}_fwd_creep_w[j] * st->fwd_c[j];\n    }}\n"
                "    y = y + cr;\n"
            )
        body.append(f"    return {p}_saturation(y, {p}_fwd_d, {p}_fwd_ws, {m}) + {p}_z_offset;\n")
        forward_body = "".join(body)
    return DelayCreepC("".join(data), "".join(fields), "".join(init), inverse_body, forward_body)
