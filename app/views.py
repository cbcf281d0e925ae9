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

import numpy as np

import pihyst
import pihyst.identification
import pihyst.model
from pihyst import scoring
from pihyst.actuator import _recording as recording
from pihyst.actuator._simulator import ActuatorParams
from pihyst.experiments import (
    Sine,
    build_trajectory,
    compare_inverses,
    frozen_at_peak_rate,
    inverse_conditioning,
    live_tracking,
    periodic_signal,
    tracking_figure_dict,
)
from pihyst.experiments._live import LIVE_LEAD_IN_S
from pihyst.identification._alignment import align
from pihyst.identification._validation import score as validation_score
from pihyst.ill_conditioned import _teaching_examples as teaching

from . import figures, session_schema
from .markup import text as esc
from .rate_views import rate_view
from .transport import Figure
from .view_types import Snapshot

__all__ = ["LIVE_LEAD_IN_S", "Snapshot", "rate_view"]  # with the views and helpers below; rate_view
# lives in app.rate_views


def excitation_signal(ex: dict):
    """The excitation as a ``pihyst.experiments`` signal, starting at its minimum ``offset``
    (:func:`pihyst.experiments.periodic_signal`). The session's ``"sawtooth"`` has no signal
    of its own in pihyst and is drawn as a sine, as it always was."""
    waveform = "triangle" if ex["waveform"] == "triangle" else "sine"
    return periodic_signal(waveform, ex["frequency_hz"], pp_um=ex["amplitude"],
                           mean_um=ex["offset"] + 0.5 * ex["amplitude"])


def sample_period(model, ex: dict) -> float:
    """The model's own sample period for rate-dependent models (the rate is |dx|/T, eq. 16);
    otherwise a fine grid of 400 samples per period, since the loop does not depend on it."""
    if model.kind == "rate-dependent-pi":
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


def rate_independent(model, ex: dict) -> tuple[pihyst.ModifiedPI, str]:
    """A modified PI model for the views that need one: the model itself, or a rate-dependent
    model frozen at the excitation's peak input rate (:func:`pihyst.experiments.frozen_at_peak_rate`),
    and the note that says so."""
    m, v = frozen_at_peak_rate(model, excitation(model, ex)[1])
    if v is None:
        return m, ""
    return m, f"Rate-dependent model frozen at the excitation's peak rate {v:.4g} {esc(model.input_unit)}/s. "


def conditioning_text(model) -> tuple[bool, str]:
    """Whether eq. 13 is a true inverse for ``model`` and the explanation to show, as markdown
    (:func:`pihyst.experiments.inverse_conditioning`)."""
    ok, why = inverse_conditioning(model)
    return ok, esc(why, max_chars=2000)


# -- views ------------------------------------------------------------------------------------


def loop_view(s: Snapshot) -> tuple[Figure, str]:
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
    delay = float(s.model.delay)
    if s.data.get("aligned") and delay > 0:
        # The record in the model's own frame: output against the input delayed by the loop
        # delay, where a pure delay no longer widens the loop.
        xs = pihyst.model.delayed(xa, delay, dt)
        title += f", delay-aligned by {1e3 * delay:.3g} ms"
    fig = figures.loop(xs, za, units=s.data_units, data=(xs, za, fitted, np.arange(xa.size) * dt),
                       title=title, scored_from=first_scored(s, za.size))
    return fig, score_note(s, za, fitted)


def first_scored(s: Snapshot, n: int) -> int:
    """The first scored sample of the loaded data, as `pihyst apply` and the fit score
    (pihyst.identification.scored_from): from the skip, less the output samples that run on the
    held first input while the model's own delay fills."""
    d = s.data
    delay = 0.0 if int(d.get("lag", 0)) else float(s.model.delay)
    return min(pihyst.identification.scored_from(int(d.get("skip", 0)), delay, float(d["dt"])), n - 1)


