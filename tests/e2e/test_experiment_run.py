"""The Experiments view in a real browser (issue "Must show"): a quick run of the chapter's table 1
ends in a table and a figure, and a long run is cancelled and not kept.
"""

from __future__ import annotations

import pytest
from playwright.sync_api import expect

from .helpers import (
    click,
    fill,
    has_figure,
    set_checkbox,
    settle_input,
    tab,
)

pytestmark = pytest.mark.e2e


@pytest.mark.slow
def test_experiment_runs_to_a_table_and_cancel_stops_one(open_tab):
    # A tab of its own: the status line keeps "Experiment table1 cancelled." and no control clears
    # it, so default_tab's reset would refuse the tab after this test (a 10 s wait, then a new tab).
    page = open_tab()
    tab(page, "Experiments")
    set_checkbox(page, "Quick run", True)
    click(page, "Start experiment")
    page.get_by_text("table1 done").first.wait_for(timeout=120_000)
    # The bar's update is its own message: it may arrive just after the status line's.
    # (the Experiments panel's bar: an upload's notification elsewhere may hold a progress bar too)
    bar = page.locator("[role=progressbar]:not(.mantine-Notification-root *)").first
    expect(bar).to_have_attribute("aria-valuenow", "100", timeout=30_000)
    page.get_by_text("rate-independent").first.wait_for()
    assert page.get_by_role("cell", name="rate-dependent").count() >= 1
    assert page.evaluate("() => Array.from(document.querySelectorAll('.js-plotly-plot'))"
                         ".some(d => (d.layout.title.text || '').startsWith('table1'))")
    tab(page, "Tracking")
    has_figure(page, "Tracking")

    tab(page, "Experiments")
    set_checkbox(page, "Quick run", False)
    # The full table1 with 300 repeats: minutes of simulation, cancelled below. (With its own 3
    # repeats it can finish before a click arrives: the simulator runs ~900x real time.)
    fill(page, "Repeats", "300")
    settle_input(page)
    click(page, "Start experiment")
    page.get_by_text("condition(s) finished").first.wait_for(timeout=30_000)
    page.wait_for_function(  # the progress bar moves while the run goes on
        "() => Array.from(document.querySelectorAll('[role=progressbar]')).some("
        "e => { const v = parseFloat(e.getAttribute('aria-valuenow')); return v > 0 && v < 100; })",
        timeout=60_000)
    click(page, "Cancel experiment")
    page.get_by_text("table1 cancelled").first.wait_for(timeout=15_000)
    names = page.evaluate("() => document.body.innerText")
    assert "2: table1" not in names  # a cancelled run is not kept
