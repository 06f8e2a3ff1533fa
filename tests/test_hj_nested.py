"""common/hj/nested: V* on nested grids (alternating Schwarz rounds) against the universal line's
closed form, and the coupling of the grids."""

import numpy as np
import pytest

from swerve.common.errors import InvalidParameter
from swerve.common.grid import Controls, Grid
from swerve.common.hj.nested import solve_hji_nested, solve_hji_refined
from swerve.common.pursuit.game import Game

GAME = Game(vp=2.0, ve=1.0, r=1.0, l=0.3)   # well above Isaacs' 0.128: a wide capture channel
LEVELS = (Grid(51, 10.0), Grid(101, 2.5))    # dx 0.4 outside, 0.05 in [-2.5, 2.5]^2


@pytest.fixture(scope="module")
def nested():
    return solve_hji_nested(GAME, LEVELS, Controls())


def test_universal_line_is_exact_on_the_nested_grids(nested):
    """On the positive x2 axis V* = (x2 - l) / (vp - ve): the pursuer drives straight at the
    evader, which flees straight ahead. The fine grid holds it to the solver tolerance, the
    coarse grid outside continues it with slope 1 / (vp - ve)."""
    for x2 in (0.6, 1.0, 2.0):
        assert nested.value((0.0, x2)) == pytest.approx((x2 - GAME.l) / (GAME.vp - GAME.ve),
                                                        abs=0.02)
    assert nested.pick((0.0, 1.0)) is nested.fine and nested.pick((0.0, 4.0)) is nested.coarse
    assert nested.value((0.0, 6.0)) == pytest.approx(6.0 - GAME.l, abs=0.2)   # dx 0.4 there
    assert all(vf.finite.all() for vf in nested.levels)


def test_held_nodes_carry_the_other_grids_values(nested):
    """Where the grids overlap the coarse grid's held nodes hold the fine values and the fine
    ring the coarse ones (to the rounds' tolerance and the interpolation)."""
    c, f = nested.coarse, nested.fine
    for x in ((1.6, 0.0), (0.0, -1.6), (-1.2, 1.2)):   # coarse nodes held from the fine grid
        assert c.grid.interpolate(c.V, np.array(x)) == pytest.approx(
            f.grid.interpolate(f.V, np.array(x)), abs=0.02)
    for x in ((2.5, 0.0), (0.0, -2.5), (-2.5, 2.5)):   # the fine ring, from the coarse grid
        assert f.grid.interpolate(f.V, np.array(x)) == pytest.approx(
            c.grid.interpolate(c.V, np.array(x)), abs=0.02)
    assert nested.rounds >= 2 and nested.history[-1][0] < 1e-3


def test_nested_bad_input():
    with pytest.raises(InvalidParameter):
        solve_hji_nested(GAME, (Grid(51, 10.0),))
    with pytest.raises(InvalidParameter):
        solve_hji_nested(GAME, (Grid(51, 2.5), Grid(51, 10.0)))
    with pytest.raises(InvalidParameter):
        solve_hji_nested(GAME, LEVELS, reach=0.5)
    with pytest.raises(InvalidParameter):
        solve_hji_nested(Game(vp=1.0, ve=1.0, r=1.0, l=0.3), LEVELS)


PURSUIT = Game()  # Sec. 6.4: vp=2, ve=1, r=1, l=0.75
L1_IN = 0.01  # refined V* vs grid 801 inside |x|_inf <= 5; measured 0.70 %


@pytest.fixture(scope="module")
def refined():
    return solve_hji_refined(PURSUIT, Grid(51, 10.0), Controls())


