"""Compile an exported C header with a small driver and run it: shared by the C export tests."""

import shutil
import subprocess

import numpy as np
import pytest

CC = shutil.which("cc") or shutil.which("gcc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler (cc/gcc) on this machine")


def run_c(tmp_path, header_name: str, header: str, driver: str, lines, flags=()) -> np.ndarray:
    """Write ``header`` as ``header_name`` beside ``driver``, compile with -Wall -Werror, feed it
    ``lines`` on standard input and return its output as a 2-D array (one row per line)."""
    (tmp_path / header_name).write_text(header)
    (tmp_path / "main.c").write_text(driver)
    exe = tmp_path / "drive"
    subprocess.run(
        [CC, "-std=c99", "-O2", "-Wall", "-Werror", *flags, "-o", str(exe), str(tmp_path / "main.c")],
        check=True, capture_output=True, text=True,
    )
    out = subprocess.run([str(exe)], input="\n".join(lines), check=True, capture_output=True,
                         text=True).stdout
    return np.array([[float(t) for t in line.split()] for line in out.splitlines()])
