"""The *Experiments* tab (start, cancel, watch and keep a run); the *Rate* tab's controls are
in :mod:`app.panels.rate`."""

from __future__ import annotations

import json
import threading
import time

import plotly.graph_objects as go
import viser

import pihyst
from pihyst.experiments import _background as background
from pihyst.experiments import get_experiment, list_experiments

from .. import figures
from ..layout import PLOT_ASPECT
from ..markup import text as esc
from ..session import json_ready
from ..state import TabState


def partial_markdown(table) -> str:
    """A running experiment's finished conditions as a markdown table."""
    if table is None or len(table) == 0:
        return ""
    cols = [c for c in table.columns if c not in ("experiment",)]
    return "Partial results:\n\n" + figures.table_markdown(json_ready(table.to_dict("records")), cols)


class ExperimentsPanel:
    """The experiments of this tab.

    Parameters
    ----------
    state : TabState
    """

    def __init__(self, state: TabState):
        self.state = state
        self.experiment = None

    # -- the Experiments tab -------------------------------------------------------------------
    def build_tab(self) -> None:
        """The *Experiments* tab's widgets; call inside that tab."""
        gui = self.state.client.gui
        safe = self.state.safe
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
        self.x_name.on_update(safe(
            lambda _: setattr(self.x_desc, "content", self.catalog[self.x_name.value])))
        self.x_start.on_click(safe(self._on_start_experiment))
        self.x_cancel.on_click(safe(self._on_cancel_experiment))
        self.x_results.on_update(safe(lambda _: self._show_result()))
        self._show_result()

    def sync(self) -> None:
        """Show the current session's kept results."""
        self.x_results.options = self._result_names()
        self.x_results.value = self._result_names()[-1]

    def _result_names(self) -> list[str]:
        names = [f"{i + 1}: {e['name']}" for i, e in enumerate(self.state.doc.get("experiments", []))]
        return names or ["-"]

    def _show_result(self) -> None:
        exps = self.state.doc.get("experiments", [])
        sel = self.x_results.value
        if not exps or sel == "-":
            self.x_table.content = ""
            return
        e = exps[int(sel.split(":")[0]) - 1]
        cols = [c for c in e["table"][0] if c != "experiment"] if e["table"] else []
        self.x_table.content = (f"**{esc(e['name'])}** ({esc(e['finished_at'])}):\n\n"
                                + figures.table_markdown(e["table"], cols))
        if e.get("figure"):
            self.x_plot.figure = go.Figure(e["figure"])

    def _spec(self):
        spec = get_experiment(self.x_name.value)
        if self.x_bench.value:
            act = self.state.doc["actuator"]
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
        self.x_status.content = f"Running **{esc(spec.name)}**..."
        self.state.status.set("experiment", "Experiment **{name}** running: 0 %.", name=spec.name)
        threading.Thread(target=self._watch, args=(self.experiment,), daemon=True,
                         name=f"exp-{self.state.client.client_id}").start()

    def _on_cancel_experiment(self, _) -> None:
        if self.experiment is not None:
            self.experiment.cancel()
            self.x_status.content = "Cancelling..."

    def _watch(self, handle) -> None:
        """Show a background run's progress and partial table until it ends."""
        st = self.state
        shown = -1
        while not handle.wait(0.25) and not st.closed.is_set():
            part = handle.partial()
            with st.client.atomic():
                self.x_progress.value = round(100.0 * handle.progress, 1)
                if len(part) != shown:
                    shown = len(part)
                    self.x_status.content = (f"Running **{esc(handle.spec.name)}**: "
                                             f"{100 * handle.progress:.0f} % done, {shown} "
                                             "condition(s) finished.")
                    self.x_table.content = partial_markdown(part)
                self.state.status.set("experiment", "Experiment **{name}** running: {pct:.0f} %, "
                                      "{shown} condition(s) finished.", name=handle.spec.name,
                                      pct=100 * handle.progress, shown=shown)
        if st.closed.is_set():
            handle.cancel()
            return
        self.x_start.disabled = False
        self.x_cancel.disabled = True
        self.x_progress.animated = False
        if handle.status == "done":
            self._keep_result(handle.result())
        elif handle.status == "cancelled":
            part = handle.partial()
            self.x_status.content = (f"**{esc(handle.spec.name)} cancelled** after {len(part)} "
                                     "condition(s); nothing was kept.")
            st.status.set("experiment", "Experiment **{name}** cancelled.", name=handle.spec.name)
        else:
            self.x_status.content = (f"**{esc(handle.spec.name)} failed:** "
                                     f"{esc(handle.error, max_chars=1000)}")
            st.status.set("experiment", "Experiment **{name}** failed.", name=handle.spec.name)
            st.notify("Experiment failed", str(handle.error), error=True)

    def _keep_result(self, result) -> None:
        st = self.state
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
        with st.lock:
            st.doc.setdefault("experiments", []).append(entry)
            if rate is not None:
                st.doc["rate_fit"] = json_ready(rate)
            st.results_rev += 1
        self.x_results.options = self._result_names()
        self.x_results.value = self._result_names()[-1]
        self._show_result()
        self.x_progress.value = 100.0
        wall = float(result.info.get("wall_time_s", 0.0))
        self.x_status.content = f"**{esc(result.spec.name)} done** in {wall:.1f} s; kept in the session."
        st.status.set("experiment", "Experiment **{name}** done in {wall:.1f} s.",
                      name=result.spec.name, wall=wall)
        st.touch()
