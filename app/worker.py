"""A tab's background threads: the worker that redraws its views and the autosave loop.

The worker waits to be woken by :meth:`~app.state.TabState.touch` (or by the plot panel when
another view is shown), takes the newest state and redraws the view on show if its inputs
changed; hidden views are drawn when they are shown. As soon as a newer state arrives it starts
over from it (latest wins), so bursts of slider events coalesce. The 3D rate stack is drawn last,
when the view on show is up to date and the state has rested for ``STACK_SETTLE_S`` (during a
drag the figure on show gets the browser to itself). The autosave loop reports in the status line.
"""

from __future__ import annotations

import logging
import threading
import time

import pihyst

from .errors import SessionError
from .state import TabState
from .view_types import ViewDrawer, state_key

log = logging.getLogger("app")

#: Seconds between a tab's autosaves (``python -m app --autosave-seconds S`` sets it for the
#: server's tabs; each loop reads it before every wait).
AUTOSAVE_S = 3.0
STACK_SETTLE_S = 0.3  # the 3D stack follows once the sliders rest this long
VIEW_INPUTS = ("model", "excitation", "data", "fit", "actuator", "mapping_c",
               "tracking_signal", "tracking_protocol", "live_tracking")


class TabWorker:
    """The redraw thread and the autosave thread of one tab (both end when the tab closes)."""

    def __init__(self, state: TabState, plots: ViewDrawer):
        self.state = state
        self.plots = plots
        cid = state.client.client_id
        self.worker = threading.Thread(target=self._work, name=f"wb-{cid}", daemon=True)
        self.autosaver = threading.Thread(target=self._autosave, name=f"as-{cid}", daemon=True)

    def _work(self) -> None:
        st = self.state
        while not st.closed.is_set():
            if not st.wake.wait(timeout=0.5):
                continue
            st.wake.clear()
            with st.lock:
                version = st.version
                doc_view = {k: st.doc.get(k) for k in VIEW_INPUTS}
                doc_view["data_rev"] = st.data_rev
                doc_view["results"] = st.results_rev
            try:
                snap = st.snapshot()
            except pihyst.PihystError as e:
                st.notify("Model not valid", str(e), error=True)
                continue
            for v in self.plots.shown_views():
                if st.version != version or st.closed.is_set():
                    break
                key = state_key(doc_view, v.keys)
                if key == v.last_key:
                    continue
                self.plots.draw(v, snap)
                v.last_key = key
            else:
                if st.version == version and self._settled(version):
                    self.plots.draw_stack(snap)

    def _settled(self, version: int) -> bool:
        """Wait until the state has not changed for ``STACK_SETTLE_S``; False when it changed
        meanwhile (the worker then starts over from the newer state)."""
        st = self.state
        while not st.closed.is_set():
            rest = STACK_SETTLE_S - (time.monotonic() - st.touched_at)
            if rest <= 0:
                return st.version == version
            if st.wake.wait(rest) or st.version != version:
                return False
        return False

    def _autosave(self) -> None:
        """Every few seconds, save what the user changed to this tab's own autosave file."""
        st = self.state
        while not st.closed.wait(AUTOSAVE_S):
            if st.version == st.saved_version:
                continue
            version = st.version
            try:
                doc = st.current_doc()
                path = st.store.autosave(doc["name"], f"tab{st.client.client_id}", doc)
                st.saved_version = version
                st.status.set("autosave", "Autosaved at {at} (autosave/{file}).",
                              at=time.strftime("%H:%M:%S"), file=path.name)
            except (pihyst.PihystError, SessionError, OSError) as e:
                log.warning("autosave failed: %s", e)
                st.status.set("autosave", "**Autosave failed** at {at}: {error}. Save the session "
                              "under a name to keep your changes.", at=time.strftime("%H:%M:%S"),
                              error=str(e))
