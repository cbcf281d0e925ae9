"""Slider-to-screen speed of the workbench in a real browser (headless Chromium), with and
without a real record loaded.

Run ``python benchmarks/bench_browser.py [--presses 12] [--viewport 1366x768] [--cases ...]``.
Each case starts the real server (``python -m app --port 0 --sessions-dir TMP --session FILE``)
and opens it in headless Chromium (software WebGL, the flags of tests/e2e/serving.py):

- ``default``: the default session (no data), Loop view: the reference every other case is
  printed beside;
- ``ntu``: the shipped NTU fit session (sessions/ntu-p885-fit.json, 8027 samples of a real
  P-885 run), in the Loop (with its residual), Inverse, Mapping and Tracking views;
- ``record14k``: the same session with its record resampled (linear interpolation) to 14,000
  samples, the size of the record of issue 22, in the same views;
- ``teaching``: the teaching example (sessions/chapter-6-1-ill-conditioned.json) in the
  Mapping (z-y) view.

Per case and view: the slider ``w_h1`` is focused and its arrow key pressed ``--presses`` times
(after 2 warm-up presses), each time waiting until the figure on show has changed in the page
and the websocket has gone quiet. Printed:

- press-to-redraw: from the browser's ``keydown`` to the first animation frame in which the
  figure's decoded data (``_fullData``) differ, ``performance.now()`` in the page (median, p90);
  a view whose figure does not depend on the slider (a message) is reported as such;
- bytes per step: websocket frames server -> client between a press and quiet (median);
- page open to first figure: navigation start to the first animation frame in which the Loop
  view's real figure (the view on show at open; not its "computing..." placeholder) is drawn;
- the load average (``os.getloadavg()``) before each case, since the machine may be shared;
- each figure beside the default session's, measured in the same run, and the server-side path
  alone (model rebuilt, loop view computed and serialised) as a second reference.
"""

from __future__ import annotations

import argparse
import copy
import os
import re
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from tests.e2e.serving import CHROMIUM_ARGS, NotStarted, start_workbench, stop_workbench  # noqa: E402

SLIDER = "w_h1"
QUIET_MS = 700  # longer than the workbench's 0.3 s wait before it redraws the 3D stack
NO_CHANGE_MS = 2500  # a view whose figure has not changed this long after a press: nothing to redraw
RECORD_SAMPLES = 14_000
#: A pattern (JavaScript RegExp) of the title of the figure watched in each view; in the Tracking
#: view the live run's (a message when the model is not in um).
TITLES = {"Loop": "^Hysteresis loop", "Inverse": "^Inverses on one", "Mapping (z-y)": "chapter Fig. 16",
          "Tracking": "^(Tracking: live|Live tracking)", "Loading curve": "^Initial loading"}
PLACEHOLDER = "computing..."  # the annotation of a view's figure before its first draw

FIND_JS = """(pattern) => Array.from(document.querySelectorAll('.js-plotly-plot')).find(
    d => d._fullData && d.layout && d.layout.title && new RegExp(pattern).test(d.layout.title.text || '')
         && !(d.layout.annotations || []).some(a => a.text === __PLACEHOLDER__))""".replace(
    "__PLACEHOLDER__", repr(PLACEHOLDER))

#: Installed before the page's scripts: the time of the first animation frame with a real figure.
FIRST_JS = """(() => {
    const find = __FIND__;
    const tick = () => {
        const d = find(__PATTERN__);
        if (d) { window.__firstFigure = performance.now(); return; }
        requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
})();"""

WATCH_JS = """([pattern]) => {
    const find = () => (__FIND__)(pattern);
    const sig = () => { const d = find(); if (!d) return null;
        return d._fullData.map(t => { const y = t.y || []; const n = y.length;
            return n + ':' + y[1] + ':' + y[Math.floor(n / 2)] + ':' + y[n - 2]; }).join('|'); };
    const w = window.__bench = {before: sig(), pressed: null, changed: null, last: null};
    if (!window.__benchKey) {
        window.__benchKey = true;
        document.addEventListener('keydown', () => {
            if (window.__bench && window.__bench.pressed === null)
                window.__bench.pressed = performance.now(); }, true);
    }
    const tick = () => {
        if (window.__bench !== w) return;
        const s = sig();
        if (s !== null && s !== w.before) { w.last = performance.now(); w.before = s;
            if (w.changed === null && w.pressed !== null) w.changed = w.last; }
        requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
}""".replace("__FIND__", FIND_JS)


@dataclass
class Case:
    key: str
    label: str
    session: str  # a file name in sessions/, or "record14k" (written by this script)
    views: tuple[str, ...]


