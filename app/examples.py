"""Build the example sessions shipped in ``sessions/`` (``python -m app.examples``).

Every number in them comes from ``pihyst``: the default and the Micron-like sessions hold the
model identified on the simulated actuator by the ``identification`` experiment (chapter
Fig. 10: 10 Hz, 12.5 um p-p, 10 play and 4 dead-zone operators); the NTU session holds a fit
of the real P-885 record in ``static/data``; the teaching session holds the chapter's
ill-conditioned example of section 6.1.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import pihyst
import pihyst.files
from pihyst.experiments import Cancelled, Context, get_experiment
from pihyst.files.modelfile import model_to_dict

from .server import EXAMPLES
from .session import SessionStore, json_ready

ACTUATOR = {"load_kg": 0.0, "noise_um": 0.003}


def _base(name: str, description: str, model, *, n_play: int, n_deadzone: int,
          excitation: dict, mapping_c: float = 0.05) -> dict:
    return {
        "name": name, "description": description, "model": model_to_dict(model),
        "structure": {"n_play": n_play, "n_deadzone": n_deadzone, "spacing": "uniform",
                      "mode": "invertible"},
        "mapping_c": mapping_c, "excitation": excitation, "actuator": dict(ACTUATOR),
        "data": None, "fit": None, "experiments": [],
    }


def _identification():
    """The identification (Fig. 10) and the rate identification (Fig. 11) on the bench."""
    ctx = Context(get_experiment("rate-identification"), Cancelled(None))
    fit = ctx.fit
    x, z, win = ctx.records["identification"]
    return fit, ctx.rate_fit, x[: win.stop], z[: win.stop], win.start, ctx.spec.actuator.dt


def sessions() -> list[dict]:
    """The example session documents."""
    fit, rate_fit, x, z, skip, dt = _identification()
    sine10 = {"waveform": "sine", "amplitude": 12.5, "offset": 1.25, "frequency_hz": 10.0,
              "cycles": 2}
    out = [
        _base("default", "The simulated actuator's 10 Hz model (identified as in chapter "
              "Fig. 10: 10 Hz, 12.5 um p-p sinusoid, 10 play + 4 dead-zone operators). Input "
              "x is the D/A command times the nominal gain, in um.", fit.model,
              n_play=10, n_deadzone=4, excitation=sine10),
    ]
    micron = _base("micron-10hz", "10 Hz Micron-like tuning: the identification record of the "
                   "simulated bench loaded beside its fitted model; tune the sliders against the "
                   "measured loop and residual. The rate-dependent model identified from "
                   "25-750 um/s triangles (Fig. 11) is one click away in the Rate tab.",
                   fit.model, n_play=10, n_deadzone=4, excitation=sine10)
    micron["rate_fit"] = json_ready(rate_fit.summary())
    micron["rate_model"] = model_to_dict(rate_fit.model)
    micron["data"] = {"name": "simulated 10 Hz identification record", "source": "actuator",
                      "input_column": "x = volts * gain", "output_column": "displacement",
                      "dt": dt, "skip": skip, "lag": fit.lag, "x": x.tolist(), "z": z.tolist()}
    micron["fit"] = fit.summary()
    out.append(micron)

    chapter = pihyst.ModifiedPI(r=[0.0, 1.0, 2.0, 3.0, 4.0, 5.0],
                                w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2], input_unit="V",
                                output_unit="V")
    out.append(_base(
        "chapter-6-1-ill-conditioned",
        "Chapter section 6.1: w_h = [-0.2 0.1 0.2 0.2 0.2 0.2], r = [0 1 2 3 4 5], 10 V "
        "periodic input. The first slope is negative, so eq. 13 gives parameters that are not "
        "an inverse (Fig. 17); the singularity-free mapping (Fig. 18-22) recovers one.",
        chapter, n_play=6, n_deadzone=1, mapping_c=0.1,
        excitation={"waveform": "triangle", "amplitude": 10.0, "offset": 0.0,
                    "frequency_hz": 1.0, "cycles": 2}))

    rec = pihyst.files.datasets.load("ntu-p885")
    xn, zn = rec.x, rec.z
    ntu = pihyst.fit(xn, zn, n_play=10, n_deadzone=4, lag="auto", max_lag=20, dt=1 / 200,
                     input_unit="V", output_unit="um")
    s = _base("ntu-p885-fit", "A fit of the NTU P-885 real record (static/data, 200 Hz; input "
              "column 1 in V, output column 5 in um), invertible mode with automatic lag.",
              ntu.model, n_play=10, n_deadzone=4,
              excitation={"waveform": "sine", "amplitude": float(np.ptp(xn)),
                          "offset": float(np.min(xn)), "frequency_hz": 1.0, "cycles": 2})
    s["data"] = {"name": "NTU P-885 (200 Hz)", "source": "static/data/ntu_p885_identification.dat",
                 "input_column": 1, "output_column": 5, "dt": 1 / 200, "skip": 0,
                 "lag": ntu.lag, "input_unit": "V", "output_unit": "um",
                 "x": xn.tolist(), "z": zn.tolist()}
    s["fit"] = ntu.summary()
    out.append(s)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="Write the example sessions.")
    p.add_argument("--out", default=str(EXAMPLES), help="folder (default: sessions/)")
    args = p.parse_args(argv)
    store = SessionStore(Path(args.out))
    for doc in sessions():
        print("wrote", store.save(doc["name"], doc))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
