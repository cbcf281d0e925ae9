"""The workbench in a real browser, the flows the issue lists under "Must show": the default
session's views, its sliders, notifications, two independent tabs, the teaching example and a
structure rebuild.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from .helpers import (
    click,
    figure_titles,
    figure_y,
    fill,
    has_figure,
    notification,
    nudge_slider,
    open_folder,
    settle_input,
    slider_row,
    slider_value,
    tab,
    wait_figure_change,
    wait_status,
)

pytestmark = pytest.mark.e2e
REPO = Path(__file__).resolve().parents[2]
LOOP = "Hysteresis loop"


def test_default_session_loads_with_plots(open_tab):
    page = open_tab()
    page.get_by_text("Session", exact=False).first.wait_for()
    assert page.get_by_text("modified-pi, 10 play + 4 dead-zone").count() == 1
    y = figure_y(page, LOOP)
    assert y and len(y) > 10 and max(y) - min(y) > 5.0  # a 12.5 um loop (its corners sent, app/transport.py)
    tab(page, "Loading curve")
    has_figure(page, "Initial loading")
    tab(page, "Inverse")
    has_figure(page, "Inverse")
    # Only the view on show is in the page: hidden views are neither mounted nor sent.
    assert not any(t.startswith("Initial loading") for t in figure_titles(page))
    tab(page, "Loop")
    has_figure(page, LOOP)


@pytest.mark.skipif(os.environ.get("PIHYST_SCREENSHOT") != "1",
                    reason="refreshes static/workbench.png only when PIHYST_SCREENSHOT=1")
def test_readme_screenshot(open_tab):
    page = open_tab()
    has_figure(page, LOOP)
    close = page.locator("button.mantine-Notification-closeButton")
    for _i in range(close.count()):
        close.nth(0).click()
    page.wait_for_function("() => !document.querySelector('.mantine-Notification-root')")
    page.screenshot(path=str(REPO / "static" / "workbench.png"))


def test_notifications_never_cover_the_session_buttons(open_tab):
    """At 1366x768 no notification overlaps the Save/Load buttons at any animation frame
    (sliding in, shown, or sliding out), and no more than two of ours are shown at once however
    many messages arrive (older ones are closed and slide out)."""
    page = open_tab(viewport={"width": 1366, "height": 768})
    page.evaluate("""() => {
        const r = e => e.getBoundingClientRect();
        const w = window.__cover = {frames: 0, hits: [], most: 0, most_all: 0};
        // shown = settled on screen; one sliding in or out is on its way (its opacity below 1)
        const shown = n => parseFloat(getComputedStyle(n).opacity) >= 0.99;
        const tick = () => {
            const buttons = Array.from(document.querySelectorAll('button')).filter(
                b => /^(Save session|Load selected session)$/.test(b.innerText.trim())).map(r);
            const notes = Array.from(document.querySelectorAll('.mantine-Notification-root'));
            w.most = Math.max(w.most, notes.filter(shown).length);
            w.most_all = Math.max(w.most_all, notes.length);
            for (const n of notes.map(r)) for (const b of buttons)
                if (n.left < b.right && b.left < n.right && n.top < b.bottom && b.top < n.bottom)
                    w.hits.push([n.left, n.top, n.right, n.bottom, b.left, b.top]);
            w.frames++; w.buttons = buttons.length;
            if (!w.stop) requestAnimationFrame(tick);
        };
        requestAnimationFrame(tick); }""")
    for _ in range(4):  # four messages in a row: Save with a bad name, four times
        fill(page, "Session name", "bad/name")
        settle_input(page)
        click(page, "Save session")
        settle_input(page)
    wait_status(page, "Cannot do that")
    # all of ours have closed themselves (viser's Software WebGL notice stays until closed)
    page.wait_for_function("() => document.querySelectorAll('.mantine-Notification-root').length <= 1",
                           timeout=30_000)
    cover = page.evaluate("() => { window.__cover.stop = true; return window.__cover; }")
    assert cover["buttons"] == 2 and cover["frames"] > 10
    assert not cover["hits"], f"a notification covered a session button: {cover['hits'][:3]}"
    # WebGL notice + at most two of ours shown; the ones the app closed may still be sliding out
    # (how many depends on how fast the messages came against the browser's animation)
    assert 2 <= cover["most"] <= 1 + 2, cover


def test_weight_slider_changes_loop(default_tab):
    page = default_tab
    before = figure_y(page, LOOP)
    v0 = slider_value(page, "w_h1")
    nudge_slider(page, "w_h1", 25)
    wait_figure_change(page, LOOP, before)
    assert slider_value(page, "w_h1") > v0
    assert figure_y(page, LOOP) != before
    # Exact entry beside the slider; thresholds stay increasing (r_1 < r_2).
    r2 = slider_value(page, "r_2")
    box = slider_row(page, "r_1").locator("input").last
    box.fill(f"{r2 + 1.0:.4f}")
    box.press("Enter")
    page.wait_for_function(
        "([r2]) => { const l = Array.from(document.querySelectorAll('label')).find("
        "e => e.textContent === 'r_1'); const row = l.closest('div').parentElement;"
        "const s = row.querySelector('[role=slider]'); return s && "
        "parseFloat(s.getAttribute('aria-valuenow')) < r2; }", arg=[r2], timeout=10_000)


def test_two_tabs_stay_independent(open_tab):
    a, b = open_tab.many(2)  # both open before either changes
    before_b = figure_y(b, LOOP)
    v_b = slider_value(b, "w_h2")
    before_a = figure_y(a, LOOP)
    nudge_slider(a, "w_h2", 30)
    wait_figure_change(a, LOOP, before_a)
    wait_status(a, "Autosaved at")  # a's change has gone through the server and its autosave
    assert slider_value(b, "w_h2") == v_b
    assert figure_y(b, LOOP) == before_b
    assert b.get_by_text("Autosaved at").count() == 0  # b's state never changed
    open_folder(a, "Export")
    click(a, "Parameters (CSV)")  # a download goes to the tab that asked
    a.get_by_text("default.parameters.csv").first.wait_for()
    # A round trip in b after a's download was sent: whatever the server had queued for b
    # before (a broadcast download) has arrived once b shows the view it asked for.
    tab(b, "Loading curve")
    has_figure(b, "Initial loading")
    assert b.get_by_text("default.parameters.csv").count() == 0


def test_ill_conditioned_example_warns_and_maps(teaching_tab):
    page = teaching_tab  # the chapter-6-1-ill-conditioned session, loaded with Load selected session
    page.get_by_text("ill-conditioned").first.wait_for()
    tab(page, "Loading curve")
    page.get_by_text("Conditioning warning").first.wait_for(timeout=20_000)
    tab(page, "Inverse")
    page.get_by_text("eq. 13 fails").first.wait_for(timeout=20_000)
    assert any(t.startswith("Inverse") for t in figure_titles(page))
    tab(page, "Mapping (z-y)")
    has_figure(page, "Ill-conditioned hysteresis")
    page.get_by_text("reproduces the desired loop").first.wait_for()
    labels = page.evaluate("() => Array.from(document.querySelectorAll('.js-plotly-plot'))"
                           ".flatMap(d => d.data.filter(t => t.name === 'point labels')"
                           ".flatMap(t => t.text.flatMap(s => s.split(' = '))))")
    assert {"a1", "a3", "b2", "b5"} <= set(labels)


def test_structure_change_rebuilds_the_sliders(default_tab):
    page = default_tab
    open_folder(page, "Structure")
    nudge_slider(page, "Play operators n+1", 4, key="ArrowLeft")
    settle_input(page)
    click(page, "Rebuild: refit with this structure")
    notification(page, "Structure rebuilt")
    page.get_by_text("modified-pi, 6 play + 4 dead-zone").first.wait_for()
    assert page.locator("label").filter(has_text=re.compile("^w_h5$")).count() == 1
    assert page.locator("label").filter(has_text=re.compile("^w_h6$")).count() == 0
