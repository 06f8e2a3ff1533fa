"""Parser of the OI sensor stream (OI §8): [19][N][id][data]...[checksum].

19 may occur inside data and the robot may print ASCII text between frames (OI §15.1), so 19 is
only a candidate header: it is accepted when N equals the length the requested ID list implies,
every ID is the expected one and the header-inclusive checksum is 0. Otherwise the parser skips
one byte and looks again. It never yields a frame with a bad checksum; it counts what it dropped.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .oi_packets import STREAM_HEADER, Model, decode_values, size_of


@dataclass
class StreamStats:
    frames: int = 0
    bad_checksum: int = 0
    bytes_dropped: int = 0


@dataclass
class StreamParser:
    model: Model
    ids: list[int]
    stats: StreamStats = field(default_factory=StreamStats)

    def __post_init__(self) -> None:
        self._buf = bytearray()
        self._n = sum(1 + size_of(pid, self.model) for pid in self.ids)

    @property
    def frame_len(self) -> int:
        return self._n + 3

    def feed(self, data: bytes) -> list[dict[int, int]]:
        """Add bytes; return the decoded frames ({single packet id: value}) now complete."""
        self._buf += data
        out = []
        buf = self._buf
        while True:
            start = buf.find(STREAM_HEADER)
            if start < 0:
                self.stats.bytes_dropped += len(buf)
                buf.clear()
                break
            if start:
                self.stats.bytes_dropped += start
                del buf[:start]
            if len(buf) < 2:
                break
            if buf[1] != self._n:
                self._skip()
                continue
            if len(buf) < self.frame_len:
                break
            frame = bytes(buf[:self.frame_len])
            if sum(frame) & 0xFF:
                self.stats.bad_checksum += 1
                self._skip()
                continue
            values = self._decode(frame)
            if values is None:
                self._skip()
                continue
            del buf[:self.frame_len]
            self.stats.frames += 1
            out.append(values)
        return out

    def _skip(self) -> None:
        self.stats.bytes_dropped += 1
        del self._buf[:1]

    def _decode(self, frame: bytes) -> dict[int, int] | None:
        pos = 2
        values: dict[int, int] = {}
        for pid in self.ids:
            if frame[pos] != pid:
                return None
            size = size_of(pid, self.model)
            values.update(decode_values(pid, frame[pos + 1:pos + 1 + size], self.model))
            pos += 1 + size
        return values
