"""Two-person zero-sum matrix games (Sec. 2.2, Theorems 1-5, Eq. 2.1-2.10).

Convention (Eq. 2.4/2.5 and Theorem 5): B is m x n, the ROWS are the minimiser's pure strategies
(mixed strategy y, P1) and the COLUMNS the maximiser's (mixed strategy z, P2); the payoff of
(y, z) is y'Bz. (The prose of Sec. 2.2 says "columns" for the minimiser, but Eq. 2.4-2.10 are
written for rows: Eq. 2.9's max 1'y s.t. A'y <= 1 is the row-minimiser's LP.)

- Pure security levels (Theorem 1, Eq. 2.1): upper = min_i max_j b_ij (the minimiser's),
  lower = max_j min_i b_ij (the maximiser's); lower <= upper, a pure saddle iff equal (Theorem 2).
- Mixed saddle point (Theorem 5): pad A = B + c 1 1' (Eq. 2.7/2.8) with c = 1 - min B (so that
  min A = 1 > 0); the primal LP Eq. 2.9, max 1'y~ s.t. A'y~ <= 1, y~ >= 0, has optimum
  V_p = 1 / V_m(A). Eq. 2.10 is printed as min 1'z~ s.t. A z~ <= 1, whose optimum is the
  trivial z~ = 0; the LP dual of Eq. 2.9 (and what Theorem 5 needs) is
  min 1'z~ s.t. A z~ >= 1, z~ >= 0, with V_d = V_p. HiGHS returns that dual solution with the
  primal one (the row duals), so one LP solve gives both: y* = y~ / V_p, z* = z~ / V_d,
  V_m(B) = 1 / V_p - c.

LP backends (both HiGHS, the same model, public APIs only): "linprog" is
scipy.optimize.linprog(method="highs"); "highs" passes the model to highspy's public `Highs`
class with one reused solver object -- the same solve without linprog's per-call option
validation and input checking (1-4 ms per call here, over the 1 ms target), so one Ch. 3-sized
LP costs ~0.2 ms (tests/bench/bench_matrix_lp.py measures both in the same run).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidParameter, SolverError

BACKENDS = ("highs", "linprog")
_TIE = 1e-12  # relative tolerance of "upper == lower" (a pure saddle, Theorem 2)


@dataclass(frozen=True)
class Security:
    """Pure security levels and strategies (Theorem 1, Eq. 2.1)."""

    upper: float             # min_i max_j b_ij: what the minimiser can guarantee
    lower: float             # max_j min_i b_ij: what the maximiser can guarantee
    rows: tuple[int, ...]    # the minimiser's security strategies i*
    cols: tuple[int, ...]    # the maximiser's security strategies j*

    @property
    def pure_saddle(self) -> bool:
        return self.upper - self.lower <= _TIE * max(1.0, abs(self.upper))


@dataclass(frozen=True)
class Saddle:
    """A mixed saddle point (y*, z*) of B with value V_m(B) (Corollary 2, Theorem 5)."""

    value: float
    y: np.ndarray            # the row (minimising) player's mixed strategy
    z: np.ndarray            # the column (maximising) player's mixed strategy
    security: Security
    by_lp: bool              # False: a pure saddle was taken directly (Theorem 2), no LP


def _check(B) -> np.ndarray:
    A = np.asarray(B, dtype=float)
    if A.ndim != 2 or A.shape[0] < 1 or A.shape[1] < 1:
        raise InvalidParameter(f"a matrix game needs a non-empty 2-D matrix, got shape {A.shape}")
    if not np.all(np.isfinite(A)):
        raise InvalidParameter("matrix game entries must be finite")
    return A


def security_levels(B) -> Security:
    """Theorem 1 / Eq. 2.1: the pure security levels and all security strategies."""
    A = _check(B)
    row_max = A.max(axis=1)   # the worst the minimiser can get from each row
    col_min = A.min(axis=0)   # the worst the maximiser can get from each column
    upper, lower = float(row_max.min()), float(col_min.max())
    tol = _TIE * max(1.0, abs(upper), abs(lower))
    rows = tuple(int(i) for i in np.flatnonzero(row_max <= upper + tol))
    cols = tuple(int(j) for j in np.flatnonzero(col_min >= lower - tol))
    return Security(upper, lower, rows, cols)


_HIGHS = None  # one reused solver object (HiGHS keeps no state between passModel calls)


def _highs():
    """highspy's public `Highs`, quiet: HiGHS prints its banner to the process's stdout when
    the constructor installs its callback (`enableCallbacks`), before output_flag could be set
    from outside -- so the one override switches output off first."""
    global _HIGHS
    if _HIGHS is None:
        import highspy

        class _QuietHighs(highspy.Highs):
            def enableCallbacks(self) -> None:
                self.setOptionValue("output_flag", False)
                super().enableCallbacks()

        _HIGHS = _QuietHighs()
    return _HIGHS


def _lp_highs(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    import highspy

    m, n = A.shape
    lp = highspy.HighsLp()
    lp.num_col_ = m
    lp.num_row_ = n
    lp.sense_ = highspy.ObjSense.kMaximize
    lp.col_cost_ = np.ones(m)
    lp.col_lower_ = np.zeros(m)
    lp.col_upper_ = np.full(m, math.inf)
    lp.row_lower_ = np.full(n, -math.inf)
    lp.row_upper_ = np.ones(n)
    # the constraint matrix is A' (n x m); column i of A' (variable y~_i) is row i of A
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = np.arange(0, m * n + 1, n, dtype=np.int32)
    lp.a_matrix_.index_ = np.tile(np.arange(n, dtype=np.int32), m)
    lp.a_matrix_.value_ = np.ascontiguousarray(A).reshape(-1)
    h = _highs()
    h.passModel(lp)
    h.run()
    if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        raise SolverError(f"HiGHS: {h.modelStatusToString(h.getModelStatus())}")
    sol = h.getSolution()
    # row duals of a maximisation: d objective / d row bound >= 0, the dual LP's z~
    return np.array(sol.col_value), np.abs(np.array(sol.row_dual))


def _lp_linprog(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    from scipy.optimize import linprog

    m, n = A.shape
    res = linprog(-np.ones(m), A_ub=A.T, b_ub=np.ones(n), bounds=(0, None), method="highs")
    if res.status != 0:
        raise SolverError(f"linprog: {res.message}")
    # marginals of the minimisation of -1'y~: d(-V_p)/d b_ub = -z~
    return np.asarray(res.x), -np.asarray(res.ineqlin.marginals)


def _normalise(w: np.ndarray) -> np.ndarray:
    w = np.where(w > 0.0, w, 0.0)  # LP round-off can leave -1e-17
    s = w.sum()
    if not s > 0:
        raise SolverError("LP returned an all-zero strategy")
    return w / s


def saddle(B, backend: str = "highs", pure_first: bool = False) -> Saddle:
    """The mixed saddle point of B by Theorem 5 (one LP, its dual read from the same solve).

    pure_first: when the pure security levels coincide (Theorem 2), return that pure saddle
    (the first security strategies) without an LP -- the same value, and a saddle point too.
    """
    if backend not in BACKENDS:
        raise InvalidParameter(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    Bm = _check(B)
    sec = security_levels(Bm)
    m, n = Bm.shape
    if pure_first and sec.pure_saddle:
        y = np.zeros(m)
        z = np.zeros(n)
        y[sec.rows[0]] = 1.0
        z[sec.cols[0]] = 1.0
        return Saddle(sec.upper, y, z, sec, False)
    c = 1.0 - float(Bm.min())  # Eq. 2.7: all entries of A >= 1
    A = Bm + c
    yt, zt = _lp_highs(A) if backend == "highs" else _lp_linprog(A)
    v_p = float(yt.sum())
    if not v_p > 0:
        raise SolverError("Theorem 5's primal LP has a non-positive optimum")
    return Saddle(1.0 / v_p - c, _normalise(yt), _normalise(zt), sec, True)
