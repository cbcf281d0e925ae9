"""Issue 17, part D: exported files carry no code, model files are strict, delay and dt are bounded.

Hostile unit labels are refused by every model class and the model-file loader; planted past
that validation (as a model built around it would be), the C header still compiles to the same
program with no symbol of its own, and the parameter CSV still has one row per operator and no
formula cell. The delay and the sample period are bounded where every constant a header derives
from them is finite; unknown model-file keys are refused with their names; a model whose play
part does not rise is ill-conditioned even when the creep's per-sample gain makes its inverse
computable.
"""

import csv
import io
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import pihyst
from pihyst.errors import IllConditionedError, ModelFileError, ModelValidationError, PihystError
from pihyst.files.export import export_c, parameters_csv
from pihyst.files.modelfile import loads, model_from_dict, model_to_dict
from pihyst.ill_conditioned._singularity_free import SingularityFreePI
from pihyst.model._creep import Creep
from pihyst.model._delay import MAX_DELAY_S, MAX_DELAY_SAMPLES, max_delay
from pihyst.rate._model import RateDependentPI
from pihyst.validate import MAX_DT, MIN_DT

from .c_driver import CC, needs_cc, run_c

ROOT = Path(__file__).resolve().parents[1]

#: Labels that would be code, a directive, a line break or a formula if pasted raw.
HOSTILE_UNITS = [
    "*/ __attribute__((constructor)) static void pwn(void){puts(\"PWNED\");} /*",
    "um\n#include \"/etc/passwd\"\n",
    "um ??/\nint pwn;",
    "#include <stdlib.h>",
    "um\\\nint pwn_splice;",
    "\u00b5m \u2028 \u202e evil",
    "a\ud800b",
    "=cmd|' /C calc'!A0",
    "um\n=HYPERLINK(\"http://x\")",
    "\x00\x1b[31m",
    "x" * 33,
]

DRIVER = r"""
#include <stdio.h>
#include "model.h"
int main(void) {
    pihyst_state st;
    pihyst_init(&st);
    double v;
    while (scanf("%lf", &v) == 1) {
        double x = pihyst_inverse_step(&st, v);
        double z = pihyst_forward_step(&st, x);
        printf("%.17g %.17g\n", x, z);
    }
    return 0;
}
"""


def _model(**kw):
    return pihyst.ModifiedPI(r=[0.0, 1.0, 2.0], w=[0.8, 0.3, 0.2], d=[0.0, 1.5], ws=[1.0, 0.2], **kw)


def _plant(model, **fields):
    """``model`` with fields set past its validation."""
    for k, v in fields.items():
        object.__setattr__(model, k, v)
    return model


@pytest.fixture
def no_unit_check(monkeypatch):
    """Models built without the unit validator, as if it were missing: the exporters' own escaping
    is then all that stands between a label and the file."""
    from pihyst.model import _modified

    monkeypatch.setattr(_modified, "unit_label", lambda name, v, **kw: v, raising=False)


# -- unit labels ----------------------------------------------------------------------------------
@pytest.mark.parametrize("unit", HOSTILE_UNITS)
def test_every_model_class_refuses_a_hostile_unit(unit):
    for cls, kw in (
        (pihyst.ModifiedPI, {}),
        (RateDependentPI, {"c": [0.0, 0.0]}),
    ):
        for field in ("input_unit", "output_unit"):
            with pytest.raises(ModelValidationError, match=f"`{field}` must") as e:
                cls(r=[0.0, 1.0], w=[1.0, 0.5], **{field: unit}, **kw)
            assert "\n" not in str(e.value)
            str(e.value).encode("utf-8")  # a lone surrogate is quoted, never echoed


@pytest.mark.parametrize("unit", HOSTILE_UNITS)
def test_the_model_file_loader_refuses_a_hostile_unit(unit):
    doc = model_to_dict(_model())
    doc["units"]["input"] = unit
    with pytest.raises(ModelFileError, match=r"units\.input"):
        model_from_dict(doc)
    text = json.dumps(doc)  # lone surrogates as \ud800 escapes, as a planted file holds them
    with pytest.raises(ModelFileError):
        loads(text)


@pytest.mark.parametrize("unit", ["um", "µm", "V", "°C", "m/s²", "N·m", "%", "V (amp)", "mm^3", "Ω", ""])
def test_ordinary_units_are_accepted(unit):
    m = _model(input_unit=unit, output_unit=unit)
    assert model_from_dict(model_to_dict(m)).input_unit == unit


