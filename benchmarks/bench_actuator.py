"""Real-time factor of the simulated actuator: simulated seconds per wall-clock second.

Run ``python benchmarks/bench_actuator.py``; the first (compiling or cache-loading) call is
reported separately from the steady timing.
"""

from __future__ import annotations

import time

import numpy as np

from pihyst.actuator._simulator import Actuator, ActuatorParams


def main() -> None:
    for label, params in (("default", ActuatorParams()), ("heavy load", ActuatorParams.heavy_load())):
        act = Actuator(params)
        t = np.arange(5000) * params.dt
        volts = 5.0 - 4.0 * np.cos(2 * np.pi * 10.0 * t)
        t0 = time.perf_counter()
        act.run(volts, seed=0)
        first = time.perf_counter() - t0
        reps = 20
        t0 = time.perf_counter()
        for i in range(reps):
            act.run(volts, seed=i)
        each = (time.perf_counter() - t0) / reps
        print(
            f"{label:10s}: 5 s at 1 kHz x {params.substeps} sub-steps in {1e3 * each:.2f} ms "
            f"-> {5.0 / each:,.0f}x real time (first call {first:.2f} s)"
        )


if __name__ == "__main__":
    main()
