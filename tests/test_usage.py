"""services/usage: the one argparse converter (number + interval) and the output-file check the
subcommands share, with each command's own wording kept (issue 9 leftovers); and the CLI's start
does not load the numerics (common/graph reads only numbers)."""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from swerve.services import cli, experiment_sensors, experiment_ttc, experiments_early, hw_tools
from swerve.services import recording_cli
from swerve.services.usage import UsageError, finite, interval, number, out_file


def _error(conv, text: str) -> str:
    with pytest.raises(argparse.ArgumentTypeError) as exc:
        conv(text)
    return str(exc.value)


def test_interval_ends_and_nan():
    closed, open_lo = interval(0, 1), interval(0, 1, lo_open=True)
    assert closed(0) and closed(1) and not closed(-1e-12) and not closed(1 + 1e-12)
    assert not open_lo(0) and open_lo(1e-12) and open_lo(1)
    assert not interval(0, 1, hi_open=True)(1)
    assert interval()(math.inf) and not interval(hi_open=True)(math.inf)
    assert not any(t(math.nan) for t in (closed, open_lo, interval()))
    assert finite(10**400) and finite(-3) and not finite(math.inf) and not finite(math.nan)


def test_number_reports_the_first_failed_check():
    conv = number(float, "no {text!r}", (finite, "inf {text}"), (interval(0), "neg {value:g}"))
    assert conv("2.5") == 2.5 and isinstance(number(int, "x")("7"), int)
    assert _error(conv, "two") == "no 'two'"
    assert _error(conv, "-inf") == "inf -inf"  # the first check, though the second fails too
    assert _error(conv, "-1e0") == "neg -1"  # value as parsed, text as typed


# each command's own wording, as its users (and tests/test_bad_input) see it
@pytest.mark.parametrize("conv, text, message", [
    (cli._count(101), "x", "not an integer: 'x' (range [1, 101])"),
    (cli._count(101), "102", "102 is out of range [1, 101]"),
    (recording_cli._port, "70000", "70000 is out of range [0, 65535] (0: any free port)"),
    (recording_cli._port, "p", "'p' is not an integer"),
    (recording_cli._positive(86400.0), "0", "0 is out of range (0, 86400]"),
    (recording_cli._positive(86400.0), "nan", "nan is out of range (0, 86400]"),
    (hw_tools._positive, "inf", "inf is out of range [0, 1000]"),
    (hw_tools._positive, "x", "'x' is not a number"),
    (experiment_ttc._int(1, 64), "65", "must be in [1, 64]: '65'"),
    (experiment_ttc._seconds, "nan", "must be a finite number of seconds >= 0: 'nan'"),
    (experiment_ttc._positive, "-1", "must be a finite number of seconds >= 0: '-1'"),
    (experiment_ttc._positive, "0", "must be > 0: '0'"),
    (experiments_early._nonneg, "inf", "must be a finite number >= 0: 'inf'"),
    (experiments_early._positive, "0", "must be > 0: '0'"),
    (experiments_early._int_at_least(51), "50", "must be >= 51: '50'"),
    (experiments_early._int_at_least(51), "5.0", "not an integer: '5.0'"),
    (experiment_sensors._number(int, 0, 100000, lo_open=True), "0", "must be > 0: '0'"),
    (experiment_sensors._number(float, 0.0, 1.0), "inf", "not a finite number: 'inf'"),
    (experiment_sensors._number(float, 0.0, 1.0), "1.5", "must be <= 1.0: '1.5'"),
])
def test_each_command_keeps_its_words(conv, text, message):
    assert _error(conv, text) == message


def test_out_file(tmp_path):
    (tmp_path / "d").mkdir()
    (tmp_path / "old.mcap").write_bytes(b"")
    assert out_file(tmp_path / "x.npz", "--out", ".npz") == tmp_path / "x.npz"
    assert out_file(tmp_path / "old.mcap", "--out", ".mcap")  # may be overwritten ...
    for path, suffix, new, words in [
            (tmp_path / "old.mcap", ".mcap", True, "exists"),  # ... unless it must be new
            (tmp_path / "x.png", ".npz", False, "must end in .npz"),
            (tmp_path / "d", None, False, "is a folder"),
            (tmp_path / "no" / "x.npz", ".npz", False, "does not exist"),
            (tmp_path / "x.csv", ".npz", False, "must end in .npz")]:
        with pytest.raises(UsageError, match=words):
            out_file(path, "--out", suffix, new=new)
    if os.path.isdir("/proc"):
        with pytest.raises(UsageError, match="not writable"):
            out_file(Path("/proc/x.npz"), "--out", ".npz")


def test_the_cli_starts_without_numerics():
    """`swerve --help` (and the graph schema behind every command's defaults) loads neither
    numba nor numpy: each costs seconds on a loaded machine, in every command's start."""
    code = ("import sys; from swerve.services.cli import main; main(['--help']); "
            "print(sorted(m for m in ('numba', 'numpy') if m in sys.modules))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip().splitlines()[-1] == "[]"
