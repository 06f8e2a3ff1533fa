"""Real-time scheduling of a machine's game (Linux SCHED_RR).

The launcher puts its own main thread on SCHED_RR before it opens the router and starts the
services: the router's threads, every service process and their threads inherit the policy,
so the tick's chain (measurement -> estimate -> partition -> u) no longer queues behind
ordinary work on a 2-core machine. Work that is not on that chain steps down to the normal
scheduler while it runs (`background`: the control update's work ahead, the launcher's report
and figures): a real-time thread is not preempted by one of equal priority for its time slice
(100 ms here; SCHED_FIFO: not at all), so a 5-60 ms update ahead would hold a core the chain
needs (measured, everything on SCHED_FIFO: e2e p99 18-24 ms in 2 of 5 default runs; with the
work ahead stepped down 5.4-7.3 ms). SCHED_RR rather than SCHED_FIFO: equal priorities share a
core in 100 ms slices, FIFO never. Neither is on in deploy/two-computer.toml: after a cut link
(tests/test_netns.py) the pursuer sent no u for 0.3 s at a time at the reconnection -- u stale
3-9 ticks in 5 of 5 runs with FIFO on both machines, 1-4 in 4 runs with RR, 1 in 5 runs on the
normal scheduler; not traced further.

The sidecars (recorder, live view) start after `enter` and stay at its priority: a recording
that falls behind the game loses messages. The launcher's thread is not put back when launch()
returns: the process ends there (no caller runs a launch in-process past its checks).

It needs CAP_SYS_NICE or an RLIMIT_RTPRIO (root has both): without them the game runs on the
normal scheduler, says so in one warning and in every node's stats (`sched`).
"""

from __future__ import annotations

import logging
import os
from contextlib import contextmanager
from typing import Iterator

log = logging.getLogger("swerve.realtime")


def enter(priority: int) -> str:
    """SCHED_RR at `priority` (1-99) for the calling thread and what it starts from now on;
    0 leaves the scheduler as it is. Returns policy()."""
    if priority:
        try:
            os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(priority))
        except PermissionError as exc:
            log.warning("the game runs on the normal scheduler: SCHED_RR %d refused (%s; "
                        "it needs CAP_SYS_NICE or ulimit -r)", priority, exc.strerror)
    return policy()


def policy() -> str:
    """The calling thread's policy: "rr <priority>", "fifo <priority>" or "other"."""
    pol = os.sched_getscheduler(0)
    if pol in (os.SCHED_FIFO, os.SCHED_RR):
        return f"{'fifo' if pol == os.SCHED_FIFO else 'rr'} {os.sched_getparam(0).sched_priority}"
    return "other"


@contextmanager
def background() -> Iterator[None]:
    """The calling thread on the normal scheduler for the block (then back to its policy)."""
    pol, prm = os.sched_getscheduler(0), os.sched_getparam(0)
    if pol == os.SCHED_OTHER:
        yield
        return
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    try:
        yield
    finally:
        os.sched_setscheduler(0, pol, prm)
