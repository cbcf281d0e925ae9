"""Small helpers to drive viser's widgets from Playwright."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np


def slider_row(page, label: str):
    """The row (label, slider, number box) of the viser slider labelled ``label``."""
    lab = page.locator("label").filter(has_text=re.compile(f"^{re.escape(label)}$"))
    return lab.locator("xpath=ancestor::div[.//*[@role='slider']][1]")


def slider_value(page, label: str) -> float:
    return float(slider_row(page, label).get_by_role("slider").get_attribute("aria-valuenow"))


def nudge_slider(page, label: str, presses: int = 20, key: str = "ArrowRight") -> None:
    """Move a slider as a user would: focus it and press arrow keys."""
    s = slider_row(page, label).get_by_role("slider")
    s.focus()
    for _ in range(presses):
        page.keyboard.press(key)


def figure_y(page, title_prefix: str, trace: int = 0) -> list[float]:
    """The decoded y values of a trace of the visible Plotly figure whose title starts so."""
    return page.evaluate(
        """([prefix, i]) => {
            const d = Array.from(document.querySelectorAll('.js-plotly-plot')).find(
                d => d._fullData && (d.layout.title.text || '').startsWith(prefix));
            return d ? Array.from(d._fullData[i].y) : null;
        }""",
        [title_prefix, trace],
    )


def figure_titles(page) -> list[str]:
    return page.evaluate(
        "() => Array.from(document.querySelectorAll('.js-plotly-plot')).map("
        "d => (d.layout && d.layout.title && d.layout.title.text) || '')")


def wait_figure_change(page, title_prefix: str, before: list[float], timeout: int = 15_000) -> None:
    page.wait_for_function(
        """([prefix, before]) => {
            const d = Array.from(document.querySelectorAll('.js-plotly-plot')).find(
                d => d._fullData && (d.layout.title.text || '').startsWith(prefix));
            if (!d) return false;
            const y = Array.from(d._fullData[0].y);
            return y.length !== before.length || y.some((v, k) => Math.abs(v - before[k]) > 1e-6);
        }""",
        arg=[title_prefix, before], timeout=timeout)


def open_folder(page, title: str) -> None:
    """Expand a collapsed viser folder by its title (no-op when its content shows)."""
    page.get_by_text(title, exact=True).first.click()


def click(page, text: str) -> None:
    page.get_by_role("button", name=text, exact=True).first.click()


def select_option(page, label: str, option: str) -> None:
    """Pick ``option`` in the viser dropdown labelled ``label``."""
    lab = page.locator("label").filter(has_text=re.compile(f"^{re.escape(label)}$")).first
    page.locator(f'[id="{lab.get_attribute("for")}"]').click()
    page.get_by_role("option", name=option, exact=True).click()


def upload(page, button_text: str, path) -> None:
    """Set a file on the hidden input of the viser upload button ``button_text``."""
    inp = page.locator(f"div:has(> button:has-text('{button_text}')) > input[type=file]")
    inp.set_input_files(str(path))


def field(page, label: str):
    """The text or number box of the viser input labelled ``label``."""
    lab = page.locator("label").filter(has_text=re.compile(f"^{re.escape(label)}$")).first
    return lab.locator("xpath=ancestor::div[.//input][1]").locator("input").first


def fill(page, label: str, text: str) -> None:
    """Type ``text`` into the input labelled ``label`` and commit it."""
    box = field(page, label)
    box.fill(text)
    box.press("Enter")


VIEWS = ("Loop", "Loading curve", "Inverse", "Mapping (z-y)", "Rate", "Tracking", "Experiments")
THROTTLE_MS = 60  # viser's client sends GUI messages at most every 50 ms, keeping only the latest


def tab(page, name: str) -> None:
    """Show the plot panel's view ``name`` (its own row of view buttons, see app/panels/plots.py)
    and wait until the panel says it shows it."""
    page.get_by_role("button", name=name, exact=True).first.click()
    page.get_by_text(f"Showing: {name}", exact=True).wait_for(timeout=15_000)


def settle_input(page) -> None:
    """Let the last widget change leave the browser before the next one: viser's client keeps
    only the newest of the GUI messages queued within its 50 ms throttle window."""
    page.wait_for_timeout(THROTTLE_MS)


def checkbox(page, label: str):
    """The checkbox of the control labelled ``label`` (its first match)."""
    lab = page.locator("label").filter(has_text=re.compile(f"^{re.escape(label)}$")).first
    return lab.locator("xpath=ancestor::div[.//input[@type='checkbox']][1]").locator(
        "input[type=checkbox]")


def set_checkbox(page, label: str, checked: bool) -> None:
    """Tick or untick the checkbox labelled ``label``, and let the value leave the browser before
    the next widget's message."""
    checkbox(page, label).set_checked(checked)
    settle_input(page)


