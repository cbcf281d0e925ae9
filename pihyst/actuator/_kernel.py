"""The simulated bench's compiled loop: D/A, amplifier, Preisach stack, creep, mechanism, A/D.

One call of :func:`advance` plays a batch of D/A samples through the whole chain of chapter
section 5.1 (Fig. 12), sub-step by sub-step, and leaves the chain's state in the arrays it was
given, so that a record played in batches equals the record played in one call, bit for bit:
every rearrangement below is aligned to the samples (whole samples are what a batch holds), so
the arithmetic of a sub-step does not depend on where a batch starts.

The physics, the discretisation and the sub-steps are those of the reference loop
(:func:`pihyst.actuator._reference.simulate`); the arithmetic is an exact rearrangement of it,
so the two agree to rounding, not bit for bit (tests/test_actuator.py: the D/A output bit for
bit, the position within 1e-9 um, measured at most 7.8e-14 um; the A/D reading bit for bit but
where the reference's reading is within that of a quantisation boundary; the Preisach stage's
output within 1e-12 relative and its memory stack bit for bit). Each stage's loop was bound by
its own recurrence (a subtraction, a multiplication and an addition per sub-step, which the next
sub-step waits for); the rearrangements shorten what is carried from one sub-step to the next:

* the amplifier's target is held over each of a sample's two runs of sub-steps (the delayed D/A
  output changes once per sample, at a sub-step remainder of the loop latency), so its low-pass
  is solved in closed form over a run, ``v_j = target + (v_0 - target) (1 - decay)^j``, from
  powers computed once (:func:`powers`);
* the switching lag is advanced four sub-steps at a time, ``u_h(j + i) = b^i u_h(j) + y_i`` with
  ``b = 1 - decay`` and ``y_i`` from the inputs alone; where the lagged input is within rounding
  of the field (a held command) that form could turn it by 1e-16 where the reference, which
  moves it monotonically towards the field, does not, and a turn of any size opens a new Everett
  term (a step of a grid cell's mass in the output), so there the lag steps as the reference
  (:data:`LAG_GUARD`) and turns exactly where the reference turns;
* between two A/D samples the chain from the free strain on is linear (first-order creep
  relaxations, the exact discretisation of the mechanism), so a sample of it is one matrix
  (:func:`motion_map`, columns played by the reference's own sub-step): the strain's part of it is
  formed for the whole batch in loops the compiler vectorises, and what is carried from sample to
  sample is one product and a few additions (for the default four creep relaxations, the state is
  in registers and the products are summed in pairs);
* the Preisach output ``sum_k [E(M_k, m_{k-1}) - E(M_k, m_k)]`` is a running sum over the memory
  stack in which only the last term involves the current input; the partial sum before it is
  kept while the stack below the current input is unchanged (a reversal or a wipe-out always
  changes its depth). After each such change the run of inputs that keep the direction and wipe
  nothing out is found by a scan of comparisons (four inputs at a time), and the Everett term
  that holds them, whose other corner is fixed, is interpolated once at that corner into a line
  over the cells the run crosses: a run costs two loads and a linear interpolation per input;
* the free strain (the Preisach output mixed with the field, softened) has no state, so it is a
  pass of its own that the compiler vectorises; its constant factor is in the motion's matrix;
* the chain has no feedback (the command drives the amplifier, the amplifier the stack, the
  stack the mechanism), so each stage runs over a batch of sub-steps before the next;
* the memory stack starts small and grows when a batch could need room, instead of being sized
  for the worst case of one reversal per sub-step.
"""
from __future__ import annotations

import numpy as np

from .._jit import njit

__all__ = [
    "BATCH_SUBSTEPS", "COEFFS", "STATE", "advance", "everett", "motion_map", "powers", "preisach_output",
    "preisach_push",
]

