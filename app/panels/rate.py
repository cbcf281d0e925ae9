"""The *Rate* tab's controls: the rate identification on the simulated actuator, and the
rate-dependent model fitted from uploaded records at several rates (chapter section 4, eq. 15-19).

Records are uploaded one file at a time; every record is read with one column choice (the
first record's: the loaded data's columns when the file has them, else its time column and
first two other columns, or the choice in the column boxes), and one sample period. A record
whose columns or sample period do not match is refused with a one-line message that names
it. Each record's rate is measured by :func:`pihyst.rate.record_rate` on its moving part
after the automatic skip. *Fit rate model from these records* runs
:func:`pihyst.rate.fit_rate` on them (the same automatic delay, skip and creep as
``pihyst fit A B C --rate``, with the session's operator counts and mode) as a job of this tab
(:meth:`app.state.TabState.job`); the per-record errors of every model it compares are shown by
:func:`app.rate_views.rate_comparison_note`. The records, the fit's summary and its model are
kept in the session (``rate_records``, :mod:`app.session_schema`).
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import viser

import pihyst
from pihyst.errors import DataError, ExperimentCancelled
from pihyst.experiments import Cancelled, Context, get_experiment
from pihyst.files._tables import (
    MAX_BYTES,
    MAX_SAMPLES,
    column,
    read_table,
    sample_period,
    time_column,
    unit_of,
)
from pihyst.files.modelfile import model_to_dict
from pihyst.identification import Record, auto_skip

from .. import inputs, rate_views, upload_guard, views
from ..session import json_ready
from ..session_schema import MAX_RATE_RECORDS, encode_array, numbers
from ..state import TabState

__all__ = ["NO_TIME", "RatePanel", "choose_columns", "read_rate_record", "records_of"]

NO_TIME = "none (type dt)"
NONE = "-"
TABLE_TYPES = ".csv,.txt,.dat,.tsv,text/csv,text/plain"


def choose_columns(df, loaded: dict | None, chosen: dict) -> dict:
    """The column choice for the first rate record of table ``df``.

    ``chosen`` holds the column boxes' values (``input_column``, ``output_column``,
    ``time_column``; :data:`NONE` for no choice), ``loaded`` the session's loaded data (or None).
    The boxes win when the table has their columns, then the loaded data's columns, then the
    table's time column (:func:`pihyst.files._tables.time_column`) and its first two other columns.
    """
    names = [str(c) for c in df.columns]
    has = [chosen.get(k) in names for k in ("input_column", "output_column")]
    if all(has):
        tc = chosen.get("time_column")
        return {"input_column": chosen["input_column"], "output_column": chosen["output_column"],
                "time_column": tc if tc in names else None}
    if loaded and loaded.get("input_column") in names and loaded.get("output_column") in names:
        tc = loaded.get("time_column")
        return {"input_column": loaded["input_column"], "output_column": loaded["output_column"],
                "time_column": tc if tc in names else None}
    found = time_column(df)
    signals = [c for c in names if found is None or c != found[0]]
    if len(signals) < 2:
        raise DataError(f"the table has {len(names)} column(s) ({', '.join(names[:6])}); a rate record "
                        "needs an input and an output column")
    return {"input_column": signals[0], "output_column": signals[1],
            "time_column": found[0] if found else None}


def read_rate_record(content: bytes, name: str, columns: dict, dt: float | None) -> tuple[dict, float]:
    """One uploaded rate record read with ``columns``: its session entry and its sample period.

    ``dt`` is the records' sample period (None: the first record's own, from its time column).
    A record whose columns or sample period do not match raises a one-line
    :class:`pihyst.DataError` that names it.
    """
    df = read_table(content, name=name)  # checks the size against MAX_BYTES again
    try:
        x, _ = column(df, columns["input_column"], role="input column")
        z, _ = column(df, columns["output_column"], role="output column")
        t = None
        if columns.get("time_column") is not None:
            t, tn = column(df, columns["time_column"], role="time column")
    except DataError as e:
        raise DataError(f"{name} does not match the rate records' columns: {e}") from None
    if t is not None:
        got = sample_period(t, name=tn)
        if dt is not None and abs(got - dt) > 1e-6 * dt:
            raise DataError(f"{name}: sample period {got:.6g} s, the rate records' {dt:.6g} s; resample "
                            f"it to {dt:.6g} s")
        dt = got
    if dt is None:
        raise DataError(f"{name}: give the sample period dt (s): the rate records have no time column")
    rec = Record(x=x, z=z, dt=dt, name=name)
    rate = pihyst.rate.record_rate(rec.x, dt, skip=auto_skip(rec.x))
    return {"name": name, "rows": rec.n, "rate": rate, "x": encode_array(rec.x),
            "z": encode_array(rec.z)}, dt


def records_of(rr: dict) -> list[Record]:
    """The session's rate records as ``pihyst.identification.Record`` (automatic skip each)."""
    out = []
    for i, r in enumerate(rr["records"]):
        x = numbers(f"rate_records.records[{i}].x", r["x"])
        z = numbers(f"rate_records.records[{i}].z", r["z"])
        out.append(Record(x=x, z=z, dt=float(rr["dt"]), name=r["name"]))
    return out


