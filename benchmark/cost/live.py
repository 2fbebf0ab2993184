"""The live display's model: the cells a launch runs with their predictions, and the time left
from the predictions corrected by the measured speed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from benchmark.artifacts.store import ArtifactStore
from benchmark.cost.estimate import estimate_suite
from benchmark.cost.schedule import schedule_makespan
from benchmark.resolved import ResolvedRun


@dataclass(frozen=True)
class PlannedCell:
    """A cell a launch will run, as the live display tracks it."""

    name: str
    steps: int
    """Its env-step budget."""
    seconds: float | None = None
    """Predicted wall seconds on one core (None: unknown until measured)."""


def planned_work(
    cells: Sequence[ResolvedRun], results: Path, store: ArtifactStore, workers: int
) -> list[PlannedCell]:
    """The cells to run with their predicted wall seconds (on an idle machine: the display
    corrects them by the measured speed), from cached probes and finished runs only (no probe
    runs: a launch starts at once).

    Args:
        cells: the cells the launch will run.
        results: the results folder.
        store: the artifact store.
        workers: parallel runs.

    Returns:
        One `PlannedCell` per cell, in order.
    """
    seconds: dict[str, float | None] = {}
    try:
        estimate = estimate_suite(cells, results, store, workers, probe=False)
        share = estimate.core_share(idle=True)
        for c in estimate.cells:
            seconds[c.cell.folder_name] = None if c.seconds is None else c.seconds / share
    except Exception:  # an estimate must never stop a launch
        seconds = {}
    return [PlannedCell(c.folder_name, c.budget, seconds.get(c.folder_name)) for c in cells]


@dataclass(frozen=True)
class RunningCell:
    """A running cell as the display sees it."""

    steps: int
    budget: int
    steps_per_s: float
    """Its measured rate since its start (0 until known)."""
    elapsed_s: float
    predicted_s: float | None


def speed_factor(
    finished: Sequence[tuple[float, float | None]], running: Sequence[RunningCell]
) -> float | None:
    """Measured over predicted seconds, from finished and running cells with a prediction.

    Args:
        finished: (measured seconds, predicted seconds) of each finished cell.
        running: the running cells.

    Returns:
        The factor, or None while nothing predicted has been measured.
    """
    measured = predicted = 0.0
    for actual, guess in finished:
        if guess:
            measured, predicted = measured + actual, predicted + guess
    for r in running:
        if r.predicted_s and r.steps_per_s > 0 and r.steps > 0:
            measured += r.elapsed_s + (r.budget - r.steps) / r.steps_per_s
            predicted += r.predicted_s
    return measured / predicted if predicted > 0 else None


def remaining_seconds(
    running: Sequence[RunningCell],
    queued: Sequence[PlannedCell],
    finished: Sequence[tuple[float, float | None]],
    workers: int,
) -> float | None:
    """Wall seconds until the launch is done: the model's predictions corrected by the measured
    speed, the running cells at their measured rates, the queued ones greedily over the workers.

    Args:
        running: the running cells.
        queued: cells not started yet, in the order they will start.
        finished: (measured, predicted seconds) of the cells finished in this launch.
        workers: parallel runs.

    Returns:
        Seconds, or None when nothing measured or predicted tells the rate yet.
    """
    factor = speed_factor(finished, running) or 1.0
    measured_rates = [r.steps_per_s for r in running if r.steps_per_s > 0 and r.steps > 0]
    mean_rate = sum(measured_rates) / len(measured_rates) if measured_rates else None

    def left_of(steps: int, budget: int, rate: float, predicted: float | None) -> float | None:
        if rate > 0 and steps > 0:
            return (budget - steps) / rate
        if predicted is not None:
            return predicted * factor * (1 - steps / max(budget, 1))
        return budget / mean_rate if mean_rate else None

    busy = [left_of(r.steps, r.budget, r.steps_per_s, r.predicted_s) for r in running]
    later = [left_of(0, q.steps, 0.0, q.seconds) for q in queued]
    if any(b is None for b in busy) or any(q is None for q in later):
        return None
    return schedule_makespan(
        [q for q in later if q is not None], workers, [b for b in busy if b is not None]
    )
