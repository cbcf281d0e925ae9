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
from ..layout import CONTROL_WIDTH, MAX_PLOT_WIDTH, PLOT_ASPECT, TALL_ASPECT, plot_width
from ..markup import text as esc
from ..state import TabState
from ..view_types import Snapshot, View, state_key

__all__ = ["CONTROL_WIDTH", "EXPERIMENTS", "PLOT_CONFIG", "PlotsPanel", "View", "plot_width", "state_key"]

log = logging.getLogger("app")

PLOT_CONFIG = {"displaylogo": False, "responsive": True}
EXPERIMENTS = "Experiments"


class PlotsPanel:
    """The plot panel docked left, and the 3D scene.

    Parameters
    ----------
    state : TabState
    rate_controls : builds the *Rate* tab's buttons (called inside that tab).
    live_controls : builds the live run's widgets (called inside the *Tracking* tab).
    experiments_tab : builds the *Experiments* tab (called inside that tab).
    """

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
        self.width = plot_width(client.camera.image_width or 1600)
        self.panel.set_width(self.width)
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
                        v.note = gui.add_markdown("")
                        v.aspect = TALL_ASPECT if v.name.startswith("Mapping") else PLOT_ASPECT
                        v.plot = gui.add_plotly(
                            self._payload(figures.message(v.name, "computing..."), v.aspect),
                            aspect=v.aspect, config=None)
                self.boxes[name] = box
            with gui.add_folder(None, visible=False) as box:
                experiments_tab()
            self.boxes[EXPERIMENTS] = box
        safe, setter = state.safe, state.setter
        self.selector.on_click(safe(lambda _: self.show(self.selector.value)))
        self.t_signal.on_update(safe(setter(("tracking_signal",), self.t_signal)))
        self.t_protocol.on_update(safe(setter(("tracking_protocol",), self.t_protocol)))
        scene = client.scene
        scene.set_up_direction("+z")
        scene.add_grid("/grid", width=20.0, height=20.0, plane="xy", cell_size=1.0,
                       position=(7.5, 7.5, 0.0))
        client.camera.position = (44.0, -30.0, 28.0)
        client.camera.look_at = (7.5, 7.5, 6.0)

    def _payload(self, fig, aspect: float) -> transport.Payload:
        return transport.lighten(fig, aspect=aspect, config=PLOT_CONFIG,
                                 width_px=getattr(self, "width", MAX_PLOT_WIDTH) - 40)

    def show(self, name: str) -> None:
        """Show the view (or the *Experiments* tab) ``name``, hide the others; the worker draws
        it if it is out of date."""
        if name not in self.boxes:
            raise pihyst.PihystError(f"no view named {name!r}; pick one of {', '.join(self.boxes)}")
        with self.state.client.atomic():
            for n, box in self.boxes.items():
                box.visible = n == name
            self.selector.label = f"Showing: {name}"
        self.active = name
        self.state.wake.set()

    def shown_views(self) -> list[View]:
        """The views to keep up to date: the one on show (none for *Experiments*)."""
        return [v for v in self.views if v.group == self.active]

    def forget(self) -> None:
        """Draw every view again at the next update."""
        for v in self.views:
            v.last_key = None

    def draw(self, v: View, snap: Snapshot) -> None:
        """Compute view ``v`` from ``snap`` and show it; a failure shows its message instead."""
        if v.name == "Tracking" and snap.tracking:
            signals = sorted({k.split(" | ")[0] for k in snap.tracking["traces"]})
            if tuple(self.t_signal.options) != tuple(signals):
                self.t_signal.options = signals
        try:
            fig, note = v.compute(snap)
        except pihyst.PihystError as e:
            fig = figures.message(v.name, "not available for this model")
            note = f"**{esc(e, max_chars=1000)}**"
        except Exception as e:
            log.error("view %s failed:\n%s", v.name, traceback.format_exc())
            fig, note = figures.message(v.name, "failed"), f"**Internal error:** {esc(e)}"
        payload = self._payload(fig, v.aspect)
        with self.state.client.atomic():
            v.plot.figure = payload
            v.note.content = note

    def draw_stack(self, snap: Snapshot) -> None:
        """Draw the 3D rate stack: the actuator's loops when its settings changed, the model's
        when the model or the actuator did."""
        act_key = state_key({"a": snap.actuator}, ("a",))
        key = state_key({"m": model_to_dict(snap.model), "a": snap.actuator}, ("m", "a"))
        if key == self.cache.get("stack_key"):
            return
        try:
            self._draw_stack(snap, measured=act_key != self.cache.get("stack_act_key"))
            self.cache["stack_key"] = key
            self.cache["stack_act_key"] = act_key
        except pihyst.PihystError as e:
            log.info("3D stack not drawn: %s", e)

    def _draw_stack(self, s: Snapshot, *, measured: bool) -> None:
        loops = views.rate_stack(s, self.cache)
        um = s.units == ("um", "um")
        scale = (1.0, 15.0 / views.stack_top_rate(), 1.0)
        scene = self.state.client.scene
        if measured:
            meas = figures.rate_stack_segments(_visible([(r, x, z) for r, x, z, _ in loops]), scale=scale)
            scene.add_line_segments("/stack/measured", meas, colors=(140, 140, 140), line_width=1.5)
            # Rate labels on their own axis beside the loops, thinned so that neighbours are at
            # least 2.5 scene units apart (the bottom rates crowd together otherwise), and the
            # three axes named.
            x_axis = max(float(x.max()) for _, x, _, _ in loops) + 1.5
            last = -np.inf
            for rate, _, _, _ in loops:
                y = rate * scale[1]
                if y - last >= 2.5:
                    scene.add_label(f"/stack/label_{int(rate)}", f"{rate:.0f} um/s",
                                    position=(x_axis, y, 0.0))
                    last = y
            top = views.stack_top_rate() * scale[1]
            scene.add_label("/stack/axis_x", "input x (um)", position=(7.5, -2.0, 0.0))
            scene.add_label("/stack/axis_rate", "peak rate (um/s)", position=(7.5, top + 3.0, 0.0))
            scene.add_label("/stack/axis_z", "output z (um)", position=(-1.5, 0.0, 16.0))
        if um:
            mod = figures.rate_stack_segments(_visible([(r, x, m) for r, x, _, m in loops]), scale=scale)
            scene.add_line_segments("/stack/model", mod, colors=(31, 95, 168), line_width=2.5)


STACK_TOLERANCE_UM = 0.02


def _visible(loops):
    """The stack's loops with the points within ``STACK_TOLERANCE_UM`` of the kept polyline
    dropped (:func:`app.transport.simplify`)."""
    out = []
    for rate, x, z in loops:
        keep = transport.simplify(x, z, STACK_TOLERANCE_UM, STACK_TOLERANCE_UM)
        out.append((rate, np.asarray(x)[keep], np.asarray(z)[keep]))
    return out
