"""A launch's Zenoh profile (issue 14 items 3-4): `--secure DIR` -> each router with mutual TLS
(client authentication against DIR/ca.pem) and the access-control list common/access derives
from the graph; each node's session with its own credentials (its common name is what the list
matches); a machine's `zenoh_config` JSON5 file under its router's config. Checked before
anything starts: a missing credential, a `tls/` endpoint without `--secure` or a plain one with
it is one line (exit 2). The bus tools (`swerve record/topics/echo/foxglove --secure DIR`, and
`--record`/`--foxglove` beside a secure launch) join as the `monitor` identity: read-only by the
list, but for their own liveliness tokens (common/access.MONITOR_TOKENS)."""

from __future__ import annotations

from pathlib import Path

from ..common.access import MONITOR, access_control, identities
from ..common.errors import SwerveError
from ..common.graph import Graph


class SecureError(SwerveError, ValueError):
    pass


def _protos(g: Graph, machine: str) -> list[tuple[str, str]]:
    m = g.machines[machine]
    return [(f"machines.{machine}.{key}", e) for key in ("listen", "connect")
            for e in getattr(m, key)]


def check_profile(g: Graph, machine: str, secure: str | Path | None,
                  nodes: list | None = None, also: tuple = ()) -> Path | None:
    """The credentials folder (absolute) if `secure`, after checking it holds the CA, this
    machine's, each of `nodes`' (default: the machine's) and the `also` identities'
    credentials (the monitor, for --record/--foxglove), and that every endpoint of the machine
    is `tls/`; without `secure`, that none is. SecureError otherwise."""
    if secure is None:
        for where, e in _protos(g, machine):
            if e.startswith("tls/"):
                raise SecureError(f"{g.source}: {where} = {e!r} is a tls/ endpoint: give "
                                  f"--secure DIR (credentials: swerve certs DIR --graph "
                                  f"{g.source})")
        return None
    d = Path(secure).resolve()
    if not d.is_dir():
        raise SecureError(f"--secure {secure}: no such folder (make it with swerve certs "
                          f"{secure} --graph {g.source})")
    for where, e in _protos(g, machine):
        if not e.startswith("tls/"):
            raise SecureError(f"{g.source}: {where} = {e!r}: a secure launch needs tls/ "
                              f"endpoints (the same host:port, tls/ instead of "
                              f"{e.split('/', 1)[0]}/)")
    names = [machine, *(n.name for n in (g.nodes_on(machine) if nodes is None else nodes)),
             *also]
    _check_files(d, names, f"--secure {secure}", f"swerve certs {secure} --graph {g.source} "
                 f"adds what is missing")
    return d


def _check_files(d: Path, names: list, where: str, fix: str) -> None:
    for f in ["ca.pem", *(f"{n}.{ext}" for n in names for ext in ("pem", "key"))]:
        if not (d / f).is_file():
            raise SecureError(f"{where}: lacks {f} ({fix})")


def check_monitor(secure: str | Path, where: str = "--secure") -> Path:
    """The credentials folder (absolute) of a bus tool joining a secure game as the monitor,
    after checking it holds the CA and the monitor's pair; SecureError otherwise."""
    d = Path(secure).resolve()
    if not d.is_dir():
        raise SecureError(f"{where} {secure}: no such folder (the game's `swerve certs` "
                          f"folder: its ca.pem and {MONITOR}.pem/.key)")
    _check_files(d, [MONITOR], f"{where} {secure}",
                 f"the monitor's credentials: swerve certs DIR --graph G writes them")
    return d


def extra_identities(folder: Path, g: Graph) -> tuple:
    """Identities in the folder the graph does not name (`swerve certs --extra`)."""
    known = set(identities(g))
    return tuple(sorted(p.stem for p in folder.glob("*.pem")
                        if p.stem != "ca" and p.stem not in known
                        and (folder / f"{p.stem}.key").is_file()))


def router_config(g: Graph, machine: str, secure: Path | None):
    """The Zenoh config of `machine`'s router: its endpoints, the machine's `zenoh_config`
    underneath, and with `secure` mutual TLS under the machine's identity plus the ACL."""
    from .bus import make_config
    m = g.machines[machine]
    tls = acl = None
    if secure is not None:
        tls = {"dir": str(secure), "identity": machine}
        acl = access_control(g, extra_identities(secure, g))
    return make_config(mode="router", listen=list(m.listen), connect=list(m.connect), tls=tls,
                       access_control=acl, user_file=m.zenoh_config)


def client_bus(connect: list[str], secure: Path | None, identity: str) -> dict:
    """A bus config (services/bus.Bus) of a client of this machine's router as `identity`."""
    cfg: dict = {"mode": "client", "connect": list(connect)}
    if secure is not None:
        cfg["tls"] = {"dir": str(secure), "identity": identity}
    return cfg


def monitor_bus(connect: list[str], secure: Path | None) -> dict:
    """The bus config of a bus tool: a client of `connect`, as the monitor when `secure`."""
    return client_bus(connect, secure, MONITOR)


def as_identity(bus_cfg: dict, identity: str) -> dict:
    """The same bus config under another identity (a node's own credentials)."""
    if "tls" not in bus_cfg:
        return dict(bus_cfg)
    return {**bus_cfg, "tls": {**bus_cfg["tls"], "identity": identity}}
