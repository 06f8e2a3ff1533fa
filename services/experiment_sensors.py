"""`swerve experiment sensors`: Ch. 8's sensor reduction in the crowded hallway (issue 12).

    swerve experiment sensors --agent type1|type2 [--crowd 500] [--divert-share 0.1]
                              [--seed S] [--c C] --out DIR

Writes DIR/capture.npz (x1, x2, w, V, captured indexed 'ij', params as a JSON string),
DIR/sensors.json (total, kept, removed as [i, j] lists, kept_fraction, solve_s), DIR/paths.json
(auc for {all, kept} x {conditional, ratio}, counts of agents by type and exit, ...) and the
pictures capture.png (Fig. 8.3/8.4-like) and paths.png (Fig. 8.7/8.8-like). --c overrides
Table 8.1's Type I speed (1.6 reproduces the text of Sec. 8.5.1, see common/hallway/params).

Hooked into services/cli.main by one `dispatch` call, like services/experiments_early: bad input
(unknown agent type, crowd <= 0, share outside [0, 1], a non-empty or unwritable --out) is one
line on stderr and exit code 2, before any work.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from .usage import OneLineParser as _Parser
from .usage import check_out, command_line, finite, interval, number, one_line

NAME = "sensors"


def _number(kind, lo, hi, lo_open=False):
    """An argparse type: a finite `kind` in [lo, hi] (`lo_open`: (lo, hi])."""
    return number(kind, f"not a {kind.__name__}: {{text!r}}",
                  (finite, "not a finite number: {text!r}"),
                  (interval(lo, lo_open=lo_open),
                   f"must be {'>' if lo_open else '>='} {lo}: {{text!r}}"),
                  (interval(hi=hi), f"must be <= {hi}: {{text!r}}"))


def _build() -> argparse.ArgumentParser:
    p = _Parser(prog="swerve experiment sensors",
                description="Ch. 8: sensor reduction by the capture set of E2 (Prop. 7, Alg. 6)")
    p.add_argument("--agent", choices=("type1", "type2"), required=True,
                   help="the hallway agent: Type I (Table 8.1) or Type II")
    p.add_argument("--crowd", type=_number(int, 0, 100000, lo_open=True), default=500,
                   help="agents entering the hallway")
    p.add_argument("--divert-share", type=_number(float, 0.0, 1.0), default=0.1,
                   help="share of the crowd that diverts (plays d = 1 from the start)")
    p.add_argument("--seed", type=int, default=0, help="seed of the crowd and the noise")
    p.add_argument("--c", type=_number(float, 0.0, 100.0, lo_open=True), default=None,
                   help="Type I speed c (default: Table 8.1's 0.8; 1.6 reproduces Sec. 8.5.1's text)")
    p.add_argument("--out", type=Path, required=True, help="a new or empty folder for the results")
    return p


def _jsonable(x):
    return None if isinstance(x, float) and math.isnan(x) else x


def run(args) -> int:
    import numpy as np

    from ..common.hallway.params import HallwayParams
    from ..sim.hallway.experiment import run_sensors
    from .figures_sensors import draw_capture, draw_paths

    from ..common.hallway.capture import capture_set

    params = HallwayParams() if args.c is None else HallwayParams(c=args.c)
    t0 = time.perf_counter()
    first = capture_set(params, args.agent)  # includes loading the compiled kernels
    cap = capture_set(params, args.agent)  # solve_s: after warm-up, as the seed's 16-17 s
    res = run_sensors(params, args.agent, args.crowd, args.divert_share, args.seed, capture=cap)
    elapsed = time.perf_counter() - t0
    cap, kept = res["capture"], res["kept"]
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    pj = json.dumps({"agent": args.agent, **params.as_dict()})
    np.savez(out / "capture.npz", x1=cap.x1, x2=cap.x2, w=cap.w, V=cap.V,
             captured=cap.captured, params=np.array(pj))
    ij = np.argwhere(kept).tolist()
    rm = np.argwhere(~kept).tolist()
    (out / "sensors.json").write_text(json.dumps({
        "total": int(kept.size), "kept": ij, "removed": rm,
        "kept_fraction": float(kept.mean()), "solve_s": cap.solve_s,
        "first_solve_s": first.solve_s, "agent": args.agent,
        "nodes_touched": cap.nodes_touched}, indent=1))
    paths = {
        "auc": {net: {m: _jsonable(v) for m, v in d.items()} for net, d in res["auc"].items()},
        "auc_by_exit": {net: {m: _jsonable(v) for m, v in d.items()}
                        for net, d in res["auc_by_exit"].items()},
        "auc_per_step": {net: {m: _jsonable(v) for m, v in d.items()}
                         for net, d in res["auc_per_step"].items()},
        "counts": res["counts"], "agent": args.agent, "crowd": args.crowd,
        "divert_share": args.divert_share, "seed": args.seed, "experiment_s": elapsed,
        "auc_reads": "P(ln P(S) of a diverting agent < that of a crowd agent), ties half; "
                     "auc_by_exit: the agents that left by E2 against the rest; auc_per_step: "
                     "by ln P(S) / N (N factors of Eq. 8.28)"}
    (out / "paths.json").write_text(json.dumps(paths, indent=1))
    draw_capture(params, args.agent, cap, kept, out / "capture.png")
    draw_paths(params, res, out / "paths.png")
    a = res["auc"]
    print(f"{args.agent}: kept {len(ij)}/{kept.size} sensors (removed {len(rm)}), "
          f"solve {cap.solve_s * 1e3:.1f} ms; AUC all/kept: conditional "
          f"{a['all']['conditional']:.3f}/{a['kept']['conditional']:.3f}, ratio "
          f"{a['all']['ratio']:.3f}/{a['kept']['ratio']:.3f} -> {out}")
    return 0


def dispatch(argv: list[str] | None) -> int | None:
    """Run `experiment sensors ...`; None when argv is some other command."""
    if (argv := command_line(argv, "experiment", NAME)) is None:
        return None

    def command() -> int:
        args = _build().parse_args(argv[2:])
        check_out(args.out)
        return run(args)
    return one_line(command)
