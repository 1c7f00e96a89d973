"""The skills' side of the backend: one command out, one observation in, per tick.

:class:`BackendLink` wraps a :class:`~namo_bt.transport.client.BackendClient`. On a lock-step simulator
every :meth:`BackendLink.exchange` is one ``step`` query of one control period (the world advances only
then, as fast as it can); on a real-time backend it publishes the command and returns the newest state.
It is also the robot interface of the behaviour tree (``tree.setup(robot=link)``): it cancels goals,
commands zero velocity and reports the observed world for ``ObserveWorld``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

from namo_bt.geometry import Pose2
from namo_bt.scene import Scene
from namo_bt.transport.client import BackendClient, BackendError
from namo_bt.transport.messages import BackendInfo, Command, RobotState

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Observation:
    """What a skill sees at one instant: the robot state and the planar poses of the boxes."""

    state: RobotState
    boxes: dict[str, Pose2] = field(default_factory=dict)

    @property
    def time(self) -> float:
        return self.state.time

    @property
    def base(self) -> Pose2:
        return self.state.base


class BackendLink:
    """Per-tick command/observation exchange with a backend, plus the tree's robot interface."""

    def __init__(self, client: BackendClient, scene: Scene | None = None, steps_per_tick: int | None = None,
                 info: BackendInfo | None = None) -> None:
        self.client = client
        self.scene = scene
        self.info = info or client.info()
        self.lockstep = self.info.mode == "lockstep"
        self.steps_per_tick = steps_per_tick or self.info.steps_per_control
        if self.lockstep:   # every step reply carries the state and poses: no need for the published copies
            client.watch_state(False)
        self.last: Observation | None = None

    @property
    def control_period(self) -> float:
        return self.steps_per_tick * self.info.physics_dt if self.lockstep else self.info.control_period

    def _clip(self, cmd: Command) -> Command:
        """Keep a command inside the backend's limits (it refuses, never clamps, out-of-range values)."""
        vmax = self.info.max_track_speed
        left = max(-vmax, min(vmax, cmd.left))
        right = max(-vmax, min(vmax, cmd.right))
        arm = cmd.arm
        if arm is not None:
            arm = tuple(max(lo, min(hi, q)) for q, lo, hi in zip(arm, self.info.arm_lower, self.info.arm_upper,
                                                                   strict=True))
        return Command(left, right, arm)

    def exchange(self, cmd: Command) -> Observation:
        """Apply ``cmd`` for one control period (lock-step) or publish it (real time); return what follows."""
        cmd = self._clip(cmd)
        if self.lockstep:
            reply = self.client.step_full(cmd, self.steps_per_tick)
            obs = Observation(reply.state, {k: v.pose2 for k, v in reply.objects.poses.items()})
        else:
            self.client.send_command(cmd)
            obs = self.sense()
        self.last = obs
        return obs

    def sense(self) -> Observation:
        """The newest observation without commanding anything (a lock-step backend is stepped once when
        no complete snapshot of state and poses is at hand)."""
        if self.lockstep:
            # the newest state and poses of one instant; if only one of the pair has arrived (or none),
            # step once: a step reply carries both
            snap = self.client.latest_snapshot()
            if snap is None:
                reply = self.client.step_full(None, 1)
                snap = reply.state, reply.objects.poses
            state, poses = snap
        else:   # right after a load or (re)connect the first state is at most a few periods away
            state = self.client.wait_for_state(max(1.0, 10 * self.info.control_period))
            if state is None:
                raise BackendError("no robot state received from the backend yet")
            poses = self.client.object_poses()     # a bridge may publish none (perception then)
        boxes = {k: v.pose2 for k, v in poses.items()}
        if not self.lockstep and self.last is not None:
            # real time: box poses arrive on their own topic and rate; one not in this sample keeps its
            # last reported pose rather than vanishing from the observation
            boxes = {**self.last.boxes, **boxes}
        obs = Observation(state, boxes)
        self.last = obs
        return obs

    # -- robot interface of the behaviour tree ------------------------------------------------------
    def cancel_goal(self, goal: Any) -> None:
        cancel = getattr(goal, "cancel", None)
        if callable(cancel):
            cancel()

    def command_zero_velocity(self) -> None:
        try:
            if self.lockstep:
                self.client.step_full(Command(0.0, 0.0), 1)
            else:
                self.client.stop()
        except BackendError as exc:
            log.warning("zero-velocity command failed: %s", exc)

    def observe(self) -> dict[str, Any]:
        """The observed world in the blackboard's ``world`` format."""
        obs = self.last or self.sense()
        return {"robot": obs.base, "objects": dict(obs.boxes)}

    def observed_scene(self, scene: Scene | None = None) -> Scene:
        """``scene`` (default: the link's) with the robot start and every box at its observed pose."""
        base_scene = scene or self.scene
        if base_scene is None:
            raise BackendError("the skills need the scene (BackendLink(client, scene))")
        obs = self.last or self.sense()
        return observed_scene(base_scene, obs)


def observed_scene(scene: Scene, obs: Observation) -> Scene:
    """The scene with its boxes at their observed poses (boxes the backend does not report stay put)."""
    out = scene
    for box in scene.movable:
        pose = obs.boxes.get(box.id)
        if pose is not None:
            out = out.with_movable_pose(box.id, pose)
    return out
