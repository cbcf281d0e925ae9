"""The model's settings: *Structure*, the parameter sliders, *Excitation* and *Simulated actuator*.

The sliders are the play thresholds and weights (r_i, w_hi), the dead-zone thresholds and
weights (d_j, w_sj), the rate coefficients (c_i) and the mapping constant c (eq. 23); they are
rebuilt whenever the model is replaced.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

import pihyst
from pihyst.modelfile import model_to_dict

from .. import views
from ..session import WAVEFORMS
from ..state import TabState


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
        gui = state.client.gui
        self.f_structure = gui.add_folder("Structure", expand_by_default=False)
        self.f_play = gui.add_folder("Play operators (r_i, w_hi)")
        self.f_sat = gui.add_folder("Dead-zone operators (d_j, w_sj)", expand_by_default=False)
        self.f_rate = gui.add_folder("Rate coefficients (c_i)", expand_by_default=False)
        self.f_map = gui.add_folder("Mapping constant c (eq. 23)", expand_by_default=False)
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
        self.restructure.on_click(self.state.safe(self._on_restructure))

    def chosen_structure(self) -> dict:
        """The operator counts and threshold spacing set in the *Structure* folder."""
        return {"n_play": int(self.n_play.value), "n_deadzone": int(self.n_dz.value),
                "spacing": self.spacing.value}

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
        n_play, n_dz = int(self.n_play.value), int(self.n_dz.value)
        if not st.fitting.acquire(blocking=False):
            raise pihyst.PihystError("a fit is already running in this tab; wait for it")
        try:
            res = pihyst.fit(x, z, n_play=n_play, n_deadzone=n_dz, spacing=self.spacing.value,
                             mode=self.mode.value, skip=skip, dt=dt, lag="auto", max_lag=20,
                             input_unit=st.doc["model"]["units"]["input"],
                             output_unit=st.doc["model"]["units"]["output"])
        finally:
            st.fitting.release()
        with st.lock:
            st.doc["structure"].update(n_play=n_play, n_deadzone=n_dz,
                                       spacing=self.spacing.value, mode=self.mode.value)
            st.doc["model"] = model_to_dict(res.model)
            if st.doc.get("data"):
                st.doc["fit"] = res.summary()
                st.doc["data"]["lag"] = res.lag
        self.model_replaced()
        st.notify("Structure rebuilt", f"Refitted {n_play} play + {n_dz} dead-zone operators to "
                  f"{what}: rmse {res.train_rmse:.4g} ({res.train_rmse_pct:.3f} % of range).")

    # -- excitation and actuator ---------------------------------------------------------------
    def _build_excitation(self) -> None:
        gui = self.state.client.gui
        ex = self.state.doc["excitation"]
        with self.f_exc:
            self.e_wave = gui.add_dropdown("Waveform", WAVEFORMS, initial_value=ex["waveform"])
            self.e_amp = gui.add_number("Amplitude p-p", float(ex["amplitude"]), min=1e-6)
            self.e_off = gui.add_number("Minimum (offset)", float(ex["offset"]))
            self.e_freq = gui.add_number("Frequency (Hz)", float(ex["frequency_hz"]), min=1e-3)
            self.e_cyc = gui.add_slider("Periods", 1, 10, 1, int(ex["cycles"]))
        for h, key in ((self.e_wave, "waveform"), (self.e_amp, "amplitude"),
                       (self.e_off, "offset"), (self.e_freq, "frequency_hz"),
                       (self.e_cyc, "cycles")):
            h.on_update(self.state.safe(self.state.setter(("excitation", key), h)))

    def _build_actuator(self) -> None:
        gui = self.state.client.gui
        safe, setter = self.state.safe, self.state.setter
        act = self.state.doc["actuator"]
        with self.f_act:
            self.a_load = gui.add_slider("Tip load (kg)", 0.0, 0.1, 0.001, float(act["load_kg"]))
            self.a_noise = gui.add_slider("Sensor noise (um rms)", 0.0, 0.05, 0.001,
                                          float(act["noise_um"]))
            self.a_sim = gui.add_button("Record the excitation on the actuator")
            gui.add_markdown("The 3D view shows the actuator's loops at 1-20 Hz stacked along "
                             "the rate axis (grey) with the model on the same inputs (blue). "
                             "Recording loads the excitation's response as measured data "
                             "(input x = volts x nominal gain, um).")
        self.a_load.on_update(safe(setter(("actuator", "load_kg"), self.a_load)))
        self.a_noise.on_update(safe(setter(("actuator", "noise_um"), self.a_noise)))
        self.a_sim.on_click(safe(self._on_record))

    def _on_record(self, _) -> None:
        rec = self._record_excitation()
        self.set_data(dict(name="simulated actuator record", source="actuator",
                           input_column="x = volts * gain", output_column="displacement",
                           dt=rec.dt, skip=rec.skip, lag=0), rec.x, rec.z)
        self.state.notify("Recorded", f"{rec.x.size} samples from the simulated actuator are "
                          "loaded; press Fit to identify a model.")

    # -- parameter sliders ---------------------------------------------------------------------
    def build_sliders(self) -> None:
        """(Re)build the sliders of the model's parameters and the mapping constant."""
        for h in self._param_widgets:
            h.remove()
        self._param_widgets = []
        doc = self.state.doc
        m = doc["model"]
        play, sat = m["play"], m["saturation"]
        amp = float(doc["excitation"]["amplitude"])
        r_top = max(1.5 * float(play["r"][-1]), 0.5 * amp, 1e-3)
        w_top = max(1.5 * max(abs(v) for v in play["w"]), 1e-3)
        with self.f_play:
            for i in range(len(play["r"])):
                if i > 0:
                    self._param_slider(f"r_{i}", ("model", "play", "r", i), 0.0, r_top,
                                       kind="threshold")
                self._param_slider(f"w_h{i}", ("model", "play", "w", i), -w_top, w_top)
        d_top = max(1.5 * float(sat["d"][-1]), 1e-3)
        if len(sat["d"]) > 1:
            d_top = max(d_top, 1.5 * (float(sat["d"][-1]) - float(sat["d"][-2])) + float(sat["d"][-1]))
        ws_top = max(1.5 * max(abs(v) for v in sat["w"]), 1e-3)
        with self.f_sat:
            for j in range(len(sat["d"])):
                if j > 0:
                    self._param_slider(f"d_{j}", ("model", "saturation", "d", j), 0.0, d_top,
                                       kind="threshold")
                self._param_slider(f"w_s{j}", ("model", "saturation", "w", j), -ws_top, ws_top)
        rate = m.get("rate", {}).get("c") if isinstance(m.get("rate"), dict) else None
        self.f_rate.visible = rate is not None
        if rate is not None:
            c_top = max(3.0 * max(abs(v) for v in rate), 1e-6)
            with self.f_rate:
                for i in range(len(rate)):
                    self._param_slider(f"c_{i}", ("model", "rate", "c", i), -c_top, c_top)
        with self.f_map:
            c = float(doc["mapping_c"])
            self._param_slider("c", ("mapping_c",), 1e-4, max(1.0, 2 * c), kind="positive")

    def _param_slider(self, label, path, lo, hi, *, kind="weight"):
        st = self.state
        value = float(st.get(path))
        lo, hi = min(lo, value), max(hi, value)
        step = (hi - lo) / 2000.0
        h = st.client.gui.add_slider(label, float(lo), float(hi), float(step), value)
        self._param_widgets.append(h)

        def changed(_):
            v = float(h.value)
            if kind == "threshold":
                seq = st.get(path[:-1])
                i = path[-1]
                lo_ok = float(seq[i - 1])
                hi_ok = float(seq[i + 1]) if i + 1 < len(seq) else np.inf
                gap = max(step, 1e-12)
                if not lo_ok < v < hi_ok:
                    v = float(min(max(v, lo_ok + gap), hi_ok - gap))
                    if lo_ok < v < hi_ok:
                        h.value = v  # thresholds stay increasing (r_0 = d_0 = 0 fixed)
                    return
            with st.lock:
                st.set(path, v)
            st.touch()

        h.on_update(st.safe(changed))
        return h

    def sync(self) -> None:
        """Show the current session's excitation, actuator and structure; rebuild the sliders."""
        d = self.state.doc
        ex, act, st = d["excitation"], d["actuator"], d["structure"]
        self.e_wave.value = ex["waveform"]
        self.e_amp.value = float(ex["amplitude"])
        self.e_off.value = float(ex["offset"])
        self.e_freq.value = float(ex["frequency_hz"])
        self.e_cyc.value = int(ex["cycles"])
        self.a_load.value = float(act["load_kg"])
        self.a_noise.value = float(act["noise_um"])
        self.n_play.value = int(st["n_play"])
        self.n_dz.value = int(st["n_deadzone"])
        self.spacing.value = st["spacing"]
        self.build_sliders()
