"""Loading a results folder: `suite.json` plus the run folders it lists, as one table of cells.

Every cell `suite.json` lists gets a status, so that the report can name what it does not show:

- `done`: the folder has `done.json`;
- `failed`: the folder has `failed.json` (its reason is kept);
- `unfinished`: the folder exists but has neither (an interrupted or still-running run);
- `missing`: no folder at all (never started, or deleted).

Only `done` runs enter scores and aggregates; the others are listed in the summary, grouped per
method × task with their state (`CellRecord.progress`), and in the provenance section.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from benchmark.completeness import CellProgress, state_text
from benchmark.store import (
    NotARun,
    RunFolder,
    SuiteCell,
    SuiteRecord,
    SuiteRecordError,
    read_episode_rows,
    read_eval_rows,
    rows_sessions,
)
from benchmark.tasks.base import Reference, Score, TaskSpec
from benchmark.variants import (
    BASE_VARIANT,
    Variant,
    VariantKind,
    variant_kind,
    variant_name,
    variant_points,
)

STATUSES = ("done", "failed", "unfinished", "missing")

TaskLookup = Callable[[str], TaskSpec]
"""Task name → TaskSpec (by default `benchmark.tasks.get_task`); may raise for unknown names."""


class ResultsError(ValueError):
    """A results folder the report cannot read (no or malformed suite.json)."""


@dataclass(frozen=True)
class VariantInfo:
    """What a cell's variant label stands for."""

    label: str
    """`base`, an ablation's name, or a sweep point `name[key=value,...]`."""
    name: str
    """The suite's variant name (`base` for the base)."""
    kind: VariantKind
    """`base`, `ablation` or `sweep` (a sweep point)."""
    overrides: dict[str, Any] = field(default_factory=dict)

    @property
    def is_sweep(self) -> bool:
        return self.kind == "sweep"


@dataclass(frozen=True)
class TaskInfo:
    """The task metadata the report uses."""

    name: str
    score: Score | None
    references: tuple[Reference, ...] = ()
    note: str = ""
    """Why the score is raw, if it is (no normalisation known, or the task is unknown here)."""

    @property
    def normalised(self) -> bool:
        return self.score is not None


@dataclass
class CellRecord:
    """One cell of the suite and what its run folder holds."""

    folder: str
    run_id: str
    algorithm: str
    task: str
    seed: int
    variant: str
    status: str
    reason: str = ""
    """failed.json's reason (failed cells), or what is wrong with the folder."""
    steps: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    returns: np.ndarray = field(default_factory=lambda: np.zeros(0))
    successes: np.ndarray = field(default_factory=lambda: np.zeros(0))
    config: dict[str, Any] = field(default_factory=dict)
    """config.yaml as it is (`RunFolder.read_config`): older or partial configs are read too."""
    provenance: dict[str, Any] = field(default_factory=dict)
    episode_steps: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    """episodes.csv: the env step at each training episode's end (empty: no log, older runs)."""
    episode_returns: np.ndarray = field(default_factory=lambda: np.zeros(0))
    episode_successes: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """1/0 per training episode; NaN where the env reports no success."""
    episode_problem: str = ""
    """Why episodes.csv could not be read, if it could not (the run is scored without it)."""
    unreadable: bool = False
    """Its files cannot be used (unreadable, or done.json without evaluations): `reason` says
    why; the run is not scored."""

    @property
    def method(self) -> str:
        """The label of the algorithm-and-variant the run belongs to (`sac`, `sac:small_batch`)."""
        return method_label(self.algorithm, self.variant)

    @property
    def sessions(self) -> list[dict[str, Any]]:
        """The provenance sessions its rows come from (`benchmark.store.rows_sessions`)."""
        return rows_sessions(self.provenance)

    @property
    def last_step(self) -> int | None:
        return int(self.steps[-1]) if len(self.steps) else None

    @property
    def budget(self) -> int | None:
        value = self.config.get("budget")
        return int(value) if value is not None else None

    def progress(self) -> CellProgress:
        """The cell as `benchmark.completeness` groups it, with its state in words."""
        state = (
            f"unreadable: {self.reason}"
            if self.unreadable
            else state_text(self.status, self.last_step, self.reason)
        )
        return CellProgress(self.method, self.task, self.seed, self.folder, state)


