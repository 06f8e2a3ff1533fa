"""Hardware-side commands: `swerve cricket-sim` (a simulated Cricket listener on a pty, like
`robot-sim`) and `swerve check-hw` (the pre-flight check before a hardware run). Bad input: one
line on stderr, exit 2, before any work; a device that is missing or answers nothing: one line
naming it, exit 2, never a hang."""

from __future__ import annotations

import argparse
from pathlib import Path

from .usage import OneLineParser as _Parser
from .usage import UsageError, command_line, interval, number, one_line

COMMANDS = ("cricket-sim", "check-hw")


_positive = number(float, "{text!r} is not a number",
                   (interval(0, 1000), "{text} is out of range [0, 1000]"))


def _build() -> argparse.ArgumentParser:
    ap = _Parser(prog="swerve")
    sub = ap.add_subparsers(dest="cmd")
    cs = sub.add_parser("cricket-sim", help="a simulated Cricket listener on a pseudo-terminal")
    cs.add_argument("--print-port", action="store_true", help="print the device path first")
    cs.add_argument("--link", type=Path, help="stable symlink to create for the device")
    cs.add_argument("--format", type=int, choices=(1, 2, 3), default=3, help="output format OU")
    cs.add_argument("--pose", type=float, nargs=2, metavar=("X1", "X2"),
                    help="the listener's place in the room (m); default its centre")
    cs.add_argument("--seed", type=int, default=0, help="seed of the noise and the faults")
    cs.add_argument("--lf", action="store_true", help="end lines with LF (default CR LF)")
    cs.add_argument("--garbage-rate", type=_positive, default=0.0, help="junk bursts per s")
    cs.add_argument("--truncate-rate", type=_positive, default=0.0, help="cut lines per s")
    cs.add_argument("--silent", type=int, action="append", default=[],
                    help="beacon index that does not transmit (repeatable)")
    cs.add_argument("--unplug-every", type=_positive, default=0.0,
                    help="unplug the port every S seconds (0: never)")
    cs.add_argument("--unplug-for", type=_positive, default=0.5, help="seconds unplugged")
    ch = sub.add_parser("check-hw", help="pre-flight: open each device and report what it says")
    ch.add_argument("--robot", required=True, help="the robot's serial port (path or URL)")
    ch.add_argument("--model", required=True, choices=("create", "roomba500", "create2"),
                    help="the robot's OI model")
    ch.add_argument("--listener", help="the Cricket listener's serial port")
    ch.add_argument("--listen-s", type=_positive, default=1.5,
                    help="how long to listen for beacons (s)")
    return ap


def _cricket_sim(a) -> int:
    import signal
    import threading

    from ..sim.cricket import ROOM_X, ROOM_Y, default_beacons
    from ..sim.cricket_listener import DEFAULT_POSE, CricketListenerSim, ListenerFaults

    n = len(default_beacons())
    for i in a.silent:
        if not 0 <= i < n:
            raise UsageError(f"--silent {i} is not a beacon index in [0, {n - 1}]")
    if a.pose is not None and not (0 <= a.pose[0] <= ROOM_X and 0 <= a.pose[1] <= ROOM_Y):
        raise UsageError(f"--pose {a.pose[0]:g} {a.pose[1]:g} is outside the room "
                         f"[0, {ROOM_X}] x [0, {ROOM_Y}]")
    if not 0 <= a.seed < 2**32:
        raise UsageError(f"--seed {a.seed} is out of range [0, 2^32 - 1]")
    if a.link is not None:
        parent = a.link.absolute().parent
        if not parent.is_dir() or a.link.is_dir():
            raise UsageError(f"--link {a.link}: not a path in an existing folder")
    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    faults = ListenerFaults(a.garbage_rate, a.truncate_rate, set(a.silent))
    try:
        sim = CricketListenerSim(pose=tuple(a.pose) if a.pose else DEFAULT_POSE, fmt=a.format,
                                 eol=b"\n" if a.lf else b"\r\n", seed=a.seed,
                                 link=str(a.link) if a.link else None, faults=faults).start()
    except OSError as exc:
        raise UsageError(f"--link {a.link}: {exc.strerror}") from None
    try:
        if a.print_port:
            print(sim.port, flush=True)
        while not done.wait(a.unplug_every or 0.5):
            if a.unplug_every:
                sim.unplug()
                if done.wait(a.unplug_for):
                    break
                sim.replug()
    finally:
        sim.stop()
    return 0


def dispatch(argv: list[str] | None) -> int | None:
    """Run one of COMMANDS; None when argv is some other command."""
    if (argv := command_line(argv, COMMANDS)) is None:
        return None

    def command() -> int:
        a = _build().parse_args(argv)
        if a.cmd == "cricket-sim":
            return _cricket_sim(a)
        from .check_hw import check_hw
        return check_hw(a.robot, a.model, a.listener, a.listen_s)
    return one_line(command)
