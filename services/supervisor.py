"""Supervision of a launch's processes: one config file and one `swerve service` process per
node, restarted with back-off when it dies, stopped cleanly (SIGTERM, then SIGKILL); the stop
signals of the launcher itself; free loopback ports; the exit codes every launch shares."""

from __future__ import annotations

import json
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from ..common.errors import SwerveError
from .failsafe import child_env, proc_state

log = logging.getLogger("swerve.supervisor")
TAIL_LINES = 3  # of a dead service's output, printed with its restart or failure

# the exit codes of every command (README "Exit codes")
EXIT_OK, EXIT_USAGE, EXIT_SERVICE_FAILED, EXIT_NOT_READY = 0, 2, 3, 4
EXIT_MISMATCH = 5  # a peer machine runs another graph or Swerve version (services/peers)
EXIT_INTERRUPTED = 130  # SIGINT/SIGTERM; the report says `interrupted: true`


class LaunchError(SwerveError, RuntimeError):
    pass


def catch_stop_signals() -> tuple[threading.Event, Callable[[], None]]:
    """SIGINT/SIGTERM set the returned event (a clean stop); call the second to restore the
    handlers that were there before."""
    stop = threading.Event()
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}

    def restore() -> None:
        for sig, handler in old.items():
            signal.signal(sig, handler)
    return stop, restore


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Proc:
    name: str
    cmd: list
    log: Path
    popen: subprocess.Popen | None = None
    restarts: int = 0
    next_start: float = 0.0
    backoff: float = 0.5
    done: bool = False  # exited 0 after the game
    # called (with this Proc) as soon as the process is seen dead or frozen, before its
    # restart: e.g. an OI stop to the port of a driver that can no longer stop its robot
    on_loss: Callable | None = None
    frozen_since: float | None = None
    frozen_kills: int = 0
    last_rc: int | None = None
    loss_seen: bool = False


