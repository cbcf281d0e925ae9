"""The plot panel: its tabs of views, the *Tracking* tab's choices, and the 3D rate stack.

Every view is a :class:`View`: a function of :mod:`app.views` and the session keys it reads.
The worker (:mod:`app.worker`) decides when to draw; this panel draws.
"""

from __future__ import annotations

import json
import logging
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import pihyst
from pihyst.modelfile import model_to_dict

from .. import figures, views
from ..state import TabState
from .live import build_live_controls

log = logging.getLogger("app")

# viser 1.1.1 sizes a Plotly element as height = width * aspect (its docstring says width
# / height); 0.68 gives a 600 px tall figure in the 900 px panel.
PLOT_ASPECT = 0.68
TALL_ASPECT = 1.15


def state_key(doc: dict, keys: tuple[str, ...]) -> str:
    """A string that changes exactly when one of ``doc``'s ``keys`` does."""
    return json.dumps([doc.get(k) for k in keys], sort_keys=True, default=str)


@dataclass
class View:
    """A figure in the plot panel and the function that computes it."""

    name: str
    compute: Callable[[views.Snapshot], tuple[Any, str]]
    keys: tuple[str, ...]
    plot: Any = None
    note: Any = None
    last_key: str | None = None


class PlotsPanel:
    """The plot panel docked left, and the 3D scene.

    Parameters
    ----------
    state : TabState
    rate_controls : builds the *Rate* tab's buttons (called inside that tab).
    experiments_tab : builds the *Experiments* tab (called inside that tab).
    """

    def __init__(self, state: TabState, *, rate_controls: Callable[[], None],
                 experiments_tab: Callable[[], None]):
        self.state = state
        self.cache: dict = {}
        client = state.client
        gui = client.gui
        self.panel = gui.add_panel()
        self.views: list[View] = [
            View("Loop", views.loop_view, ("model", "excitation", "data", "data_rev", "fit")),
            View("Loading curve", views.loading_view, ("model", "excitation")),
            View("Inverse", views.inverse_view, ("model", "excitation")),
            View("Mapping (z-y)", views.mapping_view, ("model", "excitation", "mapping_c")),
            View("Rate", views.rate_view, ("model", "results")),
            View("Tracking", views.tracking_view, ("results", "tracking_signal",
                                                   "tracking_protocol")),
            View("Live tracking", views.live_tracking_view,
                 ("model", "actuator", "live_tracking")),
        ]
        tabs: dict[str, list[View]] = {}
        for v in self.views:  # the live run shares the Tracking tab, above the experiments
            tabs.setdefault("Tracking" if v.name == "Live tracking" else v.name, []).append(v)
        for name, members in tabs.items():
            with self.panel.add_tab(name):
                if name == "Rate":
                    rate_controls()
                for v in sorted(members, key=lambda v: v.name != "Live tracking"):
                    if v.name == "Live tracking":
                        build_live_controls(state)
                    if v.name == "Tracking":
                        self.t_signal = gui.add_dropdown("Signal", ("-",))
                        self.t_protocol = gui.add_dropdown("Protocol", ("steady", "from-rest"))
                    v.note = gui.add_markdown("")
                    aspect = TALL_ASPECT if v.name.startswith("Mapping") else PLOT_ASPECT
                    v.plot = gui.add_plotly(figures.message(v.name, "computing..."), aspect=aspect,
                                            config={"displaylogo": False, "responsive": True})
        with self.panel.add_tab("Experiments"):
            experiments_tab()
        safe, setter = state.safe, state.setter
        self.t_signal.on_update(safe(setter(("tracking_signal",), self.t_signal)))
        self.t_protocol.on_update(safe(setter(("tracking_protocol",), self.t_protocol)))
        self.panel.dock_left()
        self.panel.set_width(900)
        scene = client.scene
        scene.set_up_direction("+z")
        scene.add_grid("/grid", width=20.0, height=20.0, plane="xy", cell_size=1.0,
                       position=(7.5, 7.5, 0.0))
        client.camera.position = (44.0, -30.0, 28.0)
        client.camera.look_at = (7.5, 7.5, 6.0)

    def forget(self) -> None:
        """Draw every view again at the next update."""
        for v in self.views:
            v.last_key = None

    def draw(self, v: View, snap: views.Snapshot) -> None:
        """Compute view ``v`` from ``snap`` and show it; a failure shows its message instead."""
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
        with self.state.client.atomic():
            v.plot.figure = fig
            v.note.content = note

    def draw_stack(self, snap: views.Snapshot) -> None:
        """Draw the 3D rate stack when the model or the actuator changed since the last one."""
        key = state_key({"m": model_to_dict(snap.model), "a": snap.actuator}, ("m", "a"))
        if key == self.cache.get("stack_key"):
            return
        try:
            self._draw_stack(snap)
            self.cache["stack_key"] = key
        except pihyst.PihystError as e:
            log.info("3D stack not drawn: %s", e)

    def _draw_stack(self, s: views.Snapshot) -> None:
        loops = views.rate_stack(s, self.cache)
        um = s.units == ("um", "um")
        scale = (1.0, 15.0 / views.stack_top_rate(), 1.0)
        meas = figures.rate_stack_segments([(r, x, z) for r, x, z, _ in loops], scale=scale)
        scene = self.state.client.scene
        scene.add_line_segments("/stack/measured", meas, colors=(140, 140, 140), line_width=1.5)
        if um:
            mod = figures.rate_stack_segments([(r, x, m) for r, x, _, m in loops], scale=scale)
            scene.add_line_segments("/stack/model", mod, colors=(31, 95, 168), line_width=2.5)
        for rate, x, _, _ in loops:
            scene.add_label(f"/stack/label_{int(rate)}", f"{rate:.0f} um/s",
                            position=(float(x.max()) + 1.0, rate * scale[1], 0.0))
