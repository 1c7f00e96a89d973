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

import logging
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from namo_bt.bt import keys as K
from namo_bt.bt.service import PlanNamoService
from namo_bt.bt.substitution import Substitution
from namo_bt.config import DEFAULTS, NamoConfig
from namo_bt.errors import UserError
from namo_bt.mission_hooks import (
    DryRunSleep,
    LockstepSleep,
    MissionClock,
    ProgressLine,
    Recorder,
    SimTimeLimit,
    WallTimeLimit,
    install_signal_handlers,
    restore_signal_handlers,
)
from namo_bt.mission_input import (
    check_options,
    check_pushers,
    prepare_output,
)
from namo_bt.mission_report import StopKind, build_report, facts_of, write_outputs
from namo_bt.report import (
    MissionReport,
)
from namo_bt.scene import Scene, load_scene
from namo_bt.world_source import Trajectory, make_world_source

log = logging.getLogger(__name__)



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
    configuration: NamoConfig = DEFAULTS      # the tunables (--config FILE; namo_bt.config)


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

    def _plan(self, scene: Any, world: Any, expander: Any = None, cancel: Any = None,
              relax_cornered: bool = True) -> Any:
        """The observed pose, then the backed-off ones, each keeping the margin; then, when the robot is
        cornered inside its margin and none worked, the observed pose with a relaxed margin."""
        plan = None
        for k, start_world in enumerate(self.starts(scene, world)):
            retry = super()._plan(scene, start_world, expander, cancel, relax_cornered=False)
            plan = plan or retry
            if retry.selected is not None:
                if k:
                    log.info("planned from behind the robot (no plan from its pose)")
                plan = retry
                break
        if plan.selected is None and relax_cornered:
            relaxed = super()._plan(scene, world, expander, cancel, relax_cornered=True)
            if relaxed.selected is not None:
                log.info("planned with a relaxed margin (the robot is cornered inside it)")
                plan = relaxed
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


