"""The *Data and fit* folder: bundled datasets, uploaded tables, their columns, and the fit."""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np
import viser

import pihyst
import pihyst.files
from pihyst.errors import ExperimentCancelled
from pihyst.files._tables import MAX_BYTES, column, read_table, sample_period, time_column, unit_of
from pihyst.files.modelfile import model_to_dict
from pihyst.identification import Record
from pihyst.identification._alignment import align, parse_lag
from pihyst.model import rezero
from pihyst.validate import MAX_UNIT_CHARS, unit_label

from .. import inputs, upload_guard
from ..markup import text as esc
from ..state import TabState

NO_TIME = "none (type dt)"
MODES = ("invertible", "unconstrained")
CREEP = ("auto", "off")
#: Columns of an uploaded table shown in the chooser's preview, and values of each.
PREVIEW_COLUMNS = 16
PREVIEW_VALUES = 5

#: The shipped real records (pihyst.files.datasets) by the label of their button.
DATASETS = {"NTU P-885 (200 Hz)": "ntu-p885", "SmartHysteresis 150 V, 1 Hz": "smarthysteresis-150v-1hz"}


def column_preview(df, usable: list[str]) -> str:
    """A markdown table of the uploaded table's numeric columns: number, name, the first
    :data:`PREVIEW_VALUES` values, minimum and maximum (names escaped, numbers to 5 digits)."""
    rows = ["| # | column | first values | min | max |", "|---|---|---|---|---|"]
    names = list(df.columns)
    for c in usable[:PREVIEW_COLUMNS]:
        v, _ = column(df, c)
        first = ", ".join(f"{a:.5g}" for a in v[:PREVIEW_VALUES])
        rows.append(f"| {names.index(c) + 1} | {esc(c, max_chars=40)} | {first} | {np.min(v):.5g} | "
                    f"{np.max(v):.5g} |")
    more = len(usable) - PREVIEW_COLUMNS
    return "\n".join(rows) + (f"\n\n({more} more numeric columns not shown.)" if more > 0 else "")


def check_unit(label: str, value, column_name) -> str:
    """The unit typed in the box ``label`` (for the column ``column_name``), through the model
    file's unit check (:func:`pihyst.validate.unit_label`); an empty box asks for one."""
    u = inputs.text(label, value, max_len=MAX_UNIT_CHARS).strip()
    if not u:
        raise inputs.InputRefused(
            f"type the {label.lower()}: the header of column {str(column_name)!r} names none (for "
            "example V or um; a header such as 'voltage [V]' or 'x (um)' is read by itself)")
    return unit_label(label, u, error=inputs.InputRefused)


def read_validation(d: dict | None, f) -> Record:
    """The uploaded file ``f`` as a validation record: the loaded data's columns and dt."""
    if not d:
        raise pihyst.DataError("load or upload the data to fit first; the validation record is "
                               "read with its columns")
    df = read_table(f.content, name=f.name)  # checks the size against MAX_BYTES again
    x, _ = column(df, d.get("input_column"), role="input column")
    z, _ = column(df, d.get("output_column"), role="output column")
    dt = float(d["dt"])
    if d.get("time_column"):
        t, tn = column(df, d["time_column"], role="time column")
        got = sample_period(t, name=tn)
        if abs(got - dt) > 1e-6 * dt:
            raise pihyst.DataError(f"the validation record's sample period is {got:.6g} s, the "
                                   f"loaded data's {dt:.6g} s; resample it to {dt:.6g} s")
    return Record(x=x, z=z, dt=dt, name=f.name, skip="auto")


def tare_note(st: TabState, t0: float, t1: float) -> str:
    """The model re-zeroed on [t0, t1) s of the loaded data (:func:`pihyst.model.rezero`): its
    gain, offset and the scores after ``t1`` with and without it, as markdown."""
    if not t1 > t0:
        raise pihyst.DataError(f"re-zero: 'to' must be after 'from'; got {t0:g} s and {t1:g} s")
    with st.lock:
        model, lag = st.model(), int(st.doc["data"].get("lag", 0) or 0)
        dt = float(st.doc["data"]["dt"])
        x, z = align(st.arrays["x"], st.arrays["z"], lag)
    res = rezero(model, x, z, window=slice(round(t0 / dt), round(t1 / dt)))
    unit = esc(st.doc["data"].get("output_unit", "um"))
    return (f"Re-zeroed on [{t0:.4g}, {t1:.4g}) s: gain {res.tare.gain:.6g}, offset "
            f"{res.tare.offset:.6g} {unit}. From {t1:.4g} s on: without rmse {res.raw.rmse:.4g} {unit} "
            f"({res.raw.rmse_pct:.3f} %), max {res.raw.max_error:.4g}; with rmse {res.tared.rmse:.4g} "
            f"{unit} ({res.tared.rmse_pct:.3f} %), max {res.tared.max_error:.4g}. The model is unchanged.")


