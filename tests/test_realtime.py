"""services/realtime: SCHED_RR for the game, the normal scheduler for work off its chain."""

import shutil
import subprocess
import sys

import pytest

from helpers import in_a_thread, rt_allowed
from swerve.services import realtime

RT = rt_allowed()


@pytest.mark.skipif(not RT, reason="SCHED_RR needs CAP_SYS_NICE (CI runs as root)")
def test_enter_puts_the_thread_on_round_robin_and_background_steps_down_for_a_block():
    def run():
        seen = [realtime.enter(10)]
        with realtime.background():
            seen.append(realtime.policy())
        seen.append(realtime.policy())
        return seen
    assert in_a_thread(run) == ["rr 10", "other", "rr 10"]
    assert in_a_thread(lambda: realtime.enter(0)) == "other"


@pytest.mark.skipif(not (RT and shutil.which("setpriv")), reason="drops CAP_SYS_NICE")
def test_a_refused_priority_is_one_warning_and_the_normal_scheduler():
    code = ("import logging, resource; logging.basicConfig(); "
            "resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0)); "
            "from swerve.services import realtime; print(realtime.enter(10))")
    p = subprocess.run(["setpriv", "--bounding-set=-sys_nice", sys.executable, "-c", code],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "other"
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "normal scheduler" in lines[0] and "SCHED_RR 10" in lines[0], lines
