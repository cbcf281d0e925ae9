"""The table of docs/identification-records.md: a plain sine against the designed record.

Run from the repository: ``python docs/scripts/identification_records.py`` (about a minute on
one core). Everything is simulated (pihyst.actuator) and seeded, so the table comes out the
same on every run. Each identification record is fitted with ``pihyst.fit``'s defaults (10
play and 4 dead-zone operators, delay and creep automatic) and the model is scored, every
score from 4 s into its record on, as rms and max of ``model - measured`` in um:

(a) in-record: on the record it was identified from (its start-up left out);
(b) new session, raw: on a record of another trajectory made on new sessions of the same stack
    (``ActuatorParams.new_session``: sensor offset and gain moved, another pre-history, new
    noise), the mean over the sessions;
(c) the same after re-zeroing gain and offset by least squares on the first 4 s of each new
    session's record (here, in this script; not a library function);
(d) on a held-out trajectory with minor loops and holds, on the identification session.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

from pihyst.actuator import Actuator, ActuatorParams
from pihyst.experiments import excitation_design
from pihyst.identification import fit

DT = 1e-3
V_MIN, V_MAX = 0.0, 9.0  # D/A command range, V; the stack rests at V_MIN (0 V, de-energised)
V_REST = V_MIN
SCORE_FROM_S = 4.0  # every score starts here; (c) re-zeroes on [0, SCORE_FROM_S)
SESSION_SEEDS = (101, 102, 103)
TEST_SECONDS = 40.0
PLAIN_SINES_HZ = (1.0, 10.0)  # the designed record's major loop, and the workbench's default


def raised_cosine(a: float, b: float, n: int) -> np.ndarray:
    return a + (b - a) * 0.5 * (1 - np.cos(np.pi * np.arange(n) / n))


def plain_sine(frequency_hz: float, seconds: float) -> tuple[np.ndarray, int]:
    """A constant-amplitude sine over the range after a 1 s ramp from rest; skip = ramp + a period."""
    n_ramp = round(1.0 / DT)
    t = np.arange(round(seconds / DT) - n_ramp) * DT
    mid, half = 0.5 * (V_MIN + V_MAX), 0.5 * (V_MAX - V_MIN)
    sine = mid - half * np.cos(2 * np.pi * frequency_hz * t)
    volts = np.concatenate([raised_cosine(V_REST, V_MIN, n_ramp), sine])
    return volts, n_ramp + round(1.0 / (frequency_hz * DT))


def loops_and_holds(seed: int, seconds: float) -> np.ndarray:
    """A test trajectory (V): straight moves between random turning points (every size of minor
    loop, nested or not), 20-200 um/s at the nominal gain, and holds of 0.3-3 s after a third of
    the moves; from rest by a 0.5 s ramp."""
    rng = np.random.default_rng(seed)
    gain = Actuator().nominal_gain_um_per_v
    times, levels = [0.0], [V_MIN]
    while times[-1] < seconds:
        here = levels[-1]
        nxt = here
        while abs(nxt - here) < 0.3:
            nxt = float(rng.uniform(V_MIN, V_MAX))
        times.append(times[-1] + abs(nxt - here) * gain / float(rng.uniform(20.0, 200.0)))
        levels.append(nxt)
        if rng.random() < 1 / 3:
            times.append(times[-1] + float(rng.uniform(0.3, 3.0)))
            levels.append(nxt)
    n_ramp = round(0.5 / DT)
    t = np.arange(round(seconds / DT) - n_ramp) * DT
    return np.concatenate([raised_cosine(V_REST, V_MIN, n_ramp), np.interp(t, times, levels)])


@dataclass
class Score:
    rms: float
    max: float


def predict(model, volts: np.ndarray) -> np.ndarray:
    return model(volts * Actuator().nominal_gain_um_per_v)


def score(pred: np.ndarray, z: np.ndarray, start: int) -> Score:
    err = pred[start:] - z[start:]
    return Score(float(np.sqrt(np.mean(err**2))), float(np.max(np.abs(err))))


def rezeroed(pred: np.ndarray, z: np.ndarray, n: int) -> np.ndarray:
    """``gain * pred + offset`` with both fitted by least squares on the first ``n`` samples."""
    a = np.column_stack([pred[:n], np.ones(n)])
    (gain, offset), *_ = np.linalg.lstsq(a, z[:n], rcond=None)
    return gain * pred + offset


def mean(scores: list[Score]) -> Score:
    return Score(float(np.mean([s.rms for s in scores])), float(np.mean([s.max for s in scores])))


def main() -> int:
    bench = ActuatorParams()
    gain = Actuator(bench).nominal_gain_um_per_v
    design = excitation_design(DT, V_MIN, V_MAX, rest=V_REST)
    designed_v, designed_skip = design.sample(DT)[1], round(design.segments[0].stop_s / DT)
    # (volts, skip, extra fit options); the designed record also with its major period given,
    # as `pihyst excitation` advises (the automatic period reads the spectrum's strongest line).
    records = {"designed record": (designed_v, designed_skip, {}),
               "designed record, period 1 s given": (designed_v, designed_skip,
                                                     {"period": 1.0 / design.major_hz})}
    for f in PLAIN_SINES_HZ:
        records[f"plain sine {f:g} Hz"] = (*plain_sine(f, design.length_s), {})
    start = round(SCORE_FROM_S / DT)
    test_v = loops_and_holds(11, TEST_SECONDS)
    held_out_v = loops_and_holds(12, TEST_SECONDS)
    sessions = [bench.new_session(s) for s in SESSION_SEEDS]
    session_runs = [Actuator(p).run(test_v, seed=7).displacement_um for p in sessions]
    held_out_z = Actuator(bench).run(held_out_v, seed=8).displacement_um
    print(f"records {design.length_s:.1f} s at {1 / DT:g} Hz, {V_MIN:g}-{V_MAX:g} V "
          f"({V_MIN * gain:g}-{V_MAX * gain:g} um); test trajectories {TEST_SECONDS:g} s; "
          f"sessions: " + ", ".join(f"offset {p.sensor_offset_um:+.2f} um gain {p.sensor_gain:.4f}"
                                    for p in sessions), file=sys.stderr)
    rows = []
    for name, (volts, skip, options) in records.items():
        z = Actuator(bench).run(volts, seed=1).displacement_um
        res = fit(volts * gain, z, dt=DT, skip=skip, **options)
        m = res.model
        in_record = score(m(volts * gain), z, max(skip, start))
        raw, tared = [], []
        for zs in session_runs:
            pred = predict(m, test_v)
            raw.append(score(pred, zs, start))
            tared.append(score(rezeroed(pred, zs, start), zs, start))
        held = score(predict(m, held_out_v), held_out_z, start)
        rows.append((name, in_record, mean(raw), mean(tared), held, res))
        creep = getattr(m, "creep", None)
        print(f"{name}: delay {float(getattr(m, 'delay', 0.0) or 0.0) * 1e3:.3g} ms, "
              f"creep {creep.to_dict() if creep is not None else None}", file=sys.stderr)
    print("| identified on | (a) in-record | (b) new session, raw | (c) new session, re-zeroed on 4 s "
          "| (d) held-out loops and holds |")
    print("|---|---|---|---|---|")
    for name, *scores, _ in rows:
        cells = " | ".join(f"{s.rms:.3f} ({s.max:.3f})" for s in scores)
        print(f"| {name} | {cells} |")
    print(f"\nrms (max) of model - measured, um, from {SCORE_FROM_S:g} s on; (b), (c): mean over "
          f"{len(sessions)} new sessions.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
