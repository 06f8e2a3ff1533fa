"""Numba kernels shared by the semi-Lagrangian solvers (Eq. 2.39-2.46, 5.32, 5.33).

Values are stored as z = exp(-lam V) = 1 - w (w the Kruzkov transform): z = 1 on the target,
z = 0 where V = inf. One semi-Lagrangian step of length h from node k reads

    z_k = exp(-lam h) * opt_{controls} zI(x_k + h f(x_k, u, d))              (Eq. 5.32 in z)

with zI the bilinear interpolant. The foot point lies in a cell next to x_k (h is chosen per node
so that |h f|_inf <= dx), so one corner of that cell may be x_k itself; each candidate is solved
for that self-dependence exactly, z = c R / (1 - c b_self), which has the same fixed point as
plain iteration but needs no iterations on the node itself.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

# node kinds
FREE = 0
TARGET = 1  # z = 1 (V = 0)
AVOID = 2  # z = 0 (V = inf), absorbing

# edge treatment for foot points outside the box
EDGE_ABSORB = 0  # leaving the box = never reaching the target (HJB problems)
EDGE_FARFIELD = 1  # HJI: V extrapolated outward with the far-field slope 1/(vp - ve)
EDGE_TARGET = 2  # leaving the box counts as reaching the target (leaving a partition, Eq. 5.33)


@nb.njit(cache=True, inline="always")
def _interp_split(z, n, lo, dx, p1, p2, k_self):
    """Bilinear interpolation of z at (p1, p2) inside the box, split as (weight on k_self, rest)."""
    fi = (p1 - lo) / dx
    fj = (p2 - lo) / dx
    i0 = int(math.floor(fi))
    j0 = int(math.floor(fj))
    if i0 > n - 2:
        i0 = n - 2
    if j0 > n - 2:
        j0 = n - 2
    if i0 < 0:
        i0 = 0
    if j0 < 0:
        j0 = 0
    s = fi - i0
    t = fj - j0
    b_self = 0.0
    rest = 0.0
    for a in range(2):
        wi = (1.0 - s) if a == 0 else s
        for c in range(2):
            wj = (1.0 - t) if c == 0 else t
            w = wi * wj
            if w > 0.0:
                kk = (i0 + a) * n + (j0 + c)
                if kk == k_self:
                    b_self += w
                else:
                    rest += w * z[kk]
    return b_self, rest


@nb.njit(cache=True, inline="always")
def foot_value(z, n, lo, dx, p1, p2, k_self, edge, lam, far_slope):
    """(b_self, rest) at a foot point, with the box edge treated as `edge` says.

    EDGE_FARFIELD: outside the box V(p) = V(proj p) + (|p| - |proj p|) / (vp - ve). Far from the
    pursuer the evader flees radially and the distance closes at vp - ve, so V grows with that
    slope; extrapolating it (instead of clamping, which makes outside states as cheap as the edge
    and captures near the corners too early) keeps the edge from leaking into the box.
    Limitation: where every control leaves the box (the bottom edge once the turn radius is a
    sizeable part of the box, e.g. r = 3 in [-10, 10]^2) the extrapolation refers only to other
    edge values and those nodes stay at V = inf; use a box several turn diameters wide.
    """
    hi = lo + (n - 1) * dx
    if p1 >= lo and p1 <= hi and p2 >= lo and p2 <= hi:
        return _interp_split(z, n, lo, dx, p1, p2, k_self)
    if edge == EDGE_TARGET:
        return 0.0, 1.0
    if edge == EDGE_ABSORB or far_slope <= 0.0:
        return 0.0, 0.0
    q1 = min(max(p1, lo), hi)
    q2 = min(max(p2, lo), hi)
    b_self, rest = _interp_split(z, n, lo, dx, q1, q2, k_self)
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
def node_h(x1, x2, vp, ve, r, umax, dx):
    """Per-node time step: the largest h with |h f(x, u, d)|_inf <= dx for every control."""
    a1 = vp * abs(x2) * umax / r + ve
    a2 = vp * abs(x1) * umax / r + vp + ve
    m = max(a1, a2)
    return dx / m


@nb.njit(cache=True)
def hji_update(k, z, n, lo, dx, vp, ve, r, u_vals, sd, cd, lam, edge, far_slope):
    """z at node k for the HJI in its upper form, V = min_u max_d (z = max_u min_d).

    Eq. 2.38 prints max_d min_u (the pursuer sees the evader's heading for the step); on a grid
    that information advantage lets the pursuer "capture" where Isaacs' condition fails (seen at
    grid 101 for l = 0.2..0.35, gamma = 0.5). The upper value makes the pursuer commit to u for
    the step; both converge to the same V* as h -> 0 (Isaacs' condition holds, the dynamics are
    separable), and the upper one never claims a capture the continuous game does not have.
    """
    i = k // n
    j = k - i * n
    x1 = lo + i * dx
    x2 = lo + j * dx
    umax = 0.0
    for u in u_vals:
        umax = max(umax, abs(u))
    h = node_h(x1, x2, vp, ve, r, umax, dx)
    c = math.exp(-lam * h)
    best_u = 0.0
    for u in u_vals:
        w = vp * u / r
        q1 = x1 + h * (-w * x2)
        q2 = x2 + h * (w * x1 - vp)
        worst_d = 1.0
        for jd in range(sd.shape[0]):
            p1 = q1 + h * ve * sd[jd]
            p2 = q2 + h * ve * cd[jd]
            b_self, rest = foot_value(z, n, lo, dx, p1, p2, k, edge, lam, far_slope)
            cand = solve_self(c, b_self, rest)
            if cand < worst_d:
                worst_d = cand
                if worst_d <= best_u:
                    break  # this u cannot raise the maximum over u any more
        if worst_d > best_u:
            best_u = worst_d
    return best_u


@nb.njit(cache=True)
def hjb_update(k, z, n, lo, dx, vp, ve, r, u_node, sd, cd, lam, edge, sense):
    """z at node k for a fixed pursuer law u_node (Eq. 5.32 if sense > 0, Eq. 5.33 if sense < 0).

    sense > 0: the evader minimises the time to reach the target (max over d of z);
    sense < 0: the evader maximises it (min over d of z).
    """
    i = k // n
    j = k - i * n
    x1 = lo + i * dx
    x2 = lo + j * dx
    u = u_node[k]
    h = node_h(x1, x2, vp, ve, r, abs(u), dx)
    c = math.exp(-lam * h)
    w = vp * u / r
    best = 0.0 if sense > 0 else 1.0
    for jd in range(sd.shape[0]):
        p1 = x1 + h * (-w * x2 + ve * sd[jd])
        p2 = x2 + h * (w * x1 - vp + ve * cd[jd])
        b_self, rest = foot_value(z, n, lo, dx, p1, p2, k, edge, lam, 0.0)
        cand = solve_self(c, b_self, rest)
        if sense > 0:
            if cand > best:
                best = cand
        elif cand < best:
            best = cand
    return best


@nb.njit(cache=True)
def update_node(mode, k, z, n, lo, dx, vp, ve, r, u_vals, u_node, sd, cd, lam, edge, far_slope):
    """mode 0: HJI; mode 1: HJB evader reaching (5.32); mode 2: HJB evader avoiding (5.33)."""
    if mode == 0:
        return hji_update(k, z, n, lo, dx, vp, ve, r, u_vals, sd, cd, lam, edge, far_slope)
    sense = 1 if mode == 1 else -1
    return hjb_update(k, z, n, lo, dx, vp, ve, r, u_node, sd, cd, lam, edge, sense)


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
def fmsl(mode, kind, n, lo, dx, vp, ve, r, u_vals, u_node, sd, cd, lam, edge, far_slope,
         z_cap, eps, max_sweeps):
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
    touched. Returns (z, touched flags, node evaluations, ok).
    """
    nn = n * n
    z = np.zeros(nn)
    touched = np.zeros(nn, dtype=np.uint8)
    accepted = np.zeros(nn, dtype=np.uint8)
    keys = np.empty(8 * nn + 16)
    items = np.empty(8 * nn + 16, dtype=np.int64)
    size = 0
    for k in range(nn):
        if kind[k] == TARGET:
            z[k] = 1.0
            touched[k] = 1
            size = heap_push(keys, items, size, 1.0, k)
    evals = 0
    imin, imax, jmin, jmax = n, -1, n, -1
    while size > 0:
        key, k, size = heap_pop(keys, items, size)
        if accepted[k] == 1 or key < z[k]:
            continue
        accepted[k] = 1
        i = k // n
        j = k - i * n
        for di in range(-1, 2):
            ii = i + di
            if ii < 0 or ii >= n:
                continue
            for dj in range(-1, 2):
                jj = j + dj
                if jj < 0 or jj >= n:
                    continue
                m = ii * n + jj
                if kind[m] != FREE or accepted[m] == 1:
                    continue
                touched[m] = 1
                imin, imax = min(imin, ii), max(imax, ii)
                jmin, jmax = min(jmin, jj), max(jmax, jj)
                cand = update_node(mode, m, z, n, lo, dx, vp, ve, r, u_vals, u_node, sd, cd,
                                   lam, edge, far_slope)
                evals += 1
                if cand >= z_cap and cand > z[m]:
                    z[m] = cand
                    if size < keys.shape[0]:
                        size = heap_push(keys, items, size, cand, m)
    # Gauss-Seidel sweeps on the band: a node is recomputed only while one of its neighbours
    # changed by more than eps (in time units) since it was last computed.
    dirty = touched.copy()
    tol = lam * eps
    for sweep in range(max_sweeps):
        any_dirty = False
        order = sweep % 4
        ni = imax - imin + 1
        nj = jmax - jmin + 1
        for a in range(ni):
            i = imin + a if (order & 1) == 0 else imax - a
            for b in range(nj):
                j = jmin + b if (order & 2) == 0 else jmax - b
                k = i * n + j
                if dirty[k] == 0:
                    continue
                dirty[k] = 0
                if kind[k] != FREE:
                    continue
                cand = update_node(mode, k, z, n, lo, dx, vp, ve, r, u_vals, u_node, sd, cd,
                                   lam, edge, far_slope)
                evals += 1
                if cand < z_cap:
                    cand = 0.0
                if abs(cand - z[k]) <= tol * max(z[k], 1e-300):
                    continue
                z[k] = cand
                for di in range(-1, 2):
                    ii = i + di
                    if ii < 0 or ii >= n:
                        continue
                    for dj in range(-1, 2):
                        jj = j + dj
                        if jj < 0 or jj >= n:
                            continue
                        m = ii * n + jj
                        if kind[m] == FREE and not (di == 0 and dj == 0):
                            dirty[m] = 1
                            any_dirty = True
                            if touched[m] == 0:
                                # a newly reached node's neighbours join the band
                                touched[m] = 1
                                imin, imax = min(imin, ii), max(imax, ii)
                                jmin, jmax = min(jmin, jj), max(jmax, jj)
        if not any_dirty:
            return z, touched, evals, True
    return z, touched, evals, False