#: Names of the entries of the ``coeffs`` array of :func:`advance`, in order.
COEFFS = (
    "eta", "softening", "stroke_um", "full_v", "amp_gain", "amp_decay", "sw_decay",
    "dac_lo", "dac_hi", "dac_step", "adc_lo", "adc_hi", "adc_lsb", "sensor_offset_um", "sensor_gain",
    "phi00", "phi01", "phi10", "phi11", "gamma0", "gamma1",
)
#: Sub-steps per batch: each stage runs over a batch before the next (the chain has no feedback).
BATCH_SUBSTEPS = 4096
#: Distance of the normalised input from its lagged copy (both in [0, 1]) times the smaller of
#: the lag's two weights below which :func:`_drive` steps the lag one sub-step at a time, as the
#: reference: far above the rounding (~1e-15) of its four-sub-step form, so that form never turns
#: the lagged input where the reference would not.
LAG_GUARD = 1e-12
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
def _drive(volts, start, stop, ext, hold, rest, dac, coeffs, substeps, powers, v_amp, u_h, field,
           switched):
    """Stage 1 over samples ``start:stop``: D/A, amplifier low-pass, switching lag.

    Writes the stack's normalised voltage ``u`` and its lagged copy ``u_h`` per sub-step. The
    D/A outputs of the batch are quantised first, in a pass of their own.
    ``powers[0, i]`` is ``(1 - amp_decay) ** i`` and ``powers[1, i]`` is ``(1 - sw_decay) ** i``
    (:func:`powers`).

    The amplifier's target is held over each of a sample's two runs of sub-steps (before
    ``rest`` the older D/A output, then the newer), so its low-pass ``v += (target - v) * decay``
    is solved in closed form over a run, ``v_j = target + (v_0 - target) (1 - decay)^j``: one
    subtraction, multiplication and addition per run carried from sub-step to sub-step, not one
    per sub-step. The switching lag ``u_h += (u - u_h) * decay`` is advanced four sub-steps at a
    time, ``u_h(j + i) = b^i u_h(j) + y_i`` with ``y_i = b y_(i-1) + decay u(j + i - 1)`` and
    ``b = 1 - decay``: the ``y_i`` need only the inputs, so what is carried is one multiplication
    and one addition per four sub-steps. Where ``u_h`` comes within :data:`LAG_GUARD` of the
    field, four sub-steps are stepped as the reference steps them instead, so that rounding never
    turns ``u_h`` (the reference moves it monotonically towards the field). The strides start at
    each sample's first sub-step, whatever the batch, so a record played in batches is played
    with the same arithmetic.
    """
    full_v, amp_gain, sw_decay = coeffs[3], coeffs[4], coeffs[6]
    # u = min(max(v, 0), full_v) / full_v as a product (to rounding; 0 and 1 exactly, monotone)
    per_volt = 1.0 / full_v
    dac_lo, dac_hi, dac_step = coeffs[7], coeffs[8], coeffs[9]
    amp = powers[0]
    b, b2, b3, b4 = powers[1, 1], powers[1, 2], powers[1, 3], powers[1, 4]
    guard = LAG_GUARD / min(sw_decay, b) if b > 0.0 else np.inf
    quads = substeps // 4 * 4
    s = 0
    for k in range(start, stop):  # the D/A outputs of the batch first: a pass the compiler vectorises
        dac[k] = dac_lo + np.rint((min(max(volts[k], dac_lo), dac_hi) - dac_lo) / dac_step) * dac_step
    ext[hold + start : hold + stop] = dac[start:stop]
    for k in range(start, stop):
        early = amp_gain * ext[k]  # sub-steps before `rest` still see the older sample
        late = amp_gain * ext[k + 1]
        away = v_amp - early
        for j in range(rest):
            field[s + j] = min(max(early + away * amp[j + 1], 0.0) * per_volt, 1.0)
        if rest > 0:
            v_amp = early + away * amp[rest]
        away = v_amp - late
        for j in range(rest, substeps):
            field[s + j] = min(max(late + away * amp[j - rest + 1], 0.0) * per_volt, 1.0)
        v_amp = late + away * amp[substeps - rest]
        for j in range(0, quads, 4):
            u0, u1, u2, u3 = field[s + j], field[s + j + 1], field[s + j + 2], field[s + j + 3]
            y1 = sw_decay * u0
            y2 = b * y1 + sw_decay * u1
            y3 = b * y2 + sw_decay * u2
            y4 = b * y3 + sw_decay * u3
            c1 = b * u_h + y1
            c2 = b2 * u_h + y2
            c3 = b3 * u_h + y3
            if (abs(u0 - u_h) > guard and abs(u1 - c1) > guard and abs(u2 - c2) > guard
                    and abs(u3 - c3) > guard):
                switched[s + j] = c1
                switched[s + j + 1] = c2
                switched[s + j + 2] = c3
                u_h = b4 * u_h + y4
                switched[s + j + 3] = u_h
            else:  # u_h within rounding of u: step as the reference, which never turns there
                for i in range(4):
                    u_h += (field[s + j + i] - u_h) * sw_decay
                    switched[s + j + i] = u_h
        for j in range(quads, substeps):
            u_h += (field[s + j] - u_h) * sw_decay
            switched[s + j] = u_h
        s += substeps
    return v_amp, u_h


