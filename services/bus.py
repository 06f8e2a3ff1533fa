"""A thin typed layer over Zenoh: sessions from config, `swerve/<game>/<topic>` keys, per-topic
QoS, liveliness, and counted-and-logged rejection of anything that does not decode."""

from __future__ import annotations

import json
import logging
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from ..common import messages as M
from ..common.errors import MessageError, SwerveError
from .failsafe import LEASE_MS, RouterWatch

log = logging.getLogger("swerve.bus")

# topic -> (message type, congestion control, priority, express)
TOPICS = {
    "truth": (M.PlantTruth, zenoh.CongestionControl.DROP, zenoh.Priority.REAL_TIME, True),
    "measurement": (M.EvaderMeasurement, zenoh.CongestionControl.DROP, zenoh.Priority.REAL_TIME, True),
    "estimate": (M.SpeedEstimate, zenoh.CongestionControl.DROP, zenoh.Priority.REAL_TIME, True),
    "u": (M.PursuerControl, zenoh.CongestionControl.DROP, zenoh.Priority.REAL_TIME, True),
    "d": (M.EvaderControl, zenoh.CongestionControl.DROP, zenoh.Priority.REAL_TIME, True),
    # latest value wins: the receiver keeps only the newest; BLOCK so a big one is not dropped
    "partition": (M.PartitionMsg, zenoh.CongestionControl.BLOCK, zenoh.Priority.DATA_HIGH, False),
    "event": (M.GameEvent, zenoh.CongestionControl.BLOCK, zenoh.Priority.INTERACTIVE_HIGH, True),
    # the operator's e-stop (services/estop): must arrive, before anything else
    "estop": (M.GameEvent, zenoh.CongestionControl.BLOCK, zenoh.Priority.REAL_TIME, True),
    "drive": (M.DriveCommand, zenoh.CongestionControl.DROP, zenoh.Priority.REAL_TIME, True),
    "robot": (M.RobotState, zenoh.CongestionControl.DROP, zenoh.Priority.DATA_HIGH, True),
    "ranges": (M.BeaconRanges, zenoh.CongestionControl.DROP, zenoh.Priority.REAL_TIME, True),
    "pose": (M.WorldPose, zenoh.CongestionControl.DROP, zenoh.Priority.DATA_HIGH, True),
    "world": (M.WorldPose, zenoh.CongestionControl.DROP, zenoh.Priority.DATA_HIGH, True),
    # a service's final counts, on its own key `<scope>/stats/<name>` (the access control
    # grants each node its own stats key, not `event`: publish_stats, watch_stats)
    "stats": (M.GameEvent, zenoh.CongestionControl.BLOCK, zenoh.Priority.INTERACTIVE_HIGH, True),
    # a fault must arrive: it is what starts the evasion
    "fault": (M.FaultBroadcast, zenoh.CongestionControl.BLOCK, zenoh.Priority.INTERACTIVE_HIGH,
              True),
}


# The Zenoh keys Swerve sets itself: they win over a user's JSON5 file (a machine's
# `zenoh_config` in the launch graph); every other key of that file is kept.
SWERVE_KEYS = ("mode", "listen/endpoints", "connect/endpoints", "scouting/multicast/enabled",
               "scouting/gossip/enabled", "transport/shared_memory/enabled",
               "transport/link/tx/lease")
TLS_KEYS = tuple(f"transport/link/tls/{k}" for k in (
    "root_ca_certificate", "enable_mtls", "connect_private_key", "connect_certificate",
    "listen_private_key", "listen_certificate", "verify_name_on_connect"))


class ZenohConfigError(SwerveError, ValueError):
    """A user's Zenoh JSON5 file that Zenoh cannot read."""


def user_config(path: str | Path) -> zenoh.Config:
    """A user's Zenoh JSON5 file as Zenoh reads it (it refuses unknown keys), or one line."""
    if not Path(path).is_file():
        raise ZenohConfigError(f"no such Zenoh config file: {path}")
    try:
        return zenoh.Config.from_file(str(path))
    except Exception as exc:  # zenoh's ZError: a JSON5 syntax error, an unknown key, ...
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ZenohConfigError(f"Zenoh config {path}: {first}") from None


