"""Exact per-sample inverse of a modified PI model for any weights (beyond the chapter).

At each sample the play states ``s_j`` are known, so the play output as a function of the new
input ``u`` is the piecewise-linear ``y(u) = sum_j w_j clamp(s_j, u - r_j, u + r_j)`` (eq. 1-4),
with breakpoints at ``s_j + r_j`` (operator j starts moving up) and ``s_j - r_j`` (down). The
inverse solves ``y(u) = y_d`` for the desired play output, which works whatever the signs of the
slopes ``W_hi``, and so also for non-periodic trajectories and minor loops, where the
transformation's fixed breakpoints (:mod:`pihyst.ill_conditioned`) do not apply.

With a slope ``<= 0`` the root is not unique. The rule that keeps the input continuous (docs/mathematics.md,
section 6): walk from the last input in the last input direction and take the first root; reverse
only when no root lies inside the input bounds ``[x_min, x_max]``; stay when the desired output
equals the present one. Tangent roots (the desired output equal to a local extremum of ``y(u)``)
and the stay decision use a small tolerance ``rtol``, else rounding sends the input to a distant
branch. When no input inside the bounds reaches the desired output, the input goes where the
output is nearest to it.

The saturation (eq. 8) is static; when it is increasing (every ``W_si > 0``) it is inverted
first, on the desired output, by eq. 13. A saturation that is not increasing has no inverse
(several play outputs give the same output), and :class:`ExactInverse` refuses it with an
:class:`~pihyst.errors.IllConditionedError`.

It inverts the hysteresis (plays and saturation) only. A model's loop delay commutes with it
and is not compensated here: the model driven by the result reaches the target ``delay`` late,
as the other inverses do with ``advance=False`` (advance the target first,
:func:`pihyst.model.predict_ahead`, to compensate it). Creep operators make the play output
depend on the input's past beyond the play states, and are refused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jit import njit  # numba's, with a record of what is compiled
from ..errors import IllConditionedError, ModelValidationError
from ..model._kernels import _saturation
from ..model._modified import ModifiedPI, invert_saturation
from ..validate import signal as as_signal

__all__ = ["ExactInverse", "ExactInverseResult", "exact_inverse_reference"]


@njit(cache=True, fastmath=False)
def _walk(yd, y0, u0, d, r, w, s, lo, hi, tol):
    """First root of ``y(u0 + d t) = yd`` for travel ``t >= 0`` inside the bounds.

    Operator j starts moving after the travel ``s_j + r_j - u0`` (up) or ``u0 - s_j + r_j``
    (down); for states left by an input history (``|s_j - s_i| <= r_j - r_i``) these are
    sorted in j, so the walk visits them in order. Returns ``(found, t, best_err, best_t)``:
    the root, else the travel of the point whose output is nearest ``yd`` (``best_t < 0`` when
    no travel is admissible).
    """
    n = r.shape[0]
    if d > 0.0:
        tl = lo - u0
        th = hi - u0
    else:
        tl = u0 - hi
        th = u0 - lo
    if tl < 0.0:
        tl = 0.0
    best_err = np.inf
    best_t = -1.0
    if th < tl:
        return False, 0.0, best_err, best_t
    ta = 0.0
    ya = y0
    g = 0.0
    j = 0
    tb = np.inf
    while True:
        tb = np.inf
        while j < n:
            b = s[j] + r[j] - u0 if d > 0.0 else u0 - s[j] + r[j]
            if b > ta:
                tb = b
                break
            g += d * w[j]
            j += 1
        sa = ta if ta > tl else tl
        sb = tb if tb < th else th
        if sb >= sa:
            ysa = ya + g * (sa - ta)
            ea = abs(yd - ysa)
            if ea <= tol:
                return True, sa, ea, sa
            if ea < best_err - tol:
                best_err = ea
                best_t = sa
            if sb == np.inf:
                if g != 0.0 and (yd - ysa) * g > 0.0:
                    return True, sa + (yd - ysa) / g, 0.0, sa
            else:
                ysb = ya + g * (sb - ta)
                if (yd - ysa) * (yd - ysb) < 0.0:
                    t = sa + (yd - ysa) / g
                    if t < sa:
                        t = sa
                    if t > sb:
                        t = sb
                    return True, t, 0.0, t
                eb = abs(yd - ysb)
                if eb <= tol:
                    return True, sb, eb, sb
                if eb < best_err - tol:
                    best_err = eb
                    best_t = sb
        if tb >= th:
            break
        ya = ya + g * (tb - ta)
        ta = tb
    return False, 0.0, best_err, best_t


@njit(cache=True, fastmath=False)
def exact_inverse_kernel(target, r, w, s, dp, wsp, d, ws, lo, hi, rtol, x_off, z_off, st, out_x, out_z):
    """Per-sample exact inverse; ``s`` (play states) and ``st = [u, direction]`` updated in place.

    ``dp, wsp`` are the saturation's inverse parameters (eq. 13), ``d, ws`` the forward ones
    (for the achieved output ``out_z``); ``lo, hi`` bound the play input ``u = x - x_off``.
    """
    n = r.shape[0]
    u0 = st[0]
    dirn = st[1]
    for k in range(target.shape[0]):
        yd = _saturation(target[k] - z_off, dp, wsp)
        y0 = 0.0
        mag = 0.0
        for j in range(n):
            y0 += w[j] * s[j]
            mag += abs(w[j]) * (r[j] + abs(u0))
        tol = rtol * (abs(yd) + abs(y0) + mag)
        u = u0
        if abs(yd - y0) > tol:
            f1, t1, e1, b1 = _walk(yd, y0, u0, dirn, r, w, s, lo, hi, tol)
            if f1:
                u = u0 + dirn * t1
            else:
                f2, t2, e2, b2 = _walk(yd, y0, u0, -dirn, r, w, s, lo, hi, tol)
                if f2:
                    u = u0 - dirn * t2
                elif b2 >= 0.0 and (b1 < 0.0 or e2 < e1 - tol):
                    u = u0 - dirn * b2
                elif b1 >= 0.0:
                    u = u0 + dirn * b1
        if u > u0:
            dirn = 1.0
        elif u < u0:
            dirn = -1.0
        y = 0.0
        for j in range(n):
            v = s[j]
            if v > u + r[j]:
                v = u + r[j]
            if v < u - r[j]:
                v = u - r[j]
            s[j] = v
            y += w[j] * v
        out_x[k] = u + x_off
        out_z[k] = _saturation(y, d, ws) + z_off
        u0 = u
    st[0] = u0
    st[1] = dirn


def _reference_walk(yd, y0, u0, d, r, w, s, lo, hi, tol):
    tl, th = (lo - u0, hi - u0) if d > 0 else (u0 - hi, u0 - lo)
    tl = max(tl, 0.0)
    if th < tl:
        return None, (math.inf, -1.0)
    edge = s + r - u0 if d > 0 else u0 - s + r
    inner = {float(t) for t in np.maximum(edge, 0.0) if tl < t < th}
    ts = sorted(inner | {tl} | ({th} if np.isfinite(th) else set()))

    def y_at(t):
        u = u0 + d * t
        return float(w @ np.maximum(u - r, np.minimum(u + r, s)))

    ys = [y_at(t) for t in ts]
    best = (math.inf, -1.0)
    for i, (t, y) in enumerate(zip(ts, ys, strict=True)):
        if abs(yd - y) <= tol:
            return t, best
        if abs(yd - y) < best[0] - tol:
            best = (abs(yd - y), t)
        if i + 1 < len(ts) and (yd - y) * (yd - ys[i + 1]) < 0:
            return t + (yd - y) * (ts[i + 1] - t) / (ys[i + 1] - y), best
    if not np.isfinite(th):
        slope = d * float(np.sum(w))  # every operator moves beyond the last breakpoint
        if slope != 0 and (yd - ys[-1]) * slope > 0:
            return ts[-1] + (yd - ys[-1]) / slope, best
    return None, best


def exact_inverse_reference(target, model: ModifiedPI, *, x_min=-math.inf, x_max=math.inf, rtol=1e-12):
    """Plain-Python loop of the exact inverse (the reference for tests and benchmarks).

    It evaluates ``y(u)`` directly at every breakpoint instead of accumulating slopes.
    Returns ``(x, achieved_output)`` from the initial state.
    """
    r, w = model.r, model.w
    s = np.array(model.y0, dtype=float)
    dp, wsp = invert_saturation(model.d, model.ws)
    lo, hi = x_min - model.x_offset, x_max - model.x_offset
    u0, dirn = float(s[0]), 1.0
    xs, zs = [], []
    for zk in np.asarray(target, dtype=float):
        v = zk - model.z_offset
        yd = float(wsp @ np.concatenate([[v], np.maximum(v - dp[1:], 0.0)]))
        y0 = float(w @ s)
        tol = rtol * (abs(yd) + abs(y0) + float(np.abs(w) @ (r + abs(u0))))
        u = u0
        if abs(yd - y0) > tol:
            t1, (e1, b1) = _reference_walk(yd, y0, u0, dirn, r, w, s, lo, hi, tol)
            if t1 is not None:
                u = u0 + dirn * t1
            else:
                t2, (e2, b2) = _reference_walk(yd, y0, u0, -dirn, r, w, s, lo, hi, tol)
                if t2 is not None:
                    u = u0 - dirn * t2
                elif b2 >= 0 and (b1 < 0 or e2 < e1 - tol):
                    u = u0 - dirn * b2
                elif b1 >= 0:
                    u = u0 + dirn * b1
        dirn = 1.0 if u > u0 else (-1.0 if u < u0 else dirn)
        s = np.maximum(u - r, np.minimum(u + r, s))
        y = float(w @ s)
        xs.append(u + model.x_offset)
        zs.append(float(model.ws @ np.concatenate([[y], np.maximum(y - model.d[1:], 0.0)])) + model.z_offset)
        u0 = u
    return np.array(xs), np.array(zs)


def _check_history(s: np.ndarray, r: np.ndarray, what: str) -> None:
    """Play states some input history can leave: ``|s_j - s_i| <= r_j - r_i`` (sorted breakpoints)."""
    slack = 1e-12 * (1.0 + float(np.max(np.abs(s))) + float(r[-1]))
    if np.any(np.abs(np.diff(s)) > np.diff(r) + slack):
        raise ModelValidationError(
            f"{what} cannot be left by any input history (each step must satisfy "
            f"|s_(j+1) - s_j| <= r_(j+1) - r_j); got {s.tolist()} for r = {r.tolist()}"
        )


@dataclass(frozen=True)
class ExactInverseResult:
    """What :meth:`ExactInverse.solve` returns.

    ``x`` the inputs, ``output`` the model output they produce (equal to the target wherever
    it is reachable), ``error = output - target``, ``state`` to continue from.
    """

    x: np.ndarray
    output: np.ndarray
    error: np.ndarray
    state: np.ndarray

    @property
    def max_error(self) -> float:
        """Largest ``|output - target|``."""
        return float(np.max(np.abs(self.error))) if self.error.size else 0.0


@dataclass(frozen=True, eq=False)
class ExactInverse:
    """Exact inverse of a :class:`~pihyst.ModifiedPI` for any play weights (see module notes).

    Parameters
    ----------
    model : ModifiedPI
        The forward model; its saturation must be increasing.
    x_min, x_max : float
        Input bounds (the model's input units; may be infinite). The chapter's periodic triangle
        between 0 and ``x3`` is recovered exactly with the bounds ``[0, x3]``: the input then
        reverses at the bounds, where the loop turns.
    rtol : float
        Relative tolerance of the stay and tangent-root decisions.

    Examples
    --------
    >>> m = ModifiedPI(r=[0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2])
    >>> x = np.concatenate([np.linspace(0, 10, 101), np.linspace(10, 0, 101)[1:]] * 2)
    >>> inv = ExactInverse(m, x_min=0.0, x_max=10.0)
    >>> float(np.max(np.abs(inv(m(x)) - x))) < 1e-9
    True
    """

    model: ModifiedPI
    x_min: float = -math.inf
    x_max: float = math.inf
    rtol: float = 1e-12

    def __post_init__(self) -> None:
        m = self.model
        if not isinstance(m, ModifiedPI):
            raise ModelValidationError(
                f"`model` must be a ModifiedPI (the forward model); got {type(m).__name__}"
            )
        for name in ("x_min", "x_max", "rtol"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or v != v:
                raise ModelValidationError(f"`{name}` must be a number; got {v!r}")
            object.__setattr__(self, name, float(v))
        if not self.x_min < self.x_max:
            raise ModelValidationError(
                f"`x_min` must lie below `x_max`; got {self.x_min:g} and {self.x_max:g}"
            )
        if not (math.isfinite(self.rtol) and 0 <= self.rtol < 1e-3):
            raise ModelValidationError(f"`rtol` must be a small number >= 0 (below 1e-3); got {self.rtol!r}")
        Ws = m.saturation_slopes
        if np.any(Ws <= 0):
            bad = np.flatnonzero(Ws <= 0)
            raise IllConditionedError(
                "the saturation is not increasing (slopes "
                + ", ".join(f"W_s{i} = {Ws[i]:.4g} from y = {m.d[i]:g}" for i in bad)
                + "): one output then comes from several play outputs and the exact inverse cannot "
                "choose; refit with a monotone saturation (fit mode='invertible' or n_deadzone=1)",
                part="saturation",
                indices=bad,
                slopes=Ws[bad],
            )
        if m.creep is not None:
            raise ModelValidationError(
                f"the exact inverse covers the play and saturation parts; this model also has "
                f"{m.creep.size} creep operator(s): use model.inverse(), which solves them exactly "
                "per sample, or a model without creep"
            )
        _check_history(m.y0, m.r, "the initial play states `y0`")
        dp, wsp = invert_saturation(m.d, m.ws)
        object.__setattr__(self, "_sat_inverse", (np.ascontiguousarray(dp), np.ascontiguousarray(wsp)))

    def initial_state(self) -> np.ndarray:
        """Play states, then the last play input ``u = x - x_offset`` and direction (+1).

        The last play input is ``y0_0``, the state of the operator with ``r_0 = 0`` (0 for the
        de-energised actuator, the input ``x_offset``).
        """
        y0 = np.array(self.model.y0, dtype=float)  # the play states (no delay history)
        return np.concatenate([y0, [y0[0], 1.0]])

    def _state(self, state) -> np.ndarray:
        if state is None:
            return self.initial_state()
        s = np.array(state, dtype=float).reshape(-1)
        n = self.model.n_play
        if s.size != n + 2 or not np.all(np.isfinite(s)) or abs(s[n + 1]) != 1.0:
            raise ModelValidationError(
                f"`state` must be {n + 2} finite values (from initial_state() or run())"
            )
        _check_history(np.r_[s[n], s[:n]], np.r_[0.0, self.model.r], "`state`")
        return s

    def solve(self, target, state=None) -> ExactInverseResult:
        """Inputs for a desired output trajectory, with the output they produce."""
        z = as_signal(target)
        st = self._state(state)
        n = self.model.n_play
        s, pos = st[:n].copy(), st[n:].copy()
        x = np.empty_like(z)
        out = np.empty_like(z)
        m = self.model
        exact_inverse_kernel(
            z, m.r, m.w, s, *self._sat_inverse, m.d, m.ws,
            self.x_min - m.x_offset, self.x_max - m.x_offset, self.rtol, m.x_offset, m.z_offset,
            pos, x, out,
        )
        return ExactInverseResult(x=x, output=out, error=out - z, state=np.concatenate([s, pos]))

    def run(self, target, state=None) -> tuple[np.ndarray, np.ndarray]:
        """``(x, state)`` for a desired output trajectory; chunked runs equal one whole run."""
        res = self.solve(target, state)
        return res.x, res.state

    def __call__(self, target) -> np.ndarray:
        """Inputs for a whole desired output trajectory, from the initial state."""
        return self.solve(target).x
