"""The workbench's views: each a small function from a :class:`Snapshot` to a figure and a note.

Every number drawn comes from a ``pihyst`` call made here (the model run on the excitation,
its loading curve, its eq. 13 inverse, the simulated actuator, the experiments' results);
:mod:`app.figures` only draws the arrays. A view raises :class:`pihyst.PihystError` when its
input does not allow it (for example an inverse that does not exist); the worker shows the
message in place of the figure.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import plotly.graph_objects as go

import pihyst
from pihyst import recording, singular, teaching
from pihyst.actuator import ActuatorParams
from pihyst.alignment import align
from pihyst.experiments import Sine, Triangle, build_trajectory

from . import figures


@dataclass(frozen=True, eq=False)
class Snapshot:
    """What the views read: the current model and the session's settings (read-only)."""

    model: Any
    excitation: dict
    actuator: dict
    mapping_c: float
    data: dict | None = None
    fit: dict | None = None
    arrays: dict = field(default_factory=dict)
    rate_fit: dict | None = None
    tracking: dict | None = None

    @property
    def units(self) -> tuple[str, str]:
        return self.model.input_unit, self.model.output_unit


def excitation_signal(ex: dict):
    """The excitation as a ``pihyst.experiments`` signal, starting at its minimum ``offset``."""
    mean = ex["offset"] + 0.5 * ex["amplitude"]
    if ex["waveform"] == "triangle":
        return Triangle(2.0 * ex["amplitude"] * ex["frequency_hz"], pp_um=ex["amplitude"], mean_um=mean)
    return Sine(ex["frequency_hz"], pp_um=ex["amplitude"], mean_um=mean)


def sample_period(model, ex: dict) -> float:
    """The model's own sample period for rate-dependent models (the rate is |dx|/T, eq. 16);
    otherwise a fine grid of 400 samples per period, since the loop does not depend on it."""
    if getattr(model, "kind", "") == "rate-dependent-pi":
        return float(model.dt)
    return 1.0 / (400.0 * ex["frequency_hz"])


def excitation(model, ex: dict) -> tuple[np.ndarray, np.ndarray]:
    """Times and input samples of ``ex["cycles"]`` periods of the excitation, after a
    quarter-period raised-cosine ramp from 0 to its start (the de-energised actuator's rest,
    as in the experiments)."""
    dt = sample_period(model, ex)
    period = 1.0 / ex["frequency_hz"]
    x, _ = build_trajectory(excitation_signal(ex), duration_s=ex["cycles"] * period,
                            lead_in_s=0.0, ramp_s=0.25 * period, dt=dt)
    return np.arange(x.size) * dt, x


def run_model(model, x: np.ndarray) -> np.ndarray:
    """The model's output for the input ``x`` from its initial state."""
    return model(x)


def rate_independent(model, ex: dict) -> tuple[Any, str]:
    """A modified PI model for the views that need one: the model itself, or a rate-dependent
    model frozen at the excitation's peak input rate (``RateDependentPI.at_rate``)."""
    if isinstance(model, pihyst.ModifiedPI):
        return model, ""
    if hasattr(model, "at_rate"):
        v = float(np.max(model.input_rate(excitation(model, ex)[1])))
        return model.at_rate(v), (f"Rate-dependent model frozen at the excitation's peak rate "
                                  f"{v:.4g} {model.input_unit}/s. ")
    raise pihyst.PihystError(f"this view needs a modified PI model; this is {model.kind}")


def conditioning_text(model) -> tuple[bool, str]:
    """Whether eq. 13 is a true inverse for ``model`` and the explanation to show
    (:func:`pihyst.singular.diagnose` for a modified PI model)."""
    if isinstance(model, pihyst.ModifiedPI):
        d = singular.diagnose(model)
        return d.eq13_usable, d.explanation
    problems = model.conditioning_problems()
    if not problems:
        return True, "Every slope is positive: the eq. 13 inverse is exact."
    return False, "Ill-conditioned: " + "; ".join(problems) + "."


# -- views ------------------------------------------------------------------------------------


