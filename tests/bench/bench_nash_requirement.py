"""Ch. 3: what Sec. 3.4's narrative needs of Eq. 3.27 that W = [10, 10, 1, 1] does not give.

1. "Close in": capture (and the cycle's P_TP = 1) need the pursuer to throttle; before its first
   throttle d >= d0 = 20 (common/games/acoustic.coast_requirement). For each reading (N(x3) of
   Eq. 3.21, the sound's x3, dt / Euler steps, O_i, where terms 4 and R_SENSE are read) and
   alpha_e: the smallest W3 with which that first throttle is not strictly dominated
   (`w3_min`; <= 0: the throttle already pays), and the throttle's unweighted term gains at
   the start.
2. "The Pursuer must increase speed to prevent the Evader from escaping": one step of full
   throttle vs coasting shrinks R_SENSE (Eq. 3.22, the next speed in P_FP) by dR and the next
   d_EFF by at most dd / sqrt(min P_OUT); their smallest ratio over the pursuer's speeds
   below P_FP's saturation.
3. The LP roles swapped (`lp_roles=swapped`): the alpha_e sweep 0:4:0.02 and its regimes.
Usage: python tests/bench/bench_nash_requirement.py. Writes tests/bench/out/nash_requirement.json.
"""

from __future__ import annotations

import itertools
import json
import time
from pathlib import Path

import numpy as np

from swerve.common.games.acoustic import (AcousticParams, coast_requirement, effective_distance,
                                          evolve, p_false_positive, sense_radius)
from swerve.sim.games.acoustic import regimes, run_alphas, sweep_values

OUT = Path(__file__).parent / "out"
ALPHAS = (0.36, 2.12, 3.52)
STEPS = ((0.25, 5), (0.5, 10), (1.0, 20), (2.0, 40), (1.0, 1))


def requirement_table() -> list[dict]:
    rows = []
    for fp, snd, (dt, sub), tr, tn, rs in itertools.product(
            ("v_top", "speed"), ("index", "speed"), STEPS, ("multilinear", "point"),
            ("next", "now"), ("next", "now")):
        ch = dict(fp_speed=fp, sound_of=snd, dt=dt, substeps=sub, transition=tr, tn_at=tn,
                  rs_at=rs)
        for a in ALPHAS:
            r = coast_requirement(AcousticParams(alpha_e=a, **ch))
            rows.append({"choice": ch, "alpha_e": a, **r})
    return rows


def escape_ratio(p: AcousticParams) -> dict:
    """min over v_P (P_FP unsaturated after coasting) of dR_SENSE / (dd / sqrt(min P_OUT))."""
    worst = None
    p_out_min = (effective_distance(1.0, 0.0, 0.0, p)) ** -2    # the quietest evader, Eq. 3.19
    for v in np.linspace(0.0, p.pursuer.top_speed, 61)[:-1]:
        thr = evolve([0, 0, v, 0], 1.0, 0.0, p.pursuer, p.dt, p.substeps)
        cst = evolve([0, 0, v, 0], 0.0, 0.0, p.pursuer, p.dt, p.substeps)
        if p_false_positive(cst[2], p) >= 1.0:
            continue
        dR = float(sense_radius(cst[2], p) - sense_radius(thr[2], p))
        dd = float(thr[1] - cst[1]) / np.sqrt(p_out_min)
        if dd > 0 and (worst is None or dR / dd < worst["ratio"]):
            worst = {"ratio": dR / dd, "v_p": float(v), "dR": dR, "dd_eff_max": dd}
    return worst


def main() -> None:
    t0, c0 = time.perf_counter(), time.process_time()
    load0 = open("/proc/loadavg").read().split()[:3]
    rows = requirement_table()
    groups = {}
    for r in rows:
        c = r["choice"]
        key = (f"tn_at={c['tn_at']} rs_at={c['rs_at']} "
               + ("one Euler step" if c["substeps"] == 1 else "Euler sub-steps"))
        groups.setdefault(key, []).append(r["w3_min"])
    summary = {k: {"n": len(v), "min": min(v), "max": max(v),
                   "never": sum(not np.isfinite(w) for w in v), "free": sum(w <= 0 for w in v)}
               for k, v in groups.items()}
    esc = {f"{fp} dt={dt}/{sub}": escape_ratio(AcousticParams(alpha_e=2.12, fp_speed=fp, dt=dt,
                                                              substeps=sub))
           for fp in ("v_top", "speed") for dt, sub in STEPS if sub > 1}
    sw = run_alphas(sweep_values(0, 4, 0.02), lp_roles="swapped")
    reg = regimes(sw)
    res = {
        "readings": len(rows) // len(ALPHAS),
        "w3_min_by_group": summary,
        "default": [r for r in rows if r["choice"] == dict(
            fp_speed="v_top", sound_of="index", dt=0.5, substeps=10, transition="multilinear",
            tn_at="next", rs_at="next")],
        "escape_ratio": esc,
        "swapped_regimes": reg["regimes"], "swapped_boundaries": reg["boundaries"],
        "rows": rows,
        "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
        "loadavg": [load0, open("/proc/loadavg").read().split()[:3]],
    }
    OUT.mkdir(exist_ok=True)
    (OUT / "nash_requirement.json").write_text(json.dumps(res, indent=1, default=float))
    print(f"{res['readings']} readings x {len(ALPHAS)} alpha_e; {res['wall_s']:.0f} s wall, "
          f"{res['cpu_s']:.0f} s CPU, load {' '.join(load0)} -> {' '.join(res['loadavg'][1])}")
    print("W3 the first throttle needs (w3_min; free: <= 0, never: no W3 makes it pay):")
    for k, v in summary.items():
        print(f"  {k}: {v['n']} rows, w3_min {v['min']:.3g} .. {v['max']:.3g}, "
              f"free {v['free']}, never {v['never']}")
    for r in res["default"]:
        gain = np.round(np.array(r["start_gain"]), 4).tolist()
        print(f"  default, alpha_e {r['alpha_e']}: w3_min {r['w3_min']:.0f} at {r['at']}; "
              f"start gains [cap, not esc, TP, TN] x [d=0, d=1]: {gain}")
    for k, v in esc.items():
        print(f"  escape: {k}: dR_SENSE / dd_EFF >= {v['ratio']:.1f} (at v_P {v['v_p']:.2f}: "
              f"dR {v['dR']:.2f}, dd_EFF <= {v['dd_eff_max']:.3f})")
    print("swapped roles, sweep 0:4:0.02: " + ", ".join(
        f"{s['outcome']} {s['from']:g}-{s['to']:g}" for s in reg["regimes"]))


if __name__ == "__main__":
    main()
