"""Loop delay on every model kind (docs/delay-and-creep.md): delay 0 is bit for bit the old
model, the predictor is causal, chunked runs equal whole runs, and the advanced inverse
compensates the delay with an error that shrinks with the sampling rate."""

from pathlib import Path

import numpy as np
import pytest

import pihyst
from pihyst.errors import ModelValidationError
from pihyst.ill_conditioned._singularity_free import SingularityFreePI
from pihyst.model import _kernels as kernels
from pihyst.model._creep import Creep
from pihyst.model._delay import PREDICTOR_HISTORY, delayed, history_length, predict_ahead, predictor_history

from .conftest import random_input, random_model

REF = Path(__file__).parent / "data" / "pre_delay_outputs.npz"


def test_delay_zero_reproduces_the_outputs_of_the_code_before_delay_and_creep():
    # tests/data/pre_delay_outputs.npz was computed by the commit before delay and creep existed,
    # with the same seeded models and inputs. Forward outputs are compared bit for bit. The
    # inverses are compared to rounding: since then eq. 13's parameters are computed by cumulative
    # sums (linear in the number of thresholds) instead of the printed double sums, which moves
    # them by at most a few ulps.
    ref = np.load(REF)

    def same(a, b):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(1.0, float(np.max(np.abs(b)))))

    rng = np.random.default_rng(2024)
    for i in range(6):
        m = random_model(rng)
        x = random_input(rng, 800)
        z = m(x)
        assert np.array_equal(z, ref[f"fwd{i}"]), i
        same(m.replace(delay=0.0, creep=None).inverse()(z), ref[f"inv{i}"])
        c = rng.uniform(0, 3e-4, m.n_play)
        rm = pihyst.RateDependentPI.from_rate_independent(m, c, v_max=5000.0)
        assert np.array_equal(rm(x), ref[f"rfwd{i}"]), i
        same(rm.inverse()(rm(x)), ref[f"rinv{i}"])
    m = pihyst.ModifiedPI(r=[0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2])
    x = np.concatenate([np.linspace(0, 10, 101), np.linspace(10, 0, 101)[1:]] * 2)
    same(SingularityFreePI(m, x_max=10.0)(m(x)), ref["sf"])


def test_delay_zero_state_is_the_play_state_and_runs_the_plain_kernel(rng):
    m = random_model(rng)
    x = random_input(rng, 500)
    assert np.array_equal(m.initial_state(), m.y0)
    out = np.empty(x.size)
    kernels.forward(x, m.r, m.w, np.array(m.y0), m.d, m.ws, m.x_offset, m.z_offset, out)
    assert np.array_equal(m(x), out)
    assert np.array_equal(m.inverse().initial_state(), m.inverse().y0)


@pytest.mark.parametrize("delay_samples", [1.0, 3.0, 0.4, 2.7])
def test_forward_plays_on_the_delayed_input(rng, delay_samples):
    m = random_model(rng)
    dt = m.dt
    md = m.replace(delay=delay_samples * dt)
    x = random_input(rng, 600)
    assert np.array_equal(md(x), m(delayed(x, md.delay, dt)))


def test_whole_sample_delay_commutes_with_the_hysteresis(rng):
    for _ in range(5):
        m = random_model(rng)
        md = m.replace(delay=3 * m.dt)
        z = m(random_input(rng, 700))
        x = md.inverse()(z, advance=False)
        assert np.max(np.abs(md(x) - delayed(z, md.delay, md.dt))) <= 1e-9


def test_fractional_delay_through_the_pure_inverse_is_the_delayed_trajectory_to_second_order(rng):
    # Interpolating the input between samples and interpolating the output differ by
    # f(1 - f)/2 dt^2 times the curvature on the branches and by more at the loop's corners;
    # the difference falls with dt (measured: 8.3e-4 at 1 kHz, 2.7e-4 at 4 kHz on a span of 8.3).
    errs = []
    for n in (1000, 4000):
        t = np.linspace(0.0, 1.0, n)
        m = random_model(np.random.default_rng(5)).replace(dt=float(t[1] - t[0]))
        md = m.replace(delay=10e-3)
        z = m(6 + 5 * np.sin(2 * np.pi * 3 * t))
        x = md.inverse()(z, advance=False)
        errs.append(np.max(np.abs(md(x) - delayed(z, md.delay, md.dt))))
    assert errs[1] < errs[0] / 3 and errs[1] < 1e-2, errs


