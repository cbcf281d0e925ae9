"""Ill-conditioned PI models and the singularity-free domain (chapter section 6-7, eq. 22-33).

When a cumulative slope ``W_hi`` (eq. 6) of the play part is zero or negative, the analytic
inverse (eq. 13) divides by zero or returns a curve that is not the reflection of the forward
one (chapter Fig. 17). The chapter's remedy maps the play output ``y`` to a transformed output
``z`` of a PI model ``Gamma2`` whose slopes are all positive (eq. 23), so that ``Gamma2`` has an
analytic inverse; the y-to-z relation along the loop (Table 3) has slopes +1 (where the slope
is positive), -1 (where it is negative) and vertical segments (where it is zero).

Here :func:`diagnose` (from :mod:`pihyst.ill_conditioned`) says in plain words which slopes are
negative, zero or positive and whether eq. 13 or the mapping applies; :func:`transformed_slopes`
is eq. 23; :class:`SingularityFreePI` is the chapter's feedforward controller for one periodic
loop: desired output -> saturation inverse -> play output ``y`` -> ``z`` (Table 3 and 4, docs/mathematics.md
section 5) -> ``Gamma2^{-1}`` (eq. 13) -> input ``x``, a model kind of its own in model files
and in the C export (:mod:`pihyst.files.export.singular`).

The z-y map is a small state machine. Along any branch that starts at an input turn
``(y_I, z_I)`` the outputs follow the doubled loading curves (the Masing rule):
``y = y_I + sigma 2 phi(s/2)``, ``z = z_I + sigma 2 phi2(s/2)`` for input travel ``s`` in
direction ``sigma``; the first pass from the de-energised state follows ``phi`` and ``phi2``
themselves. A branch is a *mirror* segment (``z = -y + K``, input travel below ``2 x1``),
a vertical segment (travel between ``2 x1`` and ``2 x2``, where ``y`` stands still) and a
*direct* segment (``z = y + K``). The state keeps the anchor of the current branch, so the
constants of Table 3 are re-derived at every turn; for the loop between ``x0 = 0`` and ``x3``
they are exactly the chapter's ``a_i`` and ``b_i`` (see :attr:`SingularityFreePI.breakpoints`).

Where the input turns cannot be seen in ``y`` (after an input turn ``y`` keeps moving by the
mirror depth ``2 |phi(x1)|``), so the map predicts it: from ``x3`` on the first loop, then from
the extremes of the previous loop (a periodic trajectory repeats them), or, for a feedforward
controller that knows the whole trajectory, from the trajectory's own extremes
(:func:`plan_turns`). The input turns at the sample where ``y`` reaches the predicted point,
and that sample anchors the next branch (the Masing rule).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._jit import njit  # numba's, with a record of what is compiled
from ..errors import IllConditionedError, ModelValidationError
from ..model._delay import check_delay
from ..model._delay_state import DelayCreep, advance_predictor
from ..model._modified import ModifiedPI, invert_saturation
from ..model._operators import loading_curve, saturation
from ..validate import is_number, number
from ..validate import signal as as_signal
from ._conditioning import ZERO_RTOL, Conditioning, classify, diagnose

__all__ = [
    "ZERO_RTOL",
    "Breakpoints",
    "Conditioning",
    "SingularityFreePI",
    "check_c",
    "diagnose",
    "map_reference",
    "plan_turns",
    "play_part",
    "transformed_slopes",
    "transformed_weights",
]

_MIRROR = 0.0
_DIRECT = 1.0
_STATE_SIZE = 9  # phase, sigma, f, y_anchor, z_anchor, K, y_extreme, turn_up, turn_down


# --------------------------------------------------------------------------------------------
# The transformation (eq. 22-24)


def transformed_slopes(W, c: float) -> np.ndarray:
    """Eq. 23: ``W2_i = -W_i`` where ``W_i < 0``, ``c`` where ``W_i = 0``, ``W_i`` where ``W_i > 0``.

    Slopes with ``|W_i| <= ZERO_RTOL * max|W|`` count as zero.
    """
    W = np.asarray(W, dtype=float)
    check_c(c)
    neg, zero, _ = classify(W)
    return np.where(zero, float(c), np.where(neg, -W, W))


def transformed_weights(w, c: float) -> np.ndarray:
    """Weights ``w2`` of the transformed model ``Gamma2``: eq. 23 differenced (``w2_0 = W2_0``)."""
    W2 = transformed_slopes(np.cumsum(np.asarray(w, dtype=float)), c)
    return np.diff(W2, prepend=0.0)


def check_c(c) -> float:
    """``c``, the transformed slope on flat intervals (eq. 23), as a float; it must be > 0.

    Raises
    ------
    ModelValidationError
        When ``c`` is not a finite number > 0; the message quotes it.
    """
    if not (is_number(c) and c > 0):
        raise ModelValidationError(
            f"`c`, the transformed slope on flat intervals (eq. 23), must be a finite number > 0; got {c!r}"
        )
    return float(c)


def play_part(model: ModifiedPI) -> ModifiedPI:
    """The play part ``y = w_h^T H_r[x - x_offset, y0]`` of a model (no saturation, no output offset)."""
    return ModifiedPI(
        r=model.r, w=model.w, y0=model.y0, dt=model.dt, x_offset=model.x_offset,
        input_unit=model.input_unit, output_unit=model.output_unit,
    )


@dataclass(frozen=True)
class Breakpoints:
    """The points ``x0..x8`` of eq. 22 along the loop, with the outputs there (chapter Fig. 20).

    ``x`` are inputs (the model's input units, offset included), ``a`` the play output ``y``
    (the model output when there is no saturation) and ``b`` the transformed output ``z``,
    obtained by feeding the corner sequence ``x0, x1, ..., x8`` to both models in turn.
    """

    x: np.ndarray
    a: np.ndarray
    b: np.ndarray

    labels: ClassVar[tuple[str, ...]] = tuple(f"x{i}" for i in range(9))


# --------------------------------------------------------------------------------------------
# The z-y map (Table 3, Table 4, eq. 33): compiled kernel and plain reference loop


@njit(cache=True, fastmath=False)
def _map_kernel(y, turns, m1, D, has_mirror, band, st, out):
    """Table 3 driven by the reconstructed Table 4 (docs/mathematics.md, section 5); ``st`` updated in place.

    ``m1 = phi(x1)`` (the loading curve's minimum), ``D = phi2(x2) - phi(x2)``; ``band`` is the
    dead band of the direction flag C (eq. 33) and the tolerance of the threshold tests.
    State: phase (0 mirror, 1 direct), sigma (input direction of the branch), f (1 on the first
    pass, 2 on the loop), the branch anchor (ya, za), K of ``z = y + K``, the running extreme
    of y, and the y at which the input turns while rising and while falling. ``turns[k]``,
    when not NaN, is where the input turns in the swing that contains sample k (planned from
    the whole desired trajectory, :func:`plan_turns`); NaN uses the turns learned so far.
    """
    phase = st[0]
    sigma = st[1]
    f = st[2]
    ya = st[3]
    za = st[4]
    K = st[5]
    yx = st[6]
    turn_up = st[7]
    turn_down = st[8]
    for k in range(y.shape[0]):
        yk = y[k]
        zk = 0.0
        for _ in range(3):
            if phase == 0.0:
                # mirror segment z = -y + ya + za; y moves against the input direction
                mu = -sigma
                if mu * (yk - yx) > 0.0:
                    yx = yk
                if mu * (yx - yk) > band:
                    # C: y turned, the mirror segment is over; its extreme fixes where the input
                    # has to turn next time (the loop is periodic)
                    if f == 2.0:
                        if sigma > 0.0:
                            turn_down = yx - 2.0 * m1
                        else:
                            turn_up = yx + 2.0 * m1
                    phase = 1.0
                    K = za - ya + sigma * f * D
                    yx = yk
                    continue
                y_end = ya + sigma * f * m1
                yc = yk
                if mu * (yk - y_end) > 0.0:
                    yc = y_end  # beyond this branch's reach: the nearest reachable output
                zk = za + ya - yc
                break
            turn = turns[k]
            if np.isnan(turn):
                turn = turn_up if sigma > 0.0 else turn_down
            if has_mirror and sigma * (yk - turn) >= -band:
                # the input turns at this sample: anchor the next branch here (Masing rule)
                zk = yk + K
                ya = yk
                za = zk
                sigma = -sigma
                f = 2.0
                phase = 0.0
                yx = yk
                break
            if sigma * (yk - yx) > 0.0:
                yx = yk
            elif sigma * (yx - yk) > band:
                # C: y turned inside a direct segment: re-anchor at the turn; the input crosses
                # the mirror and flat parts of the new branch at once
                if has_mirror:
                    if sigma > 0.0:
                        turn_up = yx + 2.0 * m1
                    else:
                        turn_down = yx - 2.0 * m1
                ya = yx
                za = yx + K
                sigma = -sigma
                f = 2.0
                K = K + sigma * 2.0 * D
                yx = yk
            zk = yk + K
            break
        out[k] = zk
    st[0] = phase
    st[1] = sigma
    st[2] = f
    st[3] = ya
    st[4] = za
    st[5] = K
    st[6] = yx
    st[7] = turn_up
    st[8] = turn_down


def map_reference(y, turns, m1, D, has_mirror, band, st):
    """Plain-Python loop of the z-y map, the reference the kernel is tested against.

    Written after the table of docs/mathematics.md, section 5, with the states (A, B) = (half of the loop,
    segment) and the branch anchor kept explicitly. Returns ``(z, new_state)``.
    """
    phase, sigma, f, ya, za, K, yx, turn_up, turn_down = (float(v) for v in st[:_STATE_SIZE])
    z = []
    for yk, planned in zip(np.asarray(y, dtype=float), np.asarray(turns, dtype=float), strict=True):
        while True:
            rising_input = sigma > 0
            if phase == _MIRROR:
                yx = min(yx, yk) if rising_input else max(yx, yk)
                if abs(yx - yk) > band:
                    if f == 2.0 and rising_input:
                        turn_down = yx - 2.0 * m1
                    elif f == 2.0:
                        turn_up = yx + 2.0 * m1
                    phase, K, yx = _DIRECT, za - ya + sigma * f * D, yk
                    continue
                y_end = ya + sigma * f * m1
                yc = max(yk, y_end) if rising_input else min(yk, y_end)
                z.append(-yc + ya + za)
                break
            turn = planned if not np.isnan(planned) else (turn_up if rising_input else turn_down)
            if has_mirror and (yk >= turn - band if rising_input else yk <= turn + band):
                ya, za = yk, yk + K
                sigma, f, phase, yx = -sigma, 2.0, _MIRROR, yk
                z.append(za)
                break
            yx = max(yx, yk) if rising_input else min(yx, yk)
            if abs(yx - yk) > band:
                if has_mirror and rising_input:
                    turn_up = yx + 2.0 * m1
                elif has_mirror:
                    turn_down = yx - 2.0 * m1
                ya, za = yx, yx + K
                sigma, f = -sigma, 2.0
                K += sigma * 2.0 * D
                yx = yk
            z.append(yk + K)
            break
    return np.array(z), np.array([phase, sigma, f, ya, za, K, yx, turn_up, turn_down])


def plan_turns(y, *, mirror_depth: float, band: float = 0.0) -> np.ndarray:
    """Where the input has to turn, per sample, for a desired play-output trajectory ``y``.

    After an input turn ``y`` keeps moving by the mirror depth ``2 |phi(x1)|`` (the mirror
    segment), so a swing of ``y`` that ends at an extreme ``Y`` needs the input to turn when
    ``y`` reaches ``Y -+ mirror_depth``. Extremes are found with the dead band ``band``; the
    last swing, which does not end inside ``y``, gets ``+-inf`` (no turn). ``y``
    starts from the de-energised state: a first dip no deeper than ``phi(x1)`` is the loading
    curve's own minimum (Fig. 16), not a turn.

    Raises
    ------
    IllConditionedError
        When a swing is smaller than the mirror depth (a minor loop inside the turn region): no
        input turn of the model produces it, and the mapping does not apply.
    """
    y = as_signal(y)
    out = np.full(y.size, np.nan)
    if y.size == 0:
        return out
    start, ext, direction = 0, 0, 0.0
    prev_extreme = y[0]
    for k in range(1, y.size):
        if direction == 0.0:
            if abs(y[k] - y[0]) > band:
                direction = 1.0 if y[k] > y[0] else -1.0
                ext = k
            continue
        if direction * (y[k] - y[ext]) > 0:
            ext = k
        elif direction * (y[ext] - y[k]) > band:
            swing = direction * (y[ext] - prev_extreme)
            if start == 0 and direction < 0 and swing <= mirror_depth / 2 + band:
                start, prev_extreme, direction = ext + 1, y[ext], 1.0
                ext = k
                continue
            if swing < mirror_depth - band:
                raise IllConditionedError(
                    f"the desired trajectory has a swing of {swing:.4g} (ending at sample {ext}) smaller "
                    f"than the mirror depth 2|phi(x1)| = {mirror_depth:.4g}: no input turn of the model "
                    "produces it, so the mapping does not apply; use the exact inverse"
                )
            out[start : ext + 1] = y[ext] - direction * mirror_depth
            start, prev_extreme, direction = ext + 1, y[ext], -direction
            ext = k
    if direction != 0.0:
        out[start:] = direction * np.inf  # the last swing does not turn within the trajectory
    return out


# --------------------------------------------------------------------------------------------
# The controller


@dataclass(frozen=True, eq=False)
class SingularityFreePI(DelayCreep):
    """Feedforward controller through the singularity-free domain (chapter section 6.2, Fig. 19).

    ``desired output -> S^{-1} -> y -> z (Table 3) -> Gamma2^{-1} (eq. 13) -> x``. The saturation
    is a static monotone map, so it is inverted first, on the desired output, to give the desired
    play output ``y`` (the chapter: "the inverse of the saturation operator can be applied"); the
    map and ``Gamma2^{-1}`` then act on the play part only.

    Parameters
    ----------
    model : ModifiedPI
        The forward model, with slopes falling, then possibly flat, then rising (the chapter's
        ill-conditioned case; a well-conditioned model gives the identity map and eq. 13). Its
        play states must start de-energised (``y0 = 0``).
    x_max : float
        The loop's input maximum ``x3`` (eq. 22), in the model's input units.
    x_min : float, optional
        The loop's input minimum (the chapter's ``x6 = 0``); default the model's ``x_offset``,
        where the de-energised actuator starts.
    c : float, optional
        The transformed slope on flat intervals (eq. 23), > 0; default the smallest nonzero
        ``|W_hi|``. Any positive value gives the same controlled output; it sets how fast the
        input crosses a flat interval in the transformed model.
    delay : float, optional
        Loop delay in seconds, compensated by advancing the command causally
        (:func:`pihyst.model.predict_ahead` on the output of ``Gamma2^{-1}``); default the
        model's ``delay``. The state then ends with the predictor's two previous commands
        ``(x(k-2), x(k-1))`` (both NaN before the first sample).

    Notes
    -----
    The chapter's map belongs to one loop between ``x_min`` and ``x_max``. Here the branch
    constants are re-derived at every turn from the branch's anchor (the Masing rule) and the
    turn points are learned from the previous loop's extremes, so after the first loop any
    periodic trajectory is followed exactly, offset or not, with its turns between samples or
    not; ``x_min`` and ``x_max`` only set the first loop. A turn of ``y`` inside a direct
    segment (the input should have turned earlier) re-anchors there, the input crossing the
    mirror and flat parts at once. A changing amplitude breaks the learned turns (use
    ``plan=True`` when the whole trajectory is known), and swings smaller than the mirror depth
    break the mapping itself: use :class:`pihyst.ill_conditioned.ExactInverse`.

    Examples
    --------
    The chapter's example (section 6.1 and Fig. 22): the controller's input drives the model
    along the desired loop.

    >>> m = ModifiedPI(r=[0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2])
    >>> x = np.concatenate([np.linspace(0, 10, 101), np.linspace(10, 0, 101)[1:]] * 2)
    >>> sf = SingularityFreePI(m, x_max=10.0)
    >>> float(np.max(np.abs(m(sf(m(x))) - m(x)))) < 1e-12
    True
    """

    model: ModifiedPI
    x_max: float
    x_min: float | None = None
    c: float | None = None
    # None: the model's delay. __post_init__ sets the float that DelayCreep's ``delay`` promises.
    delay: float | None = None  # type: ignore[assignment]

    kind: ClassVar[str] = "singularity-free-pi"

    def __post_init__(self) -> None:
        m = self.model
        if not isinstance(m, ModifiedPI):
            raise ModelValidationError(
                f"`model` must be a ModifiedPI (the forward model); got {type(m).__name__}"
            )
        if m.creep is not None:
            raise ModelValidationError(
                "the singularity-free mapping has no creep operators and this model has creep: "
                "identify the model without creep (`pihyst fit --no-creep`) or use the exact "
                "inverse (`pihyst invert`), which keeps the creep"
            )
        object.__setattr__(self, "delay", m.delay if self.delay is None else check_delay(self.delay, m.dt))
        cond = diagnose(m)
        if not cond.mapping_applicable:
            raise IllConditionedError(
                "the singularity-free mapping cannot be built for this model: " + cond.explanation,
                part="saturation" if cond.saturation_nonpositive else "play",
                indices=cond.negative + cond.zero,
                slopes=m.slopes[list(cond.negative + cond.zero)],
            )
        if np.any(m.y0 != 0):
            raise ModelValidationError(
                "the singularity-free mapping starts from the de-energised state: `y0` must be all "
                f"zero; got {m.y0.tolist()}"
            )
        W = m.slopes
        c = float(np.min(np.abs(W[np.abs(W) > ZERO_RTOL * np.max(np.abs(W))]))) if self.c is None else self.c
        check_c(c)
        object.__setattr__(self, "c", float(c))
        for name in ("x_max", "x_min"):
            v = getattr(self, name)
            if v is not None:
                number(name, v)
        x_min = m.x_offset if self.x_min is None else float(self.x_min)
        object.__setattr__(self, "x_min", float(x_min))
        object.__setattr__(self, "x_max", float(self.x_max))
        u_hi = self.x_max - m.x_offset
        u_lo = self.x_min - m.x_offset
        if not u_hi > 0:
            raise ModelValidationError(
                f"`x_max` = {self.x_max:g} must lie above the de-energised input x_offset = {m.x_offset:g}"
            )
        if not (-u_hi <= u_lo < u_hi):
            raise ModelValidationError(
                f"`x_min` = {self.x_min:g} must lie below `x_max` = {self.x_max:g} and at most "
                f"{u_hi:g} below x_offset = {m.x_offset:g} (the loop then follows the Masing rule)"
            )
        neg, zero, pos = classify(W)
        first_pos = int(np.argmax(pos))
        first_flat = int(np.argmax(zero[:first_pos])) if zero[:first_pos].any() else first_pos
        x1, x2 = float(m.r[first_flat]), float(m.r[first_pos])
        has_mirror = bool(first_pos > 0 and neg.any())
        if has_mirror and not (u_hi - u_lo > 2 * x2 and u_hi > x2):
            raise ModelValidationError(
                f"the loop [{self.x_min:g}, {self.x_max:g}] is too small for the mapping: its input "
                f"span must exceed 2 x2 = {2 * x2:g} (and x_max - x_offset must exceed x2 = {x2:g}) so "
                "that every half of the loop reaches the rising part of the loading curve"
            )
        W2 = transformed_slopes(W, self.c)
        w2 = np.diff(W2, prepend=0.0)
        gamma2 = ModifiedPI(
            r=m.r, w=w2, dt=m.dt, x_offset=m.x_offset,
            input_unit=m.input_unit, output_unit=m.output_unit,
        )
        phi = lambda u: float(loading_curve(u, m.r, m.w))  # noqa: E731
        phi2 = lambda u: float(loading_curve(u, m.r, w2))  # noqa: E731
        m1 = phi(x1)
        D = phi2(x2) - phi(x2)
        T1 = phi(u_hi)
        H = 2.0 * phi((u_hi - u_lo) / 2.0)
        span = max(abs(T1), abs(m1), abs(T1 - H), abs(T1 - 2 * m1), 1e-300)
        dp, wsp = invert_saturation(m.d, m.ws)
        for name, v in (
            ("_gamma2", gamma2), ("_inverse2", gamma2.inverse()), ("_x12", (x1, x2)),
            ("_consts", (m1, D, has_mirror, 1e-9 * span)), ("_first_turns", (T1, T1 - H)),
            ("_sat_inverse", (np.ascontiguousarray(dp, dtype=float), np.ascontiguousarray(wsp, dtype=float))),
        ):
            object.__setattr__(self, name, v)
        self._setup_delay_creep(_STATE_SIZE + m.n_play, inverse=True)

    # -- parameters ---------------------------------------------------------------------------
    @property
    def transformed(self) -> ModifiedPI:
        """``Gamma2 = PI(r, w2)``: the play part with the transformed weights (eq. 23), no saturation."""
        return self._gamma2

    @property
    def transformed_inverse(self):
        """``Gamma2^{-1}`` by eq. 13 (exact: every transformed slope is positive)."""
        return self._inverse2

    @property
    def slopes(self) -> np.ndarray:
        """The forward model's cumulative play slopes ``W_hi``."""
        return self.model.slopes

    @property
    def transformed_slopes(self) -> np.ndarray:
        """The transformed slopes ``W2_i`` (eq. 23)."""
        return self._gamma2.slopes

    @property
    def offset(self) -> float:
        """``D = b2 - a2``: the constant of the direct segments (``z = y +- D``)."""
        return self._consts[1]

    @property
    def mapping_constants(self) -> tuple[float, float, bool, float]:
        """``(m1, D, has_mirror, band)`` of the z-y map (Table 3 and 4, eq. 33).

        ``m1 = phi(x1)``, the loading curve's minimum; ``D = phi2(x2) - phi(x2)`` (:attr:`offset`);
        ``has_mirror``: the loop has mirror segments (a negative first slope); ``band``: the dead
        band of the direction flag C and the tolerance of the threshold tests.
        """
        return self._consts

    @property
    def saturation_inverse(self) -> tuple[np.ndarray, np.ndarray]:
        """``(d', w_s')`` of the saturation inverse (eq. 13) applied to the desired output first."""
        return self._sat_inverse

    @property
    def breakpoints(self) -> Breakpoints:
        """``x0..x8`` (eq. 22) with ``a_i`` and ``b_i`` from the corner sequence (chapter Fig. 20)."""
        x1, x2 = self._x12
        u3 = self.x_max - self.model.x_offset
        u6 = self.x_min - self.model.x_offset
        u = np.array([0.0, x1, x2, u3, u3 - 2 * x1, u3 - 2 * x2, u6, u6 + 2 * x1, u6 + 2 * x2])
        x = u + self.model.x_offset
        return Breakpoints(x=x, a=play_part(self.model)(x), b=self._gamma2(x))

    # -- running ------------------------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        """Before the first sample: map state, ``Gamma2^{-1}``'s play states, predictor history."""
        _, D, has_mirror, _ = self._consts
        st = np.zeros(_STATE_SIZE)
        st[0] = _MIRROR if has_mirror else _DIRECT
        st[1] = 1.0
        st[2] = 1.0
        st[5] = 0.0 if has_mirror else D
        st[7:9] = self._first_turns
        # then the predictor's x(k-2), x(k-1): none yet
        return np.concatenate([st, self._inverse2.initial_state(), self._tail_initial()])

    def _split(self, state) -> tuple[np.ndarray, np.ndarray]:
        s = self._split3(state)[0]
        return s[:_STATE_SIZE].copy(), s[_STATE_SIZE : _STATE_SIZE + self.model.n_play].copy()

    def _split3(self, state) -> tuple[np.ndarray, np.ndarray]:
        if state is None:
            state = self.initial_state()
        s = np.array(state, dtype=float).reshape(-1)
        if s.size != self._layout.size:
            raise ModelValidationError(
                f"`state` must have {self._layout.size} values (from initial_state() or run()); got {s.size}"
            )
        self._check_tail(s)
        return s, s[self._layout.predictor_slice].copy()  # the predictor's (x(k-2), x(k-1))

    def desired_play_output(self, desired) -> np.ndarray:
        """``y = S^{-1}[desired - z_offset]``: the play output that gives the desired output (eq. 13)."""
        return saturation(as_signal(desired) - self.model.z_offset, *self._sat_inverse)

    def transform(self, y, state=None, *, plan: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """The z-y map (Table 3) of a play-output trajectory ``y``; returns ``(z, state)``.

        ``plan=True`` takes the input turns from the whole trajectory (:func:`plan_turns`)
        instead of learning them from the previous loop.
        """
        st, s2 = self._split(state)
        y = as_signal(y)
        z = np.empty_like(y)
        _map_kernel(y, self._turns(y, plan), *self._consts, st, z)
        return z, np.concatenate([st, s2, self._split3(state)[1]])

    def run(self, desired, state=None, *, plan: bool = False,
            advance: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Controller input ``x`` for a desired output trajectory; returns ``(x, state)``.

        Running in chunks, passing each returned state on, equals one call on the whole signal.
        ``plan=True`` (a feedforward controller that knows the whole desired trajectory) takes
        the input turns from the trajectory's own extremes, :func:`plan_turns`: the mapping then
        holds for any sequence of swings larger than the mirror depth ``2 |phi(x1)|``, whatever
        their amplitudes. With a ``delay`` the command is advanced by it (causal second-order
        prediction of the command, :func:`pihyst.model.predict_ahead`, which the delay commutes
        with): advancing the desired output instead would move ``y`` past the turns the map
        detects (docs/delay-and-creep.md); ``advance=False`` skips that.
        """
        st, s2 = self._split(state)
        y = self.desired_play_output(desired)
        z = np.empty_like(y)
        _map_kernel(y, self._turns(y, plan), *self._consts, st, z)
        x, s2 = self._inverse2.run(z, s2)
        if not self.delay > 0:
            return x, np.concatenate([st, s2])
        tail = self._split3(state)[1]
        x = advance_predictor(x, tail, self.delay, self.dt, advance)
        return x, np.concatenate([st, s2, tail])

    def __call__(self, desired, *, plan: bool = False, advance: bool = True) -> np.ndarray:
        """Controller input for a whole desired trajectory, from the initial state."""
        return self.run(desired, plan=plan, advance=advance)[0]

    @property
    def mirror_depth(self) -> float:
        """``2 |phi(x1)|``: how far y keeps moving after the input turns (0 without a negative slope)."""
        return -2.0 * self._consts[0]

    def _turns(self, y: np.ndarray, plan: bool) -> np.ndarray:
        if not plan:
            return np.full(y.size, np.nan)
        m1, _, has_mirror, band = self._consts
        return plan_turns(y, mirror_depth=-2.0 * m1, band=band) if has_mirror else np.full(y.size, np.nan)

    @property
    def dt(self) -> float:  # read by the model-file codec and the C export, like the units
        return self.model.dt

    @property
    def creep(self) -> None:
        """None: the mapping has no creep operators (a model with creep is refused)."""
        return None

    @property
    def input_unit(self) -> str:
        """Unit of the controller's input, the desired output."""
        return self.model.output_unit

    @property
    def output_unit(self) -> str:
        """Unit of the controller's output, the actuator input."""
        return self.model.input_unit


def singularity_free_from_rest(model, *, x_min: float, x_max: float,
                               c: float | None = None) -> SingularityFreePI:
    """The singularity-free controller of ``model`` for the loop between ``x_min`` and ``x_max``,
    started from the de-energised state (``y0 = 0``, the chapter's start of eq. 22) whatever the
    model's own initial state.

    The workbench builds its inverse comparison and its singularity-free export with this.
    """
    return SingularityFreePI(model.replace(y0=np.zeros(model.n_play)), x_max=x_max, x_min=x_min, c=c)
