"""Desired trajectories (um) of the chapter's experiments, and the trajectory from rest.

Every signal is a frozen dataclass with a ``kind``, is called on a time vector (s) and returns
the desired displacement (um); ``label`` and ``conditions()`` name it in result tables.
:func:`build_trajectory` prefixes a signal with the raised-cosine ramp from 0 V that both
experiment protocols use (chapter section 5).
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import ExperimentError
from ..validate import integer, number

__all__ = [
    "SIGNALS",
    "InnerLoops",
    "LinearMotion",
    "MultiSine",
    "Sine",
    "Sweep",
    "Triangle",
    "build_trajectory",
    "ramp",
    "signal_from_dict",
    "signal_to_dict",
]


_finite = functools.partial(number, error=ExperimentError)
_integer = functools.partial(integer, error=ExperimentError)


@dataclass(frozen=True)
class Sine:
    """Stationary sinusoid ``z = mean - pp/2 cos(2 pi f t)`` (um), starting at its minimum."""

    frequency_hz: float
    pp_um: float = 12.5
    mean_um: float = 7.5
    kind: ClassVar[str] = "sine"

    def __post_init__(self) -> None:
        _finite("frequency_hz", self.frequency_hz, positive=True)
        _finite("pp_um", self.pp_um, positive=True)
        _finite("mean_um", self.mean_um)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        return self.mean_um - 0.5 * self.pp_um * np.cos(2 * np.pi * self.frequency_hz * t)

    @property
    def label(self) -> str:
        """The signal's name in result tables."""
        return f"sine {self.frequency_hz:g} Hz"

    def conditions(self) -> dict:
        """The columns that name this signal in a result table."""
        return {"signal": self.label, "frequency_hz": float(self.frequency_hz)}


@dataclass(frozen=True)
class Triangle:
    """Constant-rate triangle between ``mean -+ pp/2`` (um), starting at its minimum; its
    frequency is ``rate / (2 pp)``."""

    rate_um_s: float
    pp_um: float = 12.5
    mean_um: float = 7.5
    kind: ClassVar[str] = "triangle"

    def __post_init__(self) -> None:
        _finite("rate_um_s", self.rate_um_s, positive=True)
        _finite("pp_um", self.pp_um, positive=True)
        _finite("mean_um", self.mean_um)

    @property
    def frequency_hz(self) -> float:
        """The triangle's frequency, ``rate / (2 pp)`` (Hz)."""
        return self.rate_um_s / (2 * self.pp_um)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        phase = np.mod(np.asarray(t) * self.frequency_hz, 1.0)
        tri = 1.0 - 2.0 * np.abs(2.0 * phase - 1.0)  # -1 at phase 0, +1 at phase 1/2
        return self.mean_um + 0.5 * self.pp_um * tri

    @property
    def label(self) -> str:
        """The signal's name in result tables."""
        return f"triangle {self.rate_um_s:g} um/s"

    def conditions(self) -> dict:
        """The columns that name this signal in a result table."""
        return {
            "signal": self.label,
            "frequency_hz": float(self.frequency_hz),
            "rate_um_s": float(self.rate_um_s),
        }


