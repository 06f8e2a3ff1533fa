"""Fail-safe pieces every launch shares (issue 17): a service dies with its launcher, a
frozen child is seen, a restarted service knows its incarnation and keeps counting where its
predecessor stopped, the output folder of a run is fresh.

- die_with_parent(): in a service process -- the kernel sends SIGTERM when the launcher dies
  (prctl PR_SET_PDEATHSIG), and a thread watching the parent pid ends the process if it has
  not stopped itself 1.5 s later (a SIGKILLed launcher leaves no orphans).
- proc_state(pid): the child's scheduler state ('R', 'S', 'T' stopped, 'Z' zombie, ...).
- incarnation(): which start of this node this process is (1 = first), from the supervisor.
- accumulate(prior, now): a restarted service's stats = its predecessors' counts + its own.
- fresh_out(path) / new_run_dir(base, stem): --out must be new or empty and writable.
- RouterWatch(session): a client session's view of its router (the launcher's, in-process):
  gone when the link's lease expires without a keep-alive (a frozen or dead launcher), back
  when Zenoh has reconnected; the outages go into the node's stats (`router_outages`).
- stalled(gap_s): a launcher whose own loop stood still longer than the lease (SIGSTOP,
  Ctrl-Z, starved): every node's link to its router expired meanwhile.
"""

from __future__ import annotations

import ctypes
import os
import signal
import threading
import time
from pathlib import Path

from ..common.errors import SwerveError

ENV_PARENT = "SWERVE_PARENT_PID"
ENV_INCARNATION = "SWERVE_INCARNATION"
PR_SET_PDEATHSIG = 1
ORPHAN_GRACE_S = 1.5  # a clean stop (stats written) first, then the hard exit
# every Zenoh session's link lease (services/bus.make_config): a link without a keep-alive
# for this long is closed -- how a node notices that its router froze or died
LEASE_MS = 1000
ROUTER_POLL_S = 0.1  # how often a node looks at its link to the router


class OutDirError(SwerveError, ValueError):
    """An --out that would mix a new run's files with old ones, or cannot be written."""


def child_env(parent_pid: int, incarnation: int) -> dict:
    """What the supervisor puts into a child's environment."""
    return {**os.environ, ENV_PARENT: str(parent_pid), ENV_INCARNATION: str(incarnation)}


def incarnation() -> int:
    try:
        return max(1, int(os.environ.get(ENV_INCARNATION, "1")))
    except ValueError:
        return 1


def die_with_parent(stop: threading.Event, grace_s: float = ORPHAN_GRACE_S,
                    period_s: float = 0.1) -> bool:
    """Make this process end when the process that started it (the launcher) dies, however
    it dies. SIGTERM from the kernel sets `stop` through the service's own handler (the clean
    path) and arms a timer whose SIGALRM ends the process `grace_s` later if it is still
    there; a thread watching the parent pid does both too (no SIGTERM, or no prctl). Returns False when
    there is no supervising parent to watch (a service started by hand)."""
    want = os.environ.get(ENV_PARENT)
    if not want:
        return False
    try:
        parent = int(want)
    except ValueError:
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    except (OSError, AttributeError):
        pass  # not Linux: the watcher below still does it, within period_s
    if os.getppid() != parent:  # died before prctl took effect
        stop.set()

    def arm() -> None:
        # the hard exit is the kernel's: SIGALRM's default action ends the process even
        # while a thread holds the GIL (closing a Zenoh session whose router died can)
        if signal.getitimer(signal.ITIMER_REAL)[0] == 0.0:
            signal.setitimer(signal.ITIMER_REAL, grace_s)

    previous = signal.getsignal(signal.SIGTERM)

    def on_term(sig, frame) -> None:  # the kernel's PDEATHSIG: arm first, then the clean stop
        if os.getppid() != parent:
            arm()
        if callable(previous):
            previous(sig, frame)
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, on_term)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(period_s)
        arm()  # (if the SIGTERM handler has not: a launcher that died before prctl)
        stop.set()
    threading.Thread(target=watch, name="parent-watch", daemon=True).start()
    return True


