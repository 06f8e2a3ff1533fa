"""Ch. 4: the adaptive fuzzy switched-objective pursuer (Eq. 4.4-4.11, 4.19-4.20, Def. 2)."""

import json
import math

import numpy as np
import pytest

from swerve.common.errors import InvalidParameter
from swerve.common.games import fuzzy as F
from swerve.common.grid import Grid
from swerve.sim.games import fuzzy as S

from helpers import run_cli  # in-process main(): parsing and one-process work


@pytest.fixture(scope="module")
def coarse_vf():
    return S.value_function(grid=Grid(61, 3.0))


def test_angle_memberships_partition_the_circle():
    rng = np.random.default_rng(0)
    for phi in rng.uniform(0, 2 * math.pi, 50):
        mu = F.angle_memberships(phi, 16)
        assert mu.sum() == pytest.approx(1.0) and (mu > 0).sum() <= 2
    mu = F.angle_memberships(2 * math.pi / 16 * 3, 16)
    assert mu[3] == pytest.approx(1.0)
    # both wraps: just below 2 pi and just above 0 fire the first and the last set alike
    assert F.angle_memberships(2 * math.pi - 0.1, 16) == pytest.approx(
        F.angle_memberships(0.1, 16)[[0, *range(15, 0, -1)]])


def test_rate_memberships_eq_4_20():
    p = F.FuzzyParams()
    b = np.linspace(-5, 5, 10)
    assert F.rate_memberships(b[4], p)[4] == pytest.approx(1.0)
    x = b[4] + 0.3
    assert F.rate_memberships(x, p)[4] == pytest.approx(1 - 10 * 0.3 / (2 * math.pi))
    for r in np.linspace(-9, 9, 181):           # clipped: some rule always fires
        assert F.rate_memberships(r, p).max() > 0
    w = F.rule_weights(1.0, 0.3, p)
    assert w.shape == (160,) and w.sum() == pytest.approx(1.0)


def test_reinforcement_rewards_motion_and_penalises_stagnation():
    assert F.reinforcement(math.pi / 2, 0.0) == pytest.approx(0.0)     # stagnation (Def. 2)
    assert F.reinforcement(math.pi / 2, 2.0) == pytest.approx(1.0)
    assert F.reinforcement(math.pi / 2, -0.5) == pytest.approx(0.5)
    assert F.reinforcement(0.0, 0.0) == pytest.approx(1.0)             # straight at it
    assert F.reinforcement(0.0, 1.0) == pytest.approx(0.25)
    assert F.reinforcement(math.pi / 8, 1.0) == pytest.approx(0.5 * 0.25 + 0.5 * 1.0)
    for phi in np.linspace(0, 2 * math.pi, 37):
        for r in np.linspace(-3, 3, 13):
            assert 0.0 <= F.reinforcement(phi, r) <= 1.0
    assert F.stagnant(math.pi / 2, 0.0) and not F.stagnant(0.0, 0.0)


def test_adaptation_laws_eq_4_6_and_4_9():
    p = F.FuzzyParams(alpha=0.5, beta=0.1, sigma=0.2)
    w = np.zeros(160)
    w[7], w[8] = 0.25, 0.75
    chi, zeta = F.adapt(np.zeros(160), np.ones(160), w, s=0.1, s_explore=0.3, delta=0.4, p=p)
    assert chi[7] == pytest.approx(0.1 * 0.4 * (0.2 / 0.2) * 0.25)
    assert chi[8] == pytest.approx(0.1 * 0.4 * 1.0 * 0.75)
    assert zeta[8] == pytest.approx(1 + 0.5 * 0.4 * 0.75) and zeta[0] == 1.0
    assert np.count_nonzero(chi) == 2
    assert F.temporal_difference(1.0, 2.0, 0.5, F.FuzzyParams(discount=0.9)) == \
        pytest.approx(1.0 + 1.8 - 0.5)


