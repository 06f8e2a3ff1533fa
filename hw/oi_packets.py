"""iRobot Open Interface: model profiles, opcodes and the sensor packet table (pure data + codec).

Facts from shared/reference/irobot-oi.md (sections cited as OI §n). Multi-byte values are 16-bit,
high byte first (OI §4).
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass

from ..common.errors import SwerveError


class OIError(SwerveError, ValueError):
    """A command or packet that the Open Interface does not allow (value, ID or model)."""


class Model(str, enum.Enum):
    CREATE1 = "create"
    ROOMBA500 = "roomba500"
    CREATE2 = "create2"


@dataclass(frozen=True)
class Profile:
    """What a driver must switch on per model (OI §17)."""

    model: Model
    baud: int
    wheelbase_mm: float
    mm_per_count: float | None  # None: no encoders (Create 1 uses distance/angle)
    max_packet: int
    encoders_signed: bool
    has_reset_stop: bool
    songs: int
    max_stream_ids: int


PROFILES = {
    Model.CREATE1: Profile(Model.CREATE1, 57600, 258.0, None, 42, False, False, 16, 43),
    # Roomba 500: encoder constant as used by drivers (OI §12); same register as Create 2
    Model.ROOMBA500: Profile(Model.ROOMBA500, 115200, 235.0, 0.445558, 58, False, False, 5, 108),
    Model.CREATE2: Profile(Model.CREATE2, 115200, 235.0, 3.141592653589793 * 72.0 / 508.8, 58,
                           True, True, 5, 108),
}

# opcodes (OI §4)
RESET, START, BAUD, CONTROL, SAFE, FULL, POWER = 7, 128, 129, 130, 131, 132, 133
SPOT, CLEAN, MAX, DRIVE, MOTORS, LEDS, SONG, PLAY, SENSORS = 134, 135, 136, 137, 138, 139, 140, 141, 142
SEEK_DOCK, PWM_MOTORS, DRIVE_DIRECT, DRIVE_PWM, STREAM, QUERY_LIST, PAUSE_RESUME = 143, 144, 145, 146, 148, 149, 150
STOP = 173
BAUD_CODES = (300, 600, 1200, 2400, 4800, 9600, 14400, 19200, 28800, 38400, 57600, 115200)
MODES = {0: "off", 1: "passive", 2: "safe", 3: "full"}
STREAM_HEADER = 19
STREAM_PERIOD_S = 0.015

# id: (name, bytes, signed)  (OI §9)
_P = {
    7: ("bumps_wheeldrops", 1, False), 8: ("wall", 1, False), 9: ("cliff_left", 1, False),
    10: ("cliff_front_left", 1, False), 11: ("cliff_front_right", 1, False),
    12: ("cliff_right", 1, False), 13: ("virtual_wall", 1, False), 14: ("overcurrents", 1, False),
    15: ("dirt_detect", 1, False), 16: ("unused16", 1, False), 17: ("ir_omni", 1, False),
    18: ("buttons", 1, False), 19: ("distance", 2, True), 20: ("angle", 2, True),
    21: ("charging_state", 1, False), 22: ("voltage", 2, False), 23: ("current", 2, True),
    24: ("temperature", 1, True), 25: ("battery_charge", 2, False),
    26: ("battery_capacity", 2, False), 27: ("wall_signal", 2, False),
    28: ("cliff_left_signal", 2, False), 29: ("cliff_front_left_signal", 2, False),
    30: ("cliff_front_right_signal", 2, False), 31: ("cliff_right_signal", 2, False),
    32: ("cargo_digital", 1, False), 33: ("cargo_analog", 2, False),
    34: ("charging_sources", 1, False), 35: ("oi_mode", 1, False), 36: ("song_number", 1, False),
    37: ("song_playing", 1, False), 38: ("stream_packets", 1, False),
    39: ("requested_velocity", 2, True), 40: ("requested_radius", 2, True),
    41: ("requested_right_velocity", 2, True), 42: ("requested_left_velocity", 2, True),
    43: ("left_encoder", 2, False), 44: ("right_encoder", 2, False), 45: ("light_bumper", 1, False),
    46: ("light_bump_left", 2, False), 47: ("light_bump_front_left", 2, False),
    48: ("light_bump_center_left", 2, False), 49: ("light_bump_center_right", 2, False),
    50: ("light_bump_front_right", 2, False), 51: ("light_bump_right", 2, False),
    52: ("ir_left", 1, False), 53: ("ir_right", 1, False), 54: ("left_motor_current", 2, True),
    55: ("right_motor_current", 2, True), 56: ("main_brush_current", 2, True),
    57: ("side_brush_current", 2, True), 58: ("stasis", 1, False),
}
GROUPS = {0: range(7, 27), 1: range(7, 17), 2: range(17, 21), 3: range(21, 27),
          4: range(27, 35), 5: range(35, 43), 6: range(7, 43), 100: range(7, 59),
          101: range(43, 59), 106: range(46, 52), 107: range(54, 59)}


def packet_ids(model: Model) -> list[int]:
    top = PROFILES[model].max_packet
    return [i for i in _P if i <= top]


def is_group(pid: int) -> bool:
    return pid in GROUPS


def members(pid: int, model: Model) -> list[int]:
    """The single packets a (group or single) ID stands for, on this model."""
    prof = PROFILES[model]
    if pid in GROUPS:
        if pid >= 100 and prof.max_packet < 43:
            raise OIError(f"group {pid} does not exist on {model.value}")
        return list(GROUPS[pid])
    if pid in _P and pid <= prof.max_packet:
        return [pid]
    raise OIError(f"packet {pid} does not exist on {model.value}")


def spec(pid: int, model: Model) -> tuple[str, int, bool]:
    name, size, signed = _P[pid]
    if pid in (43, 44) and PROFILES[model].encoders_signed:
        signed = True
    return name, size, signed


def size_of(pid: int, model: Model) -> int:
    return sum(spec(m, model)[1] for m in members(pid, model))


def name_of(pid: int) -> str:
    return _P[pid][0]


def _fmt(size: int, signed: bool) -> str:
    return {(1, False): ">B", (1, True): ">b", (2, False): ">H", (2, True): ">h"}[(size, signed)]


def decode_values(pid: int, data: bytes, model: Model) -> dict[int, int]:
    """Bytes of a (group or single) packet -> {single id: value}."""
    out: dict[int, int] = {}
    pos = 0
    for m in members(pid, model):
        _, size, signed = spec(m, model)
        if pos + size > len(data):
            raise OIError(f"packet {pid}: {len(data)} bytes is too short")
        out[m] = struct.unpack(_fmt(size, signed), data[pos:pos + size])[0]
        pos += size
    if pos != len(data):
        raise OIError(f"packet {pid}: expected {pos} bytes, got {len(data)}")
    return out


def encode_value(pid: int, value: int, model: Model) -> bytes:
    """One single packet's value -> its bytes; out-of-range values saturate (the robot clamps
    accumulators at the int16 limits, OI §12) and the 16-bit encoder register wraps."""
    _, size, signed = spec(pid, model)
    if pid in (43, 44):
        value &= 0xFFFF
        if signed and value >= 0x8000:
            value -= 0x10000
    lo, hi = ((-(1 << (8 * size - 1)), (1 << (8 * size - 1)) - 1) if signed
              else (0, (1 << (8 * size)) - 1))
    return struct.pack(_fmt(size, signed), min(max(int(value), lo), hi))


def checksum(body: bytes) -> int:
    """The byte that makes the sum of the whole frame, header included, 0 mod 256 (OI §8)."""
    return (-(STREAM_HEADER + sum(body))) & 0xFF
