"""Run many `swerve` command lines fast, each in a real process of its own.

`python tests/cli_forkserver.py` imports the CLI once, then reads one JSON request per line on
stdin -- {"argv": [...], "cwd": DIR, "timeout": S} -- and for each forks a child that calls
`swerve.services.cli.main(argv)` in its own session and folder with stdout/stderr going to
DIR/.stdout and DIR/.stderr, exactly as the `swerve` entry point would (its return value is
the exit code). It answers one JSON line: {"rc", "elapsed_s", "timed_out", "left_running"}.
A child still running at its timeout is killed with everything it started (its process group, and any
process whose working folder is DIR: supervised services run in sessions of their own).

A fork costs milliseconds where a fresh interpreter costs a second of imports, which keeps a
table of ~200 bad command lines fast. The server itself holds no threads and no Zenoh session,
so forking it is safe.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time


def _kill_tree(pid: int, cwd: str) -> int:
    """SIGKILL the child's process group, then every process working in `cwd` (bounded);
    returns how many such processes were found."""
    try:
        os.killpg(pid, signal.SIGKILL)
    except OSError:
        pass
    real = os.path.realpath(cwd)
    count = 0
    for _ in range(3):
        found = False
        for entry in os.listdir("/proc"):
            if not entry.isdigit() or int(entry) == os.getpid():
                continue
            try:
                where = os.readlink(f"/proc/{entry}/cwd")
            except OSError:
                continue
            if where == real or where.startswith(real + "/"):
                found = True
                count += 1
                try:
                    os.kill(int(entry), signal.SIGKILL)
                except OSError:
                    pass
        if not found:
            break
        time.sleep(0.2)
    return count


def _child(argv: list, cwd: str) -> None:
    os.setsid()
    os.chdir(cwd)
    out = os.open(".stdout", os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    err = os.open(".stderr", os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(out, 1)
    os.dup2(err, 2)
    devnull = os.open(os.devnull, os.O_RDONLY)
    os.dup2(devnull, 0)
    rc = 1
    try:
        from swerve.services.cli import main
        rc = main(argv)
        rc = 0 if rc is None else int(rc)
    except SystemExit as exc:  # argparse's --help, or sys.exit inside a command
        rc = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except BaseException:  # what the user would see: a traceback and exit 1
        import traceback
        traceback.print_exc()
        rc = 1
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        except Exception:
            pass
        os._exit(rc & 0xFF)


def serve() -> None:
    import swerve.services.cli  # noqa: F401  (the fork's head start)
    # the CLI's start no longer loads numba and numpy (tests/test_usage.py); most cases here
    # (solve, run, plot, service, experiment) do: loaded once here, not in every child
    import swerve.common.pursuit.game  # noqa: F401

    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        req = json.loads(line)
        t0 = time.monotonic()
        pid = os.fork()
        if pid == 0:
            _child(req["argv"], req["cwd"])
        deadline = t0 + float(req.get("timeout", 5.0))
        rc, timed_out = None, False
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                rc = os.waitstatus_to_exitcode(status)
                break
            if time.monotonic() > deadline:
                timed_out = True
                _kill_tree(pid, req["cwd"])
                _, status = os.waitpid(pid, 0)
                rc = os.waitstatus_to_exitcode(status)
                break
            time.sleep(0.005)
        elapsed = time.monotonic() - t0
        # anything a finished command left running is a bug too
        left = _kill_tree(pid, req["cwd"])
        print(json.dumps({"rc": rc, "elapsed_s": elapsed, "timed_out": timed_out,
                          "left_running": left}), flush=True)


if __name__ == "__main__":
    serve()
