"""The Cricket listener driver (hw/cricket_lines, hw/cricket_serial) against its simulator
(sim/cricket_listener) through real ptys, and the line parser fuzzed."""

import os
import re
import time

import numpy as np
import pytest
import serial
from hypothesis import given, settings
from hypothesis import strategies as st

from swerve.hw.cricket_lines import (CricketLineError, Reading, format_id, format_line,
                                     parse_line)
from swerve.hw.cricket_serial import CricketListener
from swerve.hw.oi_serial import LinkError
from swerve.sim.cricket_listener import CricketListenerSim, ListenerFaults

from helpers import wait_until

# the format-3 contract, to the letter
OU3 = re.compile(r"VR=2\.0,ID=(?:(?:[1-9a-f][0-9a-f]?|0):){7}(?:[1-9a-f][0-9a-f]?|0),"
                 r"SP=[^,\r\n]*,DB=\d+,DR=\d+,TM=\d+,TS=\d+\r?\n")


# ---------------------------------------------------------------- the parser

def test_the_manuals_three_examples():
    r = parse_line("VR=2.0,ID=1:5e:3c:3c:a:0:0:ba,SP=MIT-0,DB=14,DR=423,TM=1045,TS=207040\r\n")
    assert (r.beacon, r.space, r.distance_cm, r.fmt, r.timing) == (
        "1:5e:3c:3c:a:0:0:ba", "MIT-0", 14, 3, (423, 1045, 207040))
    assert r.distance_m == pytest.approx(0.14)
    r1 = parse_line(b"$Cricket2,ver=3.0,id=45,dist=17,duration=1435,time=1195\n")
    assert (r1.beacon, r1.space, r1.distance_cm, r1.fmt) == ("45", None, 17, 1)
    # OU 2 prints distances in hex: the manual's dist=11 is the 17 cm of its OU 1 example
    r2 = parse_line("$Cricket2,ver=3.0,space=MIT-0,id=45,dist=11,duration=1435")
    assert (r2.beacon, r2.space, r2.distance_cm, r2.fmt) == ("45", "MIT-0", 17, 2)


@pytest.mark.parametrize("line", [
    "VR=2.0,ID=1:5e:3c:3c:a:0:0:ba,SP=MIT-0,DB=14,DR=423,TM=1045",  # truncated: no TS
    "VR=2.0,ID=1:5e:3c:3c:a:0:0:ba,SP=MIT-0,DB=1",
    "VR=2.0,ID=1:5e:3c:3c:a:0:0,SP=MIT-0,DB=14,DR=423,TM=1045,TS=1",  # 7 id bytes
    "VR=2.0,ID=01:5e:3c:3c:a:0:0:ba,SP=MIT-0,DB=14,DR=423,TM=1045,TS=1",  # leading zero
    "VR=2.0,ID=1:5E:3c:3c:a:0:0:ba,SP=MIT-0,DB=14,DR=423,TM=1045,TS=1",  # upper case
    "VR=2.0,ID=1:5e:3c:3c:a:0:0:ba,SP=MIT-0,DB=-4,DR=423,TM=1045,TS=1",
    "VR=2.0,ID=1:5e:3c:3c:a:0:0:ba,SP=MIT-0,DB=1e3,DR=423,TM=1045,TS=1",
    "VR=2.0,ID=1:5e:3c:3c:a:0:0:ba,SP=MIT-0,DB=999999999,DR=423,TM=1045,TS=1",
    "VR=2.0,ID=1:5e:3c:3c:a:0:0:ba,SP=MIT-0,DB=14,DR=423,TM=1045,TS=1,XX=2",
    "$Cricket2,ver=3.0,id=45,dist=17,duration=1435",
    "$Cricket2,ver=3.0,space=MIT-0,id=45,dist=zz,duration=1435",
    "hello", "", "\x00\xff",
])
def test_bad_lines_are_typed_errors(line):
    with pytest.raises(CricketLineError):
        parse_line(line)


def test_format_line_round_trips_every_format():
    r = Reading(format_id(bytes([1, 0x5e, 0, 0x0a, 0xff, 0, 0, 7])), "room", 287, 3, (1, 2, 3))
    assert r.beacon == "1:5e:0:a:ff:0:0:7"
    assert parse_line(format_line(r, 3)) == r
    for fmt, space in ((1, None), (2, "room")):
        legacy = Reading("45", space, 287, fmt)
        got = parse_line(format_line(legacy, fmt))
        assert (got.beacon, got.space, got.distance_cm, got.fmt) == ("45", space, 287, fmt)


