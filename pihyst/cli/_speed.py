"""``pihyst bench``: speed of the compiled kernels against plain per-sample numpy loops.

Every figure comes with a ratio against a reference measured in the same run, since
these machines are shared and noisy; no figure is asserted in a test.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from ..errors import PihystError
from ..identification._fit import fit
from ..model import _kernels as kernels
from ..model._modified import ModifiedPI


def bench_model() -> ModifiedPI:
    """The chapter's structure: 10 play and 4 dead-zone operators, well-conditioned."""
    r = np.linspace(0.0, 6.0, 10)
    w = np.array([0.6, 0.12, 0.1, 0.08, 0.07, 0.06, 0.05, 0.04, 0.03, 0.02])
    return ModifiedPI(r=r, w=w, d=[0.0, 3.0, 6.0, 9.0], ws=[1.0, -0.05, -0.08, -0.1])


def inputs(n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """A smooth 10 Hz sinusoid and a noisy random walk, both over about 0-12.5 um at 1 kHz."""
    t = np.arange(n) * 1e-3
    walk = np.cumsum(rng.normal(0.0, 0.2, n))
    walk = 6.25 + 6.25 * np.sin(walk / max(np.std(walk), 1e-9))
    return {"sinusoid": 6.25 - 6.25 * np.cos(2 * np.pi * 10 * t), "random-walk": walk}


def best_time(fn, repeats: int) -> float:
    """The shortest of ``repeats`` wall-clock timings of ``fn()``, in seconds."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _numpy_play_bank(x, r):
    s = np.zeros_like(r)
    out = np.empty((x.size, r.size))
    for k, xk in enumerate(x):
        s = np.maximum(xk - r, np.minimum(xk + r, s))
        out[k] = s
    return out


# -- the model's own exported C header, compiled with the system compiler ------------------
#: The driver: reads the input samples (raw float64) from a file, runs the forward or inverse
#: step loop ``repeats`` times from the initial state, keeps the best CPU time
#: (CLOCK_PROCESS_CPUTIME_ID) and writes the last run's output, so no work can be optimised away.
C_DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "model.h"

static double cpu_seconds(void)
{
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(int argc, char **argv)
{
    if (argc != 5) return 2;
    int inverse = argv[1][0] == 'i';
    int repeats = atoi(argv[4]);
    FILE *f = fopen(argv[2], "rb");
    if (!f) return 3;
    fseek(f, 0, SEEK_END);
    long n = ftell(f) / (long)sizeof(double);
    fseek(f, 0, SEEK_SET);
    double *in = malloc((size_t)(n > 0 ? n : 1) * sizeof(double));
    double *out = malloc((size_t)(n > 0 ? n : 1) * sizeof(double));
    if (!in || !out || fread(in, sizeof(double), (size_t)n, f) != (size_t)n) return 4;
    fclose(f);
    double best = 1e300;
    for (int r = 0; r < repeats; ++r) {
        pihyst_state st;
        pihyst_init(&st);
        double t0 = cpu_seconds();
        if (inverse)
            for (long k = 0; k < n; ++k) out[k] = pihyst_inverse_step(&st, in[k]);
        else
            for (long k = 0; k < n; ++k) out[k] = pihyst_forward_step(&st, in[k]);
        double t = cpu_seconds() - t0;
        if (t < best) best = t;
    }
    f = fopen(argv[3], "wb");
    if (!f || fwrite(out, sizeof(double), (size_t)n, f) != (size_t)n) return 5;
    fclose(f);
    printf("%.9e\n", best);
    return 0;
}
"""


def c_compiler() -> str | None:
    """The C compiler on PATH (``cc``, else ``gcc``), or None."""
    return shutil.which("cc") or shutil.which("gcc")


def best_cpu_time(fn, repeats: int) -> float:
    """The shortest of ``repeats`` CPU-time (``time.process_time``) timings of ``fn()``, in s."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def c_comparison(model: ModifiedPI, signals: dict[str, np.ndarray], *, repeats: int = 7) -> dict:
    """Time the model's exported C header (``cc -O2``) and the numba kernels on the same inputs.

    For each named input ``x`` of ``signals``: the forward step loop on ``x`` and the inverse
    step loop on ``z = model(x)``, both from the initial state; the kernel side is the model's
    compiled pass (:meth:`~pihyst.model.ModifiedPI.run_into`: the plain kernel, or the fused one
    with the delay line or predictor and the creep inside). Both sides are CPU time, best of
    ``repeats`` runs that alternate between C and kernel. Returns ``{"available": False,
    "reason": ...}`` without a working C compiler, else the compiler, its flags and
    ``signals[name][direction]`` (``"forward"``, ``"inverse"``) with ``c_ns_per_sample``,
    ``kernel_ns_per_sample``, ``ratio`` (kernel / C) and ``max_abs_diff`` between the two
    outputs, and ``worst_ratio`` over all of them.

    Raises
    ------
    PihystError
        When the C and kernel outputs differ by more than 1e-9.
    """
    from ..files.export import export_c

    cc = c_compiler()
    if cc is None:
        return {"available": False, "reason": "no C compiler (cc or gcc) on PATH"}
    inv = model.inverse()
    flags = ["-std=c99", "-O2", "-D_POSIX_C_SOURCE=199309L"]
    res: dict = {"available": True, "compiler": cc, "flags": " ".join(flags), "repeats": repeats,
                 "timer": "CPU time, best of alternated runs", "signals": {}}
    with tempfile.TemporaryDirectory(prefix="pihyst-bench-") as tmp:
        folder = Path(tmp)
        (folder / "model.h").write_text(export_c(model))
        (folder / "driver.c").write_text(C_DRIVER)
        exe = folder / "driver"
        build = subprocess.run([cc, *flags, "-o", str(exe), str(folder / "driver.c")],
                               capture_output=True, text=True)
        if build.returncode != 0:
            return {"available": False,
                    "reason": f"{cc} failed on the exported header: {build.stderr.strip()[:300]}"}
        for sig, x in signals.items():
            x = np.ascontiguousarray(x, dtype=float)
            z = model(x)
            out = np.empty_like(x)
            # The compiled pass from the initial state, as the C driver runs it: the plain kernel,
            # or with a delay and creep the fused one (delay line or predictor and creep inside).
            cases = {
                "forward": (x, lambda x=x, out=out: model.run_into(x, model.initial_state(), out)),
                "inverse": (z, lambda z=z, out=out: inv.run_into(z, inv.initial_state(), out)),
            }
            rows = {}
            for name, (data, run_kernel) in cases.items():
                src, dst = folder / f"{name}.in", folder / f"{name}.out"
                data.tofile(src)
                # C and kernel runs alternate, so that both see the same load of a shared machine.
                t_c = t_k = np.inf
                for _ in range(repeats):
                    proc = subprocess.run([str(exe), name[0], str(src), str(dst), "1"],
                                          capture_output=True, text=True, check=True)
                    t_c = min(t_c, float(proc.stdout))
                    t_k = min(t_k, best_cpu_time(run_kernel, 1))
                c_out = np.fromfile(dst, dtype=float)
                diff = float(np.max(np.abs(c_out - out))) if x.size else 0.0
                if not diff <= 1e-9:
                    raise PihystError(f"the compiled C header and the kernel disagree on the {sig} "
                                      f"{name} run by {diff:.3g} (more than 1e-9)")
                per = max(x.size, 1)
                rows[name] = {
                    "c_ns_per_sample": 1e9 * t_c / per,
                    "kernel_ns_per_sample": 1e9 * t_k / per,
                    "ratio": t_k / t_c if t_c > 0 else float("nan"),
                    "max_abs_diff": diff,
                }
                # The public call (validation, state copy, fresh output array) for comparison.
                call = (lambda x=x: model(x)) if name == "forward" else (lambda z=z: inv(z))
                rows[name]["call_ns_per_sample"] = 1e9 * best_cpu_time(call, repeats) / per
            res["signals"][sig] = rows
    res["worst_ratio"] = max(r["ratio"] for rows in res["signals"].values() for r in rows.values())
    return res


def default_fit():
    """The default fit of the NTU P-885 record (``pihyst fit --dataset ntu-p885 --train-seconds
    20``): the model a user gets, with its loop delay and creep operator. Returns ``(record, fit)``."""
    from ..files import _datasets as datasets

    rec = datasets.load("ntu-p885")
    kw = dict(dt=rec.dt, train_samples=round(20.0 / rec.dt), input_unit=rec.input_unit,
              output_unit=rec.output_unit)
    return rec, fit(rec.x, rec.z, **kw)


def fitted_c_comparison(samples: int, *, repeats: int = 7) -> dict:
    """:func:`c_comparison` of the default fitted model (:func:`default_fit`) on its record's
    input repeated to ``samples`` samples, with the model's delay, creep and size alongside."""
    rec, res = default_fit()
    m = res.model
    x = np.resize(rec.x, samples)
    c = c_comparison(m, {"ntu-p885": x}, repeats=repeats)
    c["model"] = {
        "record": "ntu-p885", "kind": m.kind, "n_play": m.n_play, "n_deadzone": m.n_deadzone,
        "delay_samples": m.delay / m.dt,
        "creep_tau": [] if m.creep is None else m.creep.tau.tolist(),
    }
    return c


def run_benchmarks(*, samples: int = 1_000_000, reference_samples: int = 50_000,
                   seed: int = 0) -> dict:
    """Measure forward, identification and step speed; return the figures as a dict."""
    kernels.warm_up()
    rng = np.random.default_rng(seed)
    model = bench_model()
    out: dict = {"samples": samples, "reference_samples": reference_samples, "forward": {}}
    ref_n = min(reference_samples, samples)
    signals = inputs(samples, rng)
    for name, x in signals.items():
        model(x[:1000])
        t_fast = best_time(lambda x=x: model(x), 5)
        xr = x[:ref_n]
        t_ref = best_time(
            lambda xr=xr: kernels.forward_reference(xr, model.r, model.w, model.y0, model.d, model.ws), 1
        )
        per_fast = t_fast / samples
        per_ref = t_ref / ref_n
        out["forward"][name] = {
            "seconds": t_fast,
            "ns_per_sample": 1e9 * per_fast,
            "reference_ns_per_sample": 1e9 * per_ref,
            "speedup": per_ref / per_fast,
        }

    out["c_header"] = c_comparison(model, signals)
    out["fitted_c_header"] = fitted_c_comparison(samples)

    n_id = 100_000
    x = inputs(n_id, rng)["sinusoid"] + 0.3 * np.sin(np.arange(n_id) * 2e-3)
    z = model(x) + rng.normal(0.0, 0.005, n_id)
    # The identification stages themselves, on a record with no delay or creep: the automatic
    # delay scan and creep choice are timed on a real record by bench_fit.
    given = dict(delay=None, creep=None, skip=0)
    fit(x[:2000], z[:2000], refine=False, **given)
    t_lin = best_time(lambda: fit(x, z, refine=False, **given), 3)
    t_full = best_time(lambda: fit(x, z, refine=True, **given), 1)
    n_ref = min(ref_n, n_id)
    t_bank_fast = best_time(lambda: kernels.play_bank(x, model.r, np.zeros(10), np.empty((n_id, 10))), 3)
    t_bank_ref = best_time(lambda: _numpy_play_bank(x[:n_ref], model.r), 1) * (n_id / n_ref)
    out["identification"] = {
        "samples": n_id,
        "linear_seconds": t_lin,
        "refined_seconds": t_full,
        "play_bank_seconds": t_bank_fast,
        "reference_play_bank_seconds": t_bank_ref,
        "play_bank_speedup": t_bank_ref / t_bank_fast,
        "linear_with_reference_bank_seconds": t_lin - t_bank_fast + t_bank_ref,
        "speedup": (t_lin - t_bank_fast + t_bank_ref) / t_lin,
    }

    inv = model.inverse()
    steps = 20_000
    xs = inputs(steps, rng)["sinusoid"]
    stepper = inv.stepper()

    def run_steps():
        for v in xs:
            stepper.step(v)

    t_step = best_time(run_steps, 3) / steps
    s = inv.initial_state()

    def numpy_step(v, s):
        y = float(inv.ws @ np.concatenate([[v], np.maximum(v - inv.d[1:], 0.0)]))
        s[:] = np.maximum(y - inv.r, np.minimum(y + inv.r, s))
        return float(inv.w @ s)

    t_np = best_time(lambda: [numpy_step(v, s) for v in xs[:5000]], 3) / 5000
    out["step"] = {
        "us_per_step": 1e6 * t_step,
        "percent_of_1ms": 100 * t_step / 1e-3,
        "reference_us_per_step": 1e6 * t_np,
        "speedup": t_np / t_step,
    }
    return out


def _c_rows(block: dict) -> list[str]:
    """The per-signal rows (C against the numba kernel) and the worst ratio of a C-header block
    of the bench report."""
    out = []
    for sig, rows in block["signals"].items():
        for name, r in rows.items():
            out.append(
                f"  {sig:12s} {name:8s} C {r['c_ns_per_sample']:6.2f} ns/sample  kernel "
                f"{r['kernel_ns_per_sample']:6.2f} ns/sample  ratio {r['ratio']:.3f}  "
                f"(max |diff| {r['max_abs_diff']:.1e}); whole call "
                f"{r['call_ns_per_sample']:6.2f} ns/sample"
            )
    out.append(f"  worst kernel / C ratio {block['worst_ratio']:.3f}")
    return out


def format_report(res: dict) -> str:
    """The benchmark figures as aligned text."""
    lines = [
        f"forward modified PI, 10 play + 4 dead-zone operators, {res['samples']:,} samples "
        f"(reference: plain per-sample numpy loop on {res['reference_samples']:,} samples, "
        "timed per sample)"
    ]
    for name, f in res["forward"].items():
        lines.append(
            f"  {name:12s} {f['seconds'] * 1e3:8.1f} ms  {f['ns_per_sample']:7.1f} ns/sample  "
            f"reference {f['reference_ns_per_sample']:9.1f} ns/sample  x{f['speedup']:.0f}"
        )
    c = res.get("c_header")
    if c is not None and not c["available"]:
        lines.append(f"the exported C header (cc -O2): skipped, {c['reason']}")
    elif c is not None:
        lines.append(
            f"the model's exported C header, {c['compiler']} {c['flags']}, against the numba kernels on "
            f"the same inputs ({c['timer']} of {c['repeats']}; outputs agree to 1e-9)"
        )
        lines += _c_rows(c)
    f = res.get("fitted_c_header")
    if f is not None and not f["available"]:
        lines.append(f"the default fitted model's C header: skipped, {f['reason']}")
    elif f is not None:
        d = f["model"]
        taus = ", ".join(f"{t:g}" for t in d["creep_tau"]) or "none"
        lines.append(
            f"the default fit of {d['record']} ({d['kind']}, {d['n_play']} play + {d['n_deadzone']} "
            f"dead-zone operators, delay {d['delay_samples']:.3f} samples, creep tau {taus} s) against "
            f"its exported C header, {f['compiler']} {f['flags']} ({f['timer']} of {f['repeats']})"
        )
        lines += _c_rows(f)
    i = res["identification"]
    lines.append(
        f"identification, {i['samples']:,} samples (delay, skip and creep given): "
        f"linear {i['linear_seconds'] * 1e3:.0f} ms "
        f"(with the plain-loop play bank {i['linear_with_reference_bank_seconds'] * 1e3:.0f} ms, "
        f"x{i['speedup']:.1f}); play bank x{i['play_bank_speedup']:.0f}; with nonlinear "
        f"refinement {i['refined_seconds']:.2f} s"
    )
    s = res["step"]
    lines.append(
        f"inverse step (Stepper.step, called from Python): {s['us_per_step']:.2f} us "
        f"= {s['percent_of_1ms']:.2f} % of a 1 ms period; plain numpy step "
        f"{s['reference_us_per_step']:.2f} us (x{s['speedup']:.1f})"
    )
    return "\n".join(lines)


def bench_fit(repeats: int = 3) -> dict:
    """Wall time of the default fit of the NTU P-885 record (``pihyst fit --dataset ntu-p885
    --train-seconds 20``), best of ``repeats``, after one warm-up fit.

    The reference, timed in the same run, is the same fit with the automatic choices (delay,
    skip, creep) given as the values the default fit found: what the automatic choices cost.
    """
    from ..files import _datasets as datasets

    rec = datasets.load("ntu-p885")
    n_train = round(20.0 / rec.dt)
    kw = dict(dt=rec.dt, train_samples=n_train, input_unit=rec.input_unit, output_unit=rec.output_unit)
    res = fit(rec.x, rec.z, **kw)
    t_default = best_time(lambda: fit(rec.x, rec.z, **kw), repeats)
    creep = None if res.creep is None else res.creep.tau.tolist()
    t_given = best_time(lambda: fit(rec.x, rec.z, delay=res.delay, skip=res.skip, creep=creep, **kw),
                        repeats)
    return {
        "record": "ntu-p885",
        "train_seconds": 20.0,
        "seconds": t_default,
        "given_choices_seconds": t_given,
        "ratio": t_default / t_given,
        "delay_evaluations": res.delay_evaluations,
        "solver_evaluations": res.solver_evaluations,
        "holdout_rmse_pct": res.holdout_rmse_pct,
        "delay_ms": 1e3 * res.delay,
    }


def format_fit_report(f: dict) -> str:
    """The fit timing of :func:`bench_fit` as one line."""
    return (
        f"default fit of {f['record']} ({f['train_seconds']:g} s training): {f['seconds']:.3f} s "
        f"({f['delay_evaluations']} delay candidates, {f['solver_evaluations']} refinement "
        f"evaluations; hold-out {f['holdout_rmse_pct']:.3f} % of range, delay {f['delay_ms']:.3g} ms); "
        f"with the delay, skip and creep given {f['given_choices_seconds']:.3f} s (x{f['ratio']:.2f})"
    )


# -- start-up: import time against `import numpy`, in the same run ---------------------------
#: The start-ups ``pihyst bench`` times: (label, arguments after ``python``).
STARTUPS = (("import numpy", ("-c", "import numpy")), ("import pihyst", ("-c", "import pihyst")),
            ("pihyst --help", ("-m", "pihyst.cli", "--help")))


def startup_times(startups=STARTUPS, *, repeats: int = 7) -> dict:
    """Wall time of fresh interpreters doing each start-up, median of ``repeats``, interleaved.

    Each run is a new ``python`` process (interpreter start-up included, the same for all), with
    this pihyst first on its path; the start-ups take turns, so a load on the machine affects them
    alike. The first entry is the reference: every ``ratio`` is against it.

    Parameters
    ----------
    startups : sequence of (label, args), ``args`` given to ``sys.executable``.
    repeats : runs of each.

    Returns
    -------
    dict
        ``{label: {"median_s", "min_s", "ratio"}}``, in the order given.
    """
    import os
    import sys

    root = str(Path(__file__).resolve().parents[2])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p)}
    times: dict[str, list[float]] = {label: [] for label, _ in startups}
    for _ in range(repeats):
        for label, args in startups:
            t0 = time.perf_counter()
            subprocess.run([sys.executable, *args], env=env, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL, check=True, timeout=300)
            times[label].append(time.perf_counter() - t0)
    reference = float(np.median(times[startups[0][0]]))
    return {label: {"median_s": float(np.median(t)), "min_s": float(np.min(t)),
                    "ratio": float(np.median(t)) / reference} for label, t in times.items()}


