"""THE bilinear interpolation on a regular n1 x n2 node grid with origin (lo1, lo2) and spacings
(d1, d2): node [i, j] = (lo1 + i d1, lo2 + j d2), flattened in C order (k = i n2 + j).

The cell of a point is clamped to the grid, so a point on the upper edge uses the last cell.
Corners with zero weight are skipped: an infinite value there does not turn the result into nan,
while an infinite corner with positive weight gives inf. The solver kernels (common/hj/kernels)
use `bilinear_split` inside their numba loops (the square grid: n1 = n2 = n, lo1 = lo2 = lo,
d1 = d2 = dx); Grid.interpolate calls `bilinear`; `bilinear_points` serves many points of any
node table at once.

`eno_quadratic2` is the HJI solver's higher-order option (settings.Interp.ENO): the ENO
quadratic along each axis in turn (`eno2`), clipped to the range of the four corners of the
point's cell, so it makes no new extremum (bounded like the bilinear); it is exact for
quadratics and for kinks on node lines, and smears a jump of the interpolated function over
fewer cells along a path of many steps than the bilinear (README, Ch. 4). A smooth cubic
(Catmull-Rom) was tried first: it undershoots a kink at a node (0.15 for |x| = 0.3 at t = 0.3),
and the HJI on it converged to V*(0, 1) = 0.51 s on the universal line of l = 0.3 (0.70 s).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np


@nb.njit(cache=True, inline="always")
def cell2(n1, n2, lo1, lo2, d1, d2, p1, p2):
    """(i0, j0, s, t): the lower-left node of the cell holding (p1, p2) and the fractions."""
    fi = (p1 - lo1) / d1
    fj = (p2 - lo2) / d2
    i0 = int(math.floor(fi))
    j0 = int(math.floor(fj))
    if i0 > n1 - 2:
        i0 = n1 - 2
    if j0 > n2 - 2:
        j0 = n2 - 2
    if i0 < 0:
        i0 = 0
    if j0 < 0:
        j0 = 0
    return i0, j0, fi - i0, fj - j0


@nb.njit(cache=True, inline="always")
def corner_weights2(n1, n2, lo1, lo2, d1, d2, p1, p2):
    """(i0, j0, w00, w01, w10, w11): the cell of (p1, p2) (cell2) and the bilinear weights of
    its corners [i0 + a, j0 + c] as w_ac (the one place they are written)."""
    i0, j0, s, t = cell2(n1, n2, lo1, lo2, d1, d2, p1, p2)
    return i0, j0, (1.0 - s) * (1.0 - t), (1.0 - s) * t, s * (1.0 - t), s * t


@nb.njit(cache=True, inline="always")
def bilinear_split2(z, n1, n2, lo1, lo2, d1, d2, p1, p2, k_self):
    """Interpolant of the flat array z at (p1, p2) split as (weight on node k_self, the rest)
    -- the kernels solve a node's dependence on itself exactly. k_self = -1: no split."""
    i0, j0, s, t = cell2(n1, n2, lo1, lo2, d1, d2, p1, p2)
    b_self = 0.0
    rest = 0.0
    for a in range(2):
        wi = (1.0 - s) if a == 0 else s
        for c in range(2):
            wj = (1.0 - t) if c == 0 else t
            w = wi * wj
            if w > 0.0:
                kk = (i0 + a) * n2 + (j0 + c)
                if kk == k_self:
                    b_self += w
                else:
                    rest += w * z[kk]
    return b_self, rest


@nb.njit(cache=True, inline="always")
def eno2(t, a, b, c, d):
    """The ENO quadratic on [b, c] (nodes 0, 1 of a, b, c, d at -1, 0, 1, 2) at t in [0, 1]:
    the chord plus the minmod of the two second differences (0 where they differ in sign: a
    kink or jump at a node is met by the chord, as the bilinear meets it)."""
    dl = a - 2.0 * b + c
    dr = b - 2.0 * c + d
    if dl * dr <= 0.0:
        d2 = 0.0
    elif abs(dl) < abs(dr):
        d2 = dl
    else:
        d2 = dr
    return b + t * (c - b) + 0.5 * t * (t - 1.0) * d2


