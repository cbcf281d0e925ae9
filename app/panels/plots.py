"""The plot panel: its views, the *Tracking* view's choices, and the 3D rate stack.

Every view is a :class:`View`: a function of :mod:`app.views` and the session keys it reads.
The worker (:mod:`app.worker`) decides when to draw; this panel draws. Only the view on show is
computed and sent: viser 1.1.1 does not tell the server which tab of a panel the browser shows
(tab changes stay in the browser), so the panel has one tab and its own row of view buttons
(:attr:`PlotsPanel.selector`); each view sits in a borderless folder that is visible only while
selected. A hidden view is not mounted in the browser at all (viser renders nothing for an
invisible element), and is drawn when it is shown. Figures go out through
:func:`app.transport.lighten` (only the points the eye can see at the figure's size).
"""

from __future__ import annotations

import logging
import traceback
from collections.abc import Callable
from typing import Any

import numpy as np

import pihyst
from pihyst.files.modelfile import model_to_dict

from .. import figures, transport, views
from ..layout import (
    CONTROL_WIDTH,
    FITS_SCREEN,
    MAX_PLOT_WIDTH,
    PLOT_ASPECT,
    PRESENTATION_SCALE,
    TALL_ASPECT,
    figure_height,
    grid_height,
    plot_width,
    presentation_width,
)
from ..markup import text as esc
from ..state import TabState
from ..view_types import Snapshot, View, state_key

__all__ = ["CONTROL_WIDTH", "EXPERIMENTS", "PLOT_CONFIG", "PlotsPanel", "View", "plot_width", "state_key"]

log = logging.getLogger("app")

PLOT_CONFIG = {"displaylogo": False, "responsive": True}
EXPERIMENTS = "Experiments"
STACK_ASPECT = 0.75
#: The plot panel's padding: a figure is this much narrower than the panel (measured in
#: Chromium: a 614 px panel holds a 593.5 px figure).
FIGURE_PADDING_PX = 21


