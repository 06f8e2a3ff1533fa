"""Ch. 3: the acoustic one-step Nash game (Eq. 3.1-3.31, Sec. 3.3.4)."""

import json
import math
import time

import numpy as np
import pytest

from swerve.common.errors import InvalidParameter
from swerve.common.games.acoustic import (AcousticParams, Vehicle, coast_requirement,
                                          cost_terms, effective_distance, evolve, game_over,
                                          initial_states, nash_step, p_false_positive,
                                          p_true_positive, play, sense_radius, spread,
                                          throttle_gain, value_matrix, w3_to_throttle)
from swerve.common.games.matrix import saddle
from swerve.sim.games.acoustic import regimes, rng_for, run_alphas, sweep_values

from helpers import run_cli  # in-process main(): parsing and one-process work


def test_euler_speed_matches_its_closed_form():
    veh = Vehicle(alpha=1.5, c=1.0)
    h, n = 0.05, 10
    y = evolve([0, 0, 0.35, 0], 1.0, 0.0, veh, h * n, n)
    vt = veh.top_speed
    assert y[2] == pytest.approx(vt + (0.35 - vt) * (1 - h) ** n, rel=1e-12)   # Eq. 3.3
    # straight along +x2 (bearing 0): position is h * sum of the speeds before each step
    speeds = [vt + (0.35 - vt) * (1 - h) ** k for k in range(n)]
    assert y[1] == pytest.approx(h * sum(speeds), rel=1e-12) and y[0] == 0.0
    # turning (Eq. 3.4): bearing rate y3 u2 / R
    y = evolve([0, 0, 1.0, 0], 0.0, 1.0, Vehicle(0.0, 1e-9, R=2.0), 0.01, 1)
    assert y[3] == pytest.approx(0.01 * 1.0 / 2.0)


def test_spread_is_a_distribution_centred_on_the_point():
    h = (0.5, 0.5, 0.05, math.pi / 16)
    y = np.array([0.0, 19.87, 0.3123, 0.0])
    nodes, probs = spread(y, h)
    assert len(nodes) == 4                    # y1 and y4 sit on nodes
    assert probs.sum() == pytest.approx(1.0) and probs.min() >= 0
    assert probs @ nodes == pytest.approx(y)   # the expected next state is the Euler point
    assert np.allclose(np.round(nodes / h) * h, nodes)


def test_sensing_model_printed_values():
    p = AcousticParams(alpha_e=2.12)
    assert p_false_positive(0.0, p) == pytest.approx(0.1)                  # C_FP at rest
    assert p_false_positive(p.pursuer.top_speed, p) == pytest.approx(1.0)  # + beta at top
    assert sense_radius(0.0, p) == pytest.approx(90.0)                     # sqrt(810 / 0.1)
    assert p_true_positive(math.sqrt(50), p) == pytest.approx(1.0)         # C_D d^-2
    assert p_true_positive(10.0, p) == pytest.approx(0.5)
    # the loudest evader (top speed, full throttle): P_OUT = 1, d_EFF = d (Eq. 3.19/3.20)
    assert effective_distance(7.0, p.evader.top_speed, 1.0, p) == pytest.approx(7.0)
    q = AcousticParams(alpha_e=2.12, sound_of="speed")
    assert effective_distance(7.0, 0.0, 0.0, q) == math.inf               # silent
    assert effective_distance(7.0, q.evader.top_speed, 0.0, q) == pytest.approx(
        7.0 * math.sqrt(3.12 / 2.12))
    # speed as node index (Eq. 3.7/3.28): never silent, at rest 1 of n_x3 + 1
    assert effective_distance(7.0, 0.0, 0.0, p) == pytest.approx(7.0 * math.sqrt(12))
    cap, esc = game_over(0.5, 0.0, p.evader.top_speed, 1.0, p)
    assert cap and not esc


