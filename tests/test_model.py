"""The modified PI model (eq. 9), its inverse (eq. 11-14), state and streaming."""

import numpy as np
import pytest

import pihyst
from pihyst.errors import IllConditionedError, ModelValidationError
from pihyst.model import _kernels as kernels
from pihyst.model._modified import invert_play

from .conftest import random_input, random_model

CHAPTER_R = [0, 1, 2, 3, 4, 5]
CHAPTER_W = [-0.2, 0.1, 0.2, 0.2, 0.2, 0.2]


def test_chapter_worked_example_eq13():
    rp, wp, y0p = invert_play(CHAPTER_R, CHAPTER_W, np.zeros(6))
    assert np.allclose(wp, [-5, -5, 20, -6.6667, -1.3333, -0.5714], atol=5e-5)
    # The chapter prints r' = [0 -0.2 -0.3 0.1 0.6], dropping the fourth value; the formula gives six.
    assert np.allclose(rp, [0, -0.2, -0.3, -0.2, 0.1, 0.6], atol=1e-12)
    assert np.allclose(y0p, 0.0)


def test_chapter_example_is_ill_conditioned_and_forcing_gives_eq13():
    m = pihyst.ModifiedPI(r=CHAPTER_R, w=CHAPTER_W)
    assert not m.is_well_conditioned
    with pytest.raises(IllConditionedError) as e:
        m.inverse()
    msg = str(e.value)
    assert "W_h0 = -0.2" in msg and "W_h1 = -0.1" in msg and "force=True" in msg
    assert e.value.indices == (0, 1)
    inv = m.inverse(force=True)
    assert inv.forced
    assert np.allclose(inv.w, [-5, -5, 20, -6.6667, -1.3333, -0.5714], atol=5e-5)
    # Fig. 17: the forced "inverse" is not an inverse.
    x = 5 - 5 * np.cos(np.linspace(0, 6 * np.pi, 600))
    assert np.max(np.abs(m(inv(x)) - x)) > 0.5


def test_zero_slope_cannot_be_forced():
    m = pihyst.ModifiedPI(r=[0, 1, 2], w=[0.5, -0.5, 0.5])
    with pytest.raises(IllConditionedError, match="W_1 = 0"):
        m.inverse(force=True)


def test_inverse_after_forward_is_identity_on_random_models():
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(200):
        m = random_model(rng)
        x = random_input(rng, 800)
        z = m(x)
        x_back = m.inverse()(z)
        scale = max(np.ptp(x), 1.0)
        worst = max(worst, np.max(np.abs(x_back - x)) / scale)
        # and forward after inverse (eq. 11)
        assert np.max(np.abs(m(m.inverse()(z)) - z)) <= 1e-9 * max(np.ptp(z), 1.0)
    assert worst <= 1e-9


def test_inverse_of_inverse_is_the_model():
    rng = np.random.default_rng(3)
    for _ in range(50):
        m = random_model(rng)
        back = m.inverse().inverse()
        for name in ("r", "w", "y0", "d", "ws"):
            assert np.allclose(getattr(back, name), getattr(m, name), atol=1e-10), name


def test_streaming_equals_whole_signal():
    rng = np.random.default_rng(11)
    for _ in range(30):
        m = random_model(rng)
        x = random_input(rng, 1000)
        whole = m(x)
        # chunks of random sizes
        cuts = np.sort(rng.choice(np.arange(1, x.size), 7, replace=False))
        state, parts = None, []
        for chunk in np.split(x, cuts):
            out, state = m.run(chunk, state)
            parts.append(out)
        assert np.array_equal(np.concatenate(parts), whole)
        # sample by sample, pure step
        state, steps = m.initial_state(), []
        for v in x[:200]:
            out, state = m.step(v, state)
            steps.append(out)
        assert np.array_equal(np.array(steps), whole[:200])
        # stepper (real-time path), inverse model
        inv = m.inverse()
        st = inv.stepper()
        z = whole
        assert np.array_equal(np.array([st.step(v) for v in z]), inv(z))


