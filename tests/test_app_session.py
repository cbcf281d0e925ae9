"""Workbench sessions: schema, versions, names that cannot escape the folder, atomic writes."""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

import pihyst
from app import session
from app.session import SessionError, SessionStore

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((REPO / "sessions").glob("*.json"))


def test_session_error_is_the_workbenchs_own_and_still_a_pihyst_error():
    import pihyst.errors
    from app.errors import SessionError as AppSessionError

    assert SessionError is AppSessionError and issubclass(SessionError, pihyst.PihystError)
    assert not hasattr(pihyst.errors, "SessionError")  # pihyst has no sessions


def test_example_sessions_are_valid_and_hold_loadable_models():
    names = {p.stem for p in EXAMPLES}
    assert {"default", "micron-10hz", "chapter-6-1-ill-conditioned", "ntu-p885-fit"} <= names
    for p in EXAMPLES:
        doc = session.loads(p.read_bytes())
        model = pihyst.files.modelfile.model_from_dict(doc["model"])
        assert model.n_play == doc["structure"]["n_play"]


def test_chapter_example_is_the_section_6_1_model():
    doc = session.loads((REPO / "sessions" / "chapter-6-1-ill-conditioned.json").read_bytes())
    m = pihyst.files.modelfile.model_from_dict(doc["model"])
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
        (lambda d: d.update(live_tracking={"wobble": 1}), "unknown key `live_tracking.wobble`"),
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
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(session.os, "replace", boom)
    with pytest.raises(SessionError, match=f"sessions folder {tmp_path} is full .*nothing was saved"):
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
    """(Two tabs of one run.)"""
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

    from pihyst.files._tables import MAX_SAMPLES

    sizes = {}
    for n in (2_000, 22_000):
        x = np.linspace(-1.0, 1.0, n) * np.pi
        d = dict(doc, data={"name": "r", "dt": 1e-3, "x": x.tolist(), "z": x.tolist()})
        sizes[n] = len(session.dumps(d))
    per_sample = (sizes[22_000] - sizes[2_000]) / 20_000  # both columns
    assert per_sample <= 2 * (8 * 4 / 3) + 0.01
    largest = max(len(p.read_bytes()) for p in EXAMPLES)
    assert MAX_SAMPLES * per_sample + largest < session.MAX_BYTES


def _with_validation(doc, n=3000, m=2500):
    import numpy as np

    rng = np.random.default_rng(1)
    x, xv = rng.normal(size=n), rng.normal(size=m)
    doc["data"] = {"name": "r", "source": "upload", "input_column": "voltage [V]", "output_column": "x (um)",
                   "time_column": "time", "dt": 5e-3, "skip": 300, "lag": 0, "auto_skip": False,
                   "creep": "off", "input_unit": "V", "output_unit": "um", "x": x.tolist(),
                   "z": (2 * x).tolist()}
    doc["validation"] = {"name": "second.csv", "x": xv.tolist(), "z": (2 * xv + 0.1).tolist()}
    return doc, xv


def test_the_validation_record_and_the_data_choices_round_trip_losslessly(doc):
    import numpy as np

    from app.state import validation_of

    doc, xv = _with_validation(doc)
    text = session.dumps(doc)
    assert text.count('"encoding": "base64-float64-le"') == 4  # data and validation, compact
    back = session.loads(text)
    assert np.array_equal(back["validation"]["x"], xv)
    assert np.array_equal(back["validation"]["z"], 2 * xv + 0.1)
    assert back["validation"]["name"] == "second.csv"
    d = back["data"]
    assert (d["skip"], d["auto_skip"], d["creep"], d["input_unit"], d["time_column"]) == \
        (300, False, "off", "V", "time")
    rec = validation_of(back)
    assert rec.name == "second.csv" and rec.dt == 5e-3 and rec.n == xv.size
    assert np.array_equal(rec.z, 2 * xv + 0.1)
    assert validation_of(dict(back, validation=None)) is None


