"""The live Foxglove view (issue 15 item 5): a plain WebSocket client speaking Foxglove's
protocol (foxglove.sdk.v1: advertise / subscribe / binary message data) connects to the view
of a game on a real Zenoh router, subscribes to every channel and receives each."""

import json
import os
import struct
import threading
import time

import numpy as np
import pytest
import zenoh
from websockets.sync.client import connect

from swerve.common import messages as M
from swerve.services.bus import Bus, session_config
from swerve.services.live_view import LiveView, partition_rgb
from swerve.services.supervisor import free_port

GAME = f"fox{os.getpid()}"
CHANNELS = {"/scene": "foxglove.SceneUpdate", "/partition": "foxglove.RawImage",
            "/v_hat": "SpeedEstimate", "/update": "PartitionUpdate"}


def test_partition_image_is_the_plane_upright():
    labels = np.zeros((5, 5), np.int8)
    labels[4, 0] = 1  # node (x1 max, x2 min): bottom right of the picture
    img = np.frombuffer(partition_rgb(labels), np.uint8).reshape(5, 5, 3)
    assert (img[4, 4] == [66, 135, 245]).all() and (img[0, 0] == [40, 40, 40]).all()


@pytest.mark.e2e
def test_a_foxglove_client_receives_every_channel():
    ep = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(session_config(mode="router", listen=[ep]))
    cfg = {"mode": "client", "connect": [ep]}
    view = LiveView(cfg, GAME, port=0)
    bus = Bus("plant", GAME, cfg)
    stop = threading.Event()
    labels = np.random.default_rng(0).integers(0, 3, (51, 51)).astype(np.int8)

    def game():
        bus.publish("event", lambda h: M.GameEvent(h, "start", {"params": {"r": 1.0, "l": 0.75}}))
        k = 0
        while not stop.wait(0.05):
            k += 1
            bus.publish("truth", lambda h: M.PlantTruth(h, k * 0.1, 2.0, 1.0, 0.0, 0.0))
            bus.publish("estimate", lambda h: M.SpeedEstimate(h, k * 0.1, 0.9, 0.01, 2.0, 1.0,
                                                              k, h.t_mono))
            bus.publish("partition", lambda h: M.PartitionMsg(
                h, k, 51, 10.0, M.pack_labels(labels), ("a",), 0.5, 0.9, 2.5, k, h.t_mono))
    th = threading.Thread(target=game, daemon=True)
    th.start()
    got: dict[str, list] = {}
    try:
        with connect(f"ws://127.0.0.1:{view.port}", subprotocols=["foxglove.sdk.v1"],
                     open_timeout=10) as ws:
            channels: dict[int, dict] = {}
            end = time.monotonic() + 10
            while len(channels) < len(CHANNELS) and time.monotonic() < end:
                msg = json.loads(ws.recv(timeout=10))
                if msg["op"] == "advertise":
                    channels.update({c["id"]: c for c in msg["channels"]})
            assert {c["topic"]: c["schemaName"] for c in channels.values()} == CHANNELS
            subs = {i + 1: c for i, c in enumerate(channels.values())}
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": sid, "channelId": c["id"]} for sid, c in subs.items()]}))
            end = time.monotonic() + 15
            while len(got) < len(subs) and time.monotonic() < end:
                data = ws.recv(timeout=10)
                if isinstance(data, bytes) and data[0] == 0x01:  # message data
                    sid, log_ns = struct.unpack_from("<IQ", data, 1)
                    got.setdefault(subs[sid]["topic"], []).append(data[13:])
    finally:
        stop.set()
        th.join(2)
        bus.close()
        view.close()
        router.close()
    assert set(got) == set(CHANNELS)
    v = json.loads(got["/v_hat"][0])
    assert v["ve_hat"] == 0.9 and v["hdr"]["sender"] == "plant"  # plottable: /v_hat.ve_hat
    u = json.loads(got["/update"][0])
    assert u["compute_ms"] == 2.5 and u["ve_hat"] == 0.9
    assert all(len(p) > 51 * 51 * 3 for p in got["/partition"])  # the rgb8 image inside
    assert all(len(p) > 100 for p in got["/scene"])
