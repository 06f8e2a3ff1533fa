"""`swerve check-hw --robot PORT --model M [--listener PORT]`: the pre-flight check a user runs
before a hardware run. It opens the robot through the OI driver (hw/oi_robot: stop + Safe
first), asks it which model it is (`Robot.identify`: what it answers; a Create 2 plays its stop
song), then streams and reports its OI mode, battery and one sensor frame; with
`--listener` it opens the Cricket listener (hw/cricket_serial) and reports the beacons heard
with their distances. Anything missing -- a port that does not exist, a device that answers
nothing within its window, a robot that answers as another model than --model, a listener
that sends no Cricket line -- is one line on stderr naming the device, exit 2; every wait is
bounded (no hang). The robot is left stopped, in Passive (the driver's clean close). The
launch of a hardware graph runs the same checks on its real devices before anything starts
(services/leftturn/scenario)."""

from __future__ import annotations

import sys
import time

from ..common.errors import SwerveError

ROBOT_WINDOW_S = 2.0  # a streaming robot sends a frame every 15 ms


class DeviceError(SwerveError):
    pass


def check_robot(port: str, model: str, model_key: str = "--model") -> list[str]:
    """The robot's report lines, or DeviceError naming it (`model_key`: where the expected
    model was given, for the message)."""
    from ..hw.oi_robot import Robot
    from ..hw.oi_serial import LinkError

    try:
        robot = Robot(port, model, keep_awake_s=None, reconnect_s=0.5)
    except LinkError as exc:
        raise DeviceError(f"robot {port}: {exc}") from None
    try:
        robot.start()
        found = robot.identify()
        if found.value != model:
            raise DeviceError(f"robot {port} answers as a {found.value}, not the {model} of "
                              f"{model_key} (packets 43-58: Roombas only, Stop 173: Create 2 "
                              f"only)")
        robot.stream()
        deadline = time.monotonic() + ROBOT_WINDOW_S
        while time.monotonic() < deadline:
            st = robot.stream_stats
            if st and st.frames >= 3:
                break
            time.sleep(0.02)
        snap = robot.snapshot()
        if not snap.stream or snap.stream.frames == 0:
            raise DeviceError(f"robot {port} ({model}) answers nothing: no sensor frame within "
                              f"{ROBOT_WINDOW_S:g} s (wrong port, model/baud, or powered off?)")
        s, o = snap.sensors, snap.odometry
        volt = f"{s.voltage_mv / 1000:.2f} V" if s.voltage_mv is not None else "n/a"
        charge = f"{s.charge_mah} mAh" if s.charge_mah is not None else "n/a"
        return [f"robot {port} ({model}): mode {s.mode}, battery {volt} {charge}, "
                f"bumps {s.bumps:02b} wheel drops {s.wheel_drops:02b} cliffs {s.cliffs:04b}, "
                f"odometry ({o.x_mm:.0f} mm, {o.y_mm:.0f} mm, {o.theta:.3f} rad), "
                f"{snap.stream.frames} frames, {snap.stream.bad_checksum} bad checksums"]
    except LinkError as exc:
        raise DeviceError(f"robot {port}: {exc}") from None
    finally:
        robot.close()


def check_listener(port: str, listen_s: float, first_only: bool = False) -> list[str]:
    """The listener's report lines (`first_only`: return at its first Cricket line instead of
    listening the whole window), or DeviceError naming it."""
    from ..hw.cricket_serial import CricketListener
    from ..hw.oi_serial import LinkError

    try:
        listener = CricketListener(port, stale_s=max(listen_s, 0.1), reconnect_s=0.5).start()
    except LinkError as exc:
        raise DeviceError(f"listener {port}: {exc}") from None
    try:
        t0 = time.monotonic()
        end = t0 + listen_s
        while time.monotonic() < end and not (first_only and listener.heard()) \
                and not listener.link_error:
            time.sleep(0.02)
        heard = listener.heard()
        st = listener.stats
        if listener.link_error:
            raise DeviceError(f"listener {port}: {listener.link_error}")
        if not heard:
            what = (f"{st.bad_lines} bad lines, no Cricket line" if st.bad_lines else
                    f"{st.bytes} bytes, no Cricket line" if st.bytes else "nothing")
            raise DeviceError(f"listener {port} answers {what} within {listen_s:g} s "
                              f"(wrong port, or no beacon in range?)")
        out = [f"listener {port}: {len(heard)} beacons in {time.monotonic() - t0:.1f} s, "
               f"{st.lines} lines, "
               f"{st.bad_lines} bad"]
        for b in sorted(heard):
            h = heard[b]
            out.append(f"  beacon {b} space {h.reading.space or '-'}: "
                       f"{h.reading.distance_m:.2f} m ({h.count} receptions, OU {h.reading.fmt})")
        return out
    finally:
        listener.close()


def check_hw(robot: str, model: str, listener: str | None, listen_s: float = 1.5) -> int:
    """Print the report; 0 when every device answered, else DeviceError (exit 2 upstream)."""
    if not listen_s > 0:
        raise DeviceError("--listen-s must be > 0")
    lines = check_robot(robot, model)
    print("\n".join(lines), flush=True)
    if listener is not None:
        print("\n".join(check_listener(listener, listen_s)), flush=True)
    print("check-hw: ok", flush=True)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(check_hw(*sys.argv[1:4]))
