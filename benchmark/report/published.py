"""Published reference numbers on our score axis, for the figures and the references table."""

from __future__ import annotations

from benchmark.report import figures as fig
from benchmark.report.load import TaskInfo
from benchmark.tasks.base import Reference


def reference_total_steps(ref: Reference) -> int | None:
    """A reference's env steps over all its workers (per worker × workers if only that is given)."""
    if ref.env_steps is not None:
        return ref.env_steps
    if ref.env_steps_per_worker is not None and ref.workers is not None:
        return ref.env_steps_per_worker * ref.workers
    return None


def reference_value(info: TaskInfo, metric: str, value: float) -> float | None:
    """A published number on the task's score axis.

    Args:
        info: the task.
        metric: what the number is (`return` or `success`).
        value: the published number.

    Returns:
        The number as our score of the task, or None where it is not comparable (another
        metric than the task is scored by).
    """
    if info.score is None:
        return value if metric == "return" else None
    if info.score.kind != metric:
        return None
    if metric == "return":
        return info.score.normalise(value, 0.0)
    return info.score.normalise(0.0, value)


def reference_lines(info: TaskInfo, measure: str) -> list[fig.ReferenceLine]:
    """The task's comparable published numbers of one measure (`eval` or `training`), to draw."""
    lines = []
    for ref in info.references:
        if ref.measure != measure:
            continue
        value = reference_value(info, ref.metric, ref.value)
        if value is not None:
            label = f"{ref.algorithm}: {ref.source}"
            lines.append(fig.ReferenceLine(label, value, reference_total_steps(ref)))
    return lines
