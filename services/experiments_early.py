"""`swerve experiment static-game | nash | fuzzy`: the dissertation's first controllers (Ch. 2.2, 3, 4).

Listed in services/cli.SUBCOMMAND_MODULES: `dispatch` parses its own subcommands with the
one-line rule of services/usage -- bad input is one line on stderr and exit code 2, before any
work.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from .usage import OneLineParser as _Parser
from .usage import UsageError, check_out, command_line, interval, number, one_line

NAMES = ("static-game", "nash", "fuzzy")


def _build() -> argparse.ArgumentParser:
    p = _Parser(prog="swerve experiment")
    sub = p.add_subparsers(dest="name", parser_class=_Parser, required=True)
    st = sub.add_parser("static-game", help="Sec. 2.2: the Fig. 2.2/2.3 matrix games by LP")
    st.add_argument("--out", type=Path, required=True,
                    help="a new or empty folder for the results")
    na = sub.add_parser("nash", help="Ch. 3: the acoustic one-step Nash game")
    na.add_argument("--alpha-e", type=_nonneg, nargs="+", default=[0.36, 2.12, 3.52],
                    help="one Fig. 3.2 column each (at most 12)")
    na.add_argument("--sweep", type=_sweep, help="LO:HI:STEP of alpha_e -> regimes.json")
    na.add_argument("--seed", type=int, default=0, help="draws from the mixed strategies")
    na.add_argument("--sound-of", choices=("index", "speed"), default="index",
                    help="Eq. 3.28 on the speed node index x3 (as printed) or on the speed")
    na.add_argument("--speed-nodes", type=_int_at_least(2), default=11, help="n_x3, speed nodes per vehicle")
    na.add_argument("--choice", type=_choice, action="append", default=[], metavar="KEY=VALUE",
                    help="one open reading of Ch. 3 (README), repeatable: " + _CHOICE_HELP)
    na.add_argument("--out", type=Path, required=True,
                    help="a new or empty folder for the results")
    fz = sub.add_parser("fuzzy", help="Ch. 4: the adaptive fuzzy switched-objective pursuer")
    fz.add_argument("--games", type=_int_at_least(1), default=10, help="games per scenario")
    fz.add_argument("--seed", type=int, default=0, help="seed of the noise (game g: stream (seed, g))")
    fz.add_argument("--sigma", type=_positive, default=0.1, help="exploration noise std")
    fz.add_argument("--reinf-rate-scale", type=_positive, default=1.0,
                    help="Table 4.1's rate sets at +-0.5, +-1 rad/s times this")
    fz.add_argument("--t-max", type=_positive, default=60.0, help="game length limit (s)")
    fz.add_argument("--evader", choices=("v-star", "turn-centre"), default="v-star",
                    help="v-star: Eq. 6.20 on the project's V*; turn-centre: scripted, "
                         "heads for the pursuer's turn centre")
    fz.add_argument("--grid", type=_vstar_grid, default="nested",
                    help="V*: nested (the nested grids of sim/games/fuzzy.VSTAR_LEVELS, README "
                         "Ch. 4) or N, one grid of N nodes per axis on [-10, 10]^2 (odd, 51..801)")
    fz.add_argument("--out", type=Path, required=True,
                    help="a new or empty folder for the results")
    return p


_NONNEG = (interval(0, math.inf, hi_open=True), "must be a finite number >= 0: {text!r}")
_nonneg = number(float, "not a number: {text!r}", _NONNEG)
_positive = number(float, "not a number: {text!r}", _NONNEG,
                   (interval(0, lo_open=True), "must be > 0: {text!r}"))


def _int_at_least(lo: int):
    return number(int, "not an integer: {text!r}", (interval(lo), f"must be >= {lo}: {{text!r}}"))


def _vstar_grid(text: str):
    if text == "nested":
        return text
    v = _int_at_least(51)(text)
    if v > 801 or v % 2 == 0:
        raise argparse.ArgumentTypeError(f"nested or an odd N in 51..801: {text!r}")
    return v


_NUMERIC_CHOICES = {"dt": float, "substeps": int, "target": float}
_CHOICE_HELP = ("fp_speed=v_top|speed|node|none, tp_at/tn_at/rs_at=next|now, "
                "throttle_sound=true|false, transition=multilinear|nearest|point, "
                "state=continuous|lattice, tie=coast|throttle|lp, lp_roles=text|swapped, dt=S, "
                "substeps=N, target=D")


def _choice(text: str) -> tuple:
    from ..common.games.acoustic import CHOICES

    key, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"--choice is KEY=VALUE, got {text!r}")
    if key in _NUMERIC_CHOICES:
        try:
            v = _NUMERIC_CHOICES[key](value)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{key} needs a number, got {value!r}") from None
        if not v > 0 or v == float("inf"):
            raise argparse.ArgumentTypeError(f"{key} must be > 0, got {value!r}")
        return key, v
    if key not in CHOICES or key == "sound_of":
        raise argparse.ArgumentTypeError(
            f"unknown choice {key!r}; valid: {', '.join(k for k in CHOICES if k != 'sound_of')}, "
            f"{', '.join(_NUMERIC_CHOICES)} (and --sound-of)")
    allowed = {str(a).lower(): a for a in CHOICES[key]}
    if value.lower() not in allowed:
        raise argparse.ArgumentTypeError(f"{key} must be one of {', '.join(allowed)}, got {value!r}")
    return key, allowed[value.lower()]


def _sweep(text: str):
    from ..common.errors import InvalidParameter
    from ..sim.games.acoustic import sweep_values

    parts = text.split(":")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"sweep is LO:HI:STEP, got {text!r}")
    try:
        lo, hi, step = (float(x) for x in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"sweep is LO:HI:STEP of numbers, got {text!r}") from None
    try:
        return sweep_values(lo, hi, step)
    except InvalidParameter as exc:  # (a ValueError too: checked apart, for its own message)
        raise argparse.ArgumentTypeError(str(exc)) from None


def _static(args) -> int:
    from ..sim.games.static import static_games

    res = static_games()
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "static.json").write_text(json.dumps(res, indent=1))
    b, a = res["behind"], res["ahead"]
    print(f"behind: value={b['value']:.4f} (upper {b['upper']:.4f}, lower {b['lower']:.4f}); "
          f"ahead: value={a['value']:.4f} (upper {a['upper']:.4f}, lower {a['lower']:.4f}) "
          f"-> {args.out / 'static.json'}")
    return 0


def _nash(args) -> int:
    import time

    import numpy as np

    from ..sim.games.acoustic import SERIES, regimes, run_alphas
    from .figures_early import draw_fig3_2, draw_regimes
    from .progress import progress

    from ..common.games.acoustic import AcousticParams

    params = {"sound_of": args.sound_of, "speed_nodes": args.speed_nodes, **dict(args.choice)}
    AcousticParams(alpha_e=0.0, **params)   # every reading checked before any work
    t0 = time.perf_counter()
    runs = run_alphas(args.alpha_e, args.seed, **params)
    args.out.mkdir(parents=True, exist_ok=True)
    arrays = {"alpha_e": np.array([r.alpha_e for r in runs])}
    for k, r in enumerate(runs):
        for name in SERIES:
            arrays[f"run{k}_{name}"] = r.series[name]
    np.savez_compressed(args.out / "nash.npz", **arrays)
    res = {
        "runs": [{"alpha_e": r.alpha_e, "outcome": r.outcome, "t_end_s": r.t_end_s,
                  "draw_reason": r.draw_reason, "period_s": r.period_s,
                  "lp_solves": r.lp_solves, "steps": int(r.series["t"].size - 1),
                  "npz_prefix": f"run{k}_"} for k, r in enumerate(runs)],
        "series": list(SERIES),
        "seed": args.seed,
        "params": params,
        "wall_s": time.perf_counter() - t0,
    }
    (args.out / "nash.json").write_text(json.dumps(res, indent=1))
    draw_fig3_2(runs, args.out / "fig3_2.png")
    line = " ".join(f"{r.alpha_e:g}:{r.outcome}@{r.t_end_s:g}s" for r in runs)
    if args.sweep is not None:
        t1 = time.perf_counter()
        with progress(len(args.sweep), "alpha_e sweep", "games") as bar:
            swept = run_alphas(args.sweep, args.seed, on_progress=bar.callback, **params)
        reg = regimes(swept)
        reg.update(seed=args.seed, params=params, wall_s=time.perf_counter() - t1)
        (args.out / "regimes.json").write_text(json.dumps(reg, indent=1))
        draw_regimes(swept, args.out / "regimes.png")
        line += " | regimes: " + ", ".join(f"{g['outcome']} {g['from']:g}-{g['to']:g}"
                                           for g in reg["regimes"])
    print(f"{line} -> {args.out}")
    return 0


def _fuzzy(args) -> int:
    import time

    import numpy as np

    from ..common.games.fuzzy import FuzzyParams
    from ..sim.games import fuzzy as S
    from .figures_early import draw_fig4_3, draw_fig4_4
    from .progress import progress

    if args.games > 1000:
        raise UsageError("--games is at most 1000")
    if args.t_max > 3600:
        raise UsageError("--t-max is at most 3600 s")
    t0 = time.perf_counter()
    from ..common.grid import Grid

    vf = None
    if args.evader == "v-star":
        vf = (S.nested_value() if args.grid == "nested"
              else S.value_function(grid=Grid(args.grid, S.GRID.bound)))
    solve_s = time.perf_counter() - t0
    p = FuzzyParams(sigma=args.sigma, reinf_rate_scale=args.reinf_rate_scale)
    with progress(2 * args.games, "fuzzy games", "games") as bar:
        res = S.run(args.games, args.seed, vf, p, t_max=args.t_max, evader=args.evader,
                    on_progress=bar.callback)
    args.out.mkdir(parents=True, exist_ok=True)
    out = {name: S.summary(games) for name, games in res.items()}
    for name, games in res.items():
        out[name]["capture_times_s"] = [g.capture_time for g in games]
        seps = [float(np.min(np.hypot(*(g.series["evader"] - g.series["pursuer"][:, :2]).T)))
                for g in games]
        out[name]["min_separation"] = {"min": min(seps), "median": float(np.median(seps))}
        out[name]["stagnant_fraction"] = float(np.mean([g.series["stagnant"].mean()
                                                         for g in games]))
        if args.evader == "v-star":  # share of steps where the evader's state has V* < inf
            out[name]["evader_kruzkov_positive_fraction"] = float(np.mean(
                [g.series["kruzkov_positive"].mean() for g in games]))
    out.update(
        evader=args.evader, seed=args.seed, sigma=args.sigma, t_max_s=args.t_max,
        reinf_rate_scale=args.reinf_rate_scale,
        game=S.GAME.as_dict(), dt_s=S.DT,
        v_star=None if vf is None else S.describe_v_star(vf, solve_s),
        wall_s=time.perf_counter() - t0)
    (args.out / "fuzzy.json").write_text(json.dumps(out, indent=1))
    g0 = {name: games[0] for name, games in res.items()}
    draw_fig4_3(g0, args.out / "fig4_3.png")
    draw_fig4_4(g0, args.out / "fig4_4.png")
    w, l = out["without_learning"], out["with_learning"]
    print(f"without learning: {w['captured']}/{w['games']} captured; with learning: "
          f"{l['captured']}/{l['games']} (median {l['median_capture_s']}) -> {args.out}")
    return 0


def dispatch(argv: list[str] | None) -> int | None:
    """Run `experiment <one of NAMES> ...`; None when argv is some other command."""
    if (argv := command_line(argv, "experiment", NAMES)) is None:
        return None

    def command() -> int:
        args = _build().parse_args(argv[1:])
        if getattr(args, "alpha_e", None) is not None and len(args.alpha_e) > 12:
            raise UsageError("--alpha-e takes at most 12 values")
        check_out(args.out)
        return {"static-game": _static, "nash": _nash, "fuzzy": _fuzzy}[args.name](args)
    return one_line(command)
