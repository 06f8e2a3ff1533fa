"""`swerve experiment left-turn-region`: Monte Carlo of Fig. 7.7/7.8 with the batch scenario.

Evader starts uniform over Omega, heading along the road: omega="road" is Fig. 7.6's road region
(x1 in [0, 5.8], x2 in [0, 2.14], Sec. 7.4), omega="lane" the earlier lane-only region (x1 in
[0, 3.5], x2 in [0.1, 1.0]), kept as a separately named result. Success is the evader reaching
T_a (Sec. 7.2.2; common/leftturn/road.judge_t_a, success_definition) within t_max.
turn="start" is Fig. 7.8's setup: the pursuer turns (u = -1) from y(t0) and "the evader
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
from ...common.leftturn.params import ROW2_FORMS, SEC_7_4
from ...common.leftturn.values import scenario_value
from ...common.leftturn.planner import PlannerConfig
from ...common.leftturn.road import OUTCOMES, ROAD_X1, ROAD_X2, success_definition
from .sim import Scenario, region_of, simulate, simulate_uncontrolled

OMEGAS = {"road": (ROAD_X1, ROAD_X2), "lane": ((0.0, 3.5), (0.1, 1.0))}
class ExperimentError(ValueError):
    """Bad experiment parameters (an unknown omega, samples <= 0)."""


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    if n == 0:
        return 0.0, 1.0
    p = k / n
    den = 1 + z * z / n
    c = (p + z * z / (2 * n)) / den
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, c - h), min(1.0, c + h)


def run(samples: int, seed: int, out: Path, progress=True, turn: str = "start",
        guard: bool = True, clearance: float | None = None, omega: str = "road",
        row2: str = "printed") -> dict:
    if omega not in OMEGAS:
        raise ExperimentError(f"unknown omega {omega!r}: one of {', '.join(OMEGAS)}")
    if samples <= 0:
        raise ExperimentError(f"samples must be > 0, got {samples}")
    bounds = OMEGAS[omega]
    rng = np.random.default_rng(seed)
    if row2 not in ROW2_FORMS:
        raise ExperimentError(f"unknown row2 {row2!r}: one of {', '.join(ROW2_FORMS)}")
    if not guard:
        cfg = PlannerConfig(clearance=None, row2=row2)
    else:
        cfg = (PlannerConfig(row2=row2) if clearance is None
               else PlannerConfig(clearance=clearance, row2=row2))
    rows = []
    t0 = time.monotonic()
    for k in range(samples):
        x1 = rng.uniform(*bounds[0])
        x2 = rng.uniform(*bounds[1])
        # drawn either way: the same starts for both setups
        tx = rng.uniform(*SEC_7_4.turn_x1_range)
        sc = (Scenario(turn_x1=SEC_7_4.pursuer0[0], evade_from_start=True) if turn == "start"
              else Scenario(turn_x1=tx))
        r = simulate(np.array([x1, x2, np.pi / 2]), sc, cfg)
        rows.append({"x1": x1, "x2": x2, "turn_x1": sc.turn_x1, "outcome": r.outcome,
                     "region": region_of(r), "min_separation_m": r.min_separation_m})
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
    p = SEC_7_4
    res = {"success_fraction": ok / samples, "samples": samples, "ci95": [lo, hi],
           "seed": seed, "omega": omega, "omega_bounds": [list(b) for b in bounds],
           "success_definition": success_definition(p.l, p.t_max),
           "turn": turn, "guard": guard,
           "clearance": cfg.clearance, "eq_7_41_row2": cfg.row2,
           "outcomes": {o: sum(r["outcome"] == o for r in rows) for o in OUTCOMES},
           "regions": {g: sum(r["region"] == g for r in rows) for g in "ABCD"},
           "region_definition": "Fig. 7.8/7.9: A success passing below the pursuer, C success "
                                "passing above it, B collision, D left Omega or timed out",
           "runs": rows}
    out.mkdir(parents=True, exist_ok=True)
    X1, X2, V = value_map(Scenario())
    road = (X2 >= 0.0) & (X2 <= 2.14)
    res["v_minus_hc_finite_on_road"] = float(np.isfinite(V[road]).mean())
    (out / "region.json").write_text(json.dumps(res, indent=1))
    _draw_value(X1, X2, V, Scenario(), out / "value.png")
    _draw(rows, out / "region.png", res)
    sc = (Scenario(turn_x1=SEC_7_4.pursuer0[0], evade_from_start=True) if turn == "start"
          else Scenario())
    res["fig_7_9"] = _draw_trajectories(rows, sc, cfg, out / "trajectories.png")
    (out / "region.json").write_text(json.dumps(res, indent=1))
    return res


def representative(rows: list, region: str, accept=None, tries: int = 20) -> dict | None:
    """The start of `region` nearest its starts' median (a typical member) -- of the `tries`
    nearest, the first that `accept` takes, if given -- or None."""
    sel = [r for r in rows if r["region"] == region]
    if not sel:
        return None
    m = np.median([[r["x1"], r["x2"]] for r in sel], axis=0)
    sel.sort(key=lambda r: math.hypot(r["x1"] - m[0], r["x2"] - m[1]))
    if accept is not None:
        for r in sel[:tries]:
            if accept(r):
                return r
    return sel[0]


def _draw_trajectories(rows: list, sc: Scenario, cfg: PlannerConfig, path: Path) -> dict:
    """Fig. 7.9 (a)-(d): (a) a region-A start with the control, (b) the same start with the
    control not applied, (c) a region-C start, (d) a region-B start. Returns the starts and
    outcomes drawn."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    def crashes_uncontrolled(r: dict) -> bool:  # Fig. 7.9b: without the control, a crash
        x0 = np.array([r["x1"], r["x2"], np.pi / 2])
        return simulate_uncontrolled(x0, sc).outcome == "collision"

    picks = {"a": representative(rows, "A", crashes_uncontrolled),
             "c": representative(rows, "C"),
             "d": representative(rows, "B")}
    picks["b"] = picks["a"]
    drawn = {}
    fig, axes = plt.subplots(2, 2, figsize=(11, 5.5), dpi=110)
    for ax, key in zip(axes.flat, "abcd"):
        r0 = picks[key]
        ax.set_xlim(0, 5.8)
        ax.set_ylim(-0.6, 2.5)
        ax.set_aspect("equal")
        for yy in (0.0, 2.14):
            ax.axhline(yy, color="k", lw=0.8)
        ax.axhline(1.07, color="k", lw=0.8, ls="--")
        if r0 is None:
            ax.set_title(f"({key}) no start in this region")
            drawn[key] = None
            continue
        x0 = np.array([r0["x1"], r0["x2"], np.pi / 2])
        r = simulate_uncontrolled(x0, sc) if key == "b" else simulate(x0, sc, cfg)
        ax.plot(r.evader[:, 0], r.evader[:, 1], "b-", lw=1.2, label="evader")
        ax.plot(r.pursuer[:, 0], r.pursuer[:, 1], "r-", lw=1.2, label="pursuer")
        ax.plot(*x0[:2], "bo", ms=4)
        ax.plot(*sc.p.pursuer0[:2], "ro", ms=4)
        what = "control not applied" if key == "b" else f"region {r0['region']}"
        ax.set_title(f"({key}) {what}: start ({r0['x1']:.2f}, {r0['x2']:.2f}) -> {r.outcome}",
                     fontsize=9)
        ax.set_xlabel("x1 (m)")
        ax.set_ylabel("x2 (m)")
        drawn[key] = {"x1": r0["x1"], "x2": r0["x2"], "outcome": r.outcome,
                      "min_separation_m": r.min_separation_m}
    if axes.flat[0].get_legend_handles_labels()[0]:  # panel (a) may have no start
        axes.flat[0].legend(fontsize=7, loc="upper right")
    fig.suptitle("Fig. 7.9-like trajectories from representative starts")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return drawn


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
    colors = {"A": ("tab:green", "A: success, passed below"),
              "C": ("tab:cyan", "C: success, passed above"),
              "B": ("tab:red", "B: collision"), "D": ("tab:orange", "D: left Omega / timeout")}
    fig, ax = plt.subplots(figsize=(10, 3.6), dpi=110)
    for g, (c, label) in colors.items():
        pts = [(r["x1"], r["x2"]) for r in rows if r["region"] == g]
        if pts:
            a = np.array(pts)
            ax.scatter(a[:, 0], a[:, 1], s=14, c=c, label=f"{label} ({len(pts)})")
    ax.axhline(1.07, color="k", lw=0.8, ls="--")
    for g in "ABCD":  # Fig. 7.8's region letters at the median of their starts
        pts = [(r["x1"], r["x2"]) for r in rows if r.get("region") == g]
        if pts:
            mx, my = np.median(np.array(pts), axis=0)
            ax.text(mx, my, g, fontsize=15, weight="bold", ha="center", va="center",
                    bbox={"boxstyle": "round", "fc": "w", "alpha": 0.7})
    ax.set_xlim(0, 5.8)
    ax.set_ylim(0, 2.14)
    ax.set_xlabel("evader start x1 (m)")
    ax.set_ylabel("x2 (m)")
    lo, hi = res["ci95"]
    ax.set_title(f"Fig. 7.8-like, Omega = {res['omega']}: evader reaches T_a "
                 f"{res['success_fraction']:.0%} "
                 f"(95 % CI {lo:.0%}-{hi:.0%}, n={res['samples']})")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
