"""A new session of the same simulated stack: what changes between two runs on a real bench.

A model is fitted on one run and used on the next (docs/identification-records.md). Between the
two the stack is the same, but the sensor is re-mounted or re-aligned (its zero and scale move),
the stack has another history before the record (holds of other lengths and levels, so another
creep state), and the noise is new. :func:`new_session` draws those from a seeded generator and
returns the parameters of "tomorrow's run"; everything physical is kept.
"""

from __future__ import annotations

import numpy as np

from ..errors import ActuatorError
from ..validate import integer, number

__all__ = ["SESSION_GAIN", "SESSION_OFFSET_UM", "new_session"]

#: A new session's sensor zero moves by up to this much, um (uniform): about 1.7 um was seen
#: between two runs of one stack (docs/identification-records.md).
SESSION_OFFSET_UM = 2.0
#: A new session's sensor scale changes by up to this factor around 1 (uniform; about 1 % was
#: seen between two runs of one stack).
SESSION_GAIN = 0.015
#: Drawn pre-history: one to this many holds across the D/A range, then a rest at 0 V.
MAX_DRAWN_HOLDS = 3
HOLD_S = (2.0, 30.0)
REST_S = (1.0, 10.0)


def new_session(
    params,
    rng: np.random.Generator | int | None = None,
    *,
    offset_um: float | None = None,
    gain: float | None = None,
    pre_history=None,
    session: int | None = None,
):
    """The same stack on another day: "tomorrow's run" of ``params``.

    Everything physical (hysteresis, rate effect, creep law, amplifier, mechanism, latency) is
    kept; what changes from one session to the next on a real bench is drawn from ``rng``
    unless given:

    * the sensor's zero moves by ``offset_um`` (default uniform in ``+-SESSION_OFFSET_UM``) and
      its scale by the factor ``gain`` (default uniform in ``1 +- SESSION_GAIN``):
      ``sensor_offset_um`` becomes ``params.sensor_offset_um + offset_um`` and ``sensor_gain``
      becomes ``params.sensor_gain * gain``, so the new session reads
      ``offset + gain * position + noise`` where the old one read ``position + noise``;
    * the stack's history before the record, ``pre_history`` (default: one to three holds at
      levels across the D/A range, 2-30 s each, then 1-10 s at 0 V while the run is set up),
      replaces the old session's;
    * the session number (default drawn), so the noise differs at the same run seed.

    Parameters
    ----------
    params : ActuatorParams
        The session to start from.
    rng : numpy.random.Generator or int, optional
        The randomness of what is not given (an int is a seed); the same seed gives the same
        session. Every part is drawn whether given or not, so giving one part leaves the draws
        of the others as they were.
    offset_um, gain : float, optional
        Change of the sensor's zero (um) and factor on its scale (positive).
    pre_history : sequence of (volts, seconds), optional
        The holds before the record (``ActuatorParams.pre_history``); ``()`` for none.
    session : int, optional
        Session number (>= 0).

    Returns
    -------
    ActuatorParams

    Examples
    --------
    >>> from pihyst.actuator import ActuatorParams
    >>> p = ActuatorParams()
    >>> q = p.new_session(7, offset_um=1.5, gain=1.01, pre_history=())
    >>> q.sensor_offset_um, q.sensor_gain, q.hysteresis == p.hysteresis
    (1.5, 1.01, True)
    >>> q == p.new_session(7, offset_um=1.5, gain=1.01, pre_history=())
    True
    """
    if rng is None or (isinstance(rng, (int, np.integer)) and not isinstance(rng, bool)):
        rng = np.random.default_rng(rng)
    if not isinstance(rng, np.random.Generator):
        raise ActuatorError(f"`rng` must be a numpy Generator or an integer seed; got {rng!r}")
    lo, hi = params.dac_range_v
    drawn_offset = float(rng.uniform(-SESSION_OFFSET_UM, SESSION_OFFSET_UM))
    drawn_gain = float(1.0 + rng.uniform(-SESSION_GAIN, SESSION_GAIN))
    levels = rng.uniform(lo, hi, size=int(rng.integers(1, MAX_DRAWN_HOLDS + 1)))
    holds = [(float(v), float(rng.uniform(*HOLD_S))) for v in levels]
    drawn_history = (*holds, (float(lo), float(rng.uniform(*REST_S))))
    drawn_session = int(rng.integers(1, 2**31 - 1))
    if offset_um is not None:
        offset_um = number("offset_um", offset_um, error=ActuatorError)
    if gain is not None:
        gain = number("gain", gain, positive=True, error=ActuatorError)
    if session is not None:
        session = integer("session", session, minimum=0, error=ActuatorError)
    return params.replace(
        sensor_offset_um=params.sensor_offset_um + (drawn_offset if offset_um is None else offset_um),
        sensor_gain=params.sensor_gain * (drawn_gain if gain is None else gain),
        pre_history=drawn_history if pre_history is None else pre_history,
        session=drawn_session if session is None else session,
    )
