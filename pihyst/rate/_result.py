"""What :func:`pihyst.rate.fit_rate` returns: the model, the per-rate slopes and lines (Fig. 11),
and, identified from records, each record's error for both models (issue 20)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import cast

import numpy as np

from ..model._modified import ModifiedPI
from ._model import RateDependentPI

__all__ = ["RateComparison", "RateFitResult"]


def _rate_coefficients(model: RateDependentPI) -> np.ndarray:
    """The model's ``c_i`` of eq. 17. The field is typed ``ndarray | None`` for the constructor's
    default; ``RateDependentPI.__post_init__`` always stores an array (zeros for ``None``)."""
    return cast(np.ndarray, model.c)


@dataclass(frozen=True, eq=False)
class RateComparison:
    """Each record's error for the rate-independent and the rate-dependent model (eq. 9, eq. 19).

    Errors are rms in % of the record's output range after its skip, in-sample (both models
    fitted on all records) and, with ``loro_*``, leave-one-rate-out (fitted on the other
    records, scored on this one; ``None`` without validation or with fewer than
    :data:`pihyst.rate._records.MIN_VALIDATION_RECORDS` records). ``rate_independent`` is the joint
    rate-independent model; ``c_zero`` says the rate terms did not lower the in-sample
    error, so the returned rate-dependent model is the rate-independent one with ``c = 0``.
    ``structure_from`` names the record(s) :func:`pihyst.fit` chose the structure on.

    With an output lag identified (``fit_rate(output_lag="auto")``, docs/output-lag.md),
    ``lag_pct`` and ``loro_lag_pct`` are the errors of hysteresis plus lag (``lag_model``, the
    rate-independent joint fit with a first-order lag; without a lag when none lowered the
    in-sample error). ``alone_pct`` is the slowest record's own rate-independent fit (the
    structure of stage 1) scored on every record. ``chosen`` names the returned model
    (``"rate-independent"``, ``"hysteresis + lag"`` or ``"rate-dependent"``, the lowest mean
    leave-one-rate-out error), ``choice`` says why.
    """

    names: tuple[str, ...]
    rates: np.ndarray
    skips: tuple[int, ...]
    output_range: np.ndarray
    ri_pct: np.ndarray
    rd_pct: np.ndarray
    rate_independent: ModifiedPI
    c_zero: bool
    structure_from: str
    loro_ri_pct: np.ndarray | None = None
    loro_rd_pct: np.ndarray | None = None
    validation_note: str = ""
    lag_pct: np.ndarray | None = None
    loro_lag_pct: np.ndarray | None = None
    lag_model: ModifiedPI | None = None
    alone_pct: np.ndarray | None = None
    chosen: str = "rate-dependent"
    choice: str = ""

    @property
    def lag_tau(self) -> float | None:
        """The identified output lag's time constant (s), or None (no lag identified or kept)."""
        lag = None if self.lag_model is None else self.lag_model.lag
        return None if lag is None else lag.tau

    def _loro(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(loro_ri_pct, loro_rd_pct)``, or ``None`` without validation (both are set or neither)."""
        if self.loro_ri_pct is None or self.loro_rd_pct is None:
            return None
        return self.loro_ri_pct, self.loro_rd_pct

    @property
    def earned(self) -> bool | None:
        """True when the rate terms lower the mean leave-one-rate-out error (None: not validated)."""
        loro = self._loro()
        if loro is None:
            return None
        ri, rd = loro
        return bool(np.mean(rd) < np.mean(ri))

    def verdict(self) -> str:
        """One line: did the rate terms earn their place, by leave-one-rate-out validation?"""
        loro = self._loro()
        if loro is None:
            return f"rate terms not validated: {self.validation_note}"
        ri, rd = loro
        better = int(np.sum(rd < ri))
        mean_rd, mean_ri = float(np.mean(rd)), float(np.mean(ri))
        word = "earned their place" if self.earned else "did not earn their place"
        return (f"rate terms {word}: leave-one-rate-out error {mean_rd:.3g} % with them, "
                f"{mean_ri:.3g} % without (mean over rates; lower with them on {better} of "
                f"{self.rates.size})")

    def summary(self) -> dict:
        def opt(a):
            return None if a is None else np.asarray(a).tolist()

        return {
            "names": list(self.names), "rates": self.rates.tolist(), "skips": list(self.skips),
            "output_range": self.output_range.tolist(),
            "rate_independent_pct": self.ri_pct.tolist(), "rate_dependent_pct": self.rd_pct.tolist(),
            "loro_rate_independent_pct": opt(self.loro_ri_pct),
            "loro_rate_dependent_pct": opt(self.loro_rd_pct),
            "rate_terms_earned": self.earned, "c_zero": self.c_zero,
            "structure_from": self.structure_from, "verdict": self.verdict(),
            "lag_pct": opt(self.lag_pct), "loro_lag_pct": opt(self.loro_lag_pct), "lag_tau": self.lag_tau,
            "lowest_rate_alone_pct": opt(self.alone_pct), "chosen": self.chosen, "choice": self.choice,
        }

    def report_lines(self, rate_unit: str) -> list[str]:
        loro = self._loro()
        cols = [("indep. %", self.ri_pct), ("rate-dep. %", self.rd_pct), ("+ lag %", self.lag_pct)]
        if loro is not None:
            cols += [("LORO indep. %", loro[0]), ("LORO rate-dep. %", loro[1]),
                     ("LORO + lag %", self.loro_lag_pct)]
        cols += [("slowest alone %", self.alone_pct)]
        shown = [(h, v) for h, v in cols if v is not None]
        head = f"{'record':>16} {'rate':>10} {'skip':>7}"
        head += "".join(f" {h:>{max(9, len(h))}}" for h, _ in shown)
        tau = self.lag_tau
        lag_note = "" if self.lag_pct is None else (
            f"; + lag: rate-independent with an output lag, tau {tau * 1e3:.4g} ms" if tau is not None
            else "; + lag: no lag lowered the in-sample error")
        out = [f"per-record rms error, % of output range (rate in {rate_unit}; structure from "
               f"{self.structure_from}{lag_note})", head]
        for k, name in enumerate(self.names):
            row = f"{name[:16]:>16} {self.rates[k]:>10.4g} {self.skips[k]:>7d}"
            row += "".join(f" {v[k]:>{max(9, len(h))}.3f}" for h, v in shown)
            out.append(row)
        if self.c_zero:
            out.append("the rate terms did not lower the in-sample error: c = 0 kept (the "
                       "rate-independent model)")
        out.append(self.verdict())
        if self.choice:
            out.append(f"model returned: {self.choice}")
        return out


@dataclass(frozen=True, eq=False)
class RateFitResult:
    """What :func:`fit_rate` returns: the model, the per-rate slopes and the lines (Fig. 11).

    ``slopes_per_rate[k, i]`` is ``W_hi`` identified on record ``k`` at rate ``rates[k]``;
    ``intercepts`` (``W_hat_i``) and ``coefficients`` (``c_i``) are the straight lines of eq. 17
    through them (Fig. 11), ``r_squared[i]`` the fraction of the per-rate variation of ``W_hi``
    the line explains (1 when the slope does not vary and the line is exact). With
    ``method="lines"`` the model's ``W_hat`` and ``c`` are those lines; with ``"joint"`` they
    come from the joint fit (``model.W_hat``, ``model.c``) and the lines stay for Fig. 11.
    ``record_rmse[k]`` is the output rmse of the per-record slopes on record ``k``,
    ``line_rmse[k]`` that of the returned rate-dependent model. ``comparison`` (identification
    from records, ``method="output"``) holds each record's error for the rate-independent and
    the rate-dependent model, in-sample and leave-one-rate-out
    (:class:`RateComparison`); ``None`` otherwise.
    """

    model: RateDependentPI
    rates: np.ndarray
    slopes_per_rate: np.ndarray
    intercepts: np.ndarray
    coefficients: np.ndarray
    r_squared: np.ndarray
    record_rmse: np.ndarray
    line_rmse: np.ndarray
    positive: bool
    lag: int
    skip: int
    method: str = "lines"
    delay: float = 0.0
    delay_uncertainty: float = math.nan
    delay_method: str = "given"
    comparison: RateComparison | None = None

    def line(self, v) -> np.ndarray:
        """The fitted slopes ``W_hat + c v`` at rates ``v`` (rows), for drawing Fig. 11."""
        v = np.asarray(v, dtype=float)
        return self.intercepts + self.coefficients * v[..., None]

    def summary(self) -> dict:
        """The figures as a JSON-ready dict."""
        return {
            "n_play": self.model.n_play,
            "n_records": int(self.rates.size),
            "rates": self.rates.tolist(),
            "v_max": self.model.v_max,
            "slopes_per_rate": self.slopes_per_rate.tolist(),
            "intercepts": self.intercepts.tolist(),
            "coefficients": self.coefficients.tolist(),
            "r_squared": self.r_squared.tolist(),
            "record_rmse": self.record_rmse.tolist(),
            "line_rmse": self.line_rmse.tolist(),
            "positive": self.positive,
            "method": self.method,
            "model_W_hat": self.model.W_hat.tolist(),
            "model_c": _rate_coefficients(self.model).tolist(),
            "lag_samples": self.lag,
            "skip_samples": self.skip,
            "delay": self.delay,
            "delay_uncertainty": self.delay_uncertainty if math.isfinite(self.delay_uncertainty) else None,
            "delay_method": self.delay_method,
            "well_conditioned": self.model.is_well_conditioned,
            **({"comparison": self.comparison.summary()} if self.comparison is not None else {}),
        }

    def to_json(self) -> str:
        return json.dumps(self.summary(), indent=2)

    def report(self) -> str:
        """A readable report: the lines of eq. 17 with R^2, and the errors per rate."""
        m = self.model
        ru = f"{m.input_unit}/s"
        lines = [
            f"rate-dependent modified PI, {m.n_play} play + {m.n_deadzone} dead-zone operators, "
            f"{self.rates.size} records at {self.rates.min():.4g}-{self.rates.max():.4g} {ru}"
            f" (v_max {m.v_max:.4g} {ru})" + (", slopes kept positive" if self.positive else ""),
            f"delay {self.delay * 1e3:.4g} ms = {self.delay / m.dt:.3g} samples"
            + (f" +- {self.delay_uncertainty * 1e3:.2g} ms" if math.isfinite(self.delay_uncertainty) else "")
            + f" ({'estimated' if self.delay_method == 'auto' else 'given'}); records aligned by it",
            "per-rate lines (Fig. 11)" + ("" if self.method == "lines" else
                                            "; model from the joint fit in the last two columns"),
            f"{'i':>3} {'r_i':>10} {'W_hat_i':>11} {'c_i':>12} {'R^2':>8} {'spread':>9}"
            + ("" if self.method == "lines" else f" {'model W_hat':>11} {'model c':>12}"),
        ]
        # A slope that hardly moves with rate has a low R^2 and a small spread (max - min).
        spread = np.ptp(self.slopes_per_rate, axis=0)
        c = _rate_coefficients(m)
        for i in range(m.n_play):
            joint = "" if self.method == "lines" else f" {m.W_hat[i]:>11.5g} {c[i]:>12.4e}"
            lines.append(
                f"{i:>3} {m.r[i]:>10.4g} {self.intercepts[i]:>11.5g} {self.coefficients[i]:>12.4e} "
                f"{self.r_squared[i]:>8.4f} {spread[i]:>9.3g}{joint}"
            )
        lines.append(f"{'rate':>10} {'rmse at rate':>14} {'rmse of model':>14}  ({m.output_unit})")
        for v, e1, e2 in zip(self.rates, self.record_rmse, self.line_rmse, strict=True):
            lines.append(f"{v:>10.4g} {e1:>14.4g} {e2:>14.4g}")
        if self.comparison is not None:
            lines += self.comparison.report_lines(ru)
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.report()
