"""The integrated mission behind `namo-bt run`: scene → backend → planning → tree → execution → report.

:class:`Mission` starts the embedded PyBullet backend as a child process on a free loopback port (lock-step
by default, real time with ``realtime=True``) or connects to a running one (``connect=ENDPOINT``), loads
the mission tree from ``trees/`` with the real skills (leaf substitution applies), ticks it with the
real planner as the planning service, and always ends cleanly: the tree is halted (skills cancel their
goals and command zero velocity), the robot is commanded to stop, the backend child is shut down, and a
report — partial if the run was cut short — is written with the pictures and the tree snapshot log.

Ends: SUCCESS (tree succeeded and the robot is at the goal), FAILURE (the tree gave up, with the deepest
failed node's reason), PREEMPTED (SIGINT / SIGTERM / backend lost), LIMIT (``timeout_s`` wall seconds).
Problems a user can fix before the run starts (bad scene, bad option, backend unreachable) raise
:class:`~namo_bt.errors.UserError` (exit code 2).
"""

from __future__ import annotations

import datetime
import logging
import shutil
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import py_trees
from py_trees.common import Status

from namo_bt.bt import keys as K
from namo_bt.bt.service import PlanNamoService
from namo_bt.bt.substitution import Substitution
from namo_bt.errors import UserError
from namo_bt.pushers import PUSHERS, scene_pusher
from namo_bt.report import MissionReport, ObstacleReport, goal_reached, hypothesis_json, relocation_targets
from namo_bt.scene import Scene, load_scene
from namo_bt.sim.physics import PHYSICS_PRESETS
from namo_bt.world_source import PERCEPTION_MODES, Trajectory, make_world_source

log = logging.getLogger(__name__)

CONTROLLERS = ("analytic", "learned")
PLANNERS = ("hybrid-astar", "ompl")


@dataclass
class MissionConfig:
    """Options of one mission run (the `namo-bt run` command line)."""

    scene: str | Path | Scene
    out_dir: Path | None = None               # default runs/<scene>-<timestamp>/
    report_path: Path | None = None           # default <out_dir>/report.json
    connect: str | None = None                # ENDPOINT of a running backend; None: spawn one
    ros2: str | None = None                   # robot file of the ROS 2 link ("" = default robot); None: native
    realtime: bool = False                    # spawned backend in real time instead of lock-step
    physics: str = "default"                  # physics preset of the spawned backend (namo_bt.sim.physics)
    controller: str = "analytic"
    pusher: str = "lcr"                       # lcr (L/C/R arm contact) | center (arm, centre only) | body (no arm)
    plan_pusher: str | None = None            # plan relocations for this pusher instead (None: ``pusher``)
    hypothesis: str | None = None             # execute this hypothesis label when feasible (default: cheapest)
    perception: str = "ground-truth"
    planner: str = "hybrid-astar"
    seed: int = 0
    substitution: Substitution | None = None
    dependency_expansion: bool = True
    timeout_s: float | None = None            # wall-clock limit of the execution
    connect_timeout_s: float = 5.0
    backend_grace_s: float = 5.0              # how long a backend may miss its liveliness before the mission stops
    robot: str = "namo"
    quiet: bool = False                       # no progress line
    verbose: bool = False                     # the tree's live view on stdout
    pictures: bool = True                     # plan.png, run.png
    animation: bool = True                    # run.gif
    handle_signals: bool = True               # SIGINT/SIGTERM preempt the mission (main thread only)
    hooks: list[Callable[[Any], None]] = field(default_factory=list)   # extra executive hooks (tests)


def default_out_dir(scene_name: str) -> Path:
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{scene_name}-{stamp}"


class MissionClock:
    """Mission time: backend time while the backend advances, wall time while it does not.

    The tree's timeouts and the replan rate limit use it. In lock-step the world only moves while a skill
    steps it, and planning pauses it — then wall time keeps the clock (and rate limits) going.
    """

    def __init__(self, backend_time: Callable[[], float | None]):
        self.backend_time = backend_time
        self.t = 0.0
        self._wall = time.monotonic()
        self._sim: float | None = None
        self._lock = threading.Lock()

    def __call__(self) -> float:
        with self._lock:
            wall, sim = time.monotonic(), self.backend_time()
            if sim is not None and self._sim is not None and sim > self._sim:
                self.t += sim - self._sim
            else:
                self.t += wall - self._wall
            self._wall, self._sim = wall, sim if sim is not None else self._sim
            return self.t