def method_label(algorithm: str, variant: str) -> str:
    """`algorithm` for the base variant, `algorithm:variant` otherwise."""
    return algorithm if variant == BASE_VARIANT else f"{algorithm}:{variant}"


@dataclass
class Results:
    """A loaded results folder."""

    path: Path
    suite: dict[str, Any]
    """The validated suite as `run` wrote it into suite.json."""
    source: str
    set_values: list[str]
    cells: list[CellRecord]
    tasks: dict[str, TaskInfo]
    variants: dict[str, VariantInfo]
    """Variant label → what it stands for (every label any cell uses)."""

    @property
    def name(self) -> str:
        return str(self.suite.get("name") or self.path.name)

    def by_status(self, status: str) -> list[CellRecord]:
        return [c for c in self.cells if c.status == status]

    def eval_table(self) -> pd.DataFrame:
        """The tidy table: one row per evaluation of every run that has any (all statuses)."""
        frames = []
        for cell in self.cells:
            if not len(cell.steps):
                continue
            frames.append(
                pd.DataFrame(
                    {
                        "method": cell.method,
                        "algorithm": cell.algorithm,
                        "variant": cell.variant,
                        "task": cell.task,
                        "seed": cell.seed,
                        "status": cell.status,
                        "step": cell.steps,
                        "return": cell.returns,
                        "success": cell.successes,
                    }
                )
            )
        if not frames:
            columns = ["method", "algorithm", "variant", "task", "seed", "status", "step"]
            return pd.DataFrame(columns=[*columns, "return", "success"])
        return pd.concat(frames, ignore_index=True)


def _default_lookup(name: str) -> TaskSpec:
    from benchmark.tasks import get_task

    return get_task(name)


def task_info(name: str, lookup: TaskLookup) -> TaskInfo:
    """The metadata of one task; an unknown task gets raw returns and a note saying why."""
    try:
        spec = lookup(name)
    except Exception as error:  # unknown here, or its family cannot load: report raw returns
        return TaskInfo(name, None, (), f"task metadata unavailable ({error}); raw return")
    note = "" if spec.score is not None else "no normalisation known for this task; raw return"
    return TaskInfo(name, spec.score, tuple(spec.references), note)


def variant_table(suite: Mapping[str, Any]) -> dict[str, VariantInfo]:
    """Every variant label the suite's cells can carry, from the suite's own variant specs."""
    table = {BASE_VARIANT: VariantInfo(BASE_VARIANT, BASE_VARIANT, variant_kind(BASE_VARIANT))}
    for raw in suite.get("variants") or []:
        variant = Variant.model_validate(raw)
        for label, overrides in variant_points(variant):
            table[label] = VariantInfo(label, variant.name, variant_kind(label), dict(overrides))
    return table


def _load_cell(results: Path, entry: SuiteCell) -> CellRecord:
    if entry.seed is None:
        raise ResultsError(f"{results / 'suite.json'}: cell {entry.folder} has no seed")
    cell = CellRecord(
        folder=entry.folder,
        run_id=entry.run_id,
        algorithm=entry.algorithm,
        task=entry.task,
        seed=entry.seed,
        variant=entry.variant,
        status="missing",
    )
    run = RunFolder(results / cell.folder)
    if not run.path.is_dir():
        cell.reason = "no run folder"
        return cell
    problems = _read_run_files(run, cell)
    cell.status, cell.reason = _run_status(run, cell)
    cell.unreadable = bool(problems) or (run.done.exists() and cell.status != "done")
    if problems:
        cell.reason = "; ".join([cell.reason, *problems]) if cell.reason else "; ".join(problems)
        if cell.status == "done":
            cell.status = "unfinished"
    return cell


