"""Property tests (hypothesis) of the core: every valid model must satisfy these."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import pihyst
from pihyst.model import _kernels as kernels


@st.composite
def models(draw, well_conditioned=True):
    n = draw(st.integers(1, 10))
    m = draw(st.integers(1, 4))
    gaps = draw(st.lists(st.floats(0.05, 3.0), min_size=n - 1, max_size=n - 1))
    lo = 0.02 if well_conditioned else -2.0
    W = draw(st.lists(st.floats(lo, 3.0), min_size=n, max_size=n))
    dgaps = draw(st.lists(st.floats(0.1, 5.0), min_size=m - 1, max_size=m - 1))
    Ws = draw(st.lists(st.floats(0.05, 2.0), min_size=m, max_size=m))
    return pihyst.ModifiedPI(
        r=np.concatenate([[0.0], np.cumsum(gaps)]), w=np.diff(W, prepend=0.0),
        d=np.concatenate([[0.0], np.cumsum(dgaps)]), ws=np.diff(Ws, prepend=0.0),
        x_offset=draw(st.floats(-5, 5)), z_offset=draw(st.floats(-5, 5)),
    )


signals = st.lists(st.floats(-20, 20, allow_nan=False), min_size=1, max_size=300).map(np.array)


@settings(max_examples=80, deadline=None)
@given(models(), signals)
def test_inverse_after_forward_is_identity(model, x):
    z = model(x)
    back = model.inverse()(z)
    assert np.max(np.abs(back - x)) <= 1e-8 * max(1.0, np.max(np.abs(x)))
    assert np.max(np.abs(model(back) - z)) <= 1e-8 * max(1.0, np.max(np.abs(z)))


@settings(max_examples=80, deadline=None)
@given(models(well_conditioned=False), signals, st.integers(1, 299))
def test_streaming_equals_whole_signal(model, x, cut):
    cut = min(cut, x.size)
    a, state = model.run(x[:cut])
    b, _ = model.run(x[cut:], state)
    assert np.array_equal(np.concatenate([a, b]), model(x))


@settings(max_examples=80, deadline=None)
@given(signals, st.floats(0.0, 10.0), st.floats(-10, 10))
def test_play_stays_within_r_and_r0_is_identity(x, r, y0):
    y = pihyst.play(x, r, y0=y0)
    assert np.all(np.abs(y - x) <= r * (1 + 1e-12) + 1e-12)
    assert np.array_equal(pihyst.play(x, 0.0, y0=y0), x)


@settings(max_examples=60, deadline=None)
@given(models(well_conditioned=False), signals)
def test_kernel_equals_reference_loop(model, x):
    ref, _ = kernels.forward_reference(x, model.r, model.w, model.y0, model.d, model.ws,
                                       model.x_offset, model.z_offset)
    assert np.max(np.abs(model(x) - ref)) <= 1e-12 * max(1.0, np.max(np.abs(ref)))


@settings(max_examples=40, deadline=None)
@given(models(), signals, st.floats(0.0, 4.0), st.integers(0, 300),
       st.lists(st.floats(0.002, 5.0), min_size=0, max_size=3))
def test_delay_and_creep_chunked_equals_whole_and_inverse_is_exact(model, x, delay_samples, cut, taus):
    from pihyst.model._creep import Creep

    creep = Creep(taus, [0.01] * len(taus)) if taus else None
    m = model.replace(delay=delay_samples * model.dt, creep=creep)
    whole = m(x)
    a, s = m.run(x[:cut])
    b, _ = m.run(x[cut:], s)
    assert np.array_equal(np.concatenate([a, b]), whole)
    inv = m.inverse()
    plain = m.replace(delay=0.0)
    z = plain(x)
    assert np.max(np.abs(plain(inv(z, advance=False)) - z)) <= 1e-8 * max(1.0, np.max(np.abs(z)))
