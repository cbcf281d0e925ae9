"""The marker scheme of the suite (tests/conftest.py, docs/testing.md): every ``slow`` entry names
a test that exists, and the browser tests are all ``e2e``."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from .conftest import SLOW

TESTS = Path(__file__).resolve().parent


def _functions(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    return {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}


@pytest.mark.parametrize("entry", sorted(SLOW))
def test_every_slow_entry_names_a_test_that_exists(entry):
    file, function = entry.split("::")
    assert function.startswith("test_") and SLOW[entry]
    assert (TESTS / file).is_file(), f"{file} is gone: drop {entry} from SLOW"
    assert function in _functions(TESTS / file), f"{entry} is gone: drop it from SLOW"


def test_the_browser_tests_and_the_slow_entries_are_marked(request):
    items = request.session.items
    e2e = [i for i in items if "e2e" in Path(str(i.path)).parts]
    assert all(i.get_closest_marker("e2e") for i in e2e)
    slow = [i for i in items if Path(str(i.path)).parent == TESTS
            and f"{Path(str(i.path)).name}::{i.originalname}" in SLOW]
    assert all(i.get_closest_marker("slow") for i in slow)
