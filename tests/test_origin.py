"""Only the workbench's own page connects (app/origin.py), and a malformed client message is
dropped without closing the connection (app/wire.py).

Real servers on port 0, real websocket clients and raw HTTP requests, as a hostile page or
client would send them.
"""

from __future__ import annotations

import logging
import socket
import time

import msgspec
import pytest
import viser
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from app import origin
from app.server import WorkbenchServer

PROTOCOL = f"viser-v{viser.__version__}"


def _wait(cond, timeout_s=30.0):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.05)
    return False


@pytest.fixture(scope="module")
def wb(tmp_path_factory):
    server = WorkbenchServer("127.0.0.1", 0, sessions_dir=tmp_path_factory.mktemp("sessions"))
    yield server
    server.stop()


@pytest.fixture(scope="module")
def wb_open(tmp_path_factory):
    """Listening on every interface: a token is required."""
    server = WorkbenchServer("0.0.0.0", 0, sessions_dir=tmp_path_factory.mktemp("sessions"))
    yield server
    server.stop()


def _raw(port, lines, path="/"):
    """Status code of a hand-written HTTP request (headers exactly as given)."""
    head = [f"GET {path} HTTP/1.1", *lines, "", ""]
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall("\r\n".join(head).encode("latin-1"))
        data = b""
        while b"\r\n\r\n" not in data:
            chunk = s.recv(4096)
            if not chunk:
                break
            data += chunk
    status = data.split(b"\r\n", 1)[0].decode("latin-1")
    return int(status.split()[1]), data.decode("latin-1", "replace")


UPGRADE = ["Upgrade: websocket", "Connection: Upgrade", "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==",
           "Sec-WebSocket-Version: 13", f"Sec-WebSocket-Protocol: {PROTOCOL}"]


def _send(ws, **message):
    ws.send(msgspec.msgpack.encode(message))


def _hello(ws):
    """What viser's page sends first: the tab is built when its first camera message arrives."""
    _send(ws, type="ViewerCameraMessage", wxyz=[1.0, 0.0, 0.0, 0.0], position=[0.0, 0.0, 3.0], fov=1.0,
          near=0.01, far=100.0, image_height=600, image_width=800, look_at=[0.0, 0.0, 0.0],
          up_direction=[0.0, 0.0, 1.0])


def _refused(url, **kw):
    with pytest.raises(InvalidStatus) as e:
        with connect(url, subprotocols=[PROTOCOL], open_timeout=10, max_size=None, **kw):
            pass
    return e.value.response


@pytest.mark.parametrize("bad", ["http://evil.example", "http://127.0.0.1:1", "null",
                                 "http://localhost.evil.example:{port}", "https://127.0.0.1:{port}"])
def test_a_foreign_origin_is_refused_before_any_tab(wb, bad):
    before = len(wb.tabs)
    response = _refused(f"ws://127.0.0.1:{wb.port}", origin=bad.format(port=wb.port))
    assert response.status_code == 403
    assert b"Origin" in response.body
    assert len(wb.tabs) == before


def test_a_websocket_without_origin_is_refused(wb):
    before = len(wb.tabs)
    response = _refused(f"ws://127.0.0.1:{wb.port}")  # this client sends no Origin
    assert response.status_code == 403
    assert len(wb.tabs) == before


@pytest.mark.parametrize("host", ["evil.example:{port}", "evil.example", "127.0.0.1:1", "127.0.0.1"])
def test_a_rebinding_host_is_refused(wb, host):
    host = host.format(port=wb.port)
    code, text = _raw(wb.port, [f"Host: {host}", f"Origin: http://{host}", *UPGRADE])
    assert code == 403 and "Host" in text
    code, _ = _raw(wb.port, [f"Host: {host}"])  # the page itself is not served to that name
    assert code == 403


def test_two_host_headers_are_refused(wb):
    code, _ = _raw(wb.port, [f"Host: 127.0.0.1:{wb.port}", "Host: evil.example", *UPGRADE,
                             f"Origin: http://127.0.0.1:{wb.port}"])
    assert code == 403


def test_the_own_page_is_served_and_connects(wb):
    for name in ("127.0.0.1", "localhost"):
        code, _ = _raw(wb.port, [f"Host: {name}:{wb.port}"])
        assert code == 200
    before = len(wb.tabs)
    with connect(f"ws://127.0.0.1:{wb.port}", subprotocols=[PROTOCOL], open_timeout=10, max_size=None,
                 origin=f"http://localhost:{wb.port}") as ws:
        assert ws.recv(timeout=30)
        _hello(ws)
        assert _wait(lambda: len(wb.tabs) == before + 1)  # the tab is built
    assert _wait(lambda: len(wb.tabs) == before)