def test_stagnation_with_rewarded_exploration_raises_the_strategy():
    """Thm. 8's lower-bound step: in a stagnant cell (r = 0, critic 0) an exploration towards
    s~ > s that brings motion (r > 0) gives Delta > 0 and raises s there; one towards s~ < s
    that leaves the state stagnant gives Delta = 0 and changes nothing."""
    p = F.FuzzyParams()
    chi, zeta = np.zeros(p.rules), np.zeros(p.rules)
    w = F.rule_weights(math.pi / 2, 0.0, p)
    s0 = F.ts_output(w, chi)
    d_up = F.temporal_difference(F.reinforcement(math.pi / 2 + 0.1, 1.0), 0.0, 0.0, p)
    chi1, _ = F.adapt(chi, zeta, w, s0, s0 + 0.1, d_up, p)
    assert d_up > 0 and F.ts_output(w, chi1) > s0
    d_down = F.temporal_difference(F.reinforcement(math.pi / 2, 0.0), 0.0, 0.0, p)
    chi2, _ = F.adapt(chi, zeta, w, s0, s0 - 0.1, d_down, p)
    assert d_down == 0 and np.all(chi2 == 0)


def test_objective_compiler_and_bearing():
    assert F.compile_objectives(-0.3, 1.0, -1.0) == 1.0
    assert F.compile_objectives(1.7, 1.0, -1.0) == -1.0
    assert F.compile_objectives(0.25, 1.0, -1.0) == pytest.approx(0.5)
    assert F.bearing((1.0, 0.0)) == pytest.approx(math.pi / 2)
    assert F.bearing((-1.0, 0.0)) == pytest.approx(3 * math.pi / 2)
    assert F.bearing((0.0, 2.0)) == 0.0
    assert F.bearing_rate(0.05, 2 * math.pi - 0.05, 0.1) == pytest.approx(1.0)


def test_games_are_reproducible_and_learning_off_keeps_consequents(coarse_vf):
    a = S.play(coarse_vf, False, np.random.default_rng(1), t_max=2.0)
    b = S.play(coarse_vf, False, np.random.default_rng(1), t_max=2.0)
    assert np.array_equal(a.series["u"], b.series["u"])
    assert np.all(a.series["chi"] == 0) and np.all(a.series["s"] == 0)
    c = S.play(coarse_vf, True, np.random.default_rng(1), t_max=2.0)
    assert np.any(c.series["chi"] != 0)
    # the pursuer starts with the evader at its right turn centre: min-distance turns right
    assert a.series["phi"][0] == pytest.approx(math.pi / 2)
    assert a.series["u"][0] == pytest.approx(1.0, abs=2 * 0.1 * 3)


def test_capture_is_detected(coarse_vf):
    g = S.play(coarse_vf, False, np.random.default_rng(0), t_max=5.0, evader0=(0.0, 0.25))
    assert g.captured and 0 < g.capture_time < 0.5
    P, E = g.series["pursuer"], g.series["evader"]
    assert np.hypot(*(E[-1] - P[-1, :2])) < 0.25


def test_scripted_evader_and_bad_input(coarse_vf):
    g = S.play(None, False, np.random.default_rng(0), t_max=3.0, evader="turn-centre")
    d = np.hypot(*(g.series["evader"] - g.series["pursuer"][:, :2]).T)
    assert np.all(np.abs(d - 1.0) < 0.1)          # it keeps to the turn centre
    with pytest.raises(InvalidParameter):
        S.play(None, False, np.random.default_rng(0), evader="v-star")
    with pytest.raises(InvalidParameter):
        S.run(0, 0, coarse_vf)
    with pytest.raises(InvalidParameter):
        F.FuzzyParams(sigma=0)


@pytest.mark.parametrize("args", [["--games", "0"], ["--games", "-3"], ["--sigma", "0"],
                                  ["--games", "x"], ["--evader", "smart"], ["--grid", "200"],
                                  ["--grid", "21"], ["--grid", "nest"], ["--games", "1001"]])
