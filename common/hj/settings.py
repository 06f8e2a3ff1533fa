"""Solver settings in one frozen dataclass (cf. hj_reachability's `SolverSettings`) and the
named kernel modes, edge treatments and node kinds (the kernels take their int values)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from ..errors import InvalidParameter

METHODS = ("fmsl", "classic")
# Stopping tolerances (seconds): fmsl stops re-computing a node once no neighbour moved by more
# than eps; classic stops when the L2 norm of the whole-grid change (Eq. 2.29) is below eps.
DEFAULT_EPS = {"fmsl": 1e-4, "classic": 1e-6}


class Mode(IntEnum):
    """Which semi-Lagrangian operator a kernel applies at a node."""

    HJI = 0  # the game in its upper form, V = min_u max_d (Eq. 5.4 / 2.38, see kernels)
    HJB_REACH = 1  # u fixed per node, d reaches the target as fast as it can (Eq. 5.32)
    HJB_AVOID = 2  # u fixed per node, d keeps out of the target as long as it can (Eq. 5.33)


class Edge(IntEnum):
    """Treatment of foot points outside the box."""

    ABSORB = 0  # leaving the box = never reaching the target (reaching HJB problems)
    FARFIELD = 1  # HJI: V extrapolated outward with the far-field slope (kernels.foot_value)
    TARGET = 2  # leaving the box counts as reaching the target (leaving a partition, Eq. 5.33)


class Kind(IntEnum):
    """Node kinds of the problem."""

    FREE = 0
    TARGET = 1  # z = 1 (V = 0)
    AVOID = 2  # z = 0 (V = inf), absorbing
    FIXED = 3  # z given and kept (held data of a nested grid, common/hj/nested)


class Interp(IntEnum):
    """How the HJI's semi-Lagrangian step reads z at its foot point (kernels.candidate)."""

    BILINEAR = 1  # common/interp.bilinear_split2: every solver's default
    # common/interp.eno_quadratic2, the ENO quadratic (second order, the chord at a kink or a
    # jump): a jump of V (a barrier) is smeared over fewer cells along a path of many steps.
    # Ch. 4's V* (l = 0.15, just above Isaacs' 0.128) needs it: its capture channel is 0.044
    # wide at x2 = r ve / vp = 0.5, which the bilinear's smearing closes down to dx 0.0008
    # (README, Ch. 4).
    ENO = 2


@dataclass(frozen=True)
class SolverSettings:
    """Everything a solve needs besides the dynamics, the grid and the node kinds.

    horizon: the longest time-to-reach kept finite (V > horizon is reported as inf);
    lam_scale: lam * horizon, the Kruzkov scale (z = exp(-lam V), Eq. 2.39/5.32);
    reach_factor: nodes are propagated while V < reach_factor * horizon;
    far_slope: dV/d|x| outside the box for Edge.FARFIELD (0 disables it);
    eps: stopping tolerance in seconds (None: DEFAULT_EPS of the method);
    max_sweeps: bound on sweeps (fmsl: band sweeps after the march; classic: grid sweeps);
    interp: the HJI's foot interpolation (Interp).
    """

    mode: Mode
    edge: Edge
    horizon: float
    lam_scale: float
    reach_factor: float = 1.0
    far_slope: float = 0.0
    method: str = "fmsl"
    eps: float | None = None
    max_sweeps: int = 20000
    interp: Interp = Interp.BILINEAR

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InvalidParameter(
                f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if not (math.isfinite(self.horizon) and self.horizon > 0):
            raise InvalidParameter(
                f"horizon must be a positive finite time, got {self.horizon!r}")
        if not (math.isfinite(self.lam_scale) and self.lam_scale > 0):
            raise InvalidParameter(f"lam_scale must be positive, got {self.lam_scale!r}")
        object.__setattr__(self, "mode", Mode(self.mode))
        object.__setattr__(self, "edge", Edge(self.edge))
        try:
            object.__setattr__(self, "interp", Interp(self.interp))
        except ValueError:
            raise InvalidParameter(
                f"interp must be one of {', '.join(m.name.lower() for m in Interp)}, "
                f"got {self.interp!r}") from None

    @property
    def lam(self) -> float:
        return self.lam_scale / self.horizon

    @property
    def z_cap(self) -> float:
        """Smallest z still propagated: V = reach_factor * horizon."""
        return math.exp(-self.lam * self.horizon * self.reach_factor)

    @property
    def tolerance(self) -> float:
        return DEFAULT_EPS[self.method] if self.eps is None else self.eps
