"""Refuse an oversized upload before its bytes are buffered.

viser 1.1.1 assembles an upload in server memory, part by part, and calls the button's
``on_upload`` only when it is complete; it has no size limit of its own (a 300 MB upload was
buffered whole, 86 s, before the app could refuse it, and its memory stayed). This module wraps
viser's two upload message handlers: a transfer whose declared size is over the button's limit
is never registered (its parts are then dropped by viser as they arrive), and one whose parts
add up to more than the limit is dropped at the part that crosses it. ``on_refused`` then tells
the user. The wrapper is installed once, before any tab exists (viser binds the handlers when a
client's GUI is created); buttons without a limit are untouched.

Tested in the browser by ``tests/e2e/test_workbench.py`` (an upload over the limit is refused
with a message and the session stays drawn).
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


def limit(handle, max_bytes: int, on_refused: Refused) -> None:
    """Refuse uploads over ``max_bytes`` to the upload button ``handle``."""
    install()
    with _lock:
        _limits[handle._impl.uuid] = (int(max_bytes), on_refused)


def forget(handle) -> None:
    """Drop the limit of a removed button (its tab closed)."""
    with _lock:
        _limits.pop(handle._impl.uuid, None)


def _refuse(on_refused: Refused, name: str, size: int) -> None:
    try:
        on_refused(name, size)
    except Exception:  # a message that cannot be shown must not break viser's handler
        log.exception("could not report a refused upload")


def install() -> None:
    """Wrap viser's upload handlers (idempotent)."""
    global _installed
    with _lock:
        if _installed:
            return
        _installed = True
    start, part = _gui_api.GuiApi._handle_file_transfer_start, _gui_api.GuiApi._handle_file_transfer_part

    def guarded_start(self, client_id, message):
        lim = _limits.get(message.source_component_uuid)
        if lim is not None and message.size_bytes > lim[0]:
            log.info("upload %r refused: %d bytes declared", message.filename, message.size_bytes)
            _refuse(lim[1], message.filename, int(message.size_bytes))
            return None
        return start(self, client_id, message)

    def guarded_part(self, client_id, message):
        state = self._current_file_upload_states.get(message.transfer_uuid)
        lim = _limits.get(message.source_component_uuid)
        if state is not None and lim is not None:
            received = state["transferred_bytes"] + len(message.content)
            if received > lim[0]:
                self._current_file_upload_states.pop(message.transfer_uuid, None)
                log.info("upload %r refused: %d bytes received", state["filename"], received)
                _refuse(lim[1], state["filename"], received)
                return None
        return part(self, client_id, message)

    _gui_api.GuiApi._handle_file_transfer_start = guarded_start
    _gui_api.GuiApi._handle_file_transfer_part = guarded_part
