"""The model's settings: *Structure*, the parameter sliders, *Excitation* and *Simulated actuator*.

The sliders are the play thresholds and weights (r_i, w_hi), the dead-zone thresholds and
weights (d_j, w_sj), the rate coefficients (c_i) and the mapping constant c (eq. 23); they are
rebuilt whenever the model is replaced.
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import numpy as np
import viser

import pihyst
from pihyst.experiments import excitation_csv, excitation_design
from pihyst.files.modelfile import model_from_dict, model_to_dict

from .. import inputs, session_schema, views
from ..history import History
from ..session import WAVEFORMS
from ..state import TabState

# The widgets accept exactly what a session may hold (one set of ranges, app/session_schema.py).
AMPLITUDE_MAX = session_schema.AMPLITUDE[1]
FREQUENCY_RANGE = session_schema.FREQUENCY_HZ
MAX_EXCITATION_SAMPLES = 200_000
LOAD_MAX_KG = session_schema.LOAD_KG[1]
NOISE_MAX_UM = session_schema.NOISE_UM[1]
#: A typed parameter may lie this many times the slider's initial range from zero.
PARAMETER_RANGE_FACTOR = 100.0
HISTORY_STEPS = 100


def edited_origin(origin: str | None) -> str:
    """Where a model comes from once a slider changed it."""
    if origin and origin.startswith("edited"):
        return origin
    return "edited by hand from " + (origin or "the session's model")


def growing(h, label, lo, hi) -> Callable:
    """A check for a slider: ``[lo, hi]`` allowed, the slider's range grows to a typed value."""
    def check(v):
        v = inputs.number(label, v, lo=lo, hi=hi)
        if v > h.max:
            h.max = min(hi, inputs.nice_ceil(1.25 * v))
        if v < h.min:
            h.min = max(lo, -inputs.nice_ceil(-1.25 * v) if v < 0 else 0.0)
        return v
    return check



def check_model(st: TabState, path, v, label: str | None = None) -> None:
    """Refuse a parameter value the model's own validation rejects (the message is pihyst's)."""
    if path[0] != "model":
        return
    with st.lock:
        m = copy.deepcopy(st.doc["model"])
    node = m
    for p in path[1:-1]:
        node = node[p]
    node[path[-1]] = v
    try:
        model_from_dict(m)
    except pihyst.PihystError as e:
        name = label or f"{path[-2]}[{path[-1]}]"
        raise inputs.InputRefused(f"{name} = {inputs.fmt(v)} is refused: {e}") from None