def test_cli_fuzzy_bad_input(args, tmp_path):
    p = run_cli(["experiment", "fuzzy", *args, "--out", str(tmp_path / "o")])
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_cli_fuzzy(tmp_path):
    out = tmp_path / "f"
    p = run_cli(["experiment", "fuzzy", "--games", "1", "--t-max", "1",
                        "--evader", "turn-centre", "--out", str(out)])
    assert p.returncode == 0, p.stderr
    res = json.loads((out / "fuzzy.json").read_text())
    for k in ("without_learning", "with_learning"):
        assert set(res[k]) >= {"games", "captured", "median_capture_s"}
        assert res[k]["games"] == 1
    assert (out / "fig4_3.png").exists() and (out / "fig4_4.png").exists()


def _channel_v_star(dx: float, interp) -> tuple:
    """The direct-capture channel ahead of the disc alone: the HJI of the experiment (its lam,
    horizon, controls, the exact disc) on the box [-0.2, 0.2] x [-0.2, 1.3] at spacing dx, its
    outer three rings held at V = 15 s (leaving the box = the long way round, ~10-15 s)."""
    import math as m

    from swerve.common.grid import BoxGrid
    from swerve.common.hj import solvers as H
    from swerve.common.hj.settings import Edge, Kind, Mode, SolverSettings
    g = BoxGrid(int(round(0.4 / dx)) + 1, int(round(1.5 / dx)) + 1, -0.2, -0.2, dx)
    X1, X2 = g.mesh()
    kind = np.where(X1 ** 2 + X2 ** 2 <= S.GAME.l ** 2 + 1e-12, Kind.TARGET, Kind.FREE)
    ring = np.zeros(kind.shape, dtype=bool)
    ring[:3] = ring[-3:] = True
    ring[:, :3] = ring[:, -3:] = True
    kind = np.where(ring, Kind.FIXED, kind).astype(np.int8)
    st = SolverSettings(Mode.HJI, Edge.FARFIELD, H.default_horizon(S.GAME, S.VSTAR_LEVELS[0]),
                        H.LAM_SCALE, S.VSTAR_REACH, 1.0, interp=interp)
    vf = H.solve(H._chauffeur(S.GAME, S.CONTROLS), g, kind, st,
                 discs=((0.0, 0.0, S.GAME.l, Kind.TARGET),),
                 fixed=np.where(ring, m.exp(-st.lam * 15.0), 0.0))
    return g, vf


@pytest.mark.slow
def test_v_star_of_the_experiment_resolves_the_capture_channel():
    """Sec. 4.4's l = 0.15 lies just above Isaacs' threshold (0.128 at g = 0.5): the channel of
    direct capture ahead of the disc is 0.044 wide at its neck, x2 = r ve / vp = 0.5 (the
    barriers from the disc's ends of the usable part). The experiment's operator (the ENO foot
    interpolation, sim/games/fuzzy.VSTAR_INTERP) keeps it open at dx 0.003125: on the axis V*
    is the universal line (x2 - l) / (vp - ve) to 0.01 s (measured: within 0.002 s at 0.3 ..
    1). The bilinear on the same box smears it shut (measured 0.48 s at 0.4, 1.57 s at 1: the
    long way round leaks in). ~25 s CPU, where the experiment's whole nested V* (README, Ch. 4;
    its finest level dx 0.00625, V*(0, 1) 1.24 s) took 371 s in this test before."""
    from swerve.common.hj.settings import Interp
    assert S.VSTAR_INTERP == Interp.ENO
    for interp, ok in ((S.VSTAR_INTERP, True), (Interp.BILINEAR, False)):
        g, vf = _channel_v_star(0.003125, interp)
        err = [abs(g.interpolate(vf.V, np.array([0.0, x2])) - (x2 - S.GAME.l)
                   / (S.GAME.vp - S.GAME.ve)) for x2 in (0.3, 0.4, 0.6, 1.0)]
        assert (max(err) < 0.01) is ok, (interp, err)