def test_value_matrix_is_eq_3_27_and_nash_is_its_saddle():
    p = AcousticParams(alpha_e=2.12)
    yp, ye = np.array([0, 0, 1.0, 0]), np.array([0, 12.0, 0.5, 0])
    J = value_matrix(yp, ye, p)
    assert J.shape == (2, 2)
    # every term is a probability: 0 <= J <= sum(W)
    assert np.all(J >= 0) and np.all(J <= sum(p.W) + 1e-12)
    pstar, qstar, val, J2, _ = nash_step(yp, ye, p)
    assert np.allclose(J, J2)
    assert pstar @ J @ qstar == pytest.approx(val)
    # saddle: the pursuer (rows of J, maximiser) and the evader (columns) cannot gain
    assert np.all(J @ qstar <= val + 1e-9) and np.all(pstar @ J >= val - 1e-9)
    assert val == pytest.approx(saddle(J.T).value)


@pytest.mark.parametrize("d", [8.0, 12.0, 20.0])
def test_far_from_the_target_the_pursuer_prefers_to_coast(d):
    """Why the seed's pursuit does not come out (README): with one step of look-ahead the
    pursuer's throttle moves the next distance only by ~alpha_p dt^2 / 2 but raises P_FP
    (shrinking R_SENSE and P_TN) by ~beta alpha_p dt / v_top: coasting dominates."""
    p = AcousticParams(alpha_e=2.12)
    for ve in (0.2, 0.8):
        J = value_matrix(np.array([0, 0, 0.8, 0]), np.array([0, d, ve, 0]), p)
        assert np.all(J[1] < J[0])


def test_capture_and_escape_end_the_game():
    cap = play(AcousticParams(alpha_e=0.36, target=40.0), np.random.default_rng(0))
    assert cap.outcome == "capture" and cap.t_end_s == pytest.approx(0.5)
    q = AcousticParams(alpha_e=0.36, sound_of="speed")
    esc = play(q, np.random.default_rng(0))
    assert esc.outcome == "escape"
    s = esc.series
    assert s["effective_distance"][-1] > sense_radius(s["speed_p"][-1], q)
    assert math.isnan(s["u"][-1])              # no control after the game is over


def test_draw_by_fixed_point_and_by_time_limit():
    r = play(AcousticParams(alpha_e=2.12), np.random.default_rng(0))
    assert r.outcome == "cycle" and r.draw_reason == "fixed_point"
    r = play(AcousticParams(alpha_e=2.12, settle=1e9, t_max=5.0), np.random.default_rng(0))
    assert r.outcome == "cycle" and r.draw_reason == "time_limit" and r.t_end_s == 5.0


def test_a_200_step_game_under_2_s():
    """CPU time of this process (single-threaded work): the wall clock on the shared machine
    measures the other jobs too (1.9 s wall for 0.09 s CPU at load 17)."""
    p = AcousticParams(alpha_e=2.12, settle=1e9, t_max=100.0)   # no draw test: all 200 steps
    play(p, np.random.default_rng(1))
    t0 = time.process_time()
    r = play(p, np.random.default_rng(1))
    dt = time.process_time() - t0
    assert r.series["t"].size == 201
    assert dt < 2.0, dt


def test_runs_are_reproducible_per_alpha():
    a = run_alphas([0.36, 2.12], seed=3)
    b = run_alphas([2.12], seed=3)
    assert np.array_equal(a[1].series["speed_e"], b[0].series["speed_e"])
    assert rng_for(3, 2.12).random() == rng_for(3, 2.12).random()


def test_sweep_values_and_regimes():
    v = sweep_values(0, 4, 0.02)
    assert v.size == 201 and v[-1] == pytest.approx(4)
    for bad in ((1, 0, 0.1), (0, 1, 0), (-1, 1, 0.1), (0, math.inf, 1)):
        with pytest.raises(InvalidParameter):
            sweep_values(*bad)
    runs = run_alphas([0.0, 1.0], sound_of="speed") + run_alphas([2.0])
    reg = regimes(runs)
    assert [g["outcome"] for g in reg["regimes"]] == [runs[0].outcome, runs[2].outcome]
    assert reg["boundaries"] == [{"between": [1.0, 2.0], "from": "escape", "to": "cycle"}]


