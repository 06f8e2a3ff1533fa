"""`swerve experiment time-to-capture`: the Sec. 6.5.2 / Fig. 6.5 Monte Carlo (issue 11).

    swerve experiment time-to-capture [--games 2500] [--seed S] [--cases i,ip,ii,iii]
        [--grid 51] [--t-max 60] [--update-latency model|measured|SECONDS] [--workers N]
        [--latency-sweep L1,L2,...] [--evader-grid 101] [--vhat-quantum 0.01] --out DIR

Writes DIR/ttc.npz (x0, ttc_<case>, params), DIR/summary.json, DIR/fig6_5.png, DIR/diff.png,
DIR/i_vs_vstar.png (case i against V*(x0));
with --latency-sweep DIR/latency.json and DIR/latency.png instead (cases i and ii, ii once per
latency). The games are sim/pursuit_ttc's (the services' estimator, laws, update and evader in
lockstep). Files are rewritten as games finish (`complete: false` until the last); Ctrl-C keeps
the games done. Hooked into services/cli.main by one `dispatch` call; bad input is one line on
stderr and exit 2 before any work.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from ..common.graph import PURSUIT
from .usage import OneLineParser as _Parser
from .usage import UsageError, check_out, command_line, interval, number, one_line

if TYPE_CHECKING:  # numpy is imported where used: `swerve --help` imports this module
    import numpy as np

NAME = "time-to-capture"
VERSION = 1


_default = PURSUIT.default  # the live run's parameter table (common/graph)


def _int(lo: int, hi: int):
    return number(int, "not an integer: {text!r}",
                  (interval(lo, hi), f"must be in [{lo}, {hi}]: {{text!r}}"))


_SECONDS = (interval(0, math.inf, hi_open=True),
            "must be a finite number of seconds >= 0: {text!r}")
_seconds = number(float, "not a number: {text!r}", _SECONDS)
_positive = number(float, "not a number: {text!r}", _SECONDS,
                   (interval(0, lo_open=True), "must be > 0: {text!r}"))


def _latency(text: str) -> str:
    if text in ("model", "measured"):
        return text
    return repr(_seconds(text))


CASES = ("i", "ip", "ii", "iii")  # = sim/pursuit_ttc.CASES (tested); importing it costs seconds


def _cases(text: str) -> tuple:
    got = tuple(c.strip() for c in text.split(","))
    for c in got:
        if c not in CASES:
            raise argparse.ArgumentTypeError(f"unknown case {c!r}; cases are {','.join(CASES)}")
    if len(set(got)) != len(got):
        raise argparse.ArgumentTypeError(f"a case twice: {text!r}")
    return got


def _sweep(text: str) -> tuple:
    vals = tuple(_seconds(t) for t in text.split(","))
    if len(vals) > 12:
        raise argparse.ArgumentTypeError("at most 12 latencies")
    return vals


def _build() -> argparse.ArgumentParser:
    p = _Parser(prog="swerve experiment time-to-capture",
                description="Sec. 6.5.2 / Fig. 6.5: time to capture over the information cases")
    p.add_argument("--games", type=_int(1, 1_000_000), default=2500,
                   help="games (starts x0) per case")
    p.add_argument("--seed", type=_int(0, 2**32 - 1), default=0,
                   help="seed of the starts and the noise (game k: stream (seed, k))")
    p.add_argument("--cases", type=_cases, default=("i", "ip", "ii", "iii"),
                   help="comma-separated information cases of Sec. 6.5.2 (ip: the partition "
                   "law with the true ve) (default: i,ip,ii,iii)")
    p.add_argument("--grid", type=_int(11, 401), default=int(_default("grid")),
                   help="nodes per axis of the partition grid")
    p.add_argument("--evader-grid", type=_int(11, 401), default=int(_default("evader_grid")),
                   help="nodes per axis of V* (the evader, and the pursuer in case i); "
                        "refined near the capture disc (common/hj/nested.solve_hji_refined)")
    p.add_argument("--t-max", type=_positive, default=float(_default("time_limit")),
                   help="game length bound (s): not captured by then counts as inf")
    p.add_argument("--update-latency", type=_latency, default="model",
                   help="model (a per-v_hat table of this machine's update time, stored in "
                        "params), measured (live compute time: not reproducible) or SECONDS")
    p.add_argument("--latency-sweep", type=_sweep, default=None,
                   help="comma-separated latencies (s): cases i and ii -> latency.json/.png")
    p.add_argument("--vhat-quantum", type=_seconds, default=None,
                   help="partition cache quantum of v_hat (default: 0.01; 0 = exact v_hat, no cache)")
    p.add_argument("--workers", type=_int(1, 64), default=max(1, os.cpu_count() or 1),
                   help="worker processes (default: the number of CPUs)")
    p.add_argument("--cache", type=Path, default=Path(str(_default("cache"))),
                   help="where V* and the latency model are cached")
    p.add_argument("--out", type=Path, required=True, help="a new or empty folder for the results")
    return p


def dispatch(argv: list[str] | None) -> int | None:
    """Run `experiment time-to-capture ...`; None when argv is some other command."""
    if (argv := command_line(argv, "experiment", NAME)) is None:
        return None

    def command() -> int:
        args = _build().parse_args(argv[2:])
        if args.latency_sweep is not None and args.update_latency != "model":
            raise UsageError("--latency-sweep sets the latency; drop --update-latency")
        if args.latency_sweep is not None and "--cases" in " ".join(argv):
            raise UsageError("--latency-sweep plays cases i and ii; drop --cases")
        check_out(args.out)
        return run(args)
    return one_line(command)


# -------------------------------------------------------------------------------- running

def _latency_model(p, cache: Path) -> tuple:
    """The per-v_hat update time table, measured once per (grid, bound) on this machine and
    kept beside V* in the cache (so runs stay reproducible)."""
    from ..sim.pursuit_ttc import measure_latency_table

    path = Path(cache).expanduser() / f"update_latency_g{p.grid}_b{p.bound:g}_vp{p.vp:g}.json"
    if path.exists():
        try:
            return tuple(tuple(r) for r in json.loads(path.read_text())["table"])
        except (ValueError, KeyError, TypeError):
            pass
    table = measure_latency_table(p)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps({"table": [list(r) for r in table],
                               "measured": time.strftime("%Y-%m-%dT%H:%M:%S")}))
    tmp.replace(path)
    return table


def _ignore_sigint() -> None:  # in the workers: the parent handles Ctrl-C and SIGTERM
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _collect(p, vf, games, cases, workers, label, flush):
    """Run the games (services/progress: a bar on a terminal, plain lines otherwise); returns
    (results {k: {case: t}}, complete)."""
    from ..sim import pursuit_ttc as T
    from .progress import progress

    results: dict[int, dict[str, float]] = {}
    gen = T.run_games(p, vf, games, cases, workers, on_start=_ignore_sigint)
    last_flush = time.monotonic()
    with progress(games, label, "games") as bar:
        try:
            for k, res in gen:
                results[k] = res
                bar.update(1)
                if time.monotonic() - last_flush > 5.0:
                    flush(results, False)
                    last_flush = time.monotonic()
            complete = True
        except KeyboardInterrupt:
            complete = False
        finally:
            gen.close()
    if not complete:
        print(f"interrupted: keeping {len(results)} games", file=sys.stderr)
    return results, complete


def _arrays(results: dict, cases) -> tuple[np.ndarray, dict]:
    import numpy as np

    ks = np.array(sorted(results), dtype=int)
    return ks, {c: np.array([results[k][c] for k in ks], dtype=float) for c in cases}


def summarise(ttc: dict, games_req: int, cases, wall_s: float, update_latency: str,
              complete: bool, extra: dict) -> dict:
    import numpy as np

    from ..sim.pursuit_ttc import l1_pct

    n = len(next(iter(ttc.values()))) if ttc else 0

    def l1(a, b):
        return l1_pct(ttc[a], ttc[b]) if a in ttc and b in ttc else None
    mismatch = None
    if "iii" in ttc and "i" in ttc and n:
        mismatch = float(100.0 * np.mean(np.isfinite(ttc["iii"]) != np.isfinite(ttc["i"])))
    out = {
        "games": n, "games_requested": games_req, "complete": complete, "cases": list(cases),
        "l1_ii_vs_i_pct": l1("ii", "i"), "l1_iii_vs_i_pct": l1("iii", "i"),
        "l1_ip_vs_i_pct": l1("ip", "i"), "l1_ii_vs_ip_pct": l1("ii", "ip"),
        "captured_pct": {c: float(100.0 * np.mean(np.isfinite(t))) if n else None
                         for c, t in ttc.items()},
        "mean_ttc_captured_s": {c: float(np.mean(t[np.isfinite(t)])) if np.isfinite(t).any()
                                else None for c, t in ttc.items()},
        "capture_mismatch_iii_vs_i_pct": mismatch,
        "wall_s": wall_s,
        "update_latency": update_latency,
        "l1_definition": "100 * sum|t_a - t_b| / sum t_b over games captured in both",
    }
    out.update(extra)
    return out


def _atomic(path: Path, write) -> None:
    tmp = path.with_name(path.name + ".tmp")
    write(tmp)
    tmp.replace(path)


def _vstar_at(vf, x0: np.ndarray) -> np.ndarray:
    """V*(x0) of the starts, from the level of the nested V* that answers there."""
    import numpy as np

    return np.array([vf.value(x) for x in x0])


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def run(args) -> int:
    """Ctrl-C and SIGTERM stop cleanly and keep the games done (a shell's `cmd &` starts with
    SIGINT ignored: set it explicitly); the handlers that were there before come back after
    the run (called as a library -- the test suite's process -- it must not leave its SIGTERM
    handler to the processes forked later, which then ignore pool.terminate())."""
    old = {signal.SIGINT: signal.signal(signal.SIGINT, signal.default_int_handler),
           signal.SIGTERM: signal.signal(signal.SIGTERM, _interrupt)}
    try:
        return _run(args)
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def _run(args) -> int:
    import numpy as np

    from ..common.grid import Controls, Grid
    from ..sim import pursuit_ttc as T
    from .pursuit.value_cache import cached_value

    t_start = time.perf_counter()
    quantum = T.VHAT_QUANTUM if args.vhat_quantum is None else args.vhat_quantum
    p = T.TTCParams(grid=args.grid, evader_grid=args.evader_grid, t_max=args.t_max,
                    seed=args.seed, vhat_quantum=quantum, latency=args.update_latency)
    game = p.game()
    vf = cached_value(game, Grid(p.evader_grid, p.bound), Controls(), Path(args.cache).expanduser())
    if p.latency == "model":
        p = T.replace_latency(p, "model", _latency_model(p, args.cache))
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    if args.latency_sweep is not None:
        return _sweep_run(args, p, vf, t_start)

    def flush(results, complete):
        ks, ttc = _arrays(results, args.cases)
        x0 = np.array([T.draw_x0(p, int(k)) for k in ks]).reshape(-1, 2)
        vstar = _vstar_at(vf, x0)
        extra = {"l1_i_vs_vstar_pct": T.l1_pct(ttc["i"], vstar) if "i" in ttc else None,
                 "seed": p.seed, "version": VERSION, "workers": args.workers,
                 "vhat_quantum": p.vhat_quantum, "grid": p.grid, "evader_grid": p.evader_grid,
                 "v_star": vf.as_dict()}
        games_s = time.perf_counter() - t_games[0]
        extra["games_per_s"] = len(ks) / games_s if games_s > 0 else None
        extra["setup_s"] = t_games[0] - t_start  # V*, latency model (cached after the first run)
        summ = summarise(ttc, args.games, args.cases, time.perf_counter() - t_start,
                         args.update_latency, complete, extra)
        params = dict(p.as_dict(), version=VERSION, complete=complete, games=len(ks),
                      cases=list(args.cases))
        _atomic(out / "ttc.npz", lambda f: np.savez(
            open(f, "wb"), x0=x0, params=json.dumps(params),
            **{f"ttc_{c}": t for c, t in ttc.items()}))
        _atomic(out / "summary.json", lambda f: f.write_text(json.dumps(summ, indent=1)))
        return x0, ttc, vstar, summ

    t_games = [time.perf_counter()]
    results, complete = _collect(p, vf, args.games, args.cases, args.workers,
                                 "time-to-capture", flush)
    x0, ttc, vstar, summ = flush(results, complete)
    if len(results) >= 3:
        from .figures_ttc import draw_diff, draw_fig6_5, draw_vstar
        draw_fig6_5(x0, ttc, game, p, out / "fig6_5.png")
        if "ii" in ttc and "i" in ttc:
            draw_diff(x0, ttc["ii"] - ttc["i"], game, p, out / "diff.png", "t_ii - t_i (s)")
        if "i" in ttc:
            draw_vstar(x0, ttc["i"], vstar, game, p, out / "i_vs_vstar.png")
    parts = ", ".join(f"{c} -" if (pct := summ["captured_pct"][c]) is None else f"{c} {pct:.1f}%"
                      for c in args.cases)  # None: interrupted before the first game ended
    l1s = ", ".join(f"{k[3:-4]} {v:.1f}%" for k, v in summ.items()
                    if k.startswith("l1_") and k.endswith("_pct") and v is not None)
    print(f"{summ['games']} games{'' if complete else ' (incomplete)'} in "
          f"{summ['wall_s']:.0f} s; captured: {parts}; L1: {l1s} -> {out}")
    return 0 if complete else 130


def _sweep_run(args, p, vf, t_start) -> int:
    import numpy as np

    from ..sim import pursuit_ttc as T

    out: Path = args.out
    lats = args.latency_sweep
    rows: list[dict] = []
    ref = None
    complete = True
    for li, lat in enumerate([None] + list(lats)):
        cases = ("i",) if lat is None else ("ii",)
        pl = p if lat is None else T.replace_latency(p, repr(float(lat)), ())
        label = "case i" if lat is None else f"case ii, latency {lat:g} s"
        results, complete = _collect(pl, vf, args.games, cases, args.workers,
                                     label, lambda r, c: None)
        ks, ttc = _arrays(results, cases)
        if lat is None:
            ref = dict(zip(ks.tolist(), ttc["i"]))
        else:
            t_i = np.array([ref[int(k)] for k in ks if int(k) in ref])
            t_ii = np.array([t for k, t in zip(ks, ttc["ii"]) if int(k) in ref])
            rows.append({"latency_s": lat, "games": int(t_ii.size),
                         "l1_ii_vs_i_pct": T.l1_pct(t_ii, t_i),
                         "captured_pct_ii": float(100 * np.mean(np.isfinite(t_ii)))
                         if t_ii.size else None})
        res = {"latencies_s": list(lats), "rows": rows, "games": args.games,
               "complete": complete and li == len(lats),
               "captured_pct_i": float(100 * np.mean(np.isfinite(list(ref.values()))))
               if ref else None,
               "l1_ii_vs_i_pct": {f"{r['latency_s']:g}": r["l1_ii_vs_i_pct"] for r in rows},
               "params": p.as_dict(), "version": VERSION,
               "wall_s": time.perf_counter() - t_start}
        _atomic(out / "latency.json", lambda f: f.write_text(json.dumps(res, indent=1)))
        if not complete:
            break
    if rows:
        from .figures_ttc import draw_latency
        draw_latency(rows, out / "latency.png")
    print("latency sweep: " + ", ".join(f"{r['latency_s']:g} s -> L1 "
                                        f"{r['l1_ii_vs_i_pct'] if r['l1_ii_vs_i_pct'] is None else round(r['l1_ii_vs_i_pct'], 1)}%"
                                        for r in rows) + f" -> {out}")
    return 0 if complete else 130
