"""Start-up: ``import pihyst`` and ``pihyst --help`` import no heavy library; lazy exports work.

Which modules a process has imported is read from ``sys.modules`` in a fresh subprocess, never
timed (timings are in benchmarks/bench_startup.py and ``pihyst bench``).
"""

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

import pihyst
from pihyst import _lazy

ROOT = Path(__file__).resolve().parent.parent
#: Libraries that take from 0.3 s to 1 s each to import, and that no start-up needs.
HEAVY = ("scipy.signal", "scipy.optimize", "scipy.linalg", "pandas", "numba", "plotly", "viser")
PACKAGES = ("pihyst", "pihyst.actuator", "pihyst.cli", "pihyst.experiments", "pihyst.files",
            "pihyst.files.export", "pihyst.files.modelfile", "pihyst.fleet", "pihyst.identification",
            "pihyst.ill_conditioned", "pihyst.model", "pihyst.rate")


def _probe(code: str, timeout: float = 120):
    """The JSON that ``code`` prints last, run in a fresh interpreter on this checkout."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         cwd=ROOT, timeout=timeout, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def _imported_after(code: str) -> set[str]:
    """The heavy modules in ``sys.modules`` after running ``code`` in a fresh interpreter."""
    return set(_probe(f"import sys\n{code}\n"
                      f"import json; print(json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))"))


def test_import_pihyst_imports_no_heavy_library():
    assert _imported_after("import pihyst") == set()


def test_help_imports_no_heavy_library():
    code = ("import contextlib, io, pihyst.cli\n"
            "with contextlib.redirect_stdout(io.StringIO()) as out, contextlib.suppress(SystemExit):\n"
            "    pihyst.cli.main(['--help'])\n"
            "assert 'usage: pihyst' in out.getvalue(), out.getvalue()")
    assert _imported_after(code) == set()


#: What `pihyst --help` and every `pihyst COMMAND --help` must not import: the heavy libraries,
#: and NumPy itself (the parser and its help text need none of them).
HELP_FREE = (*HEAVY, "numpy")

HELP_OF_EVERY_COMMAND = """
import argparse, contextlib, io, json, sys
import pihyst.cli
from pihyst.cli._commands import _build_parser
sub = next(a for a in _build_parser()._actions if isinstance(a, argparse._SubParsersAction))
commands = sorted(sub.choices)
helps = {}
for argv in [["--help"]] + [[c, "--help"] for c in commands]:
    with contextlib.redirect_stdout(io.StringIO()) as out, contextlib.suppress(SystemExit):
        pihyst.cli.main(argv)
    helps[" ".join(argv)] = out.getvalue()
print(json.dumps({"commands": commands, "helps": helps,
                  "imported": sorted(m for m in %r if m in sys.modules)}))
