from pathlib import Path

import numpy as np
import pytest

from swerve.common.errors import InvalidParameter
from swerve.common.pursuit.game import Game, isaacs_capture_condition
from swerve.common.grid import Grid
from swerve.common.pursuit.partition import initial_partition
from swerve.common.hj.solvers import solve_hjb, solve_hji


def test_fmsl_matches_value_iteration_hji(game):
    grid = Grid(31, 6.0)
    fast = solve_hji(game, grid, method="fmsl")
    slow = solve_hji(game, grid, method="classic")
    assert np.array_equal(np.isfinite(fast.V), np.isfinite(slow.V))
    both = np.isfinite(fast.V)
    assert np.abs(fast.V[both] - slow.V[both]).max() < 0.05  # same equations: stopping error only


def test_fmsl_matches_value_iteration_hjb(game, controls):
    grid = Grid(41, 5.0)
    p0 = initial_partition(game, grid)
    u = p0.u_grid(game, controls)
    d_set = p0.labels == 2
    for reaches in (True, False):
        target = d_set if reaches else p0.labels != 1
        kw = dict(avoid=p0.labels == 0) if reaches else {}
        fast = solve_hjb(game, grid, target, u, evader_reaches=reaches, method="fmsl", **kw)
        slow = solve_hjb(game, grid, target, u, evader_reaches=reaches, method="classic", **kw)
        assert np.array_equal(np.isfinite(fast.V), np.isfinite(slow.V))
        both = np.isfinite(fast.V)
        assert np.abs(fast.V[both] - slow.V[both]).max() < 0.05
        if reaches:
            # only nodes near sigma_2 are touched (30 % of this small box at lam * horizon = 3)
            assert fast.nodes_touched < grid.n ** 2 / 3


def test_head_on_pursuit_time(game):
    """Straight ahead at distance 5 the evader flees and the pursuer closes at vp - ve."""
    grid = Grid(101, 10.0)
    V = solve_hji(game, grid).V
    assert grid.interpolate(V, np.array([0.0, 5.0])) == pytest.approx((5 - game.l) / 1.0, rel=0.06)


def test_box_edge_does_not_leak(game):
    """Enlarging the box (same dx) changes V inside the original box by less than the
    discretization error (the V difference between grids dx and dx/2 at the same place)."""
    small = solve_hji(game, Grid(51, 10.0)).V
    big = solve_hji(game, Grid(71, 14.0)).V[10:61, 10:61]
    fine = solve_hji(game, Grid(101, 10.0)).V[::2, ::2]
    edge_change = np.abs(small - big)
    disc_error = np.abs(small - fine)
    assert np.isfinite(small).all() and np.isfinite(big).all()
    assert np.median(edge_change) <= np.median(disc_error)
    assert edge_change.max() <= disc_error.max()


@pytest.mark.parametrize("l, captures", [pytest.param(0.7, True, marks=pytest.mark.slow),
                                         (0.3, False)])
def test_isaacs_condition_matches_finite_value(l, captures):
    """gamma = 0.9, Isaacs' threshold l* = 0.444 (game.capture_threshold_l): V* finite on the
    whole box exactly when the condition holds."""
    game = Game(2.0, 1.8, 1.0, l)
    assert isaacs_capture_condition(game) is captures
    V = solve_hji(game, Grid(101, 10.0)).V
    assert bool(np.isfinite(V).all()) is captures


RESOLUTION = ("measured (notes/H.md): between l* = 0.444 and the misprinted Eq. 5.9's 0.556 "
              "the V* of grids 101 and 201 (dx 0.2, 0.1) is inf on 99.8 % of the box (the lower "
              "form max_d min_u too, at grid 101); the barrier and its mirror image leave a gap "
              "of 2 (l - l*) = 0.11 at x1 = 0 there, about one cell")


@pytest.mark.slow
@pytest.mark.parametrize("l, captures", [
    (0.62, True), (0.42, False),
    pytest.param(0.5, True, marks=pytest.mark.xfail(strict=True, reason=RESOLUTION))])
def test_isaacs_condition_close_to_the_threshold(l, captures):
    """gamma = 0.9, l* = 0.444: escape just below l* shows at grid 201, capture at l = 0.62;
    l = 0.5 (capture by Isaacs' condition) is beyond what the grid resolves -- a strict xfail, so
    a solver that resolves it makes this fail (the formula itself is pinned in test_game and
    test_barrier)."""
    game = Game(2.0, 1.8, 1.0, l)
    assert isaacs_capture_condition(game) is captures
    V = solve_hji(game, Grid(201, 10.0)).V
    assert bool(np.isfinite(V).all()) is captures


def test_target_must_hold_a_node():
    with pytest.raises(InvalidParameter):
        solve_hji(Game(l=0.1), Grid(20, 10.0))


REFERENCE = Path(__file__).parent / "data" / "hji_reference.npz"


def test_v_star_grid51_universal_line_closed_form(game):
    """Issue 10: on x1 = 0, x2 > l both play straight and V* = (x2 - l) / (vp - ve); at the
    game's own grid 51 the node-set capture disc and the first-order rotation put 0.44 s on it."""
    grid = Grid(51, 10.0)
    V = solve_hji(game, grid).V
    ax = grid.axis
    m = ax > game.l
    err = np.abs(V[25, m] - (ax[m] - game.l) / (game.vp - game.ve))
    assert err.max() <= 0.1


def test_v_star_grid51_against_converged_reference(game):
    """Inner box |x|_inf <= 7 within 3 % (L1) of grid 801 (tests/bench/bench_hji_convergence.py
    --reference rebuilds the file; 13 % before issue 10)."""
    ref = np.load(REFERENCE)
    assert tuple(ref["game"]) == (game.vp, game.ve, game.r, game.l)
    grid = Grid(51, 10.0)
    V = solve_hji(game, grid).V
    X1, X2 = grid.mesh()
    inner = (np.abs(X1) <= 7) & (np.abs(X2) <= 7)
    R = ref["V51"].astype(float)
    l1 = np.abs(V[inner] - R[inner]).sum() / R[inner].sum()
    assert l1 <= 0.03
    assert abs((V[inner] - R[inner]).mean()) <= 0.2  # the bias was +0.74 s


def test_hji_rejects_an_evader_as_fast_as_the_pursuer():
    with pytest.raises(InvalidParameter, match="vp > ve"):
        solve_hji(Game(1.0, 2.0), Grid(51, 10.0))
