"""The dry-run's report of an estimate (`describe`), and durations and counts for people."""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

from benchmark.artifacts.store import MANIFEST
from benchmark.cost.builds import Build
from benchmark.cost.estimate import CellEstimate, SuiteEstimate


def format_duration(seconds: float | None) -> str:
    """A duration for people: '45 s', '12 min', '3.4 h', '2.1 days'; '?' when unknown."""
    if seconds is None or not math.isfinite(seconds):
        return "?"
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 90 * 60:
        return f"{seconds / 60:.0f} min"
    if seconds < 48 * 3600:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.1f} days"


def counted(n: int, noun: str) -> str:
    """'1 cell', '3 cells' (a noun whose plural adds an s)."""
    return f"{n:,} {noun}" if n == 1 else f"{n:,} {noun}s"


def describe(estimate: SuiteEstimate, results: Path | None = None) -> str:
    """The dry-run's report: per algorithm, per (algorithm, task) rates, the artifacts, the wall
    time; or that nothing is left to do.

    Args:
        estimate: the suite's estimate.
        results: the results folder (named in the report).

    Returns:
        Text (lines).
    """
    if not estimate.todo:
        where = f" in {results}" if results is not None else ""
        return f"nothing is left to do: all {len(estimate.cells)} cells are done{where}"
    sections = (
        _algorithm_lines(estimate),
        _rate_lines(estimate),
        _artifact_lines(estimate),
        _total_lines(estimate),
    )
    return "\n\n".join("\n".join(section) for section in sections)


def _algorithm_lines(estimate: SuiteEstimate) -> list[str]:
    """Per algorithm: cells, done, env steps and CPU time left."""
    by_algorithm: dict[str, list[CellEstimate]] = defaultdict(list)
    for c in estimate.cells:
        by_algorithm[c.cell.algorithm].append(c)
    lines = [f"{'algorithm':<26} {'cells':>5} {'done':>5} {'env steps left':>15} {'CPU time':>10}"]
    for algorithm, group in by_algorithm.items():
        left = [c for c in group if not c.done]
        steps = sum(c.cell.budget - c.resume_step for c in left)
        unknown = sum(1 for c in left if c.seconds is None)
        shown = format_duration(sum(c.seconds or 0.0 for c in left)) + (
            f" (+{unknown} ?)" if unknown else ""
        )
        lines.append(
            f"{algorithm:<26} {len(group):>5} {len(group) - len(left):>5} {steps:>15,} {shown:>10}"
        )
    return lines


def _rate_lines(estimate: SuiteEstimate) -> list[str]:
    """Per (algorithm, task) left to run: its rates and where they came from."""
    lines = ["training rates, env steps/s on one core (steady / warm-up; env alone):"]
    seen: dict[tuple[str, str], list[CellEstimate]] = defaultdict(list)
    for c in estimate.todo:
        seen[(c.cell.algorithm, c.cell.task)].append(c)
    for (algorithm, task), group in seen.items():
        sources = sorted({c.source for c in group})
        rated = [c.rates for c in group if c.rates is not None]
        if rated:
            r = rated[0]
            text = (
                f"{r.steady_steps_per_s:7,.0f} / {r.warmup_steps_per_s:7,.0f}; "
                f"env {r.env_steps_per_s:7,.0f}"
            )
        else:
            per_cell = [c.seconds for c in group if c.seconds]
            mean = sum(per_cell) / len(per_cell) if per_cell else None
            text = f"{'':>7}   (~{format_duration(mean)} per cell)"
        lines.append(f"  {algorithm:<24} {task:<26} {text}  [{', '.join(sources)}]")
    return lines


