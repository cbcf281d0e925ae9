"""The model core (chapter section 3, eq. 1-14): operators, the modified PI model, delay, creep.

================================  ==============================================================
``play``, ``pi``, ``deadzone``,   the elementary operators, eq. 1-8, and threshold design
``saturation``, ``thresholds_*``
``ModifiedPI``                    the modified PI model, eq. 9 (classical PI when ``d = [0]``)
``InverseModifiedPI``             its analytic inverse, eq. 11-14 (``ModifiedPI.inverse()``)
``Stepper``                       sample-by-sample evaluation with explicit state
``Creep``                         the creep operator (a bank of first-order lags), a model part
``Lag``                           the output lag after the hysteresis (docs/output-lag.md)
``delayed``, ``predict_ahead``    the loop delay: fractional delay line and causal predictor
``Tare``, ``tare``, ``rezero``,   re-zeroing: least-squares gain and offset of a model's
``with_tare``                     output on a new run, applied to a model of any kind
``StateLayout``                   the parts of a run state (``model.state_layout``)
================================  ==============================================================

Implementation: ``_operators`` (eq. 1-8), ``_kernels`` (compiled loops), ``_modified`` (the
model classes), ``_delay`` (the delay line and predictor), ``_delay_state`` (the run state's
layout and the base class every model kind shares for its delay and creep), ``_creep``,
``_lag`` (the output lag), ``_tare``. See docs/delay-and-creep.md.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import attach

if TYPE_CHECKING:  # the public names, imported at first use (pihyst/_lazy.py)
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
    from ._lag import Lag, lag_filter, lag_inverse
    from ._lag import noise_gain as lag_noise_gain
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
    from ._tare import (
        Rezeroed,
        Tare,
        TaredModel,
        TaredStepper,
        forward_of,
        is_controller,
        rezero,
        tare,
        tare_of,
        untared,
        with_tare,
    )

__getattr__, __dir__ = attach(__name__, __file__)

__all__ = [
    "PREDICTORS",
    "PREDICTOR_HISTORY",
    "Creep",
    "InverseModifiedPI",
    "Lag",
    "ModifiedPI",
    "Rezeroed",
    "StateLayout",
    "Stepper",
    "Tare",
    "TaredModel",
    "TaredStepper",
    "check_delay",
    "creep_advance",
    "creep_memory",
    "creep_update",
    "deadzone",
    "deadzone_thresholds_uniform",
    "delayed",
    "forward_of",
    "history_length",
    "invert_play",
    "invert_saturation",
    "is_controller",
    "lag_filter",
    "lag_inverse",
    "lag_noise_gain",
    "loading_curve",
    "lowpass_bank",
    "per_sample_gain",
    "pi",
    "play",
    "play_outputs",
    "predict_ahead",
    "predictor_history",
    "rezero",
    "saturation",
    "split_delay",
    "tare",
    "tare_of",
    "thresholds_importance",
    "thresholds_uniform",
    "untared",
    "with_tare",
]
