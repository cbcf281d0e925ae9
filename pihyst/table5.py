"""Chapter Table 5 on the simulated actuator: ill-conditioned control with and without mapping.

Chapter section 7.2: on a heavily loaded actuator, identification at speed gives a negative
first slope (here: importance-spaced thresholds, fitted without the invertibility bounds, on
an 8 Hz, 12.5 um p-p triangle, 200 um/s, on ``ActuatorParams.heavy_load()``). The same model
then drives three controllers on two desired trajectories, an 8 Hz triangle and a non-periodic
linear motion with varying velocity and amplitude:

``without mapping``
    eq. 13 with invertibility forced (``model.inverse(force=True)``), the chapter's baseline;
``with mapping``
    the singularity-free controller (:class:`pihyst.singular.SingularityFreePI`); a feedforward
    controller knows the whole desired trajectory, so its input turns are planned from the
    trajectory's extremes (:func:`pihyst.singular.plan_turns`). The chapter's loop-bound map
    (constants of one loop between 0 and ``x3``) does not apply to the non-periodic signal,
    whose amplitude changes; planned turns do, for every swing larger than the mirror depth;
``exact inverse``
    :class:`pihyst.exact_inverse.ExactInverse` within the D/A range.

Importing this module registers the three controllers, the ``linear-motion`` signal and the
``table5`` experiment (``pihyst experiment table5``); :func:`table5_comparison` puts a result
beside the chapter's numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import pandas as pd

from . import experiments as _exp
from .actuator import ActuatorParams
from .controllers import ControllerError
from .exact_inverse import ExactInverse
from .model import ModifiedPI
from .singular import SingularityFreePI

__all__ = [
    "CHAPTER_TABLE5",
    "ExactInverseController",
    "LinearMotion",
    "WithMapping",
    "WithoutMapping",
    "table5_comparison",
    "table5_spec",
]

#: Chapter Table 5: (rmse, max error) in um per signal kind and controller.
CHAPTER_TABLE5: dict[tuple[str, str], tuple[float, float]] = {
    ("triangle", "without mapping"): (0.2580, 0.5478),
    ("triangle", "with mapping"): (0.1544, 0.4222),
    ("linear-motion", "without mapping"): (0.2267, 0.4959),
    ("linear-motion", "with mapping"): (0.1328, 0.3473),
}


# --------------------------------------------------------------------------------------------
# The non-periodic signal


@dataclass(frozen=True)
class LinearMotion:
    """Non-periodic linear motion with varying velocity and amplitude (chapter section 7.2).

    Straight segments between turning points drawn from ``numpy.random.default_rng(seed)``:
    levels in ``[low_um, high_um]`` with swings of at least ``min_swing_um``, each segment at
    its own speed in ``[min_rate_um_s, max_rate_um_s]``. It starts at ``low_um``.
    """

    seed: int = 7
    low_um: float = 1.25
    high_um: float = 13.75
    min_swing_um: float = 3.0
    min_rate_um_s: float = 60.0
    max_rate_um_s: float = 250.0
    kind: ClassVar[str] = "linear-motion"

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise _exp.ExperimentError(f"`seed` must be an integer >= 0; got {self.seed!r}")
        for name in ("low_um", "high_um", "min_swing_um", "min_rate_um_s", "max_rate_um_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise _exp.ExperimentError(f"`{name}` must be a finite number; got {v!r}")
        if not (self.high_um - self.low_um > self.min_swing_um > 0):
            raise _exp.ExperimentError(
                f"need high_um - low_um > min_swing_um > 0; got {self.low_um}, {self.high_um}, "
                f"{self.min_swing_um}"
            )
        if not (0 < self.min_rate_um_s <= self.max_rate_um_s):
            raise _exp.ExperimentError(
                f"need 0 < min_rate_um_s <= max_rate_um_s; got {self.min_rate_um_s}, {self.max_rate_um_s}"
            )

    def _knots(self, t_end: float) -> tuple[np.ndarray, np.ndarray]:
        rng = np.random.default_rng(self.seed)
        times, levels = [0.0], [self.low_um]
        while times[-1] <= t_end:
            here = levels[-1]
            up_room, down_room = self.high_um - here, here - self.low_um
            go_up = up_room >= self.min_swing_um and (down_room < self.min_swing_um or rng.random() < 0.5)
            if go_up:
                nxt = float(rng.uniform(here + self.min_swing_um, self.high_um))
            else:
                nxt = float(rng.uniform(self.low_um, here - self.min_swing_um))
            rate = float(rng.uniform(self.min_rate_um_s, self.max_rate_um_s))
            times.append(times[-1] + abs(nxt - here) / rate)
            levels.append(nxt)
        return np.array(times), np.array(levels)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        times, levels = self._knots(float(np.max(t)) if t.size else 0.0)
        return np.interp(t, times, levels)

    @property
    def label(self) -> str:
        return "non-periodic linear motion"

    def conditions(self) -> dict:
        return {"signal": self.label}


_exp.SIGNALS[LinearMotion.kind] = LinearMotion


# --------------------------------------------------------------------------------------------
# Controllers (the pihyst.controllers.Controller interface: name + command(desired_um, dt))


def _desired(desired_um, dt: float) -> np.ndarray:
    z = np.asarray(desired_um, dtype=float)
    if z.ndim != 1 or z.size == 0 or not np.all(np.isfinite(z)):
        raise ControllerError("`desired_um` must be a non-empty 1-D array of finite values")
    if not (math.isfinite(dt) and dt > 0):
        raise ControllerError(f"`dt` must be a finite positive sample period; got {dt!r}")
    return z


def _check(model, gain: float) -> None:
    if not isinstance(model, ModifiedPI):
        raise ControllerError(f"`model` must be a ModifiedPI; got {type(model).__name__}")
    if not (isinstance(gain, (int, float)) and math.isfinite(gain) and gain > 0):
        raise ControllerError(f"`gain_um_per_v` must be a finite positive number; got {gain!r}")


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
        return self._inverse(_desired(desired_um, dt)) / self.gain_um_per_v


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
        z = _desired(desired_um, dt)
        loading = ExactInverse(self.model)(np.linspace(0.0, float(np.max(z)), 200))
        sf = SingularityFreePI(self.model, x_max=float(loading[-1]), c=self.c)
        return sf(z, plan=True) / self.gain_um_per_v


@dataclass(frozen=True)
class ExactInverseController:
    """The exact per-sample inverse (:class:`~pihyst.exact_inverse.ExactInverse`) within the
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
        return self._inverse(_desired(desired_um, dt)) / self.gain_um_per_v