def format_startup_report(res: dict, load: list[float] | None = None) -> str:
    """The start-up figures as lines of text, each beside its ratio to the first; ``load``, the
    load average (:func:`load_average`) when they were measured, is printed with them."""
    figures = res
    first = next(iter(figures))
    shown = f"; load average {' '.join(f'{v:.2f}' for v in load)}" if load else ""
    lines = [f"start-up (fresh interpreter, median of the runs; ratio against `{first}` in the same "
             f"run{shown}):"]
    lines += [f"  {label:<22} {v['median_s']:7.3f} s  (min {v['min_s']:.3f} s)  x{v['ratio']:.2f}"
              for label, v in figures.items()]
    return "\n".join(lines)


def load_average() -> list[float] | None:
    """The machine's 1, 5 and 15 minute load averages (None where the system has none)."""
    import os

    try:
        return [round(v, 2) for v in os.getloadavg()]
    except (AttributeError, OSError):
        return None


# -- the simulated actuator: real-time factor against the reference loop, in the same run ----
def simulator_benches() -> list:
    """The benches timed: the default, a heavy tip load, and a new session (pre-history)."""
    from ..actuator import ActuatorParams

    session = ActuatorParams().new_session(1, pre_history=((8.0, 2.0), (0.0, 1.0)))
    return [("default", ActuatorParams()), ("heavy load", ActuatorParams.heavy_load()),
            ("new session", session)]


