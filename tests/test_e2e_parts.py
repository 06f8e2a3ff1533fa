"""report.json's `e2e_parts_ms`: the pursuer splits each partition's end-to-end time into the
measurement's hop, the estimator, the bus round trip less the update, and the update
(services/pursuit/pursuer.e2e_parts) -- the parts add up to the e2e time it reports."""

import pytest

from swerve.services.pursuit.pursuer import E2E_PARTS, e2e_parts


def test_the_parts_add_up_to_the_end_to_end_time():
    meas_t, t_in, est_t, now, compute_ms = 100.0, 100.0014, 100.0019, 100.0071, 1.3
    parts = dict(zip(E2E_PARTS, e2e_parts((meas_t, t_in, est_t), now, compute_ms)))
    assert parts == pytest.approx({"measurement_hop": 1.4, "estimator": 0.5,
                                   "bus_round_trip": 5.2 - 1.3, "update": 1.3}, abs=1e-9)
    assert sum(parts.values()) == pytest.approx((now - meas_t) * 1e3, abs=1e-9)
