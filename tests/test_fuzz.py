"""Fuzzing the readers: mutated model files and session documents either load or raise the
library's own error (ModelFileError / SessionError, both PihystError), never another
exception and never a hang (a deadline per example). A session that loads also draws every
view of the tab without an unexpected exception.

The generated documents are bounded by construction: at most :data:`MAX_DOC_DEPTH` levels of
nesting (past the readers' limit of 64, far short of the depth at which hypothesis's own
pretty-printer recursed out: a 600-deep document once did, and the run then took 19 minutes)
and at most :data:`MAX_DOC_CHARS` characters of JSON. Hypothesis prints a drawn document as
its base and mutation steps (:class:`Mutated`), never the document itself, so a failing
example is short to print and replayable. ``test_the_mutations_cannot_pass_their_limits``
drives every mutation at its worst at every path of every base document.
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pihyst
from app import session, views
from app.errors import SessionError
from pihyst.errors import PihystError
from pihyst.files import modelfile
from pihyst.files._safe_read import nesting_depth

REPO = Path(__file__).resolve().parents[1]
SESSIONS = {p.stem: json.loads(p.read_text()) for p in sorted((REPO / "sessions").glob("*.json"))}
MODELS = {
    "modified": modelfile.model_to_dict(pihyst.ModifiedPI(r=[0, 1, 2], w=[1.0, 0.5, 0.25],
                                                          d=[0.0, 1.0], ws=[1.0, 0.2])),
    "inverse": modelfile.model_to_dict(pihyst.ModifiedPI(r=[0, 1, 2], w=[1.0, 0.5, 0.25]).inverse()),
    "rate": SESSIONS["micron-10hz"]["rate_model"],
}

WEIRD = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6), st.just(10**299), st.just(-10**299),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([1e-300, 1e300, 1e308, -0.0, 5e-324]),
    # builds, not just: a mutable value drawn twice must be two objects, or a later mutation
    # can put a list inside itself (a circular document: json.dumps raises ValueError)
    st.text(max_size=8), st.builds(list), st.builds(dict), st.lists(st.integers(-3, 3), max_size=4),
    st.builds(lambda: [[1.0]]), st.builds(lambda: {"a": [1, 2]}), st.just("abc"),
)


MAX_PATH_DEPTH = 8  # mutations below that add nothing: the readers refuse deep nesting as a whole
MAX_DOC_DEPTH = 90  # past the readers' limit of 64; hypothesis's pretty-printer failed at 600
MAX_STEPS = 3  # mutations per document
NEST_COUNTS = (2, 50, 70)  # nestings drawn by "nest" (clamped to MAX_DOC_DEPTH)
GROW_COUNTS = (0, 1, 61, 5000)  # list lengths drawn by "grow" (clamped to GROW_CHARS)
GROW_CHARS = 1_600_000  # JSON characters one "grow" may add: 5000 copies of 10**299 fit
STEP_CHARS = GROW_CHARS + 1_000  # what any one step may add ("extra": a key and a WEIRD value)


def _text(doc) -> str:
    return json.dumps(doc, allow_nan=True)


#: The longest a drawn document can be: its base, and MAX_STEPS steps of at most STEP_CHARS.
MAX_DOC_CHARS = max(len(_text(d)) for d in (*MODELS.values(), *SESSIONS.values())) + MAX_STEPS * STEP_CHARS


def _paths(doc, prefix=()):
    """Every (path, value) in a document down to MAX_PATH_DEPTH, lists cut to their first three
    entries (iterative, in document order, so the draws do not depend on the stack)."""
    stack = [(prefix, doc)]
    while stack:
        path, node = stack.pop()
        yield path, node
        if len(path) >= MAX_PATH_DEPTH:
            continue
        if isinstance(node, dict):
            children = [((*path, k), v) for k, v in node.items()]
        elif isinstance(node, list):
            children = [((*path, i), v) for i, v in enumerate(node[:3])]
        else:
            children = []
        stack.extend(reversed(children))


def _set(doc, path, value):
    node = doc
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value


def _delete(doc, path):
    node = doc
    for p in path[:-1]:
        node = node[p]
    del node[path[-1]]


def _nest_count(path, count: int) -> int:
    """``count`` nestings clamped so that the document stays within MAX_DOC_DEPTH: the node at
    ``path`` has ``len(path)`` containers above it, and ``count`` nestings of ``[]`` are
    ``count + 1`` levels deep."""
    return max(0, min(count, MAX_DOC_DEPTH - len(path) - 1))


def _grow_count(value, count: int) -> int:
    """``count`` copies of ``value`` clamped so that the list adds at most GROW_CHARS."""
    return min(count, GROW_CHARS // (len(_text(value)) + 2))


def _apply(doc, path, action: str, value=None, key: str = "", count: int = 0) -> None:
    """One mutation of ``doc`` in place at ``path`` (a path from :func:`_paths`, not the root).

    Every action keeps the document within MAX_DOC_DEPTH (a WEIRD value is at most two levels
    deep, and paths stop at MAX_PATH_DEPTH) and adds at most STEP_CHARS characters.
    """
    if action == "replace":
        _set(doc, path, value)
    elif action == "delete":
        _delete(doc, path)
    elif action == "extra":
        node = doc
        for p in path[:-1]:
            node = node[p]
        if isinstance(node, dict):
            node[key] = value
    elif action == "nest":
        nested: list = []
        # Past the readers' limit of 64. Deeper documents are test_hostile_json_text's, as text.
        for _ in range(_nest_count(path, count)):
            nested = [nested]
        _set(doc, path, nested)
    elif action == "grow":  # a long list of one value
        _set(doc, path, [copy.deepcopy(value) for _ in range(_grow_count(value, count))])
    else:
        raise ValueError(f"unknown mutation {action!r}")


def _short(value, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + f"... ({len(text)} characters)"


class Mutated:
    """A drawn document (``value``) with the base and the steps that made it.

    Hypothesis prints this, not the document, when it reports an example: the steps, with long
    values cut, are short to print whatever the document holds, and replay it exactly.
    """

    def __init__(self, base: str, steps: list, value):
        self.base, self.steps, self.value = base, steps, value

    def __repr__(self) -> str:
        steps = ", ".join(f"({p!r}, {a!r}, {_short(v)}, {k!r}, {c})" for p, a, v, k, c in self.steps)
        return f"Mutated(base={self.base!r}, steps=[{steps}])"

    def _repr_pretty_(self, printer, cycle) -> None:  # hypothesis's pretty-printer protocol
        printer.text(repr(self))


@st.composite
def mutated(draw, bases: dict):
    base = draw(st.sampled_from(sorted(bases)))
    doc = copy.deepcopy(bases[base])
    steps = []
    for _ in range(draw(st.integers(1, MAX_STEPS))):
        paths = [p for p, _ in _paths(doc) if p]
        if not paths:
            break
        # An index with fixed bounds, not sampled_from(paths): the number of paths depends on
        # earlier draws, and hypothesis wants every draw's constraints to replay identically.
        path = paths[draw(st.integers(0, 2**16)) % len(paths)]
        action = draw(st.sampled_from(["replace", "replace", "delete", "extra", "nest", "grow"]))
        value, key, count = None, "", 0
        if action in ("replace", "extra", "grow"):
            value = draw(WEIRD)
        if action == "extra":
            key = draw(st.text(min_size=1, max_size=6))
        if action == "nest":
            count = draw(st.sampled_from(NEST_COUNTS))
        if action == "grow":
            count = draw(st.sampled_from(GROW_COUNTS))
        _apply(doc, path, action, value, key, count)
        steps.append((path, action, value, key, count))
    return Mutated(base, steps, doc)


#: 100 examples: the derandomised draws run the same lines of the model-file readers as 300 did
#: (176 lines of pihyst/files/modelfile and _safe_read, traced with sys.settrace; 60 missed 9),
#: in a seventh of the time. The session fuzzing below keeps 300: fewer missed reader lines.
FUZZ = settings(max_examples=100, deadline=2000, suppress_health_check=[HealthCheck.too_slow],
                derandomize=True)


@FUZZ
@given(mutated(MODELS))
def test_mutated_model_files_load_or_raise_model_file_errors(doc):
    text = _text(doc.value)
    try:
        model = modelfile.loads(text)
    except pihyst.ModelFileError:
        return
    out = modelfile.loads(modelfile.dumps(model))  # what loads, saves and loads again
    assert type(out) is type(model)


@settings(max_examples=60, deadline=3000, derandomize=True)
@given(st.sampled_from(["[" * 100000, '{"a":' * 3000 + "1" + "}" * 3000, "9" * 5000,
                        '{"format": "pihyst-model", "version": ' + "1" * 4400 + "}", "\x00", "[1e999]"]),
       st.sampled_from(["model", "session"]))
def test_hostile_json_text(text, target):
    try:
        if target == "model":
            modelfile.loads(text)
        else:
            session.loads(text)
    except PihystError:
        return
    raise AssertionError("hostile text was accepted")


def _draw_all_views(doc):
    """Every view the tab draws from a loaded session: PihystError is a message, others a bug."""
    arrays = {}
    if doc.get("data"):
        arrays = {"x": np.asarray(doc["data"]["x"]), "z": np.asarray(doc["data"]["z"])}
    data = None if not doc.get("data") else {k: v for k, v in doc["data"].items() if k not in "xz"}
    from app.state import tracking_of

    snap = views.Snapshot(model=modelfile.model_from_dict(doc["model"]), excitation=doc["excitation"],
                          actuator=doc["actuator"], mapping_c=doc["mapping_c"], data=data,
                          fit=doc.get("fit"), arrays=arrays, rate_fit=doc.get("rate_fit"),
                          tracking=tracking_of(doc))
    for view in (views.loop_view, views.loading_view, views.inverse_view, views.rate_view,
                 views.tracking_view):
        try:
            view(snap)
        except PihystError:
            pass


SESSION_BASES = {k: v for k, v in SESSIONS.items()}


@pytest.fixture(scope="module")
def views_compiled():
    """The views drawn once before the timed examples: a cold numba cache compiles their kernels
    on the first draw (seconds), which is not the example's time."""
    _draw_all_views(session.loads(_text(SESSIONS["micron-10hz"])))


