"""The task registry. `get_task("metaworld/reach-v3")` returns a `TaskSpec`.

Built-in families register on first use; other packages register theirs through the entry-point
group `benchmark.tasks` (the entry point names a module whose import calls `register_task`).
"""

from __future__ import annotations

from algorithms.plugins import Registry
from benchmark.tasks.base import Reference, Score, TaskSpec

__all__ = ["TASKS", "Reference", "Score", "TaskSpec", "get_task", "register_task", "task_names"]

TASKS: Registry[TaskSpec] = Registry(
    "task",
    "benchmark.tasks",
    # Modules that register the built-in task families when imported.
    builtin_modules=(
        "benchmark.tasks.gym_tasks",
        "benchmark.tasks.metaworld_tasks",
        "benchmark.tasks.reskill",
        "benchmark.tasks.robosuite",
    ),
)


def register_task(spec: TaskSpec) -> TaskSpec:
    """Add a task to the registry (call at import time of the module defining it)."""
    return TASKS.add(spec.name, spec)


def get_task(name: str) -> TaskSpec:
    return TASKS.get(name)


def task_names() -> list[str]:
    return TASKS.names()
