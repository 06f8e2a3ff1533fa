"""Open Interface command encoders (OI §4-§6). Every value is range-checked: OIError, never a
silently clamped command (clamping the special radii is a known bug of public drivers, OI §5)."""

from __future__ import annotations

import struct

from .oi_packets import (BAUD, BAUD_CODES, DRIVE, DRIVE_DIRECT, FULL, LEDS, PAUSE_RESUME,
                         PLAY, PROFILES, QUERY_LIST, RESET, SAFE, SENSORS, SONG, START, STOP,
                         STREAM, Model, OIError, members, size_of)

STRAIGHT = 32767  # 0x7FFF; 0x8000 means the same
SPIN_CW = -1
SPIN_CCW = 1
MAX_SPEED = 500
MAX_RADIUS = 2000


def start() -> bytes:
    return bytes([START])


def safe() -> bytes:
    return bytes([SAFE])


def full() -> bytes:
    return bytes([FULL])


def reset(model: Model) -> bytes:
    if not PROFILES[model].has_reset_stop:
        raise OIError(f"Reset (7) does not exist on {model.value}")
    return bytes([RESET])


def stop(model: Model) -> bytes:
    if not PROFILES[model].has_reset_stop:
        raise OIError(f"Stop (173) does not exist on {model.value}")
    return bytes([STOP])


def baud(rate: int) -> bytes:
    if rate not in BAUD_CODES:
        raise OIError(f"baud {rate} is not one of {BAUD_CODES}")
    return bytes([BAUD, BAUD_CODES.index(rate)])


def _i16(v: int) -> bytes:
    return struct.pack(">h", v)


def _speed(v: float, what: str) -> int:
    iv = int(round(v))
    if not -MAX_SPEED <= iv <= MAX_SPEED:
        raise OIError(f"{what} {v} mm/s is outside +-{MAX_SPEED}")
    return iv


def drive(velocity: float, radius: int) -> bytes:
    """Drive 137: velocity mm/s (+-500), radius mm (+-2000, or STRAIGHT, SPIN_CW, SPIN_CCW)."""
    v = _speed(velocity, "velocity")
    r = int(radius)
    if r in (32767, 32768, -32768):
        r = -32768 if r != 32767 else 32767
    elif not -MAX_RADIUS <= r <= MAX_RADIUS or r == 0:
        raise OIError(f"radius {radius} mm is outside +-{MAX_RADIUS} and not a special value")
    return bytes([DRIVE]) + _i16(v) + (struct.pack(">H", r & 0xFFFF))


def drive_direct(right: float, left: float) -> bytes:
    """Drive Direct 145: right wheel first, each +-500 mm/s."""
    return bytes([DRIVE_DIRECT]) + _i16(_speed(right, "right velocity")) + _i16(_speed(left, "left velocity"))


def leds(bits: int, color: int, intensity: int) -> bytes:
    for name, v in (("bits", bits), ("color", color), ("intensity", intensity)):
        if not 0 <= v <= 255:
            raise OIError(f"LED {name} {v} is outside 0..255")
    return bytes([LEDS, bits, color, intensity])


def song(model: Model, number: int, notes: list[tuple[int, int]]) -> bytes:
    if not 0 <= number < PROFILES[model].songs:
        raise OIError(f"song number {number} is outside 0..{PROFILES[model].songs - 1}")
    if not 1 <= len(notes) <= 16:
        raise OIError("a song has 1..16 notes")
    out = bytearray([SONG, number, len(notes)])
    for note, dur in notes:
        if not (0 <= note <= 255 and 0 <= dur <= 255):
            raise OIError(f"note ({note}, {dur}) is outside 0..255")
        out += bytes([note, dur])
    return bytes(out)


def play(model: Model, number: int) -> bytes:
    if not 0 <= number < PROFILES[model].songs:
        raise OIError(f"song number {number} is outside 0..{PROFILES[model].songs - 1}")
    return bytes([PLAY, number])


def sensors(model: Model, pid: int) -> bytes:
    members(pid, model)
    return bytes([SENSORS, pid])


def query_list(model: Model, ids: list[int]) -> bytes:
    if not 1 <= len(ids) <= 255:
        raise OIError("a query list holds 1..255 packet IDs")
    for pid in ids:
        members(pid, model)
    return bytes([QUERY_LIST, len(ids), *ids])


def stream(model: Model, ids: list[int], baud_rate: int | None = None) -> bytes:
    """Stream 148. Refuses lists whose frame would not fit the 15 ms slot at the line rate
    (the stream "eventually becomes corrupted", OI §8)."""
    prof = PROFILES[model]
    if len(ids) > prof.max_stream_ids:
        raise OIError(f"at most {prof.max_stream_ids} stream IDs on {model.value}")
    n = 0
    for pid in ids:
        n += 1 + size_of(pid, model)
    rate = baud_rate or prof.baud
    budget = int(0.015 * rate / 10)
    if n + 3 > budget:
        raise OIError(f"a {n + 3}-byte frame exceeds the {budget} bytes per 15 ms at {rate} baud")
    if n > 255:
        raise OIError("a stream frame carries at most 255 ID and data bytes")
    return bytes([STREAM, len(ids), *ids])


def pause_resume(resume: bool) -> bytes:
    return bytes([PAUSE_RESUME, 1 if resume else 0])
