"""The workbench's views: each a small function from a :class:`Snapshot` to a figure and a note.

Every number drawn comes from a ``pihyst`` call made here (the model run on the excitation,
its loading curve, its eq. 13 inverse, the simulated actuator, the experiments' results);
:mod:`app.figures` only draws the arrays. A view raises :class:`pihyst.PihystError` when its
input does not allow it (for example an inverse that does not exist); the worker shows the
message in place of the figure.

A note is markdown written here; every string in it that comes from outside this package's
source (units, data and experiment names, signal and controller names from a session, and
pihyst's own explanations and messages, which quote them) is passed through
:func:`app.markup.text`, here called ``esc``. Figures take plain strings (:mod:`app.figures`
escapes them).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import plotly.graph_objects as go

import pihyst
import pihyst.model
import pihyst.scoring
from pihyst import scoring
from pihyst.actuator import _recording as recording
from pihyst.actuator._simulator import Actuator, ActuatorParams
from pihyst.experiments import Sine, Triangle, build_trajectory
from pihyst.experiments import _controllers as controllers
from pihyst.experiments._table5 import WithMapping
from pihyst.identification._alignment import align
from pihyst.ill_conditioned import _singularity_free as singular
from pihyst.ill_conditioned import _teaching_examples as teaching
from pihyst.ill_conditioned._exact_inverse import ExactInverse

from . import figures, session_schema
from .markup import text as esc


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
    live: dict | None = None

    @property
    def units(self) -> tuple[str, str]:
        return self.model.input_unit, self.model.output_unit

    @property
    def data_units(self) -> tuple[str, str]:
        """The loaded data's units (as given on upload), else the model's."""
        if not self.data:
            return self.units
        return self.data.get("input_unit", "um"), self.data.get("output_unit", "um")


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
                                  f"{v:.4g} {esc(model.input_unit)}/s. ")
    raise pihyst.PihystError(f"this view needs a modified PI model; this is {model.kind}")


def conditioning_text(model) -> tuple[bool, str]:
    """Whether eq. 13 is a true inverse for ``model`` and the explanation to show, as markdown
    (:func:`pihyst.ill_conditioned.diagnose` for a modified PI model)."""
    if isinstance(model, pihyst.ModifiedPI):
        d = singular.diagnose(model)
        return d.eq13_usable, esc(d.explanation, max_chars=2000)
    problems = model.conditioning_problems()
    if not problems:
        return True, "Every slope is positive: the eq. 13 inverse is exact."
    return False, "Ill-conditioned: " + esc("; ".join(problems), max_chars=2000) + "."


# -- views ------------------------------------------------------------------------------------


def loop_view(s: Snapshot) -> tuple[go.Figure, str]:
    """Hysteresis loop of the model on the excitation; with data loaded, the measured loop, the
    residual and the scores of the model on screen (:func:`pihyst.scoring.score`)."""
    if s.data is None:
        _t, x = excitation(s.model, s.excitation)
        z = run_model(s.model, x)
        note = (f"Model loop: a ramp from rest, then {s.excitation['cycles']} period(s) of a "
                f"{s.excitation['frequency_hz']:g} Hz {s.excitation['waveform']} of "
                f"{s.excitation['amplitude']:g} {esc(s.units[0])} p-p.")
        return figures.loop(x, z, units=s.units), note
    dx, dz = s.arrays["x"], s.arrays["z"]
    lag = int(s.data.get("lag", 0))
    xa, za = align(dx, dz, lag)
    fitted = run_model(s.model, xa)
    dt = float(s.data["dt"])
    title = f"Hysteresis loop: model and {s.data.get('name', 'data')}"
    xs = xa
    delay = float(getattr(s.model, "delay", 0.0))
    if s.data.get("aligned") and delay > 0:
        # The record in the model's own frame: output against the input delayed by the loop
        # delay, where a pure delay no longer widens the loop.
        xs = pihyst.model.delayed(xa, delay, dt)
        title += f", delay-aligned by {1e3 * delay:.3g} ms"
    fig = figures.loop(xs, za, units=s.data_units, data=(xs, za, fitted, np.arange(xa.size) * dt),
                       title=title)
    return fig, score_note(s, za, fitted)


def score_note(s: Snapshot, measured: np.ndarray, predicted: np.ndarray) -> str:
    """The scores of the model on screen against the loaded data, from the session's skip."""
    d = s.data
    dt = float(d["dt"])
    skip = min(int(d.get("skip", 0)), measured.size - 1)
    sc = scoring.score(measured, predicted, skip=skip)
    u = esc(s.data_units[1])
    text = (f"**Model on screen against {esc(d.get('name', 'the data'))}** ({sc.n} samples after "
            f"skipping {skip * dt:.4g} s; lag {int(d.get('lag', 0))} samples): rmse "
            f"**{sc.rmse:.4g} {u}** (**{sc.rmse_pct:.3f} %** of the {sc.output_range:.4g} {u} "
            f"range), max error {sc.max_error:.4g} {u} ({sc.max_error_pct:.2f} %).")
    if s.units != s.data_units:
        text += (f" **Units differ:** the model maps {esc(s.units[0])} to {esc(s.units[1])}, the "
                 f"data {esc(s.data_units[0])} to {esc(s.data_units[1])}; press **Fit** for a "
                 "model of this data.")
    elif not s.fit:
        text += " Press **Fit** to identify a model of this data."
    return text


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
    """The inverses of the model on one desired trajectory: eq. 12-13 when it is one; for an
    ill-conditioned model the forced eq. 13 parameters, the singularity-free controller and
    the exact inverse side by side, each scored on the last period."""
    m = s.model
    t, x = excitation(m, s.excitation)
    z = run_model(m, x)
    ok, text = conditioning_text(m)
    zd = z  # the model's own loop on the excitation: reachable by construction (chapter Fig. 22)
    runs, failed = [], []
    if ok:
        runs.append(("inverse", "inverse (eq. 12-13)", m.inverse()))
    else:
        if all(v != 0 for v in np.ravel(getattr(m, "slopes", [1.0]))):
            runs.append(("eq13", "forced eq. 13 (not an inverse)", m.inverse(force=True)))
        else:
            failed.append("forced eq. 13: a slope is exactly zero, eq. 13 divides by zero")
        if isinstance(m, pihyst.ModifiedPI):
            virgin = m.replace(y0=np.zeros(m.n_play))
            try:
                sf = singular.SingularityFreePI(virgin, x_max=float(np.max(x)),
                                                x_min=float(np.min(x)), c=float(s.mapping_c))
                runs.append(("singularity-free", f"singularity-free controller (c = {s.mapping_c:g})",
                             sf))
            except pihyst.PihystError as e:
                failed.append(f"singularity-free controller: {e}")
            try:
                late = " (the loop delay not compensated)" if m.delay > 0 else ""
                runs.append(("exact", "exact inverse" + late,
                             ExactInverse(m, x_min=float(np.min(x)), x_max=float(np.max(x)))))
            except pihyst.PihystError as e:
                failed.append(f"exact inverse: {e}")
    if not runs:
        raise pihyst.PihystError("no inverse can be computed for this model: " + "; ".join(failed))
    period = round(1.0 / (s.excitation["frequency_hz"] * (t[1] - t[0])))
    skip = max(0, t.size - period)
    out, lines = [], []
    uo = esc(s.units[1])
    for key, label, inv in runs:
        xi = np.asarray(inv(zd), dtype=float)
        yi = run_model(m, xi)
        sc = scoring.score(zd, yi, skip=skip)
        out.append({"key": key, "label": label, "x": xi, "output": yi})
        lines.append(f"- **{label}**: error rmse {sc.rmse:.3g} {uo}, max "
                     f"{sc.max_error:.3g} {uo} ({sc.max_error_pct:.2f} % of the range)")
    fig = figures.inverse(x, z, t, zd, out, units=s.units)
    scored = ("The desired trajectory is the model's own output on the excitation (reachable by "
              "construction). Errors of the model driven by each inverse, over the last period:\n\n")
    body = "\n".join(lines) + "".join(f"\n- not drawn: {esc(f)}" for f in failed)
    if ok:
        return fig, f"{text} The inverse is the reflection of the loop across y = x. {scored}{body}"
    return fig, ("**Conditioning warning: eq. 13 fails.** " + text + " The forced eq. 13 "
                 "parameters are not an inverse (chapter Fig. 17); the singularity-free "
                 "controller (Fig. 19-22) and the exact inverse are. " + scored + body)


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
    noise (:func:`pihyst.actuator.record_excitation`)."""
    return recording.record_excitation(actuator_params(actuator), excitation_signal(ex),
                                       cycles=int(ex["cycles"]), frequency_hz=ex["frequency_hz"], seed=1)


def mapping_view(s: Snapshot) -> tuple[go.Figure, str]:
    """The chapter's teaching sequence Fig. 16, 17, 18, 20, 21, 22 (:mod:`pihyst.ill_conditioned`).

    The loop is a periodic triangle from the model's ``x_offset`` (the de-energised start, the
    chapter's ``x0 = x6 = 0``) up to the excitation's maximum ``x3``.
    """
    m, frozen = rate_independent(s.model, s.excitation)
    start = ""
    if np.any(m.y0 != 0):  # the chapter's figures start de-energised (x0 = 0, y0 = 0, eq. 22)
        m = m.replace(y0=np.zeros(m.n_play))
        start = "Drawn from the de-energised state (y0 = 0), as in the chapter. "
    ex = s.excitation
    x = teaching.loop_excitation(float(ex["offset"] + ex["amplitude"]), x_min=float(m.x_offset),
                                 cycles=2, n_per_cycle=400)
    figs = teaching.all_figures(m, x, c=float(s.mapping_c))
    order = ("fig16", "fig17", "fig18", "fig20", "fig21", "fig22")
    ok, _ = conditioning_text(m)
    title = ("Ill-conditioned hysteresis and the singularity-free domain" if not ok else
             "The singularity-free construction on a well-conditioned model (the map is the identity)")
    fig = figures.teaching_grid([figs[k] for k in order],
                                title=f"{title} (chapter Fig. 16, 17, 18, 20, 21, 22)")
    note = " ".join(f"**Fig. {k[3:]}:** {esc(figs[k].note, max_chars=2000)}"
                    for k in ("fig17", "fig20", "fig22"))
    return fig, (f"{frozen}{start}c = {s.mapping_c:g} (eq. 23). {note} "
                 f"{esc(figs['fig16'].note, max_chars=2000)}")


def rate_view(s: Snapshot) -> tuple[go.Figure, str]:
    """Slopes against rate with their lines (chapter Fig. 11), from the session's rate fit."""
    rf = s.rate_fit
    if not rf:
        return (figures.message("Slopes against actuation rate (chapter Fig. 11)",
                                "no results yet — press Identify rate dependence on the actuator"),
                "No rate identification in this session yet: press *Identify rate dependence on "
                "the actuator* above (or run the rate-identification experiment).")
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
        return (figures.message("Tracking experiments",
                                "no results yet — run table1, table2 or fig28 in the Experiments tab"),
                "No tracking experiment in this session yet: run one (table1, table2, fig28...) "
                "in the Experiments tab; its desired and measured trajectories appear here.")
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
    return fig, (f"**{esc(tr['name'])}**, {esc(signal)}, {esc(protocol)} (traces: first "
                 "repeat; table: mean and std over the repeats):\n\n"
                 + figures.table_markdown(rows, cols))


