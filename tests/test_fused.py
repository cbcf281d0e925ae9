"""One compiled pass per model kind with a delay and creep (issue 21): the fused kernels run the
fractional delay line (forward), the causal predictor (inverse) and the creep states inside the
kernel's loop. They must give the outputs and states of the code before them (saved in
tests/data/pre_fused_outputs.npz), equal the reference loops (the NumPy delay line or predictor
around the compiled kernel), and give the same outputs run whole, in chunks or sample by sample.

``python -m tests.test_fused`` rewrote the saved outputs; it was run once, on the commit before the
fused kernels (326ea3a), and must not be run again: the file is the reference of the old path.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

import pihyst
from pihyst.model import _creep as creep_kernels
from pihyst.model._creep import Creep
from pihyst.rate import _kernels as rk

REF = Path(__file__).parent / "data" / "pre_fused_outputs.npz"

DT = 1e-3
DELAYS = {"d0": 0.0, "d1": 1e-3, "d2.6": 2.6e-3}
N = 400


def _creep() -> Creep:
    return Creep([0.02, 0.5, 5.0], [0.05, 0.02, 0.03], [0.1, 0.0, -0.2])


def _base(seed: int) -> pihyst.ModifiedPI:
    """A well-conditioned modified PI model with offsets and reachable non-zero initial states."""
    rng = np.random.default_rng(seed)
    n = 7
    r = np.concatenate([[0.0], np.cumsum(rng.uniform(0.3, 1.5, n - 1))])
    W = np.sort(rng.uniform(0.3, 1.6, n))[::-1]
    y0 = pihyst.model.play_outputs(6 + 5 * np.sin(np.linspace(0, 7, 60)), r)[-1]
    return pihyst.ModifiedPI(
        r=r, w=np.diff(W, prepend=0.0), y0=y0, d=[0.0, 3.0, 7.0], ws=[1.0, -0.06, -0.1], dt=DT,
        x_offset=0.3, z_offset=-0.2,
    )


def signal(seed: int, n: int = N) -> np.ndarray:
    """A random walk folded into [0, 12] (minor loops at every scale), seeded."""
    rng = np.random.default_rng(seed)
    walk = np.cumsum(rng.normal(0, 0.3, n))
    return 6.0 * (1 + np.sin(walk / 4.0))


def models(delay: float, creep: Creep | None) -> dict:
    """The forward models of both kinds with this delay and creep."""
    m = _base(11).replace(delay=delay, creep=creep)
    c = np.linspace(1e-4, -0.5e-4, m.n_play)
    rm = pihyst.RateDependentPI.from_rate_independent(m, c, v_max=4000.0)
    return {"forward": m, "rate": rm}


def inputs() -> dict[str, np.ndarray]:
    """The forward input ``x``, the inverses' desired output ``z`` and the given ``rates``."""
    rates = models(0.0, None)["rate"].input_rate(signal(7))
    return {"x": signal(5), "z": signal(6) * 0.9 + 0.1, "rates": rates}


def cases(sig: dict[str, np.ndarray]):
    """``(name, model, input, kwargs)`` for every kind, delay, creep and predictor use."""
    x, z, rates = sig["x"], sig["z"], sig["rates"]
    for dname, delay in DELAYS.items():
        for cname, creep in (("plain", None), ("creep", _creep())):
            ms = models(delay, creep)
            for kind, m in ms.items():
                yield f"{kind}-{dname}-{cname}", m, x, {}
            inv = ms["forward"].inverse()
            rinv = ms["rate"].inverse()
            for adv in (True, False):
                a = "adv" if adv else "noadv"
                yield f"inverse-{dname}-{cname}-{a}", inv, z, {"advance": adv}
                yield f"rate-inverse-desired-{dname}-{cname}-{a}", rinv, z, {"advance": adv}
                yield f"rate-inverse-given-{dname}-{cname}-{a}", rinv, z, {"advance": adv, "rate": rates}


def _save() -> None:  # pragma: no cover - run once on the code before the fused kernels
    data = dict(inputs())
    for name, m, x, kw in cases(data):
        y, s = m.run(x, **kw)
        data[f"{name}/out"] = y
        data[f"{name}/state"] = s
    np.savez_compressed(REF, **data)


