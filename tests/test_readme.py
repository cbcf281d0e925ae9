"""The README's set-up commands and library snippet are what they claim to be."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def test_setup_commands_install_the_workbench_and_the_tests():
    blocks = re.findall(r"```bash\n(.*?)```", README, flags=re.S)
    assert blocks[0].strip() == 'python -m pip install -e ".[workbench]" && python -m app'
    assert blocks[1].strip() == 'python -m pip install -e ".[test]" && python -m pytest'


def test_library_snippet_runs_on_its_own_names(tmp_path):
    # Run in a fresh interpreter (only what the snippet imports), with old-path imports as errors.
    section = README[README.index("## Library") :]
    snippet = re.search(r"```python\n(.*?)```", section, flags=re.S).group(1)
    p = subprocess.run([sys.executable, "-W", "error::DeprecationWarning", "-c", snippet], cwd=tmp_path,
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "holdout" in p.stdout


def test_linked_notes_exist():
    for link in re.findall(r"\]\((docs/[^)#]+)", README):
        assert (ROOT / link).is_file(), link
