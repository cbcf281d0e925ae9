"""Crash safety shown: a writer killed with SIGKILL at random moments never leaves a corrupt file.

A subprocess saves two alternating versions of a model file (pihyst.save) or of a session
autosave (SessionStore.autosave) as fast as it can; the test kills it at a random moment after
its first complete write, then checks that the file loads and is one of the two versions. The
temporary files the kills leave behind are exactly the ones the server's start-up cleanup
removes, at once: they carry the killed writer's process id.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import pihyst
from app import session
from app.session import SessionStore

REPO = Path(__file__).resolve().parents[1]
KILLS = 20

pytestmark = pytest.mark.slow

MODEL_WRITER = """
import sys
import numpy as np
import pihyst
path = sys.argv[1]
n = 3000
a = pihyst.ModifiedPI(r=np.linspace(0, 10, n), w=np.full(n, 0.01))
b = pihyst.ModifiedPI(r=np.linspace(0, 20, n), w=np.full(n, 0.02))
i = 0
while True:
    pihyst.save(a if i % 2 == 0 else b, path)
    if i == 0:
        print("ready", flush=True)
    i += 1
"""

SESSION_WRITER = """
import json, sys
import numpy as np
from app.session import SessionStore
store = SessionStore(sys.argv[1])
doc = json.loads(open(sys.argv[2]).read())
n = 200_000
x = np.sin(np.arange(n) * 1e-3) * 5.0
docs = []
for amp in (3.0, 4.0):
    d = dict(doc, excitation=dict(doc["excitation"], amplitude=amp))
    d["data"] = dict(doc["data"], x=x.tolist(), z=(0.9 * x).tolist(), skip=0, lag=0)
    docs.append(d)
i = 0
while True:
    path = store.autosave("crash", "tab1", docs[i % 2])
    if i == 0:
        print(path, flush=True)
    i += 1
"""


def _kill_at_random(script: str, args: list[str], rng: random.Random) -> str:
    """Run ``script`` until it prints its first line, kill it at a random moment; that line."""
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    p = subprocess.Popen([sys.executable, "-c", script, *args], stdout=subprocess.PIPE, env=env,
                         cwd=REPO)
    try:
        first = p.stdout.readline().strip().decode()
        assert first
        time.sleep(rng.uniform(0.0, 0.3))
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()
        p.stdout.close()
    return first


def test_model_file_survives_sigkill_during_saves(tmp_path):
    path = tmp_path / "m.json"
    rng = random.Random(1)
    for _ in range(KILLS):
        assert _kill_at_random(MODEL_WRITER, [str(path)], rng) == "ready"
        m = pihyst.load(path)  # intact and loadable every time
        assert float(m.r[-1]) in (10.0, 20.0)
        assert m.n_play == 3000


def test_session_autosave_survives_sigkill(tmp_path):
    src = REPO / "sessions" / "micron-10hz.json"
    store = SessionStore(tmp_path)
    rng = random.Random(2)
    seen = set()
    written = []
    for _ in range(KILLS):
        path = Path(_kill_at_random(SESSION_WRITER, [str(tmp_path), str(src)], rng))
        doc = session.read(path)  # each run autosaves to its own file (its run id in the name)
        assert doc["data"]["x"].size == 200_000
        seen.add(doc["excitation"]["amplitude"])
        written.append(path)
    assert seen <= {3.0, 4.0}
    # what the kills left behind is removed by the next start at once (the writers are dead),
    # and nothing else; the autosaves kept are the newest of each run
    leftovers = sorted(store.autosave_folder.glob(".crash.tab1.*.json.*.tmp"))  # kills mid-write
    removed = store.clean_temporary()
    assert sorted(removed) == leftovers
    kept = sorted(p.name for p in store.autosave_folder.iterdir())
    assert kept == sorted(p.name for p in written[-session.KEEP_AUTOSAVES:])


def test_cleanup_removes_only_our_old_temporary_files(tmp_path):
    store = SessionStore(tmp_path)
    store.autosave_folder.mkdir()
    old = time.time() - 120
    ours_old = tmp_path / ".mine.json.ab3_x9zq.tmp"
    ours_new = tmp_path / ".mine.json.zz3_x9zq.tmp"
    auto_old = store.autosave_folder / ".mine.tab3.json.k2j4h5g6.tmp"
    others = [tmp_path / ".mine.json.tmp", tmp_path / "mine.json.ab3_x9zq.tmp",
              tmp_path / ".notes.txt.ab3_x9zq.tmp", tmp_path / ".mine.json.ab3_x9zqq.tmp",
              tmp_path / "mine.json"]
    for p in [ours_old, ours_new, auto_old, *others]:
        p.write_text("{}")
    for p in [ours_old, auto_old, *others]:
        os.utime(p, (old, old))
    link = tmp_path / ".link.json.ab3_x9zq.tmp"
    link.symlink_to(tmp_path / "mine.json")
    os.utime(link, (old, old), follow_symlinks=False)
    # with the writer's pid in the name: a dead writer's file goes at once, a live one's waits
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        of_dead = tmp_path / f".mine.json.{dead.pid}.ab3_x9zq.tmp"
        of_live = tmp_path / f".mine.json.{live.pid}.ab3_x9zq.tmp"
        of_live_old = store.autosave_folder / f".mine.tab1.json.{live.pid}.ab3_x9zq.tmp"
        of_me = tmp_path / f".mine.json.{os.getpid()}.ab3_x9zq.tmp"  # a previous run with our pid
        probe = tmp_path / f".pihyst-probe.{dead.pid}.ab3_x9zq.tmp"
        for p in [of_dead, of_live, of_live_old, of_me, probe]:
            p.write_text("{")
        os.utime(of_live_old, (old, old))
        assert sorted(store.clean_temporary()) == sorted([ours_old, auto_old, of_dead, of_live_old,
                                                          of_me, probe])
    finally:
        live.kill()
        live.wait()
    for p in [ours_new, *others, link, of_live]:
        assert os.path.lexists(p)
    assert json.loads((tmp_path / "mine.json").read_text()) == {}


def test_cleanup_never_touches_a_write_in_progress(tmp_path, monkeypatch):
    """A save of this process that is writing its temporary file when the cleanup runs keeps it."""
    store = SessionStore(tmp_path)
    doc = session.read(REPO / "sessions" / "default.json")
    found = []
    real_fsync = os.fsync

    def fsync_and_clean(fd):
        found.extend(tmp_path.glob(f".kept.json.{os.getpid()}.*.tmp"))
        assert store.clean_temporary() == []
        real_fsync(fd)

    monkeypatch.setattr(session.os, "fsync", fsync_and_clean)
    store.save("kept", doc)
    assert len(found) == 1 and not found[0].exists()  # renamed into place
    assert store.load("kept")["name"] == "kept"
