"""The simulated actuator: determinism, Preisach properties, physical parts, parameter errors."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest

from pihyst.actuator import _kernel, _reference
from pihyst.actuator._kernel import preisach_output, preisach_push
from pihyst.actuator._simulator import Actuator, ActuatorError, ActuatorParams, _everett_table
from pihyst.errors import PihystError

QUIET = dict(noise_um=0.0, creep_per_decade=0.0, switching_time_s=1e-7)


def triangle_volts(lo, hi, periods, samples_per_period):
    half = samples_per_period // 2
    up = np.linspace(lo, hi, half, endpoint=False)
    down = np.linspace(hi, lo, half, endpoint=False)
    return np.concatenate(
        [np.linspace(0, lo, 200, endpoint=False), np.tile(np.concatenate([up, down]), periods), [lo]]
    )


def test_same_seed_same_run_and_noise_differs_with_seed():
    act = Actuator()
    v = 5 - 4 * np.cos(2 * np.pi * 10 * np.arange(1500) * 1e-3)
    a, b, c = act.run(v, seed=7), act.run(v, seed=7), act.run(v, seed=8)
    np.testing.assert_array_equal(a.displacement_um, b.displacement_um)
    assert not np.array_equal(a.displacement_um, c.displacement_um)
    np.testing.assert_array_equal(a.true_displacement_um, c.true_displacement_um)
    noise = a.displacement_um - a.true_displacement_um
    assert 0.001 < noise.std() < 0.006  # a few nm, read by a 16-bit A/D


@pytest.mark.parametrize("push, output", [(preisach_push, preisach_output),
                                          (_reference._preisach_push, _reference._preisach_output)])
def test_preisach_memory_stack_matches_a_grid_of_relays(push, output):
    params = ActuatorParams(preisach_grid=21)
    table = _everett_table(params)
    n = table.shape[0] - 1
    mass = np.zeros((n, n))  # cell (i, j): relay up at (i + 1) / n, down at j / n
    for i in range(n):
        for j in range(i + 1):
            mass[i, j] = (
                table[i + 1, j] - table[i, j] - table[i + 1, j + 1] + table[i, j + 1]
                if j < i
                else table[i + 1, j] - table[i + 1, j + 1]
            )
    rng = np.random.default_rng(3)
    nodes = rng.integers(0, n + 1, size=300)
    relays = np.zeros((n, n), dtype=bool)
    stack = np.zeros(2 * nodes.size + 4)
    depth = 1
    for node in nodes:
        u = node / n
        for i in range(n):
            for j in range(i + 1):
                if u >= (i + 1) / n - 1e-12:
                    relays[i, j] = True
                elif u <= j / n + 1e-12:
                    relays[i, j] = False
        depth = push(stack, depth, u)
        assert output(table, stack, depth) == pytest.approx(mass[relays].sum(), abs=1e-12)


def test_minor_loops_close():
    act = Actuator(ActuatorParams(**QUIET))
    v = triangle_volts(3.0, 6.0, periods=4, samples_per_period=4000)  # 0.25 Hz: quasi-static
    run = act.run(v, seed=0)
    y = run.true_displacement_um[200:-1].reshape(4, 4000)
    np.testing.assert_allclose(y[2], y[3], atol=2e-3)  # the same closed loop every period
    assert np.ptp(y[3]) > 3.0


def test_stroke_hysteresis_and_softening_of_the_major_loop():
    params = ActuatorParams(**QUIET)
    act = Actuator(params)
    v = triangle_volts(0.0, 10.0, periods=2, samples_per_period=8000)
    y = act.run(v, seed=0).true_displacement_um[200 + 8000 : -1]
    x = v[200 + 8000 : -1]
    assert y.max() == pytest.approx(params.stroke_um, rel=0.03)
    up, down = y[:4000], y[4000:][::-1]
    grid = np.linspace(0.5, 9.5, 91)
    width = np.interp(grid, x[4000:][::-1], down) - np.interp(grid, x[:4000], up)
    assert 0.15 <= width.max() / np.ptp(y) <= 0.22
    assert act.nominal_gain_um_per_v == pytest.approx(1.5)


def test_small_signal_gain_softens_towards_the_top():
    act = Actuator(ActuatorParams(**QUIET))
    gains = []
    for centre in (1.5, 8.5):
        v = triangle_volts(centre - 0.3, centre + 0.3, periods=3, samples_per_period=2000)
        y = act.run(v, seed=0).true_displacement_um[-2000:]
        gains.append(np.ptp(y) / 0.6)
    assert gains[1] < 0.95 * gains[0]


def _loop_area(x, y):
    return abs(np.trapezoid(y, x))


def test_loop_widens_with_rate_from_the_material_alone():
    slow = ActuatorParams(noise_um=0.0, creep_per_decade=0.0)
    fast_free = slow.replace(switching_time_s=1e-7)
    t = np.arange(3000) * 1e-3
    areas = {}
    for name, p in (("material", slow), ("none", fast_free)):
        act = Actuator(p)
        for f in (1.0, 19.0):
            v = 5 - 4 * np.cos(2 * np.pi * f * t)
            y = act.run(v, seed=0).true_displacement_um
            n = round(1000 / f)
            areas[name, f] = _loop_area(v[-n:], y[-n:])
    widening = areas["material", 19.0] / areas["material", 1.0]
    assert widening > areas["none", 19.0] / areas["none", 1.0] > 1.0


def test_heavy_load_lowers_the_resonance_and_overshoots_turns():
    light, heavy = ActuatorParams(), ActuatorParams.heavy_load()
    assert light.loaded_resonance_hz == pytest.approx(800.0)
    assert heavy.loaded_resonance_hz < 300.0
    v = triangle_volts(1.0, 9.0, periods=3, samples_per_period=124)  # 8 Hz triangle
    k = int(np.argmax(v[300:450])) + 300  # a turning point of the command
    rises_while_falling = {}
    for name, p in (("light", light), ("heavy", heavy)):
        y = Actuator(p.replace(noise_um=0.0)).run(v, seed=0).true_displacement_um
        # beyond the latency (2 samples) the command falls; the heavy mass rings back up
        rises_while_falling[name] = bool(np.any(np.diff(y[k + 2 : k + 40]) > 0))
    assert rises_while_falling == {"light": False, "heavy": True}


def test_dac_quantises_and_clips():
    run = Actuator().run(np.array([-1.0, 5.0000001, 12.0]), seed=0)
    step = 10.0 / 65535
    assert run.dac_v[0] == 0.0 and run.dac_v[2] == 10.0
    assert abs(run.dac_v[1] / step - round(run.dac_v[1] / step)) < 1e-6
    np.testing.assert_array_equal(run.command_v, [-1.0, 5.0000001, 12.0])


@pytest.mark.parametrize(
    "changes, quoted",
    [
        ({"amp_gain": -1.0}, "-1.0"),
        ({"hysteresis": 0.7}, "0.7"),
        ({"latency_s": 1e-4}, "0.0001"),
        ({"substeps": 0}, "0"),
        ({"dac_range_v": (1.0, 10.0)}, "(1.0, 10.0)"),
        ({"creep_times_s": (1.0, -2.0)}, "-2.0"),
    ],
)
def test_bad_parameters_raise_errors_that_quote_the_value(changes, quoted):
    with pytest.raises(ActuatorError, match=None) as info:
        ActuatorParams(**changes)
    assert quoted in str(info.value)
    assert isinstance(info.value, PihystError) and isinstance(info.value, ValueError)


def test_bad_commands_raise():
    act = Actuator()
    with pytest.raises(ActuatorError, match="finite"):
        act.run(np.array([0.0, np.nan]))
    with pytest.raises(ActuatorError, match="1-D"):
        act.run(np.zeros((2, 2)))
    with pytest.raises(ActuatorError, match="seed"):
        act.run(np.zeros(3), seed=1.5)


def test_params_round_trip_through_dict():
    p = ActuatorParams.heavy_load()
    d = p.to_dict()
    back = ActuatorParams(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})
    assert back == p


# -- sessions of the same stack (ActuatorParams.new_session) ----------------------------------

def session_volts():
    t = np.arange(3000) * 1e-3
    return 5 - 4 * np.cos(2 * np.pi * 5 * t)


def test_new_session_reads_the_same_stack_through_the_documented_offset_and_gain():
    base = ActuatorParams(noise_um=0.0)
    new = base.new_session(11, offset_um=1.7, gain=0.99, pre_history=())
    assert (new.sensor_offset_um, new.sensor_gain) == (1.7, 0.99)
    for name in ("hysteresis", "softening", "creep_per_decade", "latency_s", "resonance_hz"):
        assert getattr(new, name) == getattr(base, name)
    v = session_volts()
    a, b = Actuator(base).run(v, seed=3), Actuator(new).run(v, seed=3)
    np.testing.assert_array_equal(a.true_displacement_um, b.true_displacement_um)  # same stack
    lsb = (base.sensor_range_um[1] - base.sensor_range_um[0]) / (2**base.adc_bits - 1)
    expected = 1.7 + 0.99 * a.true_displacement_um
    assert np.max(np.abs(b.displacement_um - expected)) <= 0.5 * lsb + 1e-12
    assert np.max(np.abs(b.displacement_um - a.displacement_um)) > 1.6


def test_new_session_composes_with_the_old_sessions_offset_and_gain():
    first = ActuatorParams().new_session(1, offset_um=1.0, gain=1.01, pre_history=())
    second = first.new_session(2, offset_um=-0.5, gain=1.02, pre_history=())
    assert second.sensor_offset_um == pytest.approx(0.5)
    assert second.sensor_gain == pytest.approx(1.01 * 1.02)


def test_new_session_is_deterministic_with_its_seed_and_draws_within_the_documented_ranges():
    from pihyst.actuator import SESSION_GAIN, SESSION_OFFSET_UM

    base = ActuatorParams()
    assert base.new_session(5) == base.new_session(5)
    assert base.new_session(5) == base.new_session(np.random.default_rng(5))
    assert base.new_session(5) != base.new_session(6)
    sessions = [base.new_session(s) for s in range(20)]
    for p in sessions:
        assert abs(p.sensor_offset_um) <= SESSION_OFFSET_UM
        assert abs(p.sensor_gain - 1) <= SESSION_GAIN
        assert 2 <= len(p.pre_history) <= 4 and p.pre_history[-1][0] == 0.0
        assert p.session > 0
    assert len({p.sensor_offset_um for p in sessions}) == 20
    v = session_volts()
    a = Actuator(base.new_session(5)).run(v, seed=2)
    b = Actuator(base.new_session(5)).run(v, seed=2)
    np.testing.assert_array_equal(a.displacement_um, b.displacement_um)


def test_a_given_part_leaves_the_other_draws_alone():
    base = ActuatorParams()
    drawn = base.new_session(9)
    given = base.new_session(9, offset_um=0.25)
    assert given.sensor_offset_um == 0.25
    assert (given.sensor_gain, given.pre_history, given.session) == (
        drawn.sensor_gain, drawn.pre_history, drawn.session)


def test_session_number_gives_other_noise_on_the_same_seed():
    base = ActuatorParams()
    other = base.new_session(4, offset_um=0.0, gain=1.0, pre_history=())
    v = session_volts()
    a, b = Actuator(base).run(v, seed=1), Actuator(other).run(v, seed=1)
    np.testing.assert_array_equal(a.true_displacement_um, b.true_displacement_um)
    assert not np.array_equal(a.displacement_um, b.displacement_um)
    assert 0.001 < np.std(b.displacement_um - b.true_displacement_um) < 0.006


def test_pre_history_gives_another_creep_state_and_a_rest_at_zero_changes_nothing():
    base = ActuatorParams(noise_um=0.0)
    v = session_volts()
    plain = Actuator(base).run(v, seed=1)
    rested = Actuator(base.replace(pre_history=((0.0, 2.0),))).run(v, seed=1)
    np.testing.assert_array_equal(plain.true_displacement_um, rested.true_displacement_um)
    held = Actuator(base.replace(pre_history=((9.0, 20.0), (0.0, 1.0)))).run(v, seed=1)
    assert held.t.size == plain.t.size and held.t[0] == 0.0  # the pre-history is not recorded
    diff = held.true_displacement_um - plain.true_displacement_um
    # creep left from 20 s at 9 V: largest at the start, decaying through the record
    assert np.abs(diff[:200]).max() > 0.02
    assert np.abs(diff[-200:]).max() < np.abs(diff[:200]).max()


def test_session_fields_survive_to_dict():
    p = ActuatorParams().new_session(3)
    d = p.to_dict()
    assert d["pre_history"] == [list(h) for h in p.pre_history]
    back = ActuatorParams(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})
    assert back == p


@pytest.mark.parametrize("changes, words", [
    (dict(sensor_gain=0.0), "sensor_gain"),
    (dict(sensor_offset_um=float("nan")), "sensor_offset_um"),
    (dict(session=-1), "session"),
    (dict(pre_history=((11.0, 1.0),)), "pre_history volts"),
    (dict(pre_history=((5.0, 0.0),)), "pre_history seconds"),
    (dict(pre_history=(5.0,)), "(volts, seconds)"),
    (dict(pre_history=((5.0, 4000.0),)), "at most 3600"),
])
def test_bad_session_fields_are_refused(changes, words):
    with pytest.raises(ActuatorError) as e:
        ActuatorParams(**changes)
    assert words in str(e.value)


@pytest.mark.parametrize("kwargs, words", [
    (dict(rng="seed"), "`rng`"), (dict(gain=-1.0), "`gain`"), (dict(offset_um=float("inf")), "offset_um"),
    (dict(session=-2), "session"),
])
def test_bad_new_session_arguments_are_refused(kwargs, words):
    rng = kwargs.pop("rng", 1)
    with pytest.raises(ActuatorError) as e:
        ActuatorParams().new_session(rng, **kwargs)
    assert words in str(e.value)


# -- the compiled batch loop (_kernel) against the original loop (_reference) ------------------

BENCHES = {
    "default": ActuatorParams(),
    "heavy load": ActuatorParams.heavy_load(),
    "heavier, no noise": ActuatorParams.heavy_load(0.2, noise_um=0.0),
    "latency 1.3 ms": ActuatorParams(latency_s=1.3e-3),
    "latency half a sample": ActuatorParams(latency_s=0.5e-3),
    "latency 5.2 ms, 7 sub-steps": ActuatorParams(latency_s=5.2e-3, substeps=7),
    "strong fast creep": ActuatorParams(creep_per_decade=0.03, creep_times_s=(0.01, 0.1, 1.0)),
    "no creep terms": ActuatorParams(creep_times_s=()),
    "one creep term": ActuatorParams(creep_times_s=(0.05,)),
    # past the four relaxations the motion loop holds in registers: the rest in memory, in order
    "six creep terms": ActuatorParams(creep_per_decade=0.02,
                                      creep_times_s=(0.003, 0.03, 0.3, 3.0, 0.01, 30.0)),
    "drawn session": ActuatorParams().new_session(3),
    "given session": ActuatorParams().new_session(4, offset_um=1.5, gain=1.01,
                                                  pre_history=((9.0, 0.7), (2.0, 0.25))),
    "coarse converters, clipping": ActuatorParams(sensor_range_um=(0.0, 8.0), dac_bits=8, adc_bits=10),
    "coarse grid, instant switching": ActuatorParams(preisach_grid=31, switching_time_s=1e-7,
                                                     hysteresis=0.1, softening=0.0),
}


def bench_inputs(n=1200):
    t = np.arange(n) * 1e-3
    steps = np.repeat(np.random.default_rng(0).uniform(-1.0, 11.0, n // 20 + 1), 20)[:n]
    return {"sine": 5 - 4 * np.cos(2 * np.pi * 10 * t), "steps": steps,
            "chirp": 5 + 5.5 * np.sin(2 * np.pi * (1 + 40 * t) * t)}


#: Largest difference allowed between the batch loop's mechanism position and the reference
#: loop's, um. The batch loop solves the amplifier's and the switching lag's low-passes and the
#: mechanism between samples in exact rearrangements of the reference's recurrences (see
#: pihyst/actuator/_kernel.py), which round differently: over these benches the two differ by at
#: most 7.8e-14 um (sums of tens of terms of up to 20 um, each rounded at 2e-16 relative). The
#: bound is ten thousand times that and still five orders of magnitude below the A/D's step
#: (3.8e-4 um) and the interferometer noise (3e-3 um); a wrong coefficient or a sub-step out of
#: place moves the position by far more.
POSITION_TOLERANCE_UM = 1e-9


def assert_matches_reference(act, run, reference, seed):
    """The D/A output bit for bit, the position to :data:`POSITION_TOLERANCE_UM`, and the A/D
    reading bit for bit except where the reference's reading lies within that tolerance of a
    quantisation boundary (rounding there may pick the level next to it: one step apart)."""
    p = act.params
    dac, measured, true_pos = reference
    np.testing.assert_array_equal(run.dac_v, dac)
    np.testing.assert_allclose(run.true_displacement_um, true_pos, rtol=0, atol=POSITION_TOLERANCE_UM)
    differ = np.flatnonzero(run.displacement_um != measured)
    if differ.size:
        lo, hi = p.sensor_range_um
        lsb = (hi - lo) / (2**p.adc_bits - 1)
        noise = np.random.default_rng(seed if p.session == 0 else (seed, p.session)).normal(
            0.0, p.noise_um, true_pos.size)
        reading = p.sensor_offset_um + p.sensor_gain * true_pos[differ] + noise[differ]
        levels = (np.clip(reading, lo, hi) - lo) / lsb + 0.5
        to_boundary = np.abs(levels - np.round(levels)) * lsb
        assert np.all(to_boundary <= p.sensor_gain * POSITION_TOLERANCE_UM), differ
        np.testing.assert_allclose(np.abs(run.displacement_um[differ] - measured[differ]), lsb, rtol=1e-9)


@pytest.mark.parametrize("name", sorted(BENCHES))
def test_compiled_batch_loop_equals_the_reference_loop_to_rounding(name):
    act = Actuator(BENCHES[name])
    for volts in bench_inputs().values():
        run = act.run(volts, seed=5)
        assert_matches_reference(act, run, _reference.reference_run(act, volts, seed=5), seed=5)


def test_reference_loop_compiled_equals_it_in_plain_python():
    act = Actuator(ActuatorParams(latency_s=1.3e-3))
    volts = bench_inputs(60)["chirp"]
    compiled = _reference.reference_run(act, volts, seed=2)
    plain = _reference.reference_run(act, volts, seed=2, loop=_reference.simulate.py_func)
    for a, b in zip(compiled, plain, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("name", ["default", "latency 5.2 ms, 7 sub-steps", "given session",
                                  "six creep terms", "no creep terms"])
def test_a_record_played_in_batches_equals_it_played_whole(name):
    act = Actuator(BENCHES[name])
    volts = np.concatenate(list(bench_inputs().values()))
    noise = np.random.default_rng(1).normal(0.0, 0.003, volts.size)
    whole = act._at_rest().play(volts, noise)
    chain = act._at_rest()
    cuts = np.sort(np.random.default_rng(2).choice(np.arange(1, volts.size), 40, replace=False))
    cuts = np.concatenate([[0, 1, 1], cuts, [volts.size]])  # an empty and a one-sample batch
    parts = [chain.play(volts[a:b], noise[a:b]) for a, b in pairwise(cuts)]
    for i in range(3):
        np.testing.assert_array_equal(whole[i], np.concatenate([part[i] for part in parts]))


def test_hysteresis_stage_equals_push_and_output_per_value_through_ties_and_wipe_outs():
    # the stack and its depth bit for bit; the output to rounding: the stage interpolates the
    # Everett table once along the fixed corner of the term that holds the current input, which
    # regroups the bilinear sum (measured: at most 1.1e-16, outputs are of order 0.1 to 1)
    table = _everett_table(ActuatorParams(preisach_grid=21))
    rng = np.random.default_rng(4)
    # values on a coarse grid, so exact ties with the current input, the extremum two back and
    # the starting minimum happen; runs and jumps give reversals, wipe-outs and returns to rest
    walk = np.clip(np.cumsum(rng.choice([-2, -1, 0, 1, 2], 3000) * 0.5 ** 6), -0.1, 1.1)
    values = np.concatenate([walk, rng.integers(0, 17, 500) / 16, np.zeros(3), [1.0, 0.0, 0.5]])
    stack = np.zeros(values.size + 2)
    depth = 1
    expected = np.empty(values.size)
    depth_after = np.empty(values.size, dtype=int)
    for s, u in enumerate(values):
        depth = preisach_push(stack, depth, u)
        depth_after[s] = depth
        expected[s] = preisach_output(table, stack, depth)
    assert {1, 2, 3} <= set(depth_after) and depth_after.max() >= 8
    got = values.copy()
    fused_stack = np.zeros(values.size + 2)
    fused_depth = 1
    # in batches, so that the stack's depth is compared at many points (in every state)
    cuts = np.concatenate([[0], np.sort(rng.choice(np.arange(1, values.size), 300, replace=False)),
                           [values.size]])
    for a, b in pairwise(cuts):
        part = got[a:b]
        fused_depth = _kernel._hysteresis(table, fused_stack, fused_depth, part, part.size)
        assert fused_depth == depth_after[b - 1]
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(fused_stack[:depth], stack[:depth])


def test_the_memory_stack_grows_past_its_first_size():
    # a decaying oscillation leaves one extremum per half period on the stack
    t = np.arange(4000) * 1e-3
    volts = 5 + 4.5 * np.exp(-t / 1.5) * np.sin(2 * np.pi * 25 * t)
    act = Actuator(ActuatorParams(switching_time_s=1e-7, noise_um=0.0))
    chain = act._at_rest()
    first = chain.stack.size
    chain.play(volts, np.zeros(volts.size))
    assert chain.depth > first
    run = act.run(volts)
    assert_matches_reference(act, run, _reference.reference_run(act, volts), seed=0)


def test_simulator_speed_times_the_compiled_loop_beside_the_reference():
    from pihyst.cli._speed import format_simulator_report, simulator_speed

    res = simulator_speed(seconds=0.2, rounds=2)
    assert list(res["benches"]) == ["default", "heavy load", "new session"]
    assert res["benches"]["new session"]["simulated_s"] == pytest.approx(3.2)
    for bench in res["benches"].values():
        for clock in ("wall", "cpu"):
            c = bench[clock]
            assert c["compiled_s"] > 0 and c["reference_s"] > 0
            assert c["ratio"] == pytest.approx(c["reference_s"] / c["compiled_s"])
            assert c["factor"] == pytest.approx(bench["simulated_s"] / c["compiled_s"])
    text = format_simulator_report(res)
    assert "median of 2" in text and "load average" in text and text.count("ratio") == 6


def test_the_switching_lag_turns_only_where_the_reference_recurrence_turns():
    # Held commands let the lagged input settle to within rounding of the field; the batch loop's
    # four-sub-step form must then not turn it by rounding (a turn of 1e-16 still opens a new
    # Everett term, a step of a grid cell's mass in the output), and at the next step it must
    # leave the plateau in the direction the reference recurrence does.
    act = Actuator(ActuatorParams())
    coeffs, _, _, _, substeps, delay_sub = act._constants
    volts = np.repeat([3.0, 7.5, 7.5000001, 2.0, 2.0, 9.0, 0.0, 4.0], 60)
    n = volts.size
    hold = delay_sub // substeps + 1
    field, switched = np.empty(n * substeps), np.empty(n * substeps)
    _kernel._drive(volts, 0, n, np.zeros(hold + n), hold, delay_sub % substeps, np.empty(n), coeffs,
                   substeps, _kernel.powers(coeffs, substeps), 0.0, 0.0, field, switched)
    expected = np.empty(field.size)
    u_h = 0.0
    for s, u in enumerate(field):  # the reference loop's lag, on the same field
        u_h += (u - u_h) * coeffs[6]
        expected[s] = u_h
    np.testing.assert_allclose(switched, expected, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(turns(switched), turns(expected))


def turns(x):
    """Sub-steps at which ``x`` moves against its last move (what the memory stack records)."""
    moves = np.flatnonzero(np.diff(x))
    direction = np.sign(np.diff(x)[moves])
    return moves[1:][direction[1:] != direction[:-1]]
