"""The reduced Homicidal Chauffeur (Fig. 5.1, Eq. 5.1, 5.7, 5.8): the one place its velocity is
written.

Reduced coordinates: the origin rides on the pursuer, x2 points along its velocity.
    f_P(x, u) = (-vp x2 u / r,  vp x1 u / r - vp)      Eq. 5.7 / 6.9
    f_E(x, d) = ( ve sin d,     ve cos d)              Eq. 5.8 / 6.10
u in [-1, 1] (u = +1 turns the pursuer towards +x1, about the centre (r, 0)), d the evader's
heading measured from the pursuer's heading. In the separable form of dynamics.base,
a(x, u) = f_P and s e(d) = ve (sin d, cos d).

vp = 0 is the no-pursuer mode (Ch. 7's V_ss, Eq. 7.8: the evader alone in absolute
coordinates); a restricted heading set D (Def. 6) is just a different `headings` tuple.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numba as nb
import numpy as np

from ..errors import InvalidParameter

U_DEFAULT = (-1.0, 0.0, 1.0)
D_DEFAULT = tuple(float(d) for d in np.arange(36) * (2.0 * np.pi / 36))


@nb.njit(cache=True, inline="always")
def still_evader_flow(x1, x2, u, vp, r, t):
    """Exact flow of f_P alone (f_E = 0) over t for a constant u: a rotation about the turn
    centre (r / u, 0) at the rate vp u / r, a straight translation by -vp t along x2 for u = 0."""
    if abs(u) < 1e-12:
        return x1, x2 - vp * t
    c1 = r / u
    a = vp * u / r * t
    ca, sa = math.cos(a), math.sin(a)
    y1 = x1 - c1
    y2 = x2
    return c1 + ca * y1 - sa * y2, sa * y1 + ca * y2


@lru_cache(maxsize=64)
def _headings_table(headings: tuple[float, ...]) -> np.ndarray:
    """(1, n_d, 2) unit vectors (sin d, cos d); cached: the update runs at every estimate."""
    d = np.array(headings)
    e = np.stack([np.sin(d), np.cos(d)], axis=-1)[None, :, :]
    e.flags.writeable = False
    return e


@dataclass(frozen=True)
class Chauffeur:
    """Reduced HC dynamics with finite sets U (`u_values`) and D (`headings`)."""

    vp: float
    ve: float
    r: float
    u_values: tuple[float, ...] = U_DEFAULT
    headings: tuple[float, ...] = D_DEFAULT
    state_dim: int = 2

    def __post_init__(self) -> None:
        object.__setattr__(self, "u_values", tuple(float(u) for u in self.u_values))
        object.__setattr__(self, "headings", tuple(float(d) for d in self.headings))
        if not (math.isfinite(self.vp) and self.vp >= 0):
            raise InvalidParameter(f"vp must be a finite number >= 0, got {self.vp!r}")
        if not (math.isfinite(self.ve) and self.ve >= 0):
            raise InvalidParameter(f"ve must be a finite number >= 0, got {self.ve!r}")
        if not (math.isfinite(self.r) and self.r > 0):
            raise InvalidParameter(f"r must be a positive finite number, got {self.r!r}")
        if not self.u_values or not self.headings:
            raise InvalidParameter("the control sets U and D must not be empty")

    @property
    def u_set(self) -> np.ndarray:
        return np.array(self.u_values)

    @property
    def d_set(self) -> np.ndarray:
        return np.array(self.headings)

    def u_part(self, x1, x2, u):
        """f_P(x, u) of Eq. 5.7: the pursuer's motion seen from its own frame."""
        w = self.vp * u / self.r
        return -w * x2, w * x1 - self.vp

    def d_part(self, x1, x2) -> tuple[np.ndarray, float]:
        """f_E = ve (sin d, cos d), Eq. 5.8: state-independent, one row. A writable copy of the
        cached table: numba compiles every kernel apart for a read-only array, and the other
        systems' tables (common/dynamics/hallway, a test's own class) are writable -- with the
        cached table itself each kernel was compiled twice on a fresh clone."""
        return _headings_table(self.headings).copy(), self.ve

    def velocity(self, x: np.ndarray, u, d) -> np.ndarray:
        """f(x, u, d) = f_P + f_E (Eq. 5.1) at states x (..., 2); u and d broadcast."""
        return self.held(u, d)(np.asarray(x, dtype=float))

    def held(self, u, d):
        """x -> f(x, u, d) with u and d held (a zero-order hold, common.integrate.rk4_hold):
        f_E is computed once, not at every RK4 stage."""
        e1, e2 = self.ve * np.sin(d), self.ve * np.cos(d)
        scalar = np.ndim(u) == 0 and np.ndim(d) == 0

        def f(y: np.ndarray) -> np.ndarray:
            if scalar and y.ndim == 1:  # one state: plain scalars, the plant's and play's case
                a1, a2 = self.u_part(y[0], y[1], u)
                return np.array([a1 + e1, a2 + e2])
            a1, a2 = self.u_part(y[..., 0], y[..., 1], u)
            return np.stack(np.broadcast_arrays(a1 + e1, a2 + e2), axis=-1)
        return f

    def velocity_along(self, x1, x2, u, e1, e2):
        """(f1, f2) = f_P(x, u) + ve e for an evader moving along the unit vector e = (e1, e2)
        (the barrier's evader heads along the normal, Isaacs' retrograde path equations);
        plain arithmetic, for scalars as for arrays."""
        a1, a2 = self.u_part(x1, x2, u)
        return a1 + self.ve * e1, a2 + self.ve * e2

    def speed_bound(self, x1, x2, u_abs):
        """max |f|_inf over D and |u| <= u_abs: |f_1| <= vp |x2| |u| / r + ve,
        |f_2| <= vp |x1| |u| / r + vp + ve."""
        a1 = self.vp * np.abs(x2) * u_abs / self.r + self.ve
        a2 = self.vp * np.abs(x1) * u_abs / self.r + self.vp + self.ve
        return np.maximum(a1, a2)
