"""Fleet and sweep figures (issue 23), each measured once in this run.

1. ``pihyst fit --batch`` over N simulated records (the chapter's 10 Hz identification signal on
   the simulated actuator, a different noise seed and tip load per record) with ``--jobs 1``
   and ``--jobs 2``: wall times and their ratio.
2. The per-record overhead of the batch against N single ``pihyst fit`` commands (one process
   each), and against the fit's own time (``time_s`` of the summary).
3. A sweep of ``--runs`` points (grid of loads x random noise and seeds, the no-model and
   rate-independent controllers) with ``pihyst experiment SPEC --sweep``: wall time and the
   peak memory of the command and its workers (summed RSS, which counts pages the workers
   share with the fork server once per process, and summed PSS, which splits them).

Every command runs as a subprocess (as a user runs it), sampled every 50 ms with psutil: the
user+sys CPU seconds of the command (``parent``), the fork server and the workers are reported
beside the wall times, with the serial fraction they imply (the CPU a second core cannot share:
the command's, the fork server's, and the start-up each worker pays before its first record,
taken as the extra worker CPU at ``--jobs 2``) and the ratio Amdahl's law predicts from it for
an idle machine, ``T(jobs) = serial + parallel / jobs``. The machine may be shared, so the
figures carry its load average beside them.

Beside the batch ratio, the reference measured in the same run: what two cores deliver at that
moment on the same work without any of the batch's machinery. The same fits (``fit_one`` on the
same records with the same options) run in one plain process, then split between two plain
processes started together, timed from a start signal sent once every process has imported
and read its records (``reference_ratio`` = one process / two). A batch ratio near the
reference ratio means the batch loses little to its serial part; a low reference means the
machine's other load, not the batch, held the second core. ``--repeat K`` measures K rounds,
each in the order jobs 1, reference 1, reference 2, jobs 2, and reports every round and the
medians.
Run: ``python benchmarks/bench_fleet.py [--records 40] [--seconds 3] [--runs 200] [--repeat 3]``.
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


def make_records(folder: Path, n: int, seconds: float = 3.0) -> list[Path]:
    """``n`` records of the simulated actuator: ``seconds`` of the 10 Hz identification sine after
    the ramp (0.8 s of lead-in and ramp before it, sampled at 1 kHz), tip loads 0 to 40 g, own
    noise seeds."""
    from pihyst.actuator import Actuator, ActuatorParams
    from pihyst.experiments import Sine, build_trajectory

    paths = []
    for i in range(n):
        act = Actuator(ActuatorParams(load_kg=0.04 * i / max(n - 1, 1)))
        z, _ = build_trajectory(Sine(10.0, pp_um=13.0), duration_s=seconds, lead_in_s=0.5, ramp_s=0.3,
                                dt=1e-3)
        volts = z / act.nominal_gain_um_per_v
        run = act.run(volts, seed=1000 + i)
        p = folder / f"stage{i:03d}.csv"
        np.savetxt(p, np.column_stack([volts * act.nominal_gain_um_per_v, run.displacement_um]),
                   delimiter=",", header="x_um,z_um", comments="", fmt="%.9g")
        paths.append(p)
    return paths


class Tree:
    """Samples a command and its descendants every ``period`` seconds (psutil): the last
    user+sys CPU seen of every process, by role (``parent``: the command; ``forkserver``;
    ``workers``: the fork server's children; ``other``: the resource tracker and the like), and
    the peak of the summed resident (RSS) and proportional (PSS: shared pages split between
    the processes that share them) memory."""

    def __init__(self, pid: int, period: float = 0.05, pss: bool = False) -> None:
        import psutil

        self.psutil, self.period, self.pss = psutil, period, pss
        self.root = psutil.Process(pid)
        self.cpu: dict[int, tuple[str, float]] = {}
        self.peak_rss = self.peak_pss = 0.0

    def _role(self, q, parents: dict[int, int]) -> str:
        if q.pid == self.root.pid:
            return "parent"
        try:
            cmd = " ".join(q.cmdline())
        except self.psutil.Error:
            return "other"
        if "forkserver" in cmd and parents.get(q.pid) == self.root.pid:
            return "forkserver"
        parent = parents.get(q.pid)
        if parent is not None and self.cpu.get(parent, ("",))[0] == "forkserver":
            return "workers"
        return "workers" if "spawn_main" in cmd else "other"

    def sample(self) -> None:
        try:
            procs = [self.root, *self.root.children(recursive=True)]
        except self.psutil.Error:
            return
        parents, rss, pss = {}, 0.0, 0.0
        for q in procs:
            try:
                parents[q.pid] = q.ppid()
            except self.psutil.Error:
                continue
        for q in sorted(procs, key=lambda q: q.pid != self.root.pid):
            try:
                with q.oneshot():
                    t = q.cpu_times()
                    rss += q.memory_info().rss
                    if self.pss:
                        pss += q.memory_full_info().pss
                role = self.cpu[q.pid][0] if q.pid in self.cpu else self._role(q, parents)
                self.cpu[q.pid] = (role, t.user + t.system)
            except self.psutil.Error:
                continue
        self.peak_rss, self.peak_pss = max(self.peak_rss, rss / 2**20), max(self.peak_pss, pss / 2**20)

    def by_role(self) -> dict[str, float]:
        out = {"parent": 0.0, "forkserver": 0.0, "workers": 0.0, "other": 0.0}
        for role, seconds in self.cpu.values():
            out[role] += seconds
        out["worker_processes"] = sum(role == "workers" for role, _ in self.cpu.values())
        return out


def pihyst(*args: str, pss: bool = False) -> dict:
    """Run ``python -m pihyst.cli ARGS`` sampled by :class:`Tree`: wall time, exit status,
    output, CPU by role and peak memory of the process tree in MB."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    t = time.perf_counter()
    with tempfile.TemporaryFile("w+") as log:
        p = subprocess.Popen([sys.executable, "-m", "pihyst.cli", *args], env=env, stdout=log,
                             stderr=subprocess.STDOUT, text=True)
        tree = Tree(p.pid, period=0.1 if pss else 0.05, pss=pss)
        while p.poll() is None:
            tree.sample()
            time.sleep(tree.period)
        wall = time.perf_counter() - t
        log.seek(0)
        out = {"wall_s": wall, "status": p.returncode, "output": log.read(), "cpu_s": tree.by_role(),
               "peak_rss_tree_mb": tree.peak_rss}
        if pss:
            out["peak_pss_tree_mb"] = tree.peak_pss
        return out


COLUMNS = ("--input-col", "x_um", "--output-col", "z_um", "--dt", "0.001", "--no-progress")

#: One plain process of the reference: imports, reads its records, says "ready", waits for a
#: line on stdin, fits its records with the batch's own options (``fit_one``), prints figures.
_REFERENCE = """
import json, sys, time
from pihyst.cli._batch import _options
from pihyst.cli._commands import _build_parser
from pihyst.fleet import fit_one
paths = sys.argv[1:]
args = _build_parser().parse_args(["fit", "--batch", *paths, *COLUMNS_HERE, "-o", "unused"])
options = _options(args)
data = [(p, open(p, "rb").read()) for p in paths]
fit_one(*data[-1], options)  # warm, as the fork server is: imports and kernels loaded
print("ready", flush=True)
sys.stdin.readline()
wall, cpu = time.perf_counter(), time.process_time()
for name, b in data:
    assert fit_one(name, b, options)["status"] == "ok"
print(json.dumps({"wall_s": time.perf_counter() - wall, "cpu_s": time.process_time() - cpu}), flush=True)
""".replace("COLUMNS_HERE", repr(COLUMNS[:-1]))


def reference(paths: list[Path], processes: int) -> dict:
    """The fits of ``paths`` split between ``processes`` plain processes (largest first, dealt
    in turn), started together: wall time from the start signal to the last one's end, and
    their summed CPU."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    shares = [sorted(paths, key=lambda p: -p.stat().st_size)[i::processes] for i in range(processes)]
    procs = [subprocess.Popen([sys.executable, "-c", _REFERENCE, *map(str, share)], env=env,
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True) for share in shares]
    for p in procs:
        assert p.stdout.readline().strip() == "ready"
    t = time.perf_counter()
    for p in procs:
        p.stdin.write("go\n")
        p.stdin.flush()
    figures = [json.loads(p.stdout.readline()) for p in procs]
    wall = time.perf_counter() - t
    for p in procs:
        p.wait()
    return {"wall_s": wall, "cpu_s": sum(f["cpu_s"] for f in figures), "load_average": os.getloadavg()[0]}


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


def _cpu(run: dict) -> dict:
    return {k: round(v, 3) if isinstance(v, float) else v for k, v in run["cpu_s"].items()}


def measure_round(tmp: Path, recs: list[Path], a, k: int) -> dict:
    """One round: the batch with ``--jobs 1``, the reference in one and in two processes, the
    batch with ``--jobs 2``; the figures of the module docstring."""
    runs, ref, loads = {}, {}, {}
    for step in ("jobs1", "ref1", "ref2", "jobs2"):
        loads[step] = os.getloadavg()[0]
        if step.startswith("ref"):
            ref[int(step[-1])] = reference(recs, int(step[-1]))
            continue
        jobs = int(step[-1])
        run = pihyst("fit", "--batch", str(tmp / "rec" / "*.csv"), *COLUMNS,
                     "-o", str(tmp / f"jobs{jobs}-{k}"), "--jobs", str(jobs))
        assert run["status"] == 0, run["output"]
        runs[jobs] = run
    walls = {j: r["wall_s"] for j, r in runs.items()}
    same = all((tmp / f"jobs1-{k}" / p.with_suffix(".json").name).read_bytes()
               == (tmp / f"jobs2-{k}" / p.with_suffix(".json").name).read_bytes() for p in recs)
    rows = json.loads((tmp / f"jobs1-{k}" / "summary.json").read_text())
    fit_s = float(np.mean([r["time_s"] for r in rows]))
    samples = int(np.median([r["samples"] for r in rows]))
    one, two = runs[1]["cpu_s"], runs[2]["cpu_s"]
    # CPU that a second core cannot share: the command's, the fork server's, and the start-up
    # every worker pays before its first record (the second worker's extra CPU at --jobs 2).
    # Part of that extra CPU is two busy cores slowing each other (shared caches, the other
    # load): the reference's own extra CPU in two processes measures that part.
    startup = max(two["workers"] - one["workers"], 0.0)
    inflation = ref[2]["cpu_s"] / ref[1]["cpu_s"] - 1.0
    serial = one["parent"] + one["forkserver"] + one["other"] + startup
    parallel = one["workers"] - startup
    return {
        "records": a.records, "record_samples": samples,
        "jobs1_s": walls[1], "jobs2_s": walls[2], "ratio": walls[1] / walls[2],
        "reference_1proc_s": ref[1]["wall_s"], "reference_2proc_s": ref[2]["wall_s"],
        "reference_ratio": ref[1]["wall_s"] / ref[2]["wall_s"],
        "reference_cpu_1proc_s": ref[1]["cpu_s"], "reference_cpu_2proc_s": ref[2]["cpu_s"],
        "load_average_1min": loads,
        "identical_models": same, "per_record_jobs1_s": walls[1] / a.records,
        "per_record_jobs2_s": walls[2] / a.records, "mean_fit_time_s": fit_s,
        "overhead_per_record_jobs1_s": walls[1] / a.records - fit_s,
        # user+sys CPU seconds of each role (psutil, sampled every 50 ms), and what they predict
        # for an idle machine with Amdahl's law: T(jobs) = serial + parallel / jobs
        "cpu_jobs1_s": _cpu(runs[1]), "cpu_jobs2_s": _cpu(runs[2]),
        "cpu_parent_s": one["parent"], "cpu_forkserver_s": one["forkserver"],
        "cpu_per_record_worker_s": parallel / a.records, "cpu_worker_startup_s": startup,
        "cpu_worker_startup_beyond_reference_s": max(startup - inflation * one["workers"], 0.0),
        "serial_fraction": serial / (serial + parallel),
        "predicted_idle_ratio": (serial + parallel) / (serial + parallel / 2),
        "utilisation_jobs2": sum(v for k, v in runs[2]["cpu_s"].items() if k != "worker_processes")
        / walls[2],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--records", type=int, default=40)
    ap.add_argument("--singles", type=int, default=5, help="single `pihyst fit` runs for the overhead")
    ap.add_argument("--runs", type=int, default=200, help="sweep points")
    ap.add_argument("--repeat", type=int, default=1, help="rounds of the batch figures (alternated)")
    ap.add_argument("--seconds", type=float, default=3.0,
                    help="seconds of the identification sine per record (3: a 3,800-sample record whose "
                         "fit takes about a quarter of a second; 6: 6,800 samples, about as long to fit "
                         "as the shipped NTU record's 8,027)")
    a = ap.parse_args()
    out: dict = {"cores": os.cpu_count(), "load_average_before": os.getloadavg()}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "rec").mkdir()
        recs = make_records(tmp / "rec", a.records, a.seconds)
        rounds = [measure_round(tmp, recs, a, k) for k in range(a.repeat)]
        out["batch"] = rounds[0] if a.repeat == 1 else {
            "rounds": rounds,
            "median": {key: float(np.median([r[key] for r in rounds]))
                       for key in ("ratio", "reference_ratio", "jobs1_s", "jobs2_s", "serial_fraction",
                                   "cpu_worker_startup_s", "cpu_parent_s", "cpu_forkserver_s",
                                   "predicted_idle_ratio", "overhead_per_record_jobs1_s")},
        }
        singles = []
        for p in recs[: a.singles]:
            run = pihyst("fit", str(p), *COLUMNS, "-o", str(tmp / f"single-{p.stem}.json"))
            assert run["status"] == 0, run["output"]
            singles.append(run["wall_s"])
        fit_s = float(np.mean([r["mean_fit_time_s"] for r in rounds]))
        out["single_fit_command_s"] = float(np.mean(singles))
        out["singles"] = len(singles)
        out["single_command_overhead_s"] = float(np.mean(singles)) - fit_s
        spec = tmp / "sweep.json"
        spec.write_text(json.dumps(sweep_doc(a.runs)))
        run = pihyst("experiment", str(spec), "--sweep", "-o", str(tmp / "sweep"), "--no-progress", pss=True)
        assert run["status"] == 0, run["output"]
        n = sum(1 for _ in open(tmp / "sweep" / "table.csv")) - 1
        out["sweep"] = {"points": a.runs, "rows": n, "wall_s": run["wall_s"],
                        "per_point_s": run["wall_s"] / a.runs, "peak_rss_tree_mb": run["peak_rss_tree_mb"],
                        "peak_pss_tree_mb": run["peak_pss_tree_mb"], "cpu_s": _cpu(run)}
    out["load_average_after"] = os.getloadavg()
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