def _full_range_um(ctx) -> float:
    return ctx.spec.actuator.dac_range_v[1] * ctx.gain_um_per_v


_exp.register_controller(
    "without mapping", lambda ctx: WithoutMapping(ctx.model, ctx.gain_um_per_v), requires=("model",)
)
_exp.register_controller(
    "with mapping", lambda ctx: WithMapping(ctx.model, ctx.gain_um_per_v), requires=("model",)
)
_exp.register_controller(
    "exact inverse",
    lambda ctx: ExactInverseController(ctx.model, ctx.gain_um_per_v, _full_range_um(ctx)),
    requires=("model",),
)


# --------------------------------------------------------------------------------------------
# The experiment


def table5_spec() -> _exp.ExperimentSpec:
    """The ``table5`` experiment: heavy load, identification at speed, two signals, three controllers."""
    return _exp.ExperimentSpec(
        name="table5",
        description="Table 5: ill-conditioned hysteresis (heavy load, 8 Hz triangle and non-periodic "
        "linear motion), without mapping, with mapping, exact inverse",
        signals=(_exp.Triangle(2 * 12.5 * 8.0), LinearMotion()),
        controllers=("without mapping", "with mapping", "exact inverse"),
        protocols=("steady",),
        repeats=3,
        duration_s=3.0,
        actuator=ActuatorParams.heavy_load(),
        identification=_exp.IdentificationSpec(
            signal=_exp.Triangle(2 * 13.0 * 8.0, pp_um=13.0), mode="unconstrained", spacing="importance",
            # the chapter's mapping (eq. 22) is built from the de-energised state x0 = 0, y0 = 0
            initial_state="zero",
        ),
    )


_exp.register_experiment("table5", table5_spec, description=table5_spec().description)


def _kind(signal_label: str) -> str:
    return "triangle" if signal_label.startswith("triangle") else "linear-motion"


def table5_comparison(result) -> pd.DataFrame:
    """A ``table5`` result beside the chapter's Table 5 (um), with the rmse reduction against
    ``without mapping`` on the same signal and a note per row."""
    t = result.table
    rows = []
    for _, r in t.iterrows():
        kind = _kind(r["signal"])
        base = t[(t["signal"] == r["signal"]) & (t["controller"] == "without mapping")]
        reduction = (
            100.0 * (1.0 - r["rmse_um"] / float(base["rmse_um"].iloc[0])) if len(base) else np.nan
        )
        ref = CHAPTER_TABLE5.get((kind, r["controller"]))
        ref_base = CHAPTER_TABLE5.get((kind, "without mapping"))
        note = ""
        if r["controller"] == "with mapping" and kind == "linear-motion":
            note = (
                "amplitude changes: the chapter's loop-bound map (one x3) does not apply; "
                "input turns planned from the trajectory"
            )
        elif r["controller"] == "exact inverse":
            note = "not in the chapter"
        rows.append(
            {
                "signal": r["signal"],
                "controller": r["controller"],
                "rmse_um": r["rmse_um"],
                "max_error_um": r["max_error_um"],
                "rmse_reduction_pct": reduction,
                "chapter_rmse_um": ref[0] if ref else np.nan,
                "chapter_max_error_um": ref[1] if ref else np.nan,
                "chapter_reduction_pct": 100.0 * (1 - ref[0] / ref_base[0]) if ref else np.nan,
                "note": note,
            }
        )
    return pd.DataFrame(rows)
