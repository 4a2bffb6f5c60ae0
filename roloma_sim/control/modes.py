"""Teleop / autonomous mode switching (pure logic: no clocks, no ROS, no MuJoCo).

Rules (paper Section 4.1):
- The robot starts in `teleop` (configurable): the arm is parked and the joystick drives the base.
- A task start switches to `autonomous`: the planned motion runs, joystick input is ignored (counted).
- Completion (the last sample of the trajectory applied and held for `complete_after` s), failure
  (e.g. the robot fell or the reference stream died) or an abort switch back to `teleop`.
- A plain request for `autonomous` (no task) is allowed; a request for `teleop` while a task runs
  aborts it.
- References from outside are only accepted in `autonomous`; in `teleop` the first sample (index 0) of
  a new trajectory starts a task implicitly if `auto_start_on_reference` (else it is refused).

`ModeManager` records every transition (`history`) and calls `on_change(transition)` listeners; the
simulator reacts (release the grasp, hand control to the gait, ...).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

TELEOP = "teleop"
AUTONOMOUS = "autonomous"
MODES = (TELEOP, AUTONOMOUS)


@dataclass
class Transition:
    t: float
    old: str
    new: str
    reason: str
    task_id: str = ""


@dataclass
class TaskState:
    task_id: str
    started: float
    last_index: int = -1
    count: int = 0
    done_at: float | None = None        # time the last sample was applied
    outcome: str = "running"            # running | completed | failed | aborted


@dataclass
class ModeManager:
    initial: str = TELEOP
    complete_after: float | None = 0.3
    auto_start_on_reference: bool = True
    mode: str = field(init=False)
    task: TaskState | None = field(init=False, default=None)
    history: list[Transition] = field(init=False, default_factory=list)
    counters: dict = field(init=False, default_factory=lambda: {
        "joystick_ignored": 0, "joystick_accepted": 0, "references_refused": 0, "tasks_started": 0,
        "tasks_completed": 0, "tasks_failed": 0, "tasks_aborted": 0})
    last_task: TaskState | None = field(init=False, default=None)
    listeners: list[Callable[[Transition], None]] = field(init=False, default_factory=list)

    def __post_init__(self) -> None:
        if self.initial not in MODES:
            raise ValueError(f"mode '{self.initial}' unknown (modes: {MODES})")
        self.mode = self.initial

    @classmethod
    def from_config(cls, cfg) -> "ModeManager":
        """From config/controller.yaml `modes` (`roloma_sim.control.settings.Modes`)."""
        return cls(initial=cfg.initial, complete_after=cfg.complete_after,
                   auto_start_on_reference=cfg.auto_start_on_reference)

    # ---- internals ----------------------------------------------------------------------------------------
    def _switch(self, t: float, new: str, reason: str) -> Transition | None:
        if new == self.mode:
            return None
        tr = Transition(t, self.mode, new, reason, self.task.task_id if self.task else "")
        self.mode = new
        self.history.append(tr)
        for cb in list(self.listeners):
            cb(tr)
        return tr

    def _end_task(self, t: float, outcome: str, reason: str) -> Transition | None:
        if self.task is not None:
            self.task.outcome = outcome
            self.counters[f"tasks_{outcome}"] += 1
            self.last_task = self.task
        tr = self._switch(t, TELEOP, reason)
        self.task = None
        return tr

    # ---- requests -------------------------------------------------------------------------------------------
    def request(self, mode: str, t: float, reason: str = "requested") -> tuple[bool, str]:
        """Operator request for a mode. Teleop while a task runs = abort."""
        if mode not in MODES:
            return False, f"unknown mode '{mode}' (modes: {', '.join(MODES)})"
        if mode == self.mode:
            return True, f"already {mode}"
        if mode == TELEOP:
            if self.task is not None:
                self._end_task(t, "aborted", f"{reason}: task '{self.task.task_id}' aborted")
            else:
                self._switch(t, TELEOP, reason)
            return True, "teleop"
        self._switch(t, AUTONOMOUS, reason)
        return True, "autonomous"

    def start_task(self, task_id: str, t: float, count: int = 0) -> tuple[bool, str]:
        """A task starts: autonomous mode. Refused while another task runs."""
        if self.task is not None and self.task.outcome == "running":
            if self.task.task_id == task_id:
                return True, f"task '{task_id}' already running"
            return False, f"task '{self.task.task_id}' is running; abort it first"
        self.task = TaskState(task_id or "task", t, count=count)
        self.counters["tasks_started"] += 1
        if self.mode == AUTONOMOUS:
            self.history.append(Transition(t, AUTONOMOUS, AUTONOMOUS, f"task '{self.task.task_id}' started",
                                           self.task.task_id))
        else:
            self._switch(t, AUTONOMOUS, f"task '{self.task.task_id}' started")
        return True, f"task '{self.task.task_id}' started"

    def abort(self, t: float, reason: str = "abort requested") -> tuple[bool, str]:
        if self.task is None and self.mode == TELEOP:
            return False, "nothing to abort (teleop, no task)"
        if self.task is None:
            self._switch(t, TELEOP, reason)
        else:
            self._end_task(t, "aborted", reason)
        return True, "aborted"

    def fail(self, t: float, reason: str) -> Transition | None:
        """The running task (or autonomous mode) failed: back to teleop."""
        if self.mode == TELEOP and self.task is None:
            return None
        return self._end_task(t, "failed", reason)

    # ---- inputs -----------------------------------------------------------------------------------------------
    def accept_joystick(self) -> bool:
        """True if joystick commands drive the robot now; counts ignored ones."""
        if self.mode == TELEOP:
            self.counters["joystick_accepted"] += 1
            return True
        self.counters["joystick_ignored"] += 1
        return False

    def accept_reference(self, index: int, count: int, trajectory_id: str, t: float) -> tuple[bool, str]:
        """May an external reference sample be used now? May start a task (index 0 in teleop)."""
        if self.mode == AUTONOMOUS:
            if self.task is None and index == 0 and trajectory_id:
                self.start_task(trajectory_id, t, count)
            elif (self.task is not None and index == 0 and trajectory_id
                  and trajectory_id != self.task.task_id and self.task.last_index >= 0):
                # a new trajectory replaces a running one
                self.task.outcome = "aborted"
                self.counters["tasks_aborted"] += 1
                self.task = None
                self.start_task(trajectory_id, t, count)
            return True, ""
        if self.auto_start_on_reference and index == 0:
            self.start_task(trajectory_id or "stream", t, count)
            return True, ""
        self.counters["references_refused"] += 1
        return False, "teleop mode: references are only accepted in autonomous mode (start a task first)"

    def on_applied(self, index: int, count: int, trajectory_id: str, t: float) -> None:
        """The controller applied sample `index` of `count`: track progress towards completion."""
        task = self.task
        if task is None:
            return
        task.last_index = max(task.last_index, int(index))
        if count:
            task.count = int(count)
        if task.count and index >= task.count - 1 and task.done_at is None:
            task.done_at = t

    def update(self, t: float, fallen: bool = False, stream_dead: bool = False) -> Transition | None:
        """Periodic check: completion, failure. Returns the transition made, if any."""
        if self.task is None:
            if fallen and self.mode == AUTONOMOUS:
                return self._switch(t, TELEOP, "robot fell")
            return None
        if fallen:
            return self._end_task(t, "failed", "robot fell")
        if self.task.done_at is not None and self.complete_after is not None \
                and t - self.task.done_at >= self.complete_after:
            return self._end_task(t, "completed", f"task '{self.task.task_id}' completed")
        if stream_dead and self.task.done_at is None and self.task.last_index >= 0:
            return self._end_task(t, "failed", "reference stream stopped before the end of the trajectory")
        return None

    def summary(self) -> dict:
        return {"mode": self.mode, "task": self.task.task_id if self.task else "",
                "last_outcome": self.last_task.outcome if self.last_task else "", **self.counters}
