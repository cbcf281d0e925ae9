"""A malformed message from a client is dropped with one log line; the connection stays open.

viser 1.1.1 decodes each websocket message in the connection's receive loop: a message it cannot
decode (a ``GuiUpdateMessage`` without ``updates``, an unknown ``type``, a text frame, bytes
that are not msgpack) raises there, which ends the connection handler, closes the websocket
with code 1011 and logs a traceback; a decoded message whose handler raises (an ``updates``
that is not a mapping, a value of the wrong type) logs another traceback per message. A client
can thus drop its own tab and flood the log. Here:

- the receive loop skips messages that do not decode (:func:`_consume`);
- a ``GuiUpdateMessage`` must be a mapping of ``value`` only, which is all viser's page ever
  sends: other properties (``disabled``, ``min``, ``max``, ...) are the server's to set, so a
  client cannot enable a button the server disabled or widen a slider's range;
- an exception in a handler is caught and logged in one line.

Log lines are limited to one per 10 s, with the count of the messages dropped meanwhile.
"""

from __future__ import annotations

import logging
import threading
import time

from viser import _messages
from viser.infra import _infra

log = logging.getLogger("app")

_lock = threading.Lock()
_installed = False
_last = [0.0, 0]  # time of the last log line, messages dropped since


def _note(what: str, error: BaseException | None = None) -> None:
    detail = f": {type(error).__name__}: {str(error)[:200]}" if error is not None else ""
    with _lock:
        now = time.monotonic()
        if now - _last[0] < 10.0:
            _last[1] += 1
            return
        quiet, _last[0], _last[1] = _last[1], now, 0
    extra = f" ({quiet} more dropped since the last report)" if quiet else ""
    log.warning("dropped a malformed message from a client (%s%s)%s", what, detail, extra)


def check(message) -> str | None:
    """Why a decoded client message is refused, or None."""
    if isinstance(message, _messages.GuiUpdateMessage):
        if not isinstance(message.uuid, str):
            return "GuiUpdateMessage.uuid is not a string"
        if not isinstance(message.updates, dict) or set(message.updates) - {"value"}:
            return "GuiUpdateMessage.updates must be {'value': ...}"
    return None


async def _consume(websocket, handle_message, message_class) -> None:
    """The receive loop of one connection: decode, check, hand over; skip what fails."""
    while True:
        raw = await websocket.recv()
        if not isinstance(raw, bytes):
            _note("a text frame")
            continue
        try:
            message = message_class.deserialize(raw)
        except Exception as e:  # any decoding failure is the client's; the connection lives on
            _note("undecodable", e)
            continue
        reason = check(message)
        if reason is not None:
            _note(reason)
            continue
        handle_message(message)


def install() -> None:
    """Replace viser's receive loop and guard its message dispatch (idempotent)."""
    global _installed
    with _lock:
        if _installed:
            return
        _installed = True
    dispatch = _infra.WebsockMessageHandler._handle_incoming_message

    async def guarded_dispatch(self, client_id, message):
        try:
            await dispatch(self, client_id, message)
        except Exception as e:  # a handler choking on a client's values is not a server error
            _note(type(message).__name__, e)

    _infra.WebsockMessageHandler._handle_incoming_message = guarded_dispatch
    # ws_handler looks the loop up by name when a client connects.
    _infra._message_consumer = _consume
