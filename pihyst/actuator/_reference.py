"""The simulated bench as it was first written: the reference for the compiled loop.

:func:`simulate` is the original sub-step loop (the full Preisach sum over the memory stack at
every sub-step, the delayed command found by division, the stack sized for the worst case), and
:func:`reference_run` the original :meth:`Actuator.run` around it (converters and pre-history in
NumPy). Tests compare :mod:`._kernel` with it (to rounding, as that module's docstring says);
``benchmarks/bench_actuator.py`` times it beside the compiled loop. ``simulate.py_func`` is the
same loop in plain Python. The Preisach helpers here are the original ones too, compiled apart
from the loop (so called, not inlined, as the original was): the reference runs at the original
speed.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit

__all__ = ["reference_run", "simulate"]


@njit(cache=True)
def _everett(table: np.ndarray, alpha: float, beta: float) -> float:
    n = table.shape[0]
    if alpha <= beta:
        return 0.0
    fa = min(max(alpha, 0.0), 1.0) * (n - 1)
    fb = min(max(beta, 0.0), 1.0) * (n - 1)
    i = min(int(fa), n - 2)
    j = min(int(fb), n - 2)
    ta = fa - i
    tb = fb - j
    return (
        (1 - ta) * (1 - tb) * table[i, j]
        + ta * (1 - tb) * table[i + 1, j]
        + (1 - ta) * tb * table[i, j + 1]
        + ta * tb * table[i + 1, j + 1]
    )


@njit(cache=True)
def _preisach_push(stack: np.ndarray, depth: int, u: float) -> int:
    """Update the memory stack of alternating extrema with the new input ``u``.

    ``stack[0]`` is the starting minimum; ``stack[1], stack[3], ...`` are the dominant maxima and
    ``stack[2], stack[4], ...`` the dominant minima; ``stack[depth - 1]`` is the current input.
    Extrema that ``u`` passes are wiped out (the Preisach wiping-out property).
    """
    if depth == 1:
        if u > stack[0]:
            stack[1] = u
            return 2
        stack[0] = u
        return 1
    rising = stack[depth - 1] > stack[depth - 2]
    last = stack[depth - 1]
    if (rising and u < last) or ((not rising) and u > last):
        stack[depth] = u  # a reversal: the last input becomes an extremum
        depth += 1
    else:
        stack[depth - 1] = u
    # wipe out: while the current input passes the extremum two back, remove a pair
    while depth >= 4:
        cur = stack[depth - 1]
        prev_same = stack[depth - 3]
        if stack[depth - 1] > stack[depth - 2]:
            if cur >= prev_same:
                stack[depth - 3] = cur
                depth -= 2
            else:
                break
        else:
            if cur <= prev_same:
                stack[depth - 3] = cur
                depth -= 2
            else:
                break
    if depth == 3 and stack[2] <= stack[0]:
        depth = 1  # fell back to the starting minimum: de-energised state restored
        stack[0] = stack[2]
    return depth


@njit(cache=True)
def _preisach_output(table: np.ndarray, stack: np.ndarray, depth: int) -> float:
    """Output (0 at the starting minimum) from the memory stack:
    ``sum_k [E(M_k, m_{k-1}) - E(M_k, m_k)]``, the current input closing the last term."""
    out = 0.0
    k = 1
    while k < depth:
        big = stack[k]
        out += _everett(table, big, stack[k - 1])
        if k + 1 < depth:
            out -= _everett(table, big, stack[k + 1])
        k += 2
    return out


@njit(cache=True, nogil=True)
def simulate(
    dac,
    noise,
    table,
    eta,
    soft,
    stroke,
    full_v,
    amp_gain,
    amp_decay,
    sw_decay,
    creep_gain,
    creep_decay,
    phi,
    gamma,
    delay_sub,
    substeps,
    adc_lo,
    adc_hi,
    adc_levels,
    sensor_offset,
    sensor_gain,
):
    """Reading and true position per sample of the quantised D/A sequence ``dac``, from rest."""
    n = dac.shape[0]
    measured = np.empty(n)
    true_pos = np.empty(n)
    stack = np.zeros(4 * substeps * n + 8)
    depth = 1
    stack[0] = 0.0
    v_amp = 0.0
    u_h = 0.0
    n_creep = creep_gain.shape[0]
    creep = np.zeros(n_creep)
    pos = 0.0
    vel = 0.0
    lsb = (adc_hi - adc_lo) / (adc_levels - 1)
    qnorm = 1.0 - 0.5 * soft
    for k in range(n):
        reading = sensor_offset + sensor_gain * pos + noise[k]
        reading = min(max(reading, adc_lo), adc_hi)
        measured[k] = adc_lo + np.floor((reading - adc_lo) / lsb + 0.5) * lsb
        true_pos[k] = pos
        for j in range(substeps):
            idx = k * substeps + j - delay_sub
            if idx >= 0:
                cmd = dac[idx // substeps]
            else:
                cmd = 0.0
            v_amp += (amp_gain * cmd - v_amp) * amp_decay
            v_stack = min(max(v_amp, 0.0), full_v)
            u = v_stack / full_v
            u_h += (u - u_h) * sw_decay
            depth = _preisach_push(stack, depth, u_h)
            p = (1.0 - eta) * u + eta * _preisach_output(table, stack, depth)
            free = stroke * (p - 0.5 * soft * p * p) / qnorm
            total = free
            for c in range(n_creep):
                creep[c] += (creep_gain[c] * free - creep[c]) * creep_decay[c]
                total += creep[c]
            new_pos = phi[0, 0] * pos + phi[0, 1] * vel + gamma[0] * total
            vel = phi[1, 0] * pos + phi[1, 1] * vel + gamma[1] * total
            pos = new_pos
    return measured, true_pos


def reference_run(actuator, volts, *, seed: int = 0, loop=simulate):
    """``(dac_v, displacement_um, true_displacement_um)`` of the original ``Actuator.run``.

    ``actuator`` is an :class:`~pihyst.actuator.Actuator`; ``volts`` must already be a finite
    1-D float array. ``loop=simulate.py_func`` runs the loop in plain Python (slow).
    """
    p = actuator.params
    u = np.asarray(volts, dtype=float)
    lo, hi = p.dac_range_v
    step = (hi - lo) / (2**p.dac_bits - 1)
    dac = lo + np.round((np.clip(u, lo, hi) - lo) / step) * step
    rng = np.random.default_rng(int(seed) if p.session == 0 else (int(seed), p.session))
    noise = rng.normal(0.0, p.noise_um, size=u.size)
    held = [np.full(round(s / p.dt), v) for v, s in p.pre_history]
    n_pre = sum(h.size for h in held)
    if n_pre:
        before = lo + np.round((np.concatenate(held) - lo) / step) * step
        dac_all, noise_all = np.concatenate([before, dac]), np.concatenate([np.zeros(n_pre), noise])
    else:
        dac_all, noise_all = dac, noise
    h = p.dt / p.substeps
    amp_decay = 1.0 - math.exp(-h * 2 * math.pi * p.amp_bandwidth_hz)
    sw_decay = 1.0 - math.exp(-h / p.switching_time_s)
    times = np.asarray(p.creep_times_s, dtype=float)
    creep_decay = 1.0 - np.exp(-h / times)
    creep_gain = np.full(times.size, p.creep_per_decade)
    delay_sub = round((p.latency_s - p.dt / 2) / h)
    phi, gamma = actuator._mechanism
    measured, true_pos = loop(
        dac_all, noise_all, actuator._everett, actuator.hysteretic_share, p.softening, p.stroke_um,
        p.full_voltage, p.amp_gain, amp_decay, sw_decay, creep_gain, creep_decay, phi, gamma,
        delay_sub, p.substeps, p.sensor_range_um[0], p.sensor_range_um[1], 2**p.adc_bits,
        p.sensor_offset_um, p.sensor_gain,
    )
    return dac, measured[n_pre:], true_pos[n_pre:]
