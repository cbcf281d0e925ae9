"""Text from outside is shown as text in a real browser, never run or rendered as markup.

Markup is planted where outside text reaches the page: an upload's file name, a table's column
headers, an error message echoing a typed value, a refused session value echoed in the status
line, and a model's unit labels from a session file. Each test checks that no planted element
exists in the DOM (an iframe with ``srcdoc``, an element with the planted id, the planted image,
a ``javascript:`` link, a ``<style>`` that restyles the page, a rendered ``**bold**``), that no
planted script ran, and that the planted text is visible as written. (A session description
and a planted session opened from the list are tested with the session panel.)
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from .helpers import click, fill, open_folder, settle_input, wait_status

pytestmark = pytest.mark.e2e
REPO = Path(__file__).resolve().parents[2]

IFRAME = '<iframe srcdoc="<script>parent.pwned=1</script>"></iframe>'
STYLE = "<style>*{color:red !important}</style>"
IMG = '<img id=pwned src=x onerror="window.pwned=1">'
LINK = "[click me](javascript:window.pwned=1)"
BOLD = "**bold**"

INJECTED = """() => {
    const bad = [];
    if (document.querySelector('iframe[srcdoc]')) bad.push('iframe[srcdoc]');
    if (document.getElementById('pwned')) bad.push('#pwned');
    if (document.querySelector('img[src="x"]')) bad.push('img src=x');
    if (document.querySelector('a[href^="javascript"]')) bad.push('javascript: link');
    for (const s of document.querySelectorAll('style'))
        if (s.textContent.includes('color:red')) bad.push('planted <style>');
    for (const e of document.querySelectorAll('strong, b'))
        if (e.textContent === 'bold') bad.push('**bold** rendered');
    if (window.pwned) bad.push('planted script ran');
    for (const e of document.querySelectorAll('label, p, button'))
        if (getComputedStyle(e).color === 'rgb(255, 0, 0)') { bad.push('page restyled'); break; }
    return bad;
}"""


def assert_inert(page) -> None:
    assert page.evaluate(INJECTED) == []


def shown(page, literal: str, timeout: int = 30_000) -> None:
    """Wait until ``literal`` is visible on the page exactly as written."""
    page.get_by_text(literal).first.wait_for(timeout=timeout)


def plot_title(page) -> str:
    """The rendered title of the figure on show (the SVG text Plotly drew)."""
    return page.evaluate("() => Array.from(document.querySelectorAll('.js-plotly-plot .gtitle'))"
                         ".map(e => e.textContent).join(' | ')")


def test_upload_file_name_and_column_headers_are_text(default_tab):
    page = default_tab
    t = np.arange(400) * 1e-3
    cols = (IFRAME, STYLE, LINK, BOLD)
    rows = "\n".join(",".join(f"{v:.6f}" for v in (np.sin(t[i] * 20) * (k + 1) for k in range(4)))
                     for i in range(t.size))
    name = IMG + ".csv"
    open_folder(page, "Data and fit")
    inp = page.locator("div:has(> button:has-text('Upload CSV / whitespace table')) > input[type=file]")
    inp.set_input_files({"name": name, "mimeType": "text/csv",
                         "buffer": (",".join(cols) + "\n" + rows + "\n").encode()})
    wait_status(page, "Check the columns and units")
    assert_inert(page)
    shown(page, name)
    for c in cols:
        shown(page, c)
    fill(page, "Input unit", "V")  # the headers name no unit, and none is assumed
    settle_input(page)
    fill(page, "Output unit", "um")
    settle_input(page)
    click(page, "Use these columns")
    wait_status(page, "400 samples")
    # Long titles wrap at spaces (app/figure_page.py): compare without the whitespace.
    page.wait_for_function("([n]) => Array.from(document.querySelectorAll('.js-plotly-plot .gtitle'))"
                           ".some(e => e.textContent.replace(/\\s+/g, '').includes(n.replace(/\\s+/g, '')))",
                           arg=[name], timeout=30_000)
    squeeze = lambda text: "".join(text.split())  # noqa: E731 (the lines of a wrapped title)
    assert squeeze(f"Hysteresis loop: model and {name}") in squeeze(plot_title(page))
    assert_inert(page)


def test_an_error_message_echoing_a_typed_value_is_text(default_tab):
    page = default_tab
    open_folder(page, "Data and fit")
    click(page, "Load NTU P-885 (200 Hz)")
    wait_status(page, "Press Fit to identify a model")
    for box, payload in (("Input offset (number or auto)", IFRAME), ("Lag (samples or auto)", STYLE)):
        fill(page, box, payload)
        settle_input(page)
        click(page, "Fit")
        # shown as written in the notification (plain text there) and in the status line
        page.locator(".mantine-Notification-root").get_by_text(payload).first.wait_for(timeout=30_000)
        assert page.get_by_text(payload).count() >= 2
        assert_inert(page)
        fill(page, box, "auto")
        settle_input(page)


def session_file(tmp_path, name: str, change) -> Path:
    doc = json.loads((REPO / "sessions" / "default.json").read_text())
    change(doc)
    doc["name"] = name
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(doc))
    return path


def upload_session(page, path: Path) -> None:
    page.locator("div:has(> button:has-text('Open a session file')) > input[type=file]") \
        .set_input_files(str(path))


def test_session_values_are_text_where_they_are_shown_or_refused(default_tab, tmp_path):
    page = default_tab

    def waveform(doc):
        doc["excitation"]["waveform"] = IFRAME

    upload_session(page, session_file(tmp_path, "markup-waveform", waveform))
    wait_status(page, "Cannot do that")
    shown(page, IFRAME)  # the refused value, echoed in the status line
    assert_inert(page)

    def units(doc):
        doc["model"]["units"] = {"input": IMG, "output": LINK}

    upload_session(page, session_file(tmp_path, "markup-units", units))
    page.get_by_text("markup-units").first.wait_for(timeout=30_000)  # opened, or refused by name
    opened = page.get_by_text("Session 'markup-units' opened").count() > 0
    if opened:  # the units label the loop's axes and its note
        page.wait_for_function(
            "([u]) => Array.from(document.querySelectorAll('.js-plotly-plot .xtitle'))"
            ".some(e => e.textContent.includes(u))", arg=[IMG], timeout=30_000)
        shown(page, f"{IMG} p-p")
    assert_inert(page)