"""


def test_help_of_pihyst_and_of_every_command_works_without_numpy():
    # one fresh interpreter: pihyst --help, then every sub-command's --help (the parser's own list)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", HELP_OF_EVERY_COMMAND % (HELP_FREE,)], capture_output=True,
                         text=True, env=env, cwd=ROOT, timeout=120, check=True).stdout
    res = json.loads(out.strip().splitlines()[-1])
    assert {"fit", "apply", "invert", "export", "data", "experiment", "excitation", "bench",
            "warm"} <= set(res["commands"])
    assert "usage: pihyst" in res["helps"]["--help"]
    for command in res["commands"]:
        text = res["helps"][f"{command} --help"]
        assert text.startswith(f"usage: pihyst {command}") and "options:" in text, (command, text)
    assert res["imported"] == []


def test_the_installed_command_prints_help_without_numpy():
    # `python -m pihyst.cli --help` as a user runs it, exit status and all; -X importtime lists
    # every module the process imported
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    run = subprocess.run([sys.executable, "-X", "importtime", "-m", "pihyst.cli", "--help"],
                         capture_output=True, text=True, env=env, cwd=ROOT, timeout=120)
    assert run.returncode == 0 and run.stdout.startswith("usage: pihyst"), run.stdout + run.stderr
    imported = {line.rsplit("|", 1)[-1].strip() for line in run.stderr.splitlines()
                if line.startswith("import time:")}
    assert "pihyst.cli._commands" in imported
    assert not imported & set(HELP_FREE), sorted(imported & set(HELP_FREE))


def test_a_model_without_fitting_needs_neither_scipy_tools_nor_pandas():
    # loading and running a model file: numba for the kernels, nothing for identification
    code = ("import numpy as np, pihyst\n"
            "m = pihyst.ModifiedPI(r=[0.0, 1.0], w=[0.6, 0.3], d=[0.0], ws=[1.0])\n"
            "m2 = pihyst.files.modelfile.loads(pihyst.files.modelfile.dumps(m))\n"
            "assert np.allclose(m2(np.linspace(0, 2, 50)), m(np.linspace(0, 2, 50)))")
    imported = _imported_after(code)  # (numba itself may import scipy.linalg when it compiles)
    assert "numba" in imported and not imported & {"scipy.signal", "scipy.optimize", "pandas", "plotly"}


def test_the_creep_filter_needs_no_scipy_signal():
    """The creep low-pass is compiled (same bits as lfilter, tests/test_creep.py): running it
    imports neither scipy.signal nor scipy.stats (about 1 s of every fitting process)."""
    code = ("import numpy as np\n"
            "from pihyst.model._creep import lowpass_bank\n"
            "bank, last = lowpass_bank(np.ones(20), [0.01, 0.1], 0.001)\n"
            "assert bank.shape == (20, 2)")
    assert not _imported_after(code) & {"scipy.signal", "scipy.stats"}


@pytest.mark.parametrize("name", PACKAGES)
def test_every_public_name_resolves_and_is_listed(name):
    import importlib

    package = importlib.import_module(name)
    for public in package.__all__:
        value = getattr(package, public)
        assert value is getattr(package, public)  # kept after the first look-up
    assert set(package.__all__) <= set(dir(package))


@pytest.mark.parametrize("name", PACKAGES)
def test_the_lazy_block_names_every_export(name):
    import importlib

    package = importlib.import_module(name)
    names = _lazy.exports(name, Path(package.__file__).read_text())
    eager = {n for n in package.__all__ if n in vars(package) and n not in names}
    assert set(package.__all__) <= set(names) | eager
    for public, (module, attribute) in names.items():
        target = importlib.import_module(module)
        assert getattr(package, public) is (target if attribute is None else getattr(target, attribute))


def test_from_import_gives_the_defining_modules_objects():
    from pihyst import ModifiedPI, fit
    from pihyst.identification._fit import fit as fit_here
    from pihyst.model._modified import ModifiedPI as here

    assert ModifiedPI is here and fit is fit_here


def test_unknown_names_raise_attribute_error():
    with pytest.raises(AttributeError, match=r"module 'pihyst\.model' has no attribute 'nothing_here'"):
        pihyst.model.nothing_here  # noqa: B018
    with pytest.raises(ImportError):
        from pihyst import nothing_here  # noqa: F401


def test_sub_packages_are_attributes_and_old_paths_still_warn():
    import pihyst.model._creep as creep_here

    assert pihyst.files.modelfile.__name__ == "pihyst.files.modelfile"
    with pytest.raises(AttributeError):  # an old path is an import, never a silent attribute
        pihyst.kernels  # noqa: B018
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        import pihyst.creep as old
    assert old is creep_here
    assert any(issubclass(w.category, DeprecationWarning) and "pihyst.model" in str(w.message)
               for w in caught)


def test_exports_reads_relative_and_module_imports():
    source = ("from typing import TYPE_CHECKING\n"
              "if TYPE_CHECKING:\n"
              "    from . import _datasets as datasets\n"
              "    from ._tables import read_table\n"
              "    from ..errors import DataError as Bad\n"
              "from ._outside import not_lazy\n")
    assert _lazy.exports("pihyst.files", source) == {
        "datasets": ("pihyst.files._datasets", None),
        "read_table": ("pihyst.files._tables", "read_table"),
        "Bad": ("pihyst.errors", "DataError"),
    }


def test_lazy_module_and_function_import_at_first_use():
    code = ("from pihyst._lazy import LazyModule, lazy_function\n"
            "import sys\n"
            "pd = LazyModule('pandas'); f = lazy_function('scipy.linalg', 'expm')\n"
            "assert 'pandas' not in sys.modules and 'scipy.linalg' not in sys.modules\n"
            "assert 'not imported yet' in repr(pd)\n"
            "assert pd.DataFrame({'a': [1]}).shape == (1, 1) and float(f([[0.0]])[0][0]) == 1.0\n"
            "assert pd.DataFrame is sys.modules['pandas'].DataFrame and f.__name__ == 'expm'")
    assert _imported_after(code) >= {"pandas", "scipy.linalg"}


#: The names of NumPy's lazily loaded submodules that ``numpy.__all__`` lists (NumPy 2).
_NUMPY_LAZY = ("import numpy, sys\n"
               "lazy = sorted(n for n in numpy.__all__ if n not in vars(numpy))\n")


def test_a_fit_imports_none_of_numpys_unused_submodules_and_numpy_is_left_as_it_was():
    """SciPy's first import through pihyst (pihyst/_lazy.py ``import_module``) builds its
    array-API namespace without importing NumPy's lazily loaded submodules (``numpy.f2py`` pulls
    in ``charset_normalizer`` and every text encoding): a whole fit imports none of them, and
    ``numpy.__all__`` and ``dir(numpy)`` are the same objects and names after it as before."""
    code = _NUMPY_LAZY + (
        "before_all, before_dir = numpy.__all__, sorted(dir(numpy))\n"
        "import pihyst\n"
        "x = 6 - 6 * numpy.cos(numpy.linspace(0, 60, 1500))\n"
        "truth = pihyst.ModifiedPI(r=[0.0, 2.0, 4.0], w=[0.6, 0.2, 0.1], d=[0.0, 3.0], ws=[1.0, -0.05])\n"
        "pihyst.identification.fit(x, truth(x), n_play=3, n_deadzone=2)\n"
        "import json\n"
        "print(json.dumps({'lazy': lazy, 'loaded': sorted(n for n in lazy if f'numpy.{n}' in sys.modules),\n"
        "    'charset': 'charset_normalizer' in sys.modules, 'optimize': 'scipy.optimize' in sys.modules,\n"
        "    'same_all': numpy.__all__ is before_all, 'same_dir': sorted(dir(numpy)) == before_dir}))")
    out = _probe(code, timeout=300)
    assert out["optimize"], "the fit did not import scipy.optimize: the probe tests nothing"
    if not out["lazy"]:
        pytest.skip("this NumPy lists no lazily loaded submodule in numpy.__all__")
    assert {"f2py", "testing"} <= set(out["lazy"])
    # SciPy and pihyst import some of them themselves (numpy.random, numpy.fft, ...); the two
    # that cost the most, and that nothing a fit runs uses, stay unloaded
    assert not {"f2py", "testing"} & set(out["loaded"]) and not out["charset"]
    assert out["same_all"] and out["same_dir"]


def test_numpys_submodules_still_load_on_use_after_scipy():
    code = _NUMPY_LAZY + (
        "from pihyst._lazy import import_module\n"
        "opt = import_module('scipy.optimize')\n"
        "assert 'numpy.f2py' not in sys.modules\n"
        "import numpy.testing\n"
        "numpy.testing.assert_allclose(opt.least_squares(lambda p: p - 2.0, [0.0]).x, [2.0])\n"
        "import json\n"
        "print(json.dumps({'f2py': bool(numpy.f2py.__name__), 'random': numpy.random.rand(3).size,\n"
        "                  'star': sorted(set(lazy) - set(numpy.__all__))}))")
    out = _probe(code, timeout=300)
    assert out == {"f2py": True, "random": 3, "star": []}


def test_scipy_imported_before_pihyst_is_left_as_it_is():
    code = _NUMPY_LAZY + (
        "import scipy.optimize\n"
        "from pihyst._lazy import import_module\n"
        "assert import_module('scipy.optimize') is scipy.optimize\n"
        "import json; print(json.dumps({'f2py': 'numpy.f2py' in sys.modules or not lazy}))")
    assert _probe(code, timeout=300) == {"f2py": True}


def test_startup_times_are_medians_with_ratios_to_the_first():
    from pihyst.cli._speed import format_startup_report, startup_times

    res = startup_times((("bare", ("-c", "pass")), ("json", ("-c", "import json"))), repeats=2)
    assert list(res) == ["bare", "json"] and res["bare"]["ratio"] == 1.0
    for v in res.values():
        assert 0 < v["min_s"] <= v["median_s"] and v["ratio"] > 0
    text = format_startup_report(res)
    assert "against `bare` in the same run" in text and "json" in text
    assert "load average 1.50 0.75 0.25" in format_startup_report(res, [1.5, 0.75, 0.25])


#: The kernel modules (numba's cache has one index file per kernel beside each).
KERNEL_MODULES = ("pihyst/model/_kernels.py", "pihyst/model/_creep.py", "pihyst/rate/_kernels.py",
                  "pihyst/ill_conditioned/_singularity_free.py", "pihyst/ill_conditioned/_exact_inverse.py",
                  "pihyst/actuator/_kernel.py")


def _copy_of_the_cache(dest: Path, leave_out: str) -> int:
    """This checkout's numba cache copied into ``dest`` as ``NUMBA_CACHE_DIR`` lays it out, without
    the files that ``leave_out`` begins (a module's folder and cache file names, e.g.
    ``"pihyst/model/_creep."``: every kernel of that module); the number of files copied.

    The cache is read where numba keeps it for this process (``NUMBA_CACHE_DIR`` if set, else
    ``__pycache__`` beside each module). Whatever is missing from it (a fresh checkout) is
    compiled by the first process that needs it, as from an empty cache.
    """
    import hashlib
    import shutil

    from numba import config

    copied = 0
    for module in KERNEL_MODULES:
        folder = (ROOT / module).parent
        # numba's layout under a cache folder: the module's folder name and the SHA-1 of its path
        sub = f"{folder.name}_{hashlib.sha1(str(folder).encode()).hexdigest()}"
        source = Path(config.CACHE_DIR) / sub if config.CACHE_DIR else folder / "__pycache__"
        for f in sorted(source.glob(f"{Path(module).stem}.*")):
            if f.suffix in (".nbi", ".nbc") and not f"{Path(module).parent}/{f.name}".startswith(leave_out):
                (dest / sub).mkdir(parents=True, exist_ok=True)
                shutil.copy2(f, dest / sub / f.name)
                copied += 1
    return copied


def test_the_command_line_reports_a_cold_cache_once(tmp_path):
    # a cold numba cache: the first run compiles and says so, the second loads and says nothing
    model = tmp_path / "m.json"
    data = tmp_path / "x.csv"
    pihyst.save(pihyst.ModifiedPI(r=[0.0, 1.0], w=[0.6, 0.3], d=[0.0], ws=[1.0]), model)
    data.write_text("x\n" + "\n".join(str(0.01 * k) for k in range(100)) + "\n")
    # a copy of the cache without the forward kernel: the first run compiles it (the kernels it
    # calls load from the copy), as a fresh install compiles every one
    cache = tmp_path / "cache"
    _copy_of_the_cache(cache, leave_out="pihyst/model/_kernels.forward-")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_CACHE_DIR": str(cache)}
    args = [sys.executable, "-m", "pihyst.cli", "apply", str(model), str(data), "--input-col", "x",
            "--dt", "0.001", "-o", str(tmp_path / "out.csv")]
    first = subprocess.run(args, capture_output=True, text=True, env=env, timeout=600)
    second = subprocess.run([*args, "--force"], capture_output=True, text=True, env=env, timeout=600)
    assert first.returncode == 0 and second.returncode == 0, first.stderr + second.stderr
    assert first.stderr.count("pihyst: compiling kernels (first run, ") == 1, first.stderr
    assert "compiling" not in second.stderr, second.stderr


@pytest.mark.slow
def test_warm_fills_the_cache_for_later_processes(tmp_path):
    # A copy of the warm cache without the creep kernel's entries: `pihyst warm` compiles what is
    # missing (the creep low-pass, whatever else a fresh checkout lacks) and loads the rest; the
    # next process compiles nothing, so every kernel warm runs, that one included, was in the
    # cache. (Compiling all of them from an empty cache proves the same, at 40 s more.)
    cache = tmp_path / "cache"
    _copy_of_the_cache(cache, leave_out="pihyst/model/_creep.")
    assert not list(cache.rglob("_creep.*"))
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_CACHE_DIR": str(cache)}
    warm = [sys.executable, "-m", "pihyst.cli", "warm", "--json"]
    first = json.loads(subprocess.run(warm, capture_output=True, text=True, env=env, check=True,
                                      timeout=1200).stdout)
    assert list(cache.rglob("_creep._lowpass-*.nbi"))  # written by the first run
    second = json.loads(subprocess.run(warm, capture_output=True, text=True, env=env, check=True,
                                       timeout=1200).stdout)
    assert first["compiled"] > 0 and first["compile_s"] > 0
    assert second["compiled"] == 0 and second["compile_s"] == 0.0
