"""common/hj/nested: V* on nested grids (alternating Schwarz rounds) against the universal line's
closed form, and the coupling of the grids."""

import numpy as np
import pytest

from swerve.common.errors import InvalidParameter
from swerve.common.grid import Controls, Grid
from swerve.common.hj.nested import solve_hji_nested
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
