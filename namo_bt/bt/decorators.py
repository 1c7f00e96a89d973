"""Control and decorator nodes available in tree files, with BehaviorTree.CPP v4 names and semantics.

Controls: ``Sequence`` / ``Fallback`` (with memory: a RUNNING child is resumed, earlier children are
not re-ticked), ``ReactiveSequence`` / ``ReactiveFallback`` (no memory: every tick restarts from the first
child, halting a running later child when an earlier one changes outcome), ``Parallel``
(``success_count`` / ``failure_count`` thresholds, -1 = all children), ``IfThenElse``.
Decorators: ``Timeout``, ``RetryUntilSuccessful`` (alias ``Retry``), ``RateLimitedReplan``, ``Inverter``, ``ForceSuccess``,
``ForceFailure``, ``ForEachRelocation``, ``ForEachSegment``. Leaves: ``AlwaysSuccess``, ``AlwaysFailure``,
``IsOnSegmentFace``.
Time is read from the ``clock`` passed to ``tree.setup(clock=...)`` (default :func:`time.monotonic`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from typing import Any

import py_trees
from py_trees.common import Status

from namo_bt.bt.ports import PortBinding, in_port, out_port
from namo_bt.bt.registry import ACTION, CONDITION, CONTROL, DECORATOR, NodeType, Registry
from namo_bt.bt.safety import guarded
from namo_bt.segments import relocation_segments

Behaviour = py_trees.behaviour.Behaviour


class ClockMixin:
    """Reads the executive's clock given to ``setup(clock=...)``."""

    clock: Callable[[], float] = time.monotonic

    def setup(self, **kwargs: Any) -> None:
        self.clock = kwargs.get("clock") or time.monotonic


class Parallel(py_trees.composites.Composite):
    """Tick all children each tick; SUCCESS once ``success_count`` succeeded, FAILURE once
    ``failure_count`` failed (or success became unreachable); finished children are not re-ticked;
    the remaining running children are halted when the parallel finishes."""

    def __init__(self, name: str, children: list[Behaviour], success_count: int, failure_count: int):
        super().__init__(name, children)
        self.success_count = success_count
        self.failure_count = failure_count

    def _thresholds(self) -> tuple[int, int]:
        n = len(self.children)
        s = n if self.success_count < 0 else self.success_count
        f = n if self.failure_count < 0 else self.failure_count
        return s, f

    def tick(self) -> Iterator[Behaviour]:
        if self.status != Status.RUNNING:
            for child in self.children:
                if child.status != Status.INVALID:
                    child.stop(Status.INVALID)
            self.initialise()
        for child in self.children:
            if self.status == Status.RUNNING and child.status in (Status.SUCCESS, Status.FAILURE):
                continue
            yield from child.tick()
        need_s, need_f = self._thresholds()
        ok = sum(c.status == Status.SUCCESS for c in self.children)
        bad = sum(c.status == Status.FAILURE for c in self.children)
        if ok >= need_s:
            new = Status.SUCCESS
        elif bad >= need_f or len(self.children) - bad < need_s:
            new = Status.FAILURE
        else:
            new = Status.RUNNING
        if new != Status.RUNNING:
            for child in self.children:
                if child.status == Status.RUNNING:
                    child.stop(Status.INVALID)
            self.stop(new)
        self.status = new
        yield self


class IfThenElse(py_trees.composites.Composite):
    """Children: condition, then, [else]. The condition is ticked until it finishes, then the chosen
    branch decides the outcome (no else branch: FAILURE when the condition fails)."""

    def __init__(self, name: str, children: list[Behaviour]):
        super().__init__(name, children)
        self.branch: Behaviour | None = None

    def tick(self) -> Iterator[Behaviour]:
        if self.status != Status.RUNNING:
            for child in self.children:
                if child.status != Status.INVALID:
                    child.stop(Status.INVALID)
            self.branch = None
            self.initialise()
        if self.branch is None:
            cond = self.children[0]
            yield from cond.tick()
            if cond.status == Status.RUNNING:
                self.status = Status.RUNNING
                yield self
                return
            if cond.status == Status.SUCCESS:
                self.branch = self.children[1]
            elif len(self.children) > 2:
                self.branch = self.children[2]
            else:
                self.stop(Status.FAILURE)
                yield self
                return
        yield from self.branch.tick()
        if self.branch.status == Status.RUNNING:
            self.status = Status.RUNNING
        else:
            self.stop(self.branch.status)
        yield self

    def stop(self, new_status: Status = Status.INVALID) -> None:
        if new_status == Status.INVALID:
            self.branch = None
        super().stop(new_status)


