"""C header of the singularity-free feedforward controller (chapter section 6-7, eq. 22-33)."""

from __future__ import annotations

from ...ill_conditioned._singularity_free import _STATE_SIZE, SingularityFreePI
from .c_common import c_array, c_double, c_kernels, header_close, header_open
from .c_delay import predictor_c
from .c_tare import TareC, step_name, tare_c, tare_steps_c
from .text import c_comment


def _singular_data(p: str, sf: SingularityFreePI) -> list[str]:
    """Static data: the saturation inverse, Gamma2^-1, the map's constants, the forward model."""
    m = sf.model
    inv = sf.transformed_inverse
    m1, D, has_mirror, band = sf.mapping_constants
    n, nd = m.n_play, m.n_deadzone
    st0 = sf.initial_state()[:_STATE_SIZE]
    out = [f"#define {p.upper()}_N_PLAY {n}\n#define {p.upper()}_N_DEADZONE {nd}\n\n"]
    out.append(f"/* saturation inverse (eq. 13) of the desired output, in {c_comment(m.output_unit)} */\n")
    out.append(c_array(f"{p}_sat_inv_d", sf.saturation_inverse[0]))
    out.append(c_array(f"{p}_sat_inv_ws", sf.saturation_inverse[1]))
    out.append(f"/* Gamma2^-1 (eq. 13 of the transformed model, eq. 23 with c = {sf.c!r}) */\n")
    out.append(c_array(f"{p}_inv_r", inv.r))
    out.append(c_array(f"{p}_inv_w", inv.w))
    out.append(c_array(f"{p}_inv_y0", inv.y0))
    out.append("/* the z-y map (Table 3 and 4): m1 = phi(x1), D = b2 - a2; initial map state */\n")
    out.append(
        f"static const double {p}_m1 = {c_double(m1)};\nstatic const double {p}_D = {c_double(D)};\n"
        f"static const double {p}_band = {c_double(band)};\n"
        f"static const int {p}_has_mirror = {int(has_mirror)};\n"
    )
    out.append(c_array(f"{p}_map0", st0))
    out.append("/* forward model (eq. 9) */\n")
    out.append(c_array(f"{p}_fwd_r", m.r))
    out.append(c_array(f"{p}_fwd_w", m.w))
    out.append(c_array(f"{p}_fwd_d", m.d))
    out.append(c_array(f"{p}_fwd_ws", m.ws))
    out.append(f"static const double {p}_x_offset = {c_double(m.x_offset)};\n")
    out.append(f"static const double {p}_z_offset = {c_double(m.z_offset)};\n")
    return out


def _singular_state(p: str, n: int, pfield: str, pinit: str, t: TareC) -> str:
    """The state struct and ``<p>_init``."""
    return f"""
typedef struct {{
    double map[{_STATE_SIZE}];  /* phase, sigma, f, y anchor, z anchor, K, y extreme, turn up, turn down */
    double inv_s[{n}];  /* Gamma2^-1 play states */
    double fwd_s[{n}];  /* forward play states */{pfield}{t.fields}
}} {p}_state;

static inline void {p}_init({p}_state *st)
{{
    for (int i = 0; i < {_STATE_SIZE}; ++i) st->map[i] = {p}_map0[i];
    for (int i = 0; i < {n}; ++i) {{
        st->inv_s[i] = {p}_inv_y0[i];
        st->fwd_s[i] = 0.0;
    }}{pinit}{t.init}
}}
"""


