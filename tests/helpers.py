"""Small helpers the tests share (pytest puts this folder on sys.path)."""

import time


def wait_until(cond, timeout: float = 2.0, period: float = 0.01) -> bool:
    """Poll cond() until it is true or `timeout` s have passed; bounded in time."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(period)
    return False
