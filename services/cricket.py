"""`swerve service cricket`: a robot's Cricket listener on the bus (wiring only: the line format,
the serial link and the stale-beacon logic live in hw/cricket_lines and hw/cricket_serial).

Params: `port` (device path or pyserial URL), `robot`, `beacons` (the beacon ids of the map in
its order: bit i of BeaconRanges.heard is beacons[i] -- the EKF's distance map h_i is indexed
the same way), `stale_s` (a beacon unheard for longer is left out), `range_period` (s between
BeaconRanges, divided by `speedup` like every left-turn period). Defaults: the graph's
(common/graph, node kind cricket-{robot}).

Keys under swerve/<game>/robot/<name>/: `ranges` (BeaconRanges, from the game's start to its end:
t is scenario time, the world service's convention; each carries the beacons received since
the previous one, each reception once -- the EKF must not count a held distance as a new
measurement -- and none when nothing new came) and `event` (a fault `link_lost` when the
listener's port is lost for good: the service then exits EXIT_LINK_LOST so its supervisor
restarts it, as the OI driver does; `unknown_beacon` once per id not in the map).
"""

from __future__ import annotations

import logging
import threading
import time

from ..common import messages as M
from ..common.errors import InvalidParameter
from ..common.graph import LEFT_TURN
from ..hw.cricket_lines import CricketLineError, check_beacon_id
from ..hw.cricket_serial import CricketListener
from ..hw.oi_serial import LinkError

log = logging.getLogger("swerve.cricket")

EXIT_LINK_LOST = 3
DEFAULTS = {s.name: s.default for s in LEFT_TURN.kinds["cricket-{robot}"].params}


def beacon_map(value: object) -> list[str]:
    """The params' `beacons`: a non-empty list of distinct ids (OU 3 form, or the legacy
    formats' decimal ids), at most 32 (BeaconRanges.heard is 32 bits)."""
    if not isinstance(value, list) or not 1 <= len(value) <= 32 or len(set(map(str, value))) != len(value):
        raise InvalidParameter(f"params.beacons = {value!r} is not a list of 1..32 distinct ids")
    out = []
    for b in value:
        if not isinstance(b, str):
            raise InvalidParameter(f"params.beacons: {b!r} is not a string")
        if not b.isdigit():
            try:
                check_beacon_id(b)
            except CricketLineError as exc:
                raise InvalidParameter(f"params.beacons: {exc}") from None
        out.append(b)
    return out


def new_receptions(fresh: dict, published: dict) -> dict[str, float]:
    """{id: m} of the fresh beacons (CricketListener.fresh: id -> Heard) received since
    `published` (id -> reception count already sent), which is brought up to date."""
    out = {}
    for b, h in fresh.items():
        if h.count > published.get(b, 0):
            out[b] = h.reading.distance_m
            published[b] = h.count
    return out


def to_message_fields(ranges: dict, beacons: list[str]) -> tuple[int, tuple]:
    """{id: m} -> (heard mask, ranges in beacon order), ids not in the map left out."""
    mask, rs = 0, []
    for i, b in enumerate(beacons):
        if b in ranges:
            mask |= 1 << i
            rs.append(float(ranges[b]))
    return mask, tuple(rs)


def run(cfg: dict, stop: threading.Event) -> int:
    p = cfg["params"]
    name = str(p.get("robot", "robot0"))
    beacons = beacon_map(p.get("beacons"))
    if not isinstance(p.get("port"), str):
        raise InvalidParameter(f"params.port = {p.get('port')!r} is not a device path")
    speedup = float(p.get("speedup", 1.0))
    listener = CricketListener(p["port"], stale_s=float(p.get("stale_s", DEFAULTS["stale_s"]))
                               / speedup,
                               reconnect_s=float(p.get("reconnect_s", 10.0))).start()
    from .bus import Bus  # after the port opened: a missing device is exit 2 before the bus
    from .runtime import Pacer, ScenarioClock, write_stats
    clock = ScenarioClock(speedup)
    bus = Bus(f"cricket-{name}", cfg["game"], cfg["bus"], announce=False)
    bus.subscribe("event", clock.on_event)  # the game's start and end
    bus.announce()  # alive once it hears the start (services/leftturn/agents)
    pacer = Pacer(float(p.get("range_period", DEFAULTS["range_period"])) / speedup)
    sent, receptions, empty, unknown, faults = 0, 0, 0, set(), []
    published: dict = {}  # beacon -> receptions sent
    code = 0

    def fault(kind: str, detail: dict) -> None:
        faults.append(kind)
        log.warning("fault %s %s", kind, detail)
        bus.publish(f"robot/{name}/event", lambda h: M.GameEvent(h, "fault", {"robot": name, "fault": kind,
                                                                  **detail}))
    try:
        while pacer.wait(stop):
            try:
                fresh = listener.fresh(time.monotonic())
            except LinkError as exc:
                fault("link_lost", {"error": str(exc)[:200]})
                code = EXIT_LINK_LOST
                break
            for b in set(fresh) - set(beacons) - unknown:
                unknown.add(b)
                fault("unknown_beacon", {"beacon": b})
            if not clock.started or clock.ended.is_set():
                continue  # ranges while the game is on: the agents stop at its end
            mask, rs = to_message_fields(new_receptions(fresh, published), beacons)
            if not mask:
                empty += 1
                continue
            t = clock.now()
            bus.publish(f"robot/{name}/ranges", lambda h: M.BeaconRanges(h, name, t, mask, rs))
            sent += 1
            receptions += len(rs)
    finally:
        listener.close()
        st = listener.stats
        stats = {"ranges_sent": sent, "receptions_sent": receptions, "empty_periods": empty, "lines": st.lines,
                 "bad_lines": st.bad_lines, "overlong": st.overlong, "bytes": st.bytes,
                 "by_format": {str(k): v for k, v in st.by_format.items()},
                 "stale": listener.stale(), "unknown_beacons": sorted(unknown),
                 "reconnects": listener.link.reconnects, "link_error": listener.link_error,
                 "faults": faults, "messages": bus.stats_dict()}
        write_stats(cfg["out"], f"cricket-{name}", stats)
        bus.publish_stats(f"cricket-{name}", stats)
        bus.close()
    return code
