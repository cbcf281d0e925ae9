"""The title and the *Session* folder: save, load, download, open, reset and restore a session.

Every string from outside shown here in markdown (session names, descriptions, where the model
came from) goes through :func:`app.markup.text`; notifications take plain text
(:meth:`app.state.TabState.notify`). Saves are checked against what this tab last loaded or
saved (:meth:`app.session.SessionStore.save` with the tab's ``seen`` versions), so a save never
silently replaces another tab's.
"""

from __future__ import annotations

from collections.abc import Callable

import viser

import pihyst
from pihyst.files import modelfile

from .. import markup, upload_guard
from ..errors import SessionError
from ..session import MAX_BYTES as SESSION_MAX_BYTES
from ..session import Autosave, dumps
from ..session import loads as session_loads
from ..session import validate as session_validate
from ..state import TabState

NO_AUTOSAVES = "(no autosaves)"
LISTED_AUTOSAVES = 20  # the newest autosaves offered for restoring
DESCRIPTION_CHARS = 2000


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
        #: The version of each saved session as this tab knows it: those in the folder when the
        #: tab opened, and each one it loads or saves since (see SessionStore.save).
        self.seen = state.store.versions()
        self.autosave_choices: dict[str, Autosave] = {}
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
            options = self._autosave_options()
            self.s_autosaves = gui.add_dropdown("Autosaves", options, initial_value=options[0])
            self.s_autosave_note = gui.add_markdown(self._autosave_note())
            self.s_restore = gui.add_button("Restore autosave", icon=viser.Icon.HISTORY)
            self.s_refresh = gui.add_button("Refresh the autosave list", icon=viser.Icon.REFRESH)
        self.s_restore.on_click(safe(self._on_restore))
        self.s_refresh.on_click(safe(lambda _: self.refresh_autosaves()))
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

    def _autosave_options(self) -> tuple[str, ...]:
        """Labels of the newest autosaves (time, session, tab, which run), newest first; each
        label maps to its file in :attr:`autosave_choices` (a restore reads only those)."""
        store = self.state.store
        choices: dict[str, Autosave] = {}
        for a in store.autosaves()[:LISTED_AUTOSAVES]:
            run = ("this run" if a.run == store.run_id else
                   f"earlier run {a.run}" if a.run else "an older workbench")
            label = f"{a.when} · {a.name} · {a.tab}, {run}"
            choices[label if label not in choices else f"{label} · {a.path.name}"] = a
        self.autosave_choices = choices
        return tuple(choices) or (NO_AUTOSAVES,)

    def _autosave_note(self) -> str:
        if not self.autosave_choices:
            return "<small>No autosaves to restore.</small>"
        newest = next(iter(self.autosave_choices.values()))
        return (f"<small>Newest autosave: session {markup.text(newest.name)} at {newest.when}. "
                "Choose one and press *Restore autosave* to open it in this tab.</small>")

    def refresh_autosaves(self) -> None:
        """List the autosaves in the folder now (the newest chosen)."""
        options = self._autosave_options()
        self.s_autosaves.options = options
        self.s_autosaves.value = options[0]
        self.s_autosave_note.content = self._autosave_note()

    def _on_restore(self, _) -> None:
        a = self.autosave_choices.get(self.s_autosaves.value)
        if a is None:
            raise SessionError("no autosave is chosen: there are none in this sessions folder, or "
                               "press *Refresh the autosave list* and choose one")
        doc = self.state.store.load_autosave(a)
        self.apply_session(doc, f"restored from its autosave of {a.when}")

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
        about = (f"Model {markup.text(origin)}." if origin
                 else markup.text(desc, max_chars=DESCRIPTION_CHARS))
        self.title.content = (f"**Session {markup.text(doc['name'])}** ({kind}, {sizes}; {cond})"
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
        path = st.store.save(name, doc, seen=self.seen)
        with st.lock:
            st.doc["name"] = name
            st.saved_version = st.version
        self.s_list.options = self._session_names()
        self.s_list.value = name
        self.refresh_title()
        self.refresh_autosaves()
        st.notify("Session saved", f"Saved as {path.name}.")

    def _on_load(self, _) -> None:
        doc = self.state.store.load(self.s_list.value, seen=self.seen)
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
