"""Experiment sweeps: one experiment over grids or random samples of its parameters, in parallel.

A sweep is an experiment specification (:meth:`pihyst.experiments.ExperimentSpec.to_dict`)
with one more section, ``"sweep"``, naming the parameters to vary by their path in the
specification::

    "sweep": {
      "grid": {"actuator.load_kg": [0.0, 0.02, 0.05],
               "controllers": ["no-model", "rate-independent"]},
      "random": {"samples": 20, "seed": 7,
                 "params": {"actuator.noise_um": {"uniform": [0.001, 0.01]},
                            "seed": {"integers": [0, 1000000]}}}
    }

Every combination of the grid values is a point (the product); with ``random`` as well, each
grid point is crossed with the same ``samples`` draws. A distribution is ``{"uniform": [lo,
hi]}``, ``{"log-uniform": [lo, hi]}``, ``{"integers": [lo, hi]}`` (both ends included) or
``{"choice": [v, ...]}``; the draws come from ``numpy.random.default_rng(seed)`` in the order
the document lists them, so the points, and every run's noise (derived from the point's
``seed``, as in a single experiment), are reproducible. A value of ``controllers`` may be one
name or a list of them. Any field of the specification can be swept (``actuator.*``,
``seed``, ``repeats``, ``duration_s``, ``identification.n_play``, ...); the simulated bench's
load is ``actuator.load_kg``, its stiffness ``actuator.resonance_hz`` (at the fixed moving mass
``k = m (2 pi f)^2``), its delay ``actuator.latency_s``, creep ``actuator.creep_per_decade``
and noise ``actuator.noise_um``.

:func:`run_sweep` runs each point as :func:`pihyst.experiments.run_experiment` runs one
specification, on any :class:`concurrent.futures.Executor`, into a tidy table: one row per run
(the experiment's per-run rows, with the point's number and parameters in front). Each point's
rows go to the sweep's journal as soon as it finishes, the table files are written from the
journal at the end, and a killed sweep resumes from it (pihyst/fleet/_sweep_out.py). A
point is a pure function of its specification, so the table is the same serial, in a process
pool or on a Dask cluster, and each point's rows are exactly those of the single experiment.
Workers know the chapter's controllers and experiments; one registered by the caller exists
only in the caller's process.
"""

from __future__ import annotations

import concurrent.futures as cf
import copy
import functools
import itertools
import json
import math
import os
import shutil
import tempfile
import weakref
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..errors import ExperimentError, PihystError
from ..files._outputs import new_result_folder
from ..files._safe_read import read_json
from ._executors import (
    WorkerReports,
    compiled_in_task,
    local_executor,
    submit_bounded,
    task_result,
    warm_spec,
)
from ._sweep_out import (
    JOURNAL,
    Journal,
    doc_hash,
    iter_rows,
    scan,
    sweep_folder,
    table_columns,
    write_csv,
    write_json,
)

__all__ = ["JOURNAL", "MAX_POINTS", "SweepResult", "SweepSpec", "load_sweep", "run_point", "run_sweep",
           "sweep_figure"]

MAX_POINTS = 100_000  # a sweep larger than this is a typing mistake (days of simulation)
DISTRIBUTIONS = ("uniform", "log-uniform", "integers", "choice")
_RENAMED = {"seed": "root_seed"}  # the runner's rows have a `seed` column: the run's noise seed


def _column(path: str) -> str:
    return _RENAMED.get(path, path)


def _target(doc: dict, path: str) -> tuple[dict, str]:
    """The dict and key ``path`` (dotted) names in the specification document."""
    if not isinstance(path, str) or not path or path in ("format", "version", "name", "kind", "sweep"):
        raise ExperimentError(f"cannot sweep {path!r}: name a field of the specification, e.g. "
                              "actuator.load_kg or seed")
    node: Any = doc  # a dict while the path goes on; None (or a leaf) once it leaves the document
    parts = path.split(".")
    for part in parts[:-1]:
        node = node.get(part) if isinstance(node, dict) else None
    if not isinstance(node, dict) or parts[-1] not in node:
        raise ExperimentError(f"unknown sweep parameter {path!r}: it is not a field of the specification")
    return node, parts[-1]


