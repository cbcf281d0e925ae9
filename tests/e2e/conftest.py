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

import difflib
import os
import re
import shutil
import sys
from pathlib import Path

import pytest

from .helpers import click, select_option, tab
from .reuse import FOLDERS, SNAPSHOT, reset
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


#: How often the tabs of the tests' server autosave (``--autosave-seconds``; the default is 3 s,
#: tests/test_app_main.py checks it): a test that waits for an autosave waits a sixth as long.
AUTOSAVE_SECONDS = "0.5"


@pytest.fixture(scope="session")
def server(tmp_path_factory):
    """URL and sessions folder of a workbench server on a free port, its tabs autosaving every
    :data:`AUTOSAVE_SECONDS`."""
    sessions = tmp_path_factory.mktemp("sessions")
    try:
        proc, url, lines = start_workbench(
            sessions, command=[sys.executable, "-m", "app", "--autosave-seconds", AUTOSAVE_SECONDS],
            timeout_s=60)
    except NotStarted as e:
        pytest.fail(str(e))
    yield {"url": url, "sessions": sessions, "log": lines}
    stop_workbench(proc)


@pytest.fixture(scope="session")
def _unreported():
    """Page and console errors seen by any watched page that no test has failed with yet."""
    return []


@pytest.fixture(autouse=True)
def page_errors(_unreported):
    """Errors seen by the pages of this test (filled by every page :func:`tabs` opens).

    A page shared by several tests (a module's fixture) reports what it saw to the test that
    runs when it saw it, or to the next test when it saw it between tests (building the
    fixture); the test fails at teardown with them listed, after its own tabs were closed."""
    yield _unreported
    if _unreported:
        seen = list(_unreported)
        _unreported.clear()
        pytest.fail("the page reported errors:\n" + "\n".join(seen), pytrace=False)


def wait_ready(page, timeout: int = 60_000) -> None:
    """Wait until the workbench in ``page`` is built: its Save button and its loop figure."""
    page.get_by_text("Save session").wait_for(timeout=timeout)
    page.wait_for_function(
        "() => Array.from(document.querySelectorAll('.js-plotly-plot')).some("
        "d => d._fullData && d._fullData.length > 0 && (d.layout.title.text || '')"
        ".startsWith('Hysteresis loop'))", timeout=timeout)


@pytest.fixture(scope="session")
def tabs(browser, server, _unreported):
    """``tabs.open(viewport=None)`` opens a watched tab on the workbench (its own browser
    context) and waits until it is built; ``tabs.close(page)`` closes it. Every tab still open
    is closed at the end of the session. For tabs that a module's tests share (a teaching
    session loaded once, a record fitted once); a test's own tab is :func:`open_tab`."""

    class Tabs:
        def __init__(self):
            self.contexts = {}

        def open(self, viewport=None):
            return self.open_many(1, viewport)[0]

        def open_many(self, n: int, viewport=None):
            """``n`` tabs loading side by side (each its own renderer), returned once all are built."""
            pages = []
            for _ in range(n):
                page = self.new_page(viewport)
                page.goto(server["url"], wait_until="commit")
                pages.append(page)
            for page in pages:
                wait_ready(page)
            return pages

        def new_page(self, viewport=None):
            """A watched tab (its own browser context) that has not been navigated yet: for a test
            that opens it itself (after an init script, or on another server). Close it with
            :meth:`close`."""
            ctx = browser.new_context(viewport=viewport or VIEWPORT, accept_downloads=True)
            page = ctx.new_page()
            self.contexts[page] = ctx
            page.on("console", _console)
            page.on("pageerror", lambda e: _unreported.append(f"pageerror: {e}"))
            return page

        def close(self, page):
            ctx = self.contexts.pop(page, None)
            if ctx is not None:
                ctx.close()

    def _console(msg):
        if msg.type == "error" and not any(h.search(msg.text) for h in HARMLESS):
            _unreported.append(f"console.error: {msg.text}")

    t = Tabs()
    yield t
    for ctx in list(t.contexts.values()):
        ctx.close()


@pytest.fixture
def open_tab(tabs):
    """``open_tab(viewport=None)`` opens a new browser tab on the workbench and waits for its
    loop figure; its tabs close at the test's end, and the test fails if any page saw a page or
    console error (:func:`page_errors`)."""
    mine = []

    def _open(viewport=None):
        page = tabs.open(viewport)
        mine.append(page)
        return page

    def _many(n: int, viewport=None):
        pages = tabs.open_many(n, viewport)
        mine.extend(pages)
        return pages

    _open.many = _many  # ``open_tab.many(2)``: two tabs opened side by side
    yield _open
    for page in mine:
        tabs.close(page)


