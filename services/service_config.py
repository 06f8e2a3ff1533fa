"""A service config (`swerve service NAME --config FILE`) checked at load, before the service
opens a session or touches a device (issue 17 item 5): its shape, the bus's mode and
endpoints, the output folder, and every parameter the launch-graph schema (common/graph)
declares for the node kind -- the same specs, defaults and ranges a graph is checked with,
so there is one place per parameter. A bad config is one line naming the file and the key."""

from __future__ import annotations

import os
from pathlib import Path

from ..common.endpoints import check_endpoint
from ..common.errors import InvalidParameter, SwerveError
from ..common.graph import LEFT_TURN, PURSUIT, GraphError, check_params

MODES = ("peer", "client", "router")
BUS_KEYS = ("mode", "connect", "listen", "multicast", "lease_ms", "declared", "tls")


class ConfigError(SwerveError, ValueError):
    pass


def _kind_specs(service: str) -> tuple[tuple, bool]:
    """(the parameter specs of this service, whether they are all it may get)."""
    for schema in (PURSUIT,):
        for kind in schema.kinds.values():
            if kind.service == service:
                return (*schema.params, *kind.params), True
    for kind in LEFT_TURN.kinds.values():
        if kind.service == service:
            # the left turn's nodes get the scenario's derived parameters too (start poses,
            # the Cricket map, ...): check what the schema declares, allow the rest
            return (*LEFT_TURN.params, *kind.params), False
    return (), False


# the driver's port (a real robot's from the graph, a simulated one's from the scenario, or
# `swerve service irobot --port`) and robot name must be non-empty strings; its other
# parameters are the graph's (common/graph)
IROBOT = ("port", "robot")


def check_config(service: str, cfg: object, path: str | Path) -> dict:
    """`cfg` (parsed JSON) if it is a valid config of `service`, else ConfigError."""
    where = str(path)
    if not isinstance(cfg, dict):
        raise ConfigError(f"config {where} is not a JSON object")
    for key in ("game", "bus", "params", "out"):
        if key not in cfg:
            raise ConfigError(f"config {where} lacks {key!r}")
    if not isinstance(cfg["game"], str) or not cfg["game"]:
        raise ConfigError(f"config {where}: game = {cfg['game']!r} is not a non-empty string")
    bus = cfg["bus"]
    if not isinstance(bus, dict):
        raise ConfigError(f"config {where}: bus = {bus!r} is not an object")
    for key in bus:
        if key not in BUS_KEYS:
            raise ConfigError(f"config {where}: unknown key bus.{key} "
                              f"(valid: {', '.join(BUS_KEYS)})")
    if bus.get("mode", "peer") not in MODES:
        raise ConfigError(f"config {where}: bus.mode = {bus.get('mode')!r} is not one of "
                          f"{', '.join(MODES)}")
    for key in ("connect", "listen"):
        value = bus.get(key, [])
        if not isinstance(value, list):
            raise ConfigError(f"config {where}: bus.{key} = {value!r} is not a list")
        for e in value:
            try:
                check_endpoint(e, f"bus.{key}")
            except InvalidParameter as exc:
                raise ConfigError(f"config {where}: {exc}") from None
    if "tls" in bus:  # {"dir", "identity"}: the node's credentials (services/certs)
        tls = bus["tls"]
        if not (isinstance(tls, dict) and set(tls) == {"dir", "identity"}
                and all(isinstance(v, str) for v in tls.values())):
            raise ConfigError(f"config {where}: bus.tls = {tls!r} is not "
                              f"{{\"dir\": FOLDER, \"identity\": NAME}}")
        for f in ("ca.pem", f"{tls['identity']}.pem", f"{tls['identity']}.key"):
            if not (Path(tls["dir"]) / f).is_file():
                raise ConfigError(f"config {where}: bus.tls.dir {tls['dir']} lacks {f}")
    out = cfg["out"]
    if not isinstance(out, str) or not Path(out).is_dir() or not os.access(out, os.W_OK):
        raise ConfigError(f"config {where}: out = {out!r} is not a writable folder")
    params = cfg["params"]
    if not isinstance(params, dict):
        raise ConfigError(f"config {where}: params = {params!r} is not an object")
    if service == "irobot":
        for key in IROBOT:
            if key in params or key == "port":
                v = params.get(key)
                if not isinstance(v, str) or not v:
                    raise ConfigError(f"config {where}: params.{key} = {v!r} is not a "
                                      f"non-empty string")
        if "model" not in params:
            raise ConfigError(f"config {where} lacks params.model")
        specs = next(k for k in LEFT_TURN.kinds.values() if k.service == "irobot").params
        names = {s.name for s in specs}
        try:
            checked = check_params(specs, {k: v for k, v in params.items() if k in names},
                                   "params.", f"config {where}")
        except GraphError as exc:
            raise ConfigError(str(exc)) from None
        params.update(checked)  # the schema's defaults, for what the config leaves out
        params.setdefault("robot", "robot0")
        return cfg
    specs, closed = _kind_specs(service)
    given = params if closed else {k: v for k, v in params.items()
                                   if k in {s.name for s in specs}}
    try:
        checked = check_params(specs, given, "params.", f"config {where}")
    except GraphError as exc:
        raise ConfigError(str(exc)) from None
    if closed:
        missing = [s.name for s in specs if s.name not in params and s.default is not None]
        if missing:
            raise ConfigError(f"config {where} lacks params.{missing[0]}")
        if "ve" in checked and "vp" in checked and not checked["ve"] < checked["vp"]:
            raise ConfigError(f"config {where}: params.ve = {checked['ve']:g} must be below "
                              f"vp = {checked['vp']:g}")
    return cfg
