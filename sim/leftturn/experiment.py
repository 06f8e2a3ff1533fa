"""`swerve experiment left-turn-region`: Monte Carlo of Fig. 7.7/7.8 with the batch scenario.

Evader starts uniform over Omega (its lane, x1 in [0, 3.5], x2 in [0.1, 1.0], heading along the
road). turn="start" is Fig. 7.8's setup: the pursuer turns (u = -1) from y(t0) and "the evader
takes evasive action from the start of the game"; turn="random": the pursuer turns at a point
uniform in x1 in [4.5, 5.35] and the evader learns of it from the fault broadcast, as in the
real-time run. guard=False drops the planner's clearance term (Eq. 7.41 as printed); clearance
replaces its default margin. The success
fraction with a Wilson 95 % interval goes to DIR/region.json, the map of outcomes to
DIR/region.png (Fig. 7.8), and V_-hc in absolute coordinates at the pursuer's start pose to
DIR/value.png (Fig. 7.7).
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from ...common.pursuit.game import Pose, to_reduced
from ...common.leftturn.params import SEC_7_4
from ...common.leftturn.values import scenario_value
from ...common.leftturn.planner import PlannerConfig
from .sim import Scenario, simulate

OMEGA = ((0.0, 3.5), (0.1, 1.0))


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    if n == 0:
        return 0.0, 1.0
    p = k / n
    den = 1 + z * z / n
    c = (p + z * z / (2 * n)) / den
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, c - h), min(1.0, c + h)


def run(samples: int, seed: int, out: Path, progress=True, turn: str = "start",
        guard: bool = True, clearance: float | None = None) -> dict:
    rng = np.random.default_rng(seed)
    if not guard:
        cfg = PlannerConfig(clearance=None)
    else:
        cfg = PlannerConfig() if clearance is None else PlannerConfig(clearance=clearance)
    rows = []
    t0 = time.monotonic()
    for k in range(samples):
        x1 = rng.uniform(*OMEGA[0])
        x2 = rng.uniform(*OMEGA[1])
        # drawn either way: the same starts for both setups
        tx = rng.uniform(*SEC_7_4.turn_x1_range)
        sc = (Scenario(turn_x1=SEC_7_4.pursuer0[0], evade_from_start=True) if turn == "start"
              else Scenario(turn_x1=tx))
        r = simulate(np.array([x1, x2, np.pi / 2]), sc, cfg)
        rows.append({"x1": x1, "x2": x2, "turn_x1": sc.turn_x1, "outcome": r.outcome,
                     "min_separation_m": r.min_separation_m})
        if callable(progress):  # on_progress(done, total): services/progress shows it
            progress(k + 1, samples)
        elif progress:
            done = (k + 1) / samples
            eta = (time.monotonic() - t0) / (k + 1) * (samples - k - 1)
            bar = "#" * int(30 * done)
            sys.stderr.write(f"\r[{bar:<30}] {k + 1}/{samples}  eta {eta:5.0f} s")
            sys.stderr.flush()
    if progress is True:
        sys.stderr.write("\n")
    ok = sum(r["outcome"] == "success" for r in rows)
    lo, hi = wilson(ok, samples)
    res = {"success_fraction": ok / samples, "samples": samples, "ci95": [lo, hi],
           "seed": seed, "omega": OMEGA, "turn": turn, "guard": guard,
           "clearance": cfg.clearance,
           "outcomes": {o: sum(r["outcome"] == o for r in rows)
                        for o in ("success", "collision", "left_road", "timeout")},
           "runs": rows}
    out.mkdir(parents=True, exist_ok=True)
    X1, X2, V = value_map(Scenario())
    road = (X2 >= 0.0) & (X2 <= 2.14)
    res["v_minus_hc_finite_on_road"] = float(np.isfinite(V[road]).mean())
    (out / "region.json").write_text(json.dumps(res, indent=1))
    _draw_value(X1, X2, V, Scenario(), out / "value.png")
    _draw(rows, out / "region.png", res)
    return res


def value_map(sc: Scenario, n1: int = 117, n2: int = 81) -> tuple:
    """Fig. 7.7: V_-hc(Y(x, y(t0))), the value of Prop. 5 in absolute coordinates x for the
    pursuer at its start pose (inf where the evader cannot reach T_E; NaN outside the grid)."""
    p = sc.p
    vf = scenario_value(p.vp, p.ve, p.rp, p.l)
    pose = Pose(*p.pursuer0)
    X1, X2 = np.meshgrid(np.linspace(0.0, 5.8, n1), np.linspace(-1.0, 3.0, n2), indexing="ij")
    V = np.full(X1.shape, np.nan)
    for i in range(n1):
        for j in range(n2):
            z = to_reduced(np.array([X1[i, j], X2[i, j]]), pose)
            if vf.grid.contains(z):
                V[i, j] = vf.grid.interpolate(vf.V, z)
    return X1, X2, V


def _draw_value(X1, X2, V, sc: Scenario, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 5), dpi=110)
    shown = np.where(np.isfinite(V), V, np.nan)
    im = ax.pcolormesh(X1, X2, shown, shading="auto", cmap="viridis")
    fig.colorbar(im, ax=ax, label="V_-hc (s): time for the evader to reach T_E")
    if np.isinf(V).any():
        ax.contourf(X1, X2, np.isinf(V).astype(float), levels=[0.5, 1.5], colors=["k"])
    for y in (0.0, 1.07, 2.14):
        ax.axhline(y, color="w", lw=0.8, ls="-" if y != 1.07 else "--")
    p = sc.p
    y1, y2, _ = p.pursuer0
    t = np.linspace(0, 2 * np.pi, 200)
    ax.plot(y1 + p.l * np.cos(t), y2 + p.l * np.sin(t), "r-", lw=1)
    for c in (y2 + p.rp, y2 - p.rp):  # the turn discs of a pursuer heading -x1
        ax.plot(y1 + p.rp * np.cos(t), c + p.rp * np.sin(t), "w:", lw=0.8)
    ax.set_xlim(X1.min(), X1.max())
    ax.set_ylim(X2.min(), X2.max())
    ax.set_aspect("equal")
    ax.set_xlabel("x1 (m)")
    ax.set_ylabel("x2 (m)")
    ax.set_title("Fig. 7.7-like: V_-hc at the pursuer's start pose (black: infinite)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _draw(rows: list, path: Path, res: dict) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    colors = {"success": "tab:green", "collision": "tab:red", "left_road": "tab:orange",
              "timeout": "tab:gray"}
    fig, ax = plt.subplots(figsize=(8, 3.6), dpi=110)
    for o, c in colors.items():
        pts = [(r["x1"], r["x2"]) for r in rows if r["outcome"] == o]
        if pts:
            a = np.array(pts)
            ax.scatter(a[:, 0], a[:, 1], s=14, c=c, label=f"{o} ({len(pts)})")
    ax.axhline(1.07, color="k", lw=0.8, ls="--")
    ax.set_xlim(0, 5.8)
    ax.set_ylim(0, 2.14)
    ax.set_xlabel("evader start x1 (m)")
    ax.set_ylabel("x2 (m)")
    lo, hi = res["ci95"]
    ax.set_title(f"Fig. 7.8-like: success {res['success_fraction']:.0%} "
                 f"(95 % CI {lo:.0%}-{hi:.0%}, n={res['samples']})")
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
