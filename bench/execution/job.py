"""What the executor runs: a Job (one kind of work, e.g. benchmark trials) split into Tasks
(one object each) made of units (one trial or one image each).

A worker calls `setup()` once (load the policy), `open(task)` once per object (build its
models, reused across its units) and `run(ctx, task, unit)` per unit. A unit's result must
be a function of the job's config, the task and the unit alone: never of the worker, of what
ran before it, or of how many workers there are. That is what makes a run's files the same
for any number of workers and any backend.
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass, field
from typing import Any, Protocol


@dataclass(frozen=True)
class Task:
    key: str  # the object's id: unique within a run
    payload: Any  # what open() needs (an ObjectSpec); must pickle
    units: tuple[Hashable, ...]  # e.g. the poses still to run, in canonical order


@dataclass
class UnitResult:
    record: dict  # the line for the run folder's records file (deterministic)
    extra: dict | None = None  # the line for its side file (timings: not deterministic)
    messages: list[str] = field(default_factory=list)  # shown above the progress bar


class Job(Protocol):
    name: str  # for progress bars ("centroid on ycb")

    def setup(self) -> None: ...

    def open(self, task: Task) -> Any: ...

    def run(self, ctx: Any, task: Task, unit: Hashable) -> UnitResult: ...

    def crashed(self, task: Task, unit: Hashable, detail: str) -> UnitResult: ...

    # Optional, in the parent: answer requests workers made with backends.ask_parent(),
    # all those that arrived together at once (TrialJob: plans from one shared policy).
    # def serve(self, payloads: list[Any]) -> list[Any]: ...
