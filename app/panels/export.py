"""The *Export* folder: the model and its inverse as model files, a C header, a parameter CSV."""

from __future__ import annotations

import numpy as np
import viser

import pihyst
from pihyst.files import modelfile
from pihyst.files.export import export_c, parameters_csv
from pihyst.ill_conditioned import singularity_free_from_rest

from .. import inputs, views
from ..state import TabState


class ExportPanel:
    """The *Export* folder; every button downloads a file of the current model."""

    def __init__(self, state: TabState):
        self.state = state
        self.f_export = state.client.gui.add_folder("Export", expand_by_default=False)

    def build(self) -> None:
        """Fill the folder."""
        gui = self.state.client.gui
        with self.f_export:
            self.x_prefix = gui.add_text("C prefix", "pihyst")
            items = (("Model file (JSON)", self._export_model),
                     ("Inverse model file (JSON)", self._export_inverse),
                     ("Singularity-free controller (JSON)", self._export_singularity_free),
                     ("Forced eq. 13 parameters, not an inverse (JSON)", self._export_forced),
                     ("C header", self._export_c), ("Parameters (CSV)", self._export_csv))
            for label, fn in items:
                b = gui.add_button(label, icon=viser.Icon.DOWNLOAD)
                b.on_click(self.state.job(f"Export: {label}", fn))

    def _download(self, name: str, text: str) -> None:
        """Save the file in the asking tab at once (no second click on a link)."""
        self.state.client.send_file_download(name, text.encode(), save_immediately=True)
        self.state.notify("Downloaded", f"{name} ({len(text.encode())} bytes).")

    def _singularity_free(self):
        """The singularity-free controller of the model on screen for the excitation's loop."""
        with self.state.lock:
            snap = self.state.snapshot()
        m = snap.model
        if m.kind != "modified-pi":
            raise pihyst.PihystError(f"the singularity-free controller needs a modified PI model; "
                                     f"this is {m.kind}")
        if m.creep is not None:
            # The mapping (eq. 23) has no creep operators; say which control gives a model without.
            taus = ", ".join(f"{t:.4g}" for t in m.creep.tau)
            raise pihyst.PihystError(
                f"the singularity-free controller has no creep operators and this model has creep "
                f"(tau {taus} s): set Creep to off in Data and fit and press Fit, or export the "
                "Inverse model file (JSON), the exact inverse, which keeps the creep")
        _t, x = views.excitation(m, snap.excitation)
        return singularity_free_from_rest(m, x_min=float(np.min(x)), x_max=float(np.max(x)),
                                          c=snap.mapping_c)

    def _export_singularity_free(self, _) -> None:
        self._download(f"{self.state.doc['name']}.singularity-free.json",
                       modelfile.dumps(self._singularity_free()))

    def _export_forced(self, _) -> None:
        m = self.state.model()
        self._download(f"{self.state.doc['name']}.forced-eq13-not-an-inverse.json",
                       modelfile.dumps(m.inverse(force=True)))

    def _export_model(self, _) -> None:
        self._download(f"{self.state.doc['name']}.model.json", modelfile.dumps(self.state.model()))

    def _export_inverse(self, _) -> None:
        self._download(f"{self.state.doc['name']}.inverse.json",
                       modelfile.dumps(self.state.model().inverse()))

    def _export_c(self, _) -> None:
        prefix = inputs.text("C prefix", self.x_prefix.value, max_len=64).strip()
        self._download(f"{prefix}.h", export_c(self.state.model(), prefix))

    def _export_csv(self, _) -> None:
        self._download(f"{self.state.doc['name']}.parameters.csv", parameters_csv(self.state.model()))