def tls_settings(folder: str | Path, identity: str, listen: bool) -> dict:
    """Mutual-TLS settings for `identity`'s credentials in `folder` (services/certs): the CA,
    its certificate on the connect side and, for a router, on the listen side too."""
    d = Path(folder).resolve()
    cert, key = str(d / f"{identity}.pem"), str(d / f"{identity}.key")
    out = {"root_ca_certificate": str(d / "ca.pem"), "enable_mtls": True,
           "connect_private_key": key, "connect_certificate": cert,
           "verify_name_on_connect": True}
    if listen:
        out.update(listen_private_key=key, listen_certificate=cert)
    return out


def make_config(mode: str = "peer", listen: list[str] | None = None,
                connect: list[str] | None = None, multicast: bool = False,
                lease_ms: int = LEASE_MS, tls: dict | None = None,
                access_control: dict | None = None,
                user_file: str | Path | None = None) -> zenoh.Config:
    """Every Zenoh session's config: the user's file (if any) underneath, then the keys
    Swerve sets (SWERVE_KEYS; with `tls` = {"dir", "identity"} also TLS_KEYS, with
    `access_control` that section) inserted over it."""
    c = user_config(user_file) if user_file else zenoh.Config()
    sets = {"mode": mode, "listen/endpoints": listen or [], "connect/endpoints": connect or [],
            "scouting/multicast/enabled": multicast, "scouting/gossip/enabled": True,
            "transport/shared_memory/enabled": False, "transport/link/tx/lease": lease_ms}
    if tls is not None:
        sets.update({f"transport/link/tls/{k}": v for k, v in tls_settings(
            tls["dir"], tls["identity"], listen=bool(listen)).items()})
    if access_control is not None:
        sets["access_control"] = access_control
    for key, value in sets.items():
        c.insert_json5(key, json.dumps(value))
    return c


session_config = make_config  # the name the services and tests have used


class BusError(SwerveError, ConnectionError):
    """A session that cannot be opened: no router at the endpoints, a port taken, ..."""


class UndeclaredTopic(SwerveError, KeyError):
    """A node subscribed to or published on a topic its launch graph does not declare."""

    def __str__(self) -> str:  # KeyError would print the message in quotes
        return str(self.args[0])


@dataclass
class TopicStats:
    sent: int = 0
    received: int = 0
    dropped: int = 0  # sequence gaps seen by the receiver
    rejected: int = 0
    latency_ms: list = field(default_factory=list)


