"""Refuse an oversized upload before its bytes are buffered.

viser 1.1.1 assembles an upload in server memory, part by part, and calls the button's
``on_upload`` only when it is complete; it has no size limit of its own (a 300 MB upload was
buffered whole, 86 s, before the app could refuse it, and its memory stayed). This module wraps
viser's two upload message handlers.

Every id in an upload message is chosen by the client, so none of them is trusted for the limit.
A transfer is registered only if it names an upload button with a limit that belongs to the GUI
of the client sending it; the limit is then stored in viser's own record of the transfer, and
every part is counted against that record, never against the id the part carries (a client
naming another id buffered 400 MB under a 50 MB cap). The declared sizes of one client's
unfinished transfers together stay within the limit, so parallel transfers cannot add up
either. A part naming another button than its transfer, or carrying more bytes than declared,
ends the transfer. ``on_refused`` then tells the user. The wrapper is installed once, before any
tab exists (viser binds the handlers when a client's GUI is created).

Tested by ``tests/test_upload_guard.py`` (crafted messages) and in the browser by
``tests/e2e/test_workbench.py`` (an upload over the limit is refused with a message and the
session stays drawn).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

from viser import _gui_api

log = logging.getLogger("app")

Refused = Callable[[str, int], None]  # (file name, bytes declared or received)

_lock = threading.Lock()
_limits: dict[str, tuple[int, Refused]] = {}
_installed = False
_KEY = "pihyst_limit"  # our entry in viser's per-transfer state: (bytes, on_refused, button uuid)


def limit(handle, max_bytes: int, on_refused: Refused) -> None:
    """Refuse uploads over ``max_bytes`` to the upload button ``handle``.

    An upload button without a limit accepts nothing: a limit is what makes it usable.
    """
    install()
    with _lock:
        _limits[handle._impl.uuid] = (int(max_bytes), on_refused)


def forget(handle) -> None:
    """Drop the limit of a removed button (its tab closed)."""
    with _lock:
        _limits.pop(handle._impl.uuid, None)


def _refuse(on_refused: Refused | None, name: str, size: int) -> None:
    if on_refused is None:
        return
    try:
        on_refused(name, size)
    except Exception:  # a message that cannot be shown must not break viser's handler
        log.exception("could not report a refused upload")


def _pending_bytes(api, client_id) -> int:
    """Bytes declared by this client's unfinished transfers."""
    return sum(int(s.get("total_bytes", 0)) for s in list(api._current_file_upload_states.values())
               if s.get("client_id") == client_id)


def _start_refusal(api, client_id, message) -> tuple[str, Refused | None] | None:
    """Why the transfer ``message`` starts may not be registered (None: it may)."""
    uuid = message.source_component_uuid
    with _lock:
        lim = _limits.get(uuid)
    # The button must be in the GUI that received the message, i.e. the sending client's own.
    handles = getattr(api, "_gui_input_handle_from_uuid", {})
    if lim is None or not isinstance(uuid, str) or uuid not in handles:
        return f"names no upload button of this tab ({uuid!r})", None
    size = message.size_bytes
    if not isinstance(size, int) or isinstance(size, bool) or size < 0:
        return f"declares an invalid size ({size!r})", lim[1]
    pending = _pending_bytes(api, client_id)
    if size > lim[0]:
        return f"{size} bytes declared", lim[1]
    if pending + size > lim[0]:
        return f"{size} bytes declared beside {pending} bytes of unfinished uploads", lim[1]
    return None


def install() -> None:
    """Wrap viser's upload handlers (idempotent)."""
    global _installed
    with _lock:
        if _installed:
            return
        _installed = True
    start, part = _gui_api.GuiApi._handle_file_transfer_start, _gui_api.GuiApi._handle_file_transfer_part

    def guarded_start(self, client_id, message):
        refusal = _start_refusal(self, client_id, message)
        if refusal is not None:
            why, on_refused = refusal
            log.info("upload %r refused: %s", message.filename, why)
            size = message.size_bytes if isinstance(message.size_bytes, int) else 0
            _refuse(on_refused, str(message.filename), int(size))
            return None
        # The limit and the button are taken now, from the server's side, and kept with the
        # transfer; the parts' own ids are not consulted again.
        with _lock:
            max_bytes, on_refused = _limits[message.source_component_uuid]
        self._current_file_upload_states.pop(message.transfer_uuid, None)
        result = start(self, client_id, message)
        state = self._current_file_upload_states.get(message.transfer_uuid)
        if state is not None:
            state[_KEY] = (max_bytes, on_refused, message.source_component_uuid)
        return result

    def guarded_part(self, client_id, message):
        state = self._current_file_upload_states.get(message.transfer_uuid)
        if state is None:
            return None  # viser drops parts of unknown transfers too
        record = state.get(_KEY)
        why = None
        if record is None:
            why = "it was not registered by the guard"
        elif state.get("client_id") != client_id:
            why = "a part came from another client"
        elif message.source_component_uuid != record[2]:
            why = f"a part names another button ({message.source_component_uuid!r})"
        else:
            received = state["transferred_bytes"] + len(message.content)
            if received > record[0]:
                why = f"{received} bytes received"
            elif received > state["total_bytes"]:
                why = f"{received} bytes received, {state['total_bytes']} declared"
        if why is not None:
            self._current_file_upload_states.pop(message.transfer_uuid, None)
            log.info("upload %r refused: %s", state.get("filename"), why)
            if record is not None:
                _refuse(record[1], str(state.get("filename")),
                        state["transferred_bytes"] + len(message.content))
            return None
        return part(self, client_id, message)

    _gui_api.GuiApi._handle_file_transfer_start = guarded_start
    _gui_api.GuiApi._handle_file_transfer_part = guarded_part
