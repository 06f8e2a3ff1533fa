"""Two hosts in one test (issue 14 item 1): sim-host and update-host of deploy/two-computer.toml
each in its own network namespace (sim/netns), joined by a veth pair or, for delay and loss,
by netem where the kernel has it and else by sim/netns's user-space relay over TUN devices;
each machine's `swerve launch` runs inside its namespace (`ip netns exec`).

The three games run at the same time (their namespaces have unique names, so they never
meet), to keep the module near one game's wall time:
  cut     a veth pair; update-host's monotonic clock 5 s ahead (a time namespace: real machines
          do not share a clock) and the evader on update-host too (its d crosses the link);
          the link cut for 3 s mid-game (`ip link set ... down`)
  delay   20 ms +- 5 ms each way
  loss    5 % of the packets each way
The routers' link lease is 1 s (services/bus.session_config's lease_ms, the default of every
session), so the cut is noticed within about a second."""

from __future__ import annotations

import threading

import pytest

from swerve.sim.netns import NetnsPair, netem_available, unavailable
from netns_game import play, write_graph

WHY = unavailable()
pytestmark = [pytest.mark.e2e,
              pytest.mark.skipif(WHY is not None, reason=f"no network namespaces: {WHY}")]

CLOCK_OFFSET_S = 5
CASES = {  # link, its arguments, the game's start, the cut
    "cut": ("veth", {}, (6.0, 6.0), 2.0),
    "delay": (None, {"delay_ms": 20.0, "jitter_ms": 5.0}, (-5.0, 5.0), None),
    "loss": (None, {"loss": 0.05}, (-5.0, 5.0), None),
}


@pytest.fixture(scope="module")
def games(tmp_path_factory):
    """Every case's Result, the games played side by side; the namespaces go in any case."""
    shaped = "netem" if netem_available() else "relay"
    results, errors = {}, {}

    def one(name: str) -> None:
        kind, link, x0, cut = CASES[name]
        out = tmp_path_factory.mktemp(f"netns-{name}")
        try:
            with NetnsPair(kind or shaped, seed=7, **link) as pair:
                graph = write_graph(out / "graph.toml", pair.addr_a, pair.addr_b, x0=x0,
                                    time_limit=60.0,
                                    evader_on="update-host" if name == "cut" else "sim-host")
                results[name] = play(pair, graph, out, ready_timeout=120.0, timeout=240.0,
                                     clock_offset_s=CLOCK_OFFSET_S if name == "cut" else 0,
                                     cut_at=cut)
                results[name].link = pair.kind
        except Exception as exc:  # reported by the test of that case
            errors[name] = exc

    threads = [threading.Thread(target=one, args=(n,)) for n in CASES]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return results, errors


def result(games, name):
    results, errors = games
    if name in errors:
        raise errors[name]
    r = results[name]
    assert r.rc == {"sim-host": 0, "update-host": 0}, (r.err, r.out)
    assert r.report is not None and r.report["captured"] is True, r.out["sim-host"][-2000:]
    assert r.out["sim-host"].strip().splitlines()[-1].startswith("captured=True")
    return r


def test_two_namespaces_capture_through_a_cut_link_and_report_the_outage(games):
    """The link down for 3 s mid-game: the routers notice (lease 1 s), the pursuer plays on
    its last partition and counts the stale time, the routers reconnect, the game captures,
    report.json has the outage with the messages lost per topic, both exit 0."""
    r = result(games, "cut")
    rep = r.report
    assert r.cut_at is not None, "the game ended before the cut"
    (o,) = rep["outages"]
    assert o["machine"] == "update-host" and o["end_s"] is not None, rep["outages"]
    assert 1.5 < o["duration_s"] < 9.0, o  # 3 s cut, seen from lease expiry to reconnection
    assert sum(o["lost"].values()) > 0 and o["lost"].get("estimate", 0) > 0, o
    stale = rep["partition_stale"]
    assert stale["ticks"] >= 10 and stale["max_age_s"] > 2.0, stale
    assert "link to sim-host lost at" in r.out["update-host"]
    assert r.out["sim-host"].count("sim-host: sees control-update") >= 2  # back after the cut
    assert rep["missing_stats"] == [] and rep["update_ms"]["n"] > 5
    # the plant holds the evader's last d through the cut and counts it stale by its own
    # clock (the evader's stamps are 5 s ahead: judged by them, d would never be stale)
    assert rep["stale_inputs"]["d"] >= 10 and rep["stale_inputs"]["u"] <= 5, rep["stale_inputs"]


def test_clock_offset_is_estimated_and_latencies_are_corrected(games):
    """update-host's clock runs 5 s ahead: the raw partition latency at the pursuer is about
    -5 s, the corrected one a few milliseconds."""
    rep = result(games, "cut").report
    off = rep["clock_offset_ms"]["update-host"]
    assert abs(off["offset_ms"] - CLOCK_OFFSET_S * 1e3) < max(20.0, off["rtt_ms"]), off
    err = off["rtt_ms"] / 2 + 0.5  # the offset is known to half the probe's round trip
    for key in ("partition@pursuer", "estimate@control-update", "d@plant", "truth@evader"):
        raw = rep["latency_ms"][key]["p50"]
        fixed = rep["latency_corrected_ms"][key]["p50"]
        sign = 1 if key in ("estimate@control-update", "truth@evader") else -1  # which clock
        assert sign * raw > 4000 and -err < fixed < 200, (key, raw, fixed)


def test_two_namespaces_capture_over_a_slow_link(games):
    """20 ms +- 5 ms each way: capture; the latencies that cross the link are at least the
    shortest delay (15 ms) and the clock probe's round trip at least two."""
    r = result(games, "delay")
    rep = r.report
    assert rep["clock_offset_ms"]["update-host"]["rtt_ms"] >= 30.0
    for key in ("partition@pursuer", "estimate@control-update"):
        assert rep["latency_corrected_ms"][key]["p50"] >= 15.0, (key, rep["latency_corrected_ms"])
    assert rep["latency_ms"]["u@plant"]["p50"] < 15.0  # on one machine: not delayed


def test_two_namespaces_capture_over_a_lossy_link(games):
    """5 % of the packets lost each way: TCP retransmits, the game captures."""
    rep = result(games, "loss").report
    assert rep["update_ms"]["n"] > 5
