"""Numba kernels of the time-to-capture batch (sim/pursuit_ttc.Batch): one call advances every
game lane of a chunk by one tick, in lockstep, so the per-tick Python around the numba solver
kernels is paid once per chunk instead of once per game.

They re-play the services' per-state code with its exact arithmetic (the same IEEE operations in
the same order, so a lane's trajectory is bit-for-bit the one sim/pursuit_ttc.Player computes on
the services' functions -- tested there, tests/test_ttc.py):

- `foot_z`: feedback._foot_z / _jacobian -- a(x, u) = f_P (Eq. 5.7), its central-difference
  Jacobian, and the solver's one-step candidates kernels.candidates_at (called, not copied) on
  the level of a nested V* that answers at x (`level_at`: NestedValue.pick on its
  pick_halves);
- `evader_pick`: feedback.evader_heading (Eq. 6.20): argmin_d max_u z, ties to the first d within
  1e-15, the escape fallback atan2(x1, x2) where V* is infinite around x;
- `pursuer_pick`: feedback.pursuer_optimal_u (Eq. 5.3, case i): argmax_u min_d z;
- `switched`: feedback.switched_u (Eq. 5.12 / 6.4) -- the nearest node's label (Grid.node_of,
  round half to even as Python's round) and laws.law_u (called, not copied);
- `rk4_lanes`: the plant's rk4_hold of Eq. 6.1 with Chauffeur.held (u, d held over dT).
The Kalman filter stays the services' filterpy object (common/pursuit/estimator), stepped in
Python between the kernel calls.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..common.hj import kernels as K
from ..common.pursuit.laws import law_u

CASE_I, CASE_IP, CASE_II, CASE_III = 0, 1, 2, 3


@nb.njit(cache=True)
def foot_z(x1, x2, z, n1, n2, lo1, lo2, dx, bound, u_set, vp, r, ev, ev_scale, discs, lam,
           edge, far):
    """feedback._foot_z at (x1, x2): z = exp(-lam V*) one step ahead for every (u, d)."""
    nu = u_set.shape[0]
    fu = np.empty((nu, 2))
    ja = np.empty((nu, 2, 2))
    step = 1e-4 * max(1.0, bound)
    two = 2.0 * step
    for q in range(nu):
        w = vp * u_set[q] / r
        fu[q, 0] = -w * x2
        fu[q, 1] = w * x1 - vp
        # column 0: x1 +- step; column 1: x2 +- step (u_part(x + e) - u_part(x - e)) / 2 step
        ja[q, 0, 0] = (-w * (x2 + 0.0) - -w * (x2 - 0.0)) / two
        ja[q, 1, 0] = ((w * (x1 + step) - vp) - (w * (x1 - step) - vp)) / two
        ja[q, 0, 1] = (-w * (x2 + step) - -w * (x2 - step)) / two
        ja[q, 1, 1] = ((w * (x1 + 0.0) - vp) - (w * (x1 - 0.0) - vp)) / two
    return K.candidates_at(x1, x2, z, n1, n2, lo1, lo2, dx, fu, ja, ev, ev_scale, discs, lam,
                           edge, far)


@nb.njit(cache=True, inline="always")
def level_at(x1, x2, halves):
    """NestedValue.pick's level at (x1, x2): the finest whose half holds max(|x1|, |x2|)."""
    a = max(abs(x1), abs(x2))
    for lv in range(halves.shape[0] - 1, 0, -1):
        if a <= halves[lv]:
            return lv
    return 0


@nb.njit(cache=True, inline="always")
def evader_pick(cands):
    """Index of Eq. 6.20's heading in cands[u, d] (-1: V* infinite around x, flee)."""
    best_j = -1
    best_z = math.inf
    for jd in range(cands.shape[1]):
        zd = cands[0, jd]
        for iu in range(1, cands.shape[0]):
            if cands[iu, jd] > zd:
                zd = cands[iu, jd]
        if zd < best_z - 1e-15:
            best_z = zd
            best_j = jd
    if best_z <= 0.0 or not np.isfinite(best_z):
        return -1
    return best_j if best_j >= 0 else 0


@nb.njit(cache=True, inline="always")
def pursuer_pick(cands):
    """Index of Eq. 5.3's u in cands[u, d] (min over d, the first u within 1e-15 of the max)."""
    best_u = 0
    best_z = -1.0
    found = False
    for iu in range(cands.shape[0]):
        zu = cands[iu, 0]
        for jd in range(1, cands.shape[1]):
            if cands[iu, jd] < zu:
                zu = cands[iu, jd]
        if zu > best_z + 1e-15:
            best_z = zu
            best_u = iu
            found = True
    return best_u if found else -1


