"""Fewer points for a plotted trace, with its peaks kept.

A figure of the workbench is at most about a thousand pixels wide, so a trace of a 14,000-sample
record carries many samples per pixel column. Taking every k-th sample drops the peaks between
the kept ones (a start-up spike of the residual, the tip of a loop); :func:`indices` keeps, of
every run of consecutive samples (a bucket, about a pixel column of a time series), the samples
where each coordinate is smallest and largest, in their order, so that the drawn line reaches
every extreme the full trace reaches (the min/max-per-column rule of line-chart decimation).
Nothing here changes a value: the kept points are samples of the trace, and the scores are
computed from the full record elsewhere (:mod:`app.views`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["indices", "is_sorted"]


def is_sorted(x: np.ndarray) -> bool:
    """Whether ``x`` never decreases (a time axis): then only ``y`` needs its extremes kept."""
    x = np.asarray(x)
    return x.size < 2 or bool(np.all(x[1:] >= x[:-1]))


def _bucket_extremes(v: np.ndarray, edges: np.ndarray) -> list[np.ndarray]:
    """Per bucket ``[edges[i], edges[i+1])`` of ``v``, the index of its minimum and maximum
    (non-finite samples are ignored; a bucket of them keeps its first sample)."""
    finite = np.isfinite(v)
    lo = np.where(finite, v, np.inf)
    hi = np.where(finite, v, -np.inf)
    size = np.diff(edges)
    width = int(size.max())
    n_b = edges.size - 1
    # Buckets padded to one width: a 2-D view with the padding at +-inf, never chosen.
    pos = edges[:-1, None] + np.arange(width)[None, :]
    inside = np.arange(width)[None, :] < size[:, None]
    pos = np.where(inside, pos, edges[:-1, None])
    lo_b = np.where(inside, lo[pos], np.inf)
    hi_b = np.where(inside, hi[pos], -np.inf)
    rows = np.arange(n_b)
    return [pos[rows, np.argmin(lo_b, axis=1)], pos[rows, np.argmax(hi_b, axis=1)]]


def indices(x: np.ndarray, y: np.ndarray, n: int) -> np.ndarray:
    """Sorted indices of at most about ``n`` samples of the trace ``(x, y)`` that keep its extremes.

    The samples are split into runs of consecutive indices (buckets); each bucket keeps its
    samples of smallest and largest ``y`` and, unless ``x`` is sorted (a time series), of
    smallest and largest ``x``: ``n / 2`` buckets for a time series (about one per pixel column),
    ``n / 4`` otherwise (a loop, whose tips are extremes of ``x``). The first and last samples are
    always kept. A trace of at most ``n`` samples is kept whole.

    Parameters
    ----------
    x, y : numpy.ndarray
        The trace's coordinates, of one length.
    n : int
        The budget of points (at least 4).

    Returns
    -------
    numpy.ndarray
        Increasing indices into ``x`` and ``y``.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    size = y.size
    if x.size != size:
        raise ValueError(f"x and y must have one length; got {x.size} and {size}")
    n = max(int(n), 4)
    if size <= n:
        return np.arange(size)
    sorted_x = is_sorted(x)
    per_bucket = 2 if sorted_x else 4
    buckets = max(1, (n - 2) // per_bucket)
    edges = np.unique(np.linspace(0, size, buckets + 1).round().astype(np.int64))
    keep = _bucket_extremes(y, edges)
    if not sorted_x:
        keep += _bucket_extremes(x, edges)
    return np.unique(np.concatenate([*keep, [0, size - 1]]))
