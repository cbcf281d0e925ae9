"""Figure data for teaching the singularity-free domain (chapter Fig. 16-22).

Each function takes a forward model and an excitation (an input signal, typically a periodic
loop from the de-energised state, :func:`loop_excitation`) and returns a :class:`Figure`: plain
numpy arrays with labels, no plotting. Everything is cheap (a few milliseconds for a few hundred
samples), so a GUI can recompute on every slider move.

Examples
--------
>>> figs = all_figures(chapter_example(), loop_excitation(10.0))
>>> sorted(figs)
['fig16', 'fig17', 'fig18', 'fig20', 'fig21', 'fig22']
>>> figs["fig22"].curves[1].label
'inverse through the mapping (desired y -> x)'
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ModelValidationError
from ..model._modified import ModifiedPI
from ..validate import signal as as_signal
from ._conditioning import diagnose
from ._singularity_free import SingularityFreePI, play_part

__all__ = [
    "Curve",
    "Figure",
    "Point",
    "all_figures",
    "chapter_example",
    "fig16_loading_curve",
    "fig17_eq13_inverse",
    "fig18_transformed_loop",
    "fig20_breakpoints",
    "fig21_z_against_y",
    "fig22_inverse_through_mapping",
    "loop_excitation",
]


@dataclass(frozen=True)
class Curve:
    """A labelled polyline ``(x, y)``."""

    x: np.ndarray
    y: np.ndarray
    label: str

    def __post_init__(self) -> None:
        x = np.asarray(self.x, dtype=float).reshape(-1)
        y = np.asarray(self.y, dtype=float).reshape(-1)
        if x.shape != y.shape:
            raise ModelValidationError(f"curve {self.label!r}: x and y lengths differ ({x.size}, {y.size})")
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "y", y)


@dataclass(frozen=True)
class Point:
    """A labelled marker."""

    x: float
    y: float
    label: str


@dataclass(frozen=True)
class Figure:
    """One chapter figure: title, curves, marked points, axis labels and a one-line note."""

    title: str
    curves: tuple[Curve, ...]
    points: tuple[Point, ...]
    x_label: str
    y_label: str
    note: str = ""


def chapter_example() -> ModifiedPI:
    """The model of the chapter's section 6.1: ``w_h = [-0.2 0.1 0.2 0.2 0.2 0.2]``, ``r = [0..5]``."""
    return ModifiedPI(r=[0.0, 1.0, 2.0, 3.0, 4.0, 5.0], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2])


def loop_excitation(
    x_max: float, *, x_min: float = 0.0, cycles: int = 2, n_per_cycle: int = 200
) -> np.ndarray:
    """A periodic triangle from ``x_min`` up to ``x_max`` and back, sampled at its corners."""
    if not (np.isfinite(x_max) and np.isfinite(x_min) and x_max > x_min):
        raise ModelValidationError(f"`x_max` must be a number above `x_min`; got {x_max!r} and {x_min!r}")
    if int(cycles) != cycles or cycles < 1 or int(n_per_cycle) != n_per_cycle or n_per_cycle < 4:
        raise ModelValidationError(
            f"`cycles` >= 1 and `n_per_cycle` >= 4 must be integers; got {cycles!r} and {n_per_cycle!r}"
        )
    n_per_cycle += n_per_cycle % 2
    t = np.arange(int(cycles) * int(n_per_cycle) + 1) / n_per_cycle
    return x_min + (x_max - x_min) * (1 - np.abs(2 * (t % 1) - 1))


def _labels(model: ModifiedPI) -> tuple[str, str]:
    return f"input x ({model.input_unit})", f"output y ({model.output_unit})"


def _controller(model: ModifiedPI, x: np.ndarray, c: float | None) -> SingularityFreePI:
    # The chapter's mapping (eq. 22) and its figures start from the de-energised state x0 = 0,
    # y0 = 0; a model identified with other initial states (a cycled stack at the bottom of its
    # major loop) has the same loop once the excitation has covered its range.
    virgin = model.replace(y0=np.zeros(model.n_play))
    return SingularityFreePI(virgin, x_max=float(np.max(x)), x_min=float(np.min(x)), c=c)


