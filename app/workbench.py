"""One browser tab's workbench: its panels composed on one shared state, and its threads.

Wiring follows one rule: a callback only records what changed in the tab's
:class:`~app.state.TabState` (under its lock) and wakes the tab's worker
(:mod:`app.worker`), which recomputes the views from the newest state. Every tab has its own
:class:`Workbench`, built from ``client.gui`` and ``client.scene``, so tabs never share
sliders. The controls live in :mod:`app.panels`, one module per panel.
"""

from __future__ import annotations

import numpy as np
import viser

from . import upload_guard
from .layout import CONTROL_WIDTH
from .panels.data_fit import DataFitPanel
from .panels.experiments import ExperimentsPanel
from .panels.export import ExportPanel
from .panels.live import build_live_controls
from .panels.parameters import ParametersPanel
from .panels.plots import PlotsPanel
from .panels.rate import RatePanel
from .panels.session_panel import SessionPanel
from .panels.tables import TablesPanel
from .resources import titlebar
from .session import SessionStore
from .state import TabState
from .worker import TabWorker


class Workbench:
    """The state, panels and threads of one browser tab.

    Parameters
    ----------
    client : viser.ClientHandle
    store : SessionStore
    initial : dict
        A validated session document to start from.
    """

    def __init__(self, client: viser.ClientHandle, store: SessionStore, initial: dict):
        self.client = client
        self.state = st = TabState(client, store, initial)
        gui = client.gui
        gui.configure_theme(
            titlebar_content=titlebar(), control_width="large", show_logo=False,
            show_share_button=False, brand_color=(31, 95, 168),
        )
        gui.main_panel.dock_right()
        gui.main_panel.set_width(CONTROL_WIDTH)
        gui.set_panel_label("pihyst workbench")
        # The plot panel and its worker first: the view on show is drawn while the controls are
        # still being built, so its figure reaches the browser before the control panels' many
        # messages instead of after them (page open, benchmarks/bench_browser.py --profile).
        self.experiments = ExperimentsPanel(st)
        self.rate = RatePanel(st, model_replaced=self.model_replaced)
        self.plots = PlotsPanel(st, rate_controls=self.rate.build,
                                live_controls=lambda: build_live_controls(st),
                                experiments_tab=self.experiments.build_tab)
        self.threads = TabWorker(st, self.plots)
        self.threads.worker.start()
        st.touch()
        self.session = SessionPanel(st, forget_views=self._forget_views,
                                    sync_widgets=self._sync_widgets)
        self.parameters = ParametersPanel(st, model_replaced=self.model_replaced,
                                          set_data=self._set_data)
        # *Data and fit* right under the title, above the Session folder and the sliders.
        self.data = DataFitPanel(st, structure=self.parameters.chosen_structure,
                                 model_replaced=self.model_replaced,
                                 order=self.session.title.order + 0.5)
        self.export = ExportPanel(st)
        self.parameters.build()
        self.data.build()
        self.export.build()
        self.tables = TablesPanel(st)
        self.tables.build()
        self.parameters.build_sliders()
        self.parameters.title_changed = self.session.refresh_title
        self.session.refresh_title()
        st.touch()
        st.saved_version = st.version  # autosave only what the user changed
        self.threads.autosaver.start()

    def model_replaced(self) -> None:
        """After a panel replaced the model: rebuild the sliders and the title, redraw."""
        self.parameters.build_sliders()
        self.session.refresh_title()
        self.state.touch()

    def _set_data(self, meta: dict, x: np.ndarray, z: np.ndarray) -> None:
        self.data.set_data(meta, x, z)

    def _forget_views(self) -> None:
        self.plots.forget()

    def _sync_widgets(self) -> None:
        with self.client.atomic():
            self.session.sync()
            self.parameters.sync()
            self.data.sync()
            self.experiments.sync()
            self.rate.sync()
            self.plots.sync()
            self.session.refresh_title()

    def apply_session(self, doc: dict, how: str) -> None:
        """Replace this tab's state with a session; a bad one changes nothing."""
        self.session.apply_session(doc, how)

    def close(self) -> None:
        """Stop the tab's threads (the tab was closed) and drop its upload limits."""
        self.state.closed.set()
        self.state.wake.set()
        upload_guard.forget(self.data.d_upload)
        upload_guard.forget(self.session.s_upload)
        upload_guard.forget(self.tables.t_upload)
        self.rate.close()