def _draw(rng: np.random.Generator, path: str, dist) -> Any:
    if not isinstance(dist, dict) or len(dist) != 1 or next(iter(dist)) not in DISTRIBUTIONS:
        raise ExperimentError(f"sweep parameter {path!r}: a distribution is one of "
                              f"{', '.join(DISTRIBUTIONS)} with its values, e.g. {{\"uniform\": [0, 1]}}; "
                              f"got {dist!r:.80}")
    (kind, values), = dist.items()
    if not isinstance(values, list) or not values:
        raise ExperimentError(f"sweep parameter {path!r}: {kind} needs a list; got {values!r:.80}")
    if kind == "choice":
        return copy.deepcopy(values[int(rng.integers(len(values)))])
    if len(values) != 2 or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                    and math.isfinite(v) for v in values) or values[0] > values[1]:
        raise ExperimentError(f"sweep parameter {path!r}: {kind} needs [low, high] with low <= high; "
                              f"got {values!r:.80}")
    lo, hi = values
    if kind == "integers":
        if lo != int(lo) or hi != int(hi):
            raise ExperimentError(f"sweep parameter {path!r}: integers needs whole bounds; got {values!r}")
        return int(rng.integers(int(lo), int(hi) + 1))
    if kind == "log-uniform":
        if lo <= 0:
            raise ExperimentError(f"sweep parameter {path!r}: log-uniform needs low > 0; got {values!r}")
        return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
    return float(rng.uniform(lo, hi))


@dataclass(frozen=True)
class SweepSpec:
    """An experiment specification document and the parameters a sweep varies in it.

    Build it with :meth:`from_dict` (or :func:`load_sweep`), which checks every parameter path
    and every point's specification before anything runs.
    """

    base: Mapping[str, Any]
    grid: tuple[tuple[str, tuple], ...] = ()
    samples: int = 0
    seed: int = 0
    params: tuple[tuple[str, Any], ...] = ()

    @classmethod
    def from_dict(cls, doc: dict) -> SweepSpec:
        """A sweep from an experiment specification with a ``"sweep"`` section.

        Raises
        ------
        ExperimentError
            The document is no specification, has no ``sweep`` section, names an unknown
            parameter or distribution, or a point's specification is invalid (named).
        """
        if not isinstance(doc, dict) or not isinstance(doc.get("sweep"), dict):
            raise ExperimentError('a sweep is an experiment specification with a "sweep" section '
                                  '(e.g. {"grid": {"actuator.load_kg": [0, 0.05]}}); this one has none')
        base = {k: v for k, v in doc.items() if k != "sweep"}
        section = doc["sweep"]
        unknown = sorted(set(section) - {"grid", "random"})
        if unknown or not section:
            raise ExperimentError(f"the sweep section takes `grid` and `random`; got {sorted(section)}")
        grid = section.get("grid", {})
        rnd = section.get("random", {"samples": 0, "params": {}})
        if not isinstance(grid, dict) or not isinstance(rnd, dict):
            raise ExperimentError("`sweep.grid` and `sweep.random` must be objects")
        bad = sorted(set(rnd) - {"samples", "seed", "params"})
        if bad:
            raise ExperimentError(f"`sweep.random` takes samples, seed and params; got {bad}")
        samples, seed = rnd.get("samples", 0), rnd.get("seed", 0)
        for name, v in (("samples", samples), ("seed", seed)):
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ExperimentError(f"`sweep.random.{name}` must be a whole number >= 0; got {v!r}")
        params = rnd.get("params", {})
        if not isinstance(params, dict) or bool(params) != bool(samples):
            raise ExperimentError("`sweep.random` needs both `samples` > 0 and `params`")
        for path, values in grid.items():
            if not isinstance(values, list) or not values:
                raise ExperimentError(f"`sweep.grid.{path}` must be a non-empty list of values")
        s = cls(base, tuple((p, tuple(v)) for p, v in grid.items()), samples, seed, tuple(params.items()))
        n = s.size
        if n > MAX_POINTS:
            raise ExperimentError(f"the sweep has {n} points; at most {MAX_POINTS}: use fewer values")
        for path in (*grid, *params):
            _target(copy.deepcopy(base), path)
        for i, point in enumerate(s.iter_points()):
            try:
                s.point_spec(point)
            except PihystError as e:
                raise ExperimentError(f"sweep point {i} ({_shown(point)}): {e}") from None
        return s

    @property
    def parameter_columns(self) -> list[str]:
        """The table's columns of the swept parameters (``seed`` is ``root_seed`` there)."""
        return [_column(p) for p, _ in (*self.grid, *self.params)]

    @property
    def size(self) -> int:
        """Number of points."""
        return math.prod(len(v) for _, v in self.grid) * max(self.samples, 1)

    def points(self) -> list[dict]:
        """Every point as ``{path: value}``: grid combinations (first parameter slowest), each
        with the random draws."""
        return list(self.iter_points())

    def iter_points(self) -> Iterator[dict]:
        """The points of :meth:`points` one at a time (the draws are made again for every grid
        combination, from the same seed: the same values, without holding them all)."""
        paths = [p for p, _ in self.grid]
        for combo in itertools.product(*(v for _, v in self.grid)):
            rng = np.random.default_rng(self.seed)
            for _ in range(max(self.samples, 1)):
                yield {**dict(zip(paths, combo, strict=True)),
                       **{p: _draw(rng, p, d) for p, d in self.params}}

    @property
    def hash(self) -> str:
        """A short digest of the sweep and the pihyst version (the first line of its journal)."""
        return doc_hash(self.to_dict())

    def point_doc(self, point: Mapping[str, Any]) -> dict:
        """The specification document of one point."""
        doc = copy.deepcopy(dict(self.base))
        for path, value in point.items():
            node, key = _target(doc, path)
            node[key] = [value] if path == "controllers" and isinstance(value, str) else copy.deepcopy(value)
        return doc

    def point_spec(self, point: Mapping[str, Any]):
        """The :class:`~pihyst.experiments.ExperimentSpec` of one point."""
        from ..experiments import spec_from_dict

        return spec_from_dict(self.point_doc(point))

    def to_dict(self) -> dict:
        """The document :meth:`from_dict` reads."""
        section: dict[str, Any] = {}
        if self.grid:
            section["grid"] = {p: list(v) for p, v in self.grid}
        if self.samples:
            section["random"] = {"samples": self.samples, "seed": self.seed, "params": dict(self.params)}
        return {**copy.deepcopy(dict(self.base)), "sweep": section}


