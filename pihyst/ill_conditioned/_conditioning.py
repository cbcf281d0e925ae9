"""Conditioning of a PI model: which slopes are negative, zero or positive (chapter section 6.1).

When a cumulative slope ``W_hi`` (eq. 6) of the play part is zero or negative, the analytic
inverse (eq. 13) divides by zero or returns a curve that is not the reflection of the forward
one (chapter Fig. 17). :func:`diagnose` says which slopes are which, where the loading curve
turns, whether eq. 13 is usable and whether the singularity-free mapping
(:mod:`pihyst.ill_conditioned`) applies, in plain words.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ModelValidationError
from ..model._modified import ModifiedPI
from ..model._operators import loading_curve

__all__ = ["ZERO_RTOL", "Conditioning", "classify", "diagnose"]

ZERO_RTOL = 1e-12
"""A cumulative slope with ``|W_i| <= ZERO_RTOL * max|W|`` counts as zero (rounding of ``cumsum``)."""


def classify(W: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Boolean masks ``(negative, zero, positive)`` of the cumulative slopes ``W`` (eq. 6).

    Slopes with ``|W_i| <= ZERO_RTOL * max|W|`` count as zero.
    """
    scale = float(np.max(np.abs(W))) if W.size else 0.0
    zero = np.abs(W) <= ZERO_RTOL * scale
    return (W < 0) & ~zero, zero, (W > 0) & ~zero


@dataclass(frozen=True)
class Conditioning:
    """What :func:`diagnose` found about a model's slopes (chapter section 6.1).

    Attributes
    ----------
    slopes : cumulative play slopes ``W_hi`` (eq. 6).
    negative, zero, positive : indices ``i`` of the slopes of each sign (interval
        ``[r_i, r_{i+1})`` of the loading curve).
    saturation_slopes : cumulative saturation slopes ``W_si``; ``saturation_nonpositive`` the
        indices where the saturation is not increasing.
    turn_start, turn_end : input where the loading curve stops falling (its minimum, chapter
        Fig. 16, the chapter's ``x1``) and where it starts rising (``x2``); equal when no slope
        is zero, ``None`` when the loading curve never falls or stands still.
    turn_output : ``phi`` at the turn (the loading curve's minimum), or ``None``.
    eq13_usable : every play and saturation slope is positive, so eq. 13 is the inverse.
    eq13_forceable : eq. 13 can at least be evaluated (no slope is exactly zero); its result is
        then not an inverse (:meth:`ModifiedPI.inverse` with ``force=True``).
    pattern : ``"well-conditioned"``, ``"negative-zero-positive"`` (the chapter's case: falling,
        then flat, then rising), ``"no positive slope"``, ``"zero last slope"`` or ``"other"``.
    mapping_applicable : the singularity-free mapping (Table 3) can be built.
    explanation : a plain-language summary for a user.
    """

    slopes: np.ndarray
    negative: tuple[int, ...]
    zero: tuple[int, ...]
    positive: tuple[int, ...]
    saturation_slopes: np.ndarray
    saturation_nonpositive: tuple[int, ...]
    turn_start: float | None
    turn_end: float | None
    turn_output: float | None
    eq13_usable: bool
    eq13_forceable: bool
    pattern: str
    mapping_applicable: bool
    explanation: str


def _pattern(neg: np.ndarray, zero: np.ndarray, pos: np.ndarray) -> str:
    if pos.all():
        return "well-conditioned"
    if not pos.any():
        return "no positive slope"
    if zero[-1]:
        return "zero last slope"
    first_pos = int(np.argmax(pos))
    lead = neg[:first_pos]
    n_neg = first_pos if lead.all() else int(np.argmin(lead))
    if pos[first_pos:].all() and zero[n_neg:first_pos].all():
        return "negative-zero-positive"
    return "other"