@pytest.mark.parametrize("change, message", [
    (lambda d: d.update(data=None), "the session has no data"),
    (lambda d: d["validation"].update(z=[1.0, 2.0]),
     "validation.x and validation.z must have the same length"),
    (lambda d: d["validation"].update(x=[1.0, float("nan")] * 1250), r"validation.x\[1\] must be a finite"),
    (lambda d: d["validation"].update(x=[1.0], z=[1.0]), "at least 2 samples"),
    (lambda d: d["validation"].update(t=[0.0]), "unknown key `validation.t`"),
    (lambda d: d.update(validation=[1, 2]), "validation must be a JSON object"),
    (lambda d: d["validation"].update(name=5), "validation.name must be text"),
    (lambda d: d["data"].update(auto_skip="yes"), "data.auto_skip must be true or false"),
    (lambda d: d["data"].update(creep="sometimes"), "data.creep must be one of auto, off"),
])
def test_a_malformed_validation_record_is_refused_by_its_path(doc, change, message):
    doc, _ = _with_validation(doc)
    change(doc)
    with pytest.raises(SessionError, match=message):
        session.validate(session.stamp(doc))


def test_the_validation_record_has_the_datas_sample_limit(doc, monkeypatch):
    from app import session_schema

    monkeypatch.setattr(session_schema, "MAX_SAMPLES", 2000)
    doc, _ = _with_validation(doc, n=1500, m=2500)
    with pytest.raises(SessionError, match=r"validation\.x holds 2500 numbers; at most 2000"):
        session.validate(session.stamp(doc))


def test_a_future_session_with_a_validation_record_is_refused_whole(doc):
    doc, _ = _with_validation(doc)
    doc = session.stamp(doc)
    doc["version"] = session.VERSION + 1
    with pytest.raises(SessionError, match="newer workbench; this one reads version 1: upgrade pihyst"):
        session.loads(json.dumps(doc))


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


# -- issue 17: concurrent saves, autosaves, restore, unusable folders, unknown keys ------------
def _chain_saves(store, tab: str, rounds: int, base: dict, ok: list, refused: list, barrier=None):
    """A tab that, each round, loads the shared session (as it is now) and saves it with its
    own marker appended to the description: a save that lands holds every marker saved before."""
    seen = store.versions()
    for r in range(rounds):
        if barrier is not None:
            barrier.wait()
        try:
            current = store.load("shared", seen=seen)
        except SessionError:  # not saved by anyone yet
            current = base
        marker = f"{tab}-{r}"
        try:
            store.save("shared", {**current, "description": f"{current['description']} {marker}"},
                       seen=seen)
        except session.SessionConflict as e:
            assert "was saved by another tab at" in str(e) and "save under another name" in str(e)
            refused.append(marker)
        else:
            ok.append(marker)


def _markers(doc) -> list[str]:
    return doc["description"].split()[1:]