# -- live tracking ------------------------------------------------------------------------------

LIVE_SIGNALS = session_schema.LIVE_SIGNALS
#: The predictors that advance the desired trajectory by a model's loop delay.
LIVE_PREDICTORS = tuple(pihyst.model.PREDICTORS)
LIVE_DEFAULT = {"signal": "sine", "frequency_hz": 5.0, "pp_um": 12.5, "duration_s": 1.0,
                "predictor": "second-order"}
LIVE_LEAD_IN_S = 0.5


def live_settings(live: dict | None) -> dict:
    """The live tracking run's settings, with defaults for what is not set."""
    return {**LIVE_DEFAULT, **(live or {})}


def live_controller(model, gain: float, predictor: str = "second-order"):
    """The feedforward controller of the model on screen (``pihyst.experiments``): eq. 13 when
    it is an inverse, else the singularity-free controller (from the de-energised state).
    ``predictor`` advances the desired trajectory by the model's delay (eq. 13 controllers; the
    singularity-free one always advances its command by second-order extrapolation)."""
    if getattr(model, "kind", "") == "rate-dependent-pi":
        return controllers.RateDependent(model, gain, predictor=predictor)
    ok, _ = conditioning_text(model)
    if ok:
        return controllers.RateIndependent(model, gain, predictor=predictor)
    if isinstance(model, pihyst.ModifiedPI):
        return WithMapping(model.replace(y0=np.zeros(model.n_play)), gain)
    raise pihyst.PihystError(f"no controller for an ill-conditioned {model.kind} model")


