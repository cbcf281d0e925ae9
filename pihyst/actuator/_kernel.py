"""The simulated bench's compiled loop: D/A, amplifier, Preisach stack, creep, mechanism, A/D.

One call of :func:`advance` plays a batch of D/A samples through the whole chain of chapter
section 5.1 (Fig. 12), sub-step by sub-step, and leaves the chain's state in the arrays it was
given, so that a record played in batches equals the record played in one call.

The arithmetic of every sub-step is that of the reference loop
(:func:`pihyst.actuator._reference.simulate`), term for term and in the same order, so the two
agree bit for bit. What is saved is repeated work, not arithmetic:

* the Preisach output ``sum_k [E(M_k, m_{k-1}) - E(M_k, m_k)]`` is a running sum over the memory
  stack in which only the last term involves the current input; the partial sum before it is
  kept while the stack below the current input is unchanged (the stack's depth tells: a
  reversal or a wipe-out always changes it), so a sub-step evaluates one Everett function
  instead of one or two per extremum;
* the loop latency is split into whole samples and a sub-step remainder once, so the delayed
  command of a sub-step is one of two values read per sample (no division per sub-step);
* while the current input keeps its direction and wipes nothing out, the stack is updated in
  registers (the same tests as :func:`preisach_push`, on cached values) and the Everett term
  that holds it is evaluated with its fixed corner's grid cell found once; that inner loop has
  no call in it, so its cache is never spilled to memory;
* the chain has no feedback (the command drives the amplifier, the amplifier the stack, the
  stack the mechanism), so each stage runs over a batch of sub-steps before the next: short
  loops whose iterations overlap in the processor, not one long one (one loop for the whole
  chain measured about twice as slow; running the drive beside the motion of the batch before,
  in one loop, gained nothing);
* the free strain (the Preisach output mixed with the field, softened) has no state, so it is
  a pass of its own that the compiler vectorises, and the motion loop keeps the first four creep
  relaxations in registers: what is left in each stage's loop is its own recurrence (a
  subtraction, a multiplication and an addition per sub-step);
* the memory stack starts small and grows when a batch could need room, instead of being sized
  for the worst case of one reversal per sub-step.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit

__all__ = ["BATCH_SUBSTEPS", "COEFFS", "STATE", "advance", "everett", "preisach_output", "preisach_push"]

#: Names of the entries of the ``coeffs`` array of :func:`advance`, in order.
COEFFS = (
    "eta", "softening", "stroke_um", "full_v", "amp_gain", "amp_decay", "sw_decay",
    "dac_lo", "dac_hi", "dac_step", "adc_lo", "adc_hi", "adc_lsb", "sensor_offset_um", "sensor_gain",
    "phi00", "phi01", "phi10", "phi11", "gamma0", "gamma1",
)
#: Sub-steps per batch: each stage runs over a batch before the next (the chain has no feedback).
BATCH_SUBSTEPS = 4096
#: Names of the entries of the ``state`` array of :func:`advance`, in order.
STATE = ("v_amp", "u_switched", "position", "velocity")


@njit(cache=True, inline="always")
def everett(table: np.ndarray, alpha: float, beta: float) -> float:
    """Everett function ``E(alpha, beta)``, bilinear in the tabulated grid over [0, 1]."""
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


@njit(cache=True, inline="always")
def preisach_push(stack: np.ndarray, depth: int, u: float) -> int:
    """Update the memory stack of alternating extrema with the new input ``u``.

    ``stack[0]`` is the starting minimum; ``stack[1], stack[3], ...`` are the dominant maxima and
    ``stack[2], stack[4], ...`` the dominant minima; ``stack[depth - 1]`` is the current input.
    Extrema that ``u`` passes are wiped out (the Preisach wiping-out property). The stack must
    have room for ``depth + 1`` entries. If the returned depth equals ``depth``, only
    ``stack[depth - 1]`` changed.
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


@njit(cache=True, inline="always")
def preisach_output(table: np.ndarray, stack: np.ndarray, depth: int) -> float:
    """Output (0 at the starting minimum) from the memory stack:
    ``sum_k [E(M_k, m_{k-1}) - E(M_k, m_k)]``, the current input closing the last term."""
    out = 0.0
    k = 1
    while k < depth:
        big = stack[k]
        out += everett(table, big, stack[k - 1])
        if k + 1 < depth:
            out -= everett(table, big, stack[k + 1])
        k += 2
    return out


@njit(cache=True, inline="always")
def _partial_output(table: np.ndarray, stack: np.ndarray, depth: int) -> float:
    """The running sum of :func:`preisach_output` up to the one Everett term that holds the
    current input ``stack[depth - 1]``, accumulated in the same order (so bit for bit)."""
    out = 0.0
    last = depth - 1
    k = 1
    while k < last:
        big = stack[k]
        out += everett(table, big, stack[k - 1])
        if k + 1 < last:
            out -= everett(table, big, stack[k + 1])
        k += 2
    return out


