"""Fleet and sweep figures (issue 23), each measured once in this run.

1. ``pihyst fit --batch`` over N simulated records (the chapter's 10 Hz identification signal on
   the simulated actuator, a different noise seed and tip load per record) with ``--jobs 1``
   and ``--jobs 2``: wall times and their ratio.
2. The per-record overhead of the batch against N single ``pihyst fit`` commands (one process
   each), and against the fit's own time (``time_s`` of the summary).
3. A sweep of ``--runs`` points (grid of loads x random noise and seeds, the no-model and
   rate-independent controllers) with ``pihyst experiment SPEC --sweep``: wall time and the
   peak resident memory of the command and its workers.

Every command runs as a subprocess (as a user runs it); the machine is shared, so the figures
carry its load average beside them. Run: ``python benchmarks/bench_fleet.py [--records 40]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def make_records(folder: Path, n: int) -> list[Path]:
    """``n`` records of the simulated actuator: 3 s of the 10 Hz identification sine after the
    ramp, tip loads 0 to 40 g, own noise seeds."""
    from pihyst.actuator import Actuator, ActuatorParams
    from pihyst.experiments import Sine, build_trajectory

    paths = []
    for i in range(n):
        act = Actuator(ActuatorParams(load_kg=0.04 * i / max(n - 1, 1)))
        z, _ = build_trajectory(Sine(10.0, pp_um=13.0), duration_s=3.0, lead_in_s=0.5, ramp_s=0.3,
                                dt=1e-3)
        volts = z / act.nominal_gain_um_per_v
        run = act.run(volts, seed=1000 + i)
        p = folder / f"stage{i:03d}.csv"
        np.savetxt(p, np.column_stack([volts * act.nominal_gain_um_per_v, run.displacement_um]),
                   delimiter=",", header="x_um,z_um", comments="", fmt="%.9g")
        paths.append(p)
    return paths


def pihyst(*args: str, memory: bool = False) -> tuple[float, int, str, float | None]:
    """Run ``python -m pihyst.cli ARGS``; wall time, exit status, output, and (``memory``, with
    psutil) the peak of the summed resident memory of the command and its workers in MB,
    sampled every 50 ms."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    t = time.perf_counter()
    with tempfile.TemporaryFile("w+") as log:
        p = subprocess.Popen([sys.executable, "-m", "pihyst.cli", *args], env=env, stdout=log,
                             stderr=subprocess.STDOUT, text=True)
        peak = None
        if memory:
            import psutil

            peak = 0.0
            root = psutil.Process(p.pid)
            while p.poll() is None:
                try:
                    procs = [root, *root.children(recursive=True)]
                    peak = max(peak, sum(q.memory_info().rss for q in procs) / 2**20)
                except psutil.Error:
                    pass
                time.sleep(0.05)
        p.wait()
        wall = time.perf_counter() - t
        log.seek(0)
        return wall, p.returncode, log.read(), peak


COLUMNS = ("--input-col", "x_um", "--output-col", "z_um", "--dt", "0.001", "--no-progress")


def sweep_doc(runs: int) -> dict:
    from pihyst.experiments import Sine, get_experiment

    spec = get_experiment("table1").replace(signals=(Sine(10.0),), controllers=("no-model",),
                                            protocols=("steady",), duration_s=1.0, repeats=1)
    doc = spec.to_dict()
    loads = [0.0, 0.01, 0.02, 0.03, 0.04]
    doc["sweep"] = {
        "grid": {"actuator.load_kg": loads, "controllers": ["no-model", "rate-independent"]},
        "random": {"samples": runs // (2 * len(loads)), "seed": 11,
                   "params": {"actuator.noise_um": {"uniform": [0.001, 0.01]},
                              "seed": {"integers": [0, 10**6]}}},
    }
    return doc


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--records", type=int, default=40)
    ap.add_argument("--singles", type=int, default=5, help="single `pihyst fit` runs for the overhead")
    ap.add_argument("--runs", type=int, default=200, help="sweep points")
    a = ap.parse_args()
    out: dict = {"cores": os.cpu_count(), "load_average_before": os.getloadavg()}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "rec").mkdir()
        recs = make_records(tmp / "rec", a.records)
        walls = {}
        for jobs in (1, 2):
            wall, status, text, _ = pihyst("fit", "--batch", str(tmp / "rec" / "*.csv"), *COLUMNS,
                                        "-o", str(tmp / f"jobs{jobs}"), "--jobs", str(jobs))
            assert status == 0, text
            walls[jobs] = wall
        same = all((tmp / "jobs1" / p.with_suffix(".json").name).read_bytes()
                   == (tmp / "jobs2" / p.with_suffix(".json").name).read_bytes() for p in recs)
        rows = json.loads((tmp / "jobs1" / "summary.json").read_text())
        fit_s = float(np.mean([r["time_s"] for r in rows]))
        singles = []
        for p in recs[: a.singles]:
            wall, status, text, _ = pihyst("fit", str(p), *COLUMNS, "-o", str(tmp / f"single-{p.stem}.json"))
            assert status == 0, text
            singles.append(wall)
        out["batch"] = {
            "records": a.records, "jobs1_s": walls[1], "jobs2_s": walls[2], "ratio": walls[1] / walls[2],
            "identical_models": same, "per_record_jobs1_s": walls[1] / a.records,
            "per_record_jobs2_s": walls[2] / a.records, "mean_fit_time_s": fit_s,
            "single_fit_command_s": float(np.mean(singles)), "singles": len(singles),
        }
        out["batch"]["overhead_per_record_jobs1_s"] = walls[1] / a.records - fit_s
        out["batch"]["single_command_overhead_s"] = float(np.mean(singles)) - fit_s
        spec = tmp / "sweep.json"
        spec.write_text(json.dumps(sweep_doc(a.runs)))
        wall, status, text, peak = pihyst("experiment", str(spec), "--sweep", "-o", str(tmp / "sweep"),
                                          "--no-progress", memory=True)
        assert status == 0, text
        n = sum(1 for _ in open(tmp / "sweep" / "table.csv")) - 1
        out["sweep"] = {"points": a.runs, "rows": n, "wall_s": wall, "per_point_s": wall / a.runs,
                        "peak_rss_tree_mb": peak}
    out["load_average_after"] = os.getloadavg()
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
