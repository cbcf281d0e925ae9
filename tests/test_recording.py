"""Records of the simulated actuator (pihyst.actuator) and the peak rate of a sinusoid."""

from __future__ import annotations

import numpy as np
import pytest

from pihyst.actuator import _recording as recording
from pihyst.actuator._simulator import ActuatorParams
from pihyst.experiments import Sine


def test_peak_rate_is_the_chapter_value():
    # chapter section 4: 12.5 um p-p at 19 Hz reaches 746 um/s
    assert recording.peak_rate_um_s(12.5, 19.0) == pytest.approx(746.1, abs=0.1)


def test_record_excitation_has_a_startup_period_and_at_least_two_more():
    params = ActuatorParams()
    rec = recording.record_excitation(params, Sine(10.0, pp_um=10.0, mean_um=5.0), cycles=1,
                                      frequency_hz=10.0, seed=1)
    per_period = round(1.0 / (10.0 * params.dt))
    assert rec.skip == per_period
    assert rec.x.size == rec.z.size == 3 * per_period
    again = recording.record_excitation(params, Sine(10.0, pp_um=10.0, mean_um=5.0), cycles=1,
                                        frequency_hz=10.0, seed=1)
    assert np.array_equal(rec.z, again.z)