@nb.njit(cache=True)
def heads(x, alive, case, d_idx, d_flee, u, zs, offs, n1s, n2s, lo1s, lo2s, dxs, halves, bound,
          u_set, vp, r, ev, ev_scale, discs, lam, edge, far):
    """The evader's heading index (d_idx, -1 = flee along d_flee) of every alive lane, and the
    case-(i) pursuer's u from the same candidates (u[lane]; 0.0 where no u beats z = -1, as
    pursuer_optimal_u's best_u = 0.0). V*'s levels coarse to fine: level lv's z is
    zs[offs[lv]:offs[lv + 1]] on the grid (n1s, n2s, lo1s, lo2s, dxs)[lv]; bound: the outermost
    grid's (the Jacobian's step)."""
    for k in range(x.shape[0]):
        if not alive[k]:
            continue
        lv = level_at(x[k, 0], x[k, 1], halves)
        c = foot_z(x[k, 0], x[k, 1], zs[offs[lv]:offs[lv + 1]], n1s[lv], n2s[lv], lo1s[lv],
                   lo2s[lv], dxs[lv], bound, u_set, vp, r, ev, ev_scale, discs, lam, edge, far)
        j = evader_pick(c)
        d_idx[k] = j
        if j < 0:
            d_flee[k] = math.atan2(x[k, 0], x[k, 1])
        if case[k] == CASE_I:
            q = pursuer_pick(c)
            u[k] = u_set[q] if q >= 0 else 0.0


@nb.njit(cache=True)
def captured(x, alive, ttc, n, t, l):
    """Capture check of tick n at time t (|x| <= l, math.hypot as the Python path): sets ttc and
    clears alive; returns how many lanes are still alive."""
    left = 0
    for k in range(x.shape[0]):
        if not alive[k]:
            continue
        if math.hypot(x[k, 0], x[k, 1]) <= l:
            ttc[k] = t
            alive[k] = False
        else:
            left += 1
    return left


@nb.njit(cache=True)
def switched(xs, alive, case, slot, labels, law_codes, u, n_nodes, bound, dx, u_vals, vp, r,
             lookahead):
    """u of the switched law (Eq. 5.12) for the alive lanes of cases ip/ii/iii at xs[lane] (the
    true state or the estimate), from the partition labels[slot[lane]] (Grid.node_of: nearest
    node, clamped)."""
    for k in range(xs.shape[0]):
        if not alive[k] or case[k] == CASE_I:
            continue
        i = int(round((xs[k, 0] + bound) / dx))
        j = int(round((xs[k, 1] + bound) / dx))
        i = min(max(i, 0), n_nodes - 1)
        j = min(max(j, 0), n_nodes - 1)
        s = slot[k]
        lab = labels[s, i, j]
        if lab == 0:
            u[k] = 0.0
        else:
            u[k] = law_u(xs[k, 0], xs[k, 1], law_codes[s, lab], u_vals, vp, r, lookahead)


@nb.njit(cache=True, inline="always")
def _f(y1, y2, w, vp, e1, e2):
    # Chauffeur.held: (a1 + e1, a2 + e2), a = u_part (Eq. 5.7)
    return -w * y2 + e1, w * y1 - vp + e2


@nb.njit(cache=True)
def rk4_lanes(x, alive, u, e1, e2, vp, r, dt, substeps):
    """common.integrate.rk4_hold of every alive lane, (u, d) held over dt (e = ve (sin d, cos d))."""
    h = dt / substeps
    h2 = h / 2
    h6 = h / 6
    for k in range(x.shape[0]):
        if not alive[k]:
            continue
        w = vp * u[k] / r
        y1 = x[k, 0]
        y2 = x[k, 1]
        for _ in range(substeps):
            k11, k12 = _f(y1, y2, w, vp, e1[k], e2[k])
            k21, k22 = _f(y1 + h2 * k11, y2 + h2 * k12, w, vp, e1[k], e2[k])
            k31, k32 = _f(y1 + h2 * k21, y2 + h2 * k22, w, vp, e1[k], e2[k])
            k41, k42 = _f(y1 + h * k31, y2 + h * k32, w, vp, e1[k], e2[k])
            y1 = y1 + h6 * (k11 + 2 * k21 + 2 * k31 + k41)
            y2 = y2 + h6 * (k12 + 2 * k22 + 2 * k32 + k42)
        x[k, 0] = y1
        x[k, 1] = y2
