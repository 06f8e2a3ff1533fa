"""Read a launch graph (deploy/*.toml) and check it against the schema of common/graph; the
graphs shipped in deploy/; the rewrite `swerve run` makes (free ports, a fresh game id, every
node on this machine)."""

from __future__ import annotations

import os
import tomllib
from dataclasses import replace
from pathlib import Path

from ..common.graph import Graph, GraphError, Machine, validate

DEPLOY = Path(__file__).resolve().parents[1] / "deploy"
SHIPPED = {"pursuit": DEPLOY / "one-machine.toml", "left-turn": DEPLOY / "left-turn.toml"}


def shipped_names() -> list[str]:
    """The names of the graphs in deploy/ (`swerve launch two-computer`)."""
    return sorted(p.stem for p in DEPLOY.glob("*.toml"))


def find_graph(text: str | Path) -> Path:
    """A launch graph by path, or by the name of a shipped one (`two-computer` or
    `two-computer.toml`: deploy/two-computer.toml, found from any folder); GraphError
    otherwise, naming the shipped ones."""
    path = Path(text)
    if path.is_file():
        return path
    name = path.name if path.name.endswith(".toml") else f"{path.name}.toml"
    shipped = DEPLOY / name
    if str(path.parent) in (".", "deploy") and shipped.is_file():
        return shipped
    raise GraphError(f"no such launch graph: {text} (a file, or one of the shipped: "
                     f"{', '.join(shipped_names())})")


def load_graph(path: str | Path, overrides: dict | None = None,
               node_overrides: dict | None = None) -> Graph:
    """The checked graph of a TOML file, or GraphError (one line naming the file and the key);
    overrides as common.graph.validate."""
    try:
        text = Path(path).read_bytes().decode("utf-8")
        raw = tomllib.loads(text)
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise GraphError(f"cannot read launch graph {path}: {exc}") from None
    g = validate(raw, str(path), overrides, node_overrides)
    return replace(g, machines={name: _user_zenoh(m, Path(path), name)
                                for name, m in g.machines.items()})


def _user_zenoh(m: Machine, graph: Path, name: str) -> Machine:
    """A machine's `zenoh_config`, resolved from the graph's folder and read by Zenoh now (a
    missing or bad file is one line at load, not a router that fails later)."""
    if m.zenoh_config is None:
        return m
    from .bus import ZenohConfigError, user_config
    f = (graph.parent / Path(m.zenoh_config).expanduser()).resolve()
    try:
        user_config(f)
    except ZenohConfigError as exc:
        raise GraphError(f"{graph}: machines.{name}.zenoh_config: {exc}") from None
    return replace(m, zenoh_config=str(f))


def on_this_machine(g: Graph, port: int, game_id: str | None = None,
                    proto: str = "tcp") -> Graph:
    """The graph as `swerve run` plays it: one machine (the start machine, listening on
    loopback:`port`, `proto` tls for a secure run) runs every node, under a fresh game id so
    concurrent runs never meet; the machine keeps its `zenoh_config` and `rt_priority`."""
    here = g.start_on
    return replace(g, game=game_id or f"{g.game}{os.getpid()}",
                   machines={here: replace(g.machines[here],
                                           listen=(f"{proto}/127.0.0.1:{port}",), connect=())},
                   nodes=tuple(replace(n, machine=here) for n in g.nodes))
