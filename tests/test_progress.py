"""The one progress facility (services/progress, issue 15 item 6): a tqdm bar on a terminal,
plain lines every plain_s otherwise, nothing for work under 2 s; the status line likewise."""

import io
import os
import time
import select
import pty

from swerve.services.progress import Progress, progress
from swerve.services.status import StatusLine


def test_plain_lines_off_a_terminal():
    out = io.StringIO()
    with progress(10, "games", "games", stream=out, plain_s=0.0) as bar:
        for _ in range(10):
            bar.update(1)
    lines = out.getvalue().splitlines()
    assert "\r" not in out.getvalue()
    assert lines[0].startswith("games: 1/10 games (10.0 %)") and "ETA" in lines[0]
    assert lines[-1].startswith("games: 10/10 games (100.0 %)")


def test_quiet_for_short_work_and_a_callback_for_the_library_layers():
    out = io.StringIO()
    bar = Progress(4, "starts", stream=out)  # plain_s 10: no line during 4 quick updates
    for k in range(4):
        bar.callback(k + 1, 4)
    bar.close()
    assert out.getvalue() == "" and bar.done == 4


def test_a_bar_on_a_terminal():
    master, slave = pty.openpty()  # a real terminal (of size 0 x 0, as a fresh pty is)
    try:
        with open(slave, "w", closefd=False) as tty, progress(5, "games", "games",
                                                             stream=tty) as bar:
            assert bar.tty
            for _ in range(5):
                bar.update(1)
        # one read may return only the first chunk the pty holds: read until it is quiet
        chunks, t_end = [], time.monotonic() + 5.0
        while time.monotonic() < t_end and select.select([master], [], [], 0.3)[0]:
            chunks.append(os.read(master, 65536))
        text = b"".join(chunks).decode()
    finally:
        os.close(master)
        os.close(slave)
    assert "\r" in text and "100%" in text and "5/5" in text


def test_status_line_in_place_only_on_a_terminal():
    out = io.StringIO()
    st = StatusLine(out, plain_s=0.0)
    st.show("t=1")
    st.show("t=2")
    st.done()
    assert out.getvalue() == "t=1\nt=2\n"
