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
import re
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
from namo_bt.report import (
    MissionReport,
    ObstacleReport,
    goal_reached,
    hypothesis_json,
    llm_requests,
    relocation_targets,
)
from namo_bt.scene import Scene, load_scene
from namo_bt.world_source import PERCEPTION_MODES, Trajectory, make_world_source

log = logging.getLogger(__name__)

CONTROLLERS = ("analytic", "learned")
HYPOTHESIS_LABEL = re.compile(r"^(navigation-only|NAMO|NAMO-[A-Z]|NAMO-\d+)$")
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
    sim_timeout_s: float | None = None        # backend (simulated) time limit of the execution
    connect_timeout_s: float = 5.0
    backend_grace_s: float = 5.0              # how long a backend may miss its liveliness before the mission stops
    robot: str = "namo"
    quiet: bool = False                       # no progress line
    verbose: bool = False                     # the tree's live view on stdout
    pictures: bool = True                     # plan.png, run.png
    animation: bool = True                    # run.gif
    handle_signals: bool = True               # SIGINT/SIGTERM preempt the mission (main thread only)
    hooks: list[Callable[[Any], None]] = field(default_factory=list)   # extra executive hooks (tests)
    tree: str | Path = "mission"              # tree file, or a built-in tree name (trees/<name>.xml)
    main_tree: str | None = None              # BehaviorTree ID to run (default: the file's main tree)
    dry_run: bool = False                     # every skill leaf scripted, no backend (namo_bt.dry_run)
    force: bool = False                       # --out may be a non-empty directory: clear it first


#: implementations that need no backend: what a dry run may swap a skill leaf to
DRY_RUN_IMPLS = ("scripted", "instant", "failure", "observe")


def mission_substitution(config: MissionConfig) -> Substitution:
    """The user's rules, then (for a dry run) every other skill leaf scripted."""
    from namo_bt.bt.substitution import Rule

    user = config.substitution or Substitution()
    if not config.dry_run:
        return user
    for rule in user.rules:
        if rule.impl not in DRY_RUN_IMPLS:
            raise UserError(f"{rule.origin}: a dry run has no backend, so skill leaves can only be "
                            f"{', '.join(DRY_RUN_IMPLS)} (not {rule.impl!r})")
    return user.extend(Substitution([Rule("scripted", category="skill", origin="--dry-run", required=False)]))


def substitutions_of(tree: Any) -> list[dict[str, str]]:
    """Every leaf that does not run its registered default: node path, type, implementation, rule."""
    if tree is None:
        return []
    return [{"node": n.path, "type": n.node_id, "impl": n.impl, "rule": n.rule}
            for n in tree.nodes if n.rule is not None]