class ProgressLine:
    """Executive hook: one status line on stderr (current node, phase, obstacle, sim time, replans)."""

    def __init__(self, mission: Mission, stream: IO[str] | None = None, interval_s: float = 0.25):
        self.mission = mission
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.interval_s = interval_s if self.tty else 5.0
        self._last_print = 0.0
        self._last_node = ""
        self.width = 0

    def text(self, executive: Any) -> tuple[str, str]:
        running = [n for n in executive.tree.nodes if n.behaviour.status == Status.RUNNING]
        leaves = [n for n in running if not n.behaviour.children]
        node = leaves[-1] if leaves else None
        if node is None:           # nothing but composites running: e.g. the replan guard waiting
            node = running[-1] if running else None
        name = node.name if node else executive.tree.root.status.value
        phase = (node.behaviour.feedback_message or "")[:60] if node else ""
        storage = py_trees.blackboard.Blackboard.storage
        parts = [f"t={self.mission.sim_time():6.1f}s", f"node {name}"]
        if phase:
            parts.append(phase)
        rel, rels = storage.get("/" + K.RELOCATION), storage.get("/" + K.RELOCATIONS) or []
        if rel is not None and node is not None and node.node_id not in ("Navigate", "ObserveWorld") \
                and node.category == "skill":
            idx = storage.get("/" + K.RELOCATION_INDEX) or 0
            parts.append(f"pushing {rel.obstacle} ({idx + 1}/{max(len(rels), 1)})")
        replans = storage.get("/" + K.REPLANS) or 0
        if replans:
            parts.append(f"replans {replans}")
        return name, " | ".join(parts)

    def __call__(self, executive: Any) -> None:
        now = time.monotonic()
        name, line = self.text(executive)
        if name == self._last_node and now - self._last_print < self.interval_s:
            return
        self._last_node, self._last_print = name, now
        if self.tty:
            pad = max(0, self.width - len(line))
            self.stream.write("\r[run] " + line + " " * pad)
            self.width = len(line)
        else:
            self.stream.write("[run] " + line + "\n")
        self.stream.flush()

    def finish(self) -> None:
        if self.tty and self.width:
            self.stream.write("\n")
            self.stream.flush()


class Recorder:
    """Executive hook: the trajectory and the contact switches of the skills' pushing contexts."""

    def __init__(self, link: Any):
        self.link = link
        self.trajectory = Trajectory()
        self._switches: dict[int, int] = {}
        self.skill_failures: list[str] = []

    def __call__(self, executive: Any = None) -> None:
        self.trajectory.record(self.link.last)
        ctx = getattr(self.link, "skill_context", None)
        task = getattr(ctx, "task", None)
        if task is not None:
            self._switches[id(task)] = max(self._switches.get(id(task), 0), int(getattr(task, "switches", 0)))

    def attach(self, tree: Any) -> None:
        """Watch every skill leaf's terminate(FAILURE) to keep its reason (the replan guard resets the
        failed branch within the same tick, so a hook after the tick never sees the FAILURE status)."""
        for info in tree.nodes:
            if info.category != "skill":
                continue
            b = info.behaviour
            inner = b.terminate

            def terminate(new_status: Status, _b: Any = b, _inner: Any = inner) -> None:
                if new_status == Status.FAILURE:
                    self.skill_failures.append(f"{_b.name}: {_b.feedback_message or 'failed'}")
                _inner(new_status)

            b.terminate = terminate

    @property
    def contact_switches(self) -> int:
        return sum(self._switches.values())


