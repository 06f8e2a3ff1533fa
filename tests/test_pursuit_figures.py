"""Fig. 6.3/6.4 of `swerve run` (issue 15 item 6): the phases A-G placed from the partition each
state was in, and both pictures drawn from a recorder's contents (no processes)."""

import numpy as np

from swerve.services.pursuit.figures import phase_marks
from swerve.services.pursuit.report import Recorder


def test_phases_follow_the_partitions_the_state_was_in():
    # start unknown, close in (1), first sigma_2 (2), back (1), re-entry (2), a 2-tick blip of
    # 1 inside the swerve, the swerve (2), direct pursuit (1) to capture
    sigma = [-1] * 2 + [1] * 10 + [2] * 5 + [1] * 4 + [2] * 6 + [1] * 4 + [2] * 3 + [1] * 2 + \
        [2] * 20 + [1] * 15
    marks = dict((t, k) for t, k in phase_marks(sigma, captured=True))
    assert marks["A"] == 0 and 2 <= marks["B"] <= 11
    assert marks["C"] == 12 and marks["D"] == 21
    assert marks["E"] == 31  # the blip of 2 ticks does not split the swerve
    assert marks["F"] == len(sigma) - 15 and marks["G"] == len(sigma) - 1
    assert [t for t, _ in phase_marks(sigma, True)] == list("ABCDEFG")
    # a game straight into sigma_2 and out: no B, no D, no E; not captured: no G
    assert [t for t, _ in phase_marks([2] * 5 + [1] * 5, captured=False)] == ["A", "C", "F"]
    assert phase_marks([], True) == []


def test_both_pictures_are_drawn(tmp_path):
    from swerve.services.pursuit.figures import draw

    rec = Recorder()
    n, bound = 51, 10.0
    labels = np.ones((n, n), dtype=np.int8)
    labels[20:30, 20:30] = 2
    labels[24:27, 24:27] = 0
    for k in range(5):
        rec.partitions.append((0.2 * k, labels, bound))
        rec.partition_t.append(float(k))
    t = np.arange(0, 8, 0.1)
    for tk in t:
        rec.truth.append((tk, 2 - 0.2 * tk, 0.1 * np.sin(tk), 1.0, 0.0))
    rec.sigma = [1] * 30 + [2] * 20 + [1] * (len(t) - 50)
    rec.events.append(("end", {"captured": True}))
    params = {"vp": 2.0, "ve": 1.0, "r": 1.0, "l": 0.75}
    draw(tmp_path, rec, params)
    for name in ("trajectory.png", "partitions.png"):
        assert (tmp_path / name).stat().st_size > 20_000
    import matplotlib.image as mpimg
    h, w = mpimg.imread(tmp_path / "partitions.png").shape[:2]
    assert h > 300 and w / h < 4  # a grid of panels, not a 2560 x 340 strip
