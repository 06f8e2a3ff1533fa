"""The pursuer's estimator as math (common/pursuit/estimator): Eq. 6.21 from the filter on
noise-free and noisy measurements of a known evader, and the absolute paths of a record."""

import math

import numpy as np

import pytest

from swerve.common.errors import InvalidParameter
from swerve.common.pursuit.estimator import ControlHold, SpeedEstimator
from swerve.common.pursuit.game import Game, Pose, from_reduced, pursuer_step
from swerve.common.pursuit.paths import absolute_paths
from swerve.services.pursuit.plant import CONTROL_DELAY_TICKS

GAME = Game(2.0, 1.0, 1.0, 0.75)
DT = 0.1


def simulate(u_of_t, heading, steps, noise=0.0, seed=0):
    """An evader running straight at speed ve with an absolute heading, a pursuer under the
    given u(t); returns the relative measurements (x1, x2) and the u held before each."""
    rng = np.random.default_rng(seed)
    pose, e = Pose(0.0, 0.0, 0.0), np.array([2.0, 3.0])
    out = []
    for k in range(steps):
        c, s = math.cos(pose.y3), math.sin(pose.y3)
        rel = np.array([c * (e[0] - pose.y1) - s * (e[1] - pose.y2),
                        s * (e[0] - pose.y1) + c * (e[1] - pose.y2)])
        assert np.allclose(from_reduced(rel, pose), e)
        u = u_of_t(k * DT)
        out.append((rel + noise * rng.standard_normal(2), u))
        pose = pursuer_step(GAME, pose, u, DT)
        e = e + DT * GAME.ve * np.array([math.sin(heading), math.cos(heading)])
    return out


def run(meas):
    est = SpeedEstimator(GAME, DT)
    u_prev, res = 0.0, []
    for z, u in meas:
        res.append(est.step(z[0], z[1], u_prev))
        u_prev = u
    return res


def test_eq_6_21_recovers_the_evader_speed_while_the_pursuer_turns():
    """Noise-free: v_hat -> ve = 1 whatever the pursuer does (its motion is known)."""
    for u_of_t in (lambda t: 0.0, lambda t: 1.0, lambda t: -1.0 if t % 2 < 1 else 1.0):
        res = run(simulate(u_of_t, heading=0.7, steps=200))
        assert abs(res[-1].ve_hat - 1.0) < 0.05, res[-1]
        assert res[-1].ve_var >= 0.0


def test_noisy_estimate_is_averaged_near_ve():
    res = run(simulate(lambda t: 1.0 if t % 3 < 1.5 else 0.0, 2.0, 400, noise=math.sqrt(0.3)))
    tail = np.array([r.ve_hat for r in res[200:]])
    assert abs(tail.mean() - 1.0) < 0.25 and tail.max() < 1.6


def test_absolute_paths_keep_the_distance_and_the_pursuer_speed():
    rows, t = [], 0.0
    x = np.array([2.0, 0.0])
    for k in range(30):
        u = 0.0 if k < 10 else 1.0
        rows.append((t, x[0], x[1], u, 0.0))
        x = x + np.array([0.05, -0.1])
        t += DT
    P, E = absolute_paths(GAME, rows)
    assert np.allclose(np.hypot(*(E - P).T), [math.hypot(r[1], r[2]) for r in rows])
    # straight at vp for the first 10 holds, then on the turn circle of radius r
    assert np.allclose(np.hypot(*(P[1:11] - P[:10]).T), GAME.vp * DT)
    chord = 2 * GAME.r * math.sin(GAME.vp * DT / (2 * GAME.r))
    assert np.allclose(np.hypot(*(P[11:] - P[10:-1]).T), chord)


def relative(pose: Pose, e: np.ndarray) -> np.ndarray:
    c, s = math.cos(pose.y3), math.sin(pose.y3)
    return np.array([c * (e[0] - pose.y1) - s * (e[1] - pose.y2),
                     s * (e[0] - pose.y1) + c * (e[1] - pose.y2)])


