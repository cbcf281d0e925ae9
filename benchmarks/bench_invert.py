"""Speed of eq. 13 (``invert_play``): the linear form against the printed quadratic one.

Run ``python benchmarks/bench_invert.py``. For n thresholds, prints the time of
:func:`pihyst.model.invert_play` (cumulative sums) and of the term-by-term formula as printed
(the reference, measured in the same run up to 20,000 thresholds), their ratio, and the
largest relative difference of the results.
"""

from __future__ import annotations

import time

import numpy as np

from pihyst.model._modified import invert_play


def printed(r, w, y0):
    rp = np.array([np.sum(w[: i + 1] * (r[i] - r[: i + 1])) for i in range(r.size)])
    y0p = np.array([np.sum(w[: i + 1]) * y0[i] + np.sum(w[i + 1:] * y0[i + 1:]) for i in range(r.size)])
    return rp, y0p


def timed(fn, *args):
    t = time.perf_counter()
    out = fn(*args)
    return time.perf_counter() - t, out


def main() -> None:
    rng = np.random.default_rng(0)
    print(f"{'n':>9} {'linear (s)':>11} {'printed (s)':>12} {'ratio':>8} {'max rel diff':>13}")
    for n in (1_000, 5_000, 20_000, 100_000, 900_000):
        r = np.concatenate([[0.0], np.cumsum(rng.uniform(0.01, 1.0, n - 1))])
        w = rng.uniform(0.01, 1.0, n)
        y0 = rng.normal(size=n)
        t_lin, (rp, _wp, y0p) = timed(invert_play, r, w, y0)
        if n <= 20_000:
            t_ref, (rr, yr) = timed(printed, r, w, y0)
            diff = max(np.max(np.abs(rp - rr) / np.maximum(np.abs(rr), 1e-300)),
                       np.max(np.abs(y0p - yr)) / np.max(np.abs(yr)))
            print(f"{n:>9} {t_lin:>11.4f} {t_ref:>12.3f} {t_ref / t_lin:>8.0f} {diff:>13.2e}")
        else:
            print(f"{n:>9} {t_lin:>11.4f} {'-':>12} {'-':>8} {'-':>13}")


if __name__ == "__main__":
    main()