TEACHING = "chapter-6-1-ill-conditioned"
#: Every parameter slider's label and value, in page order.
SLIDERS = """() => Array.from(document.querySelectorAll('[role=slider]')).map(s => {
    const row = s.closest('.mantine-Slider-root').parentElement.parentElement.parentElement;
    const label = row.querySelector('label');
    return [label ? label.textContent : '', s.getAttribute('aria-valuenow')];
})"""


@pytest.fixture(scope="session")
def _teaching_page(tabs):
    page = tabs.open()
    select_option(page, "Saved sessions", TEACHING)
    click(page, "Load selected session")
    page.get_by_text(f"Session '{TEACHING}' loaded").first.wait_for(timeout=90_000)
    page.get_by_text("ill-conditioned").first.wait_for(timeout=90_000)
    return page, page.evaluate(SLIDERS)


@pytest.fixture
def teaching_tab(_teaching_page):
    """A tab with the chapter's ill-conditioned example (section 6.1) loaded, shared by the tests
    that only read it: they switch views and read figures, and never change the model or the
    session (checked after each test: every slider keeps its value). It shows the Loop view
    when a test starts."""
    page, sliders = _teaching_page
    tab(page, "Loop")
    yield page
    assert page.evaluate(SLIDERS) == sliders, "a test changed the shared teaching tab's model"


class _Reused:
    """A tab handed on from test to test (:func:`default_tab`, or a module's fixture), the snapshot
    it showed when fresh, and counts."""

    def __init__(self, name: str):
        self.name = name
        self.page = None
        self.ref = None
        self.resets = self.opened = 0
        self.refused: list = []

    def take(self, tabs, user: str):
        """The tab, reset to what a fresh tab shows (:func:`tests.e2e.reuse.reset`), or a new
        tab when the reset cannot make it fresh (it is then closed). ``user`` names the test or
        fixture that takes it (for the run's summary)."""
        if self.page is not None:
            done = reset(self.page, self.ref)
            if done is True:
                self.resets += 1
            else:
                self.refused.append((user, done, _what_differs(self.page, self.ref)))
                tabs.close(self.page)
                self.page = None
        if self.page is None:
            self.page = tabs.open()
            self.opened += 1
            self.ref = self.page.evaluate(SNAPSHOT, list(FOLDERS))  # what this tab showed when fresh
        return self.page


_REUSED: list[_Reused] = []


@pytest.fixture(scope="session")
def _reused(tabs):
    """The tab of :func:`default_tab`; a module's fixture may take it too (``_reused.take``)."""
    r = _Reused("default_tab")
    _REUSED.append(r)
    return r


@pytest.fixture
def default_tab(tabs, _reused, request):
    """A tab on the default session that shows what a fresh tab shows, for a test that starts from
    the default session but is not about a new tab, autosaves or the notifications of a new tab.

    The tab the previous such test used is reset through the app's own controls
    (:func:`tests.e2e.reuse.reset`: its notifications closed, its folders as a fresh tab has them,
    the Loop view, the default session loaded, the autosave list refreshed), which is much cheaper
    than opening a tab (Plotly's script and viser's client are not loaded again). It is used only
    when its text, boxes, buttons (and whether they are enabled: nothing to undo), sliders,
    folders and figures are then those of a fresh tab, and its status line holds only the load's
    message and its autosave; otherwise it is closed and a new tab opened. Page errors are
    reported as for :func:`open_tab`."""
    return _reused.take(tabs, request.node.name)


def _what_differs(page, ref: dict) -> list:
    """The first lines of text and the boxes that differ from ``ref`` (for the run's summary)."""
    try:
        now = page.evaluate(SNAPSHOT, list(FOLDERS))
    except Exception as e:  # the page may be gone: the summary says so
        return [f"no snapshot: {e}"[:200]]
    diff = difflib.unified_diff(ref["text"].splitlines(), now["text"].splitlines(), lineterm="", n=0)
    lines = [d for d in diff if d[:1] in "+-" and d[:3] not in ("---", "+++")]
    boxes = [(a, b) for a, b in zip(ref["inputs"], now["inputs"], strict=False) if a != b]
    return lines[:4] + boxes[:4] + now["status"]


def _reuse_lines() -> list[str]:
    """How often :func:`default_tab` reset its tab and how often it opened one (and why)."""
    lines = []
    for r in _REUSED:
        lines.append(f"{r.name}: {r.resets} resets, {r.opened} tabs opened; a reset refused "
                     f"{len(r.refused)} times")
        lines += [f"  before {name}: {why} {diff}" for name, why, diff in r.refused]
    return lines


def pytest_sessionfinish(session):
    """An xdist worker hands its lines of :func:`_reuse_lines` to the controller, which prints
    them (tests/conftest.py ``pytest_terminal_summary``)."""
    if hasattr(session.config, "workeroutput"):
        session.config.workeroutput["reuse"] = _reuse_lines()


def pytest_terminal_summary(terminalreporter):
    """In one process: :func:`_reuse_lines`."""
    for line in _reuse_lines():
        terminalreporter.write_line(line)