class ParametersPanel:
    """The folders of the model's structure, parameters, excitation and simulated actuator.

    Parameters
    ----------
    state : TabState
    model_replaced : called after *Rebuild* replaced the model.
    set_data : ``set_data(meta, x, z)`` loads a record as the session's data (the *Data and
        fit* panel's).
    """

    def __init__(self, state: TabState, *, model_replaced: Callable[[], None],
                 set_data: Callable[[dict, np.ndarray, np.ndarray], None]):
        self.state = state
        self.model_replaced = model_replaced
        self.set_data = set_data
        self._param_widgets: list = []
        #: Called after a slider edited the model (the workbench shows the new title).
        self.title_changed: Callable[[], None] = lambda: None
        gui = state.client.gui
        self.history = History(self._entry(), limit=HISTORY_STEPS)
        self.undo_button = gui.add_button("Undo", icon=viser.Icon.ARROW_BACK_UP, disabled=True,
                                          hint="undo the last parameter change (a drag is one step)")
        self.redo_button = gui.add_button("Redo", icon=viser.Icon.ARROW_FORWARD_UP, disabled=True)
        self.undo_button.on_click(state.safe(self._on_undo))
        self.redo_button.on_click(state.safe(self._on_redo))
        self.f_structure = gui.add_folder("Structure", expand_by_default=False)
        self.f_play = gui.add_folder("Play operators (r_i, w_hi)")
        self.f_sat = gui.add_folder("Dead-zone operators (d_j, w_sj)", expand_by_default=False)
        self.f_rate = gui.add_folder("Rate coefficients (c_i)", expand_by_default=False)
        self.f_map = gui.add_folder("Mapping constant c (eq. 23)", expand_by_default=False)
        self.f_delay = gui.add_folder("Loop delay", expand_by_default=False)
        self.f_exc = gui.add_folder("Excitation", expand_by_default=False)
        self.f_act = gui.add_folder("Simulated actuator", expand_by_default=False)

    def build(self) -> None:
        """Fill the *Structure*, *Excitation* and *Simulated actuator* folders."""
        self._build_structure()
        self._build_excitation()
        self._build_actuator()

    # -- structure -----------------------------------------------------------------------------
    def _build_structure(self) -> None:
        gui = self.state.client.gui
        st = self.state.doc["structure"]
        with self.f_structure:
            self.n_play = gui.add_slider("Play operators n+1", 1, 20, 1, int(st["n_play"]))
            self.n_dz = gui.add_slider("Dead-zone operators m+1", 1, 10, 1, int(st["n_deadzone"]))
            self.spacing = gui.add_dropdown("Threshold spacing", ("uniform", "importance"),
                                            initial_value=st["spacing"])
            self.mode = gui.add_dropdown("Fit mode", ("invertible", "unconstrained"),
                                         initial_value=st.get("mode", "invertible"))
            self.restructure = gui.add_button("Rebuild: refit with this structure")
            gui.add_markdown("Refits to the loaded data, or to a simulated actuator record of "
                             "the excitation when no data is loaded, and rebuilds the sliders.")
        self.restructure.on_click(self.state.job("Rebuild: refit with this structure",
                                                 self._on_restructure))

    def chosen_structure(self) -> dict:
        """The operator counts, threshold spacing and mode set in the *Structure* folder
        (checked: the browser's values are not trusted)."""
        return {"n_play": inputs.number("Play operators n+1", self.n_play.value, lo=1, hi=20,
                                        integer=True),
                "n_deadzone": inputs.number("Dead-zone operators m+1", self.n_dz.value, lo=1,
                                            hi=10, integer=True),
                "spacing": inputs.option("Threshold spacing", self.spacing.value,
                                         ("uniform", "importance")),
                "mode": inputs.option("Fit mode", self.mode.value, ("invertible", "unconstrained"))}

    def _reference_record(self) -> tuple[np.ndarray, np.ndarray, float, int, str]:
        """The record a structure change refits to: the data, else the actuator at the excitation."""
        st = self.state
        if st.doc.get("data"):
            d = st.doc["data"]
            return st.arrays["x"], st.arrays["z"], float(d["dt"]), int(d.get("skip", 0)), \
                "the loaded data"
        rec = self._record_excitation()
        return rec.x, rec.z, rec.dt, rec.skip, "a simulated actuator record of the excitation"

    def _record_excitation(self):
        snap = self.state.snapshot()
        return views.record_excitation(snap.actuator, snap.excitation)

    def _on_restructure(self, _) -> None:
        st = self.state
        x, z, dt, skip, what = self._reference_record()
        chosen = self.chosen_structure()
        n_play, n_dz = chosen["n_play"], chosen["n_deadzone"]
        if not st.fitting.acquire(blocking=False):
            raise pihyst.PihystError("a fit is already running in this tab; wait for it")
        try:
            res = pihyst.fit(x, z, n_play=n_play, n_deadzone=n_dz, spacing=chosen["spacing"],
                             mode=chosen["mode"], skip=skip, dt=dt, lag="auto", max_lag=20,
                             input_unit=st.doc["model"]["units"]["input"],
                             output_unit=st.doc["model"]["units"]["output"])
        finally:
            st.fitting.release()
        with st.lock:
            st.doc["structure"].update(n_play=n_play, n_deadzone=n_dz,
                                       spacing=chosen["spacing"], mode=chosen["mode"])
            st.doc["model"] = model_to_dict(res.model)
            st.doc["origin"] = (f"refitted with {n_play} play + {n_dz} dead-zone operators to "
                                f"{st.doc['data'].get('name', 'the loaded data')}"
                                if st.doc.get("data") else
                                f"refitted with {n_play} play + {n_dz} dead-zone operators to a "
                                "simulated actuator record of the excitation")
            if st.doc.get("data"):
                st.doc["fit"] = res.summary()
                st.doc["data"]["lag"] = 0  # the refitted model carries the loop delay itself
        self.model_replaced()
        st.notify("Structure rebuilt", f"Refitted {n_play} play + {n_dz} dead-zone operators to "
                  f"{what}: rmse {res.train_rmse:.4g} ({res.train_rmse_pct:.3f} % of range).")

    # -- excitation and actuator ---------------------------------------------------------------
    def _build_excitation(self) -> None:
        gui = self.state.client.gui
        ex = self.state.doc["excitation"]
        with self.f_exc:
            self.e_wave = gui.add_dropdown("Waveform", WAVEFORMS, initial_value=ex["waveform"])
            # Text boxes read as numbers (app/inputs.py number_box): typed text that is no
            # number is refused aloud, where a number box would silently empty itself.
            self.e_amp = gui.add_text("Amplitude p-p", inputs.box_text(ex["amplitude"]))
            self.e_off = gui.add_text("Minimum (offset)", inputs.box_text(ex["offset"]))
            self.e_freq = gui.add_text("Frequency (Hz)", inputs.box_text(ex["frequency_hz"]))
            self.e_cyc = gui.add_slider("Periods", 1, 10, 1, int(ex["cycles"]))
            self.e_download = gui.add_button(
                "Download identification record (CSV)", icon=viser.Icon.DOWNLOAD,
                hint="a designed record for a real rig (docs/identification-records.md): settle-in, "
                     "major loop, amplitude ramps, holds, minor loops from above and below, rate "
                     "sweep; over this range (minimum to minimum + p-p), the major loop at this "
                     "frequency, sampled at the data's sample period (1 ms without data)")
        self.e_download.on_click(self.state.safe(self._on_download_excitation))
        checks = {
            "waveform": lambda v: inputs.option("Waveform", v, WAVEFORMS),
            "amplitude": lambda v: inputs.number("Amplitude p-p", v, lo=0.0, lo_open=True,
                                                 hi=AMPLITUDE_MAX),
            "offset": lambda v: inputs.number("Minimum (offset)", v, lo=-AMPLITUDE_MAX,
                                              hi=AMPLITUDE_MAX),
            "frequency_hz": self._check_frequency,
            "cycles": lambda v: inputs.number("Periods", v, lo=1, hi=10, integer=True),
        }
        for h, key in ((self.e_wave, "waveform"), (self.e_cyc, "cycles")):
            self._guard(h, ("excitation", key), checks[key])
        for h, key in ((self.e_amp, "amplitude"), (self.e_off, "offset"), (self.e_freq, "frequency_hz")):
            self._guard(h, ("excitation", key), checks[key], box=True)

    def _on_download_excitation(self, _) -> None:
        st = self.state
        with st.lock:
            ex, data = dict(st.doc["excitation"]), st.doc.get("data")
            unit = (data or {}).get("input_unit") or st.doc["model"].get("input_unit") or "um"
        dt = float(data["dt"]) if data else 1e-3
        lo = float(ex["offset"])
        design = excitation_design(dt, lo, lo + float(ex["amplitude"]), major_hz=float(ex["frequency_hz"]))
        t, x = design.sample(dt)
        name = f"{st.doc['name']}.identification-record.csv"
        st.client.send_file_download(name, excitation_csv(t, x, unit=unit).encode(), save_immediately=True)
        st.notify("Downloaded", f"{name}: {t.size} samples every {inputs.fmt(dt)} s "
                  f"({inputs.fmt(float(t[-1]))} s); a fit skips the settle-in, the first "
                  f"{inputs.fmt(design.segments[0].stop_s)} s.")

    def _check_frequency(self, v) -> float:
        f = inputs.number("Frequency (Hz)", v, lo=FREQUENCY_RANGE[0], hi=FREQUENCY_RANGE[1])
        st = self.state
        m = st.doc["model"]
        if m.get("kind") == "rate-dependent-pi":  # the excitation is sampled at the model's dt
            cycles, dt = float(st.doc["excitation"]["cycles"]), float(m["dt"])
            if cycles / (f * dt) > MAX_EXCITATION_SAMPLES:
                raise inputs.InputRefused(
                    f"Frequency (Hz) = {inputs.fmt(f)} needs {cycles / (f * dt):.3g} samples at the "
                    f"rate model's dt = {inputs.fmt(dt)} s (limit {MAX_EXCITATION_SAMPLES}): use "
                    f"at least {inputs.fmt(cycles / (MAX_EXCITATION_SAMPLES * dt))} Hz")
        return f

    def _guard(self, h, path, check, *, box: bool = False) -> None:
        """``h`` writes ``check(value)`` to ``path``; a refused value resets it with a message.
        ``box``: ``h`` is a text box holding a number (:func:`app.inputs.number_box`)."""
        st = self.state

        def apply(v):
            with st.lock:
                if st.get(path) == v:
                    return
                st.set(path, v)
            st.touch()

        if box:
            inputs.number_box(st, h, check, apply, lambda: inputs.box_text(st.get(path)), example="10")
        else:
            h.on_update(inputs.guard(st, h, check, apply, lambda: st.get(path)))

    def _build_actuator(self) -> None:
        gui = self.state.client.gui
        act = self.state.doc["actuator"]
        with self.f_act:
            self.a_load = gui.add_slider("Tip load (kg)", 0.0, max(0.1, float(act["load_kg"])),
                                         0.001, float(act["load_kg"]))
            self.a_noise = gui.add_slider("Sensor noise (um rms)", 0.0,
                                          max(0.05, float(act["noise_um"])), 0.001,
                                          float(act["noise_um"]))
            self.a_sim = gui.add_button("Record the excitation on the actuator")
            gui.add_markdown("The 3D view shows the actuator's loops at 1-20 Hz stacked along "
                             "the rate axis (grey) with the model on the same inputs (blue). "
                             "Recording loads the excitation's response as measured data "
                             "(input x = volts x nominal gain, um).")
        for h, key, label, top in ((self.a_load, "load_kg", "Tip load (kg)", LOAD_MAX_KG),
                                   (self.a_noise, "noise_um", "Sensor noise (um rms)", NOISE_MAX_UM)):
            self._guard(h, ("actuator", key), growing(h, label, 0.0, top))
        self.a_sim.on_click(self.state.job("Record the excitation on the actuator", self._on_record))

    def _on_record(self, _) -> None:
        rec = self._record_excitation()
        self.set_data(dict(name="simulated actuator record", source="actuator",
                           input_column="x = volts * gain", output_column="displacement",
                           dt=rec.dt, skip=rec.skip, lag=0, input_unit="um", output_unit="um"),
                      rec.x, rec.z)
        self.state.notify("Recorded", f"{rec.x.size} samples from the simulated actuator are "
                          "loaded; press Fit to identify a model.")

    # -- parameter sliders ---------------------------------------------------------------------
    def build_sliders(self) -> None:
        """(Re)build the sliders of the model's parameters and the mapping constant; a model
        that differs from the history's current one (a fit, a rebuild) is an undo step."""
        for h in self._param_widgets:
            h.remove()
        self._param_widgets = []
        self._commit(None)
        doc = self.state.doc
        m = doc["model"]
        play, sat = m["play"], m["saturation"]
        amp = float(doc["excitation"]["amplitude"])
        nice = inputs.nice_ceil
        r_top = nice(max(1.5 * float(play["r"][-1]), 0.5 * amp, 1e-3))
        w_top = nice(max(1.5 * max(abs(v) for v in play["w"]), 1e-3))
        self._operator_sliders(self.f_play, "play", ("r", "r_"), ("w", "w_h"), r_top, w_top)
        d_top = max(1.5 * float(sat["d"][-1]), 1e-3)
        if len(sat["d"]) > 1:
            d_top = max(d_top, 1.5 * (float(sat["d"][-1]) - float(sat["d"][-2])) + float(sat["d"][-1]))
        d_top = nice(d_top)
        ws_top = nice(max(1.5 * max(abs(v) for v in sat["w"]), 1e-3))
        self._operator_sliders(self.f_sat, "saturation", ("d", "d_"), ("w", "w_s"), d_top, ws_top)
        rate = m.get("rate", {}).get("c") if isinstance(m.get("rate"), dict) else None
        self.f_rate.visible = rate is not None
        if rate is not None:
            c_top = nice(max(3.0 * max(abs(v) for v in rate), 1e-6))
            with self.f_rate:
                for i in range(len(rate)):
                    self._param_slider(f"c_{i}", ("model", "rate", "c", i), -c_top, c_top)
        with self.f_map:
            c = float(doc["mapping_c"])
            self._param_slider("c", ("mapping_c",), 0.0, nice(max(1.0, 2 * c)), kind="positive")
        # The model's loop delay (s): applied to the input by the forward model, and compensated
        # by the inverse and the controllers with the causal predictor (docs/delay-and-creep.md).
        m.setdefault("delay", 0.0)
        with self.f_delay:
            delay = float(m["delay"])
            dt = float(m.get("dt", 1e-3))
            self._param_slider("delay (s)", ("model", "delay"), 0.0,
                               nice(max(3.0 * delay, 20.0 * dt, 1e-3)), kind="nonneg")
            # The output lag after the hysteresis (docs/output-lag.md), when the model has one.
            lag = m.get("lag")
            if isinstance(lag, dict) and "tau" in lag:
                tau = float(lag["tau"])
                self._param_slider("output lag tau (s)", ("model", "lag", "tau"), 0.0,
                                   nice(max(3.0 * tau, 20.0 * dt)), kind="positive")
        self._show_history()

    def _operator_sliders(self, folder, part, thresholds, weights, t_top, w_top) -> None:
        """A threshold slider (but for the fixed first, 0) and a weight slider per operator of
        ``model[part]``; ``thresholds`` and ``weights`` are (key, label prefix)."""
        (t_key, t_label), (w_key, w_label) = thresholds, weights
        with folder:
            for i in range(len(self.state.doc["model"][part][t_key])):
                if i > 0:
                    self._param_slider(f"{t_label}{i}", ("model", part, t_key, i), 0.0, t_top,
                                       kind="threshold")
                self._param_slider(f"{w_label}{i}", ("model", part, w_key, i), -w_top, w_top)

    def _param_slider(self, label, path, lo, hi, *, kind="weight"):
        st = self.state
        value = float(st.get(path))
        if kind != "threshold":
            lo, hi = min(lo, value), max(hi, value)
        else:
            hi = max(hi, value)
        # Ten arrow presses move 5 % of the range (viser's slider has no modifier for a finer
        # step: a finer value is typed in its box); the box shows what fits in it.
        step = (hi - lo) / inputs.SLIDER_STEPS
        h = st.client.gui.add_slider(label, float(lo), float(hi), float(step), value)
        h.precision = inputs.box_decimals(lo, hi)
        self._param_widgets.append(h)
        span = max(abs(lo), abs(hi))
        limit = PARAMETER_RANGE_FACTOR * span

        def check(v):
            v = inputs.number(label, v)
            if kind == "threshold":
                seq = st.get(path[:-1])
                i = path[-1]
                below = float(seq[i - 1])
                above = float(seq[i + 1]) if i + 1 < len(seq) else below + limit
                name = label.split("_")[0]
                if not below < v < above:
                    nxt = (f" and {name}_{i + 1} = {inputs.fmt(above)}" if i + 1 < len(seq)
                           else f" and {inputs.fmt(above)} ({PARAMETER_RANGE_FACTOR:g} x the slider's range)")
                    raise inputs.InputRefused(
                        f"{label} = {inputs.fmt(v)} is refused: thresholds increase, so {label} must "
                        f"lie strictly between {name}_{i - 1} = {inputs.fmt(below)}{nxt}")
            elif kind == "positive":
                v = inputs.number(label, v, lo=0.0, lo_open=True, hi=limit)
            elif kind == "nonneg":
                v = inputs.number(label, v, lo=0.0, hi=limit)
            else:
                v = inputs.number(label, v, lo=-limit, hi=limit)
            check_model(st, path, v, label)
            if v > h.max:
                h.max = inputs.nice_ceil(1.25 * v)
            if v < h.min:
                h.min = -inputs.nice_ceil(-1.25 * v)
            return v

        def apply(v):
            with st.lock:
                if float(st.get(path)) == v:
                    return
                st.set(path, v)
                if path[0] == "model":
                    st.doc["origin"] = edited_origin(st.doc.get("origin"))
            self._commit(path)
            st.touch()
            self.title_changed()

        h.on_update(inputs.guard(st, h, check, apply, lambda: float(st.get(path))))
        return h

    # -- undo and redo -------------------------------------------------------------------------
    def _entry(self) -> dict:
        d = self.state.doc
        return copy.deepcopy({"model": d["model"], "mapping_c": d["mapping_c"],
                              "origin": d.get("origin"), "structure": d["structure"]})

    def _commit(self, key) -> None:
        with self.state.lock:
            entry = self._entry()
        if self.history.commit(entry, key=key):
            self._show_history()

    def _show_history(self) -> None:
        self.undo_button.disabled = not self.history.can_undo
        self.redo_button.disabled = not self.history.can_redo

    def _restore(self, entry: dict | None, what: str) -> None:
        if entry is None:
            raise pihyst.PihystError(f"nothing to {what}")
        st = self.state
        with st.lock:
            st.doc.update(copy.deepcopy(entry))
        self.model_replaced()

    def _on_undo(self, _) -> None:
        self._restore(self.history.undo(), "undo")

    def _on_redo(self, _) -> None:
        self._restore(self.history.redo(), "redo")

    def sync(self) -> None:
        """Show the current session's excitation, actuator and structure; rebuild the sliders."""
        d = self.state.doc
        ex, act, st = d["excitation"], d["actuator"], d["structure"]
        self.e_wave.value = ex["waveform"]
        self.e_amp.value = inputs.box_text(ex["amplitude"])
        self.e_off.value = inputs.box_text(ex["offset"])
        self.e_freq.value = inputs.box_text(ex["frequency_hz"])
        self.e_cyc.value = int(ex["cycles"])
        self.a_load.value = float(act["load_kg"])
        self.a_noise.value = float(act["noise_um"])
        self.n_play.value = int(st["n_play"])
        self.n_dz.value = int(st["n_deadzone"])
        self.spacing.value = st["spacing"]
        self.history.reset(self._entry())
        self.build_sliders()
