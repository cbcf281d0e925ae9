"""CI: build the wheel, install it non-editable in fresh venvs, and use it as a user would.

First the core install (``pip install pihyst``, no extra) in its own venv: viser and Plotly are
not installed and cannot be imported, ``pihyst data list`` and a default ``pihyst fit`` on a
packaged record work, and a saved experiment says how to install Plotly for its figure. Then the
workbench install (``pip install "pihyst[workbench]"``): no top-level ``app`` package lands in
site-packages; ``pihyst.files.datasets`` lists the real records; ``pihyst data list`` and a
default ``pihyst fit`` work; ``pihyst-workbench`` serves the default session with its logo and
data buttons (checked in Chromium). The size of each venv's site-packages is printed. Everything
is written to a temporary folder; the checkout is left untouched.

Run from the repository root: ``python .ci/wheel_check.py``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from tests.e2e.serving import CHROMIUM_ARGS, NotStarted, start_workbench, stop_workbench  # noqa: E402


def run(*cmd, cwd=None, **kw) -> str:
    print("+", " ".join(str(c) for c in cmd), flush=True)
    out = subprocess.run([str(c) for c in cmd], cwd=cwd, check=True, capture_output=True, text=True, **kw)
    return out.stdout


def check(cond: bool, what: str) -> None:
    if not cond:
        sys.exit(f"wheel check FAILED: {what}")
    print(f"ok: {what}", flush=True)


def serve_and_look(venv: Path, work: Path) -> None:
    from playwright.sync_api import sync_playwright

    try:
        proc, url, _log = start_workbench(work / "sessions", command=[venv / "bin" / "pihyst-workbench"],
                                          cwd=work, timeout_s=120)
    except NotStarted as e:
        sys.exit(f"wheel check FAILED: pihyst-workbench did not start: {e}")
    check(True, "pihyst-workbench starts and prints its URL")
    try:
        with sync_playwright() as p:
            b = p.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS)
            page = b.new_page(viewport={"width": 1600, "height": 1000})
            errors = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(url)
            page.get_by_text("Save session").wait_for(timeout=120_000)
            page.wait_for_function(
                "() => Array.from(document.querySelectorAll('.js-plotly-plot')).some("
                "d => d._fullData && d._fullData.length > 0 && (d.layout.title.text || '')"
                ".startsWith('Hysteresis loop'))", timeout=120_000)
            check(True, "the default session's loop is drawn")
            check(page.locator("img[alt='pihyst workbench']").count() > 0, "the logo is shown")
            page.get_by_text("Data and fit", exact=True).first.click()
            for label in ("Load NTU P-885 (200 Hz)", "Load SmartHysteresis 150 V, 1 Hz"):
                button = page.get_by_role("button", name=label)
                button.first.wait_for(timeout=60_000)
                check(button.count() > 0, f"data button {label!r}")
            check(not errors, f"no page errors ({errors})")
            b.close()
    finally:
        stop_workbench(proc, 20)
    check(not (work / "sessions").exists() or all(
        p.suffix == ".json" for p in (work / "sessions").rglob("*") if p.is_file()), "sessions folder sane")


def venv_with(tmp: Path, name: str, requirement: str) -> tuple[Path, Path]:
    """A fresh venv ``tmp/name`` with ``requirement`` installed; returns (venv, site-packages)."""
    venv = tmp / name
    run(sys.executable, "-m", "venv", venv)
    py = venv / "bin" / "python"
    run(py, "-m", "pip", "install", "-q", requirement)
    site = Path(run(py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])").strip())
    return venv, site


def size_mb(folder: Path) -> float:
    """Bytes of the files under ``folder`` (as ``du``: links not followed), in MB."""
    return sum(p.lstat().st_size for p in folder.rglob("*") if p.is_file() and not p.is_symlink()) / 1e6


def fits_a_record(venv: Path, work: Path) -> None:
    listing = run(venv / "bin" / "pihyst", "data", "list", cwd=work)
    check("ntu-p885" in listing, "`pihyst data list` names the records")
    report = run(venv / "bin" / "pihyst", "fit", "--dataset", "ntu-p885", "--train-seconds", "20",
                 "--json", cwd=work)
    doc = json.loads(report)
    check(doc["holdout_rmse_pct"] is not None, f"`pihyst fit --dataset ntu-p885`: hold-out "
          f"{doc['holdout_rmse_pct']:.3f} % of range")


# A short experiment saved as `pihyst experiment -o` saves it (the CLI's experiments take minutes).
SAVE_WITHOUT_PLOTLY = """
import sys
from pihyst.experiments import Sine, get_experiment, run_experiment
from pihyst.experiments._figures import PLOTLY_HINT, plotly_available
spec = get_experiment("table1").replace(signals=(Sine(10.0),), controllers=("no-model",),
                                        protocols=("steady",), repeats=1, duration_s=0.5, lead_in_s=0.2)
out = run_experiment(spec).save(sys.argv[1])
print(sorted(p.name for p in out.iterdir()), plotly_available(), PLOTLY_HINT)
"""


def core_only(wheel: Path, tmp: Path) -> float:
    """The core install: library and CLI without viser and Plotly; returns its size in MB."""
    venv, site = venv_with(tmp, "venv-core", str(wheel))
    py = venv / "bin" / "python"
    work = tmp / "work-core"
    work.mkdir()
    for module in ("viser", "plotly"):
        p = subprocess.run([py, "-c", f"import {module}"], cwd=work, capture_output=True, text=True)
        check(p.returncode != 0 and "ModuleNotFoundError" in p.stderr,
              f"core install: `import {module}` fails (not a core dependency)")
    fits_a_record(venv, work)
    saved = run(py, "-c", SAVE_WITHOUT_PLOTLY, work / "res", cwd=work)
    check("figure.json" not in saved and "False" in saved and 'pihyst[workbench]' in saved,
          f"core install: a saved experiment has no figure and names the extra ({saved.strip()})")
    return size_mb(site)


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="pihyst-wheel-") as tmp:
        tmp = Path(tmp)
        run(sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", ".", "-w", tmp / "dist", cwd=REPO)
        wheels = list((tmp / "dist").glob("pihyst-*.whl"))
        check(len(wheels) == 1, f"one wheel built ({wheels})")
        core_mb = core_only(wheels[0], tmp)
        venv, site = venv_with(tmp, "venv", f"{wheels[0]}[workbench]")
        py = venv / "bin" / "python"
        work = tmp / "work"
        work.mkdir()
        check(not (site / "app").exists(), "no top-level `app` package in site-packages")
        check((site / "pihyst_workbench").is_dir(), "the workbench installs as pihyst_workbench")
        script = "import json; from pihyst.files import datasets as d; print(json.dumps(d.names()))"
        names = json.loads(run(py, "-c", script, cwd=work))
        check(set(names) >= {"ntu-p885", "smarthysteresis-150v-1hz"}, f"datasets.names() = {names}")
        fits_a_record(venv, work)
        serve_and_look(venv, work)
        check(sorted(p.name for p in work.iterdir()) in (["sessions"], []),
              f"nothing but the sessions folder written to the working directory ({list(work.iterdir())})")
        print(f"site-packages of a fresh venv: pihyst {core_mb:.0f} MB, pihyst[workbench] "
              f"{size_mb(site):.0f} MB", flush=True)


if __name__ == "__main__":
    main()
