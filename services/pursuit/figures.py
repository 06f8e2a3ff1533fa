"""The pursuit game's pictures: trajectory.png (Fig. 6.4: the relative and the absolute paths
with the phases A-G of Sec. 6.5.1 marked) and partitions.png (Fig. 6.3: the partition as the
estimate converges, a grid of panels with a legend and axes)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...common.pursuit.game import Game
from ...common.pursuit.paths import absolute_paths
from .report import Recorder

# the partitions' colours: target (sigma_0), sigma_1 (close in), sigma_2 (swerve away)
COLOURS = ("#d62728", "#c6dbef", "#08519c")
NAMES = ("sigma_0 (target |x| <= l)", "sigma_1: steer toward the evader",
         "sigma_2: steer away (swerve)")
MIN_RUN = 3  # ticks: a shorter stay in one partition is noise at its border, not a phase


def _runs(sigma: list[int]) -> list[tuple[int, int, int]]:
    """(label, first index, last index) of the stays of at least MIN_RUN ticks in sigma_1 or
    sigma_2, in order; shorter stays and unknown labels (-1) are skipped."""
    runs, k = [], 0
    while k < len(sigma):
        j = k
        while j + 1 < len(sigma) and sigma[j + 1] == sigma[k]:
            j += 1
        if sigma[k] in (1, 2) and j - k + 1 >= MIN_RUN:
            if runs and runs[-1][0] == sigma[k]:  # the same partition across a blip
                runs[-1] = (sigma[k], runs[-1][1], j)
            else:
                runs.append((sigma[k], k, j))
        k = j + 1
    return runs


def phase_marks(sigma: list[int], captured: bool) -> list[tuple[str, int]]:
    """Fig. 6.4's letters at truth-row indices, from the partition each state was in
    (Sec. 6.5.1's reading of its figure): A the start; B the first stay in sigma_1 (the pursuer
    closes in); C the first entry into sigma_2 (it steers away); D each later entry into sigma_2
    but the last (the law has not converged: the evader steers back into the turn radius); E
    the last stay in sigma_2 (the swerve); F the final stay in sigma_1 (direct pursuit); G the
    capture. A letter whose phase did not happen is left out."""
    if not sigma:
        return []
    marks = [("A", 0)]
    runs = _runs(sigma)
    twos = [r for r in runs if r[0] == 2]
    ones = [r for r in runs if r[0] == 1]
    if ones and (not twos or ones[0][1] < twos[0][1]):
        marks.append(("B", (ones[0][1] + ones[0][2]) // 2))
    if twos:
        marks.append(("C", twos[0][1]))
        for r in twos[1:-1]:
            marks.append(("D", r[1]))
        if len(twos) > 1:
            marks.append(("E", twos[-1][1]))
        after = [r for r in ones if r[1] > twos[-1][2]]
        if after:
            marks.append(("F", after[0][1]))
    if captured:
        marks.append(("G", len(sigma) - 1))
    return marks


def _circles(ax, params: dict, with_labels: bool) -> None:
    t = np.linspace(0, 2 * math.pi, 200)
    l, r = params["l"], params["r"]
    ax.plot(l * np.sin(t), l * np.cos(t), "k-", lw=1.2,
            label=f"target |x| <= l = {l:g}" if with_labels else None)
    for k, c in enumerate((r, -r)):
        ax.plot(c + r * np.cos(t), r * np.sin(t), "k--", lw=0.8,
                label=f"turn circles, r = {r:g}" if with_labels and k == 0 else None)


def _letter(ax, text: str, xy, colour: str = "k") -> None:
    ax.plot(*xy, "o", ms=4, color=colour)
    ax.annotate(text, xy, xytext=(4, 4), textcoords="offset points", fontsize=10,
                fontweight="bold", color=colour)


def draw(run_dir: Path, rec: Recorder, params: dict) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    with rec.lock:
        truth = list(rec.truth)
        sigma = list(rec.sigma)
        parts = list(rec.partitions)
        part_t = list(rec.partition_t)
        captured = any(kind == "end" and detail.get("captured") for kind, detail in rec.events)
    if truth:
        tr = np.array(truth)
        captured = captured or math.hypot(tr[-1, 1], tr[-1, 2]) <= params["l"] * 1.05
        marks = phase_marks(sigma, captured)
        fig, (a, b) = plt.subplots(1, 2, figsize=(12, 5.6), dpi=110)
        a.plot(tr[:, 1], tr[:, 2], "r-", lw=1, label="relative state x(t)")
        _circles(a, params, True)
        for text, k in marks:
            _letter(a, text, (tr[k, 1], tr[k, 2]))
        a.set_aspect("equal")
        a.set_title(f"(a) reduced coordinates, x0 = ({tr[0, 1]:g}, {tr[0, 2]:g})")
        a.set_xlabel("x1: evader across the pursuer's heading")
        a.set_ylabel("x2: evader along the pursuer's heading")
        a.legend(loc="upper right", fontsize=7)
        Pp, Ee = absolute_paths(Game(params["vp"], params["ve"], params["r"], params["l"]),
                                truth)
        b.plot(Pp[:, 0], Pp[:, 1], "b-", label="pursuer (starts at the origin, heading +y2)")
        b.plot(Ee[:, 0], Ee[:, 1], "r-", label="evader")
        for text, k in marks:
            _letter(b, text, Pp[k], "b")
            b.plot(*Ee[k], "o", ms=3, color="r")
        b.set_aspect("equal")
        b.set_xlabel("y1 (absolute, same units as l and r)")
        b.set_ylabel("y2")
        b.legend(loc="best", fontsize=7)
        b.set_title("(b) absolute coordinates")
        t_end = tr[-1, 0]
        fig.suptitle(f"Fig. 6.4: the switched law's trajectory ({'captured' if captured else 'not captured'} "
                     f"at t = {t_end:.1f} s). A start, B closing in (sigma_1), C first entry into "
                     "sigma_2, D re-entries\nbefore the partition converged, E the swerve (last "
                     "sigma_2 stay), F direct pursuit (final sigma_1 stay), G capture",
                     fontsize=9)
        fig.tight_layout()
        fig.savefig(run_dir / "trajectory.png")
        plt.close(fig)
    if parts:
        cols = min(4, len(parts))
        rows = math.ceil(len(parts) / cols)
        fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.5 * rows + 0.9), dpi=100,
                                 squeeze=False)
        cmap = ListedColormap(COLOURS)
        view = min(4.0, parts[0][2])
        for k, ax in enumerate(axes.flat):
            if k >= len(parts):
                ax.axis("off")
                continue
            ve, labels, bound = parts[k]
            ax.imshow(labels.T, origin="lower", extent=[-bound, bound, -bound, bound],
                      cmap=cmap, vmin=-0.5, vmax=2.5, interpolation="nearest")
            _circles(ax, params, False)
            ax.set_xlim(-view, view)
            ax.set_ylim(-view, view)
            ax.set_title(f"({chr(97 + k)}) ve_hat = {ve:.3f}, t = {part_t[k]:.1f} s",
                         fontsize=9)
            ax.set_xlabel("x1")
            ax.set_ylabel("x2")
        handles = [Patch(color=c, label=n) for c, n in zip(COLOURS, NAMES)]
        handles.append(plt.Line2D([], [], color="k", ls="--", lw=0.8,
                                  label=f"turn circles, r = {params['r']:g}"))
        fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=8, frameon=False)
        fig.suptitle("Fig. 6.3: the partition as the estimate ve_hat converges (true ve = "
                     f"{params['ve']:g}, grid {parts[0][1].shape[0]})", fontsize=10)
        fig.tight_layout(rect=(0, 0.06, 1, 1))
        fig.savefig(run_dir / "partitions.png")
        plt.close(fig)