class Timeout(ClockMixin, py_trees.decorators.Decorator):
    """FAILURE (halting the child) when the child is still RUNNING ``msec`` after it started."""

    def __init__(self, name: str, child: Behaviour, msec: int):
        super().__init__(name, child)
        self.msec = msec
        self.started = 0.0

    def initialise(self) -> None:
        self.started = self.clock()

    def update(self) -> Status:
        status = self.decorated.status
        if status == Status.RUNNING and (self.clock() - self.started) * 1000.0 >= self.msec:
            self.feedback_message = f"timed out after {self.msec} ms"
            return Status.FAILURE
        return status


class Retry(py_trees.decorators.Decorator):
    """Restart a failed child until it succeeds, at most ``num_attempts`` activations in all
    (RUNNING while retrying; FAILURE when the last attempt failed)."""

    def __init__(self, name: str, child: Behaviour, num_attempts: int):
        super().__init__(name, child)
        self.num_attempts = num_attempts
        self.attempts = 0

    def initialise(self) -> None:
        self.attempts = 0

    def update(self) -> Status:
        status = self.decorated.status
        if status != Status.FAILURE:
            return status
        self.attempts += 1
        if self.attempts >= self.num_attempts:
            self.feedback_message = f"failed {self.attempts} attempt(s)"
            return Status.FAILURE
        self.feedback_message = f"retrying ({self.attempts}/{self.num_attempts} failed)"
        return Status.RUNNING


class RateLimitedReplan(ClockMixin, py_trees.decorators.Decorator):
    """Replanning guard: when the child (observe → plan → execute) fails, restart it — at most
    ``max_replans`` times per activation and no sooner than ``min_interval_ms`` after the previous
    (re)start (RUNNING while waiting). The replan count is written to ``replans``. FAILURE once the
    budget is spent: a clean mission failure instead of an endless loop."""

    def __init__(self, name: str, child: Behaviour, ports: PortBinding):
        super().__init__(name, child)
        self.ports = ports
        self.max_replans = int(ports.get("max_replans"))
        self.min_interval_s = float(ports.get("min_interval_ms")) / 1000.0
        self.count = 0
        self.last_start = 0.0
        self.waiting = False

    def initialise(self) -> None:
        self.count = 0
        self.waiting = False
        self.last_start = self.clock()
        self.ports.set("replans", 0)

    def tick(self) -> Iterator[Behaviour]:
        if self.waiting and self.status == Status.RUNNING:
            # the failed child is not re-ticked while the rate limit holds
            if self.clock() - self.last_start < self.min_interval_s:
                yield self
                return
            self.waiting = False
            self.last_start = self.clock()
            self.count += 1
            self.ports.set("replans", self.count)
        yield from super().tick()

    def update(self) -> Status:
        status = self.decorated.status
        if status != Status.FAILURE:
            return status
        if self.count >= self.max_replans:
            self.feedback_message = f"giving up after {self.count} replan(s)"
            return Status.FAILURE
        self.decorated.stop(Status.INVALID)
        if self.clock() - self.last_start < self.min_interval_s:
            self.waiting = True
            self.feedback_message = "waiting for the replan rate limit"
            return Status.RUNNING
        self.last_start = self.clock()
        self.count += 1
        self.ports.set("replans", self.count)
        self.feedback_message = f"replan {self.count}/{self.max_replans}"
        return Status.RUNNING


class Inverter(py_trees.decorators.Decorator):
    """SUCCESS <-> FAILURE; RUNNING passes through."""

    def update(self) -> Status:
        s = self.decorated.status
        return {Status.SUCCESS: Status.FAILURE, Status.FAILURE: Status.SUCCESS}.get(s, s)


class ForceSuccess(py_trees.decorators.Decorator):
    """SUCCESS when the child finishes either way; RUNNING passes through."""

    def update(self) -> Status:
        return Status.RUNNING if self.decorated.status == Status.RUNNING else Status.SUCCESS


class ForceFailure(py_trees.decorators.Decorator):
    """FAILURE when the child finishes either way; RUNNING passes through."""

    def update(self) -> Status:
        return Status.RUNNING if self.decorated.status == Status.RUNNING else Status.FAILURE


