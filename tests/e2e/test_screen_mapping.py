"""The Mapping (z-y) view on screen whole (issue 22, "the plots own the screen"): its six plots
inside the window at 1920x1080 in the workbench and at both 1366x768 and 1920x1080 in
presentation mode, with no text on another (a 1366x768 workbench keeps its controls and may
scroll the grid); and presentation mode saved in a session and restored when it is loaded.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from playwright.sync_api import expect

from .helpers import checkbox, click, fill, select_option, set_checkbox, settle_input, tab, wait_status
from .test_layout import TEXT_BOXES, _load

pytestmark = pytest.mark.e2e
T = 90_000
REPO = Path(__file__).resolve().parents[2]
MAPPING = "Mapping (z-y)"
PREFIXES = ["Ill-conditioned", "The singularity-free"]
VIEWPORTS = ({"width": 1366, "height": 768}, {"width": 1920, "height": 1080})
MIN_TICK_PX, MIN_TITLE_PX = 14.0, 16.0

#: The shown Mapping figure once drawn for the page it is on (its laid-out height is the height
#: it is shown at: the draw for the mode just switched to has arrived), else null.
FIGURE = """(prefixes) => {
    const d = Array.from(document.querySelectorAll('.js-plotly-plot')).find(
        d => d._fullData && d._fullData.length > 0 && d.offsetParent !== null
             && prefixes.some(p => (d.layout.title.text || '').startsWith(p)));
    if (!d || !d.layout.height) return null;
    const r = d.getBoundingClientRect();
    if (Math.abs(r.height - d.layout.height) > 3) return null;
    let area = null;  // the plot panel's scrolling area
    for (let e = d.parentElement; e; e = e.parentElement) {
        const st = getComputedStyle(e);
        if (st.overflowY === 'auto' || st.overflowY === 'scroll') {
            const a = e.getBoundingClientRect();
            area = {top: a.top, bottom: a.bottom, scrollTop: e.scrollTop}; break;
        }
    }
    return {left: r.left, right: r.right, top: r.top, bottom: r.bottom, width: r.width,
            height: r.height, font: d.layout.font.size, vw: window.innerWidth,
            vh: window.innerHeight, area: area};
}"""


def _presenting(page) -> bool:
    return checkbox(page, "Presentation mode").is_checked()


def mapping_on_screen(page, *, font_at_least: float = 0.0) -> dict:
    """Wait for the Mapping figure drawn for its page (with fonts of at least ``font_at_least``
    px: the draw after a switch of mode), let Plotly finish its text, and return where it is
    and its text report (:data:`tests.e2e.test_layout.TEXT_BOXES`)."""
    page.wait_for_function(f"([ps, f]) => {{ const g = ({FIGURE})(ps); return !!g && g.font >= f; }}",
                           arg=[PREFIXES, font_at_least], timeout=T)
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    return {"box": page.evaluate(FIGURE, PREFIXES), "text": page.evaluate(TEXT_BOXES, PREFIXES)}


def _problems(box: dict, text: dict, *, whole: bool = True) -> list[str]:
    """What is wrong with the shown figure: text on text, cut or small text, and (``whole``) a
    figure not inside the window and the plot panel's unscrolled area."""
    out = []
    inside = not whole or (box["left"] >= -0.5 and box["top"] >= -0.5 and box["right"] <= box["vw"] + 1
              and box["bottom"] <= box["vh"] + 1)
    if not inside:
        out.append(f"figure {box['width']:.0f}x{box['height']:.0f} at ({box['left']:.0f}, {box['top']:.0f})"
                   f" leaves the {box['vw']}x{box['vh']} window")
    area = box["area"]
    if whole and (area is None or area["scrollTop"] > 0 or box["bottom"] > area["bottom"] + 1
            or box["top"] < area["top"]):
        out.append(f"figure not inside the plot panel's unscrolled area: {area}")
    if text["overlaps"] or text["cut"]:
        out.append(f"overlaps {text['overlaps']}, cut {text['cut']}")
    if (text["min_tick"] or 99) < MIN_TICK_PX or (text["min_title"] or 99) < MIN_TITLE_PX:
        out.append(f"small text: ticks {text['min_tick']} px, titles {text['min_title']} px")
    if text["n"] <= 30:
        out.append(f"only {text['n']} texts")
    return out