@dataclass
class Measured:
    times_ms: list[float] = field(default_factory=list)
    sizes: list[int] = field(default_factory=list)
    unchanged: int = 0


CASES = (
    Case("default", "default session (no data)", "default.json", ("Loop",)),
    Case("ntu", "shipped NTU fit session (8027 samples)", "ntu-p885-fit.json",
         ("Loop", "Inverse", "Mapping (z-y)", "Tracking")),
    Case("record14k", f"NTU record resampled to {RECORD_SAMPLES} samples", "record14k",
         ("Loop", "Inverse", "Mapping (z-y)", "Tracking")),
    Case("teaching", "teaching example (chapter 6.1)", "chapter-6-1-ill-conditioned.json",
         ("Mapping (z-y)",)),
)


def record_session(folder: Path) -> Path:
    """The NTU fit session with its record linearly resampled to ``RECORD_SAMPLES`` samples
    (same duration, a shorter sample period), written (and so validated) by app.session."""
    from app import session
    from tests.e2e.helpers import resampled_session

    doc = resampled_session(session.loads((REPO / "sessions" / "ntu-p885-fit.json").read_bytes()),
                            RECORD_SAMPLES)
    d = doc["data"]
    d["x"], d["z"] = d["x"].tolist(), d["z"].tolist()
    d["name"] = f"NTU P-885 resampled to {RECORD_SAMPLES} samples"
    doc["name"] = "record14k"
    path = folder / "record14k.json"
    path.write_text(session.dumps(doc), encoding="utf-8")
    return path


def server_reference(moves: int = 40) -> float:
    """Median seconds of the server-side path of one slider step (loop view, default session)."""
    from app import session, transport, views
    from pihyst.files import modelfile

    doc = session.loads((REPO / "sessions" / "default.json").read_bytes())
    w1 = float(doc["model"]["play"]["w"][1])
    out = []
    for k in range(moves + 5):
        d = copy.deepcopy(doc)
        d["model"]["play"]["w"][1] = w1 * (1.0 + 0.001 * k)
        t0 = time.perf_counter()
        s = views.Snapshot(model=modelfile.model_from_dict(d["model"]), excitation=d["excitation"],
                           actuator=d["actuator"], mapping_c=d["mapping_c"])
        fig, _ = views.loop_view(s)
        transport.lighten(fig, aspect=0.68)
        if k >= 5:
            out.append(time.perf_counter() - t0)
    return float(np.median(out))


def _quiet(page, frames: list, ms: int) -> None:
    """Wait until no websocket frame arrived for ``ms`` milliseconds."""
    n, still = len(frames), 0
    while still < ms:
        page.wait_for_timeout(50)
        if len(frames) != n:
            n, still = len(frames), 0
        else:
            still += 50


def _show(page, frames: list, view: str) -> None:
    page.get_by_role("button", name=view, exact=True).first.click()
    page.get_by_text(f"Showing: {view}", exact=True).wait_for(timeout=30_000)
    page.wait_for_function(f"() => !!({FIND_JS})({TITLES[view]!r})", timeout=60_000)
    _quiet(page, frames, 1500)


def _presses(page, frames: list, view: str, presses: int) -> Measured:
    out = Measured()
    lab = page.locator("label").filter(has_text=re.compile(f"^{SLIDER}$"))
    slider = lab.locator("xpath=ancestor::div[.//*[@role='slider']][1]").get_by_role("slider")
    for k in range(presses + 2):
        slider.focus()
        page.evaluate(WATCH_JS, [TITLES[view]])
        n0 = len(frames)
        page.keyboard.press("ArrowRight" if k % 2 == 0 else "ArrowLeft")
        try:
            page.wait_for_function("() => window.__bench.changed !== null", timeout=NO_CHANGE_MS)
            changed = True
        except Exception:  # Playwright's TimeoutError: the figure does not depend on the slider
            changed = False
        _quiet(page, frames, QUIET_MS)
        if k < 2:  # the first presses warm up the browser's code paths
            continue
        b = page.evaluate("() => window.__bench")
        out.sizes.append(sum(frames[n0:]))
        if changed:
            out.times_ms.append(b["changed"] - b["pressed"])
        else:
            out.unchanged += 1
    return out


