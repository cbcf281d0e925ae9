"""Open-loop feedforward controllers: desired displacement in, D/A command out (chapter Fig. 5).

Every controller turns a whole desired trajectory (um, one value per sample) into the D/A
command (V). The model input ``x`` is expressed in um through the actuator's nominal gain,
``x_um = volts * gain_um_per_v`` (docs/mathematics.md, section 4), so a model identified from
``(volts * gain, measured_um)`` plugs in directly.

Anything with a ``name`` and a ``command(desired_um, dt)`` method is a :class:`Controller`;
other modules add controllers (for example the singularity-free mapping) without touching
this one, and register a factory with :func:`pihyst.experiments.register_controller` to make
them available to experiments.

Examples
--------
>>> import numpy as np
>>> from pihyst.experiments import NoModel
>>> NoModel(gain_um_per_v=1.5).command(np.array([0.0, 1.5, 3.0]), 1e-3).tolist()
[0.0, 1.0, 2.0]
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..errors import ControllerError
from ..model._delay import PREDICTORS, predict_ahead
from ..validate import number, signal

__all__ = [
    "INVERSE_RATES",
    "Controller",
    "ControllerError",
    "NoModel",
    "RateDependent",
    "RateIndependent",
    "SingularityFree",
    "check_desired",
    "desired_rate",
]


@runtime_checkable
class Controller(Protocol):
    """What experiments need from a controller."""

    name: str

    def command(self, desired_um: np.ndarray, dt: float) -> np.ndarray:
        """D/A command (V) for a whole desired trajectory (um), one value per sample."""
        ...


def check_desired(desired_um, dt: float) -> np.ndarray:
    """``desired_um`` as a non-empty 1-D float array of finite values, with ``dt`` checked positive.

    Raises
    ------
    ControllerError
        Naming the bad argument (and the first non-finite sample).
    """
    z = signal(desired_um, name="`desired_um`", error=ControllerError)
    if z.size == 0:
        raise ControllerError("`desired_um` must be a non-empty 1-D array; got shape (0,)")
    number("dt", dt, positive=True, error=ControllerError)
    return z


def desired_rate(desired_um: np.ndarray, dt: float) -> np.ndarray:
    """Rate ``v(k) = |z(k) - z(k-1)| / T`` of the desired trajectory, um/s (eq. 16 with
    magnitude; ``v(0) = 0``).

    The rate-dependent inverse (eq. 20-21) needs a rate before it has produced its own
    output, so the controller uses the desired trajectory's rate in place of the input's.
    """
    z = np.asarray(desired_um, dtype=float)
    v = np.empty_like(z)
    v[0] = 0.0
    v[1:] = np.abs(np.diff(z)) / dt
    return v


@dataclass(frozen=True)
class NoModel:
    """Proportional controller: ``volts = desired / gain`` (the chapter's "without model").

    Parameters
    ----------
    gain_um_per_v : float
        Nominal displacement per D/A volt (``Actuator.nominal_gain_um_per_v``).
    """

    gain_um_per_v: float
    name: str = "no-model"

    def __post_init__(self) -> None:
        number("gain_um_per_v", self.gain_um_per_v, positive=True, error=ControllerError)

    def command(self, desired_um: np.ndarray, dt: float) -> np.ndarray:
        """D/A command for a desired trajectory."""
        return check_desired(desired_um, dt) / self.gain_um_per_v


@dataclass(frozen=True)
class RateIndependent:
    """Inverse modified PI feedforward (eq. 11-14): ``volts = Gamma^{-1}[desired] / gain``.

    Parameters
    ----------
    model : ModifiedPI
        Forward model from ``x_um = volts * gain`` to the measured displacement (um); it must
        be well-conditioned (every cumulative slope positive), else the analytic inverse
        does not exist and :class:`~pihyst.errors.IllConditionedError` is raised.
    gain_um_per_v : float
        The nominal gain the model's input was expressed with.
    advance : bool
        With a model ``delay``, drive the inverse with the desired trajectory advanced by it
        (causal second-order prediction, :func:`pihyst.model.predict_ahead`; default); False
        gives the pure inverse, whose output lags the desired trajectory by the delay.
    predictor : {"second-order", "first-order"}
        The extrapolation that advances the desired trajectory (:data:`pihyst.model.PREDICTORS`):
        second order (default) for smooth trajectories, first order for trajectories made of
        straight segments, on which it is exact between corners.
    """

    model: Any
    gain_um_per_v: float
    name: str = "rate-independent"
    advance: bool = True
    predictor: str = "second-order"
    _inverse: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        number("gain_um_per_v", self.gain_um_per_v, positive=True, error=ControllerError)
        _check_predictor(self.predictor)
        if not hasattr(self.model, "inverse"):
            raise ControllerError(
                f"`model` must be a ModifiedPI (with .inverse()); got {type(self.model).__name__}"
            )
        object.__setattr__(self, "_inverse", self.model.inverse())

    def command(self, desired_um: np.ndarray, dt: float) -> np.ndarray:
        """D/A command for a desired trajectory, the inverse starting from its initial state."""
        z = check_desired(desired_um, dt)
        if getattr(self.model, "delay", 0.0) > 0:
            # The advance the inverse's own run would make (advance=True), with the chosen order.
            x_um, _ = self._inverse.run(_advanced(self, z, dt), advance=False)
        else:
            x_um, _ = self._inverse.run(z)
        return np.asarray(x_um) / self.gain_um_per_v


def _check_predictor(name) -> None:
    if name not in PREDICTORS:
        raise ControllerError(f"`predictor` must be one of {list(PREDICTORS)}; got {name!r}")


def _advanced(ctl, z: np.ndarray, dt: float) -> np.ndarray:
    """``z`` advanced by the model's delay with the controller's predictor (``z`` itself when
    ``ctl.advance`` is false)."""
    if not ctl.advance:
        return z
    return predict_ahead(z, ctl.model.delay, dt, order=PREDICTORS[ctl.predictor])


#: The rates :class:`RateDependent` can drive its inverse with.
INVERSE_RATES = ("desired", "predicted")


@dataclass(frozen=True)
class RateDependent:
    """Rate-dependent inverse feedforward (eq. 20-21).

    Parameters
    ----------
    model : RateDependentPI
        Rate-dependent forward model (``pihyst.rate``), input in um through the nominal gain.
    gain_um_per_v : float
        The nominal gain the model's input was expressed with.
    rate : {"desired", "predicted"}
        The rate the inverse's thresholds and weights are recomputed from every sample.
        ``"desired"`` (default): the desired trajectory's rate ``|z_d(k) - z_d(k-1)| / T``
        (:func:`desired_rate`), the chapter's stand-in for the input rate, which is not known
        before the command is computed. ``"predicted"``: the model's rate is the rate of its
        *input* (eq. 16), which differs from the desired output's by the local slope of the
        loop; so a first inverse pass with the desired rate gives a command ``x_1``, and its
        rate ``|x_1(k) - x_1(k-1)| / T`` drives the second, final pass. Sample k of the result
        uses ``x_1(k)`` and ``x_1(k-1)`` only, so it stays causal (two inverse states per
        sample in a real-time loop), and since ``x_1`` does not depend on the final command
        there is no feedback of the command's own rate (which chatters, see
        :class:`~pihyst.rate.InverseRateDependentPI`).
    advance : bool
        With a model ``delay``, drive the inverse with the desired trajectory advanced by it
        (default; the desired rate is then that of the advanced trajectory); False gives the
        pure inverse.
    predictor : {"second-order", "first-order"}
        The extrapolation that advances it, as for :class:`RateIndependent`.

    Notes
    -----
    Measured on the default bench (seed 0, steady state, joint rate fit): rmse at 1, 10,
    19 Hz 0.077, 0.082, 0.128 um with the desired rate, 0.077, 0.081, 0.112 um with the
    predicted rate (a third pass changes less than 0.003 um), but max error at 13, 16, 19 Hz
    0.22, 0.25, 0.29 um with the desired rate against 0.28, 0.34, 0.45 um with the predicted
    one. The max error comes a few samples after each reversal: a fitted first slope
    ``W_0(v)`` that falls to near zero at high rates (the PI model's way of describing the
    bench's loop delay) makes the inverse jump the command across its first segment
    (``2 r_1`` of input travel, about 1 um in one sample at 19 Hz), and the higher predicted
    rate there makes the jump larger.
    """

    model: Any
    gain_um_per_v: float
    rate: str = "desired"
    name: str = "rate-dependent"
    advance: bool = True
    predictor: str = "second-order"
    _inverse: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        number("gain_um_per_v", self.gain_um_per_v, positive=True, error=ControllerError)
        _check_predictor(self.predictor)
        if not hasattr(self.model, "inverse"):
            raise ControllerError(
                f"`model` must be a RateDependentPI (with .inverse()); got {type(self.model).__name__}"
            )
        if self.rate not in INVERSE_RATES:
            raise ControllerError(f"`rate` must be one of {INVERSE_RATES}; got {self.rate!r}")
        object.__setattr__(self, "_inverse", self.model.inverse())

    def command(self, desired_um: np.ndarray, dt: float) -> np.ndarray:
        """D/A command for a desired trajectory."""
        z = check_desired(desired_um, dt)
        # With a delay, the trajectory is advanced here (the rate is the advanced one's) and the
        # inverse runs without its own advance; without one, the plain inverse runs.
        delayed = getattr(self.model, "delay", 0.0) > 0
        zr, kw = (_advanced(self, z, dt), {"advance": False}) if delayed else (z, {})
        x_um, _ = self._inverse.run(zr, rate=desired_rate(zr, dt), **kw)
        if self.rate == "predicted":
            x_um, _ = self._inverse.run(zr, rate=self.model.input_rate(x_um), **kw)
        return np.asarray(x_um) / self.gain_um_per_v


@dataclass(frozen=True)
class SingularityFree:
    """Singularity-free feedforward (chapter section 6-7): ``volts = SF[desired] / gain``.

    Parameters
    ----------
    controller : SingularityFreePI
        The mapping controller (its ``delay``, by default the model's, is compensated by a
        causal advance of the command).
    gain_um_per_v : float
        The nominal gain the model's input was expressed with.
    plan : bool
        Take the input turns from the whole desired trajectory (:func:`pihyst.ill_conditioned.plan_turns`).
    advance : bool
        Compensate the delay (default); False gives the pure mapping.
    """

    controller: Any
    gain_um_per_v: float
    plan: bool = False
    advance: bool = True
    name: str = "singularity-free"

    def __post_init__(self) -> None:
        number("gain_um_per_v", self.gain_um_per_v, positive=True, error=ControllerError)
        if not hasattr(self.controller, "transformed_inverse"):
            raise ControllerError(
                f"`controller` must be a SingularityFreePI; got {type(self.controller).__name__}"
            )

    def command(self, desired_um: np.ndarray, dt: float) -> np.ndarray:
        """D/A command for a desired trajectory."""
        z = check_desired(desired_um, dt)
        x_um, _ = self.controller.run(z, plan=self.plan, advance=self.advance)
        return np.asarray(x_um) / self.gain_um_per_v
