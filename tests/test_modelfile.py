"""Model files: round trip, validation with clear messages, atomic writes."""

import json

import numpy as np
import pytest

import pihyst
from pihyst.errors import ModelFileError
from pihyst.files import modelfile
from pihyst.ill_conditioned._singularity_free import SingularityFreePI

from .conftest import random_input, random_model


def _doc(**over):
    doc = {
        "format": "pihyst-model", "version": 1, "kind": "modified-pi",
        "play": {"r": [0.0, 1.0, 2.0], "w": [0.6, 0.3, 0.1], "y0": [0.0, 0.0, 0.0]},
        "saturation": {"d": [0.0, 2.0], "w": [1.0, -0.2]},
        "dt": 0.001, "units": {"input": "um", "output": "um"},
    }
    doc.update(over)
    return doc


def test_minimal_shape_from_the_issue_loads(tmp_path):
    p = tmp_path / "m.json"
    p.write_text(json.dumps(_doc()))
    m = pihyst.load(p)
    assert isinstance(m, pihyst.ModifiedPI)
    x = np.linspace(0, 4, 50)
    assert np.allclose(m(m.inverse()(x)), x)


def test_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(4)
    for i in range(20):
        m = random_model(rng)
        for model in (m, m.inverse()):
            p = tmp_path / f"m{i}.json"
            pihyst.save(model, p)
            back = pihyst.load(p)
            assert type(back) is type(model)
            x = random_input(rng, 300)
            assert np.array_equal(back(x), model(x))
            assert pihyst.files.modelfile.model_to_dict(back) == pihyst.files.modelfile.model_to_dict(model)


def test_forced_inverse_round_trips_and_is_marked(tmp_path):
    m = pihyst.ModifiedPI(r=[0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2])
    p = tmp_path / "inv.json"
    pihyst.save(m.inverse(force=True), p)
    doc = json.loads(p.read_text())
    assert doc["kind"] == "inverse-modified-pi" and doc["forced"] is True
    assert np.allclose(doc["play"]["r"], [0, -0.2, -0.3, -0.2, 0.1, 0.6])
    back = pihyst.load(p)
    assert back.forced


def test_file_is_human_readable(tmp_path):
    p = pihyst.save(pihyst.ModifiedPI(r=[0, 1], w=[1.0, 0.5]), tmp_path / "m.json")
    text = p.read_text()
    assert text.count("\n") > 10 and '"kind": "modified-pi"' in text


@pytest.mark.parametrize(
    "doc, match",
    [
        (_doc(format="something-else"), '"format" must be "pihyst-model"'),
        (_doc(version=2), "version 2, written by a newer pihyst"),
        (_doc(version=0), "unknown model-file version 0"),
        (_doc(version="1"), '"version" must be an integer'),
        (_doc(kind="neural-net"), 'unknown model "kind"'),
        (_doc(play={"r": [0, 1], "w": [1.0], "y0": [0, 0]}), "same length"),
        (_doc(play={"r": [0, 2, 1], "w": [1, 1, 1]}), "strictly increasing"),
        (_doc(play={"r": [0, 1], "w": [1, "a"]}), r'"play.w"\[1\] must be a number'),
        (_doc(play={"r": [0, 1], "w": [1, None]}), r'"play.w"\[1\] must be a number'),
        (_doc(play={"r": [0, 1], "w": [1, True]}), r'"play.w"\[1\] must be a number'),
        (_doc(play={"r": [0, 1], "w": []}), "non-empty list"),
        (_doc(saturation=[1, 2]), 'needs a "saturation" object'),
        (_doc(dt=-1), "positive"),
        (_doc(dt="fast"), '"dt" must be a finite number'),
        (_doc(units={"input": 3}), '"units"'),
        ([1, 2, 3], "JSON object"),
    ],
)
def test_invalid_documents_give_clear_errors(doc, match):
    with pytest.raises(ModelFileError, match=match):
        modelfile.model_from_dict(doc)


def test_non_finite_numbers_rejected():
    text = json.dumps(_doc()).replace("0.3", "NaN")
    with pytest.raises(ModelFileError, match="finite"):
        modelfile.loads(text)
    text = json.dumps(_doc()).replace("0.3", "Infinity")
    with pytest.raises(ModelFileError, match="finite"):
        modelfile.loads(text)


def test_malformed_json_and_binary(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text('{"format": "pihyst-model", ')
    with pytest.raises(ModelFileError, match=r"model file \S*bad.json is not valid JSON \(line 1"):
        pihyst.load(p)
    p.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ModelFileError, match="not"):
        pihyst.load(p)
    with pytest.raises(ModelFileError, match="cannot read model file"):
        pihyst.load(tmp_path / "missing.json")


