"""The one launcher: `swerve launch GRAPH --machine NAME` (one machine's share of a launch
graph) and `swerve run` (a launch of every node of a graph -- deploy/one-machine.toml,
deploy/left-turn.toml or `--graph` -- on this machine, with a free port and a fresh game id).

The launch is the same for every scenario; what differs is in the scenario's hooks
(services/hooks: prepare, start, ready, referee, report; services/pursuit/scenario,
services/leftturn/scenario). Exit codes: 0 done, 2 bad input (before anything starts), 3 a node failed for good,
4 nodes or peers never became ready, 5 a peer runs another graph or Swerve version
(services/supervisor)."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from ..common import messages as M
from ..common.graph import Graph
from . import realtime
from .graph_loader import on_this_machine
from .hooks import Hooks, Launch, alive_name
from .sidecars import Sidecars
from .estop import stop_robots_now
from .failsafe import fresh_out, new_run_dir
from .peers import (Peers, correct_latencies, crossing_topics, linger_router,
                    merge_outages)
from .runtime import read_stats
from .supervisor import (EXIT_INTERRUPTED, EXIT_MISMATCH, EXIT_NOT_READY, EXIT_OK,
                         EXIT_SERVICE_FAILED, LaunchError, catch_stop_signals, free_port,
                         print_peers)


def scenario_hooks(name: str) -> Hooks:
    if name == "pursuit":
        from .pursuit.scenario import PursuitHooks
        return PursuitHooks()
    from .leftturn.scenario import LeftTurnHooks
    return LeftTurnHooks()


def launch(g: Graph, machine: str, out: str | Path | None = None, headless: bool = True,
           ready_timeout: float = 120.0, run_mode: bool = False,
           node: str | None = None, secure: str | Path | None = None,
           sidecars: Sidecars | None = None, figures: bool = True) -> tuple[int, Path]:
    """One machine's share of graph `g`: a Zenoh router on its endpoints, its nodes as
    supervised client processes; the starting machine referees and reports. `run_mode` is
    `swerve run` (one machine, the launcher's bus named "launcher", pids.json and bus.json
    written, no peer lines). `node` (`--node X`) starts that one node of the machine alone:
    it joins the machine's router when one is up there (else opens it) and never referees.
    A machine waits at most `ready_timeout` s for its peers (saying every few seconds whom
    it waits for). `secure` is a `swerve certs` folder (mutual TLS + the graph's access
    control, services/security). figures=False: the report without its pictures (report.json,
    the trajectories and the logs are written all the same). Returns (exit code, run folder)."""
    from .bus import Bus
    from ..common.access import MONITOR
    from .security import as_identity, check_profile, client_bus, router_config
    import zenoh

    if machine not in g.machines:
        raise LaunchError(f"machine {machine!r} is not in {g.source} "
                          f"(machines: {', '.join(g.machines)})")
    m = g.machines[machine]
    if not m.listen:
        raise LaunchError(f"{g.source}: machine {machine} has no listen endpoint")
    if node is not None:
        here = [n.name for n in g.nodes_on(machine)]
        if node not in here:
            raise LaunchError(f"--node {node}: {g.source} runs no such node on {machine} "
                              f"(its nodes: {', '.join(here) or 'none'})")
    # the recorder and the viewer join a secure router as the monitor (services/sidecars)
    secure = check_profile(g, machine, secure, also=(MONITOR,) if sidecars else ())
    hooks = scenario_hooks(g.scenario)
    hooks.check(g, machine, node)  # e.g. the real devices: bad input (exit 2) before any file
    stamp = time.strftime("%Y%m%d-%H%M%S")
    default = (f"left-turn-{stamp}" if g.scenario == "left-turn" else stamp) if run_mode \
        else f"{machine}-{stamp}" if node is None else f"{machine}-{node}-{stamp}"
    if out:  # new or empty and writable, checked before anything starts (exit 2)
        run_dir = fresh_out(Path(out))
        run_dir.mkdir(parents=True, exist_ok=True)
    else:
        run_dir = new_run_dir(Path("runs"), default)
    local = [e.replace("0.0.0.0", "127.0.0.1") for e in m.listen]
    L = Launch(g, machine, run_dir, client_bus(local[:1], secure, machine), headless,
               figures=figures, only=node)
    hooks.prepare(L)
    # before the router and the services: their threads and processes inherit it
    realtime.enter(m.rt_priority)
    router = None
    if node is None or not _listening(local[0]):  # --node beside a running launch: join it
        try:
            router = zenoh.open(router_config(g, machine, secure))
        except Exception as exc:  # zenoh raises its own ZError: e.g. the port is taken
            raise LaunchError(f"cannot open the router on {', '.join(m.listen)}: "
                              f"{str(exc).splitlines()[0] if str(exc) else exc}") from None
    if run_mode:  # where the game can be joined from outside (monitoring, fault injection)
        # (as the monitor when secure: read-only; `swerve stop --run` uses the operator)
        (run_dir / "bus.json").write_text(json.dumps({"game": g.game,
                                                      "bus": as_identity(L.bus_cfg, MONITOR)}))
    L.stop, restore_signals = catch_stop_signals()
    result, missing = None, []
    referee = machine == g.start_on and node is None
    side = sidecars or Sidecars()  # --record / --foxglove (services/sidecars)
    try:
        side.start(local[0], g.game, run_dir, secure)
        L.deadline = time.monotonic() + ready_timeout
        if not hooks.start(L):
            return EXIT_NOT_READY, run_dir
        if run_mode and hooks.pids_at_start:
            L.write_pids = True
            L.save_pids()
        L.bus = Bus("launcher" if run_mode else f"launch-{machine}", g.game, L.bus_cfg)
        if not run_mode:
            print_peers(L.bus, machine)
            L.peers = Peers(L.bus, g, machine)

        def on_event(ev: M.GameEvent) -> None:
            hooks.on_event(L, ev)
            if ev.kind == "start" and not L.started.is_set():
                if L.t_start is None:
                    L.t_start = time.monotonic()
                if L.peers is not None:
                    L.peers.start(L.t_start)
                L.started.set()
            elif ev.kind == "stats" and isinstance(ev.detail.get("name"), str):
                L.remote[ev.detail["name"]] = ev.detail.get("stats", {})
            elif ev.kind == "end":
                by = str(ev.detail.get("by", ""))
                if by.startswith("launch-") and by != f"launch-{machine}" and \
                        ev.detail.get("reason") and not L.reason:
                    L.reason = f"{by[len('launch-'):]}: {ev.detail['reason']}"  # a peer's stall
                if L.peers is not None:
                    L.peers.over = True  # launchers leaving now are no outage
                L.ended.set()
        L.bus.subscribe("event", on_event)
        L.bus.watch_stats(on_event)  # final counts: each service's own `stats/<name>` key
        L.bus.subscribe("estop", lambda ev: on_estop(L, ev))
        hooks.watch(L)
        if L.peers is not None:
            L.peers.watch(crossing_topics(g, machine))
        code = wait_for_game(L, hooks, referee, ready_timeout)
        if code is None and not side.wait_ready(L.bus, L.deadline, L.stop):
            code = EXIT_NOT_READY  # (the line on stderr is said)
        if code is not None:
            return code, run_dir
        if run_mode:  # from now on pids.json is kept current (fault-injection tests)
            L.write_pids = True
            L.save_pids()
        if referee:
            result = hooks.referee(L)
        else:
            while not (L.stop.is_set() or L.ended.is_set() or L.sup.failed):
                L.poll()
                if L.stall is not None:  # this machine stood still: its robots stand for
                    end_after_stall(L)  # good, its nodes' state is stale -- the game ends
                    break
                gone = L.peers.lost_for(g.start_on) if L.peers is not None else 0.0
                if gone > ready_timeout:
                    L.reason = (f"lost {g.start_on}, the machine that runs the game, for "
                                f"{gone:.0f} s")
                    break
                time.sleep(0.1)
        if L.stall is None:  # after a stall the nodes may not hear the end: stopped now
            L.sup.wait_exit(hooks.finish_nodes(L))
    finally:
        hooks.stop(L)
        side.stop()  # after the nodes: the recording has their last messages
        if L.peers is not None:
            L.peers.settle(final=True)
        if not referee and L.started.is_set() and L.bus is not None:
            send_share(L)
        if result is not None:
            hooks.collect(L)
            missing = L.wait_remote(15.0) if not run_mode else []
        if L.bus is not None:
            from .runtime import write_stats
            if run_mode:
                write_stats(run_dir, "launcher", {"messages": L.bus.stats_dict()})
            L.bus.close()
        if router is not None:
            if node is not None:  # --node: the machine's other launches may still need it
                linger_router(router, g.game, machine, 3.0 if L.stop.is_set() else 20.0)
            router.close()
        restore_signals()
    with realtime.background():  # the report and the figures: 3-4 s of CPU, off the chain
        code = hooks.report(L, result) if result is not None else EXIT_OK
    interrupted = L.stop.is_set() or L.estopped
    if L.estopped:
        code = EXIT_INTERRUPTED
    elif L.sup.failed:
        L.reason = L.reason or L.sup.reason()
        code = EXIT_SERVICE_FAILED
    elif L.reason:  # the referee ended the game early for a reason (a silent plant, ...)
        code = EXIT_SERVICE_FAILED
    elif interrupted:
        code = EXIT_INTERRUPTED
    if result is not None:
        finish_report(run_dir, code, interrupted, L.reason,
                      None if run_mode else machines_part(L, missing), g)
    if L.reason:
        print(f"swerve: error: {L.reason}", file=sys.stderr)
    if not run_mode:
        print_share(L)
        if result is not None and (line := outcome_line(run_dir, g.scenario)):
            print(line, flush=True)
    return code, run_dir


def _listening(endpoint: str) -> bool:
    """Whether something accepts TCP connections at a `tcp/host:port` endpoint."""
    import socket
    proto, _, rest = endpoint.partition("/")
    host, _, port = rest.split("#", 1)[0].rpartition(":")
    if proto not in ("tcp", "tls") or not port.isdigit():
        return False
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=0.5):
            return True
    except OSError:
        return False


SAY_EVERY_S = 5.0  # how often a waiting machine says whom it waits for
PEERS_LINGER_S = 3.0  # a refusing machine stays visible this long (its peer's surveys)


def wait_for_game(L: Launch, hooks: Hooks, referee: bool, ready_timeout: float) -> int | None:
    """Until the game can start (the referee: every node alive, every peer machine checked
    for its graph and version) or has started (the others: a start event). None to go on,
    else the exit code (after one line on stderr)."""
    g = L.graph
    machine_of = {alive_name(n): n.machine for n in g.nodes}
    machine_of.update({f"launch-{m}": m for m in g.machines})
    t0 = time.monotonic()
    next_say = t0 + SAY_EVERY_S
    while True:
        L.poll()
        if L.sup.failed:
            print(f"swerve: error: {L.sup.reason()}", file=sys.stderr)
            return EXIT_SERVICE_FAILED
        if L.stop.is_set():
            return EXIT_INTERRUPTED
        if L.peers is not None and (line := L.peers.survey()):
            print(f"swerve: error: {line}", file=sys.stderr)
            L.stop.wait(PEERS_LINGER_S)  # still answering, so the peer refuses too
            return EXIT_MISMATCH
        if referee:
            missing = hooks.ready(L)
            if L.peers is not None:
                missing += [f"launch-{m}" for m in L.others() if m not in L.peers.verified()]
            if not missing:
                return None
        else:
            if L.started.is_set():
                return None
            alive = set(L.bus.alive_scoped(0.5))
            missing = sorted({alive_name(n) for n in g.nodes} - alive)
            if g.start_on not in L.peers.verified():
                missing.insert(0, f"launch-{g.start_on}")
            if not missing:
                missing = [f"{g.start_on} to start the game"]
        now = time.monotonic()
        if now > L.deadline:
            print(f"swerve: error: {L.machine}: gave up after {now - t0:.0f} s "
                  f"(--ready-timeout {ready_timeout:g}) waiting for {whom(missing, machine_of)}",
                  file=sys.stderr)
            return EXIT_NOT_READY
        if now >= next_say:
            next_say = now + SAY_EVERY_S
            print(f"{L.machine}: waiting for {whom(missing, machine_of)} "
                  f"({now - t0:.0f} s of {ready_timeout:g})", flush=True)
        time.sleep(0.2)


STALL_END_REPEAT_S = (0.0, 0.5, 1.0, 2.0, 3.0)  # Zenoh reconnects ~1 s after a resume


def end_after_stall(L: Launch) -> None:
    """A launch that does not referee stood still mid-game (services/hooks.Launch.poll): it
    asks the referee to end the game with its reason -- repeated while its links to the
    other machines come back (what is sent before they do is lost)."""
    t0 = time.monotonic()
    for at in STALL_END_REPEAT_S:
        time.sleep(max(0.0, t0 + at - time.monotonic()))
        L.end_event({"by": f"launch-{L.machine}", "reason": L.reason})


def whom(missing: list[str], machine_of: dict) -> str:
    """"sim-host (launcher, plant, pursuer); update-host (control-update)" -- the missing
    launchers ("launch-<machine>") and nodes by machine, other items as they are."""
    by: dict[str, list[str]] = {}
    rest = []
    for x in missing:
        if x in machine_of:
            by.setdefault(machine_of[x], []).append("launcher" if x.startswith("launch-")
                                                    else x)
        else:
            rest.append(x)
    return "; ".join([f"{m} ({', '.join(v)})" for m, v in sorted(by.items())] + rest)


def send_share(L: Launch) -> None:
    """A machine that does not referee sends, as the game ends, its nodes' final stats and
    its share (restarts, failures, outages seen from here) to the starting machine."""
    for n in L.local:
        st = read_stats(L.run_dir, n.name)
        if st:
            L.bus.publish_stats(n.name, st)
    share = {"machine": L.machine, "nodes": [n.name for n in L.local],
             "restarts": {p.name: p.restarts for p in L.sup.procs},
             "failed": list(L.sup.failed), "reason": L.reason or L.sup.reason(),
             **(L.peers.summary() if L.peers is not None else {})}
    # one share per launch: a machine run as `--node` launches sends one per node
    L.bus.publish_stats(f"launch-{L.machine}" + (f":{L.only}" if L.only else ""), share)


def machines_part(L: Launch, missing: list[str]) -> dict:
    """What the starting machine adds to report.json of a launch over several machines:
    every machine's graph hash and version, the clock offsets, the outages (with the
    messages lost on both sides), the latencies corrected for the clock offsets, the
    restarts of remote nodes, and whose final stats never came."""
    me = L.peers.summary()
    shares: dict[str, dict] = {m: {} for m in L.others()}
    for name, sh in L.remote.items():  # "launch-<m>" or, per --node launch, "launch-<m>:<node>"
        if name.startswith("launch-") and sh.get("machine") in shares:
            mine = shares[sh["machine"]]
            for k, v in sh.items():
                if isinstance(v, dict) and isinstance(mine.get(k), dict):
                    mine[k] = {**mine[k], **v}
                elif isinstance(v, list) and isinstance(mine.get(k), list):
                    mine[k] = mine[k] + v
                else:
                    mine.setdefault(k, v)
    offsets = {m: (c["offset_ms"] / 1e3 if c["offset_ms"] is not None else None)
               for m, c in me["clock"].items()}
    part = {
        "machines": {L.machine: {"graph_hash": me["graph_hash"], "version": me["version"],
                                 "start_on": True},
                     **{m: {"graph_hash": s.get("graph_hash"), "version": s.get("version"),
                            "restarts": s.get("restarts"), "failed": s.get("failed"),
                            "reason": s.get("reason")} for m, s in shares.items()}},
        "clock_offset_ms": {m: c for m, c in me["clock"].items()},
        "outages": merge_outages(me["outages"],
                                 {m: s.get("outages", []) for m, s in shares.items()}),
        "missing_stats": missing,
    }
    return part


def print_share(L: Launch) -> None:
    """Every machine's summary of its own nodes, one line each."""
    for n in L.local:
        st = read_stats(L.run_dir, n.name)
        msgs = st.get("messages", {})
        sent = sum(v.get("sent", 0) for v in msgs.values())
        got = sum(v.get("received", 0) for v in msgs.values())
        lost = sum(v.get("dropped", 0) for v in msgs.values())
        proc = L.procs.get(n.name)
        print(f"{L.machine}: {n.name}: " + (
            f"sent {sent}, received {got}, lost {lost}, restarts "
            f"{proc.restarts if proc else 0}" if st else "no stats (it did not finish)")
              + (" FAILED" if n.name in L.sup.failed else ""), flush=True)
    if L.peers is not None:
        for o in L.peers.outages:
            end = "not back" if o.end_s is None else f"back at {o.end_s:.1f} s"
            print(f"{L.machine}: link to {o.machine} lost at {o.start_s:.1f} s, {end}; "
                  f"lost {o.lost or 'no messages'}", flush=True)


