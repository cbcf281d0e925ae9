"""Issue 20 in the workbench: the Rate tab fits the rate-dependent model from uploaded records.

Three records at three rates, made from a known rate-dependent model (eq. 15-19), are uploaded
one by one; *Fit rate model from these records* shows each record's error for both models and
the leave-one-rate-out errors, which must be the numbers ``pihyst fit A B C --rate --json``
gives on the same files. The session is saved and loaded in another tab, and the table is
there again.
"""

from __future__ import annotations

import json

import pytest

from tests.test_app_views import rate_csv

from .helpers import click, fill, pihyst_cli_start, select_option, tab, upload, wait_status

pytestmark = pytest.mark.e2e

TABLE = "rate-independent (eq. 9): rms"  # a header of the per-record table


def _table_rows(page) -> list[list[str]]:
    """The body rows of the per-record table, as the page shows them."""
    return page.evaluate(
        """(head) => {
            const t = Array.from(document.querySelectorAll('table')).find(
                t => t.innerText.includes(head));
            return t ? Array.from(t.querySelectorAll('tbody tr')).map(
                r => Array.from(r.querySelectorAll('td')).map(c => c.innerText.trim())) : null;
        }""", TABLE)


def _expected_rows(cli: dict) -> list[list[str]]:
    """The table's rows as app/rate_views.py formats them, from the CLI's JSON summary."""
    c = cli["comparison"]
    rows = []
    for k, name in enumerate(c["names"]):
        span = c["output_range"][k]
        row = [name, f"{c['rates'][k]:.4g}", f"{span:.4g}"]
        # Every model the comparison carries (the output lag and the slowest record's own fit too),
        # then the leave-one-rate-out score of each model that has one.
        for m in ("rate_independent", "rate_dependent", "lag", "lowest_rate_alone"):
            pct = c[f"{m}_pct"][k]
            row.append(f"{pct / 100.0 * span:.4g} ({pct:.4g} %)")
        row += [f"{c[f'loro_{m}_pct'][k]:.4g}" for m in ("rate_independent", "rate_dependent", "lag")]
        rows.append(row)
    return rows


@pytest.mark.slow
def test_rate_model_from_uploaded_records_matches_the_cli_and_survives_the_session(open_tab, tmp_path):
    files = []
    for f in (1.0, 3.0, 8.0):
        path = tmp_path / f"tri_{f:g}hz.csv"
        path.write_bytes(rate_csv(f))
        files.append(path)
    # `pihyst fit --rate` on the same files runs beside the browser (its numbers are compared below).
    cli_run = pihyst_cli_start("fit", *map(str, files), "--rate", "--json", "--input-col", "input",
                               "--output-col", "output", "--time-col", "time", "--input-unit", "V",
                               "--output-unit", "um")
    # A tab of its own: the status line keeps the rate fit's summary (no control clears it), which
    # would make default_tab's reset refuse the tab after this test.
    page = open_tab()
    tab(page, "Rate")
    for k, path in enumerate(files):
        upload(page, "Upload a rate record", path)
        page.get_by_text(f"{k + 1} rate record(s)").first.wait_for(timeout=30_000)
    assert page.get_by_role("cell", name="tri_8hz.csv").count() == 1
    click(page, "Fit rate model from these records")
    wait_status(page, "Rate model fitted", timeout=240_000)
    page.get_by_text("Verdict:").first.wait_for(timeout=240_000)  # 30 s was too short at a load of 17
    shown = _table_rows(page)

    cli = json.loads(cli_run.result())
    expected = _expected_rows(cli)
    print("browser rows:", shown, "\npihyst fit --rate --json rows:", expected)
    assert shown == expected
    assert page.get_by_text(cli["comparison"]["verdict"], exact=False).count() >= 1

    fill(page, "Session name", "rate-records")
    click(page, "Save session")
    wait_status(page, "Session saved")

    other = open_tab()
    select_option(other, "Saved sessions", "rate-records")
    click(other, "Load selected session")
    wait_status(other, "Session loaded")
    tab(other, "Rate")
    other.get_by_text("3 rate record(s)").first.wait_for(timeout=30_000)
    other.get_by_text("Verdict:").first.wait_for(timeout=30_000)
    assert _table_rows(other) == expected
    click(other, "Use this model")
    other.get_by_text("fitted as rate-dependent to the records").first.wait_for(timeout=30_000)
