"""What the launchers of one launch graph on different machines tell each other (issue 14
items 1 and 5): which graph and Swerve version each runs (a hash, exchanged before the game
starts -- a machine refuses to play with a peer that differs), each peer's clock offset
(NTP-style over the bus, so cross-machine latencies can be corrected), and the outages of the
link to a peer (its launcher's liveliness token gone and back) with the messages lost meanwhile
on the topics that cross into this machine.

Each launcher's own session declares a queryable `swerve/<game>/launch/<machine>/<pid>`
answering {machine, game, hash, version, t_mono}; a launcher queries `swerve/*/launch/**` (a
peer under another game id is a different graph too)."""

from __future__ import annotations

import hashlib
import json
import os
import threading
import time
from dataclasses import asdict, dataclass, field

from ..common.graph import Graph


def swerve_version() -> str:
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("swerve")
    except PackageNotFoundError:  # run from a tree that is not installed
        return "unknown"


def graph_hash(g: Graph) -> str:
    """A hash of what the graph means (not of its file: comments and key order do not count,
    the file's path neither); 12 hex digits, as the refusal line prints it."""
    canon = {"game": g.game, "start_on": g.start_on, "scenario": g.scenario,
             "params": g.params,
             "machines": {k: [list(m.listen), list(m.connect)] for k, m in g.machines.items()},
             "nodes": [[n.name, n.machine, n.service, list(n.inputs), list(n.outputs), n.params]
                       for n in g.nodes]}
    text = json.dumps(canon, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


@dataclass
class Peer:
    machine: str
    game: str
    hash: str
    version: str
    offset_s: float | None = None  # its monotonic clock minus ours
    rtt_ms: float | None = None  # of the best of the offset probes
    probes: int = 0


@dataclass
class Outage:
    machine: str
    start_s: float  # seconds since the game started (this machine's clock): its token gone
    end_s: float | None = None  # seen again (None: not back before the end)
    lost: dict = field(default_factory=dict)  # topic -> messages lost (sequence gaps)
    _dropped0: dict = field(default_factory=dict, repr=False)

    def public(self) -> dict:
        d = {k: v for k, v in asdict(self).items() if not k.startswith("_")}
        d["duration_s"] = None if self.end_s is None else self.end_s - self.start_s
        return d


def crossing_topics(g: Graph, machine: str) -> list[str]:
    """The topics nodes on other machines write and nodes on this one read."""
    mine = g.nodes_on(machine)
    reads = {t for n in mine for t in n.inputs}
    return sorted({t for n in g.nodes if n.machine != machine for t in n.outputs} & reads)


def other_launches(router, game: str, machine: str, timeout: float = 1.0) -> int:
    """How many launches of `machine` still answer on its router (each `--node` launch's
    queryable `swerve/<game>/launch/<machine>/<pid>`; this launch's own is closed by now)."""
    return sum(1 for r in router.get(f"swerve/{game}/launch/{machine}/*", timeout=timeout)
               if r.ok is not None)


def linger_router(router, game: str, machine: str, limit: float) -> None:
    """The launch that opened a machine's router keeps it open while the machine's other
    `--node` launches still run: they reach the other machines only through it, and their
    final shares would otherwise be lost (a fresh-clone CI run lost one so). At most
    `limit` s."""
    end = time.monotonic() + limit
    while time.monotonic() < end and other_launches(router, game, machine):
        time.sleep(0.2)


class Peers:
    """One launcher's view of the others. `survey()` (called while waiting for the game)
    finds peers, checks their hash and probes their clocks; `watch()` records outages."""

    PROBES = 8  # clock probes per peer; the one with the shortest round trip wins

    def __init__(self, bus, g: Graph, machine: str) -> None:
        self.bus, self.g, self.machine = bus, g, machine
        self.me = {"machine": machine, "game": g.game, "hash": graph_hash(g),
                   "version": swerve_version()}
        self.peers: dict[str, Peer] = {}
        self.outages: list[Outage] = []
        self.t0: float | None = None  # the game's start on this machine's clock
        self.over = False
        self._lost_at: dict[str, float] = {}
        self._lock = threading.Lock()
        self._settle: list[tuple[float, Outage]] = []
        key = f"swerve/{g.game}/launch/{machine}/{os.getpid()}"
        self._queryable = bus.session.declare_queryable(key, self._reply)

    def _reply(self, query) -> None:
        query.reply(query.key_expr, json.dumps({**self.me, "t_mono": time.monotonic()}))

    def _ask(self, key: str, timeout: float) -> list[tuple[dict, float, float]]:
        t1 = time.monotonic()
        out = []
        for r in self.bus.session.get(key, timeout=timeout):
            t4 = time.monotonic()
            if r.ok is None:
                continue
            try:
                info = json.loads(r.ok.payload.to_bytes())
            except ValueError:
                continue
            if isinstance(info, dict) and {"machine", "game", "hash", "version"} <= set(info):
                out.append((info, t1, t4))
        return out

    def survey(self, timeout: float = 0.5) -> str | None:
        """Look for peers; None, or the one line refusing a peer that runs another graph or
        version (naming both)."""
        for info, _, _ in self._ask("swerve/*/launch/**", timeout):
            m = str(info["machine"])
            if m == self.machine or (m not in self.g.machines and info["game"] != self.g.game):
                continue  # another launch of this machine (--node), or a foreign game
            if (info["game"], info["hash"], info["version"]) != (
                    self.g.game, self.me["hash"], self.me["version"]):
                return (f"{m} runs game {info['game']!r} graph {info['hash']} with swerve "
                        f"{info['version']}, but {self.machine} runs game {self.g.game!r} "
                        f"graph {self.me['hash']} with swerve {self.me['version']} "
                        f"({self.g.source}): refusing to play; start every machine from the "
                        f"same graph file and Swerve version")
            if m not in self.peers:
                self.peers[m] = Peer(m, info["game"], info["hash"], info["version"])
            if self.peers[m].probes == 0:
                self.probe(m)
        return None

    def probe(self, machine: str) -> None:
        """NTP-style: offset = t_peer - (t1 + t4) / 2 from the probe with the shortest round
        trip (its error is at most half that round trip)."""
        best = None
        for _ in range(self.PROBES):
            for info, t1, t4 in self._ask(f"swerve/{self.g.game}/launch/{machine}/*", 1.0):
                if "t_mono" in info and (best is None or t4 - t1 < best[1]):
                    best = (float(info["t_mono"]) - (t1 + t4) / 2, t4 - t1)
                break  # one reply per probe (another --node launch answers alike)
        p = self.peers[machine]
        p.probes = self.PROBES
        if best is not None:
            p.offset_s, p.rtt_ms = best[0], best[1] * 1e3

    def verified(self) -> set:
        """Machines seen with the same graph and version."""
        return set(self.peers)

    def lost_for(self, machine: str) -> float:
        """How long the machine's launcher has been gone (0 while it is there)."""
        with self._lock:
            t = self._lost_at.get(machine)
        return 0.0 if t is None else time.monotonic() - t

    # ---------------------------------------------------------------- outages

    def start(self, t0: float) -> None:
        with self._lock:
            if self.t0 is None:
                self.t0 = t0

    def watch(self, count_topics: list[str]) -> None:
        """Record outages of the peers' launchers while the game is on; subscribe the topics
        that cross into this machine (the bus counts their sequence gaps) unless this
        launcher's bus already does."""
        for t in count_topics:
            if t not in self.bus.stats:
                self.bus.subscribe(t, lambda m: None)
        self.bus.watch_alive(self._on_alive)

    def _dropped(self) -> dict:
        return {t: s.dropped for t, s in self.bus.stats.items()}

    def _on_alive(self, svc: str, alive: bool) -> None:
        if not svc.startswith("launch-"):
            return
        m = svc[len("launch-"):]
        if m == self.machine:
            return
        now = time.monotonic()
        with self._lock:
            if self.t0 is None or self.over:
                return
            if not alive and m not in self._lost_at:
                self._lost_at[m] = now
                self.outages.append(Outage(m, now - self.t0, _dropped0=self._dropped()))
            elif alive and m in self._lost_at:
                del self._lost_at[m]
                o = next(o for o in reversed(self.outages) if o.machine == m)
                o.end_s = now - self.t0
                # the gaps show when the first messages after the outage arrive
                self._settle.append((now + 2.0, o))

    def settle(self, final: bool = False) -> None:
        """Count the losses of outages that ended at least 2 s ago (all, when final)."""
        now = time.monotonic()
        with self._lock:
            keep = []
            for due, o in self._settle:
                if final or now >= due:
                    d = self._dropped()
                    o.lost = {t: d[t] - o._dropped0.get(t, 0) for t in d
                              if d[t] - o._dropped0.get(t, 0) > 0}
                else:
                    keep.append((due, o))
            self._settle = keep
            if final:
                self.over = True
                d = self._dropped()
                for o in self.outages:
                    if o.end_s is None:
                        o.lost = {t: d[t] - o._dropped0.get(t, 0) for t in d
                                  if d[t] - o._dropped0.get(t, 0) > 0}

    def summary(self) -> dict:
        """What goes into report.json (and a remote machine's share)."""
        return {"graph_hash": self.me["hash"], "version": self.me["version"],
                "clock": {m: {"offset_ms": None if p.offset_s is None else p.offset_s * 1e3,
                              "rtt_ms": p.rtt_ms} for m, p in self.peers.items()},
                "outages": [o.public() for o in self.outages]}


def merge_outages(mine: list[dict], theirs: dict) -> list[dict]:
    """The starting machine's outages with each peer's losses on its side added: a peer's
    outage of the starting machine that overlaps one of ours (within 2 s; both are timed from
    the game's start) is the same cut. `theirs`: machine -> that machine's outage list."""
    out = []
    for o in mine:
        o = {**o, "lost": dict(o["lost"])}
        for p in theirs.get(o["machine"], []):
            a0, a1 = o["start_s"], o["end_s"] if o["end_s"] is not None else float("inf")
            b0, b1 = p["start_s"], p["end_s"] if p["end_s"] is not None else float("inf")
            if a0 - 2.0 <= b1 and b0 <= a1 + 2.0:
                for t, n in p["lost"].items():
                    o["lost"][t] = o["lost"].get(t, 0) + n
        out.append(o)
    return out


def correct_latencies(latency: dict, g: Graph, offsets: dict) -> dict:
    """`latency` {"topic@receiver": {p50, p99, max, n}} in ms as the receivers measured them
    (their clock at arrival minus the sender's stamp). Across machines that difference holds
    the clocks' offset; subtracting offset(receiver) - offset(sender) (offsets in s against the
    starting machine, 0 for it) leaves the latency. Only cross-machine entries are returned;
    those whose topic has writers on more than one machine, or an unknown receiver, are left
    out."""
    machine_of = {n.name: n.machine for n in g.nodes}
    machine_of["launcher"] = g.start_on
    out = {}
    for key, lat in latency.items():
        topic, _, receiver = key.rpartition("@")
        writers = {n.machine for n in g.nodes if topic in n.outputs}
        if receiver not in machine_of or len(writers) != 1:
            continue
        (sender,) = writers
        here = machine_of[receiver]
        if here == sender:
            continue  # one clock: nothing to correct
        if any(m != g.start_on and offsets.get(m) is None for m in (here, sender)):
            continue  # a clock never probed
        shift = (offsets.get(here) or 0.0) - (offsets.get(sender) or 0.0)
        out[key] = {k: (v - shift * 1e3 if k in ("p50", "p99", "max") and v is not None else v)
                    for k, v in lat.items()}
    return out
