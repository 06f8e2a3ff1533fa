"""Batch: Ch. 3's acoustic one-step Nash game for a list of alpha_e, and the alpha_e sweep."""

from __future__ import annotations

import math

import numpy as np

from ...common.errors import InvalidParameter
from ...common.games.acoustic import AcousticParams, AcousticRun, play

SERIES = ("t", "distance", "effective_distance", "speed_p", "speed_e", "u", "d", "P_TP", "P_TN")


def rng_for(seed: int, alpha_e: float) -> np.random.Generator:
    """One stream per (seed, alpha_e): a run does not depend on the other values in the list."""
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, int(round(alpha_e * 1e6))])


def run_alphas(alphas, seed: int = 0, on_progress=None, **params) -> list[AcousticRun]:
    """One game per alpha_e; on_progress(done, total) after each (services/progress)."""
    out = []
    for a in alphas:
        out.append(play(AcousticParams(alpha_e=float(a), **params), rng_for(seed, a)))
        if on_progress is not None:
            on_progress(len(out), len(alphas))
    return out


def sweep_values(lo: float, hi: float, step: float) -> np.ndarray:
    """lo, lo + step, ..., up to hi inclusive (to round-off)."""
    if not all(math.isfinite(v) for v in (lo, hi, step)) or step <= 0 or lo < 0 or hi < lo:
        raise InvalidParameter(f"sweep needs 0 <= lo <= hi and step > 0, got {lo}:{hi}:{step}")
    n = int(math.floor((hi - lo) / step + 1e-9)) + 1
    if n > 100000:
        raise InvalidParameter(f"sweep of {n} values; at most 100000")
    return lo + step * np.arange(n)


def regimes(runs: list[AcousticRun]) -> dict:
    """The outcome along alpha_e and where it changes (between two neighbouring samples)."""
    rows = [{"alpha_e": r.alpha_e, "outcome": r.outcome, "t_end_s": r.t_end_s,
             "draw_reason": r.draw_reason} for r in runs]
    boundaries = []
    for a, b in zip(runs, runs[1:]):
        if a.outcome != b.outcome:
            boundaries.append({"between": [a.alpha_e, b.alpha_e], "from": a.outcome,
                               "to": b.outcome})
    spans = []
    for r in runs:
        if spans and spans[-1]["outcome"] == r.outcome:
            spans[-1]["to"] = r.alpha_e
        else:
            spans.append({"outcome": r.outcome, "from": r.alpha_e, "to": r.alpha_e})
    return {"samples": rows, "boundaries": boundaries, "regimes": spans}