def live_tracking_view(s: Snapshot) -> tuple[go.Figure, str]:
    """The controller of the model on screen run on the simulated actuator: a short run (lead-in
    then the scored window) at the chosen signal and frequency."""
    cfg = live_settings(s.live)
    if s.units != ("um", "um"):
        return (figures.message("Live tracking", "the simulated actuator needs a model in um"),
                f"Live tracking drives the simulated actuator, whose model input is the D/A "
                f"command times the nominal gain in um; this model maps {esc(s.units[0])} to "
                f"{esc(s.units[1])}. Load or fit an actuator model (the default session) to track live.")
    params = actuator_params(s.actuator)
    act = Actuator(params)
    gain = act.nominal_gain_um_per_v
    mean = 0.5 * cfg["pp_um"] + 1.25
    f = float(cfg["frequency_hz"])
    sig = (Sine(f, pp_um=cfg["pp_um"], mean_um=mean) if cfg["signal"] == "sine"
           else Triangle(2.0 * cfg["pp_um"] * f, pp_um=cfg["pp_um"], mean_um=mean))
    desired, win = build_trajectory(sig, duration_s=float(cfg["duration_s"]), lead_in_s=LIVE_LEAD_IN_S,
                                    ramp_s=0.1, dt=params.dt)
    ctrl = live_controller(s.model, gain, cfg["predictor"])
    volts = ctrl.command(desired, params.dt)
    run = act.run(volts, seed=1)
    measured = run.displacement_um
    t = (np.arange(desired.size) - win.start) * params.dt
    sc = scoring.score(desired[win], measured[win])
    fig = figures.tracking(f"live: {ctrl.name} controller of the model on screen, "
                           f"{cfg['signal']} {f:g} Hz",
                           {ctrl.name: {"t": t[win], "desired": desired[win],
                                        "measured": measured[win]}})
    return fig, (f"**Live tracking** of a {cfg['pp_um']:g} um p-p {f:g} Hz {cfg['signal']} on the "
                 f"simulated actuator (load {params.load_kg:g} kg, noise {params.noise_um:g} um), "
                 f"{ctrl.name} controller of the model on screen, scored over "
                 f"{cfg['duration_s']:g} s after a {LIVE_LEAD_IN_S:g} s lead-in: rmse "
                 f"**{sc.rmse:.4g} um**, max error **{sc.max_error:.4g} um** "
                 f"({sc.rmse_pct:.2f} % / {sc.max_error_pct:.2f} % of the range)."
                 + _advance_note(s.model, ctrl, cfg["predictor"]))


def _advance_note(model, ctrl, predictor: str) -> str:
    delay = float(getattr(model, "delay", 0.0))
    if delay <= 0:
        return " The model has no loop delay, so nothing is advanced."
    how = ("its command advanced by second-order extrapolation" if isinstance(ctrl, WithMapping)
           else f"the desired trajectory advanced by {predictor} extrapolation")
    return f" The model's loop delay is {delay * 1e3:.3g} ms: {how} (causal, no preview)."
