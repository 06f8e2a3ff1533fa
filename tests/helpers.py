"""Small helpers the tests share (pytest puts this folder on sys.path)."""

import time


def wait_until(cond, timeout: float = 2.0, period: float = 0.01) -> bool:
    """Poll cond() until it is true or `timeout` s have passed; bounded in time."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(period)
    return False


JUMP_S = 1.0  # V* varying by more than this within 0.2 m of x0: a barrier start, left out


def minimax_errors(game, controls, n: int, starts, t_max: float = 60.0, refined: bool = False,
                   reference=None) -> tuple[list, list]:
    """Case (i) of Sec. 6.5.2 against V*: both players minimax on V* of grid n (feedback.
    pursuer_optimal_u vs evader_heading), with refined=True on nested.solve_hji_refined's (the
    finer grid near the pursuer, coupled both ways). V*(x0) is that of grid n, or of
    `reference` = (Grid, V) -- a converged solution. Returns ([(capture time - V*(x0), V*(x0),
    x0)] for the smooth starts (V* does not jump by more than JUMP_S within 0.2 m: where it
    does, V*(x0) is a value from one side of the barrier), [x0 left out]). Not captured: time
    inf."""
    import numpy as np

    from swerve.common.grid import Grid
    from swerve.common.hj.nested import solve_hji_refined
    from swerve.common.hj.solvers import solve_hji
    from swerve.common.pursuit.feedback import evader_heading, pursuer_optimal_u
    from swerve.sim.pursuit_sim import play

    grid = Grid(n, 10.0)
    vf = solve_hji_refined(game, grid, controls) if refined else solve_hji(game, grid, controls)
    coarse = vf.coarse if refined else vf
    ref_grid, ref_V = (grid, coarse.V) if reference is None else reference
    rows, left_out = [], []
    for x0 in starts:
        x0 = np.asarray(x0, dtype=float)
        around = [ref_grid.interpolate(ref_V, x0 + np.array(d)) for d in
                  ((0.2, 0), (-0.2, 0), (0, 0.2), (0, -0.2), (0, 0))]
        if max(around) - min(around) > JUMP_S:
            left_out.append(tuple(float(c) for c in x0))
            continue
        tr = play(game, x0, lambda x: pursuer_optimal_u(x, vf, game, controls),
                  lambda x: evader_heading(x, vf, game, controls), t_max=t_max)
        v = ref_grid.interpolate(ref_V, x0)
        rows.append(((tr.capture_time if tr.captured else float("inf")) - v, v,
                     tuple(float(c) for c in x0)))
    return rows, left_out


def run_cli(args, cwd=None):
    """`swerve ARGS` as an in-process call of services.cli.main (parsing and one-process
    work: no interpreter start, ~1 s less per call than a subprocess); the result looks like
    subprocess.run's (returncode, stdout, stderr). The real entry point in a process of its
    own is tested by tests/test_bad_input.py (forked) and the e2e tests."""
    import contextlib
    import io
    import os
    import subprocess

    from swerve.services.cli import main

    out, err = io.StringIO(), io.StringIO()
    here = os.getcwd()
    try:
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = main([str(a) for a in args])
    finally:
        os.chdir(here)
    return subprocess.CompletedProcess(list(args), rc, out.getvalue(), err.getvalue())


def in_a_thread(fn):
    """fn() on a thread of its own (its scheduling policy dies with it, not the caller's)."""
    import threading
    out = []
    t = threading.Thread(target=lambda: out.append(fn()))
    t.start()
    t.join(10)
    return out[0]


def rt_allowed() -> bool:
    """Whether this process may put a thread on SCHED_RR (root with CAP_SYS_NICE, as CI)."""
    import os

    def probe():
        try:
            os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(1))
            return True
        except PermissionError:
            return False
    return in_a_thread(probe)