def test_concurrent_saves_to_one_name_never_lose_a_reported_save(tmp_path, doc):
    """10 tabs x 10 rounds, all saving one name at the same moment: each save is either reported
    saved and kept (in order) in the file, or refused and reported; none is saved-but-lost."""
    store = SessionStore(tmp_path)
    base = {**doc, "description": "start"}
    ok, refused = [], []
    barrier = threading.Barrier(10)
    threads = [threading.Thread(target=_chain_saves, args=(store, f"t{i}", 10, base, ok, refused, barrier))
               for i in range(10)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    assert len(ok) + len(refused) == 100
    assert len(ok) >= 10 and refused  # every round one landed; the others were told
    assert _markers(store.load("shared")) == ok  # every reported save is in the file, in order


PROCESS_TAB = """
import json, sys
from app.session import SessionStore
sys.path.insert(0, sys.argv[3])
from tests.test_app_session import _chain_saves
store = SessionStore(sys.argv[1])
ok, refused = [], []
_chain_saves(store, sys.argv[2], 15, json.loads(open(sys.argv[4]).read()), ok, refused)
print(json.dumps(ok))
"""


def test_concurrent_saves_from_other_processes_are_detected_too(tmp_path, doc):
    """Three workbench processes on one folder: the OS lock keeps the check and the write together."""
    base = tmp_path / "base.json"
    base.write_text(session.dumps({**doc, "description": "start"}))
    folder = tmp_path / "s"
    SessionStore(folder)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    procs = [subprocess.Popen([sys.executable, "-c", PROCESS_TAB, str(folder), f"p{i}", str(REPO),
                               str(base)], stdout=subprocess.PIPE, env=env, cwd=REPO, text=True)
             for i in range(3)]
    landed = set()
    for p in procs:
        out, _ = p.communicate(timeout=300)
        assert p.returncode == 0
        landed |= set(json.loads(out))
    final = _markers(session.read(folder / "shared.json"))
    assert set(final) == landed and len(final) == len(landed)


def test_a_save_over_a_file_another_tab_saved_is_refused(tmp_path, doc):
    store = SessionStore(tmp_path)
    store.save("work", {**doc, "description": "v1"})
    a, b = store.versions(), store.versions()  # two tabs open now
    store.save("work", {**doc, "description": "from a"}, seen=a)
    with pytest.raises(session.SessionConflict, match=r"'work' was saved by another tab at \d\d:\d\d:\d\d"):
        store.save("work", {**doc, "description": "from b"}, seen=b)
    assert store.load("work")["description"] == "from a"
    store.load("work", seen=b)  # b loads it again: it knows this version now
    store.save("work", {**doc, "description": "from b"}, seen=b)
    assert store.load("work")["description"] == "from b"
    # a session created after a tab opened is not overwritten by that tab either
    c = store.versions()
    store.save("new", {**doc, "description": "first"}, seen=store.versions())
    with pytest.raises(session.SessionConflict):
        store.save("new", {**doc, "description": "second"}, seen=c)
    # a session file that is not a regular file is never replaced
    os.symlink(tmp_path / "work.json", tmp_path / "link.json")
    with pytest.raises(SessionError, match="symbolic link, not a session file; nothing was saved"):
        store.save("link", doc, seen=store.versions())
    assert (tmp_path / "link.json").is_symlink()


def test_autosaves_are_unique_per_run_and_restorable(tmp_path, doc):
    first = SessionStore(tmp_path)
    a = first.autosave("work", "tab0", {**doc, "description": "run one"})
    second = SessionStore(tmp_path)  # the server restarted: tab ids start at 0 again
    b = second.autosave("work", "tab0", {**doc, "description": "run two"})
    assert a != b and a.exists() and b.exists()
    listed = second.autosaves()
    assert {x.path for x in listed} == {a, b}
    assert {(x.name, x.tab) for x in listed} == {("work", "tab0")}
    assert {x.run for x in listed} == {first.run_id, second.run_id}
    old = next(x for x in listed if x.run == first.run_id)
    assert second.load_autosave(old)["description"] == "run one"
    with pytest.raises(SessionError, match="not an autosave"):
        second.load_autosave(session.Autosave(tmp_path / "work.json", "work", "tab0", None, 0.0))
    assert "work" not in second.names()


def test_autosaves_are_pruned_to_the_newest_per_session(tmp_path, doc):
    store = SessionStore(tmp_path)
    paths = []
    for i in range(session.KEEP_AUTOSAVES + 5):
        p = store.autosave("work", f"tab{i}", doc)
        os.utime(p, (1_000_000 + i, 1_000_000 + i))  # i-th oldest
        paths.append(p)
    other = store.autosave("other", "tab1", doc)
    store.autosave("work", "tab99", doc)  # prunes "work" down to the newest KEEP_AUTOSAVES
    kept = {a.path for a in store.autosaves() if a.name == "work"}
    assert len(kept) == session.KEEP_AUTOSAVES
    assert not any(p in kept for p in paths[:6]) and paths[-1] in kept
    assert other.exists()


def test_autosave_leaves_room_for_an_explicit_save(tmp_path, doc, monkeypatch):
    store = SessionStore(tmp_path)
    monkeypatch.setattr(session.shutil, "disk_usage",
                        lambda p: type("U", (), {"free": 10 * 2**20})())
    with pytest.raises(SessionError, match=r"not autosaved: .* MB free"):
        store.autosave("work", "tab1", doc)
    assert not store.autosaves()
    store.save("work", doc)  # an explicit save is not held back


@pytest.mark.parametrize("code, words", [(errno.ENOSPC, "is full"), (errno.EROFS, "is read-only"),
                                         (errno.EACCES, "is read-only"), (errno.EIO, "cannot be written")])
def test_write_errors_name_the_folder_and_the_cause(tmp_path, doc, monkeypatch, code, words):
    store = SessionStore(tmp_path)
    store.save("keep", doc)

    def fail(fd):
        raise OSError(code, os.strerror(code))

    monkeypatch.setattr(session.os, "fsync", fail)
    with pytest.raises(SessionError, match=f"sessions folder {tmp_path} {words}"):
        store.save("keep", {**doc, "description": "lost?"})
    with pytest.raises(SessionError, match=f"sessions folder {tmp_path} {words}.*not autosaved"):
        store.autosave("keep", "tab1", doc)
    assert store.load("keep")["description"] == doc["description"]
    assert not list(tmp_path.rglob(".*.tmp"))


def test_unusable_sessions_folders_are_refused_at_start(tmp_path, monkeypatch):
    f = tmp_path / "file"
    f.write_text("notes")
    with pytest.raises(SessionError, match=f"sessions folder {f} is a file, not a folder: choose another "
                                           "with --sessions-dir"):
        SessionStore(f)
    with pytest.raises(SessionError, match="cannot be created"):
        SessionStore(f / "sub")
    assert f.read_text() == "notes"
    with pytest.raises(SessionError, match="not a usable path"):
        SessionStore(tmp_path / "a\0b")

    def read_only(*a, **k):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(session.tempfile, "mkstemp", read_only)
    with pytest.raises(SessionError, match=f"sessions folder {tmp_path} is read-only"):
        SessionStore(tmp_path)


@pytest.fixture
def tiny_mount(tmp_path):
    """A 1 MB tmpfs (root with the right to mount only; skipped elsewhere): ``mount(options)``."""
    mounted = []

    def mount(options: str) -> Path:
        d = tmp_path / f"mnt{len(mounted)}"
        d.mkdir()
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size=1m,{options}", "tmpfs", str(d)],
                           capture_output=True)
        if r.returncode:
            pytest.skip(f"cannot mount a tmpfs here: {r.stderr.decode().strip()}")
        mounted.append(d)
        return d

    yield mount
    for d in mounted:
        subprocess.run(["umount", str(d)], check=False)


