"""The title and the *Session* folder: save, load, download, open and reset a session."""

from __future__ import annotations

from collections.abc import Callable

import viser

import pihyst
from pihyst import modelfile

from .. import upload_guard
from ..session import MAX_BYTES as SESSION_MAX_BYTES
from ..session import SessionError, dumps
from ..session import loads as session_loads
from ..session import validate as session_validate
from ..state import TabState


class SessionPanel:
    """The session's title line and the *Session* folder.

    Parameters
    ----------
    state : TabState
    forget_views : called under the lock when a session replaces the state, so that every
        view is drawn again.
    sync_widgets : called after that, to show the new session in every panel's widgets.
    """

    def __init__(self, state: TabState, *, forget_views: Callable[[], None],
                 sync_widgets: Callable[[], None]):
        self.state = state
        self.forget_views = forget_views
        self.sync_widgets = sync_widgets
        gui = state.client.gui
        safe = state.safe
        self.title = gui.add_markdown("")
        with gui.add_folder("Session"):
            self.s_name = gui.add_text("Session name", state.doc["name"])
            self.s_save = gui.add_button("Save session", icon=viser.Icon.DEVICE_FLOPPY)
            self.s_list = gui.add_dropdown("Saved sessions", self._session_names(),
                                           initial_value=self._initial_list_value())
            self.s_load = gui.add_button("Load selected session", icon=viser.Icon.FOLDER_OPEN)
            self.s_download = gui.add_button("Download session file", icon=viser.Icon.DOWNLOAD)
            self.s_upload = gui.add_upload_button("Open a session file", icon=viser.Icon.UPLOAD,
                                                  mime_type=".json,application/json")
            self.s_reset = gui.add_button("Reset to the loaded session", icon=viser.Icon.RESTORE)
        self.s_save.on_click(safe(self._on_save))
        self.s_load.on_click(safe(self._on_load))
        self.s_download.on_click(safe(self._on_download_session))
        self.s_upload.on_upload(safe(self._on_upload_session))
        upload_guard.limit(self.s_upload, SESSION_MAX_BYTES, lambda name, size: self.state.notify(
            "Upload refused", f"{name} is {size / 2**20:.1f} MB; session files are limited to "
            f"{SESSION_MAX_BYTES // 2**20} MB. Nothing was changed.", error=True))
        self.s_reset.on_click(safe(lambda _: self.apply_session(self.state.baseline, "reset")))

    def _session_names(self) -> list[str]:
        return self.state.store.names() or [self.state.doc["name"]]

    def _initial_list_value(self) -> str:
        names = self._session_names()
        return self.state.doc["name"] if self.state.doc["name"] in names else names[0]

    def refresh_title(self) -> None:
        """Show the session's name, its model's kind, size and conditioning, and its description."""
        doc = self.state.doc
        try:
            m = self.state.model()
            kind = m.kind
            cond = "well-conditioned" if m.is_well_conditioned else "**ill-conditioned**"
            sizes = f"{m.n_play} play + {m.n_deadzone} dead-zone"
        except pihyst.PihystError:
            kind, cond, sizes = "invalid model", "", ""
        origin = doc.get("origin")
        desc = doc.get("description", "")
        # The description tells of the model the session was saved with; once the model is
        # fitted or edited it no longer applies, and the header says where the model comes from.
        about = f"Model {origin}." if origin else desc
        self.title.content = (f"**Session `{doc['name']}`** ({kind}, {sizes}; {cond})"
                              + (f"\n\n{about}" if about else ""))

    def sync(self) -> None:
        """Show the current session's name."""
        self.s_name.value = self.state.doc["name"]

    def _on_save(self, _) -> None:
        st = self.state
        name = self.s_name.value.strip()
        doc = st.current_doc()
        doc["name"] = name
        st.model()  # refuse to save a model pihyst cannot load
        path = st.store.save(name, doc)
        with st.lock:
            st.doc["name"] = name
            st.saved_version = st.version
        self.s_list.options = self._session_names()
        self.s_list.value = name
        self.refresh_title()
        st.notify("Session saved", f"Saved as {path.name}.")

    def _on_load(self, _) -> None:
        doc = self.state.store.load(self.s_list.value)
        self.apply_session(doc, "loaded")

    def _on_download_session(self, _) -> None:
        doc = self.state.current_doc()
        self.state.client.send_file_download(f"{doc['name']}.session.json", dumps(doc).encode(),
                                            save_immediately=True)

    def _on_upload_session(self, _) -> None:
        f = self.s_upload.value
        try:  # loads() checks the size against the session limit, which covers any saved session
            doc = session_loads(f.content)
        except SessionError as e:
            raise SessionError(f"{f.name}: {e}. Nothing was changed.") from None
        self.apply_session(doc, f"opened from {f.name}")

    def apply_session(self, doc: dict, how: str) -> None:
        """Replace this tab's state with a session; a bad one changes nothing."""
        st = self.state
        doc = session_validate(doc)
        try:
            modelfile.model_from_dict(doc["model"])
            if doc.get("rate_model"):
                modelfile.model_from_dict(doc["rate_model"])
        except pihyst.PihystError as e:
            raise SessionError(f"session {doc['name']!r} holds an invalid model: {e}. "
                               "Nothing was changed.") from None
        with st.lock:
            st.replace(doc)
            self.forget_views()
        self.sync_widgets()
        st.touch()
        st.notify("Session " + how, f"Session {doc['name']!r} {how}.")
