"""The lean core install: the library and the command line without viser and Plotly.

``pip install pihyst`` installs neither (they come with ``pihyst[workbench]``), so no module
of pihyst may import them when it is imported, and a path that draws a figure says how to
install Plotly instead of failing with a traceback. ``.ci/wheel_check.py`` checks the same on a
real core-only install in a fresh venv.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

from pihyst.cli import _commands as cli
from pihyst.errors import PihystError
from pihyst.experiments import Sine, get_experiment, run_experiment
from pihyst.experiments import _figures as figures

PUBLIC = (
    "pihyst",
    "pihyst.model",
    "pihyst.identification",
    "pihyst.rate",
    "pihyst.ill_conditioned",
    "pihyst.actuator",
    "pihyst.experiments",
    "pihyst.files",
    "pihyst.files.modelfile",
    "pihyst.files.export",
    "pihyst.cli",
)


def test_no_public_package_imports_viser_or_plotly():
    # A finder placed first refuses viser and plotly, as on a core-only install, and records
    # every attempt: importing every public package must make none.
    code = textwrap.dedent(
        f"""
        import importlib, json, sys

        tried = []

        class Refuse:
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in ("viser", "plotly"):
                    tried.append(name)
                    raise ImportError(f"{{name}} refused by the test")
                return None

        sys.meta_path.insert(0, Refuse())
        for name in {list(PUBLIC)!r}:
            importlib.import_module(name)
        loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("viser", "plotly"))
        print(json.dumps({{"tried": tried, "loaded": loaded}}))
        """
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout.strip().splitlines()[-1]) == {"tried": [], "loaded": []}


@pytest.fixture(scope="module")
def tiny_result():
    spec = get_experiment("table1").replace(
        signals=(Sine(10.0),), controllers=("no-model",), protocols=("steady",), repeats=1,
        duration_s=0.5, lead_in_s=0.2,
    )
    return run_experiment(spec)


@pytest.fixture
def no_plotly(monkeypatch):
    # None in sys.modules makes `import plotly...` raise ImportError, as when it is not installed.
    for name in [m for m in sys.modules if m.split(".")[0] == "plotly"] + ["plotly", "plotly.graph_objects"]:
        monkeypatch.setitem(sys.modules, name, None)


def test_figure_without_plotly_says_how_to_install_it(tiny_result, no_plotly):
    assert not figures.plotly_available()
    with pytest.raises(PihystError, match=r'pip install "pihyst\[workbench\]"'):
        tiny_result.figure()


def test_save_without_plotly_writes_everything_but_the_figure(tiny_result, no_plotly, tmp_path):
    out = tiny_result.save(tmp_path / "res")
    assert sorted(p.name for p in out.iterdir()) == ["info.json", "runs.csv", "spec.json", "table.csv",
                                                     "table.json"]


def test_save_with_plotly_writes_the_figure(tiny_result, tmp_path):
    pytest.importorskip("plotly")
    assert figures.plotly_available()
    out = tiny_result.save(tmp_path / "res")
    assert json.loads((out / "figure.json").read_text())["data"]


def test_cli_experiment_without_plotly_saves_and_says_the_figure_is_missing(
    tiny_result, no_plotly, tmp_path, monkeypatch, capsys
):
    monkeypatch.setattr("pihyst.experiments._chapter.get_experiment",
                        lambda name, seed=None, repeats=None: tiny_result.spec)
    assert cli.main(["experiment", "table1", "--no-progress", "-o", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert 'figure.json not written: Plotly is not installed; install it with: python -m pip install ' \
           '"pihyst[workbench]"' in err
    assert (tmp_path / "out" / "table.csv").is_file()
    assert not (tmp_path / "out" / "figure.json").exists()
