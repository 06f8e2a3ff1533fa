"""Numba kernels shared by the semi-Lagrangian solvers (Eq. 2.39-2.46, 5.32, 5.33), generic over
the dynamics (common/dynamics): a kernel sees a system only through per-node tables.

Values are stored as z = exp(-lam V) = 1 - w (w the Kruzkov transform): z = 1 on the target,
z = 0 where V = inf. One semi-Lagrangian step of length h from node k reads

    z_k = opt_{controls} exp(-lam h) zI(x_k + h f(x_k, u, d) + h^2/2 J f)     (Eq. 5.32 in z)

with zI the bilinear interpolant (common/interp) and f(x, u, d) = a(x, u) + s e(x, d) given as
tables (dynamics.base): fu[k, iu] = a(x_k, u_iu) (one column in the fixed-law modes: the law's
u at node k, or a drift), ja[k or 0, iu] = da/dx there (2 x 2), ev[k or 0, id] = e(x_k, d_id),
s = ev_scale; in the HJI h depends on the candidate (`step_len`), in the fixed-law modes it is
h[k], one per node (hjb_update says why). The foot point lies in a cell next to
x_k (|foot - x_k| <= dx), so one corner of that cell may be x_k itself; each
candidate is solved for that
self-dependence exactly, z = c R / (1 - c b_self), which has the same fixed point as plain
iteration but needs no iterations on the node itself.

Accuracy (issue 10; measured against a converged reference, tests/bench/bench_hji_convergence.py):
- the step is chosen per candidate (u, d), h = dx / |f(x_k, u, d)| (less the second-order term,
  `step_len`), so every foot point lies one cell length from its node. One h per node for all
  controls (the largest speed of any control) moved the foot of the slow controls only a fraction
  of a cell, and each step then adds the bilinear interpolation's O(dx^2) error: with u = 0 ten
  cells from the pursuer (|f| = 3 against the node's bound 23) eight times as often as needed;
- the foot point is the second-order Taylor step x + h f + h^2/2 J f (J = da/dx, the u part's
  Jacobian): the first-order step of the pursuer's rotation spirals outward (|x + h w J x| > |x|),
  which biased V* upward by up to 0.5 s at grid 51;
- target and avoid discs are exact (`discs`): a candidate whose step segment enters the disc
  ends there, z = exp(-lam t_hit), instead of interpolating node values of a disc the grid holds
  only to within a cell -- at grid 51 (dx = 0.4, l = 0.75) the node-set capture disc alone put
  0.36 s on every value.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from ..interp import bilinear_split2, corner_weights2, eno_quadratic2
from .settings import Edge, Interp, Kind, Mode

# int constants for the jitted code (the enums name them for everyone else)
FREE, TARGET, AVOID, FIXED = int(Kind.FREE), int(Kind.TARGET), int(Kind.AVOID), int(Kind.FIXED)
EDGE_ABSORB, EDGE_FARFIELD, EDGE_TARGET = int(Edge.ABSORB), int(Edge.FARFIELD), int(Edge.TARGET)
MODE_HJI, MODE_REACH = int(Mode.HJI), int(Mode.HJB_REACH)
NO_DISCS = np.zeros((0, 4))  # rows (c1, c2, radius, kind): exact target (kind 1) / avoid (2) discs
# the HJI's foot interpolation (settings.Interp; the ENO quadratic reads nodes up to two cells from a
# node, so the march and the sweeps then re-evaluate a 5 x 5 neighbourhood: `reach_cells`)
INTERP_BILINEAR, INTERP_ENO = int(Interp.BILINEAR), int(Interp.ENO)


class KernelParams(NamedTuple):
    """The scalar settings a kernel needs (SolverSettings resolved to numbers)."""

    mode: int
    edge: int
    lam: float
    far_slope: float
    z_cap: float
    eps: float
    max_sweeps: int
    tables: int = 1  # the fixed-law modes' foot tables (feet_row); 0: hjb_update directly
    interp: int = INTERP_BILINEAR  # the HJI's foot interpolation (INTERP_ENO: the ENO quadratic)


@nb.njit(cache=True, inline="always")
def foot_value(z, n1, n2, lo1, lo2, dx, p1, p2, k_self, edge, lam, far_slope):
    """(b_self, rest) at a foot point, with the box edge treated as `edge` says.

    EDGE_FARFIELD: outside the box V(p) = V(proj p) + (|p| - |proj p|) * far_slope. Far from
    the pursuer the evader flees radially and the distance closes at vp - ve, so V grows with
    the slope 1/(vp - ve); extrapolating it (instead of clamping, which makes outside states as
    cheap as the edge and captures near the corners too early) keeps the edge from leaking into
    the box. Limitation: where every control leaves the box (the bottom edge once the turn
    radius is a sizeable part of the box, e.g. r = 3 in [-10, 10]^2) the extrapolation refers
    only to other edge values and those nodes stay at V = inf; use a box several turn diameters
    wide.
    """
    hi1 = lo1 + (n1 - 1) * dx
    hi2 = lo2 + (n2 - 1) * dx
    if p1 >= lo1 and p1 <= hi1 and p2 >= lo2 and p2 <= hi2:
        return bilinear_split2(z, n1, n2, lo1, lo2, dx, dx, p1, p2, k_self)
    if edge == EDGE_TARGET:
        return 0.0, 1.0
    if edge == EDGE_ABSORB or far_slope <= 0.0:
        return 0.0, 0.0
    q1 = min(max(p1, lo1), hi1)
    q2 = min(max(p2, lo2), hi2)
    b_self, rest = bilinear_split2(z, n1, n2, lo1, lo2, dx, dx, q1, q2, k_self)
    rp = math.sqrt(p1 * p1 + p2 * p2)
    extra = rp - math.sqrt(q1 * q1 + q2 * q2)
    f = math.exp(-lam * far_slope * max(extra, 0.0))
    return b_self * f, rest * f


@nb.njit(cache=True, inline="always")
def solve_self(c, b_self, rest):
    """Fixed point of z = c (b_self z + rest)."""
    den = 1.0 - c * b_self
    if den <= 1e-15:
        return 0.0
    return c * rest / den


@nb.njit(cache=True, inline="always")
def exp_neg(a):
    """exp(-a); a cubic for the tiny a = lam h of the solvers (relative error < 1e-13)."""
    if a < 1e-3:
        return 1.0 - a * (1.0 - a * (0.5 - a / 6.0))
    return math.exp(-a)


@nb.njit(cache=True, inline="always")
def step_len(dx, f1, f2, g1, g2):
    """The h with h |f| + h^2 |J f| / 2 = dx: the second-order foot lies within one cell length
    of the node. 0 when the velocity vanishes (a fixed point of that control).

    Euclidean, not |.|_inf: the inf-norm step (up to 1.41 dx along the diagonals) was 40 %
    faster and as accurate on V*, but smeared the thin escape region of gamma = 0.9, l = 0.5
    (10 % under Eq. 5.9's threshold) into capture at grid 201 (test_solvers)."""
    sp = math.sqrt(f1 * f1 + f2 * f2)
    if sp < 1e-12:
        return 0.0
    gn = math.sqrt(g1 * g1 + g2 * g2)
    return 2.0 * dx / (sp + math.sqrt(sp * sp + 2.0 * dx * gn))


@nb.njit(cache=True, inline="always")
def disc_hit(x1, x2, p1, p2, discs, near):
    """(s, kind) of the first disc of `discs` the segment x -> p enters (s in [0, 1] its
    fraction), (2, 0) if none; only discs flagged in the bitmask `near` are tested."""
    s_best = 2.0
    kind = 0
    d1 = p1 - x1
    d2 = p2 - x2
    A = d1 * d1 + d2 * d2
    if A <= 0.0:
        return s_best, kind
    for q in range(discs.shape[0]):
        if (near >> q) & 1 == 0:
            continue
        a1 = x1 - discs[q, 0]
        a2 = x2 - discs[q, 1]
        B = 2.0 * (a1 * d1 + a2 * d2)
        C = a1 * a1 + a2 * a2 - discs[q, 2] * discs[q, 2]
        disc = B * B - 4.0 * A * C
        if disc < 0.0:
            continue
        s = (-B - math.sqrt(disc)) / (2.0 * A)
        if 0.0 <= s <= 1.0 and s < s_best:
            s_best = s
            kind = int(discs[q, 3])
    return s_best, kind


@nb.njit(cache=True, inline="always")
def near_discs(x1, x2, dx, discs):
    """Bitmask of the discs whose rim lies within 1.5 dx of (x1, x2) (the longest step is dx)."""
    m = 0
    for q in range(discs.shape[0]):
        e1 = x1 - discs[q, 0]
        e2 = x2 - discs[q, 1]
        if math.sqrt(e1 * e1 + e2 * e2) <= discs[q, 2] + 1.5 * dx:
            m |= 1 << q
    return m


@nb.njit(cache=True, inline="always")
def candidate(z, n1, n2, lo1, lo2, dx, x1, x2, f1, f2, j11, j12, j21, j22, k_self, lam, edge,
              far_slope,
              discs, near, interp=INTERP_BILINEAR):
    """z of one control pair at (x1, x2): exp(-lam h) zI(foot), the foot the second-order step
    x + h f + h^2/2 J f (J = da/dx), h from `step_len`; a step entering a disc of `discs` ends
    there (target: exp(-lam t_hit), avoid: 0). k_self >= 0 solves the node's own weight exactly
    (bilinear); interp = INTERP_ENO reads zI as the ENO quadratic inside the box (the node's
    own weight, <= 0.09 at a foot one cell away, is then iterated by the sweeps)."""
    g1 = j11 * f1 + j12 * f2
    g2 = j21 * f1 + j22 * f2
    h = step_len(dx, f1, f2, g1, g2)
    if h <= 0.0:
        return 0.0  # at rest for this control: never reaches the target
    hh = 0.5 * h * h
    p1 = x1 + h * f1 + hh * g1
    p2 = x2 + h * f2 + hh * g2
    if near != 0:
        s, kind = disc_hit(x1, x2, p1, p2, discs, near)
        if kind == TARGET:
            return exp_neg(lam * s * h)
        if kind == AVOID:
            return 0.0
    c = exp_neg(lam * h)
    if interp == INTERP_ENO and p1 >= lo1 and p1 <= lo1 + (n1 - 1) * dx and p2 >= lo2 \
            and p2 <= lo2 + (n2 - 1) * dx:
        return c * eno_quadratic2(z, n1, n2, lo1, lo2, dx, dx, p1, p2)
    b_self, rest = foot_value(z, n1, n2, lo1, lo2, dx, p1, p2, k_self, edge, lam, far_slope)
    if k_self < 0:
        return c * (b_self + rest)
    return solve_self(c, b_self, rest)


@nb.njit(cache=True)
def hji_update(k, z, n1, n2, lo1, lo2, dx, fu, ja, ev, ev_scale, discs, lam, edge, far_slope,
               ubest, interp=INTERP_BILINEAR):
    """z at node k for the HJI in its upper form, V = min_u max_d (z = max_u min_d).

    Eq. 2.38 prints max_d min_u (the pursuer sees the evader's heading for the step). The upper
    value makes the pursuer commit to u for the step; both converge to the same V* as h -> 0
    (the Hamiltonian is separable, so its min max = max min), and the upper one errs towards
    escape, never claiming a capture the continuous game does not have. (This form was first
    chosen because max_d min_u "captured" at grid 101 for l = 0.2..0.35, gamma = 0.5 -- judged
    against the misprinted Eq. 5.9, l* = 0.390; by Isaacs' l* = 0.128, game.isaacs_capture_
    condition, capture there is right, and at grid 101 on [-10, 10]^2 both forms give the same
    finite/inf verdict for l = 0.15, 0.25, 0.35 at gamma = 0.5 and l = 0.5 at gamma = 0.9:
    measured, notes/H.md.)

    ubest[k] remembers the node's last maximising u and is tried first: a high best_u early lets
    the other controls stop at their first worse d (the value does not depend on the order).
    """
    i = k // n2
    j = k - i * n2
    x1 = lo1 + i * dx
    x2 = lo2 + j * dx
    ke = k if ev.shape[0] > 1 else 0
    near = near_discs(x1, x2, dx, discs)
    best_u = 0.0
    nu = fu.shape[1]
    first = ubest[k]
    for q in range(nu):
        iu = (first + q) % nu
        kj = k if ja.shape[0] > 1 else 0
        j11, j12, j21, j22 = ja[kj, iu, 0, 0], ja[kj, iu, 0, 1], ja[kj, iu, 1, 0], ja[kj, iu, 1, 1]
        a1 = fu[k, iu, 0]
        a2 = fu[k, iu, 1]
        worst_d = 1.0
        for jd in range(ev.shape[1]):
            cand = candidate(z, n1, n2, lo1, lo2, dx, x1, x2, a1 + ev_scale * ev[ke, jd, 0],
                             a2 + ev_scale * ev[ke, jd, 1], j11, j12, j21, j22, k, lam, edge,
                             far_slope, discs, near, interp)
            if cand < worst_d:
                worst_d = cand
                if worst_d <= best_u:
                    break  # this u cannot raise the maximum over u any more
        if worst_d > best_u:
            best_u = worst_d
            ubest[k] = iu
    return best_u


@nb.njit(cache=True)
def hjb_update(k, z, n1, n2, lo1, lo2, dx, h, fu, ev, ev_scale, lam, edge, sense):
    """z at node k for the fixed first-player part fu[k, 0] (Eq. 5.32 if sense > 0, Eq. 5.33 if
    sense < 0).

    sense > 0: d minimises the time to reach the target (max over d of z);
    sense < 0: d maximises it (min over d of z).

    The fixed-law problems keep the first-order step of one h[k] per node (|h f|_inf <= dx for
    every d): their result is a set ({V < inf}), whose border is a jump of V to inf, and the
    HJI's candidate step moves it (see the README on the sigma_2 error); the capture tests and
    bench_lambda were calibrated with this one.
    """
    i = k // n2
    j = k - i * n2
    x1 = lo1 + i * dx
    x2 = lo2 + j * dx
    hk = h[k]
    c = math.exp(-lam * hk)
    ke = k if ev.shape[0] > 1 else 0
    a1 = fu[k, 0, 0]
    a2 = fu[k, 0, 1]
    best = 0.0 if sense > 0 else 1.0
    for jd in range(ev.shape[1]):
        p1 = x1 + hk * (a1 + ev_scale * ev[ke, jd, 0])
        p2 = x2 + hk * (a2 + ev_scale * ev[ke, jd, 1])
        b_self, rest = foot_value(z, n1, n2, lo1, lo2, dx, p1, p2, k, edge, lam, 0.0)
        cand = solve_self(c, b_self, rest)
        if sense > 0:
            if cand > best:
                best = cand
        elif cand < best:
            best = cand
    return best


@nb.njit(cache=True)
def update_node(k, z, n1, n2, lo1, lo2, dx, h, fu, ja, ev, ev_scale, discs,
                                   prm, ubest):
    """The operator of mode prm.mode (settings.Mode) at node k."""
    if prm.mode == MODE_HJI:
        return hji_update(k, z, n1, n2, lo1, lo2, dx, fu, ja, ev, ev_scale, discs, prm.lam,
                          prm.edge,
                          prm.far_slope, ubest, prm.interp)
    sense = 1 if prm.mode == MODE_REACH else -1
    return hjb_update(k, z, n1, n2, lo1, lo2, dx, h, fu, ev, ev_scale, prm.lam, prm.edge, sense)


# ---------------------------------------------------------- foot tables of the fixed-law modes
#
# In the fixed-law modes (hjb_update) a node's foot points x_k + h_k (a_k + s e_d) do not depend
# on z, so the FMSL computes them once per node and solve -- the cell, the bilinear weights (the
# node's own weight apart) and c = exp(-lam h_k) -- and every later evaluation of the node (up
# to 8 in the march, 4-10 in the sweeps) only reads four z per heading: 0.19 against 0.65 us
# per evaluation at grid 201 (36 headings). The arithmetic is hjb_update's, operation for
# operation, so the values are bit-identical to it (the classic method still calls hjb_update:
# tests/test_solvers compares the two). A row also records which of the node's 3 x 3
# neighbours its feet read (`dep`, bit (di + 1) * 3 + (dj + 1)), so a neighbour's change
# re-evaluates only the nodes that read it (band_sweeps) -- the skipped evaluations would have
# returned the value already computed, so that too leaves every value as it was.
# Rows are numbered in the order nodes are first evaluated: slot[k] = row of node k or -1,
# slot[nn] = rows in use; the arrays double when full (feet_grow).
FEET_MIN_ROWS = 1024


@nb.njit(cache=True)
def feet_alloc(nn, nd, rows):
    """Empty foot tables (slot, base, wts, bself, cc, dep) for nn nodes and nd headings with
    room for `rows` nodes."""
    slot = np.full(nn + 1, -1, dtype=np.int64)
    slot[nn] = 0
    rows = max(min(rows, nn), 1)
    return (slot, np.empty((rows, nd), dtype=np.int64), np.empty((rows, nd, 4)),
            np.empty((rows, nd)), np.empty(rows), np.empty(rows, dtype=np.int64))


@nb.njit(cache=True)
def feet_grow(base, wts, bself, cc, dep):
    """The same tables with twice the rows."""
    rows = base.shape[0]
    nb2 = np.empty((2 * rows, base.shape[1]), dtype=np.int64)
    nw = np.empty((2 * rows, base.shape[1], 4))
    ns = np.empty((2 * rows, base.shape[1]))
    nc = np.empty(2 * rows)
    nd = np.empty(2 * rows, dtype=np.int64)
    nb2[:rows] = base
    nw[:rows] = wts
    ns[:rows] = bself
    nc[:rows] = cc
    nd[:rows] = dep
    return nb2, nw, ns, nc, nd


@nb.njit(cache=True)
def feet_row(k, r, base, wts, bself, cc, dep, n1, n2, lo1, lo2, dx, h, fu, ev, ev_scale, lam):
    """Fill row r with node k's feet: hjb_update's foot point, foot_value's box test and
    bilinear_split2's cell and weights (a corner on node k moves to bself, a zero weight
    stays 0), base = the cell's lower-left node or -1 outside the box."""
    i = k // n2
    j = k - i * n2
    x1 = lo1 + i * dx
    x2 = lo2 + j * dx
    hk = h[k]
    cc[r] = math.exp(-lam * hk)
    ke = k if ev.shape[0] > 1 else 0
    a1 = fu[k, 0, 0]
    a2 = fu[k, 0, 1]
    hi1 = lo1 + (n1 - 1) * dx
    hi2 = lo2 + (n2 - 1) * dx
    mask = 0
    for jd in range(ev.shape[1]):
        p1 = x1 + hk * (a1 + ev_scale * ev[ke, jd, 0])
        p2 = x2 + hk * (a2 + ev_scale * ev[ke, jd, 1])
        b_self = 0.0
        if p1 >= lo1 and p1 <= hi1 and p2 >= lo2 and p2 <= hi2:
            i0, j0, w00, w01, w10, w11 = corner_weights2(n1, n2, lo1, lo2, dx, dx, p1, p2)
            base[r, jd] = i0 * n2 + j0
            for q, w in enumerate((w00, w01, w10, w11)):
                if w > 0.0:
                    di = i0 + q // 2 - i
                    dj = j0 + q % 2 - j
                    if di == 0 and dj == 0:
                        b_self += w
                        w = 0.0
                    elif -1 <= di <= 1 and -1 <= dj <= 1:
                        mask |= 1 << ((di + 1) * 3 + (dj + 1))
                    else:
                        mask = -1  # a foot beyond the neighbours: every change counts
                else:
                    w = 0.0
                wts[r, jd, q] = w
        else:
            base[r, jd] = -1
        bself[r, jd] = b_self
    dep[r] = mask


@nb.njit(cache=True, inline="always")
def feet_new_row(k, slot, base, wts, bself, cc, dep, n1, n2, lo1, lo2, dx, h, fu, ev, ev_scale,
                 lam):
    """Give node k the next row (the tables doubled if full) and fill it; returns the tables
    -- once per node and solve, so the tuple costs nothing per evaluation."""
    nn = n1 * n2
    r = slot[nn]
    if r == base.shape[0]:
        base, wts, bself, cc, dep = feet_grow(base, wts, bself, cc, dep)
    feet_row(k, r, base, wts, bself, cc, dep, n1, n2, lo1, lo2, dx, h, fu, ev, ev_scale, lam)
    slot[k] = r
    slot[nn] = r + 1
    return base, wts, bself, cc, dep


@nb.njit(cache=True, inline="always")
def hjb_table_update(r, z, n2, base, wts, bself, cc, out_rest, sense):
    """hjb_update of the node of row r, from the row (bit-identical): out_rest is the rest of
    a foot outside the box (1 for Edge.TARGET, else 0)."""
    c = cc[r]
    best = 0.0 if sense > 0 else 1.0
    for jd in range(base.shape[1]):
        b = base[r, jd]
        if b < 0:
            cand = solve_self(c, 0.0, out_rest)
        else:
            rest = 0.0
            rest += wts[r, jd, 0] * z[b]
            rest += wts[r, jd, 1] * z[b + 1]
            rest += wts[r, jd, 2] * z[b + n2]
            rest += wts[r, jd, 3] * z[b + n2 + 1]
            cand = solve_self(c, bself[r, jd], rest)
        if sense > 0:
            if cand > best:
                best = cand
        elif cand < best:
            best = cand
    return best


@nb.njit(cache=True, inline="always")
def node_value(k, z, n1, n2, lo1, lo2, dx, h, fu, ja, ev, ev_scale, discs, prm, ubest, tab, slot,
               base, wts, bself, cc):
    """The operator at node k: from its foot table row if tab (the row exists), else
    update_node."""
    if tab:
        return hjb_table_update(slot[k], z, n2, base, wts, bself, cc,
                                1.0 if prm.edge == EDGE_TARGET else 0.0,
                                1 if prm.mode == MODE_REACH else -1)
    return update_node(k, z, n1, n2, lo1, lo2, dx, h, fu, ja, ev, ev_scale, discs, prm, ubest)


@nb.njit(cache=True, inline="always")
def uses_tables(prm):
    return prm.mode != MODE_HJI and prm.tables != 0


@nb.njit(cache=True, inline="always")
def reach_cells(prm):
    """How many cells from a node its candidates read: 1 (a foot within one cell, bilinear), 2
    for the ENO quadratic's 4 x 4 stencil."""
    return 2 if prm.mode == MODE_HJI and prm.interp == INTERP_ENO else 1


@nb.njit(cache=True, inline="always")
def reads(slot, dep, m, di, dj):
    """Whether node m's value reads its neighbour at offset (di, dj) (no row yet: True)."""
    r = slot[m]
    if r < 0:
        return True
    return (dep[r] >> ((di + 1) * 3 + (dj + 1))) & 1 == 1


@nb.njit(cache=True)
def candidates_at(x1, x2, z, n1, n2, lo1, lo2, dx, fu_x, ja_x, ev_x, ev_scale, discs, lam, edge,
                  far_slope, interp=INTERP_BILINEAR):
    """All candidates z[iu, jd] at a continuous state (the feedback laws' one-step look-ahead,
    the same operator the solvers iterate): fu_x (n_u, 2) = a(x, u), ja_x (n_u, 2, 2) its
    Jacobians, ev_x (n_d, 2) = e(x, d); interp: the solve's (ValueFunction.interp)."""
    near = near_discs(x1, x2, dx, discs)
    out = np.empty((fu_x.shape[0], ev_x.shape[0]))
    for iu in range(fu_x.shape[0]):
        for jd in range(ev_x.shape[0]):
            out[iu, jd] = candidate(z, n1, n2, lo1, lo2, dx, x1, x2,
                                    fu_x[iu, 0] + ev_scale * ev_x[jd, 0],
                                    fu_x[iu, 1] + ev_scale * ev_x[jd, 1], ja_x[iu, 0, 0],
                                    ja_x[iu, 0, 1], ja_x[iu, 1, 0], ja_x[iu, 1, 1], -1, lam,
                                    edge, far_slope, discs, near, interp)
    return out


# ---------------------------------------------------------------- binary max-heap on z


@nb.njit(cache=True, inline="always")
def heap_push(keys, items, size, key, item):
    pos = size
    keys[pos] = key
    items[pos] = item
    while pos > 0:
        parent = (pos - 1) >> 1
        if keys[parent] >= keys[pos]:
            break
        keys[parent], keys[pos] = keys[pos], keys[parent]
        items[parent], items[pos] = items[pos], items[parent]
        pos = parent
    return size + 1


@nb.njit(cache=True, inline="always")
def heap_pop(keys, items, size):
    key = keys[0]
    item = items[0]
    size -= 1
    keys[0] = keys[size]
    items[0] = items[size]
    pos = 0
    while True:
        left = 2 * pos + 1
        if left >= size:
            break
        child = left
        if left + 1 < size and keys[left + 1] > keys[left]:
            child = left + 1
        if keys[pos] >= keys[child]:
            break
        keys[pos], keys[child] = keys[child], keys[pos]
        items[pos], items[child] = items[child], items[pos]
        pos = child
    return key, item, size


@nb.njit(cache=True)
def fmsl(kind, z_fix, n1, n2, lo1, lo2, dx, h, fu, ja, ev, ev_scale, discs, prm):
    """Fast-marching semi-Lagrangian solve (Alg. 5 / Alg. 6), then sweeps on the band.

    March: accepted set = popped nodes, narrow band = the heap, far = never evaluated (z = 0,
    w = 1). The band node with the largest z (smallest V) is accepted and frozen; its 8
    neighbours -- the only nodes whose foot cells can contain it -- are (re)computed.

    Causality (a node depends only on smaller values) fails here: the foot cell spans a whole
    cell, and for the fixed-pursuer-law problems the velocity set need not contain 0, so a node
    can lean on a neighbour accepted after it. The march therefore yields a lower bound of z
    (every value it froze is the operator applied to values below the solution). Gauss-Seidel
    sweeps restricted to the touched band (accepted + band nodes, growing when a new node turns
    positive) then run to convergence, so the result is the least fixed point of the same
    operator value iteration converges to -- while nodes that cannot reach the set are never
    touched. Nodes of kind FIXED hold z_fix (the boundary data of a refined patch) and are
    never updated. Returns (z, touched flags, node evaluations, ok).
    """
    lam, z_cap, eps, max_sweeps = prm.lam, prm.z_cap, prm.eps, prm.max_sweeps
    nn = n1 * n2
    z = np.zeros(nn)
    ubest = np.full(nn, fu.shape[1] // 2, dtype=np.int64)
    touched = np.zeros(nn, dtype=np.uint8)
    accepted = np.zeros(nn, dtype=np.uint8)
    rc = reach_cells(prm)
    nb_cells = (2 * rc + 1) ** 2 - 1  # pushes per accepted node, at most
    keys = np.empty(nb_cells * nn + 16)
    items = np.empty(nb_cells * nn + 16, dtype=np.int64)
    size = 0
    tab = uses_tables(prm)
    slot, base, wts, bself, cc, dep = feet_alloc(nn, ev.shape[1], FEET_MIN_ROWS if tab else 1)
    out_rest = 1.0 if prm.edge == EDGE_TARGET else 0.0
    sense = 1 if prm.mode == MODE_REACH else -1
    for k in range(nn):
        if kind[k] == TARGET:
            z[k] = 1.0
            touched[k] = 1
            size = heap_push(keys, items, size, 1.0, k)
        elif kind[k] == FIXED:  # a given value (z_fix): accepted when the march reaches it
            z[k] = z_fix[k]
            touched[k] = 1
            if z[k] > 0.0:
                size = heap_push(keys, items, size, z[k], k)
    evals = 0
    imin, imax, jmin, jmax = n1, -1, n2, -1
    while size > 0:
        key, k, size = heap_pop(keys, items, size)
        if accepted[k] == 1 or key < z[k]:
            continue
        accepted[k] = 1
        i = k // n2
        j = k - i * n2
        for di in range(-rc, rc + 1):
            ii = i + di
            if ii < 0 or ii >= n1:
                continue
            for dj in range(-rc, rc + 1):
                jj = j + dj
                if jj < 0 or jj >= n2:
                    continue
                m = ii * n2 + jj
                if kind[m] != FREE or accepted[m] == 1:
                    continue
                touched[m] = 1
                imin, imax = min(imin, ii), max(imax, ii)
                jmin, jmax = min(jmin, jj), max(jmax, jj)
                if tab and slot[m] < 0:
                    base, wts, bself, cc, dep = feet_new_row(m, slot, base, wts, bself, cc, dep, n1,
                                                             n2, lo1, lo2, dx, h, fu, ev,
                                                             ev_scale, lam)
                if tab:
                    cand = hjb_table_update(slot[m], z, n2, base, wts, bself, cc, out_rest, sense)
                else:
                    cand = update_node(m, z, n1, n2, lo1, lo2, dx, h, fu, ja, ev, ev_scale,
                                       discs, prm, ubest)
                evals += 1
                if cand >= z_cap and cand > z[m]:
                    z[m] = cand
                    if size < keys.shape[0]:
                        size = heap_push(keys, items, size, cand, m)
    ok, evals_s, _ = band_sweeps(z, touched, touched.copy(), imin, imax, jmin, jmax, kind,
                                 n1, n2, lo1, lo2, dx, h, fu, ja, ev, ev_scale, discs, prm,
                                 ubest, -1, slot, base, wts, bself, cc, dep)
    return z, touched, evals + evals_s, ok


@nb.njit(cache=True)
def band_sweeps(z, touched, dirty, imin, imax, jmin, jmax, kind, n1, n2, lo1, lo2, dx, h, fu,
                ja, ev,
                ev_scale, discs, prm, ubest, max_falls, slot, base, wts, bself, cc, dep):
    """Gauss-Seidel sweeps on the band (in place on z, touched, dirty): a node is recomputed only
    while one of its neighbours changed by more than eps (in time units) since it was last
    computed; a node that turns positive adds its neighbours to the band. Returns (ok, node
    evaluations, fell): fell counts values that dropped by more than eps, which cannot happen
    from a start below the solution of a monotone operator. max_falls >= 0: more falls than
    that stop the sweeps (ok False: the caller's start was not a lower bound, kernels.fmsl_from);
    < 0: never stop for falls (the cold solve)."""
    lam, z_cap, eps, max_sweeps = prm.lam, prm.z_cap, prm.eps, prm.max_sweeps
    tol = lam * eps
    evals = 0
    fell = 0
    nn = n1 * n2
    tab = uses_tables(prm)
    out_rest = 1.0 if prm.edge == EDGE_TARGET else 0.0
    sense = 1 if prm.mode == MODE_REACH else -1
    rc = reach_cells(prm)
    for sweep in range(max_sweeps):
        any_dirty = False
        order = sweep % 4
        ni = imax - imin + 1
        nj = jmax - jmin + 1
        for a in range(ni):
            i = imin + a if (order & 1) == 0 else imax - a
            for b in range(nj):
                j = jmin + b if (order & 2) == 0 else jmax - b
                k = i * n2 + j
                if dirty[k] == 0:
                    continue
                dirty[k] = 0
                if kind[k] != FREE:
                    continue
                if tab and slot[k] < 0:
                    base, wts, bself, cc, dep = feet_new_row(k, slot, base, wts, bself, cc, dep, n1,
                                                             n2, lo1, lo2, dx, h, fu, ev,
                                                             ev_scale, lam)
                if tab:
                    cand = hjb_table_update(slot[k], z, n2, base, wts, bself, cc, out_rest, sense)
                else:
                    cand = update_node(k, z, n1, n2, lo1, lo2, dx, h, fu, ja, ev, ev_scale,
                                       discs, prm, ubest)
                evals += 1
                if cand < z_cap:
                    cand = 0.0
                if abs(cand - z[k]) <= tol * max(z[k], 1e-300):
                    continue
                if cand < z[k]:
                    fell += 1
                    if 0 <= max_falls < fell:
                        return False, evals, fell
                z[k] = cand
                for di in range(-rc, rc + 1):
                    ii = i + di
                    if ii < 0 or ii >= n1:
                        continue
                    for dj in range(-rc, rc + 1):
                        jj = j + dj
                        if jj < 0 or jj >= n2:
                            continue
                        m = ii * n2 + jj
                        if kind[m] == FREE and not (di == 0 and dj == 0):
                            if not tab or reads(slot, dep, m, -di, -dj):
                                dirty[m] = 1
                                any_dirty = True
                            if touched[m] == 0:
                                # a newly reached node's neighbours join the band
                                touched[m] = 1
                                imin, imax = min(imin, ii), max(imax, ii)
                                jmin, jmax = min(jmin, jj), max(jmax, jj)
        if not any_dirty:
            return True, evals, fell
    return False, evals, fell


@nb.njit(cache=True)
def fmsl_from(z0, touched0, kind, n1, n2, lo1, lo2, dx, h, fu, ja, ev, ev_scale, discs, prm,
              max_falls):
    """The FMSL's fixed point started from z0, a lower bound of it (the warm start of the
    recursive update, partition.PartitionUpdater): no march, only band sweeps over touched0 (the
    previous band: every node whose foot cell can hold a positive value) with every node dirty.
    From a lower bound the monotone operator only raises values, and the sweeps end at the same
    least fixed point as fmsl (within eps). FIXED nodes keep z0's values.

    The discrete operator is not exactly monotone in the evader's speed (the step h of a node
    shrinks as ve grows), so a start from a smaller ve can lie a little above the new solution
    at a few nodes (measured: 1-4 nodes of 1200-2300 at grid 51, ve_hat 1.3-1.94). The sweeps
    are the same contraction from any start -- an iterate above the fixed point comes down, it
    cannot stop early while it moves by more than eps -- so up to max_falls falls are let
    through (the result then matched the cold one: labels identical, |dV| <= 5.5e-4 s). More
    falls mean z0 was not a lower bound (say the value of a larger ve, from which unreachable
    nodes would decay only by exp(-lam h) per sweep): ok is False and the caller solves cold.
    Returns (z, touched, node evaluations, ok, falls)."""
    nn = n1 * n2
    z = z0.copy()
    touched = touched0.copy()
    ubest = np.full(nn, fu.shape[1] // 2, dtype=np.int64)
    imin, imax, jmin, jmax = n1, -1, n2, -1
    for k in range(nn):
        if kind[k] == TARGET:
            z[k] = 1.0
            touched[k] = 1
        elif kind[k] == AVOID:
            z[k] = 0.0
        if touched[k] == 1:
            i = k // n2
            j = k - i * n2
            imin, imax = min(imin, i), max(imax, i)
            jmin, jmax = min(jmin, j), max(jmax, j)
    if imax < 0:
        return z, touched, 0, True, 0
    rows = 2 * (imax - imin + 1) * (jmax - jmin + 1) if uses_tables(prm) else 1
    slot, base, wts, bself, cc, dep = feet_alloc(nn, ev.shape[1], rows)
    ok, evals, fell = band_sweeps(z, touched, touched.copy(), imin, imax, jmin, jmax, kind,
                                  n1, n2, lo1, lo2, dx, h, fu, ja, ev, ev_scale, discs, prm,
                                  ubest, max_falls, slot, base, wts, bself, cc, dep)
    return z, touched, evals, ok and fell <= max_falls, fell


@nb.njit(cache=True)
def value_iteration(kind, z_fix, n1, n2, lo1, lo2, dx, h, fu, ja, ev, ev_scale, discs, prm):
    """Classic semi-Lagrangian value iteration (Alg. 1 / Alg. 2) over the full grid.

    In-place sweeps over every free node, alternating the four sweep orders, until the L2 norm
    of the change of w (Eq. 2.29), expressed in time units (divided by lam), is below eps.
    Returns (z, sweeps, ok).
    """
    lam, z_cap, eps, max_sweeps = prm.lam, prm.z_cap, prm.eps, prm.max_sweeps
    nn = n1 * n2
    z = np.zeros(nn)
    ubest = np.full(nn, fu.shape[1] // 2, dtype=np.int64)
    for k in range(nn):
        if kind[k] == TARGET:
            z[k] = 1.0
        elif kind[k] == FIXED:
            z[k] = z_fix[k]
    for sweep in range(max_sweeps):
        acc = 0.0
        order = sweep % 4
        for a in range(n1):
            i = a if (order & 1) == 0 else n1 - 1 - a
            for b in range(n2):
                j = b if (order & 2) == 0 else n2 - 1 - b
                k = i * n2 + j
                if kind[k] != FREE:
                    continue
                cand = update_node(k, z, n1, n2, lo1, lo2, dx, h, fu, ja, ev, ev_scale, discs,
                                   prm, ubest)
                if cand < z_cap:
                    cand = 0.0
                diff = cand - z[k]
                acc += diff * diff
                z[k] = cand
        if math.sqrt(acc) / lam < eps:
            return z, sweep + 1, True
    return z, max_sweeps, False


@nb.njit(cache=True)
def interp_z_many(z, n1, n2, lo1, lo2, dx, p1, p2, edge, lam, far_slope, interp=INTERP_BILINEAR):
    """Interpolated z at continuous points p1, p2 (same-shape arrays), the box edge as `edge`;
    interp = INTERP_ENO: the ENO quadratic inside the box (as `candidate` reads it)."""
    out = np.empty(p1.shape)
    a1 = p1.reshape(-1)
    a2 = p2.reshape(-1)
    o = out.reshape(-1)
    hi1 = lo1 + (n1 - 1) * dx
    hi2 = lo2 + (n2 - 1) * dx
    for k in range(a1.shape[0]):
        q1, q2 = a1[k], a2[k]
        if interp == INTERP_ENO and q1 >= lo1 and q1 <= hi1 and q2 >= lo2 and q2 <= hi2:
            o[k] = eno_quadratic2(z, n1, n2, lo1, lo2, dx, dx, q1, q2)
            continue
        b_self, rest = foot_value(z, n1, n2, lo1, lo2, dx, q1, q2, -1, edge, lam, far_slope)
        o[k] = b_self + rest
    return out
