"""Speed of the rate-dependent kernels (eq. 19 forward, eq. 20-21 inverse) on 10^6 samples.

Run ``python benchmarks/bench_rate.py``. Each compiled kernel is timed on 10^6 samples and
compared with the plain per-sample numpy loop of :mod:`pihyst.rate` measured in
the same run (on fewer samples, per sample, since it is slow); the real-time step of the
inverse is reported as a share of a 1 ms control period. The model with a loop delay (2.6
samples) and creep runs its one fused compiled pass; the reference beside it, timed in the same
run on the same samples, is the path before it (the delay line or predictor as NumPy passes
around the creep kernel, tests/test_fused.py).
"""

from __future__ import annotations

import numpy as np

from pihyst.cli._speed import best_time
from pihyst.model import Creep
from pihyst.model._operators import thresholds_uniform
from pihyst.rate import RateDependentPI
from pihyst.rate import _kernels as rk

SAMPLES = 1_000_000
REFERENCE_SAMPLES = 20_000


def bench_model() -> RateDependentPI:
    """10 play and 4 dead-zone operators over 12.5 um, slopes moving by up to 30 % at 800 um/s."""
    W = np.array([0.55, 0.75, 0.85, 0.95, 1.02, 1.08, 1.12, 1.15, 1.18, 1.2])
    c = np.array([-2.5, -2.0, -1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.0, 1.0]) * 1e-4
    return RateDependentPI(
        r=thresholds_uniform(14.0, 10), w=np.diff(W, prepend=0.0), c=c, v_max=800.0,
        d=[0.0, 4.0, 8.0, 12.0], ws=[1.0, -0.05, -0.05, -0.03],
    )



def main() -> None:
    rk.warm_up()
    m = bench_model()
    inv = m.inverse()
    t = np.arange(SAMPLES) * m.dt
    # Modulated 1, 10 and 19 Hz sinusoids over about 0-12.5 um (the chapter's Fig. 15 kind).
    x = 6.4 + sum(a * np.sin(2 * np.pi * f * t + p) * (1 + 0.3 * np.sin(2 * np.pi * 0.2 * f * t))
                  for a, f, p in ((2.5, 1.0, 0.0), (1.5, 10.0, 1.0), (1.0, 19.0, 2.0)))
    z = m(x)
    v = m.input_rate(x)
    n_ref = REFERENCE_SAMPLES
    d_inv, ws_inv = inv.saturation_inverse

    rows = []
    fast = best_time(lambda: m(x), 5)
    ref = best_time(lambda: rk.rate_forward_reference(
        x[:n_ref], m.r, m.w, m.c, m.v_max, m.dt, m.initial_state(), m.d, m.ws), 1)
    rows.append(("forward (eq. 19)", fast, ref))
    for label, rate in (("inverse, desired rate", "desired"), ("inverse, given rate", v)):
        fast = best_time(lambda rate=rate: inv(z, rate=rate), 5)
        ref_rate = rate if isinstance(rate, str) else rate[:n_ref]
        ref = best_time(lambda ref_rate=ref_rate: rk.rate_inverse_reference(
            z[:n_ref], ref_rate, m.r, m.w, m.c, m.v_max, m.dt, inv.initial_state(), d_inv, ws_inv,
        ), 1)
        rows.append((f"{label} (eq. 20-21)", fast, ref))

    print(f"rate-dependent modified PI, {m.n_play} play + {m.n_deadzone} dead-zone operators, "
          f"{SAMPLES:,} samples (reference: plain per-sample numpy loop on {n_ref:,} samples)")
    for label, fast, ref in rows:
        per_fast = fast / SAMPLES
        per_ref = ref / n_ref
        print(f"  {label:38s} {fast * 1e3:8.1f} ms  {1e9 * per_fast:7.1f} ns/sample  "
              f"reference {1e9 * per_ref:9.0f} ns/sample  x{per_ref / per_fast:,.0f}")

    rows = []
    md = m.replace(delay=2.6 * m.dt, creep=Creep([0.05, 2.0], [0.03, 0.02]))
    invd = md.inverse()
    zd = md(x)

    def old_forward():
        s = md.initial_state()
        layout = md.state_layout
        xin = md._shifted_input(x, s, True)
        rk.rate_forward_creep(xin, *md._kernel_args(s[: layout.base]), md.creep_poles, md.creep_weights,
                              s[layout.creep_slice], np.empty(x.size))

    def old_inverse():
        s = invd.initial_state()
        layout = invd.state_layout
        zin = invd._shifted_input(zd, s, True)
        r, _, c, v_max, dt = invd.kernel_parameters
        rk.rate_inverse_creep(zin, np.zeros(zd.size), rk.MODE_DESIRED, r, invd._Wg, c, v_max, dt,
                              s[: layout.base], *invd.output_parameters, invd.creep_poles,
                              invd.creep_weights, s[layout.creep_slice], np.empty(zd.size))

    md(x[:100])
    invd(zd[:100])
    old_forward()
    old_inverse()
    rows.append(("forward (eq. 19)", best_time(lambda: md(x), 5), best_time(old_forward, 5)))
    rows.append(("inverse, desired rate (eq. 20-21)", best_time(lambda: invd(zd), 5),
                 best_time(old_inverse, 5)))
    print(f"with a delay of 2.6 samples and 2 creep operators, {SAMPLES:,} samples: one fused compiled "
          "pass (reference: the NumPy delay line or predictor around the creep kernel, same run)")
    for label, fast, ref in rows:
        print(f"  {label:38s} {fast * 1e3:8.1f} ms  {1e9 * fast / SAMPLES:7.1f} ns/sample  "
              f"reference {1e9 * ref / SAMPLES:7.1f} ns/sample  x{ref / fast:.2f}")

    steps = 20_000
    stepper = inv.stepper()
    zs = z[:steps]

    def run_steps():
        for zk in zs:
            stepper.step(zk)

    per_step = best_time(run_steps, 3) / steps
    print(f"  real-time inverse step (Python call per sample): {1e6 * per_step:.2f} us "
          f"= {100 * per_step / 1e-3:.2f} % of a 1 ms period")


if __name__ == "__main__":
    main()
