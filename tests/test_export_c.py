"""The C header: compiled with the system compiler, checked against Python to 1e-9."""

import numpy as np
import pytest

import pihyst
from pihyst.errors import IllConditionedError, PihystError
from pihyst.files.export import export_c, parameters_csv

from .c_driver import needs_cc, run_c
from .conftest import random_input, random_model

DRIVER = r"""
#include <stdio.h>
#include "model.h"
int main(void) {
    pihyst_state st;
    pihyst_init(&st);
    double v;
    while (scanf("%lf", &v) == 1) {
        double x = pihyst_inverse_step(&st, v);
#ifdef WITH_FORWARD
        double z = pihyst_forward_step(&st, x);
        printf("%.17g %.17g\n", x, z);
#else
        printf("%.17g\n", x);
#endif
    }
    return 0;
}
"""


def _compile_and_run(tmp_path, header: str, z: np.ndarray, forward: bool) -> np.ndarray:
    flags = ["-DWITH_FORWARD"] if forward else []
    return run_c(tmp_path, "model.h", header, DRIVER, (repr(float(v)) for v in z), flags)


@needs_cc
def test_c_inverse_matches_python(tmp_path):
    rng = np.random.default_rng(9)
    for i in range(5):
        m = random_model(rng, n_play=10, n_deadzone=4)
        z = m(random_input(rng, 2000))
        got = _compile_and_run(tmp_path, export_c(m), z, forward=True)
        x_py = m.inverse()(z)
        assert got.shape == (z.size, 2)
        assert np.max(np.abs(got[:, 0] - x_py)) <= 1e-9, i
        assert np.max(np.abs(got[:, 1] - m(x_py))) <= 1e-9, i


@needs_cc
def test_c_export_of_an_inverse_model_file(tmp_path):
    m = random_model(np.random.default_rng(1))
    inv = m.inverse()
    z = m(random_input(np.random.default_rng(2), 500))
    got = _compile_and_run(tmp_path, export_c(inv), z, forward=False)
    assert np.max(np.abs(got[:, 0] - inv(z))) <= 1e-9


def test_c_export_refuses_ill_conditioned_and_forced_models():
    m = pihyst.ModifiedPI(r=[0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2])
    with pytest.raises(IllConditionedError):
        export_c(m)
    with pytest.raises(PihystError, match="forced"):
        export_c(m.inverse(force=True))
    with pytest.raises(PihystError, match="C identifier"):
        export_c(random_model(np.random.default_rng(0)), prefix="1bad-name")


def test_parameter_csv_lists_every_operator():
    m = random_model(np.random.default_rng(3), n_play=5, n_deadzone=3)
    text = parameters_csv(m)
    assert text.startswith("# pihyst modified-pi")
    rows = text.strip().splitlines()[2:]
    assert len(rows) == 5 + 3


def test_parameter_csv_of_a_rate_dependent_inverse():
    m = pihyst.RateDependentPI(r=[0, 1.0], w=[1.0, 0.5], c=[1e-3, 1e-4], v_max=800.0)
    text = parameters_csv(m.inverse())
    assert text.startswith("# pihyst inverse-rate-dependent-pi")
    assert "rate_coefficient" in text.splitlines()[1]


def test_headers_without_delay_or_creep_are_identical_to_before():
    # tests/data/pre_delay_headers.json: written by the exporters before delay and creep existed.
    import json
    import re
    from pathlib import Path

    from pihyst.ill_conditioned._singularity_free import SingularityFreePI

    # Byte for byte up to the last digits of numbers: eq. 13's parameters (in every header) are
    # now computed by cumulative sums, which moves them by a few ulps.
    def text(header: str) -> str:
        return re.sub(r"-?\d+\.\d+(?:e[-+]?\d+)?", lambda m: f"{float(m.group()):.12e}", header)

    ref = {k: text(v) for k, v in
           json.loads((Path(__file__).parent / "data" / "pre_delay_headers.json").read_text()).items()}
    m = pihyst.ModifiedPI(r=[0, 1.0, 2.5], w=[0.6, 0.3, 0.1], d=[0, 4.0], ws=[1.0, -0.1], x_offset=0.5)
    rm = pihyst.RateDependentPI.from_rate_independent(m, [1e-4, 5e-5, 0.0], v_max=800.0)
    sf = SingularityFreePI(pihyst.ModifiedPI(r=[0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2]),
                           x_max=10.0)
    assert text(export_c(m)) == ref["modified"]
    assert text(export_c(m.inverse())) == ref["inverse"]
    assert text(export_c(rm)) == ref["rate"]
    assert text(export_c(sf)) == ref["singular"]


