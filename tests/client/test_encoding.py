"""The client's one encoder of infinity and NaN (roughgas.encoding), in both directions, and the
places that go through it: the request and response models, job parameters, the CLI's JSON and
CSV, and the refusal of what JSON cannot carry before anything is sent."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

import roughgas
from roughgas import models as cm
from roughgas.cli import print_json, write_csv
from roughgas.encoding import decode, decode_float, encode, encode_float


def test_float_round_trips():
    for x in (math.inf, -math.inf, 0.0, -0.0, 1.5, -2.5e-300, 1e308):
        assert decode_float(encode_float(x)) == x
    assert math.isnan(decode_float(encode_float(math.nan)))
    assert (encode_float(math.inf), encode_float(-math.inf), encode_float(math.nan)) == \
        ("inf", "-inf", None)
    assert encode_float(0.25) == 0.25


def test_spellings_the_server_may_use():
    for text in ("inf", "+inf", "Infinity", " INF ", "+infinity"):
        assert decode_float(text) == math.inf and decode(text) == math.inf
    for text in ("-inf", "-Infinity"):
        assert decode_float(text) == -math.inf and decode(text) == -math.inf
    assert math.isnan(decode_float("nan")) and math.isnan(decode_float(None))
    assert decode_float("0.5") == "0.5"  # not ours to parse: the model validates it
    # other strings in nested data are left alone, and null stays None there
    data = {"phase": "rough", "label": "inference", "ratio": None, "mu": "inf"}
    assert decode(data) == {"phase": "rough", "label": "inference", "ratio": None,
                            "mu": math.inf}


def test_nested_round_trip_through_json_text():
    data = {"a": [math.inf, -math.inf, math.nan, 1.0], "b": {"c": np.float64("inf")},
            "d": np.array([1.0, np.nan]), "e": (2, "x"), "f": np.int64(3)}
    text = json.dumps(encode(data), allow_nan=False)  # strict JSON: no Infinity, no NaN
    back = json.loads(text)
    assert back == {"a": ["inf", "-inf", None, 1.0], "b": {"c": "inf"}, "d": [1.0, None],
                    "e": [2, "x"], "f": 3}
    floats = [decode_float(v) for v in back["a"]]
    assert floats[:2] == [math.inf, -math.inf] and math.isnan(floats[2]) and floats[3] == 1.0
    assert decode(back)["b"] == {"c": math.inf}


def test_models_encode_and_decode_through_it():
    body = cm.SweepRequest(mu=[math.inf, "Infinity", np.float64(0.1)]).model_dump(
        mode="json", exclude_unset=True)
    assert body == {"mu": ["inf", "inf", 0.1]}
    assert cm.AsymptoteQuery(mu=math.inf).model_dump(mode="json", exclude_unset=True) == \
        {"mu": "inf"}
    p = cm.Progress.model_validate({"tau": "-inf", "collisions": 0, "fraction": None})
    assert p.tau == -math.inf and math.isnan(p.fraction)
    h = cm.HistogramOut.model_validate({"tau": 1.0, "quantity": "v", "edges": ["-inf", 0.0,
                                                                               "inf"],
                                        "counts": [1.0, None], "excluded": 0})
    assert h.edges == [-math.inf, 0.0, math.inf] and math.isnan(h.counts[1])


def test_cli_output_goes_through_it(tmp_path, capsys):
    rows = [{"x": math.inf, "y": -math.inf, "z": math.nan, "w": [math.inf, 1.0], "v": None}]
    path = tmp_path / "rows.csv"
    write_csv(rows, str(path))
    assert path.read_text().splitlines() == ["x,y,z,w,v", 'inf,-inf,,"[""inf"", 1.0]",']
    print_json({"ratio": math.nan, "mu": math.inf, "zeros": np.array([-math.inf])})
    assert json.loads(capsys.readouterr().out) == {"ratio": None, "mu": "inf",
                                                   "zeros": ["-inf"]}


@pytest.mark.parametrize("values,field", [
    ({"eps": math.inf}, "eps"), ({"eps": [0.5, math.nan]}, "eps"),
    ({"tau_max": math.inf}, "tau_max"), ({"mu": math.nan}, "mu"), ({"mu": "-inf"}, "mu"),
    ({"histogram_taus": [1.0, math.inf]}, "histogram_taus")])
def test_what_json_cannot_carry_is_refused_before_sending(values, field, port):
    """NaN anywhere and infinities where a field takes none: the client's own error, naming
    the field and what is allowed, and nothing sent (nothing listens on ``port``: a request
    would be a ConnectionError)."""
    with roughgas.Client(f"http://127.0.0.1:{port}", max_retries=0) as c:
        with pytest.raises(roughgas.ValidationError) as info:
            c.submit(**values)
    e = info.value
    assert e.status is None and e.fields == [field]
    assert e.problems[0]["allowed"] == cm.allowed(cm.SweepRequest, field)
    assert field in str(e) and e.problems[0]["allowed"] in str(e)