@dataclass
class Supervisor:
    """Starts processes, restarts the ones that die (back-off 0.5 s .. 8 s, at most
    max_restarts each) and stops them all cleanly. A process stopped (SIGSTOP, state 'T') for
    `frozen_s` is killed and restarted like a dead one: a frozen driver still holds its
    robot's last command. Children die with the launcher (services/failsafe.die_with_parent,
    told the launcher's pid and their incarnation through the environment)."""

    procs: list
    max_restarts: int = 5
    failed: list = field(default_factory=list)
    frozen_s: float = 0.5

    def add(self, p: Proc) -> None:
        """Start a process under supervision."""
        self.procs.append(p)
        self._spawn(p)

    def _spawn(self, p: Proc) -> None:
        fh = open(p.log, "ab")
        p.popen = subprocess.Popen(p.cmd, stdout=fh, stderr=subprocess.STDOUT,
                                   stdin=subprocess.DEVNULL, start_new_session=True,
                                   env=child_env(os.getpid(), p.restarts + 1))
        p.frozen_since = None
        p.loss_seen = False
        fh.close()

    def _lost(self, p: Proc) -> None:
        if p.on_loss is not None:
            try:
                p.on_loss(p)
            except Exception as exc:  # a failing stop must not stop the supervision
                log.warning("%s: %s", p.name, exc)

    def _check_frozen(self, p: Proc, now: float) -> None:
        if proc_state(p.popen.pid) not in ("T", "t"):
            p.frozen_since = None
            return
        if p.frozen_since is None:
            p.frozen_since = now
            self._lost(p)  # stop the robot now; the kill follows if it stays frozen
        elif now - p.frozen_since >= self.frozen_s:
            p.frozen_kills += 1
            log.warning("%s frozen (stopped, state T) for %.1f s: killed", p.name,
                        now - p.frozen_since)
            p.popen.kill()
            p.popen.wait()

    def reason(self) -> str | None:
        """Which node failed for good and how (its exit code, its last line of output)."""
        if not self.failed:
            return None
        parts = []
        for p in self.procs:
            if p.name in self.failed:
                last = (tail(p, 1)[1] or [""])[-1][:160]
                parts.append(f"{p.name} failed {p.restarts + 1} times (last exit {p.last_rc})"
                             + (f": {last}" if last else ""))
        return "; ".join(parts)

    def poll(self, game_over: bool) -> bool:
        """Restart what died; True when a process was (re)started."""
        now = time.monotonic()
        started = False
        for p in self.procs:
            if p.popen is None:
                if now >= p.next_start:
                    self._spawn(p)
                    started = True
                continue
            rc = p.popen.poll()
            if rc is None:
                if not (game_over or p.done):
                    self._check_frozen(p, now)
                    rc = p.popen.poll()
                if rc is None:
                    continue
            if game_over and rc == 0:
                p.done = True
                continue
            if p.done:
                continue
            if not p.loss_seen:  # once per death (a failed node stays in the list)
                p.loss_seen = True
                p.last_rc = rc
                if p.frozen_since is None:  # a frozen one was handled when it froze
                    self._lost(p)
            if p.restarts >= self.max_restarts:
                if p.name not in self.failed:
                    self.failed.append(p.name)
                    _say(logging.ERROR, f"{p.name} {_how(rc)}; failed for good after "
                         f"{p.restarts} restarts", p)
                continue
            _say(logging.WARNING, f"{p.name} {_how(rc)}; restart {p.restarts + 1} of "
                 f"{self.max_restarts} in {p.backoff:.1f} s", p)
            p.restarts += 1
            p.popen = None
            p.next_start = now + p.backoff
            p.backoff = min(p.backoff * 2, 8.0)
        return started

    def wait_exit(self, procs: list, timeout: float = 10.0) -> None:
        """After the end event: let `procs` finish on their own (exit 0 = done, not a crash)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end and not all(
                p.popen is None or p.popen.poll() is not None for p in procs):
            self.poll(True)
            time.sleep(0.1)

    def stop_all(self, grace: float = 5.0, only: list | None = None) -> None:
        """SIGTERM, then SIGKILL after `grace`; `only` stops a subset (staged shutdowns)."""
        procs = self.procs if only is None else only
        for p in procs:
            if p.popen and p.popen.poll() is None:
                p.popen.send_signal(signal.SIGTERM)
        end = time.monotonic() + grace
        for p in procs:
            if p.popen:
                try:
                    p.popen.wait(timeout=max(0.1, end - time.monotonic()))
                except subprocess.TimeoutExpired:
                    p.popen.kill()
                    p.popen.wait()
        self.drop_empty_outputs(procs)

    def pids(self) -> dict:
        return {p.name: p.popen.pid for p in self.procs if p.popen}

    def drop_empty_outputs(self, procs: list) -> None:
        """After the stop: a service that printed nothing leaves no empty <name>.out."""
        for p in procs:
            try:
                if p.log.stat().st_size == 0 and (p.popen is None or
                                                  p.popen.poll() is not None):
                    p.log.unlink()
            except OSError:
                pass


def tail(p: Proc, n: int = TAIL_LINES) -> tuple[Path | None, list[str]]:
    """The last n lines a service printed: of <name>.out (its stdout/stderr, a traceback
    included) or, when that is empty, of its <name>.log; and which file."""
    for path in (p.log, p.log.with_suffix(".log")):
        try:
            lines = [ln for ln in path.read_text(errors="replace").splitlines() if ln.strip()]
        except OSError:
            continue
        if lines:
            return path, lines[-n:]
    return None, []


def _how(rc: int) -> str:
    if rc < 0:
        try:
            return f"killed by {signal.Signals(-rc).name}"
        except ValueError:
            return f"killed by signal {-rc}"
    return f"exited with code {rc}"


def _say(level: int, text: str, p: Proc) -> None:
    """A restart or a failure on the console, with its cause: the service's last lines."""
    path, lines = tail(p)
    where = f" -- last lines of {path.name}:" if lines else " (it printed nothing)"
    log.log(level, "%s%s%s", text, where, "".join(f"\n    {ln[:200]}" for ln in lines))


def service_proc(name: str, service: str, run_dir: Path, game_id: str, bus_cfg: dict,
                 params: dict) -> Proc:
    """One config file and one supervised `swerve service` process, logging into run_dir."""
    cfg_path = run_dir / f"{name}.config.json"
    cfg_path.write_text(json.dumps({"game": game_id, "bus": bus_cfg, "params": params,
                                    "out": str(run_dir), "log_name": name}, indent=1))
    cmd = [sys.executable, "-m", "swerve.services.service", service, "--config", str(cfg_path)]
    return Proc(name, cmd, run_dir / f"{name}.out")


def print_peers(bus, machine: str) -> None:
    """`<machine>: sees <service>` / `lost <service>` as the game's services come and go."""
    seen: set[str] = set()

    def on_alive(svc: str, alive: bool) -> None:
        if svc.startswith("launch-"):
            return
        if alive and svc not in seen:
            seen.add(svc)
            print(f"{machine}: sees {svc}", flush=True)
        elif not alive and svc in seen:
            seen.discard(svc)
            print(f"{machine}: lost {svc}", flush=True)
    bus.watch_alive(on_alive)