@needs_cc
@pytest.mark.parametrize("delay_samples", [0.0, 1.0, 0.3, 2.6])
@pytest.mark.parametrize("with_creep", [False, True])
def test_c_delay_and_creep_match_python(tmp_path, delay_samples, with_creep):
    from pihyst.model._creep import Creep

    if delay_samples == 0.0 and not with_creep:
        return  # the plain header, tested above
    rng = np.random.default_rng(int(delay_samples * 10) + 100 * with_creep)
    base = random_model(rng, n_play=6, n_deadzone=3)
    creep = Creep([0.01, 0.3], [0.05, 0.03], [0.0, 0.2]) if with_creep else None
    m = base.replace(delay=delay_samples * base.dt, creep=creep)
    z = base(random_input(rng, 1500))
    got = _compile_and_run(tmp_path, export_c(m), z, forward=True)
    x_py = m.inverse()(z)
    assert np.max(np.abs(got[:, 0] - x_py)) <= 1e-9
    assert np.max(np.abs(got[:, 1] - m(x_py))) <= 1e-9
    inv = m.inverse()
    got = _compile_and_run(tmp_path, export_c(inv), z, forward=False)
    assert np.max(np.abs(got[:, 0] - inv(z))) <= 1e-9


@needs_cc
def test_c_singularity_free_with_delay_matches_python(tmp_path):
    from pihyst.ill_conditioned._singularity_free import SingularityFreePI

    m = pihyst.ModifiedPI(r=[0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2])
    sf = SingularityFreePI(m, x_max=10.0, delay=2.5e-3)
    x = np.concatenate([np.linspace(0, 10, 101), np.linspace(10, 0, 101)[1:]] * 2)
    z = m(x)
    got = _compile_and_run(tmp_path, export_c(sf), z, forward=False)
    assert np.max(np.abs(got[:, 0] - sf(z))) <= 1e-9


# -- re-zeroing (tare): pihyst.model.with_tare, <prefix>_set_tare -------------------------------

TARE_DRIVER = r"""
#include <stdio.h>
#include "model.h"
int main(int argc, char **argv) {
    pihyst_state st;
    pihyst_init(&st);
#ifdef SET_TARE
    if (pihyst_set_tare(&st, 0.0, 1.0) != -1) return 3;
    if (pihyst_set_tare(&st, 1.0 / 0.0, 1.0) != -1) return 3;
    if (pihyst_set_tare(&st, SET_TARE) != 0) return 4;
#endif
    double v;
    while (scanf("%lf", &v) == 1) {
        double x = pihyst_inverse_step(&st, v);
#ifdef WITH_FORWARD
        printf("%.17g %.17g\n", x, pihyst_forward_step(&st, x));
#else
        printf("%.17g\n", x);
#endif
    }
    return 0;
}
"""


def _tare_kinds():
    from pihyst.ill_conditioned import SingularityFreePI
    from pihyst.model import Creep

    rng = np.random.default_rng(77)
    m = random_model(rng, n_play=6, n_deadzone=3)
    md = m.replace(delay=2.6 * m.dt, creep=Creep([0.01, 0.3], [0.05, 0.03], [0.0, 0.2]))
    rm = pihyst.RateDependentPI.from_rate_independent(md, np.linspace(1e-4, 0.0, 6), v_max=800.0)
    sf_m = pihyst.ModifiedPI(r=[0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2])
    return {"modified": (m, True), "modified-delay-creep": (md, True), "inverse": (md.inverse(), False),
            "rate": (rm, True), "inverse-rate": (rm.inverse(), True),
            "singular": (SingularityFreePI(sf_m, x_max=10.0, delay=2.5e-3), True)}