class PlotsPanel:
    """The plot panel docked left, and the 3D scene.

    Parameters
    ----------
    state : TabState
    rate_controls : builds the *Rate* tab's buttons (called inside that tab).
    live_controls : builds the live run's widgets (called inside the *Tracking* tab).
    experiments_tab : builds the *Experiments* tab (called inside that tab).
    """

    #: The browser window's size (px) when the tab connected, and presentation mode.
    viewport: tuple[float, float] = (1600.0, 1000.0)
    presenting = False
    #: Whether this panel minimized the control panel (presentation mode, or a view that takes
    #: the window).
    minimized = False

    def __init__(self, state: TabState, *, rate_controls: Callable[[], None],
                 live_controls: Callable[[], None], experiments_tab: Callable[[], None]):
        self.state = state
        self.cache: dict = {}
        client = state.client
        gui = client.gui
        # Docked and sized before any figure is added: placing a panel remounts its content,
        # and a Plotly figure purged while its first draw is still pending makes Plotly throw
        # "Cannot read properties of undefined (reading '_redrawFromAutoMarginCount')".
        self.panel = gui.add_panel()
        self.panel.dock_left()
        # On connect nothing is docked yet: the 3D canvas spans the viewport. Set once per tab
        # (a reload follows a resized window); the user may drag the panel wider afterwards.
        self.viewport = (client.camera.image_width or 1600, client.camera.image_height or 1000)
        self.width = plot_width(self.viewport[0])
        self.panel.set_width(self.width)
        #: Presentation mode: one view, large fonts, the control panel minimized and the plot
        #: panel across the window. Kept while views are switched (a setting of this tab).
        self.presenting = False
        self.views: list[View] = [
            View("Loop", views.loop_view, ("model", "excitation", "data", "data_rev", "fit")),
            View("Loading curve", views.loading_view, ("model", "excitation")),
            View("Inverse", views.inverse_view, ("model", "excitation")),
            View("Mapping (z-y)", views.mapping_view, ("model", "excitation", "mapping_c")),
            View("Rate", views.rate_view, ("model", "results")),
            View("Live tracking", views.live_tracking_view,
                 ("model", "actuator", "live_tracking"), group="Tracking"),
            View("Tracking", views.tracking_view, ("results", "tracking_signal",
                                                   "tracking_protocol")),
        ]
        self.active = self.views[0].group
        self.boxes: dict[str, Any] = {}
        groups: dict[str, list[View]] = {}
        for v in self.views:  # the live run shares the Tracking view, above the experiments
            groups.setdefault(v.group, []).append(v)
        with self.panel.add_tab("Plots"):
            names = [*groups, EXPERIMENTS]
            self.selector = gui.add_button_group(f"Showing: {self.active}", names)
            self.present = gui.add_checkbox("Presentation mode", False,
                                            hint="Large fonts, the plots across the window, the "
                                                 "controls minimized (open them with their arrow).")
            for name, members in groups.items():
                with gui.add_folder(None, visible=name == self.active) as box:
                    for v in members:
                        v.box = box
                        if v.name == "Rate":
                            rate_controls()
                        if v.name == "Live tracking":
                            live_controls()
                        if v.name == "Tracking":
                            self.t_signal = gui.add_dropdown("Signal", ("-",))
                            self.t_protocol = gui.add_dropdown("Protocol", ("steady", "from-rest"))
                        fits = v.name == FITS_SCREEN  # its caption under the figure (app/layout.py)
                        if not fits:
                            v.note = gui.add_markdown("")
                        v.aspect = TALL_ASPECT if fits else PLOT_ASPECT
                        v.plot = gui.add_plotly(
                            self._payload(figures.message(v.name, "computing..."), v.aspect),
                            aspect=v.aspect, config=None)
                        if fits:
                            v.note = gui.add_markdown("")
                self.boxes[name] = box
            with gui.add_folder(None, visible=False) as box:
                experiments_tab()
            self.boxes[EXPERIMENTS] = box
            self.stack_on = gui.add_checkbox("Show the 3D rate stack", False,
                                             hint="Loops of the model at several input rates, in 3D "
                                                  "(follows the model after every change).")
            with gui.add_folder(None, visible=False) as self.stack_box:
                self.stack_plot = gui.add_plotly(
                    self._payload(figures.message("Loops at several input rates", "computing..."),
                                  STACK_ASPECT), aspect=STACK_ASPECT, config=None)
        safe, setter = state.safe, state.setter
        self.selector.on_click(safe(lambda _: self.show(self.selector.value)))
        self.t_signal.on_update(safe(setter(("tracking_signal",), self.t_signal)))
        self.t_protocol.on_update(safe(setter(("tracking_protocol",), self.t_protocol)))
        self.present.on_update(safe(lambda _: self.set_presenting(self.present.value)))
        self.stack_on.on_update(safe(lambda _: self.show_stack(self.stack_on.value)))
        self.sync()

    @property
    def figure_width(self) -> float:
        """Width in px of a figure in the plot panel (the panel less its padding)."""
        return self.width - FIGURE_PADDING_PX

    @property
    def scale(self) -> float:
        return PRESENTATION_SCALE if self.presenting else 1.0

    def _payload(self, fig, aspect: float) -> transport.Payload:
        return transport.lighten(fig, aspect=aspect, config=PLOT_CONFIG,
                                 width_px=getattr(self, "width", MAX_PLOT_WIDTH) - FIGURE_PADDING_PX)

    def set_presenting(self, on: bool) -> None:
        """Presentation mode on or off: the control panel minimized (or expanded back), the plot
        panel across the window (or back to its width), every view drawn again at the fonts of
        the mode, and the 3D stack hidden while presenting."""
        self.presenting = bool(on)
        self._arrange()
        self._record()
        self.forget()
        self.state.wake.set()

    def _record(self) -> None:
        """Keep the mode and the view on show in the session document (saved with it, restored
        by :meth:`sync`; not an edit: nothing is marked unsaved)."""
        with self.state.lock:
            self.state.doc["presentation"] = {"on": self.presenting, "view": self.active}

    def sync(self) -> None:
        """Show the session's saved view and presentation mode (its ``presentation`` entry); a
        session without one leaves both as they are."""
        saved = self.state.doc.get("presentation")
        if not saved:
            return
        view, on = saved["view"], bool(saved["on"])
        if view != self.active:
            self.show(view)
        if on != self.present.value:
            self.present.value = on  # runs set_presenting (viser calls back at once)
        if on != self.presenting:  # a handle whose callback did not run (tests without a browser)
            self.set_presenting(on)
        self._record()

    def _arrange(self) -> bool:
        """Minimize or expand the control panel and size the plot panel for the mode and the
        view on show: presentation mode takes the window; the view that fits the screen takes the
        notifications' room too (the controls stay: their sliders are what a demo moves); True
        when the width changed."""
        vw = self.viewport[0]
        fits = self.active == FITS_SCREEN
        take = self.presenting
        width = presentation_width(vw) if take else plot_width(vw, wide=fits)
        main = self.state.client.gui.main_panel
        changed = width != self.width
        with self.state.client.atomic():
            if take != self.minimized:
                if take:
                    main.minimize()
                else:
                    main.expand()
            if changed:
                self.panel.set_width(width)
            self.stack_box.visible = self.stack_on.value and not self.presenting
            self.stack_on.visible = not self.presenting
        self.minimized, self.width = take, width
        return changed

    def show_stack(self, on: bool) -> None:
        """Show (and draw, once the state rests) or hide the 3D rate stack."""
        self.stack_box.visible = bool(on) and not self.presenting
        self.cache.pop("stack_key", None)
        self.state.wake.set()

    def show(self, name: str) -> None:
        """Show the view (or the *Experiments* tab) ``name``, hide the others; the worker draws
        it if it is out of date."""
        if name not in self.boxes:
            raise pihyst.PihystError(f"no view named {name!r}; pick one of {', '.join(self.boxes)}")
        self.active = name
        self._record()
        with self.state.client.atomic():
            for n, box in self.boxes.items():
                box.visible = n == name
            self.selector.label = f"Showing: {name}"
            if self._arrange():
                self.forget()
        self.state.wake.set()

    def shown_views(self) -> list[View]:
        """The views to keep up to date: the one on show (none for *Experiments*)."""
        return [v for v in self.views if v.group == self.active]

    def forget(self) -> None:
        """Draw every view again at the next update (the 3D stack too)."""
        for v in self.views:
            v.last_key = None
        self.cache.pop("stack_key", None)

    def draw(self, v: View, snap: Snapshot) -> None:
        """Compute view ``v`` from ``snap`` and show it; a failure shows its message instead."""
        if v.name == "Tracking" and snap.tracking:
            signals = sorted({k.split(" | ")[0] for k in snap.tracking["traces"]})
            if tuple(self.t_signal.options) != tuple(signals):
                self.t_signal.options = signals
        w = self.figure_width
        h = (grid_height(self.viewport[1]) if v.name == FITS_SCREEN
             else figure_height(w, self.viewport[1], presenting=self.presenting))
        with figures.page(w, h, self.scale, fit=v.name == FITS_SCREEN):
            try:
                fig, note = v.compute(snap)
            except pihyst.PihystError as e:
                fig = figures.message(v.name, "not available for this model")
                note = f"**{esc(e, max_chars=1000)}**"
            except Exception as e:
                log.error("view %s failed:\n%s", v.name, traceback.format_exc())
                fig, note = figures.message(v.name, "failed"), f"**Internal error:** {esc(e)}"
        # The teaching grid may be taller than the page (layout.height); the element follows.
        aspect = float(transport.figure_height(fig) or h) / w
        payload = self._payload(fig, aspect)
        with self.state.client.atomic():
            if abs(aspect - v.aspect) > 1e-3:
                v.aspect = aspect
                v.plot.aspect = aspect
            v.plot.figure = payload
            v.note.content = note
        # Sent now: viser otherwise holds messages that arrive after its last send for up to a
        # 60th of a second (its window), which a slider press would wait for.
        self.state.client.flush()

    def draw_stack(self, snap: Snapshot) -> None:
        """Draw the 3D rate stack when it is shown and its inputs changed: the model, its units,
        the actuator's settings and (for a model not in um) the excitation."""
        if not self.stack_on.value or self.presenting:
            return
        key = state_key({"m": model_to_dict(snap.model), "a": snap.actuator, "e": snap.excitation,
                         "w": self.width}, ("m", "a", "e", "w"))
        if key == self.cache.get("stack_key"):
            return
        try:
            loops, source = views.rate_stack(snap, self.cache)
            w = self.figure_width
            with figures.page(w, w * STACK_ASPECT, self.scale):
                fig = figures.rate_stack(_visible(loops), units=snap.units, source=source)
        except pihyst.PihystError as e:
            log.info("3D stack not drawn: %s", e)
            with figures.page(self.figure_width, self.figure_width * STACK_ASPECT, self.scale):
                fig = figures.message("Loops at several input rates", f"not available: {e}")
        self.stack_plot.figure = self._payload(fig, STACK_ASPECT)
        self.cache["stack_key"] = key


STACK_TOLERANCE_UM = 0.02


def _visible(loops):
    """The stack's loops ``(rate, x, measured or None, model)`` as ``(rate, (x, measured) or
    None, (x, model))``, the points within ``STACK_TOLERANCE_UM`` (in the model's units) of
    each kept polyline dropped (:func:`app.transport.simplify`)."""
    out = []
    for rate, x, meas, mod in loops:
        x = np.asarray(x)
        k_mod = transport.simplify(x, mod, STACK_TOLERANCE_UM, STACK_TOLERANCE_UM)
        m = None
        if meas is not None:
            k = transport.simplify(x, meas, STACK_TOLERANCE_UM, STACK_TOLERANCE_UM)
            m = (x[k], np.asarray(meas)[k])
        out.append((rate, m, (x[k_mod], np.asarray(mod)[k_mod])))
    return out