class ForEach(py_trees.decorators.Decorator):
    """Run the child once per item of a list, in order (subclasses say where the list comes from).

    Writes the current item to the ``item_port`` output and its position to ``index`` before the child
    is ticked for it. SUCCESS after the child succeeded for every item (immediately for an empty list);
    FAILURE as soon as the child fails for one item; RUNNING otherwise.
    """

    item_port = "item"
    noun = "item"

    def __init__(self, name: str, child: Behaviour, ports: PortBinding):
        super().__init__(name, child)
        self.ports = ports
        self.items: list = []
        self.index = 0

    def read_items(self) -> list:
        raise NotImplementedError

    def _publish(self) -> None:
        self.ports.set(self.item_port, self.items[self.index])
        self.ports.set("index", self.index)
        self.feedback_message = f"{self.noun} {self.index + 1}/{len(self.items)}"

    def initialise(self) -> None:
        self.items = self.read_items()
        self.index = 0
        if self.items:
            self._publish()

    def tick(self) -> Iterator[Behaviour]:
        if self.status != Status.RUNNING:
            self.initialise()
            if not self.items:
                self.feedback_message = f"no {self.noun}s"
                self.stop(Status.SUCCESS)
                yield self
                return
        elif self.decorated.status == Status.SUCCESS:
            # the child finished the previous item last tick (its statuses stayed visible to the tree log
            # and replay until now): reset it for the next item
            self.decorated.stop(Status.INVALID)
        yield from self.decorated.tick()
        new = self.update()
        if new != Status.RUNNING:
            self.stop(new)
        self.status = new
        yield self

    def update(self) -> Status:
        status = self.decorated.status
        if status == Status.FAILURE:
            self.feedback_message = ""      # the failed child's reason is the one to report
        if status != Status.SUCCESS:
            return status
        self.index += 1
        if self.index >= len(self.items):
            return Status.SUCCESS
        self._publish()
        return Status.RUNNING


class ForEachRelocation(ForEach):
    """Run the child once per planned relocation, in order.

    Blackboard: reads ``relocations`` (list, execution order); writes ``relocation`` (the current
    item) and ``relocation_index`` before the child is ticked for it. SUCCESS after the child succeeded
    for every item (immediately for an empty list); FAILURE as soon as the child fails for one item;
    RUNNING otherwise.
    """

    item_port = "relocation"
    noun = "relocation"

    def read_items(self) -> list:
        return list(self.ports.get("relocations", None) or [])


class ForEachSegment(ForEach):
    """Run the child once per face segment of the current relocation, in order
    (:func:`namo_bt.segments.relocation_segments`: the planned segments, or one online segment).

    Blackboard: reads ``relocation``; writes ``segment`` (a :class:`~namo_bt.segments.FaceSegment`) and
    ``segment_index`` before the child is ticked for it. SUCCESS after the child succeeded for every
    segment; FAILURE as soon as it fails for one; RUNNING otherwise. The child typically switches contact
    onto the segment's face when the pusher is on another one, then pushes the segment.
    """

    item_port = "segment"
    noun = "segment"

    def read_items(self) -> list:
        relocation = self.ports.get("relocation", None)
        return [] if relocation is None else relocation_segments(relocation)


class IsOnSegmentFace(Behaviour):
    """Condition: SUCCESS when the pusher's ``contact_mode`` is on the ``segment``'s face (for an online
    segment: when there is any contact), else FAILURE (a contact switch is due)."""

    def __init__(self, name: str, ports: PortBinding):
        super().__init__(name)
        self.ports = ports

    def update(self) -> Status:
        segment, mode = self.ports.get("segment", None), self.ports.get("contact_mode", None)
        if mode is None:
            self.feedback_message = "no contact"
            return Status.FAILURE
        face = getattr(segment, "face", None)
        if face is None or mode.face == face:
            self.feedback_message = f"on {mode}"
            return Status.SUCCESS
        self.feedback_message = f"on the {mode.face} face, segment on the {face} face"
        return Status.FAILURE


class AlwaysSuccess(Behaviour):
    """Leaf: SUCCESS."""

    def __init__(self, name: str, ports: PortBinding | None = None):
        super().__init__(name)

    def update(self) -> Status:
        return Status.SUCCESS


class AlwaysFailure(Behaviour):
    """Leaf: FAILURE."""

    def __init__(self, name: str, ports: PortBinding | None = None):
        super().__init__(name)

    def update(self) -> Status:
        return Status.FAILURE


def _control(build: Callable[[str, PortBinding, list[Behaviour]], Behaviour]) -> Any:
    return lambda node_type, name, ports, children: build(name, ports, children)


