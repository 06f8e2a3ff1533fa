"""Message schemas of the distributed game (Sec. 6.4) with msgpack encoding and strict decoding.

Every message carries a header: schema version, message type, sender, sequence number, and
monotonic + wall-clock stamps (seconds). `decode` checks the size limit, the type, every field's
type and range, and raises MessageError naming what is wrong.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields

import msgpack
import numpy as np

from .errors import MessageError

SCHEMA = 1
MAX_BYTES = 1 << 20  # partitions at grid 401 pack into ~40 kB; nothing legitimate is near this


@dataclass(frozen=True)
class Header:
    sender: str
    seq: int
    t_mono: float
    t_wall: float


def stamp(sender: str, seq: int) -> Header:
    return Header(sender, seq, time.monotonic(), time.time())


@dataclass(frozen=True)
class PlantTruth:
    """The true reduced state (for the evader), Eq. 6.1-6.10."""
    hdr: Header
    t: float
    x1: float
    x2: float
    u: float
    d: float


@dataclass(frozen=True)
class EvaderMeasurement:
    """Noisy evader position z = x + N(0, zeta) (for the pursuer), Sec. 6.3."""
    hdr: Header
    t: float
    z1: float
    z2: float


@dataclass(frozen=True)
class SpeedEstimate:
    """v_hat_e (Eq. 6.21, averaged over ~1 s by the pursuer) with the variance of the
    instantaneous value, and the filtered position, Sec. 6.3.2."""
    hdr: Header
    t: float
    ve_hat: float
    ve_var: float
    x1_hat: float
    x2_hat: float
    meas_seq: int  # the measurement it was computed from (end-to-end latency)
    meas_t_mono: float


@dataclass(frozen=True)
class PursuerControl:
    hdr: Header
    t: float
    u: float


@dataclass(frozen=True)
class EvaderControl:
    hdr: Header
    t: float
    d: float


@dataclass(frozen=True)
class PartitionMsg:
    """A partition (labels 0..q packed 2 bits per node) and where it came from."""
    hdr: Header
    version: int
    n: int
    bound: float
    labels: bytes
    laws: tuple
    lookahead: float
    ve_hat: float
    compute_ms: float
    est_seq: int
    est_meas_t_mono: float


@dataclass(frozen=True)
class GameEvent:
    """start | capture | end | fault | stats, with a free-form detail map."""
    hdr: Header
    kind: str
    detail: dict


@dataclass(frozen=True)
class DriveCommand:
    """A vehicle command for a robot: forward speed (m/s) and turn rate (rad/s, CCW positive)."""
    hdr: Header
    speed: float
    turn_rate: float


@dataclass(frozen=True)
class RobotState:
    """What a robot driver publishes: odometry pose (m, rad), safety sensors, battery, OI mode."""
    hdr: Header
    x: float
    y: float
    theta: float
    bumps: int
    wheel_drops: int
    cliffs: int
    battery_mah: int
    voltage_mv: int
    mode: str
    frames: int
    bytes_dropped: int


floats = tuple  # a list of finite numbers on the wire (field type "floats")


@dataclass(frozen=True)
class BeaconRanges:
    """A Cricket listener's ranges (m) to the beacons it heard (Sec. 7.3.1): bit i of `heard`
    set for beacon i, `ranges` in beacon order for the heard ones only."""
    hdr: Header
    robot: str
    t: float
    heard: int
    ranges: floats


@dataclass(frozen=True)
class WorldPose:
    """A robot's pose in the road frame (m, m, heading from +x2 towards +x1, Eq. 7.24);
    source is "sim" (the simulator's truth, for the referee) or "ekf" (an estimate)."""
    hdr: Header
    robot: str
    t: float
    x1: float
    x2: float
    x3: float
    source: str


@dataclass(frozen=True)
class FaultBroadcast:
    """Sec. 7.3.2: an agent off its steady course broadcasts where it is (and its turn
    command); the other treats it as the pursuer."""
    hdr: Header
    robot: str
    t: float
    x1: float
    x2: float
    x3: float
    u: float


TYPES = {c.__name__: c for c in (PlantTruth, EvaderMeasurement, SpeedEstimate, PursuerControl,
                                 EvaderControl, PartitionMsg, GameEvent, DriveCommand,
                                 RobotState, BeaconRanges, WorldPose, FaultBroadcast)}
EVENT_KINDS = ("start", "capture", "end", "fault", "stats")


def pack_labels(labels: np.ndarray) -> bytes:
    flat = np.asarray(labels, dtype=np.uint8).reshape(-1)
    if flat.size and flat.max() > 3:
        raise MessageError("labels above 3 do not fit the 2-bit packing")
    pad = (-flat.size) % 4
    flat = np.concatenate([flat, np.zeros(pad, dtype=np.uint8)]).reshape(-1, 4)
    return (flat[:, 0] | (flat[:, 1] << 2) | (flat[:, 2] << 4) | (flat[:, 3] << 6)).astype(np.uint8).tobytes()


def unpack_labels(data: bytes, n: int) -> np.ndarray:
    b = np.frombuffer(data, dtype=np.uint8)
    if b.size * 4 < n * n or b.size > (n * n + 3) // 4:
        raise MessageError(f"labels: {b.size} bytes do not hold a {n}x{n} grid")
    out = np.stack([b & 3, (b >> 2) & 3, (b >> 4) & 3, (b >> 6) & 3], axis=1).reshape(-1)
    return out[: n * n].reshape(n, n).astype(np.int8)


# per type: ((field name, kind), ...) without the header, computed once (decode is on every
# subscriber's hot path)
_SCHEMAS = {name: tuple((f.name, f.type if isinstance(f.type, str) else f.type.__name__)
                        for f in fields(cls) if f.name != "hdr") for name, cls in TYPES.items()}


def encode(msg) -> bytes:
    name = type(msg).__name__
    schema = _SCHEMAS.get(name)
    if schema is None:
        raise MessageError(f"not a message type: {name}")
    body = {f: getattr(msg, f) for f, _ in schema}
    if "laws" in body:
        body["laws"] = list(body["laws"])
    h = msg.hdr
    return msgpack.packb([SCHEMA, name, h.sender, h.seq, h.t_mono, h.t_wall, body],
                         use_bin_type=True)


_NUM = (int, float)


def _check_field(tname: str, name: str, typ, value):
    if typ in ("float", float):
        if not isinstance(value, _NUM) or isinstance(value, bool) or not math.isfinite(value):
            raise MessageError(f"{tname}.{name}: expected a finite number, got {value!r:.40}")
        return float(value)
    if typ in ("int", int):
        if not isinstance(value, int) or isinstance(value, bool):
            raise MessageError(f"{tname}.{name}: expected an integer, got {value!r:.40}")
        return value
    if typ in ("str", str):
        if not isinstance(value, str) or len(value) > 256:
            raise MessageError(f"{tname}.{name}: expected a short string")
        return value
    if typ in ("bytes", bytes):
        if not isinstance(value, bytes):
            raise MessageError(f"{tname}.{name}: expected bytes")
        return value
    if typ in ("dict", dict):
        if not isinstance(value, dict):
            raise MessageError(f"{tname}.{name}: expected a map")
        return value
    if typ in ("tuple", tuple):
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            raise MessageError(f"{tname}.{name}: expected a list of strings")
        return tuple(value)
    if typ == "floats":
        if not isinstance(value, (list, tuple)) or not all(
                isinstance(v, _NUM) and not isinstance(v, bool) and math.isfinite(v)
                for v in value):
            raise MessageError(f"{tname}.{name}: expected a list of finite numbers")
        return tuple(float(v) for v in value)
    raise MessageError(f"{tname}.{name}: unsupported field type {typ}")


def decode(data: bytes, expect: type | None = None):
    """bytes -> message; MessageError (naming the problem) for anything else."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise MessageError("payload is not bytes")
    if len(data) > MAX_BYTES:
        raise MessageError(f"payload of {len(data)} bytes exceeds the {MAX_BYTES}-byte limit")
    try:
        obj = msgpack.unpackb(bytes(data), raw=False, strict_map_key=True,
                              max_bin_len=MAX_BYTES, max_str_len=4096, max_array_len=4096,
                              max_map_len=4096)
    except Exception as exc:  # msgpack raises several unrelated types for bad bytes
        raise MessageError(f"not msgpack: {type(exc).__name__}") from None
    if not (isinstance(obj, list) and len(obj) == 7):
        raise MessageError("not a swerve message (expected a 7-element envelope)")
    schema, name, sender, seq, t_mono, t_wall, body = obj
    if schema != SCHEMA:
        raise MessageError(f"schema version {schema!r}, this build reads {SCHEMA}")
    cls = TYPES.get(name) if isinstance(name, str) else None
    if cls is None:
        raise MessageError(f"unknown message type {name!r:.40}")
    if expect is not None and cls is not expect:
        raise MessageError(f"expected {expect.__name__}, got {name}")
    hdr = Header(_check_field(name, "sender", str, sender), _check_field(name, "seq", int, seq),
                 _check_field(name, "t_mono", float, t_mono),
                 _check_field(name, "t_wall", float, t_wall))
    if not isinstance(body, dict):
        raise MessageError(f"{name}: body is not a map")
    schema = _SCHEMAS[name]
    if len(body) != len(schema):
        extra = set(body) - {f for f, _ in schema}
        if extra:
            raise MessageError(f"{name}: unknown fields {sorted(extra)}")
    values = {}
    for f, kind in schema:
        if f not in body:
            raise MessageError(f"{name}: missing field {f!r}")
        v = body[f]
        if kind == "float" and type(v) is float and v - v == 0.0:  # finite float: fast path
            values[f] = v
        else:
            values[f] = _check_field(name, f, kind, v)
    if cls is GameEvent and values["kind"] not in EVENT_KINDS:
        raise MessageError(f"GameEvent.kind {values['kind']!r} is not one of {EVENT_KINDS}")
    if cls is BeaconRanges and bin(values["heard"]).count("1") != len(values["ranges"]):
        raise MessageError("BeaconRanges: one range per heard beacon expected")
    if cls is PartitionMsg:
        if not (5 <= values["n"] <= 2001):
            raise MessageError("PartitionMsg.n out of range")
        unpack_labels(values["labels"], values["n"])
    return cls(hdr, **values)