def test_bad_parameters_raise():
    with pytest.raises(InvalidParameter):
        AcousticParams(alpha_e=-0.1)
    with pytest.raises(InvalidParameter):
        AcousticParams(sound_of="loud")


@pytest.mark.parametrize("args", [
    ["--alpha-e", "-1"], ["--alpha-e", "nan"], ["--sweep", "1:0:0.1"], ["--sweep", "0:1:0"],
    ["--sweep", "0:1"], ["--sweep", "a:b:c"], ["--speed-nodes", "1"], ["--alpha-e"],
    ["--alpha-e", "0.36", "-0.01"], ["--sweep", "-1:1:0.5"], ["--choice", "tie=maybe"],
    ["--choice", "foo=1"], ["--choice", "tie"], ["--choice", "dt=0"],
    ["--choice", "substeps=5000"], ["--choice", "lp_roles=min"],
])
def test_cli_nash_bad_input(args, tmp_path):
    p = run_cli(["experiment", "nash", *args, "--out", str(tmp_path / "o")])
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()       # before any work


def test_cli_nash_empty_sweep_says_why(tmp_path):
    """An empty sweep (HI < LO) names the rule, not "not numbers" (InvalidParameter is a
    ValueError too: it was caught as a parse failure before)."""
    p = run_cli(["experiment", "nash", "--sweep", "1:0.5:0.1", "--out", str(tmp_path / "o")])
    assert p.returncode == 2 and "lo <= hi" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and not (tmp_path / "o").exists()


def test_cli_nash(tmp_path):
    out = tmp_path / "n"
    p = run_cli(["experiment", "nash", "--alpha-e", "0.36", "2.12", "3.52",
                        "--sweep", "0:0.2:0.1", "--out", str(out)])
    assert p.returncode == 0, p.stderr
    res = json.loads((out / "nash.json").read_text())
    assert [r["alpha_e"] for r in res["runs"]] == [0.36, 2.12, 3.52]
    for r in res["runs"]:
        assert r["outcome"] in ("capture", "cycle", "escape") and r["t_end_s"] > 0
    data = np.load(out / "nash.npz")
    for k in ("distance", "effective_distance", "speed_p", "speed_e", "u", "d", "P_TP", "P_TN"):
        assert data[f"run0_{k}"].size == data["run0_t"].size
    assert (out / "fig3_2.png").stat().st_size > 10000
    reg = json.loads((out / "regimes.json").read_text())
    assert len(reg["samples"]) == 3 and (out / "regimes.png").exists()


def test_single_euler_step_the_throttle_cannot_move_the_next_distance():
    """README's claim: with one forward-Euler step per game step the next position uses the
    current speed, so the distance-driven terms (capture, P_TP) do not depend on either throttle's
    effect on the distance -- only the pursuer's P_FP term does, and it favours coasting."""
    yp, ye = np.array([0, 0, 1.0, 0]), np.array([0, 9.0, 0.6, 0])
    dist_terms = AcousticParams(alpha_e=2.12, substeps=1, W=(10.0, 0.0, 1.0, 0.0))
    J = value_matrix(yp, ye, dist_terms)
    assert J[0] == pytest.approx(J[1], abs=1e-12)          # the pursuer's throttle: no effect
    tn = AcousticParams(alpha_e=2.12, substeps=1, W=(0.0, 0.0, 0.0, 1.0))
    J = value_matrix(yp, ye, tn)
    assert np.all(J[1] < J[0])


