"""Only the workbench's own page connects: the Origin, Host and token check of every handshake.

viser 1.1.1 accepts a websocket from any page: a page served from another local port, or a
client claiming ``Origin: http://evil.example``, received the whole tab and could overwrite a
saved session, and binding to loopback does not stop a web page the user visits, nor a DNS
rebinding name that resolves to 127.0.0.1. Every HTTP request and websocket upgrade to the
workbench's port is therefore checked before viser sees it (so before any tab is built):

- **Host** must name the served address (``127.0.0.1:PORT``, ``localhost:PORT``,
  ``[::1]:PORT``) or the host of an allowed origin (a reverse proxy): a rebinding name is
  refused.
- **Origin** must be the page's own origin (the same list), or one given with
  ``--allow-origin``. A websocket upgrade without an Origin is refused (browsers always send
  one; a client that leaves it out is not the workbench's page). A plain GET without one is a
  navigation, and served.
- With a **token** (required when the server listens beyond loopback, like Jupyter's), every
  request must carry it: ``?token=`` in the URL printed at start, or the cookie that the first
  such request sets (the viser page opens its websocket without the URL's query, but the
  browser sends the cookie). The Host is then free (the machine's own name or address), and
  the Origin must match it.

Refusals are HTTP 403 with a one-line reason; the log gets at most one line per 10 s.

viser builds its ``websockets`` server inside a private method, so the check is installed by
wrapping ``websockets.asyncio.server.Server`` construction: only a server whose request hook is
viser's own HTTP handler is wrapped, and the gate is found by the port the request arrived on
(:func:`register`). A port with no registered gate (the instant between viser binding it and
:class:`~app.server.WorkbenchServer` registering, or a plain viser server in the same process)
is refused: nothing is served that has not been given its rules.
"""

from __future__ import annotations

import hmac
import http
import logging
import secrets
import threading
import time
from dataclasses import dataclass, field
from urllib.parse import parse_qs, urlsplit

import websockets.asyncio.server as ws_server

from pihyst.errors import PihystError

log = logging.getLogger("app")

LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")
COOKIE_PREFIX = "pihyst-token-"


class OriginError(PihystError):
    """A bad ``--allow-origin`` or ``--host`` value."""


def new_token() -> str:
    """A random token for a server reachable beyond loopback (32 URL-safe characters)."""
    return secrets.token_urlsafe(24)


def is_loopback(host: str) -> bool:
    """Whether ``host`` names this machine only."""
    return host in LOOPBACK_HOSTS or host.startswith("127.")


def normalise_origin(url: str) -> str:
    """``scheme://host[:port]`` of ``url``, lower case; raises :class:`OriginError` otherwise."""
    if not isinstance(url, str):
        raise OriginError(f"`--allow-origin` must be a URL like https://host[:port]; got {url!r}")
    try:
        parts = urlsplit(url.strip())
        port = parts.port
    except ValueError:
        raise OriginError(f"`--allow-origin` must be a URL like https://host[:port]; got {url!r}") from None
    if (parts.scheme not in ("http", "https") or not parts.hostname or parts.path not in ("", "/")
            or parts.query or parts.fragment or parts.username or parts.password):
        raise OriginError(f"`--allow-origin` must be a URL like https://host[:port] (no path); got {url!r}")
    host = parts.hostname.lower()
    if ":" in host:
        host = f"[{host}]"
    return f"{parts.scheme}://{host}" + (f":{port}" if port is not None else "")


def _host_names(port: int) -> set[str]:
    names = {"127.0.0.1", "localhost", "[::1]"}
    out = {f"{n}:{port}" for n in names}
    if port == 80:
        out |= names
    return out