def test_fit_refuses_a_hostile_unit_before_fitting():
    x = np.sin(np.linspace(0, 20, 2000)) + 1
    with pytest.raises(PihystError, match="`input_unit` must"):
        pihyst.fit(x, x, input_unit="*/ int x; /*")


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "pihyst.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)


def test_cli_export_of_a_lone_surrogate_unit_is_a_clean_refusal(tmp_path):
    doc = model_to_dict(_model())
    doc["units"]["output"] = "\ud800"
    (tmp_path / "m.json").write_text(json.dumps(doc))
    p = _cli("export", tmp_path / "m.json", "-o", tmp_path / "m.h")
    assert p.returncode != 0
    assert "Traceback" not in p.stderr
    assert "units.output" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "m.h").exists()


# -- C headers ----------------------------------------------------------------------------------
#: One model of each exported kind (fresh on each call: the test plants units on it).
KIND_MODELS = {
    "modified": lambda: _model(),
    "delay-creep": lambda: _model(delay=2.5e-3, creep=Creep(tau=[0.5], w=[0.05])),
    "rate": lambda: RateDependentPI(r=[0.0, 1.0, 2.0], w=[0.8, 0.3, 0.2], c=[1e-4, 0.0, 0.0], v_max=50.0,
                                    delay=1.5e-3),
    "singular": lambda: SingularityFreePI(
        pihyst.ModifiedPI(r=[0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2]), x_max=6.0, delay=1e-3
    ),
}


#: What the driver prints with each kind's clean header, computed once per kind: every pair of
#: hostile labels is compared with the same clean program.
_CLEAN_OUTPUTS: dict[str, np.ndarray] = {}
HOSTILE_INPUT = np.concatenate([np.linspace(0, 2.5, 60), np.linspace(2.5, 0.3, 60)])


def _clean_output(label: str, header_clean: str, folder: Path) -> np.ndarray:
    if label not in _CLEAN_OUTPUTS:
        _CLEAN_OUTPUTS[label] = run_c(folder, "model.h", header_clean, DRIVER,
                                      (repr(float(v)) for v in HOSTILE_INPUT))
    return _CLEAN_OUTPUTS[label]


@needs_cc
@pytest.mark.parametrize("label", sorted(KIND_MODELS))
@pytest.mark.parametrize("pair", [(0, 1), (2, 3), (4, 5), (6, 0)])
def test_hostile_units_cannot_add_code_to_a_c_header(tmp_path, no_unit_check, label, pair):
    clean = KIND_MODELS[label]()
    header_clean = export_c(clean)
    model = clean.model if isinstance(clean, SingularityFreePI) else clean
    units = {"input_unit": HOSTILE_UNITS[pair[0]], "output_unit": HOSTILE_UNITS[pair[1]]}
    hostile = model.replace(**units)
    if isinstance(clean, SingularityFreePI):
        hostile = SingularityFreePI(hostile, x_max=clean.x_max, delay=clean.delay)
    header = export_c(hostile)
    assert header != header_clean  # the labels are there, as text
    assert "*/ __attribute__" not in header  # the label stays inside its comment, as text
    assert "??/" not in header
    assert "\n#include" not in header
    assert header.isascii()

    # The hostile header compiled once, with -Wall -Werror, into the object whose symbols are
    # read below and which is linked into the program that runs.
    (tmp_path / "clean").mkdir()
    want = _clean_output(label, header_clean, tmp_path / "clean")
    (tmp_path / "model.h").write_text(header)
    (tmp_path / "main.c").write_text(DRIVER)
    obj, exe = tmp_path / "main.o", tmp_path / "drive"
    cmd = [CC, "-std=c99", "-O2", "-Wall", "-Werror", "-c", "-o", str(obj), str(tmp_path / "main.c")]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    subprocess.run([CC, "-o", str(exe), str(obj)], check=True, capture_output=True, text=True)
    out = subprocess.run([str(exe)], input="\n".join(repr(float(v)) for v in HOSTILE_INPUT), check=True,
                         capture_output=True, text=True).stdout
    got = np.array([[float(t) for t in line.split()] for line in out.splitlines()])
    np.testing.assert_array_equal(got, want)

    # The object's defined symbols: main and the header's own prefixed functions, nothing planted.
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("no nm on this machine")
    out = subprocess.run([nm, "--defined-only", str(obj)], check=True, capture_output=True, text=True).stdout
    symbols = {line.split()[-1] for line in out.splitlines() if line.strip()}
    assert "main" in symbols
    assert {s for s in symbols if s != "main" and not s.startswith(("pihyst_", "."))} == set()
    ctors = subprocess.run([nm, str(obj)], check=True, capture_output=True, text=True).stdout
    assert "pwn" not in ctors
    exe = subprocess.run([str(exe)], input="1.0\n", capture_output=True, text=True, timeout=30)
    assert "PWNED" not in exe.stdout


