"""The HJI's ENO foot interpolation (settings.Interp.ENO, common/interp.eno_quadratic2): its
formula, and the solves on it against the universal line's closed form."""

import numpy as np
import pytest

from swerve.common.errors import InvalidParameter
from swerve.common.grid import Controls, Grid
from swerve.common.hj.settings import Edge, Interp, Mode, SolverSettings
from swerve.common.hj.solvers import solve_hji
from swerve.common.interp import bilinear_split2, eno_quadratic2
from swerve.common.pursuit.game import Game

N, LO, DX = 9, -1.0, 0.25
AX = LO + np.arange(N) * DX
X1, X2 = np.meshgrid(AX, AX, indexing="ij")


def _at(values, p1, p2):
    return eno_quadratic2(np.ascontiguousarray(values.reshape(-1)), N, N, LO, LO, DX, DX, p1, p2)


def test_eno_is_exact_for_quadratics_and_for_kinks_at_nodes():
    """A quadratic: both second differences agree, so the ENO quadratic is the function (the
    bilinear is off by s (1 - s) dx^2 / 2 per unit of curvature). |x1| with its kink on a node
    line: the two second differences differ in sign there, the chord is taken -- exact, where
    a smooth cubic (Catmull-Rom, tried first) undershoots the kink (0.15 for 0.3 at t = 0.3)
    and the HJI on it converged to V*(0, 1) = 0.51 s instead of 0.70 (l = 0.3)."""
    q = 0.7 * X1 ** 2 - 0.3 * X1 * X2 + 0.2 * X2 ** 2 + X1
    for p in ((0.1, -0.3), (0.33, 0.41), (-0.6, 0.05)):
        exact = 0.7 * p[0] ** 2 - 0.3 * p[0] * p[1] + 0.2 * p[1] ** 2 + p[0]
        assert _at(q, *p) == pytest.approx(exact, abs=1e-12)
        lin = bilinear_split2(q.reshape(-1), N, N, LO, LO, DX, DX, p[0], p[1], -1)[1]
        assert abs(lin - exact) > 1e-4
    kink = np.abs(X1) + 0.5 * X2
    for p in ((0.075, 0.1), (-0.2, -0.4), (0.01, 0.3)):
        assert _at(kink, *p) == pytest.approx(abs(p[0]) + 0.5 * p[1], abs=1e-12)


def test_eno_stays_within_its_cell_and_falls_back_to_the_bilinear_on_the_ring():
    """A jump (a barrier of V): the value stays between the cell's corners (no new extremum);
    in a cell of the outer ring the 4 x 4 stencil would leave the grid: the bilinear."""
    jump = np.where(X1 > 0.1, 1.0, 0.0) + 0.01 * X2
    for s in np.linspace(0.0, 1.0, 11):
        p1 = 0.0 + s * DX
        v = _at(jump, p1, 0.3)
        i, j = 4, 5  # the cell [0, 0.25] x [0.25, 0.5]
        corners = jump[i:i + 2, j:j + 2]
        assert corners.min() - 1e-15 <= v <= corners.max() + 1e-15
    q = X1 ** 2
    edge = (LO + 0.3 * DX, 0.2)
    assert _at(q, *edge) == pytest.approx(
        bilinear_split2(q.reshape(-1), N, N, LO, LO, DX, DX, *edge, -1)[1], abs=1e-15)


def test_universal_line_on_the_eno_solve():
    """l = 0.3, one grid [-2.5, 2.5]^2 at dx 0.05: V*(0, 1) = (1 - l) / (vp - ve) = 0.70 s.
    Measured 0.699 (the bilinear: 0.803 here, 0.700 at dx 0.025); the FMSL (its march and
    sweeps re-evaluate the 5 x 5 neighbourhood the ENO stencil reads) agrees with value
    iteration on the same operator."""
    game = Game(vp=2.0, ve=1.0, r=1.0, l=0.3)
    eno = solve_hji(game, Grid(101, 2.5), Controls(), interp=Interp.ENO)
    assert eno.interp == Interp.ENO
    assert eno.grid.interpolate(eno.V, np.array([0.0, 1.0])) == pytest.approx(0.70, abs=0.01)
    small = Grid(41, 2.0)
    fast = solve_hji(game, small, Controls(), interp=Interp.ENO)
    slow = solve_hji(game, small, Controls(), method="classic", interp=Interp.ENO)
    assert np.array_equal(np.isfinite(fast.V), np.isfinite(slow.V))
    both = np.isfinite(fast.V)
    assert np.abs(fast.V[both] - slow.V[both]).max() < 0.05


def test_interp_bad_input():
    with pytest.raises(InvalidParameter):
        SolverSettings(Mode.HJI, Edge.FARFIELD, 10.0, 0.15, interp=7)
