"""Workbench sessions: schema, versions, names that cannot escape the folder, atomic writes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import pihyst
from app import session
from app.session import SessionError, SessionStore

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((REPO / "sessions").glob("*.json"))


def test_example_sessions_are_valid_and_hold_loadable_models():
    names = {p.stem for p in EXAMPLES}
    assert {"default", "micron-10hz", "chapter-6-1-ill-conditioned", "ntu-p885-fit"} <= names
    for p in EXAMPLES:
        doc = session.loads(p.read_bytes())
        model = pihyst.modelfile.model_from_dict(doc["model"])
        assert model.n_play == doc["structure"]["n_play"]


def test_chapter_example_is_the_section_6_1_model():
    doc = session.loads((REPO / "sessions" / "chapter-6-1-ill-conditioned.json").read_bytes())
    m = pihyst.modelfile.model_from_dict(doc["model"])
    assert m.w.tolist() == [-0.2, 0.1, 0.2, 0.2, 0.2, 0.2]
    assert m.r.tolist() == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
    assert not m.is_well_conditioned


@pytest.fixture
def doc():
    return session.loads((REPO / "sessions" / "default.json").read_bytes())


def test_round_trip_through_store(tmp_path, doc):
    store = SessionStore(tmp_path)
    doc["excitation"]["amplitude"] = 3.25
    store.save("mine", doc)
    back = store.load("mine")
    assert back["name"] == "mine" and back["excitation"]["amplitude"] == 3.25
    assert back["model"] == doc["model"]
    assert "mine" in store.names()
    assert not list(tmp_path.glob(".*.tmp"))  # the temporary file was renamed


@pytest.mark.parametrize("name", ["../evil", "a/b", "..", "", ".hidden", "x" * 65, "a\\b",
                                  "/etc/passwd", "name with space", "ok..no"])
def test_names_cannot_escape_the_folder(tmp_path, doc, name):
    store = SessionStore(tmp_path / "s")
    with pytest.raises(SessionError, match="not allowed"):
        store.save(name, doc)
    with pytest.raises(SessionError, match="not allowed"):
        store.load(name)
    assert not (tmp_path / "evil.json").exists()


def test_future_version_is_refused_with_a_clear_message(doc):
    doc = session.stamp(doc)
    doc["version"] = session.VERSION + 1
    with pytest.raises(SessionError, match="newer workbench"):
        session.loads(json.dumps(doc))


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda d: d.update(format="something"), "not a workbench session"),
        (lambda d: d["excitation"].update(waveform="square"), "waveform"),
        (lambda d: d["excitation"].update(amplitude=-1.0), "amplitude"),
        (lambda d: d["structure"].update(n_play=0), "n_play"),
        (lambda d: d.update(mapping_c=0.0), "mapping_c"),
        (lambda d: d["actuator"].update(load_kg="heavy"), "load_kg"),
        (lambda d: d.update(data={"x": [1.0, 2.0, 3.0], "z": [1.0, 2.0], "dt": 1e-3}), "same length"),
        (lambda d: d.update(data={"x": [1.0, float("nan")], "z": [1.0, 2.0], "dt": 1e-3}),
         r"data.x\[1\]"),
        (lambda d: d.update(model=[1, 2]), "model"),
        (lambda d: d.update(live_tracking={"predictor": "psychic"}), "live_tracking.predictor"),
        (lambda d: d.update(live_tracking={"signal": "square"}), "live_tracking.signal"),
        (lambda d: d.update(live_tracking={"frequency_hz": 500.0}), "live_tracking.frequency_hz"),
        (lambda d: d.update(live_tracking={"wobble": 1}), "unknown field"),
        (lambda d: d.update(live_tracking=[1]), "live_tracking"),
    ],
)
def test_malformed_fields_are_named(doc, change, message):
    doc = session.stamp(doc)
    change(doc)
    with pytest.raises(SessionError, match=message):
        session.validate(doc)


def test_not_json_and_not_text():
    with pytest.raises(SessionError, match="not valid JSON"):
        session.loads(b"{nope")
    with pytest.raises(SessionError, match="not a text file"):
        session.loads(b"\xff\xfe\x00")


def test_a_failed_write_keeps_the_old_file(tmp_path, doc, monkeypatch):
    store = SessionStore(tmp_path)
    store.save("keep", doc)
    before = (tmp_path / "keep.json").read_text()

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(session.os, "replace", boom)
    with pytest.raises(OSError):
        store.save("keep", {**doc, "description": "new"})
    assert (tmp_path / "keep.json").read_text() == before
    assert not list(tmp_path.glob(".*.tmp"))


def test_examples_folder_is_read_only(tmp_path, doc):
    ex = tmp_path / "examples"
    SessionStore(ex).save("shipped", doc)
    store = SessionStore(tmp_path / "user", examples=ex)
    assert store.load("shipped")["name"] == "shipped"
    with pytest.raises(SessionError, match="read-only; save under another name"):
        store.save("shipped", {**doc, "description": "edited"})
    assert session.loads((ex / "shipped.json").read_bytes())["description"] != "edited"
    assert not (tmp_path / "user" / "shipped.json").exists()
    store.save("mine", {**doc, "description": "edited"})
    assert store.load("mine")["description"] == "edited"


def test_autosaves_are_per_tab_and_not_listed(tmp_path, doc):
    store = SessionStore(tmp_path / "user")
    a = store.autosave("work", "tab1", {**doc, "description": "one"})
    b = store.autosave("work", "tab2", {**doc, "description": "two"})
    assert a != b and a.parent == b.parent == store.autosave_folder
    assert session.loads(a.read_bytes())["description"] == "one"
    assert session.loads(b.read_bytes())["description"] == "two"
    assert "work" not in store.names()


def test_session_files_that_are_not_regular_files_are_refused(tmp_path):
    import os

    zero = tmp_path / "zero.json"
    zero.symlink_to("/dev/zero")
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    for p, message in ((zero, "character device"), (fifo, "named pipe"), (tmp_path, "a folder"),
                       (tmp_path / "none.json", "does not exist")):
        with pytest.raises(SessionError, match=message):
            session.read(p)
    store = SessionStore(tmp_path / "s")
    (store.folder / "dev.json").symlink_to("/dev/urandom")
    with pytest.raises(SessionError, match="character device"):
        store.load("dev")


def test_data_columns_are_stored_compactly_and_losslessly(doc):
    import numpy as np

    rng = np.random.default_rng(0)
    n = 20_000
    x = rng.normal(size=n) * 3.0
    doc["data"] = {"name": "r", "source": "upload", "dt": 1e-3, "skip": 0, "lag": 3,
                   "x": x.tolist(), "z": (0.5 * x).tolist()}
    text = session.dumps(doc)
    assert '"encoding": "base64-float64-le"' in text
    back = session.loads(text)
    assert np.array_equal(back["data"]["x"], x) and np.array_equal(back["data"]["z"], 0.5 * x)
    assert back["data"]["lag"] == 3


def test_what_an_upload_under_the_data_cap_produces_can_be_saved_and_loaded(doc):
    """The arithmetic of MAX_BYTES: a record of MAX_SAMPLES rows plus the largest example fits."""
    import numpy as np

    from pihyst.data import MAX_SAMPLES

    sizes = {}
    for n in (2_000, 22_000):
        x = np.linspace(-1.0, 1.0, n) * np.pi
        d = dict(doc, data={"name": "r", "dt": 1e-3, "x": x.tolist(), "z": x.tolist()})
        sizes[n] = len(session.dumps(d))
    per_sample = (sizes[22_000] - sizes[2_000]) / 20_000  # both columns
    assert per_sample <= 2 * (8 * 4 / 3) + 0.01
    largest = max(len(p.read_bytes()) for p in EXAMPLES)
    assert MAX_SAMPLES * per_sample + largest < session.MAX_BYTES


def test_dumps_refuses_what_loads_would_refuse(doc, monkeypatch):
    monkeypatch.setattr(session, "MAX_BYTES", 1_000)
    with pytest.raises(SessionError, match="limit of session files"):
        session.dumps(doc)


@pytest.mark.parametrize("path, value, message", [
    (("structure", "n_deadzone"), 11, "structure.n_deadzone must be an integer between 1 and 10"),
    (("actuator", "noise_um"), -0.1, "actuator.noise_um must be between 0 and 1"),
    (("excitation", "offset"), 1e300, "excitation.offset must be between"),
    (("model", "kind"), "inverse-modified-pi", "model.kind must be one of"),
    (("model", "play", "r"), list(range(61)), "model.play.r has 61 operators"),
    (("description",), 5, "description must be text"),
])
def test_schema_ranges(doc, path, value, message):
    node = doc
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value
    with pytest.raises(SessionError, match=message):
        session.validate(session.stamp(doc))


def test_live_tracking_settings_round_trip(doc):
    doc = session.stamp(doc)
    doc["live_tracking"] = {"signal": "triangle", "predictor": "first-order", "frequency_hz": 8.0,
                            "pp_um": 12.5, "duration_s": 1.0}
    back = session.loads(session.dumps(doc))
    assert back["live_tracking"] == doc["live_tracking"]