def test_c_export_refuses_a_bad_prefix_cleanly():
    m = _model()
    for prefix in ("a" * 41, "pwn\n#define x", "\ud800", "", None, 5, "é"):
        with pytest.raises(PihystError, match="C prefix"):
            export_c(m, prefix)


# -- parameter CSV --------------------------------------------------------------------------------
def _cells(text):
    return [row for row in csv.reader(io.StringIO(text))]


def _is_number(cell):
    try:
        float(cell)
    except ValueError:
        return False
    return True


@pytest.mark.parametrize("unit", HOSTILE_UNITS)
def test_hostile_units_cannot_add_a_row_or_a_formula_to_the_parameter_csv(no_unit_check, unit):
    clean = _model()
    n_lines = len(parameters_csv(clean).splitlines())
    m = _model(input_unit=unit, output_unit=unit)
    text = parameters_csv(m)
    assert len(text.splitlines()) == n_lines
    rows = _cells(text)
    assert len(rows[0]) == 1  # the comment line is one cell
    for row in rows:
        for cell in row:
            if not _is_number(cell):
                assert not cell.startswith(("=", "+", "-", "@", "\t", "\r")), cell
    text.encode("utf-8")


def test_the_parameter_csv_names_delay_and_creep():
    m = _model(delay=2.5e-3, creep=Creep(tau=[0.5, 5.0], w=[0.05, 0.02], c0=[0.1, 0.0]))
    lines = parameters_csv(m).splitlines()
    assert "delay=0.0025" in lines[0]
    assert lines[1] == "# creep tau=[0.5 5.0]; w=[0.05 0.02]; c0=[0.1 0.0]"
    assert lines[2].startswith("part,index,threshold,weight,slope,y0")
    inv_lines = parameters_csv(m.inverse()).splitlines()
    assert "delay=0.0025" in inv_lines[0] and inv_lines[1].startswith("# creep")
    assert "delay=0.0" in parameters_csv(_model()).splitlines()[0]


# -- the delay's bound ------------------------------------------------------------------------------
@pytest.mark.parametrize("delay", [1e6, 1e12, 1e5, MAX_DELAY_S * 1.001])
def test_models_refuse_an_unbounded_delay_at_once(delay):
    t0 = time.perf_counter()
    for build in (
        lambda: _model(delay=delay),
        lambda: RateDependentPI(r=[0.0, 1.0], w=[1.0, 0.5], delay=delay),
        lambda: SingularityFreePI(pihyst.ModifiedPI(r=[0, 1], w=[1.0, 0.5]), x_max=2.0, delay=delay),
    ):
        with pytest.raises(ModelValidationError, match="`delay` must be at most 1 s"):
            build()
    assert time.perf_counter() - t0 < 1.0


def test_the_delay_bound_is_in_samples_at_fast_rates():
    dt = 1e-6
    assert max_delay(dt) == pytest.approx(MAX_DELAY_SAMPLES * dt)
    _model(dt=dt, delay=MAX_DELAY_SAMPLES * dt)
    with pytest.raises(ModelValidationError, match="65536 samples"):
        _model(dt=dt, delay=MAX_DELAY_SAMPLES * dt * 1.01)


def test_a_session_or_model_file_with_a_huge_delay_is_refused():
    doc = model_to_dict(_model())
    for delay in (1e5, 1e6, 1e12):
        doc["delay"] = delay
        with pytest.raises(ModelFileError, match="`delay` must be at most"):
            model_from_dict(doc)
    session = json.loads((ROOT / "sessions" / "default.json").read_text())
    session["model"]["delay"] = 1e5
    with pytest.raises(ModelFileError, match="`delay` must be at most"):
        model_from_dict(session["model"])


def test_the_c_export_refuses_a_planted_delay_beyond_the_bound():
    m = _plant(_model(delay=1e-3), delay=1e6)
    with pytest.raises(PihystError, match="`delay` must be at most"):
        export_c(m)