def loop_view(s: Snapshot) -> tuple[go.Figure, str]:
    """Hysteresis loop of the model on the excitation; measured data and residual when loaded."""
    _t, x = excitation(s.model, s.excitation)
    z = run_model(s.model, x)
    if s.data is None:
        note = (f"Model loop: a ramp from rest, then {s.excitation['cycles']} period(s) of a "
                f"{s.excitation['frequency_hz']:g} Hz {s.excitation['waveform']} of "
                f"{s.excitation['amplitude']:g} {s.units[0]} p-p.")
        return figures.loop(x, z, units=s.units), note
    dx, dz = s.arrays["x"], s.arrays["z"]
    xa, za = align(dx, dz, int(s.data.get("lag", 0)))
    fitted = run_model(s.model, xa)
    dt = float(s.data["dt"])
    fig = figures.loop(xa, za, units=s.units, data=(xa, za, fitted, np.arange(xa.size) * dt),
                       title=f"Hysteresis loop: model and {s.data.get('name', 'data')}")
    return fig, fit_note(s)


def fit_note(s: Snapshot) -> str:
    """Fit quality of the last fit (from :class:`pihyst.FitResult`.summary())."""
    if not s.fit:
        return "Data loaded; press **Fit** for the fit quality."
    f = s.fit
    u = s.units[1]
    text = (f"**Fit** ({f['mode']}, {f['n_play']} play + {f['n_deadzone']} dead-zone, lag "
            f"{f['lag_samples']}): rmse **{f['train_rmse']:.4g} {u}** "
            f"(**{f['train_rmse_pct']:.3f} %** of range), max {f['train_max_error']:.4g} {u} "
            f"({f['train_max_error_pct']:.2f} %)")
    if f.get("holdout_rmse") is not None:
        text += f"; hold-out rmse {f['holdout_rmse']:.4g} {u} ({f['holdout_rmse_pct']:.3f} %)"
    return text + ". Moving a slider changes the model, not these figures: fit again to score it."


def loading_view(s: Snapshot) -> tuple[go.Figure, str]:
    """Loading curve (eq. 5) with its slopes (eq. 6), non-positive ones highlighted."""
    m, frozen = rate_independent(s.model, s.excitation)
    r = np.asarray(m.r)
    top = max(float(r[-1]) * 1.25, float(np.ptp(excitation(m, s.excitation)[1])) * 0.5, 1e-9)
    u = np.linspace(0.0, top, 600)
    u = np.union1d(u, r)
    phi = m.loading_curve(u)
    slopes = np.asarray(m.slopes)
    ok, text = conditioning_text(m)
    fig = figures.loading(u, phi, r, slopes, ~(slopes > 0), units=s.units)
    return fig, frozen + ("" if ok else "**Conditioning warning.** ") + text


def inverse_view(s: Snapshot) -> tuple[go.Figure, str]:
    """The inverse (eq. 12-13) reflected across y = x, and the forward of the inverse."""
    m = s.model
    t, x = excitation(m, s.excitation)
    z = run_model(m, x)
    ok, text = conditioning_text(m)
    inv = m.inverse(force=not ok)
    ex = dict(s.excitation, amplitude=float(np.ptp(z)), offset=float(np.min(z)))
    zd = excitation_signal(ex)(t)
    x_inv = inv(zd)
    comp = run_model(m, x_inv)
    fig = figures.inverse(x, z, zd, x_inv, t, comp, units=s.units, forced=not ok)
    if ok:
        return fig, "The inverse is the reflection of the loop across y = x; " + text
    return fig, ("**Conditioning warning: eq. 13 fails.** The parameters it gives are not an "
                 "inverse (chapter Fig. 17): their curve is not the reflection across y = x, and "
                 "the forward of the 'inverse' misses the desired output. " + text)


def actuator_params(act: dict) -> ActuatorParams:
    """The simulated bench with the session's load and noise."""
    return ActuatorParams(load_kg=float(act["load_kg"]), noise_um=float(act["noise_um"]))


STACK_FREQUENCIES = (1.0, 5.0, 10.0, 15.0, 20.0)
STACK_PP_UM = 12.5


def rate_stack(s: Snapshot, cache: dict) -> list[tuple[float, np.ndarray, np.ndarray, np.ndarray]]:
    """Loops of the simulated actuator at several frequencies, with the model on each input.

    Returns ``(peak rate um/s, x, measured, model)`` per frequency, second period of each run
    (the first is the start-up from rest). The actuator runs are cached per settings.
    """
    key = (s.actuator["load_kg"], s.actuator["noise_um"])
    if key not in cache:
        cache.clear()
        params = actuator_params(s.actuator)
        cache[key] = [(f, recording.record(params, Sine(f, pp_um=STACK_PP_UM, mean_um=7.5), periods=2,
                                           frequency_hz=f, seed=1)) for f in STACK_FREQUENCIES]
    out = []
    for f, rec in cache[key]:
        half = rec.x.size // 2
        model = run_model(s.model, rec.x)[half:]
        out.append((recording.peak_rate_um_s(STACK_PP_UM, f), rec.x[half:], rec.z[half:], model))
    return out


