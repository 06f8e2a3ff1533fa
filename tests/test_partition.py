import numpy as np
import pytest

from swerve.common.pursuit.digraph import theorem10
from swerve.common.pursuit.feedback import evader_heading, pursuer_optimal_u, switched_u
from swerve.common.grid import Grid
from swerve.common.pursuit.partition import (construct_partition, eq520_partition,
                                             initial_partition,
                                     sigma2_exits_by_dulac, update_partition)
from swerve.common.hj.solvers import solve_hji
from swerve.sim.pursuit_sim import play
from helpers import minimax_errors


def test_update_at_zero_speed_is_p0(game, grid51):
    p0 = initial_partition(game, grid51)
    up = update_partition(game, 0.0, grid51)
    assert np.array_equal(up.partition.labels, p0.labels)


def test_sigma2_grows_monotonically(game):
    grid = Grid(101, 10.0)
    prev = None
    sizes = []
    for ve in (0.0, 0.2, 0.5, 0.8, 1.0, 1.4):
        s2 = update_partition(game, ve, grid).partition.labels == 2
        if prev is not None:
            assert (s2 | prev).sum() == s2.sum()  # contains the previous sigma_2
        prev = s2
        sizes.append(int(s2.sum()))
    assert sizes[-1] > sizes[0]


def test_dulac_bound():
    from swerve.common.pursuit.game import Game
    assert sigma2_exits_by_dulac(Game(2, 1))
    assert not sigma2_exits_by_dulac(Game(1, 1))


@pytest.mark.parametrize("r, l", [(1.0, 0.75), (1.5, 0.5)])
def test_alg4_finds_two_laws(r, l):
    """Example 2: Alg. 4 with the library (5.19) gives sigma_1 = min distance everywhere but the
    discs |x -+ (r, 0)| < r - l, sigma_2 = those discs under max distance -- Eq. 5.20/5.21, the
    P0 `initial_partition` writes down."""
    from swerve.common.pursuit.game import Game
    game, grid = Game(2.0, 1.0, r, l), Grid(51, 10.0)
    p = construct_partition(game, grid)
    assert p.laws == ("min_distance", "max_distance")
    assert np.array_equal(p.labels, eq520_partition(game, grid).labels)
    assert (p.labels == 2).sum() > 0


@pytest.mark.parametrize("A, expect", [
    # Example 3: sigma_1 -> sigma_0, sigma_2 -> sigma_1: nilpotent, all in the capture set
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], (True, True, True)),
    # cyclic: sigma_1 <-> sigma_2
    ([[0, 0, 0], [1, 0, 1], [0, 1, 0]], (True, False, False)),
    # invariant sigma_2 (loop edge)
    ([[0, 0, 0], [1, 0, 0], [0, 0, 1]], (True, False, False)),
    # sigma_2 never reaches sigma_0 and sigma_3 leads into it
    ([[0, 0, 0, 0], [1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 0]], (True, True, False, False)),
])
def test_theorem10(A, expect):
    v = theorem10(np.array(A))
    assert v.in_capture_set == expect
    assert v.nilpotent == bool((np.linalg.matrix_power(np.array(A), len(A)) == 0).all())
    assert v.reasons[0] == "target"
    for i, (ok, why) in enumerate(zip(v.in_capture_set[1:], v.reasons[1:]), start=1):
        if ok:
            assert why == "conditions 1-3 hold"
        else:  # the reason names the failed condition
            assert why != "conditions 1-3 hold"
            assert ("cycle through" in why) is (not v.nilpotent)
            reach = np.linalg.matrix_power(np.array(A) + np.eye(len(A), dtype=int), len(A))
            assert (f"no path from sigma_{i} to sigma_0" in why) == (reach[i, 0] == 0)


def test_theorem10_names_the_partition_it_cannot_leave_through():
    v = theorem10(np.array([[0, 0, 0, 0], [1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 0]]))
    assert v.reasons[3] == ("no path from sigma_3 to sigma_0; sigma_3 can reach sigma_2 which "
                            "cannot reach sigma_0")


@pytest.mark.parametrize("n", [51, 101])
def test_switched_law_captures_from_2_0(game, controls, n):
    """Sec. 6.5.1: with the partition for the true ve, the switched law captures from (2, 0)
    against the evader playing V*'s worst-case heading."""
    grid = Grid(n, 10.0)
    vf = solve_hji(game, grid)
    part = update_partition(game, game.ve, grid).partition
    tr = play(game, np.array([2.0, 0.0]), lambda x: switched_u(x, part, game, controls),
              lambda x: evader_heading(x, vf, game, controls), t_max=60.0)
    assert tr.captured
    assert tr.capture_time < 3 * grid.interpolate(vf.V, [2.0, 0.0])


