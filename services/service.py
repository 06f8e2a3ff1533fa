"""`swerve service NAME --config FILE`: run one service process."""

from __future__ import annotations

import argparse
import importlib
import sys

from ..common.errors import SwerveError
from .runtime import load_config, setup_logging, stop_flag

SERVICES = {"plant": "plant", "pursuer": "pursuer", "control-update": "control_update",
            "evader": "evader", "irobot": "irobot"}


def run_service(name: str, config: str) -> int:
    if name not in SERVICES:
        raise SwerveError(f"unknown service {name!r}; one of {', '.join(SERVICES)}")
    cfg = load_config(config)
    setup_logging(cfg["out"], name)
    stop = stop_flag()
    mod = importlib.import_module(f"swerve.services.{SERVICES[name]}")
    return mod.run(cfg, stop)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="swerve service")
    ap.add_argument("name")
    ap.add_argument("--config", required=True)
    a = ap.parse_args(argv)
    try:
        return run_service(a.name, a.config)
    except SwerveError as exc:
        print(f"swerve: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
