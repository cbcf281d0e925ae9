"""The option groups of :func:`pihyst.fit`, each a small checked object.

:func:`pihyst.fit` keeps its keywords (the command line, the workbench and scripts use them);
:func:`parse` groups and checks them, in the order ``fit`` always checked them, so the first
mistake is the one reported:

==============  =====================================================================
``Operators``   how many play and dead-zone operators, their spacing or given thresholds
``Solver``      invertible or unconstrained, the slope floor ``eps``, the refinement
``DelayOptions`` the loop delay: given (seconds) or ``"auto"`` with its search bound
``CreepOptions`` creep operators: none, given time constants or ``"auto"``; the period
``Window``      the training window after the skip (a fraction or a number of samples)
``Offsets``     input and output offsets, the initial play states, per-record offsets
==============  =====================================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import PihystError
from ..validate import is_number, sample_period, unit_label
from ._alignment import AUTO, parse_lag

__all__ = ["CreepOptions", "DelayOptions", "Offsets", "Operators", "Solver", "Window", "parse"]

MODES = ("invertible", "unconstrained")
SPACINGS = ("uniform", "importance")
INITIAL_STATES = ("auto", "zero", "loop-bottom")
OFFSETS = ("shared", "per-record")

#: Operator counts beyond which identification is refused (the chapter uses 10 and 4).
MAX_PLAY = 200
MAX_DEADZONE = 50


@dataclass(frozen=True)
class Operators:
    """``n_play`` play (``n + 1``) and ``n_deadzone`` dead-zone (``m + 1``) operators; the play
    thresholds ``"uniform"`` or ``"importance"`` over the input range, or given ``r`` (and ``d``)."""

    n_play: int = 10
    n_deadzone: int = 4
    spacing: str = "uniform"
    r: object = None
    d: object = None


@dataclass(frozen=True)
class Solver:
    """``mode`` (``"invertible"`` bounds the cumulative slopes below by ``eps`` times the mean
    gain), and whether the nonlinear refinement of eq. 9's output error follows (``refine``)."""

    mode: str = "invertible"
    eps: float = 1e-3
    refine: bool = True

    @property
    def bounded(self) -> bool:
        return self.mode == "invertible"


@dataclass(frozen=True)
class DelayOptions:
    """``delay``: seconds, or ``"auto"`` (searched over ``[0, max_delay]`` s or ``max_lag``
    samples; ``None`` for both is the default bound); ``given_as`` names the keyword used."""

    delay: float | str = AUTO
    max_lag: int | None = None
    max_delay: float | None = None
    given_as: str = "delay"

    @property
    def auto(self) -> bool:
        return self.delay == AUTO


@dataclass(frozen=True)
class CreepOptions:
    """``taus``: ``()`` for no creep, given time constants (s), or ``"auto"``; ``period`` the
    excitation period (s) the automatic rules use (``None``: found from the input)."""

    taus: tuple | str = AUTO
    period: float | None = None

    @property
    def auto(self) -> bool:
        return self.taus == AUTO


@dataclass(frozen=True)
class Window:
    """The training window after the skip: ``train_samples`` samples if given, else the fraction
    ``train_fraction`` of the rest. What follows it is the hold-out."""

    train_fraction: float = 1.0
    train_samples: int | None = None


@dataclass(frozen=True)
class Offsets:
    """``x_offset`` (number or ``"auto"``), ``z_offset`` (number, or ``"auto"``: fitted),
    ``y0`` (``"auto"``, ``"zero"``, ``"loop-bottom"`` or given states) and ``per_record``: one
    fitted output offset per record instead of one for all."""

    x_offset: float | str = AUTO
    z_offset: float | str = AUTO
    y0: object = AUTO
    per_record: bool = False


@dataclass(frozen=True)
class Options:
    """All option groups of one fit, checked."""

    operators: Operators
    solver: Solver
    delay: DelayOptions
    creep: CreepOptions
    window: Window
    offsets: Offsets
    dt: float
    input_unit: str
    output_unit: str


def _delay(delay, lag, dt: float) -> tuple[float | str, str]:
    """``"auto"`` or a delay in seconds, from ``delay`` and its alias ``lag`` (samples)."""
    if lag is not None:
        if not (isinstance(delay, str) and delay.strip().lower() == AUTO):
            raise PihystError(f"give `delay` (seconds) or its alias `lag` (samples), not both; got "
                              f"delay={delay!r} and lag={lag!r}")
        lag = parse_lag(lag, max_lag=None)
        return (AUTO if lag == AUTO else lag * dt), "lag * dt"
    if delay is None:
        return 0.0, "delay"
    if isinstance(delay, str):
        if delay.strip().lower() == AUTO:
            return AUTO, "delay"
        raise PihystError(f'`delay` must be "auto", None or a number of seconds >= 0; got {delay!r}')
    if not (is_number(delay) and delay >= 0):
        raise PihystError(f'`delay` must be "auto", None or a number of seconds >= 0; got {delay!r}')
    return float(delay), "delay"