@pytest.mark.parametrize("viewport", VIEWPORTS, ids=lambda v: f"{v['width']}x{v['height']}")
def test_the_mapping_view_fits_the_window_with_no_text_on_another(open_tab, viewport):
    page = open_tab(viewport=viewport)
    bad, sizes = {}, {}
    for name in ("default", "chapter-6-1-ill-conditioned"):
        _load(page, name)
        for presenting in (False, True):
            if presenting:
                set_checkbox(page, "Presentation mode", True)
            tab(page, MAPPING)
            seen = mapping_on_screen(page, font_at_least=14.0 if not presenting else 0.0)
            sizes[(name, presenting)] = (round(seen["box"]["width"]), round(seen["box"]["height"]))
            # A window under 900 px tall keeps the controls beside the grid (its sliders are what
            # a teaching demo moves): there the grid may scroll, but no text lands on another.
            whole = presenting or viewport["height"] >= 900
            problems = _problems(seen["box"], seen["text"], whole=whole)
            if not presenting and not page.get_by_text("Load selected session").first.is_visible():
                problems.append("the controls were hidden in the workbench's own layout")
            if problems:
                bad[(name, presenting)] = problems
            tab(page, "Loop")
            if presenting:
                set_checkbox(page, "Presentation mode", False)
        # Every other view shows the controls too.
        page.get_by_text("Load selected session").first.wait_for(state="visible", timeout=T)
    assert not bad, (bad, sizes)


def _lecture_session(server) -> None:
    doc = json.loads((REPO / "sessions" / "chapter-6-1-ill-conditioned.json").read_text())
    doc.update(name="lecture", presentation={"on": True, "view": MAPPING})
    (server["sessions"] / "lecture.json").write_text(json.dumps(doc))


def test_a_session_saved_presenting_opens_presenting_and_a_save_keeps_the_mode(open_tab, server):
    _lecture_session(server)
    page = open_tab(viewport={"width": 1366, "height": 768})  # lists the planted session
    assert not _presenting(page)
    select_option(page, "Saved sessions", "lecture")
    click(page, "Load selected session")
    page.get_by_text(f"Showing: {MAPPING}", exact=True).wait_for(timeout=T)
    expect(checkbox(page, "Presentation mode")).to_be_checked(timeout=T)
    assert _presenting(page)
    seen = mapping_on_screen(page)
    assert not _problems(seen["box"], seen["text"]), seen
    assert not page.get_by_text("Load selected session").first.is_visible()  # the controls minimized
    # Out of presentation mode on another view, a save records that, and loading the lecture
    # again brings presentation mode back.
    set_checkbox(page, "Presentation mode", False)
    tab(page, "Inverse")
    page.get_by_text("Load selected session").first.wait_for(state="visible", timeout=T)
    fill(page, "Session name", "after-lecture")
    settle_input(page)
    click(page, "Save session")
    wait_status(page, "Saved as after-lecture.json")
    saved = json.loads((server["sessions"] / "after-lecture.json").read_text())
    assert saved["presentation"] == {"on": False, "view": "Inverse"}
    select_option(page, "Saved sessions", "lecture")
    click(page, "Load selected session")
    page.get_by_text(f"Showing: {MAPPING}", exact=True).wait_for(timeout=T)
    expect(checkbox(page, "Presentation mode")).to_be_checked(timeout=T)


def test_an_old_session_without_the_mode_loads_as_before(open_tab):
    page = open_tab()
    tab(page, "Inverse")
    _load(page, "default")  # the shipped sessions predate the presentation entry
    page.get_by_text("Showing: Inverse", exact=True).wait_for(timeout=T)
    assert not _presenting(page)
