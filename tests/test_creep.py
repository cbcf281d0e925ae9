"""Creep operators in the models (docs/delay-and-creep.md): forward semantics, the exact
per-sample inverse, conditioning with the creep gain, and the run state layout."""

import numpy as np
import pytest

import pihyst
from pihyst.errors import IllConditionedError, ModelValidationError
from pihyst.model._creep import Creep, lowpass_bank, per_sample_gain
from pihyst.model._delay import delayed

from .conftest import random_input, random_model


def _creep(rng, m=2):
    return Creep(tau=rng.uniform(0.01, 2.0, m), w=rng.uniform(-0.05, 0.2, m), c0=rng.uniform(0, 1, m))


def test_forward_adds_the_weighted_lowpass_outputs_before_the_saturation(rng):
    m = random_model(rng)
    cr = _creep(rng, 3)
    mc = m.replace(creep=cr, delay=1.4e-3)
    x = random_input(rng, 700)
    xd = delayed(x, mc.delay, mc.dt)
    u = xd - m.x_offset
    play = pihyst.ModifiedPI(r=m.r, w=m.w, y0=m.y0, dt=m.dt)(u)
    c, last = lowpass_bank(u, cr.tau, m.dt, cr.c0)
    y = play + c @ cr.w
    expect = pihyst.model.saturation(y, m.d, m.ws) + m.z_offset
    z, state = mc.run(x)
    assert np.max(np.abs(z - expect)) <= 1e-10
    n, h = m.n_play, 2
    assert state.size == n + 3 + h
    assert np.allclose(state[n : n + 3], last, atol=1e-12)
    assert np.array_equal(state[n + 3 :], x[-h:])


@pytest.mark.parametrize("rate", [False, True])
def test_creep_inverse_is_exact_per_sample(rng, rate):
    for _ in range(5):
        m = random_model(rng).replace(creep=_creep(rng))
        if rate:
            m = pihyst.RateDependentPI.from_rate_independent(m, rng.uniform(0, 2e-4, m.n_play), v_max=4000.0)
        x = random_input(rng, 1500)
        z = m(x)
        inv = m.inverse()
        kw = {"rate": m.input_rate(x)} if rate else {}
        back = inv(z, **kw)
        assert np.max(np.abs(back - x)) <= 1e-9
        assert np.max(np.abs(m(back) - z)) <= 1e-9


def test_creep_gain_enters_the_conditioning():
    m = pihyst.ModifiedPI(r=[0.0, 1.0], w=[-0.05, 1.0], dt=1e-3)
    with pytest.raises(IllConditionedError):
        m.inverse()
    cr = Creep(tau=[0.002], w=[0.2])  # g = 0.2 (1 - exp(-0.5)) = 0.079 > 0.05
    assert per_sample_gain(cr, 1e-3) > 0.05
    mc = m.replace(creep=cr)
    assert mc.conditioning_problems() == []
    x = random_input(np.random.default_rng(0), 500, span=4.0)
    assert np.max(np.abs(mc.inverse()(mc(x)) - x)) <= 1e-9
    bad = pihyst.ModifiedPI(r=[0.0, 1.0], w=[0.05, 1.0], creep=Creep(tau=[0.002], w=[-0.2]))
    with pytest.raises(IllConditionedError, match="creep"):
        bad.inverse()


def test_inverse_of_the_inverse_gives_the_model_back(rng):
    m = random_model(rng).replace(creep=_creep(rng), delay=2e-3)
    back = m.inverse().inverse()
    assert np.allclose(back.w, m.w, atol=1e-12)
    assert back.creep is m.creep and back.delay == m.delay


def test_bad_creep_is_refused():
    with pytest.raises(ModelValidationError, match="tau"):
        Creep(tau=[0.0], w=[1.0])
    with pytest.raises(ModelValidationError, match="same length"):
        Creep(tau=[1.0, 2.0], w=[1.0])
    with pytest.raises(ModelValidationError, match="Creep"):
        pihyst.ModifiedPI(r=[0.0], w=[1.0], creep={"tau": [1.0], "w": [0.1]})
    m = pihyst.ModifiedPI(r=[0.0], w=[1.0], creep=Creep([1.0], [0.1]))
    with pytest.raises(ModelValidationError, match="creep states"):
        m.run([1.0], [0.0, np.nan])


def test_lowpass_bank_equals_scipy_lfilter_bit_for_bit():
    """The compiled creep low-pass does lfilter's operations in lfilter's order (same bits), so
    dropping scipy.signal changed no fitted model."""
    from scipy.signal import lfilter

    from pihyst.model import lowpass_bank

    rng = np.random.default_rng(7)
    for _ in range(60):
        n = int(rng.integers(1, 3000))
        x = rng.normal(size=n) * 10 ** rng.uniform(-4, 4)
        tau, dt = 10 ** rng.uniform(-4, 3, size=3), 10 ** rng.uniform(-5, -1)
        c0 = rng.normal(size=3) * 10 ** rng.uniform(-3, 3)
        out, last = lowpass_bank(x, tau, dt, c0)
        for j, t in enumerate(tau):
            a = float(np.exp(-dt / t))
            ref = lfilter([1.0 - a], [1.0, -a], x, zi=[a * c0[j]])[0]
            assert np.array_equal(ref.view(np.int64), out[:, j].view(np.int64))
            assert last[j] == ref[-1]


def test_a_fit_with_creep_does_not_import_scipy_signal(tmp_path):
    import subprocess
    import sys

    code = ("import sys, numpy as np, pihyst\n"
            "t = np.arange(6000) * 1e-3\n"
            "x = 5 + 5 * np.sin(2 * np.pi * 2 * t)\n"
            "res = pihyst.fit(x, 1.5 * x + 0.3 * (1 - np.exp(-t / 2)), dt=1e-3, creep=[2.0], n_play=4,\n"
            "                 n_deadzone=1, delay=None, skip=0)\n"
            "assert res.creep is not None\n"
            "print('scipy.signal' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=tmp_path)
    assert out.stdout.strip() == "False", out.stderr