def proc_state(pid: int) -> str | None:
    """The process's state letter from /proc (None if it is gone)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return None


def _is_summary(d: dict) -> bool:
    return set(d) == {"p50", "p99", "max", "n"}


# integers that are states, not counts: the latest incarnation's value stands
NOT_COUNTS = frozenset({"final_mode", "final_wheels_mm_s", "incarnation", "version", "grid",
                        "epoch", "seed", "port"})


def accumulate(prior: dict, now: dict) -> dict:
    """A restarted service's stats: integer counts summed over its incarnations, summaries
    ({p50, p99, max, n}) merged (n summed, max of maxima, percentiles of the newest with
    data), everything else as the newest incarnation has it."""
    out: dict = {}
    for key, value in now.items():
        old = prior.get(key)
        if key in NOT_COUNTS or old is None:
            out[key] = value
        elif isinstance(value, dict) and isinstance(old, dict):
            if _is_summary(value) and _is_summary(old):
                if not old["n"]:
                    out[key] = value
                elif not value["n"]:
                    out[key] = old
                else:
                    out[key] = {"p50": value["p50"], "p99": value["p99"],
                                "max": max(value["max"], old["max"]),
                                "n": value["n"] + old["n"]}
            else:
                out[key] = accumulate(old, value)
        elif (isinstance(value, int) and not isinstance(value, bool) and isinstance(old, int)
              and not isinstance(old, bool)):
            out[key] = old + value
        else:
            out[key] = value
    for key, old in prior.items():  # what only a predecessor counted (a topic it alone used)
        if key not in out:
            out[key] = old
    return out


def fresh_out(path: Path, flag: str = "--out") -> Path:
    """Check, before any work, that `path` can hold a new run: a new folder (its nearest
    existing ancestor a writable folder) or an empty writable one. Creates nothing."""
    path = Path(path)
    if path.exists() or path.is_symlink():
        if not path.is_dir():
            raise OutDirError(f"{flag} {path} is not a folder")
        if any(path.iterdir()):
            raise OutDirError(f"{flag} {path} is not empty (a new or empty folder keeps old "
                              f"results out of the new run)")
        if not os.access(path, os.W_OK | os.X_OK) or not _writable(path):
            raise OutDirError(f"{flag} {path} is not writable")
        return path
    parent = path.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise OutDirError(f"{flag} {path}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK) or not _writable(parent):
        raise OutDirError(f"{flag} {path}: cannot create it under {parent} (not writable)")
    return path


def _writable(folder: Path) -> bool:
    """os.access says yes to root everywhere; /proc and read-only mounts still refuse."""
    try:
        st = os.statvfs(folder)
    except OSError:
        return False
    if st.f_flag & os.ST_RDONLY:
        return False
    return not str(folder.resolve()).startswith(("/proc/", "/sys/")) and \
        str(folder.resolve()) not in ("/proc", "/sys")


def new_run_dir(base: Path, stem: str) -> Path:
    """A folder under `base` named `stem` (a timestamp) that does not exist yet: -2, -3, ...
    when two runs start in the same second. Created (empty)."""
    base.mkdir(parents=True, exist_ok=True)
    for k in range(1, 1000):
        p = base / (stem if k == 1 else f"{stem}-{k}")
        try:
            p.mkdir()
            return p
        except FileExistsError:
            continue
    raise OutDirError(f"no free run folder under {base} for {stem}")


class RouterWatch:
    """Whether a client session still has its router, looked at every ROUTER_POLL_S (Zenoh's
    `session.info.routers_zid()`: empty once the link's lease expired, LEASE_MS after the
    router's last keep-alive; a frozen launcher sends none). `on_change(lost: bool)`
    callbacks run on the watch's thread; `outages` are [t_lost, t_back or None] wall times."""

    def __init__(self, session, name: str, period_s: float = ROUTER_POLL_S) -> None:
        self.session, self.name, self.period_s = session, name, period_s
        self.outages: list[list] = []
        self.lost_since: float | None = None  # monotonic, while the router is gone
        self._callbacks: list = []
        self._lock = threading.Lock()
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._run, name="router-watch", daemon=True)
        with _WATCHES_LOCK:
            _WATCHES.append(self)
        self._thread.start()

    def on_change(self, cb) -> None:
        """cb(lost: bool) on every change (called at once with True if it is gone now)."""
        with self._lock:
            self._callbacks.append(cb)
            gone = self.lost_since is not None
        if gone:
            cb(True)

    @property
    def lost(self) -> bool:
        return self.lost_since is not None

    def _has_router(self) -> bool:
        try:
            return any(True for _ in self.session.info.routers_zid())
        except Exception:  # a closed session: nothing to watch
            self._done.set()
            return True

    def _run(self) -> None:
        import logging
        log = logging.getLogger("swerve.failsafe")
        while not self._done.wait(self.period_s):
            has = self._has_router()
            if self._done.is_set():
                return
            with self._lock:
                change = (has and self.lost_since is not None) or \
                    (not has and self.lost_since is None)
                if not change:
                    continue
                if not has:
                    self.lost_since = time.monotonic()
                    self.outages.append([time.time(), None])
                else:
                    gone_s = time.monotonic() - self.lost_since
                    self.lost_since = None
                    self.outages[-1][1] = time.time()
                callbacks = list(self._callbacks)
            if not has:
                log.warning("%s: lost its router (the launcher's bus: frozen or gone; no "
                            "keep-alive for %d ms)", self.name, LEASE_MS)
            else:
                log.warning("%s: its router is back after %.1f s", self.name, gone_s)
            for cb in callbacks:
                try:
                    cb(not has)
                except Exception:
                    log.exception("%s: router-change handler failed", self.name)

    def close(self) -> None:
        self._done.set()
        with _WATCHES_LOCK:
            if self in _WATCHES:
                _WATCHES.remove(self)
            _CLOSED.extend(self.outages)


_WATCHES: list[RouterWatch] = []
_CLOSED: list[list] = []  # outages of watches closed already (a stats write after bus.close)
_WATCHES_LOCK = threading.Lock()


def router_outages() -> list[dict] | None:
    """Every router outage this process's sessions saw ({lost_wall, back_wall, duration_s},
    back None while it lasts), None when no session of this process watches a router."""
    with _WATCHES_LOCK:
        if not _WATCHES and not _CLOSED:
            return None
        rows = sorted({(a, b) for w in _WATCHES for a, b in w.outages} |
                      {(a, b) for a, b in _CLOSED})
    return [{"lost_wall": a, "back_wall": b, "duration_s": None if b is None else b - a}
            for a, b in rows]


def stalled(gap_s: float) -> bool:
    """A loop that stood still this long outlived the lease of every link of its process's
    router: the nodes lost their bus meanwhile (services/hooks.Launch.poll)."""
    return gap_s > LEASE_MS / 1000.0
