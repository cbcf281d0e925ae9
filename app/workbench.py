"""One browser tab's workbench: its widgets, its session state and its worker thread.

Wiring follows one rule: a callback only records what changed (under the tab's lock) and
wakes the tab's worker; the worker recomputes the views from the newest state, fast views
first, and starts over as soon as a newer state arrives, so bursts of slider events coalesce
and a slow view never holds back the others. Every tab has its own :class:`Workbench`, built
from ``client.gui`` and ``client.scene``, so tabs never share sliders.
"""

from __future__ import annotations

import base64
import copy
import json
import logging
import re
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import plotly.graph_objects as go
import viser

import pihyst
from pihyst import background, modelfile
from pihyst.data import MAX_BYTES, column, read_table
from pihyst.experiments import Cancelled, Context, get_experiment, list_experiments

from . import figures, views
from .session import WAVEFORMS, SessionError, SessionStore, json_ready
from .session import loads as session_loads
from .session import validate as session_validate

log = logging.getLogger("app")

AUTOSAVE_S = 3.0
# viser 1.1.1 sizes a Plotly element as height = width * aspect (its docstring says width
# / height); 0.68 gives a 600 px tall figure in the 900 px panel.
PLOT_ASPECT = 0.68
TALL_ASPECT = 1.15
STATIC = Path(__file__).resolve().parent.parent / "static"
_LOGO = STATIC / "logo.svg"
TITLEBAR = None if not _LOGO.exists() else {
    "buttons": None,
    "image": {"image_url_light": "data:image/svg+xml;base64,"
              + base64.b64encode(_LOGO.read_bytes()).decode(),
              "image_url_dark": None, "image_alt": "pihyst workbench", "href": None},
}
DATASETS = {
    "NTU P-885 (200 Hz)": dict(file="data/ntu_p885_identification.dat", input=1, output=5,
                               dt=1 / 200, input_unit="V", output_unit="um"),
    "SmartHysteresis 150 V, 1 Hz": dict(file="data/smarthysteresis_150v_1hz.csv", input=4,
                                        output=3, dt=2e-4, input_unit="V", output_unit="um"),
}


@dataclass
class View:
    """A figure in the plot panel and the function that computes it."""

    name: str
    compute: Callable[[views.Snapshot], tuple[Any, str]]
    keys: tuple[str, ...]
    plot: Any = None
    note: Any = None
    last_key: str | None = None


def _key(doc: dict, keys: tuple[str, ...]) -> str:
    return json.dumps([doc.get(k) for k in keys], sort_keys=True, default=str)