def test_malformed_messages_are_dropped_and_the_connection_stays(wb, caplog):
    caplog.set_level(logging.INFO)
    with connect(f"ws://127.0.0.1:{wb.port}", subprotocols=[PROTOCOL], open_timeout=10, max_size=None,
                 origin=f"http://127.0.0.1:{wb.port}") as ws:
        ws.recv(timeout=30)
        _hello(ws)
        assert _wait(lambda: len(wb.tabs) >= 1)
        _send(ws, type="GuiUpdateMessage", uuid="x")  # no updates: closed the socket with 1011
        _send(ws, type="GuiUpdateMessage", uuid="x", updates=[1, 2])
        _send(ws, type="GuiUpdateMessage", uuid="x", updates={"disabled": False})
        _send(ws, type="NoSuchMessage")
        _send(ws, nothing="here")
        ws.send(b"\xc1 not msgpack")
        ws.send("a text frame")
        ws.send(msgspec.msgpack.encode([1, 2, 3]))
        _send(ws, type="FileTransferPart", source_component_uuid=None, transfer_uuid=7,
              part_index="a", content=5)
        _send(ws, type="ViewerCameraMessage", wxyz="not numbers")
        _send(ws, type="GuiUpdateMessage", uuid=["x"], updates={"value": 1})
        assert ws.ping().wait(10)  # the connection is alive: it answers after all of them
        time.sleep(0.5)  # let the event loop dispatch the decoded ones too
        assert ws.ping().wait(10)
        assert _wait(lambda: len(wb.tabs) >= 1)  # and the tab is still there
    assert ws.close_code in (1000, 1005), ws.close_code
    # No traceback, and the log is not flooded: at most one line per 10 s from the guard.
    assert not [r for r in caplog.records if r.exc_info]
    dropped = [r for r in caplog.records if "malformed message" in r.getMessage()]
    assert len(dropped) <= 1


def test_a_client_cannot_set_properties_other_than_value():
    from viser import _messages

    from app import wire
    msg = _messages.GuiUpdateMessage(uuid="b", updates={"disabled": False})
    assert wire.check(msg) is not None
    assert wire.check(_messages.GuiUpdateMessage(uuid="b", updates={"value": 3})) is None


def test_beyond_loopback_a_token_is_required(wb_open):
    port, token = wb_open.port, wb_open.gate.token
    assert token and len(token) >= 24
    assert wb_open.url == f"http://127.0.0.1:{port}/?token={token}"
    own = f"http://127.0.0.1:{port}"
    code, text = _raw(port, [f"Host: 127.0.0.1:{port}"])
    assert code == 403 and "token" in text
    assert _refused(f"ws://127.0.0.1:{port}", origin=own).status_code == 403
    assert _refused(f"ws://127.0.0.1:{port}/?token=wrong", origin=own).status_code == 403
    assert _refused(f"ws://127.0.0.1:{port}", origin=own,
                    additional_headers={"Cookie": f"pihyst-token-{port}=wrong"}).status_code == 403
    # With the token the Host is free (the machine's own name), the Origin must match it.
    assert _refused(f"ws://127.0.0.1:{port}/?token={token}", origin="http://evil.example").status_code == 403
    code, text = _raw(port, [f"Host: 127.0.0.1:{port}"], path=f"/?token={token}")
    assert code == 200
    cookie = f"pihyst-token-{port}={token}"
    assert f"Set-Cookie: {cookie}; Path=/; HttpOnly; SameSite=Strict" in text
    for kw in ({"additional_headers": {"Cookie": cookie}}, {}):
        url = f"ws://127.0.0.1:{port}" + ("" if kw else f"/?token={token}")
        with connect(url, subprotocols=[PROTOCOL], open_timeout=10, max_size=None, origin=own, **kw) as ws:
            assert ws.recv(timeout=30)
            _hello(ws)
            assert _wait(lambda: len(wb_open.tabs) == 1)
        assert _wait(lambda: len(wb_open.tabs) == 0)


def test_a_reverse_proxy_origin_is_accepted_when_allowed():
    gate = origin.Gate(allow_origins=("https://Bench.Example.org/",))
    assert gate.allow_origins == ("https://bench.example.org",)

    class Req:
        path = "/"

        def __init__(self, **h):
            from websockets.datastructures import Headers
            self.headers = Headers(**h)

    ok = Req(Host="bench.example.org", Origin="https://bench.example.org", Upgrade="websocket")
    assert gate.refusal(ok, 8080) is None
    assert gate.refusal(Req(Host="bench.example.org", Origin="https://evil.example",
                            Upgrade="websocket"), 8080) is not None
    assert origin.Gate().refusal(ok, 8080) is not None  # not without the option


@pytest.mark.parametrize("bad", ["javascript:alert(1)", "https://x.org/path", "ftp://x.org", "x.org",
                                 "https://", "https://x.org:99999", "https://u:p@x.org", "https://x.org/?a=1"])
def test_a_bad_allow_origin_is_refused_with_a_message(bad):
    with pytest.raises(origin.OriginError, match="--allow-origin"):
        origin.Gate(allow_origins=(bad,))


def test_a_tab_closed_while_it_is_built_is_not_kept(wb, monkeypatch):
    # viser may report the disconnect while the connect callback is still building the tab; the
    # tab was then registered after its disconnect and its threads ran on for good.
    import app.server as server_module

    closed = []

    class Tab:
        def __init__(self, client, store, initial):
            self.client = client

        def close(self):
            closed.append(self.client.client_id)

    monkeypatch.setattr(server_module, "Workbench", Tab)
    client = type("Client", (), {"client_id": 10_001})()
    before = dict(wb.tabs)
    wb._disconnect(client)  # the page went away first ...
    wb._connect(client)  # ... then the build finished
    assert wb.tabs == before
    assert closed == [10_001]
