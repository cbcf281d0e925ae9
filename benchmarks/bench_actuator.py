"""Real-time factor of the simulated actuator (simulated seconds per wall-clock second), beside
the reference loop it replaced, measured in the same run.

Run ``python benchmarks/bench_actuator.py [--rounds N]``. For each bench it alternates the
compiled batch loop (``Actuator.run``) and the reference (``pihyst.actuator._reference``, the
original loop and its NumPy converters), one run each per round, and prints the median real-time
factor of each over the rounds and their ratio, by the wall clock and by this process's CPU time
(which other processes on a shared machine slow less). The first (compiling or cache-loading)
calls are timed apart. The load average is printed beside the figures: on a shared machine the
absolute factors move with it, the ratio much less.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from pihyst.actuator._reference import reference_run
from pihyst.actuator._simulator import Actuator, ActuatorParams

SECONDS = 5.0


def benches() -> list[tuple[str, ActuatorParams]]:
    """The benches timed: the default, a heavy tip load, and a new session (pre-history)."""
    session = ActuatorParams().new_session(1, pre_history=((8.0, 2.0), (0.0, 1.0)))
    return [("default", ActuatorParams()), ("heavy load", ActuatorParams.heavy_load()),
            ("new session", session)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=15, help="alternating rounds per bench")
    rounds = parser.parse_args().rounds
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())} on {os.cpu_count()} cores")
    for label, params in benches():
        act = Actuator(params)
        t = np.arange(round(SECONDS / params.dt)) * params.dt
        volts = 5.0 - 4.0 * np.cos(2 * np.pi * 10.0 * t)
        simulated = SECONDS + sum(s for _, s in params.pre_history)
        t0 = time.perf_counter()
        act.run(volts, seed=0)
        first_new = time.perf_counter() - t0
        t0 = time.perf_counter()
        reference_run(act, volts, seed=0)
        first_ref = time.perf_counter() - t0
        times = {(who, clock): [] for who in ("new", "ref") for clock in ("wall", "cpu")}
        for i in range(rounds):
            for who in ("new", "ref"):
                w0, c0 = time.perf_counter(), time.process_time()
                if who == "new":
                    act.run(volts, seed=i)
                else:
                    reference_run(act, volts, seed=i)
                times[who, "cpu"].append(time.process_time() - c0)
                times[who, "wall"].append(time.perf_counter() - w0)
        print(f"{label}: {simulated:g} s at 1 kHz x {params.substeps} sub-steps, medians of {rounds} "
              f"(first calls {first_new:.2f} s compiled, {first_ref:.2f} s reference)")
        for clock in ("wall", "cpu"):
            t_new, t_ref = (statistics.median(times[who, clock]) for who in ("new", "ref"))
            print(f"  {clock:4s}: compiled {1e3 * t_new:6.2f} ms = {simulated / t_new:6,.0f}x real time, "
                  f"reference {1e3 * t_ref:6.2f} ms = {simulated / t_ref:5,.0f}x, ratio {t_ref / t_new:.2f}")
    print(f"load average after:  {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