ids = st.binary(min_size=8, max_size=8).map(format_id)
readings = st.builds(Reading, ids, st.from_regex(r"[A-Za-z0-9_.\-]{0,32}", fullmatch=True),
                     st.integers(0, 100_000), st.just(3),
                     st.tuples(*[st.integers(0, 10**9 - 1)] * 3))


@settings(max_examples=300, deadline=None)
@given(readings, st.sampled_from(["", "\n", "\r\n"]))
def test_fuzz_valid_lines_round_trip(r, eol):
    assert parse_line(format_line(r) + eol) == r


@settings(max_examples=500, deadline=None)
@given(st.binary(max_size=300))
def test_fuzz_random_bytes_never_crash(data):
    try:
        r = parse_line(data)
    except CricketLineError:
        return
    assert 0 <= r.distance_cm <= 100_000 and r.fmt in (1, 2, 3)


@settings(max_examples=300, deadline=None)
@given(readings, st.data())
def test_fuzz_a_truncated_or_mutated_line_is_rejected_or_parsed_consistently(r, data):
    line = format_line(r).encode()
    cut = data.draw(st.integers(0, line.rfind(b",TS=") ))
    with pytest.raises(CricketLineError):
        parse_line(line[:cut])  # cut before its last field: always a field too few
    i = data.draw(st.integers(0, len(line) - 1))
    mutated = line[:i] + bytes([data.draw(st.integers(0, 255))]) + line[i + 1:]
    try:
        got = parse_line(mutated)
    except CricketLineError:
        return
    # accepted only if it is itself a valid line (up to a line ending, leading zeros and the
    # firmware version, which any x.y firmware may print and the reading does not keep)
    norm = re.sub(rb"(DB|DR|TM|TS)=0+(?=[0-9])", rb"\1=", mutated.rstrip(b"\r\n"))
    norm = re.sub(rb"\AVR=[0-9]{1,3}\.[0-9]{1,3},", b"VR=2.0,", norm)
    assert format_line(got).encode() == norm


# ---------------------------------------------------------------- the simulator's bytes

def test_the_simulator_speaks_format_3_lines_at_5_per_second_or_more():
    with CricketListenerSim() as sim:
        s = serial.serial_for_url(sim.port, baudrate=115200, timeout=0.1)
        try:
            s.reset_input_buffer()
            t0 = time.monotonic()
            data = b""
            while time.monotonic() - t0 < 1.0:
                data += s.read(4096)
        finally:
            s.close()
    lines = data.splitlines(keepends=True)[1:-1]  # the first and last may be partial
    assert len(lines) >= 5
    assert all(OU3.fullmatch(line.decode()) for line in lines), lines[:3]
    assert len({parse_line(line).beacon for line in lines}) == 5  # the default map: 5 beacons


def test_driver_reads_the_simulators_ranges_to_the_centimetre():
    with CricketListenerSim() as sim, CricketListener(sim.port) as L:
        assert wait_until(lambda: len(L.ranges()) == 5, 3)
        time.sleep(0.5)
        got = L.heard()
        for i, b in enumerate(sim.ids):
            # what the simulator last printed for beacon i is what the driver holds (a reception
            # in flight between the two reads aside: compare against that one's true range)
            assert abs(got[b].reading.distance_cm - round(sim.last_true_m[i] * 100)) <= round(
                100 * 5 * sim.system.noise_std) + 1
        truth = sim.system.true_ranges(np.asarray(sim.pose()))
        assert np.allclose([L.ranges()[b] for b in sim.ids], truth, atol=0.12)
        assert L.stats.bad_lines == 0 and L.stats.lines >= 5


def test_legacy_formats_through_the_pty():
    for fmt in (1, 2):
        with CricketListenerSim(fmt=fmt, eol=b"\n") as sim, CricketListener(sim.port) as L:
            assert wait_until(lambda: len(L.ranges()) == 5, 3)
            assert set(L.ranges()) == set(sim.ids) and L.stats.by_format == {
                fmt: L.stats.lines}
            assert L.stats.bad_lines == 0


