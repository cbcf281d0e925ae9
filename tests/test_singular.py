"""Singularity-free domain (chapter section 6-7): diagnosis, eq. 23, Table 3/4 map, controller."""

import itertools

import numpy as np
import pytest

import pihyst
from pihyst import IllConditionedError, ModelValidationError, ModifiedPI
from pihyst.ill_conditioned._singularity_free import (
    SingularityFreePI,
    _map_kernel,
    diagnose,
    map_reference,
    play_part,
    transformed_slopes,
    transformed_weights,
)

from .c_driver import needs_cc, run_c

CHAPTER = dict(r=[0.0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2])


def chapter_model(**kw):
    return ModifiedPI(**CHAPTER, **kw)


def periodic(n_per_cycle: int, cycles: int, lo: float = 0.0, hi: float = 10.0, shape: str = "triangle"):
    t = np.arange(cycles * n_per_cycle) / n_per_cycle
    u = 1 - np.abs(2 * (t % 1) - 1) if shape == "triangle" else 0.5 - 0.5 * np.cos(2 * np.pi * t)
    return lo + (hi - lo) * u


def random_pattern_model(rng, *, n_neg=None, n_zero=None, well=False):
    """Slopes falling, then flat, then rising (the chapter's ill-conditioned shape)."""
    n = int(rng.integers(3, 10))
    if well:
        n_neg = n_zero = 0
    else:
        n_neg = int(rng.integers(0, 3)) if n_neg is None else n_neg
        n_zero = int(rng.integers(0, 3)) if n_zero is None else n_zero
        if n_neg + n_zero == 0:
            n_neg = 1
    n_neg = min(n_neg, n - 1)
    n_zero = min(n_zero, n - 1 - n_neg)
    W = np.concatenate(
        [-rng.uniform(0.05, 1, n_neg), np.zeros(n_zero), rng.uniform(0.05, 1, n - n_neg - n_zero)]
    )
    r = np.concatenate([[0.0], np.cumsum(rng.uniform(0.2, 1.5, n - 1))])
    return ModifiedPI(r=r, w=np.diff(W, prepend=0.0)), float(r[n_neg + n_zero])


# -- diagnosis ---------------------------------------------------------------------------------


def test_diagnose_chapter_example():
    c = diagnose(chapter_model())
    np.testing.assert_allclose(c.slopes, [-0.2, -0.1, 0.1, 0.3, 0.5, 0.7], atol=1e-15)
    assert c.negative == (0, 1) and c.zero == () and c.positive == (2, 3, 4, 5)
    assert c.turn_start == c.turn_end == 2.0
    assert c.turn_output == pytest.approx(-0.3)
    assert not c.eq13_usable and c.eq13_forceable
    assert c.pattern == "negative-zero-positive" and c.mapping_applicable
    assert "falls" in c.explanation and "turns at input 2" in c.explanation


def test_diagnose_zero_slope_and_offset():
    m = ModifiedPI(r=[0, 1, 2, 3], w=[-0.5, 0.5, 0.3, 0.2], x_offset=1.0)
    c = diagnose(m)
    assert c.negative == (0,) and c.zero == (1,) and c.positive == (2, 3)
    assert (c.turn_start, c.turn_end) == (2.0, 3.0)  # offset included
    assert not c.eq13_forceable and "flat" in c.explanation


def test_diagnose_well_conditioned_and_other_patterns():
    assert diagnose(ModifiedPI(r=[0, 1], w=[0.6, 0.4])).pattern == "well-conditioned"
    other = diagnose(ModifiedPI(r=[0, 1, 2], w=[0.5, -0.8, 0.6]))
    assert other.pattern == "other" and not other.mapping_applicable and "exact inverse" in other.explanation
    sat = diagnose(ModifiedPI(r=[0, 1], w=[0.6, 0.4], d=[0, 1], ws=[1.0, -1.5]))
    assert sat.saturation_nonpositive == (1,) and not sat.mapping_applicable and not sat.eq13_usable


# -- eq. 23 and the breakpoints --------------------------------------------------------------