def diagnose(model: ModifiedPI) -> Conditioning:
    """Conditioning of a model: slope signs, the loading curve's turn, eq. 13 and the mapping.

    Examples
    --------
    The chapter's example of section 6.1 (Fig. 16):

    >>> m = ModifiedPI(r=[0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2])
    >>> c = diagnose(m)
    >>> c.negative, c.positive, c.turn_start, round(c.turn_output, 6)
    ((0, 1), (2, 3, 4, 5), 2.0, -0.3)
    >>> c.eq13_usable, c.mapping_applicable
    (False, True)
    """
    if not isinstance(model, ModifiedPI):
        raise ModelValidationError(
            f"diagnose() needs a ModifiedPI (a forward model); got {type(model).__name__}"
        )
    W = model.slopes
    Ws = model.saturation_slopes
    neg, zero, pos = classify(W)
    sat_bad = np.flatnonzero(~(Ws > 0))
    pattern = _pattern(neg, zero, pos)
    turn_start = turn_end = turn_output = None
    if pattern == "negative-zero-positive":
        first_pos = int(np.argmax(pos))
        first_flat = int(np.argmax(zero)) if zero.any() else first_pos
        turn_start = float(model.r[first_flat] + model.x_offset)
        turn_end = float(model.r[first_pos] + model.x_offset)
        turn_output = float(loading_curve(model.r[first_flat], model.r, model.w))
    eq13_usable = bool(model.is_well_conditioned)
    eq13_forceable = bool(np.all(W != 0) and np.all(Ws != 0))
    mapping_applicable = pattern in ("well-conditioned", "negative-zero-positive") and not sat_bad.size
    return Conditioning(
        slopes=W,
        negative=tuple(int(i) for i in np.flatnonzero(neg)),
        zero=tuple(int(i) for i in np.flatnonzero(zero)),
        positive=tuple(int(i) for i in np.flatnonzero(pos)),
        saturation_slopes=Ws,
        saturation_nonpositive=tuple(int(i) for i in sat_bad),
        turn_start=turn_start,
        turn_end=turn_end,
        turn_output=turn_output,
        eq13_usable=eq13_usable,
        eq13_forceable=eq13_forceable,
        pattern=pattern,
        mapping_applicable=mapping_applicable,
        explanation=_explain(model, W, neg, zero, pattern, sat_bad, turn_start, turn_end, turn_output),
    )


def _intervals(model: ModifiedPI, idx: np.ndarray) -> str:
    parts = []
    for i in np.flatnonzero(idx):
        hi = f"{model.r[i + 1] + model.x_offset:g}" if i + 1 < model.r.size else "..."
        parts.append(f"[{model.r[i] + model.x_offset:g}, {hi})")
    return ", ".join(parts)


def _explain(model, W, neg, zero, pattern, sat_bad, turn_start, turn_end, turn_output) -> str:
    unit = model.input_unit
    lines = []
    if pattern == "well-conditioned":
        lines.append(
            "Every slope of the loading curve is positive: the output always rises with the input, "
            "so the analytic inverse (eq. 13) is exact and the singularity-free mapping is the identity."
        )
    else:
        if neg.any():
            lines.append(
                f"The loading curve falls on input interval(s) {_intervals(model, neg)} {unit} "
                f"(slopes {', '.join(f'{v:.4g}' for v in W[neg])}): more input gives less output there."
            )
        if zero.any():
            lines.append(
                f"It is flat on {_intervals(model, zero)} {unit}: the output does not move, so eq. 13 "
                "divides by zero."
            )
        if pattern == "negative-zero-positive":
            lines.append(
                f"It turns at input {turn_start:g} {unit}"
                + (f" (flat up to {turn_end:g} {unit})" if turn_end != turn_start else "")
                + f", where it reaches its minimum {turn_output:.4g}, and rises after that. "
                "Eq. 13 is not an inverse here (chapter Fig. 17); the singularity-free mapping "
                "(chapter section 6.2) inverts one periodic loop, and the exact inverse any trajectory."
            )
        elif pattern == "no positive slope":
            lines.append(
                "No slope is positive: the loading curve never rises, so there is no "
                "well-conditioned part to map onto; the mapping does not apply."
            )
        elif pattern == "zero last slope":
            lines.append(
                "The last slope is zero: beyond the last threshold the output stops moving, so "
                "eq. 22 has no x2 and the mapping does not apply."
            )
        else:
            lines.append(
                "The slopes change sign more than once (not falling, then flat, then rising): the "
                "chapter's mapping (Table 3) does not cover this shape; the exact inverse does."
            )
    if sat_bad.size:
        lines.append(
            "The saturation is not increasing from y = "
            + ", ".join(f"{model.d[i]:g}" for i in sat_bad)
            + ": its inverse does not exist, so neither eq. 13 nor the mapping can be used."
        )
    return " ".join(lines)
