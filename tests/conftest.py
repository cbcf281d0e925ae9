import numpy as np
import pytest


def random_model(rng: np.random.Generator, *, n_play=None, n_deadzone=None, well_conditioned=True):
    """A random modified PI model; well-conditioned ones have every cumulative slope positive."""
    import pihyst

    n = int(rng.integers(1, 11)) if n_play is None else n_play
    m = int(rng.integers(1, 5)) if n_deadzone is None else n_deadzone
    r = np.concatenate([[0.0], np.cumsum(rng.uniform(0.1, 1.5, n - 1))])
    if well_conditioned:
        W = rng.uniform(0.05, 2.0, n)
    else:
        W = rng.uniform(-1.0, 2.0, n)
    d = np.concatenate([[0.0], np.cumsum(rng.uniform(0.3, 3.0, m - 1))])
    Ws = rng.uniform(0.2, 1.5, m)
    # Initial states must be reachable (left by some input history), as eq. 13's y0' assumes.
    y0 = np.zeros(n)
    if rng.random() < 0.5:
        y0 = pihyst.model.play_outputs(random_input(rng, 50, span=r[-1] * 3 + 1), r)[-1]
    return pihyst.ModifiedPI(
        r=r, w=np.diff(W, prepend=0.0), y0=y0, d=d, ws=np.diff(Ws, prepend=0.0),
        x_offset=float(rng.uniform(-1, 1)), z_offset=float(rng.uniform(-1, 1)),
    )


def random_input(rng: np.random.Generator, n: int = 2000, span: float = 12.0) -> np.ndarray:
    """A non-periodic input with minor loops: a random walk folded into [0, span]."""
    walk = np.cumsum(rng.normal(0, span / 40, n))
    return span / 2 * (1 + np.sin(walk / span * 3))


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
