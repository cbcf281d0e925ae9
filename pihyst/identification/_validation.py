"""Scores of a fitted model on records it was not fitted on (docs/identification.md).

The in-record hold-out measures the same session's later samples; a record of another session
or excitation measures what the model file will do tomorrow. :func:`score` runs a model over a
whole record from its initial play states, exactly as ``pihyst apply MODEL FILE --skip S`` does
(the same samples scored, the same numbers): the output's first ``ceil(delay / dt)`` samples,
which run on the held first input sample, and the record's skip are left out of the score.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import DataError
from ..model._modified import ModifiedPI
from ._alignment import AUTO
from ._record import Record
from ._rules import FitWarning, beyond_range, beyond_warning, skip_rule

if TYPE_CHECKING:
    from ..model._tare import Tare

__all__ = ["HOLDOUT_LABEL", "Rezeroed", "Score", "rezero_on_window", "score", "scored_from",
           "validation_label"]

HOLDOUT_LABEL = "in-record hold-out: same session, later samples"
TRAIN_LABEL = "in-record training window"


def scored_from(skip: int, delay: float, dt: float) -> int:
    """The first scored output sample of a record: the skip, then the ``ceil(delay / dt)`` output
    samples that run on the held first input sample (as ``pihyst apply`` and :func:`score`)."""
    return int(skip) + math.ceil(float(delay or 0.0) / dt - 1e-9)


def validation_label(name: str, window: tuple[float, float] | None = None) -> str:
    """What a validation score measures (``window``: the re-zeroing window, seconds)."""
    tared = "" if window is None else f", re-zeroed on [{window[0]:g}, {window[1]:g}) s"
    return f"validation {name or 'record'}: another record{tared}"


@dataclass(frozen=True)
class Rezeroed:
    """A model re-zeroed on a window of a record: the tared model, its :class:`pihyst.model.Tare`,
    the number of samples the tare was fitted on and the first sample after the window."""

    model: object
    tare: Tare
    fitted: int
    scored_from: int


def rezero_on_window(model, x: np.ndarray, z: np.ndarray, dt: float,
                     window: tuple[float, float]) -> Rezeroed:
    """``model`` re-zeroed (least-squares gain and offset, :func:`pihyst.model.tare`) on
    ``[t0, t1)`` seconds of a run, as ``pihyst apply --tare T0:T1`` does.

    ``x`` is the column the model is driven by and ``z`` the measured other column, sample for
    sample. A forward model's output is fitted to the measured output; for a controller (its
    input the desired output, its output the actuator input) the tare of its forward model is
    fitted with the two columns' roles swapped, and the controller is then driven by
    ``(z - o) / g``. Scores after a tare start at ``scored_from`` (the window's end).
    """
    from ..model import is_controller, tare, with_tare

    n = int(np.size(x))
    start, stop = round(window[0] / dt), round(window[1] / dt)
    if stop > n:
        raise DataError(f"the tare window [{window[0]:g}, {window[1]:g}) s ends after the record "
                        f"({n * dt:g} s scored)")
    if is_controller(model):
        x, z = z, x
    t = tare(model, x, z, window=slice(start, stop))
    return Rezeroed(with_tare(model, t), t, stop - start, stop)


@dataclass(frozen=True)
class Score:
    """The rms and largest error of a model on some samples, in output units and % of their range.

    ``label`` says what the score measures; ``beyond`` is the fraction of the scored inputs
    beyond the training input range (``nan`` when unknown).
    """

    label: str
    name: str
    samples: int
    skip: int
    rmse: float
    max_error: float
    output_range: float
    beyond: float = math.nan
    warnings: tuple = ()
    tare: dict | None = None  # gain, offset and window (s) of the re-zeroing scored after, if any

    @property
    def rmse_pct(self) -> float:
        return 100.0 * self.rmse / self.output_range

    @property
    def max_error_pct(self) -> float:
        return 100.0 * self.max_error / self.output_range

    def summary(self) -> dict:
        return {"label": self.label, "name": self.name, "samples": self.samples, "skip_samples": self.skip,
                "rmse": self.rmse, "rmse_pct": self.rmse_pct, "max_error": self.max_error,
                "max_error_pct": self.max_error_pct, "output_range": self.output_range,
                "beyond_training_range": None if math.isnan(self.beyond) else self.beyond,
                **({} if self.tare is None else {"tare": dict(self.tare)})}

    def line(self, unit: str) -> str:
        """One line of the report."""
        after = f" after a skip of {self.skip}" if self.skip else ""
        return (f"{self.label} ({self.samples} samples{after}): rmse {self.rmse:.4g} {unit} "
                f"({self.rmse_pct:.3f} %), "
                f"max {self.max_error:.4g} {unit} ({self.max_error_pct:.3f} %)"
                + ("" if self.tare is None else
                   f"; tare gain {self.tare['gain']:.6g}, offset {self.tare['offset']:.6g} {unit}"))


def from_errors(label: str, name: str, e: np.ndarray, measured: np.ndarray, skip: int = 0, x=None,
                train_range=None) -> Score:
    """A score from errors and the measured output of the same samples (range 1 if constant)."""
    if e.size < 1:
        raise DataError(f"{label}: no samples left to score")
    span = float(np.ptp(measured)) or 1.0
    beyond = beyond_range(x, *train_range)[0] if x is not None and train_range is not None else math.nan
    return Score(label=label, name=name, samples=int(e.size), skip=int(skip),
                 rmse=float(np.sqrt(np.mean(e**2))), max_error=float(np.max(np.abs(e))), output_range=span,
                 beyond=beyond)


def score(model: ModifiedPI, record: Record, *, train_range: tuple[float, float] | None = None,
          tare_window: tuple[float, float] | None = None) -> Score:
    """Score ``model`` on ``record`` as ``pihyst apply`` does (module docstring).

    Parameters
    ----------
    model : the fitted model (run from its own initial play states).
    record : the record; its ``skip`` (samples, or ``"auto"``: the fit's bounded rule) is left
        out of the score.
    train_range : the training input range ``(lo, hi)``; with it, inputs beyond it are counted
        and warned about (``validation-beyond-range``).
    tare_window : ``(t0, t1)`` seconds: the model is first re-zeroed on ``[t0, t1)`` of the record
        (:func:`rezero_on_window`) and scored from ``t1`` on (or from the usual first sample, if
        later), as ``pihyst apply --tare T0:T1`` scores.
    """
    warnings: list[FitWarning] = []
    if record.skip == AUTO:
        skip, _, w = skip_rule(record.x, record.dt)
        warnings += [w] if w else []
    else:
        skip = int(record.skip)
    first, applied = 0, None
    run: Any = model  # the model as scored: re-zeroed, if asked
    if tare_window is not None:
        r = rezero_on_window(model, record.x, record.z, record.dt, tare_window)
        run, first = r.model, r.scored_from
        applied = {**r.tare.to_dict(), "window_s": list(tare_window)}  # as `pihyst apply --json`
    start = max(scored_from(skip, float(getattr(model, "delay", 0.0) or 0.0), record.dt), int(first))
    out = run(record.x)
    rows = slice(start, record.n)
    label = validation_label(record.name, tare_window)
    s = from_errors(label, record.name, out[rows] - record.z[rows], record.z[rows], skip,
                    record.x[rows], train_range)
    if train_range is not None:
        w = beyond_warning("validation-beyond-range", f"validation {record.name or 'record'}",
                           record.x[rows], *train_range)
        warnings += [w] if w else []
    return Score(**{**s.__dict__, "warnings": tuple(warnings), "tare": applied})