def test_the_refined_v_star_near_the_pursuer_is_closer_to_the_converged_one(refined):
    """solve_hji_refined (issue 10 item 6): grid 51, dx 0.1 over |x|_inf <= 5.2 and dx 0.05 over
    3.6, coupled both ways, against the grid-801 reference at its grid-101 nodes inside
    |x|_inf <= 5 (V* read where `pick` reads it): measured L1 0.70 % against 4.36 % for grid 51
    alone interpolated there; the coarse grid outside moves toward the reference too (L1 1.00 %
    against 1.03 % alone over |x|_inf > 5.2); no node finite in one and not the other. Fails
    with the coupling cut (the finer rings at z = 0: a fine grid then reaches only what it
    captures inside itself) or a finer grid not solved."""
    from pathlib import Path

    from swerve.common.hj.nested import REFINE_LEVELS
    from swerve.common.hj.solvers import solve_hji
    data = np.load(Path(__file__).parent / "data" / "hji_reference.npz")
    ref, g101 = data["V101"], Grid(101, 10.0)
    alone = solve_hji(PURSUIT, Grid(51, 10.0))
    assert [round(h, 9) for h in refined.pick_halves[1:]] == [h for h, _ in REFINE_LEVELS]
    assert refined.start == "coarse" and len(refined.levels) == 3
    assert refined.pick((0.0, 3.5)) is refined.fine and refined.pick((0.0, 3.51)) is \
        refined.levels[1] and refined.pick((0.0, 5.01)) is refined.coarse
    sel = np.abs(g101.axis) <= REFINE_LEVELS[0][0] + 1e-9
    R = ref[np.ix_(sel, sel)]
    P = np.array([[refined.value((a, b)) for b in g101.axis[sel]] for a in g101.axis[sel]])
    A = np.array([[alone.grid.interpolate(alone.V, (a, b)) for b in g101.axis[sel]]
                  for a in g101.axis[sel]])
    assert np.array_equal(np.isfinite(R), np.isfinite(P))
    m = np.isfinite(R) & np.isfinite(A) & (R > 0)
    l1 = np.abs(P[m] - R[m]).sum() / R[m].sum()
    assert l1 <= L1_IN and l1 <= 0.35 * np.abs(A[m] - R[m]).sum() / R[m].sum(), l1
    out = np.abs(g101.axis) > 5.2 + 1e-9  # coarse nodes (every other grid-101 node) outside
    rows = np.flatnonzero(out)[::2]
    Ro = ref[np.ix_(rows, rows)]
    c = refined.coarse
    ci = np.rint((g101.axis[rows] - c.grid.lo1) / c.grid.dx).astype(int)
    Co, Ao = c.V[np.ix_(ci, ci)], alone.V[np.ix_(ci, ci)]
    m = np.isfinite(Ro) & (Ro > 0)
    assert np.abs(Co[m] - Ro[m]).sum() < np.abs(Ao[m] - Ro[m]).sum()



def test_a_grid_as_fine_as_the_refinement_is_solved_alone():
    from swerve.common.hj.nested import refined_grids
    assert refined_grids(Grid(401, 10.0)) == (Grid(401, 10.0),)
    assert refined_grids(Grid(201, 10.0)) == (Grid(201, 10.0), Grid(145, 3.6))
    assert refined_grids(Grid(101, 10.0)) == (Grid(101, 10.0), Grid(105, 5.2), Grid(145, 3.6))
    one = solve_hji_refined(PURSUIT, Grid(41, 4.0), Controls(), levels=((1.0, 0.2),))
    assert one.levels[0].grid == Grid(41, 4.0) and len(one.levels) == 1
    # levels that cannot refine the grid are dropped: a small box, a coarse grid of a large one
    assert refined_grids(Grid(51, 10.0), levels=((9.5, 0.1),)) == (Grid(51, 10.0),)
    assert refined_grids(Grid(51, 5.0)) == (Grid(51, 5.0), Grid(145, 3.6))
    assert refined_grids(Grid(101, 1000.0)) == (Grid(101, 1000.0),)
    with pytest.raises(InvalidParameter):
        refined_grids(Grid(51, 10.0), levels=((5.0, 0.0),))
    with pytest.raises(InvalidParameter):
        solve_hji_nested(GAME, LEVELS, start="middle")
