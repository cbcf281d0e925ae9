"""The *Tracking* tab's live run: the controller of the model on screen on the simulated actuator.

The settings (signal, predictor, frequency, amplitude, scored duration) are kept in the session as
``live_tracking``; the view (:func:`app.views.live_tracking_view`) is redrawn by the worker
like the others, from the newest state, whenever the model, the actuator or these change.
"""

from __future__ import annotations

from .. import inputs, views
from ..session_schema import LIVE_DURATION_S as DURATION_S
from ..session_schema import LIVE_FREQUENCY_HZ as FREQUENCY_HZ
from ..session_schema import LIVE_PP_UM as PP_UM
from ..state import TabState


def build_live_controls(state: TabState) -> None:
    """The live run's widgets; call inside the *Tracking* tab."""
    gui = state.client.gui
    cfg = views.live_settings(state.doc.get("live_tracking"))
    gui.add_markdown("**Live:** the controller of the model on screen driving the simulated "
                     "actuator (redrawn after every change):")
    widgets = {
        "signal": (gui.add_dropdown("Live signal", views.LIVE_SIGNALS, initial_value=cfg["signal"]),
                   lambda v: inputs.option("Live signal", v, views.LIVE_SIGNALS)),
        "predictor": (gui.add_dropdown("Live predictor", views.LIVE_PREDICTORS,
                                       initial_value=cfg["predictor"]),
                      lambda v: inputs.option("Live predictor", v, views.LIVE_PREDICTORS)),
        "frequency_hz": (gui.add_number("Live frequency (Hz)", float(cfg["frequency_hz"]),
                                        min=FREQUENCY_HZ[0], max=FREQUENCY_HZ[1], step=0.1),
                         lambda v: inputs.number("Live frequency (Hz)", v, lo=FREQUENCY_HZ[0],
                                                 hi=FREQUENCY_HZ[1])),
        "pp_um": (gui.add_number("Live amplitude p-p (um)", float(cfg["pp_um"]), min=PP_UM[0],
                                 max=PP_UM[1], step=0.1),
                  lambda v: inputs.number("Live amplitude p-p (um)", v, lo=PP_UM[0], hi=PP_UM[1])),
        "duration_s": (gui.add_number("Live scored duration (s)", float(cfg["duration_s"]),
                                      min=DURATION_S[0], max=DURATION_S[1], step=0.1),
                       lambda v: inputs.number("Live scored duration (s)", v, lo=DURATION_S[0],
                                               hi=DURATION_S[1])),
    }
    for key, (h, check) in widgets.items():
        def apply(v, key=key):
            with state.lock:
                live = dict(views.live_settings(state.doc.get("live_tracking")))
                if live[key] == v:
                    return
                live[key] = v
                state.doc["live_tracking"] = live
            state.touch()

        def current(key=key):
            return views.live_settings(state.doc.get("live_tracking"))[key]

        h.on_update(inputs.guard(state, h, check, apply, current))