def _shown(point: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in point.items())[:200]


def load_sweep(path: str | os.PathLike) -> SweepSpec:
    """Read a sweep (a JSON experiment specification with a ``"sweep"`` section)."""
    doc = read_json(path, what=f"sweep specification {path}", max_bytes=10 * 2**20, error=ExperimentError)
    return SweepSpec.from_dict(doc)


def _cells(point: Mapping[str, Any]) -> dict:
    return {_column(p): "+".join(v) if isinstance(v, list) and p == "controllers" else
            (json.dumps(v) if isinstance(v, (list, dict)) else v) for p, v in point.items()}


def _no_report(failed_point, error: BaseException) -> tuple[Any, None]:
    """A point whose task raised: its failed rows, and no worker report."""
    return failed_point(error), None


def _failed_point(index: int, point: Mapping[str, Any], e: BaseException) -> list[dict]:
    """The row of a point whose task raised (a worker that died, a bug): the others go on."""
    return [{"point": index, **_cells(point),
             "error": f"the worker failed: {type(e).__name__}: {' '.join(str(e).split())[:300]}"}]


def run_point(index: int, doc: dict, point: dict) -> list[dict]:
    """The rows of one point: its experiment's per-run rows (tracking) or its table, with
    ``point`` and the parameters in front. A pure function of its arguments (runs in workers)."""
    from ..experiments import run_experiment, spec_from_dict

    front = {"point": index, **_cells(point)}
    try:
        result = run_experiment(spec_from_dict(doc))
    except PihystError as e:
        return [{**front, "error": " ".join(str(e).split())[:300]}]
    table = result.raw if result.spec.kind == "tracking" else result.table
    return [{**front, **row, "error": ""} for row in table.to_dict(orient="records")]


def _point_task(index: int, doc: dict, point: dict) -> tuple[list[dict], list]:
    """:func:`run_point` as a sweep submits it: its rows, and the worker's report on its kernels
    (:func:`~pihyst.fleet._executors.compiled_in_task`)."""
    return compiled_in_task(run_point, index, doc, point)