def _map_step(p: str) -> str:
    """``<p>_map_step``: one sample of the z-y map, in the steps of the compiled map kernel."""
    return f"""
/* One sample of the z-y map (same steps as pihyst.singular._map_kernel). */
static inline double {p}_map_step(double *q, double yk)
{{
    double phase = q[0], sigma = q[1], f = q[2], ya = q[3], za = q[4], K = q[5], yx = q[6];
    double turn_up = q[7], turn_down = q[8], zk = 0.0;
    for (int it = 0; it < 3; ++it) {{
        if (phase == 0.0) {{
            double mu = -sigma;
            if (mu * (yk - yx) > 0.0) yx = yk;
            if (mu * (yx - yk) > {p}_band) {{
                if (f == 2.0) {{
                    if (sigma > 0.0) turn_down = yx - 2.0 * {p}_m1;
                    else turn_up = yx + 2.0 * {p}_m1;
                }}
                phase = 1.0;
                K = za - ya + sigma * f * {p}_D;
                yx = yk;
                continue;
            }}
            double y_end = ya + sigma * f * {p}_m1, yc = yk;
            if (mu * (yk - y_end) > 0.0) yc = y_end;
            zk = za + ya - yc;
            break;
        }}
        double turn = sigma > 0.0 ? turn_up : turn_down;
        if ({p}_has_mirror && sigma * (yk - turn) >= -{p}_band) {{
            zk = yk + K;
            ya = yk;
            za = zk;
            sigma = -sigma;
            f = 2.0;
            phase = 0.0;
            yx = yk;
            break;
        }}
        if (sigma * (yk - yx) > 0.0) {{
            yx = yk;
        }} else if (sigma * (yx - yk) > {p}_band) {{
            if ({p}_has_mirror) {{
                if (sigma > 0.0) turn_up = yx + 2.0 * {p}_m1;
                else turn_down = yx - 2.0 * {p}_m1;
            }}
            ya = yx;
            za = yx + K;
            sigma = -sigma;
            f = 2.0;
            K = K + sigma * 2.0 * {p}_D;
            yx = yk;
        }}
        zk = yk + K;
        break;
    }}
    q[0] = phase; q[1] = sigma; q[2] = f; q[3] = ya; q[4] = za; q[5] = K; q[6] = yx;
    q[7] = turn_up; q[8] = turn_down;
    return zk;
}}
"""


def _singular_steps(p: str, sf: SingularityFreePI, pstmt: str, tare) -> str:
    """The controller's step (saturation inverse, map, Gamma2^-1, the delay's predictor) and forward step."""
    m = sf.model
    n, nd = m.n_play, m.n_deadzone
    ret = f"return {p}_play_sum(z, {p}_inv_r, {p}_inv_w, st->inv_s, {n}) + {p}_x_offset;"
    if sf.delay > 0:
        ret = (
            f"double x = {p}_play_sum(z, {p}_inv_r, {p}_inv_w, st->inv_s, {n}) + {p}_x_offset;\n"
            + pstmt + "    return xh;"
        )
    return f"""
/* Feedforward controller: desired output -> S^-1 -> y -> z (map) -> Gamma2^-1 -> input x. */
static inline double {step_name(p, "inverse_step", tare)}({p}_state *st, double target)
{{
    double y = {p}_saturation(target - {p}_z_offset, {p}_sat_inv_d, {p}_sat_inv_ws, {nd});
    double z = {p}_map_step(st->map, y);
    {ret}
}}

/* Forward model: actuator input x -> predicted output (eq. 9). */
static inline double {step_name(p, "forward_step", tare)}({p}_state *st, double x)
{{
    double y = {p}_play_sum(x - {p}_x_offset, {p}_fwd_r, {p}_fwd_w, st->fwd_s, {n});
    return {p}_saturation(y, {p}_fwd_d, {p}_fwd_ws, {nd}) + {p}_z_offset;
}}
"""


def export_c_header(sf: SingularityFreePI, prefix: str, tare=None) -> str:
    """A self-contained C99 header of the controller (``pihyst.files.export.export_c`` calls this).

    ``<prefix>_inverse_step(&st, z)`` is the whole chain of :meth:`SingularityFreePI.run`
    (saturation inverse, the z-y map, ``Gamma2^{-1}``), in the kernels' order of operations;
    ``<prefix>_forward_step(&st, x)`` is the forward model, for simulation and checks (without
    the delay). With a ``delay`` the command is advanced by the causal predictor. With a ``tare``
    (:class:`pihyst.model.Tare`) both steps are re-zeroed (:mod:`pihyst.files.export.c_tare`).
    """
    p = prefix
    t = tare_c(p, tare, c_comment(sf.model.output_unit))
    pdata, pfield, pinit, pstmt = predictor_c(p, sf.delay, sf.dt, prev="x_prev", u="x", out="xh",
                                              what="commands")
    what = "singularity-free feedforward controller (chapter section 6-7, eq. 22-33)"
    out = [header_open(p, sf, what, t.note), *_singular_data(p, sf), pdata, t.data, c_kernels(p),
           _singular_state(p, sf.model.n_play, pfield, pinit, t), _map_step(p),
           _singular_steps(p, sf, pstmt, tare), tare_steps_c(p, tare, ("inverse_step", "forward_step")),
           header_close(p)]
    return "".join(out)