@dataclass(frozen=True)
class MultiSine:
    """Superposition of (optionally amplitude-modulated) sinusoids (um).

    ``z = mean + sum_i a_i(t) sin(2 pi f_i t + phi_i)`` with
    ``a_i(t) = A_i (1 - depth_i / 2 + depth_i / 2 sin(2 pi m_i t + psi_i))``;
    ``components`` holds ``(f_i, A_i, phi_i, m_i, depth_i, psi_i)`` tuples
    (Hz, um, rad, Hz, -, rad).
    """

    components: tuple[tuple[float, float, float, float, float, float], ...]
    mean_um: float = 7.5
    name: str = "multi-sine"
    kind: ClassVar[str] = "multisine"

    def __post_init__(self) -> None:
        comps = tuple(tuple(float(v) for v in c) for c in self.components)
        if not comps or any(len(c) != 6 for c in comps):
            raise ExperimentError(
                "`components` must be a non-empty list of (frequency_hz, amplitude_um, phase_rad,"
                f" modulation_hz, depth, modulation_phase_rad); got {self.components!r}"
            )
        for f, a, _, m, depth, _ in comps:
            _finite("frequency_hz", f, positive=True)
            _finite("amplitude_um", a, positive=True)
            _finite("modulation_hz", m, nonneg=True)
            if not 0 <= depth <= 1:
                raise ExperimentError(f"modulation `depth` must be in [0, 1]; got {depth}")
        object.__setattr__(self, "components", comps)
        _finite("mean_um", self.mean_um)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        z = np.full(t.shape, self.mean_um)
        for f, a, phi, m, depth, psi in self.components:
            env = a * (1 - depth / 2 + depth / 2 * np.sin(2 * np.pi * m * t + psi))
            z += env * np.sin(2 * np.pi * f * t + phi)
        return z

    @property
    def label(self) -> str:
        """The signal's name in result tables."""
        return self.name

    def conditions(self) -> dict:
        """The columns that name this signal in a result table."""
        return {"signal": self.label}


@dataclass(frozen=True)
class LinearMotion:
    """Non-periodic linear motion with varying velocity and amplitude (chapter section 7.2).

    Straight segments between turning points drawn from ``numpy.random.default_rng(seed)``:
    levels in ``[low_um, high_um]`` with swings of at least ``min_swing_um``, each segment at
    its own speed in ``[min_rate_um_s, max_rate_um_s]``. It starts at ``low_um``.
    """

    seed: int = 7
    low_um: float = 1.25
    high_um: float = 13.75
    min_swing_um: float = 3.0
    min_rate_um_s: float = 60.0
    max_rate_um_s: float = 250.0
    kind: ClassVar[str] = "linear-motion"

    def __post_init__(self) -> None:
        _integer("seed", self.seed, minimum=0)
        for name in ("low_um", "high_um", "min_swing_um", "min_rate_um_s", "max_rate_um_s"):
            _finite(name, getattr(self, name))
        if not (self.high_um - self.low_um > self.min_swing_um > 0):
            raise ExperimentError(
                f"need high_um - low_um > min_swing_um > 0; got {self.low_um}, {self.high_um}, "
                f"{self.min_swing_um}"
            )
        if not (0 < self.min_rate_um_s <= self.max_rate_um_s):
            raise ExperimentError(
                f"need 0 < min_rate_um_s <= max_rate_um_s; got {self.min_rate_um_s}, {self.max_rate_um_s}"
            )

    def _knots(self, t_end: float) -> tuple[np.ndarray, np.ndarray]:
        rng = np.random.default_rng(self.seed)
        times, levels = [0.0], [self.low_um]
        while times[-1] <= t_end:
            here = levels[-1]
            up_room, down_room = self.high_um - here, here - self.low_um
            go_up = up_room >= self.min_swing_um and (down_room < self.min_swing_um or rng.random() < 0.5)
            if go_up:
                nxt = float(rng.uniform(here + self.min_swing_um, self.high_um))
            else:
                nxt = float(rng.uniform(self.low_um, here - self.min_swing_um))
            rate = float(rng.uniform(self.min_rate_um_s, self.max_rate_um_s))
            times.append(times[-1] + abs(nxt - here) / rate)
            levels.append(nxt)
        return np.array(times), np.array(levels)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        times, levels = self._knots(float(np.max(t)) if t.size else 0.0)
        return np.interp(t, times, levels)

    @property
    def label(self) -> str:
        """The signal's name in result tables."""
        return "non-periodic linear motion"

    def conditions(self) -> dict:
        """The columns that name this signal in a result table."""
        return {"signal": self.label}


#: Inner-loop multi-sine of :class:`InnerLoops` (frequencies away from the tracking tests').
INNER_LOOP_COMPONENTS = (
    (1.3, 2.2, 0.0, 0.17, 0.7, 0.0),
    (4.1, 1.4, 1.0, 0.0, 0.0, 0.0),
    (8.3, 0.9, 2.0, 0.29, 0.6, 1.3),
    (15.1, 0.5, 0.5, 0.0, 0.0, 0.0),
)