def first_point_doc(sweep: SweepSpec) -> dict | None:
    """The document of the sweep's first point (what the fork server warms up on), or None."""
    for point in sweep.iter_points():
        return sweep.point_doc(point)
    return None


@dataclass(frozen=True, eq=False)
class SweepResult:
    """What :func:`run_sweep` returns: the sweep, its folder and journal, and how many points ran.

    The rows stay on disk, in the journal; :attr:`table` reads them all into a DataFrame (its
    memory grows with the runs), :meth:`rows` one at a time.

    Attributes
    ----------
    sweep : SweepSpec
    folder : Path
        Where the journal and (with ``out_dir``) the table files are; a temporary folder,
        removed with this result, when :func:`run_sweep` had no ``out_dir``.
    ran, skipped : int
        Points run now, and points found finished in the journal (a resumed sweep).
    failed : int
        Points with an error row.
    compiled_s : float
        Seconds the workers (and the fork server before them) spent compiling kernels: 0 while
        numba's cache is warm; more means it was cold (the command line says so).
    warm_error : str or None
        Why the fork server's warm-up failed, if it did (the command line says so).
    """

    sweep: SweepSpec
    folder: Path
    offsets: Any = field(repr=False)
    ran: int = 0
    skipped: int = 0
    failed: int = 0
    compiled_s: float = 0.0
    warm_error: str | None = None

    @property
    def journal(self) -> Path:
        """The journal, ``sweep.jsonl`` of :attr:`folder`."""
        return self.folder / JOURNAL

    def rows(self) -> Iterator[dict]:
        """Every row, in point order, read from the journal one point at a time."""
        return iter_rows(self.journal, self.offsets)

    @property
    def columns(self) -> list[str]:
        """The table's columns (every key of the rows, in the order they first appear)."""
        return table_columns(self.journal, self.offsets)

    @property
    def table(self) -> pd.DataFrame:
        """The tidy table, one row per run, in point order (read whole from the journal)."""
        return pd.DataFrame(list(self.rows()))

    def compact(self, columns: list[str]) -> pd.DataFrame:
        """Only ``columns`` of the table (those present): what a figure or a summary needs."""
        cells: dict[str, list] = {c: [] for c in dict.fromkeys(columns)}
        for row in self.rows():
            for c, values in cells.items():
                values.append(row.get(c))
        return pd.DataFrame({c: v for c, v in cells.items() if any(x is not None for x in v)})

    def figure(self):
        """The spread figure (:func:`sweep_figure`), from the columns it plots."""
        columns = ["point", *self.sweep.parameter_columns, "controller", "rmse_um"]
        return sweep_figure(self.compact(columns), self.sweep)

    def write(self, folder: Path) -> None:
        """Write ``table.csv``, ``table.json``, ``sweep.json`` and (with plotly) ``figure.json``
        into ``folder``, from the journal a row at a time."""
        columns = self.columns
        write_csv(folder / "table.csv", self.journal, self.offsets, columns)
        write_json(folder / "table.json", self.journal, self.offsets, columns)
        (folder / "sweep.json").write_text(json.dumps(self.sweep.to_dict(), indent=2) + "\n")
        fig = self.figure()
        if fig is not None:
            (folder / "figure.json").write_text(fig.to_json())

    def save(self, out_dir: str | os.PathLike) -> Path:
        """The table files (:meth:`write`) in a new folder (``out_dir`` if new, else a new
        subfolder of it; nothing is replaced, see :func:`pihyst.files._outputs.new_result_folder`);
        returns it. :func:`run_sweep` with ``out_dir`` writes them into its own folder."""
        return new_result_folder(out_dir, f"{self.sweep.base.get('name', 'sweep')}-sweep", self.write)


def _point_hashes(sweep: SweepSpec) -> bytes:
    """8 bytes of the hash of every point's specification, in point order."""
    return b"".join(bytes.fromhex(doc_hash(sweep.point_doc(p))) for p in sweep.iter_points())


