"""A node is "alive" (what a launcher waits for before it starts the game) only once it says
so: `Bus(..., announce=False)` declares its liveliness token at `announce()`, after its
subscriptions and warm-up (the left turn's agents and listener drivers), so a game's start is
never sent before the node can hear it."""

import time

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
