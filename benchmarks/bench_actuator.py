"""Real-time factor of the simulated actuator (simulated seconds per wall-clock second), beside
the reference loop it replaced, measured in the same run.

Run ``python benchmarks/bench_actuator.py [--rounds N] [--json]``. For each bench (the default,
a heavy tip load, a new session with a pre-history) it alternates the compiled batch loop
(``Actuator.run``) and the reference (``pihyst.actuator._reference``, the original loop and its
NumPy converters), one run each per round, and prints the median real-time factor of each over
the rounds (default 7) and their ratio, by the wall clock and by this process's CPU time (which
other processes on a shared machine slow less). The first (compiling or cache-loading) calls
are timed apart. The load average is printed beside the figures: on a shared machine the
absolute factors move with it, the ratio much less. ``pihyst bench`` prints the same figures
(``pihyst.cli._speed.simulator_speed``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pihyst.cli._speed import format_simulator_report, simulator_speed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7, help="alternating rounds per bench (default 7)")
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per run (default 5)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    res = simulator_speed(seconds=args.seconds, rounds=args.rounds)
    print(json.dumps(res, indent=2) if args.json else format_simulator_report(res))


if __name__ == "__main__":
    main()
