"""Load on the real workbench server: 4 browser tabs dragging sliders for 30 s.

Run ``python benchmarks/bench_load.py [--tabs 4] [--seconds 30]``. Starts ``python -m app
--port 0`` with a temporary sessions folder, opens the tabs in headless Chromium (Playwright,
the flags of tests/e2e/conftest.py), and has every tab press arrow keys on a parameter slider
(``w_h1``, ``w_h2`` or ``w_h3``; 20 steps right, 20 left, ...) in turn, as fast as the
pages take them, for the duration. Printed:

- server exceptions: tracebacks in the server's log (0 expected);
- slider moves made per tab, and whether every tab still updates its loop figure afterwards
  (one more move must change the figure within 20 s);
- the server's RSS before the tabs connect, after they opened, and after the load; the growth
  under load is the figure to watch (the reference is the RSS of the tabs opened and idle,
  measured in the same run).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from tests.e2e.conftest import CHROMIUM_ARGS, VIEWPORT, _chromium  # noqa: E402
from tests.e2e.helpers import figure_y, nudge_slider, wait_figure_change  # noqa: E402
from tests.e2e.serving import NotStarted, start_workbench, stop_workbench  # noqa: E402

LOOP = "Hysteresis loop"


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def start_server(sessions: str):
    try:
        return start_workbench(sessions)
    except NotStarted as e:
        raise SystemExit(str(e)) from None


def open_tab(browser, url):
    ctx = browser.new_context(viewport=VIEWPORT)
    page = ctx.new_page()
    page.goto(url)
    page.get_by_text("Save session").wait_for(timeout=90_000)
    page.wait_for_function(
        "() => Array.from(document.querySelectorAll('.js-plotly-plot')).some("
        "d => d._fullData && d._fullData.length > 0 && (d.layout.title.text || '')"
        f".startsWith('{LOOP}'))", timeout=90_000)
    return ctx, page


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tabs", type=int, default=4)
    ap.add_argument("--seconds", type=float, default=30.0)
    args = ap.parse_args(argv)
    exe = _chromium()
    if exe is None:
        raise SystemExit("no Chromium found (set PIHYST_CHROMIUM)")
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory() as sessions:
        proc, url, log = start_server(sessions)
        try:
            time.sleep(1.0)
            rss0 = rss_mb(proc.pid)
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS)
                tabs = [open_tab(browser, url) for _ in range(args.tabs)]
                time.sleep(3.0)
                rss_open = rss_mb(proc.pid)
                moves = [0] * len(tabs)
                for i, (_ctx, page) in enumerate(tabs):  # focus once: then keys go straight to it
                    nudge_slider(page, f"w_h{1 + i % 3}", presses=1)
                end = time.monotonic() + args.seconds
                k = 0
                # One thread drives Playwright's sync API; the tabs take turns, one key each.
                while time.monotonic() < end:
                    for i, (_ctx, page) in enumerate(tabs):
                        page.keyboard.press("ArrowRight" if (k // 20) % 2 == 0 else "ArrowLeft")
                        moves[i] += 1
                    k += 1
                time.sleep(5.0)
                rss_after = rss_mb(proc.pid)
                alive = []
                for _ctx, page in tabs:
                    before = figure_y(page, LOOP)
                    nudge_slider(page, "w_h0", presses=15)
                    try:
                        wait_figure_change(page, LOOP, before, timeout=20_000)
                        alive.append(True)
                    except Exception:
                        alive.append(False)
                for ctx, _page in tabs:
                    ctx.close()
                browser.close()
        finally:
            stop_workbench(proc)
        text = "".join(log)
    tracebacks = text.count("Traceback (most recent call last)")
    print(f"tabs {args.tabs}, {args.seconds:.0f} s of slider moves")
    print(f"slider key presses per tab: {moves}")
    print(f"server exceptions (tracebacks in the log): {tracebacks}")
    print(f"every tab still updates afterwards: {all(alive)} ({alive})")
    print(f"server RSS: {rss0:.1f} MB at start, {rss_open:.1f} MB with the tabs open (reference), "
          f"{rss_after:.1f} MB after the load: growth under load {rss_after - rss_open:+.1f} MB "
          f"({(rss_after - rss_open) / rss_open * 100:+.1f} % of the reference)")
    if tracebacks:
        print(text[text.index("Traceback"):][:3000])
    return 0 if tracebacks == 0 and all(alive) else 1


if __name__ == "__main__":
    sys.exit(main())
