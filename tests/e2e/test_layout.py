"""Figures a user reads: no text of a figure on another, none cut off, fonts readable from a
lecture hall, at the two common screen sizes, in the three views with the most text.

One browser tab per viewport (the plot panel's width is set when a tab connects) serves every
session and view of that viewport.
"""

from __future__ import annotations

import pytest

from .helpers import click, select_option, tab, wait_status

pytestmark = pytest.mark.e2e
T = 90_000
VIEWPORTS = ({"width": 1366, "height": 768}, {"width": 1920, "height": 1080})
SESSIONS = ("default", "chapter-6-1-ill-conditioned", "ntu-p885-fit")
#: Each checked view and the start of the title its figure has once drawn.
CHECKED = {"Loop": "Hysteresis loop", "Inverse": "Inverses on one",
           "Mapping (z-y)": ("Ill-conditioned", "The singularity-free")}
MIN_TICK_PX, MIN_TITLE_PX = 14.0, 16.0

#: Every non-empty SVG text element of the visible Plotly figure whose title starts with one of
#: the prefixes (titles, axis titles, tick labels, legend entries, annotations), its box, and its
#: font size; the pairs of boxes that intersect by more than 1 px both ways; the texts that stick
#: out of the figure or of the panel that holds it (cut off on screen).
TEXT_BOXES = """(prefixes) => {
    const d = Array.from(document.querySelectorAll('.js-plotly-plot')).find(
        d => d._fullData && d.offsetParent !== null
             && prefixes.some(p => (d.layout.title.text || '').startsWith(p)));
    if (!d) return null;
    const fig = d.getBoundingClientRect();
    // Horizontally the panels that hold the figure clip it (up to the first one that scrolls
    // sideways); vertically the panel scrolls, so only the figure's own box counts.
    let left = Math.max(fig.left, 0), right = Math.min(fig.right, window.innerWidth);
    for (let e = d.parentElement; e; e = e.parentElement) {
        const st = getComputedStyle(e);
        if (st.overflowX === 'visible') continue;
        const r = e.getBoundingClientRect();
        left = Math.max(left, r.left); right = Math.min(right, r.right);
        if (e.scrollWidth > e.clientWidth + 1) break;
    }
    const boxes = Array.from(d.querySelectorAll('svg text'))
        .filter(t => t.textContent.trim() && getComputedStyle(t).visibility !== 'hidden'
                     && getComputedStyle(t).display !== 'none')
        .map(t => { const r = t.getBoundingClientRect();
                    const cls = (t.getAttribute('class') || '') + ' '
                        + ((t.parentElement && t.parentElement.getAttribute('class')) || '');
                    return {text: t.textContent, r: r, cls: cls,
                            size: parseFloat(getComputedStyle(t).fontSize)}; })
        .filter(b => b.r.width > 0 && b.r.height > 0);
    const overlaps = [];
    for (let i = 0; i < boxes.length; i++) for (let j = i + 1; j < boxes.length; j++) {
        const a = boxes[i].r, c = boxes[j].r;
        const ox = Math.min(a.right, c.right) - Math.max(a.left, c.left);
        const oy = Math.min(a.bottom, c.bottom) - Math.max(a.top, c.top);
        if (ox > 1 && oy > 1) overlaps.push([boxes[i].text, boxes[j].text]);
    }
    const cut = boxes.filter(b => b.r.left < left - 1 || b.r.right > right + 1
                                  || b.r.top < fig.top - 1 || b.r.bottom > fig.bottom + 1)
        .map(b => b.text);
    const ticks = boxes.filter(b => /tick/.test(b.cls)).map(b => b.size);
    const titles = boxes.filter(b => /title/.test(b.cls)).map(b => b.size);
    return {n: boxes.length, overlaps: overlaps, cut: cut,
            min_tick: ticks.length ? Math.min(...ticks) : null,
            min_title: titles.length ? Math.min(...titles) : null,
            fig: [fig.width, fig.height]};
}"""


def _drawn(page, prefixes) -> None:
    page.wait_for_function(
        "(ps) => Array.from(document.querySelectorAll('.js-plotly-plot')).some(d => d._fullData"
        " && d._fullData.length > 0 && d.offsetParent !== null"
        " && ps.some(p => (d.layout.title.text || '').startsWith(p)))", arg=list(prefixes), timeout=T)
    # Plotly lays out text (automargin) in animation frames after the figure exists: wait for
    # two frames with nothing left to redraw.
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")


def _load(page, name: str) -> None:
    select_option(page, "Saved sessions", name)
    click(page, "Load selected session")
    wait_status(page, f"Session '{name}' loaded", timeout=T)


def text_report(page, viewport) -> dict:
    """For every session and checked view: the overlapping pairs, the cut texts and the
    smallest tick label and title (px)."""
    out = {}
    for name in SESSIONS:
        _load(page, name)
        for view, prefix in CHECKED.items():
            prefixes = (prefix,) if isinstance(prefix, str) else prefix
            tab(page, view)
            _drawn(page, prefixes)
            out[(name, view)] = page.evaluate(TEXT_BOXES, list(prefixes))
        tab(page, "Loop")
    return out


@pytest.mark.parametrize("viewport", VIEWPORTS, ids=lambda v: f"{v['width']}x{v['height']}")
def test_no_figure_text_overlaps_or_is_cut_and_fonts_are_readable(open_tab, viewport):
    page = open_tab(viewport=viewport)
    report = text_report(page, viewport)
    bad = {k: (r["overlaps"], r["cut"]) for k, r in report.items()
           if r is None or r["overlaps"] or r["cut"]}
    small = {k: (r["min_tick"], r["min_title"]) for k, r in report.items()
             if (r["min_tick"] or 99) < MIN_TICK_PX or (r["min_title"] or 99) < MIN_TITLE_PX}
    assert all(r and r["n"] > 10 for r in report.values()), report
    assert not bad, bad
    assert not small, small
