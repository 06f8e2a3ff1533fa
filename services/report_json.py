"""report.json as people read it (issue 15 item 6): numbers rounded to what they resolve, the
same keys as ever. Times in ms and s (a key ending in `_ms` or `_s`, and everything below such
a key, e.g. update_ms.p99) keep 3 decimals -- 1 us and 1 ms; any other float keeps 6
significant digits; `params` (what the run was given) stays as given. So
capture_time_s 21.700000000000003 is written 21.7."""

from __future__ import annotations

import json
import math
from pathlib import Path

DECIMALS = 3  # for ms and s


def _round(x: float, unit: bool) -> float:
    if not math.isfinite(x):
        return x
    if unit:
        return round(x, DECIMALS)
    return float(f"{x:.6g}")


def tidy(obj: object, unit: bool = False, key: str = "") -> object:
    """`obj` with its floats rounded as the module says (ints, strings, None unchanged)."""
    if key == "params":
        return obj
    if isinstance(obj, bool) or obj is None or isinstance(obj, (int, str)):
        return obj
    if isinstance(obj, float):
        return _round(obj, unit)
    if isinstance(obj, dict):
        return {k: tidy(v, unit or str(k).endswith(("_ms", "_s")), str(k))
                for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [tidy(v, unit) for v in obj]
    try:  # numpy scalars
        return tidy(obj.item(), unit)  # type: ignore[attr-defined]
    except AttributeError:
        return obj


def write(path: Path, report: dict) -> None:
    """Write `report` tidied, atomically (a reader never sees half a file)."""
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(tidy(report), indent=1, default=float))
    tmp.replace(path)
