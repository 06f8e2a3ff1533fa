"""JSON Schemas and JSON conversions of the bus messages (common/msgjson, issue 15 item 1)."""

import json
import math

import jsonschema
import pytest

from swerve.common import messages as M
from swerve.common.errors import MessageError
from swerve.common.msgjson import from_json, json_schema, to_json

from test_messages import samples


@pytest.mark.parametrize("msg", samples(), ids=lambda m: type(m).__name__)
def test_json_round_trip_is_exact_and_valid(msg):
    name = type(msg).__name__
    schema = json_schema(name)
    jsonschema.Draft202012Validator.check_schema(schema)
    obj = json.loads(json.dumps(to_json(msg)))  # through text, as in a recording
    jsonschema.validate(obj, schema)
    assert from_json(name, obj) == msg  # floats, float lists and packed labels bit-exact


def test_schema_has_every_field_with_its_range():
    for name, cls in M.TYPES.items():
        props = json_schema(name)["properties"]
        assert set(props) == {f for f in cls.__dataclass_fields__}
    p = json_schema("PlantTruth")["properties"]
    assert p["u"] == {"type": "number", "minimum": -1.0, "maximum": 1.0}
    assert json_schema("PartitionMsg")["properties"]["labels"]["contentEncoding"] == "base64"
    assert json_schema("WorldPose")["properties"]["source"]["enum"] == ["sim", "ekf"]


def test_awkward_floats_survive():
    h = M.Header("s", 1, 12345.678901234567, 1.7e9 + 0.1)
    msg = M.BeaconRanges(h, "evader", 2.0, 0b111, (0.1 + 0.2, 1 / 3, math.pi))
    assert from_json("BeaconRanges", json.loads(json.dumps(to_json(msg)))) == msg


def test_out_of_range_or_malformed_json_is_rejected():
    obj = to_json(samples()[0])
    schema = json_schema("PlantTruth")
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({**obj, "u": 1.5}, schema)
    for bad in ({**obj, "u": 1.5}, {**obj, "x1": "a"}, {k: v for k, v in obj.items() if k != "t"},
                {**obj, "hdr": {"sender": "s"}}, "text"):
        with pytest.raises(MessageError):
            from_json("PlantTruth", bad)
    with pytest.raises(MessageError):
        from_json("NoSuchType", obj)
