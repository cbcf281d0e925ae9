"""The *Export* folder: the model and its inverse as model files, a C header, a parameter CSV."""

from __future__ import annotations

import viser

from pihyst import modelfile
from pihyst.export import export_c, parameters_csv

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
                     ("C header", self._export_c), ("Parameters (CSV)", self._export_csv))
            for label, fn in items:
                b = gui.add_button(label, icon=viser.Icon.DOWNLOAD)
                b.on_click(self.state.safe(fn))

    def _download(self, name: str, text: str) -> None:
        self.state.client.send_file_download(name, text.encode())

    def _export_model(self, _) -> None:
        self._download(f"{self.state.doc['name']}.model.json", modelfile.dumps(self.state.model()))

    def _export_inverse(self, _) -> None:
        self._download(f"{self.state.doc['name']}.inverse.json",
                       modelfile.dumps(self.state.model().inverse()))

    def _export_c(self, _) -> None:
        prefix = self.x_prefix.value.strip()
        self._download(f"{prefix}.h", export_c(self.state.model(), prefix))

    def _export_csv(self, _) -> None:
        self._download(f"{self.state.doc['name']}.parameters.csv", parameters_csv(self.state.model()))
