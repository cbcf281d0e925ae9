"""A sweep's journal and the files built from it, a row at a time.

Every finished point of :func:`pihyst.fleet.run_sweep` is one JSON line appended to
``sweep.jsonl`` and synced to disk as soon as it finishes (in the order points finish)::

    {"sweep": "<hash of the sweep>", "points": 40, "pihyst": "0.x"}        <- the first line
    {"point": 7, "hash": "<hash of point 7's specification>", "rows": [{...}, ...]}

A point whose line holds the hash of its specification (and of the pihyst version) is not run
again, so a killed sweep resumes where it stopped. ``table.csv``, ``table.json`` and
``figure.json`` are written from the journal at the end, reading one line at a time in point
order (the byte offset of each point's line is all that is kept per point), so memory does not
grow with the number of runs (docs/fleets.md).
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import re
from array import array
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from .. import __version__
from ..files._outputs import OutputError, _stamp, check_result_folder, folder_mode

__all__ = ["JOURNAL", "Journal", "csv_cell", "doc_hash", "iter_rows", "scan", "sweep_folder", "table_columns",
           "write_csv", "write_json"]

#: The sweep's journal in its folder.
JOURNAL = "sweep.jsonl"
_HEADER_BYTES = 4096


def doc_hash(doc: Any) -> str:
    """A short digest of a JSON document and the pihyst version (16 hex digits)."""
    text = json.dumps(doc, sort_keys=True, allow_nan=False, default=str)
    return hashlib.sha256(f"{__version__}\n{text}".encode()).hexdigest()[:16]


def _plain(v: Any) -> Any:
    item = getattr(v, "item", None)  # NumPy scalars
    return item() if callable(item) else str(v)


def journal_sweep(folder: Path) -> str | None:
    """The sweep hash on the first line of ``folder``'s journal, or None (none, or unreadable)."""
    path = folder / JOURNAL
    if path.is_symlink() or not path.is_file():
        return None
    try:
        with open(path, "rb") as f:
            head = json.loads(f.readline(_HEADER_BYTES))
    except (OSError, ValueError, RecursionError):  # a damaged or planted line: not this sweep's
        return None
    return head.get("sweep") if isinstance(head, dict) and isinstance(head.get("sweep"), str) else None


def sweep_folder(out_dir: str | os.PathLike, name: str, sweep_hash: str) -> tuple[Path, bool]:
    """The folder of a sweep and whether it resumes one: ``out_dir`` when it is new (created),
    or when it holds this sweep's journal; else a subfolder of ``out_dir`` holding it (an
    earlier run of the same command); else a new subfolder ``NAME-sweep-YYYYmmdd-HHMMSS``.
    Nothing already there is replaced by another sweep's files."""
    check_result_folder(out_dir)
    base = Path(out_dir)
    if not os.path.lexists(base):
        base.mkdir(parents=True, mode=folder_mode())
        return base, False
    if journal_sweep(base) == sweep_hash:
        return base, True
    stem = re.sub(r"[^\w.-]", "_", name) or "sweep"
    prefix = f"{stem}-sweep-"
    for child in sorted(base.iterdir()):
        if child.name.startswith(prefix) and child.is_dir() and not child.is_symlink() \
                and journal_sweep(child) == sweep_hash:
            return child, True
    stamp = f"{prefix}{_stamp()}"
    for n in range(1, 10_000):
        target = base / (stamp if n == 1 else f"{stamp}-{n}")
        try:
            target.mkdir(mode=folder_mode())
        except FileExistsError:
            continue
        return target, False
    raise OutputError(f"`-o`: no free subfolder name {stamp}-N in {base}")


class Journal:
    """The journal open for appending: :meth:`add` writes and syncs one point's line."""

    def __init__(self, path: Path, sweep_hash: str, points: int) -> None:
        self.path = path
        self._f = open(path, "a", encoding="utf-8")  # closed by close()
        if self._f.tell() == 0:
            self._line({"sweep": sweep_hash, "points": points, "pihyst": __version__})
        elif not path.read_bytes().endswith(b"\n"):
            self._f.write("\n")  # a line cut short by a kill stays alone on its line

    def _line(self, doc: dict) -> None:
        self._f.write(json.dumps(doc, default=_plain) + "\n")
        self._f.flush()
        os.fsync(self._f.fileno())

    def add(self, point: int, point_hash: str, rows: list[dict]) -> None:
        """Append point ``point``'s rows (and sync them to disk)."""
        self._line({"point": point, "hash": point_hash, "rows": rows})

    def close(self) -> None:
        """Close the file."""
        self._f.close()


def scan(path: Path, hashes: bytes) -> array:
    """The byte offset of the line of every point whose hash matches (the last one wins), -1
    for the points not in the journal. ``hashes`` holds 8 bytes per point."""
    n = len(hashes) // 8
    offsets = array("q", [-1]) * n
    if not path.is_file():
        return offsets
    pos = 0
    with open(path, "rb") as f:
        for line in f:
            start, pos = pos, pos + len(line)
            if not line.startswith(b'{"point"'):
                continue
            try:
                doc = json.loads(line)  # rows may hold NaN (a run's undefined score): not parse_json
                i = doc["point"]
                ok = isinstance(i, int) and 0 <= i < n and doc["hash"] == hashes[8 * i : 8 * i + 8].hex() \
                    and isinstance(doc["rows"], list)
            except (ValueError, KeyError, TypeError, RecursionError):
                continue  # a line cut short by a kill (or planted, nested past Python's stack): runs again
            if ok:
                offsets[i] = start
    return offsets


def iter_rows(path: Path, offsets: Sequence[int]) -> Iterator[dict]:
    """Every row of the journal in point order (the rows of point 0, then of point 1, ...)."""
    with open(path, "rb") as f:
        for at in offsets:
            if at < 0:
                continue
            f.seek(at)
            yield from json.loads(f.readline())["rows"]


def table_columns(path: Path, offsets: Sequence[int]) -> list[str]:
    """The table's columns: every key of the rows, in the order they first appear."""
    seen: dict[str, None] = {}
    for row in iter_rows(path, offsets):
        for k in row:
            seen.setdefault(k, None)
    return list(seen)


def _finite(v: Any) -> Any:
    return None if isinstance(v, float) and not math.isfinite(v) else v


def write_csv(target: Path, path: Path, offsets: Sequence[int], columns: list[str]) -> None:
    """``table.csv``: one line per row; text cells escaped (never formulas), missing and NaN
    cells empty, numbers written exactly (``repr``)."""
    from ..files.export.text import csv_text

    with open(target, "w", encoding="utf-8", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow([csv_text(c) for c in columns])
        for row in iter_rows(path, offsets):
            w.writerow([csv_cell(row.get(c)) for c in columns])


def csv_cell(v: Any) -> str:
    """One cell of a result table: text escaped (never a formula), None and NaN empty, a
    number written exactly (``repr``)."""
    from ..files.export.text import csv_text

    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    if isinstance(v, str):
        return csv_text(v)
    return repr(v) if isinstance(v, float) else str(v)


def write_json(target: Path, path: Path, offsets: Sequence[int], columns: list[str]) -> None:
    """``table.json``: the list of rows (every column in every row; NaN and missing are null)."""
    with open(target, "w", encoding="utf-8") as f:
        f.write("[")
        sep = "\n"
        for row in iter_rows(path, offsets):
            f.write(sep + json.dumps({c: _finite(row.get(c)) for c in columns}, allow_nan=False,
                                     default=_plain))
            sep = ",\n"
        f.write("\n]\n")