def fig16_loading_curve(model: ModifiedPI, x, *, n: int = 200) -> Figure:
    """Fig. 16: the initial loading curve ``phi`` (eq. 5) over the excitation's range, with its turn."""
    x = as_signal(x)
    top = float(np.max(x))
    corners = model.r + model.x_offset  # the curve's kinks, so its minimum is drawn exactly
    u = np.union1d(np.linspace(model.x_offset, top, n), corners[corners < top])
    cond = diagnose(model)
    points = ()
    if cond.turn_start is not None:
        points = (Point(cond.turn_start, cond.turn_output, "turn (minimum of the loading curve)"),)
    xl, yl = _labels(model)
    return Figure(
        title="Loading curve (chapter Fig. 16)",
        curves=(Curve(u, model.loading_curve(u - model.x_offset), "loading curve phi (eq. 5)"),),
        points=points,
        x_label=xl,
        y_label=yl,
        note=cond.explanation,
    )


def fig17_eq13_inverse(model: ModifiedPI, x, *, n: int = 200) -> Figure:
    """Fig. 17: the eq. 13 "inverse" driven along the loading curve, against its reflection.

    The desired outputs are the loading curve's ``phi(u)``; an inverse must return ``u``, i.e.
    the reflection of the loading curve across ``y = x``. With a negative slope, eq. 13
    (``model.inverse(force=True)``) returns another curve; with a zero slope it does not exist.
    """
    x = as_signal(x)
    u = np.linspace(0.0, float(np.max(x)) - model.x_offset, n)
    phi = model.loading_curve(u)
    curves = [
        Curve(u + model.x_offset, phi, "loading curve phi"),
        Curve(phi, u + model.x_offset, "its reflection across y = x (what an inverse must give)"),
    ]
    cond = diagnose(model)
    if cond.eq13_forceable:
        forced = play_part(model).inverse(force=True)
        curves.append(Curve(phi, forced(phi + 0.0), "eq. 13 inverse along the loading curve"))
        note = (
            "Eq. 13 is exact: the two curves coincide."
            if cond.eq13_usable
            else "The eq. 13 curve is not the reflection: eq. 13 is not an inverse here."
        )
    else:
        note = "A slope is exactly zero: eq. 13 divides by zero, so there is no eq. 13 curve."
    lo, hi = float(min(np.min(phi), 0.0)), float(np.max(u) + model.x_offset)
    curves.append(Curve([lo, hi], [lo, hi], "y = x"))
    return Figure(
        title="Eq. 13 inverse loading curve (chapter Fig. 17)",
        curves=tuple(curves),
        points=(),
        x_label=f"desired output ({model.output_unit}) / input ({model.input_unit})",
        y_label=f"input ({model.input_unit}) / output ({model.output_unit})",
        note=note,
    )


def fig18_transformed_loop(model: ModifiedPI, x, *, c: float | None = None) -> Figure:
    """Fig. 18: the loop of the play part and the well-conditioned transformed loop (eq. 23)."""
    x = as_signal(x)
    sf = _controller(model, x, c)
    xl, _ = _labels(model)
    return Figure(
        title="Transformed, well-conditioned loop (chapter Fig. 18)",
        curves=(
            Curve(x, play_part(model)(x), "y: original loop"),
            Curve(x, sf.transformed(x), f"z: transformed loop (c = {sf.c:.4g})"),
        ),
        points=(),
        x_label=xl,
        y_label=f"y, z ({model.output_unit})",
        note="Transformed slopes W2 = " + ", ".join(f"{v:.4g}" for v in sf.transformed_slopes),
    )


