"""A simulated one-sided piezo stack actuator: the chapter's test bench without the hardware.

The chain is the one of chapter section 5.1 (Fig. 12): a 16-bit D/A card, an amplifier of gain
about 10, a piezo stack driving a mechanism, an interferometer and a 16-bit A/D card, all sampled
at 1 kHz. It is deliberately *not* a Prandtl-Ishlinskii model, so identifying a PI model from it is
a real fit, never an exact one:

* the stack's hysteresis is a discretised **Preisach** model with a smooth density over the
  (alpha, beta) half-plane, evaluated exactly through its Everett function and a memory stack of
  alternating extrema, so minor loops close and old extrema are wiped out (unlike Bouc-Wen);
* the irreversible (domain-switching) part of the strain relaxes towards the field with a short
  time constant, which widens the loop with the actuation rate (chapter Fig. 4 and its account of
  polarization switching needing time);
* the stack softens towards the top of its stroke and creeps by about 1 % per decade of time
  (a few parallel first-order relaxations);
* the mechanism is a spring-mass-damper whose resonance drops with the load; at high velocity or
  heavy load its momentum bends the loop at the turning points (chapter section 6.1);
* the loop has a latency from D/A update to A/D sample, the interferometer adds white noise of a
  few nanometres, and both converters quantise and clip.

Examples
--------
>>> import numpy as np
>>> from pihyst.actuator import Actuator
>>> act = Actuator()
>>> t = np.arange(2000) * 1e-3
>>> volts = 5.0 - 4.0 * np.cos(2 * np.pi * 10.0 * t)
>>> run = act.run(volts, seed=1)
>>> bool(10.0 < np.ptp(run.displacement_um[1000:]) < 13.0)
True
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .. import _jit  # noqa: F401  (records this module's compilations too)
from .._lazy import lazy_function
from ..errors import ActuatorError
from ..validate import integer, number
from ._kernel import COEFFS, advance, motion_map, powers

expm = lazy_function("scipy.linalg", "expm")  # scipy.linalg: ~0.3 s to import

__all__ = ["Actuator", "ActuatorError", "ActuatorParams", "ActuatorRun"]

#: Limits of a pre-history: holds, and their total length (s).
MAX_PRE_HISTORY_HOLDS = 1000
MAX_PRE_HISTORY_S = 3600.0


@dataclass(frozen=True)
class ActuatorParams:
    """Physical parameters of the simulated actuator; every default is a plausible bench value.

    Parameters
    ----------
    dt : float
        Sample period of the control loop in s (1 kHz, chapter section 5.1).
    substeps : int
        Internal integration sub-steps per sample.
    dac_bits, dac_range_v : int, (float, float)
        D/A converter resolution and output range; commands are quantised and clipped to it.
    amp_gain : float
        Amplifier voltage gain (chapter: about 10), so 10 V of command gives 100 V on the stack.
    amp_bandwidth_hz : float
        -3 dB bandwidth of the amplifier, modelled as a first-order low-pass.
    stroke_um : float
        Free stroke of the stack at full voltage (``amp_gain * dac_range_v[1]``), quasi-static, on
        the ascending branch from rest, before creep.
    hysteresis : float
        Largest width of the quasi-static major loop (0 V to full voltage and back) as a fraction
        of the stroke. The share of the irreversible Preisach part is calibrated to give it.
    softening : float
        The small-signal slope at the top of the stroke is ``1 - softening`` times the slope at the
        bottom (the stack stiffens electrically less towards saturation).
    preisach_width, preisach_spread : float
        Standard deviations of the Gaussian Preisach density across the diagonal (coercivity,
        ``(alpha - beta) / 2``) and along it (bias, ``(alpha + beta) / 2``), in units of the
        full voltage.
    preisach_grid : int
        Points per axis of the tabulated Everett function (bilinear between them).
    switching_time_s : float
        Relaxation time of the irreversible (domain-switching) strain towards the applied field:
        the material rate effect that widens the loop with rate (chapter Fig. 4). The default
        keeps the growth of the no-model error from 1 to 19 Hz near the chapter's (Table 1:
        x1.21; the loop latency alone gives about x1.35 here, 1.5 ms would give x1.65).
    creep_per_decade : float
        Creep as a fraction of the strain per decade of time.
    creep_times_s : tuple of float
        Time constants of the parallel first-order relaxations that make up the creep, one per
        decade.
    resonance_hz : float
        Resonance of the unloaded mechanism.
    damping_ratio : float
        Damping ratio of the unloaded mechanism (the damper does not change with load).
    moving_mass_kg : float
        Effective moving mass of the unloaded stack and mechanism.
    load_kg : float
        Extra mass carried at the tip; the resonance drops as ``sqrt(m / (m + load))``.
    latency_s : float
        Effective delay from D/A update to A/D sample, including the zero-order hold's half
        sample: the A/D sample ``y[k]`` is taken at the clock edge where ``u[k]`` is written,
        and the stack sees the D/A output ``latency_s - dt / 2`` late. Resolved to a sub-step.
    noise_um : float
        Standard deviation of the interferometer's white noise.
    adc_bits, sensor_range_um : int, (float, float)
        A/D resolution and the displacement range it covers.
    sensor_offset_um, sensor_gain : float
        The interferometer's zero and scale on this session: it reads
        ``sensor_offset_um + sensor_gain * position + noise`` (then clipped and quantised).
        A new session of the same stack (:meth:`new_session`) has other values.
    pre_history : tuple of (float, float)
        Holds ``(volts, seconds)`` played on the D/A, in order, before the record starts: the
        stack's history on this session (its creep, amplifier and mechanism state carry into the
        record; the hysteresis memory too, unless the last hold is at 0 V long enough for the
        switching to relax). Not recorded: a run's samples start after it.
    session : int
        Session number, mixed into the noise seed (``default_rng((seed, session))``; session 0
        keeps ``default_rng(seed)``), so another session has other noise at the same seed.

    Examples
    --------
    >>> ActuatorParams().amp_gain
    10.0
    >>> round(ActuatorParams.heavy_load().loaded_resonance_hz)
    241
    """

    dt: float = 1e-3
    substeps: int = 20
    dac_bits: int = 16
    dac_range_v: tuple[float, float] = (0.0, 10.0)
    amp_gain: float = 10.0
    amp_bandwidth_hz: float = 1500.0
    stroke_um: float = 15.0
    hysteresis: float = 0.2
    softening: float = 0.2
    preisach_width: float = 0.25
    preisach_spread: float = 0.5
    preisach_grid: int = 201
    switching_time_s: float = 0.3e-3
    creep_per_decade: float = 0.01
    creep_times_s: tuple[float, ...] = (0.03, 0.3, 3.0, 30.0)
    resonance_hz: float = 800.0
    damping_ratio: float = 0.3
    moving_mass_kg: float = 0.005
    load_kg: float = 0.0
    latency_s: float = 0.6e-3
    noise_um: float = 0.003
    adc_bits: int = 16
    sensor_range_um: tuple[float, float] = (-5.0, 20.0)
    sensor_offset_um: float = 0.0
    sensor_gain: float = 1.0
    pre_history: tuple[tuple[float, float], ...] = ()
    session: int = 0

    def __post_init__(self) -> None:
        for name in (
            "dt",
            "amp_gain",
            "amp_bandwidth_hz",
            "stroke_um",
            "hysteresis",
            "preisach_width",
            "preisach_spread",
            "switching_time_s",
            "resonance_hz",
            "damping_ratio",
            "moving_mass_kg",
            "sensor_gain",
        ):
            number(name, getattr(self, name), positive=True, error=ActuatorError)
        for name in ("softening", "creep_per_decade", "load_kg", "noise_um"):
            number(name, getattr(self, name), nonneg=True, error=ActuatorError)
        number("sensor_offset_um", self.sensor_offset_um, error=ActuatorError)
        object.__setattr__(self, "session", integer("session", self.session, minimum=0, error=ActuatorError))
        for name in ("substeps", "dac_bits", "adc_bits", "preisach_grid"):
            object.__setattr__(self, name, integer(name, getattr(self, name), minimum=1, error=ActuatorError))
        if self.preisach_grid < 11:
            raise ActuatorError(f"`preisach_grid` must be at least 11; got {self.preisach_grid}")
        if not self.hysteresis < 0.5:
            raise ActuatorError(f"`hysteresis` must be below 0.5; got {self.hysteresis}")
        if not self.softening < 1.0:
            raise ActuatorError(f"`softening` must be below 1; got {self.softening}")
        for name in ("dac_range_v", "sensor_range_um"):
            lo, hi = (float(v) for v in getattr(self, name))
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ActuatorError(
                    f"`{name}` must be (low, high) with low < high; got {getattr(self, name)!r}"
                )
        if self.dac_range_v[0] != 0.0:
            raise ActuatorError(
                f"the stack is one-sided: `dac_range_v` must start at 0 V; got {self.dac_range_v!r}"
            )
        times = tuple(float(v) for v in self.creep_times_s)
        if any(not (math.isfinite(v) and v > 0) for v in times):
            raise ActuatorError(f"`creep_times_s` must be positive; got {self.creep_times_s!r}")
        if self.latency_s < self.dt / 2 or not math.isfinite(self.latency_s):
            raise ActuatorError(
                f"`latency_s` must be at least half a sample ({self.dt / 2:g} s, the zero-order "
                f"hold); got {self.latency_s!r}"
            )
        object.__setattr__(self, "pre_history", self._checked_history(self.pre_history))

    def _checked_history(self, holds) -> tuple[tuple[float, float], ...]:
        """``pre_history`` as a tuple of ``(volts, seconds)`` pairs inside the D/A range."""
        try:
            pairs = tuple((v, s) for v, s in holds)
        except (TypeError, ValueError):
            raise ActuatorError(
                f"`pre_history` must be a list of (volts, seconds) holds; got {holds!r}") from None
        if len(pairs) > MAX_PRE_HISTORY_HOLDS:
            raise ActuatorError(
                f"`pre_history` may hold at most {MAX_PRE_HISTORY_HOLDS} holds; got {len(pairs)}")
        lo, hi = self.dac_range_v
        out = tuple((number("pre_history volts", v, minimum=lo, maximum=hi, error=ActuatorError),
                     number("pre_history seconds", s, positive=True, error=ActuatorError)) for v, s in pairs)
        total = sum(s for _, s in out)
        if total > MAX_PRE_HISTORY_S:
            raise ActuatorError(f"`pre_history` may last at most {MAX_PRE_HISTORY_S:g} s; got {total:g} s")
        return out

    def new_session(self, rng: np.random.Generator | int | None = None, *, offset_um: float | None = None,
                    gain: float | None = None, pre_history=None, session: int | None = None
                    ) -> ActuatorParams:
        """The same stack on another day, "tomorrow's run": another sensor zero and scale, another
        history before the record, other noise; the physics kept.

        See :func:`pihyst.actuator.new_session`, which this calls with ``self``.
        """
        from ._session import new_session

        return new_session(self, rng, offset_um=offset_um, gain=gain, pre_history=pre_history,
                           session=session)

    @classmethod
    def heavy_load(cls, load_kg: float = 0.05, **changes) -> ActuatorParams:
        """The bench with a heavy tip load: the resonance drops (800 Hz to about 240 Hz at
        50 g) and the damping ratio with it, so the mechanism's momentum bends the loop at the
        turning points of fast signals (chapter section 6.1, the ill-conditioned case).
        """
        return cls(load_kg=load_kg, **changes)

    def replace(self, **changes) -> ActuatorParams:
        """A copy with some parameters changed (validated again)."""
        return dataclasses.replace(self, **changes)

    @property
    def full_voltage(self) -> float:
        """Stack voltage at full D/A output, V."""
        return self.amp_gain * self.dac_range_v[1]

    @property
    def loaded_resonance_hz(self) -> float:
        """Resonance of the mechanism with its load."""
        return self.resonance_hz * math.sqrt(
            self.moving_mass_kg / (self.moving_mass_kg + self.load_kg)
        )

    def to_dict(self) -> dict:
        """Plain JSON-able dictionary of the parameters."""
        d = dataclasses.asdict(self)
        d["pre_history"] = [list(h) for h in self.pre_history]
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


@dataclass(frozen=True)
class ActuatorRun:
    """What one run of the actuator returns.

    Attributes
    ----------
    t : ndarray
        Sample times, s (``k * dt``).
    command_v : ndarray
        The D/A command as requested.
    dac_v : ndarray
        What the D/A card put out (quantised and clipped).
    displacement_um : ndarray
        The A/D reading of the interferometer, um: what a controller sees.
    true_displacement_um : ndarray
        The mechanism's position at the same instants, without noise or quantisation.
    seed : int
        Seed of the noise.
    """

    t: np.ndarray
    command_v: np.ndarray
    dac_v: np.ndarray
    displacement_um: np.ndarray
    true_displacement_um: np.ndarray
    seed: int


def _soften(p: np.ndarray, softening: float) -> np.ndarray:
    """Softening towards the top: slope ``1 - softening * p`` (normalised so 1 maps to 1)."""
    return (p - 0.5 * softening * p * p) / (1.0 - 0.5 * softening)


def _everett_table(params: ActuatorParams) -> np.ndarray:
    """Everett function ``E[i, j]`` = Preisach mass of the triangle ``beta_j <= b <= a <= alpha_i``
    on a uniform grid over [0, 1], normalised so that ``E[-1, 0] = 1``."""
    n = params.preisach_grid
    h = 1.0 / (n - 1)
    mid = (np.arange(n - 1) + 0.5) * h
    a, b = np.meshgrid(mid, mid, indexing="ij")
    half_width = (a - b) / 2
    bias = (a + b) / 2
    mu = np.exp(
        -0.5 * (half_width / params.preisach_width) ** 2
        - 0.5 * ((bias - 0.5) / params.preisach_spread) ** 2
    )
    mass = np.where(a > b, mu, 0.0) + np.where(a == b, 0.5 * mu, 0.0)
    # E(alpha_i, beta_j) = sum over cells with j <= jj and ii < i.
    cum = np.cumsum(mass, axis=0)[:, ::-1].cumsum(axis=1)[:, ::-1]
    table = np.zeros((n, n))
    table[1:, :-1] = cum
    table = np.tril(table)  # only alpha >= beta is meaningful
    return table / table[-1, 0]


class Actuator:
    """The simulated piezo actuator bench.

    Parameters
    ----------
    params : ActuatorParams, optional
        Physical parameters; the defaults are the chapter-like bench.

    Notes
    -----
    A run always starts from rest: de-energised stack (the Preisach memory at its starting
    minimum, chapter section 2: ``y0 = 0``), amplifier at 0 V, mechanism still; then the
    session's ``pre_history`` holds (none by default) are played, unrecorded, and the record
    begins. A run is a pure function of ``(params, volts, seed)``.
    """

    def __init__(self, params: ActuatorParams | None = None):
        self.params = ActuatorParams() if params is None else params
        if not isinstance(self.params, ActuatorParams):
            raise ActuatorError(f"`params` must be ActuatorParams; got {type(params).__name__}")

    def __repr__(self) -> str:
        return f"Actuator({self.params!r})"

    @property
    def nominal_gain_um_per_v(self) -> float:
        """Displacement per D/A volt that a proportional ("no model") controller assumes:
        the stroke over the D/A range."""
        p = self.params
        return p.stroke_um / p.dac_range_v[1]

    @cached_property
    def _everett(self) -> np.ndarray:
        return _everett_table(self.params)

    @cached_property
    def hysteretic_share(self) -> float:
        """Share ``eta`` of the irreversible Preisach part in the normalised strain, calibrated
        so that the quasi-static major loop is ``params.hysteresis`` of the stroke wide."""
        table = self._everett
        n = table.shape[0]
        u = np.linspace(0.0, 1.0, n)
        ascending = table[:, 0]
        descending = 1.0 - table[-1, :]
        soft = self.params.softening

        def width(eta: float) -> float:
            pa = (1 - eta) * u + eta * ascending
            pd = (1 - eta) * u + eta * descending
            return float(np.max(_soften(pd, soft) - _soften(pa, soft)))

        lo, hi = 0.0, 1.0
        if width(hi) < self.params.hysteresis:
            raise ActuatorError(
                f"`hysteresis` {self.params.hysteresis} is wider than this Preisach density can "
                f"give ({width(hi):.3f}); lower it or narrow `preisach_width`"
            )
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if width(mid) < self.params.hysteresis else (lo, mid)
        return 0.5 * (lo + hi)

    @cached_property
    def _mechanism(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact sub-step discretisation of ``m x'' + c x' + k x = k s`` with ``s`` held."""
        p = self.params
        m0 = p.moving_mass_kg
        k = m0 * (2 * math.pi * p.resonance_hz) ** 2
        c = 2 * p.damping_ratio * math.sqrt(k * m0)
        m = m0 + p.load_kg
        a = np.array([[0.0, 1.0], [-k / m, -c / m]])
        b = np.array([0.0, k / m])
        h = p.dt / p.substeps
        big = np.zeros((3, 3))
        big[:2, :2] = a * h
        big[:2, 2] = b * h
        e = expm(big)
        return np.ascontiguousarray(e[:2, :2]), np.ascontiguousarray(e[:2, 2])

    def run(self, volts, *, seed: int = 0) -> ActuatorRun:
        """Play a D/A command sequence (one value per sample) and record the A/D readings.

        Parameters
        ----------
        volts : array_like
            D/A command, V, one value per sample period ``params.dt``; quantised to the D/A's
            resolution and clipped to its range.
        seed : int
            Seed of the interferometer noise (``numpy.random.default_rng(seed)``).

        Returns
        -------
        ActuatorRun
        """
        p = self.params
        u = np.asarray(volts, dtype=float)
        if u.ndim != 1 or u.size == 0:
            raise ActuatorError(f"`volts` must be a non-empty 1-D sequence; got shape {u.shape}")
        if not np.all(np.isfinite(u)):
            bad = np.flatnonzero(~np.isfinite(u))[0]
            raise ActuatorError(f"`volts` must be finite; got {u[bad]!r} at sample {bad}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise ActuatorError(f"`seed` must be an integer; got {seed!r}")
        rng = np.random.default_rng(int(seed) if p.session == 0 else (int(seed), p.session))
        noise = rng.normal(0.0, p.noise_um, size=u.size)
        chain = self._at_rest()
        if p.pre_history:  # played before the record, not recorded (noise only on the record)
            before = np.concatenate([np.full(round(s / p.dt), v) for v, s in p.pre_history])
            chain.play(before, np.zeros(before.size))
        measured, true_pos, dac = chain.play(u, noise)
        return ActuatorRun(
            t=np.arange(u.size) * p.dt,
            command_v=u,
            dac_v=dac,
            displacement_um=measured,
            true_displacement_um=true_pos,
            seed=int(seed),
        )

    @cached_property
    def _constants(self) -> tuple:
        """Arguments of the compiled loop that do not change from run to run
        (:func:`pihyst.actuator._kernel.advance`)."""
        p = self.params
        h = p.dt / p.substeps
        lo, hi = p.dac_range_v
        adc_lo, adc_hi = p.sensor_range_um
        phi, gamma = self._mechanism
        values = dict(
            eta=self.hysteretic_share, softening=p.softening, stroke_um=p.stroke_um,
            full_v=p.full_voltage, amp_gain=p.amp_gain,
            amp_decay=1.0 - math.exp(-h * 2 * math.pi * p.amp_bandwidth_hz),
            sw_decay=1.0 - math.exp(-h / p.switching_time_s),
            dac_lo=lo, dac_hi=hi, dac_step=(hi - lo) / (2**p.dac_bits - 1),
            adc_lo=adc_lo, adc_hi=adc_hi, adc_lsb=(adc_hi - adc_lo) / (2**p.adc_bits - 1),
            sensor_offset_um=p.sensor_offset_um, sensor_gain=p.sensor_gain,
            phi00=phi[0, 0], phi01=phi[0, 1], phi10=phi[1, 0], phi11=phi[1, 1],
            gamma0=gamma[0], gamma1=gamma[1],
        )
        coeffs = np.array([values[name] for name in COEFFS], dtype=float)
        times = np.asarray(p.creep_times_s, dtype=float)
        # One relaxation per decade of time constant, each of this gain, makes the step response
        # grow by about creep_per_decade per decade over their span.
        creep_gain = np.full(times.size, p.creep_per_decade)
        creep_decay = 1.0 - np.exp(-h / times)
        delay_sub = round((p.latency_s - p.dt / 2) / h)
        return (coeffs, powers(coeffs, p.substeps), motion_map(coeffs, creep_gain, creep_decay, p.substeps),
                self._everett, p.substeps, delay_sub)

    def _at_rest(self) -> _Chain:
        """The chain at rest: de-energised stack, amplifier at 0 V, mechanism still, D/A at 0 V."""
        return _Chain(self._constants)


class _Chain:
    """The bench's state between batches of samples: streaming a record through :meth:`play` in
    batches gives the same samples as one batch."""

    def __init__(self, constants: tuple):
        self.constants = constants
        step_map, substeps, delay_sub = constants[2], constants[4], constants[5]
        self.state = np.zeros(4)
        self.creep = np.zeros(step_map.shape[0] - 2)
        self.line = np.zeros(delay_sub // substeps + 1)
        self.stack = np.zeros(64)
        self.depth = 1

    def play(self, volts: np.ndarray, noise: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(measured, true_pos, dac)`` of the D/A requests ``volts`` with ``noise`` (um) added
        to the readings; the state moves on."""
        coeffs, powers_, step_map, table, substeps, delay_sub = self.constants
        measured, true_pos, dac, self.stack, self.depth = advance(
            volts, noise, coeffs, powers_, step_map, table, substeps, delay_sub,
            self.state, self.creep, self.line, self.stack, self.depth)
        return measured, true_pos, dac
