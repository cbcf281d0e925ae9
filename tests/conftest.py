"""Shared helpers and fixtures of the test suite, and its two markers.

``e2e`` marks every browser test (each test under tests/e2e gets it here, whether or not its
module says so); ``slow`` marks the long experiment, crash-safety and start-up tests. The fast
selection is ``python -m pytest -m "not slow and not e2e"`` (docs/testing.md).
"""

import os
from pathlib import Path

# One BLAS thread per test process (set before NumPy loads its BLAS; inherited by the xdist
# workers, the workbench servers and the pihyst processes the tests start): the workers already
# take one core each, and a second BLAS thread per process on a busy 2-core machine makes the
# small matrix products and SVDs of the tests many times slower (docs/testing.md). A value set
# by the caller is kept.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

_E2E = Path(__file__).resolve().parent / "e2e"

#: Tests marked ``slow`` here, by ``file::function`` (every parameter), with why: each took a
#: second or more in the fast selection's profile (docs/testing.md). Kept here rather than in the
#: files so that the list is in one place; tests/test_markers.py checks that every entry names a
#: test that exists.
SLOW = {
    "test_app_main.py::test_sigterm_stops_the_server_and_its_tabs": "a workbench process and its tabs",
    "test_app_main.py::test_a_bad_option_is_one_line_and_exit_code_2": "a workbench process per case",
    "test_app_main.py::test_a_tab_autosaves_every_3_s_unless_the_server_is_told_otherwise": "waits 3 s",
    "test_app_session.py::test_concurrent_saves_from_other_processes_are_detected_too": "processes",
    "test_fuzz.py::test_mutated_sessions_load_or_raise_session_errors": "300 fuzzed sessions drawn",
    "test_bench.py::test_bench_json_has_finite_c_rows": "a benchmark, with a C compiler",
    "test_cli.py::test_bench_runs_small": "a benchmark",
    "test_cli.py::test_subprocess_fit": "a fit in a pihyst process",
    "test_cli.py::test_experiment_output_keeps_what_was_in_the_folder": "a chapter experiment",
    "test_fleet.py::test_serial_pool_and_dask_give_identical_models_and_tables": "a process pool and dask",
    "test_fleet.py::test_sweep_is_identical_serial_pool_and_dask": "a process pool and dask",
    "test_fleet.py::test_batch_model_is_the_single_fit_model": "fits",
    "test_fleet.py::test_cli_sweep_writes_table_and_figure": "a sweep of experiments",
    "test_fleet.py::test_cli_batch_names_failures_and_expands_globs": "fits",
    "test_fleet.py::test_batch_parent_never_imports_pandas": "a Python process and a fit",
    "test_startup.py::test_the_command_line_reports_a_cold_cache_once": "pihyst processes, a cold cache",
    "test_startup.py::test_the_creep_filter_needs_no_scipy_signal": "a Python process",
    "test_creep.py::test_a_fit_with_creep_does_not_import_scipy_signal": "a Python process and a fit",
    "test_startup.py::test_a_model_without_fitting_needs_neither_scipy_tools_nor_pandas": "a Python process",
    "test_startup.py::test_lazy_module_and_function_import_at_first_use": "a Python process",
    "test_readme.py::test_library_snippet_runs_on_its_own_names": "a Python process",
    "test_identification.py::test_single_thread_blas_limits_scipys_own_blas_too": "a Python process",
    "test_hostile_exports.py::test_cli_export_of_a_lone_surrogate_unit_is_a_clean_refusal": "a process",
    "test_hostile_exports.py::test_hostile_units_cannot_add_code_to_a_c_header": "a C compiler per case",
    "test_hostile_exports.py::test_headers_at_the_extremes_of_dt_compile_and_match_python": "a C compiler",
}


