import os
import socket
import sys
import threading
import time
import traceback

import pytest

from swerve.common.pursuit.game import Game
from swerve.common.grid import Controls, Grid


@pytest.fixture(scope="session")
def game() -> Game:
    return Game(vp=2.0, ve=1.0, r=1.0, l=0.75)


@pytest.fixture(scope="session")
def controls() -> Controls:
    return Controls()


@pytest.fixture(scope="session")
def grid51() -> Grid:
    return Grid(51, 10.0)


@pytest.hookimpl(optionalhook=True)  # a hook of pytest-xdist: `-p no:xdist` still runs
def pytest_xdist_auto_num_workers(config):
    """`-n auto` (pyproject addopts) gives a run that leaves the live multi-process tests out (a
    `-m` expression with `not e2e` -- the fast tier -- or `not realtime` -- make test's first
    phase) two pytest-xdist workers, and every other run (make test's second phase `-m
    realtime`, a single file) one process: a live game beside a CPU-bound worker lost recorded
    messages (test_recording_run: 121 of 128 u next to a grid-201 solve at load 6, passed
    alone at the same load). PYTEST_XDIST_AUTO_NUM_WORKERS still decides where it is set."""
    if os.environ.get("PYTEST_XDIST_AUTO_NUM_WORKERS"):
        return None
    expr = config.getoption("markexpr") or ""
    return min(2, os.cpu_count() or 1) if "not e2e" in expr or "not realtime" in expr else 0


@pytest.hookimpl(trylast=True)  # after pytest-rerunfailures' own configure made its db
def pytest_configure(config):
    """Under pytest-xdist, pytest-rerunfailures asks the controller over a TCP socket before each
    test (a `get`, answered) and tells it after (a `set`, not answered): the next test's `get`
    then waits in Nagle's algorithm for the delayed ACK of that `set`, 40 ms on Linux -- ~45 ms
    of every fast-tier test (test_messages' 299 tests: 17.6 s on two workers, 2.3 s in one
    process). TCP_NODELAY sends each request at once."""
    sock = getattr(getattr(config, "failures_db", None), "sock", None)
    if hasattr(config, "workerinput") and isinstance(sock, socket.socket):
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)


@pytest.hookimpl(tryfirst=True)  # before -m deselects
def pytest_collection_modifyitems(config, items):
    """`slow` (and `batch`) implies `e2e`: the fast tier is `pytest -m "not e2e"` (unit tests,
    under a minute on this 2-core machine); the long tier (`make test`: everything) holds the
    multi-process tests and the long numerical checks (grid-201 Isaacs solves: minutes).
    `realtime` = `e2e` and neither `slow` nor `batch`: the live multi-process games, which
    `make test` runs in its second phase alone, in one process (Makefile); everything else
    (`-m "not realtime"`) runs first on two workers."""
    for item in items:
        long = any(item.get_closest_marker(m) is not None for m in ("slow", "batch"))
        if long:
            item.add_marker(pytest.mark.e2e)
        realtime = not long and item.get_closest_marker("e2e") is not None
        if realtime:
            item.add_marker(pytest.mark.realtime)
        # pytest-xdist (--dist loadgroup): were they distributed, the realtime tests would run
        # one at a time on one worker (two live games side by side on 2 cores dropped 3 of 80
        # u messages in test_recording_run); every other file goes whole to a worker, so its
        # module fixtures run once.
        item.add_marker(pytest.mark.xdist_group("realtime" if realtime else item.path.name))


# How long the session's end waits for threads a test left running (below).
LEFT_THREADS_WAIT_S = 15.0


def pytest_sessionfinish(session, exitstatus):
    session.config._swerve_exitstatus = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """A test that leaves a non-daemon thread running would keep the interpreter from exiting
    after the summary (Python joins such threads before it exits): `make test` -- and CI --
    would hang with every test passed. Wait for them LEFT_THREADS_WAIT_S, then name each one
    left, with its stack, on stderr, and exit with the session's status (a leak is reported,
    never a hang)."""
    if hasattr(config, "workerinput"):  # an xdist worker: its controller reports
        return
    deadline = time.monotonic() + LEFT_THREADS_WAIT_S
    left = [t for t in threading.enumerate()
            if t is not threading.main_thread() and not t.daemon and t.is_alive()]
    for t in left:
        t.join(max(0.0, deadline - time.monotonic()))
    left = [t for t in left if t.is_alive()]
    if not left:
        return
    frames = sys._current_frames()
    err = sys.__stderr__
    err.write(f"tests/conftest: {len(left)} non-daemon thread(s) still running "
              f"{LEFT_THREADS_WAIT_S:.0f} s after the session; exiting without them:\n")
    for t in left:
        stack = "".join(traceback.format_stack(frames[t.ident])) if t.ident in frames else ""
        err.write(f"--- thread {t.name!r} (target {getattr(t, '_target', None)!r})\n{stack}")
    err.flush()
    sys.stdout.flush()
    os._exit(getattr(config, "_swerve_exitstatus", 1))