class Workbench:
    """The state and widgets of one browser tab.

    Parameters
    ----------
    client : viser.ClientHandle
    store : SessionStore
    initial : dict
        A validated session document to start from.
    """

    def __init__(self, client: viser.ClientHandle, store: SessionStore, initial: dict):
        self.client = client
        self.gui = client.gui
        self.store = store
        self.lock = threading.RLock()
        self.doc, self.arrays = self._split_arrays(initial)
        self.baseline = copy.deepcopy(initial)
        self.data_rev = 0
        self.results_rev = 0
        self.version = 0
        self.saved_version = 0
        self.wake = threading.Event()
        self.closed = threading.Event()
        self.cache: dict = {}
        self._param_widgets: list = []
        self.experiment = None
        self.uploaded: dict | None = None
        self.fitting = threading.Lock()
        self._build()
        self.worker = threading.Thread(target=self._work, name=f"wb-{client.client_id}", daemon=True)
        self.worker.start()
        self.autosaver = threading.Thread(target=self._autosave, name=f"as-{client.client_id}",
                                          daemon=True)
        self.touch()
        self.saved_version = self.version  # autosave only what the user changed
        self.autosaver.start()

    # -- state -------------------------------------------------------------------------------
    @staticmethod
    def _split_arrays(doc: dict) -> tuple[dict, dict]:
        """The document without its data samples, and the samples as arrays."""
        doc = copy.deepcopy(doc)
        d = doc.get("data")
        if not d:
            return doc, {}
        arrays = {"x": np.asarray(d["x"], dtype=float), "z": np.asarray(d["z"], dtype=float)}
        d["x"], d["z"] = [], []
        return doc, arrays

    def model(self):
        """The pihyst model of the current session (validated by ``pihyst.modelfile``)."""
        return modelfile.model_from_dict(self.doc["model"])

    def touch(self) -> None:
        """Record that the state changed and wake the worker."""
        with self.lock:
            self.version += 1
        self.wake.set()

    def snapshot(self) -> views.Snapshot:
        with self.lock:
            d = self.doc
            data = None if not d.get("data") else {k: v for k, v in d["data"].items()
                                                   if k not in ("x", "z")}
            return views.Snapshot(
                model=self.model(), excitation=dict(d["excitation"]),
                actuator=dict(d["actuator"]), mapping_c=float(d["mapping_c"]), data=data,
                fit=copy.deepcopy(d.get("fit")), arrays=self.arrays,
                rate_fit=d.get("rate_fit"), tracking=self._tracking_of(d),
            )

    @staticmethod
    def _tracking_of(doc: dict) -> dict | None:
        """The newest tracking experiment's table and traces in the session, if any."""
        for e in reversed(doc.get("experiments", [])):
            if e.get("traces"):
                return {"name": e["name"], "table": e["table"], "traces": e["traces"],
                        "selected": doc.get("tracking_signal"),
                        "protocol": doc.get("tracking_protocol", "steady")}
        return None

    # -- safety ------------------------------------------------------------------------------
    def notify(self, title: str, body: str, *, error: bool = False) -> None:
        self.client.add_notification(title, body, color="red" if error else "blue",
                                     auto_close_seconds=None if error else 6.0)

    def safe(self, fn: Callable) -> Callable:
        """Wrap a callback: errors become a notification; the app keeps running."""
        def run(event=None):
            try:
                fn(event)
            except (pihyst.PihystError, SessionError) as e:
                self.notify("Cannot do that", str(e), error=True)
            except Exception as e:  # a bug: report it in the tab and the log, keep serving
                log.error("callback failed:\n%s", traceback.format_exc())
                self.notify("Internal error", f"{type(e).__name__}: {e}", error=True)
        return run

    # -- layout ------------------------------------------------------------------------------
    def _build(self) -> None:
        gui = self.gui
        gui.configure_theme(
            titlebar_content=TITLEBAR, control_width="large", show_logo=False,
            show_share_button=False, brand_color=(31, 95, 168),
        )
        gui.main_panel.dock_right()
        gui.main_panel.set_width(400)
        gui.set_panel_label("pihyst workbench")
        self.title = gui.add_markdown("")
        self._build_session_folder()
        self.f_structure = gui.add_folder("Structure", expand_by_default=False)
        self.f_play = gui.add_folder("Play operators (r_i, w_hi)")
        self.f_sat = gui.add_folder("Dead-zone operators (d_j, w_sj)", expand_by_default=False)
        self.f_rate = gui.add_folder("Rate coefficients (c_i)", expand_by_default=False)
        self.f_map = gui.add_folder("Mapping constant c (eq. 23)", expand_by_default=False)
        self.f_exc = gui.add_folder("Excitation", expand_by_default=False)
        self.f_act = gui.add_folder("Simulated actuator", expand_by_default=False)
        self.f_data = gui.add_folder("Data and fit", expand_by_default=False)
        self.f_export = gui.add_folder("Export", expand_by_default=False)
        self._build_structure()
        self._build_excitation()
        self._build_actuator()
        self._build_data()
        self._build_export()
        self._build_parameters()
        self._build_plots()
        self._refresh_title()

    def _build_session_folder(self) -> None:
        gui = self.gui
        with gui.add_folder("Session"):
            self.s_name = gui.add_text("Session name", self.doc["name"])
            self.s_save = gui.add_button("Save session", icon=viser.Icon.DEVICE_FLOPPY)
            self.s_list = gui.add_dropdown("Saved sessions", self._session_names(),
                                           initial_value=self._initial_list_value())
            self.s_load = gui.add_button("Load selected session", icon=viser.Icon.FOLDER_OPEN)
            self.s_download = gui.add_button("Download session file", icon=viser.Icon.DOWNLOAD)
            self.s_upload = gui.add_upload_button("Open a session file", icon=viser.Icon.UPLOAD,
                                                  mime_type=".json,application/json")
            self.s_reset = gui.add_button("Reset to the loaded session", icon=viser.Icon.RESTORE)
        self.s_save.on_click(self.safe(self._on_save))
        self.s_load.on_click(self.safe(self._on_load))
        self.s_download.on_click(self.safe(self._on_download_session))
        self.s_upload.on_upload(self.safe(self._on_upload_session))
        self.s_reset.on_click(self.safe(lambda _: self.apply_session(self.baseline, "reset")))

    def _session_names(self) -> list[str]:
        return self.store.names() or [self.doc["name"]]

    def _initial_list_value(self) -> str:
        names = self._session_names()
        return self.doc["name"] if self.doc["name"] in names else names[0]

    def _build_structure(self) -> None:
        gui = self.gui
        st = self.doc["structure"]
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
        self.restructure.on_click(self.safe(self._on_restructure))

    def _build_excitation(self) -> None:
        gui = self.gui
        ex = self.doc["excitation"]
        with self.f_exc:
            self.e_wave = gui.add_dropdown("Waveform", WAVEFORMS, initial_value=ex["waveform"])
            self.e_amp = gui.add_number("Amplitude p-p", float(ex["amplitude"]), min=1e-6)
            self.e_off = gui.add_number("Minimum (offset)", float(ex["offset"]))
            self.e_freq = gui.add_number("Frequency (Hz)", float(ex["frequency_hz"]), min=1e-3)
            self.e_cyc = gui.add_slider("Periods", 1, 10, 1, int(ex["cycles"]))
        for h, key in ((self.e_wave, "waveform"), (self.e_amp, "amplitude"),
                       (self.e_off, "offset"), (self.e_freq, "frequency_hz"),
                       (self.e_cyc, "cycles")):
            h.on_update(self.safe(self._setter(("excitation", key), h)))

    def _build_actuator(self) -> None:
        gui = self.gui
        act = self.doc["actuator"]
        with self.f_act:
            self.a_load = gui.add_slider("Tip load (kg)", 0.0, 0.1, 0.001, float(act["load_kg"]))
            self.a_noise = gui.add_slider("Sensor noise (um rms)", 0.0, 0.05, 0.001,
                                          float(act["noise_um"]))
            self.a_sim = gui.add_button("Record the excitation on the actuator")
            gui.add_markdown("The 3D view shows the actuator's loops at 1-20 Hz stacked along "
                             "the rate axis (grey) with the model on the same inputs (blue). "
                             "Recording loads the excitation's response as measured data "
                             "(input x = volts x nominal gain, um).")
        self.a_load.on_update(self.safe(self._setter(("actuator", "load_kg"), self.a_load)))
        self.a_noise.on_update(self.safe(self._setter(("actuator", "noise_um"), self.a_noise)))
        self.a_sim.on_click(self.safe(self._on_record))

    def _build_data(self) -> None:
        gui = self.gui
        with self.f_data:
            self.d_quick = {}
            for label in DATASETS:
                if (STATIC / DATASETS[label]["file"]).exists():
                    self.d_quick[label] = gui.add_button(f"Load {label}")
            self.d_upload = gui.add_upload_button(
                "Upload CSV / whitespace table", icon=viser.Icon.UPLOAD,
                mime_type=".csv,.txt,.dat,.tsv,text/csv,text/plain")
            self.d_in = gui.add_dropdown("Input column", ("-",))
            self.d_out = gui.add_dropdown("Output column", ("-",))
            self.d_dt = gui.add_number("Sample period dt (s)", 1e-3, min=1e-9, step=1e-6)
            self.d_use = gui.add_button("Use these columns")
            self.d_skip = gui.add_number("Skip samples", 0, min=0, step=1)
            self.d_lag = gui.add_text("Lag (samples or auto)", "auto")
            self.d_xoff = gui.add_text("Input offset (number or auto)", "auto")
            self.d_mode = gui.add_dropdown("Mode", ("invertible", "unconstrained"))
            self.d_fit = gui.add_button("Fit", icon=viser.Icon.PLAYER_PLAY)
            self.d_clear = gui.add_button("Clear data")
            self.d_status = gui.add_markdown(self._data_status())
        for label, btn in self.d_quick.items():
            btn.on_click(self.safe(lambda _, label=label: self._load_dataset(label)))
        self.d_upload.on_upload(self.safe(self._on_upload_data))
        self.d_use.on_click(self.safe(self._on_use_columns))
        self.d_fit.on_click(self.safe(self._on_fit))
        self.d_clear.on_click(self.safe(self._on_clear_data))

    def _build_export(self) -> None:
        gui = self.gui
        with self.f_export:
            self.x_prefix = gui.add_text("C prefix", "pihyst")
            items = (("Model file (JSON)", self._export_model),
                     ("Inverse model file (JSON)", self._export_inverse),
                     ("C header", self._export_c), ("Parameters (CSV)", self._export_csv))
            for label, fn in items:
                b = gui.add_button(label, icon=viser.Icon.DOWNLOAD)
                b.on_click(self.safe(fn))

    # -- parameter sliders ---------------------------------------------------------------
    def _build_parameters(self) -> None:
        """(Re)build the sliders of the model's parameters and the mapping constant."""
        for h in self._param_widgets:
            h.remove()
        self._param_widgets = []
        m = self.doc["model"]
        play, sat = m["play"], m["saturation"]
        amp = float(self.doc["excitation"]["amplitude"])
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
            c = float(self.doc["mapping_c"])
            self._param_slider("c", ("mapping_c",), 1e-4, max(1.0, 2 * c), kind="positive")

    def _param_slider(self, label, path, lo, hi, *, kind="weight"):
        value = float(self._get(path))
        lo, hi = min(lo, value), max(hi, value)
        step = (hi - lo) / 2000.0
        h = self.gui.add_slider(label, float(lo), float(hi), float(step), value)
        self._param_widgets.append(h)

        def changed(_):
            v = float(h.value)
            if kind == "threshold":
                seq = self._get(path[:-1])
                i = path[-1]
                lo_ok = float(seq[i - 1])
                hi_ok = float(seq[i + 1]) if i + 1 < len(seq) else np.inf
                gap = max(step, 1e-12)
                if not lo_ok < v < hi_ok:
                    v = float(min(max(v, lo_ok + gap), hi_ok - gap))
                    if lo_ok < v < hi_ok:
                        h.value = v  # thresholds stay increasing (r_0 = d_0 = 0 fixed)
                    return
            with self.lock:
                self._set(path, v)
            self.touch()

        h.on_update(self.safe(changed))
        return h

    def _get(self, path):
        node = self.doc
        for p in path:
            node = node[p]
        return node

    def _set(self, path, value) -> None:
        node = self.doc
        for p in path[:-1]:
            node = node[p]
        node[path[-1]] = value

    def _setter(self, path, handle) -> Callable:
        def changed(_):
            v = handle.value
            if isinstance(v, float) and not np.isfinite(v):
                raise pihyst.PihystError(f"{path[-1]} must be a finite number; got {v}")
            with self.lock:
                self._set(path, v)
            self.touch()
        return changed

    # -- plot panel ------------------------------------------------------------------------
    def _build_plots(self) -> None:
        gui = self.gui
        self.panel = gui.add_panel()
        self.views: list[View] = [
            View("Loop", views.loop_view, ("model", "excitation", "data", "data_rev", "fit")),
            View("Loading curve", views.loading_view, ("model", "excitation")),
            View("Inverse", views.inverse_view, ("model", "excitation")),
            View("Mapping (z-y)", views.mapping_view, ("model", "excitation", "mapping_c")),
            View("Rate", views.rate_view, ("model", "results")),
            View("Tracking", views.tracking_view, ("results", "tracking_signal",
                                                   "tracking_protocol")),
        ]
        for v in self.views:
            with self.panel.add_tab(v.name):
                if v.name == "Rate":
                    self.r_identify = gui.add_button("Identify rate dependence on the actuator")
                    self.r_use = gui.add_button("Use the identified rate-dependent model",
                                                disabled=not self.doc.get("rate_model"))
                if v.name == "Tracking":
                    self.t_signal = gui.add_dropdown("Signal", ("-",))
                    self.t_protocol = gui.add_dropdown("Protocol", ("steady", "from-rest"))
                v.note = gui.add_markdown("")
                aspect = TALL_ASPECT if v.name.startswith("Mapping") else PLOT_ASPECT
                v.plot = gui.add_plotly(figures.message(v.name, "computing..."), aspect=aspect,
                                        config={"displaylogo": False, "responsive": True})
        with self.panel.add_tab("Experiments"):
            self._build_experiments()
        self.r_identify.on_click(self.safe(self._on_identify_rate))
        self.r_use.on_click(self.safe(self._on_use_rate_model))
        self.t_signal.on_update(self.safe(self._setter(("tracking_signal",), self.t_signal)))
        self.t_protocol.on_update(self.safe(self._setter(("tracking_protocol",), self.t_protocol)))
        self.panel.dock_left()
        self.panel.set_width(900)
        scene = self.client.scene
        scene.set_up_direction("+z")
        scene.add_grid("/grid", width=20.0, height=20.0, plane="xy", cell_size=1.0,
                       position=(7.5, 7.5, 0.0))
        self.client.camera.position = (44.0, -30.0, 28.0)
        self.client.camera.look_at = (7.5, 7.5, 6.0)

    def _draw_stack(self, s: views.Snapshot) -> None:
        loops = views.rate_stack(s, self.cache)
        um = s.units == ("um", "um")
        scale = (1.0, 15.0 / (np.pi * 12.5 * views.STACK_FREQUENCIES[-1]), 1.0)
        meas = figures.rate_stack_segments([(r, x, z) for r, x, z, _ in loops], scale=scale)
        scene = self.client.scene
        scene.add_line_segments("/stack/measured", meas, colors=(140, 140, 140), line_width=1.5)
        if um:
            mod = figures.rate_stack_segments([(r, x, m) for r, x, _, m in loops], scale=scale)
            scene.add_line_segments("/stack/model", mod, colors=(31, 95, 168), line_width=2.5)
        for rate, x, _, _ in loops:
            scene.add_label(f"/stack/label_{int(rate)}", f"{rate:.0f} um/s",
                            position=(float(x.max()) + 1.0, rate * scale[1], 0.0))

    # -- worker ------------------------------------------------------------------------------
    def _work(self) -> None:
        while not self.closed.is_set():
            if not self.wake.wait(timeout=0.5):
                continue
            self.wake.clear()
            with self.lock:
                version = self.version
                doc_view = {k: self.doc.get(k) for k in
                            ("model", "excitation", "data", "fit", "actuator", "mapping_c",
                             "tracking_signal", "tracking_protocol")}
                doc_view["data_rev"] = self.data_rev
                doc_view["results"] = self.results_rev
            try:
                snap = self.snapshot()
            except pihyst.PihystError as e:
                self.notify("Model not valid", str(e), error=True)
                continue
            for v in self.views:
                if self.version != version or self.closed.is_set():
                    break
                key = _key(doc_view, v.keys)
                if key == v.last_key:
                    continue
                self._draw(v, snap)
                v.last_key = key
            else:
                if self.version == version:
                    self._draw_stack_safe(snap)

    def _draw(self, v: View, snap: views.Snapshot) -> None:
        if v.name == "Tracking" and snap.tracking:
            signals = sorted({k.split(" | ")[0] for k in snap.tracking["traces"]})
            if tuple(self.t_signal.options) != tuple(signals):
                self.t_signal.options = signals
        try:
            fig, note = v.compute(snap)
        except pihyst.PihystError as e:
            fig, note = figures.message(v.name, "not available for this model"), f"**{e}**"
        except Exception as e:
            log.error("view %s failed:\n%s", v.name, traceback.format_exc())
            fig, note = figures.message(v.name, "failed"), f"**Internal error:** {e}"
        with self.client.atomic():
            v.plot.figure = fig
            v.note.content = note

    def _draw_stack_safe(self, snap) -> None:
        key = _key({"m": snap.model.to_dict(), "a": snap.actuator}, ("m", "a"))
        if key == self.cache.get("stack_key"):
            return
        try:
            self._draw_stack(snap)
            self.cache["stack_key"] = key
        except pihyst.PihystError as e:
            log.info("3D stack not drawn: %s", e)

    def close(self) -> None:
        self.closed.set()
        self.wake.set()

    # -- title and status ---------------------------------------------------------------
    def _refresh_title(self) -> None:
        try:
            m = self.model()
            kind = m.kind
            cond = "well-conditioned" if m.is_well_conditioned else "**ill-conditioned**"
            sizes = f"{m.n_play} play + {m.n_deadzone} dead-zone"
        except pihyst.PihystError:
            kind, cond, sizes = "invalid model", "", ""
        desc = self.doc.get("description", "")
        self.title.content = (f"**Session `{self.doc['name']}`** ({kind}, {sizes}; {cond})"
                              + (f"\n\n{desc}" if desc else ""))

    def _data_status(self) -> str:
        d = self.doc.get("data")
        if not d:
            return "No data loaded."
        n = len(self.arrays.get("x", ()))
        return (f"**{d.get('name', 'data')}**: {n} samples, dt = {d['dt']:g} s, input column "
                f"{d.get('input_column', '?')}, output column {d.get('output_column', '?')}.")

    # -- session callbacks ---------------------------------------------------------------
    def current_doc(self) -> dict:
        """The session as a document (data arrays included)."""
        with self.lock:
            doc = copy.deepcopy(self.doc)
            if doc.get("data"):
                doc["data"]["x"] = self.arrays["x"].tolist()
                doc["data"]["z"] = self.arrays["z"].tolist()
        return doc

    def _on_save(self, _) -> None:
        name = self.s_name.value.strip()
        doc = self.current_doc()
        doc["name"] = name
        self.model()  # refuse to save a model pihyst cannot load
        path = self.store.save(name, doc)
        with self.lock:
            self.doc["name"] = name
            self.saved_version = self.version
        self.s_list.options = self._session_names()
        self.s_list.value = name
        self._refresh_title()
        self.notify("Session saved", f"Saved as {path.name}.")

    def _on_load(self, _) -> None:
        doc = self.store.load(self.s_list.value)
        self.apply_session(doc, "loaded")

    def _on_download_session(self, _) -> None:
        from .session import dumps

        doc = self.current_doc()
        self.client.send_file_download(f"{doc['name']}.session.json", dumps(doc).encode())

    def _on_upload_session(self, _) -> None:
        f = self.s_upload.value
        if len(f.content) > MAX_BYTES:
            raise SessionError(f"{f.name} is {len(f.content) / 2**20:.1f} MB; the limit is "
                               f"{MAX_BYTES // 2**20} MB")
        try:
            doc = session_loads(f.content)
        except SessionError as e:
            raise SessionError(f"{f.name}: {e}. Nothing was changed.") from None
        self.apply_session(doc, f"opened from {f.name}")

    def apply_session(self, doc: dict, how: str) -> None:
        """Replace this tab's state with a session; a bad one changes nothing."""
        doc = session_validate(doc)
        try:
            modelfile.model_from_dict(doc["model"])
            if doc.get("rate_model"):
                modelfile.model_from_dict(doc["rate_model"])
        except pihyst.PihystError as e:
            raise SessionError(f"session {doc['name']!r} holds an invalid model: {e}. "
                               "Nothing was changed.") from None
        new_doc, arrays = self._split_arrays(doc)
        with self.lock:
            self.doc = new_doc
            self.baseline = copy.deepcopy(doc)
            self.arrays = arrays
            self.data_rev += 1
            self.results_rev += 1
            for v in self.views:
                v.last_key = None
        self._sync_widgets()
        self.touch()
        self.notify("Session " + how, f"Session {doc['name']!r} {how}.")

    def _sync_widgets(self) -> None:
        d = self.doc
        with self.client.atomic():
            self.s_name.value = d["name"]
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
            self._build_parameters()
            self.d_status.content = self._data_status()
            self.x_results.options = self._result_names()
            self.x_results.value = self._result_names()[-1]
            self.r_use.disabled = not d.get("rate_model")
            self._refresh_title()

    def _autosave(self) -> None:
        while not self.closed.wait(AUTOSAVE_S):
            if self.version == self.saved_version:
                continue
            version = self.version
            try:
                doc = self.current_doc()
                name = "autosave-" + doc["name"]
                doc["name"] = name[:64]
                self.store.save(name[:64], doc)
                self.saved_version = version
            except (pihyst.PihystError, SessionError, OSError) as e:
                log.warning("autosave failed: %s", e)

    # -- structure ----------------------------------------------------------------------
    def _reference_record(self) -> tuple[np.ndarray, np.ndarray, float, int, str]:
        """The record a structure change refits to: the data, else the actuator at the excitation."""
        if self.doc.get("data"):
            d = self.doc["data"]
            return self.arrays["x"], self.arrays["z"], float(d["dt"]), int(d.get("skip", 0)), \
                "the loaded data"
        x, z, dt, skip = self._record_excitation()
        return x, z, dt, skip, "a simulated actuator record of the excitation"

    def _record_excitation(self) -> tuple[np.ndarray, np.ndarray, float, int]:
        from pihyst.actuator import Actuator

        snap = self.snapshot()
        act = Actuator(views.actuator_params(snap.actuator))
        ex = dict(snap.excitation, cycles=max(int(snap.excitation["cycles"]), 2) + 1)
        dt = act.params.dt
        n = round(ex["cycles"] / (ex["frequency_hz"] * dt))
        t = np.arange(n) * dt
        x = views.excitation_signal(ex)(t)
        run = act.run(x / act.nominal_gain_um_per_v, seed=1)
        skip = round(1.0 / (ex["frequency_hz"] * dt))
        return x, run.displacement_um, dt, skip

    def _on_restructure(self, _) -> None:
        x, z, dt, skip, what = self._reference_record()
        n_play, n_dz = int(self.n_play.value), int(self.n_dz.value)
        if not self.fitting.acquire(blocking=False):
            raise pihyst.PihystError("a fit is already running in this tab; wait for it")
        try:
            res = pihyst.fit(x, z, n_play=n_play, n_deadzone=n_dz, spacing=self.spacing.value,
                             mode=self.mode.value, skip=skip, dt=dt, lag="auto", max_lag=20,
                             input_unit=self.doc["model"]["units"]["input"],
                             output_unit=self.doc["model"]["units"]["output"])
        finally:
            self.fitting.release()
        with self.lock:
            self.doc["structure"].update(n_play=n_play, n_deadzone=n_dz,
                                         spacing=self.spacing.value, mode=self.mode.value)
            self.doc["model"] = res.model.to_dict()
            if self.doc.get("data"):
                self.doc["fit"] = res.summary()
                self.doc["data"]["lag"] = res.lag
        self._build_parameters()
        self._refresh_title()
        self.touch()
        self.notify("Structure rebuilt", f"Refitted {n_play} play + {n_dz} dead-zone operators to "
                    f"{what}: rmse {res.train_rmse:.4g} ({res.train_rmse_pct:.3f} % of range).")

    # -- data ---------------------------------------------------------------------------------
    def _on_record(self, _) -> None:
        x, z, dt, skip = self._record_excitation()
        self._set_data(dict(name="simulated actuator record", source="actuator",
                            input_column="x = volts * gain", output_column="displacement",
                            dt=dt, skip=skip, lag=0), x, z)
        self.notify("Recorded", f"{x.size} samples from the simulated actuator are loaded; "
                    "press Fit to identify a model.")

    def _set_data(self, meta: dict, x: np.ndarray, z: np.ndarray) -> None:
        with self.lock:
            self.doc["data"] = dict(meta, x=[], z=[])
            self.doc["fit"] = None
            self.arrays = {"x": np.asarray(x, dtype=float), "z": np.asarray(z, dtype=float)}
            self.data_rev += 1
        self.d_skip.value = int(meta.get("skip", 0))
        self.d_status.content = self._data_status()
        self.touch()

    def _load_dataset(self, label: str) -> None:
        spec = DATASETS[label]
        path = STATIC / spec["file"]
        df = read_table(path)
        x, _ = column(df, spec["input"], role="input column")
        z, _ = column(df, spec["output"], role="output column")
        self._set_data(dict(name=label, source=f"static/{spec['file']}",
                            input_column=spec["input"], output_column=spec["output"],
                            dt=spec["dt"], skip=0, lag=0, input_unit=spec["input_unit"],
                            output_unit=spec["output_unit"]), x, z)
        self.d_dt.value = float(spec["dt"])
        self.notify("Data loaded", f"{label}: {x.size} samples. Press Fit to identify a model.")

    def _on_upload_data(self, _) -> None:
        f = self.d_upload.value
        if len(f.content) > MAX_BYTES:
            raise pihyst.DataError(f"{f.name} is {len(f.content) / 2**20:.1f} MB; uploads are "
                                   f"limited to {MAX_BYTES // 2**20} MB. Decimate or trim it.")
        df = read_table(f.content, name=f.name)
        usable, problems = [], []
        for c in df.columns:
            try:
                column(df, c)
                usable.append(c)
            except pihyst.DataError as e:
                problems.append(str(e))
        if len(usable) < 2:
            raise pihyst.DataError(
                f"{f.name} has {len(usable)} numeric column(s); a record needs an input and an "
                "output column. " + " ".join(problems[:3]))
        self.uploaded = {"name": f.name, "table": df}
        self.d_in.options = usable
        self.d_out.options = usable
        self.d_in.value = usable[0]
        self.d_out.value = usable[1]
        note = f"**{f.name}**: {df.shape[0]} rows; numeric columns {', '.join(usable)}."
        if problems:
            note += " Not usable: " + " ".join(problems)
        self.d_status.content = note + " Pick the columns and press *Use these columns*."
        if problems:
            self.notify("Some columns are not numeric", " ".join(problems), error=True)

    def _on_use_columns(self, _) -> None:
        if self.uploaded is None:
            raise pihyst.DataError("upload a table first")
        df = self.uploaded["table"]
        x, xn = column(df, self.d_in.value, role="input column")
        z, zn = column(df, self.d_out.value, role="output column")
        dt = float(self.d_dt.value)
        if not (np.isfinite(dt) and dt > 0):
            raise pihyst.DataError(f"the sample period must be positive; got {dt}")
        self._set_data(dict(name=self.uploaded["name"], source="upload", input_column=xn,
                            output_column=zn, dt=dt, skip=0, lag=0), x, z)

    def _on_clear_data(self, _) -> None:
        with self.lock:
            self.doc["data"] = None
            self.doc["fit"] = None
            self.arrays = {}
            self.data_rev += 1
        self.d_status.content = self._data_status()
        self.touch()

    def _on_fit(self, _) -> None:
        if not self.doc.get("data"):
            raise pihyst.DataError("load or upload data first (or record the actuator)")
        lag_text = self.d_lag.value.strip().lower()
        if lag_text == "auto":
            lag: int | str = "auto"
        elif re.fullmatch(r"\d+", lag_text):
            lag = int(lag_text)
        else:
            raise pihyst.DataError(f"lag must be a whole number of samples or 'auto'; got {lag_text!r}")
        xo = self.d_xoff.value.strip().lower()
        try:
            x_offset: float | str = "auto" if xo == "auto" else float(xo)
        except ValueError:
            raise pihyst.DataError(f"input offset must be a number or 'auto'; got {xo!r}") from None
        d = self.doc["data"]
        skip = int(self.d_skip.value)
        if not self.fitting.acquire(blocking=False):
            raise pihyst.PihystError("a fit is already running in this tab; wait for it")
        note = self.client.add_notification(
            "Fitting", f"identifying the model on {len(self.arrays['x'])} samples"
            + (" (automatic lag: one fit per candidate lag)..." if lag == "auto" else "..."),
            loading=True, with_close_button=False)
        try:
            res = pihyst.fit(
                self.arrays["x"], self.arrays["z"], n_play=int(self.n_play.value),
                n_deadzone=int(self.n_dz.value), mode=self.d_mode.value,
                spacing=self.spacing.value, lag=lag, max_lag=50, skip=skip, x_offset=x_offset,
                dt=float(d["dt"]), input_unit=d.get("input_unit", "um"),
                output_unit=d.get("output_unit", "um"))
        finally:
            note.remove()
            self.fitting.release()
        with self.lock:
            self.doc["model"] = res.model.to_dict()
            self.doc["fit"] = res.summary()
            self.doc["data"].update(lag=res.lag, skip=skip)
            self.doc["structure"].update(n_play=res.model.n_play, n_deadzone=res.model.n_deadzone,
                                         spacing=self.spacing.value, mode=self.d_mode.value)
        self._build_parameters()
        self._refresh_title()
        self.touch()
        s = res.summary()
        self.notify("Fit done", f"rmse {s['train_rmse']:.4g} ({s['train_rmse_pct']:.3f} % of "
                    f"range), max error {s['train_max_error']:.4g}; lag {res.lag} samples.")

    # -- experiments ---------------------------------------------------------------------------
    def _build_experiments(self) -> None:
        gui = self.gui
        self.catalog = list_experiments()
        names = list(self.catalog)
        self.x_name = gui.add_dropdown("Experiment", names,
                                       initial_value="table1" if "table1" in names else names[0])
        self.x_desc = gui.add_markdown(self.catalog[self.x_name.value])
        self.x_quick = gui.add_checkbox("Quick run", False,
                                        hint="1 repeat, 1 s scored windows, the first 2 signals")
        self.x_repeats = gui.add_number(
            "Repeats", 0, min=0, max=1000, step=1,
            hint="repeats of every condition; 0 keeps the experiment's own (table1: 3, table2: 7)")
        self.x_bench = gui.add_checkbox(
            "Session's load and noise", False,
            hint="run on the experiment's own bench with this session's tip load and sensor "
                 "noise (table5's heavy load, for one, is then replaced)")
        self.x_start = gui.add_button("Start experiment", icon=viser.Icon.PLAYER_PLAY)
        self.x_cancel = gui.add_button("Cancel experiment", icon=viser.Icon.PLAYER_STOP,
                                       color="red", disabled=True)
        self.x_progress = gui.add_progress_bar(0.0)
        self.x_status = gui.add_markdown("No experiment running. Each experiment runs on its "
                                         "own simulated bench unless *Session's load and "
                                         "noise* is ticked.")
        self.x_table = gui.add_markdown("")
        self.x_results = gui.add_dropdown("Results kept in this session", self._result_names())
        self.x_plot = gui.add_plotly(figures.message("Experiment", "no result yet"),
                                     aspect=PLOT_ASPECT, config={"displaylogo": False})
        self.x_name.on_update(self.safe(
            lambda _: setattr(self.x_desc, "content", self.catalog[self.x_name.value])))
        self.x_start.on_click(self.safe(self._on_start_experiment))
        self.x_cancel.on_click(self.safe(self._on_cancel_experiment))
        self.x_results.on_update(self.safe(lambda _: self._show_result()))
        self._show_result()

    def _result_names(self) -> list[str]:
        names = [f"{i + 1}: {e['name']}" for i, e in enumerate(self.doc.get("experiments", []))]
        return names or ["-"]

    def _show_result(self) -> None:
        exps = self.doc.get("experiments", [])
        sel = self.x_results.value
        if not exps or sel == "-":
            self.x_table.content = ""
            return
        e = exps[int(sel.split(":")[0]) - 1]
        self.x_table.content = f"**{e['name']}** ({e['finished_at']}):\n\n" + figures.table_markdown(
            e["table"], [c for c in e["table"][0] if c != "experiment"] if e["table"] else [])
        if e.get("figure"):
            self.x_plot.figure = go.Figure(e["figure"])

    def _spec(self):
        spec = get_experiment(self.x_name.value)
        if self.x_bench.value:
            act = self.doc["actuator"]
            spec = spec.replace(actuator=spec.actuator.replace(
                load_kg=float(act["load_kg"]), noise_um=float(act["noise_um"])))
        if self.x_quick.value and spec.kind == "tracking":
            spec = spec.replace(repeats=1, duration_s=1.0, lead_in_s=0.5, signals=spec.signals[:2])
        if int(self.x_repeats.value) > 0:
            spec = spec.replace(repeats=int(self.x_repeats.value))
        return spec

    def _on_start_experiment(self, _) -> None:
        if self.experiment is not None and not self.experiment.done:
            raise pihyst.PihystError("an experiment is already running in this tab; cancel it first")
        spec = self._spec()
        self.experiment = background.start(spec)
        self.x_start.disabled = True
        self.x_cancel.disabled = False
        self.x_progress.value = 0.0
        self.x_progress.animated = True
        self.x_status.content = f"Running **{spec.name}**..."
        threading.Thread(target=self._watch, args=(self.experiment,), daemon=True,
                         name=f"exp-{self.client.client_id}").start()

    def _on_cancel_experiment(self, _) -> None:
        if self.experiment is not None:
            self.experiment.cancel()
            self.x_status.content = "Cancelling..."

    def _watch(self, handle) -> None:
        """Show a background run's progress and partial table until it ends."""
        shown = -1
        while not handle.wait(0.25) and not self.closed.is_set():
            part = handle.partial()
            with self.client.atomic():
                self.x_progress.value = round(100.0 * handle.progress, 1)
                if len(part) != shown:
                    shown = len(part)
                    self.x_status.content = (f"Running **{handle.spec.name}**: "
                                             f"{100 * handle.progress:.0f} % done, {shown} "
                                             "condition(s) finished.")
                    self.x_table.content = self._partial_markdown(part)
        if self.closed.is_set():
            handle.cancel()
            return
        self.x_start.disabled = False
        self.x_cancel.disabled = True
        self.x_progress.animated = False
        if handle.status == "done":
            self._keep_result(handle.result())
        elif handle.status == "cancelled":
            part = handle.partial()
            self.x_status.content = (f"**{handle.spec.name} cancelled** after {len(part)} "
                                     "condition(s); nothing was kept.")
        else:
            self.x_status.content = f"**{handle.spec.name} failed:** {handle.error}"
            self.notify("Experiment failed", str(handle.error), error=True)

    @staticmethod
    def _partial_markdown(table) -> str:
        if table is None or len(table) == 0:
            return ""
        cols = [c for c in table.columns if c not in ("experiment",)]
        return "Partial results:\n\n" + figures.table_markdown(json_ready(table.to_dict("records")), cols)

    def _keep_result(self, result) -> None:
        traces = {}
        for (signal, ctrl, protocol), tr in list(result.traces.items())[:24]:
            t, d, m = figures.decimate(tr["t"], tr["desired"], tr["measured"], n=800)
            traces[f"{signal} | {protocol} | {ctrl}"] = {
                "t": t.tolist(), "desired": d.tolist(), "measured": m.tolist()}
        entry = {
            "name": result.spec.name, "status": "done",
            "finished_at": time.strftime("%Y-%m-%d %H:%M:%S"),
            "spec": json_ready(result.spec.to_dict()),
            "table": json_ready(result.table.to_dict("records")),
            "info": json_ready(result.info),
            "figure": json.loads(result.figure().to_json()),
            "traces": traces,
        }
        rate = result.info.get("rate_identification")
        with self.lock:
            self.doc.setdefault("experiments", []).append(entry)
            if rate is not None:
                self.doc["rate_fit"] = json_ready({
                    "n_play": len(rate["c"]), "rates": rate["rates_um_s"],
                    "slopes_per_rate": rate["slopes"], "intercepts": rate["intercepts"],
                    "coefficients": rate["c"], "r_squared": rate["r2"]})
            self.results_rev += 1
        self.x_results.options = self._result_names()
        self.x_results.value = self._result_names()[-1]
        self._show_result()
        self.x_progress.value = 100.0
        self.x_status.content = (f"**{result.spec.name} done** in "
                                 f"{result.info.get('wall_time_s', 0.0):.1f} s; kept in the session.")
        self.touch()

    def _on_identify_rate(self, _) -> None:
        note = self.client.add_notification("Rate identification", "triangles at 25-750 um/s on "
                                            "the simulated actuator...", loading=True,
                                            with_close_button=False)
        try:
            spec = get_experiment("rate-identification").replace(
                actuator=views.actuator_params(self.doc["actuator"]))
            rf = Context(spec, Cancelled(self.closed.is_set)).rate_fit
        finally:
            note.remove()
        with self.lock:
            self.doc["rate_fit"] = json_ready(rf.summary())
            self.doc["rate_model"] = rf.model.to_dict()
            self.results_rev += 1
        self.r_use.disabled = False
        self.touch()
        self.notify("Rate dependence identified", "R^2 per slope: "
                    + ", ".join(f"{v:.3f}" for v in rf.r_squared))

    def _on_use_rate_model(self, _) -> None:
        if not self.doc.get("rate_model"):
            raise pihyst.PihystError("identify the rate dependence first")
        with self.lock:
            self.doc["model"] = copy.deepcopy(self.doc["rate_model"])
        self._build_parameters()
        self._refresh_title()
        self.touch()

    # -- export ------------------------------------------------------------------------------
    def _export_model(self, _) -> None:
        self.client.send_file_download(f"{self.doc['name']}.model.json",
                                       modelfile.dumps(self.model()).encode())

    def _export_inverse(self, _) -> None:
        self.client.send_file_download(f"{self.doc['name']}.inverse.json",
                                       modelfile.dumps(self.model().inverse()).encode())

    def _export_c(self, _) -> None:
        from pihyst.export import export_c

        prefix = self.x_prefix.value.strip()
        self.client.send_file_download(f"{prefix}.h", export_c(self.model(), prefix).encode())

    def _export_csv(self, _) -> None:
        from pihyst.export import parameters_csv

        self.client.send_file_download(f"{self.doc['name']}.parameters.csv",
                                       parameters_csv(self.model()).encode())