def outcome_line(run_dir: Path, scenario: str) -> str | None:
    """The line `swerve run` and the starting machine's `swerve launch` print at the end."""
    try:
        rep = json.loads((run_dir / "report.json").read_text())
    except (OSError, ValueError):
        return None
    if scenario == "left-turn":
        sep = rep["min_separation_m"]
        return (f"outcome={rep['outcome']} min_separation_m="
                f"{'-' if sep is None else f'{sep:.3f}'} maneuver_time_s="
                f"{rep['maneuver_time_s']} report={run_dir / 'report.json'}")
    return (f"captured={rep['captured']} capture_time_s={rep['capture_time_s']} "
            f"report={run_dir / 'report.json'}")


def on_estop(L: Launch, ev: M.GameEvent) -> None:
    """The operator's e-stop: every robot this machine drives stopped at its port now (and
    again over 0.5 s), the game ended with the reason (by the starting machine)."""
    if ev.kind != "end" or L.estopped:
        return
    L.estopped = True
    L.reason = f"estop: {ev.detail.get('reason', 'operator')}"
    stop_robots_now([(lambda p=p: p.on_loss(p)) for p in L.procs.values() if p.on_loss])
    if L.machine == L.graph.start_on:
        L.end_event({"by": "estop", "reason": L.reason})