def simulator_speed(*, seconds: float = 5.0, rounds: int = 7) -> dict:
    """Real-time factor (simulated seconds per second) of ``Actuator.run`` beside the reference
    loop it replaced (``pihyst.actuator._reference``), the two alternating, one run each a round.

    A 10 Hz sine of ``seconds`` is played on each bench of :func:`simulator_benches`; the first
    (compiling or cache-loading) calls are timed apart. Medians over ``rounds``, by the wall clock
    and by this process's CPU time (which other processes on a shared machine slow less), with
    the load average before and after.

    Returns
    -------
    dict
        ``{"rounds", "load_before", "load_after", "benches": {label: {"simulated_s",
        "substeps", "first_s", "first_reference_s", "wall": {...}, "cpu": {...}}}}``, each clock
        with ``compiled_s``, ``reference_s``, ``factor``, ``reference_factor`` and ``ratio``.
    """
    from ..actuator._reference import reference_run
    from ..actuator._simulator import Actuator

    out: dict = {"rounds": rounds, "load_before": load_average(), "benches": {}}
    for label, params in simulator_benches():
        act = Actuator(params)
        t = np.arange(round(seconds / params.dt)) * params.dt
        volts = 5.0 - 4.0 * np.cos(2 * np.pi * 10.0 * t)
        simulated = seconds + sum(s for _, s in params.pre_history)
        t0 = time.perf_counter()
        act.run(volts, seed=0)
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        reference_run(act, volts, seed=0)
        first_ref = time.perf_counter() - t0
        times: dict = {(who, clock): [] for who in ("compiled", "reference") for clock in ("wall", "cpu")}
        for i in range(rounds):
            for who in ("compiled", "reference"):
                w0, c0 = time.perf_counter(), time.process_time()
                if who == "compiled":
                    act.run(volts, seed=i)
                else:
                    reference_run(act, volts, seed=i)
                times[who, "cpu"].append(time.process_time() - c0)
                times[who, "wall"].append(time.perf_counter() - w0)
        entry = {"simulated_s": simulated, "substeps": params.substeps, "first_s": first,
                 "first_reference_s": first_ref}
        for clock in ("wall", "cpu"):
            new, ref = (float(np.median(times[who, clock])) for who in ("compiled", "reference"))
            entry[clock] = {"compiled_s": new, "reference_s": ref, "factor": simulated / new,
                            "reference_factor": simulated / ref, "ratio": ref / new}
        out["benches"][label] = entry
    out["load_after"] = load_average()
    return out


def format_simulator_report(res: dict) -> str:
    """The simulator's figures as lines of text, each beside the reference loop's."""
    def load(v) -> str:
        return " ".join(f"{x:.2f}" for x in v) if v else "n/a"

    lines = [f"simulated actuator (real-time factor, median of {res['rounds']}; reference: the "
             f"original loop, alternated in the same run; load average {load(res['load_before'])} "
             f"before, {load(res['load_after'])} after):"]
    for label, b in res["benches"].items():
        lines.append(f"  {label}: {b['simulated_s']:g} s at 1 kHz x {b['substeps']} sub-steps "
                     f"(first calls {b['first_s']:.2f} s compiled, {b['first_reference_s']:.2f} s reference)")
        for clock in ("wall", "cpu"):
            c = b[clock]
            lines.append(f"    {clock:4s}: compiled {1e3 * c['compiled_s']:6.2f} ms = {c['factor']:6,.0f}x "
                         f"real time, reference {1e3 * c['reference_s']:6.2f} ms = "
                         f"{c['reference_factor']:5,.0f}x, ratio {c['ratio']:.2f}")
    return "\n".join(lines)