#: The workloads of ``pihyst warm`` (pihyst/cli/_warm.py ``WORKLOADS``) split into one group per
#: process, the groups of about equal compile time. The experiment's own part is the simulated
#: actuator's kernels (the largest), run first (``actuator``) while the other process compiles
#: the models' kernels, which the experiment's controllers then load from the cache.
WARM_GROUPS = (("actuator", "experiment"), ("models", "fit", "ill-conditioned"))
WARM_CODE = """
import sys
import numpy as np
from pihyst.cli._warm import WORKLOADS
if "actuator" in sys.argv[1:]:
    from pihyst.actuator import Actuator, ActuatorParams
    act = Actuator(ActuatorParams())
    act.run(np.linspace(0.0, 1.0, 200) * act.params.full_voltage)
for name, work in WORKLOADS:
    if name in sys.argv[1:]:
        work()
"""
#: Kernel modules that the warm-up always compiles into: a current cache index (``.nbi``) of
#: each says the cache is warm.
_KERNEL_MODULES = ("pihyst/model/_kernels.py", "pihyst/rate/_kernels.py", "pihyst/actuator/_kernel.py")
_REPO = _E2E.parents[1]


def _cache_is_cold() -> bool:
    """True when numba's cache beside the sources (pihyst/_jit.py) lacks a current index file of a
    kernel module: a fresh checkout (CI's clean clone), or sources changed since the last run."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return False  # a cache elsewhere: the first tests compile what it lacks, as without this
    for rel in _KERNEL_MODULES:
        src = _REPO / rel
        index = list((src.parent / "__pycache__").glob(f"{src.stem}.*.nbi"))
        if not any(f.stat().st_mtime >= src.stat().st_mtime for f in index):
            return True
    return False


def pytest_configure(config):
    """With xdist workers and a cold numba cache, compile every kernel once, before the workers
    start, in one process per group of :data:`WARM_GROUPS` (the cores split the work).

    Otherwise every worker, workbench server and ``pihyst`` process the tests start compiles the
    kernels it first calls, several of them the same kernels at the same time. The warm-up runs
    inside the pytest command, so the suite's time includes it. A warm-up that fails is reported
    and the run goes on (the tests that call the kernel then fail with the error).
    """
    import subprocess
    import sys
    import time

    workers = len(getattr(config.option, "tx", None) or [])
    if (hasattr(config, "workerinput") or workers < 2 or config.option.collectonly
            or not _cache_is_cold()):
        return
    t0 = time.perf_counter()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        p for p in (str(_REPO), os.environ.get("PYTHONPATH", "")) if p)}
    procs = [subprocess.Popen([sys.executable, "-c", WARM_CODE, *group], cwd=_REPO, env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
             for group in WARM_GROUPS]
    failed = [f"{' '.join(g)}: {err.strip().splitlines()[-1] if err.strip() else p.returncode}"
              for g, p in zip(WARM_GROUPS, procs, strict=True)
              for err in [p.communicate()[1]] if p.returncode != 0]
    line = (f"numba's cache was cold: compiled the kernels in {len(procs)} processes before the "
            f"workers started ({time.perf_counter() - t0:.1f} s)")
    config.stash[_WARMED] = line + ("; the warm-up failed: " + "; ".join(failed) if failed else "")


_WARMED = pytest.StashKey[str]()


def pytest_report_header(config):
    """Say that the kernels were compiled up front (:func:`pytest_configure`)."""
    return config.stash.get(_WARMED, None)


_REUSE_LINES: list[str] = []


@pytest.hookimpl(optionalhook=True)  # an xdist hook: pytest without xdist does not know it
def pytest_testnodedown(node, error):
    """Keep what an xdist worker said of its reused browser tabs (tests/e2e/conftest.py)."""
    lines = getattr(node, "workeroutput", {}).get("reuse") or []
    _REUSE_LINES.extend(f"{node.gateway.id} {line}" for line in lines)


def pytest_terminal_summary(terminalreporter):
    """With xdist workers: each worker's resets and opened tabs of ``default_tab``, and why a reset
    was refused (a run in one process prints them itself)."""
    for line in _REUSE_LINES:
        terminalreporter.write_line(line)


def _key(item) -> str:
    return f"{Path(str(item.path)).name}::{getattr(item, 'originalname', item.name)}"


def pytest_collection_modifyitems(config, items):
    """Every test under tests/e2e is a browser test: mark it ``e2e``; the tests in
    :data:`SLOW` are marked ``slow``. Then the modules are ordered longest first: the browser
    modules, then those with a slow test, then the rest (each group in collection order).

    ``--dist loadscope`` hands the modules out in this order (``--no-loadscope-reorder`` in
    pyproject.toml; xdist's own reordering puts the modules with the most tests first, which
    left the browser modules, few tests of many seconds each, to the end, where one of them on
    one worker was the run's tail while the other worker had finished). Long first, the many
    short modules at the end fill in whichever worker is free.
    """
    rank = {}
    for item in items:
        path = Path(str(item.path)).resolve()
        if _E2E in path.parents:
            item.add_marker(pytest.mark.e2e)
        elif path.parent == _E2E.parent and _key(item) in SLOW:
            item.add_marker(pytest.mark.slow)
        here = 0 if item.get_closest_marker("e2e") else 1 if item.get_closest_marker("slow") else 2
        rank[path] = min(rank.get(path, 2), here)
    order = {item: k for k, item in enumerate(items)}
    items.sort(key=lambda item: (rank[Path(str(item.path)).resolve()], order[item]))


def random_model(rng: np.random.Generator, *, n_play=None, n_deadzone=None, well_conditioned=True):
    """A random modified PI model; well-conditioned ones have every cumulative slope positive."""
    import pihyst

    n = int(rng.integers(1, 11)) if n_play is None else n_play
    m = int(rng.integers(1, 5)) if n_deadzone is None else n_deadzone
    r = np.concatenate([[0.0], np.cumsum(rng.uniform(0.1, 1.5, n - 1))])
    if well_conditioned:
        W = rng.uniform(0.05, 2.0, n)
    else:
        W = rng.uniform(-1.0, 2.0, n)
    d = np.concatenate([[0.0], np.cumsum(rng.uniform(0.3, 3.0, m - 1))])
    Ws = rng.uniform(0.2, 1.5, m)
    # Initial states must be reachable (left by some input history), as eq. 13's y0' assumes.
    y0 = np.zeros(n)
    if rng.random() < 0.5:
        y0 = pihyst.model.play_outputs(random_input(rng, 50, span=r[-1] * 3 + 1), r)[-1]
    return pihyst.ModifiedPI(
        r=r, w=np.diff(W, prepend=0.0), y0=y0, d=d, ws=np.diff(Ws, prepend=0.0),
        x_offset=float(rng.uniform(-1, 1)), z_offset=float(rng.uniform(-1, 1)),
    )


def random_input(rng: np.random.Generator, n: int = 2000, span: float = 12.0) -> np.ndarray:
    """A non-periodic input with minor loops: a random walk folded into [0, span]."""
    walk = np.cumsum(rng.normal(0, span / 40, n))
    return span / 2 * (1 + np.sin(walk / span * 3))


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def bench_json():
    """``pihyst bench --samples 2000 --reference-samples 200 --json``, run once in this process for
    every test that reads its figures (tests/test_bench.py, tests/test_cli.py): its exit code and
    its JSON. Its slow parts at test sizes: the simulator timing at 0.2 s and 2 rounds (as
    tests/test_actuator.py times it), each start-up once, the fit timing best of one; the command
    still runs and reports every part. No timing is asserted on.
    """
    import contextlib
    import functools
    import io
    import json

    from pihyst.cli import _speed
    from pihyst.cli._commands import main

    with pytest.MonkeyPatch.context() as mp:
        small = functools.partial(_speed.simulator_speed, seconds=0.2, rounds=2)
        mp.setattr(_speed, "simulator_speed", small)
        mp.setattr(_speed, "startup_times", functools.partial(_speed.startup_times, repeats=1))
        mp.setattr(_speed, "bench_fit", functools.partial(_speed.bench_fit, repeats=1))
        with contextlib.redirect_stdout(io.StringIO()) as out:
            code = main(["bench", "--samples", "2000", "--reference-samples", "200", "--json",
                         "--no-progress"])
    return code, json.loads(out.getvalue())
