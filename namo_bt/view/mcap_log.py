"""`namo-bt run --mcap FILE` / `--foxglove [PORT]`: the mission for Foxglove or Lichtblick (3-D view,
plots, state transitions), as an MCAP file (the ``mcap`` package) and/or live on a Foxglove WebSocket
server (the official ``foxglove-sdk``). Both carry the same messages.

Channels (JSON message encoding, ``jsonschema`` schemas; log time = mission time in ns):

* ``/scene`` — ``foxglove.SceneUpdate``: the walls once, then the boxes and the robot as cubes whenever
  the robot service reports new poses (at most every 0.1 s of mission time);
* ``/tf`` — ``foxglove.FrameTransforms``: ``world`` → ``robot`` and ``world`` → each box, with the scene;
* ``/tree`` — ``namo_bt.TreeSnapshot``: every snapshot record (the tree.jsonl lines);
* ``/log`` — ``foxglove.Log``: one line per timeline event (plans, replans, relocations, contact
  switches, failures, LLM calls, faults, the end; see :mod:`namo_bt.view.events`).

The Foxglove schemas are recognised by name; their JSON Schemas here are written from Foxglove's schema
documentation and cover the fields we fill.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import IO, Any

from namo_bt.errors import UserError
from namo_bt.view.events import EventDeriver

SCENE_PERIOD_S = 0.1
LOG_LEVEL = {"failure": 4, "fault": 4}      # foxglove.Log levels: 2 INFO, 3 WARNING, 4 ERROR
BOX_COLOR = {"r": 0.79, "g": 0.55, "b": 0.24, "a": 1.0}
ROBOT_COLOR = {"r": 0.23, "g": 0.44, "b": 0.85, "a": 0.8}
WALL_COLOR = {"r": 0.35, "g": 0.4, "b": 0.44, "a": 1.0}
WALL_HEIGHT, ROBOT_HEIGHT = 0.5, 0.4

_TIME = {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}
_VEC3 = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
_QUAT = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}
_POSE = {"type": "object", "properties": {"position": _VEC3, "orientation": _QUAT}}
_COLOR = {"type": "object", "properties": {k: {"type": "number"} for k in "rgba"}}
SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.SceneUpdate": {"title": "foxglove.SceneUpdate", "type": "object", "properties": {
        "deletions": {"type": "array", "items": {"type": "object"}},
        "entities": {"type": "array", "items": {"title": "foxglove.SceneEntity", "type": "object", "properties": {
            "timestamp": _TIME, "frame_id": {"type": "string"}, "id": {"type": "string"}, "lifetime": _TIME,
            "frame_locked": {"type": "boolean"},
            "cubes": {"type": "array", "items": {"title": "foxglove.CubePrimitive", "type": "object",
                                                 "properties": {"pose": _POSE, "size": _VEC3, "color": _COLOR}}}}}}}},
    "foxglove.FrameTransforms": {"title": "foxglove.FrameTransforms", "type": "object", "properties": {
        "transforms": {"type": "array", "items": {"title": "foxglove.FrameTransform", "type": "object", "properties": {
            "timestamp": _TIME, "parent_frame_id": {"type": "string"}, "child_frame_id": {"type": "string"},
            "translation": _VEC3, "rotation": _QUAT}}}}},
    "foxglove.Log": {"title": "foxglove.Log", "type": "object", "properties": {
        "timestamp": _TIME, "level": {"type": "integer"}, "message": {"type": "string"},
        "name": {"type": "string"}, "file": {"type": "string"}, "line": {"type": "integer"}}},
    "namo_bt.TreeSnapshot": {"title": "namo_bt.TreeSnapshot", "type": "object",
                             "description": "a namo-bt tree snapshot record (header or tick)",
                             "properties": {"type": {"type": "string"}, "tick": {"type": "integer"},
                                            "t": {"type": "number"}, "root": {"type": "string"},
                                            "status": {"type": "object"}, "bb": {"type": "object"}}},
}
TOPICS = {"/scene": "foxglove.SceneUpdate", "/tf": "foxglove.FrameTransforms", "/tree": "namo_bt.TreeSnapshot",
          "/log": "foxglove.Log"}


def _stamp(t: float) -> dict[str, int]:
    ns = max(0, int(round(t * 1e9)))
    return {"sec": ns // 10**9, "nsec": ns % 10**9}


def _quat(yaw_rad: float) -> dict[str, float]:
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw_rad / 2), "w": math.cos(yaw_rad / 2)}


def _cube(x: float, y: float, yaw_rad: float, size: tuple[float, float, float], color: dict[str, float]) -> dict:
    return {"pose": {"position": {"x": x, "y": y, "z": size[2] / 2}, "orientation": _quat(yaw_rad)},
            "size": {"x": size[0], "y": size[1], "z": size[2]}, "color": color}


def _entity(t: float, ident: str, cubes: list[dict]) -> dict:
    return {"timestamp": _stamp(t), "frame_id": "world", "id": ident, "lifetime": {"sec": 0, "nsec": 0},
            "frame_locked": False, "cubes": cubes}


class McapOutput:
    """Messages into an MCAP file (``close()`` writes the summary)."""

    def __init__(self, path: str | Path):
        from mcap.writer import Writer

        self.path = Path(path)
        try:
            self.stream: IO[bytes] = self.path.open("wb")
        except OSError as exc:
            raise UserError(f"--mcap {path}: cannot write ({exc.strerror})") from None
        self.writer = Writer(self.stream)
        self.writer.start(profile="", library="namo-bt")
        self.channels: dict[str, int] = {}
        self.sequence: dict[str, int] = dict.fromkeys(TOPICS, 0)
        for topic, name in TOPICS.items():
            schema = self.writer.register_schema(name=name, encoding="jsonschema",
                                                 data=json.dumps(SCHEMAS[name]).encode())
            self.channels[topic] = self.writer.register_channel(topic=topic, message_encoding="json", schema_id=schema)

    def write(self, topic: str, ns: int, data: bytes) -> None:
        self.writer.add_message(self.channels[topic], log_time=ns, publish_time=ns, data=data,
                                sequence=self.sequence[topic])
        self.sequence[topic] += 1

    def close(self) -> None:
        self.writer.finish()
        self.stream.close()


class FoxgloveLiveOutput:
    """Messages on a live Foxglove WebSocket server (foxglove-sdk), in a context of its own."""

    def __init__(self, port: int, host: str = "127.0.0.1"):
        import foxglove

        self.context = foxglove.Context()
        try:
            self.server = foxglove.start_server(name="namo-bt", host=host, port=port, context=self.context)
        except Exception as exc:  # noqa: BLE001 - the SDK raises its own error types
            raise UserError(f"--foxglove {port}: cannot start the Foxglove server ({exc})") from None
        self.port = self.server.port
        self.channels = {
            topic: foxglove.Channel(topic, message_encoding="json", context=self.context,
                                    schema=foxglove.Schema(name=name, encoding="jsonschema",
                                                           data=json.dumps(SCHEMAS[name]).encode()))
            for topic, name in TOPICS.items()}

    def write(self, topic: str, ns: int, data: bytes) -> None:
        self.channels[topic].log(data, log_time=ns)

    def close(self) -> None:
        self.server.stop()


class FoxgloveStream:
    """A snapshot-record sink (use inside a SnapshotLogger) turning records into the channels' messages
    for each output (:class:`McapOutput`, :class:`FoxgloveLiveOutput`); ``close()`` closes them."""

    def __init__(self, outputs: list[Any]):
        self.outputs = outputs
        self.scene: dict[str, Any] | None = None
        self.events = EventDeriver()
        self.count = 0
        self.last_t = 0.0
        self._last_scene_t = -math.inf
        self.messages: dict[str, int] = dict.fromkeys(TOPICS, 0)

    def _write(self, topic: str, t: float, message: dict[str, Any]) -> None:
        t = max(t, self.last_t)                            # log times never go back
        self.last_t = t
        ns = int(round(t * 1e9))
        data = json.dumps(message, separators=(",", ":")).encode()
        for output in self.outputs:
            output.write(topic, ns, data)
        self.messages[topic] += 1

    def __call__(self, record: dict[str, Any]) -> None:
        t = float(record.get("t", self.last_t))
        self._write("/tree", t, record)
        if record.get("type") == "header":
            self.events = EventDeriver({n.get("path", ""): n.get("kind", "") for n in record.get("nodes", [])})
            self.count = 0
            return
        scene = (record.get("bb") or {}).get("scene")
        if isinstance(scene, dict) and self.scene is None:
            self.scene = scene
            self._write("/scene", t, {"deletions": [], "entities": [self._walls(t)]})
        world = record.get("world")
        if world and self.scene is not None and t - self._last_scene_t >= SCENE_PERIOD_S:
            self._last_scene_t = t
            self._poses(t, world)
        before = len(self.events.events)
        self.events.advance([record], self.count, self.count + 1)
        self.count += 1
        for event in self.events.events[before:]:
            self._write("/log", t, {"timestamp": _stamp(t), "level": LOG_LEVEL.get(event["kind"], 2),
                                    "message": f"{event['kind']}: {event['text']}", "name": "namo_bt.tree",
                                    "file": "", "line": 0})

    def _walls(self, t: float) -> dict:
        cubes = [_cube(f["center"][0], f["center"][1], float(f.get("yaw", 0.0)), (f["size"][0], f["size"][1], WALL_HEIGHT),
                       WALL_COLOR) for f in self.scene.get("fixed", []) if "center" in f and "size" in f]  # type: ignore[union-attr]
        return _entity(t, "walls", cubes)

    def _poses(self, t: float, world: dict[str, Any]) -> None:
        scene = self.scene or {}
        sizes = {m["id"]: m["size"] for m in scene.get("movable", [])}
        entities, transforms = [], []
        for box_id, pose in (world.get("boxes") or {}).items():
            size = sizes.get(box_id, [0.5, 0.5, 0.5])
            yaw = math.radians(pose[2])
            entities.append(_entity(t, box_id, [_cube(pose[0], pose[1], yaw, tuple(size[:3]), BOX_COLOR)]))
            transforms.append(self._tf(t, box_id, pose))
        robot = world.get("robot")
        if robot:
            length, width = (scene.get("robot") or {}).get("footprint", [0.9, 0.6])
            entities.append(_entity(t, "robot", [_cube(robot[0], robot[1], math.radians(robot[2]),
                                                       (length, width, ROBOT_HEIGHT), ROBOT_COLOR)]))
            transforms.append(self._tf(t, "robot", robot))
        self._write("/scene", t, {"deletions": [], "entities": entities})
        self._write("/tf", t, {"transforms": transforms})

    @staticmethod
    def _tf(t: float, child: str, pose: list[float]) -> dict:
        return {"timestamp": _stamp(t), "parent_frame_id": "world", "child_frame_id": child,
                "translation": {"x": pose[0], "y": pose[1], "z": 0.0}, "rotation": _quat(math.radians(pose[2]))}

    def close(self) -> None:
        for output in self.outputs:
            output.close()