@dataclass
class MissionPlanningService(PlanNamoService):
    """The real planning service (planning for the mission's ``pusher``) with two mission-level additions.

    * Backing-off space: after a failed push the robot stands against the box, and a plan from that pose
      often finds nothing (its footprint touches the box). When nothing is feasible from the observed pose,
      the planner is asked again as if the robot stood ``backoff_m`` behind itself (a collision-free pose
      straight back); the skills plan their own approach from wherever the robot really is.
    * ``prefer``: execute that hypothesis label instead of the cheapest one whenever it is feasible (e.g.
      NAMO-B for a pusher that cannot do NAMO-A); the mission then plans with ``prune=False``, so a
      hypothesis that cannot win is still expanded and can be forced.
    """

    prefer: str | None = None
    backoff_m: tuple[float, ...] = (0.3, 0.6)

    def _plan(self, scene: Any, world: Any, expander: Any = None) -> Any:
        plan = super()._plan(scene, world, expander)
        robot = (world or {}).get("robot")
        if plan.selected is None and robot is not None:
            for back in self.backoff_m:
                start = backed_off(scene, world, robot, back)
                if start is None:
                    continue
                retry = super()._plan(scene, dict(world, robot=start), expander)
                if retry.selected is not None:
                    log.info("planned from %.1f m behind the robot (no plan from its pose)", back)
                    plan = retry
                    break
        if self.prefer:
            for i, hyp in enumerate(plan.hypotheses):
                if hyp.label == self.prefer and hyp.feasible:
                    plan.selected = i
        return plan


def backed_off(scene: Scene, world: dict[str, Any], robot: Any, distance: float) -> Any:
    """The robot pose ``distance`` m straight back, if its footprint (and the sweep there) is collision-free."""
    import math

    from shapely.geometry import box as shapely_box
    from shapely.ops import unary_union

    from namo_bt.geometry import Pose2, footprint_polygon

    pose = Pose2(robot.x - distance * math.cos(robot.yaw), robot.y - distance * math.sin(robot.yaw), robot.yaw)
    objects = world.get("objects") or {}
    obstacles = [f.polygon for f in scene.fixed] + [
        m.polygon_at(objects.get(m.id, m.pose)) for m in scene.movable]
    xmin, ymin, xmax, ymax = scene.bounds
    here, there = footprint_polygon(robot, scene.robot.footprint), footprint_polygon(pose, scene.robot.footprint)
    swept = unary_union([here, there]).convex_hull.difference(here.buffer(0.02))
    if not shapely_box(xmin, ymin, xmax, ymax).contains(there):
        return None
    if any(swept.intersects(o) or there.intersects(o) for o in obstacles):
        return None
    return pose


