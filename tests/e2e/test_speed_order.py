"""Issue 22, page open: the plot panel comes before the controls.

A page open waits for Plotly's script and then for every message of the tab in order; the plot
panel and the worker that draws the view on show are built first (app/workbench.py), so the
plot panel is mounted, and its figure drawn, without waiting for the control panels' many
widgets. Measured by benchmarks/bench_browser.py --profile (page open timeline); here only the
order is checked, which does not depend on the machine's speed.
"""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.e2e

#: Before the page's scripts: the time of the first frame in which a Plotly element exists, in
#: which the control panel's "Save session" is on the page, and in which the Loop view's real
#: figure (not its "computing..." placeholder) is drawn.
ORDER_JS = """(() => {
    const loop = () => Array.from(document.querySelectorAll('.js-plotly-plot')).some(
        d => d._fullData && d._fullData.length > 0
             && (d.layout.title.text || '').startsWith('Hysteresis loop'));
    const tick = () => {
        const now = performance.now();
        if (window.__plotAt === undefined && document.querySelector('.js-plotly-plot')) window.__plotAt = now;
        const text = document.body ? document.body.innerText : '';
        if (window.__controlsAt === undefined && text.includes('Save session')) window.__controlsAt = now;
        if (window.__figureAt === undefined && loop()) window.__figureAt = now;
        if ([window.__plotAt, window.__controlsAt, window.__figureAt].includes(undefined))
            requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
})();"""


def test_the_plot_panel_is_mounted_before_the_controls(tabs, server):
    page = tabs.new_page({"width": 1366, "height": 768})  # its page errors fail the test
    try:
        page.add_init_script(ORDER_JS)
        page.goto(server["url"])
        page.wait_for_function("() => ![window.__plotAt, window.__controlsAt, window.__figureAt]"
                               ".includes(undefined)", timeout=120_000)
        plot, controls, figure = page.evaluate(
            "() => [window.__plotAt, window.__controlsAt, window.__figureAt]")
        assert plot <= controls, (f"the plot panel was mounted {plot - controls:.0f} ms after the controls; "
                                  "build it first (app/workbench.py)")
        assert figure >= plot
    finally:
        tabs.close(page)
