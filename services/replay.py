"""`swerve replay FILE.mcap [--speed K] [--topics ...]` (issue 15 item 3): republish a recording
at its recorded pace, so a service can be run against a recorded game (a fresh control-update
fed the recorded estimates and events computes the recorded partitions again).

Each message goes out when its receipt time in the recording comes round again, scaled by
1/K; it is published as recorded (sender, sequence number, every field) but re-stamped onto
today's clocks by the same map f(t) = now0 + (t - t_first) / K -- the header's stamps and the
stamps it carries of earlier messages (SpeedEstimate.meas_t_mono, PartitionMsg.est_meas_t_mono)
-- so latencies measured downstream are those of the replay, not hours old. Messages are
rebuilt through common/msgjson.from_json, i.e. checked as the bus decoder checks them."""

from __future__ import annotations

import fnmatch
import threading
import time
from dataclasses import replace

from ..common import messages as M
from ..common.errors import SwerveError
from ..common.msgjson import from_json
from .recording import Recording

# the fields that hold another message's monotonic stamp (re-stamped with the header)
MONO_FIELDS = {"SpeedEstimate": ("meas_t_mono",), "PartitionMsg": ("est_meas_t_mono",)}


class ReplayError(SwerveError, ValueError):
    pass


def select(rec: Recording, patterns: list[str] | None) -> list:
    """The recorded messages on topics matching any of `patterns` (fnmatch; all if None)."""
    if not patterns:
        return list(rec.messages)
    known = set(rec.counts())
    for p in patterns:
        if not any(fnmatch.fnmatchcase(t, p) for t in known):
            raise ReplayError(f"--topics {p}: no such topic in the recording "
                              f"(topics: {', '.join(sorted(known))})")
    return [m for m in rec.messages if any(fnmatch.fnmatchcase(m.topic, p) for p in patterns)]


def open_bus(connect: str | None, listen: str | None):
    """A client of a running router (--connect), or a router of our own (--listen)."""
    import zenoh

    from .bus import session_config
    try:
        if listen is not None:
            return zenoh.open(session_config(mode="router", listen=[listen]))
        return zenoh.open(session_config(mode="client", connect=[connect]))
    except Exception as exc:
        raise ReplayError(f"cannot open the bus on {listen or connect}: "
                          f"{str(exc).splitlines()[0] if str(exc) else exc}") from None


def wait_alive(session, game: str, names: list[str], stop: threading.Event,
               timeout: float) -> list[str]:
    """Wait until every one of `names` has its liveliness token in the game; returns the
    ones still missing when `timeout` passed (or the stop came)."""
    end = time.monotonic() + timeout
    missing = list(names)
    while missing and time.monotonic() < end and not stop.is_set():
        prefix = f"swerve/{game}/"
        live = {str(r.ok.key_expr)[len(prefix):].rpartition("alive/")[0] +
                str(r.ok.key_expr).rsplit("/", 1)[-1]
                for r in session.liveliness().get(f"{prefix}**/alive/*", timeout=0.5) if r.ok}
        missing = [n for n in names if n not in live]
        if missing:
            stop.wait(0.2)
    return missing


def replay(rec: Recording, session, game: str, speed: float = 1.0,
           topics: list[str] | None = None, stop: threading.Event | None = None) -> dict:
    """Publish the selected messages of `rec` under game `game` at the recorded pace / speed;
    returns {"published": {topic: n}, "late_ms_max": ..., "seconds": ...}."""
    from .topics import topic_qos

    if not speed > 0:
        raise ReplayError(f"--speed {speed:g} must be positive")
    stop = stop or threading.Event()
    msgs = select(rec, topics)
    pubs: dict = {}
    published: dict[str, int] = {}
    if not msgs:
        return {"published": published, "late_ms_max": 0.0, "seconds": 0.0}
    shift = rec.shift_ns
    t_first = msgs[0].rx_mono(shift)
    now0, wall0 = time.monotonic(), time.time()
    wall_first = t_first + shift * 1e-9

    def mono(t: float) -> float:
        return max(0.0, now0 + (t - t_first) / speed)

    def wall(t: float) -> float:
        return max(0.0, wall0 + (t - wall_first) / speed)
    late = 0.0
    for m in msgs:
        due = mono(m.rx_mono(shift))
        while (left := due - time.monotonic()) > 0:
            if stop.wait(min(left, 0.05)):
                break
        if stop.is_set():
            break
        late = max(late, time.monotonic() - due)
        msg = from_json(m.type_name, m.obj)
        h = msg.hdr
        extra = {f: mono(getattr(msg, f)) for f in MONO_FIELDS.get(m.type_name, ())}
        msg = replace(msg, hdr=M.Header(h.sender, h.seq, mono(h.t_mono), wall(h.t_wall)),
                      **extra)
        pub = pubs.get(m.topic)
        if pub is None:
            _, cc, prio, express = topic_qos(m.topic)
            pub = pubs[m.topic] = session.declare_publisher(
                f"swerve/{game}/{m.topic}", congestion_control=cc, priority=prio,
                express=express)
        pub.put(M.encode(msg))
        published[m.topic] = published.get(m.topic, 0) + 1
    for p in pubs.values():
        p.undeclare()
    return {"published": published, "late_ms_max": round(late * 1e3, 3),
            "seconds": round(time.monotonic() - now0, 3)}