def run_sweep(
    sweep: SweepSpec,
    *,
    out_dir: str | os.PathLike | None = None,
    executor: cf.Executor | None = None,
    jobs: int | None = None,
    progress: Callable[[float, str], None] | None = None,
) -> SweepResult:
    """Run every point of ``sweep``, each point's rows appended to the journal as it finishes.

    Parameters
    ----------
    sweep : SweepSpec
    out_dir : the folder of the journal and the table files: new (created), or an existing one,
        which then gets a new subfolder, unless it (or one of its subfolders) holds the journal of
        the same sweep, which is resumed: the points found there are not run again. Without it
        the journal goes to a temporary folder, removed with the result, and no table file is
        written.
    executor : where the points run; by default a local process pool of ``jobs`` processes
        (default: the machine's cores), shut down at the end. A given executor is left running.
    jobs : worker processes of the default executor; at most twice this many points are in
        flight with any executor.
    progress : ``progress(fraction, stage)`` after every point.

    Returns
    -------
    SweepResult
        Its table is in point order and the same, bit for bit, whatever the executor.
    """
    if not isinstance(sweep, SweepSpec):
        raise ExperimentError(f"`sweep` must be a SweepSpec; got {type(sweep).__name__}")
    temporary = out_dir is None
    if out_dir is None:
        folder, resumed = Path(tempfile.mkdtemp(prefix="pihyst-sweep-")), False
    else:
        folder, resumed = sweep_folder(out_dir, str(sweep.base.get("name", "sweep")), sweep.hash)
    own = executor is None
    pool: cf.Executor = (local_executor(jobs, warm_spec("sweep", first_point_doc(sweep))) if executor is None
                         else executor)
    workers = WorkerReports()  # kernels compiled in the workers, a failed warm-up
    try:
        hashes = _point_hashes(sweep)
        n = len(hashes) // 8
        offsets = scan(folder / JOURNAL, hashes) if resumed else None
        skipped = 0 if offsets is None else sum(at >= 0 for at in offsets)
        width = jobs or int(getattr(pool, "_max_workers", 0) or os.cpu_count() or 1)
        in_flight: dict[int, dict] = {}  # the points submitted and not finished

        def tasks():
            for i, p in enumerate(sweep.iter_points()):
                if offsets is None or offsets[i] < 0:
                    in_flight[i] = p
                    yield i, (_point_task, i, sweep.point_doc(p), p)

        journal = Journal(folder / JOURNAL, sweep.hash, n)
        finished = skipped
        try:
            for i, future in submit_bounded(pool, tasks(), in_flight=2 * width):
                failed_point = functools.partial(_failed_point, i, in_flight.pop(i))
                rows, report = task_result(future, functools.partial(_no_report, failed_point))
                workers.add(report)
                journal.add(i, hashes[8 * i : 8 * i + 8].hex(), rows)
                finished += 1
                if progress is not None:
                    progress(finished / n, f"{finished}/{n} points")
        finally:
            journal.close()
    finally:
        if own:
            pool.shutdown(wait=True, cancel_futures=True)
    offsets = scan(folder / JOURNAL, hashes)
    failed = len({r.get("point") for r in iter_rows(folder / JOURNAL, offsets) if r.get("error")})
    result = SweepResult(sweep, folder, offsets, ran=finished - skipped, skipped=skipped, failed=failed,
                         compiled_s=workers.compiled_s, warm_error=workers.warm_error)
    if temporary:
        weakref.finalize(result, shutil.rmtree, folder, True)
    else:
        result.write(folder)
    return result


def sweep_figure(table: pd.DataFrame, sweep: SweepSpec | None = None):
    """The spread of ``rmse_um`` over the sweep: a box per value of the first numeric swept
    parameter (else per point) and controller; ``None`` without plotly or an ``rmse_um`` column."""
    try:
        import plotly.graph_objects as go
    except ImportError:
        return None
    if "rmse_um" not in table or table["rmse_um"].isna().all():
        return None
    axes = sweep.parameter_columns if sweep else []
    numeric = [c for c in axes if c in table and c != "root_seed" and pd.api.types.is_numeric_dtype(table[c])]
    x = numeric[0] if numeric else "point"
    fig = go.Figure()
    groups = table.groupby("controller", sort=False) if "controller" in table else [("runs", table)]
    for name, g in groups:
        fig.add_trace(go.Box(x=g[x], y=g["rmse_um"], name=str(name), boxpoints="all", jitter=0.3))
    fig.update_layout(boxmode="group", xaxis_title=x, yaxis_title="rmse (um)",
                      title=f"rmse over the sweep, against {x}", margin={"l": 60, "r": 20, "t": 50, "b": 50})
    return fig