def test_p0_alone_does_not_capture_from_2_0(game, controls):
    """The control without the update (v_hat = 0) is caught in the sigma_1/sigma_2 cycle the
    dissertation describes (Fig. 6.4 D): the update is what makes capture possible."""
    grid = Grid(51, 10.0)
    vf = solve_hji(game, grid)
    p0 = initial_partition(game, grid)
    tr = play(game, np.array([2.0, 0.0]), lambda x: switched_u(x, p0, game, controls),
              lambda x: evader_heading(x, vf, game, controls), t_max=40.0)
    assert not tr.captured


def test_optimal_pursuer_captures_and_evader_escapes_when_condition_fails(controls):
    from swerve.common.pursuit.game import Game
    game = Game(2.0, 1.0, 1.0, 0.75)
    grid = Grid(201, 10.0)
    vf = solve_hji(game, grid)
    tr = play(game, np.array([2.0, 0.0]), lambda x: pursuer_optimal_u(x, vf, game, controls),
              lambda x: evader_heading(x, vf, game, controls), t_max=30.0)
    assert tr.captured and tr.capture_time == pytest.approx(grid.interpolate(vf.V, [2, 0]),
                                                            rel=0.25)
    fast = Game(2.0, 1.8, 1.0, 0.3)  # Eq. 5.9 fails
    g2 = Grid(101, 10.0)
    vf2 = solve_hji(fast, g2)
    tr2 = play(fast, np.array([2.0, 0.0]), lambda x: pursuer_optimal_u(x, vf2, fast, controls),
               lambda x: evader_heading(x, vf2, fast, controls), t_max=30.0)
    assert not tr2.captured


