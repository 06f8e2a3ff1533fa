"""The half-width of Ch. 4's capture channel: the barrier of the reduced Homicidal Chauffeur
(Eq. 5.7/5.8; vp = 2, ve = 1, r = 1) from the right boundary of the usable part, integrated back
in time from x = l (sin a, cos a), cos a = ve / vp, with the normal nu = x / l, the evader along
nu and the pursuer's u = -sign(nu2 x1 - nu1 x2) (+1 at the end: d/dt (nu2 x1 - nu1 x2) = vp nu1
> 0 there), nu' = (-w u nu2, w u nu1) with w = vp / r. Prints where it crosses x2 = const (the
first crossing: the channel's wall; its mirror image is the other wall) and its least x1 -- the
neck, where the pursuer's turn just cancels the evader's sideways speed (w x2 = ve).

Usage: python tests/bench/fuzzy_barrier.py [l ...]   (default 0.15 0.128 0.3)
At l = 0.128 (Isaacs' threshold for ve / vp = 0.5) the wall touches the axis: the channel closes.
"""

from __future__ import annotations

import math
import sys

import numpy as np

VP, VE, R = 2.0, 1.0, 1.0


def barrier(l: float, dt: float = 1e-5, t_max: float = 3.0) -> np.ndarray:
    w = VP / R
    a = math.acos(VE / VP)
    x = np.array([l * math.sin(a), l * math.cos(a)])
    nu = x / l
    pts = [x.copy()]
    for k in range(int(t_max / dt)):
        s = nu[1] * x[0] - nu[0] * x[1]
        u = 1.0 if k * dt < 1e-3 else -math.copysign(1.0, s)
        n = nu / np.linalg.norm(nu)
        f = np.array([-w * u * x[1] + VE * n[0], w * u * x[0] - VP + VE * n[1]])
        x = x - dt * f
        nu = nu - dt * np.array([-w * u * nu[1], w * u * nu[0]])
        pts.append(x.copy())
        if x[0] <= 0.0:
            break
    return np.array(pts)


def main() -> None:
    for l in [float(a) for a in sys.argv[1:]] or [0.15, 0.128, 0.3]:
        p = barrier(l)
        leave = np.flatnonzero(p[:, 1] > 1.0)  # the wall near the disc: up to x2 = 1
        rise = p[: int(leave[0]) if leave.size else len(p)]
        k = int(np.argmin(rise[:, 0]))
        cross = []
        for x2 in (0.2, 0.3, 0.5, 0.8, 1.0):
            j = np.flatnonzero(np.diff(np.sign(p[:, 1] - x2)))
            cross.append(f"x2={x2}: {p[j[0], 0]:.4f}" if j.size else f"x2={x2}: -")
        print(f"l = {l}: channel half-width " + ", ".join(cross)
              + f"; neck {rise[k, 0]:.4f} at x2 = {rise[k, 1]:.3f}")


if __name__ == "__main__":
    main()