def test_transformed_slopes_eq23():
    np.testing.assert_allclose(transformed_slopes([-0.2, -0.1, 0.0, 0.3], 0.05), [0.2, 0.1, 0.05, 0.3])
    w2 = transformed_weights(CHAPTER["w"], 1.0)
    np.testing.assert_allclose(w2, [0.2, -0.1, 0.0, 0.2, 0.2, 0.2], atol=1e-15)
    # the cumsum rounding residue of an exact zero slope counts as zero
    np.testing.assert_allclose(transformed_slopes(np.cumsum([-0.2, 0.1, 0.1, 0.4]), 0.7)[2], 0.7)


def test_breakpoints_chapter_example_follow_table3():
    sf = SingularityFreePI(chapter_model(), x_max=10.0)
    bp = sf.breakpoints
    np.testing.assert_allclose(bp.x, [0, 2, 2, 10, 6, 6, 0, 4, 4])
    a, b = bp.a, bp.b
    # Table 3's segment equations hold between consecutive points (slopes -1, +1, vertical)
    assert b[1] == pytest.approx(-a[1])  # eq. 25
    assert b[3] == pytest.approx(a[3] + b[2] - a[2])  # eq. 27
    assert b[4] == pytest.approx(-a[4] + b[3] + a[3])  # eq. 28
    assert b[6] == pytest.approx(a[6] + b[5] - a[5])  # eq. 30
    assert b[7] == pytest.approx(-a[7] + b[6] + a[6])  # eq. 31
    assert sf.offset == pytest.approx(b[2] - a[2]) and b[5] - a[5] == pytest.approx(-sf.offset)
    # the points are the loop's extremes: a1 the loading minimum, a4 and a7 the loop's extremes
    y = play_part(sf.model)(periodic(1000, 3))
    assert a[1] == pytest.approx(-0.3) and a[4] == pytest.approx(y[1000:].max())
    assert a[7] == pytest.approx(y[1000:].min())


# -- the chapter's property (Fig. 22) ----------------------------------------------------------


@pytest.mark.parametrize("shape", ["triangle", "sine"])
@pytest.mark.parametrize("n", [100, 137, 1000])
def test_chapter_example_mapping_reproduces_loop(shape, n):
    m = chapter_model()
    x = periodic(n, 4, shape=shape)
    y = m(x)
    span = np.ptp(y)
    sf = SingularityFreePI(m, x_max=10.0)
    err = np.abs(m(sf(y)) - y)
    assert err[n:].max() < 1e-6 * span
    # eq. 13 alone (forced) is far off: about 59 % of the range
    forced = np.abs(m(m.inverse(force=True)(y)) - y)
    assert forced[n:].max() > 0.5 * span


def test_chapter_example_inverse_is_the_reflection():
    m = chapter_model()
    x = periodic(100, 3)
    sf = SingularityFreePI(m, x_max=10.0)
    xc = sf(m(x))
    # sampled at the corners, the controller's input is the input that made the loop:
    # the inverse curve (y, x) is the forward curve (x, y) reflected across y = x
    np.testing.assert_allclose(xc, x, atol=1e-12)
    # and the map's z is the transformed model's output along the loop (Fig. 21)
    z, _ = sf.transform(m(x))
    np.testing.assert_allclose(z, sf.transformed(x), atol=1e-12)


def test_zero_slopes_map_differs_only_on_vertical_segments():
    m = ModifiedPI(r=[0, 1, 2, 3, 4], w=[-0.3, 0.3, 0.4, 0.2, 0.1])  # W = -.3, 0, .4, .6, .7
    x = periodic(200, 3, hi=8.0)
    y = m(x)
    sf = SingularityFreePI(m, x_max=8.0, c=0.25)
    z, _ = sf.transform(y)
    ztrue = sf.transformed(x)
    still = np.abs(np.diff(y)) < 1e-12
    flat = np.r_[still, False] | np.r_[False, still]  # y stands still: a vertical segment of Fig. 21
    assert np.abs(z - ztrue)[~flat].max() < 1e-12 and np.abs(z - ztrue)[flat].max() > 0.01
    assert np.abs(m(sf(y)) - y).max() < 1e-12 * np.ptp(y)


