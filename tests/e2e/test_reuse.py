"""The reset behind ``default_tab`` (tests/e2e/reuse.py): a tab changed in the ways the tests
change it is told from a fresh tab, is made one again by the reset, and a tab the reset cannot
make fresh is refused (then ``default_tab`` opens a new one)."""

from __future__ import annotations

import pytest

from .helpers import figure_y, nudge_slider, open_folder, slider_value, tab, wait_figure_change
from .reuse import FOLDERS, RESET_STATUS, SAME_AS_FRESH, reset

pytestmark = pytest.mark.e2e
LOOP = "Hysteresis loop"


def _differs(page, ref) -> list:
    return page.evaluate(SAME_AS_FRESH, [ref, list(FOLDERS), list(RESET_STATUS)])


def test_a_changed_tab_is_told_from_a_fresh_one_and_the_reset_makes_it_fresh(default_tab, _reused):
    page, ref = default_tab, _reused.ref
    v0 = slider_value(page, "w_h1")
    before = figure_y(page, LOOP)
    nudge_slider(page, "w_h1", 10)
    wait_figure_change(page, LOOP, before)
    open_folder(page, "Export")
    page.get_by_role("button", name="Model file (JSON)", exact=True).first.wait_for()
    tab(page, "Inverse")
    diff = _differs(page, ref)
    assert {"sliders", "folders", "figures"} <= set(diff), diff
    assert reset(page, ref) is True
    assert _differs(page, ref) == []
    assert slider_value(page, "w_h1") == v0
    assert not page.get_by_role("button", name="Model file (JSON)", exact=True).first.is_visible()
    assert page.get_by_text("Showing: Loop", exact=True).count() == 1
    assert figure_y(page, LOOP) == before


def test_a_tab_the_reset_cannot_make_fresh_is_refused(default_tab, _reused):
    page, ref = default_tab, _reused.ref
    # text the app does not own (a stand-in for anything a session load leaves behind)
    page.evaluate("() => { const p = document.createElement('p'); p.textContent = 'left behind';"
                  "document.body.appendChild(p); }")
    refused = reset(page, ref, timeout=1_000)  # the text never goes: a short wait tells it
    assert refused is not True and "text" in refused, refused
    page.evaluate("() => Array.from(document.querySelectorAll('p')).filter("
                  "p => p.textContent === 'left behind').forEach(p => p.remove())")
    assert reset(page, ref) is True
