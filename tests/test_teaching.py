"""Teaching figure data (chapter Fig. 16-22): shapes, labels and the properties they show."""

import numpy as np
import pytest

from pihyst import ModelValidationError, ModifiedPI
from pihyst.ill_conditioned._teaching_examples import (
    Curve,
    all_figures,
    chapter_example,
    fig16_loading_curve,
    fig17_eq13_inverse,
    fig21_z_against_y,
    fig22_inverse_through_mapping,
    loop_excitation,
)


def test_all_figures_are_plain_arrays_with_labels():
    figs = all_figures(chapter_example(), loop_excitation(10.0))
    assert sorted(figs) == ["fig16", "fig17", "fig18", "fig20", "fig21", "fig22"]
    for f in figs.values():
        assert f.title and f.x_label and f.y_label and f.curves
        for c in f.curves:
            assert isinstance(c.x, np.ndarray) and c.x.shape == c.y.shape and c.label
            assert np.all(np.isfinite(c.x)) and np.all(np.isfinite(c.y))
    pts = figs["fig20"].points
    assert len(pts) == 18 and pts[3].label.startswith("x3") and pts[3].x == 10.0


def test_fig16_marks_the_minimum():
    f = fig16_loading_curve(chapter_example(), loop_excitation(10.0))
    c, p = f.curves[0], f.points[0]
    assert (p.x, p.y) == pytest.approx((2.0, -0.3))
    assert c.y.min() == pytest.approx(p.y) and c.x[np.argmin(c.y)] == pytest.approx(p.x, abs=0.06)


def test_fig17_eq13_is_not_the_reflection_unless_well_conditioned():
    bad = fig17_eq13_inverse(chapter_example(), loop_excitation(10.0))
    reflection, eq13 = bad.curves[1], bad.curves[2]
    np.testing.assert_array_equal(eq13.x, reflection.x)
    assert np.abs(eq13.y - reflection.y).max() == pytest.approx(11 / 3)  # 3.67 V off at the start
    good = fig17_eq13_inverse(ModifiedPI(r=[0, 1, 2], w=[0.5, 0.3, 0.2]), loop_excitation(6.0))
    np.testing.assert_allclose(good.curves[2].y, good.curves[1].y, atol=1e-12)
    flat = fig17_eq13_inverse(ModifiedPI(r=[0, 1, 2], w=[-0.5, 0.5, 0.4]), loop_excitation(6.0))
    assert len(flat.curves) == 3 and "divides by zero" in flat.note


def test_fig21_slopes_are_plus_minus_one_or_vertical():
    m = ModifiedPI(r=[0, 1, 2, 3], w=[-0.3, 0.3, 0.4, 0.2])  # a falling and a flat interval
    f = fig21_z_against_y(m, loop_excitation(7.0, n_per_cycle=140))
    c = f.curves[0]
    dy, dz = np.diff(c.x), np.diff(c.y)
    moving = np.abs(dy) > 1e-12
    np.testing.assert_allclose(np.abs(dz[moving] / dy[moving]), 1.0, atol=1e-9)
    assert np.any(~moving & (np.abs(dz) > 1e-6))  # vertical segments exist
    # the map agrees with the true z except on the vertical segments
    off = np.abs(f.curves[1].y - c.y) > 1e-12
    assert np.all(np.abs(np.diff(c.x))[np.flatnonzero(off[1:])] < 1e-12)


def test_fig22_is_the_reflection():
    x = loop_excitation(10.0, cycles=3)
    f = fig22_inverse_through_mapping(chapter_example(), x)
    forward, inverse = f.curves[0], f.curves[1]
    np.testing.assert_allclose(inverse.x, forward.y)
    np.testing.assert_allclose(inverse.y, forward.x, atol=1e-12)


def test_invalid_arguments():
    with pytest.raises(ModelValidationError):
        loop_excitation(0.0)
    with pytest.raises(ModelValidationError):
        loop_excitation(5.0, cycles=0)
    with pytest.raises(ModelValidationError, match="lengths differ"):
        Curve([0, 1], [0], "bad")