def test_predictor_is_causal(rng):
    m = random_model(rng)
    rate = pihyst.RateDependentPI.from_rate_independent(m.replace(delay=1.6e-3), np.zeros(m.n_play))
    sf = SingularityFreePI(pihyst.ModifiedPI(r=[0, 1, 2], w=[0.5, 0.2, 0.3], delay=2e-3), x_max=12.0)
    for model in (m.replace(delay=2.3 * m.dt).inverse(), rate.inverse(), sf):
        z = m(random_input(rng, 400))
        z2 = z.copy()
        z2[200:] += rng.normal(0, 1.0, 200)
        a, b = model(z), model(z2)
        assert np.array_equal(a[:200], b[:200])
        assert not np.array_equal(a[200:], b[200:])


def test_predict_ahead_is_exact_on_a_quadratic_after_two_samples():
    # Dyadic coefficients and q: every operation is exact, so the prediction is bit for bit.
    k = np.arange(40.0)
    quad = lambda t: 3.0 - 0.25 * t + 0.125 * t * t  # noqa: E731
    for q in (0.5, 1.25, 4.0):
        zhat = predict_ahead(quad(k), q * 1e-3, 1e-3)
        assert np.array_equal(zhat[2:], quad(k + q)[2:]), q
        assert zhat[0] == quad(0.0)  # from rest: the first command is z(0), as before
        # with the true history the first two are exact too
        assert np.array_equal(predict_ahead(quad(k), q * 1e-3, 1e-3, (quad(-2.0), quad(-1.0))), quad(k + q))
    # Any q: exact to rounding.
    z = 1.7 + 0.31 * k - 0.023 * k * k
    q = 0.893
    exact = 1.7 + 0.31 * (k + q) - 0.023 * (k + q) ** 2
    np.testing.assert_allclose(predict_ahead(z, q * 1e-3, 1e-3)[2:], exact[2:], rtol=0, atol=1e-12)


@pytest.mark.parametrize("q", [0.4, 0.893, 2.5, 4.0])
def test_predict_ahead_error_is_the_lagrange_remainder(q):
    # |z(k + q) - zhat(k)| <= q(q+1)(q+2)/6 dt^3 max|z'''|, and on a sine the bound is reached.
    dt, f, a = 1e-3, 19.0, 6.25
    w = 2 * np.pi * f
    t = np.arange(2000) * dt
    z = a * np.sin(w * t)
    err = np.abs(predict_ahead(z, q * dt, dt) - a * np.sin(w * (t + q * dt)))[2:]
    bound = q * (q + 1) * (q + 2) / 6 * dt**3 * a * w**3
    assert err.max() <= bound * (1 + 1e-6), (err.max(), bound)
    assert err.max() > 0.9 * bound, (err.max(), bound)
    # the first-order extrapolation it replaced misses that bound
    first = z + q * (z - np.concatenate([[z[0]], z[:-1]]))
    assert np.abs(first - a * np.sin(w * (t + q * dt)))[2:].max() > 3 * bound


def test_predict_ahead_at_rest_delay_zero_and_nyquist_gain():
    z = np.full(50, 2.75)
    assert np.array_equal(predict_ahead(z, 2.3e-3, 1e-3), z)
    x = np.random.default_rng(0).normal(size=30)
    assert predict_ahead(x, 0.0, 1e-3, (1.0, 2.0)) is x  # delay 0: the input itself
    # The gain at the Nyquist frequency, 1 + 4q + 2q^2 (module notes): 6.22 at q = 0.9, 49 at q = 4.
    alt = (-1.0) ** np.arange(20)
    for q, gain in ((0.9, 6.22), (4.0, 49.0)):
        zhat = predict_ahead(alt, q * 1e-3, 1e-3, (1.0, -1.0))
        np.testing.assert_allclose(zhat, gain * alt, rtol=1e-12)


