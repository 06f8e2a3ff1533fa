"""The pursuit game's hooks for the one launcher (services/launcher): the launcher's bus
records the game (report.Recorder), the starting machine sends `start` once every node is
alive, shows a status line, ends the game at its time limit if the plant has not, and writes
report.json, trajectories.npz and the figures."""

from __future__ import annotations

import sys
import time

from ...common import messages as M
from ..hooks import Hooks, Launch
from ..status import StatusLine
from ..supervisor import EXIT_OK
from .figures import draw
from .report import Recorder, save


class PursuitHooks(Hooks):
    def __init__(self) -> None:
        self.rec = Recorder()
        self.status = StatusLine()

    def watch(self, L: Launch) -> None:
        self.rec.open_log(L.run_dir)
        L.bus.subscribe("truth", self.rec.on_truth)
        L.bus.subscribe("estimate", self.rec.on_estimate)
        L.bus.subscribe("partition", self.rec.on_partition)

    def on_event(self, L: Launch, m: M.GameEvent) -> None:
        self.rec.on_event(m)

    def referee(self, L: Launch) -> bool:
        """The plant judges capture and ends the game; the launcher repeats `start` every
        second with the last truth (a restarted plant resumes from it, issue 17 item 2) and
        bounds the game in wall time: time_limit + 15 s of game time not advancing. A node
        that failed for good, a plant silent that long, or a launcher that stood still past
        the bus lease (services/hooks.Launch.poll) ends the game with a reason."""
        if not L.headless:
            print(f"peers ready: {', '.join(L.bus.alive(0.5))}", flush=True)
        L.start_event({"params": L.params})
        limit = L.params["time_limit"]
        t_end = time.monotonic() + limit + 15.0
        next_start, last_t = time.monotonic() + 1.0, None
        while not self.rec.ended.is_set() and not L.stop.is_set():
            L.poll()
            now = time.monotonic()
            with self.rec.lock:
                last = self.rec.truth[-1] if self.rec.truth else None
            if last is not None and last[0] != last_t:
                last_t = last[0]
                t_end = now + (limit - last_t) + 15.0  # the game moves: bound what is left
            if L.sup.failed:
                L.reason = L.sup.reason()
                break
            if L.stall is not None:  # the launcher stood still: ended, with L.reason
                break
            if now > t_end:
                L.reason = (f"the plant published no truth for 15 s (game time "
                            f"{'-' if last_t is None else f'{last_t:.1f}'} s of {limit:g})")
                break
            if now >= next_start:
                next_start = now + 1.0
                detail = {"params": L.params}
                if last is not None:
                    detail["resume"] = {"t": last[0], "x": [last[1], last[2]]}
                L.start_event(detail)
            if not L.headless:
                _status(self.rec, self.status)
            self.rec.ended.wait(0.1)
        if not self.rec.ended.is_set():
            L.end_event({"by": "launcher", "reason": L.reason or
                         ("interrupted" if L.stop.is_set() else "time limit")})
        return True

    def report(self, L: Launch, result) -> int:
        self.rec.close_log()
        self.status.done()
        save(L.run_dir, self.rec, L.params, L.sup, L.remote)
        if L.figures:
            try:
                draw(L.run_dir, self.rec, L.params)
            except Exception as exc:  # a picture must not lose the report
                print(f"swerve: warning: pictures not drawn: {exc}", file=sys.stderr)
        return EXIT_OK


def _status(rec: Recorder, status: StatusLine) -> None:
    with rec.lock:
        if not rec.truth:
            return
        t, x1, x2, u, d = rec.truth[-1]
        ve = rec.estimates[-1][1] if rec.estimates else float("nan")
        upd = rec.last_update_ms
    status.show(f"t={t:6.1f}s  x=({x1:6.2f},{x2:6.2f})  ve_hat={ve:5.2f}  u={u:+.2f}  "
                f"update={'-' if upd is None else f'{upd:.1f} ms'}")


