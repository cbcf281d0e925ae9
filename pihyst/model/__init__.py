"""The model core (chapter section 3, eq. 1-14): operators, the modified PI model, delay, creep.

=============================  ==========================================================
``play``, ``pi``, ``deadzone``,  the elementary operators, eq. 1-8, and threshold design
``saturation``, ``thresholds_*``
``ModifiedPI``                   the modified PI model, eq. 9 (classical PI when ``d = [0]``)
``InverseModifiedPI``            its analytic inverse, eq. 11-14 (``ModifiedPI.inverse()``)
``Stepper``                      sample-by-sample evaluation with explicit state
``Creep``                        the creep operator (a bank of first-order lags), a model part
``delayed``, ``predict_ahead``   the loop delay: fractional delay line and causal predictor
``StateLayout``                  the parts of a run state (``model.state_layout``)
=============================  ==========================================================

Implementation: ``_operators`` (eq. 1-8), ``_kernels`` (compiled loops), ``_modified`` (the
model classes), ``_delay`` (the delay line and predictor), ``_delay_state`` (the run state's
layout and the base class every model kind shares for its delay and creep), ``_creep``. See
docs/delay-and-creep.md.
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
from ._delay_state import StateLayout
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
    "StateLayout",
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
