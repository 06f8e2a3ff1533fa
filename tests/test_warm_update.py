"""The warm-started update (issue 10 item 7, the control solved recursively): the same
partitions as the cold update_partition, for less work."""

import numpy as np
import pytest

from swerve.common.errors import InvalidParameter
from swerve.common.grid import Grid
from swerve.common.hj.solvers import solve_hjb
from swerve.common.pursuit.game import Game
from swerve.common.pursuit.partition import (SIGMA0, SIGMA2, PartitionUpdater, _sigma1_u,
                                             ahead_window, initial_partition, update_partition,
                                             ve_hat_for_update)

# |V_warm - V_cold| bound: both stop when no node moves by more than eps = 1e-4 s, which leaves
# each within 5 eps of the converged fixed point (measured: 1.8e-4 / 4.3e-4 s at grid 51 for
# cold / warm, 5e-4 / 1e-3 s at 201, against eps = 1e-9); 10 eps covers both.
TOL_S = 1e-3
# estimates as a game produces them: a rise from a poor start, then noise about ve = 1, with
# falls (cold or from a kept lower value), repeats (reused) and jumps
SEQUENCE = (0.4, 0.7, 1.3, 1.0, 1.02, 0.98, 1.01, 1.01, 0.99, 1.05, 0.97, 1.1, 0.6, 1.0, 1.03)


def test_warm_updates_equal_the_cold_ones(game, grid51):
    upd = PartitionUpdater(game, grid51)
    warm_evals = cold_evals = 0
    for ve in SEQUENCE:
        cold = update_partition(game, ve, grid51)
        warm = upd.update(ve)
        assert np.array_equal(warm.partition.labels, cold.partition.labels), ve
        Vw, Vc = warm.value.V, cold.value.V
        assert np.array_equal(np.isfinite(Vw), np.isfinite(Vc)), ve
        f = np.isfinite(Vc)
        assert np.max(np.abs(Vw[f] - Vc[f])) <= TOL_S, ve
        if warm.value.warm:
            warm_evals += warm.value.iterations
            cold_evals += cold.value.iterations
    assert upd.counts["warm"] >= 9 and upd.counts["reused"] == 2, upd.counts
    # the point of it: the warm starts evaluate far fewer nodes than the cold solves
    assert warm_evals < 0.8 * cold_evals, (warm_evals, cold_evals)


def test_a_start_above_the_solution_is_detected_and_solved_cold(game, grid51):
    """The previous values of a *larger* ve are an upper bound: the sweeps from them would stop
    at a fixed point above the least one. fmsl_from sees a value fall and the solve goes cold."""
    p0 = initial_partition(game, grid51)
    u = _sigma1_u(game, grid51, __import__("swerve.common.grid", fromlist=["Controls"]).Controls(),
                  p0)
    kw = dict(avoid=p0.labels == SIGMA0, evader_reaches=True)
    d_set = p0.labels == SIGMA2
    high = solve_hjb(game.with_ve(1.2), grid51, d_set, u, **kw)
    low = solve_hjb(game.with_ve(1.0), grid51, d_set, u, **kw)
    from_high = solve_hjb(game.with_ve(1.0), grid51, d_set, u, start=high, **kw)
    assert not from_high.warm
    assert np.array_equal(from_high.V, low.V)
    from_low = solve_hjb(game.with_ve(1.2), grid51, d_set, u, start=low, **kw)
    assert from_low.warm
    f = np.isfinite(high.V)
    assert np.array_equal(np.isfinite(from_low.V), f)
    assert np.max(np.abs(from_low.V[f] - high.V[f])) <= TOL_S


def test_the_updater_keeps_a_bounded_spread_ladder(game):
    """keep bounds the kept updates; the one dropped is the closest in ve_hat to another (the
    newest and the lowest stay), so the ladder stays spread over the estimates seen."""
    upd = PartitionUpdater(game, Grid(31, 10.0), keep=4)
    for ve in (0.5, 0.9, 1.3, 1.31, 1.32, 1.33):
        upd.update(ve)
    kept = sorted(u.ve_hat for u in upd._kept)
    assert len(kept) == 4 and kept[0] == 0.5 and 1.33 in kept and 0.9 in kept, kept


