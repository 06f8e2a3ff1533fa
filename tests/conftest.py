import pytest

from swerve.common.pursuit.game import Game
from swerve.common.grid import Controls, Grid


@pytest.fixture(scope="session")
def game() -> Game:
    return Game(vp=2.0, ve=1.0, r=1.0, l=0.75)


@pytest.fixture(scope="session")
def controls() -> Controls:
    return Controls()


@pytest.fixture(scope="session")
def grid51() -> Grid:
    return Grid(51, 10.0)


@pytest.hookimpl(tryfirst=True)  # before -m deselects
def pytest_collection_modifyitems(config, items):
    """`slow` implies `e2e`: the fast tier is `pytest -m "not e2e"` (unit tests, under a minute
    on this 2-core machine); the long tier (`make test`: everything) holds the multi-process
    tests and the long numerical checks (grid-201 Isaacs solves: minutes)."""
    for item in items:
        if item.get_closest_marker("slow") is not None:
            item.add_marker(pytest.mark.e2e)
        # pytest-xdist (--dist loadgroup, pyproject addopts): the multi-process tests run one at
        # a time on one worker (two live games side by side on 2 cores dropped 3 of 80 u
        # messages in test_recording_run); every other file goes whole to a worker, so its
        # module fixtures run once. The long numerical checks (slow) share the other worker.
        realtime = item.get_closest_marker("e2e") is not None and \
            item.get_closest_marker("slow") is None
        item.add_marker(pytest.mark.xdist_group("realtime" if realtime else item.path.name))
