"""The simulated actuator (chapter section 5.1): a one-sided piezo stack on a bench.

``Actuator`` and ``ActuatorParams`` (Preisach hysteresis, rate effect, creep, amplifier,
spring-mass-damper, latency, noisy 16-bit converters), and ``record_excitation`` for recordings
made on it; ``new_session`` (also ``ActuatorParams.new_session``) for another run of the same
stack, with the sensor's zero and scale moved, another history before the record and new noise.
Implementation: ``_simulator``, ``_session``, ``_recording``; the compiled loop of the bench in
``_kernel``, checked against the original loop kept in ``_reference``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import attach

if TYPE_CHECKING:  # the public names, imported at first use (pihyst/_lazy.py)
    from ._recording import Recording, peak_rate_um_s, record, record_excitation
    from ._session import SESSION_GAIN, SESSION_OFFSET_UM, new_session
    from ._simulator import Actuator, ActuatorError, ActuatorParams

__getattr__, __dir__ = attach(__name__, __file__)

__all__ = ["SESSION_GAIN", "SESSION_OFFSET_UM", "Actuator", "ActuatorError", "ActuatorParams", "Recording",
           "new_session", "peak_rate_um_s", "record", "record_excitation"]
