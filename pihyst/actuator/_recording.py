"""Records of a periodic input on the simulated actuator, and the peak rate of a sinusoid.

Pure functions: the same parameters, signal and seed give the same record. The input ``x`` is
in um (volts times the actuator's nominal gain), as the models see it; the output is the
measured displacement in um.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ._simulator import Actuator, ActuatorParams


@dataclass(frozen=True, eq=False)
class Recording:
    """A record of the simulated actuator.

    Attributes
    ----------
    x : input in um (volts times the nominal gain), one sample per ``dt``.
    z : measured displacement in um.
    dt : sample period in s (the actuator's control period).
    skip : suggested samples to leave out of a fit: the first period, the start-up from rest.
    """

    x: np.ndarray
    z: np.ndarray
    dt: float
    skip: int


def record(actuator_params: ActuatorParams, signal: Callable[[np.ndarray], np.ndarray], *,
           periods: float, frequency_hz: float, seed: int = 1) -> Recording:
    """Run ``periods`` periods of ``signal`` (um as a function of time in s) on the actuator.

    The actuator starts de-energised; the signal is applied from ``t = 0`` at the actuator's
    sample period, as volts ``x / nominal gain``.
    """
    act = Actuator(actuator_params)
    dt = act.params.dt
    n = round(periods / (frequency_hz * dt))
    x = signal(np.arange(n) * dt)
    run = act.run(x / act.nominal_gain_um_per_v, seed=seed)
    return Recording(x=x, z=run.displacement_um, dt=dt, skip=round(1.0 / (frequency_hz * dt)))


def record_excitation(actuator_params: ActuatorParams, signal: Callable[[np.ndarray], np.ndarray], *,
                      cycles: int, frequency_hz: float, seed: int = 1) -> Recording:
    """A record to identify a model from: one start-up period, then ``max(cycles, 2)`` periods.

    At least two periods follow the start-up so that a fit sees the loop closed; ``skip`` of
    the result covers the start-up period.
    """
    return record(actuator_params, signal, periods=max(int(cycles), 2) + 1,
                  frequency_hz=frequency_hz, seed=seed)


def peak_rate_um_s(pp_um: float, frequency_hz: float) -> float:
    """Peak input rate of a sinusoid of ``pp_um`` peak to peak at ``frequency_hz``: pi pp f.

    The chapter's section 4 quotes rates of 0-746 um/s for 12.5 um p-p at 19 Hz.
    """
    return np.pi * pp_um * frequency_hz