class Bus:
    """`config` is a session config (session_config's arguments), and, for a node of a launch
    graph, "declared": {"game", "inputs", "outputs"} -- its topics under the graph's game; a
    subscription or publication outside them is an UndeclaredTopic error."""

    def __init__(self, name: str, game: str, config: dict, announce: bool = True) -> None:
        """announce=False: the node's liveliness token (what a launcher takes for "alive") is
        declared only by `announce()`, once the node has subscribed and warmed up -- else a
        launcher may start the game before the node hears its `event`s."""
        self.name, self.game = name, game
        config = dict(config)
        declared = config.pop("declared", None)
        self._may_read = self._may_write = None
        if declared is not None:
            root = f"swerve/{declared['game']}/"
            self._may_read = {root + t for t in declared["inputs"]}
            self._may_write = {root + t for t in declared["outputs"]}
        try:
            self.session = zenoh.open(session_config(**config))
        except zenoh.ZError as exc:  # one line for the user, not Zenoh's Rust source location
            where = ", ".join(config.get("connect") or config.get("listen") or []) or "peers"
            why = str(exc).split("!  at ")[0].split("  at /")[0].strip().rstrip("!")
            raise BusError(f"{name}: cannot reach the bus at {where} (is the router or "
                           f"launcher running?): {why}") from None
        self._closed = False
        self.stats: dict[str, TopicStats] = {}
        self._pubs: dict[str, zenoh.Publisher] = {}
        self._seq: dict[str, int] = {}
        self._last_seq: dict[tuple[str, str], int] = {}
        self._subs = []
        self._lock = threading.Lock()
        self._token = None
        # a client sees its router (its launcher) freeze or die (services/failsafe)
        self.router = (RouterWatch(self.session, name) if config.get("mode") == "client"
                       else None)
        # the declared outputs' publishers now, not at the first put, which carried the
        # declaration into the game's first message (measured before: the default run's
        # first partition 16 ms end to end, the next ones 5-8 ms)
        # (outputs are named under the graph's game; a scoped node's bus, game "<game>/robot/
        # evader", names the same key by its tail)
        mine = f"swerve/{self.game}/"
        for key in sorted(self._may_write or ()):
            if key.startswith(mine) and key[len(mine):].rsplit("/", 1)[-1] in TOPICS:
                self._publisher(key[len(mine):])
        if announce:
            self.announce()

    def announce(self) -> None:
        """Declare this node alive (once)."""
        if self._token is None:
            self._token = self.session.liveliness().declare_token(self.key(f"alive/{self.name}"))

    def key(self, topic: str) -> str:
        return f"swerve/{self.game}/{topic}"

    @staticmethod
    def qos(topic: str) -> tuple:
        """A topic may be scoped ("robot/evader/drive"): its last part names the type and QoS."""
        base = topic.rsplit("/", 1)[-1]
        if base not in TOPICS:
            raise KeyError(f"unknown topic {topic!r}")
        return TOPICS[base]

    def _check(self, topic: str, allowed: set | None, what: str) -> None:
        if allowed is not None and self.key(topic) not in allowed:
            raise UndeclaredTopic(f"{self.name} {what} {self.key(topic)!r}, which its launch graph "
                                  f"node does not declare")

    def publish(self, topic: str, build) -> object:
        """build(header) -> message; stamps it, encodes it and puts it on the topic. After
        close() nothing is sent (a callback still running at shutdown; None)."""
        if self._closed:
            return None
        pub = self._publisher(topic)
        seq = self._seq.get(topic, 0) + 1
        self._seq[topic] = seq
        msg = build(M.stamp(self.name, seq))
        pub.put(M.encode(msg))
        self.stats.setdefault(topic, TopicStats()).sent += 1
        return msg

    def _publisher(self, topic: str) -> zenoh.Publisher:
        """The topic's publisher, declared with its QoS on first use (an undeclared topic is
        an UndeclaredTopic error)."""
        pub = self._pubs.get(topic)
        if pub is None:
            _, cc, prio, express = self.qos(topic)
            self._check(topic, self._may_write, "publishes on")
            pub = self.session.declare_publisher(self.key(topic), congestion_control=cc,
                                                 priority=prio, express=express)
            self._pubs[topic] = pub
        return pub

    def publish_stats(self, name: str, stats: dict) -> None:
        """A service's final stats as a `stats` event (what a launcher on another machine
        reports) on this service's own key `stats/<its bus name>` (always allowed: no graph
        declares it); JSON-clean so numpy numbers travel as plain ones."""
        clean = json.loads(json.dumps(stats, default=float))
        topic = f"stats/{self.name}"
        _, cc, prio, express = TOPICS["stats"]
        pub = self._pubs.get(topic)
        if pub is None:
            pub = self._pubs[topic] = self.session.declare_publisher(
                self.key(topic), congestion_control=cc, priority=prio, express=express)
        seq = self._seq.get(topic, 0) + 1
        self._seq[topic] = seq
        pub.put(M.encode(M.GameEvent(M.stamp(self.name, seq), "stats",
                                     {"name": name, "stats": clean})))
        self.stats.setdefault("stats", TopicStats()).sent += 1
        time.sleep(0.05)  # let it leave before the session closes

    def watch_stats(self, on_msg) -> None:
        """on_msg(GameEvent "stats") for every service of the game, scoped ones included."""
        st = self.stats.setdefault("stats", TopicStats())

        def cb(sample: zenoh.Sample) -> None:
            try:
                msg = M.decode(sample.payload.to_bytes(), M.GameEvent)
            except MessageError as exc:
                with self._lock:
                    st.rejected += 1
                log.warning("%s: rejected a message on %s: %s", self.name, sample.key_expr, exc)
                return
            with self._lock:
                st.received += 1
            try:
                on_msg(msg)
            except Exception:
                log.exception("%s: stats handler failed", self.name)
        self._subs.append(self.session.declare_subscriber(self.key("**/stats/*"), cb))

    def subscribe(self, topic: str, on_msg) -> None:
        """on_msg(msg) runs on Zenoh's callback thread; keep it short."""
        typ = self.qos(topic)[0]
        self._check(topic, self._may_read, "subscribes to")
        st = self.stats.setdefault(topic, TopicStats())

        def cb(sample: zenoh.Sample) -> None:
            if self._closed:  # shutting down: a late sample is not handled
                return
            now = time.monotonic()
            try:
                msg = M.decode(sample.payload.to_bytes(), typ)
            except MessageError as exc:
                with self._lock:
                    st.rejected += 1
                log.warning("%s: rejected a message on %s: %s", self.name, topic, exc)
                return
            with self._lock:
                st.received += 1
                k = (topic, msg.hdr.sender)
                last = self._last_seq.get(k)
                if last is not None and msg.hdr.seq > last + 1:
                    st.dropped += msg.hdr.seq - last - 1
                self._last_seq[k] = max(msg.hdr.seq, last or 0)
                if len(st.latency_ms) < 100000:
                    st.latency_ms.append((now - msg.hdr.t_mono) * 1e3)
            try:
                on_msg(msg)
            except Exception:  # a handler bug must not kill the subscriber thread
                if self._closed:  # the session closed under a running handler: shutdown
                    return
                log.exception("%s: handler for %s failed", self.name, topic)

        self._subs.append(self.session.declare_subscriber(self.key(topic), cb))

    def watch_alive(self, on_change) -> None:
        """on_change(service, alive: bool) for every service of the game."""
        def cb(sample: zenoh.Sample) -> None:
            svc = str(sample.key_expr).rsplit("/", 1)[-1]
            on_change(svc, sample.kind == zenoh.SampleKind.PUT)
        self._subs.append(self.session.liveliness().declare_subscriber(
            self.key("alive/*"), cb, history=True))

    def latency_summary(self) -> dict:
        """{topic: {p50, p99, max, n}} of the receive latencies this session measured."""
        from .runtime import summary
        with self._lock:
            return {t: summary(s.latency_ms) for t, s in self.stats.items() if s.latency_ms}

    def alive(self, timeout: float = 1.0) -> list[str]:
        replies = self.session.liveliness().get(self.key("alive/*"), timeout=timeout)
        # a token can answer through more than one route: each service once
        return sorted({str(r.ok.key_expr).rsplit("/", 1)[-1] for r in replies if r.ok})

    def alive_scoped(self, timeout: float = 1.0) -> list[str]:
        """Every live service of the game, scoped ones as "robot/evader/irobot"."""
        replies = self.session.liveliness().get(self.key("**/alive/*"), timeout=timeout)
        prefix = f"swerve/{self.game}/"
        out = set()
        for r in replies:
            if r.ok:
                scope, _, svc = str(r.ok.key_expr)[len(prefix):].rpartition("alive/")
                out.add(scope + svc)
        return sorted(out)

    def stats_dict(self) -> dict:
        return {t: {"sent": s.sent, "received": s.received, "dropped": s.dropped,
                    "rejected": s.rejected} for t, s in self.stats.items()
                if s.sent or s.received or s.rejected}

    def close(self) -> None:
        self._closed = True
        if self.router is not None:
            self.router.close()
        try:
            if self._token is not None:
                self._token.undeclare()
            self.session.close()
        except Exception:
            pass