class Mission:
    """One run; :meth:`run` returns the report (also written to disk)."""

    def __init__(self, config: MissionConfig):
        self.config = config
        self.scene: Scene | None = None
        self.backend: Any = None           # BackendProcess when spawned
        self.client: Any = None
        self.link: Any = None
        self.executive: Any = None
        self.source: Any = None
        self.planning: Any = None
        self.recorder: Recorder | None = None
        self.out_dir: Path | None = None
        self.report: MissionReport | None = None
        self._preempt_reason = ""

    # -- small helpers --------------------------------------------------------------------------
    def sim_time(self) -> float:
        last = getattr(self.link, "last", None)
        return last.time if last is not None else 0.0

    def preempt(self, reason: str) -> None:
        """Stop the mission from any thread (signal handler, liveliness callback, test hook)."""
        if not self._preempt_reason:
            self._preempt_reason = reason
        if self.executive is not None:
            self.executive.preempt(reason)

    def _check_options(self) -> None:
        c = self.config
        if c.controller not in CONTROLLERS:
            raise UserError(f"--controller {c.controller!r}: expected one of {', '.join(CONTROLLERS)}")
        if c.perception not in PERCEPTION_MODES:
            raise UserError(f"--perception {c.perception!r}: expected one of {', '.join(PERCEPTION_MODES)}")
        if c.pusher not in PUSHERS:
            raise UserError(f"--pusher {c.pusher!r}: expected one of {', '.join(PUSHERS)}")
        if c.plan_pusher is not None and c.plan_pusher not in PUSHERS:
            raise UserError(f"--plan-pusher {c.plan_pusher!r}: expected one of {', '.join(PUSHERS)}")
        if c.planner not in PLANNERS:
            raise UserError(f"--planner {c.planner!r}: expected one of {', '.join(PLANNERS)}")
        if c.physics not in PHYSICS_PRESETS:
            raise UserError(f"--physics {c.physics!r}: expected one of {', '.join(PHYSICS_PRESETS)}")
        if c.connect and c.physics != "default":
            raise UserError(f"--physics {c.physics} applies to a started simulator; the backend at {c.connect} "
                            f"runs its own settings (start it with `namo-bt sim SCENE --physics {c.physics}`)")
        if c.timeout_s is not None and c.timeout_s <= 0:
            raise UserError(f"--timeout {c.timeout_s:g}: must be positive")
        if c.controller == "learned":
            try:
                from namo_bt.control.factory import make_controller

                make_controller("learned")
            except (OSError, ValueError, RuntimeError) as exc:
                raise UserError(f"--controller learned: cannot load the policy ({exc})") from None

    def _check_pushers(self, scene: Scene) -> None:
        """Refuse an arm pusher (executed or planned for) when the scene's robot cannot carry the arm."""
        c = self.config
        scene_pusher(c.pusher, scene, "--pusher")
        if c.plan_pusher is not None:
            scene_pusher(c.plan_pusher, scene, "--plan-pusher")

    def _prepare_output(self, scene: Scene) -> None:
        c = self.config
        self.out_dir = Path(c.out_dir) if c.out_dir is not None else default_out_dir(scene.name)
        try:
            self.out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"--out {self.out_dir}: cannot create the directory ({exc.strerror})") from None
        if c.report_path is not None and not Path(c.report_path).resolve().parent.is_dir():
            raise UserError(f"--report {c.report_path}: directory {Path(c.report_path).resolve().parent} does not exist")

    # -- backend ----------------------------------------------------------------------------------
    def _start_backend(self, scene: Scene) -> None:
        from namo_bt.skills.link import BackendLink
        from namo_bt.transport.client import BackendClient, BackendError
        from namo_bt.transport.spawn import spawn_backend

        c = self.config
        if c.ros2 is not None:   # a ROS 2 robot over rmw_zenoh (or a simulator started as one)
            from namo_bt.transport.ros2.launch import start_ros2_backend

            self.backend, self.client, info = start_ros2_backend(c.ros2, c.connect, scene, c.seed, c.robot)
        elif c.connect:
            self.client = BackendClient.connect(c.connect, c.robot)
            info = self.client.require_backend(timeout=c.connect_timeout_s)
            if info.kind == "sim":
                info = self.client.load_scene(scene, seed=c.seed)
        else:
            self._say(f"starting the PyBullet backend ({'real time' if c.realtime else 'lock-step'})")
            extra = ("--physics", c.physics) if c.physics != "default" else ()
            self.backend = spawn_backend(scene, realtime=c.realtime, seed=c.seed, robot=c.robot, extra_args=extra)
            self.client = self.backend.client()
            info = self.client.require_backend(timeout=10.0)
        missing = [b.id for b in scene.movable if b.id not in info.objects]
        if missing:
            raise BackendError(f"the backend's scene '{info.scene}' lacks the box(es) {', '.join(missing)} "
                               f"of {scene.name}")
        self.link = BackendLink(self.client, scene, info=info)
        self.link.sense()
        self.client.on_liveliness(self._on_liveliness)

    def _on_liveliness(self, up: bool, backend_id: str) -> None:
        if not up and not self.client.alive:
            self._lost_id = backend_id
            if self.backend is not None and not self.backend.running():
                self.preempt(f"backend lost: {backend_id} exited (killed or crashed?)")

    def _liveliness_hook(self, executive: Any) -> None:
        """After a tick without a backend: pause until it is back (a missed lease on a loaded machine), or
        stop the mission when it does not return within ``backend_grace_s`` or its process is gone."""
        if self.client.alive or self._preempt_reason:
            return
        backend_id = getattr(self, "_lost_id", "the backend")
        deadline = time.monotonic() + self.config.backend_grace_s
        while time.monotonic() < deadline and not self._preempt_reason:
            if self.backend is not None and not self.backend.running():
                self.preempt(f"backend lost: {backend_id} exited (killed or crashed?)")
                return
            if self.client.alive:
                log.warning("backend %s is back after a missed liveliness lease", backend_id)
                return
            time.sleep(0.05)
        self.preempt(f"backend lost: {backend_id} stopped answering for {self.config.backend_grace_s:g} s")

    def _stop_backend(self) -> None:
        if self.client is not None:
            try:
                if self.client.alive:
                    self.link.command_zero_velocity()
            except Exception as exc:  # noqa: BLE001 - shutting down: report, never raise
                log.warning("stop command failed: %s", exc)
        if self.backend is not None and self.out_dir is not None:
            try:
                shutil.copyfile(self.backend.log_path, self.out_dir / "backend.log")
            except OSError:
                pass
        if self.client is not None:
            self.client.close()
        if self.backend is not None:
            self.backend.stop()

    # -- tree --------------------------------------------------------------------------------------
    def _build_executive(self, scene: Scene) -> Any:
        from namo_bt.bt.executive import Executive
        from namo_bt.bt.live import LiveView
        from namo_bt.bt.loader import load_tree
        from namo_bt.bt.publish import ZenohSnapshotPublisher
        from namo_bt.bt.registry import default_registry
        from namo_bt.bt.snapshot import JsonlSink, SnapshotLogger
        from namo_bt.cli.plan import build_expander
        from namo_bt.skills.push_executor import PushConfig
        from namo_bt.world_source import register as register_world_leaves

        c = self.config
        registry = default_registry()
        # WorldConsistent reads the chosen world source; so does ObserveWorld with perception
        register_world_leaves(registry, observe_default=c.perception == "apriltag", consistent_default=True)
        tree = load_tree("mission", registry=registry, substitution=c.substitution)
        self.source = make_world_source(c.perception, self.link, scene)
        self.planning = MissionPlanningService(planner=c.planner, seed=c.seed,
                                               expander=build_expander(not c.dependency_expansion),
                                               prefer=c.hypothesis, pusher=c.plan_pusher or c.pusher,
                                               prune=c.hypothesis is None)
        assert self.out_dir is not None
        self._jsonl = JsonlSink(self.out_dir / "tree.jsonl")
        self._publisher = ZenohSnapshotPublisher(self.client.session, c.robot)
        self.recorder = Recorder(self.link)
        self.recorder.attach(tree)
        self.recorder()
        self.progress = ProgressLine(self) if not c.quiet and not c.verbose else None
        hooks: list[Any] = [self.recorder, SnapshotLogger([self._jsonl, self._publisher]), self._liveliness_hook]
        if self.progress is not None:
            hooks.append(self.progress)
        if c.verbose:
            hooks.append(LiveView(every=10))
        if c.timeout_s is not None:
            hooks.append(self._timeout_hook(c.timeout_s))
        hooks += list(c.hooks)
        self.clock = MissionClock(lambda: self.link.last.time if self.link.last is not None else None)
        lockstep = self.link.lockstep
        executive = Executive(
            tree, robot=self.link, planning=self.planning, clock=self.clock,
            sleep=self._lockstep_sleep if lockstep else time.sleep,
            period_s=1e-6 if lockstep else self.link.control_period,
            blackboard={K.SCENE: scene, K.GOAL: scene.robot.goal, K.REPLANS: 0, K.LLM_CALLS: 0},
            hooks=hooks, controller=c.controller, world_source=self.source,
            # lock-step: plan the skills' paths inline, so the world waits for them (reproducible runs)
            push_config=PushConfig(contact=c.pusher, async_planning=not lockstep),
        )
        return executive

    def _timeout_hook(self, limit: float) -> Callable[[Any], None]:
        start = time.monotonic()

        def check(executive: Any) -> None:
            if time.monotonic() - start >= limit:
                self.preempt(f"time limit {limit:g} s reached")
        return check

    def _lockstep_sleep(self, _dt: float) -> None:
        """Tick as fast as the backend steps; idle a little while nothing steps it (planning)."""
        last = self.link.last
        if last is getattr(self, "_slept_on", None):
            time.sleep(0.01)
        self._slept_on = last

    def _install_signals(self) -> dict[int, Any]:
        if not self.config.handle_signals or threading.current_thread() is not threading.main_thread():
            return {}
        previous: dict[int, Any] = {}

        def on_signal(signum: int, frame: Any) -> None:
            name = signal.Signals(signum).name
            if self._preempt_reason and signum == signal.SIGINT:
                raise KeyboardInterrupt            # second Ctrl-C: leave now (cleanup still runs)
            self.preempt(f"{name} received: stopping")

        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, on_signal)
        return previous

    def _say(self, text: str) -> None:
        if not self.config.quiet:
            print(f"[run] {text}", file=sys.stderr, flush=True)

    # -- the run -----------------------------------------------------------------------------------
    def run(self) -> MissionReport:
        c = self.config
        self._check_options()
        scene = c.scene if isinstance(c.scene, Scene) else load_scene(c.scene)
        self.scene = scene
        self._check_pushers(scene)
        if c.perception == "apriltag":
            untagged = [b.id for b in scene.movable if not b.tags]
            if untagged:
                raise UserError(f"{scene.source}: --perception apriltag needs 'tags:' on every movable box "
                                f"(missing on {', '.join(untagged)})")
        self._prepare_output(scene)
        wall0 = time.monotonic()
        previous = self._install_signals()
        outcome = None
        error = ""
        try:
            self._start_backend(scene)
            self.sim_start = self.sim_time()
            self.executive = self._build_executive(scene)
            if self._preempt_reason:                       # a signal arrived during start-up
                self.executive.preempt(self._preempt_reason)
            self._say(f"executing {scene.name} (controller {c.controller}, perception {c.perception}, "
                      f"output {self.out_dir})")
            outcome = self.executive.run()
        except UserError:
            if self.executive is None:
                self._cleanup(previous)
                try:
                    self.out_dir.rmdir()           # nothing was written: leave no empty run directory
                except OSError:
                    pass
                raise
            error = str(sys.exc_info()[1])
        except KeyboardInterrupt:
            error = "SIGINT received twice: stopped"
        except Exception as exc:  # noqa: BLE001 - a bug must still stop the robot and the backend
            log.exception("mission aborted")
            error = f"internal error: {type(exc).__name__}: {exc}"
        finally:
            if self.executive is not None:
                try:
                    self.executive.shutdown()
                except Exception as exc:  # noqa: BLE001
                    log.warning("tree shutdown: %s", exc)
            if self.progress_line() is not None:
                self.progress_line().finish()
        try:
            self._final_observation()
            self.report = self._make_report(outcome, error, time.monotonic() - wall0)
        finally:
            self._cleanup(previous)
        self._write_outputs(self.report)
        return self.report

    def progress_line(self) -> ProgressLine | None:
        return getattr(self, "progress", None)

    def _final_observation(self) -> None:
        """Command the robot to stop, then observe once more (for the report)."""
        self.robot_stopped: bool | None = None
        if self.link is None:
            return
        try:
            if self.client.alive:
                self.link.command_zero_velocity()
                deadline = time.monotonic() + (0.0 if self.link.lockstep else 1.0)
                while True:
                    self.link.sense()
                    state = self.client.latest_state()
                    self.robot_stopped = state is not None and max(abs(v) for v in state.tracks_cmd) < 1e-6
                    if self.robot_stopped or time.monotonic() >= deadline:
                        break
                    time.sleep(0.05)
        except UserError as exc:
            log.warning("final observation failed: %s", exc)
        if self.recorder is not None:
            self.recorder()

    def _cleanup(self, previous: dict[int, Any]) -> None:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for closer in (getattr(self, "_publisher", None), getattr(self, "_jsonl", None)):
            if closer is not None:
                try:
                    closer.close()
                except Exception as exc:  # noqa: BLE001
                    log.warning("closing %s: %s", type(closer).__name__, exc)
        self._stop_backend()

    # -- report -------------------------------------------------------------------------------------
    def _make_report(self, outcome: Any, error: str, wall: float) -> MissionReport:
        scene = self.scene
        assert scene is not None
        c = self.config
        storage = py_trees.blackboard.Blackboard.storage
        status = outcome.status if outcome is not None else "ERROR"
        reason = outcome.reason if outcome is not None else error
        if status == "PREEMPTED" and reason.startswith("time limit"):
            status = "LIMIT"
        if status == "PREEMPTED" and reason.startswith("backend lost"):
            status = "FAILURE"
        failures = self.recorder.skill_failures if self.recorder is not None else []
        if status == "FAILURE" and failures:
            if failures[-1] not in reason:
                reason = f"{reason}; last execution failure: {failures[-1]}"
            if failures[0] != failures[-1]:
                reason = f"{reason}; first execution failure: {failures[0]}"
        traj = self.recorder.trajectory if self.recorder is not None else Trajectory()
        final_robot = traj.robot[-1] if len(traj) else None
        plans = list(getattr(self.planning, "plans", []) or [])
        executed = [p.selected_hypothesis for p in plans if p.selected_hypothesis is not None]
        targets = relocation_targets(executed)
        obstacles = []
        for box in scene.movable:
            final = traj.box_at(box.id, len(traj) - 1) if len(traj) else None
            obstacles.append(ObstacleReport(box.id, box.pose, final, targets.get(box.id)))
        hyp = storage.get("/" + K.HYPOTHESIS) or (executed[-1] if executed else None)
        report = MissionReport(
            scene=scene.name, status=status, success=False, reason=reason, goal=scene.robot.goal,
            final_robot=final_robot, sim_time_s=traj.duration, wall_time_s=wall,
            hypothesis=hypothesis_json(hyp), obstacles=obstacles,
            plan_history=[h.label for h in executed],
            contact_switches=self.recorder.contact_switches if self.recorder is not None else 0,
            replans=int(storage.get("/" + K.REPLANS) or 0), llm_calls=int(storage.get("/" + K.LLM_CALLS) or 0),
            collisions_with_fixed=traj.collisions_with_fixed(scene), plans=len(plans),
            ticks=outcome.ticks if outcome is not None else 0,
            faults=[str(f) for f in (outcome.faults if outcome is not None else [])],
            execution_failures=list(failures), robot_stopped=getattr(self, "robot_stopped", None),
            settings={"controller": c.controller, "pusher": c.pusher, "plan_pusher": c.plan_pusher or c.pusher,
                      "hypothesis": c.hypothesis,
                      "perception": c.perception, "planner": c.planner,
                      "seed": c.seed, "backend": c.connect or ("spawned, real time" if c.realtime or c.ros2 is not None else
                                                                "spawned, lock-step"),
                      "ros2": c.ros2,
                      "physics": self.link.info.physics if self.link is not None else c.physics,
                      "dependency_expansion": c.dependency_expansion,
                      "backend_pid": self.backend.pid if self.backend is not None else None},
        )
        if status == "SUCCESS":
            if goal_reached(report):
                report.success = True
            else:
                report.status = "FAILURE"
                report.reason = (f"the tree finished but the robot is {report.goal_error_m:.2f} m / "
                                 f"{report.goal_error_deg:.0f} deg from the goal" if final_robot is not None
                                 else "the tree finished but the robot pose is unknown")
        return report

    def _write_outputs(self, report: MissionReport) -> None:
        import json

        assert self.out_dir is not None
        out = self.out_dir
        files = {"tree_log": str(out / "tree.jsonl")}
        traj = self.recorder.trajectory if self.recorder is not None else Trajectory()
        try:
            (out / "trajectory.json").write_text(json.dumps(traj.to_json()) + "\n", encoding="utf-8")
            files["trajectory"] = str(out / "trajectory.json")
        except OSError as exc:
            log.warning("trajectory.json: %s", exc)
        plans = list(getattr(self.planning, "plans", []) or [])
        if self.config.pictures:
            from namo_bt.run_pictures import draw_run, plot_first_plan

            try:
                if plans and plot_first_plan(plans[0], out / "plan.png"):
                    files["plan_png"] = str(out / "plan.png")
                draw_run(self.scene, traj, report, plans, out / "run.png")
                files["run_png"] = str(out / "run.png")
                if self.config.animation and len(traj) > 1:
                    from namo_bt.run_pictures import animate_run

                    animate_run(self.scene, traj, plans, out / "run.gif")
                    files["run_gif"] = str(out / "run.gif")
            except Exception as exc:  # noqa: BLE001 - pictures must never lose the report
                log.warning("pictures: %s", exc)
                print(f"[run] warning: pictures not written: {exc}", file=sys.stderr)
        if (out / "backend.log").exists():
            files["backend_log"] = str(out / "backend.log")
        report_path = Path(self.config.report_path) if self.config.report_path is not None else out / "report.json"
        files["report"] = str(report_path)
        report.files = files
        report.write(report_path)
        if report_path != out / "report.json":
            report.write(out / "report.json")


def run_mission(config: MissionConfig) -> MissionReport:
    """Run one mission (see :class:`Mission`)."""
    return Mission(config).run()
