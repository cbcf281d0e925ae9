"""Exact per-sample inverse for any weights: kernel vs loop, trajectory recovery, bounds."""

import itertools

import numpy as np
import pytest

from pihyst import IllConditionedError, ModelValidationError, ModifiedPI
from pihyst.ill_conditioned._exact_inverse import ExactInverse, exact_inverse_reference
from tests.conftest import random_input, random_model
from tests.test_singular import chapter_model, periodic, random_pattern_model


def segments_input(rng, r_max: float, n_turns: int = 12) -> np.ndarray:
    """Non-periodic piecewise-linear input with random turning points (minor loops)."""
    pts = np.concatenate([[0.0], rng.uniform(0, 2 * r_max + 2, n_turns)])
    legs = [np.linspace(a, b, int(rng.integers(5, 60)), endpoint=False) for a, b in itertools.pairwise(pts)]
    return np.concatenate(legs)


def test_chapter_triangle_recovered_with_the_loop_bounds():
    m = chapter_model()
    x = periodic(100, 4)
    res = ExactInverse(m, x_min=0.0, x_max=10.0).solve(m(x))
    np.testing.assert_allclose(res.x, x, atol=1e-12)
    assert res.max_error < 1e-12


def test_chapter_sine_output_reproduced_unbounded():
    m = chapter_model()
    x = periodic(137, 4, shape="sine")
    y = m(x)
    x_inv = ExactInverse(m)(y)
    assert np.abs(m(x_inv) - y).max() < 1e-12 * np.ptp(y)
    # the preimage is not unique: without bounds the input takes another branch than x
    assert np.abs(x_inv - x).max() > 1.0


def test_kernel_matches_reference_loop(rng):
    for k in range(40):
        m = random_model(rng, well_conditioned=False)
        if np.any(m.saturation_slopes <= 0):
            continue
        x = random_input(rng, int(rng.integers(50, 300)), span=2 * m.r[-1] + 2) + m.x_offset
        target = m(x) + rng.normal(0, 0.05, x.size) * (k % 2)  # unreachable targets too
        kw = {} if k % 3 else dict(x_min=x.min() - 0.5, x_max=x.max() + 0.5)
        res = ExactInverse(m, **kw).solve(target)
        x_ref, z_ref = exact_inverse_reference(target, m, **kw)
        np.testing.assert_allclose(res.x, x_ref, rtol=0, atol=1e-12 * max(1.0, np.ptp(x_ref)))
        np.testing.assert_allclose(res.output, z_ref, rtol=0, atol=1e-12 * max(1.0, np.ptp(z_ref)))


def test_reproduces_model_trajectories_with_minor_loops(rng):
    """Seeded sweep over falling-flat-rising slope patterns and non-periodic inputs."""
    worst = 0.0
    for k in range(150):
        m, _ = random_pattern_model(rng)
        if k % 2:
            m = m.replace(d=[0.0, 1.0], ws=[1.0, float(rng.uniform(-0.5, 1.0))], x_offset=float(rng.normal()))
        x = segments_input(rng, m.r[-1]) + m.x_offset
        if k % 3 == 0:
            x = random_input(rng, 400, span=2 * m.r[-1] + 2) + m.x_offset
        target = m(x)
        res = ExactInverse(m).solve(target)
        worst = max(worst, res.max_error / np.ptp(target), np.abs(m(res.x) - target).max() / np.ptp(target))
    assert worst < 1e-9


def test_reproduces_trajectories_of_any_weights_with_rising_end(rng):
    worst = 0.0
    for _ in range(100):
        n = int(rng.integers(2, 10))
        W = rng.normal(size=n)
        W[-1] = abs(W[-1]) + 0.05
        r = np.concatenate([[0.0], np.cumsum(rng.uniform(0.1, 1.5, n - 1))])
        m = ModifiedPI(r=r, w=np.diff(W, prepend=0.0))
        x = random_input(rng, 300, span=2 * r[-1] + 2)
        target = m(x)
        worst = max(worst, ExactInverse(m).solve(target).max_error / np.ptp(target))
    assert worst < 1e-9


def test_well_conditioned_equals_eq13(rng):
    for _ in range(20):
        m = random_model(rng, well_conditioned=True)
        x = random_input(rng, 300, span=2 * m.r[-1] + 2) + m.x_offset
        target = m(x)
        np.testing.assert_allclose(ExactInverse(m)(target), m.inverse()(target), atol=1e-9)


def test_unreachable_target_gives_nearest_output():
    m = ModifiedPI(r=[0.0, 1.0], w=[0.6, 0.4])
    target = np.array([0.5, 3.0, 50.0, 2.0])
    res = ExactInverse(m, x_min=-1.0, x_max=4.0).solve(target)
    assert res.x[2] == pytest.approx(4.0)  # the bound
    assert res.output[2] == pytest.approx(m(np.r_[0.5 / 0.6, 3.4, 4.0])[2])
    assert abs(res.error[3]) < 1e-12 and abs(res.error[0]) < 1e-12


def test_chunked_equals_whole(rng):
    m, _ = random_pattern_model(rng)
    target = m(segments_input(rng, m.r[-1]))
    inv = ExactInverse(m)
    whole = inv(target)
    parts, state = [], None
    for chunk in np.array_split(target, 5):
        xk, state = inv.run(chunk, state)
        parts.append(xk)
    np.testing.assert_array_equal(np.concatenate(parts), whole)


def test_invalid_input_raises():
    with pytest.raises(IllConditionedError, match="saturation is not increasing"):
        ExactInverse(ModifiedPI(r=[0, 1], w=[0.5, 0.5], d=[0, 1], ws=[1.0, -1.5]))
    with pytest.raises(ModelValidationError, match="below"):
        ExactInverse(chapter_model(), x_min=2.0, x_max=1.0)
    with pytest.raises(ModelValidationError, match="cannot be left by any input"):
        ExactInverse(ModifiedPI(r=[0, 1], w=[0.5, 0.5], y0=[0.0, 3.0]))
    with pytest.raises(ModelValidationError, match="`state`"):
        ExactInverse(chapter_model()).run([1.0], state=[0.0])


def test_a_models_delay_is_left_to_the_caller_and_creep_is_refused():
    """The exact inverse inverts the hysteresis: with a loop delay it gives the delay-free
    model's inverse (the model driven by it is the target, delayed), never NaN; creep is refused."""
    from pihyst.model._creep import Creep
    from pihyst.model._delay import delayed

    m = ModifiedPI(r=[0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2])
    md = m.replace(delay=2e-3)  # whole samples: then it commutes with the hysteresis exactly
    x = np.concatenate([np.linspace(0, 10, 101), np.linspace(10, 0, 101)[1:]] * 2)
    target = m(x)
    inv = ExactInverse(md, x_min=0.0, x_max=10.0)
    xi = inv(target)
    np.testing.assert_array_equal(xi, ExactInverse(m, x_min=0.0, x_max=10.0)(target))
    np.testing.assert_array_equal(inv.initial_state(), ExactInverse(m).initial_state())
    np.testing.assert_allclose(md(xi), delayed(target, md.delay, md.dt), atol=1e-9)
    np.testing.assert_array_equal(exact_inverse_reference(target, md, x_min=0.0, x_max=10.0)[0],
                                  exact_inverse_reference(target, m, x_min=0.0, x_max=10.0)[0])
    with pytest.raises(ModelValidationError, match="creep operator"):
        ExactInverse(m.replace(creep=Creep(tau=[5.0], w=[0.1])))
