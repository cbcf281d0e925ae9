"""Running a model with a loop delay and creep operators (docs/delay-and-creep.md).

Shared by :mod:`pihyst.model` and :mod:`pihyst.rate`: the layout of the flat run state
(base state, creep states, delay history, predictor history) and the run that applies the delay
line (forward models) or the causal predictor (inverses) around the compiled kernels. A model
with ``delay = 0`` and no creep never comes here: it runs its plain kernel, bit for bit as
before these parameters existed.
"""

from __future__ import annotations

import numpy as np

from ..errors import ModelValidationError
from ..validate import signal as as_signal
from ._delay import PREDICTOR_HISTORY, delayed, history_length, predict_ahead, predictor_history


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _setup_delay_creep(m) -> None:
    """Cache the state layout and creep constants on a freshly validated model ``m``."""
    creep = m.creep
    nb = m.r.size + m._extra_base
    nc = 0 if creep is None else creep.size
    nh = 0 if m._is_inverse else history_length(m.delay, m.dt)
    npred = PREDICTOR_HISTORY if (m._is_inverse and m.delay > 0) else 0
    for name, v in (
        ("_plain", m.delay == 0.0 and creep is None), ("_n_base", nb), ("_n_creep", nc),
        ("_n_hist", nh), ("_n_pred", npred), ("_n_tail", nc + nh + npred),
        ("_creep_a", _frozen(creep.poles(m.dt) if creep is not None else [])),
        ("_creep_w", _frozen(creep.w if creep is not None else [])),
    ):
        object.__setattr__(m, name, v)


def _check_tail(m, s: np.ndarray) -> None:
    """Validate the creep, delay-history and predictor parts of a full state vector."""
    i = m._n_base
    cs = s[i : i + m._n_creep]
    if not np.all(np.isfinite(cs)):
        raise ModelValidationError(f"the creep states in `state` must be finite; got {cs.tolist()}")
    i += m._n_creep
    hist = s[i : i + m._n_hist]
    if hist.size and not (np.all(np.isnan(hist)) or np.all(np.isfinite(hist))):
        raise ModelValidationError(
            f"the delay history in `state` must be all finite (or all NaN before the first sample); "
            f"got {hist.tolist()}"
        )
    i += m._n_hist
    check_predictor_history(s[i : i + m._n_pred])


def check_predictor_history(h: np.ndarray) -> None:
    """Refuse a predictor history (``[z(k-2), z(k-1)]``) that is neither all finite nor all NaN."""
    if h.size and not (np.all(np.isnan(h)) or np.all(np.isfinite(h))):
        raise ModelValidationError(
            f"the predictor's two previous samples in `state` must be finite (or both NaN before the "
            f"first sample); got {h.tolist()}"
        )


def advance_predictor(x: np.ndarray, h: np.ndarray, delay: float, dt: float, advance: bool) -> np.ndarray:
    """``x`` advanced by :func:`pihyst.model.predict_ahead` from the history ``h`` (a state view:
    NaN before the first sample), which is then updated in place to the last two samples."""
    prev = None if np.isnan(h[0]) else h.copy()
    out = predict_ahead(x, delay, dt, prev) if advance else x
    if x.size:
        h[:] = predictor_history(x, prev)
    return out


def _as_checked(x, checked: bool) -> np.ndarray:
    """``x`` itself when ``checked`` and it is a contiguous 1-D float64 array, else validated."""
    if (
        checked
        and isinstance(x, np.ndarray)
        and x.dtype == np.float64
        and x.ndim == 1
        and x.flags.c_contiguous
    ):
        return x
    return as_signal(x)


def _out_array(out, n: int) -> np.ndarray:
    """A new output array, or ``out`` checked to be a writeable contiguous float64 array of ``n``."""
    if out is None:
        return np.empty(n)
    if not (
        isinstance(out, np.ndarray)
        and out.dtype == np.float64
        and out.shape == (n,)
        and out.flags.c_contiguous
        and out.flags.writeable
    ):
        shape = getattr(out, "shape", None)
        dtype = getattr(out, "dtype", type(out).__name__)
        raise ModelValidationError(
            f"`out` must be a writeable contiguous float64 array of shape ({n},); got shape {shape}, "
            f"dtype {dtype}"
        )
    return out


def _shifted_input(m, x: np.ndarray, s: np.ndarray, advance: bool) -> np.ndarray:
    """The kernel's input: ``x`` delayed (forward) or advanced (inverse); updates ``s``'s tail."""
    i = m._n_base + m._n_creep
    if m._n_hist:
        h = m._n_hist
        hist = s[i : i + h]
        started = not np.isnan(hist[0])
        xin = delayed(x, m.delay, m.dt, hist if started else None)
        if x.size:
            past = hist if started else np.full(h, x[0])
            s[i : i + h] = np.concatenate([past, x])[-h:]
        return xin
    if m._n_pred:
        return advance_predictor(x, s[i : i + m._n_pred], m.delay, m.dt, advance)
    return x


def _run_delay_creep(m, x: np.ndarray, s: np.ndarray, out: np.ndarray, advance: bool = True) -> None:
    """Run ``m`` over ``x`` into ``out``, updating the full state ``s`` in place."""
    xin = _shifted_input(m, x, s, advance)
    base = s[: m._n_base]
    if m.creep is None:
        type(m)._run_kernel(xin, *m._kernel_args(base), out)
        return
    cs = s[m._n_base : m._n_base + m._n_creep]
    type(m)._creep_kernel(xin, *m._kernel_args(base), m._creep_a, m._creep_w, cs, out)