def clear_directory(path: Path) -> None:
    """Remove everything inside ``path`` (``--force``), keeping the directory itself."""
    for entry in path.iterdir():
        try:
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()
        except OSError as exc:
            raise UserError(f"--force: cannot remove {entry} ({exc.strerror})") from None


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
      the decision (and the relocation stage, :meth:`starts`) is asked again as if the robot stood ``backoff_m`` behind itself (a collision-free pose
      straight back); the skills plan their own approach from wherever the robot really is.
    * ``prefer``: execute that hypothesis label instead of the cheapest one whenever it is feasible (e.g.
      NAMO-B for a pusher that cannot do NAMO-A); the mission then plans with ``prune=False``, so a
      hypothesis that cannot win is still expanded and can be forced.
    """

    prefer: str | None = None
    backoff_m: tuple[float, ...] = (0.3, 0.6)
    reject: Callable[[str], None] | None = None    # told when ``prefer`` names no hypothesis of the first plan
    _prefer_checked: bool = False

    def starts(self, scene: Any, world: Any) -> Any:
        """The observed world, then the robot backed off by each of ``backoff_m`` (where collision-free)."""
        yield world
        robot = (world or {}).get("robot")
        for back in self.backoff_m if robot is not None else ():
            start = backed_off(scene, world, robot, back)
            if start is not None:
                yield dict(world, robot=start)

    def _plan(self, scene: Any, world: Any, expander: Any = None, cancel: Any = None) -> Any:
        plan = None
        for k, start_world in enumerate(self.starts(scene, world)):
            retry = super()._plan(scene, start_world, expander, cancel)
            plan = plan or retry
            if retry.selected is not None:
                if k:
                    log.info("planned from behind the robot (no plan from its pose)")
                plan = retry
                break
        if self.prefer:
            labels = [h.label for h in plan.hypotheses]
            if self.prefer not in labels and self.reject is not None and not self._prefer_checked:
                self.reject(f"--hypothesis {self.prefer}: the plan of {scene.name} has no such hypothesis "
                            f"(its hypotheses: {', '.join(labels)})")
            self._prefer_checked = True         # later plans (after pushes) may rightly lack it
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
        self.session: Any = None           # BackendSession, or DryRunSession for --dry-run
        self.link: Any = None
        self.tree: Any = None              # the LoadedTree
        self.executive: Any = None
        self.source: Any = None
        self.planning: Any = None
        self.recorder: Recorder | None = None
        self.out_dir: Path | None = None
        self.report: MissionReport | None = None
        self._preempt_reason = ""
        self._input_error = ""             # set by _reject_input: the run ends as bad input (exit 2)
        self._ticking = False              # inside executive.run(): a second Ctrl-C may interrupt it
        self.sim_start = 0.0

    # -- small helpers --------------------------------------------------------------------------
    def sim_time(self) -> float:
        last = getattr(self.link, "last", None)
        return last.time if last is not None else 0.0

    def _reject_input(self, message: str) -> None:
        """Bad input found only once the run is under way (e.g. a --hypothesis label the plan lacks):
        stop, and end with exit code 2 like any bad input."""
        self._input_error = message
        self.preempt(message)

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
        if c.connect and c.physics != "default":
            raise UserError(f"--physics {c.physics} applies to a started simulator; the backend at {c.connect} "
                            f"runs its own settings (start it with `namo-bt sim SCENE --physics {c.physics}`)")
        if c.timeout_s is not None and c.timeout_s <= 0:
            raise UserError(f"--timeout {c.timeout_s:g}: must be positive")
        if c.hypothesis is not None and not HYPOTHESIS_LABEL.match(c.hypothesis):
            raise UserError(f"--hypothesis {c.hypothesis!r}: expected a label of the plan table: navigation-only, "
                            f"NAMO or NAMO-A, NAMO-B, ... (see `namo-bt plan SCENE`)")
        if c.sim_timeout_s is not None and c.sim_timeout_s <= 0:
            raise UserError(f"--sim-timeout {c.sim_timeout_s:g}: must be positive")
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
        if self.out_dir.exists() and not self.out_dir.is_dir():
            raise UserError(f"--out {self.out_dir}: exists and is not a directory")
        if self.out_dir.is_dir() and any(self.out_dir.iterdir()):
            if not c.force:
                raise UserError(f"--out {self.out_dir}: the directory is not empty (an earlier run?); "
                                f"give another directory, or --force to clear it")
            clear_directory(self.out_dir)
        try:
            self.out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"--out {self.out_dir}: cannot create the directory ({exc.strerror})") from None
        if c.report_path is not None and not Path(c.report_path).resolve().parent.is_dir():
            raise UserError(f"--report {c.report_path}: directory {Path(c.report_path).resolve().parent} does not exist")

    # -- backend ----------------------------------------------------------------------------------
    def _start_backend(self, scene: Scene) -> None:
        from namo_bt.backend_session import BackendOptions, BackendSession
        from namo_bt.dry_run import DryRunSession

        c = self.config
        if c.dry_run:
            self.session = DryRunSession()
        else:
            options = BackendOptions(c.connect, c.realtime, c.physics, c.seed, c.robot, c.connect_timeout_s,
                                     c.backend_grace_s, c.ros2)
            self.session = BackendSession(options, self.preempt, self._say)
        self.session.start(scene, self.out_dir)
        self.link = self.session.link

    # -- tree --------------------------------------------------------------------------------------
    def _build_executive(self, scene: Scene) -> Any:
        from namo_bt.bt.executive import Executive
        from namo_bt.bt.live import LiveView
        from namo_bt.bt.loader import load_tree
        from namo_bt.bt.publish import ZenohSnapshotPublisher
        from namo_bt.bt.snapshot import JsonlSink, SnapshotLogger
        from namo_bt.nodes import default_registry
        from namo_bt.planning.dependencies import default_expander
        from namo_bt.skills.push_executor import PushConfig

        c = self.config
        registry = default_registry()   # ObserveWorld / WorldConsistent read the world source (reconciled)
        tree = load_tree(c.tree, registry=registry, substitution=mission_substitution(c), main_tree=c.main_tree)
        self.tree = tree
        self.source = make_world_source(c.perception, self.link, scene)
        self.planning = MissionPlanningService(planner=c.planner, seed=c.seed,
                                               expander=default_expander() if c.dependency_expansion else None,
                                               prefer=c.hypothesis, reject=self._reject_input,
                                               pusher=c.plan_pusher or c.pusher,
                                               prune=c.hypothesis is None)
        assert self.out_dir is not None
        self._jsonl = JsonlSink(self.out_dir / "tree.jsonl")
        sinks: list[Any] = [self._jsonl]
        if self.session.session is not None:
            self._publisher = ZenohSnapshotPublisher(self.session.session, c.robot)
            sinks.append(self._publisher)
        self.recorder = Recorder(self.link)
        self.recorder.attach(tree)
        self.recorder()
        self.progress = ProgressLine(self) if not c.quiet and not c.verbose else None
        hooks: list[Any] = [self.recorder, SnapshotLogger(sinks, sim_time=self.sim_time),
                            self.session.liveliness_hook(lambda: bool(self._preempt_reason))]
        if self.progress is not None:
            hooks.append(self.progress)
        if c.verbose:
            hooks.append(LiveView(every=10))
        if c.timeout_s is not None:
            hooks.append(self._timeout_hook(c.timeout_s))
        if c.sim_timeout_s is not None:
            hooks.append(self._sim_timeout_hook(c.sim_timeout_s))
        hooks += list(c.hooks)
        self.clock = MissionClock(lambda: self.link.last.time if self.link.last is not None else None)
        lockstep = self.link.lockstep
        if c.dry_run:
            sleep, period = self._dry_run_sleep, self.link.control_period
        else:
            sleep, period = (self._lockstep_sleep, 1e-6) if lockstep else (time.sleep, self.link.control_period)
        executive = Executive(
            tree, robot=self.link, planning=self.planning, clock=self.clock, sleep=sleep, period_s=period,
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

    def _sim_timeout_hook(self, limit: float) -> Callable[[Any], None]:
        def check(executive: Any) -> None:
            if self.sim_time() - self.sim_start >= limit:
                self.preempt(f"time limit {limit:g} s of simulated time reached")
        return check

    def _lockstep_sleep(self, _dt: float) -> None:
        """Tick as fast as the backend steps; idle a little while nothing steps it (planning)."""
        last = self.link.last
        if last is getattr(self, "_slept_on", None):
            time.sleep(0.01)
        self._slept_on = last

    def _dry_run_sleep(self, dt: float) -> None:
        """Dry run: the world's clock moves one period per tick while a skill acts; while only planning
        runs, the world waits (as in lock-step) and the executive idles instead of spinning."""
        if any(n.category == "skill" and n.behaviour.status == Status.RUNNING for n in self.tree.nodes):
            self.link.advance(dt)
        else:
            time.sleep(0.01)

    def _install_signals(self) -> dict[int, Any]:
        if not self.config.handle_signals or threading.current_thread() is not threading.main_thread():
            return {}
        previous: dict[int, Any] = {}

        def on_signal(signum: int, frame: Any) -> None:
            name = signal.Signals(signum).name
            if self._preempt_reason and signum == signal.SIGINT:
                # second Ctrl-C: leave the tree now; once out of it, further ones only wait for the report
                signal.signal(signal.SIGINT, signal.SIG_IGN)
                if self._ticking:
                    self._ticking = False
                    raise KeyboardInterrupt
                return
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
            self._write_early_report()
            if self._preempt_reason:                       # a signal arrived during start-up
                self.executive.preempt(self._preempt_reason)
            self._say(f"executing {scene.name} (controller {c.controller}, perception {c.perception}, "
                      f"output {self.out_dir})")
            self._ticking = True
            try:
                outcome = self.executive.run()
            finally:
                self._ticking = False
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
            try:
                self._final_observation()
                self.report = self._make_report(outcome, error, time.monotonic() - wall0)
            finally:
                self._cleanup({})
            self._write_outputs(self.report)
        finally:
            self._restore_signals(previous)      # only now: a late Ctrl-C cannot cut the report short
        return self.report

    def _write_early_report(self) -> None:
        """A report as soon as the tree exists (status RUNNING), so that no ending leaves none."""
        try:
            early = self._make_report(None, "the mission is still running (or its process was killed)", 0.0)
            early.status = "RUNNING"
            assert self.out_dir is not None
            early.write(self.out_dir / "report.json")
        except Exception as exc:  # noqa: BLE001 - the early report is a safety net, never a failure
            log.warning("early report: %s", exc)

    @staticmethod
    def _restore_signals(previous: dict[int, Any]) -> None:
        for sig, handler in previous.items():
            signal.signal(sig, handler)

    def progress_line(self) -> ProgressLine | None:
        return getattr(self, "progress", None)

    def _final_observation(self) -> None:
        """Command the robot to stop, then observe once more (for the report)."""
        if self.session is not None:
            self.session.final_observation()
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
        if self.session is not None:
            self.session.stop(self.out_dir)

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
        if self._input_error:
            status, reason = "ERROR", self._input_error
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
            replans=int(storage.get("/" + K.REPLANS) or 0),
            llm_requests=llm_requests(self.planning), llm_fallbacks=int(storage.get("/" + K.LLM_CALLS) or 0),
            collisions_with_fixed=traj.collisions_with_fixed(scene), plans=len(plans),
            ticks=outcome.ticks if outcome is not None else 0,
            faults=[str(f) for f in (outcome.faults if outcome is not None else [])],
            execution_failures=list(failures),
            robot_stopped=self.session.robot_stopped if self.session is not None else None,
            settings={"controller": c.controller, "pusher": c.pusher, "plan_pusher": c.plan_pusher or c.pusher,
                      "hypothesis": c.hypothesis,
                      "perception": c.perception, "planner": c.planner,
                      "seed": c.seed,
                      "backend": "none (dry run)" if c.dry_run else c.connect or (
                          "spawned, real time" if c.realtime or c.ros2 is not None else "spawned, lock-step"),
                      "ros2": c.ros2,
                      "tree": self.tree.file if self.tree is not None else str(c.tree),
                      "main_tree": self.tree.main_tree if self.tree is not None else c.main_tree,
                      "physics": self.link.info.physics if self.link is not None else c.physics,
                      "dependency_expansion": c.dependency_expansion,
                      "backend_pid": self.session.pid if self.session is not None else None},
            substitutions=substitutions_of(self.tree), input_error=bool(self._input_error),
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
            from namo_bt.run_pictures import draw_run, plot_plans

            try:
                files.update(plot_plans(plans, out))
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
