"""The live Foxglove view (issue 15 item 5): `swerve run --foxglove [PORT]` (or `swerve foxglove
--run DIR | --connect ENDPOINT`) serves a running game over Foxglove's WebSocket protocol with
`foxglove-sdk`, on loopback. Open Foxglove, "Open connection", ws://127.0.0.1:PORT. Channels:

- /scene (foxglove.SceneUpdate), frame "game": the pursuit game in the pursuer's frame of
  Eq. 6.1-6.10 -- the pursuer at the origin heading +x2 (an arrow), the evader at (x1, x2) (a
  sphere), the capture circle (radius l) and the two turn circles (radius r, centres (+-r, 0));
  in the left turn, each robot's true pose (WorldPose from the simulators) and a circle of
  radius l around the pursuer robot;
- /partition (foxglove.RawImage, rgb8): the newest partition's labels, one pixel per node,
  x1 to the right and x2 up, colours PALETTE;
- /v_hat: every SpeedEstimate as JSON (the schema of common/msgjson), so ve_hat, ve_var plot;
- /update: per partition {t_mono, compute_ms, ve_hat, version, e2e_ms}, plottable.
"""

from __future__ import annotations

import logging
import math
import threading
import time

import numpy as np

from ..common import messages as M
from ..common.access import VIEWER
from ..common.errors import MessageError, SwerveError
from ..common.msgjson import json_schema, to_json

log = logging.getLogger("swerve.live_view")

TOKEN = VIEWER  # liveliness name under the game once the server is up
DEFAULT_PORT = 8765
# label -> RGB: 0 the target set sigma_0 (inside the capture circle), 1..3 the partition's
# sets sigma_1..sigma_3 (common/pursuit/partition)
PALETTE = np.array([[40, 40, 40], [66, 135, 245], [245, 166, 35], [120, 200, 80]], np.uint8)
UPDATE_SCHEMA = {
    "type": "object", "title": "PartitionUpdate",
    "properties": {"t_mono": {"type": "number"}, "compute_ms": {"type": "number"},
                   "ve_hat": {"type": "number"}, "version": {"type": "integer"},
                   "e2e_ms": {"type": "number", "description": "measurement -> this partition "
                              "at the viewer (ms)"}}}


class ViewError(SwerveError, RuntimeError):
    pass


def _circle(cx: float, cy: float, radius: float, n: int = 64) -> list:
    from foxglove.messages import Point3
    return [Point3(x=cx + radius * math.cos(2 * math.pi * k / n),
                   y=cy + radius * math.sin(2 * math.pi * k / n), z=0.0) for k in range(n + 1)]


def partition_rgb(labels: np.ndarray) -> bytes:
    """The labels (n x n, [i1, i2] = node (x1_i1, x2_i2)) as rgb8 rows, top row = largest
    x2, so the image shows the plane as the figures do."""
    img = PALETTE[np.clip(labels, 0, len(PALETTE) - 1)]   # (n1, n2, 3)
    return np.ascontiguousarray(img.transpose(1, 0, 2)[::-1]).tobytes()


