"""Speed of the exact inverse against the forward model and a plain loop, in the same run.

Run ``python benchmarks/bench_exact_inverse.py``. It times, on one ill-conditioned model
(10 play operators, first slope negative) and one non-periodic input with minor loops: the
forward kernel (eq. 9), the exact inverse kernel, the singularity-free controller on a periodic
loop, and the plain-Python reference loop of the exact inverse; it prints samples per second
and the ratios. Compilation (or cache loading) is done before timing.
"""

from __future__ import annotations

import numpy as np

from pihyst import ModifiedPI
from pihyst.cli._speed import best_time
from pihyst.ill_conditioned._exact_inverse import ExactInverse, exact_inverse_reference
from pihyst.ill_conditioned._singularity_free import SingularityFreePI


def main() -> None:
    rng = np.random.default_rng(0)
    r = 6.0 * (np.arange(10) / 9) ** 1.5
    W = np.concatenate([[-0.3], np.linspace(0.2, 1.2, 9)])
    m = ModifiedPI(r=r, w=np.diff(W, prepend=0.0), d=[0.0, 4.0], ws=[1.0, 0.3])
    n = 200_000
    x = 6.0 * (1 + np.sin(np.cumsum(rng.normal(0, 0.02, n)) * 3))
    target = m(x)
    inv = ExactInverse(m)
    t_loop = np.arange(n) / 1000.0
    loop = 6.0 * (1 - np.abs(2 * ((8.0 * t_loop) % 1) - 1)) * 2
    sf = SingularityFreePI(m, x_max=12.0)
    loop_target = m(loop)
    inv(target[:10])
    sf(loop_target[:10])

    t_fwd = best_time(lambda: m(x), 5)
    t_inv = best_time(lambda: inv(target), 5)
    t_sf = best_time(lambda: sf(loop_target), 5)
    n_ref = 5_000
    t_ref = best_time(lambda: exact_inverse_reference(target[:n_ref], m), 1) * n / n_ref
    err = np.abs(m(inv(target)) - target).max() / np.ptp(target)

    def rate(t: float) -> str:
        return f"{n / t / 1e6:7.2f} M samples/s"

    print(f"model: {m.n_play} play, {m.n_deadzone} dead-zone operators; {n:,} samples")
    print(f"forward kernel          {rate(t_fwd)}")
    print(f"exact inverse kernel    {rate(t_inv)}   {t_inv / t_fwd:5.1f}x the forward time")
    print(f"singularity-free (loop) {rate(t_sf)}   {t_sf / t_fwd:5.1f}x the forward time")
    print(
        f"exact inverse, plain loop {n / t_ref / 1e3:7.1f} k samples/s (timed on {n_ref:,}) "
        f"-> kernel is {t_ref / t_inv:,.0f}x faster"
    )
    print(f"exact inverse output error: {err:.1e} of the range")


if __name__ == "__main__":
    main()