def test_save_is_atomic_and_keeps_the_old_file_on_failure(tmp_path, monkeypatch):
    p = tmp_path / "m.json"
    good = pihyst.ModifiedPI(r=[0, 1], w=[1.0, 0.5])
    pihyst.save(good, p)
    before = p.read_text()

    def boom(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(modelfile.files.os, "fsync", boom)
    with pytest.raises(OSError):
        pihyst.save(pihyst.ModifiedPI(r=[0, 1], w=[2.0, 0.5]), p)
    assert p.read_text() == before
    assert [f.name for f in tmp_path.iterdir()] == ["m.json"]  # no temporary file left behind


def test_known_kinds_listed():
    assert {"modified-pi", "inverse-modified-pi"} <= set(modelfile.kinds())


DATA = __import__("pathlib").Path(__file__).parent / "data"


def test_files_with_and_without_delay_and_creep_load_and_round_trip(tmp_path):
    # model_without_delay.json was written by pihyst before delay and creep existed.
    old = pihyst.load(DATA / "model_without_delay.json")
    assert old.delay == 0.0 and old.creep is None
    assert modelfile.dumps(old) == (DATA / "model_without_delay.json").read_text()
    new = pihyst.load(DATA / "model_with_delay_creep.json")
    assert new.delay == 0.0125 and new.creep.tau.tolist() == [0.05, 2.0]
    assert new.creep.c0.tolist() == [0.0, 0.4]
    assert modelfile.dumps(new) == (DATA / "model_with_delay_creep.json").read_text()
    x = random_input(np.random.default_rng(0), 300, span=3.0)
    assert np.array_equal(pihyst.load(pihyst.save(new, tmp_path / "m.json"))(x), new(x))


def test_delay_and_creep_round_trip_on_every_kind_that_carries_them():
    from pihyst.model._creep import Creep

    m = random_model(np.random.default_rng(8)).replace(delay=3.3e-3, creep=Creep([0.1, 1.0], [0.02, 0.01]))
    rm = pihyst.RateDependentPI.from_rate_independent(m, np.full(m.n_play, 1e-5), v_max=900.0)
    for model in (m, m.inverse(), rm, rm.inverse()):
        text = modelfile.dumps(model)
        doc = json.loads(text)
        assert doc["delay"] == 3.3e-3 and doc["creep"] == {"tau": [0.1, 1.0], "w": [0.02, 0.01]}
        assert modelfile.dumps(modelfile.loads(text)) == text
    plain = json.loads(modelfile.dumps(m.replace(delay=0.0, creep=None)))
    assert "delay" not in plain and "creep" not in plain
    sf = SingularityFreePI(
        pihyst.ModifiedPI(r=[0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2]), x_max=10.0, delay=2e-3
    )
    text = modelfile.dumps(sf)
    assert json.loads(text)["delay"] == 2e-3 and modelfile.loads(text).delay == 2e-3
    assert modelfile.dumps(modelfile.loads(text)) == text


@pytest.mark.parametrize(
    "over, match",
    [
        ({"delay": -0.001}, r'"delay" must be a number of seconds >= 0'),
        ({"delay": "1 ms"}, r'"delay" must be a finite number'),
        ({"creep": {"tau": [1.0, 0.0], "w": [0.1, 0.1]}}, r'"creep.tau" must be time constants > 0'),
        ({"creep": {"tau": [1.0, 2.0], "w": [0.1]}}, r'"creep.w" must have one value per time constant'),
        ({"creep": {"tau": [1.0], "w": [0.1], "c0": [0.0, 1.0]}}, r'"creep.c0" must have one value'),
        ({"creep": {"tau": [1.0], "w": [float("nan")]}}, r'"creep.w"\[0\] must be finite'),
        ({"creep": {"tau": [1.0], "w": [0.1], "gain": 2}}, r'unknown key\(s\) "gain"'),
        ({"creep": [1.0]}, r'needs a "creep" object'),
    ],
)
def test_bad_delay_and_creep_give_clear_errors(over, match):
    with pytest.raises(ModelFileError, match=match):
        modelfile.model_from_dict(_doc(**over))


def test_every_kind_round_trips_with_a_tare(tmp_path):
    from pihyst.model import Tare, TaredModel, with_tare

    m = random_model(np.random.default_rng(8), n_play=4, n_deadzone=2)
    rm = pihyst.RateDependentPI.from_rate_independent(m, [1e-4, 5e-5, 0.0, 0.0], v_max=800.0)
    sf = SingularityFreePI(pihyst.ModifiedPI(r=[0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2]),
                           x_max=10.0)
    x = random_input(np.random.default_rng(9), 600, span=10.0)
    for base in (m, m.inverse(), rm, rm.inverse(), sf):
        tm = with_tare(base, Tare(1.0123456789, -0.987654321))
        p = tmp_path / f"{base.kind}.json"
        modelfile.save(tm, p)
        assert json.loads(p.read_text())["tare"] == {"gain": 1.0123456789, "offset": -0.987654321}
        back = modelfile.load(p)
        assert isinstance(back, TaredModel) and back.tare == tm.tare and back.kind == base.kind
        assert np.array_equal(back(x), tm(x))
        assert modelfile.dumps(back) == modelfile.dumps(tm)
        # Without a tare the file has no "tare" key and loads as the plain kind, as before.
        assert "tare" not in modelfile.model_to_dict(base)
        assert type(modelfile.loads(modelfile.dumps(base))) is type(base)


@pytest.mark.parametrize("tare, match", [
    ({"gain": 0.0, "offset": 1.0}, "nonzero"),
    ({"gain": "1", "offset": 1.0}, "tare.gain"),
    ({"gain": 1.0, "ofset": 1.0}, 'did you mean "offset"'),
    ([1.0, 0.0], '"tare"'),
])
def test_bad_tare_blocks_say_what_to_fix(tare, match):
    with pytest.raises(ModelFileError, match=match):
        modelfile.model_from_dict(_doc(tare=tare))


def test_a_partial_tare_block_takes_the_identity_for_what_is_missing():
    assert modelfile.model_from_dict(_doc(tare={"offset": 0.5})).tare.gain == 1.0
    assert modelfile.model_from_dict(_doc(tare={"gain": 2.0})).tare.offset == 0.0