@nb.njit(cache=True, inline="always")
def eno_quadratic2(z, n1, n2, lo1, lo2, d1, d2, p1, p2):
    """The ENO quadratic of the flat array z at (p1, p2) (`eno2` along x2 on the 4 rows of the
    4 x 4 stencil, then along x1), clipped to [min, max] of the four corners of its cell
    (cell2); where the stencil leaves the grid (the cells of the outer ring) the bilinear."""
    i0, j0, s, t = cell2(n1, n2, lo1, lo2, d1, d2, p1, p2)
    if i0 < 1 or j0 < 1 or i0 > n1 - 3 or j0 > n2 - 3:
        return bilinear_split2(z, n1, n2, lo1, lo2, d1, d2, p1, p2, -1)[1]
    k = (i0 - 1) * n2 + (j0 - 1)
    c0 = eno2(t, z[k], z[k + 1], z[k + 2], z[k + 3])
    k += n2
    c1 = eno2(t, z[k], z[k + 1], z[k + 2], z[k + 3])
    k += n2
    c2 = eno2(t, z[k], z[k + 1], z[k + 2], z[k + 3])
    k += n2
    c3 = eno2(t, z[k], z[k + 1], z[k + 2], z[k + 3])
    v = eno2(s, c0, c1, c2, c3)
    k = i0 * n2 + j0
    lo = min(min(z[k], z[k + 1]), min(z[k + n2], z[k + n2 + 1]))
    hi = max(max(z[k], z[k + 1]), max(z[k + n2], z[k + n2 + 1]))
    return min(max(v, lo), hi)


@nb.njit(cache=True, inline="always")
def bilinear_split(z, n, lo, dx, p1, p2, k_self):
    """`bilinear_split2` on the square grid."""
    return bilinear_split2(z, n, n, lo, lo, dx, dx, p1, p2, k_self)


@nb.njit(cache=True)
def _points(z, n1, n2, lo1, lo2, hi1, hi2, d1, d2, p1, p2):
    out = np.empty(p1.shape[0])
    for k in range(p1.shape[0]):
        q1 = min(max(p1[k], lo1), hi1)
        q2 = min(max(p2[k], lo2), hi2)
        _, out[k] = bilinear_split2(z, n1, n2, lo1, lo2, d1, d2, q1, q2, -1)
    return out


def bilinear_points(values: np.ndarray, lo1: float, lo2: float, d1: float, d2: float,
                    p1, p2, hi1: float | None = None, hi2: float | None = None) -> np.ndarray:
    """Bilinear interpolation of an (n1, n2) node table at the points (p1, p2) (arrays of one
    shape; the result has it), each point clamped to [lo1, hi1] x [lo2, hi2] (default: the
    last nodes, lo + (n - 1) d)."""
    v = np.ascontiguousarray(values, dtype=np.float64)
    n1, n2 = v.shape
    h1 = lo1 + (n1 - 1) * d1 if hi1 is None else hi1
    h2 = lo2 + (n2 - 1) * d2 if hi2 is None else hi2
    a1 = np.ascontiguousarray(p1, dtype=np.float64)
    a2 = np.ascontiguousarray(p2, dtype=np.float64)
    out = _points(v.reshape(-1), n1, n2, float(lo1), float(lo2), float(h1), float(h2),
                  float(d1), float(d2), a1.reshape(-1), a2.reshape(-1))
    return out.reshape(a1.shape)


@nb.njit(cache=True)
def _one(v, lo1, lo2, hi1, hi2, d1, d2, p1, p2):
    n1, n2 = v.shape
    q1 = min(max(p1, lo1), hi1)
    q2 = min(max(p2, lo2), hi2)
    _, rest = bilinear_split2(v.reshape(-1), n1, n2, lo1, lo2, d1, d2, q1, q2, -1)
    return rest


def bilinear_at(values: np.ndarray, lo1: float, lo2: float, hi1: float, hi2: float, d1: float,
                d2: float, p1: float, p2: float) -> float:
    """Bilinear interpolation of an (n1, n2) node table at one point, clamped to
    [lo1, hi1] x [lo2, hi2] (hi the last node, lo + (n - 1) d up to rounding)."""
    v = np.asarray(values)
    if v.dtype != np.float64 or not v.flags.c_contiguous:
        v = np.ascontiguousarray(v, dtype=np.float64)
    return _one(v, float(lo1), float(lo2), float(hi1), float(hi2), float(d1), float(d2),
                float(p1), float(p2))