@nb.njit(cache=True)
def value_iteration(mode, kind, n, lo, dx, vp, ve, r, u_vals, u_node, sd, cd, lam, edge,
                    far_slope, z_cap, eps, max_sweeps):
    """Classic semi-Lagrangian value iteration (Alg. 1 / Alg. 2) over the full grid.

    In-place sweeps over every free node, alternating the four sweep orders, until the L2 norm
    of the change of w (Eq. 2.29), expressed in time units (divided by lam), is below eps.
    Returns (z, sweeps, ok).
    """
    nn = n * n
    z = np.zeros(nn)
    for k in range(nn):
        if kind[k] == TARGET:
            z[k] = 1.0
    for sweep in range(max_sweeps):
        acc = 0.0
        order = sweep % 4
        for a in range(n):
            i = a if (order & 1) == 0 else n - 1 - a
            for b in range(n):
                j = b if (order & 2) == 0 else n - 1 - b
                k = i * n + j
                if kind[k] != FREE:
                    continue
                cand = update_node(mode, k, z, n, lo, dx, vp, ve, r, u_vals, u_node, sd, cd,
                                   lam, edge, far_slope)
                if cand < z_cap:
                    cand = 0.0
                diff = cand - z[k]
                acc += diff * diff
                z[k] = cand
        if math.sqrt(acc) / lam < eps:
            return z, sweep + 1, True
    return z, max_sweeps, False


@nb.njit(cache=True)
def interp_z_at(z, n, lo, dx, p1, p2, edge, lam, far_slope):
    """Interpolated z at a continuous point (no self split)."""
    b_self, rest = foot_value(z, n, lo, dx, p1, p2, -1, edge, lam, far_slope)
    return b_self + rest