def live_turning_far_out(steps, noise, seed, delay=CONTROL_DELAY_TICKS):
    """The live plant's timing: the pursuer decides u on z_k, the plant applies it `delay` ticks
    later (services/pursuit/plant). The pursuer turns far out (|x| 10-12.4), switching between
    u = -1 and +1 every 3 ticks, the evader runs straight at ve = 1; the pursuer is wired as the
    service wires it (estimator on ControlHold.held). Returns v_hat per tick."""
    rng = np.random.default_rng(seed)
    pose, e = Pose(0.0, 0.0, 0.0), np.array([3.0, 12.0])
    hold = ControlHold(CONTROL_DELAY_TICKS)
    est = SpeedEstimator(GAME, DT)
    decided: list[float] = []
    out = []
    for k in range(steps):
        rel = relative(pose, e)
        assert 10.0 < math.hypot(*rel) < 12.5
        z = rel + noise * rng.standard_normal(2)
        out.append(est.step(z[0], z[1], hold.held).ve_hat)
        u = 1.0 if (k // 3) % 2 else -1.0
        hold.decide(u)
        decided.append(u)
        applied = decided[k - delay] if k >= delay else 0.0  # the plant's zero-order hold
        pose = pursuer_step(GAME, pose, applied, DT)
        e = e + DT * GAME.ve * np.array([math.sin(0.3), math.cos(0.3)])
    return np.array(out)


def test_the_live_plant_applies_a_decided_u_one_tick_late():
    """What ControlHold's delay stands for (the plant reads u before it publishes z_k)."""
    assert CONTROL_DELAY_TICKS == 1


def test_v_hat_stays_near_ve_while_the_pursuer_switches_far_out():
    """The live overshoot (v_hat 2.2-2.5 for ve = 1 at |x| ~ 12, session 4): predicting with the
    u just decided instead of the one held puts a 2 vp dT |x| / r = 4.8 m rotation into every
    switch. With the held u: noise-free v_hat within 0.05 of ve once the filter has settled;
    with zeta = 0.3, from t = 2 s on, the mean within 0.15 of ve and the max below 1.4 (the
    decided u gave mean 1.39-1.48, max 1.58-1.69 on these seeds)."""
    clean = live_turning_far_out(100, 0.0, 0)
    assert np.all(np.abs(clean[70:] - GAME.ve) < 0.05), clean[70:]
    for seed in range(5):
        v = live_turning_far_out(100, math.sqrt(0.3), seed)[20:]
        assert abs(v.mean() - GAME.ve) < 0.15 and v.max() < 1.4, (seed, v.mean(), v.max())


def test_control_hold_orders_the_decisions_as_the_plant_applies_them():
    now = ControlHold(0)
    assert now.held == 0.0 and now.committed == ()
    now.decide(1.0)
    assert now.held == 1.0  # the batch: a decision acts at once, over the next period
    late = ControlHold(1)
    for u in (1.0, -1.0, 0.0):
        late.decide(u)
    assert late.held == -1.0 and late.committed == (0.0,)
    two = ControlHold(2, u0=0.5)
    assert two.held == 0.5 and two.committed == (0.5, 0.5)
    with pytest.raises(InvalidParameter):
        ControlHold(-1)


def test_lead_is_where_the_next_decision_starts_to_act():
    """lead(x) = the relative position when the committed u's have acted (evader still: the
    law's look-ahead model), against the exact pursuer path."""
    hold = ControlHold(2)
    hold.decide(1.0)
    hold.decide(-1.0)
    pose, e = Pose(0.0, 0.0, 0.0), np.array([4.0, -7.0])
    x = relative(pose, e)
    for u in (1.0, -1.0):
        pose = pursuer_step(GAME, pose, u, DT)
    assert np.allclose(hold.lead(x, GAME, DT), relative(pose, e), atol=1e-12)
    assert np.array_equal(ControlHold(0).lead(x, GAME, DT), x)
