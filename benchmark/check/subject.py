"""The subject of a check: an algorithm on a task, as two cells of a small validated suite."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from algorithms.plugins import UnknownNameError
from algorithms.registry import AlgorithmEntry, get_algorithm
from benchmark.check.settings import (
    FLAT_TASK,
    RUN_TIMEOUT_S,
    SKILL_TASK,
    SMALL_CONFIGS,
    TINY_SKILL_MODELS,
)
from benchmark.resolved import ResolvedRun


class BadInput(ValueError):
    """The check cannot start: an unknown name or a bad override (the message says which)."""


@dataclass
class Subject:
    """What is checked: an algorithm entry on a task, as two cells (seeds 0 and 1) of a small
    validated suite, with the folders its runs go to."""

    entry: AlgorithmEntry
    task: str
    cells: tuple[ResolvedRun, ResolvedRun]
    overrides: dict[str, Any]
    scratch: Path
    artifacts: Path
    timeout_s: float

    @property
    def cell(self) -> ResolvedRun:
        return self.cells[0]

    def folder(self, label: str, seed_index: int = 0) -> Path:
        """The run folder of one run of the check (each in a results folder of its own)."""
        return self.scratch / label / self.cells[seed_index].folder_name


def default_budget(horizon: int) -> tuple[int, int]:
    """(budget, eval interval) of the check on a task: two episodes at least, 200 env steps at
    least, evaluated at steps 0, budget / 2 and budget."""
    budget = max(2 * horizon, 200)
    return budget, max(1, budget // 2)


def make_subject(
    name: str,
    *,
    task: str | None = None,
    preset: str | None = None,
    set_values: Sequence[str] = (),
    budget: int | None = None,
    scratch: Path,
    artifacts: Path,
    timeout_s: float = RUN_TIMEOUT_S,
) -> Subject:
    """The small suite an algorithm is checked with, validated and expanded by the harness.

    Args:
        name: the algorithm's registry name.
        task: the task (default: `SKILL_TASK` for a skill-based algorithm, else `FLAT_TASK`).
        preset: the skill preset of a skill-based algorithm (default: its config's).
        set_values: `KEY=VALUE` overrides of the algorithm's config (VALUE is YAML).
        budget: env steps per run (default: `default_budget`).
        scratch: where the runs go.
        artifacts: the artifact store.
        timeout_s: the time limit of each run.

    Returns:
        The subject.

    Raises:
        BadInput: an unknown algorithm, task or preset, or an override that does not validate.
    """
    from benchmark.plan import expand
    from benchmark.spec import SuiteError, parse_set, validate_suite
    from benchmark.tasks import get_task

    try:
        entry = get_algorithm(name)
    except UnknownNameError as error:
        raise BadInput(str(error)) from None
    task = task or (SKILL_TASK if entry.needs_skills else FLAT_TASK)
    try:
        spec = get_task(task)
    except UnknownNameError as error:
        raise BadInput(str(error)) from None
    except Exception as error:  # a task family that cannot build this name says why
        raise BadInput(f"task {task!r} cannot be used: {error}") from None
    overrides = _small_overrides(entry, task, preset)
    steps, interval = default_budget(spec.horizon)
    if budget is not None:
        steps, interval = budget, max(1, budget // 2)
    raw: dict[str, Any] = {
        "name": "check",
        "tasks": [task],
        "algorithms": {name: overrides},
        "seeds": [0, 1],
        "budget": steps,
        "eval": {"interval": interval, "episodes": 1},
        "checkpoint": {"interval": 1},  # at every episode start after the first
    }
    try:
        assignments = [
            (["algorithms", name, *path], value, text)
            for path, value, text in parse_set(set_values)
        ]
        from benchmark.spec import apply_set

        apply_set(raw, assignments, "check")
        suite = validate_suite(raw, "check", assignments)
    except SuiteError as error:
        raise BadInput(str(error)) from None
    first, second = expand(suite)
    return Subject(
        entry,
        task,
        (first, second),
        dict(raw["algorithms"][name]),
        scratch,
        artifacts,
        timeout_s,
    )


def _small_overrides(entry: AlgorithmEntry, task: str, preset: str | None) -> dict[str, Any]:
    """`SMALL_CONFIGS`' values for a built-in, and a tiny skill model for a skill-based one.

    Raises:
        BadInput: `preset` is not a skill preset, or the algorithm takes no skill model.
    """
    from algorithms.skills.config import PRESETS, SkillSelection, preset_names

    overrides = dict(SMALL_CONFIGS.get(entry.name, {}))
    if not entry.needs_skills:
        if preset is not None:
            raise BadInput(f"--preset: {entry.name!r} takes no skill model")
        return overrides
    if preset is not None and preset not in PRESETS:
        import difflib

        close = difflib.get_close_matches(preset, preset_names(), n=3, cutoff=0.5)
        hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        raise BadInput(
            f"--preset: unknown skill preset {preset!r} (choose from "
            f"{', '.join(preset_names())}){hint}"
        )
    if "skills" in entry.preset:
        return overrides
    defaults = entry.make_config({}, task)
    selection = getattr(defaults, "skills", None)
    chosen = preset or (selection.preset if isinstance(selection, SkillSelection) else "reskill")
    overrides["skills"] = {"preset": chosen, "overrides": dict(TINY_SKILL_MODELS.get(chosen, {}))}
    return overrides
