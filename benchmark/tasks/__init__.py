"""The task registry. `get_task("metaworld/reach-v3")` returns a `TaskSpec`.

Built-in families register on first use; other packages register theirs through the entry-point
group `benchmark.tasks` (the entry point names a module whose import calls `register_task`).
"""

from __future__ import annotations

from benchmark.registry import Registry, import_module
from benchmark.tasks.base import Reference, Score, TaskSpec

__all__ = ["TASKS", "Reference", "Score", "TaskSpec", "get_task", "register_task", "task_names"]

TASKS: Registry[TaskSpec] = Registry("task", "benchmark.tasks")

# Modules that register the built-in task families when imported.
_BUILTIN_FAMILIES = (
    "benchmark.tasks.gym_tasks",
    "benchmark.tasks.metaworld_tasks",
    "benchmark.tasks.reskill",
    "benchmark.tasks.robosuite",
)
_builtins_loaded = False


def _load_builtins() -> None:
    global _builtins_loaded
    if not _builtins_loaded:
        for module in _BUILTIN_FAMILIES:
            import_module(module)
        _builtins_loaded = True  # only once all imported: a failed import is retried, not hidden


def register_task(spec: TaskSpec) -> TaskSpec:
    """Add a task to the registry (call at import time of the module defining it)."""
    return TASKS.add(spec.name, spec)


def get_task(name: str) -> TaskSpec:
    _load_builtins()
    return TASKS.get(name)


def task_names() -> list[str]:
    _load_builtins()
    return TASKS.names()