def fig20_breakpoints(model: ModifiedPI, x, *, c: float | None = None) -> Figure:
    """Fig. 20: the loop with ``x0..x8`` (eq. 22) marked at ``a_i`` (and ``b_i`` on the z loop)."""
    x = as_signal(x)
    sf = _controller(model, x, c)
    bp = sf.breakpoints
    points = tuple(
        Point(float(xi), float(ai), f"{lab}: a{lab[1]} = {ai:.4g}")
        for xi, ai, lab in zip(bp.x, bp.a, bp.labels, strict=True)
    ) + tuple(
        Point(float(xi), float(bi), f"b{lab[1]} = {bi:.4g}")
        for xi, bi, lab in zip(bp.x, bp.b, bp.labels, strict=True)
    )
    xl, _ = _labels(model)
    return Figure(
        title="Ill-conditioned loop with x0..x8 (chapter Fig. 20)",
        curves=(Curve(x, play_part(model)(x), "y loop"), Curve(x, sf.transformed(x), "z loop")),
        points=points,
        x_label=xl,
        y_label=f"y, z ({model.output_unit})",
        note=f"Table 3's constant: b2 - a2 = b8 - a8 = {sf.offset:.4g} on the rising direct segments, "
        f"b5 - a5 = {0.0 - sf.offset:.4g} on the falling one.",
    )


def fig21_z_against_y(model: ModifiedPI, x, *, c: float | None = None) -> Figure:
    """Fig. 21: ``z`` against ``y`` along the loop (slopes +1, -1 and vertical), and the map's z."""
    x = as_signal(x)
    sf = _controller(model, x, c)
    y = play_part(model)(x)
    bp = sf.breakpoints
    return Figure(
        title="z (new domain) against y (chapter Fig. 21)",
        curves=(
            Curve(y, sf.transformed(x), "z = Gamma2[x] along the loop"),
            Curve(y, sf.transform(y)[0], "z from y by the map (Table 3 and 4)"),
        ),
        points=tuple(
            Point(float(a), float(b), f"({lab[1]})") for a, b, lab in zip(bp.a, bp.b, bp.labels, strict=True)
        ),
        x_label=f"y ({model.output_unit})",
        y_label=f"z ({model.output_unit})",
        note="On vertical segments (flat y) the map takes the segment's end, as the chapter does (z = b2).",
    )


def fig22_inverse_through_mapping(model: ModifiedPI, x, *, c: float | None = None) -> Figure:
    """Fig. 22: the forward loop and the inverse obtained through the mapping (its reflection)."""
    x = as_signal(x)
    sf = _controller(model, x, c)
    desired = model(x)
    x_c = sf(desired)
    err = float(np.max(np.abs(model(x_c) - desired)))
    lo, hi = float(min(np.min(x), np.min(desired))), float(max(np.max(x), np.max(desired)))
    return Figure(
        title="Inverse through the mapping (chapter Fig. 22)",
        curves=(
            Curve(x, desired, "hysteresis (x -> y)"),
            Curve(desired, x_c, "inverse through the mapping (desired y -> x)"),
            Curve([lo, hi], [lo, hi], "y = x"),
        ),
        points=(),
        x_label=f"x ({model.input_unit}) / desired y ({model.output_unit})",
        y_label=f"y ({model.output_unit}) / x ({model.input_unit})",
        note=f"Driving the model with the inverse's output reproduces the desired loop to {err:.2g} "
        f"{model.output_unit} (max error): the two curves are reflections across y = x.",
    )


def all_figures(model: ModifiedPI, x, *, c: float | None = None) -> dict[str, Figure]:
    """Every figure of this module, keyed ``fig16`` ... ``fig22``."""
    return {
        "fig16": fig16_loading_curve(model, x),
        "fig17": fig17_eq13_inverse(model, x),
        "fig18": fig18_transformed_loop(model, x, c=c),
        "fig20": fig20_breakpoints(model, x, c=c),
        "fig21": fig21_z_against_y(model, x, c=c),
        "fig22": fig22_inverse_through_mapping(model, x, c=c),
    }