def test_readings_of_n_x3_and_where_eq_3_27_is_read():
    p = AcousticParams(alpha_e=2.12, fp_speed="none")
    assert p_false_positive(1.2, p) == pytest.approx(0.1)                  # C_FP only
    q = AcousticParams(alpha_e=2.12, fp_speed="node")
    assert p_false_positive(q.speed_step(q.pursuer), q) == pytest.approx(1.0)   # 0.1 + 0.9 * 1
    r = AcousticParams(alpha_e=2.12, fp_speed="speed")
    assert p_false_positive(0.5, r) == pytest.approx(0.55)
    yp, ye = np.array([0, 0, 0.8, 0]), np.array([0, 9.0, 0.6, 0])
    # term 4 on the current speed: the same in every cell, so it cannot steer anyone
    J = value_matrix(yp, ye, AcousticParams(alpha_e=2.12, W=(0, 0, 0, 1.0), tn_at="now"))
    assert np.ptp(J) == pytest.approx(0.0, abs=1e-12)
    # term 3 on the current state with the evader's control: independent of the pursuer's u
    J = value_matrix(yp, ye, AcousticParams(alpha_e=2.12, W=(0, 0, 1.0, 0), tp_at="now"))
    assert J[0] == pytest.approx(J[1], abs=1e-12) and J[0, 1] > J[0, 0]   # throttle is loud


def test_tie_break_and_lattice_state():
    # far from both sets, terms 3-4 on the current state: the one-step game is flat for the
    # pursuer, and the tie-break alone decides whether it drives
    kw = dict(alpha_e=0.36, tp_at="now", tn_at="now", fp_speed="none")
    yp, ye = np.array([0, 0, 0.35, 0]), np.array([0, 12.0, 0.35, 0])
    pc, *_ = nash_step(yp, ye, AcousticParams(tie="coast", **kw))
    pt, *_ = nash_step(yp, ye, AcousticParams(tie="throttle", **kw))
    assert pc.tolist() == [1.0, 0.0] and pt.tolist() == [0.0, 1.0]
    run = play(AcousticParams(state="lattice", t_max=3.0, settle=1e9, **kw),
               np.random.default_rng(0))
    h = AcousticParams(**kw).speed_step(AcousticParams(**kw).pursuer)
    v = run.series["speed_p"][1:]
    assert np.allclose(np.round(v / h) * h, v)          # on speed nodes after each step


@pytest.mark.parametrize("fp", ["v_top", "speed"])
def test_with_its_next_speed_in_p_fp_the_pursuer_coasts_at_the_start(fp):
    """Where the pursuer's next speed raises P_FP below saturation, its one-step best reply at
    the start (d = 20) is to coast for every alpha_e: the throttle's P_TP gain (~1e-3) is far
    below its P_TN loss (0.36 for v_top) and R_SENSE's shrinking. (N on the node index
    saturates P_FP at 1 from the first node on, so the throttle costs nothing there.)"""
    for a in (0.36, 2.12, 3.52):
        p = AcousticParams(alpha_e=a, fp_speed=fp)
        pstar, *_ = nash_step(*initial_states(p), p)
        assert pstar.tolist() == [1.0, 0.0]
    p = AcousticParams(alpha_e=0.36, fp_speed="node")
    assert p_false_positive(initial_states(p)[0][2], p) == 1.0


# ---------------------------------------------------------------- session 6: what the seed needs


def test_throttle_gain_is_the_value_matrix_difference_term_by_term():
    p = AcousticParams(alpha_e=2.12)
    yp, ye = np.array([0, 0, 0.9, 0]), np.array([0, 7.5, 0.6, 0])
    T = cost_terms(yp, ye, p)
    assert T.shape == (2, 2, 4) and np.all((T >= 0) & (T <= 1 + 1e-12))
    J = value_matrix(yp, ye, p)
    G = throttle_gain(yp, ye, p)
    assert np.asarray(p.W) @ G == pytest.approx(J[1] - J[0], abs=1e-12)


def test_before_its_first_throttle_the_pursuer_cannot_close_in():
    """coast_requirement's premise (Eq. 3.3): with u = 0 the distance never drops below d0,
    whatever the evader does -- so capture needs a first throttle at d >= d0."""
    p = AcousticParams(alpha_e=0.36)
    rng = np.random.default_rng(5)
    for _ in range(20):
        yp, ye = initial_states(p)
        for _ in range(40):
            yp = evolve(yp, 0.0, 0.0, p.pursuer, p.dt, p.substeps)
            ye = evolve(ye, float(rng.integers(0, 2)), 0.0, p.evader, p.dt, p.substeps)
            assert ye[1] - yp[1] >= p.d0 - 1e-12 and ye[2] >= yp[2] - 1e-15


