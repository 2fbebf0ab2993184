"""Synthetic results folders with known score distributions (for the tests and
`benchmarks/bench_report.py`).

`write_synthetic_results` writes what `python -m benchmark run` would: `suite.json` and one run
folder per cell (config.yaml, provenance.json, evals.csv, done.json or failed.json), with the
normalised score of each evaluation given by a function, so the report's numbers can be checked
against hand computations without running any algorithm.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from benchmark.files import atomic_write_text, write_json
from benchmark.store import EpisodeLog, RunFolder, format_eval_rows
from benchmark.tasks.base import Reference, Score, TaskSpec

CurveFn = Callable[[str, str, int, np.ndarray], np.ndarray]
"""(method label, task, seed, eval steps) → the normalised score at each step."""


@dataclass(frozen=True)
class SyntheticTask:
    name: str
    score: Score | None
    references: tuple[Reference, ...] = ()


def synthetic_lookup(tasks: Sequence[SyntheticTask]) -> Callable[[str], TaskSpec]:
    """A task lookup for the report that knows the synthetic tasks (and nothing else)."""
    specs = {
        t.name: TaskSpec(
            name=t.name,
            make_env=lambda: None,  # type: ignore[arg-type,return-value]
            horizon=100,
            score=t.score,
            references=t.references,
        )
        for t in tasks
    }

    def lookup(name: str) -> TaskSpec:
        if name not in specs:
            raise KeyError(f"unknown task {name!r}")
        return specs[name]

    return lookup


def default_tasks(count: int) -> list[SyntheticTask]:
    """`count` tasks alternating return-normalised (low −100, high 0) and success-normalised."""
    out = []
    for i in range(count):
        score = Score("return", -100.0, 0.0) if i % 2 == 0 else Score("success", 0.0, 1.0)
        out.append(SyntheticTask(f"synthetic/task-{i}", score))
    return out


def _rng(*parts: object) -> np.random.Generator:
    digest = hashlib.sha256("|".join(map(str, parts)).encode()).digest()
    return np.random.default_rng(int.from_bytes(digest[:8], "little"))


def level_curve(levels: Mapping[str, float], noise: float = 0.1) -> CurveFn:
    """Runs that rise to a per-run level: level ~ N(levels[method], noise), flat over the last
    third of the budget (so the final score is the run's level exactly)."""

    def curve(method: str, task: str, seed: int, steps: np.ndarray) -> np.ndarray:
        rng = _rng(method, task, seed)
        level = levels[method] + noise * float(rng.standard_normal())
        x = steps / max(1, int(steps[-1]))
        rise = np.clip(x / (2 / 3), 0.0, 1.0)
        wobble = 0.05 * rng.standard_normal(len(steps)) * (x < 2 / 3)
        return np.asarray(level * rise + wobble, dtype=float)

    return curve


@dataclass
class SyntheticSuite:
    """What to write."""

    name: str
    tasks: Sequence[SyntheticTask]
    algorithms: Sequence[str]
    seeds: Sequence[int]
    curve: CurveFn
    evaluations: int = 10
    """Evaluations per run (at step 0, then every interval up to the budget)."""
    interval: int = 1000
    variants: Sequence[Mapping[str, Any]] = ()
    """Raw suite variants (overrides, grid or random), as in a suite file."""
    statuses: Mapping[tuple[str, str, int], str] = field(default_factory=dict)
    """(method label, task, seed) → 'failed', 'unfinished' or 'missing' (default: done)."""
    description: str = "synthetic results with known score distributions"
    episodes_per_interval: int = 0
    """Training episodes per eval interval written to episodes.csv, their scores given by the
    curve at each episode's end step (0: no episodes.csv, as runs before the episode log)."""


def _labels(suite: SyntheticSuite, algorithm: str) -> list[tuple[str, dict[str, Any]]]:
    from benchmark.variants import Variant, variant_points

    points: list[tuple[str, dict[str, Any]]] = [("base", {})]
    for raw in suite.variants:
        variant = Variant.model_validate(raw)
        if variant.algorithms is None or algorithm in variant.algorithms:
            points += variant_points(variant)
    return points


def _to_eval(score: Score | None, value: float) -> tuple[float, float]:
    """A normalised score back to (return, success) of an evaluation."""
    if score is None:
        return value, 0.0
    if score.kind == "success":
        return 0.0, value
    return score.low + value * (score.high - score.low), 0.0


def _write_episodes(
    run: RunFolder, suite: SyntheticSuite, task: SyntheticTask, method: str, seed: int, last: int
) -> None:
    length = suite.interval // suite.episodes_per_interval
    ends = np.arange(length, last + 1, length, dtype=np.int64)
    if not len(ends):
        return
    log = EpisodeLog(run.episodes)
    log.open()
    for i, (step, value) in enumerate(
        zip(ends, suite.curve(method, task.name, seed, ends), strict=True)
    ):
        ret, success = _to_eval(task.score, float(value))
        log.append(
            {"step": int(step), "episode": i, "return": ret, "length": length, "success": success}
        )
    log.close()


def _cell_entry(
    suite: SyntheticSuite, task: str, algorithm: str, label: str, seed: int
) -> dict[str, Any]:
    """The cell's entry of suite.json (its folder named as `run` names it)."""
    run_id = hashlib.sha256(f"{suite.name}|{algorithm}|{task}|{label}|{seed}".encode()).hexdigest()[
        :12
    ]
    variant_part = "" if label == "base" else f"-{label}"
    return {
        "folder": f"{algorithm}-{task.replace('/', '_')}{variant_part}-s{seed}-{run_id}",
        "run_id": run_id,
        "algorithm": algorithm,
        "task": task,
        "seed": seed,
        "variant": label,
    }


def _write_setup(
    run: RunFolder, suite: SyntheticSuite, entry: Mapping[str, Any], overrides: Mapping[str, Any]
) -> None:
    """config.yaml and provenance.json of one run."""
    seed = entry["seed"]
    config = {
        "format": 1,
        "algorithm": entry["algorithm"],
        "algorithm_config": dict(overrides),
        "task": entry["task"],
        "task_version": "1",
        "seed": seed,
        "budget": suite.interval * (suite.evaluations - 1),
        "eval": {"interval": suite.interval, "episodes": 5},
        "variant": entry["variant"],
        "variant_overrides": dict(overrides),
    }
    atomic_write_text(run.config, yaml.safe_dump(config, sort_keys=False))
    session = {
        "git": {"sha": "0" * 40, "dirty": False},
        "packages": {"numpy": np.__version__, "synthetic": "1"},
        "python": "3.11",
        "platform": "synthetic",
        "seed": seed,
    }
    write_json(
        run.provenance, {"run_id": entry["run_id"], "seeds": {"run": seed}, "sessions": [session]}
    )


def _write_run(
    run: RunFolder, suite: SyntheticSuite, task: SyntheticTask, method: str, seed: int, status: str
) -> None:
    """evals.csv (all evaluations if done, else the first half), episodes.csv and the status."""
    steps = np.arange(suite.evaluations, dtype=np.int64) * suite.interval
    values = suite.curve(method, task.name, seed, steps)
    n = len(steps) if status == "done" else max(1, len(steps) // 2)
    rows = []
    for step, value in zip(steps[:n], values[:n], strict=True):
        ret, success = _to_eval(task.score, float(value))
        rows.append(
            {
                "step": int(step),
                "return": ret,
                "return_std": 1.0,
                "success": success,
                "episode_length": 100.0,
                "wall_time": float(step) / 1000.0,
            }
        )
    atomic_write_text(run.evals, format_eval_rows(rows))
    if suite.episodes_per_interval:
        _write_episodes(run, suite, task, method, seed, int(steps[n - 1]))
    if status == "done":
        budget = suite.interval * (suite.evaluations - 1)
        # a wall time that differs by seed, so that the run-time table has a range to show
        write_json(run.done, {"steps": budget, "evaluations": n, "wall_time": 60.0 * (seed + 1)})
    elif status == "failed":
        run.mark_failed("synthetic failure: NaN in loss", "Traceback ...", int(steps[n - 1]))


def _suite_dict(suite: SyntheticSuite) -> dict[str, Any]:
    """The suite as suite.json records it."""
    return {
        "name": suite.name,
        "description": suite.description,
        "tasks": [t.name for t in suite.tasks],
        "algorithms": {a: {} for a in suite.algorithms},
        "seeds": list(suite.seeds),
        "budget": suite.interval * (suite.evaluations - 1),
        "eval": {"interval": suite.interval, "episodes": 5},
        "checkpoint": {"interval": None, "keep": False},
        "variants": [dict(v) for v in suite.variants],
        "include_base": True,
        "device": "cpu",
    }


def write_synthetic_results(root: Path, suite: SyntheticSuite) -> Path:
    """Write suite.json and every cell's run folder under `root`; returns `root`."""
    root = Path(root)
    cells = []
    for task in suite.tasks:
        for algorithm in suite.algorithms:
            for label, overrides in _labels(suite, algorithm):
                method = algorithm if label == "base" else f"{algorithm}:{label}"
                for seed in suite.seeds:
                    entry = _cell_entry(suite, task.name, algorithm, label, seed)
                    cells.append(entry)
                    status = suite.statuses.get((method, task.name, seed), "done")
                    if status == "missing":
                        continue
                    run = RunFolder(root / entry["folder"])
                    _write_setup(run, suite, entry, overrides)
                    _write_run(run, suite, task, method, seed, status)
    write_json(
        root / "suite.json",
        {"suite": _suite_dict(suite), "source": "synthetic", "set": [], "cells": cells},
    )
    return root
