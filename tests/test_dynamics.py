"""The grid solvers are generic over the dynamics: a system other than the Homicidal Chauffeur,
written as a small dynamics class and nothing else, is solved by the same kernels and matches
its closed-form value."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from swerve.common.dynamics.base import GridDynamics
from swerve.common.dynamics.chauffeur import Chauffeur
from swerve.common.grid import Grid
from swerve.common.hj.settings import Edge, Kind, Mode, SolverSettings
from swerve.common.hj.solvers import solve
from swerve.common.integrate import rk4, rk4_hold


@dataclass(frozen=True)
class SimpleMotion:
    """x' = w + v (cos d, sin d): an agent of speed v in a constant drift w (Isaacs' simple
    motion; w = 0 is the textbook case). No first player: U = (0,), the drift is a(x, 0)."""

    v: float
    w: tuple[float, float] = (0.0, 0.0)
    n_d: int = 72
    per_node: bool = False  # hand the kernels e(x, d) as a full per-node table
    state_dim: int = 2

    @property
    def u_set(self) -> np.ndarray:
        return np.zeros(1)

    @property
    def d_set(self) -> np.ndarray:
        return np.arange(self.n_d) * (2 * np.pi / self.n_d)

    def u_part(self, x1, x2, u):
        return np.full(np.shape(x1), self.w[0]), np.full(np.shape(x1), self.w[1])

    def d_part(self, x1, x2):
        d = self.d_set
        e = np.stack([np.cos(d), np.sin(d)], axis=-1)[None]
        if self.per_node:
            e = np.repeat(e, np.size(x1), axis=0)
        return e, self.v

    def velocity(self, x, u, d):
        x = np.asarray(x, dtype=float)
        return np.stack([self.w[0] + self.v * np.cos(d) + 0 * x[..., 0],
                         self.w[1] + self.v * np.sin(d) + 0 * x[..., 1]], axis=-1)

    def speed_bound(self, x1, x2, u_abs):
        return np.full(np.shape(x1), max(abs(self.w[0]), abs(self.w[1])) + self.v)


def closed_form(X1, X2, v, w, l):
    """First T >= 0 with |x + w T| = l + v T (the reachable set of x' = w + v e, |e| <= 1, is the
    disc of radius v T about x + w T): a quadratic in T."""
    w1, w2 = w
    a = w1 * w1 + w2 * w2 - v * v
    b = 2 * (X1 * w1 + X2 * w2) - 2 * l * v
    c = X1 * X1 + X2 * X2 - l * l
    if a == 0:
        return -c / b
    disc = np.sqrt(b * b - 4 * a * c)
    return np.where(c <= 0, 0.0, (-b - disc) / (2 * a))  # a < 0: the positive root


def _solve(dyn, n, method="fmsl", l=1.0, bound=5.0):
    grid = Grid(n, bound)
    X1, X2 = grid.mesh()
    kind = np.where(X1 ** 2 + X2 ** 2 <= l * l, Kind.TARGET, Kind.FREE).astype(np.int8)
    horizon = 3 * 2 * math.sqrt(2) * bound / dyn.v
    settings = SolverSettings(Mode.HJB_REACH, Edge.ABSORB, horizon, lam_scale=1.0,
                              method=method)
    return grid, solve(dyn, grid, kind, settings)


def _error(dyn, n, method="fmsl"):
    grid, vf = _solve(dyn, n, method)
    X1, X2 = grid.mesh()
    exact = closed_form(X1, X2, dyn.v, dyn.w, 1.0)
    inner = X1 ** 2 + X2 ** 2 <= 3.5 ** 2  # away from the absorbing box edge
    assert np.isfinite(vf.V[inner]).all()
    return float(np.abs(vf.V[inner] - exact[inner]).max()), grid.dx, vf


def test_a_second_system_satisfies_the_protocol():
    assert isinstance(SimpleMotion(1.0), GridDynamics)
    assert isinstance(Chauffeur(2.0, 1.0, 1.0), GridDynamics)


def test_every_system_hands_the_kernels_one_numba_type():
    """The kernels are compiled per argument type, and a read-only array is a type of its own:
    the HC's cached heading table once came read-only while the hallway's and this file's
    tables were writable, so every kernel was compiled twice on a fresh clone (~29 s of CPU in
    test_partition + test_hallway_capture + test_dynamics). One type for all of them."""
    from numba import typeof

    from swerve.common.hallway.params import HallwayParams
    x = np.zeros(3)
    hallway = HallwayParams()
    tables = [Chauffeur(2.0, 1.0, 1.0).d_part(x, x)[0], SimpleMotion(1.0).d_part(x, x)[0],
              hallway.dynamics("type1").d_part(x, x)[0], hallway.dynamics("type2").d_part(x, x)[0]]
    assert len({typeof(e) for e in tables}) == 1


@pytest.mark.parametrize("w", [(0.0, 0.0), (0.4, -0.3)])
def test_simple_motion_matches_its_closed_form_and_converges(w):
    """T = (|x| - l) / v without drift; with a drift the quadratic above. Error below two cells
    of travel time at grid 101 and shrinking with the grid (the same kernels as the HC)."""
    dyn = SimpleMotion(1.5, w)
    errs = []
    for n in (51, 101, 201):
        err, dx, _ = _error(dyn, n)
        errs.append(err)
    assert errs[1] < 2 * (10.0 / 100) / dyn.v
    assert errs[2] < 0.75 * errs[1] < 0.75 * 0.75 * errs[0]


def test_simple_motion_fmsl_matches_value_iteration():
    dyn = SimpleMotion(1.0, (0.3, 0.2), n_d=36)
    _, fast = _solve(dyn, 61, "fmsl")
    _, slow = _solve(dyn, 61, "classic")
    assert np.array_equal(fast.finite, slow.finite)
    both = fast.finite
    assert np.abs(fast.V[both] - slow.V[both]).max() < 0.05


def test_per_node_disturbance_table_gives_the_same_values():
    """e(x, d) handed as one row or as a per-node table: the kernels read the same numbers."""
    _, a = _solve(SimpleMotion(1.0, (0.3, 0.2), n_d=36), 41)
    _, b = _solve(SimpleMotion(1.0, (0.3, 0.2), n_d=36, per_node=True), 41)
    assert np.array_equal(a.V, b.V)


def test_rk4_hold_integrates_any_dynamics_object():
    dyn = SimpleMotion(2.0, (0.5, 0.0))
    x = rk4_hold(dyn, np.array([1.0, 1.0]), 0.0, math.pi / 2, 1.5, 3)
    assert np.allclose(x, [1.0 + 0.75, 1.0 + 3.0])
    # a linear system: RK4 is exact to its order, e^{-t} within 1e-6 at 20 steps
    assert rk4(lambda y: -y, np.array([1.0]), 1.0, 20)[0] == pytest.approx(math.exp(-1), abs=1e-6)


def test_box_grid_matches_the_closed_form_and_the_square_grid():
    """The same kernels on an n1 x n2 box off the origin (Ch. 8's hallway shape): the target
    disc at (3, 0.5) in [-1, 7] x [-2, 2]; and a BoxGrid equal to a square Grid gives the
    identical V."""
    from swerve.common.grid import BoxGrid
    dyn = SimpleMotion(1.0, (0.3, 0.2), n_d=72)
    box = BoxGrid(81, 41, -1.0, -2.0, 0.1)
    X1, X2 = box.mesh()
    c1, c2, l = 3.0, 0.5, 0.5
    kind = np.where((X1 - c1) ** 2 + (X2 - c2) ** 2 <= l * l, Kind.TARGET, Kind.FREE)
    settings = SolverSettings(Mode.HJB_REACH, Edge.ABSORB, 30.0, lam_scale=1.0)
    vf = solve(dyn, box, kind.astype(np.int8), settings)
    assert vf.V.shape == (81, 41)
    exact = closed_form(X1 - c1, X2 - c2, dyn.v, dyn.w, l)
    assert np.isfinite(vf.V).all()
    assert np.abs(vf.V - exact).max() < 2 * box.dx / dyn.v
    assert box.interpolate(vf.V, [3.0, 1.5]) == pytest.approx(
        float(closed_form(np.array(0.0), np.array(1.0), dyn.v, dyn.w, l)), abs=0.2)
    square, as_box = Grid(41, 2.0), BoxGrid(41, 41, -2.0, -2.0, 0.1)
    Y1, Y2 = square.mesh()
    k2 = np.where(Y1 ** 2 + Y2 ** 2 <= 0.25, Kind.TARGET, Kind.FREE).astype(np.int8)
    assert np.array_equal(solve(dyn, square, k2, settings).V, solve(dyn, as_box, k2, settings).V)
