"""Fixtures for the browser tests: the real workbench server and Debian's Chromium.

The server is started as ``python -m app --port 0`` in a subprocess with a temporary sessions
folder. Without a Chromium the tests skip with the reason, except when
``PIHYST_REQUIRE_BROWSER=1`` (set by ``.ci/run``), where a missing browser is a failure.

Every page opened by ``open_tab`` records its uncaught page errors (``pageerror``) and console
errors (``console`` messages of type ``error``); a test that saw any fails at teardown with
them listed. Only :data:`HARMLESS` console messages are ignored (none of viser's notices is
logged as a console error in viser 1.1.1: its "Software WebGL rendering detected" notice is a
notification, not a console message; the pattern stays in case a build logs it).
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import pytest

from .serving import CHROMIUM_ARGS, NotStarted, start_workbench, stop_workbench

REPO = Path(__file__).resolve().parents[2]
VIEWPORT = {"width": 1600, "height": 1000}
HARMLESS = (re.compile(r"software webgl", re.I),)


def _chromium() -> str | None:
    for cand in (os.environ.get("PIHYST_CHROMIUM"), "/usr/bin/chromium", shutil.which("chromium"),
                 shutil.which("chromium-browser")):
        if cand and Path(cand).exists():
            return cand
    return None


def _no_browser(reason: str):
    if os.environ.get("PIHYST_REQUIRE_BROWSER") == "1":
        pytest.fail(f"PIHYST_REQUIRE_BROWSER=1 but {reason}", pytrace=False)
    pytest.skip(reason)


@pytest.fixture(scope="session")
def browser():
    exe = _chromium()
    if exe is None:
        _no_browser("no Chromium found (looked for /usr/bin/chromium, chromium, chromium-browser; "
                    "set PIHYST_CHROMIUM to its path)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _no_browser("the playwright Python package is not installed")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture(scope="session")
def server(tmp_path_factory):
    """URL and sessions folder of a workbench server on a free port."""
    sessions = tmp_path_factory.mktemp("sessions")
    try:
        proc, url, lines = start_workbench(sessions, timeout_s=60)
    except NotStarted as e:
        pytest.fail(str(e))
    yield {"url": url, "sessions": sessions, "log": lines}
    stop_workbench(proc)


@pytest.fixture
def page_errors():
    """Errors seen by the pages of this test (filled by ``open_tab``)."""
    return []


@pytest.fixture
def open_tab(browser, server, page_errors, request):
    """``open_tab(viewport=None)`` opens a new browser tab on the workbench and waits for its
    loop figure; at teardown the test fails if any page saw a page or console error."""
    contexts = []

    def _console(msg):
        if msg.type == "error" and not any(h.search(msg.text) for h in HARMLESS):
            page_errors.append(f"console.error: {msg.text}")

    def _open(viewport=None):
        ctx = browser.new_context(viewport=viewport or VIEWPORT, accept_downloads=True)
        contexts.append(ctx)
        page = ctx.new_page()
        page.on("console", _console)
        page.on("pageerror", lambda e: page_errors.append(f"pageerror: {e}"))
        page.goto(server["url"])
        page.get_by_text("Save session").wait_for(timeout=60_000)
        page.wait_for_function(
            "() => Array.from(document.querySelectorAll('.js-plotly-plot')).some("
            "d => d._fullData && d._fullData.length > 0 && (d.layout.title.text || '')"
            ".startsWith('Hysteresis loop'))", timeout=60_000)
        return page

    yield _open
    for ctx in contexts:
        ctx.close()
    if page_errors:
        pytest.fail("the page reported errors:\n" + "\n".join(page_errors), pytrace=False)
