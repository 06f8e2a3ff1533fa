"""`swerve report FILE.mcap --out DIR` (issue 15 item 4): the live report's timing tables
recomputed from a recording, and a timing picture.

DIR/report.json has the live report's keys (services/pursuit/report.build_report) for what a
recording holds, each computed as the live one is and summarised by the same code
(runtime.summary):
- latency_ms: per topic, receipt - the message's own monotonic stamp, as the bus measures it
  at every subscriber (services/bus); the receiver here is the recorder, so the keys are
  `<topic>@recorder` (the live ones are `<topic>@<service>`: the same path through the same
  router, another subscriber);
- e2e_estimate_to_partition_ms: receipt of each partition - the stamp of the measurement its
  estimate came from (PartitionMsg.est_meas_t_mono), the pursuer's figure;
- update_ms: the control update's compute_ms of every partition (its own measurement);
- tick_jitter_ms / deadline_misses: the plant's pacer re-run on the truth stamps (the plant
  publishes the truth as it wakes at a tick: services/pursuit/plant), deadlines t0 + k dT from
  its first truth, misses as runtime.Pacer counts them; a restarted plant (its sequence starts
  again) starts a new pacer;
- captured / capture_time_s from the capture event; messages: per topic the recorder's
  count, sequence gaps (`dropped`) and rejections.
DIR/timing.png: per-topic latency over the game, and the estimate -> partition timeline.
"""

from __future__ import annotations

from pathlib import Path

from ..common.versions import ACCEPT, VersionGate, unpack
from .recording import Recording
from .report_json import write
from .runtime import summary


def _pace(t0: float, stamps: list[float], period: float) -> tuple[list[float], int]:
    """runtime.Pacer.wait's rule on wake-up times `stamps[1:]`, deadlines t0 + k period."""
    k, misses, out = 0, 0, []
    for now in stamps[1:]:
        k += 1
        deadline = t0 + k * period
        if now > deadline + period:
            behind = int((now - deadline) / period)
            misses += behind
            k += behind
            deadline = t0 + k * period
        out.append((now - deadline) * 1e3)
    return out, misses


def pacer_jitter(stamps: list[float], period: float) -> tuple[list[float], int]:
    """(jitter ms per tick, misses) of ticks stamped at `stamps` (s, monotonic; the first is
    the pacer's start tick). The pacer's t0 is not on the wire: the first stamp is a little
    late (that first publish also declares the publisher), so the deadline grid is placed
    where the most punctual tick has jitter 0 (the live pacer spins the last 2 ms: its best
    ticks are within microseconds of their deadlines)."""
    if len(stamps) < 2:
        return [], 0
    first, _ = _pace(stamps[0], stamps, period)
    return _pace(stamps[0] + min(first) * 1e-3, stamps, period)


def _runs(msgs: list) -> list[list]:
    """Split a stream where its sequence number starts again (a restarted publisher)."""
    out: list[list] = []
    last = None
    for m in msgs:
        seq = m.obj["hdr"]["seq"]
        if last is None or seq <= last:
            out.append([])
        out[-1].append(m)
        last = seq
    return out