def _record(n=4000, dt=1e-3):
    t = np.arange(n) * dt
    x = 5 + 5 * np.sin(2 * np.pi * 5 * t)
    return x, _model(dt=dt)(x)


@pytest.mark.parametrize("delay", [1e6, 1e12, 1e5, 1.5])
def test_fit_refuses_an_unbounded_delay_quickly(delay):
    x, z = _record()
    t0 = time.perf_counter()
    with pytest.raises(PihystError, match="`delay` must be at most"):
        pihyst.fit(x, z, delay=delay, creep=None)
    with pytest.raises(PihystError, match="`lag \\* dt` must be at most"):
        pihyst.fit(x, z, lag=int(delay * 1000), creep=None)
    assert time.perf_counter() - t0 < 1.0


def test_fit_refuses_a_delay_over_a_quarter_of_the_record():
    x, z = _record(n=800)  # 0.8 s: a quarter is 0.2 s, under the 1 s bound
    with pytest.raises(PihystError, match="quarter of the 800-sample record"):
        pihyst.fit(x, z, delay=0.25, creep=None)
    with pytest.raises(PihystError, match="`max_delay` must be at most"):
        pihyst.fit(x, z, delay="auto", max_delay=0.5, creep=None)
    res = pihyst.fit(x, z, delay=0.1, creep=None, refine=False)
    assert res.model.delay == pytest.approx(0.1)


def test_fit_rate_refuses_an_unbounded_delay():
    from pihyst.rate._fit import fit_rate

    x, z = _record()
    records = [(x, z), (x[::2].copy(), z[::2].copy())]
    for kw in ({"delay": 1e6}, {"delay": 1.5}, {"lag": 10**9}, {"max_delay": 1e6, "delay": "auto"}):
        with pytest.raises(PihystError, match="must be at most"):
            fit_rate(records, r=[0.0, 1.0, 2.0], dt=1e-3, **kw)


# -- dt bounds ------------------------------------------------------------------------------------
@pytest.mark.parametrize("dt", [1e-300, 5e-324, 1e-10, 1e4, 1e300, 0.0, -1e-3])
def test_models_refuse_a_sample_period_outside_the_range(dt):
    for build in (lambda: _model(dt=dt), lambda: RateDependentPI(r=[0.0, 1.0], w=[1.0, 0.5], dt=dt)):
        with pytest.raises(ModelValidationError, match="`dt` must be"):
            build()


@needs_cc
@pytest.mark.parametrize("dt", [MIN_DT, MAX_DT])
def test_headers_at_the_extremes_of_dt_compile_and_match_python(tmp_path, dt):
    creep = Creep(tau=[3.0 * dt, 1e3 * dt], w=[0.05, 0.02])
    models = [
        _model(dt=dt, delay=max_delay(dt), creep=creep),
        _model(dt=dt, delay=0.37 * max_delay(dt)),
        RateDependentPI(r=[0.0, 1.0, 2.0], w=[0.8, 0.3, 0.2], c=[1e-9 * dt, 0.0, 0.0], dt=dt,
                        delay=max_delay(dt) / 3, creep=creep, v_max=1.0 / dt),
    ]
    z = np.concatenate([np.linspace(0, 2.5, 40), np.linspace(2.5, 0.3, 40)])
    for i, m in enumerate(models):
        header = export_c(m)
        d = tmp_path / str(i)
        d.mkdir()
        got = run_c(d, "model.h", header, DRIVER, (repr(float(v)) for v in z))
        assert np.all(np.isfinite(got))
        inv = m.inverse()
        x_py = inv(z)
        np.testing.assert_allclose(got[:, 0], x_py, rtol=1e-9, atol=1e-9)


def test_c_double_refuses_a_non_finite_constant():
    from pihyst.files.export.c_common import c_double

    for v in (float("inf"), float("-inf"), float("nan")):
        with pytest.raises(PihystError, match="non-finite"):
            c_double(v)


# -- strict model files -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "where, key",
    [
        ("", "Delay"),
        ("", "dealy"),
        ("", "comment"),
        ("play", "W"),
        ("play", "yo"),
        ("saturation", "ws"),
        ("units", "inptu"),
        ("offset", "x"),
        ("creep", "taus"),
    ],
)
def test_unknown_keys_are_refused_with_their_names(where, key):
    doc = model_to_dict(_model(creep=Creep(tau=[1.0], w=[0.1])))
    (doc if not where else doc[where])[key] = 0.005
    with pytest.raises(ModelFileError, match=f'unknown key\\(s\\) "{key}".*known keys') as e:
        model_from_dict(doc)
    if key == "Delay":
        assert 'did you mean "delay"' in str(e.value)