def backend_session(c: MissionConfig, on_lost: Callable[[str], None], say: Callable[[str], None]) -> Any:
    """The session the run talks to: a spawned or connected backend, or none at all for ``--dry-run``."""
    from namo_bt.backend_session import BackendOptions, BackendSession
    from namo_bt.dry_run import DryRunSession

    if c.dry_run:
        return DryRunSession()
    options = BackendOptions(c.connect, c.realtime, c.physics, c.seed, c.robot, c.connect_timeout_s,
                             c.backend_grace_s, c.ros2)
    return BackendSession(options, on_lost, say)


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
        self._stop_kind: StopKind | None = None  # why the mission was stopped from outside the tree
        self.progress: ProgressLine | None = None
        self.clock: MissionClock | None = None
        self._jsonl: Any = None            # the tree.jsonl sink
        self._publisher: Any = None        # the Zenoh snapshot publisher (None: no Zenoh session)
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
        self.preempt(message, StopKind.BAD_INPUT)

    def preempt(self, reason: str, kind: StopKind = StopKind.OTHER) -> None:
        """Stop the mission from any thread (signal handler, liveliness callback, test hook); ``kind``
        decides the report's status (see :data:`namo_bt.mission_report.STOP_STATUS`)."""
        if not self._preempt_reason:
            self._preempt_reason = reason
            self._stop_kind = kind
        if self.executive is not None:
            self.executive.preempt(reason)

    # -- backend ----------------------------------------------------------------------------------
    def _start_backend(self, scene: Scene) -> None:
        self.session = backend_session(self.config, lambda why: self.preempt(why, StopKind.BACKEND_LOST), self._say)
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

        c = self.config
        registry = default_registry()   # ObserveWorld / WorldConsistent read the world source (reconciled)
        tree = load_tree(c.tree, registry=registry, substitution=mission_substitution(c), main_tree=c.main_tree)
        self.tree = tree
        self.source = make_world_source(c.perception, self.link, scene)
        self.planning = MissionPlanningService(planner=c.planner, seed=c.seed,
                                               expander=default_expander(params=c.configuration.dependencies)
                                               if c.dependency_expansion else None,
                                               prefer=c.hypothesis, reject=self._reject_input,
                                               pusher=c.plan_pusher or c.pusher,
                                               prune=c.hypothesis is None,
                                               settings=c.configuration.planning)
        assert self.out_dir is not None
        self._jsonl = JsonlSink(self.out_dir / "tree.jsonl")
        sinks: list[Any] = [self._jsonl]
        if self.session.session is not None:
            self._publisher = ZenohSnapshotPublisher(self.session.session, c.robot)
            sinks.append(self._publisher)
        self.recorder = Recorder(self.link)
        self.recorder()
        self.progress = ProgressLine(self) if not c.quiet and not c.verbose else None
        hooks: list[Any] = [self.recorder, SnapshotLogger(sinks, sim_time=self.sim_time),
                            self.session.liveliness_hook(lambda: bool(self._preempt_reason))]
        if self.progress is not None:
            hooks.append(self.progress)
        if c.verbose:
            hooks.append(LiveView(every=10))
        if c.timeout_s is not None:
            hooks.append(WallTimeLimit(c.timeout_s, self.preempt))
        if c.sim_timeout_s is not None:
            hooks.append(SimTimeLimit(c.sim_timeout_s, self.sim_time, self.sim_start, self.preempt))
        hooks += list(c.hooks)
        self.clock = MissionClock(lambda: self.link.last.time if self.link.last is not None else None)
        lockstep = self.link.lockstep
        if c.dry_run:
            sleep, period = DryRunSleep(self.link, tree), self.link.control_period
        else:
            sleep, period = (LockstepSleep(self.link), 1e-6) if lockstep else (time.sleep, self.link.control_period)
        executive = Executive(
            tree, robot=self.link, planning=self.planning, clock=self.clock, sleep=sleep, period_s=period,
            blackboard={K.SCENE: scene, K.GOAL: scene.robot.goal, K.REPLANS: 0, K.LLM_CALLS: 0},
            hooks=hooks, visitors=[self.recorder.visitor(tree)], controller=c.controller, world_source=self.source,
            # lock-step: plan the skills' paths inline, so the world waits for them (reproducible runs)
            push_config=c.configuration.push_config(contact=c.pusher, async_planning=not lockstep),
        )
        return executive

    def _install_signals(self) -> dict[int, Any]:
        """SIGINT / SIGTERM preempt the mission; a second Ctrl-C leaves the tree (main thread only)."""
        if not self.config.handle_signals or threading.current_thread() is not threading.main_thread():
            return {}
        return install_signal_handlers(self._on_signal)

    def _on_signal(self, signum: int, frame: Any) -> None:
        if self._preempt_reason and signum == signal.SIGINT:
            # second Ctrl-C: leave the tree now; once out of it, further ones only wait for the report
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            if self._ticking:
                self._ticking = False
                raise KeyboardInterrupt
            return
        self.preempt(f"{signal.Signals(signum).name} received: stopping", StopKind.SIGNAL)

    def _say(self, text: str) -> None:
        if not self.config.quiet:
            print(f"[run] {text}", file=sys.stderr, flush=True)

    # -- the run -----------------------------------------------------------------------------------
    def run(self) -> MissionReport:
        scene = self._prepare()
        wall0 = time.monotonic()
        previous = self._install_signals()
        outcome, error = self._execute(scene, previous)
        try:
            try:
                self._final_observation()
                self.report = self._make_report(outcome, error, time.monotonic() - wall0)
            finally:
                self._cleanup({})
            self._write_outputs(self.report)
        finally:
            restore_signal_handlers(previous)      # only now: a late Ctrl-C cannot cut the report short
        return self.report

    def _prepare(self) -> Scene:
        """Check the options and the scene, and make the run directory (UserError: nothing started)."""
        c = self.config
        check_options(c)
        scene = c.scene if isinstance(c.scene, Scene) else load_scene(c.scene)
        scene = c.configuration.scene(scene)      # the configuration's planner weights and margin
        self.scene = scene
        check_pushers(c, scene)
        if c.perception == "apriltag":
            untagged = [b.id for b in scene.movable if not b.tags]
            if untagged:
                raise UserError(f"{scene.source}: --perception apriltag needs 'tags:' on every movable box "
                                f"(missing on {', '.join(untagged)})")
        self.out_dir = prepare_output(c, scene)
        return scene

    def _execute(self, scene: Scene, previous: dict[int, Any]) -> tuple[Any, str]:
        """Start the backend, build and tick the tree: (the tree's outcome or None, why there is none)."""
        outcome, error = None, ""
        try:
            self._start_backend(scene)
            self.sim_start = self.sim_time()
            self.executive = self._build_executive(scene)
            self._write_early_report()
            if self._preempt_reason:                       # a signal arrived during start-up
                self.executive.preempt(self._preempt_reason)
            self._say(f"executing {scene.name} (controller {self.config.controller}, perception "
                      f"{self.config.perception}, output {self.out_dir})")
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
            error, self._stop_kind = "SIGINT received twice: stopped", StopKind.SIGNAL
        except Exception as exc:  # noqa: BLE001 - a bug must still stop the robot and the backend
            log.exception("mission aborted")
            error = f"internal error: {type(exc).__name__}: {exc}"
        finally:
            self._shutdown_tree()
        return outcome, error

    def _shutdown_tree(self) -> None:
        if self.executive is not None:
            try:
                self.executive.shutdown()
            except Exception as exc:  # noqa: BLE001
                log.warning("tree shutdown: %s", exc)
        if self.progress is not None:
            self.progress.finish()

    def _write_early_report(self) -> None:
        """A report as soon as the tree exists (status RUNNING), so that no ending leaves none."""
        try:
            early = self._make_report(None, "the mission is still running (or its process was killed)", 0.0)
            early.status = "RUNNING"
            assert self.out_dir is not None
            early.write(self.out_dir / "report.json")
        except Exception as exc:  # noqa: BLE001 - the early report is a safety net, never a failure
            log.warning("early report: %s", exc)

    def _final_observation(self) -> None:
        """Command the robot to stop, then observe once more (for the report)."""
        if self.session is not None:
            self.session.final_observation()
        if self.recorder is not None:
            self.recorder()

    def _cleanup(self, previous: dict[int, Any]) -> None:
        restore_signal_handlers(previous)
        for closer in (self._publisher, self._jsonl):
            if closer is not None:
                try:
                    closer.close()
                except Exception as exc:  # noqa: BLE001
                    log.warning("closing %s: %s", type(closer).__name__, exc)
        if self.session is not None:
            self.session.stop(self.out_dir)

    # -- report -------------------------------------------------------------------------------------
    def _make_report(self, outcome: Any, error: str, wall: float) -> MissionReport:
        return build_report(facts_of(self, outcome, error, wall))

    def _write_outputs(self, report: MissionReport) -> None:
        assert self.out_dir is not None and self.scene is not None
        traj = self.recorder.trajectory if self.recorder is not None else Trajectory()
        write_outputs(report, self.out_dir, self.scene, traj, list(getattr(self.planning, "plans", []) or []),
                      self.config)


def run_mission(config: MissionConfig) -> MissionReport:
    """Run one mission (see :class:`Mission`)."""
    return Mission(config).run()