# -- the path before the fused kernels, kept as the reference ----------------------------------
def reference_run(model, x, state=None, *, advance: bool = True, rate=None):
    """The run of the code before the fused kernels: the delay line or predictor as NumPy passes
    (:meth:`DelayCreep._shifted_input`) around the plain kernel or the creep kernel."""
    s = model._state(state)
    x = np.array(x, dtype=float)
    out = np.empty(x.size)
    xin = model._shifted_input(x, s, advance)
    layout = model.state_layout
    base, cs = s[: layout.base], s[layout.creep_slice]
    creep = model.creep is not None
    a, wc = model.creep_poles, model.creep_weights
    if isinstance(model, pihyst.InverseRateDependentPI):
        mode = rk.MODE_DESIRED if rate is None else rk.MODE_RATE
        v = np.zeros(x.size) if rate is None else np.asarray(rate, dtype=float)
        if creep:
            r, _, c, v_max, dt = model.kernel_parameters
            rk.rate_inverse_creep(xin, v, mode, r, model._Wg, c, v_max, dt, base, *model.output_parameters,
                                  a, wc, cs, out)
        else:
            rk.rate_inverse(xin, v, mode, *model.kernel_parameters, base, *model.output_parameters, out)
        return out, s
    args = model._kernel_args(base)
    if not creep:
        model._run_kernel(xin, *args, out)
        return out, s
    reference_creep = {
        pihyst.ModifiedPI: creep_kernels.forward_creep,
        pihyst.InverseModifiedPI: creep_kernels.inverse_creep,
        pihyst.RateDependentPI: rk.rate_forward_creep,
    }[type(model)]
    reference_creep(xin, *args, a, wc, cs, out)
    return out, s