@njit(cache=True)
def powers(coeffs, substeps):
    """Rows ``(1 - amp_decay) ** i`` and ``(1 - sw_decay) ** i`` for ``i = 0 .. max(substeps, 4)``."""
    out = np.empty((2, max(substeps, 4) + 1))
    for i in range(out.shape[1]):
        out[0, i] = (1.0 - coeffs[5]) ** i
        out[1, i] = (1.0 - coeffs[6]) ** i
    return out


@njit(cache=True, nogil=True)
def _hysteresis(table, stack, depth, values, m):
    """Stage 2: replace ``values[:m]`` (the lagged input) by the Preisach output, in order.

    Equals :func:`preisach_push` then :func:`preisach_output` per value, to rounding (the stack
    itself bit for bit). ``stack`` must have room for ``depth + m + 1`` entries. After each push
    that changes the stack's shape, the run of inputs that keep the direction and wipe nothing
    out is found first (a scan of comparisons); over that run only the Everett term that holds
    the current input changes, and its other corner is fixed, so the table is interpolated once
    at that corner into a line over the cells the run crosses (the run is monotone) and the run
    is evaluated from the line: two loads and a linear interpolation per input, in a loop with
    no branch the compiler must keep.
    """
    n = table.shape[0]
    inf = np.inf
    line = np.empty(n)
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
        # the run: the inputs after this one that neither reverse, wipe out nor return to rest
        # (rising, the floor is -inf: the stack is three deep only after a fall from the first
        # maximum; falling, the input must stay above both the floor and the extremum it would
        # wipe out; the tests joined by `&`, not `and`: one branch per four inputs, then per one)
        e = s + 1
        if rising:
            while e + 4 <= m:  # four at a time: monotone and the last below the bound is all four
                u0, u1, u2, u3 = values[e], values[e + 1], values[e + 2], values[e + 3]
                if not ((top <= u0) & (u0 <= u1) & (u1 <= u2) & (u2 <= u3) & (u3 < wipe)):
                    break
                top = u3
                e += 4
            while e < m:
                u = values[e]
                if not ((top <= u) & (u < wipe)):
                    break
                top = u
                e += 1
        else:
            above = max(floor, wipe)
            while e + 4 <= m:
                u0, u1, u2, u3 = values[e], values[e + 1], values[e + 2], values[e + 3]
                if not ((u0 <= top) & (u1 <= u0) & (u2 <= u1) & (u3 <= u2) & (above < u3)):
                    break
                top = u3
                e += 4
            while e < m:
                u = values[e]
                if not ((above < u) & (u <= top)):
                    break
                top = u
                e += 1
        stack[depth - 1] = top  # what preisach_push does for each of them
        first, last = values[s], top
        lo_cell = _cell(min(first, last), n)[0]
        hi_cell = _cell(max(first, last), n)[0] + 1
        ci, ct = _cell(fixed, n)
        if depth % 2 == 0:  # E(current, last minimum) closes the sum: the column at the minimum
            for i in range(lo_cell, hi_cell + 1):
                line[i] = (1 - ct) * table[i, ci] + ct * table[i, ci + 1]
            for t in range(s, e):
                u = values[t]
                i, ta = _cell(u, n)
                term = (1 - ta) * line[i] + ta * line[i + 1]
                values[t] = partial + term if u > fixed else partial
        else:  # E(last maximum, current) closes it: the row at the maximum
            for j in range(lo_cell, hi_cell + 1):
                line[j] = (1 - ct) * table[ci, j] + ct * table[ci + 1, j]
            for t in range(s, e):
                u = values[t]
                j, tb = _cell(u, n)
                term = (1 - tb) * line[j] + tb * line[j + 1]
                values[t] = partial - term if fixed > u else partial
        s = e
    return depth


@njit(cache=True, nogil=True)
def _free_strain(coeffs, field, hyst, samples, substeps, strain):
    """Stage 3a: the stack's free strain, in units of ``stroke_um / (1 - softening / 2)``, of each
    sub-step of ``samples`` samples, from the field ``field`` and the Preisach output ``hyst``,
    into ``strain[j, k]`` (sub-step ``j`` of sample ``k``: the motion stage reads it a sub-step at a
    time across the samples).

    The normalised strain mixes the reversible part (the field) and the irreversible one (the
    Preisach output); the stack softens towards the top. No state. The constant factor
    ``stroke_um / (1 - softening / 2)`` of the reference's ``stroke * (p - soft / 2 p^2) / qnorm``
    is in the motion's map instead (:func:`motion_map`), which is linear in the strain.
    """
    eta, soft = coeffs[0], coeffs[1]
    quad = 0.5 * soft
    linear = 1.0 - eta
    for s in range(samples * substeps):  # a pass the compiler vectorises, then the transposition
        p = linear * field[s] + eta * hyst[s]
        hyst[s] = p - quad * p * p
    for j in range(substeps):
        for k in range(samples):
            strain[j, k] = hyst[k * substeps + j]


