"""Only the workbench's own page connects, in a real browser (app/origin.py).

A page served from another local port opens a websocket to the workbench: Chromium sends that
page's Origin and the workbench refuses it before any tab is built. Listening beyond loopback,
the page opened with the printed URL (token) works, through the cookie the first request sets,
and the same address without the token is refused.
"""

from __future__ import annotations

import http.server
import sys
import threading

import pytest
import viser

from .serving import start_workbench, stop_workbench

pytestmark = pytest.mark.e2e

PAGE = """<!doctype html><html><body><div id="out">pending</div><script>
const ws = new WebSocket("ws://127.0.0.1:%(port)d", ["viser-v%(version)s"]);
ws.binaryType = "arraybuffer";
ws.onmessage = () => { document.getElementById("out").textContent = "received"; };
ws.onclose = (e) => { if (document.getElementById("out").textContent === "pending")
  document.getElementById("out").textContent = "closed " + e.code; };
</script></body></html>"""


@pytest.fixture
def foreign_page(server):
    """A page on another local port that tries to drive the workbench."""
    port = int(server["url"].rstrip("/").rsplit(":", 1)[1])
    body = (PAGE % {"port": port, "version": viser.__version__}).encode()

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self):
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args):
            pass

    httpd = http.server.HTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}/"
    httpd.shutdown()


def test_a_page_from_another_port_cannot_connect(browser, server, foreign_page):
    ctx = browser.new_context()
    page = ctx.new_page()
    page.goto(foreign_page)
    page.wait_for_function("() => document.getElementById('out').textContent.startsWith('closed')",
                           timeout=30_000)
    assert page.text_content("#out") == "closed 1006"  # refused at the handshake: no message
    ctx.close()
    assert any("refused a connection" in line and "Origin 'http://127.0.0.1:" in line
               for line in server["log"]), "".join(server["log"][-20:])


def test_beyond_loopback_the_printed_url_works_and_the_bare_address_does_not(browser, tmp_path):
    proc, url, _ = start_workbench(tmp_path, command=[sys.executable, "-m", "app", "--host", "0.0.0.0"],
                                   timeout_s=60)
    try:
        assert "/?token=" in url
        bare = url.split("/?", 1)[0]
        ctx = browser.new_context()
        page = ctx.new_page()
        response = page.goto(bare)
        assert response.status == 403 and "token" in page.content()
        page.goto(url)  # the cookie set here is what the page's websocket carries
        page.get_by_text("Save session").wait_for(timeout=60_000)
        again = ctx.new_page()
        assert again.goto(bare).status == 200  # then the bare address works: the cookie has it
        again.get_by_text("Save session").wait_for(timeout=60_000)
        ctx.close()
    finally:
        stop_workbench(proc)
