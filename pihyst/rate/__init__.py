"""The rate-dependent modified PI model (chapter section 4, eq. 15-21): one place to import it.

The model, its inverse and the sample-by-sample stepper live in :mod:`pihyst.rate`;
their identification from constant-rate records (section 4.2, Fig. 11) and from measured
records at several rates (``fit_rate(records)``, docs/rate-dependence.md) in :mod:`pihyst.rate`;
the model-file codec in :mod:`pihyst.files.modelfile.codecs` and
the C export in :mod:`pihyst.files.export.rate`.

Examples
--------
>>> import numpy as np
>>> from pihyst.rate import RateDependentPI
>>> m = RateDependentPI(r=[0.0, 1.0, 2.0], w=[0.6, 0.3, 0.2], c=[2e-4, 1e-4, 0.0], v_max=800.0)
>>> x = 3.0 + 3.0 * np.sin(np.linspace(0.0, 4.0 * np.pi, 400))
>>> z = m(x)
>>> bool(np.allclose(m.inverse()(z, rate=m.input_rate(x)), x))
True
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import attach

if TYPE_CHECKING:  # the public names, imported at first use (pihyst/_lazy.py)
    from ._fit import RATE_FIT_METHODS, RateFitResult, fit_rate
    from ._model import InverseRateDependentPI, RateDependentPI, RateInverseStepper, record_rate
    from ._result import RateComparison

__getattr__, __dir__ = attach(__name__, __file__)

__all__ = [
    "RATE_FIT_METHODS",
    "InverseRateDependentPI",
    "RateComparison",
    "RateDependentPI",
    "RateFitResult",
    "RateInverseStepper",
    "fit_rate",
    "record_rate",
]
