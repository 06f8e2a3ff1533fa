"""The launcher's optional companions (issue 15): `--record FILE.mcap` runs `swerve record` and
`--foxglove [PORT]` runs `swerve foxglove` beside the game's nodes, each its own process on the
launcher's router. Each is up (its liveliness token seen) before the game starts, so nothing of
the game is missed; each dies with the launcher (services/failsafe: SIGTERM from the kernel,
then the hard exit), and is stopped after the nodes (the recorder then has their last
messages). Not supervised like the nodes: a recorder or viewer that fails does not end the
game; its exit is reported on stderr. Beside a secure launch (`--secure DIR`) each joins as the
`monitor` identity with DIR's credentials (read-only by the graph's list, but for its own
liveliness token)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..common.access import RECORDER as RECORD_TOKEN  # the liveliness names they declare
from ..common.access import VIEWER as FOXGLOVE_TOKEN
from .failsafe import child_env


@dataclass
class Sidecars:
    record: Path | None = None
    foxglove: int | None = None
    procs: dict = field(default_factory=dict)  # token -> Popen
    logs: list = field(default_factory=list)

    def __bool__(self) -> bool:
        return self.record is not None or self.foxglove is not None

    def start(self, endpoint: str, game: str, run_dir: Path,
              secure: Path | None = None) -> None:
        """Start each asked for on the router at `endpoint` (as the monitor with `secure`)."""
        base = [sys.executable, "-m", "swerve.services.cli"]
        conn = ["--connect", endpoint, "--game", game,
                *(() if secure is None else ("--secure", str(secure)))]
        if self.record is not None:
            # stops on the launcher's SIGTERM, not at the end event: the last stats are in
            self._spawn(RECORD_TOKEN, [*base, "record", str(self.record), *conn, "--until",
                                       "signal"], run_dir / "recorder.out")
        if self.foxglove is not None:
            self._spawn(FOXGLOVE_TOKEN, [*base, "foxglove", *conn, "--port", str(self.foxglove),
                                         "--until", "signal"], run_dir / "foxglove.out")

    def _spawn(self, token: str, cmd: list, log: Path) -> None:
        self.logs.append(log)
        with open(log, "ab") as fh:
            self.procs[token] = subprocess.Popen(
                cmd, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                start_new_session=True, env=child_env(os.getpid(), 1))

    def missing(self, bus) -> list[str]:
        """What is not up yet (empty: all up, or none asked for)."""
        if not self.procs:
            return []
        up = set(bus.alive(0.3))
        return [t for t, p in self.procs.items() if t not in up]

    def wait_ready(self, bus, deadline: float, stop) -> bool:
        """Wait (until the monotonic `deadline`) for every companion to be up; False, after
        one line on stderr, when one ended or never came up."""
        while missing := self.missing(bus):
            dead = [t for t in missing if self.procs[t].poll() is not None]
            if dead or time.monotonic() > deadline or stop.is_set():
                if not stop.is_set():
                    print(f"swerve: error: {', '.join(dead or missing)} "
                          f"{'ended' if dead else 'never came up'} (see its .out file)",
                          file=sys.stderr)
                return False
            time.sleep(0.1)
        return True

    def failed(self) -> list[str]:
        return [t for t, p in self.procs.items() if p.poll() not in (None, 0, 130)]

    def stop(self, timeout: float = 5.0) -> None:
        """SIGTERM each, wait for a clean close; SIGKILL after `timeout` (a recording stays
        readable up to its last flush)."""
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        end = time.monotonic() + timeout
        for token, p in self.procs.items():
            try:
                p.wait(timeout=max(0.1, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
            if p.returncode not in (0, 130, -signal.SIGTERM):
                print(f"swerve: warning: {token} ended with exit {p.returncode}",
                      file=sys.stderr)
        for log in self.logs:  # a quiet companion leaves no empty file
            try:
                if log.stat().st_size == 0:
                    log.unlink()
            except OSError:
                pass
