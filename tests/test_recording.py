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


def test_a_record_on_a_new_session_is_the_same_stack_read_through_another_sensor():
    params = ActuatorParams(noise_um=0.0)
    new = params.new_session(2, offset_um=-1.2, gain=1.012, pre_history=())
    sig = Sine(10.0, pp_um=10.0, mean_um=5.0)
    old_rec = recording.record(params, sig, periods=3, frequency_hz=10.0)
    new_rec = recording.record(new, sig, periods=3, frequency_hz=10.0)
    np.testing.assert_array_equal(old_rec.x, new_rec.x)
    # the A/D quantises both: within one step of offset + gain * the old reading
    lsb = (params.sensor_range_um[1] - params.sensor_range_um[0]) / (2**params.adc_bits - 1)
    np.testing.assert_allclose(new_rec.z, -1.2 + 1.012 * old_rec.z, atol=1.1 * lsb * 1.012 + 1e-12)