def _run_status(run: RunFolder, cell: CellRecord) -> tuple[str, str]:
    """Where a run stands by its marker files (done.json, failed.json, neither), and why.

    Args:
        run: the cell's run folder (it exists).
        cell: the cell's record, its evaluation rows read.

    Returns:
        The status ("done", "failed" or "unfinished") and its reason ("" when done).
    """
    if run.done.exists():
        if not len(cell.steps):
            return "unfinished", "done.json but no evaluation rows"
        return "done", ""
    if run.failed.exists():
        try:
            failure = json.loads(run.failed.read_text())
        except (OSError, ValueError):
            return "failed", "failed.json unreadable"
        step = failure.get("step")
        reason = str(failure.get("reason", "no reason recorded"))
        return "failed", reason + (f" (at step {step})" if step is not None else "")
    last = cell.last_step
    return "unfinished", "no done.json" + (
        f"; last evaluation at step {last}" if last is not None else ""
    )


def _read_run_files(run: RunFolder, cell: CellRecord) -> list[str]:
    """Read a run folder's config, provenance, evaluations and episodes into `cell`.

    Args:
        run: the cell's run folder (it exists).
        cell: the record to fill in.

    Returns:
        What could not be read, one line per file (episodes.csv's goes to `episode_problem`).
    """
    problems: list[str] = []
    if run.config.exists():
        try:
            cell.config = run.read_config()
        except NotARun:
            pass  # not a mapping: the report takes nothing from it
        except (OSError, yaml.YAMLError) as error:
            problems.append(f"config.yaml unreadable ({error})")
    if run.provenance.exists():
        try:
            cell.provenance = json.loads(run.provenance.read_text())
        except (OSError, ValueError) as error:
            problems.append(f"provenance.json unreadable ({error})")
    if run.evals.exists():
        try:
            rows = sorted(read_eval_rows(run.evals), key=lambda r: r["step"])
            cell.steps = np.array([int(r["step"]) for r in rows], dtype=np.int64)
            cell.returns = np.array([float(r["return"]) for r in rows])
            cell.successes = np.array([float(r["success"]) for r in rows])
        except (OSError, ValueError, KeyError) as error:
            problems.append(f"evals.csv unreadable ({error})")
    if run.episodes.exists():  # training episodes (runs before the episode log have none)
        try:
            episodes = read_episode_rows(run.episodes)
            cell.episode_steps = np.array([int(r["step"] or 0) for r in episodes], dtype=np.int64)
            cell.episode_returns = np.array([float(r["return"] or 0.0) for r in episodes])
            cell.episode_successes = np.array(
                [np.nan if r["success"] is None else float(r["success"]) for r in episodes]
            )
        except (OSError, ValueError, KeyError) as error:
            cell.episode_problem = f"episodes.csv unreadable ({error})"
    return problems


def load_results(results: Path | str, lookup: TaskLookup | None = None) -> Results:
    """Read `results/suite.json` and every run folder it lists (raises ResultsError without it)."""
    path = Path(results)
    record = _read_record(path)
    suite = record.suite
    lookup = lookup or _default_lookup
    cells = [_load_cell(path, entry) for entry in record.cells]
    task_names = list(dict.fromkeys([*suite.get("tasks", []), *(c.task for c in cells)]))
    tasks = {name: task_info(name, lookup) for name in task_names}
    variants = variant_table(suite)
    for cell in cells:  # a label the suite does not explain: take its overrides from config.yaml
        if cell.variant not in variants:
            overrides = dict(cell.config.get("variant_overrides") or {})
            variants[cell.variant] = VariantInfo(
                cell.variant, variant_name(cell.variant), variant_kind(cell.variant), overrides
            )
    return Results(
        path=path,
        suite=suite,
        source=record.source,
        set_values=record.set_values,
        cells=cells,
        tasks=tasks,
        variants=variants,
    )


def _read_record(path: Path) -> SuiteRecord:
    """The suite.json of a results folder (ResultsError if it has none, or one without a suite)."""
    manifest = path / "suite.json"
    try:
        record = SuiteRecord.read(path)
    except FileNotFoundError:
        raise ResultsError(
            f"{path}: no suite.json here; RESULTS must be a folder written by "
            "`python -m benchmark run` (e.g. results/<suite name>)"
        ) from None
    except SuiteRecordError as error:
        raise ResultsError(f"{manifest}: not a suite.json written by `run` ({error})") from None
    if not record.suite:
        raise ResultsError(f"{manifest}: not a suite.json written by `run` (no suite in it)")
    return record