def finish_report(run_dir: Path, code: int, interrupted: bool, reason: str | None,
                  machines: dict | None = None, g: Graph | None = None) -> None:
    """Every report says how its run ended: the exit code, whether SIGINT/SIGTERM cut it
    short, and why it ended early (issue 17 items 2 and 7); a launch over several machines
    adds `machines_part`'s keys and `latency_corrected_ms`."""
    path = run_dir / "report.json"
    try:
        rep = json.loads(path.read_text())
    except (OSError, ValueError):
        return
    rep.update(exit_code=code, interrupted=interrupted, reason=reason)
    if machines is not None:
        rep.update(machines)
        offsets = {m: (c["offset_ms"] / 1e3 if c.get("offset_ms") is not None else None)
                   for m, c in machines["clock_offset_ms"].items()}
        if isinstance(rep.get("latency_ms"), dict):
            rep["latency_corrected_ms"] = correct_latencies(rep["latency_ms"], g, offsets)
    from .report_json import write
    write(path, rep)  # rounded to what the numbers resolve (services/report_json)


def run(g: Graph, out: str | Path | None = None, headless: bool = False,
        ready_timeout: float = 300.0, secure: str | Path | None = None,
        sidecars: Sidecars | None = None, figures: bool = True) -> tuple[int, Path]:
    """`swerve run`: every node of `g` on this machine, on a free loopback port (tls/ with
    `secure`), under a fresh game id (concurrent runs never collide)."""
    g = on_this_machine(g, free_port(), proto="tls" if secure is not None else "tcp")
    return launch(g, g.start_on, out, headless, ready_timeout, run_mode=True, secure=secure,
                  sidecars=sidecars, figures=figures)