def run_case(browser, case: Case, session: Path, viewport: dict, presses: int) -> dict:
    """Open the case's session in a fresh server and tab; its page-open time and per-view steps."""
    load = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "app", "--session", str(session)]
        try:
            proc, url, _log = start_workbench(tmp, command=cmd, env=dict(os.environ, PYTHONPATH=str(REPO)))
        except NotStarted as e:
            raise SystemExit(str(e)) from None
        errors: list[str] = []
        frames: list[int] = []
        try:
            ctx = browser.new_context(viewport=viewport)
            page = ctx.new_page()
            # The Loop view is the one on show when a page opens.
            page.add_init_script(FIRST_JS.replace("__FIND__", FIND_JS)
                                 .replace("__PATTERN__", repr(TITLES["Loop"])))
            page.on("console", lambda m: errors.append(f"console.{m.type}: {m.text}")
                    if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(f"pageerror: {e}"))
            page.on("websocket", lambda ws: ws.on(
                "framereceived", lambda f: frames.append(len(f) if isinstance(f, (bytes, str)) else 0)))
            page.goto(url)
            page.wait_for_function("() => window.__firstFigure !== undefined", timeout=120_000)
            first_ms = page.evaluate("() => window.__firstFigure")
            page.get_by_text("Save session").wait_for(timeout=60_000)
            _quiet(page, frames, 2000)
            per_view = {}
            print(f"  {case.key}: first figure after {first_ms / 1e3:.2f} s", file=sys.stderr)
            for view in case.views:
                print(f"  {case.key}: {view}", file=sys.stderr)
                _show(page, frames, view)
                per_view[view] = _presses(page, frames, view, presses)
            ctx.close()
        finally:
            stop_workbench(proc)
    return {"case": case, "load": load, "first_ms": first_ms, "views": per_view, "errors": errors}


def _fmt(m: Measured) -> str:
    kb = np.median(m.sizes) / 1024 if m.sizes else float("nan")
    if not m.times_ms:
        return f"figure unchanged by the slider (nothing to redraw), {kb:.1f} KB per step"
    t = np.asarray(m.times_ms)
    extra = f", {m.unchanged} presses without a change" if m.unchanged else ""
    return (f"median {np.median(t):4.0f} ms, p90 {np.percentile(t, 90):4.0f} ms "
            f"({t.size} presses{extra}), {kb:.1f} KB per step")


def report(results: list[dict], ref_s: float, viewport: dict) -> None:
    print(f"browser benchmark: slider {SLIDER}, headless Chromium (software WebGL), "
          f"{viewport['width']}x{viewport['height']}, {os.cpu_count()} CPUs")
    ref = next((r for r in results if r["case"].key == "default"), None)
    ref_t = np.median(ref["views"]["Loop"].times_ms) if ref and ref["views"]["Loop"].times_ms else None
    for r in results:
        c = r["case"]
        la = r["load"]
        ratio = (f" ({r['first_ms'] / ref['first_ms']:.2f}x the default session's)"
                 if ref is not None and r is not ref else "")
        print(f"- {c.label}  [load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}]")
        print(f"    page open to first figure: {r['first_ms'] / 1e3:.2f} s{ratio}   (target <= 3 s)")
        for view, m in r["views"].items():
            vs = (f"   = {np.median(m.times_ms) / ref_t:.2f}x the default session's"
                  if ref_t and m.times_ms and r is not ref else "")
            print(f"    {view:14s} press-to-redraw {_fmt(m)}{vs}")
        if r["errors"]:
            print(f"    page/console errors: {len(r['errors'])}")
            for e in sorted(set(r["errors"]))[:5]:
                print(f"      {e[:200]}")
    print(f"  targets: press-to-redraw median <= 100 ms on an idle machine; reference, the server-side "
          f"path alone (default session, loop view + serialisation): {ref_s * 1e3:.1f} ms")
    la = os.getloadavg()
    print(f"  load average at the end: {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presses", type=int, default=12)
    ap.add_argument("--viewport", default="1366x768", help="browser window, WIDTHxHEIGHT")
    ap.add_argument("--cases", nargs="*", default=[c.key for c in CASES],
                    choices=[c.key for c in CASES])
    args = ap.parse_args()
    w, h = (int(v) for v in args.viewport.lower().split("x"))
    viewport = {"width": w, "height": h}
    from playwright.sync_api import sync_playwright

    results = []
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS)
        cases = [c for c in CASES if c.key in args.cases]
        paths = [record_session(Path(tmp)) if c.session == "record14k" else REPO / "sessions" / c.session
                 for c in cases]
        for case, path in zip(cases, paths, strict=True):
            results.append(run_case(browser, case, path, viewport, args.presses))
            print(f"  {case.key}: {results[-1]['first_ms'] / 1e3:.2f} s to the first figure; "
                  + "; ".join(f"{v}: {_fmt(m)}" for v, m in results[-1]["views"].items()), file=sys.stderr)
        browser.close()
    report(results, server_reference(), viewport)


if __name__ == "__main__":
    main()