def score_note(s: Snapshot, measured: np.ndarray, predicted: np.ndarray) -> str:
    """The scores of the model on screen against the loaded data, from the session's skip."""
    d = s.data
    dt = float(d["dt"])
    skip = int(d.get("skip", 0))
    lag = int(d.get("lag", 0))
    delay = float(s.model.delay)
    start = first_scored(s, measured.size)
    sc = scoring.score(measured, predicted, skip=start)
    u = esc(s.data_units[1])
    shift = (f"data shifted by a lag of {lag} samples" if lag else
             f"the model's loop delay {1e3 * delay:.4g} ms" if delay > 0 else "no loop delay")
    text = (f"**Model on screen against {esc(d.get('name', 'the data'))}** ({sc.n} samples after "
            f"skipping {skip * dt:.4g} s; {shift}; in-record: the loaded record itself): rmse "
            f"**{sc.rmse:.4g} {u}** (**{sc.rmse_pct:.3f} %** of the {sc.output_range:.4g} {u} "
            f"range), max error {sc.max_error:.4g} {u} ({sc.max_error_pct:.2f} %).")
    if s.units != s.data_units:
        text += (f" **Units differ:** the model maps {esc(s.units[0])} to {esc(s.units[1])}, the "
                 f"data {esc(s.data_units[0])} to {esc(s.data_units[1])}; press **Fit** for a "
                 "model of this data.")
    elif not s.fit:
        text += " Press **Fit** to identify a model of this data."
    if s.validation is not None:
        text += "\n\n" + validation_note(s)
    return text


def validation_note(s: Snapshot) -> str:
    """The model on screen scored on the validation record, as ``pihyst apply --skip`` does
    (:func:`pihyst.identification._validation.score`; its skip from the automatic rule)."""
    rec = s.validation
    sc = validation_score(s.model, rec)
    u = esc(s.data_units[1])
    warn = "".join(f" Warning: {esc(str(w))}." for w in sc.warnings)
    return (f"**Validation record {esc(rec.name or 'record')}** (another record; {sc.samples} samples "
            f"after skipping {sc.skip * rec.dt:.6g} s): rmse **{sc.rmse:.4g} {u}** "
            f"(**{sc.rmse_pct:.3f} %** of its {sc.output_range:.4g} {u} range), max error "
            f"{sc.max_error:.4g} {u} ({sc.max_error_pct:.2f} %).{warn}")


def loading_view(s: Snapshot) -> tuple[Figure, str]:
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


def inverse_view(s: Snapshot) -> tuple[Figure, str]:
    """The inverses of the model on one desired trajectory: eq. 12-13 when it is one; for an
    ill-conditioned model the forced eq. 13 parameters, the singularity-free controller and
    the exact inverse side by side, each scored on the last period."""
    m = s.model
    t, x = excitation(m, s.excitation)
    period = round(1.0 / (s.excitation["frequency_hz"] * (t[1] - t[0])))
    cmp = compare_inverses(m, x, c=float(s.mapping_c), skip=max(0, t.size - period))
    ok, text = cmp.exact, esc(cmp.explanation, max_chars=2000)
    uo = esc(s.units[1])
    out = [{"key": r.key, "label": r.label, "x": r.input, "output": r.output} for r in cmp.runs]
    # The labels are pihyst's fixed names of its inverses (and the number c), no outside text.
    lines = [f"- **{r.label}**: error rmse {r.score.rmse:.3g} {uo}, max {r.score.max_error:.3g} {uo} "
             f"({r.score.max_error_pct:.2f} % of the range)" for r in cmp.runs]
    failed = cmp.failed
    fig = figures.inverse(x, cmp.desired, t, cmp.desired, out, units=s.units)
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


StackLoop = tuple[float, np.ndarray, "np.ndarray | None", np.ndarray]


def rate_stack(s: Snapshot, cache: dict) -> tuple[list[StackLoop], str]:
    """Loops at several input rates, the model's on each input, and what drove them.

    A model in um drives the simulated actuator's runs (sines of ``STACK_PP_UM`` at
    ``STACK_FREQUENCIES``, cached per actuator settings) and is drawn over their measured
    loops; a model in other units (a fit of a volts record) is run on the session's excitation
    at the same frequencies, in its own units, with nothing measured to draw. Returns
    ``(peak input rate per s, x, measured or None, model)`` per frequency, second period of each
    run (the first is the start-up from rest), and a phrase naming the source.
    """
    if s.units != ("um", "um"):
        ex, out = s.excitation, []
        pp, mean = float(ex["amplitude"]), float(ex["offset"]) + 0.5 * float(ex["amplitude"])
        for f in STACK_FREQUENCIES:
            dt = s.model.dt if s.model.kind == "rate-dependent-pi" else 1.0 / (400.0 * f)
            x, _ = build_trajectory(Sine(f, pp_um=pp, mean_um=mean), duration_s=2.0 / f, lead_in_s=0.0,
                                    ramp_s=0.25 / f, dt=dt)
            half = x.size // 2
            out.append((recording.peak_rate_um_s(pp, f), x[half:], None, run_model(s.model, x)[half:]))
        return out, f"the model on {pp:g} {s.units[0]} p-p sines (no measurement in {s.units[0]})"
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
    return out, "the simulated actuator (grey) and the model on its inputs (blue)"