def test_step_does_not_modify_the_given_state():
    m = pihyst.ModifiedPI(r=[0, 1], w=[1.0, 0.5])
    s = m.initial_state()
    m.step(3.0, s)
    assert np.array_equal(s, [0.0, 0.0])


def test_fast_kernel_equals_reference_loop():
    rng = np.random.default_rng(5)
    for _ in range(40):
        m = random_model(rng, well_conditioned=bool(rng.random() < 0.5))
        x = random_input(rng, 3000)
        ref, s_ref = kernels.forward_reference(x, m.r, m.w, m.y0, m.d, m.ws, m.x_offset, m.z_offset)
        fast, s_fast = m.run(x)
        assert np.max(np.abs(fast - ref)) <= 1e-12 * max(1.0, np.max(np.abs(ref)))
        assert np.allclose(s_fast, s_ref, atol=1e-12)


def test_classical_pi_equals_pi_operator():
    rng = np.random.default_rng(1)
    x = random_input(rng)
    m = pihyst.ModifiedPI.classical(r=[0, 0.5, 1.0], w=[0.7, 0.2, 0.1])
    assert np.allclose(m(x), pihyst.pi(x, [0, 0.5, 1.0], [0.7, 0.2, 0.1]), atol=1e-13)


def test_model_is_frozen():
    m = pihyst.ModifiedPI(r=[0, 1], w=[1.0, 0.5])
    with pytest.raises(AttributeError):
        m.r = np.zeros(2)
    with pytest.raises(ValueError):
        m.w[0] = 3.0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"r": [0, 2, 1], "w": [1, 1, 1]}, "strictly increasing; got"),
        ({"r": [0.5, 1], "w": [1, 1]}, "must start at 0"),
        ({"r": [0, 1], "w": [1]}, "same length"),
        ({"r": [0, 1], "w": [1, np.nan]}, "finite"),
        ({"r": [0, 1], "w": [1, 1], "y0": [0]}, "same length"),
        ({"r": [0, 1], "w": [1, 1], "d": [0, 1], "ws": [1]}, "same length"),
        ({"r": [0, 1], "w": [1, 1], "d": [0, 3, 2], "ws": [1, 1, 1]}, "strictly increasing"),
        ({"r": [0, 1], "w": [1, 1], "dt": 0.0}, "positive"),
        ({"r": [0, 1], "w": [1, 1], "dt": np.inf}, "finite"),
        ({"r": [], "w": []}, "at least 1"),
    ],
)
def test_invalid_models_cannot_exist(kwargs, match):
    with pytest.raises(ModelValidationError, match=match):
        pihyst.ModifiedPI(**kwargs)


def test_bad_state_rejected():
    m = pihyst.ModifiedPI(r=[0, 1], w=[1.0, 0.5])
    with pytest.raises(ModelValidationError, match="one value per play operator"):
        m.run([1.0], state=[0.0])


MODEL_CORE_FILES = [
    "model/_creep.py", "model/_delay.py", "model/_delay_state.py", "model/_kernels.py",
    "model/_modified.py", "model/_operators.py", "rate/_model.py", "rate/_kernels.py",
    "ill_conditioned/_singularity_free.py", "ill_conditioned/_exact_inverse.py",
    "ill_conditioned/_conditioning.py", "experiments/_runner.py", "experiments/_background.py",
]


def foreign_private_reads(source: str) -> list[str]:
    """``obj._name`` where ``obj`` is not ``self`` or ``cls`` (dunders excepted)."""
    import ast

    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            if not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")):
                out.append(f"{node.lineno}: {ast.unparse(node)}")
    return out


def test_the_scan_finds_a_foreign_private_read():
    source = "def f(m):\n    return m._n_base + self._x + m.__class__.x"
    assert foreign_private_reads(source) == ["2: m._n_base"]


@pytest.mark.parametrize("name", MODEL_CORE_FILES)
def test_the_model_core_reads_no_other_objects_private_fields(name):
    from pathlib import Path

    path = Path(pihyst.__file__).parent / name
    assert foreign_private_reads(path.read_text()) == [], path
