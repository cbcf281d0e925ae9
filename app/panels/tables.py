"""The *Tables* folder: open a batch summary or a sweep table and plot one column against another.

The table is read by :func:`pihyst.fleet.read_result_table` (``summary.csv``/``.json`` of
``pihyst fit --batch``, ``table.csv``/``.json`` of ``pihyst experiment SPEC --sweep``); the
figure is its columns as they are, one trace per value of the *Group by* column (for example
rmse against load, one trace per controller). Column names and cells come from the file: they
reach the dropdowns as plain one-line text, the page through :func:`app.markup.text` and the
figure through :func:`app.markup.plot_text`.
"""

from __future__ import annotations

import pandas as pd
import plotly.graph_objects as go
import viser

from pihyst.errors import DataError
from pihyst.fleet import numeric_columns, read_result_table
from pihyst.fleet._table import MAX_TABLE_BYTES

from .. import upload_guard
from ..markup import plain, plot_text
from ..markup import text as esc
from ..state import TabState

NONE = "(none)"
ROW = "(row number)"
MAX_GROUPS = 20  # more traces than this is a legend nobody reads: the rest are one "other" trace


def _labels(names: list[str]) -> dict[str, str]:
    """Dropdown label -> column name: plain one-line text, made unique."""
    out: dict[str, str] = {}
    for name in names:
        label, n = plain(name, max_chars=60) or "column", 2
        base = label
        while label in out or label in (NONE, ROW):
            label, n = f"{base} ({n})", n + 1
        out[label] = name
    return out


class TablesPanel:
    """The *Tables* folder: upload, choose columns, see the figure."""

    def __init__(self, state: TabState):
        self.state = state
        self.table = None
        self.name = ""
        self.columns: dict[str, str] = {}
        self.f_tables = state.client.gui.add_folder("Tables (batch, sweep)", expand_by_default=False)

    def build(self) -> None:
        """Fill the folder."""
        gui = self.state.client.gui
        with self.f_tables:
            self.t_upload = gui.add_upload_button(
                "Open summary / sweep table", icon=viser.Icon.UPLOAD,
                mime_type=".csv,.json,text/csv,application/json")
            self.t_x = gui.add_dropdown("X column", (ROW,))
            self.t_y = gui.add_dropdown("Y column", ("-",))
            self.t_group = gui.add_dropdown("Group by", (NONE,))
            self.t_status = gui.add_markdown("Open a `summary.csv` of a batch fit or a `table.csv` "
                                             "of a sweep.")
            self.t_plot = gui.add_plotly(go.Figure(), aspect=0.9, visible=False)
        self.t_upload.on_upload(self.state.job("Reading the table", self._on_upload))
        upload_guard.limit(self.t_upload, MAX_TABLE_BYTES, lambda name, size: self.state.notify(
            "Upload refused", f"{name} is {size / 2**20:.1f} MB; tables are limited to "
            f"{MAX_TABLE_BYTES // 2**20} MB. Nothing was changed.", error=True))
        for handle in (self.t_x, self.t_y, self.t_group):
            handle.on_update(self.state.safe(lambda _: self.draw()))

    def _on_upload(self, _) -> None:
        f = self.t_upload.value
        table = read_result_table(f.content, name=f.name)
        self.table, self.name = table, f.name
        self.columns = _labels([str(c) for c in table.columns])
        numeric = set(numeric_columns(table))
        ys = [label for label, c in self.columns.items() if c in numeric]
        if not ys:
            self.table = None
            raise DataError(f"{f.name} has no column of numbers to plot")
        groups = [label for label, c in self.columns.items()
                  if c not in numeric and table[c].nunique(dropna=True) <= MAX_GROUPS]
        with self.state.client.atomic():
            self.t_x.options = (ROW, *self.columns)
            self.t_y.options = tuple(ys)
            self.t_group.options = (NONE, *groups)
            pick = next((y for y in ys if self.columns[y] in ("rmse_um", "train_rmse_pct")), ys[0])
            self.t_y.value = pick
            sweep_x = next((label for label in self.columns if label.startswith("actuator.")), None)
            self.t_x.value = sweep_x or ("record" if "record" in self.columns else ROW)
            self.t_group.value = "controller" if "controller" in groups else NONE
        self.draw()

    def figure(self) -> go.Figure:
        """The chosen columns of the table on show."""
        t = self.table
        ycol = self.columns[self.t_y.value]
        xcol = None if self.t_x.value == ROW else self.columns[self.t_x.value]
        gcol = None if self.t_group.value == NONE else self.columns[self.t_group.value]
        fig = go.Figure()
        parts = [(None, t)] if gcol is None else list(t.groupby(gcol, sort=False, dropna=False))
        for key, part in parts:
            x = part.index if xcol is None else part[xcol]
            if not pd.api.types.is_numeric_dtype(x):
                x = x.map(lambda v: plot_text(v, max_chars=60))
            fig.add_trace(go.Scatter(x=x, y=part[ycol], mode="markers",
                                     name=plot_text(key if key is not None else ycol, max_chars=60)))
        fig.update_layout(
            title=plot_text(self.name, max_chars=80), xaxis_title=plot_text(xcol or "row", max_chars=60),
            yaxis_title=plot_text(ycol, max_chars=60), margin={"l": 50, "r": 10, "t": 40, "b": 40},
            showlegend=gcol is not None,
        )
        return fig

    def draw(self) -> None:
        """Redraw the figure from the table and the chosen columns."""
        if self.table is None or self.t_y.value not in self.columns:
            return
        fig = self.figure()
        self.t_plot.figure = fig
        self.t_plot.visible = True
        failed = int((self.table["status"] != "ok").sum()) if "status" in self.table else 0
        self.t_status.content = (f"{esc(self.name)}: {len(self.table)} rows, {len(self.columns)} columns"
                                 + (f"; {failed} records failed" if failed else ""))