@pytest.mark.parametrize("a", [0.36, 2.12, 3.52])
def test_close_in_needs_w3_two_hundred_times_the_text(a):
    """With the pursuer's next speed in P_FP and R_SENSE (the defaults), its throttle at d >= 20
    gains ~1e-3 in P_TP against 0.36 in P_TN (and R_SENSE): it is strictly dominated there
    unless W3 >= ~190 (W3 = 1 in Sec. 3.4), so it never leaves the coasting path and never
    captures. The bound is the one that decides: at its state, W3 a little below it leaves
    the LP's pursuer coasting, and above the larger of the two evader columns' bounds the
    throttle dominates and is played."""
    p = AcousticParams(alpha_e=a)
    req = coast_requirement(p)
    assert req["w3_min"] > 150
    at = req["at"]
    yp, ye = np.array([0, 0, at["v_p"], 0]), np.array([0, at["d"], at["v_e"], 0])
    assert w3_to_throttle(yp, ye, p) == pytest.approx(req["w3_min"])
    G = throttle_gain(yp, ye, p)
    w3_max = max(-(10 * G[0, j] + 10 * G[1, j] + G[3, j]) / G[2, j] for j in range(2))
    for w3, throttles in ((0.99 * req["w3_min"], False), (1.01 * w3_max, True)):
        q = AcousticParams(alpha_e=a, W=(10.0, 10.0, w3, 1.0), tie="lp")
        pstar, *_ = nash_step(yp, ye, q)
        assert pstar.tolist() == ([0.0, 1.0] if throttles else [1.0, 0.0]), (w3, pstar)


def test_close_in_is_cheap_when_the_pursuer_speed_costs_nothing():
    """The other horn: where the pursuer's next speed does not enter its P_FP (N = 0, or terms
    4 and R_SENSE on the current state), its throttle weakly dominates coasting in every term
    -- it coasts only on a tie, never to raise P_TN as Sec. 3.4 narrates."""
    rng = np.random.default_rng(2)
    for kw in (dict(fp_speed="none"), dict(tn_at="now", rs_at="now")):
        for a in (0.36, 2.12, 3.52):
            p = AcousticParams(alpha_e=a, **kw)
            assert coast_requirement(p)["w3_min"] <= 0
            for _ in range(30):
                yp = np.array([0, 0, rng.uniform(0, 1.5), 0])
                ye = np.array([0, rng.uniform(0.5, 30), rng.uniform(0, a), 0])
                assert np.all(throttle_gain(yp, ye, p) >= -1e-12), (kw, a, yp, ye)


def test_swapped_lp_roles_are_a_race_of_top_speeds():
    """The pursuer on the LP's minimising rows (Ch. 2.2's pursuer; not Sec. 3.3.3): it minimises
    P_TN and R_SENSE by full throttle, the evader maximises P_TP by full throttle too, and the
    top speeds alpha / c decide: capture at 0.36, escape at 2.12 and 3.52 (text roles: both
    coast, a fixed point)."""
    out = {}
    for a in (0.36, 2.12, 3.52):
        r = play(AcousticParams(alpha_e=a, lp_roles="swapped"), np.random.default_rng(0))
        u, d = r.series["u"][:-1], r.series["d"][:-1]
        assert np.mean(u == 1.0) > 0.9 and np.mean(d == 1.0) > 0.7, a
        out[a] = r.outcome
        assert play(AcousticParams(alpha_e=a), np.random.default_rng(0)).outcome == "cycle"
    assert out == {0.36: "capture", 2.12: "escape", 3.52: "escape"}


def test_cli_nash_swapped_roles(tmp_path):
    out = tmp_path / "s"
    p = run_cli(["experiment", "nash", "--alpha-e", "0.36", "3.52", "--choice", "lp_roles=swapped",
                 "--out", str(out)])
    assert p.returncode == 0, p.stderr
    res = json.loads((out / "nash.json").read_text())
    assert res["params"]["lp_roles"] == "swapped"
    assert [r["outcome"] for r in res["runs"]] == ["capture", "escape"]
