"""The seed's robots through the driver's profiles (issue 16 item 5, Sec. 7.3: "an IRobot Roomba
560 robot and an IRobot Create"): the OI driver (hw/oi_robot) on each model's simulator
(sim/oi) uses that model's line rate, odometry packets, commands and wheelbase -- as the
simulated robot saw them on its pty (RobotSim.host_side: the rate the host set, the commands by
opcode, the streamed packets)."""

import math
import time

import pytest

from swerve.hw import oi_packets as P
from swerve.hw.oi_packets import PROFILES, Model, Packet
from swerve.hw.oi_robot import Robot
from swerve.sim.oi.pty import RobotSim

from helpers import wait_until


def _drive(model: str, baud: int | None = None, seconds: float = 1.0,
           speed: float = 300.0, turn_rate: float = 0.3) -> tuple[dict, Robot, RobotSim]:
    """Start, stream and drive a twist for `seconds` through the driver; the robot's view."""
    sim = RobotSim(model).start()
    r = Robot(sim.port, model, baud=baud, watchdog_s=0.5)
    try:
        r.start()
        r.stream()
        assert wait_until(lambda: r.stream_stats.frames > 3, 2.0)
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            r.drive_twist(speed, turn_rate)
            time.sleep(0.05)
        wheels = (sim.state.v_left, sim.state.v_right)  # mm/s, as the robot runs them
        r.stop_motion()
        time.sleep(0.05)
        side = sim.host_side()
        side["wheels"] = wheels
        return side, r, sim
    finally:
        r.close()
        sim.stop()


@pytest.mark.parametrize("model", ["roomba500", "create"])
def test_each_model_is_driven_with_its_own_rate_packets_and_wheelbase(model):
    m = Model(model)
    side, r, sim = _drive(model, seconds=0.2)  # the checks read the line and the last wheels
    assert side["model"] == model and side["line_baud"] == PROFILES[m].baud == side["baud"]
    assert side["bytes_wrong_baud"] == 0
    streamed = set(side["stream_ids"])
    if PROFILES[m].mm_per_count is None:  # Create 1: no encoders, odometry from 19/20
        assert {Packet.DISTANCE, Packet.ANGLE} <= streamed
        assert not streamed & {Packet.LEFT_ENCODER, Packet.RIGHT_ENCODER}
    else:
        assert {Packet.LEFT_ENCODER, Packet.RIGHT_ENCODER} <= streamed
    ops = {int(k) for k in side["opcodes"]}
    # Start, Safe, Pause/Resume, Stream, Drive Direct -- and only commands this model has
    assert {P.START, P.SAFE, P.PAUSE_RESUME, P.STREAM, P.DRIVE_DIRECT} <= ops
    assert all(P.command_data_len(op, m, b"\x00\x00") is not None for op in ops)
    # the wheel speeds came from the model's wheelbase: the robot turns at the rate asked
    # (a Create driven with the Roomba's 235 mm would turn at 235/258 of it)
    v_left, v_right = side["wheels"]
    assert (v_right - v_left) / PROFILES[m].wheelbase_mm == pytest.approx(0.3, rel=0.02)
    assert (v_right + v_left) / 2 == pytest.approx(300.0, abs=1.0)


def test_a_driver_at_another_rate_shows_in_the_robots_view():
    """The check can fail: a Create opened at the Roomba's 115200 baud is seen by the robot
    as bytes at the wrong rate (a real Create would read garbage)."""
    side, _, _ = _drive("create", baud=115200, seconds=0.2)
    assert side["line_baud"] == 115200 and side["baud"] == 57600
    assert side["bytes_wrong_baud"] > 0


def test_a_create_s_odometry_comes_from_distance_and_angle():
    """Create 1 has no encoders (OI §12, §17 item 10): the driver integrates packets 19/20;
    its pose follows the robot's along a straight run within the 1 mm / 15 ms rounding."""
    side, r, sim = _drive("create", seconds=0.5, speed=400.0, turn_rate=0.0)
    o, (x, y, _) = r.odometry(), sim.pose()
    assert math.hypot(x, y) > 150  # it drove about 200 mm (0.5 s at 400 mm/s: ~33 reports)
    assert math.hypot(o.x_mm - x, o.y_mm - y) < 10
