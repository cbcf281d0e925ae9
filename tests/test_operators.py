"""Elementary operators (eq. 1-8) and threshold design."""

import numpy as np
import pytest

import pihyst
from pihyst.errors import ModelValidationError
from pihyst.model import _kernels as kernels
from pihyst.model._operators import deadzone_thresholds_uniform, play_outputs

from .conftest import random_input


def test_play_r0_is_identity(rng):
    x = random_input(rng)
    assert np.array_equal(pihyst.play(x, 0.0), x)


@pytest.mark.parametrize("r", [0.1, 0.5, 2.0, 5.0])
def test_play_stays_within_r_of_input(rng, r):
    x = random_input(rng)
    y = pihyst.play(x, r, y0=0.3)
    assert np.all(np.abs(y - x) <= r + 1e-12)


def test_play_initial_condition_eq2():
    # y(0) = max(x(0) - r, min(x(0) + r, y0))
    assert pihyst.play([5.0], 1.0, y0=0.0)[0] == 4.0
    assert pihyst.play([5.0], 1.0, y0=4.5)[0] == 4.5
    assert pihyst.play([0.0], 1.0, y0=3.0)[0] == 1.0


def test_play_backlash_shape():
    y = pihyst.play([0, 1, 2, 3, 2, 1, 0, 1], 1.0)
    assert y.tolist() == [0, 0, 1, 2, 2, 2, 1, 1]


def test_pi_is_weighted_sum_of_plays(rng):
    x = random_input(rng)
    r, w = [0.0, 0.5, 1.5], [0.5, 0.3, 0.2]
    expect = sum(wi * pihyst.play(x, ri) for ri, wi in zip(r, w, strict=True))
    assert np.allclose(pihyst.pi(x, r, w), expect, atol=1e-13)


def test_loading_curve_matches_pi_on_monotone_input():
    r, w = np.array([0.0, 1.0, 2.0, 3.0]), np.array([0.5, 0.2, -0.1, 0.3])
    u = np.linspace(0, 6, 601)
    assert np.allclose(pihyst.loading_curve(u, r, w), pihyst.pi(u, r, w), atol=1e-12)
    # eq. 6: the slope on interval i is the cumulative weight
    u = np.array([0.5, 0.6, 1.5, 1.6, 2.5, 2.6, 3.5, 3.6])
    slopes = np.diff(pihyst.loading_curve(u, r, w))[::2] / 0.1
    assert np.allclose(slopes, np.cumsum(w))


def test_deadzone_and_saturation_eq7_eq8():
    y = np.array([-1.0, 0.0, 1.0, 2.0, 3.0])
    assert pihyst.deadzone(y, 0.0).tolist() == y.tolist()
    assert pihyst.deadzone(y, 1.5).tolist() == [0, 0, 0, 0.5, 1.5]
    z = pihyst.saturation(y, [0.0, 1.0], [1.0, -0.5])
    assert np.allclose(z, [-1, 0, 1, 1.5, 2.0])


def test_threshold_design_respects_half_range():
    for n in (1, 2, 5, 10):
        for f in (pihyst.thresholds_uniform, pihyst.thresholds_importance):
            r = f(12.5, n)
            assert r.size == n and r[0] == 0.0
            assert np.all(np.diff(r) > 0) and r[-1] <= 12.5 / 2
    imp = pihyst.thresholds_importance(10.0, 6, power=2.0)
    assert np.all(np.diff(np.diff(imp)) > 0)  # intervals grow
    assert deadzone_thresholds_uniform(9.0, 3).tolist() == [0.0, 3.0, 6.0]


@pytest.mark.parametrize("bad", [(0.0, 3), (-1.0, 3), (np.nan, 3), (5.0, 0), (5.0, 2.5)])
def test_threshold_design_rejects_bad_arguments(bad):
    with pytest.raises(ModelValidationError):
        pihyst.thresholds_uniform(*bad)


def test_play_bank_kernel_equals_reference_loop(rng):
    x = random_input(rng, 5000)
    r = np.array([0.0, 0.3, 1.1, 2.5])
    y0 = rng.uniform(-1, 1, 4)
    fast = play_outputs(x, r, y0)
    s = y0.copy()
    ref = np.empty_like(fast)
    for k, xk in enumerate(x):
        s = np.maximum(xk - r, np.minimum(xk + r, s))
        ref[k] = s
    assert np.max(np.abs(fast - ref)) <= 1e-12


def test_bad_signal_rejected():
    with pytest.raises(ModelValidationError, match="finite"):
        pihyst.play([0.0, np.nan], 1.0)
    with pytest.raises(ModelValidationError, match="1-D"):
        pihyst.play(np.zeros((2, 2)), 1.0)
    with pytest.raises(ModelValidationError, match=">= 0"):
        pihyst.play([0.0], -1.0)


def test_kernels_warm_up_runs():
    kernels.warm_up()
