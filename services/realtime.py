"""Real-time scheduling of a machine's game (Linux SCHED_FIFO).

The launcher puts its own main thread on SCHED_FIFO before it opens the router and starts the
services: the router's threads, every service process and their threads inherit the policy,
so the tick's chain (measurement -> estimate -> partition -> u) no longer queues behind
ordinary work on a 2-core machine. Work that is not on that chain steps down to the normal
scheduler while it runs (`background`: the control update's work ahead, the launcher's report
and figures): under SCHED_FIFO a thread of equal priority is not preempted, so a 5-60 ms
update ahead would hold a core the chain needs (measured: e2e p99 18-24 ms in 2 of 5 default
runs with everything FIFO, 5.4-7.3 ms with the work ahead stepped down).

Setting SCHED_FIFO needs CAP_SYS_NICE or an RLIMIT_RTPRIO (root has both): without them the game
runs on the normal scheduler, says so in one warning and in every node's stats (`sched`).
"""

from __future__ import annotations

import logging
import os
from contextlib import contextmanager
from typing import Iterator

log = logging.getLogger("swerve.realtime")


def enter(priority: int) -> str:
    """SCHED_FIFO at `priority` (1-99) for the calling thread and what it starts from now on;
    0 leaves the scheduler as it is. Returns policy()."""
    if priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except PermissionError as exc:
            log.warning("the game runs on the normal scheduler: SCHED_FIFO %d refused (%s; "
                        "it needs CAP_SYS_NICE or ulimit -r)", priority, exc.strerror)
    return policy()


def policy() -> str:
    """The calling thread's policy: "fifo <priority>" or "other"."""
    if os.sched_getscheduler(0) == os.SCHED_FIFO:
        return f"fifo {os.sched_getparam(0).sched_priority}"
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