def test_a_falling_estimate_starts_warm_from_the_ladder_below(game, grid51):
    """Issue 10 (session 4): falls went cold once every kept estimate lay above (the oldest
    were dropped first). With the ladder a fall below the recent estimates starts from the
    kept value just below it, and equals the cold update."""
    upd = PartitionUpdater(game, grid51, keep=6)
    for ve in (0.5, 0.8, 1.0, 1.1, 1.2, 1.22, 1.24, 1.26, 1.28, 1.3):
        upd.update(ve)
    assert 0.8 in [u.ve_hat for u in upd._kept] or 1.0 in [u.ve_hat for u in upd._kept]
    warm = upd.update(1.05)
    assert upd.last_start == "warm" and upd.counts["cold_below"] == 0, upd.counts
    cold = update_partition(game, 1.05, grid51)
    assert np.array_equal(warm.partition.labels, cold.partition.labels)
    assert upd.update(0.3).value is not None and upd.last_start == "cold"
    assert upd.counts["cold_below"] == 1


def test_the_speed_the_update_assumes_is_clamped_quantised_and_says_so(game):
    from swerve.common.errors import InvalidParameter
    from swerve.common.pursuit.partition import (ABOVE, BELOW, INSIDE, VE_HAT_QUANTUM,
                                                 ve_hat_for_update)
    assert VE_HAT_QUANTUM == 0.01
    assert ve_hat_for_update(1.004, game) == (1.0, INSIDE)
    assert ve_hat_for_update(1.006, game) == (1.01, INSIDE)
    assert ve_hat_for_update(2.36, game) == (0.99 * game.vp, ABOVE)  # the session-3 overshoot
    assert ve_hat_for_update(1.976, game) == (0.99 * game.vp, INSIDE)  # rounds to the top
    assert ve_hat_for_update(-0.2, game) == (0.0, BELOW)
    assert ve_hat_for_update(1.7, game, ve_hat_max=1.5) == (1.5, ABOVE)
    assert ve_hat_for_update(1.2345, game, quantum=0.0) == (1.2345, INSIDE)
    for bad in (float("nan"), float("inf")):
        with pytest.raises(InvalidParameter, match="finite"):
            ve_hat_for_update(bad, game)
    with pytest.raises(InvalidParameter, match="ve_hat_max"):
        ve_hat_for_update(1.0, game, ve_hat_max=game.vp)


def test_a_few_falls_from_a_smaller_speed_stay_warm_and_equal_the_cold_update(game, grid51):
    """The operator is not exactly monotone in ve (a node's step shrinks as ve grows): from
    ve 1.38 three values fall on the way to 1.4. Session 3 then solved cold as well (twice the
    work: 16-38 such fall-backs per default run, 117-142 ms median each at load 5-16); the few
    falls are let through (kernels.fmsl_from) and the result is the cold one."""
    upd = PartitionUpdater(game, grid51)
    upd.update(1.38)
    warm = upd.update(1.4)
    assert upd.last_start == "warm" and 0 < warm.value.falls <= 32, warm.value.falls
    assert upd.counts["warm_with_falls"] == 1 and upd.counts["fell_back"] == 0
    cold = update_partition(game, 1.4, grid51)
    assert np.array_equal(warm.partition.labels, cold.partition.labels)
    f = cold.value.finite
    assert np.array_equal(warm.value.finite, f)
    assert np.max(np.abs(warm.value.V[f] - cold.value.V[f])) <= TOL_S


@pytest.fixture
def direct_kernel():
    """Switch the fixed-law modes to session 4's direct evaluation (solvers.FOOT_TABLES = 0)
    for the duration of a with-block."""
    import contextlib

    from swerve.common.hj import solvers

    @contextlib.contextmanager
    def switch():
        solvers.FOOT_TABLES = 0
        try:
            yield
        finally:
            solvers.FOOT_TABLES = 1
    return switch