def test_predict_ahead_in_chunks_equals_whole_with_the_two_sample_history(rng):
    z = np.cumsum(rng.normal(size=500))
    whole = predict_ahead(z, 2.6e-3, 1e-3)
    parts, h = [], None
    for a, b in ((0, 1), (1, 1), (1, 2), (2, 3), (3, 250), (250, 499), (499, 500)):
        parts.append(predict_ahead(z[a:b], 2.6e-3, 1e-3, h))
        h = predictor_history(z[a:b], h)
    assert np.array_equal(np.concatenate(parts), whole)
    assert np.array_equal(h, z[-2:]) and PREDICTOR_HISTORY == 2
    assert np.array_equal(predictor_history(z[:1]), [z[0], z[0]])  # at rest before the first
    # One number is z(-1) with the trajectory at rest there.
    assert np.array_equal(predict_ahead(z, 2.6e-3, 1e-3, 0.5), predict_ahead(z, 2.6e-3, 1e-3, (0.5, 0.5)))
    for bad in ((1.0, 2.0, 3.0), (np.nan, 1.0), (0.0, np.inf)):
        with pytest.raises(ModelValidationError, match="previous"):
            predict_ahead(z, 2.6e-3, 1e-3, bad)


def test_inverse_states_keep_the_predictors_two_previous_samples(rng):
    m = random_model(rng, n_play=4)
    creep = Creep([0.05], [0.02])
    rate = pihyst.RateDependentPI.from_rate_independent(m, np.full(4, 1e-5), v_max=5000.0)
    sf = SingularityFreePI(pihyst.ModifiedPI(r=[0, 1, 2], w=[0.5, 0.2, 0.3], delay=2e-3), x_max=12.0)
    z = m(random_input(rng, 60))
    models = {m.replace(delay=1.5e-3).inverse(): 4, m.replace(delay=1.5e-3, creep=creep).inverse(): 4 + 1,
              rate.replace(delay=1.5e-3).inverse(): 4 + 1, sf: 9 + 3}
    for model, n_before in models.items():
        s0 = model.initial_state()
        assert s0.size == n_before + 2 and np.all(np.isnan(s0[-2:])), type(model).__name__
        _, s = model.run(z)
        raw = z if not isinstance(model, SingularityFreePI) else model.run(z, advance=False)[0]
        assert np.array_equal(s[-2:], raw[-2:])  # the predictor's input, oldest first
        _, s1 = model.run(z[:1])
        assert np.array_equal(s1[-2:], [raw[0], raw[0]])  # at rest before the first sample
        assert s.size == s0.size and np.array_equal(model.run(z, s0)[1], s)
        half = s0.copy()
        half[-1] = 1.0
        with pytest.raises(ModelValidationError, match="predictor"):
            model.run(z, half)


