"""The test tiers (tests/conftest.py): `slow` implies `e2e`, so `pytest -m "not e2e"` is the fast
tier and leaves the long numerical checks to `make test`, which runs everything: first `-m "not
realtime"` on two workers, then `-m realtime` (e2e, neither slow nor batch: the live games)."""

from __future__ import annotations

import inspect
import os

import conftest  # tests/conftest.py, as pytest loaded it

pytest_plugins = ("pytester",)


def test_slow_implies_e2e_and_the_live_games_are_realtime(pytester):
    # the hook alone (the whole conftest would import numba again in every in-process run)
    pytester.makeconftest("import pytest\n\n\n"
                          + inspect.getsource(conftest.pytest_collection_modifyitems))
    pytester.makepyfile("""
        import pytest

        def test_unit():
            pass

        @pytest.mark.slow
        def test_long_check():
            pass

        @pytest.mark.e2e
        def test_processes():
            pass

        @pytest.mark.batch
        def test_batch():
            pass
    """)
    everything = {"test_unit", "test_long_check", "test_processes", "test_batch"}
    assert _ran(pytester, "-m", "not e2e") == {"test_unit"}  # the fast tier
    assert _ran(pytester, "-m", "e2e") == everything - {"test_unit"}
    assert _ran(pytester) == everything
    # make test's two phases (Makefile): all but the live games on two workers, then those
    assert _ran(pytester, "-m", "not realtime") == everything - {"test_processes"}
    assert _ran(pytester, "-m", "realtime") == {"test_processes"}


def _ran(pytester, *args: str) -> set[str]:
    """The tests a pytest run with `args` ran and passed (hypothesis's plugin off: it imports
    all of hypothesis again in each in-process run, seconds)."""
    rec = pytester.inline_run(*args, "-o", "markers=slow\ne2e\nbatch\nrealtime",
                              "-p", "no:hypothesispytest")
    return {r.nodeid.split("::")[-1] for r in rec.getreports("pytest_runtest_logreport")
            if r.when == "call" and r.passed}


class _Config:
    """What the hook reads of a pytest config: the -m expression."""

    def __init__(self, markexpr: str) -> None:
        self.markexpr = markexpr

    def getoption(self, name: str) -> str:
        assert name == "markexpr"
        return self.markexpr


def test_only_a_run_without_the_e2e_tests_gets_two_workers(monkeypatch):
    """`-n auto` (pyproject addopts): the fast tier on two xdist workers, every run that holds
    the multi-process tests (make test, -m e2e, a single file: no -m) in one process."""
    monkeypatch.delenv("PYTEST_XDIST_AUTO_NUM_WORKERS", raising=False)
    workers = conftest.pytest_xdist_auto_num_workers
    two = min(2, os.cpu_count() or 1)
    assert workers(_Config("not e2e")) == two
    assert workers(_Config("not e2e and not slow")) == two
    assert workers(_Config("not realtime")) == two  # make test's first phase
    assert [workers(_Config(m)) for m in ("", "e2e", "slow", "e2e or slow", "realtime")] == \
        [0, 0, 0, 0, 0]
    monkeypatch.setenv("PYTEST_XDIST_AUTO_NUM_WORKERS", "1")
    assert workers(_Config("")) is None  # xdist's own rule: the variable decides


def test_the_xdist_workers_rerun_requests_are_sent_at_once(pytester):
    """pytest-rerunfailures' requests from an xdist worker to its controller go out with
    TCP_NODELAY (tests/conftest.pytest_configure): without it each test waited ~40 ms for a
    delayed ACK. A test in a worker reads its own socket's option."""
    pytester.makeconftest("import socket\n\nimport pytest\n\n\n"
                          + inspect.getsource(conftest.pytest_configure))
    pytester.makepyfile("""
        import socket

        def test_nodelay(request):
            sock = request.config.failures_db.sock
            assert sock.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY)
    """)
    result = pytester.runpytest_subprocess("-n", "1", "--reruns", "1")
    result.assert_outcomes(passed=1)