def register(registry: Registry) -> None:
    """Add every control, decorator and built-in leaf to ``registry``."""
    seq, sel = guarded(py_trees.composites.Sequence), guarded(py_trees.composites.Selector)
    many = {"min_children": 1, "max_children": None}
    one = {"min_children": 1, "max_children": 1}
    add = registry.add_type
    add(NodeType("Sequence", CONTROL, doc="children in order, with memory", **many),
        _control(lambda n, p, c: seq(n, memory=True, children=c)))
    add(NodeType("ReactiveSequence", CONTROL, doc="children in order, re-ticked from the first every tick", **many),
        _control(lambda n, p, c: seq(n, memory=False, children=c)))
    add(NodeType("Fallback", CONTROL, doc="first child that does not fail, with memory", **many),
        _control(lambda n, p, c: sel(n, memory=True, children=c)))
    add(NodeType("ReactiveFallback", CONTROL, doc="first child that does not fail, re-evaluated every tick", **many),
        _control(lambda n, p, c: sel(n, memory=False, children=c)))
    add(NodeType("Parallel", CONTROL, (
        in_port("success_count", "int", -1, "children that must succeed (-1: all)", minimum=-1),
        in_port("failure_count", "int", 1, "children whose failure fails the node (-1: all)", minimum=-1),
    ), "tick all children; threshold policies", **many),
        _control(lambda n, p, c: guarded(Parallel)(n, c, p.get("success_count"), p.get("failure_count"))))
    add(NodeType("IfThenElse", CONTROL, doc="condition, then-branch, optional else-branch",
                 min_children=2, max_children=3),
        _control(lambda n, p, c: guarded(IfThenElse)(n, c)))
    add(NodeType("Timeout", DECORATOR, (in_port("msec", "int", doc="time limit (ms)", minimum=0),),
                 "FAILURE when the child runs longer than msec", **one),
        _control(lambda n, p, c: guarded(Timeout)(n, c[0], p.get("msec"))))
    for retry_id in ("RetryUntilSuccessful", "Retry"):  # BT.CPP v4 name, and a short alias
        add(NodeType(retry_id, DECORATOR, (in_port("num_attempts", "int", doc="activations in all", minimum=1),),
                     "restart a failed child up to num_attempts times", **one),
            _control(lambda n, p, c: guarded(Retry)(n, c[0], p.get("num_attempts"))))
    add(NodeType("RateLimitedReplan", DECORATOR, (
        in_port("max_replans", "int", 3, "replans allowed per activation", minimum=0),
        in_port("min_interval_ms", "int", 0, "minimum time between (re)starts (ms)", minimum=0),
        out_port("replans", "int", "{replans}", "replan counter"),
    ), "restart a failed child (replanning), bounded and rate limited", **one),
        _control(lambda n, p, c: guarded(RateLimitedReplan)(n, c[0], p)))
    add(NodeType("Inverter", DECORATOR, doc="swap SUCCESS and FAILURE", **one),
        _control(lambda n, p, c: guarded(Inverter)(n, c[0])))
    add(NodeType("ForceSuccess", DECORATOR, doc="SUCCESS when the child finishes", **one),
        _control(lambda n, p, c: guarded(ForceSuccess)(n, c[0])))
    add(NodeType("ForceFailure", DECORATOR, doc="FAILURE when the child finishes", **one),
        _control(lambda n, p, c: guarded(ForceFailure)(n, c[0])))
    _register_iteration(registry)
    add(NodeType("AlwaysSuccess", ACTION, doc="SUCCESS"), _control(lambda n, p, c: guarded(AlwaysSuccess)(n)))
    add(NodeType("AlwaysFailure", ACTION, doc="FAILURE"), _control(lambda n, p, c: guarded(AlwaysFailure)(n)))


def _register_iteration(registry: Registry) -> None:
    """The per-item decorators (relocations, face segments) and the segment-face condition."""
    one = {"min_children": 1, "max_children": 1}
    add = registry.add_type
    add(NodeType("ForEachRelocation", DECORATOR, (
        in_port("relocations", "list[Relocation]", "{relocations}", "relocations in execution order"),
        out_port("relocation", "Relocation", "{relocation}", "current relocation"),
        out_port("index", "int", "{relocation_index}", "current index"),
    ), "run the child once per planned relocation", **one),
        _control(lambda n, p, c: guarded(ForEachRelocation)(n, c[0], p)))
    add(NodeType("ForEachSegment", DECORATOR, (
        in_port("relocation", "Relocation", "{relocation}", "the relocation being executed"),
        out_port("segment", "FaceSegment", "{segment}", "current face segment"),
        out_port("index", "int", "{segment_index}", "current segment index"),
    ), "run the child once per face segment of the relocation", **one),
        _control(lambda n, p, c: guarded(ForEachSegment)(n, c[0], p)))
    add(NodeType("IsOnSegmentFace", CONDITION, (
        in_port("segment", "FaceSegment", "{segment}", "the face segment to push"),
        in_port("contact_mode", "ContactMode", "{contact_mode}", "the pusher's current contact mode"),
    ), "SUCCESS when the contact mode is on the segment's face"),
        _control(lambda n, p, c: guarded(IsOnSegmentFace)(n, p)))