def record_excitation(actuator: dict, ex: dict) -> recording.Recording:
    """The session's excitation recorded on the simulated actuator with the session's load and
    noise (:func:`pihyst.actuator.record_excitation`)."""
    return recording.record_excitation(actuator_params(actuator), excitation_signal(ex),
                                       cycles=int(ex["cycles"]), frequency_hz=ex["frequency_hz"], seed=1)


def mapping_view(s: Snapshot) -> tuple[Figure, str]:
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
    cells, title = [figs[k] for k in order], f"{title} (chapter Fig. 16, 17, 18, 20, 21, 22)"
    fig = figures.teaching_grid(cells, title=title)
    note = " ".join(f"**Fig. {k[3:]}:** {esc(figs[k].note, max_chars=2000)}"
                    for k in ("fig17", "fig20", "fig22"))
    key = figures.grid_key(cells, title=title)  # the curves' names when the grid has no legend
    return fig, ((key + "\n\n" if key else "") + f"{frozen}{start}c = {s.mapping_c:g} (eq. 23). {note} "
                 f"{esc(figs['fig16'].note, max_chars=2000)}")


def tracking_view(s: Snapshot) -> tuple[Figure, str]:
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
    fig = figures.house(tracking_figure_dict(traces, title=f"Tracking: {signal} ({protocol})"))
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


def live_settings(live: dict | None) -> dict:
    """The live tracking run's settings, with defaults for what is not set."""
    return {**LIVE_DEFAULT, **(live or {})}


def live_tracking_view(s: Snapshot) -> tuple[Figure, str]:
    """The controller of the model on screen run on the simulated actuator: a short run (lead-in
    then the scored window) at the chosen signal and frequency (:func:`pihyst.experiments.live_tracking`)."""
    cfg = live_settings(s.live)
    if s.units != ("um", "um"):
        return (figures.message("Live tracking", "the simulated actuator needs a model in um"),
                f"Live tracking drives the simulated actuator, whose model input is the D/A "
                f"command times the nominal gain in um; this model maps {esc(s.units[0])} to "
                f"{esc(s.units[1])}. Load or fit an actuator model (the default session) to track live.")
    params = actuator_params(s.actuator)
    f = float(cfg["frequency_hz"])
    live = live_tracking(s.model, params, waveform=cfg["signal"], frequency_hz=f, pp_um=float(cfg["pp_um"]),
                         duration_s=float(cfg["duration_s"]), predictor=cfg["predictor"])
    sc = live.score
    fig = figures.house(tracking_figure_dict(
        {live.controller: {"t": live.t, "desired": live.desired, "measured": live.measured}},
        title=f"Tracking: live: {live.controller} controller of the model on screen, "
              f"{cfg['signal']} {f:g} Hz"))
    return fig, (f"**Live tracking** of a {cfg['pp_um']:g} um p-p {f:g} Hz {cfg['signal']} on the "
                 f"simulated actuator (load {params.load_kg:g} kg, noise {params.noise_um:g} um), "
                 f"{live.controller} controller of the model on screen, scored over "
                 f"{cfg['duration_s']:g} s after a {LIVE_LEAD_IN_S:g} s lead-in: rmse "
                 f"**{sc.rmse:.4g} um**, max error **{sc.max_error:.4g} um** "
                 f"({sc.rmse_pct:.2f} % / {sc.max_error_pct:.2f} % of the range)."
                 + _advance_note(live.delay_s, live.advanced, cfg["predictor"]))


def _advance_note(delay: float, advanced: str, predictor: str) -> str:
    if advanced == "none":
        return " The model has no loop delay, so nothing is advanced."
    how = ("its command advanced by second-order extrapolation" if advanced == "command"
           else f"the desired trajectory advanced by {predictor} extrapolation")
    return f" The model's loop delay is {delay * 1e3:.3g} ms: {how} (causal, no preview)."