def test_advanced_inverse_compensates_the_delay_with_error_shrinking_with_the_rate():
    # A delay of q = 2.5 samples. The desired trajectory is a PI output: smooth between the kinks
    # where a play starts moving, where the second-order predictor's error is the Lagrange
    # remainder q(q+1)(q+2)/6 dt^3 |z'''|; at a kink of slope change s it is about -q dt s, then
    # +q(q+1)/2 dt s at the next sample. Both fall with dt (measured rms 0.0080 at 2 kHz, 0.0012
    # at 8 kHz on a span of 9.4; the first-order predictor gave 0.0062 and 0.00078: a trajectory
    # with kinks is where the second-order one is worse).
    errs = []
    for n in (2000, 8000):
        t = np.linspace(0.0, 1.0, n, endpoint=False)
        base = random_model(np.random.default_rng(7), n_play=6).replace(dt=1.0 / n)
        md = base.replace(delay=2.5 / n)
        z = base(6 + 5 * np.sin(2 * np.pi * 2 * t))
        e = md(md.inverse()(z)) - z
        errs.append(np.sqrt(np.mean(e[n // 10 :] ** 2)))
    assert errs[1] < errs[0] / 2, errs
    assert errs[1] < 0.01 * np.ptp(z), errs


@pytest.mark.parametrize("kind", ["forward", "inverse", "rate", "rate-inverse"])
def test_chunked_equals_whole_with_delay_and_creep(rng, kind):
    m = random_model(rng).replace(delay=2.6e-3, creep=Creep([0.02, 0.5], [0.05, 0.02], [0.1, 0.0]))
    model = {
        "forward": m,
        "inverse": m.inverse(),
        "rate": pihyst.RateDependentPI.from_rate_independent(m, np.full(m.n_play, 1e-5), v_max=5000.0),
        "rate-inverse": pihyst.RateDependentPI.from_rate_independent(m, np.full(m.n_play, 1e-5),
                                                                     v_max=5000.0).inverse(),
    }[kind]
    x = random_input(rng, 900)
    whole = model(x)
    parts, s = [], None
    for a, b in ((0, 1), (1, 300), (300, 300), (300, 899), (899, 900)):
        y, s = model.run(x[a:b], s)
        parts.append(y)
    assert np.array_equal(np.concatenate(parts), whole)
    st = model.stepper()
    assert np.array_equal([st.step(v) for v in x], whole)
    y1, s1 = model.step(x[0], model.initial_state())
    assert y1 == whole[0]
    assert np.array_equal(s1, model.run(x[:1])[1])


def test_singularity_free_delay_is_a_causal_advance_of_the_command():
    m = pihyst.ModifiedPI(r=[0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2])
    errs = []
    for n in (101, 1001):
        x = np.concatenate([np.linspace(0, 10, n), np.linspace(10, 0, n)[1:]] * 3)
        md = m.replace(delay=2e-3)
        sf = SingularityFreePI(md, x_max=10.0)
        assert sf.delay == 2e-3
        assert np.max(np.abs(m(sf(m(x), advance=False)) - m(x))) < 1e-12
        errs.append(np.max(np.abs(md(sf(m(x))) - m(x))))
        whole = sf(m(x))
        parts, s = [], None
        for a, b in ((0, 1), (1, 2), (2, 150), (150, 150), (150, x.size)):
            xk, s = sf.run(m(x)[a:b], s)
            parts.append(xk)
        assert np.array_equal(np.concatenate(parts), whole)
    assert errs[1] < errs[0] / 5 and errs[1] < 0.05, errs
    with pytest.raises(ModelValidationError, match="creep"):
        SingularityFreePI(m.replace(creep=Creep([1.0], [0.1])), x_max=10.0)


def test_predict_ahead_matches_the_inverse_input():
    m = random_model(np.random.default_rng(3))
    md = m.replace(delay=1.7 * m.dt)
    z = m(random_input(np.random.default_rng(4), 300))
    assert np.array_equal(md.inverse()(z), m.inverse()(predict_ahead(z, md.delay, md.dt)))


def test_bad_delay_and_state_are_refused(rng):
    m = random_model(rng)
    for bad in (-1e-3, float("nan"), float("inf"), "1"):
        with pytest.raises(ModelValidationError, match="delay"):
            m.replace(delay=bad)
    md = m.replace(delay=2.5e-3)
    with pytest.raises(ModelValidationError, match="values"):
        md.run([0.0, 1.0], np.zeros(m.n_play))


def test_out_and_checked(rng):
    m = random_model(rng).replace(delay=1.5e-3)
    x = random_input(rng, 100)
    out = np.empty(100)
    got = m(x, out=out, checked=True)
    assert got is out and np.array_equal(out, m(x))
    with pytest.raises(ModelValidationError, match="out"):
        m(x, out=np.empty(99))
    with pytest.raises(ModelValidationError, match="finite"):
        m([0.0, np.nan], checked=True)  # a list is validated even with checked=True
    inv = m.inverse()
    assert np.array_equal(inv(x, out=np.empty(100), checked=True), inv(x))


def test_controllers_drive_the_inverse_with_the_delay_advance():
    from pihyst.experiments import _controllers as controllers

    m = random_model(np.random.default_rng(11), n_play=5)
    md = m.replace(delay=2e-3)
    z = m(random_input(np.random.default_rng(12), 400))
    ri = controllers.RateIndependent(md, 2.0)
    assert np.array_equal(ri.command(z, md.dt), md.inverse()(z) / 2.0)
    assert np.array_equal(controllers.RateIndependent(md, 2.0, advance=False).command(z, md.dt),
                          m.inverse()(z) / 2.0)
    assert np.array_equal(controllers.RateIndependent(m, 2.0).command(z, m.dt), m.inverse()(z) / 2.0)
    rm = pihyst.RateDependentPI.from_rate_independent(md, np.full(5, 1e-5), v_max=5000.0)
    rd = controllers.RateDependent(rm, 2.0)
    assert np.allclose(rd.command(z, md.dt), rm.inverse()(z) / 2.0, atol=1e-12)
    sfm = pihyst.ModifiedPI(r=[0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2], delay=2e-3)
    sf = SingularityFreePI(sfm, x_max=10.0)
    x = np.concatenate([np.linspace(0, 10, 101), np.linspace(10, 0, 101)[1:]] * 2)
    ctl = controllers.SingularityFree(sf, 2.0)
    assert np.array_equal(ctl.command(sfm.replace(delay=0.0)(x), sfm.dt), sf(sfm.replace(delay=0.0)(x)) / 2.0)


def test_first_order_predictor_is_exact_on_lines_and_chosen_by_the_controllers():
    from pihyst.errors import ControllerError
    from pihyst.experiments import _controllers as controllers

    # A triangle: first order is exact on its segments (the corner costs ceil(q) samples), where
    # second order overshoots each corner by q(q+1)/2 times the change of slope.
    q, dt = 1.5, 1e-3
    z = np.concatenate([np.linspace(0, 5, 51), np.linspace(5, 0, 51)[1:]])
    t = np.arange(z.size)
    exact = np.interp(t + q, t, z)  # the future, known here only to score
    one, two = (predict_ahead(z, q * dt, dt, order=k) for k in (1, 2))
    k = 50  # the corner
    far = (np.abs(t - k) > 3) & (t < z.size - 2)
    np.testing.assert_allclose(one[far & (t > 2)], exact[far & (t > 2)], atol=1e-12)
    assert np.max(np.abs(one - exact)) < np.max(np.abs(two - exact))
    # One sample past the corner the slope has changed by -0.2 per sample: first order is back on
    # the line, second order overshoots by q(q+1)/2 times that change.
    assert one[k + 1] == pytest.approx(exact[k + 1], abs=1e-12)
    assert two[k + 1] - exact[k + 1] == pytest.approx(-0.2 * q * (q + 1) / 2, rel=1e-9)
    np.testing.assert_array_equal(one, z + q * (z - np.concatenate([[z[0]], z[:-1]])))
    with pytest.raises(ModelValidationError, match="order"):
        predict_ahead(z, q * dt, dt, order=3)

    m = random_model(np.random.default_rng(11), n_play=5)
    md = m.replace(delay=2e-3)
    zd = m(random_input(np.random.default_rng(12), 400))
    for cls, model in ((controllers.RateIndependent, md),
                       (controllers.RateDependent,
                        pihyst.RateDependentPI.from_rate_independent(md, np.full(5, 1e-5), v_max=5000.0))):
        first = cls(model, 2.0, predictor="first-order").command(zd, md.dt)
        ahead = predict_ahead(zd, md.delay, md.dt, order=1)
        inv = model.inverse()
        if cls is controllers.RateIndependent:
            want = inv.run(ahead, advance=False)[0]
        else:
            want = inv.run(ahead, rate=controllers.desired_rate(ahead, md.dt), advance=False)[0]
        np.testing.assert_array_equal(first, np.asarray(want) / 2.0)
        assert not np.array_equal(first, cls(model, 2.0).command(zd, md.dt))
        np.testing.assert_array_equal(cls(model, 2.0, predictor="second-order").command(zd, md.dt),
                                      cls(model, 2.0).command(zd, md.dt))
        with pytest.raises(ControllerError, match="predictor"):
            cls(model, 2.0, predictor="clairvoyant")
    # Without a delay the predictor has nothing to do.
    plain = controllers.RateIndependent(m, 2.0, predictor="first-order").command(zd, m.dt)
    np.testing.assert_array_equal(plain, controllers.RateIndependent(m, 2.0).command(zd, m.dt))


def _models_of_every_kind(rng, delay, creep):
    m = random_model(rng).replace(delay=delay, creep=creep)
    rm = pihyst.RateDependentPI.from_rate_independent(m, np.full(m.n_play, 1e-5), v_max=5000.0)
    return {"forward": m, "inverse": m.inverse(), "rate": rm, "rate-inverse": rm.inverse()}


@pytest.mark.parametrize("delay", [0.0, 1e-3, 2.6e-3])
@pytest.mark.parametrize("with_creep", [False, True])
@pytest.mark.parametrize("kind", ["forward", "inverse", "rate", "rate-inverse"])
def test_state_layout_names_every_part_of_the_run_state(rng, delay, with_creep, kind):
    creep = Creep([0.02, 0.5], [0.05, 0.02], [0.1, -0.2]) if with_creep else None
    model = _models_of_every_kind(rng, delay, creep)[kind]
    layout = model.state_layout
    inverse = kind.endswith("inverse")
    s0 = model.initial_state()
    assert layout.size == s0.size == layout.base + layout.tail
    assert layout.base == model.n_play + kind.startswith("rate")
    assert model.is_plain == (delay == 0.0 and creep is None)
    assert layout.history == model.history_length == (0 if inverse else history_length(delay, model.dt))
    assert layout.predictor == (PREDICTOR_HISTORY if inverse and delay > 0 else 0)
    assert layout.creep == (0 if creep is None else creep.size)
    assert np.array_equal(s0[layout.creep_slice], [] if creep is None else creep.c0)
    assert np.all(np.isnan(s0[layout.history_slice])) and np.all(np.isnan(s0[layout.predictor_slice]))
    assert np.array_equal(model.creep_poles, [] if creep is None else creep.poles(model.dt))
    assert np.array_equal(model.creep_weights, [] if creep is None else creep.w)
    x = random_input(rng, 200)
    _, s = model.run(x)
    assert s.size == layout.size
    # the delay line keeps the last inputs, the predictor the last two samples it was given
    assert np.array_equal(s[layout.history_slice], x[x.size - layout.history :])
    assert np.array_equal(s[layout.predictor_slice], x[x.size - layout.predictor :])


@pytest.mark.parametrize("delay", [0.0, 2.6e-3])
@pytest.mark.parametrize("with_creep", [False, True])
def test_run_into_and_compiled_step_are_the_run_without_checks(rng, delay, with_creep):
    creep = Creep([0.02, 0.5], [0.05, 0.02]) if with_creep else None
    for kind, model in _models_of_every_kind(rng, delay, creep).items():
        x = random_input(rng, 300)
        want, s_want = model.run(x)
        s, out = model.initial_state(), np.empty(x.size)
        if kind == "rate-inverse":
            from pihyst.rate._kernels import MODE_DESIRED

            model.run_into(x, np.zeros(x.size), MODE_DESIRED, s, out)
        else:
            model.run_into(x, s, out)
            step = model.compiled_step(model.initial_state())
            assert (step is None) == (delay > 0 or with_creep), kind
            if step is not None:
                kernel, args = step
                assert np.array_equal([kernel(v, *args) for v in x], want), kind
        assert np.array_equal(out, want), kind
        assert np.array_equal(s, s_want, equal_nan=True), kind


def test_singularity_free_state_layout_is_map_state_play_states_and_predictor():
    m = pihyst.ModifiedPI(r=[0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2])
    for delay, npred in ((0.0, 0), (2.5e-3, PREDICTOR_HISTORY)):
        sf = SingularityFreePI(m, x_max=10.0, delay=delay)
        layout = sf.state_layout
        assert (layout.base, layout.creep, layout.history, layout.predictor) == (9 + m.n_play, 0, 0, npred)
        assert sf.initial_state().size == layout.size and sf.creep is None
        assert sf.is_plain == (delay == 0.0)
        # the predictor keeps the two previous commands before their advance
        x, s = sf.run(m(np.linspace(0, 10, 50)), advance=False)
        assert np.array_equal(s[layout.predictor_slice], x[x.size - npred :] if npred else [])
