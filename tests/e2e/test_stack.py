"""The 3D rate stack: off by default, and when shown it follows the model and its units after
a slider move and a fit (issue 22, "the screen belongs to the plots")."""

from __future__ import annotations

import pytest

from .helpers import (
    click,
    load_record,
    ntu_csv,
    nudge_slider,
    set_checkbox,
    wait_status,
)

pytestmark = pytest.mark.e2e
T = 240_000
STACK = "Loops at several input rates"

#: The stack figure's axis titles, trace names and the first 50 model outputs (or null).
STACK_STATE = """(prefix) => {
    const d = Array.from(document.querySelectorAll('.js-plotly-plot')).find(
        d => d._fullData && d.offsetParent !== null && (d.layout.title.text || '').startsWith(prefix));
    if (!d || !d.layout.scene) return null;
    const s = d._fullLayout.scene;
    const model = d._fullData.find(t => t.name === 'model');
    return {x: s.xaxis.title.text, y: s.yaxis.title.text, z: s.zaxis.title.text,
            title: d.layout.title.text, names: d._fullData.map(t => t.name),
            model: model ? Array.from(model.z).slice(0, 50) : null};
}"""


def stack_state(page):
    return page.evaluate(STACK_STATE, STACK)


def wait_stack(page, predicate_js: str, arg=None):
    page.wait_for_function(
        "([prefix, arg]) => { const st = (" + STACK_STATE + ")(prefix); return !!st && (" + predicate_js
        + "); }", arg=[STACK, arg], timeout=T)


@pytest.mark.slow
def test_stack_is_off_by_default_and_follows_a_slider_and_a_fit(default_tab, tmp_path):
    page = default_tab
    assert stack_state(page) is None  # not drawn, not in the page
    set_checkbox(page, "Show the 3D rate stack", True)
    wait_stack(page, "st.model !== null && st.names.includes('measured')")
    before = stack_state(page)
    assert before["x"] == "input x (um)" and before["z"] == "output z (um)"
    assert before["y"] == "peak rate (um/s)"
    nudge_slider(page, "w_h1", 20)
    wait_stack(page, "st.model.some((v, k) => Math.abs(v - arg[k]) > 1e-6)", before["model"])
    # A fit of a volts record: the stack turns to the fitted model in its own units, and shows
    # no simulated-actuator loops (they are in um).
    load_record(page, ntu_csv(tmp_path / "rec.csv", slice(0, 2000)), 2000)
    click(page, "Fit")
    wait_status(page, "Fit done", timeout=T)
    wait_stack(page, "st.x === 'input x (V)'")
    after = stack_state(page)
    assert after["z"] == "output z (um)" and after["y"] == "peak rate (V/s)"
    assert after["names"] == ["model"], after["names"]
    assert after["model"] != before["model"]
    set_checkbox(page, "Show the 3D rate stack", False)
    page.wait_for_function("(p) => !Array.from(document.querySelectorAll('.js-plotly-plot')).some("
                           "d => d.offsetParent !== null && (d.layout.title.text || '').startsWith(p))",
                           arg=STACK, timeout=T)