def same(a, b) -> None:
    """Bit for bit (NaN where NaN: the histories before the first sample)."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and np.array_equal(a, b, equal_nan=True), np.max(np.abs(a - b))


@pytest.fixture(scope="module")
def saved():
    return np.load(REF)


def test_fused_runs_give_the_outputs_and_states_of_the_code_before_them(saved):
    # Every kind, delays 0, 1 and 2.6 samples, with and without creep, the inverses with their own
    # predictor and without it (advance=False, as the controllers drive them): bit for bit.
    sig = {k: saved[k] for k in ("x", "z", "rates")}
    for k, v in inputs().items():
        assert np.array_equal(v, sig[k]), k
    names = set()
    for name, m, x, kw in cases(sig):
        y, s = m.run(x, **kw)
        same(y, saved[f"{name}/out"])
        same(s, saved[f"{name}/state"])
        names.add(name)
    assert len(names) == 48 and {f"{n}/out" for n in names} | {f"{n}/state" for n in names} | set(sig) == set(
        saved.files)


def _random_model(rng, delay: float, creep: Creep | None):
    n = int(rng.integers(1, 9))
    r = np.concatenate([[0.0], np.cumsum(rng.uniform(0.2, 1.5, n - 1))])
    W = rng.uniform(0.2, 1.5, n)
    m = int(rng.integers(1, 4))
    d = np.concatenate([[0.0], np.cumsum(rng.uniform(1.0, 4.0, m - 1))])
    Ws = rng.uniform(0.5, 1.2, m)
    y0 = pihyst.model.play_outputs(rng.uniform(0, 10, 20), r)[-1]
    return pihyst.ModifiedPI(
        r=r, w=np.diff(W, prepend=0.0), y0=y0, d=d, ws=np.diff(Ws, prepend=0.0), dt=DT,
        x_offset=float(rng.uniform(-1, 1)), z_offset=float(rng.uniform(-1, 1)), delay=delay, creep=creep,
    )


def _every_kind(rng, delay, creep):
    m = _random_model(rng, delay, creep)
    rm = pihyst.RateDependentPI.from_rate_independent(m, rng.uniform(-2e-5, 1e-4, m.n_play), v_max=3000.0)
    return {"forward": m, "inverse": m.inverse(), "rate": rm, "rate-inverse": rm.inverse()}


# Whole and fractional delays, one under a sample, a fraction of 1e-10 sample (still a two-tap line),
# and the NTU fit's 3.958 samples.
REF_DELAYS = [0.0, 1e-3, 3e-3, 0.4e-3, 2.6e-3, 3.957941304507034e-3, 2e-3 + 1e-13]


@pytest.mark.parametrize("delay", REF_DELAYS)
@pytest.mark.parametrize("with_creep", [False, True])
def test_fused_kernels_equal_the_reference_path(delay, with_creep):
    rng = np.random.default_rng(int(delay * 1e7) + 2 * with_creep)
    creep = None
    if with_creep:
        creep = Creep(rng.uniform(0.005, 3.0, 2), rng.uniform(-0.05, 0.1, 2), rng.uniform(-1, 1, 2))
    for kind, m in _every_kind(rng, delay, creep).items():
        x = signal(int(rng.integers(1 << 30)), 500)
        if kind.endswith("inverse"):
            for adv in (True, False):
                rates = (None, m.model.input_rate(x)) if kind == "rate-inverse" else (None,)
                for rate in rates:
                    kw = {"advance": adv} if rate is None else {"advance": adv, "rate": rate}
                    want = reference_run(m, x, **kw)
                    got = m.run(x, **kw)
                    same(got[0], want[0])
                    same(got[1], want[1])
                    # and from a state in the middle of a run
                    s = m.run(x[:37], **({"advance": adv} if rate is None else {"advance": adv,
                                                                                  "rate": rate[:37]}))[1]
                    kw2 = {"advance": adv} if rate is None else {"advance": adv, "rate": rate[37:]}
                    same(m.run(x[37:], s, **kw2)[0], reference_run(m, x[37:], s, **kw2)[0])
        else:
            want = reference_run(m, x)
            got = m.run(x)
            same(got[0], want[0])
            same(got[1], want[1])
            s = m.run(x[:37])[1]
            same(m.run(x[37:], s)[1], reference_run(m, x[37:], s)[1])


@pytest.mark.parametrize("delay", [1e-3, 2.6e-3, 3.957941304507034e-3])
@pytest.mark.parametrize("kind", ["forward", "inverse", "rate", "rate-inverse"])
def test_fused_chunked_and_stepped_runs_equal_the_whole_run(delay, kind):
    # Chunks shorter than the delay history (0, 1 and 2 samples) as well as long ones.
    rng = np.random.default_rng(3)
    m = _every_kind(rng, delay, Creep([0.01, 0.8], [0.05, 0.03], [0.2, -0.1]))[kind]
    x = signal(9, 700)
    whole, s_whole = m.run(x)
    cuts = [0, 1, 1, 3, 5, 6, 300, 301, 650, 700]
    parts, s = [], None
    for a, b in itertools.pairwise(cuts):
        y, s = m.run(x[a:b], s)
        parts.append(y)
    same(np.concatenate(parts), whole)
    same(s, s_whole)
    st = m.stepper()
    same([st.step(v) for v in x], whole)
    same(st.state, s_whole)


@pytest.mark.parametrize("kind", ["forward", "inverse", "rate"])
def test_fused_run_into_may_write_over_its_input(kind):
    # out is x: the delay line reads past inputs after their outputs are written, so it works on a copy.
    m = _every_kind(np.random.default_rng(4), 2.6e-3, Creep([0.05], [0.04]))[kind]
    x = signal(10, 300)
    want, s_want = m.run(x)
    buf, s = x.copy(), m.initial_state()
    m.run_into(buf, s, buf)
    same(buf, want)
    same(s, s_want)


def test_models_with_a_delay_or_creep_run_no_numpy_pass(monkeypatch):
    # The reference path's delay line and predictor are not called: one compiled pass does it all.
    from pihyst.model._delay_state import DelayCreep

    def refuse(*args):
        raise AssertionError("the NumPy delay line ran")

    monkeypatch.setattr(DelayCreep, "_shifted_input", refuse)
    for delay, creep in ((2.6e-3, None), (0.0, Creep([0.05], [0.04])), (1e-3, Creep([0.05], [0.04]))):
        for m in _every_kind(np.random.default_rng(6), delay, creep).values():
            assert not m.is_plain
            assert np.all(np.isfinite(m(signal(12, 100))))


def test_an_empty_run_leaves_the_state():
    for m in _every_kind(np.random.default_rng(5), 2.6e-3, Creep([0.05], [0.04])).values():
        _, s = m.run(signal(11, 50))
        y, s2 = m.run(np.zeros(0), s)
        assert y.size == 0
        same(s2, s)


if __name__ == "__main__":  # pragma: no cover
    _save()