@needs_cc
@pytest.mark.parametrize("kind", list(_tare_kinds()))
def test_c_header_with_tare_equals_python_bit_for_bit(tmp_path, kind):
    from pihyst.model import Tare, forward_of, is_controller, with_tare

    model, forward = _tare_kinds()[kind]
    fwd = forward_of(model)
    controller = model if is_controller(model) else model.inverse()
    x = np.concatenate([np.linspace(0, 10, 101), np.linspace(10, 0, 101)[1:]] * 3)
    z = 1.013 * fwd(x if kind == "singular" else random_input(np.random.default_rng(5), 1200)) - 0.37
    tared = with_tare(model, Tare(1.013, -0.37))
    header = export_c(tared)
    assert "pihyst_set_tare" in header and "pihyst_inverse_raw" in header
    lines = [repr(float(v)) for v in z]
    flags = ["-DWITH_FORWARD"] if forward else []
    # The forward step of a tared header is the tared forward model (without the controller's
    # delay for the singularity-free one, as its header always was).
    tared_fwd = with_tare(fwd.replace(delay=0.0) if kind == "singular" else fwd, tared.tare)
    for t, extra in ((tared.tare, []), (Tare(0.9, 0.25), ["-DSET_TARE=0.9,0.25"])):
        got = run_c(tmp_path, "model.h", header, TARE_DRIVER, lines, flags + extra)
        x_py = with_tare(controller, t)(z)
        assert np.array_equal(got[:, 0], x_py), t
        if forward:
            assert np.array_equal(got[:, 1], with_tare(tared_fwd, t)(x_py)), t


def test_headers_without_a_tare_are_unchanged_and_an_identity_tare_adds_set_tare():
    from pihyst.model import Tare, with_tare

    m = random_model(np.random.default_rng(3))
    plain = export_c(m)
    assert "tare" not in plain
    ident = export_c(with_tare(m, Tare()))
    assert "pihyst_set_tare(pihyst_state *st, double gain, double offset)" in ident
    assert "pihyst_tare_gain0 = 1.0;" in ident and "pihyst_tare_offset0 = 0.0;" in ident
    assert "<prefix>_set_tare(&st, gain, offset)" in ident
    assert "# tare gain=1.0; offset=0.0" in parameters_csv(with_tare(m, Tare()))


# -- the output lag (pihyst.model.Lag, docs/output-lag.md) -----------------------------------------

def _lag_kinds():
    from pihyst.model import Creep, Lag

    rng = np.random.default_rng(78)
    m = random_model(rng, n_play=6, n_deadzone=3).replace(lag=Lag(2.2e-3))
    md = m.replace(delay=2.6 * m.dt, creep=Creep([0.01, 0.3], [0.05, 0.03], [0.0, 0.2]))
    rm = pihyst.RateDependentPI.from_rate_independent(md, np.linspace(1e-4, 0.0, 6), v_max=800.0)
    return {"modified": (m, True), "modified-delay-creep": (md, True), "inverse": (md.inverse(), False),
            "rate": (rm, True), "inverse-rate": (rm.inverse(), True)}


@needs_cc
@pytest.mark.parametrize("tared", [False, True])
@pytest.mark.parametrize("kind", list(_lag_kinds()))
def test_c_header_with_an_output_lag_equals_python_bit_for_bit(tmp_path, kind, tared):
    from pihyst.model import Tare, forward_of, is_controller, with_tare

    model, forward = _lag_kinds()[kind]
    fwd = forward_of(model)
    z = fwd(random_input(np.random.default_rng(6), 1200))
    if tared:
        model = with_tare(model, Tare(1.013, -0.37))
        z = 1.013 * z - 0.37
    header = export_c(model)
    assert "pihyst_lag_a" in header and "_hyst(pihyst_state *st" in header
    controller = model if is_controller(model) else model.inverse()
    got = _compile_and_run(tmp_path, header, z, forward=forward)
    x_py = controller(z)
    assert np.array_equal(got[:, 0], x_py)
    if forward:
        tared_fwd = with_tare(fwd, model.tare) if tared else fwd
        assert np.array_equal(got[:, 1], tared_fwd(x_py))
