"""The security profile of a launch graph (issue 14 item 3), pure: the identities that get
credentials (services/certs writes them) and the routers' access-control list (Zenoh 1.x
`access_control`: rules, subjects by certificate common name, policies; services/security puts
it into each router's config).

Keys are `swerve/<game>/<topic>` (services/bus); a robot's driver lives under its robot's scope
(`swerve/<game>/robot/<r>/...`). What each identity may do, everything else denied:

  node N      put on its declared outputs; subscribe to (and be sent) its declared inputs; learn
              of the game's subscriptions (so its publishers send at all); its liveliness
              token (`<scope>alive/<name>`) and its final stats (`<scope>stats/<name>`).
  a machine   (its router, and the launcher's own session on it: the referee) everything under
              `swerve/<game>/**` -- routers forward what the other router's list let in --
              and the launchers' survey `swerve/*/launch/**` (graph hash, version, clock).
  monitor     subscribe to everything of the game, be sent it, query liveliness; declare its
              own liveliness tokens only (`alive/recorder`, `alive/foxglove`: the launcher waits
              for them); put nothing (no message, no stats, no other service's token).
  --extra     (identities `swerve certs --extra` added) the monitor's rights.
  operator    `swerve stop`: put the e-stop (`**/estop`), hear the game's `event` (its end),
              query liveliness (which games run).

So a node cannot publish what it does not declare -- the pursuer cannot send a partition,
the evader cannot send `u` or an `end` event, only the agents may drive their robots -- and
an unknown machine cannot connect at all (mutual TLS with the graph's CA).
"""

from __future__ import annotations

from .errors import SwerveError
from .graph import Graph, Node

MONITOR = "monitor"
OPERATOR = "operator"
# the monitor's own liveliness names under the game (services/recording, services/live_view;
# services/sidecars waits for them): all it may declare, so it cannot pose as a node
RECORDER = "recorder"
VIEWER = "foxglove"
MONITOR_TOKENS = (RECORDER, VIEWER)
BUILTIN = (MONITOR, OPERATOR)

PUB = ("put",)
SUB = ("declare_subscriber",)
LIVELINESS_IN = ("liveliness_query", "declare_liveliness_subscriber")
EVERYTHING = ("put", "delete", "declare_subscriber", "query", "reply", "declare_queryable",
              "liveliness_token", "liveliness_query", "declare_liveliness_subscriber")


class AccessError(SwerveError, ValueError):
    """A graph whose identities collide (a machine and a node of one name, ...)."""


def identities(g: Graph, extra: tuple = ()) -> list[str]:
    """Every identity of the graph's security profile, in a fixed order: the machines (their
    routers), the nodes, monitor, operator, then `extra`. AccessError when two coincide."""
    names = [*g.machines, *(n.name for n in g.nodes), *BUILTIN, *extra]
    seen: set = set()
    for n in names:
        if n in seen:
            raise AccessError(f"{g.source}: identity {n!r} named twice (machines, nodes, "
                              f"{', '.join(BUILTIN)} and --extra must all differ)")
        seen.add(n)
    return names


def scope_of(node: Node) -> tuple[str, str]:
    """(key scope, bus name) of a node's own keys: a driver is `irobot` under `robot/<r>/`."""
    if node.service == "irobot":
        return f"robot/{node.robot}/", "irobot"
    return "", node.name


def _rule(rid: str, messages: tuple, flow: str, keys: list[str]) -> dict:
    return {"id": rid, "messages": list(messages), "flows": [flow], "permission": "allow",
            "key_exprs": sorted(set(keys))}


def node_rules(root: str, node: Node) -> list[dict]:
    """The rules of one node (root = `swerve/<game>`)."""
    scope, name = scope_of(node)
    outs = [f"{root}/{t}" for t in node.outputs]
    ins = [f"{root}/{t}" for t in node.inputs]
    own = [f"{root}/{scope}alive/{name}"]
    stats = [f"{root}/{scope}stats/{name}"]
    rid = f"node-{node.name}"
    rules = [_rule(f"{rid}-put", PUB, "ingress", outs + stats),
             _rule(f"{rid}-alive", ("liveliness_token",), "ingress", own)]
    if ins:
        # the operator's e-stop is put on `swerve/<game>/**/estop` (every scope at once): a
        # node that reads its estop is sent that key, which no narrower rule includes
        recv = ins + [f"{root}/**/estop" for t in node.inputs if t.rsplit("/", 1)[-1] == "estop"]
        rules += [_rule(f"{rid}-sub", SUB, "ingress", ins),
                  _rule(f"{rid}-recv", PUB, "egress", recv)]
    # a publisher learns of its subscribers (writer-side filtering: without it nothing
    # leaves); a subscription may be wider than the key (the monitor's `swerve/<game>/**`),
    # and a rule allows only what its keys include, so the game's whole space: it tells a
    # node which keys are listened to, not what is said on them
    rules.append(_rule(f"{rid}-matching", SUB, "egress", [f"{root}/**"]))
    return rules


def access_control(g: Graph, extra: tuple = ()) -> dict:
    """The `access_control` section of every router of the graph (the same on each machine:
    a router enforces it on its own links -- its nodes, the other routers)."""
    identities(g, extra)
    root = f"swerve/{g.game}"
    rules, subjects, policies = [], [], []

    def grant(name: str, rs: list[dict]) -> None:
        rules.extend(rs)
        subjects.append({"id": f"id-{name}", "cert_common_names": [name]})
        policies.append({"id": f"policy-{name}", "rules": [r["id"] for r in rs],
                         "subjects": [f"id-{name}"]})

    for m in g.machines:
        # + the launchers' survey of every game's `launch/<machine>` queryables (services/
        # peers: a peer of another game or graph is refused by name), not only this game's
        grant(m, [_rule(f"machine-{m}-{flow}", EVERYTHING, flow, [f"{root}/**"])
                  for flow in ("ingress", "egress")]
              + [_rule(f"machine-{m}-survey-{flow}", ("query", "reply", "declare_queryable"),
                       flow, ["swerve/*/launch/**"]) for flow in ("ingress", "egress")])
    for n in g.nodes:
        grant(n.name, node_rules(root, n))
    everything = [f"{root}/**"]
    alive = [f"{root}/**/alive/*"]  # `**` also matches no chunk: swerve/<game>/alive/<name>
    grant(MONITOR, [_rule("monitor-sub", SUB + LIVELINESS_IN, "ingress", everything),
                    _rule("monitor-alive", ("liveliness_token",), "ingress",
                          [f"{root}/alive/{t}" for t in MONITOR_TOKENS]),
                    _rule("monitor-recv", ("put", "liveliness_token", "reply"), "egress",
                          everything)])
    for name in extra:  # `--extra` identities read like the monitor (a second recorder, ...)
        subjects.append({"id": f"id-{name}", "cert_common_names": [name]})
        policies[-1]["subjects"].append(f"id-{name}")
    grant(OPERATOR, [_rule("operator-estop", PUB, "ingress", [f"{root}/**/estop"]),
                     _rule("operator-sub", SUB, "ingress", [f"{root}/event"]),
                     _rule("operator-alive", LIVELINESS_IN, "ingress", alive),
                     _rule("operator-recv", PUB, "egress", [f"{root}/event"]),
                     _rule("operator-alive-recv", ("liveliness_token",), "egress", alive)])
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}
