"""Small runs for an interactive view of one model: its controller, one tracking run, its inverses.

The workbench shows these beside the model on screen and redraws them on every change, so each
is one call that returns plain arrays and numbers:

:func:`inverse_conditioning`
    whether eq. 13 (eq. 21 for a rate-dependent model) is the model's inverse, and why;
:func:`feedforward_controller`
    the controller of a model: eq. 13 when it is an inverse, else the singularity-free
    controller (chapter section 7) from the de-energised state;
:func:`live_tracking`
    that controller on the simulated actuator for one short run, through the experiment
    runner (:func:`pihyst.experiments._runner.run`: the same trajectory, command, actuator run
    and scored window as every tracking experiment, one signal, one repeat, ``steady``);
:func:`compare_inverses`
    the inverses of a model (eq. 12-13, or for an ill-conditioned model the forced eq. 13
    parameters, the singularity-free controller and the exact inverse) on one desired
    trajectory, each scored by the model it drives.

Examples
--------
>>> import numpy as np
>>> from pihyst import ModifiedPI
>>> from pihyst.experiments import compare_inverses
>>> m = ModifiedPI(r=[0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2])
>>> x = np.concatenate([np.linspace(0, 10, 200), np.linspace(10, 0, 200)])
>>> [r.key for r in compare_inverses(m, x, c=0.05).runs]
['eq13', 'singularity-free', 'exact']
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import scoring
from ..actuator._simulator import Actuator, ActuatorParams
from ..errors import ExperimentError, PihystError
from ..ill_conditioned._conditioning import diagnose
from ..ill_conditioned._exact_inverse import ExactInverse
from ..ill_conditioned._singularity_free import singularity_free_from_rest
from ..model._modified import ModifiedPI
from ._controllers import RateDependent, RateIndependent
from ._runner import ControllerEntry, ExperimentResult, run
from ._spec import ExperimentSpec
from ._table5 import WithMapping
from ._trajectories import Sine, Triangle

__all__ = [
    "LIVE_LEAD_IN_S",
    "WAVEFORMS",
    "InverseComparison",
    "InverseRun",
    "LiveTracking",
    "compare_inverses",
    "feedforward_controller",
    "frozen_at_peak_rate",
    "inverse_conditioning",
    "live_tracking",
    "periodic_signal",
]

#: The periodic signals of :func:`periodic_signal`.
WAVEFORMS = ("sine", "triangle")
#: Steady-state lead-in of :func:`live_tracking` before its scored window, s.
LIVE_LEAD_IN_S = 0.5
#: Ramp of :func:`live_tracking` from 0 V to the signal's first value, s.
LIVE_RAMP_S = 0.1
#: Height of :func:`live_tracking`'s signal minimum above the de-energised rest, um.
LIVE_CLEARANCE_UM = 1.25


def periodic_signal(waveform: str, frequency_hz: float, *, pp_um: float, mean_um: float):
    """A :class:`Sine` or a :class:`Triangle` of ``pp_um`` peak to peak about ``mean_um``.

    The triangle's rate is ``2 pp f`` (it travels ``pp`` twice a period), so both have the
    period ``1 / frequency_hz``.
    """
    if waveform == "sine":
        return Sine(frequency_hz, pp_um=pp_um, mean_um=mean_um)
    if waveform == "triangle":
        return Triangle(2.0 * pp_um * frequency_hz, pp_um=pp_um, mean_um=mean_um)
    raise ExperimentError(f"`waveform` must be one of {', '.join(WAVEFORMS)}; got {waveform!r}")


def inverse_conditioning(model) -> tuple[bool, str]:
    """Whether the analytic inverse is exact for ``model``, and the explanation in plain words.

    A modified PI model: :func:`pihyst.ill_conditioned.diagnose` (eq. 13 needs every cumulative
    slope of eq. 6 positive). A rate-dependent model: eq. 21 needs the slopes of eq. 17
    positive over its rate range (:meth:`pihyst.rate.RateDependentPI.conditioning_problems`).

    Returns
    -------
    exact : bool
    explanation : str
        Plain text (a caller that shows it as markup escapes it).
    """
    if model.kind == "modified-pi":
        d = diagnose(model)
        return d.eq13_usable, d.explanation
    if model.kind == "rate-dependent-pi":
        problems = model.conditioning_problems()
        if not problems:
            return True, "Every slope is positive: the eq. 13 inverse is exact."
        return False, "Ill-conditioned: " + "; ".join(problems) + "."
    raise PihystError(f"this needs a forward model (modified-pi or rate-dependent-pi); this is {model.kind}")


def frozen_at_peak_rate(model, x) -> tuple[ModifiedPI, float | None]:
    """A modified PI model for a view that needs one: ``model`` itself, or a rate-dependent
    model frozen at the peak input rate of ``x`` (eq. 16-17, :meth:`RateDependentPI.at_rate`).

    Returns the model and the rate it was frozen at (``None`` for a modified PI model).
    """
    if model.kind == "modified-pi":
        return model, None
    if model.kind == "rate-dependent-pi":
        v = float(np.max(model.input_rate(x)))
        return model.at_rate(v), v
    raise PihystError(f"this view needs a modified PI model; this is {model.kind}")


def feedforward_controller(model, gain_um_per_v: float, *, predictor: str = "second-order"):
    """The feedforward controller of ``model`` (chapter Fig. 5).

    A rate-dependent model: eq. 20-21 (:class:`RateDependent`); a modified PI model whose eq. 13
    is an inverse: :class:`RateIndependent`; an ill-conditioned modified PI model: the
    singularity-free controller from the de-energised state (:class:`WithMapping`, chapter
    section 7, eq. 22-33). ``predictor`` advances the desired trajectory by the model's loop
    delay in the eq. 13 controllers; the singularity-free one always advances its command by
    second-order extrapolation.

    Raises
    ------
    PihystError
        ``model`` is not a forward model, or ``predictor`` is not one of
        :data:`pihyst.model.PREDICTORS`.
    """
    if model.kind == "rate-dependent-pi":
        return RateDependent(model, gain_um_per_v, predictor=predictor)
    if inverse_conditioning(model)[0]:
        return RateIndependent(model, gain_um_per_v, predictor=predictor)
    return WithMapping(model.replace(y0=np.zeros(model.n_play)), gain_um_per_v)


@dataclass(frozen=True, eq=False)
class LiveTracking:
    """What :func:`live_tracking` returns.

    Attributes
    ----------
    controller : str
        The controller's name (``"rate-independent"``, ``"rate-dependent"``, ``"with mapping"``).
    t, desired, measured : ndarray
        Time from the start of the scored window (s), the desired and the measured displacement (um).
    score : pihyst.scoring.Score
        ``measured`` against ``desired`` over the scored window (percentages of the desired range).
    delay_s : float
        The model's loop delay.
    advanced : str
        What the delay advanced: ``"none"`` (no delay), ``"desired"`` (the desired trajectory,
        by the chosen predictor) or ``"command"`` (the singularity-free controller's command).
    result : ExperimentResult
        The runner's result (its one-row table and trace).
    """

    controller: str
    t: np.ndarray
    desired: np.ndarray
    measured: np.ndarray
    score: scoring.Score
    delay_s: float
    advanced: str
    result: ExperimentResult = field(repr=False)


def live_tracking(model, actuator: ActuatorParams, *, waveform: str = "sine", frequency_hz: float = 5.0,
                  pp_um: float = 12.5, duration_s: float = 1.0, predictor: str = "second-order",
                  seed: int = 1) -> LiveTracking:
    """The controller of ``model`` (:func:`feedforward_controller`) tracking one periodic signal
    on the simulated actuator ``actuator``.

    The signal is ``pp_um`` peak to peak, its minimum :data:`LIVE_CLEARANCE_UM` above rest; the
    run is the runner's ``steady`` protocol: a :data:`LIVE_RAMP_S` ramp from 0 V, a
    :data:`LIVE_LEAD_IN_S` lead-in, then ``duration_s`` scored, one repeat with noise from ``seed``.

    Raises
    ------
    PihystError
        No controller for the model, or a setting out of range (the signal's, the spec's).
    """
    signal = periodic_signal(waveform, frequency_hz, pp_um=pp_um, mean_um=0.5 * pp_um + LIVE_CLEARANCE_UM)
    ctrl = feedforward_controller(model, Actuator(actuator).nominal_gain_um_per_v, predictor=predictor)
    spec = ExperimentSpec(name="live", signals=(signal,), controllers=(ctrl.name,), protocols=("steady",),
                          repeats=1, seed=seed, duration_s=duration_s, lead_in_s=LIVE_LEAD_IN_S,
                          ramp_s=LIVE_RAMP_S, actuator=actuator)
    result = run(spec, {ctrl.name: ControllerEntry(lambda _context: ctrl)})
    tr = result.traces[(signal.label, ctrl.name, "steady")]
    delay = float(model.delay)
    advanced = "none" if delay <= 0 else ("command" if isinstance(ctrl, WithMapping) else "desired")
    return LiveTracking(controller=ctrl.name, t=tr["t"], desired=tr["desired"], measured=tr["measured"],
                        score=scoring.score(tr["desired"], tr["measured"]), delay_s=delay,
                        advanced=advanced, result=result)


@dataclass(frozen=True, eq=False)
class InverseRun:
    """One inverse of :func:`compare_inverses` on the desired trajectory.

    Attributes
    ----------
    key : str
        ``"inverse"`` (eq. 12-13), ``"eq13"`` (forced, not an inverse), ``"singularity-free"``
        or ``"exact"``.
    label : str
        Its name in words.
    input : ndarray
        The inverse's output: the model input it commands.
    output : ndarray
        The model's output driven by ``input``.
    score : pihyst.scoring.Score
        ``output`` against the desired trajectory from ``skip`` on.
    """

    key: str
    label: str
    input: np.ndarray
    output: np.ndarray
    score: scoring.Score


@dataclass(frozen=True, eq=False)
class InverseComparison:
    """What :func:`compare_inverses` returns.

    Attributes
    ----------
    desired : ndarray
        The desired trajectory: the model's own output on ``x`` (reachable by construction,
        chapter Fig. 22).
    exact : bool
        Whether eq. 13 is the model's inverse; ``explanation`` says why in plain text.
    runs : tuple of InverseRun
    failed : tuple of str
        The inverses that could not be built, each with the reason.
    """

    desired: np.ndarray
    exact: bool
    explanation: str
    runs: tuple[InverseRun, ...]
    failed: tuple[str, ...]


def compare_inverses(model, x, *, c: float, skip: int = 0) -> InverseComparison:
    """The inverses of ``model`` on the desired trajectory ``model(x)``, each scored by the model.

    A model whose eq. 13 is an inverse: eq. 12-13 alone. Otherwise the forced eq. 13 parameters
    (not an inverse, chapter Fig. 17) when no slope is exactly zero, and for a modified PI
    model the singularity-free controller of the loop between ``min(x)`` and ``max(x)`` from
    rest with mapping constant ``c`` (eq. 23, Fig. 19-22) and the exact inverse on that range.

    Parameters
    ----------
    model : ModifiedPI or RateDependentPI
    x : array_like
        The model input whose output is the desired trajectory.
    c : float
        The mapping constant of eq. 23.
    skip : int
        Samples left out of the scores (the first periods).

    Raises
    ------
    PihystError
        No inverse can be computed (the message names why for each).
    """
    x = np.asarray(x, dtype=float)
    desired = model(x)
    exact, explanation = inverse_conditioning(model)
    built: list[tuple[str, str, Any]] = []
    failed: list[str] = []
    if exact:
        built.append(("inverse", "inverse (eq. 12-13)", model.inverse()))
    else:
        if model.kind == "modified-pi" and np.any(model.slopes == 0):
            failed.append("forced eq. 13: a slope is exactly zero, eq. 13 divides by zero")
        else:
            built.append(("eq13", "forced eq. 13 (not an inverse)", model.inverse(force=True)))
        if model.kind == "modified-pi":
            x_min, x_max = float(np.min(x)), float(np.max(x))
            try:
                built.append(("singularity-free", f"singularity-free controller (c = {c:g})",
                              singularity_free_from_rest(model, x_min=x_min, x_max=x_max, c=float(c))))
            except PihystError as e:
                failed.append(f"singularity-free controller: {e}")
            try:
                late = " (the loop delay not compensated)" if model.delay > 0 else ""
                built.append(("exact", "exact inverse" + late, ExactInverse(model, x_min=x_min, x_max=x_max)))
            except PihystError as e:
                failed.append(f"exact inverse: {e}")
    if not built:
        raise PihystError("no inverse can be computed for this model: " + "; ".join(failed))
    runs = []
    for key, label, inverse in built:
        xi = np.asarray(inverse(desired), dtype=float)
        yi = model(xi)
        runs.append(InverseRun(key, label, xi, yi, scoring.score(desired, yi, skip=skip)))
    return InverseComparison(desired, exact, explanation, tuple(runs), tuple(failed))
