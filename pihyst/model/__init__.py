"""The model core (chapter section 3, eq. 1-14): operators, the modified PI model, delay, creep.

================================  ==============================================================
``play``, ``pi``, ``deadzone``,   the elementary operators, eq. 1-8, and threshold design
``saturation``, ``thresholds_*``
``ModifiedPI``                    the modified PI model, eq. 9 (classical PI when ``d = [0]``)
``InverseModifiedPI``             its analytic inverse, eq. 11-14 (``ModifiedPI.inverse()``)
``Stepper``                       sample-by-sample evaluation with explicit state
``Creep``                         the creep operator (a bank of first-order lags), a model part
``delayed``, ``predict_ahead``    the loop delay: fractional delay line and causal predictor
================================  ==============================================================

Implementation: ``_operators`` (eq. 1-8), ``_kernels`` (compiled loops), ``_modified`` (the
model classes), ``_delay`` and ``_delay_state`` (the delay line and its streaming state),
``_creep``. See docs/delay-and-creep.md.
"""

from __future__ import annotations

from ._creep import Creep, creep_advance, creep_memory, creep_update, lowpass_bank, per_sample_gain
from ._delay import (
    PREDICTOR_HISTORY,
    PREDICTORS,
    check_delay,
    delayed,
    history_length,
    predict_ahead,
    predictor_history,
    split_delay,
)
from ._modified import InverseModifiedPI, ModifiedPI, Stepper, invert_play, invert_saturation
from ._operators import (
    deadzone,
    deadzone_thresholds_uniform,
    loading_curve,
    pi,
    play,
    play_outputs,
    saturation,
    thresholds_importance,
    thresholds_uniform,
)

__all__ = [
    "PREDICTORS",
    "PREDICTOR_HISTORY",
    "Creep",
    "InverseModifiedPI",
    "ModifiedPI",
    "Stepper",
    "check_delay",
    "creep_advance",
    "creep_memory",
    "creep_update",
    "deadzone",
    "deadzone_thresholds_uniform",
    "delayed",
    "history_length",
    "invert_play",
    "invert_saturation",
    "loading_curve",
    "lowpass_bank",
    "per_sample_gain",
    "pi",
    "play",
    "play_outputs",
    "predict_ahead",
    "predictor_history",
    "saturation",
    "split_delay",
    "thresholds_importance",
    "thresholds_uniform",
]
