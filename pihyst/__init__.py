"""pihyst: Prandtl-Ishlinskii hysteresis of piezoelectric actuators.

Public API
==========

=========================  ===========================================================
``ModifiedPI``             modified PI model, eq. 9 (classical PI when ``d = [0]``)
``InverseModifiedPI``      its analytic inverse, eq. 11-14 (``ModifiedPI.inverse()``)
``fit``                    identification from measured records, eq. 10
``FitResult``              what ``fit`` returns: model, errors, residuals, report
``RateDependentPI``        rate-dependent modified PI, eq. 15-19 (slopes linear in rate);
                           ``.inverse()`` is an ``InverseRateDependentPI``, eq. 20-21
``fit_rate``               rate identification from constant-rate records (Fig. 11)
``RateFitResult``          what ``fit_rate`` returns: model, slopes per rate, lines, R^2
``load`` / ``save``        model files (JSON, validated, atomic writes)
``play``, ``pi``,          the elementary operators, eq. 1-8
``deadzone``,
``saturation``
``thresholds_uniform``,    threshold design (``r_n`` below half the input range)
``thresholds_importance``
=========================  ===========================================================

Examples
--------
>>> import numpy as np, pihyst
>>> m = pihyst.ModifiedPI(r=[0.0, 1.0, 2.0], w=[0.5, 0.3, 0.2], d=[0.0, 2.0], ws=[1.0, -0.2])
>>> x = 3.0 + 3.0 * np.sin(np.linspace(0, 6 * np.pi, 300))
>>> bool(np.allclose(m(m.inverse()(x)), x))
True
"""

from typing import TYPE_CHECKING

from . import _compat
from ._lazy import attach

if TYPE_CHECKING:  # the public names, imported at first use (pihyst/_lazy.py)
    from .errors import DataError, IllConditionedError, ModelFileError, ModelValidationError, PihystError
    from .files.modelfile import load, save
    from .identification._fit import FitResult, fit
    from .model._modified import InverseModifiedPI, ModifiedPI, Stepper
    from .model._operators import (
        deadzone,
        loading_curve,
        pi,
        play,
        saturation,
        thresholds_importance,
        thresholds_uniform,
    )
    from .rate import InverseRateDependentPI, RateDependentPI, RateFitResult, fit_rate

_compat.install()
__getattr__, __dir__ = attach(__name__, __file__)

__version__ = "0.1.0"

__all__ = [
    "DataError",
    "FitResult",
    "IllConditionedError",
    "InverseModifiedPI",
    "InverseRateDependentPI",
    "ModelFileError",
    "ModelValidationError",
    "ModifiedPI",
    "PihystError",
    "RateDependentPI",
    "RateFitResult",
    "Stepper",
    "deadzone",
    "fit",
    "fit_rate",
    "load",
    "loading_curve",
    "pi",
    "play",
    "saturation",
    "save",
    "thresholds_importance",
    "thresholds_uniform",
]
