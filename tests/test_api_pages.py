"""The API reference covers the public packages: a page per package, every note in the index,
and a docstring on every public class and function (autodoc leaves out members without one).

The Sphinx build itself runs in CI (``.ci/run``, warnings as errors); these checks are what that
build does not catch: a package without a page, a public name that silently does not render.
"""

from __future__ import annotations

import importlib
import inspect
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def _public_packages() -> list[str]:
    found = []
    for init in sorted((ROOT / "pihyst").rglob("__init__.py")):
        parts = init.parent.relative_to(ROOT).parts
        if not any(p.startswith("_") for p in parts[1:]):
            found.append(".".join(parts))
    return found


def _automodules() -> set[str]:
    names: set[str] = set()
    for page in (DOCS / "api").glob("*.rst"):
        names.update(re.findall(r"^\.\. automodule:: (\S+)\s*$", page.read_text(), flags=re.M))
    return names


def test_every_public_package_has_an_api_page():
    missing = [p for p in _public_packages() if p not in _automodules()]
    assert not missing, f"no docs/api page runs automodule on {missing}"


def test_every_note_and_api_page_is_in_the_index():
    index = (DOCS / "index.md").read_text()
    listed = set(re.findall(r"^([\w/-]+)\s*$", index, flags=re.M))
    pages = {p.stem for p in DOCS.glob("*.md") if p.stem != "index"}
    pages |= {f"api/{p.stem}" for p in (DOCS / "api").glob("*.rst")}
    assert not pages - listed, f"pages left out of docs/index.md's toctrees: {sorted(pages - listed)}"


@pytest.mark.parametrize("package", [p for p in _public_packages() if p != "pihyst"])
def test_public_classes_and_functions_have_docstrings(package):
    mod = importlib.import_module(package)
    bare = [name for name in getattr(mod, "__all__", ())
            if (inspect.isclass(obj := getattr(mod, name)) or inspect.isfunction(obj))
            and not (obj.__doc__ or "").strip()]
    assert not bare, f"{package}: {bare} have no docstring, so the API reference leaves them out"