def test_garbage_and_truncated_lines_are_counted_not_used():
    faults = ListenerFaults(garbage_rate=10.0, truncate_rate=5.0)
    with CricketListenerSim(faults=faults, seed=3) as sim, CricketListener(sim.port) as L:
        assert wait_until(lambda: sim.counters["truncated"] >= 5
                          and sim.counters["garbage"] >= 5, 5)
        time.sleep(0.1)
        assert L.stats.bad_lines >= sim.counters["truncated"]
        assert L.stats.lines >= 5  # good lines still come through
        truth = sim.system.true_ranges(np.asarray(sim.pose()))
        r = L.ranges()
        assert r and all(abs(r[b] - truth[sim.ids.index(b)]) < 0.12 for b in r)


def test_a_silent_beacon_goes_stale():
    with CricketListenerSim() as sim, CricketListener(sim.port, stale_s=0.5) as L:
        assert wait_until(lambda: len(L.ranges()) == 5, 3)
        sim.silence(2)
        t = time.monotonic()
        assert wait_until(lambda: sim.ids[2] not in L.ranges(), 2)
        assert 0.4 < time.monotonic() - t < 1.0
        assert L.stale() == [sim.ids[2]]
        assert len(L.ranges()) == 4
        sim.silence(2, False)
        assert wait_until(lambda: len(L.ranges()) == 5 and not L.stale(), 2)


def test_unplug_and_replug_are_recovered():
    with CricketListenerSim() as sim, CricketListener(sim.port, stale_s=0.3) as L:
        assert wait_until(lambda: len(L.ranges()) == 5, 3)
        lines = L.stats.lines
        sim.unplug()
        assert wait_until(lambda: not L.ranges(), 2)  # nothing fresh while unplugged
        time.sleep(0.3)
        sim.replug()
        assert wait_until(lambda: len(L.ranges()) == 5, 5)
        assert L.link.reconnects >= 1 and L.stats.lines > lines and L.link_error is None


def test_unplugged_for_good_is_a_link_error():
    with CricketListenerSim() as sim:
        L = CricketListener(sim.port, reconnect_s=0.3).start()
        try:
            assert wait_until(lambda: len(L.ranges()) == 5, 3)
            sim.unplug()
            assert wait_until(lambda: L.link_error is not None, 3)
            with pytest.raises(LinkError):
                L.ranges()
        finally:
            L.close()


def test_a_port_that_does_not_exist_is_a_link_error(tmp_path):
    with pytest.raises(LinkError, match="nope"):
        CricketListener(str(tmp_path / "nope"))


def test_overlong_runs_without_newline_are_one_bad_line_each():
    with CricketListenerSim() as sim:
        L = CricketListener(sim.port)  # not started: feed by hand
        try:
            good = format_line(Reading(sim.ids[0], "s", 100, 3, (1, 2, 3))).encode() + b"\r\n"
            got = L.feed(b"x" * 1000, 0.0) + L.feed(b"yy\n" + good + b"\r\n\r\n", 0.0)
            assert [r.distance_cm for r in got] == [100]
            assert L.stats.bad_lines == 1 and L.stats.overlong == 1
            assert L.ranges(0.5) == {sim.ids[0]: 1.0} and L.ranges(2.0) == {}
        finally:
            L.close()
    assert not os.path.exists(sim.port)


def test_each_reception_is_published_once():
    """services/cricket: a message carries the beacons received since the previous one -- a
    held distance is not a new measurement for the EKF."""
    from swerve.hw.cricket_lines import Reading
    from swerve.hw.cricket_serial import Heard
    from swerve.services.cricket import new_receptions, to_message_fields

    def h(cm, count):
        return Heard(Reading("b", "", cm, 3, (0, 0, 0)), 0.0, count)
    published: dict = {}
    assert new_receptions({"a": h(100, 1), "b": h(200, 4)}, published) == {"a": 1.0, "b": 2.0}
    assert new_receptions({"a": h(100, 1), "b": h(200, 4)}, published) == {}
    assert new_receptions({"a": h(150, 2), "b": h(200, 4)}, published) == {"a": 1.5}
    assert to_message_fields({"a": 1.5}, ["b", "a"]) == (0b10, (1.5,))