@settings(max_examples=300, deadline=5000, suppress_health_check=[HealthCheck.too_slow,
                                                                   HealthCheck.data_too_large],
          derandomize=True)
@given(mutated(SESSION_BASES))
def test_mutated_sessions_load_or_raise_session_errors(views_compiled, doc):
    try:
        out = session.loads(_text(doc.value))
    except SessionError:
        return
    # a session that loads is usable: it saves and loads back, and the views draw
    back = session.loads(session.dumps(out))
    assert back["excitation"] == out["excitation"]
    _draw_all_views(out)


def test_the_reported_sessions_are_refused_with_the_field_named():
    base = SESSIONS["micron-10hz"]
    cases = [
        (("structure", "mode"), "fast", "structure.mode must be one of"),
        (("model", "play", "r"), ["a", 1.0], r'model: "play.r"\[0\] must be a number'),
        (("model",), {}, "model.kind"),
        (("excitation", "frequency_hz"), 1e-300, "excitation.frequency_hz must be between 0.001 and 1000"),
        (("structure", "n_play"), 10**9, "structure.n_play must be an integer between 1 and 20"),
        (("excitation", "cycles"), 10**6, "excitation.cycles must be an integer between 1 and 10"),
        (("actuator", "load_kg"), 1e300, "actuator.load_kg must be between 0 and 1"),
        (("experiments",), [{"table": []}], "experiments\\[0\\].name must be text"),
        (("experiments",), "table", "experiments must be a list"),
        (("data", "lag"), "abc", "data.lag must be an integer"),
        (("data", "lag"), -1, "data.lag must be an integer between 0 and"),
        (("rate_fit",), "fit", "rate_fit must be a JSON object"),
        (("rate_fit",), {"n_play": 10}, "rate_fit.rates"),
        (("excitation", "amplitude"), 1e308, "excitation.amplitude must be between"),
        (("mapping_c",), 10**299, "mapping_c must be between"),
    ]
    for path, value, message in cases:
        doc = copy.deepcopy(base)
        _set(doc, path, value)
        with pytest.raises(SessionError, match=message):
            session.loads(_text(doc))


