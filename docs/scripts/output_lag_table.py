"""The table of docs/output-lag.md: the simulated bench at 1, 10 and 19 Hz, every candidate.

Run from the repository: ``python docs/scripts/output_lag_table.py`` (a few minutes on one core).
Sinusoids of 12.5 um p-p (``Sine(f)``, mean 7.5 um) at 1, 10 and 19 Hz on
``pihyst.actuator.ActuatorParams()`` (seed 1, ``record_excitation`` with 3, 20 and 38 cycles),
``pihyst.rate.fit_rate`` with all defaults; errors in % of each record's output range, rms, after
its skip. Everything is simulated and seeded, so the table comes out the same on every run.
"""

from __future__ import annotations

from pihyst.actuator import ActuatorParams
from pihyst.actuator._recording import record_excitation
from pihyst.experiments._trajectories import Sine
from pihyst.identification import Record
from pihyst.rate import fit_rate

BENCH = ((1.0, 3), (10.0, 20), (19.0, 38))


def bench_records() -> list[Record]:
    """The three bench records (seeded)."""
    out = []
    for f, cycles in BENCH:
        r = record_excitation(ActuatorParams(), Sine(f, pp_um=12.5), cycles=cycles, frequency_hz=f, seed=1)
        out.append(Record(x=r.x, z=r.z, dt=r.dt, name=f"{f:g} Hz", skip=r.skip))
    return out


def main() -> None:
    res = fit_rate(bench_records())
    c = res.comparison
    print("| record | rate-independent, joint | rate-dependent, joint | hysteresis + lag | LORO rate-indep. "
          "| LORO rate-dep. | LORO hyst. + lag | rate-indep., slowest record alone |")
    print("|---|---|---|---|---|---|---|---|")
    for k, name in enumerate(c.names):
        row = (c.ri_pct[k], c.rd_pct[k], c.lag_pct[k], c.loro_ri_pct[k], c.loro_rd_pct[k], c.loro_lag_pct[k],
               c.alone_pct[k])
        print(f"| {name} | " + " | ".join(f"{v:.3f}" for v in row) + " |")
    tau = c.lag_tau
    print()
    print(f"lag tau: {'none' if tau is None else f'{tau * 1e3:.3f} ms'}; delay of the returned model "
          f"{res.delay * 1e3:.3f} ms")
    print(c.verdict())
    print(f"model returned: {c.choice}")


if __name__ == "__main__":
    main()