@njit(cache=True, inline="always")
def _substep(coeffs, creep_gain, creep_decay, x, f):
    """One sub-step of creep and mechanism, as the reference loop writes it, on the state
    ``x = (position, velocity, creep_0, creep_1, ...)`` in place, from the free strain ``f``."""
    phi00, phi01, phi10, phi11, gamma0, gamma1 = coeffs[15:21]
    total = f
    for c in range(creep_gain.shape[0]):
        x[2 + c] += (creep_gain[c] * f - x[2 + c]) * creep_decay[c]
        total += x[2 + c]
    pos, vel = x[0], x[1]
    x[0] = phi00 * pos + phi01 * vel + gamma0 * total
    x[1] = phi10 * pos + phi11 * vel + gamma1 * total


@njit(cache=True)
def motion_map(coeffs, creep_gain, creep_decay, substeps):
    """The creep and mechanism over one sample as one linear map, ``x' = A x + B f``.

    The state ``x`` is ``(position, velocity, creep_0, creep_1, ...)`` at a sample's start and
    ``f`` the free strain of its sub-steps. Between two A/D samples the chain from the free
    strain on is linear (first-order creep relaxations, the exact discretisation of the
    mechanism with the strain held over a sub-step), so ``substeps`` sub-steps of it are one
    matrix: column ``c`` of ``A`` is the sub-step recurrence (:func:`_substep`, the reference
    loop's arithmetic) played from the unit state ``c`` with no strain, column ``j`` of ``B``
    from rest with a unit strain at sub-step ``j`` only, times the strain's unit
    ``stroke_um / (1 - softening / 2)`` (:func:`_free_strain` leaves that factor out).

    Returns
    -------
    ndarray
        ``[A | B]``, shape ``(2 + n_creep, 2 + n_creep + substeps)``.
    """
    dim = 2 + creep_gain.shape[0]
    scale = coeffs[2] / (1.0 - 0.5 * coeffs[1])  # stroke_um / (1 - softening / 2): the strain's unit
    out = np.zeros((dim, dim + substeps))
    x = np.empty(dim)
    for col in range(dim + substeps):
        x[:] = 0.0
        if col < dim:
            x[col] = 1.0
        for j in range(substeps):
            _substep(coeffs, creep_gain, creep_decay, x, 1.0 if col == dim + j else 0.0)
        out[:, col] = x if col < dim else x * scale
    return out


@njit(cache=True, nogil=True)
def _motion(start, stop, noise, coeffs, step_map, state, substeps, strain, part, measured, true_pos):
    """Stage 3b over samples ``start:stop``: A/D, creep, mechanism, from the free strain.

    ``state`` is ``(position, velocity, creep_0, ...)``, moved on in place one sample at a time
    by ``step_map`` (:func:`motion_map`). The strain's part ``B f`` of every sample of the batch
    is formed first, a sub-step at a time across the samples (``part[r, k] += B[r, j] f[j, k]``,
    in the order of ``j`` for each sample: loops the compiler vectorises, and the same sums
    whatever the batch); then the state is carried from sample to sample, which is one product
    and ``len(state)`` additions deep per sample instead of the sub-steps' recurrences (a state
    of six, four creep relaxations, in registers by :func:`_carry6`).
    """
    adc_lo, adc_hi, lsb, sensor_offset, sensor_gain = coeffs[10:15]
    dim = state.shape[0]
    samples = stop - start
    part[:, :samples] = 0.0
    for j in range(substeps):
        for r in range(dim):
            coef = step_map[r, dim + j]
            for k in range(samples):
                part[r, k] += coef * strain[j, k]
    if dim == 6:
        _carry6(start, samples, noise, coeffs, step_map, state, part, measured, true_pos)
        return
    x = state.copy()
    nxt = np.empty(dim)
    for k in range(samples):
        reading = sensor_offset + sensor_gain * x[0] + noise[start + k]
        reading = min(max(reading, adc_lo), adc_hi)
        measured[start + k] = adc_lo + np.floor((reading - adc_lo) / lsb + 0.5) * lsb
        true_pos[start + k] = x[0]
        for r in range(dim):
            acc = part[r, k]
            for c in range(dim):
                acc += step_map[r, c] * x[c]
            nxt[r] = acc
        x[:] = nxt
    state[:] = x


