"""The workbench's views: each a small function from a :class:`Snapshot` to a figure and a note.

Every number drawn comes from a ``pihyst`` call made here (the model run on the excitation,
its loading curve, its eq. 13 inverse, the simulated actuator, the experiments' results);
:mod:`app.figures` only draws the arrays. A view raises :class:`pihyst.PihystError` when its
input does not allow it (for example an inverse that does not exist); the worker shows the
message in place of the figure.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import plotly.graph_objects as go

from pihyst.actuator import Actuator, ActuatorParams
from pihyst.experiments import Sine, Triangle

from . import figures


def optional(module: str):
    """A sibling ``pihyst`` module if it exists in this installation, else ``None``."""
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as e:
        if e.name != module:
            raise
        return None


@dataclass(frozen=True, eq=False)
class Snapshot:
    """What the views read: the current model and the session's settings (read-only)."""

    model: Any
    excitation: dict
    actuator: dict
    mapping_c: float
    data: dict | None = None
    fit: dict | None = None
    experiments: tuple = ()
    arrays: dict = field(default_factory=dict)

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
    """Times and input samples of ``ex["cycles"]`` periods of the excitation."""
    dt = sample_period(model, ex)
    n = max(round(ex["cycles"] / (ex["frequency_hz"] * dt)), 8)
    t = np.arange(n) * dt
    return t, excitation_signal(ex)(t)


def run_model(model, x: np.ndarray) -> np.ndarray:
    """The model's output for the input ``x`` from its initial state."""
    return model(x)


def conditioning_text(model) -> tuple[bool, str]:
    """Whether eq. 13 is a true inverse for ``model`` and the explanation to show."""
    singular = optional("pihyst.singular")
    if singular is not None and hasattr(singular, "diagnose"):
        d = singular.diagnose(model)
        ok = bool(getattr(d, "invertible", getattr(d, "eq13_usable", model.is_well_conditioned)))
        return ok, str(getattr(d, "explanation", d))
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
        note = (f"Model loop: {s.excitation['cycles']} period(s) of a {s.excitation['waveform']} "
                f"of {s.excitation['amplitude']:g} {s.units[0]} p-p from rest.")
        return figures.loop(x, z, units=s.units), note
    dx, dz = s.arrays["x"], s.arrays["z"]
    lag = int(s.data.get("lag", 0))
    xa, za = (dx[: dx.size - lag], dz[lag:]) if lag else (dx, dz)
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
    m = s.model
    r = np.asarray(m.r)
    top = max(float(r[-1]) * 1.25, float(np.ptp(excitation(m, s.excitation)[1])) * 0.5, 1e-9)
    u = np.linspace(0.0, top, 600)
    u = np.union1d(u, r)
    phi = m.loading_curve(u)
    slopes = np.asarray(m.slopes)
    ok, text = conditioning_text(m)
    fig = figures.loading(u, phi, r, slopes, ~(slopes > 0), units=s.units)
    return fig, ("" if ok else "**Conditioning warning.** ") + text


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


def rate_stack(s: Snapshot, cache: dict) -> list[tuple[float, np.ndarray, np.ndarray, np.ndarray]]:
    """Loops of the simulated actuator at several frequencies, with the model on each input.

    Returns ``(peak rate um/s, x, measured, model)`` per frequency, second period of each run
    (the first is the start-up from rest). The actuator runs are cached per settings.
    """
    act = Actuator(actuator_params(s.actuator))
    gain = act.nominal_gain_um_per_v
    key = (s.actuator["load_kg"], s.actuator["noise_um"])
    if key not in cache:
        cache.clear()
        runs = []
        for f in STACK_FREQUENCIES:
            sig = Sine(f, pp_um=12.5, mean_um=7.5)
            n = round(2.0 / (f * act.params.dt))
            t = np.arange(n) * act.params.dt
            x = sig(t)
            run = act.run(x / gain, seed=1)
            runs.append((f, x, run.displacement_um))
        cache[key] = runs
    out = []
    for f, x, meas in cache[key]:
        half = x.size // 2
        model = run_model(s.model, x)[half:]
        out.append((np.pi * 12.5 * f, x[half:], meas[half:], model))
    return out
