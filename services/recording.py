"""MCAP recording of a game's bus traffic (issue 15 item 1), and reading it back.

`Recorder` subscribes to every key of a game (`swerve/<game>/**`), decodes each sample with the
bus's own decoder (services/bus: the topic's last part names the type) and writes it to an
MCAP file with the `mcap` library: one channel per topic (the key below `swerve/<game>/`, e.g.
`truth`, `robot/evader/drive`), message encoding `json`, one `jsonschema` schema per message
type generated from the message definitions (common/msgjson), so Foxglove opens the file and
plots any field. Per message: log time = its receipt here (the monotonic clock, shifted once to
wall-clock nanoseconds; the shift is in the file's `swerve` metadata, so offline latencies are
monotonic differences like the live ones), publish time = the message's own wall stamp
(`hdr.t_wall`), sequence = its `hdr.seq` (mod 2^32).

Fail-safe: the chunk in progress is written out and the file flushed every FLUSH_S, so a
recorder killed by SIGKILL leaves every message up to the last flush readable
(`read_recording` reads a file without its summary); a SIGTERM (the launcher's stop, or the
kernel's when the launcher dies: services/failsafe.die_with_parent) closes the file cleanly
with its summary and the recorder's counts (`swerve.recorder` metadata).
"""

from __future__ import annotations

import json
import logging
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..common import messages as M
from ..common.access import RECORDER
from ..common.errors import MessageError, SwerveError
from ..common.msgjson import json_schema, to_json
from .topics import open_session, topic_type

log = logging.getLogger("swerve.recording")

FLUSH_S = 0.2          # longest a received message waits in memory before it is on disk
CHUNK_BYTES = 256 * 1024
META = "swerve"        # metadata record: game, clock shift, schema version
META_STATS = "swerve.recorder"  # metadata record at a clean close: the recorder's counts
READY_TOKEN = RECORDER  # liveliness name under the game once the subscription is up


class RecordingError(SwerveError, ValueError):
    """A file that is not a readable Swerve MCAP recording."""


@dataclass
class TopicCount:
    received: int = 0
    rejected: int = 0


class McapSink:
    """An MCAP writer shared by threads: channels and schemas registered on first use, the
    open chunk written out every FLUSH_S (a thread) and at close."""

    def __init__(self, path: Path, meta: dict) -> None:
        from mcap.writer import CompressionType, Writer

        self._fh = open(path, "wb")
        self._w = Writer(self._fh, chunk_size=CHUNK_BYTES, compression=CompressionType.LZ4)
        self._w.start(profile="", library="swerve")
        self._w.add_metadata(META, {k: str(v) for k, v in meta.items()})
        self._w.flush()
        self._lock = threading.Lock()
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._dirty = False
        self._closed = False
        self._stop = threading.Event()
        self._flusher = threading.Thread(target=self._flush_loop, name="mcap-flush", daemon=True)
        self._flusher.start()

    def _channel(self, topic: str, type_name: str) -> int:
        cid = self._channels.get(topic)
        if cid is None:
            sid = self._schemas.get(type_name)
            if sid is None:
                sid = self._w.register_schema(type_name, "jsonschema",
                                              json.dumps(json_schema(type_name)).encode())
                self._schemas[type_name] = sid
            cid = self._w.register_channel(topic, "json", sid, {"type": type_name})
            self._channels[topic] = cid
        return cid

    def write(self, topic: str, type_name: str, log_ns: int, publish_ns: int, seq: int,
              data: bytes) -> bool:
        """False once closed (the message is not in the file, and not counted)."""
        with self._lock:
            if self._closed:
                return False
            cid = self._channel(topic, type_name)
            self._w.add_message(cid, log_ns, data, publish_ns, seq & 0xFFFFFFFF)
            self._dirty = True
            return True

    def _flush_loop(self) -> None:
        while not self._stop.wait(FLUSH_S):
            with self._lock:
                if self._dirty and not self._closed:
                    self._w.flush()  # finishes the chunk, writes it, flushes the file
                    self._dirty = False

    def close(self, stats: dict | None = None) -> None:
        self._stop.set()
        with self._lock:
            if self._closed:
                return
            self._closed = True
            if stats is not None:
                self._w.add_metadata(META_STATS, {k: json.dumps(v) for k, v in stats.items()})
            self._w.finish()
            self._fh.close()