@pytest.mark.parametrize(
    "model, where, key",
    [
        (RateDependentPI(r=[0.0, 1.0], w=[1.0, 0.5], c=[1e-4, 0.0], v_max=10.0), "rate", "vmax"),
        (RateDependentPI(r=[0.0, 1.0], w=[1.0, 0.5], c=[1e-4, 0.0], v_max=10.0), "", "forced"),
        (RateDependentPI(r=[0.0, 1.0], w=[1.0, 0.5], c=[1e-4, 0.0], v_max=10.0).inverse(), "", "loop"),
        (_model().inverse(), "", "rate"),
        (_model(), "", "forced"),
        (SingularityFreePI(pihyst.ModifiedPI(r=[0, 1], w=[1.0, 0.5]), x_max=2.0), "loop", "xmax"),
        (SingularityFreePI(pihyst.ModifiedPI(r=[0, 1], w=[1.0, 0.5]), x_max=2.0), "", "rate"),
    ],
)
def test_per_kind_keys_are_strict(model, where, key):
    doc = model_to_dict(model)
    model_from_dict(doc)
    (doc if not where else doc[where])[key] = 1
    with pytest.raises(ModelFileError, match=f'unknown key\\(s\\) "{key}"'):
        model_from_dict(doc)


def test_committed_model_files_and_sessions_still_load():
    paths = sorted((ROOT / "tests" / "data").glob("model_*.json"))
    assert paths
    for p in paths:
        loads(p.read_text())
    sessions = sorted((ROOT / "sessions").glob("*.json"))
    assert sessions
    for p in sessions:
        doc = json.loads(p.read_text())
        for key in ("model", "rate_model"):
            if isinstance(doc.get(key), dict):
                model_from_dict(doc[key])


# -- singular play weights ----------------------------------------------------------------------------
def test_all_zero_play_weights_are_ill_conditioned_even_with_creep():
    from pihyst.ill_conditioned._conditioning import diagnose

    for creep in (None, Creep(tau=[1.0], w=[0.5])):
        m = pihyst.ModifiedPI(r=[0.0, 1.0, 2.0], w=[0.0, 0.0, 0.0], creep=creep)
        assert not diagnose(m).eq13_usable
        assert m.conditioning_problems()
        with pytest.raises(IllConditionedError, match="ill-conditioned"):
            m.inverse()
    plain = pihyst.ModifiedPI(r=[0.0, 1.0, 2.0], w=[0.0, 0.0, 0.0])
    with pytest.raises(IllConditionedError, match="divides by the cumulative slope W_0 = 0"):
        plain.inverse(force=True)


def test_a_play_part_that_never_rises_is_ill_conditioned_with_creep():
    m = pihyst.ModifiedPI(r=[0.0, 1.0], w=[-1e-4, 0.0], creep=Creep(tau=[0.01], w=[0.5]))
    assert m.creep_gain > 1e-4  # the creep alone would make every inverse slope positive
    with pytest.raises(IllConditionedError, match="creep's per-sample gain alone") as e:
        m.inverse()
    assert e.value.part == "play" and e.value.indices == (0, 1)


def test_rate_models_with_zero_play_weights_and_creep_are_ill_conditioned():
    m = RateDependentPI(r=[0.0, 1.0], w=[0.0, 0.0], c=[1e-3, 0.0], v_max=800.0,
                        creep=Creep(tau=[1.0], w=[0.5]))
    with pytest.raises(IllConditionedError, match="creep's per-sample gain alone") as e:
        m.inverse()
    assert e.value.part == "play"


def test_cli_invert_refuses_zero_play_weights_with_creep(tmp_path):
    m = pihyst.ModifiedPI(r=[0.0, 1.0, 2.0], w=[0.0, 0.0, 0.0], creep=Creep(tau=[1.0], w=[0.5]))
    (tmp_path / "m.json").write_text(pihyst.files.modelfile.dumps(m))
    p = _cli("invert", tmp_path / "m.json", "-o", tmp_path / "i.json")
    assert p.returncode != 0
    assert "Traceback" not in p.stderr and "ill-conditioned" in p.stderr
    assert not (tmp_path / "i.json").exists()