@njit(cache=True, inline="always")
def _row(step_map, r, x0, x1, x2, x3, x4, x5):
    """Row ``r`` of the state's part of :func:`motion_map` times the state, summed in pairs."""
    return ((step_map[r, 0] * x0 + step_map[r, 1] * x1) + (step_map[r, 2] * x2 + step_map[r, 3] * x3)
            + (step_map[r, 4] * x4 + step_map[r, 5] * x5))


@njit(cache=True, nogil=True)
def _carry6(start, samples, noise, coeffs, step_map, state, part, measured, true_pos):
    """The sample-to-sample part of :func:`_motion` for a state of six (four creep relaxations,
    the default bench): the state in registers, the products summed in pairs, so what is carried
    from one sample to the next is a product and four additions."""
    adc_lo, adc_hi, lsb, sensor_offset, sensor_gain = coeffs[10:15]
    x0, x1, x2, x3, x4, x5 = state[0], state[1], state[2], state[3], state[4], state[5]
    for k in range(samples):
        reading = sensor_offset + sensor_gain * x0 + noise[start + k]
        reading = min(max(reading, adc_lo), adc_hi)
        measured[start + k] = adc_lo + np.floor((reading - adc_lo) / lsb + 0.5) * lsb
        true_pos[start + k] = x0
        n0 = part[0, k] + _row(step_map, 0, x0, x1, x2, x3, x4, x5)
        n1 = part[1, k] + _row(step_map, 1, x0, x1, x2, x3, x4, x5)
        n2 = part[2, k] + _row(step_map, 2, x0, x1, x2, x3, x4, x5)
        n3 = part[3, k] + _row(step_map, 3, x0, x1, x2, x3, x4, x5)
        n4 = part[4, k] + _row(step_map, 4, x0, x1, x2, x3, x4, x5)
        n5 = part[5, k] + _row(step_map, 5, x0, x1, x2, x3, x4, x5)
        x0, x1, x2, x3, x4, x5 = n0, n1, n2, n3, n4, n5
    state[0], state[1], state[2], state[3], state[4], state[5] = x0, x1, x2, x3, x4, x5


@njit(cache=True, nogil=True)
def advance(volts, noise, coeffs, powers, step_map, table, substeps, delay_sub, state, creep, line,
            stack, depth):
    """Play ``volts`` (one D/A request per sample) through the chain from the given state.

    Parameters
    ----------
    volts, noise : ndarray
        D/A requests (V, clipped and quantised here) and the interferometer noise (um) of each
        sample.
    coeffs : ndarray
        The constants named by :data:`COEFFS`.
    powers, step_map : ndarray
        The low-passes' decays to the powers of the sub-steps (:func:`powers`) and the creep and
        mechanism over one sample (:func:`motion_map`), both from ``coeffs``, computed once.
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
    v_amp, u_h = state[0], state[1]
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
    strain = np.empty((substeps, batch))  # the free strain, sub-step by sample
    part = np.empty((step_map.shape[0], batch))  # the strain's part of each sample's map
    x = np.empty(2 + creep.shape[0])  # position, velocity, creep relaxations
    x[0], x[1] = state[2], state[3]
    x[2:] = creep
    for start in range(0, n, batch):
        stop = min(n, start + batch)
        m = (stop - start) * substeps
        v_amp, u_h = _drive(volts, start, stop, ext, hold, rest, dac, coeffs, substeps, powers, v_amp,
                            u_h, field, hyst)
        if stack.shape[0] < depth + m + 2:  # a sub-step adds at most one extremum
            grown = np.empty(max(2 * stack.shape[0], depth + m + 2))
            grown[: stack.shape[0]] = stack
            stack = grown
        depth = _hysteresis(table, stack, depth, hyst, m)
        _free_strain(coeffs, field, hyst, stop - start, substeps, strain)
        _motion(start, stop, noise, coeffs, step_map, x, substeps, strain, part, measured, true_pos)
    line[:] = ext[n:]
    state[0], state[1], state[2], state[3] = v_amp, u_h, x[0], x[1]
    creep[:] = x[2:]
    return measured, true_pos, dac, stack, depth
