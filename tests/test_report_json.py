"""report.json is rounded to what its numbers resolve (issue 15 item 6): ms and s to 3 decimals
(everything below a `_ms`/`_s` key too), other floats to 6 significant digits, params as given."""

import json

import numpy as np

from swerve.services.report_json import tidy, write


def test_times_keep_three_decimals_and_the_rest_six_digits(tmp_path):
    rep = {"captured": True, "capture_time_s": 21.700000000000003,
           "update_ms": {"p50": 13.186433001465048, "p99": 0.0026870002, "max": None, "n": 383},
           "latency_ms": {"u@plant": {"p50": np.float64(0.8103524996840861), "n": np.int64(4)}},
           "thm10": {"ok": 286, "last_reason": "x"}, "ve_hat_max": 1.2345678912,
           "params": {"x0": [2.0000000000000004, 0.1], "l": 0.75}, "inf": float("inf")}
    out = tidy(rep)
    assert out["capture_time_s"] == 21.7
    assert out["update_ms"] == {"p50": 13.186, "p99": 0.003, "max": None, "n": 383}
    assert out["latency_ms"]["u@plant"] == {"p50": 0.81, "n": 4}
    assert type(out["latency_ms"]["u@plant"]["n"]) is int
    assert out["ve_hat_max"] == 1.23457
    assert out["params"] == rep["params"]  # the inputs, exactly as given
    assert out["thm10"] == rep["thm10"] and out["captured"] is True
    write(tmp_path / "report.json", rep)
    text = (tmp_path / "report.json").read_text()
    assert "21.700000000000003" not in text and json.loads(text)["capture_time_s"] == 21.7