def test_well_conditioned_map_is_identity_and_inverse_is_eq13(rng):
    for _ in range(10):
        m, _ = random_pattern_model(rng, well=True)
        m = m.replace(d=[0.0, 2.0], ws=[1.0, -0.4])
        x = periodic(150, 3, hi=2 * m.r[-1] + 1)
        target = m(x)
        sf = SingularityFreePI(m, x_max=x.max())
        z, _ = sf.transform(sf.desired_play_output(target))
        np.testing.assert_allclose(z, play_part(m)(x), atol=1e-12)
        np.testing.assert_allclose(sf(target), m.inverse()(target), atol=1e-10)


def test_random_ill_conditioned_loops_exact_parameters(rng):
    """Seeded sweep: with the loop's own bounds the map is exact from the first sample."""
    worst = 0.0
    for k in range(60):
        m, x2 = random_pattern_model(rng)
        n = int(rng.integers(40, 300))
        lo = 0.0 if k % 3 == 0 else rng.uniform(0, x2)
        hi = lo + max(2 * x2 + 0.5, rng.uniform(1, 2) * m.r[-1])
        x = periodic(n, 3, lo=lo, hi=hi, shape="triangle" if k % 2 else "sine")
        y = m(x)
        sf = SingularityFreePI(m, x_max=x.max(), x_min=x.min(), c=float(rng.uniform(0.1, 2)))
        worst = max(worst, np.abs(m(sf(y)) - y).max() / np.ptp(y))
    assert worst < 1e-9


def test_random_ill_conditioned_loops_learn_the_turns(rng):
    """Nominal bounds that miss the sampled loop (offset, turns between samples): the turns
    learned from the first loop's extremes make the rest exact (Masing re-anchoring)."""
    worst = 0.0
    for k in range(60):
        m, x2 = random_pattern_model(rng)
        n = int(rng.integers(40, 300)) | 1
        x_max = max(2 * x2 + 1.0, rng.uniform(1, 2) * m.r[-1])
        lo, hi = rng.uniform(0, 0.15) * x_max, rng.uniform(0.9, 1.0) * x_max
        if hi - lo <= 2 * x2:
            lo, hi = 0.0, x_max
        x = periodic(n, 4, lo=lo, hi=hi, shape="triangle" if k % 2 else "sine")
        y = m(x)
        sf = SingularityFreePI(m, x_max=x_max, c=1.0)
        worst = max(worst, np.abs(m(sf(y)) - y)[2 * n :].max() / np.ptp(y))
    assert worst < 1e-9


def test_amplitude_change_breaks_the_mapping():
    m = chapter_model()
    x = np.concatenate([periodic(100, 2), periodic(100, 2, hi=14.0)])
    y = m(x)
    err = np.abs(m(SingularityFreePI(m, x_max=10.0)(y)) - y)
    assert err[:200].max() < 1e-12 and err[200:].max() > 0.01 * np.ptp(y)


# -- kernel vs reference, streaming ----------------------------------------------------------


