"""Chapter Table 5 on the simulated actuator: ill-conditioned control with and without mapping.

Chapter section 7.2: on a heavily loaded actuator, identification at speed gives a negative
first slope (here: importance-spaced thresholds, fitted without the invertibility bounds, on
an 8 Hz, 12.5 um p-p triangle, 200 um/s, on ``ActuatorParams.heavy_load()``). The same model
then drives three controllers on two desired trajectories, an 8 Hz triangle and a non-periodic
linear motion with varying velocity and amplitude:

``without mapping``
    eq. 13 with invertibility forced (``model.inverse(force=True)``), the chapter's baseline;
``with mapping``
    the singularity-free controller (:class:`pihyst.ill_conditioned.SingularityFreePI`); a feedforward
    controller knows the whole desired trajectory, so its input turns are planned from the
    trajectory's extremes (:func:`pihyst.ill_conditioned.plan_turns`). The chapter's loop-bound map
    (constants of one loop between 0 and ``x3``) does not apply to the non-periodic signal,
    whose amplitude changes; planned turns do, for every swing larger than the mirror depth;
``exact inverse``
    :class:`pihyst.ill_conditioned.ExactInverse` within the D/A range.

:mod:`pihyst.experiments` registers the three controllers and the ``table5`` experiment
(``pihyst experiment table5``); the ``linear-motion`` signal is :class:`pihyst.experiments.LinearMotion`
and :func:`pihyst.experiments.table5_comparison` puts a result beside the chapter's numbers
(both re-exported here).

``rate-independent + delay`` (the delay-aware row, :mod:`pihyst.experiments`)
    the inverse of a model identified with the loop delay as a parameter, from the same 8 Hz
    triangle followed by inner loops and a 0.5-25 Hz sweep (``delay="auto"``, ``creep="auto"``,
    still ``mode="unconstrained"``), driven by the desired trajectory advanced by the delay.
    Both desired trajectories are made of straight segments, so the advance is first-order
    extrapolation (``delay_predictor="first-order"``), exact on them between corners; the
    default second-order one overshoots each corner (seed 0, triangle: 0.127 um rms and 0.70 um
    max, against 0.098 and 0.39; linear motion: 0.104 and 0.70, against 0.083 and 0.46).

Why the delay-aware identification needs the richer record: on the 8 Hz triangle alone,
``fit(..., delay="auto")`` estimates about 7.3 ms (seed 0), far above the bench's 0.83 ms of
latency and lags: at 8 Hz on the loaded 241 Hz mechanism the inertia after each reversal looks
like dead time, and the model it leaves is no better conditioned. With the sweep and the inner
loops the estimate is the bench's latency (0.9 ms) and the unconstrained fit is
well-conditioned: the negative first slope of the chapter's identification was the delay and
the mechanism's lag taken as hysteresis memory, so this row needs no mapping at all.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..actuator._simulator import ActuatorParams
from ..errors import ControllerError
from ..ill_conditioned._exact_inverse import ExactInverse
from ..ill_conditioned._singularity_free import SingularityFreePI
from ..model._modified import ModifiedPI
from ..validate import number
from ._chapter_numbers import CHAPTER_TABLE5, table5_comparison
from ._controllers import check_desired
from ._spec import ExperimentSpec, IdentificationSpec
from ._trajectories import LinearMotion, Sweep, Triangle

__all__ = [
    "CHAPTER_TABLE5",
    "TABLE5_DESCRIPTION",
    "ExactInverseController",
    "LinearMotion",
    "WithMapping",
    "WithoutMapping",
    "table5_comparison",
    "table5_spec",
]

# --------------------------------------------------------------------------------------------
# Controllers (the pihyst.experiments._controllers.Controller interface: name + command(desired_um, dt))


def _check(model, gain: float) -> None:
    if not isinstance(model, ModifiedPI):
        raise ControllerError(f"`model` must be a ModifiedPI; got {type(model).__name__}")
    number("gain_um_per_v", gain, positive=True, error=ControllerError)


@dataclass(frozen=True)
class WithoutMapping:
    """Eq. 13 with invertibility forced: the chapter's "without mapping" (not an inverse when a
    slope is negative; a zero slope cannot be forced and raises IllConditionedError)."""

    model: Any
    gain_um_per_v: float
    name: str = "without mapping"
    _inverse: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _check(self.model, self.gain_um_per_v)
        object.__setattr__(self, "_inverse", self.model.inverse(force=True))

    def command(self, desired_um: np.ndarray, dt: float) -> np.ndarray:
        """D/A command (V) for a desired trajectory (um)."""
        return self._inverse(check_desired(desired_um, dt)) / self.gain_um_per_v


@dataclass(frozen=True)
class WithMapping:
    """The singularity-free controller with input turns planned from the desired trajectory.

    The loop's ``x3`` (eq. 22) is where the loading curve reaches the trajectory's maximum.
    """

    model: Any
    gain_um_per_v: float
    c: float | None = None
    name: str = "with mapping"

    def __post_init__(self) -> None:
        _check(self.model, self.gain_um_per_v)

    def command(self, desired_um: np.ndarray, dt: float) -> np.ndarray:
        """D/A command (V) for a desired trajectory (um)."""
        z = check_desired(desired_um, dt)
        loading = ExactInverse(self.model)(np.linspace(0.0, float(np.max(z)), 200))
        sf = SingularityFreePI(self.model, x_max=float(loading[-1]), c=self.c)
        return sf(z, plan=True) / self.gain_um_per_v


@dataclass(frozen=True)
class ExactInverseController:
    """The exact per-sample inverse (:class:`~pihyst.ill_conditioned.ExactInverse`) within the
    input range ``[0, x_max_um]`` (the D/A range through the nominal gain)."""

    model: Any
    gain_um_per_v: float
    x_max_um: float
    name: str = "exact inverse"
    _inverse: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _check(self.model, self.gain_um_per_v)
        object.__setattr__(self, "_inverse", ExactInverse(self.model, x_min=0.0, x_max=self.x_max_um))

    def command(self, desired_um: np.ndarray, dt: float) -> np.ndarray:
        """D/A command (V) for a desired trajectory (um)."""
        return self._inverse(check_desired(desired_um, dt)) / self.gain_um_per_v


# --------------------------------------------------------------------------------------------
# The experiment


#: One line for listings.
TABLE5_DESCRIPTION = (
    "Table 5: ill-conditioned hysteresis (heavy load, 8 Hz triangle and non-periodic "
    "linear motion), without mapping, with mapping, exact inverse, and the delay-aware inverse"
)


def table5_spec() -> ExperimentSpec:
    """The ``table5`` experiment: heavy load, identification at speed, two signals, three
    controllers on the chapter's model and the delay-aware one."""
    ident = IdentificationSpec(
        signal=Triangle(2 * 13.0 * 8.0, pp_um=13.0), mode="unconstrained", spacing="importance",
        # the chapter's mapping (eq. 22) is built from the de-energised state x0 = 0, y0 = 0
        initial_state="zero",
    )
    return ExperimentSpec(
        name="table5",
        description=TABLE5_DESCRIPTION,
        signals=(Triangle(2 * 12.5 * 8.0), LinearMotion()),
        controllers=("without mapping", "with mapping", "exact inverse", "rate-independent + delay"),
        protocols=("steady",),
        repeats=3,
        duration_s=3.0,
        actuator=ActuatorParams.heavy_load(),
        identification=ident,
        # The delay-aware row's: the same triangle, then inner loops and a sweep (module notes).
        delay_identification=ident.replace(delay="auto", creep="auto", inner_loops=True, sweep=Sweep()),
        # Both desired trajectories are straight segments: first-order extrapolation is exact
        # on them, where the second-order one overshoots every corner (module notes).
        delay_predictor="first-order",
    )