@dataclass(frozen=True)
class InnerLoops:
    """Inner loops entered from above or below: an identification record beyond the major loop.

    ``major_cycles`` cycles of the major loop ``mean - pp/2 cos(2 pi major_hz t)`` (starting at
    its minimum); for ``entry="above"`` half a cycle more, to the maximum. From that extreme a
    raised-cosine blend of ``blend_s`` enters a multi-sine around ``mean_um``
    (:class:`MultiSine` ``components``, which must stay inside the major loop), which lasts
    ``duration_s`` (counted from the extreme); a last blend returns to the minimum, where the
    signal then rests. So the plays whose thresholds the inner loops never reach hold the state
    of the major loop's descending branch (``"above"``) or of its bottom (``"below"``): records of
    both kinds identify the small-loop behaviour from either side.
    """

    entry: str = "below"
    major_hz: float = 10.0
    pp_um: float = 13.0
    mean_um: float = 7.5
    major_cycles: int = 1
    duration_s: float = 2.0
    blend_s: float = 0.05
    components: tuple = INNER_LOOP_COMPONENTS
    kind: ClassVar[str] = "inner-loops"

    def __post_init__(self) -> None:
        if self.entry not in ("above", "below"):
            raise ExperimentError(f'`entry` must be "above" or "below"; got {self.entry!r}')
        _finite("major_hz", self.major_hz, positive=True)
        _finite("pp_um", self.pp_um, positive=True)
        _finite("mean_um", self.mean_um)
        _integer("major_cycles", self.major_cycles, minimum=0)
        _finite("duration_s", self.duration_s, positive=True)
        _finite("blend_s", self.blend_s, positive=True)
        if self.duration_s < self.blend_s:
            raise ExperimentError(
                f"`duration_s` ({self.duration_s}) must be at least `blend_s` ({self.blend_s})"
            )
        inner = MultiSine(self.components, mean_um=self.mean_um)
        object.__setattr__(self, "components", inner.components)
        reach = sum(a for _, a, *_ in inner.components)
        if reach >= 0.5 * self.pp_um:
            raise ExperimentError(
                f"the inner multi-sine's amplitudes add up to {reach:g} um, which leaves the major "
                f"loop ({self.pp_um:g} um p-p); make them smaller"
            )

    @property
    def entry_s(self) -> float:
        """When the major-loop part ends at its extreme (s)."""
        return (self.major_cycles + (0.5 if self.entry == "above" else 0.0)) / self.major_hz

    @property
    def length_s(self) -> float:
        """Total length up to the return to the minimum (s)."""
        return self.entry_s + self.duration_s + self.blend_s

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        lo = self.mean_um - 0.5 * self.pp_um
        phase = 2 * np.pi * self.major_hz * np.minimum(t, self.entry_s)
        major = self.mean_um - 0.5 * self.pp_um * np.cos(phase)
        extreme = lo + self.pp_um if self.entry == "above" else lo
        tau = t - self.entry_s
        inner = MultiSine(self.components, mean_um=self.mean_um)(np.maximum(tau, 0.0))
        b_in = 0.5 * (1 - np.cos(np.pi * np.clip(tau / self.blend_s, 0.0, 1.0)))
        b_out = 0.5 * (1 - np.cos(np.pi * np.clip((tau - self.duration_s) / self.blend_s, 0.0, 1.0)))
        loops = extreme + b_in * (inner - extreme)
        loops = loops + b_out * (lo - loops)
        return np.where(tau < 0, major, loops)

    @property
    def label(self) -> str:
        """The signal's name in result tables."""
        return f"inner loops from {self.entry}"

    def conditions(self) -> dict:
        """The columns that name this signal in a result table."""
        return {"signal": self.label}


