"""A node is "alive" (what a launcher waits for before it starts the game) only once it says
so: `Bus(..., announce=False)` declares its liveliness token at `announce()`, after its
subscriptions and warm-up (the left turn's agents and listener drivers), so a game's start is
never sent before the node can hear it."""

import time

import pytest

from swerve.common import messages as M
from swerve.services.bus import Bus
from swerve.services.supervisor import free_port

from helpers import wait_until


def test_a_node_is_alive_only_once_it_announces():
    port = free_port()
    launcher = Bus("launcher", "t", {"mode": "peer", "listen": [f"tcp/127.0.0.1:{port}"]})
    node = Bus("agent", "t", {"mode": "peer", "connect": [f"tcp/127.0.0.1:{port}"]},
               announce=False)
    try:
        heard = []
        node.subscribe("event", heard.append)
        time.sleep(0.5)  # the session is up: the node would be alive by now if it had said so
        assert "agent" not in launcher.alive(0.3)
        node.announce()
        node.announce()  # once
        assert wait_until(lambda: "agent" in launcher.alive(0.3), 5.0)
        # what a launcher does next: the start, which the node hears
        for _ in range(10):
            launcher.publish("event", lambda h: M.GameEvent(h, "start", {}))
            if wait_until(lambda: heard, 0.3):
                break
        assert heard and heard[0].kind == "start"
    finally:
        node.close()
        launcher.close()


def test_the_declared_outputs_publishers_exist_before_the_first_put():
    """A node's declared outputs get their publishers with the session, so the game's first
    message does not pay for the declaration (the first partition's round trip did)."""
    port = free_port()
    router = Bus("launcher", "t", {"mode": "peer", "listen": [f"tcp/127.0.0.1:{port}"]})
    node = Bus("pursuer", "t", {"mode": "peer", "connect": [f"tcp/127.0.0.1:{port}"],
                                "declared": {"game": "t", "inputs": ["measurement"],
                                             "outputs": ["estimate", "u"]}}, announce=False)
    try:
        assert set(node._pubs) == {"estimate", "u"}
        assert node.stats == {}  # declared, nothing sent
    finally:
        node.close()
        router.close()


PARAMS = {"vp": 2.0, "ve": 1.0, "r": 1.0, "l": 0.75, "x0": [2.0, 0.0], "grid": 51,
          "bound": 10.0, "case": "iii", "dT": 0.1, "zeta": 0.3, "seed": 0, "time_limit": 60.0,
          "evader_grid": 51, "substeps": 4, "kf_gamma": 10.0, "kf_lambda": 40.0,
          "ve_tau_s": 1.0, "partition_stale_s": 1.0, "update_pause": 0.0, "ahead_window": 0.1,
          "ve_hat_max": None}


class _Announced(Exception):
    pass


@pytest.mark.parametrize("service", ["plant", "pursuer", "evader", "control_update"])
def test_a_pursuit_service_is_alive_only_after_it_subscribed(service, monkeypatch, tmp_path):
    """The pursuit game's services declare their liveliness token (what the launcher starts
    the game on) after every subscription: announced first, a node descheduled between its
    token and its subscriptions missed the start or the first measurements. Each service's
    run() on a real session; its announce() ends it there."""
    import importlib
    import threading

    mod = importlib.import_module(f"swerve.services.pursuit.{service}")
    calls = []
    made = []  # the service's own buses: closed below (their callback threads block exit)

    class Watched(Bus):
        def __init__(self, name, game, config, announce=True):
            calls.append(("init", announce))
            super().__init__(name, game, config, announce=announce)
            made.append(self)

        def subscribe(self, topic, on_msg):
            calls.append(("subscribe", topic))
            super().subscribe(topic, on_msg)

        def announce(self):
            calls.append(("announce",))
            raise _Announced

    monkeypatch.setattr(mod, "Bus", Watched)
    port = free_port()
    router = Bus("launcher", "t", {"mode": "peer", "listen": [f"tcp/127.0.0.1:{port}"]})
    cfg = {"game": "t", "bus": {"mode": "peer", "connect": [f"tcp/127.0.0.1:{port}"]},
           "params": {**PARAMS, "cache": str(tmp_path / "cache")}, "out": str(tmp_path)}
    try:
        with pytest.raises(_Announced):
            mod.run(cfg, threading.Event())
        # a failed announce must still close the service's bus (else its Zenoh callback
        # threads keep the process from exiting)
        closed_by_service = [bus._closed for bus in made]
    finally:
        for bus in made:
            bus.close()
        router.close()
    assert closed_by_service == [True], closed_by_service
    assert calls[0] == ("init", False)
    assert calls[-1] == ("announce",)
    assert [c for c in calls if c[0] == "subscribe"], "the service subscribes to something"


def test_a_scoped_node_declares_its_outputs_under_its_own_scope():
    """A robot's driver runs its bus under "<game>/robot/<name>" while its graph names its
    outputs under the game: its publishers are the same keys, not a doubled scope (which its
    own check refused at start: the driver died)."""
    port = free_port()
    router = Bus("launcher", "t", {"mode": "peer", "listen": [f"tcp/127.0.0.1:{port}"]})
    node = Bus("irobot", "t/robot/evader", {
        "mode": "peer", "connect": [f"tcp/127.0.0.1:{port}"],
        "declared": {"game": "t", "inputs": ["robot/evader/drive"],
                     "outputs": ["robot/evader/robot"]}}, announce=False)
    try:
        assert set(node._pubs) == {"robot"}
        assert node.key("robot") == "swerve/t/robot/evader/robot"
    finally:
        node.close()
        router.close()