@njit(cache=True, inline="always")
def _cell(value: float, n: int) -> tuple[int, float]:
    """Grid cell and weight of one Everett argument, as :func:`everett` finds them."""
    f = min(max(value, 0.0), 1.0) * (n - 1)
    i = min(int(f), n - 2)
    return i, f - i


@njit(cache=True, nogil=True)
def _drive(volts, start, stop, ext, hold, rest, dac, coeffs, substeps, v_amp, u_h, field, switched):
    """Stage 1 over samples ``start:stop``: D/A, amplifier low-pass, switching lag.

    Writes the stack's normalised voltage ``u`` and its lagged copy ``u_h`` per sub-step.
    """
    full_v, amp_gain, amp_decay, sw_decay = coeffs[3], coeffs[4], coeffs[5], coeffs[6]
    dac_lo, dac_hi, dac_step = coeffs[7], coeffs[8], coeffs[9]
    s = 0
    for k in range(start, stop):
        level = dac_lo + np.rint((min(max(volts[k], dac_lo), dac_hi) - dac_lo) / dac_step) * dac_step
        dac[k] = level
        ext[hold + k] = level
        early = amp_gain * ext[k]  # sub-steps before `rest` still see the older sample
        late = amp_gain * ext[k + 1]
        for j in range(substeps):
            target = early if j < rest else late
            v_amp += (target - v_amp) * amp_decay
            u = min(max(v_amp, 0.0), full_v) / full_v
            u_h += (u - u_h) * sw_decay
            field[s] = u
            switched[s] = u_h
            s += 1
    return v_amp, u_h


@njit(cache=True, nogil=True)
def _hysteresis(table, stack, depth, values, m):
    """Stage 2: replace ``values[:m]`` (the lagged input) by the Preisach output, in order.

    Equals :func:`preisach_push` then :func:`preisach_output` per value. ``stack`` must have
    room for ``depth + m + 1`` entries. After each push that changes the stack's shape, an
    inner loop runs while the input keeps its direction and wipes nothing out: it has no call
    in it, so what it needs (the partial sum, the bounds, the fixed corner's cell) stays in
    registers.
    """
    n = table.shape[0]
    inf = np.inf
    s = 0
    while s < m:
        depth = preisach_push(stack, depth, values[s])
        if depth < 2:  # at the starting minimum: no output
            values[s] = 0.0
            s += 1
            continue
        partial = _partial_output(table, stack, depth)
        top = stack[depth - 1]
        fixed = stack[depth - 2]
        rising = top > fixed
        if depth >= 4:
            wipe = stack[depth - 3]
        else:
            wipe = inf if rising else -inf
        floor = stack[0] if depth == 3 else -inf
        ci, ct = _cell(fixed, n)
        closes = depth % 2 == 0  # E(current, last minimum) closes the sum; else E(last max, current)
        while True:
            if closes:
                if top <= fixed:  # E = 0 (and partial is never -0.0, so partial + 0.0 is partial)
                    values[s] = partial
                else:
                    i, ta = _cell(top, n)
                    values[s] = partial + (
                        (1 - ta) * (1 - ct) * table[i, ci]
                        + ta * (1 - ct) * table[i + 1, ci]
                        + (1 - ta) * ct * table[i, ci + 1]
                        + ta * ct * table[i + 1, ci + 1]
                    )
            else:
                if fixed <= top:
                    values[s] = partial
                else:
                    j, tb = _cell(top, n)
                    values[s] = partial - (
                        (1 - ct) * (1 - tb) * table[ci, j]
                        + ct * (1 - tb) * table[ci + 1, j]
                        + (1 - ct) * tb * table[ci, j + 1]
                        + ct * tb * table[ci + 1, j + 1]
                    )
            s += 1
            if s >= m:
                break
            u = values[s]
            if not (u > floor and ((rising and top <= u < wipe) or ((not rising) and wipe < u <= top))):
                break  # a reversal, a wipe-out or a return to rest: preisach_push decides
            stack[depth - 1] = u  # what preisach_push does here: no reversal, no wipe-out
            top = u
    return depth


@njit(cache=True, nogil=True)
def _free_strain(coeffs, field, hyst, m):
    """Stage 3a: replace ``hyst[:m]`` (the Preisach output) by the stack's free strain, um.

    The normalised strain mixes the reversible part (the field) and the irreversible one (the
    Preisach output); the stack softens towards the top. No state, so the loop vectorises.
    """
    eta, soft, stroke = coeffs[0], coeffs[1], coeffs[2]
    qnorm = 1.0 - 0.5 * soft
    quad = 0.5 * soft
    linear = 1.0 - eta
    for s in range(m):
        p = linear * field[s] + eta * hyst[s]
        hyst[s] = stroke * (p - quad * p * p) / qnorm