class Recorder:
    """Records every message of game `game` reachable through `bus_cfg` into `path`."""

    def __init__(self, bus_cfg: dict, game: str, path: Path) -> None:
        self.session = open_session(bus_cfg)  # NoLiveGame when the router cannot be reached
        self.game = game
        self.prefix = f"swerve/{game}/"
        self.counts: dict[str, TopicCount] = {}
        self.ended = threading.Event()  # the game's end event was recorded
        self._lock = threading.Lock()
        self.shift_ns = time.time_ns() - time.monotonic_ns()  # monotonic -> wall, fixed once
        self.sink = McapSink(path, {"game": game, "mono_to_wall_ns": self.shift_ns,
                                    "schema_version": M.SCHEMA})
        self._sub = self.session.declare_subscriber(f"{self.prefix}**", self._on_sample)
        self._token = self.session.liveliness().declare_token(f"{self.prefix}alive/"
                                                              f"{READY_TOKEN}")

    def _on_sample(self, sample) -> None:
        rx_ns = time.monotonic_ns()
        key = str(sample.key_expr)
        topic = key[len(self.prefix):] if key.startswith(self.prefix) else key
        try:
            typ = topic_type(topic)
        except KeyError:
            typ = None
        with self._lock:
            c = self.counts.setdefault(topic, TopicCount())
        try:
            if typ is None:
                raise MessageError(f"unknown topic {topic!r}")
            msg = M.decode(sample.payload.to_bytes(), typ)
        except MessageError as exc:
            with self._lock:
                c.rejected += 1
            log.warning("rejected a message on %s: %s", topic, exc)
            return
        data = json.dumps(to_json(msg), separators=(",", ":")).encode()
        # counted under the recorder's lock with the write, so a close in between cannot
        # leave a message counted but not in the file
        with self._lock:
            if self.sink.write(topic, typ.__name__, rx_ns + self.shift_ns,
                               int(round(msg.hdr.t_wall * 1e9)), msg.hdr.seq, data):
                c.received += 1
        if topic == "event" and msg.kind == "end":
            self.ended.set()

    def stats(self) -> dict:
        with self._lock:
            return {"messages": {t: {"received": c.received, "rejected": c.rejected}
                                 for t, c in sorted(self.counts.items())}}

    def close(self) -> dict:
        """Stop receiving, close the file with its summary; returns the counts."""
        try:
            self._sub.undeclare()
            self._token.undeclare()
        except Exception:  # a session whose router is gone
            pass
        with self._lock:  # no write between the counts and the close
            st = {"messages": {t: {"received": c.received, "rejected": c.rejected}
                               for t, c in sorted(self.counts.items())}}
            self.sink.close(st)
        try:
            self.session.close()
        except Exception:
            pass
        return st


# --- reading -------------------------------------------------------------------------------

@dataclass(frozen=True)
class Recorded:
    topic: str
    type_name: str
    log_ns: int       # receipt at the recorder (wall-clock ns: monotonic + meta shift)
    publish_ns: int   # the message's own wall stamp
    obj: dict         # the message as JSON (common/msgjson.to_json)

    def rx_mono(self, shift_ns: int) -> float:
        """Receipt on the recorder's monotonic clock (s), comparable with hdr.t_mono."""
        return (self.log_ns - shift_ns) * 1e-9


@dataclass
class Recording:
    meta: dict
    messages: list = field(default_factory=list)  # Recorded, in file order
    stats: dict | None = None  # the recorder's counts (a clean close only)
    complete: bool = False  # the file has its footer (closed cleanly)

    @property
    def game(self) -> str:
        return self.meta.get("game", "")

    @property
    def shift_ns(self) -> int:
        return int(self.meta.get("mono_to_wall_ns", 0))

    def counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for m in self.messages:
            out[m.topic] = out.get(m.topic, 0) + 1
        return out

    def of(self, topic: str) -> list:
        return [m for m in self.messages if m.topic == topic]


def read_recording(path: str | Path) -> Recording:
    """Every message of a Swerve MCAP file, in order, even of one cut short (a recorder killed
    mid-write: what was flushed before is read, the torn end is dropped)."""
    from mcap import records as R
    from mcap.exceptions import McapError
    from mcap.stream_reader import StreamReader

    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"no such recording: {path}")
    rec = Recording(meta={})
    channels: dict[int, tuple[str, str]] = {}
    with open(path, "rb") as fh:
        try:
            for r in StreamReader(fh, validate_crcs=False).records:
                if isinstance(r, R.Channel):
                    channels[r.id] = (r.topic, r.metadata.get("type", ""))
                elif isinstance(r, R.Message):
                    topic, tname = channels.get(r.channel_id, ("?", ""))
                    try:
                        obj = json.loads(r.data)
                    except ValueError:
                        continue
                    rec.messages.append(Recorded(topic, tname, r.log_time, r.publish_time, obj))
                elif isinstance(r, R.Metadata):
                    if r.name == META:
                        rec.meta = dict(r.metadata)
                    elif r.name == META_STATS:
                        rec.stats = {k: json.loads(v) for k, v in r.metadata.items()}
                elif isinstance(r, R.Footer):
                    rec.complete = True
        except (McapError, EOFError, ValueError, OSError, IndexError) as exc:
            if not rec.meta:
                raise RecordingError(f"{path} is not an MCAP recording "
                                     f"({type(exc).__name__})") from None
            # a torn tail (killed mid-write): everything before it stands
        except Exception as exc:  # struct.error, lz4 errors on a torn chunk
            if not rec.meta:
                raise RecordingError(f"{path} is not an MCAP recording "
                                     f"({type(exc).__name__})") from None
    if not rec.meta:
        raise RecordingError(f"{path} is not a Swerve recording (no `{META}` metadata)")
    return rec
