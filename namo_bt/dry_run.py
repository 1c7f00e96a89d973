"""The scripted world of ``namo-bt run --dry-run``: the real tree and planner, no backend process.

:class:`DryRunWorld` stands where the backend link stands. It keeps the robot and box poses of the scene
and a clock that advances one control period per tick. Scripted skill leaves report their success to it
(:meth:`DryRunWorld.apply_scripted`), and it moves the world as the real skill would have: ``Navigate``
puts the robot at the end of its route (or the goal), ``Approach`` at the relocation's approach pose,
``PushWithSwitching`` puts the box at the end of its face segment (on its target after the last one)
and the robot behind it, ``Retreat`` the robot at the
relocation's retreat pose. So a dry run plans, "executes" and replans on a world that changes the way
the plan says it will, and its outcome is the tree's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from namo_bt.geometry import Pose2
from namo_bt.scene import Scene

DRY_RUN_PERIOD_S = 0.05          # sim seconds per tick (the default control period of the backend)


@dataclass(frozen=True)
class DryRunObservation:
    """What the recorder and the world source read from a link: time, base pose and box poses."""

    time: float
    base: Pose2
    boxes: dict[str, Pose2]


@dataclass(frozen=True)
class DryRunInfo:
    """The few backend facts the mission reports."""

    physics: str = "none (dry run)"
    scene: str = ""


@dataclass
class DryRunWorld:
    """Robot interface and world of a dry run (see module docstring)."""

    scene: Scene
    control_period: float = DRY_RUN_PERIOD_S
    time: float = 0.0
    robot: Pose2 = field(init=False)
    boxes: dict[str, Pose2] = field(init=False)
    calls: list[tuple[str, str]] = field(default_factory=list)     # cancel / stop commands received
    effects: list[str] = field(default_factory=list)               # what the scripted skills did

    lockstep = True

    def __post_init__(self) -> None:
        self.robot = self.scene.robot.start
        self.boxes = {m.id: m.pose for m in self.scene.movable}
        self.info = DryRunInfo(scene=self.scene.name)

    # -- the link interface ---------------------------------------------------------------------
    @property
    def last(self) -> DryRunObservation:
        return DryRunObservation(self.time, self.robot, dict(self.boxes))

    def sense(self) -> DryRunObservation:
        return self.last

    def observe(self) -> dict[str, Any]:
        return {"robot": self.robot, "objects": dict(self.boxes)}

    def advance(self, dt: float) -> None:
        """One tick of the dry run's clock (the executive's sleep)."""
        self.time += dt

    def cancel_goal(self, goal: Any) -> None:
        self.calls.append(("cancel_goal", getattr(goal, "node", str(goal))))

    def command_zero_velocity(self) -> None:
        self.calls.append(("zero_velocity", ""))

    # -- scripted effects -------------------------------------------------------------------------
    def apply_scripted(self, node_id: str, ports: Any) -> None:
        """A scripted skill succeeded: move the world as that skill would have."""
        effect = _EFFECTS.get(node_id)
        if effect is not None:
            note = effect(self, ports)
            if note:
                self.time += self.control_period       # the move takes (at least) one tick
                self.effects.append(f"t={self.time:.2f}s {node_id}: {note}")


def _navigate(world: DryRunWorld, ports: Any) -> str:
    route, goal = ports.get("route"), ports.get("goal")
    target = route[-1] if route else goal
    if target is None:
        return ""
    world.robot = target
    return f"robot at ({target.x:.2f}, {target.y:.2f})"


def _robot_to(pose_attr: str, note: str):
    """An effect that puts the robot at ``relocation.<pose_attr>`` (Approach, Retreat)."""

    def effect(world: DryRunWorld, ports: Any) -> str:
        rel = ports.get("relocation")
        if rel is None:
            return ""
        world.robot = getattr(rel, pose_attr)
        return note.format(box=rel.obstacle)

    return effect


def _push(world: DryRunWorld, ports: Any) -> str:
    """The box to the end of the pushed face segment (the relocation target after the last one)."""
    rel = ports.get("relocation")
    if rel is None:
        return ""
    segment = ports.get("segment") if "segment" in getattr(ports, "values", {}) else None
    final = segment is None or segment.final or not segment.poses
    end = rel.target if final else segment.poses[-1]
    world.boxes[rel.obstacle] = end
    if final and rel.contact_poses:
        world.robot = rel.contact_poses[-1]
    if final:
        return f"{rel.obstacle} at its target ({end.x:.2f}, {end.y:.2f})"
    return f"{rel.obstacle} at the end of {segment.label} ({end.x:.2f}, {end.y:.2f})"


_EFFECTS = {"Navigate": _navigate, "PushWithSwitching": _push,
            "Approach": _robot_to("approach_pose", "robot at the approach pose of {box}"),
            "Retreat": _robot_to("robot_after", "robot retreated from {box}")}


class DryRunSession:
    """The :class:`~namo_bt.backend_session.BackendSession` interface of a dry run: no process, no Zenoh."""

    session = None
    pid = None

    def __init__(self) -> None:
        self.link: DryRunWorld | None = None
        self.robot_stopped: bool | None = None

    def start(self, scene: Scene, workdir: Any = None) -> None:
        self.link = DryRunWorld(scene)

    def liveliness_hook(self, stopping: Any) -> Any:
        def check(executive: Any) -> None:
            return None
        return check

    def final_observation(self) -> None:
        if self.link is not None:
            self.link.command_zero_velocity()
            self.robot_stopped = True

    def stop(self, out_dir: Any) -> None:
        if self.link is not None and out_dir is not None and self.link.effects:
            (out_dir / "dry_run.log").write_text("\n".join(self.link.effects) + "\n", encoding="utf-8")