def test_a_real_read_only_folder_and_a_real_full_disk(tiny_mount, doc):
    ro = tiny_mount("ro")
    with pytest.raises(SessionError, match=f"sessions folder {ro} is read-only.*--sessions-dir"):
        SessionStore(ro)
    full = tiny_mount("rw")
    store = SessionStore(full)
    store.save("keep", doc)
    before = (full / "keep.json").read_bytes()
    (full / "filler").write_bytes(b"\0" * (2**20 - 3 * len(before)))  # nearly all the space
    import numpy as np

    big = dict(doc, data={"name": "r", "dt": 1e-3, "x": np.linspace(0, 1, 50_000).tolist(),
                          "z": np.linspace(0, 1, 50_000).tolist()})
    with pytest.raises(SessionError, match=f"sessions folder {full} is full"):
        store.save("keep", big)
    assert (full / "keep.json").read_bytes() == before
    assert not list(full.glob(".*.tmp"))
    with pytest.raises(SessionError, match="not autosaved"):  # the reserve, before any write
        store.autosave("keep", "tab1", doc)


@pytest.mark.parametrize("change, message", [
    (lambda d: d.update(descripton="typo"), "unknown key `descripton`; known keys: format"),
    (lambda d: d["excitation"].update(frequncy_hz=5.0), "unknown key `excitation.frequncy_hz`"),
    (lambda d: d["structure"].update(N_play=3), "unknown key `structure.N_play`"),
    (lambda d: d["actuator"].update(load=1), "unknown key `actuator.load`"),
    (lambda d: d.update(data={"x": [1.0, 2.0], "z": [1.0, 2.0], "dt": 1e-3, "delay": 0.1}),
     "unknown key `data.delay`"),
    (lambda d: d.update(experiments=[{"name": "e", "finished_at": "x", "table": [], "colour": 1}]),
     r"unknown key `experiments\[0\].colour`"),
])
def test_unknown_keys_are_refused_with_their_path(doc, change, message):
    doc = session.stamp(doc)
    change(doc)
    with pytest.raises(SessionError, match=message):
        session.validate(doc)


