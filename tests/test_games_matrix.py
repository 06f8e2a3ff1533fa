"""Sec. 2.2: pure security levels (Theorem 1/2) and the mixed saddle point by LP (Theorem 5)."""

import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import linprog

from swerve.common.errors import InvalidParameter
from swerve.common.games.matrix import BACKENDS, saddle, security_levels
from swerve.common.games.static_pursuit import example_matrix

from helpers import run_cli  # in-process main(): parsing and one-process work


def assert_saddle(B, s, tol=1e-9):
    """y*'Bz <= V <= y'Bz* for every pure z (columns) and pure y (rows): neither player gains
    by deviating (rows minimise, columns maximise)."""
    B = np.asarray(B, float)
    assert s.y.min() >= 0 and s.z.min() >= 0
    assert s.y.sum() == pytest.approx(1) and s.z.sum() == pytest.approx(1)
    assert np.all(s.y @ B <= s.value + tol)       # the maximiser's pure replies to y*
    assert np.all(B @ s.z >= s.value - tol)       # the minimiser's pure replies to z*
    assert s.y @ B @ s.z == pytest.approx(s.value, abs=tol)


@pytest.mark.parametrize("backend", BACKENDS)
def test_matching_pennies(backend):
    B = [[1.0, -1.0], [-1.0, 1.0]]
    s = saddle(B, backend)
    assert s.value == pytest.approx(0, abs=1e-12)
    assert s.y == pytest.approx([0.5, 0.5]) and s.z == pytest.approx([0.5, 0.5])
    assert (s.security.upper, s.security.lower) == (1.0, -1.0)
    assert_saddle(B, s)


@pytest.mark.parametrize("backend", BACKENDS)
def test_rock_paper_scissors(backend):
    B = np.array([[0, 1, -1], [-1, 0, 1], [1, -1, 0]], float)
    s = saddle(B, backend)
    assert s.value == pytest.approx(0, abs=1e-12)
    assert s.y == pytest.approx(np.full(3, 1 / 3)) and s.z == pytest.approx(np.full(3, 1 / 3))
    assert_saddle(B, s)


@pytest.mark.parametrize("backend", BACKENDS)
def test_pure_saddle(backend):
    # row 1 is the minimiser's security strategy (max 3), column 0 the maximiser's (min 3)
    B = [[4, 5, 6], [3, 2, 3], [5, 0, 7]]
    sec = security_levels(B)
    assert sec.upper == 3 and sec.lower == 3 and sec.pure_saddle
    assert sec.rows == (1,) and sec.cols == (0, 2)
    s = saddle(B, backend)
    assert s.value == pytest.approx(3) and s.by_lp
    assert_saddle(B, s)
    p = saddle(B, backend, pure_first=True)
    assert not p.by_lp and p.value == 3 and p.y.tolist() == [0, 1, 0]
    assert_saddle(B, p)


@pytest.mark.parametrize("seed", range(20))
def test_random_games_satisfy_saddle_inequalities(seed):
    rng = np.random.default_rng(seed)
    m, n = rng.integers(1, 7, size=2)
    B = rng.normal(scale=rng.uniform(0.1, 100), size=(m, n)) + rng.normal(scale=10)
    sols = [saddle(B, b) for b in BACKENDS]
    for s in sols:
        sec = s.security
        assert sec.lower <= s.value + 1e-9 and s.value <= sec.upper + 1e-9   # Eq. 2.3
        assert_saddle(B, s, tol=1e-7 * max(1, np.abs(B).max()))
    assert sols[0].value == pytest.approx(sols[1].value, rel=1e-9, abs=1e-9)


def test_dual_lp_of_theorem_5_explicitly():
    """Eq. 2.10 with A z >= 1 (the LP dual of Eq. 2.9) solved on its own gives V_d = V_p and
    the same z*; as printed (A z <= 1, min) its optimum is the trivial z = 0."""
    rng = np.random.default_rng(7)
    B = rng.normal(size=(4, 5))
    c = 1 - B.min()
    A = B + c
    dual = linprog(np.ones(5), A_ub=-A, b_ub=-np.ones(4), bounds=(0, None), method="highs")
    s = saddle(B)
    assert 1 / dual.fun - c == pytest.approx(s.value, abs=1e-9)
    printed = linprog(np.ones(5), A_ub=A, b_ub=np.ones(4), bounds=(0, None), method="highs")
    assert printed.fun == pytest.approx(0) and np.allclose(printed.x, 0)
    assert_saddle(B, saddle(B))


def test_fig_2_2_behind_pure_saddle_value_4():
    A = example_matrix("behind")
    sec = security_levels(A)
    assert sec.upper == pytest.approx(4) and sec.lower == pytest.approx(4)   # Eq. 2.2
    assert sec.rows == (1,) and sec.cols == (1,)                             # both straight
    s = saddle(A)
    assert s.value == pytest.approx(4) and s.y == pytest.approx([0, 1, 0])


def test_fig_2_3_ahead_mixed_printed_values():
    A = example_matrix("ahead")
    sec = security_levels(A)
    assert sec.upper == pytest.approx(6.0886, abs=5e-5) and sec.rows == (0, 2)
    assert sec.lower == pytest.approx(5.7507, abs=5e-5) and sec.cols == (0, 2)
    s = saddle(A)
    assert s.value == pytest.approx(5.92, abs=5e-3)
    assert s.y == pytest.approx([0.5, 0, 0.5], abs=1e-9)
    assert s.z == pytest.approx([0.5, 0, 0.5], abs=1e-9)
    assert_saddle(A, s)


@pytest.mark.parametrize("B", [[], [[1.0, np.nan]], [1.0, 2.0]])
def test_bad_matrices_raise(B):
    with pytest.raises(InvalidParameter):
        saddle(B)


def test_cli_static_game(tmp_path):
    out = tmp_path / "sg"
    p = run_cli(["experiment", "static-game", "--out", str(out)])
    assert p.returncode == 0, p.stderr
    res = json.loads((out / "static.json").read_text())
    assert set(res) == {"behind", "ahead"}
    for ex in res.values():
        assert set(ex) >= {"matrix", "upper", "lower", "value", "y", "z"}
    assert res["behind"]["value"] == pytest.approx(4)
    assert res["ahead"]["upper"] == pytest.approx(6.0886, abs=5e-5)
    # a non-empty --out: one line, exit 2
    p = run_cli(["experiment", "static-game", "--out", str(out)])
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1


def test_highs_backend_is_quiet_and_public():
    """The default backend is highspy's public `Highs` (no private `_core` names) and prints no
    banner: a command's stdout carries only its own result line."""
    import inspect

    from swerve.common.games import matrix

    assert "_core" not in inspect.getsource(matrix)
    code = ("from swerve.common.games.matrix import saddle; "
            "s = saddle([[0.0, 1.0], [1.0, 0.0]], 'highs'); print(round(s.value, 6))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert p.stdout == "0.5\n"
