"""Fuzzing the readers: mutated model files and session documents either load or raise the
library's own error (ModelFileError / SessionError, both PihystError), never another
exception and never a hang (a deadline per example). A session that loads also draws every
view of the tab without an unexpected exception."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pihyst
from app import session, views
from app.errors import SessionError
from pihyst.errors import PihystError
from pihyst.files import modelfile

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


@st.composite
def mutated(draw, bases: dict):
    doc = copy.deepcopy(bases[draw(st.sampled_from(sorted(bases)))])
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p, _ in _paths(doc) if p]
        if not paths:
            break
        # An index with fixed bounds, not sampled_from(paths): the number of paths depends on
        # earlier draws, and hypothesis wants every draw's constraints to replay identically.
        path = paths[draw(st.integers(0, 2**16)) % len(paths)]
        action = draw(st.sampled_from(["replace", "replace", "delete", "extra", "nest", "grow"]))
        if action == "replace":
            _set(doc, path, draw(WEIRD))
        elif action == "delete":
            _delete(doc, path)
        elif action == "extra":
            node = doc
            for p in path[:-1]:
                node = node[p]
            if isinstance(node, dict):
                node[draw(st.text(min_size=1, max_size=6))] = draw(WEIRD)
        elif action == "nest":
            nested = []
            # Past the readers' limit of 64, well short of the depth at which hypothesis's
            # pretty-printer recurses out when it reports a failing example (600 did). Deeper
            # documents are test_hostile_json_text's, as text.
            for _ in range(draw(st.sampled_from([2, 50, 70]))):
                nested = [nested]
            _set(doc, path, nested)
        else:  # a long list of one value
            value = draw(WEIRD)
            _set(doc, path, [copy.deepcopy(value) for _ in range(draw(st.sampled_from([0, 1, 61, 5000])))])
    return doc


def _text(doc) -> str:
    return json.dumps(doc, allow_nan=True)


FUZZ = settings(max_examples=300, deadline=2000, suppress_health_check=[HealthCheck.too_slow],
                derandomize=True)


@FUZZ
@given(mutated(MODELS))
def test_mutated_model_files_load_or_raise_model_file_errors(doc):
    text = _text(doc)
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


@settings(max_examples=300, deadline=5000, suppress_health_check=[HealthCheck.too_slow,
                                                                   HealthCheck.data_too_large],
          derandomize=True)
@given(mutated(SESSION_BASES))
def test_mutated_sessions_load_or_raise_session_errors(doc):
    try:
        out = session.loads(_text(doc))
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
    import pytest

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
    600-deep document (and the run then took 19 minutes)."""
    from hypothesis.vendor.pretty import pretty

    from pihyst.files._safe_read import nesting_depth

    assert nesting_depth(_text(doc)) <= 100
    pretty(doc)