def test_example3_adjacency_and_theorem10(game, grid51, controls):
    """Example 3: P0 with f_E = 0 gives sigma_1 -> sigma_0 and sigma_2 -> sigma_1 only. With the
    true ve, P0 fails Theorem 10 and the updated partition passes it."""
    from swerve.common.pursuit.digraph import adjacency
    p0 = initial_partition(game, grid51)
    A0 = adjacency(p0, game.with_ve(0.0), controls)
    assert A0.tolist() == [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
    assert all(theorem10(A0).in_capture_set)
    # With the true ve the evader can force sigma_1 -> sigma_2 (criterion 3, Prop. 4: the
    # update's reach set is not empty), closing the cycle sigma_1 <-> sigma_2. The one-step
    # adjacency estimate cannot show that edge at grid 51 (no cell has four corners in the
    # discs of radius r - l = 0.25); before issue 10 the test leaned on 38 "invariant" sigma_1
    # nodes the HJB found at lam * horizon = 1.5 and no longer finds at 3.
    A = adjacency(p0, game, controls)
    up = update_partition(game, game.ve, grid51)
    assert ((up.partition.labels == 2) & (p0.labels == 1)).any()
    A[1, 2] = 1
    assert not any(theorem10(A).in_capture_set[1:])
    up = up.partition
    assert all(theorem10(adjacency(up, game, controls)).in_capture_set)


def test_runtime_p0_is_alg4(game, grid51):
    p0 = initial_partition(game, grid51)
    assert p0.laws == ("min_distance", "max_distance")
    assert np.array_equal(p0.labels, construct_partition(game, grid51).labels)
    assert np.array_equal(p0.labels, eq520_partition(game, grid51).labels)
    assert not p0.labels.flags.writeable  # cached: shared by every update


def test_update_rejects_an_evader_as_fast_as_the_pursuer(game, grid51):
    from swerve.common.errors import InvalidParameter
    with pytest.raises(InvalidParameter, match="ve_hat < vp"):
        update_partition(game, game.vp, grid51)


@pytest.mark.parametrize("x0", [(1.26, -0.16), (0.07, -1.27), (-2.15, -0.14)])
def test_minimax_pursuer_captures_near_the_pursuer(game, controls, x0):
    """Issue 10 item 6: three of the 6/200 starts the minimax pursuer of grid 51 did not capture
    in 60 s (V* smeared behind the pursuer: the evader crossed its barrier every loop, V* along
    the game rising 5.6 -> 7.3 s each time). With V* from the issue-10 solver all are captured.
    This checks capture only (the bound below is loose on purpose): near the pursuer grid 51
    cannot resolve the barrier's end at the capture disc and a game may lose a loop (3.1 s);
    the capture *times* are checked at grid 201 by
    test_minimax_capture_times_agree_with_v_star_near_the_pursuer."""
    grid = Grid(51, 10.0)
    vf = solve_hji(game, grid)
    tr = play(game, np.array(x0), lambda x: pursuer_optimal_u(x, vf, game, controls),
              lambda x: evader_heading(x, vf, game, controls), t_max=60.0)
    assert tr.captured
    v = grid.interpolate(vf.V, np.array(x0))
    assert abs(tr.capture_time - v) <= 0.5 * v


def _near_starts(game, count: int = 16) -> list:
    """Uniform starts in [-3, 3]^2 outside the capture disc (seed 0; bench_minimax's draw)."""
    rng = np.random.default_rng(0)
    starts = []
    while len(starts) < count:
        x = rng.uniform(-3.0, 3.0, 2)
        if np.hypot(*x) > game.l:
            starts.append(x)
    return starts


MINIMAX_TOL_S = 0.5  # 5 plant periods; measured max 0.44 s over 36 smooth starts at grid 201
MINIMAX_L1 = 0.05  # measured 3.1 % (python tests/bench/bench_minimax.py 40 201 3)
@pytest.mark.slow
def test_minimax_capture_times_agree_with_v_star_near_the_pursuer(game, controls):
    """Issue 10 item 6 / Fig. 6.5 case (i): both players minimax on V*, starts near the pursuer
    ([-3, 3]^2, where session 3 measured L1 64 % at grid 51). Measured (bench_minimax.py): at
    grid 51 and 101 the barrier's end at the capture disc is not resolved (dx 0.4 / 0.2 against
    l = 0.75): the evader slips past at |x| ~ 0.77-0.82 and the game loses a loop (+3.1 s and
    more), or the evader's own V* walks it into capture (-2.5 s); at grid 201 the capture time
    is V*(x0) within 0.5 s (5 periods) at every start away from a jump of V*, L1 <= 5 %.
    Grid 51 fails this (L1 ~ 60 %)."""
    rows, left_out = minimax_errors(game, controls, 201, _near_starts(game))  # both on V*(201)
    assert len(rows) >= 12, left_out
    err = np.array([r[0] for r in rows])
    v = np.array([r[1] for r in rows])
    assert np.all(np.abs(err) <= MINIMAX_TOL_S), list(zip(err.round(2), v.round(2)))
    assert np.abs(err).sum() / v.sum() <= MINIMAX_L1


# Case (i)'s stated tolerance against the converged V* (issue 10 item 6): 7.5 plant periods, a
# quarter of a lost loop (2 pi r / vp = 3.1 s). Measured: here (13 smooth starts of 16) max
# 0.54 s, L1 3.6 % at grids 51 and 101 alike; over 36 smooth starts in [-3, 3]^2 against grid
# 801's V* max 0.54 s, p95 0.47 s, L1 4.2 % (python tests/bench/bench_minimax.py 40 51 101
# --refined); in the Fig. 6.5 batch (grid 101 refined) max 0.57 s over the 144 smooth starts
# within |x0| <= 3. The capture time is read at the plant's 0.1 s ticks (+0.05 s on average).
MINIMAX_REFINED_TOL_S = 0.75
MINIMAX_REFINED_L1 = 0.06


@pytest.mark.slow
@pytest.mark.parametrize("n", [51, 101])
def test_minimax_capture_times_with_the_refined_v_star_near_the_pursuer(game, controls, n):
    """Issue 10 item 6 / Fig. 6.5 case (i) at the game's grids (51; 101 = evader_grid, the V*
    of the batch, the evader service and the case-(i) pursuer: services/pursuit/value_cache):
    both players minimax on nested.solve_hji_refined's V* (the grid, dx 0.1 on |x|_inf <= 5.2
    and dx 0.05 on 3.6, coupled both ways) capture within MINIMAX_REFINED_TOL_S of the converged
    V*(x0) (grid 801's, at its grid-101 nodes: tests/data/hji_reference.npz) from every smooth
    start in [-3, 3]^2, L1 <= MINIMAX_REFINED_L1. On the grid alone they are off by up to 26 s
    (grid 51, L1 55 %) and 17 s (grid 101, 45 %): the barrier's end at the capture disc, which
    dx = 0.4 or 0.2 does not resolve."""
    from pathlib import Path
    data = np.load(Path(__file__).parent / "data" / "hji_reference.npz")
    rows, left_out = minimax_errors(game, controls, n, _near_starts(game), refined=True,
                                    reference=(Grid(101, 10.0), data["V101"]))
    assert len(rows) >= 12, left_out
    err = np.array([r[0] for r in rows])
    v = np.array([r[1] for r in rows])
    assert np.all(np.abs(err) <= MINIMAX_REFINED_TOL_S), list(zip(err.round(2), v.round(2)))
    assert np.abs(err).sum() <= MINIMAX_REFINED_L1 * v.sum()