def has_figure(page, prefix: str, timeout: int = 20_000) -> None:
    """Wait until the page holds a Plotly figure whose title starts with ``prefix``."""
    page.wait_for_function("([p]) => Array.from(document.querySelectorAll('.js-plotly-plot'))"
                           ".some(d => (d.layout.title.text || '').startsWith(p))", arg=[prefix],
                           timeout=timeout)


def wait_status(page, text: str, timeout: int = 30_000) -> None:
    """Wait until the page shows ``text`` (in the status line, or anywhere: the status line
    keeps the last message after its notification closed)."""
    page.get_by_text(text).first.wait_for(timeout=timeout)


def notification(page, text: str, timeout: int = 30_000):
    """A message shown as a self-closing notification and kept in the status line."""
    wait_status(page, text, timeout=timeout)


REPO = Path(__file__).resolve().parents[2]


def ntu_csv(path: Path, rows: slice = slice(0, 3000)) -> Path:
    """A CSV (time, input, output, with a header) of some samples of the shipped NTU record (200 Hz)."""
    table = np.loadtxt(REPO / "static/data/ntu_p885_identification.dat")[rows]
    t = np.arange(table.shape[0]) * 0.005
    body = "\n".join(f"{a:.6f},{b:.6f},{c:.6f}" for a, b, c in zip(t, table[:, 0], table[:, 4], strict=True))
    path.write_text("time,input,output\n" + body + "\n")
    return path


def pihyst_cli(*args: str) -> str:
    """Run ``pihyst ARGS`` in this process (:func:`pihyst.cli.main`, the command line's own entry
    point, on this checkout's code); its stdout (it must succeed). For a test about what a command
    prints or computes, not about its process: starting Python with NumPy and SciPy costs seconds
    of CPU time. A command that runs beside the browser is :func:`pihyst_cli_start`."""
    import contextlib
    import io

    from pihyst.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    assert code == 0, f"pihyst {' '.join(args)}: exit {code}: {err.getvalue()}"
    return out.getvalue()


class CliRun:
    """A ``pihyst`` command running beside the test (:func:`pihyst_cli_start`)."""

    def __init__(self, args: tuple[str, ...]):
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        self.args = args
        self.proc = subprocess.Popen([sys.executable, "-m", "pihyst.cli", *args], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, env=env, cwd=REPO)

    def result(self, timeout: float = 600.0) -> str:
        """Its stdout, once it has finished (it must succeed)."""
        out, err = self.proc.communicate(timeout=timeout)
        assert self.proc.returncode == 0, f"pihyst {' '.join(self.args)}: {err}"
        return out


def pihyst_cli_start(*args: str) -> CliRun:
    """Start ``python -m pihyst.cli ARGS`` on this checkout's code and return at once: the
    command runs (on the other core) while the browser does its part; ``.result()`` is its
    stdout."""
    return CliRun(args)


def resampled_session(doc: dict, n: int) -> dict:
    """A copy of a session document with its record linearly resampled to ``n`` samples (the same
    duration, a shorter sample period): the 14,000-sample case of the speed tests and benchmarks."""
    import copy

    doc = copy.deepcopy(doc)
    d = doc["data"]
    x, z = np.asarray(d["x"], float), np.asarray(d["z"], float)
    old, new = np.arange(x.size), np.linspace(0.0, x.size - 1.0, n)
    d["x"], d["z"] = np.interp(new, old, x), np.interp(new, old, z)
    d["dt"] = float(d["dt"]) * (x.size - 1) / (n - 1)
    return doc


def load_record(page, path: Path, samples: int, *, input_unit: str = "V", output_unit: str = "um") -> None:
    """Upload ``path`` in *Data and fit*, type the units (the headers name none, and none is
    assumed), press *Use these columns* and wait until the record of ``samples`` samples is loaded."""
    open_folder(page, "Data and fit")
    upload(page, "Upload CSV / whitespace table", path)
    page.get_by_text("Check the columns and units").wait_for(timeout=20_000)
    fill(page, "Input unit", input_unit)
    settle_input(page)
    fill(page, "Output unit", output_unit)
    settle_input(page)
    click(page, "Use these columns")
    page.get_by_text(f"{samples} samples").first.wait_for()

