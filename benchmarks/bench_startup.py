"""Start-up times: ``import numpy``, ``import pihyst``, ``pihyst --help``, ``python -m app --help``.

Each is a fresh interpreter (``sys.executable``) run from this checkout, the four taking turns
``--repeats`` times (default 7); the median of each is printed beside its ratio to ``import
numpy`` measured in the same run, with the load average (the machine may be shared: only the
ratios compare across runs). For where the time goes, run ``python -X importtime -c "import
pihyst"``.

Usage: ``python benchmarks/bench_startup.py [--repeats N] [--json]``
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pihyst.cli._speed import STARTUPS, format_startup_report, load_average, startup_times  # noqa: E402

#: The workbench's own start-up, beside the library's.
APP = ("python -m app --help", ("-m", "app", "--help"))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7, help="runs of each start-up (default 7)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    os.chdir(ROOT)  # `python -m app` is the checkout's app/
    load = load_average()
    res = startup_times((*STARTUPS, APP), repeats=args.repeats)
    if args.json:
        print(json.dumps({"startup": res, "load_average": load, "load_after": load_average()}, indent=2))
    else:
        print(format_startup_report(res, load))
        print(f"load average after: {' '.join(f'{v:.2f}' for v in load_average() or [])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