class RatePanel:
    """The *Rate* tab's controls.

    Parameters
    ----------
    state : TabState
    model_replaced : called after a *Use* button replaced the session's model.
    """

    def __init__(self, state: TabState, *, model_replaced: Callable[[], None]):
        self.state = state
        self.model_replaced = model_replaced

    def build(self) -> None:
        """The *Rate* tab's widgets; call inside that tab."""
        st = self.state
        gui, safe, job = st.client.gui, st.safe, st.job
        self.r_identify = gui.add_button("Identify rate dependence on the actuator")
        self.r_use = gui.add_button("Use the identified rate-dependent model",
                                    disabled=not st.doc.get("rate_model"))
        with gui.add_folder("Rate model from records"):
            self.r_upload = gui.add_upload_button(
                "Upload a rate record", icon=viser.Icon.UPLOAD, mime_type=TABLE_TYPES,
                hint="one file per record at one rate; every record has the same columns")
            self.r_in = gui.add_dropdown("Rate input column", (NONE,))
            self.r_out = gui.add_dropdown("Rate output column", (NONE,))
            self.r_time = gui.add_dropdown("Rate time column", (NO_TIME,))
            self.r_dt = gui.add_number("Rate records dt (s)", 1e-3, min=1e-9, max=1e3, step=1e-6,
                                       hint="used when the records have no time column")
            self.r_in_unit = gui.add_text("Rate input unit", "V")
            self.r_out_unit = gui.add_text("Rate output unit", "um")
            self.r_list = gui.add_markdown("")
            self.r_pick = gui.add_dropdown("Rate record", (NONE,))
            self.r_remove = gui.add_button("Remove this rate record")
            self.r_fit = gui.add_button("Fit rate model from these records", icon=viser.Icon.PLAYER_PLAY)
            self.r_table = gui.add_markdown("")
            self.r_use_records = gui.add_button("Use this model", hint="the model fitted from these "
                                                "records replaces the session's model (undo restores it)")
        self.r_identify.on_click(job("Identify rate dependence", self._on_identify_rate))
        self.r_use.on_click(safe(self._on_use_rate_model))
        self.r_upload.on_upload(job("Reading the rate record", self._on_upload_record))
        upload_guard.limit(self.r_upload, MAX_BYTES, lambda name, size: st.notify(
            "Upload refused", f"{name} is {size / 2**20:.1f} MB; uploads are limited to "
            f"{MAX_BYTES // 2**20} MB. Decimate or trim it. Nothing was changed.", error=True))
        self.r_remove.on_click(job("Remove the rate record", self._on_remove_record))
        self.r_fit.on_click(job("Fit rate model from these records", self._on_fit_records))
        self.r_use_records.on_click(safe(self._on_use_records_model))
        for h in (self.r_in_unit, self.r_out_unit):
            h.on_update(safe(self._on_units))
        self.sync()

    # -- showing -------------------------------------------------------------------------------
    def sync(self) -> None:
        """Show the current session's rate records, their fit and whether it has rate models."""
        st = self.state
        with st.lock:
            rr = copy.deepcopy(st.doc.get("rate_records"))
            has_model = bool(st.doc.get("rate_model"))
        names = [r["name"] for r in (rr or {}).get("records", [])]
        with st.client.atomic():
            self.r_use.disabled = not has_model
            self.r_list.content = rate_views.rate_records_note(rr)
            self.r_table.content = rate_views.rate_comparison_note(rr)
            self.r_pick.options = names or (NONE,)
            self.r_pick.value = names[-1] if names else NONE
            self.r_remove.disabled = not names
            self.r_fit.disabled = len(names) < 2
            self.r_use_records.disabled = not (rr and rr.get("model"))
            fixed = bool(names)  # one column choice for all the records
            for h in (self.r_in, self.r_out, self.r_time, self.r_dt):
                h.disabled = fixed
            if rr:
                self._show_columns(rr)
                self.r_dt.value = float(rr["dt"])
                self.r_in_unit.value = rr["input_unit"]
                self.r_out_unit.value = rr["output_unit"]

    def _show_columns(self, cols: dict, options: list[str] | None = None) -> None:
        """Show the column choice ``cols`` in the column boxes (options: the table's columns)."""
        chosen = [str(cols["input_column"]), str(cols["output_column"])]
        tc = cols.get("time_column")
        opts = options or sorted(set(chosen) | ({str(tc)} if tc is not None else set()))
        self.r_in.options, self.r_out.options = opts, opts
        self.r_time.options = (NO_TIME, *opts)
        self.r_in.value, self.r_out.value = chosen
        self.r_time.value = NO_TIME if tc is None else str(tc)

    # -- records -------------------------------------------------------------------------------
    def _on_upload_record(self, _) -> None:
        st = self.state
        f = self.r_upload.value  # the upload guard refused it already if it is over the limit
        with st.lock:
            rr = copy.deepcopy(st.doc.get("rate_records"))
            loaded = copy.deepcopy(st.doc.get("data"))
        if rr and rr["records"]:
            self._check_room(rr, f.name)
            entry, _ = read_rate_record(f.content, f.name, rr, float(rr["dt"]))
            if sum(r["rows"] for r in rr["records"]) + entry["rows"] > MAX_SAMPLES:
                raise DataError(f"{f.name}: the rate records would hold more than {MAX_SAMPLES} rows "
                                "in all; decimate the records")
            rr["records"].append(entry)
            rr["fit"] = rr["model"] = None  # a fit from other records no longer applies
        else:
            df = read_table(f.content, name=f.name)
            chosen = {"input_column": self.r_in.value, "output_column": self.r_out.value,
                      "time_column": None if self.r_time.value == NO_TIME else self.r_time.value}
            cols = choose_columns(df, loaded, chosen)
            dt = None if cols["time_column"] is not None else inputs.number(
                "Rate records dt (s)", self.r_dt.value, lo=0.0, lo_open=True, hi=1e3)
            entry, dt = read_rate_record(f.content, f.name, cols, dt)
            units = self._first_units(cols, loaded)
            rr = dict(cols, dt=dt, input_unit=units[0], output_unit=units[1], records=[entry], fit=None,
                      model=None)
            self._show_columns(cols, [str(c) for c in df.columns])
        self._keep(rr)
        st.notify("Rate record added", f"{f.name}: {entry['rows']} rows, rate {entry['rate']:.4g} "
                  f"{rr['input_unit']}/s. {len(rr['records'])} record(s) listed.")

    def _first_units(self, cols: dict, loaded: dict | None) -> list[str]:
        """The first record's units: from its column headers ("x (V)"), else the loaded data's when
        it has the same columns, else the unit boxes."""
        same = bool(loaded) and all(loaded.get(k) == cols[k] for k in ("input_column", "output_column"))
        out = []
        for key, unit, label, box in (("input_column", "input_unit", "Rate input unit", self.r_in_unit),
                                      ("output_column", "output_unit", "Rate output unit", self.r_out_unit)):
            u = unit_of(cols[key]) or (loaded.get(unit) if same else None)
            u = (u or inputs.text(label, box.value, max_len=16)).strip()
            if not u:
                raise DataError("give the rate records' input and output units (for example V and um)")
            out.append(u)
        return out

    def _check_room(self, rr: dict, name: str) -> None:
        if len(rr["records"]) >= MAX_RATE_RECORDS:
            raise DataError(f"{name}: a session keeps at most {MAX_RATE_RECORDS} rate records; remove "
                            "one first")
        if any(r["name"] == name for r in rr["records"]):
            raise DataError(f"{name}: a rate record of that name is listed already; remove it first or "
                            "rename the file")

    def _keep(self, rr: dict | None) -> None:
        """Make ``rr`` (None: none) the session's rate records and show them."""
        st = self.state
        with st.lock:
            st.doc["rate_records"] = rr
        st.touch()
        self.sync()

    def _on_remove_record(self, _) -> None:
        st = self.state
        with st.lock:
            rr = copy.deepcopy(st.doc.get("rate_records"))
        names = [r["name"] for r in (rr or {}).get("records", [])]
        name = inputs.option("Rate record", self.r_pick.value, names or (NONE,))
        if name not in names:
            raise DataError("no rate record to remove")
        rr["records"] = [r for r in rr["records"] if r["name"] != name]
        rr["fit"] = rr["model"] = None
        self._keep(rr if rr["records"] else None)
        st.notify("Rate record removed", f"{name}; {len(rr['records'])} record(s) left.")

    def _on_units(self, _) -> None:
        st = self.state
        units = [inputs.text(label, h.value, max_len=16).strip()
                 for label, h in (("Rate input unit", self.r_in_unit), ("Rate output unit", self.r_out_unit))]
        with st.lock:
            rr = st.doc.get("rate_records")
            if not rr or [rr["input_unit"], rr["output_unit"]] == units:
                return
            if not all(units):
                raise DataError("give the rate records' input and output units (for example V and um)")
            rr["input_unit"], rr["output_unit"] = units
            rr["fit"] = rr["model"] = None  # the fitted model carries the old units
        st.touch()
        self.sync()

    # -- fitting -------------------------------------------------------------------------------
    def _on_fit_records(self, _) -> None:
        st = self.state
        with st.lock:
            rr = copy.deepcopy(st.doc.get("rate_records"))
            structure = dict(st.doc["structure"])
        if not rr or len(rr["records"]) < 2:
            raise DataError("upload records at 2 or more rates first (3 or more for the "
                            "leave-one-rate-out verdict)")
        records = records_of(rr)
        n = sum(r.n for r in records)

        def progress(fraction: float, stage: str) -> None:
            if st.closed.is_set():
                raise ExperimentCancelled("the tab was closed")
            st.status.set("rate-fit", "Fitting the rate model on {k} records ({n} samples): {stage} "
                          "({pct:.0f} %)", k=len(records), n=n, stage=stage, pct=100 * fraction)

        try:
            res = pihyst.rate.fit_rate(
                records, n_play=int(structure["n_play"]), n_deadzone=int(structure["n_deadzone"]),
                positive=structure.get("mode", "invertible") == "invertible",
                input_unit=rr["input_unit"], output_unit=rr["output_unit"], progress=progress)
        except ExperimentCancelled:
            return
        finally:
            st.status.clear("rate-fit")
        summary = json_ready(res.summary())
        with st.lock:
            now = st.doc.get("rate_records")
            if not now or [r["name"] for r in now["records"]] != [r.name for r in records]:
                raise DataError("the rate records changed during the fit; fit again")
            now["fit"], now["model"] = summary, model_to_dict(res.model)
            st.doc["rate_fit"] = summary  # Fig. 11 of these records in the plot below
            st.results_rev += 1
        st.touch()
        self.sync()
        cmp = summary["comparison"]
        warnings = [str(w) for w in getattr(res, "warnings", ()) or ()]
        template = "Rate fit from {k} records: {verdict}" + ("; warnings: {w}" if warnings else "")
        st.status.set("rate-fit-verdict", template, k=len(records), verdict=cmp["verdict"],
                      w="; ".join(warnings))
        st.notify("Rate model fitted", f"{len(records)} records: {cmp['verdict']}")

    # -- using a model -------------------------------------------------------------------------
    def _on_use_records_model(self, _) -> None:
        st = self.state
        with st.lock:
            rr = st.doc.get("rate_records")
            if not rr or not rr.get("model"):
                raise pihyst.PihystError("fit a rate model from the records first")
            st.doc["model"] = copy.deepcopy(rr["model"])
            names = ", ".join(r["name"] for r in rr["records"])
            st.doc["origin"] = f"fitted as rate-dependent to the records {names}"
        self.model_replaced()

    def _on_identify_rate(self, _) -> None:
        st = self.state
        with st.status.busy("rate", "Identifying the rate dependence: triangles at 25-750 um/s "
                            "on the simulated actuator..."):
            spec = get_experiment("rate-identification").replace(
                actuator=views.actuator_params(st.doc["actuator"]))
            rf = Context(spec, Cancelled(st.closed.is_set)).rate_fit
        with st.lock:
            st.doc["rate_fit"] = json_ready(rf.summary())
            st.doc["rate_model"] = model_to_dict(rf.model)
            st.results_rev += 1
        self.r_use.disabled = False
        st.touch()
        st.notify("Rate dependence identified", "R^2 per slope: "
                  + ", ".join(f"{v:.3f}" for v in rf.r_squared))

    def _on_use_rate_model(self, _) -> None:
        st = self.state
        if not st.doc.get("rate_model"):
            raise pihyst.PihystError("identify the rate dependence first")
        with st.lock:
            st.doc["model"] = copy.deepcopy(st.doc["rate_model"])
            st.doc["origin"] = "identified as rate-dependent on the simulated actuator (Fig. 11)"
        self.model_replaced()

    def close(self) -> None:
        """Drop the upload limit of this tab's record button (the tab closed)."""
        upload_guard.forget(self.r_upload)