def test_the_foot_tables_give_the_direct_values_bit_for_bit_with_fewer_evaluations(
        game, grid51, direct_kernel):
    """kernels.feet_row / hjb_table_update replay hjb_update's arithmetic and skip only the
    evaluations of nodes that do not read a change (issue 10 item 7, session 5): cold, warm
    and the avoiding mode (Eq. 5.33, Edge.TARGET) give the same floats as the direct kernel."""
    p0 = initial_partition(game, grid51)
    u = _sigma1_u(game, grid51, __import__("swerve.common.grid", fromlist=["Controls"]).Controls(),
                  p0)
    kw = dict(avoid=p0.labels == SIGMA0, evader_reaches=True)
    d_set = p0.labels == SIGMA2
    fewer = 0
    for ve in (0.5, 1.0, 1.3, 1.9):
        g = game.with_ve(ve)
        tab = solve_hjb(g, grid51, d_set, u, **kw)
        warm_tab = solve_hjb(g, grid51, d_set, u, start=solve_hjb(game.with_ve(ve - 0.05),
                                                                  grid51, d_set, u, **kw), **kw)
        avoid_tab = solve_hjb(g, grid51, ~d_set, u, evader_reaches=False)
        with direct_kernel():
            direct = solve_hjb(g, grid51, d_set, u, **kw)
            warm_direct = solve_hjb(g, grid51, d_set, u, start=solve_hjb(
                game.with_ve(ve - 0.05), grid51, d_set, u, **kw), **kw)
            avoid_direct = solve_hjb(g, grid51, ~d_set, u, evader_reaches=False)
        assert np.array_equal(tab.z, direct.z), ve
        assert np.array_equal(tab.touched, direct.touched), ve
        assert warm_tab.warm and warm_direct.warm
        assert np.array_equal(warm_tab.z, warm_direct.z), ve
        assert np.array_equal(avoid_tab.z, avoid_direct.z), ve
        assert tab.iterations <= direct.iterations and warm_tab.iterations <= warm_direct.iterations
        fewer += tab.iterations < direct.iterations
    assert fewer >= 3


def test_the_window_ahead_lists_the_quanta_above_then_below_each_ascending():
    assert ahead_window(1.0, 0.03, 1.98) == [1.01, 1.02, 1.03, 0.97, 0.98, 0.99]
    # clipped to [0, top]; each the float ve_hat_for_update gives for its quantum
    game = Game(2.0, 1.0, 1.0, 0.75)
    got = ahead_window(0.01, 0.05, 0.04)
    assert got == [0.02, 0.03, 0.04, 0.0]
    for v in got:
        assert ve_hat_for_update(v + 0.004, game, 0.04)[0] == v
    assert ahead_window(1.0, 0.0, 1.98) == []
    for bad in (-0.1, float("nan")):
        with pytest.raises(InvalidParameter):
            ahead_window(1.0, bad, 1.98)


def test_updates_computed_ahead_answer_the_estimates_unchanged_and_counted_apart(game, grid51):
    """The service's idle-time work (services/pursuit/control_update): updates computed before
    their estimate are kept like the others but are not how an estimate's update started; an
    estimate that lands on one is `reused` and an `ahead_hit`, with the cold update's labels."""
    upd = PartitionUpdater(game, grid51, keep=64)
    upd.update(1.0)
    before = dict(upd.counts)
    for v in ahead_window(1.0, 0.05, 1.98):
        upd.update(v, ahead=True)
    assert upd.counts == {**before, "ahead": 10} and upd.last_start == "cold"  # the first's
    for ve in (1.03, 0.97, 1.03, 1.2):
        got = upd.update(ve)
        assert np.array_equal(got.partition.labels,
                              update_partition(game, ve, grid51).partition.labels), ve
    assert upd.counts["reused"] == 3 and upd.counts["ahead_hits"] == 2, upd.counts
    assert upd.last_start == "warm"


def test_the_window_ahead_stops_at_the_largest_speed_the_update_is_asked():
    """top = 0.99 vp is 2.9699999999999998 for vp = 3 and ve_hat_for_update gives it for every
    estimate near it: the window does not list 2.97 (297 * 0.01), which no estimate maps to."""
    game3 = Game(3.0, 1.0, 1.0, 0.75)
    from swerve.common.pursuit.partition import ve_hat_top
    top = ve_hat_top(game3)
    got = ahead_window(2.95, 0.05, top)
    assert max(got) <= top and 2.97 not in got, got
    assert {ve_hat_for_update(v, game3)[0] for v in got} == set(got)
