"""`swerve experiment time-to-capture` (issue 11): the file contract, determinism across worker
counts, the partition cache, case (i) against V*, and bad input."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from helpers import run_cli
from swerve.common.grid import Controls, Grid
from swerve.common.pursuit.game import Game
from swerve.sim import pursuit_ttc as T

GRID, EVADER_GRID, T_MAX = 41, 51, 30.0


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """One cache for the module: V* (grid 51: about 0.2 s) solved once, in-process; the CLI runs
    load it from there."""
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def vf(cache):
    from swerve.services.pursuit.value_cache import cached_value

    return cached_value(Game(), Grid(EVADER_GRID, 10.0), Controls(), cache)


def _params(**kw) -> T.TTCParams:
    base = dict(grid=GRID, evader_grid=EVADER_GRID, t_max=T_MAX, seed=7, latency="0.0")
    base.update(kw)
    return T.TTCParams(**base)


def _swerve(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "swerve.services.cli", *args],
                          capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def run50(tmp_path_factory, vf, cache):
    """A 50-game run of all four cases on a small grid, two workers (seconds: the batch path)."""
    out = tmp_path_factory.mktemp("ttc") / "out"
    r = _swerve("experiment", "time-to-capture", "--games", "50", "--seed", "7",
                "--grid", str(GRID), "--evader-grid", str(EVADER_GRID), "--t-max", str(T_MAX),
                "--update-latency", "0", "--workers", "2", "--cache", str(cache),
                "--out", str(out))
    assert r.returncode == 0, r.stderr
    return out, r


@pytest.mark.e2e  # the CLI in a process of its own, with two worker processes
@pytest.mark.batch  # a batch of games, not real time: make test's first phase
def test_the_file_contract(run50):
    out, _ = run50
    assert sorted(p.name for p in out.iterdir()) == ["diff.png", "fig6_5.png", "i_vs_vstar.png",
                                                     "summary.json", "ttc.npz"]
    d = np.load(out / "ttc.npz")
    assert sorted(d.files) == ["params", "ttc_i", "ttc_ii", "ttc_iii", "ttc_ip", "x0"]
    assert d["x0"].shape == (50, 2)
    assert np.all(np.hypot(*d["x0"].T) > 0.75) and np.all(np.abs(d["x0"]) <= 10.0)
    for c in T.CASES:
        t = d[f"ttc_{c}"]
        assert t.shape == (50,) and t.dtype == np.float64
        assert np.all((t > 0) & ((t <= T_MAX + 1e-9) | np.isinf(t)))
    params = json.loads(str(d["params"]))
    assert params["seed"] == 7 and params["grid"] == GRID and params["complete"] is True
    assert params["version"] == 1 and params["zeta"] == 0.3 and params["kf_gamma"] == 10.0
    s = json.loads((out / "summary.json").read_text())
    for key in ("games", "cases", "l1_ii_vs_i_pct", "l1_iii_vs_i_pct", "l1_ip_vs_i_pct",
                "l1_ii_vs_ip_pct", "captured_pct", "capture_mismatch_iii_vs_i_pct", "wall_s",
                "games_per_s", "update_latency"):
        assert key in s, key
    assert s["games"] == 50 and s["complete"] is True and s["cases"] == list(T.CASES)
    ti, tii = d["ttc_i"], d["ttc_ii"]
    both = np.isfinite(ti) & np.isfinite(tii)
    assert s["l1_ii_vs_i_pct"] == pytest.approx(
        100 * np.abs(tii[both] - ti[both]).sum() / ti[both].sum())
    assert s["captured_pct"]["i"] == pytest.approx(100 * np.mean(np.isfinite(ti)))
    assert s["capture_mismatch_iii_vs_i_pct"] == pytest.approx(
        100 * np.mean(np.isfinite(d["ttc_iii"]) != np.isfinite(ti)))


@pytest.mark.e2e  # the CLI's run (two workers) against one worker and three
@pytest.mark.batch  # a batch of games, not real time: make test's first phase
def test_worker_counts_and_chunks_do_not_change_results(run50, vf):
    """Each game depends only on (seed, k): one worker in-process (chunks of 7 games) and three
    workers (chunks of 4) give every capture time of the two-worker CLI run, exactly."""
    out, _ = run50
    d = np.load(out / "ttc.npz")
    p = _params()
    one = dict(T.run_games(p, vf, 50, T.CASES, workers=1, chunk=7))
    assert sorted(one) == list(range(50))
    for k in range(50):
        assert np.allclose(T.draw_x0(p, k), d["x0"][k])
        for c in T.CASES:
            assert one[k][c] == d[f"ttc_{c}"][k], (k, c)
    three = dict(T.run_games(p, vf, 12, ("ii", "iii"), workers=3, chunk=4))
    assert three == {k: {c: one[k][c] for c in ("ii", "iii")} for k in range(12)}


def test_the_batch_plays_the_services_code_path(vf):
    """The lockstep batch (numba kernels + the services' filterpy estimator) against Player,
    which calls the services' own functions tick by tick (feedback.evader_heading,
    pursuer_optimal_u, switched_u, SpeedEstimator, rk4_hold): the same capture times and the
    same state and controls at every tick (bit for bit), in every case, on a sample of the
    games (that the CLI's run plays the batch's games: the two tests above, e2e)."""
    player = T.Player(_params(), vf)
    traces = {(k, c): [] for k in (0, 31) for c in T.CASES}
    got = T.Batch(T.Player(_params(), vf)).play([0, 31], T.CASES, traces=traces)
    for k in (0, 31):
        for c in T.CASES:
            want: list = []
            assert player.play(k, c, trace=want) == got[k][c], (k, c)
            assert traces[(k, c)] == want, (k, c)  # every tick's state and controls, exactly


@pytest.mark.slow
def test_spawned_workers_play_the_same_games(run50, vf):
    """From a process with other threads the workers are spawned, not forked (a fork copies
    locks those threads hold: a forked worker hung in the full suite); same games either way."""
    out, _ = run50
    d = np.load(out / "ttc.npz")
    got = dict(T.run_games(_params(), vf, 6, ("i", "iii"), workers=2, chunk=3, context="spawn"))
    assert got == {k: {c: d[f"ttc_{c}"][k] for c in ("i", "iii")} for k in range(6)}


@pytest.mark.slow
def test_the_batch_plays_the_services_code_path_at_full_size(tmp_path):
    """As above at the run's own sizes (grid 51, V* grid 101, t_max 60, latency model) on 12
    games x 4 cases, with the service's update path (a PartitionUpdater per game on the rounded
    v_hat) and the exact v_hat (quantum 0) on 2 games x (ii, iii)."""
    from swerve.services.pursuit.value_cache import cached_value

    vf = cached_value(Game(), Grid(101, 10.0), Controls(), tmp_path)
    p = T.TTCParams(seed=3, latency="model", latency_table=((0.1, 0.001), (1.0, 0.01),
                                                             (1.98, 0.3)))
    player = T.Player(p, vf)
    got = T.Batch(player).play(range(12), T.CASES)
    for k in range(12):
        for c in T.CASES:
            assert player.play(k, c) == got[k][c], (k, c)
    service = T.Player(p, vf)
    service.source = T.PartitionSource(service.game, service.grid, service.controls,
                                       p.vhat_quantum, memo=False)
    exact = T.Player(dataclasses.replace(p, vhat_quantum=0.0), vf)
    for k in range(2):
        for c in ("ii", "iii"):
            assert service.play(k, c) == got[k][c], (k, c)
            assert exact.play(k, c) == got[k][c], (k, c)


def test_cached_partitions_give_the_uncached_capture_times(vf):
    """The memo under the v_hat quantum returns what computing the partition for the same
    quantised v_hat returns (a memo that handed out a wrong or mutated partition changes the
    games), and the quantum is the only thing that separates it from the exact service path."""
    class NoMemo(dict):
        def __setitem__(self, key, value) -> None:  # every update computed afresh
            pass

    cached = T.Player(_params(vhat_quantum=0.01), vf)
    fresh = T.Player(_params(vhat_quantum=0.01), vf)
    fresh.source.memo = NoMemo()
    a = T.Batch(cached).play(range(4), ("ii", "iii"))
    assert a == T.Batch(fresh).play(range(4), ("ii", "iii"))
    assert cached.source.computed < fresh.source.computed / 5
    service = T.Player(_params(t_max=12.0), vf)  # the control-update service's path: a
    service.source = T.PartitionSource(service.game, service.grid, service.controls, 0.01,
                                       memo=False)  # PartitionUpdater per game, rounded v_hat
    exact = T.Player(_params(vhat_quantum=0.0, t_max=12.0), vf)  # exact v_hat, no rounding
    for k in (0, 2):
        for c in ("ii", "iii"):
            want = a[k][c] if a[k][c] <= 12.0 else math.inf
            assert service.play(k, c) == want, (k, c)
            assert exact.play(k, c) == want, (k, c)
    assert exact.source.computed > 50 and service.source.computed > 5
    from swerve.common.pursuit.partition import update_partition
    for v in (0.503, 1.0, 1.4949, 1.97):  # the memo's second answer is the computed one
        want = update_partition(cached.game, cached.source.key(v), cached.grid).partition
        assert (want.labels == T.initial_partition(cached.game, cached.grid).labels).sum() \
            < want.labels.size or v < 0.6
        for _ in range(2):
            assert np.array_equal(cached.source.get(v)[0].labels, want.labels), v


CASE_I_TOL = 0.10  # relative, plus one period dT


def test_case_i_agrees_with_v_star_at_a_few_starts(vf):
    """Case (i), both minimax on V*: the capture time is V*(x0) (Sec. 5.3) within 10 % + one
    period, at starts in front of and beside the pursuer away from the barrier's jump, two of
    them on the finer grid near the pursuer (the batch, and Player on three of them)."""
    p = _params()
    starts = np.array([(0.0, 5.0), (4.0, 4.0), (-6.0, 2.0), (3.0, -6.0), (0.0, -8.0),
                       (0.0, 2.0), (-2.0, 3.0)])
    assert vf.pick(starts[-1]) is vf.fine and vf.pick(starts[2]) is vf.coarse
    player = T.Player(p, vf)
    got = T.Batch(player).play(range(len(starts)), ("i",), x0s=starts)
    for k, x0 in enumerate(starts):
        v = vf.value(x0)
        t = got[k]["i"]
        assert math.isfinite(v) and abs(t - v) <= CASE_I_TOL * v + p.dT, (x0, t, v)
    for k in (0, 3, 6):
        assert player.play(k, "i", x0=starts[k]) == got[k]["i"]


@pytest.mark.parametrize("args", [
    ["--games", "0"], ["--games", "-3"], ["--cases", "i,iv"], ["--update-latency", "-1"],
    ["--update-latency", "fast"], ["--latency-sweep", "0,-0.5"], ["--t-max", "0"],
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, args):
    out = tmp_path / "o"
    r = run_cli(["experiment", "time-to-capture", *args, "--out", str(out)])  # parsing only
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "error" in r.stderr, r.stderr
    assert not out.exists()


def test_the_cli_knows_the_simulations_cases():
    from swerve.services import experiment_ttc

    assert experiment_ttc.CASES == T.CASES


def test_a_non_empty_or_unwritable_out_is_refused(tmp_path):
    (tmp_path / "old.txt").write_text("x")
    for out in (tmp_path, Path("/proc/ttc")):
        r = run_cli(["experiment", "time-to-capture", "--games", "5", "--out", str(out)])
        assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.txt"]


@pytest.mark.e2e
@pytest.mark.batch  # a batch of games, not real time: make test's first phase
def test_ctrl_c_keeps_the_games_done(tmp_path, vf, cache):
    """SIGINT mid-run: exit 130, the files hold the games finished so far, `complete: false`."""
    import signal
    import time

    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "swerve.services.cli", "experiment",
                             "time-to-capture", "--games", "100000", "--grid", str(GRID),
                             "--evader-grid", str(EVADER_GRID), "--t-max", str(T_MAX),
                             "--update-latency", "0", "--workers", "2", "--cache", str(cache),
                             "--out", str(out)], stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 300
        while not (out / "summary.json").exists() and time.monotonic() < deadline:
            time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    s = json.loads((out / "summary.json").read_text())
    d = np.load(out / "ttc.npz")
    assert s["complete"] is False and 0 < s["games"] < 100000
    assert json.loads(str(d["params"]))["complete"] is False
    assert all(d[f"ttc_{c}"].shape == (s["games"],) for c in T.CASES)
    assert "interrupted" in err


def test_an_interrupt_before_the_first_game_is_exit_130_not_a_traceback(tmp_path, vf, cache,
                                                                        monkeypatch):
    """Ctrl-C before any game ended: the files hold 0 games and the last line says so (the
    summary's captured_pct is None then; its %-format raised TypeError, a traceback and exit 1
    -- seen on a SIGTERM to a starting batch)."""
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
        yield  # a generator, like run_games

    monkeypatch.setattr(T, "run_games", interrupted)
    r = run_cli(["experiment", "time-to-capture", "--games", "5", "--grid", str(GRID),
                 "--evader-grid", str(EVADER_GRID), "--t-max", str(T_MAX), "--cache", str(cache),
                 "--out", str(tmp_path / "o")])
    assert r.returncode == 130, r.stderr
    assert "keeping 0 games" in r.stderr and "Traceback" not in r.stderr
    assert "0 games (incomplete)" in r.stdout and "captured: i -" in r.stdout
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["games"] == 0 and s["complete"] is False


def test_a_run_in_process_gives_back_the_signal_handlers(tmp_path, vf, cache):
    """Called as a library (the test suite's process), the run installs its SIGINT/SIGTERM
    handlers for its own time only: left behind, the SIGTERM one was inherited by workers
    forked later, which then ignored pool.terminate() (a full-suite hang, session 4)."""
    import signal

    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    r = run_cli(["experiment", "time-to-capture", "--games", "2", "--grid", str(GRID),
                 "--evader-grid", str(EVADER_GRID), "--t-max", str(T_MAX), "--update-latency",
                 "0", "--workers", "1", "--cache", str(cache), "--out", str(tmp_path / "o")])
    assert r.returncode == 0, r.stderr
    assert {s: signal.getsignal(s) for s in before} == before
