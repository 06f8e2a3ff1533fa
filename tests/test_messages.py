import math

import msgpack
import numpy as np
import pytest

from swerve.common import messages as M
from swerve.common.errors import MessageError


def samples():
    h = M.stamp("test", 7)
    labels = np.random.default_rng(0).integers(0, 3, (51, 51)).astype(np.int8)
    return [
        M.PlantTruth(h, 1.0, 2.0, -1.0, 0.5, 3.1),
        M.EvaderMeasurement(h, 1.0, 2.1, -0.9),
        M.SpeedEstimate(h, 1.0, 0.98, 0.01, 2.0, -1.0, 6, 123.4),
        M.PursuerControl(h, 1.0, -1.0),
        M.EvaderControl(h, 1.0, 4.2),
        M.PartitionMsg(h, 3, 51, 10.0, M.pack_labels(labels), ("min_distance", "max_distance"),
                       0.5, 1.0, 1.2, 6, 123.4),
        M.GameEvent(h, "capture", {"t": 9.1}),
    ]


@pytest.mark.parametrize("msg", samples(), ids=lambda m: type(m).__name__)
def test_round_trip(msg):
    back = M.decode(M.encode(msg), type(msg))
    assert back == msg


def test_labels_pack_compactly():
    labels = np.random.default_rng(1).integers(0, 3, (201, 201)).astype(np.int8)
    packed = M.pack_labels(labels)
    assert len(packed) == (201 * 201 + 3) // 4
    assert np.array_equal(M.unpack_labels(packed, 201), labels)


def env(body, name="PursuerControl", schema=M.SCHEMA):
    return msgpack.packb([schema, name, "x", 1, 1.0, 2.0, body])


@pytest.mark.parametrize("data, words", [
    (b"\xc1\xff\x00garbage", "msgpack"),
    (msgpack.packb({"a": 1}), "envelope"),
    (env({"t": 1.0, "u": 0.0}, schema=99), "schema"),
    (env({"t": 1.0, "u": 0.0}, name="Nope"), "unknown message type"),
    (env({"t": 1.0}), "missing field 'u'"),
    (env({"t": 1.0, "u": "left"}), "PursuerControl.u"),
    (env({"t": 1.0, "u": math.nan}), "finite"),
    (env({"t": 1.0, "u": 0.0, "extra": 1}), "unknown fields"),
    (b"\x00" * (M.MAX_BYTES + 1), "limit"),
])
def test_bad_bytes_raise_a_named_error(data, words):
    with pytest.raises(MessageError, match=words):
        M.decode(data, M.PursuerControl)


def test_wrong_type_is_rejected():
    raw = M.encode(samples()[0])
    with pytest.raises(MessageError, match="expected PursuerControl"):
        M.decode(raw, M.PursuerControl)