@dataclass
class Gate:
    """What one workbench server accepts.

    Parameters
    ----------
    allow_origins : origins (``scheme://host[:port]``) of a reverse proxy, accepted beside the
        page's own; their hosts are accepted as Host too.
    token : when given, every request must carry it (query ``token`` or the cookie).
    """

    allow_origins: tuple[str, ...] = ()
    token: str | None = None
    _logged: float = field(default=0.0, repr=False)
    _quiet: int = field(default=0, repr=False)

    def __post_init__(self):
        self.allow_origins = tuple(normalise_origin(o) for o in self.allow_origins)

    def cookie_name(self, port: int) -> str:
        # Browsers share cookies between the ports of one host: the port keeps two servers apart.
        return f"{COOKIE_PREFIX}{port}"

    def refusal(self, request, port: int) -> str | None:
        """Why ``request`` (a websockets ``Request``) to ``port`` is refused, or None."""
        headers = request.headers
        hosts = headers.get_all("Host")
        origins = headers.get_all("Origin")
        upgrade = ",".join(headers.get_all("Upgrade")).lower()
        if len(hosts) != 1:
            return "the request must carry one Host header"
        host = hosts[0].strip().lower()
        if len(origins) > 1:
            return "the request carries several Origin headers"
        origin = origins[0].strip().lower().rstrip("/") if origins else None
        own = {f"http://{h}" for h in _host_names(port)}
        proxied = {urlsplit(o).netloc for o in self.allow_origins}
        if self.token is None and host not in _host_names(port) | proxied:
            return f"Host {host[:80]!r} is not this workbench's address"
        if origin is None:
            if "websocket" in upgrade:
                return "a websocket without an Origin is not the workbench's page"
        elif origin not in own and origin not in self.allow_origins:
            same = self.token is not None and origin in (f"http://{host}", f"https://{host}")
            if not same:
                return f"Origin {origin[:80]!r} is not this workbench's page"
        if self.token is not None and not self.has_token(request, port):
            return "the token is missing or wrong: open the URL the workbench printed at start"
        return None

    def query_token(self, request) -> str | None:
        values = parse_qs(urlsplit(request.path).query).get("token")
        return values[0] if values else None

    def has_token(self, request, port: int) -> bool:
        given = [self.query_token(request)]
        name = self.cookie_name(port)
        for line in request.headers.get_all("Cookie"):
            for item in line.split(";"):
                key, _, value = item.strip().partition("=")
                if key == name:
                    given.append(value)
        want = self.token.encode()
        return any(g is not None and hmac.compare_digest(g.encode("utf-8", "replace"), want) for g in given)

    def note(self, reason: str, port: int) -> None:
        """Log a refusal: one line per 10 s at most (a hostile page may retry in a loop)."""
        now = time.monotonic()
        if now - self._logged < 10.0:
            self._quiet += 1
            return
        extra = f" ({self._quiet} more since the last report)" if self._quiet else ""
        self._logged, self._quiet = now, 0
        log.warning("refused a connection to port %d: %s%s", port, reason, extra)


_lock = threading.Lock()
_gates: dict[int, Gate] = {}
_NO_GATE = Gate()  # only reports refusals for ports without a gate
_installed = False


def register(port: int, gate: Gate) -> None:
    """Apply ``gate`` to requests arriving on ``port``."""
    with _lock:
        _gates[int(port)] = gate


def unregister(port: int) -> None:
    with _lock:
        _gates.pop(int(port), None)


def _is_viser_handler(fn) -> bool:
    return (getattr(fn, "__module__", "") == "viser.infra._infra"
            and getattr(fn, "__name__", "") == "viser_http_server")


def _guard(inner):
    def guarded(connection, request):
        try:
            port = int(connection.local_address[1])
            with _lock:
                gate = _gates.get(port)
            if gate is None:
                gate, reason = _NO_GATE, "no workbench is registered on this port (yet)"
            else:
                reason = gate.refusal(request, port)
        except Exception:  # never a 500 with a traceback: a request we cannot read is refused
            log.exception("could not check a request")
            port, gate, reason = -1, _NO_GATE, "the request could not be checked"
        if reason is not None:
            gate.note(reason, port)
            return connection.respond(http.HTTPStatus.FORBIDDEN, f"pihyst workbench: {reason}\n")
        response = inner(connection, request)
        if response is not None and gate.token is not None and gate.query_token(request) is not None:
            # The URL's token becomes a cookie, which the page's websocket then carries.
            response.headers["Set-Cookie"] = (f"{gate.cookie_name(port)}={gate.token}; Path=/; "
                                              "HttpOnly; SameSite=Strict")
        return response

    return guarded


def install() -> None:
    """Wrap the construction of viser's ``websockets`` server (idempotent)."""
    global _installed
    with _lock:
        if _installed:
            return
        _installed = True
    original = ws_server.Server.__init__

    def init(self, handler, *args, process_request=None, **kwargs):
        if _is_viser_handler(process_request):
            process_request = _guard(process_request)
        original(self, handler, *args, process_request=process_request, **kwargs)

    ws_server.Server.__init__ = init