@dataclass(frozen=True)
class Sweep:
    """Logarithmic sine sweep ``z = mean - pp/2 cos(phi(t))`` from ``f0_hz`` to ``f1_hz`` (um).

    ``phi(t) = 2 pi f0 (exp(k t) - 1) / k`` with ``k = ln(f1 / f0) / duration_s``: the
    instantaneous frequency ``f0 exp(k t)`` rises from ``f0_hz`` to ``f1_hz`` over
    ``duration_s``, spending the same time in every octave, so a record of it weighs the whole
    band alike. It starts at its minimum; after ``duration_s`` it stays at ``f1_hz``. As an
    identification record it excites the rate and slow (creep) behaviour over the band a
    controller will track, where a single-frequency record sees one rate.
    """

    f0_hz: float = 0.5
    f1_hz: float = 25.0
    duration_s: float = 8.0
    pp_um: float = 13.0
    mean_um: float = 7.5
    kind: ClassVar[str] = "sweep"

    def __post_init__(self) -> None:
        for name in ("f0_hz", "f1_hz", "duration_s", "pp_um"):
            _finite(name, getattr(self, name), positive=True)
        _finite("mean_um", self.mean_um)
        if not self.f1_hz > self.f0_hz:
            raise ExperimentError(
                f"a sweep needs f1_hz > f0_hz; got f0_hz={self.f0_hz}, f1_hz={self.f1_hz}"
            )

    @property
    def length_s(self) -> float:
        """The sweep's length (s)."""
        return float(self.duration_s)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        k = np.log(self.f1_hz / self.f0_hz) / self.duration_s
        ts = np.clip(t, 0.0, self.duration_s)
        phase = 2 * np.pi * self.f0_hz * np.expm1(k * ts) / k + 2 * np.pi * self.f1_hz * (t - ts)
        return self.mean_um - 0.5 * self.pp_um * np.cos(phase)

    @property
    def label(self) -> str:
        """The signal's name in result tables."""
        return f"sweep {self.f0_hz:g}-{self.f1_hz:g} Hz"

    def conditions(self) -> dict:
        """The columns that name this signal in a result table."""
        return {"signal": self.label}


SIGNALS: dict[str, type] = {
    cls.kind: cls for cls in (Sine, Triangle, MultiSine, LinearMotion, InnerLoops, Sweep)
}


def signal_to_dict(signal) -> dict:
    """JSON-able description of a signal (``kind`` plus its fields)."""
    return {"kind": signal.kind, **dataclasses.asdict(signal)}


def signal_from_dict(doc: dict):
    """Build a signal from :func:`signal_to_dict`'s output."""
    if not isinstance(doc, dict) or doc.get("kind") not in SIGNALS:
        raise ExperimentError(f"unknown signal {doc!r}; known kinds: {sorted(SIGNALS)}")
    cls = SIGNALS[doc["kind"]]
    fields = {k: v for k, v in doc.items() if k != "kind"}
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(fields) - known)
    if unknown:
        raise ExperimentError(
            f"unknown field(s) {unknown} in a {doc['kind']!r} signal; known: {sorted(known)}"
        )
    if "components" in fields:
        fields["components"] = tuple(tuple(c) for c in fields["components"])
    return cls(**fields)


def ramp(to_um: float, n: int) -> np.ndarray:
    """Raised-cosine ramp from 0 to ``to_um`` over ``n`` samples (0 excluded, end excluded)."""
    if n == 0:
        return np.empty(0)
    return to_um * 0.5 * (1 - np.cos(np.pi * np.arange(n) / n))


def build_trajectory(
    signal, *, duration_s: float, lead_in_s: float, ramp_s: float, dt: float
) -> tuple[np.ndarray, slice]:
    """Desired trajectory (um) from rest: ramp, lead-in of the signal, scored window.

    Returns the trajectory and the slice of the scored window.
    """
    n_ramp = round(ramp_s / dt)
    n_lead = round(lead_in_s / dt)
    n_win = round(duration_s / dt)
    t = np.arange(n_lead + n_win) * dt
    z = signal(t)
    traj = np.concatenate([ramp(float(z[0]), n_ramp), z])
    return traj, slice(n_ramp + n_lead, n_ramp + n_lead + n_win)