def data_status(d: dict | None, n: int) -> str:
    """The loaded data in one line: name, samples, dt, columns with units, skip and its rule."""
    if not d:
        return "No data loaded."
    skip = int(d.get("skip", 0))
    rule = "automatic" if d.get("auto_skip", True) else "as typed"
    return (f"**{esc(d.get('name', 'data'))}**: {n} samples, dt = {d['dt']:g} s "
            f"({n * float(d['dt']):.4g} s); input column {esc(d.get('input_column', '?'))} "
            f"({esc(d.get('input_unit', '?'))}), output column "
            f"{esc(d.get('output_column', '?'))} ({esc(d.get('output_unit', '?'))}); skip "
            f"{skip * float(d['dt']):.4g} s ({skip} samples, {rule}).")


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
                 model_replaced: Callable[[], None], order: float | None = None):
        self.state = state
        self.structure = structure
        self.model_replaced = model_replaced
        self.uploaded: dict | None = None
        self._cancel = threading.Event()  # set by *Cancel fit*, read by the fit's progress
        # Near the top of the control panel (``order``), open when the session holds data.
        self.f_data = state.client.gui.add_folder("Data and fit", order=order,
                                                  expand_by_default=bool(state.doc.get("data")))

    def build(self) -> None:
        """Fill the folder."""
        gui = self.state.client.gui
        safe, job = self.state.safe, self.state.job
        with self.f_data:
            self.d_quick = {}
            for label in DATASETS:
                self.d_quick[label] = gui.add_button(f"Load {label}")
            self.d_upload = gui.add_upload_button(
                "Upload CSV / whitespace table", icon=viser.Icon.UPLOAD,
                mime_type=".csv,.txt,.dat,.tsv,text/csv,text/plain")
            self.d_preview = gui.add_markdown("")
            self.d_in = gui.add_dropdown("Input column", ("-",))
            self.d_out = gui.add_dropdown("Output column", ("-",))
            self.d_time = gui.add_dropdown("Time column", (NO_TIME,),
                                           hint="dt is read from it when there is one")
            self.d_dt = gui.add_text("Sample period dt (s)", "0.001")
            self.d_in_unit = gui.add_text("Input unit", "", hint="read from the column's header "
                                          "(e.g. 'voltage [V]'), else type it: V, um, ...")
            self.d_out_unit = gui.add_text("Output unit", "", hint="read from the column's header "
                                           "(e.g. 'x (um)'), else type it")
            self.d_use = gui.add_button("Use these columns")
            self.d_skip = gui.add_text("Skip (s)", "0",
                                       hint="seconds at the start left out of the fit and the "
                                            "scores (the start-up from rest)")
            self.d_auto_skip = gui.add_checkbox(
                "Automatic skip", True, hint="the fit chooses the skip as `pihyst fit` does (until the "
                "input has reached its minimum and its maximum once); off: the Skip box above")
            self.d_lag = gui.add_text("Lag (samples or auto)", "auto")
            self.d_xoff = gui.add_text("Input offset (number or auto)", "auto")
            self.d_aligned = gui.add_checkbox("Loop delay-aligned", False,
                                              hint="plot the record against its input delayed by the "
                                                   "model's loop delay (the model's own frame)")
            self.d_mode = gui.add_dropdown("Mode", MODES)
            self.d_creep = gui.add_dropdown(
                "Creep", CREEP, hint="auto: one creep operator when the record spans enough "
                "periods, as `pihyst fit` (docs/delay-and-creep.md); off: none (`--no-creep`)")
            self.d_fit = gui.add_button("Fit", icon=viser.Icon.PLAYER_PLAY)
            self.d_progress = gui.add_progress_bar(0.0, visible=False)
            self.d_cancel = gui.add_button("Cancel fit", visible=False)
            self.d_clear = gui.add_button("Clear data")
            self.d_status = gui.add_markdown(self._data_status())
            self.d_tare_t0 = gui.add_text("Re-zero from (s)", "0")
            self.d_tare_t1 = gui.add_text("Re-zero to (s)", "4")
            self.d_tare = gui.add_button("Re-zero on this window",
                                         hint="least-squares gain and offset of the model's output "
                                              "on [from, to); scores after it, with and without")
            self.d_tare_result = gui.add_markdown("")
            self.d_valid = gui.add_upload_button(
                "Validation record", icon=viser.Icon.UPLOAD,
                mime_type=".csv,.txt,.dat,.tsv,text/csv,text/plain",
                hint="another record with the same columns as the loaded data: the Loop view's "
                     "notes score the model on it beside the in-record score (saved in the session)")
            self.d_valid_status = gui.add_markdown("")
        for label, btn in self.d_quick.items():
            btn.on_click(job(f"Load {label}", lambda _, label=label: self._load_dataset(label)))
        self.d_upload.on_upload(job("Reading the uploaded table", self._on_upload_data))
        upload_guard.limit(self.d_upload, MAX_BYTES, lambda name, size: self.state.notify(
            "Upload refused", f"{name} is {size / 2**20:.1f} MB; uploads are limited to "
            f"{MAX_BYTES // 2**20} MB. Decimate or trim it. Nothing was changed.", error=True))
        self.d_use.on_click(job("Use these columns", self._on_use_columns))
        self.d_valid.on_upload(job("Reading the validation record", self._on_upload_validation))
        upload_guard.limit(self.d_valid, MAX_BYTES, lambda name, size: self.state.notify(
            "Upload refused", f"{name} is {size / 2**20:.1f} MB; uploads are limited to "
            f"{MAX_BYTES // 2**20} MB. Decimate or trim it. Nothing was changed.", error=True))
        self.d_fit.on_click(job("Fit", self._on_fit))
        self.d_cancel.on_click(safe(lambda _: self._cancel.set()))
        self.d_clear.on_click(safe(self._on_clear_data))
        self.d_tare.on_click(job("Re-zero", self._on_tare))
        inputs.number_box(self.state, self.d_skip, self._check_skip, self._apply_skip,
                          lambda: inputs.box_text(self._skip_s()), example="1.5")
        inputs.number_box(self.state, self.d_dt, lambda v: inputs.number(
            "Sample period dt (s)", v, lo=0.0, lo_open=True, hi=1e3), lambda v: None, example="0.005")
        for h in (self.d_tare_t0, self.d_tare_t1):
            inputs.number_box(self.state, h, lambda v, h=h: inputs.number(h.label, v, lo=0.0),
                              lambda v: None, example="4")
        self.d_auto_skip.on_update(safe(self._on_auto_skip))
        self.d_creep.on_update(safe(self._on_creep))
        self.d_time.on_update(safe(self._on_time_column))
        self.d_in.on_update(safe(lambda _: self._unit_from_header(self.d_in, self.d_in_unit)))
        self.d_out.on_update(safe(lambda _: self._unit_from_header(self.d_out, self.d_out_unit)))
        self.d_aligned.on_update(safe(self._on_aligned))
        self.sync()

    # -- skip, in seconds ----------------------------------------------------------------------
    def _skip_s(self) -> float:
        d = self.state.doc.get("data")
        return 0.0 if not d else round(int(d.get("skip", 0)) * float(d["dt"]), 12)

    def _check_skip(self, v) -> float:
        d = self.state.doc.get("data")
        if not d:
            return inputs.number("Skip (s)", v, lo=0.0)
        n = len(self.state.arrays["x"])
        dur = (n - 2) * float(d["dt"])
        return inputs.number("Skip (s)", v, lo=0.0, hi=dur)

    def _apply_skip(self, v: float) -> None:
        st = self.state
        with st.lock:
            d = st.doc.get("data")
            if not d:
                return
            k = round(v / float(d["dt"]))
            if k == int(d.get("skip", 0)):
                return
            d["skip"] = k
        self.d_status.content = self._data_status()
        st.touch()

    def _show_skip(self) -> None:
        v = inputs.box_text(self._skip_s())
        if self.d_skip.value != v:
            self.d_skip.value = v

    def _on_auto_skip(self, _) -> None:
        self._set_data_key("auto_skip", inputs.flag("Automatic skip", self.d_auto_skip.value))

    def _on_creep(self, _) -> None:
        self._set_data_key("creep", inputs.option("Creep", self.d_creep.value, CREEP))

    def _set_data_key(self, key: str, value) -> None:
        """Keep a choice of this folder in the session's data (when there is data)."""
        st = self.state
        with st.lock:
            d = st.doc.get("data")
            if not d or d.get(key) == value:
                return
            d[key] = value
        st.touch()

    def _unit_from_header(self, choice, box) -> None:
        """Read the unit of the column chosen in ``choice`` from its header into ``box``."""
        if self.uploaded is None or choice.value not in self.uploaded["usable"]:
            return
        u = unit_of(choice.value)
        if u:
            box.value = u

    def _data_status(self) -> str:
        return data_status(self.state.doc.get("data"), len(self.state.arrays.get("x", ())))

    def sync(self) -> None:
        """Show the current session's data: its columns, units, sample period, skip and the
        fit's choices, and its validation record."""
        self.d_status.content = self._data_status()
        d = self.state.doc.get("data")
        if d:
            with self.state.client.atomic():
                self._show_columns(d)
                self.d_dt.value = inputs.box_text(d["dt"])
                self.d_in_unit.value = d.get("input_unit", "")
                self.d_out_unit.value = d.get("output_unit", "")
                self.d_aligned.value = bool(d.get("aligned", False))
                self.d_auto_skip.value = bool(d.get("auto_skip", True))
                self.d_creep.value = d.get("creep", "auto")
                if d.get("mode") in MODES:
                    self.d_mode.value = d["mode"]
        self._show_skip()
        self._show_validation()

    def _show_columns(self, d: dict) -> None:
        """The column boxes show the data's columns: the uploaded table's when it is the one in
        memory, else (a session opened, a bundled record) the columns the data came from."""
        cols = [str(d.get(k)) for k in ("input_column", "output_column")]
        tn = d.get("time_column")
        up = self.uploaded
        if up is not None and up["name"] == d.get("name") and set(cols) <= set(up["usable"]):
            options = list(up["usable"])
        else:
            options = list(dict.fromkeys(cols + ([str(tn)] if tn is not None else [])))
        self.d_in.options = options
        self.d_out.options = options
        self.d_in.value, self.d_out.value = cols
        self.d_time.options = (NO_TIME, *options)
        self.d_time.value = str(tn) if tn is not None else NO_TIME

    def _show_validation(self) -> None:
        v, d = self.state.validation, self.state.doc.get("data")
        if v is None or not d:
            self.d_valid_status.content = ""
            return
        self.d_valid_status.content = (
            f"Validation record **{esc(v.name)}**: {v.n} samples ({v.duration:.4g} s), columns "
            f"{esc(d.get('input_column'))} and {esc(d.get('output_column'))}. Its score is in the "
            "Loop view's notes, beside the in-record one; it is saved in the session.")

    def _on_aligned(self, _) -> None:
        st = self.state
        aligned = inputs.flag("Loop delay-aligned", self.d_aligned.value)
        with st.lock:
            if not st.doc.get("data"):
                return
            st.doc["data"]["aligned"] = aligned
        st.touch()

    def set_data(self, meta: dict, x: np.ndarray, z: np.ndarray) -> None:
        """Load ``x, z`` with ``meta`` as the session's data and show it (the automatic skip
        and creep choices of this folder are kept with it)."""
        meta = {"auto_skip": inputs.flag("Automatic skip", self.d_auto_skip.value),
                "creep": inputs.option("Creep", self.d_creep.value, CREEP), **meta}
        self.state.set_data(meta, x, z)
        self.sync()
        self.state.touch()

    def _load_dataset(self, label: str) -> None:
        rec = pihyst.files.datasets.load(DATASETS[label])
        x, z, info = rec.x, rec.z, rec.info
        self.set_data(dict(name=label, source=f"static/data/{info.file}",
                           input_column=info.input_col, output_column=info.output_col,
                           dt=info.dt, skip=0, lag=0, input_unit=info.input_unit,
                           output_unit=info.output_unit), x, z)
        self.state.notify("Data loaded", f"{label}: {x.size} samples. Press Fit to identify a model.")

    def _on_upload_data(self, _) -> None:
        f = self.d_upload.value  # the upload guard refused it already if it is over the limit
        df = read_table(f.content, name=f.name)  # checks the size against MAX_BYTES again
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
        found = time_column(df[usable])
        signals = [c for c in usable if found is None or c != found[0]]
        if len(signals) < 2:
            signals = usable
        self.uploaded = {"name": f.name, "table": df, "usable": usable}
        with self.state.client.atomic():
            self.d_in.options = usable
            self.d_out.options = usable
            self.d_time.options = (NO_TIME, *usable)
            self.d_in.value = signals[0]
            self.d_out.value = signals[1]
            self.d_time.value = found[0] if found else NO_TIME
            if found:
                self.d_dt.value = inputs.box_text(found[1])
            # A unit is read from the header or typed, never assumed (the boxes start empty).
            self.d_in_unit.value = unit_of(signals[0]) or ""
            self.d_out_unit.value = unit_of(signals[1]) or ""
            self.d_preview.content = column_preview(df, usable)
        note = (f"**{esc(f.name)}**: {df.shape[0]} rows; numeric columns "
                f"{', '.join(esc(c) for c in usable)}.")
        if found:
            note += f" Time column {esc(found[0])}: dt = {found[1]:.6g} s."
        if problems:
            note += " Not usable: " + " ".join(esc(p) for p in problems)
        missing = [b.label.lower() for b in (self.d_in_unit, self.d_out_unit) if not b.value]
        ask = f" Type the {' and the '.join(missing)} (the headers name none)." if missing else ""
        self.d_status.content = (note + " The table above shows each column's first values and "
                                 f"range.{ask} Check the columns and units, then press *Use these "
                                 "columns*.")
        if problems:
            self.state.notify("Some columns are not numeric", " ".join(problems), error=True)

    def _on_time_column(self, _) -> None:
        if self.uploaded is None or self.d_time.value not in self.uploaded["usable"]:
            return  # no time column, or a session's data whose table is not in memory
        name = inputs.option("Time column", self.d_time.value, self.uploaded["usable"])
        self.d_dt.value = inputs.box_text(self._dt_of(name))

    def _dt_of(self, name: str) -> float:
        t, name = column(self.uploaded["table"], name, role="time column")
        return sample_period(t, name=name)

    def _on_use_columns(self, _) -> None:
        if self.uploaded is None:
            raise pihyst.DataError("upload a table first")
        df, usable = self.uploaded["table"], self.uploaded["usable"]
        xn = inputs.option("Input column", self.d_in.value, usable)
        zn = inputs.option("Output column", self.d_out.value, usable)
        tn = inputs.option("Time column", self.d_time.value, (NO_TIME, *usable))
        x, xn = column(df, xn, role="input column")
        z, zn = column(df, zn, role="output column")
        if tn != NO_TIME:
            dt = self._dt_of(tn)
            self.d_dt.value = inputs.box_text(dt)
        else:
            dt = inputs.number("Sample period dt (s)", inputs.parse("Sample period dt (s)",
                               self.d_dt.value, example="0.005"), lo=0.0, lo_open=True, hi=1e3)
        units = [check_unit("Input unit", self.d_in_unit.value, xn),
                 check_unit("Output unit", self.d_out_unit.value, zn)]
        # The skip typed (seconds) is kept, in samples of the new dt, within the record.
        skip_s = inputs.number("Skip (s)", inputs.parse("Skip (s)", self.d_skip.value), lo=0.0)
        skip = min(round(skip_s / dt), x.size - 2)
        self.set_data(dict(name=self.uploaded["name"], source="upload", input_column=xn,
                           output_column=zn, time_column=None if tn == NO_TIME else tn, dt=dt,
                           skip=skip, lag=0, input_unit=units[0], output_unit=units[1]), x, z)

    def _on_upload_validation(self, _) -> None:
        self.state.set_validation(read_validation(self.state.doc.get("data"), self.d_valid.value))
        self._show_validation()
        self.state.touch()

    def _on_clear_data(self, _) -> None:
        self.state.clear_data()
        self.d_preview.content = ""
        self.sync()
        self.state.touch()

    def _on_tare(self, _) -> None:
        if not self.state.doc.get("data"):
            raise pihyst.DataError("load or upload data first (or record the actuator)")
        t0, t1 = (inputs.number(h.label, inputs.parse(h.label, h.value, example="4"), lo=0.0)
                  for h in (self.d_tare_t0, self.d_tare_t1))
        self.d_tare_result.content = tare_note(self.state, t0, t1)

    def _on_fit(self, _) -> None:
        st = self.state
        if not st.doc.get("data"):
            raise pihyst.DataError("load or upload data first (or record the actuator)")
        lag = parse_lag(inputs.text("Lag", self.d_lag.value), max_lag=50)
        x_offset = parse_offset(inputs.text("Input offset", self.d_xoff.value))
        mode = inputs.option("Mode", self.d_mode.value, MODES)
        auto_skip = inputs.flag("Automatic skip", self.d_auto_skip.value)
        creep = inputs.option("Creep", self.d_creep.value, CREEP)
        d = st.doc["data"]
        skip = "auto" if auto_skip else int(d.get("skip", 0))
        structure = self.structure()
        if not st.fitting.acquire(blocking=False):
            raise pihyst.PihystError("a fit is already running in this tab; wait for it")
        n = len(st.arrays["x"])
        self._cancel.clear()

        def progress(fraction: float, stage: str) -> None:
            if self._cancel.is_set() or st.closed.is_set():
                raise ExperimentCancelled("the fit was cancelled")
            self.d_progress.value = 100.0 * fraction
            st.status.set("fit", "Fitting {n} samples: {stage} ({pct:.0f} %)", n=n, stage=stage,
                          pct=100 * fraction)

        self.d_progress.value, self.d_progress.visible, self.d_cancel.visible = 0.0, True, True
        try:
            res = pihyst.fit(
                st.arrays["x"], st.arrays["z"], n_play=structure["n_play"],
                n_deadzone=structure["n_deadzone"], mode=mode,
                spacing=structure["spacing"], lag=lag, skip=skip, x_offset=x_offset,
                creep="auto" if creep == "auto" else None,
                dt=float(d["dt"]), input_unit=d.get("input_unit", "um"),
                output_unit=d.get("output_unit", "um"), progress=progress)
        except ExperimentCancelled:
            st.toast("Fit cancelled", "the model is unchanged")
            return
        finally:
            self.d_progress.visible = self.d_cancel.visible = False
            st.status.clear("fit")
            st.fitting.release()
        with st.lock:
            st.doc["model"] = model_to_dict(res.model)
            st.doc["fit"] = res.summary()
            # The model carries the loop delay itself (docs/delay-and-creep.md): the record is
            # compared to it unshifted, so no lag is applied to the data on top of it.
            st.doc["data"].update(lag=0, skip=int(res.skip), auto_skip=auto_skip, creep=creep,
                                  mode=mode)
            st.doc["origin"] = f"fitted to {d.get('name', 'the loaded')} data"
            st.doc["structure"].update(n_play=res.model.n_play, n_deadzone=res.model.n_deadzone,
                                       spacing=structure["spacing"], mode=mode)
        self._show_skip()
        self.d_status.content = self._data_status()
        self.model_replaced()
        st.notify("Fit done", fit_summary(res))
        if res.warnings:
            st.status.set("fit-warnings", "Fit warnings: {w}", w="; ".join(str(w) for w in res.warnings))
        else:
            st.status.clear("fit-warnings")


def fit_summary(res) -> str:
    """The fit's training score as the *Loop* header and ``pihyst apply`` give it: units, the
    skip and the model's own loop delay (the record is scored unshifted, from
    :func:`pihyst.identification.scored_from`)."""
    m, sc = res.model, res.scores()[0]
    u = m.output_unit  # plain text: the notification shows it as written
    creep = "no creep" if res.creep is None else f"creep tau {', '.join(f'{t:.4g}' for t in res.creep.tau)} s"
    return (f"{sc.samples} samples after skipping {res.skip * m.dt:.4g} s ({res.skip_rule}); the "
            f"model's loop delay {1e3 * res.delay:.4g} ms; {creep}: rmse {sc.rmse:.4g} {u} "
            f"({sc.rmse_pct:.3f} % of the {sc.output_range:.4g} {u} range), max error "
            f"{sc.max_error:.4g} {u} ({sc.max_error_pct:.2f} %).")