def _creep(creep):
    if creep is None:
        return ()
    if isinstance(creep, str):
        if creep.strip().lower() != AUTO:
            raise PihystError(f'`creep` must be "auto", None or a list of time constants (s); got {creep!r}')
        return AUTO
    try:
        taus = tuple(float(t) for t in np.atleast_1d(np.asarray(creep, dtype=float)))
    except (TypeError, ValueError):
        raise PihystError(f'`creep` must be "auto", None or a list of time constants (s); got {creep!r}') \
            from None
    if not all(math.isfinite(t) and t > 0 for t in taus):
        raise PihystError(f"creep time constants must be positive seconds; got {list(taus)}")
    return taus


def check_n_play(n_play, name: str = "n_play", cap: int = MAX_PLAY) -> int:
    """A positive whole operator count of at most ``cap``."""
    if isinstance(n_play, bool) or not is_number(n_play) or int(n_play) != n_play or n_play < 1:
        raise PihystError(f"`{name}` must be a positive integer; got {n_play}")
    if n_play > cap:
        raise PihystError(
            f"`{name}` = {n_play} is more than {cap} operators: the least squares become "
            f"ill-posed and slow long before that; use at most {cap}"
        )
    return int(n_play)


def parse(*, n_play, n_deadzone, mode, spacing, r, d, delay, lag, max_lag, max_delay, creep, period,
          train_fraction, train_samples, refine, x_offset, z_offset, y0, eps, dt, input_unit,
          output_unit, offsets="shared") -> Options:
    """Check ``fit``'s keywords and group them (module docstring)."""
    if mode not in MODES:
        raise PihystError(f"`mode` must be one of {MODES}; got {mode!r}")
    if spacing not in SPACINGS:
        raise PihystError(f"`spacing` must be one of {SPACINGS}; got {spacing!r}")
    check_n_play(n_play)
    check_n_play(n_deadzone, "n_deadzone", MAX_DEADZONE)
    dt = sample_period(dt, error=PihystError)
    for name, unit in (("input_unit", input_unit), ("output_unit", output_unit)):
        unit_label(name, unit, error=PihystError)
    if not (is_number(train_fraction) and 0 < train_fraction <= 1):
        raise PihystError(f"`train_fraction` must be in (0, 1]; got {train_fraction}")
    if train_samples is not None and (not is_number(train_samples) or int(train_samples) != train_samples
                                      or train_samples < 1):
        raise PihystError(f"`train_samples` must be a positive integer; got {train_samples}")
    delay_value, given_as = _delay(delay, lag, dt)
    creep_taus = _creep(creep)
    if isinstance(y0, str) and y0 not in INITIAL_STATES:
        raise PihystError(f"`y0` must be one of {INITIAL_STATES}; got {y0!r}")
    if not (z_offset == AUTO or (isinstance(z_offset, (int, float)) and np.isfinite(z_offset))):
        raise PihystError(f'`z_offset` must be a number or "auto"; got {z_offset!r}')
    if not (x_offset == AUTO or (isinstance(x_offset, (int, float)) and np.isfinite(x_offset))):
        raise PihystError(f'`x_offset` must be a number or "auto"; got {x_offset!r}')
    if offsets not in OFFSETS:
        raise PihystError(f"`offsets` must be one of {OFFSETS}; got {offsets!r}")
    if offsets == "per-record" and z_offset != AUTO:
        raise PihystError('`offsets="per-record"` fits one output offset per record; it needs '
                          f'z_offset="auto", got z_offset={z_offset!r}')
    if period is not None and not (is_number(period) and period > 0):
        raise PihystError(f"`period` must be a positive number of seconds or None; got {period!r}")
    return Options(
        operators=Operators(int(n_play), int(n_deadzone), spacing, r, d),
        solver=Solver(mode, eps, bool(refine)),
        delay=DelayOptions(delay_value, max_lag, max_delay, given_as),
        creep=CreepOptions(creep_taus, None if period is None else float(period)),
        window=Window(float(train_fraction), None if train_samples is None else int(train_samples)),
        offsets=Offsets(x_offset, z_offset, y0, offsets == "per-record"),
        dt=dt, input_unit=input_unit, output_unit=output_unit,
    )