@pytest.mark.parametrize("delay, dt, message", [
    (2.0, 1e-3, r"model: .*`delay` must be at most 1 s .*got 2\.0"),
    (0.1, 1e-6, r"model: .*`delay` must be at most 0\.065536 s .*65536 samples"),
])
def test_the_loop_delay_of_a_session_is_bounded(doc, delay, dt, message):
    doc = session.stamp(doc)
    doc["model"] = dict(doc["model"], delay=delay, dt=dt)
    with pytest.raises(SessionError, match=message):
        session.validate(doc)
    doc["model"] = dict(doc["model"], delay=0.01, dt=1e-3)
    session.validate(doc)  # a delay of 10 samples is fine


def test_the_data_period_bounds_the_delay_too(doc):
    doc = session.stamp(doc)
    doc["model"] = dict(doc["model"], delay=0.5, dt=1e-3)
    doc["data"] = {"x": [1.0, 2.0, 3.0], "z": [1.0, 2.0, 3.0], "dt": 1e-6}
    with pytest.raises(SessionError, match="65536 samples of dt = 1e-06"):
        session.validate(doc)


def test_saved_sessions_get_the_users_usual_permissions(tmp_path, doc):
    store = SessionStore(tmp_path)
    p = store.save("perm", doc)
    a = store.autosave("perm", "tab1", doc)
    umask = os.umask(0)
    os.umask(umask)
    for f in (p, a):
        assert f.stat().st_mode & 0o777 == 0o666 & ~umask


# -- the plot panel's mode and view (issue 22: a lecturer's session opens presenting) -----------
def test_presentation_mode_and_view_round_trip_through_the_store(tmp_path, doc):
    store = SessionStore(tmp_path)
    doc["presentation"] = {"on": True, "view": "Mapping (z-y)"}
    store.save("lecture", doc)
    assert store.load("lecture")["presentation"] == {"on": True, "view": "Mapping (z-y)"}
    assert session.loads(session.dumps(doc))["presentation"] == doc["presentation"]
    doc["presentation"] = {"on": False, "view": "Loop"}
    assert session.loads(session.dumps(doc))["presentation"] == {"on": False, "view": "Loop"}


def test_a_session_without_the_presentation_key_loads_as_before(doc):
    assert "presentation" not in doc  # the shipped sessions predate it
    back = session.loads(session.dumps(doc))
    assert "presentation" not in back


@pytest.mark.parametrize("value, message", [
    ({"on": "yes", "view": "Loop"}, r"presentation\.on must be true or false; got 'yes'"),
    ({"on": 1, "view": "Loop"}, r"presentation\.on must be true or false; got 1"),
    ({"on": True, "view": "Mapping"},
     r"presentation\.view must be one of Loop, .*Mapping \(z-y\).*; got 'Mapping'"),
    ({"on": True, "view": 3}, r"presentation\.view must be one of"),
    ({"on": True}, r"presentation\.view is missing"),
    ({"view": "Loop"}, r"presentation\.on is missing"),
    ({"on": True, "view": "Loop", "font": 2},
     r"unknown key `presentation\.font`; known keys of presentation: on, view"),
    (["on"], r"presentation must be a JSON object; got list"),
    (None, r"presentation must be a JSON object; got None"),
])
def test_a_malformed_presentation_entry_is_refused_with_its_path(doc, value, message):
    doc = session.stamp(doc)
    doc["presentation"] = value
    with pytest.raises(SessionError, match=message):
        session.validate(doc)
