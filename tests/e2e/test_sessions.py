"""Sessions in a real browser: a saved session restores in a fresh tab, planted markup shows as
text, autosaves restore, and a save over another tab's is refused (issue 17)."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import pytest

from app import session

from .helpers import (
    click,
    figure_y,
    fill,
    notification,
    nudge_slider,
    select_option,
    settle_input,
    slider_value,
    wait_figure_change,
    wait_status,
)

pytestmark = pytest.mark.e2e
REPO = Path(__file__).resolve().parents[2]
LOOP = "Hysteresis loop"
PAYLOADS = ('<iframe srcdoc="<script>parent.__pwned=1</script>"></iframe>',
            "<style>*{color:rgb(255, 0, 0) !important}</style>",
            "<img src=x onerror=window.__pwned=2>",
            "[click](javascript:window.__pwned=3)", "**bold**")
#: What a payload above would have put in the page.
INJECTED = """() => ({
    iframe: document.querySelectorAll('iframe[srcdoc]').length,
    img: document.querySelectorAll('img[onerror], img[src="x"]').length,
    style: Array.from(document.querySelectorAll('style')).some(s => s.textContent.includes('255, 0, 0')),
    red: getComputedStyle(document.body).color === 'rgb(255, 0, 0)',
    js: document.querySelectorAll('a[href^="javascript"]').length,
    pwned: window.__pwned === undefined ? null : window.__pwned,
})"""
CLEAN = {"iframe": 0, "img": 0, "style": False, "red": False, "js": 0, "pwned": None}


def _default() -> dict:
    return json.loads((REPO / "sessions" / "default.json").read_text())


RUN = "20200101T000000-1-abcdef"  # a run before this server: its tab ids were the same
FUTURE = time.time() + 3600  # the newest autosave in the folder, so it is the one offered


@pytest.fixture(scope="module")
def planted(tabs, server):
    """One tab opened after three files were planted in the sessions folder (a tab lists the
    saved sessions and offers the newest autosave when it opens): a session whose description
    holds markup, one whose name does, and an earlier run's autosave."""
    doc = dict(_default(), name="planted", description=" ".join(PAYLOADS))
    (server["sessions"] / "planted.json").write_text(json.dumps(doc))
    doc = dict(_default(), name="<img src=x onerror=window.__pwned=4>")
    (server["sessions"] / "badname.json").write_text(json.dumps(doc))
    folder = server["sessions"] / "autosave"
    folder.mkdir(exist_ok=True)
    path = folder / f"restoreme.tab0.{RUN}.json"
    path.write_text(session.dumps(dict(_default(), name="restoreme",
                                       description="unsaved work from the crashed run")))
    os.utime(path, (FUTURE, FUTURE))
    page = tabs.open()  # lists the planted sessions and offers the planted autosave
    yield page
    tabs.close(page)
    path.unlink(missing_ok=True)


def test_markup_planted_in_a_session_description_shows_as_text(planted):
    page = planted
    select_option(page, "Saved sessions", "planted")
    click(page, "Load selected session")
    page.get_by_text("Session planted").first.wait_for()
    page.get_by_text("<img src=x onerror=window.__pwned=2>", exact=False).first.wait_for()
    body = page.evaluate("() => document.body.innerText")
    for p in PAYLOADS:
        assert p in body  # the literal text, as written
    assert page.evaluate(INJECTED) == CLEAN


def test_a_planted_session_with_a_markup_name_is_refused_as_text(planted):
    page = planted
    select_option(page, "Saved sessions", "badname")
    click(page, "Load selected session")
    wait_status(page, "is not allowed")
    assert page.evaluate(INJECTED) == CLEAN
    assert "onerror=window.__pwned=4" in page.evaluate("() => document.body.innerText")


def test_an_earlier_runs_autosave_is_offered_and_restored(planted, server):
    page = planted
    when = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(FUTURE))
    page.get_by_text("Newest autosave: session restoreme").first.wait_for()
    select_option(page, "Autosaves", f"{when} · restoreme · tab0, earlier run {RUN}")
    click(page, "Restore autosave")
    page.get_by_text("Session restoreme").first.wait_for()
    page.get_by_text("unsaved work from the crashed run").first.wait_for()
    wait_status(page, "restored from its autosave")
    (server["sessions"] / "autosave" / f"restoreme.tab0.{RUN}.json").unlink()


def test_a_save_over_another_tabs_save_is_refused_and_said(default_tab, open_tab, server):
    a, b = default_tab, open_tab()  # both open before either saves
    for page in (a, b):
        fill(page, "Session name", "e2e-race")
        settle_input(page)
    click(a, "Save session")
    wait_status(a, "Saved as e2e-race.json")
    saved = (server["sessions"] / "e2e-race.json").read_text()
    click(b, "Save session")
    wait_status(b, "was saved by another tab at")
    assert b.get_by_text("Saved as e2e-race.json").count() == 0
    assert (server["sessions"] / "e2e-race.json").read_text() == saved  # a's save is kept


def test_session_saved_restores_in_a_fresh_tab(default_tab, open_tab, server):
    page = default_tab  # the tab that saves; the one it restores in is new
    before = figure_y(page, LOOP)
    nudge_slider(page, "w_h3", 40)
    wait_figure_change(page, LOOP, before)
    wait_status(page, "Autosaved at")
    value = slider_value(page, "w_h3")
    folder = server["sessions"] / "autosave"  # this tab's own autosave, within a few seconds

    def autosaved():
        for f in folder.glob("default.tab*.json"):
            if json.loads(f.read_text())["model"]["play"]["w"][3] == pytest.approx(value):
                return True
        return False

    for _ in range(240):
        if autosaved():
            break
        page.wait_for_timeout(250)
    assert autosaved()
    assert "autosave" not in " ".join(p.name for p in server["sessions"].glob("*.json"))
    fill(page, "Session name", "e2e-saved")
    settle_input(page)
    click(page, "Save session")
    notification(page, "Saved as e2e-saved.json")
    saved = json.loads((server["sessions"] / "e2e-saved.json").read_text())
    assert saved["model"]["play"]["w"][3] == pytest.approx(value)

    fresh = open_tab()
    assert slider_value(fresh, "w_h3") != pytest.approx(value)
    select_option(fresh, "Saved sessions", "e2e-saved")
    click(fresh, "Load selected session")
    fresh.get_by_text("Session e2e-saved").first.wait_for()
    fresh.wait_for_function(  # the rebuilt sliders show the saved value
        "([v]) => { const l = Array.from(document.querySelectorAll('label')).find("
        "e => e.textContent === 'w_h3'); const s = l && l.closest('div').parentElement"
        ".querySelector('[role=slider]'); return s && Math.abs(parseFloat("
        "s.getAttribute('aria-valuenow')) - v) < 1e-9; }", arg=[value], timeout=15_000)
    assert slider_value(fresh, "w_h3") == pytest.approx(value, abs=1e-9)
