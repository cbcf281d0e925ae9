"""Crash safety shown: a writer killed with SIGKILL at random moments never leaves a corrupt file.

A process saves two alternating versions of a model file (pihyst.save) or of a session
autosave (SessionStore.autosave) as fast as it can (each writer a fresh child forked from one
launcher, which imported pihyst and built the documents once); the test kills it at a random moment after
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

#: Runs the writer ``WRITE`` (a script's body, which prints one line after its first complete
#: write) in a fresh child forked for each line read from stdin, and answers each with the
#: signal that ended that child. The imports and the documents are made once, before the forks:
#: a kill costs a fork, not a Python start-up. Each child is its own process (its own pid in the
#: temporary file names), killed by the test with SIGKILL.
LAUNCHER = """
import os, sys, tempfile
{setup}
def write():
{write}
for _ in sys.stdin:
    pid = os.fork()
    if pid == 0:
        try:
            write()
        finally:
            os._exit(1)
    _, status = os.waitpid(pid, 0)
    print("ended", os.WTERMSIG(status) if os.WIFSIGNALED(status) else -1, flush=True)
"""

MODEL_SETUP = """
import numpy as np
import pihyst
path = sys.argv[1]
n = 3000
a = pihyst.ModifiedPI(r=np.linspace(0, 10, n), w=np.full(n, 0.01))
b = pihyst.ModifiedPI(r=np.linspace(0, 20, n), w=np.full(n, 0.02))
with tempfile.TemporaryDirectory() as scratch:  # a first save elsewhere: its imports, made once
    pihyst.save(a, os.path.join(scratch, "m.json"))
"""

MODEL_WRITE = """
    i = 0
    while True:
        pihyst.save(a if i % 2 == 0 else b, path)
        if i == 0:
            print(os.getpid(), "ready", flush=True)
        i += 1
"""

SESSION_SETUP = """
import json
import numpy as np
from app.session import SessionStore
doc = json.loads(open(sys.argv[2]).read())
n = 200_000
x = np.sin(np.arange(n) * 1e-3) * 5.0
docs = []
for amp in (3.0, 4.0):
    d = dict(doc, excitation=dict(doc["excitation"], amplitude=amp))
    d["data"] = dict(doc["data"], x=x.tolist(), z=(0.9 * x).tolist(), skip=0, lag=0)
    docs.append(d)
with tempfile.TemporaryDirectory() as scratch:  # a first save elsewhere: its imports, made once
    SessionStore(scratch).autosave("crash", "tab1", docs[0])
"""

SESSION_WRITE = """
    store = SessionStore(sys.argv[1])  # in the child: its own run id, as a new server run has
    i = 0
    while True:
        path = store.autosave("crash", "tab1", docs[i % 2])
        if i == 0:
            print(os.getpid(), path, flush=True)
        i += 1
"""


class Writers:
    """The launcher process of :data:`LAUNCHER`; :meth:`kill_at_random` is one writer killed."""

    def __init__(self, setup: str, write: str, args: list[str]):
        env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        script = LAUNCHER.format(setup=setup, write=write.strip("\n"))
        self.proc = subprocess.Popen([sys.executable, "-c", script, *args], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, env=env, cwd=REPO, text=True)

    def kill_at_random(self, rng: random.Random) -> str:
        """Start a writer, wait for its first line, kill it at a random moment; that line."""
        self.proc.stdin.write("go\n")
        self.proc.stdin.flush()
        first = self.proc.stdout.readline().split(" ", 1)
        assert len(first) == 2, first  # "<pid> <what it wrote>", after its first complete write
        time.sleep(rng.uniform(0.0, 0.3))
        os.kill(int(first[0]), signal.SIGKILL)
        assert self.proc.stdout.readline().split() == ["ended", str(int(signal.SIGKILL))]
        return first[1].strip()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.proc.stdin.close()
        try:
            self.proc.wait(timeout=30)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()
            self.proc.stdout.close()


def test_model_file_survives_sigkill_during_saves(tmp_path):
    path = tmp_path / "m.json"
    rng = random.Random(1)
    with Writers(MODEL_SETUP, MODEL_WRITE, [str(path)]) as writers:
        for _ in range(KILLS):
            assert writers.kill_at_random(rng) == "ready"
            m = pihyst.load(path)  # intact and loadable every time
            assert float(m.r[-1]) in (10.0, 20.0)
            assert m.n_play == 3000
    assert writers.proc.returncode == 0


def test_session_autosave_survives_sigkill(tmp_path):
    src = REPO / "sessions" / "micron-10hz.json"
    store = SessionStore(tmp_path)
    rng = random.Random(2)
    seen = set()
    written = []
    with Writers(SESSION_SETUP, SESSION_WRITE, [str(tmp_path), str(src)]) as writers:
        for _ in range(KILLS):
            path = Path(writers.kill_at_random(rng))
            doc = session.read(path)  # each run autosaves to its own file (its run id in the name)
            assert doc["data"]["x"].size == 200_000
            seen.add(doc["excitation"]["amplitude"])
            written.append(path)
    assert writers.proc.returncode == 0
    assert len(set(written)) == KILLS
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
