"""The test tiers (tests/conftest.py): `slow` implies `e2e`, so `pytest -m "not e2e"` is the fast
tier and leaves the long numerical checks to `make test`, which runs everything."""

from __future__ import annotations

import inspect

import conftest  # tests/conftest.py, as pytest loaded it

pytest_plugins = ("pytester",)


def test_slow_implies_e2e(pytester):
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
    """)
    assert _ran(pytester, "-m", "not e2e") == {"test_unit"}  # the fast tier
    assert _ran(pytester, "-m", "e2e") == {"test_long_check", "test_processes"}
    assert _ran(pytester) == {"test_unit", "test_long_check", "test_processes"}  # make test


def _ran(pytester, *args: str) -> set[str]:
    """The tests a pytest run with `args` ran and passed (hypothesis's plugin off: it imports
    all of hypothesis again in each in-process run, seconds)."""
    rec = pytester.inline_run(*args, "-o", "markers=slow\ne2e", "-p", "no:hypothesispytest")
    return {r.nodeid.split("::")[-1] for r in rec.getreports("pytest_runtest_logreport")
            if r.when == "call" and r.passed}