def offline_report(rec: Recording) -> dict:
    """The report of a recording (see the module doc); keys as the live report.json's."""
    shift = rec.shift_ns
    by_topic: dict[str, list] = {}
    for m in rec.messages:
        by_topic.setdefault(m.topic, []).append(m)
    latency: dict[str, dict] = {}
    messages: dict[str, dict] = {}
    rejected = {t: c.get("rejected", 0)
                for t, c in (rec.stats or {}).get("messages", {}).items()}
    for topic, msgs in sorted(by_topic.items()):
        latency[f"{topic}@recorder"] = summary(
            [(m.rx_mono(shift) - m.obj["hdr"]["t_mono"]) * 1e3 for m in msgs])
        dropped, last = 0, {}
        for m in msgs:
            s, q = m.obj["hdr"]["sender"], m.obj["hdr"]["seq"]
            if s in last and q > last[s] + 1:
                dropped += q - last[s] - 1
            last[s] = max(q, last.get(s, 0))
        messages[topic] = {"received": len(msgs), "dropped": dropped,
                           "rejected": rejected.get(topic, 0)}
    params: dict = {}
    captured, capture_t, end_ns = False, None, None
    for m in by_topic.get("event", []):
        d = m.obj.get("detail", {})
        if m.obj.get("kind") == "start" and not params and isinstance(d.get("params"), dict):
            params = d["params"]
        if m.obj.get("kind") == "capture":
            captured, capture_t = True, d.get("t")
        if m.obj.get("kind") == "end" and end_ns is None:
            end_ns = m.log_ns
    parts = by_topic.get("partition", [])
    # the pursuer's figure: partitions it takes (common/versions.VersionGate, as it does)
    # while the game runs (it stops at the end event; an update still under way then
    # arrives after it)
    gate, e2e = VersionGate(), []
    for m in parts:
        if end_ns is not None and m.log_ns > end_ns:
            continue
        if gate.offer(m.obj["hdr"]["sender"], *unpack(m.obj["version"])) == ACCEPT:
            e2e.append((m.rx_mono(shift) - m.obj["est_meas_t_mono"]) * 1e3)
    jitter: list[float] = []
    misses = 0
    dT = params.get("dT")
    if dT:
        for run in _runs(by_topic.get("truth", [])):
            j, k = pacer_jitter([m.obj["hdr"]["t_mono"] for m in run], float(dT))
            jitter += j
            misses += k
    return {
        "captured": captured,
        "capture_time_s": capture_t,
        "update_ms": summary([m.obj["compute_ms"] for m in parts]),
        "latency_ms": latency,
        "e2e_estimate_to_partition_ms": summary(e2e),
        "tick_jitter_ms": summary(jitter),
        "deadline_misses": misses if dT else None,
        "messages": messages,
        "params": params,
        "source": {"game": rec.game, "complete": rec.complete,
                   "messages": len(rec.messages), "receiver": "recorder"},
    }


def draw_timing(rec: Recording, out: Path) -> None:
    """Per-topic latency over game time (top); the estimate -> partition timeline (bottom):
    v_hat of each estimate, each partition at its arrival with the v_hat it was computed for,
    joined to the measurement it came from (its e2e latency)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shift = rec.shift_ns
    if not rec.messages:
        return
    t0 = min(m.rx_mono(shift) for m in rec.messages)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    by_topic: dict[str, list] = {}
    for m in rec.messages:
        by_topic.setdefault(m.topic, []).append(m)
    for topic, msgs in sorted(by_topic.items()):
        if topic.endswith(("event", "estop")):
            continue
        x = [m.rx_mono(shift) - t0 for m in msgs]
        y = [max(1e-3, (m.rx_mono(shift) - m.obj["hdr"]["t_mono"]) * 1e3) for m in msgs]
        ax1.plot(x, y, ".", ms=3, label=topic)
    ax1.set_yscale("log")
    ax1.set_ylabel("latency at the recorder (ms)")
    ax1.set_title("per-topic latency (receipt - the message's stamp)")
    ax1.legend(loc="upper right", fontsize=7, ncol=4)
    ax1.grid(True, which="both", alpha=0.3)
    est = by_topic.get("estimate", [])
    if est:
        ax2.plot([m.rx_mono(shift) - t0 for m in est], [m.obj["ve_hat"] for m in est], "-",
                 color="tab:blue", lw=1, label="estimate v_hat")
    parts = by_topic.get("partition", [])
    for m in parts:
        ta, tm = m.rx_mono(shift) - t0, m.obj["est_meas_t_mono"] - t0
        ax2.plot([tm, ta], [m.obj["ve_hat"]] * 2, "-", color="tab:orange", lw=0.8, alpha=0.6)
    if parts:
        ax2.plot([m.rx_mono(shift) - t0 for m in parts], [m.obj["ve_hat"] for m in parts], "|",
                 color="tab:orange", ms=8, label="partition arrives (line: from its measurement)")
    ax2.set_xlabel("time since the first recorded message (s)")
    ax2.set_ylabel("v_hat (game units)")
    ax2.set_title("estimate -> partition")
    ax2.legend(loc="lower right", fontsize=8)
    ax2.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def write_report(rec: Recording, out_dir: Path) -> dict:
    out_dir.mkdir(parents=True, exist_ok=True)
    rep = offline_report(rec)
    write(out_dir / "report.json", rep)  # rounded as the live report.json is
    draw_timing(rec, out_dir / "timing.png")
    return rep