def test_map_kernel_matches_reference_loop(rng):
    for k in range(30):
        m, x2 = random_pattern_model(rng)
        x_max = max(2 * x2 + 1.0, 1.5 * m.r[-1])
        n = int(rng.integers(30, 200))
        x = periodic(n, 3, hi=x_max * rng.uniform(0.8, 1.2), shape="sine" if k % 2 else "triangle")
        x = x + rng.normal(0, 0.01 * x_max, x.size) * (k % 3 == 0)
        sf = SingularityFreePI(m, x_max=x_max)
        y = m(x)
        st = sf.initial_state()[:9]
        nan = np.full(y.size, np.nan)
        z_ref, st_ref = map_reference(y, nan, *sf.mapping_constants, st)
        z = np.empty_like(y)
        st_k = st.copy()
        _map_kernel(y, nan, *sf.mapping_constants, st_k, z)
        np.testing.assert_allclose(z, z_ref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(st_k, st_ref, rtol=0, atol=1e-12)


def test_chunked_equals_whole():
    m = chapter_model(d=[0.0, 2.0], ws=[1.0, 0.5], x_offset=0.5, z_offset=-1.0)
    target = m(periodic(97, 3, lo=0.5, hi=10.5, shape="sine"))
    sf = SingularityFreePI(m, x_max=10.5)
    whole = sf(target)
    parts, state = [], None
    for chunk in np.array_split(target, 7):
        xk, state = sf.run(chunk, state)
        parts.append(xk)
    np.testing.assert_array_equal(np.concatenate(parts), whole)
    # with the saturation inverted first, the full model follows the target
    assert np.abs(m(whole) - target)[97:].max() < 1e-9 * np.ptp(target)


# -- degenerate input --------------------------------------------------------------------------


def test_degenerate_models_raise_clear_errors():
    with pytest.raises(IllConditionedError, match="No slope is positive"):
        SingularityFreePI(ModifiedPI(r=[0, 1, 2], w=[-0.2, -0.1, 0.1]), x_max=5.0)
    with pytest.raises(IllConditionedError, match="last slope is zero"):
        SingularityFreePI(ModifiedPI(r=[0, 1, 2], w=[-0.2, 0.5, -0.3]), x_max=5.0)
    with pytest.raises(IllConditionedError, match="change sign more than once"):
        SingularityFreePI(ModifiedPI(r=[0, 1, 2], w=[0.5, -0.8, 0.6]), x_max=5.0)
    with pytest.raises(IllConditionedError, match="saturation is not increasing"):
        SingularityFreePI(chapter_model(d=[0, 1], ws=[1.0, -2.0]), x_max=10.0)
    for c in (0.0, -1.0, float("nan")):
        with pytest.raises(ModelValidationError, match="`c`"):
            SingularityFreePI(chapter_model(), x_max=10.0, c=c)
    with pytest.raises(ModelValidationError, match="too small"):
        SingularityFreePI(chapter_model(), x_max=3.0)
    with pytest.raises(ModelValidationError, match="de-energised"):
        SingularityFreePI(chapter_model(y0=[0, 0.5, 0, 0, 0, 0]), x_max=10.0)
    with pytest.raises(ModelValidationError, match="ModifiedPI"):
        SingularityFreePI(chapter_model().inverse(force=True), x_max=10.0)


def test_error_is_a_value_error():
    with pytest.raises(ValueError):
        SingularityFreePI(ModifiedPI(r=[0, 1], w=[-0.2, -0.1]), x_max=5.0)


# -- model files ---------------------------------------------------------------------------------


def test_model_file_round_trip(tmp_path):
    m = chapter_model(d=[0.0, 3.0], ws=[1.0, 0.2], x_offset=0.25, z_offset=0.5, dt=2e-3)
    sf = SingularityFreePI(m, x_max=10.25, c=0.3)
    assert "singularity-free-pi" in pihyst.files.modelfile.kinds()
    path = pihyst.save(sf, tmp_path / "sf.json")
    back = pihyst.load(path)
    assert isinstance(back, SingularityFreePI)
    assert (back.c, back.x_min, back.x_max, back.model.dt) == (0.3, 0.25, 10.25, 2e-3)
    target = m(periodic(50, 2, lo=0.25, hi=10.25))
    np.testing.assert_array_equal(back(target), sf(target))
    doc = pihyst.files.modelfile.model_to_dict(sf)
    doc["c"] = -1
    with pytest.raises(pihyst.ModelFileError, match="`c`"):
        pihyst.files.modelfile.model_from_dict(doc)


# -- C export ------------------------------------------------------------------------------------

DRIVER = r"""
#include <stdio.h>
#include "sf.h"
int main(void) {
    sfc_state st;
    sfc_init(&st);
    double v;
    while (scanf("%lf", &v) == 1) {
        double x = sfc_inverse_step(&st, v);
        printf("%.17g %.17g\n", x, sfc_forward_step(&st, x));
    }
    return 0;
}
"""


@needs_cc
def test_c_export_matches_python(tmp_path, rng):
    from pihyst.files.export import export_c

    models = [(chapter_model(d=[0.0, 2.0], ws=[1.0, 0.4], x_offset=0.5, z_offset=0.1), 10.5, 137)]
    for _ in range(3):
        m, x2 = random_pattern_model(rng)
        models.append((m, max(2 * x2 + 1.0, 1.5 * m.r[-1]), int(rng.integers(50, 200))))
    for m, x_max, n in models:
        sf = SingularityFreePI(m, x_max=x_max, c=0.3)
        target = m(periodic(n, 3, lo=m.x_offset, hi=x_max, shape="sine"))
        got = run_c(tmp_path, "sf.h", export_c(sf, prefix="sfc"), DRIVER,
                    (repr(float(v)) for v in target))
        x_py = sf(target)
        assert got.shape == (target.size, 2)
        assert np.max(np.abs(got[:, 0] - x_py)) <= 1e-9
        assert np.max(np.abs(got[:, 1] - m(x_py))) <= 1e-9
        assert np.max(np.abs(got[:, 1] - target)[n:]) <= 1e-9 * np.ptp(target)


def test_planned_turns_handle_amplitude_changes(rng):
    """A feedforward controller knows the whole trajectory: with the input turns planned from its
    extremes the mapping holds for swings of any amplitude (but not for tiny minor loops)."""
    m = chapter_model()
    pts = [0.0, 10.0, 3.0, 14.0, 0.5, 8.0, 1.0, 12.0, 2.0]
    x = np.concatenate([np.linspace(a, b, 60, endpoint=False) for a, b in itertools.pairwise(pts)])
    y = m(x)
    sf = SingularityFreePI(m, x_max=10.0)
    assert np.abs(m(sf(y, plan=True)) - y).max() < 1e-9 * np.ptp(y)
    assert np.abs(m(sf(y)) - y).max() > 0.01 * np.ptp(y)
    worst = 0.0
    for _ in range(40):
        m, x2 = random_pattern_model(rng)
        pts = np.cumsum(rng.uniform(2 * x2 + 0.2, 2 * x2 + 6, 10) * np.resize([1, -1], 10)) + 20
        x = np.concatenate([np.linspace(a, b, int(rng.integers(20, 80)), endpoint=False)
                            for a, b in itertools.pairwise(np.r_[0.0, pts])])
        y = m(x)
        sf = SingularityFreePI(m, x_max=float(pts[0]))
        worst = max(worst, np.abs(m(sf(y, plan=True)) - y).max() / np.ptp(y))
    assert worst < 1e-9
    tiny = np.r_[np.linspace(0, 5, 50), np.linspace(5, 4.9, 3), np.linspace(4.9, 8, 30)]
    with pytest.raises(IllConditionedError, match="smaller than the mirror depth"):
        SingularityFreePI(chapter_model(), x_max=10.0)(tiny, plan=True)


def test_mapping_constants_and_saturation_inverse_are_public_and_consistent():
    m = ModifiedPI(r=[0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2], d=[0.0, 0.8], ws=[1.0, 0.5])
    sf = SingularityFreePI(m, x_max=10.0)
    m1, D, has_mirror, band = sf.mapping_constants
    x1 = sf.breakpoints.x[1]  # where the loading curve stops falling (eq. 22)
    assert x1 == 2.0 and m1 == float(pihyst.model.loading_curve(x1, m.r, m.w)) < 0  # phi(x1)
    assert D == sf.offset and sf.mirror_depth == -2.0 * m1 and has_mirror and 0 < band < 1e-6
    dp, wsp = pihyst.model.invert_saturation(m.d, m.ws)
    assert np.array_equal(sf.saturation_inverse[0], dp) and np.array_equal(sf.saturation_inverse[1], wsp)
    y = np.linspace(0.0, 3.0, 7)
    assert np.allclose(sf.desired_play_output(pihyst.model.saturation(y, m.d, m.ws) + m.z_offset), y)
