"""Pictures of value functions, partitions and trajectories (matplotlib, headless)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def _circles(ax, params: dict) -> None:
    r, l = params.get("r"), params.get("l")
    t = np.linspace(0, 2 * np.pi, 200)
    if l:
        ax.plot(l * np.sin(t), l * np.cos(t), "k-", lw=1.2, label=f"target |x| <= l = {l:g}")
    if r:
        for c in (r, -r):
            ax.plot(c + r * np.cos(t), r * np.sin(t), "k--", lw=0.8)
        ax.plot([], [], "k--", lw=0.8, label=f"turn circles r = {r:g}")


def plot_npz(path: str | Path, out: str | Path, trajectory: np.ndarray | None = None) -> Path:
    """Draw a V or labels .npz as written by `swerve solve` (axes in the game's units)."""
    import matplotlib  # here, not at import: the CLI imports this module's users at start
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    data = np.load(path, allow_pickle=False)
    x1, x2 = data["x1"], data["x2"]
    params = json.loads(str(data["params"]))
    fig, ax = plt.subplots(figsize=(7, 6), dpi=110)
    ext = [x1[0], x1[-1], x2[0], x2[-1]]
    if "V" in data.files:
        V = np.array(data["V"], dtype=float)
        shown = np.ma.masked_invalid(V)
        im = ax.imshow(shown.T, origin="lower", extent=ext, cmap="viridis", aspect="equal")
        cb = fig.colorbar(im, ax=ax)
        cb.set_label("time to capture V* (s)")
        if (~np.isfinite(V)).any():
            ax.contourf(x1, x2, (~np.isfinite(V)).T.astype(float), levels=[0.5, 1.5],
                        colors=["white"], hatches=["//"])
            ax.plot([], [], "s", color="white", mec="k", label="V* = inf (escape)")
        ax.set_title(f"V* ({params.get('method', '')}), vp={params['vp']}, ve={params['ve']}")
    else:
        labels = np.array(data["labels"])
        cmap = ListedColormap(["#d62728", "#c6dbef", "#08306b"][: int(labels.max()) + 1])
        im = ax.imshow(labels.T, origin="lower", extent=ext, cmap=cmap, aspect="equal",
                       vmin=-0.5, vmax=labels.max() + 0.5, interpolation="nearest")
        cb = fig.colorbar(im, ax=ax, ticks=range(int(labels.max()) + 1))
        cb.set_ticklabels([f"sigma_{k}" for k in range(int(labels.max()) + 1)])
        cb.set_label("partition")
        ax.set_title(f"partition for ve_hat = {params.get('ve_hat')}, vp={params['vp']}")
    _circles(ax, params)
    if trajectory is not None:
        ax.plot(trajectory[:, 0], trajectory[:, 1], "r-", lw=1.0, label="trajectory")
    ax.set_xlabel("x1 (lateral, pursuer frame)")
    ax.set_ylabel("x2 (along the pursuer's heading)")
    ax.legend(loc="upper right", fontsize=7)
    out = Path(out)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out