@njit(cache=True, nogil=True)
def _motion(start, stop, noise, coeffs, creep_gain, creep_decay, creep, substeps, pos, vel, free,
            measured, true_pos):
    """Stage 3b over samples ``start:stop``: A/D, creep, mechanism, from the free strain.

    The first four creep relaxations are held in registers (a relaxation kept in memory adds a
    store and a load to its chain every sub-step); any further ones are updated in ``creep``.
    The sum ``free + creep[0] + creep[1] + ...`` is accumulated in that order, as the reference.
    """
    adc_lo, adc_hi, lsb, sensor_offset, sensor_gain = coeffs[10:15]
    phi00, phi01, phi10, phi11, gamma0, gamma1 = coeffs[15:21]
    n_creep = creep_gain.shape[0]
    g0 = g1 = g2 = g3 = d0 = d1 = d2 = d3 = c0 = c1 = c2 = c3 = 0.0
    if n_creep > 0:
        g0, d0, c0 = creep_gain[0], creep_decay[0], creep[0]
    if n_creep > 1:
        g1, d1, c1 = creep_gain[1], creep_decay[1], creep[1]
    if n_creep > 2:
        g2, d2, c2 = creep_gain[2], creep_decay[2], creep[2]
    if n_creep > 3:
        g3, d3, c3 = creep_gain[3], creep_decay[3], creep[3]
    s = 0
    for k in range(start, stop):
        reading = sensor_offset + sensor_gain * pos + noise[k]
        reading = min(max(reading, adc_lo), adc_hi)
        measured[k] = adc_lo + np.floor((reading - adc_lo) / lsb + 0.5) * lsb
        true_pos[k] = pos
        for _ in range(substeps):
            f = free[s]
            total = f
            if n_creep > 0:
                c0 += (g0 * f - c0) * d0
                total += c0
                if n_creep > 1:
                    c1 += (g1 * f - c1) * d1
                    total += c1
                    if n_creep > 2:
                        c2 += (g2 * f - c2) * d2
                        total += c2
                        if n_creep > 3:
                            c3 += (g3 * f - c3) * d3
                            total += c3
                            for c in range(4, n_creep):
                                creep[c] += (creep_gain[c] * f - creep[c]) * creep_decay[c]
                                total += creep[c]
            new_pos = phi00 * pos + phi01 * vel + gamma0 * total
            vel = phi10 * pos + phi11 * vel + gamma1 * total
            pos = new_pos
            s += 1
    for c, value in enumerate((c0, c1, c2, c3)):
        if c < n_creep:
            creep[c] = value
    return pos, vel


@njit(cache=True, nogil=True)
def advance(volts, noise, coeffs, creep_gain, creep_decay, table, substeps, delay_sub,
            state, creep, line, stack, depth):
    """Play ``volts`` (one D/A request per sample) through the chain from the given state.

    Parameters
    ----------
    volts, noise : ndarray
        D/A requests (V, clipped and quantised here) and the interferometer noise (um) of each
        sample.
    coeffs : ndarray
        The constants named by :data:`COEFFS`.
    creep_gain, creep_decay : ndarray
        Gain and per-sub-step decay of each creep relaxation.
    table : ndarray
        Everett table.
    substeps, delay_sub : int
        Sub-steps per sample; latency from D/A update to stack in sub-steps.
    state, creep, line : ndarray
        Chain state, updated in place: :data:`STATE`; the creep relaxations; the last
        ``delay_sub // substeps + 1`` D/A outputs (zeros before the first sample).
    stack, depth : ndarray, int
        Preisach memory stack and its depth.

    Returns
    -------
    measured, true_pos, dac : ndarray
        The A/D reading, the mechanism's position when it is taken, and the D/A output, per
        sample.
    stack, depth : ndarray, int
        The memory stack (a larger array if it grew) and its depth.
    """
    n = volts.shape[0]
    v_amp, u_h, pos, vel = state[0], state[1], state[2], state[3]
    measured = np.empty(n)
    true_pos = np.empty(n)
    dac = np.empty(n)
    whole = delay_sub // substeps
    rest = delay_sub - whole * substeps
    hold = whole + 1
    ext = np.empty(hold + n)  # ext[hold + k] is the D/A output of sample k
    ext[:hold] = line
    batch = max(1, BATCH_SUBSTEPS // substeps)
    field = np.empty(batch * substeps)  # u: the stack's normalised voltage, per sub-step
    hyst = np.empty(batch * substeps)  # u_h, then the Preisach output of it
    for start in range(0, n, batch):
        stop = min(n, start + batch)
        m = (stop - start) * substeps
        v_amp, u_h = _drive(volts, start, stop, ext, hold, rest, dac, coeffs, substeps, v_amp, u_h,
                            field, hyst)
        if stack.shape[0] < depth + m + 2:  # a sub-step adds at most one extremum
            grown = np.empty(max(2 * stack.shape[0], depth + m + 2))
            grown[: stack.shape[0]] = stack
            stack = grown
        depth = _hysteresis(table, stack, depth, hyst, m)
        _free_strain(coeffs, field, hyst, m)
        pos, vel = _motion(start, stop, noise, coeffs, creep_gain, creep_decay, creep, substeps, pos,
                           vel, hyst, measured, true_pos)
    line[:] = ext[n:]
    state[0], state[1], state[2], state[3] = v_amp, u_h, pos, vel
    return measured, true_pos, dac, stack, depth