def test_every_example_session_draws():
    for doc in SESSIONS.values():
        out = session.loads(_text(doc))
        _draw_all_views(out)
        assert math.isfinite(out["excitation"]["amplitude"])


@settings(max_examples=100, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(mutated({**MODELS, **SESSION_BASES}))
def test_mutated_documents_stay_printable(doc):
    """A failing example must be printable: hypothesis's pretty-printer recursed out on a
    600-deep document (and the run then took 19 minutes). Drawn documents stay within their
    limits, their document prints too, and what hypothesis prints is the short step list."""
    from hypothesis.vendor.pretty import pretty

    text = _text(doc.value)
    assert nesting_depth(text) <= MAX_DOC_DEPTH
    assert len(text) <= MAX_DOC_CHARS
    pretty(doc.value)
    shown = pretty(doc)
    assert shown.startswith(f"Mutated(base={doc.base!r}") and len(shown) < 2_000


def _replay(doc: Mutated, bases: dict):
    """The document rebuilt from its printed base and steps."""
    out = copy.deepcopy(bases[doc.base])
    for path, action, value, key, count in doc.steps:
        _apply(out, path, action, value, key, count)
    return out


@settings(max_examples=30, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(mutated(MODELS))
def test_a_printed_example_replays_to_the_same_document(doc):
    assert _replay(doc, MODELS) == doc.value


def _depth(value) -> int:
    """Nesting depth of a Python value as JSON counts it (iterative)."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        node, level = stack.pop()
        if isinstance(node, (list, dict)):
            deepest = max(deepest, level)
            stack.extend((v, level + 1) for v in (node.values() if isinstance(node, dict) else node))
    return deepest


#: The deepest and the longest values WEIRD can draw (its draws are at most two levels deep and
#: their JSON at most 302 characters: 10**299, or eight escaped characters).
WORST_VALUES = ([[1.0]], {"a": [1, 2]}, 10**299, "\ud800" * 8)


def test_weird_values_stay_within_what_the_bounds_assume():
    assert max(_depth(v) for v in WORST_VALUES) == 2
    assert max(len(_text(v)) for v in WORST_VALUES) <= 302


@settings(max_examples=200, deadline=None, derandomize=True)
@given(WEIRD)
def test_weird_draws_are_at_most_as_deep_and_long_as_the_worst_values(value):
    assert _depth(value) <= 2
    assert len(_text(value)) <= 302


def _worst_steps(doc):
    """Every mutation at its worst at every path: the deepest nesting (asked far past the
    clamp), the deepest value in every place, and a list of each worst value (one entry: a list
    of n >= 1 copies is as deep as one; the length of the longest is checked on its own)."""
    for path in [p for p, _ in _paths(doc) if p]:
        yield path, "nest", None, "", 10**6
        for value in WORST_VALUES:
            yield path, "grow", value, "", 1
            yield path, "replace", value, "", 0
            yield path, "extra", value, "k" * 6, 0


def _on_path(doc, path):
    """A shallow copy of ``doc`` with fresh containers along ``path`` (a step changes only those:
    the node at ``path`` and its parent), sharing every other subtree with ``doc``."""
    out = copy.copy(doc)
    node = out
    for p in path[:-1]:
        node[p] = copy.copy(node[p])
        node = node[p]
    return out, node


def _changed(parent, path, step) -> tuple[int, int]:
    """(deepest level, characters added) of what a step put under ``parent``: the node at the
    path (or the new key, for "extra"), which has ``len(path)`` containers above it."""
    _, action, _, key, _ = step
    if action == "extra":
        if not isinstance(parent, dict):
            return 0, 0
        new = _text({key: parent[key]})  # '{"k": v}': the entry plus its ', ' separator, near enough
        return len(path) - 1 + nesting_depth(new), len(new)
    if action == "delete":
        return 0, 0
    new = _text(parent[path[-1]])
    return len(path) + nesting_depth(new), len(new)


def test_the_mutations_cannot_pass_their_limits():
    """Each base, mutated MAX_STEPS times, each time by every worst step at every path, going on
    from the deepest result: no step leaves a node deeper than MAX_DOC_DEPTH or adds more than
    STEP_CHARS characters, and no document is deeper than MAX_DOC_DEPTH or longer than
    MAX_DOC_CHARS. A step changes only the node at its path (its parent and the containers above
    are copied fresh by ``_on_path``), so each step is measured there.
    """
    bases = {**MODELS, **SESSION_BASES}
    for name in sorted(bases):
        doc = bases[name]
        assert _depth(doc) <= MAX_DOC_DEPTH - MAX_PATH_DEPTH
        for _ in range(MAX_STEPS):
            deepest = None
            for step in _worst_steps(doc):
                trial, parent = _on_path(doc, step[0])
                _apply(trial, *step)
                depth, added = _changed(parent, step[0], step)
                assert depth <= MAX_DOC_DEPTH, (name, step[:2], depth)
                assert added <= STEP_CHARS, (name, step[:2], added)
                if deepest is None or depth > deepest[0]:
                    deepest = (depth, trial)
            doc = deepest[1]
            text = _text(doc)
            assert nesting_depth(text) <= MAX_DOC_DEPTH and len(text) <= MAX_DOC_CHARS
        # the longest list the strategy draws, of each worst value, at the first path
        path = next(p for p, _ in _paths(doc) if p)
        for value in WORST_VALUES:
            step = (path, "grow", value, "", max(GROW_COUNTS))
            trial, parent = _on_path(doc, path)
            _apply(trial, *step)
            assert _changed(parent, path, step)[1] <= STEP_CHARS


def test_a_grow_asked_for_more_is_clamped_to_its_characters():
    for value in WORST_VALUES:
        n = _grow_count(value, 10**9)
        assert n * (len(_text(value)) + 2) <= GROW_CHARS < (n + 1) * (len(_text(value)) + 2)
    assert _grow_count(10**299, max(GROW_COUNTS)) == max(GROW_COUNTS)  # the clamp keeps the drawn list


@pytest.mark.parametrize("read", ["model", "session", "parse_json"])
def test_the_json_readers_refuse_deep_nesting_in_one_line(read):
    """Every JSON reader of the library counts the nesting before parsing (iteratively): a deep
    document is one clear line, never a RecursionError."""
    from pihyst.files import parse_json

    text = "[" * 100000 + "]" * 100000
    readers = {"model": (modelfile.loads, pihyst.ModelFileError), "session": (session.loads, SessionError),
               "parse_json": (lambda t: parse_json(t, what="the table"), PihystError)}
    reader, error = readers[read]
    with pytest.raises(error, match=r"is nested 100000 levels deep; at most 64 are allowed$"):
        reader(text)
