"""The simulated actuator (chapter section 5.1): a one-sided piezo stack on a bench.

``Actuator`` and ``ActuatorParams`` (Preisach hysteresis, rate effect, creep, amplifier,
spring-mass-damper, latency, noisy 16-bit converters), and ``record_excitation`` for recordings
made on it. Implementation: ``_simulator``, ``_recording``.
"""

from __future__ import annotations

from ._recording import Recording, peak_rate_um_s, record, record_excitation
from ._simulator import Actuator, ActuatorError, ActuatorParams

__all__ = ["Actuator", "ActuatorError", "ActuatorParams", "Recording", "peak_rate_um_s", "record",
           "record_excitation"]