def _artifact_lines(estimate: SuiteEstimate) -> list[str]:
    """The artifacts the suite needs: each built (with its time), reused from the store,
    imported from the results folder's copy, or not needed (a dataset whose models are there)."""
    if not estimate.builds:
        return ["artifacts: none needed"]
    actions = [_artifact_action(b.build) for b in estimate.builds]
    lines = [
        f"artifacts: {actions.count('build')} to build, {actions.count('reuse')} to reuse"
        + (f", {actions.count('import')} to import" if "import" in actions else "")
        + (f", {actions.count('skip')} not needed" if "skip" in actions else "")
    ]
    notes = {
        "import": "  (from the results folder's copy)",
        "skip": "  (not needed: its skill models are in the store or carried)",
    }
    for b, action in zip(estimate.builds, actions, strict=True):
        cost = f"  ~{format_duration(b.seconds)}" if action == "build" else notes.get(action, "")
        lines.append(
            f"  {action} {b.build.kind}/{b.build.hash}  {b.build.what} "
            f"(for {counted(b.build.cells, 'cell')}){cost}"
        )
    return lines


def _artifact_action(build: Build) -> str:
    """'build', 'reuse' (in the store), 'import' (a skill model the results folder carries) or
    'skip' (a dataset all of whose skill models are in the store or carried)."""
    if not build.exists:
        return "build"
    if (build.path / MANIFEST).exists():
        return "reuse"
    return "skip" if build.kind == "datasets" else "import"


def _wall_time_line(estimate: SuiteEstimate, idle: bool) -> str:
    """The wall time under one load condition, with its builds and cells under the same one
    (a figure of the other condition on the same line would read as a part of this one)."""
    share = estimate.core_share(idle)
    condition = "on an idle machine" if idle else "at the present load"
    unknown = _unestimated(estimate)
    total = f"~{format_duration(estimate.wall_seconds(idle))}"
    if unknown:  # an unknown cost counts 0 in the sums: the total is a floor
        total = f"at least {total} (without {unknown})"
    return (
        f"  {condition} (each worker gets {share:.0%} of a core of {estimate.cores}): "
        f"{total}: builds "
        f"{format_duration(estimate.build_wall_seconds(idle))}, then "
        f"{counted(len(estimate.todo), 'cell')} "
        f"{format_duration(estimate.cell_wall_seconds(idle))}"
    )


def _unestimated(estimate: SuiteEstimate) -> str:
    """What the estimate has no figure for ('3 cells and 1 build'), or '' when it has all."""
    cells = sum(1 for c in estimate.todo if c.seconds is None)
    builds = sum(1 for b in estimate.builds if not b.build.exists and b.seconds is None)
    parts = [counted(n, what) for n, what in ((cells, "cell"), (builds, "build")) if n]
    return " and ".join(parts)


def _total_lines(estimate: SuiteEstimate) -> list[str]:
    """Cells left, the wall time at the present load and idle, the probes, any warnings."""
    todo = estimate.todo
    done = len(estimate.cells) - len(todo)
    resumed = sum(1 for c in todo if c.resume_step)
    cpu = sum(c.seconds or 0.0 for c in todo)
    unknown = sum(1 for c in todo if c.seconds is None)
    lines = [
        f"cells: {done} of {len(estimate.cells)} already done, {len(todo)} to run"
        + (f" ({resumed} resume from a checkpoint)" if resumed else "")
        + f", {format_duration(cpu)} of CPU on one core in all"
        + (f"; {unknown} cells without an estimate" if unknown else ""),
        f"estimated wall time with --workers {estimate.workers}:",
        _wall_time_line(estimate, idle=False),
        _wall_time_line(estimate, idle=True),
    ]
    if estimate.probes_run:
        lines.append(
            f"probes: {estimate.probes_run} run now in {format_duration(estimate.probe_seconds)}"
            " (cached in the artifact store for the next estimate)"
        )
    elif unestimated := _unestimated(estimate):
        lines.append(f"probes: none run; {unestimated} without an estimate")
    else:
        lines.append("probes: none needed (cached rates and finished runs)")
    lines.extend(f"warning: {p}" for p in estimate.problems)
    return lines
