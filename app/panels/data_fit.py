"""The *Data and fit* folder: bundled datasets, uploaded tables, their columns, and the fit."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import viser

import pihyst
import pihyst.datasets
from pihyst.alignment import parse_lag
from pihyst.data import MAX_BYTES, column, read_table
from pihyst.modelfile import model_to_dict

from ..state import TabState

#: The shipped real records (pihyst.datasets) by the label of their button.
DATASETS = {"NTU P-885 (200 Hz)": "ntu-p885", "SmartHysteresis 150 V, 1 Hz": "smarthysteresis-150v-1hz"}


def parse_offset(value: str) -> float | str:
    """The input offset typed in the *Input offset (number or auto)* box."""
    xo = value.strip().lower()
    try:
        return "auto" if xo == "auto" else float(xo)
    except ValueError:
        raise pihyst.DataError(f"input offset must be a number or 'auto'; got {xo!r}") from None


class DataFitPanel:
    """The *Data and fit* folder.

    Parameters
    ----------
    state : TabState
    structure : returns the operator counts and spacing to fit with (the *Structure* folder's
        ``n_play``, ``n_deadzone`` and ``spacing``).
    model_replaced : called after a fit replaced the model.
    """

    def __init__(self, state: TabState, *, structure: Callable[[], dict],
                 model_replaced: Callable[[], None]):
        self.state = state
        self.structure = structure
        self.model_replaced = model_replaced
        self.uploaded: dict | None = None
        self.f_data = state.client.gui.add_folder("Data and fit", expand_by_default=False)

    def build(self) -> None:
        """Fill the folder."""
        gui = self.state.client.gui
        safe = self.state.safe
        with self.f_data:
            self.d_quick = {}
            for label in DATASETS:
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
            btn.on_click(safe(lambda _, label=label: self._load_dataset(label)))
        self.d_upload.on_upload(safe(self._on_upload_data))
        self.d_use.on_click(safe(self._on_use_columns))
        self.d_fit.on_click(safe(self._on_fit))
        self.d_clear.on_click(safe(self._on_clear_data))

    def _data_status(self) -> str:
        d = self.state.doc.get("data")
        if not d:
            return "No data loaded."
        n = len(self.state.arrays.get("x", ()))
        return (f"**{d.get('name', 'data')}**: {n} samples, dt = {d['dt']:g} s, input column "
                f"{d.get('input_column', '?')}, output column {d.get('output_column', '?')}.")

    def sync(self) -> None:
        """Show the current session's data."""
        self.d_status.content = self._data_status()

    def set_data(self, meta: dict, x: np.ndarray, z: np.ndarray) -> None:
        """Load ``x, z`` with ``meta`` as the session's data and show it."""
        self.state.set_data(meta, x, z)
        self.d_skip.value = int(meta.get("skip", 0))
        self.d_status.content = self._data_status()
        self.state.touch()

    def _load_dataset(self, label: str) -> None:
        rec = pihyst.datasets.load(DATASETS[label])
        x, z, info = rec.x, rec.z, rec.info
        self.set_data(dict(name=label, source=f"static/data/{info.file}",
                           input_column=info.input_col, output_column=info.output_col,
                           dt=info.dt, skip=0, lag=0, input_unit=info.input_unit,
                           output_unit=info.output_unit), x, z)
        self.d_dt.value = float(info.dt)
        self.state.notify("Data loaded", f"{label}: {x.size} samples. Press Fit to identify a model.")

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
            self.state.notify("Some columns are not numeric", " ".join(problems), error=True)

    def _on_use_columns(self, _) -> None:
        if self.uploaded is None:
            raise pihyst.DataError("upload a table first")
        df = self.uploaded["table"]
        x, xn = column(df, self.d_in.value, role="input column")
        z, zn = column(df, self.d_out.value, role="output column")
        dt = float(self.d_dt.value)
        if not (np.isfinite(dt) and dt > 0):
            raise pihyst.DataError(f"the sample period must be positive; got {dt}")
        self.set_data(dict(name=self.uploaded["name"], source="upload", input_column=xn,
                           output_column=zn, dt=dt, skip=0, lag=0), x, z)

    def _on_clear_data(self, _) -> None:
        self.state.clear_data()
        self.d_status.content = self._data_status()
        self.state.touch()

    def _on_fit(self, _) -> None:
        st = self.state
        if not st.doc.get("data"):
            raise pihyst.DataError("load or upload data first (or record the actuator)")
        lag = parse_lag(self.d_lag.value, max_lag=50)
        x_offset = parse_offset(self.d_xoff.value)
        d = st.doc["data"]
        skip = int(self.d_skip.value)
        structure = self.structure()
        if not st.fitting.acquire(blocking=False):
            raise pihyst.PihystError("a fit is already running in this tab; wait for it")
        note = st.client.add_notification(
            "Fitting", f"identifying the model on {len(st.arrays['x'])} samples"
            + (" (automatic lag: one fit per candidate lag)..." if lag == "auto" else "..."),
            loading=True, with_close_button=False)
        try:
            res = pihyst.fit(
                st.arrays["x"], st.arrays["z"], n_play=structure["n_play"],
                n_deadzone=structure["n_deadzone"], mode=self.d_mode.value,
                spacing=structure["spacing"], lag=lag, max_lag=50, skip=skip, x_offset=x_offset,
                dt=float(d["dt"]), input_unit=d.get("input_unit", "um"),
                output_unit=d.get("output_unit", "um"))
        finally:
            note.remove()
            st.fitting.release()
        with st.lock:
            st.doc["model"] = model_to_dict(res.model)
            st.doc["fit"] = res.summary()
            st.doc["data"].update(lag=res.lag, skip=skip)
            st.doc["structure"].update(n_play=res.model.n_play, n_deadzone=res.model.n_deadzone,
                                       spacing=structure["spacing"], mode=self.d_mode.value)
        self.model_replaced()
        s = res.summary()
        st.notify("Fit done", f"rmse {s['train_rmse']:.4g} ({s['train_rmse_pct']:.3f} % of "
                  f"range), max error {s['train_max_error']:.4g}; lag {res.lag} samples.")