class LiveView:
    """A Foxglove WebSocket server fed from the game's bus (one Zenoh client session)."""

    def __init__(self, bus_cfg: dict, game: str, port: int = DEFAULT_PORT,
                 host: str = "127.0.0.1") -> None:
        import foxglove
        from foxglove.channels import RawImageChannel, SceneUpdateChannel

        from .topics import open_session

        self.game = game
        self.params: dict = {}
        self.ended = threading.Event()
        self.sent: dict[str, int] = {}
        self._lock = threading.Lock()
        self.ctx = foxglove.Context()
        try:
            self.server = foxglove.start_server(name=f"swerve {game}", host=host, port=port,
                                                context=self.ctx)
        except Exception as exc:  # the port is taken, ...
            raise ViewError(f"cannot serve on {host}:{port}: {exc}") from None
        self.port = self.server.port
        self.scene = SceneUpdateChannel("/scene", context=self.ctx)
        self.image = RawImageChannel("/partition", context=self.ctx)
        self.v_hat = foxglove.Channel("/v_hat", schema=json_schema("SpeedEstimate"),
                                      context=self.ctx)
        self.update = foxglove.Channel("/update", schema=UPDATE_SCHEMA, context=self.ctx)
        self.poses: dict[str, tuple] = {}
        try:
            self.session = open_session(bus_cfg)  # (a secure game: as the monitor)
        except Exception:
            self.server.stop()
            raise
        prefix = f"swerve/{game}/"
        self._subs = [self.session.declare_subscriber(prefix + k, self._on_sample)
                      for k in ("truth", "estimate", "partition", "event", "**/world")]
        self._token = self.session.liveliness().declare_token(f"{prefix}alive/{TOKEN}")

    def _on_sample(self, sample) -> None:
        from .topics import decode_sample
        try:
            _, msg = decode_sample(f"swerve/{self.game}/", sample)
        except MessageError:
            return
        try:
            if isinstance(msg, M.PlantTruth):
                self._pursuit_scene(msg)
            elif isinstance(msg, M.WorldPose):
                self._world_scene(msg)
            elif isinstance(msg, M.SpeedEstimate):
                self._log(self.v_hat, "/v_hat", to_json(msg))
            elif isinstance(msg, M.PartitionMsg):
                self._partition(msg)
            elif isinstance(msg, M.GameEvent):
                if msg.kind == "start" and isinstance(msg.detail.get("params"), dict):
                    self.params = dict(msg.detail["params"])
                elif msg.kind == "end":
                    self.ended.set()
        except Exception:  # a drawing bug must not kill the subscriber thread
            log.exception("live view: %s failed", type(msg).__name__)

    def _log(self, channel, name: str, msg) -> None:
        channel.log(msg, log_time=time.time_ns())
        with self._lock:
            self.sent[name] = self.sent.get(name, 0) + 1

    def _pursuit_scene(self, m: M.PlantTruth) -> None:
        from foxglove.messages import (ArrowPrimitive, Color, LinePrimitive, Pose, Quaternion,
                                       SceneEntity, SceneUpdate, SpherePrimitive, Vector3)
        r, l_cap = float(self.params.get("r", 1.0)), float(self.params.get("l", 0.75))
        up = Quaternion(x=0.0, y=0.0, z=math.sin(math.pi / 4), w=math.cos(math.pi / 4))
        pursuer = SceneEntity(frame_id="game", id="pursuer", arrows=[ArrowPrimitive(
            pose=Pose(position=Vector3(x=0.0, y=0.0, z=0.0), orientation=up),
            shaft_length=0.6, shaft_diameter=0.08, head_length=0.25, head_diameter=0.2,
            color=Color(r=0.9, g=0.2, b=0.2, a=1.0))])
        evader = SceneEntity(frame_id="game", id="evader", spheres=[SpherePrimitive(
            pose=Pose(position=Vector3(x=m.x1, y=m.x2, z=0.0)),
            size=Vector3(x=0.3, y=0.3, z=0.3), color=Color(r=0.2, g=0.4, b=1.0, a=1.0))])
        circles = SceneEntity(frame_id="game", id="circles", lines=[
            LinePrimitive(points=_circle(0.0, 0.0, l_cap), thickness=0.04,
                          color=Color(r=0.9, g=0.2, b=0.2, a=1.0)),
            LinePrimitive(points=_circle(r, 0.0, r), thickness=0.03,
                          color=Color(r=0.6, g=0.6, b=0.6, a=1.0)),
            LinePrimitive(points=_circle(-r, 0.0, r), thickness=0.03,
                          color=Color(r=0.6, g=0.6, b=0.6, a=1.0))])
        self._log(self.scene, "/scene", SceneUpdate(entities=[pursuer, evader, circles]))

    def _world_scene(self, m: M.WorldPose) -> None:
        from foxglove.messages import (Color, LinePrimitive, Pose, SceneEntity, SceneUpdate,
                                       SpherePrimitive, Vector3)
        if m.source != "sim":
            return
        self.poses[m.robot] = (m.x1, m.x2)
        ents = []
        for name, (x1, x2) in sorted(self.poses.items()):
            blue = name == "evader"
            ents.append(SceneEntity(frame_id="game", id=name, spheres=[SpherePrimitive(
                pose=Pose(position=Vector3(x=x1, y=x2, z=0.0)), size=Vector3(x=0.3, y=0.3, z=0.3),
                color=Color(r=0.2 if blue else 0.9, g=0.4 if blue else 0.2,
                            b=1.0 if blue else 0.2, a=1.0))]))
        if "pursuer" in self.poses:
            x1, x2 = self.poses["pursuer"]
            ents.append(SceneEntity(frame_id="game", id="capture", lines=[LinePrimitive(
                points=_circle(x1, x2, float(self.params.get("l", 0.33))), thickness=0.03,
                color=Color(r=0.9, g=0.2, b=0.2, a=1.0))]))
        self._log(self.scene, "/scene", SceneUpdate(entities=ents))

    def _partition(self, m: M.PartitionMsg) -> None:
        from foxglove.messages import RawImage
        rgb = partition_rgb(M.unpack_labels(m.labels, m.n))
        self._log(self.image, "/partition", RawImage(frame_id="game", width=m.n, height=m.n,
                                                     encoding="rgb8", step=3 * m.n, data=rgb))
        self._log(self.update, "/update", {
            "t_mono": m.hdr.t_mono, "compute_ms": m.compute_ms, "ve_hat": m.ve_hat,
            "version": m.version, "e2e_ms": (time.monotonic() - m.est_meas_t_mono) * 1e3})

    def close(self) -> None:
        for s in self._subs:
            try:
                s.undeclare()
            except Exception:
                pass
        try:
            self._token.undeclare()
            self.session.close()
        except Exception:
            pass
        self.server.stop()


def serve(bus_cfg: dict, game: str, port: int, stop: threading.Event,
          until_end: bool = True, on_ready=None) -> dict:
    """Serve until `stop` (or the game's end, with `until_end`); returns what was sent."""
    view = LiveView(bus_cfg, game, port)
    try:
        print(f"foxglove: ws://127.0.0.1:{view.port} (game {game})", flush=True)
        if on_ready is not None:
            on_ready(view)
        while not stop.wait(0.2):
            if until_end and view.ended.is_set():
                stop.wait(0.5)
                break
        return dict(view.sent)
    finally:
        view.close()
