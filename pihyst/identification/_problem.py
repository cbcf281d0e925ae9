"""The fixed parts of one identification and its stages on them (chapter eq. 9-10).

A :class:`Problem` holds the records of a fit (one, or several identified jointly), the shared
play thresholds and the options. Each record keeps its own skip, its own aligned training and
hold-out windows and its own regressors (one :class:`pihyst.identification._solver.Bank` per
record and candidate delay: the play states and the creep low-passes start afresh at each
record's first sample); the stages stack the training rows of all records into one least-squares
problem with shared play, dead-zone and creep weights and one delay. The output offset is one
for all records, or one per record (``offsets="per-record"``). With one record every stage is
exactly the single-record computation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._lazy import lazy_function
from ..errors import DataError
from ..model._delay import history_length
from ..model._operators import deadzone_thresholds_uniform
from . import _solver as fs
from ._auto import pick_tau
from ._delay import scan_delay
from ._options import Options

minimize_scalar = lazy_function("scipy.optimize", "minimize_scalar")

__all__ = ["Linear", "Part", "Problem"]


@dataclass(frozen=True, eq=False)
class Part:
    """One record of a fit: its arrays, skip (input samples), the rule that chose it, its name."""

    x: np.ndarray
    z: np.ndarray
    skip: int
    skip_rule: str
    name: str = ""


@dataclass(frozen=True, eq=False)
class Linear:
    """A solution of eq. 10: weights, forward saturation and the output offset of each record."""

    w: np.ndarray
    wc: np.ndarray
    d: np.ndarray
    ws: np.ndarray
    offsets: tuple  # one output offset per record
    residual: np.ndarray


def _windows(n: int, skip: int, train_fraction: float, train_samples: int | None):
    rest = n - skip
    n_train = int(train_samples) if train_samples is not None else round(rest * train_fraction)
    n_train = min(max(n_train, 1), rest)
    return slice(skip, skip + n_train), slice(skip + n_train, n)


def _stack(arrays):
    return arrays[0] if len(arrays) == 1 else np.concatenate(arrays)


class Problem:
    """The records, the shared thresholds ``r`` and the options of one identification."""

    def __init__(self, parts: list[Part], r: np.ndarray, opts: Options, x_off: float):
        self.parts = parts
        self.r, self.d, self.m = r, opts.operators.d, opts.operators.n_deadzone
        self.eps, self.x_off, self.z_offset, self.dt = opts.solver.eps, x_off, opts.offsets.z_offset, opts.dt
        self.tf, self.ts = opts.window.train_fraction, opts.window.train_samples
        self.bounded = opts.solver.bounded
        self.free = self.z_offset == "auto"
        self.per_record = opts.offsets.per_record and len(parts) > 1

    def lag_of(self, delay: float) -> int:
        return history_length(delay, self.dt)

    def windows(self, delay: float) -> list[tuple[slice, slice]]:
        """Training and hold-out windows of each record, in aligned samples (output sample - lag)."""
        L = self.lag_of(delay)
        out = []
        for p in self.parts:
            n = p.x.size - L
            if n - p.skip < 4 * (self.r.size + self.m):
                where = f" of record {p.name!r}" if len(self.parts) > 1 and p.name else ""
                raise DataError(f"a delay of {L} samples leaves too few samples after the skip of "
                                f"{p.skip}{where}")
            out.append(_windows(n, p.skip, self.tf, self.ts))
        return out

    def rows(self, delay: float) -> list[slice]:
        """The training rows of each record in output samples."""
        L = self.lag_of(delay)
        return [slice(L + tr.start, L + tr.stop) for tr, _ in self.windows(delay)]

    def banks(self, delay: float, states, taus, stops=None) -> list[fs.Bank]:
        """Regressors of each record (up to ``stops[k]`` samples), play states ``states[k]``."""
        return [fs.bank(p.x if stops is None else p.x[: stops[k]], delay, self.dt, self.x_off, self.r,
                        states[k], taus) for k, p in enumerate(self.parts)]

    def _targets(self, rows: list[slice]):
        """Stacked training outputs, their offset(s) (a number or one per row) and the dead-zone
        thresholds of the inverse saturation."""
        zts = [p.z[rw] for p, rw in zip(self.parts, rows, strict=True)]
        zt = _stack(zts)
        if self.per_record:
            z_lo = _stack([np.full(a.size, float(a.min())) for a in zts])
            z_span = float(np.ptp(zt - z_lo))
        else:
            z_lo = float(zt.min()) if self.free else float(self.z_offset)
            z_span = float(np.ptp(zt))
        if z_span <= 0:
            raise DataError("the output is constant over the training window; nothing to fit")
        d_inv = deadzone_thresholds_uniform(z_span, self.m) if self.d is None else np.asarray(self.d, float)
        return zt, z_lo, d_inv

    def _groups(self, rows: list[slice]) -> np.ndarray | None:
        """The record index of each stacked row, with per-record offsets (else ``None``)."""
        if not self.per_record:
            return None
        return np.concatenate([np.full(rw.stop - rw.start, k) for k, rw in enumerate(rows)])

    def gain(self, rows: list[slice], xrows: list[slice]) -> float:
        """The record's mean gain: output range over input range of the training windows."""
        zt = _stack([p.z[rw] for p, rw in zip(self.parts, rows, strict=True)])
        xt = _stack([p.x[xr] for p, xr in zip(self.parts, xrows, strict=True)])
        return float(np.ptp(zt)) / max(float(np.ptp(xt)), 1e-300)

    def linear(self, banks, rows: list[slice], xrows: list[slice], *, fast: bool = False) -> Linear:
        """Eq. 10 on the stacked training rows of every record."""
        zt, z_lo, d_inv = self._targets(rows)
        H = _stack([b.H[rw] for b, rw in zip(banks, rows, strict=True)])
        C = _stack([b.C[rw] for b, rw in zip(banks, rows, strict=True)])
        gain = self.gain(rows, xrows)
        w, wc, d, ws, z_off, res = fs.linear_stage(H, C, zt, d_inv, z_lo, self.eps * gain, self.eps,
                                                   self.bounded, self.free, fast=fast,
                                                   groups=self._groups(rows))
        if np.ndim(z_off):
            starts = np.cumsum([0] + [rw.stop - rw.start for rw in rows[:-1]])
            offsets = tuple(float(z_off[s]) for s in starts)
        else:
            offsets = (float(z_off),) * len(self.parts)
        return Linear(w=w, wc=wc, d=d, ws=ws, offsets=offsets, residual=res)

    def choose_tau(self, D: float, states, rows, xrows, candidates, sub) -> float:
        """The creep time constant by the training residual of eq. 10 (:func:`creep_plan`)."""
        stops = [rw.stop for rw in rows]

        def rss(tau: float) -> float:
            res = self.linear(self.banks(D, states, [tau], stops), rows, xrows, fast=True).residual
            return float(res @ res)

        scores = []
        for i, tau in enumerate(candidates):
            scores.append(rss(tau))
            sub(0.7 * (i + 1) / len(candidates))
        k = pick_tau(candidates, scores)
        if scores[k] == min(scores) and 0 < k < len(candidates) - 1:
            # A time constant of its own: refine the minimum between the neighbouring grid points.
            lo, hi = math.log(candidates[k - 1]), math.log(candidates[k + 1])
            sol = minimize_scalar(lambda u: rss(math.exp(u)), bounds=(lo, hi), method="bounded",
                                  options={"xatol": 1e-3})
            if sol.fun < scores[k]:
                return float(math.exp(sol.x))
        return float(candidates[k])

    def scan(self, states, taus, hi: int, sub):
        """The delay scan over ``[0, hi]`` samples on one fixed window of output samples per record."""
        rows, xrows = [], []
        for p, (tr_lo, _), (tr_hi, _) in zip(self.parts, self.windows(0.0), self.windows(hi * self.dt),
                                             strict=True):
            rw = slice(tr_lo.start + hi, min(tr_lo.stop, hi + tr_hi.stop))
            rows.append(rw)
            xrows.append(slice(rw.start - hi, min(rw.stop, p.x.size)))
        if sum(rw.stop - rw.start for rw in rows) < 4 * (self.r.size + self.m + len(taus)):
            raise DataError(f"the delay search up to {hi} samples leaves too few training samples; "
                            "lower max_delay or give a longer training window")
        stops = [rw.stop for rw in rows]

        def evaluate(q: float):
            res = self.linear(self.banks(q * self.dt, states, taus, stops), rows, xrows, fast=True).residual
            return float(res @ res), res

        n_offsets = len(self.parts) if self.per_record else 1
        n_params = self.r.size + len(taus) + self.m - 1 + n_offsets * int(self.free)
        return scan_delay(evaluate, 0, hi, n_params=n_params, progress=sub)

    def refine(self, banks, rows: list[slice], xrows: list[slice], lin: Linear) -> fs.Refined:
        """Refinement from the linear solution and from the classical PI; the better one."""
        zt = _stack([p.z[rw] for p, rw in zip(self.parts, rows, strict=True)])
        H = _stack([b.H[rw] for b, rw in zip(banks, rows, strict=True)])
        C = _stack([b.C[rw] for b, rw in zip(banks, rows, strict=True)])
        groups = self._groups(rows)
        z_off = np.array(lin.offsets) if groups is not None else lin.offsets[0]
        kw = dict(lo_h=self.eps * self.gain(rows, xrows), lo_s=self.eps, bounded=self.bounded,
                  free_offset=self.free, d=lin.d, groups=groups)
        starts = [(lin.w, lin.wc, lin.ws, z_off)]
        if lin.d.size > 1:
            # The classical PI is a special case: starting from it too guarantees that the
            # modified model is never worse than the classical one on the training window.
            ones = [np.ones(zt.size)] if groups is None else list(np.eye(len(rows))[groups].T)
            A = np.column_stack([H, C] + (ones if self.free else []))
            p = np.linalg.lstsq(A, zt - (0.0 if self.free else z_off), rcond=None)[0]
            if np.all(np.isfinite(p)):
                nh, nc = H.shape[1], C.shape[1]
                zo = (float(p[-1]) if groups is None else p[nh + nc:]) if self.free else z_off
                starts.append((p[:nh], p[nh : nh + nc], fs.from_slopes(np.ones(lin.d.size)), zo))
        w0, wc0, ws0, zo0 = starts[0]
        best = fs.refine(H, C, zt, ws=ws0, w=w0, wc=wc0, z_offset=zo0, **kw)
        for w0, wc0, ws0, zo0 in starts[1:]:
            sol = fs.refine(H, C, zt, ws=ws0, w=w0, wc=wc0, z_offset=zo0, **kw)
            kept = sol if sol.cost < best.cost else best  # the better one; the work on both counted
            best = fs.Refined(**{**kept.__dict__, "nfev": sol.nfev + best.nfev, "njev": sol.njev + best.njev})
        return best
