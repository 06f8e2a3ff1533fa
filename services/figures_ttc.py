"""Pictures of the time-to-capture Monte Carlo (Fig. 6.5a-c; t_ii - t_i; the latency sweep)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _circles(ax, game) -> None:
    import matplotlib.patches as mp

    ax.add_patch(mp.Circle((0, 0), game.l, fill=False, color="k", lw=1.2))
    for c in (-game.r, game.r):
        ax.add_patch(mp.Circle((c, 0), game.r, fill=False, color="k", lw=0.8, ls="--"))


def _tri(ax, x0, vals, levels, cmap):
    """Interpolated over the scattered starts (Delaunay, linear); not-captured starts enter at
    t_max (the colour bar's top) so escape regions show."""
    return ax.tricontourf(x0[:, 0], x0[:, 1], vals, levels=levels, cmap=cmap, extend="both")


def draw_fig6_5(x0: np.ndarray, ttc: dict, game, p, path: Path) -> None:
    plt = _plt()
    cases = list(ttc)
    fig, axes = plt.subplots(1, len(cases), figsize=(4.2 * len(cases) + 1, 4.2), squeeze=False)
    top = float(p.t_max)
    finite = np.concatenate([t[np.isfinite(t)] for t in ttc.values()])
    hi = min(top, float(np.percentile(finite, 99))) if finite.size else top
    levels = np.linspace(0.0, max(hi, 1.0), 21)
    cs = None
    for ax, c in zip(axes[0], cases):
        vals = np.where(np.isfinite(ttc[c]), ttc[c], top)
        cs = _tri(ax, x0, vals, levels, "viridis")
        _circles(ax, game)
        cap = 100.0 * np.mean(np.isfinite(ttc[c]))
        ax.set_title(f"case ({c}): {cap:.1f} % captured")
        ax.set_aspect("equal")
        ax.set_xlim(-p.bound, p.bound)
        ax.set_ylim(-p.bound, p.bound)
        ax.set_xlabel("x1")
    axes[0][0].set_ylabel("x2")
    fig.colorbar(cs, ax=axes[0].tolist(), label="time to capture (s)")
    fig.suptitle(f"Fig. 6.5: time to capture over x0 ({len(x0)} games)")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def draw_diff(x0: np.ndarray, diff: np.ndarray, game, p, path: Path, label: str) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 5))
    ok = np.isfinite(diff)
    if ok.sum() >= 3:
        m = float(np.percentile(np.abs(diff[ok]), 98)) or 1.0
        cs = _tri(ax, x0[ok], diff[ok], np.linspace(-m, m, 21), "RdBu_r")
        fig.colorbar(cs, ax=ax, label=label)
    ax.plot(x0[~ok, 0], x0[~ok, 1], "kx", ms=4, label="not captured in one case")
    _circles(ax, game)
    ax.set_aspect("equal")
    ax.set_xlim(-p.bound, p.bound)
    ax.set_ylim(-p.bound, p.bound)
    ax.set_title(f"{label} over x0 ({len(x0)} games)")
    if (~ok).any():
        ax.legend(loc="upper right", fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def draw_latency(rows: list, path: Path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    lat = [r["latency_s"] for r in rows]
    l1 = [np.nan if r["l1_ii_vs_i_pct"] is None else r["l1_ii_vs_i_pct"] for r in rows]
    ax.plot(lat, l1, "o-")
    ax.set_xlabel("update latency (s of game time)")
    ax.set_ylabel("L1 of case (ii) vs (i) (%)")
    ax.set_title(f"What the update's delay costs ({rows[0]['games']} games)")
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def draw_vstar(x0: np.ndarray, t_i: np.ndarray, vstar: np.ndarray, game, p, path: Path) -> None:
    """Case (i) against V*(x0): capture time vs V* at every start (the diagonal is agreement),
    and t_i - V* over x0."""
    plt = _plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.6))
    ok = np.isfinite(t_i) & np.isfinite(vstar)
    top = float(max(np.max(t_i[ok], initial=1.0), np.max(vstar[ok], initial=1.0)))
    a.plot(vstar[ok], t_i[ok], ".", ms=2, alpha=0.5)
    a.plot([0, top], [0, top], "k-", lw=0.8, label="t_i = V*(x0)")
    a.set_xlabel("V*(x0) (s, HJI solution)")
    a.set_ylabel("case (i) time to capture (s)")
    a.set_title(f"case (i) vs V* ({int(ok.sum())} starts)")
    a.legend(loc="upper left", fontsize=8)
    a.set_aspect("equal")
    if ok.sum() >= 3:
        diff = t_i[ok] - vstar[ok]
        m = float(np.percentile(np.abs(diff), 98)) or 1.0
        cs = _tri(b, x0[ok], diff, np.linspace(-m, m, 21), "RdBu_r")
        fig.colorbar(cs, ax=b, label="t_i - V*(x0) (s)")
    _circles(b, game)
    b.set_aspect("equal")
    b.set_xlim(-p.bound, p.bound)
    b.set_ylim(-p.bound, p.bound)
    b.set_xlabel("x1")
    b.set_ylabel("x2")
    b.set_title("t_i - V*(x0) over x0")
    fig.savefig(path, dpi=90)
    plt.close(fig)
