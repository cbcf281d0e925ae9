"""A designed identification record: one command signal that shows a fit more than a sine does.

A constant-amplitude sine identifies the major loop and nothing about minor loops, holds or
rates (docs/identification-records.md). :class:`IdentificationExcitation` is a command signal,
in the units of the rig's input (volts of a D/A card, or um), made of named segments that follow
each other without a jump:

``settle-in``
    a slow raised-cosine ramp from the rest value up to ``x_max`` and down to ``x_min``. Reaching
    ``x_max`` wipes out whatever the hysteresis remembered from before the record (the wiping-out
    property of the PI and Preisach models, chapter section 2), so the rest of the record starts
    from a known state; a fit leaves this segment out (its ``skip``).
``major loop``
    ``major_cycles`` cycles of ``x_min + R/2 (1 - cos 2 pi f t)`` (``R = x_max - x_min``,
    ``f = major_hz``): the loop a sine record identifies.
``amplitude ramp up``, ``amplitude ramp down``
    ``ramp_cycles`` cycles each of the same cosine with its amplitude growing linearly from
    ``RAMP_START`` of ``R`` to ``R``, then shrinking back: loops hanging from ``x_min`` of every
    size, so the plays with small thresholds are seen open and closed.
``holds``
    the middle of the range held on the ascending branch, then ``x_max``, the middle on the
    descending branch and ``x_min``, each for ``hold_s`` (raised-cosine moves of half a major
    period between them): creep after rises and falls, and the loop's width at rest.
``minor loops from above``, ``minor loops from below``
    from ``x_max`` (then from ``x_min``) ``nested_loops`` half-waves of a damped oscillation about
    the middle, turning at ``mid +- R/2 q^k`` (``q = nested_ratio``), each inside the last: minor
    loops nested towards the middle, entered from either branch, as the delay-aware bench
    experiments' :class:`~pihyst.experiments.InnerLoops` records do.
``rate sweep``
    a logarithmic sine sweep over the full range from ``sweep_hz[0]`` to ``sweep_hz[1]``
    (:class:`~pihyst.experiments.Sweep`), a whole number of cycles long so it ends at ``x_min``:
    the same time in every octave, so every rate of the band weighs alike.
``end at rest``
    a move from ``x_min`` to the rest value and a hold of ``end_s`` there.

:func:`identification_excitation` samples the signal at the rig's sample period;
``pihyst excitation`` writes it as a CSV file (time and command) for a real rig to play.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import io
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..errors import ExperimentError
from ..files.export.text import csv_text
from ..validate import MAX_DT, MIN_DT, integer, number
from ._trajectories import Sweep

__all__ = [
    "MAX_EXCITATION_SAMPLES",
    "MIN_SAMPLES_PER_PERIOD",
    "IdentificationExcitation",
    "Segment",
    "excitation_csv",
    "excitation_design",
    "identification_excitation",
]

#: Every period of the signal (the major loop's, the sweep's top frequency) spans at least this
#: many samples, so the D/A staircase still follows the cosine and the rates are what they say.
MIN_SAMPLES_PER_PERIOD = 20
#: Most samples a designed record may have (two float64 arrays of 160 MB).
MAX_EXCITATION_SAMPLES = 10_000_000
#: The amplitude ramps start and end at this share of the range.
RAMP_START = 0.1
#: The default top of the rate sweep, Hz (lowered to the sample rate's limit when it is higher).
DEFAULT_SWEEP_HZ = (0.5, 20.0)

_finite = functools.partial(number, error=ExperimentError)
_integer = functools.partial(integer, error=ExperimentError)


class Segment(NamedTuple):
    """One named part of a designed record and its time window ``[start_s, stop_s)``."""

    name: str
    start_s: float
    stop_s: float


def _half_wave(a: float, b: float, length: float) -> Callable[[np.ndarray], np.ndarray]:
    """Raised-cosine move from ``a`` to ``b`` over ``length`` s (zero slope at both ends)."""
    return lambda tau: a + (b - a) * 0.5 * (1 - np.cos(np.pi * np.clip(tau / length, 0.0, 1.0)))


def _hold(v: float) -> Callable[[np.ndarray], np.ndarray]:
    return lambda tau: np.full(np.shape(tau), v)


@dataclass(frozen=True)
class IdentificationExcitation:
    """The designed identification record as a function of time (module docstring: segments).

    Parameters
    ----------
    x_min, x_max : float
        The command's range (the rig's input units, e.g. V); every segment stays inside it.
    rest : float, optional
        The value the record starts and ends at (default ``x_min``); inside the range.
    major_hz : float
        Frequency of the major loop, the amplitude ramps and the minor loops (each half-wave
        lasts half its period), Hz.
    major_cycles, ramp_cycles, nested_loops : int
        Cycles of the major loop; cycles of each amplitude ramp; half-waves of each nested set.
    nested_ratio : float
        Ratio ``q`` of the amplitudes of successive nested half-waves, in (0, 1).
    hold_s, settle_s, end_s : float
        Length of each of the four holds; of the settle-in; of the last hold at rest, s.
    sweep_hz : (float, float)
        Start and end frequencies of the logarithmic rate sweep, Hz.
    sweep_s : float
        Requested length of the sweep, s; rounded to a whole number of cycles (at least one).

    Examples
    --------
    >>> ex = IdentificationExcitation(0.0, 10.0)
    >>> [s.name for s in ex.segments][:3]
    ['settle-in', 'major loop', 'amplitude ramp up']
    >>> t, x = ex.sample(1e-3)
    >>> bool(x.min() >= 0.0 and x.max() <= 10.0 and x[0] == x[-1] == 0.0)
    True
    """

    x_min: float
    x_max: float
    rest: float | None = None
    major_hz: float = 1.0
    major_cycles: int = 3
    ramp_cycles: int = 4
    nested_loops: int = 8
    nested_ratio: float = 0.8
    hold_s: float = 2.0
    settle_s: float = 4.0
    end_s: float = 1.0
    sweep_hz: tuple[float, float] = DEFAULT_SWEEP_HZ
    sweep_s: float = 10.0

    def __post_init__(self) -> None:
        lo = _finite("x_min", self.x_min)
        hi = _finite("x_max", self.x_max)
        if not hi > lo:
            raise ExperimentError(f"`x_max` must be above `x_min`; got x_min={lo:g}, x_max={hi:g}")
        rest = lo if self.rest is None else _finite("rest", self.rest)
        if not lo <= rest <= hi:
            raise ExperimentError(f"`rest` must lie in [x_min, x_max] = [{lo:g}, {hi:g}]; got {rest:g}")
        for name in ("major_hz", "hold_s", "settle_s", "sweep_s"):
            _finite(name, getattr(self, name), positive=True)
        _finite("end_s", self.end_s, nonneg=True)
        _integer("major_cycles", self.major_cycles, minimum=1)
        _integer("ramp_cycles", self.ramp_cycles, minimum=2)
        _integer("nested_loops", self.nested_loops, minimum=1)
        q = _finite("nested_ratio", self.nested_ratio)
        if not 0 < q < 1:
            raise ExperimentError(f"`nested_ratio` must be between 0 and 1; got {q:g}")
        try:
            f0, f1 = (float(v) for v in self.sweep_hz)
        except (TypeError, ValueError):
            raise ExperimentError(
                f"`sweep_hz` must be two frequencies (f0, f1); got {self.sweep_hz!r}") from None
        Sweep(f0, f1, duration_s=float(self.sweep_s))  # validates the band (positive, f1 > f0)
        object.__setattr__(self, "rest", rest)
        object.__setattr__(self, "sweep_hz", (f0, f1))
        for name in ("x_min", "x_max", "major_hz", "hold_s", "settle_s", "end_s", "sweep_s",
                     "nested_ratio"):
            object.__setattr__(self, name, float(getattr(self, name)))
        for name in ("major_cycles", "ramp_cycles", "nested_loops"):
            object.__setattr__(self, name, int(getattr(self, name)))

    @classmethod
    def with_duration(cls, duration_s: float, x_min: float, x_max: float,
                      **design) -> IdentificationExcitation:
        """The design whose total length is ``duration_s``: the holds and the sweep share the time
        the other segments leave (half each, the sweep in whole cycles), the last hold at rest takes
        what the sweep's rounding leaves.

        Raises
        ------
        ExperimentError
            When ``duration_s`` is shorter than the other segments need (the message gives the
            shortest duration at this ``major_hz``), or ``hold_s``/``sweep_s`` are also given.
        """
        duration_s = _finite("duration_s", duration_s, positive=True)
        given = sorted({"hold_s", "sweep_s", "end_s"} & set(design))
        if given:
            raise ExperimentError(f"give a total duration or {', '.join(given)}, not both")
        base = cls(x_min, x_max, **design)
        fixed = base.length_s - 4 * base.hold_s - base.sweep_length_s - base.end_s
        shortest = fixed + 4 * 0.1 + base.sweep_cycle_s(1)
        if duration_s < shortest:
            raise ExperimentError(
                f"`duration` must be at least {shortest:.4g} s at a major loop of {base.major_hz:g} Hz "
                f"(the other segments need {fixed:.4g} s); got {duration_s:g} s: give a longer "
                "duration or a higher frequency")
        free = duration_s - fixed
        # Whole sweep cycles that fit in half the free time; the holds take the other half.
        cycles = max(1, math.floor(0.5 * free / base.sweep_cycle_s(1)))
        trial = dataclasses.replace(base, hold_s=free / 8, sweep_s=base.sweep_cycle_s(cycles), end_s=0.0)
        return dataclasses.replace(trial, end_s=max(0.0, duration_s - trial.length_s))

    def sweep_cycle_s(self, cycles: int) -> float:
        """Length of a log sweep of ``cycles`` whole cycles over ``sweep_hz``, s."""
        f0, f1 = self.sweep_hz
        return cycles * math.log(f1 / f0) / (f1 - f0)

    @property
    def sweep_cycles(self) -> int:
        """Whole cycles of the rate sweep (nearest to ``sweep_s``, at least one)."""
        f0, f1 = self.sweep_hz
        return max(1, round(self.sweep_s * (f1 - f0) / math.log(f1 / f0)))

    @property
    def sweep_length_s(self) -> float:
        """The sweep's length, s: ``sweep_cycles`` whole cycles, so it ends at ``x_min``."""
        return self.sweep_cycle_s(self.sweep_cycles)

    @functools.cached_property
    def _pieces(self) -> tuple[tuple[str, float, Callable[[np.ndarray], np.ndarray]], ...]:
        """``(segment name, length s, function of the time since the piece began)``, in order."""
        lo, hi, f = self.x_min, self.x_max, self.major_hz
        rest = lo if self.rest is None else self.rest  # never None here: __post_init__ set it (x_min)
        span, mid, half = hi - lo, 0.5 * (self.x_min + self.x_max), 0.5 / f
        pieces: list = [("settle-in", 0.5 * self.settle_s, _half_wave(rest, hi, 0.5 * self.settle_s)),
                        ("settle-in", 0.5 * self.settle_s, _half_wave(hi, lo, 0.5 * self.settle_s))]

        def cycles(env: Callable) -> Callable:
            return lambda tau: lo + env(tau) * span * 0.5 * (1 - np.cos(2 * np.pi * f * tau))

        pieces.append(("major loop", self.major_cycles / f, cycles(lambda tau: 1.0)))
        ramp = self.ramp_cycles / f
        pieces.append(("amplitude ramp up", ramp,
                       cycles(lambda tau: RAMP_START + (1 - RAMP_START) * tau / ramp)))
        pieces.append(("amplitude ramp down", ramp,
                       cycles(lambda tau: 1 - (1 - RAMP_START) * tau / ramp)))
        level = lo
        for target in (mid, hi, mid, lo):
            pieces += [("holds", half, _half_wave(level, target, half)),
                       ("holds", self.hold_s, _hold(target))]
            level = target
        for name, first in (("minor loops from above", hi), ("minor loops from below", lo)):
            if level != first:
                pieces.append((name, half, _half_wave(level, first, half)))
            level, sign = first, (1.0 if first == hi else -1.0)
            for k in range(1, self.nested_loops + 1):
                target = mid - sign * (-1) ** (k + 1) * 0.5 * span * self.nested_ratio**k
                pieces.append((name, half, _half_wave(level, target, half)))
                level = target
            pieces.append((name, half, _half_wave(level, lo, half)))
            level = lo
        sweep = Sweep(*self.sweep_hz, duration_s=self.sweep_length_s, pp_um=span, mean_um=mid)
        pieces.append(("rate sweep", self.sweep_length_s, sweep))
        pieces.append(("end at rest", half, _half_wave(lo, rest, half)))
        if self.end_s > 0:
            pieces.append(("end at rest", self.end_s, _hold(rest)))
        return tuple(pieces)

    @property
    def segments(self) -> tuple[Segment, ...]:
        """The named segments and their time windows, s, in order (module docstring)."""
        out: list[Segment] = []
        t = 0.0
        for name, length, _ in self._pieces:
            if out and out[-1].name == name:
                out[-1] = out[-1]._replace(stop_s=t + length)
            else:
                out.append(Segment(name, t, t + length))
            t += length
        return tuple(out)

    @property
    def length_s(self) -> float:
        """Total length, s."""
        return float(sum(length for _, length, _ in self._pieces))

    @property
    def highest_hz(self) -> float:
        """The highest frequency in the signal (the major loop's or the sweep's top), Hz."""
        return max(self.major_hz, self.sweep_hz[1])

    def __call__(self, t) -> np.ndarray:
        """The command at times ``t`` (s); before 0 and after the end it is the rest value."""
        t = np.asarray(t, dtype=float)
        out = np.full(t.shape, self.rest)
        start = 0.0
        for _, length, fn in self._pieces:
            inside = (t >= start) & (t < start + length)
            if np.any(inside):
                out[inside] = fn(t[inside] - start)
            start += length
        return out

    def sample(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """``(t, x)`` at sample period ``dt``: ``t = k dt`` up to the end, the last sample at rest.

        Raises
        ------
        ExperimentError
            When ``dt`` gives fewer than :data:`MIN_SAMPLES_PER_PERIOD` samples in a period of
            the highest frequency, or more than :data:`MAX_EXCITATION_SAMPLES` samples.
        """
        dt = _finite("dt", dt, minimum=MIN_DT, maximum=MAX_DT)
        top = self.highest_hz
        if top * dt * MIN_SAMPLES_PER_PERIOD > 1 + 1e-9:
            which = "the rate sweep's top" if self.sweep_hz[1] >= self.major_hz else "the major loop's"
            raise ExperimentError(
                f"{which} frequency {top:g} Hz needs at least {MIN_SAMPLES_PER_PERIOD} samples a period: "
                f"use a sample period of at most {1 / (MIN_SAMPLES_PER_PERIOD * top):.4g} s or a lower "
                "frequency")
        n = math.floor(self.length_s / dt + 1e-9) + 1
        if n > MAX_EXCITATION_SAMPLES:
            raise ExperimentError(
                f"the record would have {n} samples (limit {MAX_EXCITATION_SAMPLES}): use a longer "
                "sample period or a shorter duration")
        t = np.arange(n) * dt
        return t, self(t)


def excitation_design(
    dt: float, x_min: float, x_max: float, *, duration_s: float | None = None, **design,
) -> IdentificationExcitation:
    """The design :func:`identification_excitation` samples, with the defaults that depend on ``dt``.

    Without ``sweep_hz`` the sweep runs from 0.5 Hz to 20 Hz, or to a twentieth of the sample
    rate when that is lower (:data:`MIN_SAMPLES_PER_PERIOD`). With ``duration_s`` the holds and
    the sweep fill the total length (:meth:`IdentificationExcitation.with_duration`).
    """
    dt = _finite("dt", dt, minimum=MIN_DT, maximum=MAX_DT)
    design = dict(design)
    if "sweep_hz" not in design:
        top = min(DEFAULT_SWEEP_HZ[1], 1.0 / (MIN_SAMPLES_PER_PERIOD * dt))
        if not top > DEFAULT_SWEEP_HZ[0]:
            raise ExperimentError(
                f"at a sample period of {dt:g} s the default rate sweep (from {DEFAULT_SWEEP_HZ[0]:g} Hz "
                f"to a {MIN_SAMPLES_PER_PERIOD}th of the sample rate, {top:g} Hz) is empty: use a "
                "shorter sample period, or give the sweep's band")
        design["sweep_hz"] = (DEFAULT_SWEEP_HZ[0], top)
    if duration_s is None:
        return IdentificationExcitation(x_min, x_max, **design)
    return IdentificationExcitation.with_duration(duration_s, x_min, x_max, **design)


def identification_excitation(
    dt: float, x_min: float, x_max: float, *, duration_s: float | None = None, **design,
) -> tuple[np.ndarray, np.ndarray]:
    """The designed identification record sampled every ``dt`` s: ``(t, x)``.

    Parameters
    ----------
    dt : float
        Sample period of the rig, s.
    x_min, x_max : float
        The command's range; ``rest`` (default ``x_min``) and the other fields of
        :class:`IdentificationExcitation` are keyword options.
    duration_s : float, optional
        The total length, s (:meth:`IdentificationExcitation.with_duration`); by default the
        design's own (about 46 s at the default 1 Hz and 1 kHz).

    Returns
    -------
    t, x : ndarray
        Times ``k dt`` (s) and the command. The segments and their time windows are
        ``excitation_design(dt, x_min, x_max, ...).segments`` with the same arguments.

    Examples
    --------
    >>> t, x = identification_excitation(1e-3, 0.0, 10.0, duration_s=60.0)
    >>> round(float(t[-1]), 3), float(x[-1])
    (60.0, 0.0)
    """
    return excitation_design(dt, x_min, x_max, duration_s=duration_s, **design).sample(dt)


def excitation_csv(t: np.ndarray, x: np.ndarray, *, unit: str = "V") -> str:
    """The record as CSV text for a rig: a header ``time_s,command_<unit>``, one row a sample.

    The unit is the user's text: written formula-safe (:func:`pihyst.files.export.text.csv_text`)
    and quoted by the CSV writer when it holds a comma or a quote. Numbers carry ten significant
    digits.
    """
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(["time_s", csv_text("command_" + str(unit))])
    np.savetxt(buf, np.column_stack([np.asarray(t, float), np.asarray(x, float)]), fmt="%.10g",
               delimiter=",")
    return buf.getvalue()