def stack_top_rate() -> float:
    """Peak input rate of the stack's fastest loop, um/s."""
    return recording.peak_rate_um_s(STACK_PP_UM, STACK_FREQUENCIES[-1])


def record_excitation(actuator: dict, ex: dict) -> recording.Recording:
    """The session's excitation recorded on the simulated actuator with the session's load and
    noise (:func:`pihyst.recording.record_excitation`)."""
    return recording.record_excitation(actuator_params(actuator), excitation_signal(ex),
                                       cycles=int(ex["cycles"]), frequency_hz=ex["frequency_hz"], seed=1)


def mapping_view(s: Snapshot) -> tuple[go.Figure, str]:
    """The chapter's teaching sequence Fig. 16, 17, 18, 20, 21, 22 (:mod:`pihyst.teaching`).

    The loop is a periodic triangle from the model's ``x_offset`` (the de-energised start, the
    chapter's ``x0 = x6 = 0``) up to the excitation's maximum ``x3``.
    """
    m, frozen = rate_independent(s.model, s.excitation)
    ex = s.excitation
    x = teaching.loop_excitation(float(ex["offset"] + ex["amplitude"]), x_min=float(m.x_offset),
                                 cycles=2, n_per_cycle=400)
    figs = teaching.all_figures(m, x, c=float(s.mapping_c))
    order = ("fig16", "fig17", "fig18", "fig20", "fig21", "fig22")
    fig = figures.teaching_grid([figs[k] for k in order])
    note = " ".join(f"**Fig. {k[3:]}:** {figs[k].note}" for k in ("fig17", "fig20", "fig22"))
    return fig, f"{frozen}c = {s.mapping_c:g} (eq. 23). {note} {figs['fig16'].note}"


def rate_view(s: Snapshot) -> tuple[go.Figure, str]:
    """Slopes against rate with their lines (chapter Fig. 11), from the session's rate fit."""
    rf = s.rate_fit
    if not rf:
        raise pihyst.PihystError(
            "no rate identification in this session yet: press *Identify rate dependence on "
            "the actuator* (or run the rate-identification experiment)")
    current = None
    if getattr(s.model, "kind", "") == "rate-dependent-pi":
        v = np.linspace(0.0, max(rf["rates"]), 50)
        current = (v, s.model.slopes_at(v))
    fig = figures.rate(rf["rates"], rf["slopes_per_rate"], rf["intercepts"], rf["coefficients"],
                       rf["r_squared"], current=current)
    r2 = ", ".join(f"{v:.3f}" for v in rf["r_squared"])
    return fig, (f"{len(rf['rates'])} constant-rate records, {rf['n_play']} slopes; R^2 per "
                 f"slope: {r2}. Dashed: the current model's W_hat + c v (the c_i sliders).")


def tracking_view(s: Snapshot) -> tuple[go.Figure, str]:
    """Desired and measured trajectories and the errors of the latest tracking experiment."""
    tr = s.tracking
    if not tr:
        raise pihyst.PihystError(
            "no tracking results yet: run a tracking experiment (table1, table2, fig28...) in "
            "the Experiments tab")
    cond = tr.get("selected")
    signals = sorted({k.split(" | ")[0] for k in tr["traces"]})
    signal = cond if cond in signals else signals[0]
    protocol = tr.get("protocol") or "steady"
    traces = {k.split(" | ")[2]: v for k, v in tr["traces"].items()
              if k.startswith(f"{signal} | {protocol} |")}
    if not traces:
        raise pihyst.PihystError(f"{tr['name']} has no {protocol!r} runs; pick the other protocol")
    fig = figures.tracking(f"{signal} ({protocol})", traces)
    rows = [r for r in tr["table"]
            if r.get("signal", signal) == signal and r.get("protocol", protocol) == protocol]
    cols = [c for c in ("controller", "rmse_um", "rmse_um_std", "max_error_um",
                        "max_error_um_std", "repeats") if rows and c in rows[0]]
    return fig, (f"**{tr['name']}**, {signal}, {protocol} (traces: first repeat; table: mean "
                 "and std over the repeats):\n\n"
                 + figures.table_markdown(rows, cols))
