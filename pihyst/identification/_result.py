"""What :func:`pihyst.fit` returns: the model, its errors, the automatic choices and the solver's report."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from ..model._creep import Creep
from ..model._modified import ModifiedPI

__all__ = ["FitResult", "RecordFit"]


def _stats(e: np.ndarray) -> tuple[float, float]:
    return float(np.sqrt(np.mean(e**2))), float(np.max(np.abs(e)))


def _initial_state(model: ModifiedPI) -> str:
    if not np.any(model.y0):
        return "zero"
    return "loop-bottom" if np.array_equal(model.y0, model.r) else "given"


@dataclass(frozen=True, eq=False)
class RecordFit:
    """One record of a joint fit: its skip, windows, initial play states, output offset and errors.

    Arrays and windows are aligned as in :class:`FitResult` (``x`` the delayed input).
    """

    name: str
    skip: int
    skip_rule: str
    train: slice
    holdout: slice
    initial_state: str
    z_offset: float
    output_range: float
    train_rmse: float
    train_max_error: float
    holdout_rmse: float | None
    holdout_max_error: float | None
    x: np.ndarray = field(repr=False)
    measured: np.ndarray = field(repr=False)
    fitted: np.ndarray = field(repr=False)

    @classmethod
    def score(cls, name, model: ModifiedPI, x, z, L: int, train: slice, holdout: slice, skip: int,
              skip_rule: str, xd) -> RecordFit:
        """Run ``model`` over the record and score its training and hold-out windows."""
        fitted = model(x)
        e = fitted[L:] - z[L:]
        tr = _stats(e[train])
        ho = _stats(e[holdout]) if holdout.stop > holdout.start else (None, None)
        return cls(name=name, skip=skip, skip_rule=skip_rule, train=train, holdout=holdout,
                   initial_state=_initial_state(model), z_offset=float(model.z_offset),
                   output_range=float(np.ptp(z[L:][skip:])), train_rmse=tr[0], train_max_error=tr[1],
                   holdout_rmse=ho[0], holdout_max_error=ho[1], x=xd, measured=z[L:], fitted=fitted[L:])

    def summary(self) -> dict:
        """The figures as a JSON-ready dict."""
        def pct(v):
            return None if v is None else 100.0 * v / self.output_range

        return {
            "name": self.name, "skip_samples": self.skip, "skip_rule": self.skip_rule,
            "train_samples": self.train.stop - self.train.start,
            "holdout_samples": self.holdout.stop - self.holdout.start,
            "initial_state": self.initial_state, "z_offset": self.z_offset,
            "output_range": self.output_range,
            "train_rmse": self.train_rmse, "train_rmse_pct": pct(self.train_rmse),
            "train_max_error": self.train_max_error, "train_max_error_pct": pct(self.train_max_error),
            "holdout_rmse": self.holdout_rmse, "holdout_rmse_pct": pct(self.holdout_rmse),
            "holdout_max_error": self.holdout_max_error, "holdout_max_error_pct": pct(self.holdout_max_error),
        }


@dataclass(frozen=True, eq=False)
class FitResult:
    """What :func:`pihyst.fit` returns.

    Errors are ``model - measured``; ``*_pct`` figures are percent of ``output_range`` (the
    peak-to-peak measured output over the scored record, after ``skip``). The arrays ``x``,
    ``measured`` and ``fitted`` are aligned: ``x`` is the input delayed by ``delay`` and cut to
    the output samples that follow the record's first input sample by the delay (``lag``
    samples, rounded up for a fractional delay), so ``x[k]`` drives ``measured[k]``.

    ``delay`` (seconds) is the loop delay of the model, ``delay_uncertainty`` its standard
    uncertainty (seconds; ``nan`` when the delay was given, see
    :mod:`pihyst.identification` for the method), ``lag`` the delay in whole samples
    (rounded). ``creep`` holds the creep operators' time constants and weights (``None``
    without creep), ``creep_rule`` why. ``skip`` is in input samples, ``skip_rule`` the rule
    that chose it. ``solver_status``, ``solver_message`` and ``solver_evaluations`` are the
    nonlinear refinement's (scipy ``least_squares``; status ``None`` when not refined).

    Several records (``fit([rec_a, rec_b])``): the top-level arrays, windows and errors are the
    first record's, ``records`` holds each record's (:class:`RecordFit`). ``train_input_range``
    is the input range of the training windows; ``warnings`` the named warnings of the
    automatic rules (:mod:`pihyst.identification._rules`); ``validation`` the scores on other
    records (:func:`pihyst.identification._validation.score`, equal to ``pihyst apply``);
    ``n_play_scores`` the candidates of ``n_play="auto"`` with their validation rmse. With
    ``validation_tare``, ``validation`` is scored after re-zeroing each record and
    ``validation_raw`` without it.
    """

    model: ModifiedPI
    mode: str
    lag: int
    skip: int
    train: slice
    holdout: slice
    output_range: float
    train_rmse: float
    train_max_error: float
    holdout_rmse: float | None
    holdout_max_error: float | None
    refined: bool
    x: np.ndarray = field(repr=False)
    measured: np.ndarray = field(repr=False)
    fitted: np.ndarray = field(repr=False)
    delay: float = 0.0
    delay_uncertainty: float = math.nan
    delay_method: str = "given"
    delay_evaluations: int = 0
    creep: Creep | None = None
    creep_rule: str = "off"
    skip_rule: str = "given"
    solver_status: int | None = None
    solver_message: str = "not refined"
    solver_evaluations: int = 0
    records: tuple = ()  # RecordFit of each record of a joint fit (empty for one record)
    train_input_range: tuple = (math.nan, math.nan)
    warnings: tuple = ()  # FitWarning of the automatic rules
    validation: tuple = ()  # Score on each validation record (re-zeroed with validation_tare)
    validation_raw: tuple = ()  # with validation_tare: the scores of the same records without it
    n_play_scores: tuple = ()  # (n_play, mean validation rmse) of each candidate of n_play="auto"

    @property
    def residuals(self) -> np.ndarray:
        """``fitted - measured`` over the whole aligned record (skipped samples included)."""
        return self.fitted - self.measured

    @property
    def train_residuals(self) -> np.ndarray:
        return self.residuals[self.train]

    @property
    def holdout_residuals(self) -> np.ndarray:
        return self.residuals[self.holdout]

    def _pct(self, v: float | None) -> float | None:
        return None if v is None else 100.0 * v / self.output_range

    @property
    def train_rmse_pct(self) -> float:
        return self._pct(self.train_rmse)

    @property
    def train_max_error_pct(self) -> float:
        return self._pct(self.train_max_error)

    @property
    def holdout_rmse_pct(self) -> float | None:
        return self._pct(self.holdout_rmse)

    @property
    def holdout_max_error_pct(self) -> float | None:
        return self._pct(self.holdout_max_error)

    @property
    def initial_state(self) -> str:
        """``"zero"``, ``"loop-bottom"`` or ``"given"``: the play states at the first sample."""
        return _initial_state(self.model)

    @property
    def dt(self) -> float:
        return self.model.dt

    def summary(self) -> dict:
        """The figures as a JSON-ready dict (the CLI's ``--json``)."""
        m = self.model
        u = self.delay_uncertainty
        return {
            "mode": self.mode,
            "initial_state": self.initial_state,
            "n_play": m.n_play,
            "n_deadzone": m.n_deadzone,
            "lag_samples": self.lag,
            "skip_samples": self.skip,
            "train_samples": self.train.stop - self.train.start,
            "holdout_samples": self.holdout.stop - self.holdout.start,
            "refined": self.refined,
            "output_range": self.output_range,
            "train_rmse": self.train_rmse,
            "train_rmse_pct": self.train_rmse_pct,
            "train_max_error": self.train_max_error,
            "train_max_error_pct": self.train_max_error_pct,
            "holdout_rmse": self.holdout_rmse,
            "holdout_rmse_pct": self.holdout_rmse_pct,
            "holdout_max_error": self.holdout_max_error,
            "holdout_max_error_pct": self.holdout_max_error_pct,
            "well_conditioned": m.is_well_conditioned,
            "slopes": m.slopes.tolist(),
            "saturation_slopes": m.saturation_slopes.tolist(),
            "delay": self.delay,
            "delay_samples": self.delay / m.dt,
            "delay_uncertainty": None if not math.isfinite(u) else u,
            "delay_method": self.delay_method,
            "delay_evaluations": self.delay_evaluations,
            "skip_rule": self.skip_rule,
            "creep_tau": [] if self.creep is None else self.creep.tau.tolist(),
            "creep_w": [] if self.creep is None else self.creep.w.tolist(),
            "creep_rule": self.creep_rule,
            "solver_status": self.solver_status,
            "solver_message": self.solver_message,
            "solver_evaluations": self.solver_evaluations,
            "scores": [sc.summary() for sc in self.scores()],
            "warnings": [w.as_dict() for w in self.warnings],
            "records": [rf.summary() for rf in self.records],
            "train_input_range": list(self.train_input_range),
            "n_play_scores": [{"n_play": n, "validation_rmse": v} for n, v in self.n_play_scores],
        }

    def scores(self) -> list:
        """The in-record scores and every validation score, each labelled with what it measures."""
        from ._validation import HOLDOUT_LABEL, TRAIN_LABEL, Score

        out = [Score(TRAIN_LABEL, "", self.train.stop - self.train.start, self.skip, self.train_rmse,
                     self.train_max_error, self.output_range)]
        if self.holdout_rmse is not None:
            out.append(Score(HOLDOUT_LABEL, "", self.holdout.stop - self.holdout.start, self.skip,
                             self.holdout_rmse, self.holdout_max_error, self.output_range))
        if not self.validation_raw:
            return out + list(self.validation)
        return out + [s for pair in zip(self.validation_raw, self.validation, strict=True) for s in pair]

    def _delay_line(self) -> str:
        dt = self.model.dt
        u = self.delay_uncertainty
        unc = f" +- {u * 1e3:.2g} ms ({u / dt:.2g} samples)" if math.isfinite(u) else ""
        how = {"given": "given", "auto": "estimated"}.get(self.delay_method, self.delay_method)
        return (f"delay {self.delay * 1e3:.4g} ms = {self.delay / dt:.3g} samples{unc}, {how}"
                + (f" ({self.delay_evaluations} candidates)" if self.delay_evaluations else ""))

    def _creep_line(self) -> str:
        if self.creep is None:
            return f"creep: none ({self.creep_rule})"
        parts = ", ".join(f"tau {t:.4g} s weight {w:.4g}" for t, w in zip(self.creep.tau, self.creep.w,
                                                                          strict=True))
        return f"creep: {parts} ({self.creep_rule})"

    def report(self) -> str:
        """A readable report of the fit."""
        m = self.model
        u = m.output_unit
        lines = [
            f"modified PI, {m.n_play} play + {m.n_deadzone} dead-zone operators, mode {self.mode}"
            + (", refined" if self.refined else ""),
            self._delay_line(),
            f"skipped {self.skip} samples ({self.skip * m.dt:.4g} s; {self.skip_rule}), "
            f"initial play states: {self.initial_state}",
            self._creep_line(),
            f"output range {self.output_range:.6g} {u}",
            f"train   ({self.train.stop - self.train.start} samples): rmse {self.train_rmse:.4g} {u} "
            f"({self.train_rmse_pct:.3f} %), max {self.train_max_error:.4g} {u} "
            f"({self.train_max_error_pct:.3f} %)",
        ]
        if self.holdout_rmse is not None:
            lines.append(
                f"holdout ({self.holdout.stop - self.holdout.start} samples): rmse "
                f"{self.holdout_rmse:.4g} {u} ({self.holdout_rmse_pct:.3f} %), max "
                f"{self.holdout_max_error:.4g} {u} ({self.holdout_max_error_pct:.3f} %)"
            )
        else:
            lines.append("holdout: none (all samples used for training)")
        for rf in self.records:
            lines.append(self._record_line(rf, u))
        if self.validation:
            lines.append("scores side by side (rmse, max; % of each record's output range):")
            lines.extend("  " + sc.line(u) for sc in self.scores())
        if self.n_play_scores:
            lines.append("n_play chosen on the validation records (mean rmse): " + ", ".join(
                f"{n}: {v:.4g} {u}" for n, v in self.n_play_scores))
        lines.append("play slopes W_h: " + " ".join(f"{v:.4g}" for v in m.slopes))
        lines.append("saturation slopes W_s: " + " ".join(f"{v:.4g}" for v in m.saturation_slopes))
        if self.refined:
            lines.append(f"refinement: status {self.solver_status}, {self.solver_evaluations} "
                         f"evaluations: {self.solver_message}")
        problems = m.conditioning_problems()
        lines.append(
            "conditioning: well-conditioned, eq. 13 inverse is exact"
            if not problems
            else "conditioning: ILL-CONDITIONED: " + "; ".join(problems)
        )
        lines.extend(f"warning {w}" for w in self.warnings)
        return "\n".join(lines)

    @staticmethod
    def _record_line(rf: RecordFit, u: str) -> str:
        s = rf.summary()
        ho = ("" if rf.holdout_rmse is None else
              f", holdout rmse {rf.holdout_rmse:.4g} {u} ({s['holdout_rmse_pct']:.3f} %)")
        return (f"record {rf.name!r}: skipped {rf.skip} samples ({rf.skip_rule.split(':')[0]}), initial "
                f"{rf.initial_state}, offset {rf.z_offset:.6g} {u}; train rmse {rf.train_rmse:.4g} {u} "
                f"({s['train_rmse_pct']:.3f} %)" + ho)

    def __str__(self) -> str:
        return self.report()

    def to_json(self) -> str:
        return json.dumps(self.summary(), indent=2)
